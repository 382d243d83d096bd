//! The floor of one hop of the stack: a sample bounced between two processes through the same
//! publish / event / wait path the services use, timed over many round trips.
//!
//! `cargo run --release -p rover-runtime --example pingpong -- [ROUND_TRIPS]`
//! (prefix it with `taskset -c 0` to keep both processes on one core).
use rover_runtime::{Runtime, cleanup_run};
use shm_types::{Header, STATE, State, TORQUES};
use std::time::{Duration, Instant};

/// The tick that tells the echoing process to stop.
const STOP: u64 = u64::MAX;

fn sample(tick: u64) -> State {
    State {
        header: Header {
            tick,
            ..Default::default()
        },
        ..Default::default()
    }
}

/// The echoing side: every ping sample goes straight back on the pong topic.
fn echo(prefix: &str) {
    let rt = Runtime::new(prefix, "pong").expect("pong runtime");
    let mut ping = rt.input::<State>(&STATE).expect("ping input");
    let pong = rt.output::<State>(&TORQUES).expect("pong output");
    loop {
        let _ = ping.wait(Duration::from_secs(1)).expect("wait");
        while let Some(s) = ping.take().expect("receive") {
            if s.header.tick == STOP {
                return;
            }
            pong.publish(&s).expect("publish");
        }
    }
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    if args.get(1).map(String::as_str) == Some("echo") {
        echo(&args[2]);
        return;
    }
    let trips: u64 = args.get(1).and_then(|s| s.parse().ok()).unwrap_or(5000);
    let prefix = format!("pingpong_{}", std::process::id());
    let exe = std::env::current_exe().expect("own path");
    let mut child = std::process::Command::new(exe)
        .args(["echo", &prefix])
        .spawn()
        .expect("start the echoing process");
    let one_way = {
        let rt = Runtime::new(&prefix, "ping").expect("ping runtime");
        let ping = rt.output::<State>(&STATE).expect("ping output");
        let mut pong = rt.input::<State>(&TORQUES).expect("pong input");
        // Until the echo is connected both ways, a ping may go unanswered: repeat it.
        while pong
            .wait_until(Duration::from_millis(5), |s| s.header.tick == 0)
            .expect("wait")
            .is_none()
        {
            ping.publish(&sample(0)).expect("publish");
        }
        let mut us = Vec::with_capacity(trips as usize);
        for k in 1..=trips {
            let t0 = Instant::now();
            ping.publish(&sample(k)).expect("publish");
            let back = pong
                .wait_until(Duration::from_secs(1), |s| s.header.tick == k)
                .expect("wait");
            assert!(back.is_some(), "round trip {k} lost");
            us.push(t0.elapsed().as_secs_f64() * 1e6 / 2.0);
        }
        ping.publish(&sample(STOP)).expect("publish");
        us.sort_by(f64::total_cmp);
        us
    };
    let _ = child.wait();
    cleanup_run(&prefix);
    let at = |q: f64| one_way[((one_way.len() - 1) as f64 * q).round() as usize];
    println!(
        "one hop (half a round trip) over {trips} round trips: median {:.1} µs, p90 {:.1} µs, p99 {:.1} µs",
        at(0.5),
        at(0.9),
        at(0.99)
    );
}

//! The whole stack beside a busy machine: four busy loops per core for the whole run, in
//! lockstep and in real time. Slowed is not hung: no process is restarted, the trace holds
//! every tick of the simulator's topics and reads to its end; in real time the deadlines the
//! machine made the stack miss are counted and reported, not hidden.

mod common;

use common::{LIMIT, Run, assert_clean};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::thread::JoinHandle;

/// Busy loops at normal priority, stopped and joined on drop (also when the test fails).
struct BusyLoops {
    stop: Arc<AtomicBool>,
    threads: Vec<JoinHandle<()>>,
}

impl BusyLoops {
    fn start(per_core: usize) -> Self {
        let cores = std::thread::available_parallelism().map_or(2, |n| n.get());
        let stop = Arc::new(AtomicBool::new(false));
        let threads = (0..per_core * cores)
            .map(|_| {
                let stop = stop.clone();
                std::thread::spawn(move || {
                    let mut x = 1u64;
                    while !stop.load(Ordering::Relaxed) {
                        for _ in 0..10_000 {
                            x = std::hint::black_box(x.wrapping_mul(6364136223846793005) + 1);
                        }
                    }
                })
            })
            .collect();
        Self { stop, threads }
    }
}

impl Drop for BusyLoops {
    fn drop(&mut self) {
        self.stop.store(true, Ordering::Relaxed);
        for t in self.threads.drain(..) {
            let _ = t.join();
        }
    }
}

#[test]
fn beside_four_busy_loops_per_core_no_process_restarts_and_the_trace_is_whole() {
    for (mode, end) in [
        ("lockstep", &["stack.distance_m=1.0"][..]),
        (
            "realtime",
            &["stack.distance_m=0", "stack.duration_s=4"][..],
        ),
    ] {
        let mut run = Run::new(&format!("busy_{mode}"));
        let set_mode = format!("stack.mode=\"{mode}\"");
        let mut sets = vec![set_mode.as_str()];
        sets.extend_from_slice(end);
        let busy = BusyLoops::start(4);
        run.spawn(&sets);
        let (code, out, err) = run.wait_code(LIMIT);
        drop(busy);
        let s = run.summary();
        assert_eq!(code, Some(0), "{mode}: {out}\n{err}\n{s}");
        assert_eq!(s["outcome"], "finished", "{mode}: {s}");
        assert_eq!(
            s["restarts"], 0,
            "{mode}: a healthy process was restarted: {s}"
        );
        let events = s["events"].as_array().unwrap();
        assert!(
            !events.iter().any(|e| e["event"] == "hung"),
            "{mode}: {events:?}"
        );
        assert!(s.get("trace_incomplete").is_none(), "{mode}: {s}");
        assert_eq!(s["recorder_dropped"], serde_json::json!({}), "{mode}: {s}");
        for topic in ["sim/truth", "rover/hw/sensors"] {
            assert!(s["trace_gaps"].get(topic).is_none(), "{mode}: {s}");
        }
        let t = recorder::read_trace(&run.mcap()).expect("the trace reads");
        assert!(t.damage.is_none() && t.complete, "{mode}: {:?}", t.damage);
        let ticks = s["ticks"].as_u64().unwrap();
        assert_eq!(t.ticks("sim/truth").len() as u64, ticks, "{mode}");
        // The machine's toll is counted and shown where a person reads it.
        let missed = s["missed_deadlines"].as_u64().expect("missed_deadlines");
        let line = format!("missed deadlines {missed} ");
        assert!(
            out.contains(&line) || err.contains(&line),
            "{mode}: {out}\n{err}"
        );
        eprintln!("{mode}: {missed} missed deadlines, {ticks} ticks");
        assert_clean(&run);
    }
}

//! Publish, wake and receive across two runtimes of one run; resources vanish after clean-up.

use rover_runtime::{Runtime, Wake, cleanup_run, run_files};
use shm_types::{ContactSource, Header, STATE, State, WHEELS};
use std::time::Duration;

fn state(tick: u64) -> State {
    State {
        header: Header {
            tick,
            ..Default::default()
        },
        contact_angle_rad: [0.1; WHEELS],
        contact_source: [ContactSource::Tactile; WHEELS],
        bogie_rad: [0.0; 2],
        fork_rad: 0.0,
        roll_rad: 0.0,
        pitch_rad: 0.0,
        speed_mps: 0.1,
        valid: 0,
        rejected_wheels: 0,
        status: shm_types::EstimateStatus::Valid,
        ..Default::default()
    }
}

#[test]
fn samples_arrive_in_order_and_wake_the_listener() {
    let prefix = format!("rt_pubsub_{}", std::process::id());
    {
        let a = Runtime::new(&prefix, "producer").unwrap();
        let b = Runtime::new(&prefix, "consumer").unwrap();
        let out = a.output::<State>(&STATE).unwrap();
        let mut inp = b.input::<State>(&STATE).unwrap();
        assert_eq!(a.counts(&STATE).unwrap(), (1, 1));
        assert_eq!(inp.wait(Duration::from_millis(1)).unwrap(), Wake::Timeout);
        out.publish(&state(1)).unwrap();
        out.publish(&state(2)).unwrap();
        assert_eq!(inp.wait(Duration::from_secs(1)).unwrap(), Wake::Input);
        assert_eq!(inp.take().unwrap().unwrap().header.tick, 1);
        assert_eq!(inp.latest().unwrap().unwrap().header.tick, 2);
        let got = inp
            .wait_until(Duration::from_millis(20), |s| s.header.tick == 3)
            .unwrap();
        assert!(got.is_none());
        assert!(!run_files(&prefix).is_empty());
    }
    cleanup_run(&prefix);
    assert!(
        run_files(&prefix).is_empty(),
        "left: {:?}",
        run_files(&prefix)
    );
}

/// A publisher that goes away takes its unread samples with it: this is why the launcher stops
/// the recorder (which drains its buffers on SIGTERM) before anything else.
#[test]
fn unread_samples_vanish_with_their_publisher() {
    let prefix = format!("rt_survive_{}", std::process::id());
    {
        let b = Runtime::new(&prefix, "consumer").unwrap();
        let mut inp = b.input_buffered::<State>(&STATE, 64).unwrap();
        {
            let a = Runtime::new(&prefix, "producer").unwrap();
            let out = a.output::<State>(&STATE).unwrap();
            for t in 0..10 {
                out.publish(&state(t)).unwrap();
            }
        }
        let mut ticks = Vec::new();
        while let Some(s) = inp.take().unwrap() {
            ticks.push(s.header.tick);
        }
        assert!(
            ticks.is_empty(),
            "iceoryx2 now keeps samples of a dropped publisher: {ticks:?}"
        );
    }
    cleanup_run(&prefix);
}

/// A reader that falls behind keeps the newest `buffer()` samples: receiving that many at once is
/// the sign that older ones were overwritten (the recorder warns on it).
#[test]
fn a_full_reader_keeps_the_newest_samples_and_says_how_many_it_holds() {
    let prefix = format!("rt_overflow_{}", std::process::id());
    {
        let a = Runtime::new(&prefix, "producer").unwrap();
        let b = Runtime::new(&prefix, "reader").unwrap();
        let out = a.output::<State>(&STATE).unwrap();
        let mut inp = b.reader::<State>(&STATE, 4).unwrap();
        assert_eq!(inp.buffer(), 4);
        assert!(
            inp.wait(Duration::from_millis(1)).is_err(),
            "a reader cannot wait"
        );
        for t in 0..10 {
            out.publish(&state(t)).unwrap();
        }
        let mut ticks = Vec::new();
        while let Some(s) = inp.take().unwrap() {
            ticks.push(s.header.tick);
        }
        assert_eq!(ticks, vec![6, 7, 8, 9]);
        assert_eq!(ticks.len(), inp.buffer());
    }
    cleanup_run(&prefix);
}

/// A wait with a spin sees a sample that arrives while it spins, without a wake-up: a reader
/// has none, so only the spin can return it.
#[test]
fn a_spinning_wait_takes_a_sample_that_arrives_while_it_spins() {
    let prefix = format!("rt_spin_{}", std::process::id());
    {
        let b = Runtime::new(&prefix, "consumer").unwrap();
        let mut inp = b.reader::<State>(&STATE, 4).unwrap();
        inp.set_spin(Duration::from_secs(10));
        let (done, finished) = std::sync::mpsc::channel::<()>();
        std::thread::scope(|s| {
            let prefix = &prefix;
            s.spawn(move || {
                let a = Runtime::new(prefix, "producer").unwrap();
                let out = a.output::<State>(&STATE).unwrap();
                std::thread::sleep(Duration::from_millis(5));
                out.publish(&state(7)).unwrap();
                // Samples vanish with their publisher: stay until the consumer has it.
                let _ = finished.recv_timeout(Duration::from_secs(20));
            });
            assert_eq!(inp.wait(Duration::from_secs(15)).unwrap(), Wake::Input);
            assert_eq!(inp.take().unwrap().unwrap().header.tick, 7);
            done.send(()).unwrap();
        });
        // Nothing more comes: the spin ends at the timeout and the listener reports it.
        let mut idle = b.input::<State>(&STATE).unwrap();
        idle.set_spin(Duration::from_millis(1));
        assert_eq!(idle.wait(Duration::from_millis(3)).unwrap(), Wake::Timeout);
    }
    cleanup_run(&prefix);
}

/// A topic whose service exists but does not open (here: another payload type under its name)
/// is named with the reason when the peers do not come, not counted as silently empty.
#[test]
fn a_service_that_does_not_open_is_named_with_why() {
    let prefix = format!("rt_noopen_{}", std::process::id());
    {
        let a = Runtime::new(&prefix, "wrong").unwrap();
        let _out = a.output::<shm_types::Sensors>(&STATE).unwrap();
        let b = Runtime::new(&prefix, "waiter").unwrap();
        let err = b
            .wait_for_peers(&[(STATE, 1, 0)], Duration::from_millis(20))
            .unwrap_err()
            .to_string();
        assert!(
            err.contains("rover/state") && err.contains("does not open: IncompatibleTypes"),
            "{err}"
        );
    }
    cleanup_run(&prefix);
}

/// Opening a topic whose service holds another payload type fails with the service's name and
/// what usually causes it, and keeps iceoryx2's own error as the source.
#[test]
fn a_service_of_another_type_is_an_error_with_iceoryx2s_as_its_source() {
    let prefix = format!("rt_source_{}", std::process::id());
    {
        let a = Runtime::new(&prefix, "wrong").unwrap();
        let _out = a.output::<shm_types::Sensors>(&STATE).unwrap();
        let b = Runtime::new(&prefix, "reader").unwrap();
        let err = b.input::<State>(&STATE).unwrap_err();
        assert!(
            matches!(err, rover_runtime::RuntimeError::Service { .. }),
            "{err:?}"
        );
        let text = err.to_string();
        assert!(
            text.contains("rover/state") && text.contains("a payload type of another version"),
            "{text}"
        );
        let source = std::error::Error::source(&err).expect("the iceoryx2 error");
        assert!(source.to_string().contains("IncompatibleTypes"), "{source}");
        assert!(text.contains(&source.to_string()), "{text}");
    }
    cleanup_run(&prefix);
}

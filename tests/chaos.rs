//! Short seeded fault campaigns as part of the suite: every process but the simulator killed,
//! stopped for 2 s and killed with another, in lockstep and in real time, and slowed by a busy
//! machine in lockstep, with `rover chaos` checking the safety invariants of every run from its
//! trace. Loads run in lockstep only: a real-time run's verdict under a load depends on what else
//! the machine runs besides the suite (the real-time load campaigns are in docs/RELIABILITY.md).

mod common;

use std::sync::Mutex;

/// One campaign at a time: the load campaign's busy loops would load the other's runs.
static ONE_AT_A_TIME: Mutex<()> = Mutex::new(());

/// The campaign's directory; on drop it kills whatever of the campaign is left (by PID, from
/// the command lines naming the directory), then the directory goes, also when the test fails.
struct Campaign {
    dir: common::TempDir,
}

impl Campaign {
    /// A fresh directory `rover-<tag>-<random>` in the temp directory.
    fn new(tag: &str) -> Self {
        Self {
            dir: common::TempDir::new(tag),
        }
    }

    /// `rover chaos launch.toml ARGS` into this directory: its summary JSON once it succeeded.
    fn run(&self, args: &[&str]) -> serde_json::Value {
        let json = self.dir.join("chaos.json");
        let out = common::rover()
            .current_dir(env!("CARGO_MANIFEST_DIR"))
            .args(["chaos", "launch.toml"])
            .args(args)
            .arg("--out")
            .arg(self.dir.join("runs"))
            .arg("--summary-json")
            .arg(&json)
            .output()
            .unwrap();
        let text = String::from_utf8_lossy(&out.stdout);
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(out.status.success(), "{text}\n{err}");
        serde_json::from_str(&std::fs::read_to_string(&json).unwrap()).unwrap()
    }
}

impl Drop for Campaign {
    fn drop(&mut self) {
        for pid in rover_runtime::processes_naming(self.dir.path()) {
            // SAFETY: a process of this test's campaign (its command line names our directory).
            unsafe { libc::kill(pid as i32, libc::SIGKILL) };
        }
    }
}

#[test]
fn a_short_campaign_kills_and_stops_every_process_in_both_modes_without_a_violation() {
    let _one = ONE_AT_A_TIME.lock().unwrap_or_else(|e| e.into_inner());
    let c = Campaign::new("chaos");
    let s = c.run(&[
        "--runs",
        "2",
        "--faults",
        "36",
        "--seed",
        "1",
        "--stop-s",
        "2",
        "--kinds",
        "kill,stop,pair",
    ]);
    assert_eq!(s["violations"], serde_json::json!([]), "{s}");
    assert_eq!(s["faults"], 36);
    assert_eq!(s["runs"], 2);
    // Every fault restarts at least one process (a 2 s stop is past the hang timeout).
    assert!(s["restarts"].as_u64().unwrap() >= 36, "{s}");
    assert!(s["max_time_to_safe_periods"].as_u64().unwrap() <= 2);
    assert!(s["max_backward_m"].as_f64().unwrap() <= 0.005);
    // Restart time is reported (not bounded: it is the machine's load as much as the stack's).
    let restart_ms = s["max_restart_ms"].as_f64().unwrap();
    assert!(restart_ms > 0.0 && restart_ms.is_finite(), "{s}");
    assert_eq!(s["ticks_lost"], 0);
    for (run, mode) in [(0, "lockstep"), (1, "realtime")] {
        let r = &s["by_run"][run];
        assert_eq!(r["mode"], mode);
        assert_eq!(r["outcome"], "interrupted", "the injector ends each run");
        let faults: Vec<&str> = r["faults"]
            .as_array()
            .unwrap()
            .iter()
            .map(|f| f.as_str().unwrap())
            .collect();
        for p in rover_config::Process::ALL.iter().filter(|&&p| {
            !matches!(
                p,
                rover_config::Process::Simulator | rover_config::Process::Viewer
            )
        }) {
            assert!(
                faults.contains(&format!("kill {p}").as_str()),
                "{mode}: {faults:?}"
            );
            assert!(
                faults.contains(&format!("stop 2.00 s {p}").as_str()),
                "{mode}: {faults:?}"
            );
            assert!(
                faults
                    .iter()
                    .any(|f| f.starts_with("kill pair") && f.contains(p.name())),
                "{mode}: {faults:?}"
            );
        }
    }
}

#[test]
fn a_busy_machine_slows_every_process_in_lockstep_and_restarts_none() {
    let _one = ONE_AT_A_TIME.lock().unwrap_or_else(|e| e.into_inner());
    let c = Campaign::new("chaos-load");
    let s = c.run(&[
        "--runs", "1", "--faults", "6", "--seed", "2", "--mode", "lockstep", "--kinds", "load",
    ]);
    // Slowed, not hung: no restart (the `restart` invariant), nothing lost, every invariant.
    assert_eq!(s["violations"], serde_json::json!([]), "{s}");
    assert_eq!(s["restarts"], 0, "{s}");
    assert_eq!(s["ticks_lost"], 0);
    let faults: Vec<&str> = s["by_run"][0]["faults"]
        .as_array()
        .unwrap()
        .iter()
        .map(|f| f.as_str().unwrap())
        .collect();
    assert_eq!(faults.len(), 6);
    for p in [
        "sensor",
        "estimator",
        "optimiser",
        "controller",
        "motor-driver",
        "recorder",
    ] {
        assert!(
            faults
                .iter()
                .any(|f| f.starts_with("load") && f.ends_with(p)),
            "{faults:?}"
        );
    }
}

//! A short seeded fault campaign as part of the suite: every process but the simulator killed,
//! stopped for 2 s, killed with another and slowed by a busy machine, in lockstep and in real
//! time, with `rover chaos` checking the safety invariants of every run from its trace.

mod common;

use std::path::PathBuf;

/// The campaign's directory; on drop it kills whatever of the campaign is left (by PID, from
/// the command lines naming the directory) and removes it, also when the test fails.
struct Campaign {
    dir: PathBuf,
}

impl Drop for Campaign {
    fn drop(&mut self) {
        for pid in rover_runtime::processes_naming(&self.dir) {
            // SAFETY: a process of this test's campaign (its command line names our directory).
            unsafe { libc::kill(pid as i32, libc::SIGKILL) };
        }
        if !common::keep_after_failure(&self.dir) {
            let _ = std::fs::remove_dir_all(&self.dir);
        }
    }
}

#[test]
fn a_short_campaign_kills_and_stops_every_process_in_both_modes_without_a_violation() {
    let c = Campaign {
        dir: std::env::temp_dir().join(format!("rover-chaos-{}", std::process::id())),
    };
    let _ = std::fs::remove_dir_all(&c.dir);
    std::fs::create_dir_all(&c.dir).unwrap();
    let json = c.dir.join("chaos.json");
    let out = common::rover()
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .args([
            "chaos",
            "launch.toml",
            "--runs",
            "2",
            "--faults",
            "48",
            "--seed",
            "1",
        ])
        .args(["--stop-s", "2"])
        .arg("--out")
        .arg(c.dir.join("runs"))
        .arg("--summary-json")
        .arg(&json)
        .output()
        .unwrap();
    let text = String::from_utf8_lossy(&out.stdout);
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{text}\n{err}");
    let s: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&json).unwrap()).unwrap();
    assert_eq!(s["violations"], serde_json::json!([]), "{s}");
    assert_eq!(s["faults"], 48);
    assert_eq!(s["runs"], 2);
    // Every kill or stop restarts at least one process (a 2 s stop is past the hang timeout);
    // a load restarts none (the `restart` invariant).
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
            assert!(
                faults
                    .iter()
                    .any(|f| f.starts_with("load") && f.ends_with(p.name())),
                "{mode}: {faults:?}"
            );
        }
    }
}

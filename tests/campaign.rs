//! `rover campaign` end to end: a small design runs as whole stacks, writes runs.csv and
//! stats.json (recomputed by an independent script), resumes without re-running, reproduces a
//! deleted run bit for bit, and refuses to mix another design into its directory.

mod common;
#[path = "../recorder/tests/common/python.rs"]
#[allow(dead_code)] // Only `run_python` here.
mod python;

use std::path::{Path, PathBuf};
use std::time::Duration;

fn spec(dir: &Path) -> PathBuf {
    let profile = Path::new(env!("CARGO_MANIFEST_DIR")).join("terrains/step_ramp_profile.csv");
    let text = format!(
        r#"
[campaign]
modes = ["torque", "speed", "speed-kinematic"]
frictions = [0.7]
replicates = 2
distance_m = 0.4
[[campaign.terrain]]
kind = "type1"
seeds = [1]
[[campaign.terrain]]
kind = "profile"
file = "{}"
"#,
        profile.display()
    );
    let p = dir.join("small.toml");
    std::fs::write(&p, text).unwrap();
    p
}

#[test]
fn a_campaign_runs_every_combination_resumes_and_recomputes_the_same() {
    let dir = common::TempDir::new("test-campaign");
    let spec = spec(dir.path());
    let out = dir.join("out");
    let (s, o, e) = (
        spec.to_str().unwrap(),
        out.to_str().unwrap(),
        Duration::from_secs(180),
    );
    let (ok, stdout, stderr) = common::campaign::run(&[s, "--out", o, "--quiet"], e);
    assert!(ok, "{stdout}\n{stderr}");
    assert!(stdout.contains("12 runs (0 done, 12 to run)"), "{stdout}");
    assert!(stdout.contains("every run finished"), "{stdout}");

    let csv = std::fs::read_to_string(out.join("runs.csv")).unwrap();
    let mut lines = csv.lines();
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    for col in [
        "terrain",
        "seed",
        "friction",
        "mode",
        "replicate",
        "outcome",
        "total_slip_m",
        "slip_front_m",
        "slip_left_front_m",
        "slip_left_rear_m",
        "slip_right_front_m",
        "slip_right_rear_m",
        "slip_rear_m",
        "contact_slip_m",
        "distance_m",
        "final_x_m",
        "final_y_m",
        "final_z_m",
        "duration_s",
        "energy_j",
    ] {
        assert!(header.contains(&col), "runs.csv lacks {col}: {header:?}");
    }
    let rows: Vec<Vec<&str>> = lines.map(|l| l.split(',').collect()).collect();
    assert_eq!(rows.len(), 12);
    let col = |name: &str| header.iter().position(|h| *h == name).unwrap();
    for r in &rows {
        assert_eq!(r[col("outcome")], "finished", "{r:?}");
        let d: f64 = r[col("distance_m")].parse().unwrap();
        assert!((0.4..0.45).contains(&d), "{r:?}");
        let s: f64 = r[col("total_slip_m")].parse().unwrap();
        let c: f64 = r[col("contact_slip_m")].parse().unwrap();
        assert!(
            c <= s + 1e-12 && s >= 0.0,
            "contact slip is part of S: {r:?}"
        );
    }
    assert!(
        rows.iter()
            .any(|r| r[col("terrain")] == "step_ramp_profile.csv")
    );

    let stats: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("stats.json")).unwrap()).unwrap();
    for b in ["speed", "speed-kinematic"] {
        assert_eq!(stats["baselines"][b]["n_pairs"], 4, "{stats}");
    }
    // The independent recomputation of stats.json from runs.csv.
    let scripts = Path::new(env!("CARGO_MANIFEST_DIR")).join("scripts");
    let check = scripts.join("check_campaign_stats.py");
    if let Some(c) = python::run_python(&[check.as_os_str(), out.as_os_str()]) {
        assert!(
            c.status.success(),
            "{}{}",
            String::from_utf8_lossy(&c.stdout),
            String::from_utf8_lossy(&c.stderr)
        );
    }

    // One mode against every other (scripts/paired_against.py) agrees with stats.json when
    // that mode is torque: the same pairs, the same valid ones, the same median ratio.
    let against = scripts.join("paired_against.py");
    if let Some(c) = python::run_python(&[against.as_os_str(), out.as_os_str(), "torque".as_ref()])
    {
        let text = String::from_utf8_lossy(&c.stdout);
        assert!(
            c.status.success(),
            "{text}{}",
            String::from_utf8_lossy(&c.stderr)
        );
        for b in ["speed", "speed-kinematic"] {
            let row = text
                .lines()
                .skip_while(|l| !l.starts_with("| against |"))
                .find(|l| l.starts_with(&format!("| {b} |")))
                .unwrap_or_else(|| panic!("no row for {b}:\n{text}"));
            let cells: Vec<&str> = row.split('|').map(str::trim).collect();
            let st = &stats["baselines"][b];
            assert_eq!(cells[2], st["n_pairs"].to_string(), "{row}");
            assert_eq!(cells[3], st["valid_pairs"].to_string(), "{row}");
            let median = st["median_ratio"].as_f64().unwrap();
            assert_eq!(cells[4], format!("{median:.3}"), "{row}");
        }
    }

    // A re-run skips everything and writes the same table.
    let (ok, stdout, stderr) = common::campaign::run(&[s, "--out", o, "--quiet"], e);
    assert!(ok, "{stdout}\n{stderr}");
    assert!(stdout.contains("(12 done, 0 to run)"), "{stdout}");
    assert_eq!(std::fs::read_to_string(out.join("runs.csv")).unwrap(), csv);

    // A lost run runs again, and the same lockstep launch and seed give the same numbers.
    let runs: Vec<_> = std::fs::read_dir(out.join("runs"))
        .unwrap()
        .map(|e| e.unwrap().path())
        .collect();
    let victim = runs
        .iter()
        .find(|p| p.to_string_lossy().contains("speed-kinematic"))
        .unwrap();
    std::fs::remove_file(victim).unwrap();
    let (ok, stdout, stderr) = common::campaign::run(&[s, "--out", o, "--quiet"], e);
    assert!(ok, "{stdout}\n{stderr}");
    assert!(stdout.contains("(11 done, 1 to run)"), "{stdout}");
    assert_eq!(std::fs::read_to_string(out.join("runs.csv")).unwrap(), csv);

    // Another design is not mixed into these results.
    let (ok, stdout, stderr) =
        common::campaign::run(&[s, "--out", o, "--set", "controller.kp=2.0"], e);
    assert!(!ok, "{stdout}");
    assert!(stderr.contains("holds another campaign"), "{stderr}");
}

#[test]
fn a_bad_campaign_file_is_refused_naming_its_key() {
    let dir = common::TempDir::new("test-campaign-bad");
    let p = dir.join("bad.toml");
    std::fs::write(
        &p,
        "[campaign]\nmodes = [\"torque\", \"speed\"]\nfrictions = [0.7]\nreplicates = 1\n\
         distance_m = 1.0\n[[campaign.terrain]]\nkind = \"type3\"\n",
    )
    .unwrap();
    let (ok, _, stderr) = common::campaign::run(
        &[
            p.to_str().unwrap(),
            "--out",
            dir.join("o").to_str().unwrap(),
        ],
        Duration::from_secs(20),
    );
    assert!(!ok);
    assert!(stderr.contains("unknown kind `type3`"), "{stderr}");
    assert!(stderr.contains("bad.toml"), "{stderr}");
    assert!(!dir.join("o").join("runs.csv").exists());
}

#[test]
fn runs_that_do_not_finish_are_listed_and_named_in_their_warnings() {
    let dir = common::TempDir::new("test-campaign-unfinished");
    let p = dir.join("short.toml");
    std::fs::write(
        &p,
        "[campaign]\nmodes = [\"torque\", \"speed\"]\nfrictions = [0.7]\nreplicates = 1\n\
         distance_m = 2.0\nset = [\"stack.duration_s=1\"]\n[[campaign.terrain]]\n\
         kind = \"type1\"\nseeds = [1]\n",
    )
    .unwrap();
    let (ok, stdout, stderr) = common::campaign::run(
        &[
            p.to_str().unwrap(),
            "--out",
            dir.join("o").to_str().unwrap(),
            "--quiet",
        ],
        Duration::from_secs(60),
    );
    // The process logs the launcher keeps of a run that did not finish.
    for line in stderr.lines() {
        if let Some((_, kept)) = line.split_once("process logs kept in ") {
            let _ = std::fs::remove_dir_all(kept.trim());
        }
    }
    assert!(ok, "{stdout}\n{stderr}");
    let listing: Vec<&str> = stdout
        .lines()
        .skip_while(|l| !l.starts_with("2 of 2 runs did not finish:"))
        .skip(1)
        .take(3)
        .collect();
    assert_eq!(listing.len(), 3, "{stdout}");
    let header: Vec<&str> = listing[0].split_whitespace().collect();
    assert_eq!(
        header,
        [
            "terrain",
            "seed",
            "friction",
            "mode",
            "replicate",
            "outcome",
            "distance",
            "(m)"
        ],
        "{stdout}"
    );
    for (line, mode) in listing[1..].iter().zip(["torque", "speed"]) {
        let cells: Vec<&str> = line.split_whitespace().collect();
        assert_eq!(
            cells[..7],
            ["type1", "1", "0.7", mode, "1", "time", "limit"],
            "{stdout}"
        );
        // Right-aligned under its header.
        assert_eq!(line.len(), listing[0].len(), "{stdout}");
    }
    for id in ["type1-s1-mu0.7-r1-torque", "type1-s1-mu0.7-r1-speed"] {
        assert!(
            stderr
                .lines()
                .any(|l| l.contains(id) && l.contains("time_limit")),
            "no warning names {id}:\n{stderr}"
        );
    }
}

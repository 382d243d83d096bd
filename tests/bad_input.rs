//! A bad launch description stops `rover launch` before anything starts, with a message that names
//! the file and the key or line, and never a panic.

mod common;

use common::rover;

fn launch_with(text: &str, name: &str) -> (bool, String) {
    let dir = std::env::temp_dir().join(format!("rover-bad-{}-{name}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let file = dir.join("bad.toml");
    std::fs::write(&file, text).unwrap();
    let out = rover().arg("launch").arg(&file).output().unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr).to_string();
    let _ = std::fs::remove_dir_all(&dir);
    assert!(!stderr.contains("panicked"), "panic: {stderr}");
    (out.status.success(), stderr)
}

#[test]
fn syntax_error_names_file_and_line() {
    let (ok, err) = launch_with(
        "[stack]\ncontrol_hz = 100\nprefix = \"unterminated\n",
        "syntax",
    );
    assert!(!ok);
    assert!(err.contains("bad.toml") && err.contains("line 3"), "{err}");
}

#[test]
fn unknown_key_is_named() {
    let (ok, err) = launch_with("[controller]\nspeed = 0.1\n", "unknown");
    assert!(!ok);
    assert!(
        err.contains("bad.toml") && err.contains("speed") && err.contains("line 2"),
        "{err}"
    );
}

#[test]
fn negative_rate_is_named() {
    let (ok, err) = launch_with("[stack]\ncontrol_hz = -100.0\n", "negative");
    assert!(!ok);
    assert!(
        err.contains("bad.toml") && err.contains("stack.control_hz"),
        "{err}"
    );
}

#[test]
fn missing_launch_file_is_named() {
    let out = rover()
        .args(["launch", "/nonexistent/dir/launch.toml"])
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success());
    assert!(err.contains("/nonexistent/dir/launch.toml"), "{err}");
    assert!(!err.contains("panicked"), "{err}");
}

#[test]
fn missing_terrain_file_is_named() {
    let (ok, err) = launch_with(
        "[terrain]\nkind = \"profile\"\nfile = \"/nonexistent/profile.csv\"\n",
        "terrainfile",
    );
    assert!(!ok);
    assert!(
        err.contains("terrain.file") && err.contains("/nonexistent/profile.csv"),
        "{err}"
    );
}

#[test]
fn a_core_this_machine_lacks_is_named_before_anything_starts() {
    let missing = rover_runtime::allowed_cpus().last().copied().unwrap_or(0) + 1;
    let (ok, err) = launch_with(
        &format!(
            "[stack]\nprefix = \"badcpu{}\"\n[[process]]\nname = \"simulator\"\ncpus = [{missing}]\n",
            std::process::id()
        ),
        "cpus",
    );
    assert!(!ok);
    assert!(
        err.contains("process[0].cpus") && err.contains(&format!("core {missing}")),
        "{err}"
    );
}

#[test]
fn bad_override_is_named() {
    let out = rover()
        .args(["launch", "--set", "stack.control_hz=fast"])
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success());
    assert!(
        err.contains("stack.control_hz=fast") || err.contains("control_hz"),
        "{err}"
    );
    assert!(!err.contains("panicked"), "{err}");
}

fn solve_with(text: &str, name: &str) -> (bool, String) {
    let dir = std::env::temp_dir().join(format!("rover-badstate-{}-{name}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let file = dir.join("state.json");
    std::fs::write(&file, text).unwrap();
    let out = rover()
        .args(["solve", "--state"])
        .arg(&file)
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr).to_string();
    let _ = std::fs::remove_dir_all(&dir);
    assert!(!stderr.contains("panicked"), "panic: {stderr}");
    (out.status.success(), stderr)
}

#[test]
fn state_file_errors_name_the_field() {
    let good = r#""bogie_deg": [0, 0], "fork_deg": 0, "roll_deg": 0, "pitch_deg": 0"#;
    let (ok, err) = solve_with(
        r#"{"contact_angles_deg": [0, 0, 0, 0, 0, 0], "bogie_deg": [0, 0], "fork_deg": 0, "roll_deg": 0}"#,
        "missing",
    );
    assert!(!ok && err.contains("pitch_deg"), "{err}");
    let (ok, err) = solve_with(
        &format!(r#"{{"contact_angles_deg": [0, 0, 0, 0, 0], {good}}}"#),
        "short",
    );
    assert!(!ok && err.contains("contact_angles_deg"), "{err}");
    let (ok, err) = solve_with(
        &format!(r#"{{"contact_angles_deg": [0, 0, 0, 0, 0, 170], {good}}}"#),
        "range",
    );
    assert!(!ok && err.contains("contact_angles_deg"), "{err}");
    let (ok, err) = solve_with(
        &format!(r#"{{"contact_angles_deg": [0, 0, 0, 0, 0, 0], {good}, "extra": 1}}"#),
        "unknown",
    );
    assert!(!ok && err.contains("extra"), "{err}");
}

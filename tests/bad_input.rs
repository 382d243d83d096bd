//! A bad launch description stops `rover launch` before anything starts, with a message that names
//! the file and the key or line, and never a panic.

mod common;

use common::{TempDir, rover};

fn launch_with(text: &str, name: &str) -> (bool, String) {
    let dir = TempDir::new(&format!("bad-{name}"));
    let file = dir.join("bad.toml");
    std::fs::write(&file, text).unwrap();
    // A launch that did start would keep its run directory in the temp directory: in ours.
    let out = rover()
        .arg("launch")
        .arg(&file)
        .env("TMPDIR", dir.path())
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr).to_string();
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
    let dir = TempDir::new(&format!("badstate-{name}"));
    let file = dir.join("state.json");
    std::fs::write(&file, text).unwrap();
    let out = rover()
        .args(["solve", "--state"])
        .arg(&file)
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr).to_string();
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

/// As [`launch_with`], under this test's own prefix (so that a launch that does start disturbs
/// no other run) and killed if it runs past `limit`: (success, stderr).
fn launch_bounded(text: &str, name: &str, limit: std::time::Duration) -> (bool, String) {
    let prefix = format!("t{}_{name}", std::process::id());
    let dir = TempDir::new(&format!("bad-{name}"));
    let file = dir.join("bad.toml");
    std::fs::write(&file, text).unwrap();
    let mut child = rover()
        .arg("launch")
        .arg(&file)
        .arg("--quiet")
        .arg("--set")
        .arg(format!("stack.prefix={prefix}"))
        .arg("--set")
        .arg(format!(
            "recorder.path=\"{}\"",
            dir.join("trace.mcap").display()
        ))
        .env("TMPDIR", dir.path())
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    let start = std::time::Instant::now();
    while child.try_wait().unwrap().is_none() {
        if start.elapsed() > limit {
            let _ = child.kill();
        }
        std::thread::sleep(std::time::Duration::from_millis(20));
    }
    let out = child.wait_with_output().unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr).to_string();
    std::thread::sleep(std::time::Duration::from_millis(200));
    rover_runtime::cleanup_run(&prefix);
    assert!(!stderr.contains("panicked"), "panic: {stderr}");
    (out.status.success(), stderr)
}

/// Every iceoryx2 file on this machine: shared memory and iceoryx2's root directory, recursively.
fn iceoryx_files() -> std::collections::BTreeSet<std::path::PathBuf> {
    fn walk(dir: &std::path::Path, out: &mut std::collections::BTreeSet<std::path::PathBuf>) {
        let Ok(entries) = std::fs::read_dir(dir) else {
            return;
        };
        for e in entries.flatten() {
            if e.file_type().is_ok_and(|t| t.is_dir()) {
                walk(&e.path(), out);
            } else {
                out.insert(e.path());
            }
        }
    }
    let mut out = std::collections::BTreeSet::new();
    walk(std::path::Path::new("/dev/shm"), &mut out);
    walk(std::path::Path::new("/tmp/iceoryx2"), &mut out);
    out
}

/// Whether a file belongs to iceoryx2's default namespace (its own prefix `iox2_` followed
/// directly by a hash, a port or node id, or `node.`), not to a run's `iox2_<prefix>.`.
fn in_default_namespace(path: &std::path::Path) -> bool {
    let name = path.file_name().unwrap_or_default().to_string_lossy();
    let Some(rest) = name.strip_prefix("iox2_") else {
        return false;
    };
    let token = rest.split(['_', '.']).next().unwrap_or("");
    token == "node" || (token.len() >= 20 && token.chars().all(|c| c.is_ascii_hexdigit()))
}

/// New files of the default namespace since `before`.
fn default_namespace_leaks(
    before: &std::collections::BTreeSet<std::path::PathBuf>,
) -> Vec<std::path::PathBuf> {
    iceoryx_files()
        .into_iter()
        .filter(|f| !before.contains(f) && in_default_namespace(f))
        .collect()
}

/// A prefix of this test process of exactly `len` characters.
fn prefix_of(tag: &str, len: usize) -> String {
    let mut p = format!("t{}_{tag}_", std::process::id());
    while p.len() < len {
        p.push('x');
    }
    p
}

#[test]
fn the_longest_prefix_runs_a_whole_launch_and_leaves_nothing_behind() {
    let before = iceoryx_files();
    let mut run = common::Run::new("longprefix");
    run.prefix = prefix_of("long", rover_config::MAX_PREFIX_LEN);
    let (ok, out, err) = run.run(&["stack.distance_m=0.05"], common::LIMIT);
    assert!(ok, "launch failed\nstdout:\n{out}\nstderr:\n{err}");
    assert!(!err.contains("panicked"), "{err}");
    let trace = recorder::read_trace(&run.mcap()).unwrap();
    assert!(!trace.messages("sim/truth").is_empty());
    // Nothing of the run is left (its own files, its lock) and nothing leaked into iceoryx2's
    // default namespace.
    let left: Vec<_> = iceoryx_files()
        .into_iter()
        .filter(|f| f.to_string_lossy().contains(&run.prefix))
        .collect();
    assert!(left.is_empty(), "left behind: {left:?}");
    let leaks = default_namespace_leaks(&before);
    assert!(
        leaks.is_empty(),
        "files in the default namespace: {leaks:?}"
    );
}

#[test]
fn a_prefix_one_character_too_long_is_rejected_before_anything_starts() {
    let before = iceoryx_files();
    for len in [rover_config::MAX_PREFIX_LEN + 1, 300] {
        let prefix = prefix_of("over", len);
        let (ok, err) = launch_with(
            &format!("[stack]\nprefix = \"{prefix}\"\n"),
            &format!("prefix{len}"),
        );
        assert!(!ok);
        assert!(
            err.contains("bad.toml")
                && err.contains("stack.prefix")
                && err.contains(&format!("at most {}", rover_config::MAX_PREFIX_LEN)),
            "{err}"
        );
        assert!(rover_runtime::run_files(&prefix).is_empty());
    }
    let leaks = default_namespace_leaks(&before);
    assert!(
        leaks.is_empty(),
        "files in the default namespace: {leaks:?}"
    );
}

#[test]
fn absurd_physical_values_are_named_before_anything_starts() {
    for (text, key) in [
        ("[rover]\ntorque_max_nm = 1e300\n", "rover.torque_max_nm"),
        ("[rover]\nwheel_mass_kg = 1e12\n", "rover.wheel_mass_kg"),
        ("[sensors]\naccel_lsb = 1e300\n", "sensors.accel_lsb"),
        (
            "[controller]\nslew_nm_per_s = 1e300\n",
            "controller.slew_nm_per_s",
        ),
    ] {
        let (ok, err) = launch_bounded(text, "absurd", std::time::Duration::from_secs(60));
        assert!(!ok, "{text}");
        assert!(
            err.contains("bad.toml") && err.contains(key),
            "{text}: {err}"
        );
    }
}

#[test]
fn an_absurd_terrain_height_is_named_by_file_and_line_before_anything_starts() {
    let dir = TempDir::new("badterrain");
    let csv = dir.join("tall.csv");
    std::fs::write(&csv, "x,z\n-2,0\n1,0\n2,1e30\n8,0\n").unwrap();
    let (ok, err) = launch_bounded(
        &format!(
            "[terrain]\nkind = \"profile\"\nfile = \"{}\"\n",
            csv.display()
        ),
        "terrain_height",
        std::time::Duration::from_secs(60),
    );
    assert!(!ok);
    assert!(
        err.contains(&format!("{}:4", csv.display())) && err.contains("[-100, 100] m"),
        "{err}"
    );
}

/// A trace of `ticks` ticks of every topic (synthetic samples), in chunks of 1 KiB.
fn synthetic_trace(path: &std::path::Path, ticks: u64) {
    use recorder::samples;
    let _ = std::fs::remove_file(path);
    let mut rec = recorder::McapRecorder::create(path, rover_config::Compression::Zstd, 1).unwrap();
    let hw = rec
        .add_topic::<shm_types::HwSensors>("rover/hw/sensors")
        .unwrap();
    let se = rec
        .add_topic::<shm_types::Sensors>("rover/sensors")
        .unwrap();
    let st = rec.add_topic::<shm_types::State>("rover/state").unwrap();
    let to = rec
        .add_topic::<shm_types::Torques>("rover/torques")
        .unwrap();
    let wc = rec
        .add_topic::<shm_types::WheelCmd>("rover/wheel_cmd")
        .unwrap();
    let hm = rec
        .add_topic::<shm_types::HwMotors>("rover/hw/motors")
        .unwrap();
    let tr = rec.add_topic::<shm_types::SimTruth>("sim/truth").unwrap();
    for k in 0..ticks {
        let t = 1_000_000 + k * 10_000_000;
        let s = k as u32;
        rec.write(hw, t, t, s, &samples::hw_sensors(k)).unwrap();
        rec.write(se, t + 1, t, s, &samples::sensors(k)).unwrap();
        rec.write(st, t + 2, t, s, &samples::state(k)).unwrap();
        rec.write(to, t + 3, t, s, &samples::torques(k)).unwrap();
        rec.write(wc, t + 4, t, s, &samples::wheel_cmd(k)).unwrap();
        rec.write(hm, t + 5, t, s, &samples::hw_motors(k)).unwrap();
        rec.write(tr, t + 6, t, s, &samples::sim_truth(k)).unwrap();
    }
    rec.finish().unwrap();
}

/// `rover report FILE`: (exit code, stdout, stderr).
fn report(file: &std::path::Path) -> (Option<i32>, String, String) {
    let out = rover().arg("report").arg(file).output().unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr).to_string();
    assert!(!stderr.contains("panicked"), "panic: {stderr}");
    (
        out.status.code(),
        String::from_utf8_lossy(&out.stdout).into(),
        stderr,
    )
}

/// Human text without Rust debug formatting (`Some(3)`, `None`, `{"Optimal": 4}`).
fn assert_no_debug_formatting(text: &str) {
    for bad in ["Some(", "None", "{\"", "\":"] {
        assert!(!text.contains(bad), "`{bad}` in:\n{text}");
    }
}

#[test]
fn report_of_a_file_it_cannot_use_names_the_file_and_fails() {
    let dir = TempDir::new("badtrace");
    let empty = dir.join("empty.mcap");
    std::fs::write(&empty, "").unwrap();
    let text = dir.join("text.mcap");
    std::fs::write(&text, "time,value\n0,1\n").unwrap();
    let missing = dir.join("missing.mcap");
    let unreadable = dir.join("a-directory.mcap");
    std::fs::create_dir_all(&unreadable).unwrap();
    for (file, what) in [
        (&empty, "empty"),
        (&text, "not an MCAP file"),
        (&missing, "No such file"),
        (&unreadable, "it is a directory, not a regular file"),
    ] {
        let (code, out, err) = report(file);
        assert_eq!(code, Some(1), "{}: {out}{err}", file.display());
        assert!(
            err.contains(&file.display().to_string()) && err.contains(what),
            "{err}"
        );
        // The cause is stated once, not repeated by the error chain.
        assert_eq!(
            err.matches("os error").count(),
            usize::from(file == &missing),
            "{err}"
        );
    }
}

#[test]
fn report_of_a_damaged_trace_reports_what_it_reads_and_says_so() {
    let dir = TempDir::new("damaged");
    let whole = dir.join("whole.mcap");
    synthetic_trace(&whole, 300);
    let (code, out, err) = report(&whole);
    assert_eq!(code, Some(0), "{out}{err}");
    assert!(out.contains(": complete"), "{out}");
    assert!(out.contains("ticks 0..299"), "{out}");
    assert_no_debug_formatting(&out);

    let bytes = std::fs::read(&whole).unwrap();
    let cut = dir.join("cut.mcap");
    std::fs::write(&cut, &bytes[..bytes.len() / 2]).unwrap();
    let (code, out, err) = report(&cut);
    assert_eq!(code, Some(2), "{out}{err}");
    assert!(out.contains(": damaged: "), "{out}");
    assert!(err.contains("damaged") && err.contains("cut.mcap"), "{err}");
    assert!(out.contains("ticks 0.."), "{out}");
    assert!(out.contains("optimiser status per tick:"), "{out}");
    assert_no_debug_formatting(&out);
}

/// Runs `cmd` with its stdout a pipe that is full but for one byte: the reader reads one byte
/// and closes its end, so every write of the command meets a closed pipe, however fast it is.
/// Returns (success, stderr).
fn with_closed_stdout(cmd: &mut std::process::Command) -> (bool, String) {
    use std::io::{Read, Write};
    use std::os::fd::FromRawFd;
    let mut fds = [0; 2];
    // SAFETY: `fds` has room for the two descriptors pipe2 writes.
    assert_eq!(unsafe { libc::pipe2(fds.as_mut_ptr(), libc::O_CLOEXEC) }, 0);
    // SAFETY: both descriptors are fresh and owned by these files from here on.
    let (mut reader, mut writer) = unsafe {
        (
            std::fs::File::from_raw_fd(fds[0]),
            std::fs::File::from_raw_fd(fds[1]),
        )
    };
    // SAFETY: fcntl on a descriptor this function owns.
    let capacity = unsafe {
        libc::fcntl(fds[1], libc::F_SETPIPE_SZ, 4096);
        libc::fcntl(fds[1], libc::F_GETPIPE_SZ)
    };
    assert!(capacity > 1);
    writer
        .write_all(&vec![b'.'; capacity as usize - 1])
        .unwrap();
    let child = cmd
        .stdout(std::process::Stdio::from(writer))
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    let mut byte = [0u8; 1];
    reader.read_exact(&mut byte).unwrap();
    drop(reader);
    let out = child.wait_with_output().unwrap();
    (
        out.status.success(),
        String::from_utf8_lossy(&out.stderr).into(),
    )
}

#[test]
fn commands_survive_a_closed_stdout() {
    let dir = TempDir::new("closed");
    let trace = dir.join("trace.mcap");
    synthetic_trace(&trace, 50);
    let state = dir.join("state.json");
    std::fs::write(
        &state,
        r#"{"contact_angles_deg": [5, 0, 0, 0, 0, -5], "bogie_deg": [0, 0], "fork_deg": 0, "roll_deg": 0, "pitch_deg": 0}"#,
    )
    .unwrap();
    let runs: [&[&str]; 5] = [
        &["report", trace.to_str().unwrap()],
        &["solve", "--state", state.to_str().unwrap()],
        &["solve", "--json", "--state", state.to_str().unwrap()],
        &["sweep", "--states", "20", "--no-check"],
        &["report", "--help"],
    ];
    for args in runs {
        let mut cmd = rover();
        cmd.args(args).current_dir(env!("CARGO_MANIFEST_DIR"));
        let (ok, err) = with_closed_stdout(&mut cmd);
        assert!(ok && !err.contains("panicked"), "rover {args:?}:\n{err}");
    }
}

#[test]
fn a_trace_path_that_is_a_directory_is_refused_at_once() {
    let dir = TempDir::new("bad-tracedir");
    let start = std::time::Instant::now();
    let out = rover()
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .args(["launch", "launch.toml", "--quiet"])
        .arg("--set")
        .arg(format!("recorder.path=\"{}\"", dir.path().display()))
        .arg("--set")
        .arg(format!("stack.prefix=tracedir{}", std::process::id()))
        .env("TMPDIR", dir.path())
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success());
    assert!(
        err.contains("recorder.path") && err.contains("is a directory"),
        "{err}"
    );
    // Before anything started: not the 20 s start-up timeout of a recorder that cannot open it.
    assert!(
        start.elapsed() < std::time::Duration::from_secs(10),
        "{:?}",
        start.elapsed()
    );
}

#[test]
fn of_two_launches_with_one_prefix_started_together_exactly_one_runs() {
    let mut a = common::Run::new("twin");
    let b = common::Run::new("twin_b");
    // Both on the first run's prefix, each with its own directory and trace.
    let prefix = format!("stack.prefix={}", a.prefix);
    let sets = [prefix.as_str(), "stack.distance_m=0.2"];
    let mut cb = b.command(&sets);
    a.spawn(&sets);
    let second = cb.spawn().expect("second launch");
    let (ok_a, _, err_a) = a.wait(common::LIMIT);
    let out_b = second.wait_with_output().unwrap();
    let err_b = String::from_utf8_lossy(&out_b.stderr);
    let ran = [ok_a, out_b.status.success()];
    assert_eq!(
        ran.iter().filter(|r| **r).count(),
        1,
        "both or neither ran:\n{err_a}\n{err_b}"
    );
    let loser = if ok_a { err_b.to_string() } else { err_a };
    assert!(
        loser.contains(&a.prefix) && loser.contains("another run"),
        "{loser}"
    );
    common::assert_clean(&a);
    let lock = std::path::Path::new("/tmp/iceoryx2").join(format!("rover-run-{}.lock", a.prefix));
    assert!(!lock.exists(), "the lock file was left behind");
    drop(b);
}

#[test]
fn a_terrain_that_does_not_cover_the_start_footprint_is_refused_before_anything_starts() {
    // The rover's rear wheel sits at x = −0.3 m: a profile from x = 0 leaves it over nothing.
    let dir = TempDir::new("bad-footprint");
    let file = dir.join("from_zero.csv");
    std::fs::write(&file, "x,z\n0,0\n3,0\n").unwrap();
    let out = rover()
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .args([
            "launch",
            "launch.toml",
            "--quiet",
            "--set",
            "terrain.kind=profile",
        ])
        .arg("--set")
        .arg(format!("terrain.file=\"{}\"", file.display()))
        .arg("--set")
        .arg(format!("stack.prefix=footprint{}", std::process::id()))
        .env("TMPDIR", dir.path())
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success());
    for part in ["from_zero.csv", "x [0.000, 3.000]", "sim.start_xy_m"] {
        assert!(err.contains(part), "{part:?} missing: {err}");
    }
    assert!(!err.contains("launched"), "processes were started: {err}");
}

/// `rover ARGS` in the workspace, with its temp directory in `dir`: (success, stderr).
fn rover_in(dir: &TempDir, args: &[&str]) -> (bool, String) {
    let out = rover()
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .args(args)
        .env("TMPDIR", dir.path())
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr).to_string();
    assert!(!stderr.contains("panicked"), "panic: {stderr}");
    (out.status.success(), stderr)
}

#[test]
fn terrain_output_paths_are_refused_before_anything_is_written() {
    let dir = TempDir::new("bad-terrain-out");
    let p = |name: &str| dir.join(name).display().to_string();
    let type1 = ["terrain", "--set", "terrain.kind=type1"];
    for (option, name, what) in [
        ("--preview", "no/such/t.png", "does not exist"),
        ("--preview", "t.jpg", "`.jpg` is not `.png`"),
        ("--preview", "t", "must end in `.png`"),
        ("--export", "no/such/t.csv", "does not exist"),
        ("--export", "t.txt", "`.txt` is not `.csv`"),
    ] {
        let (ok, err) = rover_in(&dir, &[&type1[..], &[option, &p(name)]].concat());
        assert!(!ok, "{option} {name} was accepted");
        assert!(
            err.contains(&format!("{option} {}", p(name))) && err.contains(what),
            "{option} {name}: {err}"
        );
    }
    // A good preview with a bad export writes neither, and nothing was created.
    let (ok, err) = rover_in(
        &dir,
        &[
            &type1[..],
            &["--preview", &p("ok.png"), "--export", &p("t.jpg")],
        ]
        .concat(),
    );
    assert!(!ok && err.contains("`.jpg` is not `.csv`"), "{err}");
    let left: Vec<_> = std::fs::read_dir(dir.path())
        .unwrap()
        .map(|e| e.unwrap().file_name())
        .collect();
    assert!(left.is_empty(), "written: {left:?}");
    // The right names are written as before.
    let (ok, err) = rover_in(
        &dir,
        &[
            &type1[..],
            &["--preview", &p("ok.png"), "--export", &p("ok.csv")],
        ]
        .concat(),
    );
    assert!(ok, "{err}");
    assert!(
        std::fs::read(dir.join("ok.png"))
            .unwrap()
            .starts_with(b"\x89PNG")
    );
    assert!(dir.join("ok.csv").is_file());
}

#[test]
fn a_file_error_states_the_os_error_once() {
    let dir = TempDir::new("bad-os-error");
    for args in [
        &["launch", "/no/such.toml"][..],
        &["solve", "--state", "/no/such.json"],
    ] {
        let (ok, err) = rover_in(&dir, args);
        assert!(!ok, "{args:?}");
        assert!(err.contains(args[args.len() - 1]), "{args:?}: {err}");
        assert_eq!(err.matches("No such file").count(), 1, "{args:?}: {err}");
    }
}

#[test]
fn a_bad_override_is_named_alone_and_the_launch_file_is_not_blamed() {
    let dir = TempDir::new("bad-override-alone");
    let prefix = format!("stack.prefix=badset{}", std::process::id());
    for (bad, says) in [
        ("stack.sed=1", "--set stack.sed=1: unknown key `stack.sed`"),
        (
            "stack.control_hz=fast",
            "--set stack.control_hz=fast: invalid type",
        ),
        (
            "stack.control_hz=-5",
            "--set stack.control_hz=-5: key `stack.control_hz`: -5 is outside",
        ),
    ] {
        let (ok, err) = rover_in(
            &dir,
            &[
                "launch",
                "launch.toml",
                "--set",
                &prefix,
                "--set",
                bad,
                "--set",
                "stack.seed=3",
            ],
        );
        assert!(!ok, "{bad}");
        assert!(err.contains(says), "{bad}: {err}");
        for innocent in ["launch.toml", "stack.seed=3", "stack.prefix"] {
            assert!(!err.contains(innocent), "{bad}: `{innocent}` named: {err}");
        }
    }
}

//! Edges of the launcher: its run directory is private and fresh, it reads only regular files,
//! one run writes a trace path at a time, a trace may not replace an input, and a recorder that
//! dies at the end of a run makes the exit status and the summary say the trace lacks its tail.

mod common;

use common::{LIMIT, Run, TempDir, pid_of, rover, signal, wait_for_tick};
use std::os::unix::fs::PermissionsExt;
use std::process::{Command, Output, Stdio};
use std::time::{Duration, Instant};

/// Runs `cmd` to its end within 30 s (a blocking read would hang it), killing it otherwise.
fn run_bounded(mut cmd: Command) -> Output {
    let mut child = cmd
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("spawn rover");
    let start = Instant::now();
    while child.try_wait().unwrap().is_none() {
        if start.elapsed() > Duration::from_secs(30) {
            let _ = child.kill();
            let out = child.wait_with_output().unwrap();
            panic!(
                "rover did not end: it blocks on its input\n{}",
                String::from_utf8_lossy(&out.stderr)
            );
        }
        std::thread::sleep(Duration::from_millis(20));
    }
    child.wait_with_output().unwrap()
}

fn mkfifo(path: &std::path::Path) {
    let c = std::ffi::CString::new(path.to_str().unwrap()).unwrap();
    // SAFETY: `c` is a valid NUL-terminated path for the whole call.
    assert_eq!(unsafe { libc::mkfifo(c.as_ptr(), 0o600) }, 0);
}

/// The directories under `dir` whose names start with `rover-<prefix>-`.
fn run_dirs(dir: &std::path::Path, prefix: &str) -> Vec<std::path::PathBuf> {
    let start = format!("rover-{prefix}-");
    let mut v: Vec<_> = std::fs::read_dir(dir)
        .unwrap()
        .flatten()
        .filter(|e| e.file_name().to_string_lossy().starts_with(&start))
        .map(|e| e.path())
        .collect();
    v.sort();
    v
}

#[test]
fn the_default_run_directory_is_fresh_and_private_and_a_planted_one_is_never_used() {
    let tmp = TempDir::new(&format!("edges-rundir-{}", std::process::id()));
    let prefix = format!("t{}_rundir", std::process::id());
    // What an attacker could plant at a predictable name: a symlink to a directory of theirs.
    let victim = tmp.join("victim");
    std::fs::create_dir(&victim).unwrap();
    let planted = tmp.join(format!("rover-{prefix}-{}", std::process::id()));
    std::os::unix::fs::symlink(&victim, &planted).unwrap();
    let launch = |sets: &[&str]| {
        let mut c = rover();
        c.current_dir(env!("CARGO_MANIFEST_DIR"))
            .env("TMPDIR", tmp.path())
            .args(["launch", "launch.toml", "--quiet"])
            .arg("--set")
            .arg(format!("stack.prefix={prefix}"))
            .arg("--set")
            .arg(format!(
                "recorder.path=\"{}\"",
                tmp.join("t.mcap").display()
            ));
        for s in sets {
            c.arg("--set").arg(s);
        }
        run_bounded(c)
    };
    // A run that does not finish keeps its directory, with the logs.
    let out = launch(&["stack.distance_m=5", "stack.duration_s=0.3"]);
    assert_eq!(out.status.code(), Some(1));
    let dirs: Vec<_> = run_dirs(tmp.path(), &prefix)
        .into_iter()
        .filter(|d| *d != planted)
        .collect();
    assert_eq!(dirs.len(), 1, "{dirs:?}");
    let meta = std::fs::symlink_metadata(&dirs[0]).unwrap();
    assert!(
        meta.is_dir(),
        "{} is not a real directory",
        dirs[0].display()
    );
    assert_eq!(meta.permissions().mode() & 0o777, 0o700);
    assert!(dirs[0].join("launch.resolved.toml").is_file());
    assert!(dirs[0].join("simulator.log").is_file());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains(&format!("process logs kept in {}", dirs[0].display())),
        "{err}"
    );
    std::fs::remove_dir_all(&dirs[0]).unwrap();
    assert_eq!(std::fs::read_dir(&victim).unwrap().count(), 0);
    // A finished run leaves nothing behind.
    let out = launch(&["stack.distance_m=0.1"]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert_eq!(run_dirs(tmp.path(), &prefix), vec![planted.clone()]);
    assert_eq!(std::fs::read_dir(&victim).unwrap().count(), 0);
}

#[test]
fn a_fifo_or_a_device_as_input_is_refused_at_once() {
    let tmp = TempDir::new(&format!("edges-fifo-{}", std::process::id()));
    let fifo = tmp.join("launch.toml");
    mkfifo(&fifo);
    for (args, what) in [
        (
            vec!["launch".into(), fifo.display().to_string()],
            "launch file",
        ),
        (vec!["launch".into(), "/dev/zero".into()], "launch file"),
        (
            vec!["report".into(), fifo.display().to_string()],
            "MCAP file",
        ),
    ] {
        let mut c = rover();
        c.args(&args);
        let out = run_bounded(c);
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(1), "{args:?}: {err}");
        assert!(
            err.contains(what) && err.contains("not a regular file"),
            "{args:?}: {err}"
        );
    }
}

#[test]
fn of_two_runs_on_one_trace_path_the_second_is_refused_naming_the_first() {
    let mut first = Run::new("edges_trace_a");
    first.spawn(&[
        "stack.mode=\"realtime\"",
        "stack.distance_m=0",
        "stack.duration_s=2",
    ]);
    let start = Instant::now();
    wait_for_tick(&first, 20, start);
    let second = Run::new("edges_trace_b");
    let mut c = second.command(&[]);
    c.arg("--set")
        .arg(format!("recorder.path=\"{}\"", first.mcap().display()));
    let out = run_bounded(c);
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(1), "{err}");
    assert!(
        err.contains(&format!(
            "is being written by the run of stack.prefix = \"{}\"",
            first.prefix
        )),
        "{err}"
    );
    let (ok, out, err) = first.wait(LIMIT);
    assert!(ok, "{out}\n{err}");
    let t = recorder::read_trace(&first.mcap()).unwrap();
    assert!(
        t.complete && t.damage.is_none(),
        "the trace reads to its end"
    );
    let runs = t.metadata.iter().filter(|m| m.name == "rover.run").count();
    assert_eq!(runs, 1, "one run's metadata in the trace");
    // One run's samples: the simulator's topics (one sample a tick, in either mode) hold no tick
    // twice, and the recorder dropped nothing. (A tick missing is not asserted: in real time on
    // a busy machine a starved producer misses one.)
    for topic in [shm_types::SIM_TRUTH, shm_types::HW_SENSORS] {
        let r = t.check_ticks(topic.name);
        assert!(r.duplicates.is_empty(), "{}: {r:?}", topic.name);
    }
    assert_eq!(first.summary()["recorder_dropped"], serde_json::json!({}));
    common::assert_clean(&first);
}

/// Runs `rover <args> <launch> --set stack.prefix=… --set recorder.path="<trace>"` on a copy of
/// the shipped launch file written to `launch`, and checks that the run is refused because the
/// trace would replace that file, and that the file is kept.
fn refused_as_input(args: &[&str], launch: &std::path::Path, trace: &std::path::Path, tag: &str) {
    let text =
        std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/launch.toml")).unwrap();
    std::fs::write(launch, &text).unwrap();
    let mut c = rover();
    c.args(args)
        .arg(launch)
        .arg("--set")
        .arg(format!("stack.prefix=t{}_{tag}", std::process::id()))
        .arg("--set")
        .arg(format!("recorder.path=\"{}\"", trace.display()));
    let out = run_bounded(c);
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(1), "{err}");
    assert!(err.contains("which this run reads"), "{err}");
    assert_eq!(std::fs::read_to_string(launch).unwrap(), text);
}

#[test]
fn a_trace_path_naming_the_launch_file_is_refused_and_the_file_kept() {
    let tmp = TempDir::new(&format!("edges-input-{}", std::process::id()));
    let launch = tmp.join("mine.toml");
    refused_as_input(&["launch"], &launch, &launch, "input");
}

/// `rover compare` names each mode's trace after `recorder.path`: a launch file of that name is
/// refused as `rover launch` refuses it, and kept.
#[test]
fn a_compare_trace_naming_its_launch_file_is_refused_and_the_file_kept() {
    let tmp = TempDir::new(&format!("edges-cmpinput-{}", std::process::id()));
    let launch = tmp.join("mine-torque.mcap");
    let trace = tmp.join("mine.mcap");
    refused_as_input(
        &["compare", "--modes", "torque"],
        &launch,
        &trace,
        "cmpinput",
    );
}

#[test]
fn a_recorder_killed_at_the_end_of_a_run_makes_the_exit_status_say_the_tail_is_lost() {
    let mut run = Run::new("edges_rec_end");
    run.spawn(&[
        "stack.mode=\"realtime\"",
        "stack.distance_m=0",
        "stack.duration_s=2",
    ]);
    let start = Instant::now();
    let rec = pid_of(&run, "recorder", start);
    // 50 ms before the end: the successor, if any, starts too late to record the tail.
    wait_for_tick(&run, 195, start);
    signal(rec, libc::SIGKILL);
    let (code, out, err) = run.wait_code(LIMIT);
    let s = run.summary();
    assert_eq!(s["outcome"], "finished", "{out}\n{err}");
    assert_eq!(code, Some(3), "{err}");
    assert!(
        err.contains("run finished, but its trace is incomplete: "),
        "{err}"
    );
    let lost = s["trace_gaps"]["sim/truth"].as_u64().unwrap_or(0);
    assert!(lost > 0, "{s}");
    let events = s["events"].as_array().unwrap();
    assert!(
        events.iter().any(|e| e["process"] == "recorder"),
        "the recorder's death is not in the summary: {s}"
    );
    // The trace still reads to its end.
    let t = recorder::read_trace(&run.mcap()).unwrap();
    assert!(t.damage.is_none(), "{:?}", t.damage);
    common::assert_clean(&run);
}

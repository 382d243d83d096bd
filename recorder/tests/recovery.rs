//! Recordings whose writer did not finish: truncated files, an abandoned writer, a killed
//! process. Every chunk closed before the end must read back whole.

mod common;

use std::io::{BufRead, BufReader, Write};
use std::process::{Command, Stdio};

use common::temp_path;
use recorder::{McapRecorder, read_trace, read_trace_bytes, samples};
use rover_config::Compression;
use serde_json::Value;
use shm_types::{SENSORS, SIM_TRUTH, STATE, Sensors, SimTruth, State};

/// Writes `ticks` ticks of three topics, flushing every `every` ticks. Returns, for each flush,
/// the file length after it and the messages written before it.
fn write_with_flushes(rec: &mut McapRecorder, ticks: u64, every: u64) -> Vec<(u64, usize)> {
    let truth = rec.add_topic::<SimTruth>(SIM_TRUTH.name).unwrap();
    let sensors = rec.add_topic::<Sensors>(SENSORS.name).unwrap();
    let state = rec.add_topic::<State>(STATE.name).unwrap();
    let mut flushes = Vec::new();
    for tick in 0..ticks {
        let seq = tick as u32;
        rec.write(truth, tick, tick, seq, &samples::sim_truth(tick))
            .unwrap();
        rec.write(sensors, tick, tick, seq, &samples::sensors(tick))
            .unwrap();
        rec.write(state, tick, tick, seq, &samples::state(tick))
            .unwrap();
        if (tick + 1) % every == 0 {
            rec.flush().unwrap();
            let len = std::fs::metadata(rec.path()).unwrap().len();
            flushes.push((len, rec.messages() as usize));
        }
    }
    flushes
}

/// Every message of a trace in file order, as (topic, value).
fn all_messages(trace: &recorder::Trace) -> Vec<(String, u64, Value)> {
    let mut v: Vec<_> = trace
        .topics
        .iter()
        .flat_map(|(topic, t)| {
            t.messages
                .iter()
                .map(move |m| (topic.clone(), m.sequence as u64, m.value.clone()))
        })
        .collect();
    v.sort_by(|a, b| (a.1, &a.0).cmp(&(b.1, &b.0)));
    v
}

#[test]
fn a_file_cut_anywhere_keeps_every_chunk_before_the_cut() {
    for compression in [Compression::Zstd, Compression::Lz4, Compression::None] {
        let path = temp_path("truncated", &format!("{compression:?}.mcap"));
        let mut rec = McapRecorder::create(&path, compression, 1024).unwrap();
        let flushes = write_with_flushes(&mut rec, 60, 7);
        rec.finish().unwrap();
        let bytes = std::fs::read(&path).unwrap();
        let full = read_trace_bytes(&bytes).unwrap();
        assert!(full.complete);
        let full_messages = all_messages(&full);
        assert_eq!(full_messages.len(), 180);

        // Every byte near a chunk boundary, and a stride through the rest.
        let stride = (bytes.len() / 150).max(1);
        let mut cuts: Vec<u64> = (0..bytes.len() as u64).step_by(stride).collect();
        for &(len, _) in &flushes {
            cuts.extend(len.saturating_sub(16)..(len + 16).min(bytes.len() as u64));
        }
        cuts.extend(0..64);
        cuts.push(bytes.len() as u64 - 1);
        for cut in cuts {
            let trace = read_trace_bytes(&bytes[..cut as usize])
                .unwrap_or_else(|e| panic!("{compression:?} cut at {cut}: {e}"));
            let expected = flushes
                .iter()
                .filter(|&&(len, _)| len <= cut)
                .map(|&(_, n)| n)
                .max()
                .unwrap_or(0);
            let got = all_messages(&trace);
            assert!(
                got.len() >= expected,
                "{compression:?} cut at {cut}: {} messages, {expected} flushed before",
                got.len()
            );
            assert_eq!(
                got[..],
                full_messages[..got.len()],
                "{compression:?} cut at {cut}"
            );
            assert!(!trace.complete);
            assert!(trace.damage.is_some(), "{compression:?} cut at {cut}");
            for topic in [SIM_TRUTH.name, SENSORS.name, STATE.name] {
                assert_eq!(trace.check_ticks(topic).gaps, vec![], "cut at {cut}");
            }
        }
    }
}

#[test]
fn an_abandoned_writer_leaves_every_flushed_message_readable() {
    let path = temp_path("abandoned", "run.mcap");
    let mut rec = McapRecorder::create(&path, Compression::Zstd, 1024).unwrap();
    rec.set_flush_interval(None);
    let flushes = write_with_flushes(&mut rec, 45, 10);
    let flushed = flushes.last().unwrap().1;
    assert_eq!(flushed, 120);
    // Leak the writer as a killed process would: no summary, the open chunk half written.
    std::mem::forget(rec);

    let trace = read_trace(&path).unwrap();
    assert!(!trace.complete);
    let damage = trace.damage.as_deref().unwrap();
    assert!(damage.contains("reading stopped"), "{damage}");
    assert_eq!(all_messages(&trace).len(), flushed);
    for topic in [SIM_TRUTH.name, SENSORS.name, STATE.name] {
        let r = trace.check_ticks(topic);
        assert!(r.is_contiguous(), "{r:?}");
        assert_eq!((r.first, r.last, r.count), (Some(0), Some(39), 40));
    }

    // The official linear reader agrees, when told not to insist on the end magic.
    let bytes = std::fs::read(&path).unwrap();
    assert_eq!(mcap::Summary::read(&bytes).ok().flatten(), None);
    let options = mcap::read::Options::IgnoreEndMagic.into();
    let stream = mcap::MessageStream::new_with_options(&bytes, options).unwrap();
    let official = stream.take_while(Result::is_ok).count();
    assert_eq!(official, flushed);
}

/// Set in the environment of the child process of the next test: the file it writes.
const CHILD_ENV: &str = "RECORDER_TEST_KILLED_CHILD";

/// Body of the child process of `a_killed_writer_process_loses_only_its_open_chunk`; does
/// nothing when run as an ordinary test.
/// Like [`CHILD_ENV`], for a child that never flushes and relies on small chunks.
const SMALL_CHUNKS_ENV: &str = "RECORDER_TEST_KILLED_CHILD_SMALL_CHUNKS";

#[test]
fn killed_child_writer() {
    if let Some(path) = std::env::var_os(SMALL_CHUNKS_ENV) {
        // 4 KiB chunks hold two ground-truth samples: chunks close by size alone.
        let mut rec = McapRecorder::create(path.as_ref(), Compression::Lz4, 4).unwrap();
        rec.set_flush_interval(None);
        let ch = rec.add_topic::<SimTruth>(SIM_TRUTH.name).unwrap();
        for tick in 0..100 {
            let s = samples::sim_truth(tick);
            rec.write(ch, tick, s.header.stamp_ns, tick as u32, &s)
                .unwrap();
        }
        println!("ready");
        std::thread::sleep(std::time::Duration::from_secs(60));
        unreachable!("killed before");
    }
    let Some(path) = std::env::var_os(CHILD_ENV) else {
        return;
    };
    let mut rec = McapRecorder::create(path.as_ref(), Compression::Zstd, 1024).unwrap();
    rec.set_flush_interval(None);
    let ch = rec.add_topic::<SimTruth>(SIM_TRUTH.name).unwrap();
    let mut out = std::io::stdout().lock();
    // Bounded (about 30 s after "ready"), should the parent fail to kill it.
    for tick in 0..30_000 {
        let s = samples::sim_truth(tick);
        rec.write(ch, tick, s.header.stamp_ns, tick as u32, &s)
            .unwrap();
        if tick < 200 && (tick + 1) % 50 == 0 {
            rec.flush().unwrap();
            writeln!(out, "flushed {}", tick + 1).unwrap();
        }
        if tick == 230 {
            writeln!(out, "ready").unwrap();
            out.flush().unwrap();
        }
        if tick > 230 {
            std::thread::sleep(std::time::Duration::from_millis(1));
        }
    }
}

/// Runs `killed_child_writer` in a child process with `env` set to `path`.
fn spawn_child(env: &str, path: &std::path::Path) -> std::process::Child {
    std::fs::create_dir_all(path.parent().unwrap()).unwrap();
    Command::new(std::env::current_exe().unwrap())
        .args([
            "killed_child_writer",
            "--exact",
            "--nocapture",
            "--test-threads=1",
        ])
        .env(env, path)
        .stdout(Stdio::piped())
        .spawn()
        .unwrap()
}

#[test]
fn a_killed_writer_process_loses_only_its_open_chunk() {
    let path = temp_path("killed", "run.mcap");
    let mut child = spawn_child(CHILD_ENV, &path);
    let mut flushed = 0;
    for line in BufReader::new(child.stdout.take().unwrap()).lines() {
        let line = line.unwrap();
        if let Some(n) = line.strip_prefix("flushed ") {
            flushed = n.parse().unwrap();
        }
        if line.contains("ready") {
            break;
        }
    }
    child.kill().unwrap(); // SIGKILL: no destructor, no summary
    child.wait().unwrap();
    assert_eq!(flushed, 200);

    let trace = read_trace(&path).unwrap();
    assert!(!trace.complete && trace.damage.is_some());
    let r = trace.check_ticks(SIM_TRUTH.name);
    assert!(r.is_contiguous(), "{r:?}");
    assert_eq!((r.first, r.count), (Some(0), 200));
}

#[test]
fn chunks_closed_by_size_survive_a_kill_without_flushes() {
    let path = temp_path("killed_small_chunks", "run.mcap");
    let mut child = spawn_child(SMALL_CHUNKS_ENV, &path);
    let stdout = BufReader::new(child.stdout.take().unwrap());
    for line in stdout.lines() {
        if line.unwrap().contains("ready") {
            break;
        }
    }
    child.kill().unwrap();
    child.wait().unwrap();

    let trace = read_trace(&path).unwrap();
    assert!(!trace.complete);
    let r = trace.check_ticks(SIM_TRUTH.name);
    assert!(r.is_contiguous(), "{r:?}");
    // Only the open chunk (at most two samples) is lost.
    assert!(r.count >= 98 && r.count < 100, "{r:?}");
}

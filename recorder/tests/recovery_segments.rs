//! Recordings in segments: a recorder never overwrites a file, each incarnation takes its own
//! segment, `finalize` makes one complete file of them (checked with our reader and with the
//! official Python reader), and `clear` removes them.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

#[path = "common/python.rs"]
mod python;
use python::python_reader;

use recorder::{
    FinalizeAction, McapRecorder, RECORDING_METADATA, RUN_METADATA, RecorderError, SegmentState,
    clear, finalize, read_trace, samples, scan_trace, segment_path, segments,
};
use rover_config::Compression;
use shm_types::{SIM_TRUTH, STATE, SimTruth, State};

/// A fresh directory for one test, removed when the test passes (kept for a look when it fails).
struct TempDir(PathBuf);

impl TempDir {
    fn new(test: &str) -> Self {
        let dir = PathBuf::from(env!("CARGO_TARGET_TMPDIR"))
            .join("recorder-segments")
            .join(test);
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).unwrap();
        Self(dir)
    }

    fn join(&self, file: &str) -> PathBuf {
        self.0.join(file)
    }

    /// File names in the directory, sorted.
    fn files(&self) -> Vec<String> {
        let mut names: Vec<String> = std::fs::read_dir(&self.0)
            .unwrap()
            .map(|e| e.unwrap().file_name().into_string().unwrap())
            .collect();
        names.sort();
        names
    }
}

impl Drop for TempDir {
    fn drop(&mut self) {
        if !std::thread::panicking() {
            let _ = std::fs::remove_dir_all(&self.0);
        }
    }
}

const LOG_OFFSET_NS: u64 = 7_000;

/// Records one incarnation into the next free segment of `path`, as the recorder process does
/// (run metadata first, sequence numbers from 0): ticks `ticks` of two topics, flushing every
/// `flush_every` ticks. With `torn` the last `torn` ticks are written after the last flush and
/// the recorder is leaked as a killed process leaves it; otherwise it is finished. Returns the
/// segment and the ticks of its flushed (readable) messages.
fn incarnation(
    path: &Path,
    incarnation: u32,
    ticks: std::ops::Range<u64>,
    flush_every: u64,
    torn: u64,
) -> (PathBuf, Vec<u64>) {
    let mut rec = McapRecorder::create_segment(path, Compression::Zstd, 1024).unwrap();
    rec.set_flush_interval(None);
    let mut meta = BTreeMap::new();
    meta.insert("incarnation".to_owned(), incarnation.to_string());
    rec.write_metadata(RUN_METADATA, meta).unwrap();
    let truth = rec.add_topic::<SimTruth>(SIM_TRUTH.name).unwrap();
    let state = rec.add_topic::<State>(STATE.name).unwrap();
    let (start, end) = (ticks.start, ticks.end);
    let mut flushed = Vec::new();
    let mut flushed_len = 0;
    for (seq, tick) in (start..end + torn).enumerate() {
        let t = samples::sim_truth(tick);
        let stamp = t.header.stamp_ns;
        rec.write(truth, stamp + LOG_OFFSET_NS, stamp, seq as u32, &t)
            .unwrap();
        let s = samples::state(tick);
        rec.write(state, stamp + LOG_OFFSET_NS, stamp, seq as u32, &s)
            .unwrap();
        if tick < end && (tick + 1 - start) % flush_every == 0 {
            rec.flush().unwrap();
            flushed_len = std::fs::metadata(rec.path()).unwrap().len();
            flushed.extend(flushed.last().map_or(start, |t| t + 1)..=tick);
        }
    }
    let segment = rec.path().to_path_buf();
    if torn > 0 {
        std::mem::forget(rec);
        // The open chunk reached the file in part: the file ends inside it.
        assert!(std::fs::metadata(&segment).unwrap().len() > flushed_len);
    } else {
        rec.finish().unwrap();
        flushed = ticks.collect();
    }
    (segment, flushed)
}

/// Every message of the file, in file order: (topic, log time, publish time, sequence, bytes).
type Raw = (String, u64, u64, u32, Vec<u8>);

fn raw_messages(path: &Path) -> Vec<Raw> {
    let mut all = Vec::new();
    scan_trace(path, |m| {
        all.push((
            m.channel.topic.clone(),
            m.log_time_ns,
            m.publish_time_ns,
            m.sequence,
            m.data.to_vec(),
        ));
        Ok::<_, recorder::ReadError>(())
    })
    .unwrap();
    all
}

#[test]
fn segment_paths_are_the_path_then_numbered_parts() {
    let path = Path::new("runs/latest.mcap");
    assert_eq!(segment_path(path, 0), path);
    assert_eq!(segment_path(path, 1), Path::new("runs/latest.mcap.part1"));
    assert_eq!(segment_path(path, 12), Path::new("runs/latest.mcap.part12"));
}

#[test]
fn a_recorder_never_overwrites_an_existing_file() {
    let dir = TempDir::new("no_overwrite");
    let path = dir.join("run.mcap");
    let (_, _) = incarnation(&path, 1, 0..10, 5, 0);
    let text = dir.join("notes.txt");
    std::fs::write(&text, "not a recording\n").unwrap();
    for existing in [&path, &text] {
        let before = std::fs::read(existing).unwrap();
        let err = McapRecorder::create(existing, Compression::Zstd, 64).unwrap_err();
        assert!(matches!(err, RecorderError::Exists { .. }), "{err}");
        assert!(
            err.to_string().contains(&existing.display().to_string()),
            "{err}"
        );
        assert_eq!(std::fs::read(existing).unwrap(), before);
    }
    // The next incarnation takes the next segment and leaves the first alone.
    let before = std::fs::read(&path).unwrap();
    let rec = McapRecorder::create_segment(&path, Compression::Zstd, 64).unwrap();
    assert_eq!(rec.path(), segment_path(&path, 1));
    rec.finish().unwrap();
    assert_eq!(std::fs::read(&path).unwrap(), before);
    assert_eq!(segments(&path), [path.clone(), segment_path(&path, 1)]);
}

#[test]
fn concurrent_recorders_take_distinct_segments() {
    let dir = TempDir::new("concurrent");
    let path = dir.join("run.mcap");
    let barrier = std::sync::Barrier::new(4);
    let mut taken: Vec<PathBuf> = std::thread::scope(|s| {
        let handles: Vec<_> = (0..4)
            .map(|_| {
                s.spawn(|| {
                    barrier.wait();
                    let rec = McapRecorder::create_segment(&path, Compression::Lz4, 64).unwrap();
                    rec.finish().unwrap().path
                })
            })
            .collect();
        handles.into_iter().map(|h| h.join().unwrap()).collect()
    });
    taken.sort();
    let expected: Vec<PathBuf> = (0..4).map(|k| segment_path(&path, k)).collect();
    assert_eq!(taken, expected);
    assert_eq!(segments(&path), expected);
}

#[test]
fn finalize_merges_a_torn_segment_and_a_finished_one() {
    let dir = TempDir::new("merge");
    let path = dir.join("run.mcap");
    // The first recorder flushed 60 ticks and was killed inside its next chunk; its successor
    // recorded 50 ticks and finished.
    let (first, kept) = incarnation(&path, 1, 0..60, 20, 200);
    assert_eq!(kept, (0..60).collect::<Vec<_>>());
    let (second, _) = incarnation(&path, 2, 1000..1050, 20, 0);
    assert_eq!(
        (first.as_path(), second.as_path()),
        (path.as_path(), &*segment_path(&path, 1))
    );

    let torn = read_trace(&first).unwrap();
    assert!(!torn.complete && torn.damage.is_some());
    let before: Vec<Raw> = raw_messages(&first)
        .into_iter()
        .chain(raw_messages(&second))
        .collect();
    assert_eq!(before.len(), 2 * (60 + 50));
    // The official reader cannot iterate the torn file to its end (what finalize is for).
    if let Some((n, error)) = python_reader(&first) {
        println!("Python reader on the torn segment: {n} messages, {error:?}");
        assert!(error.is_some() && n < 120, "{n} messages, {error:?}");
    }

    let done = finalize(&path, Compression::Zstd, 256).unwrap();
    println!("{done}");
    assert_eq!(done.action, FinalizeAction::Merged);
    assert_eq!(done.segments.len(), 2);
    assert!(matches!(done.segments[0].state, SegmentState::Damaged(_)));
    assert_eq!(done.segments[0].messages, 120);
    assert_eq!(done.segments[1].state, SegmentState::Complete);
    assert_eq!(done.segments[1].messages, 100);
    let per_topic = BTreeMap::from([
        (SIM_TRUTH.name.to_owned(), 110),
        (STATE.name.to_owned(), 110),
    ]);
    assert_eq!(done.messages, per_topic);
    // One file, the parts and the temporary file gone.
    assert_eq!(dir.files(), ["run.mcap"]);
    assert_eq!(segments(&path), [path.as_path()]);
    assert_eq!(done.bytes, std::fs::metadata(&path).unwrap().len());

    let merged = read_trace(&path).unwrap();
    assert!(merged.complete, "{:?}", merged.damage);
    assert_eq!(merged.damage, None);
    let ticks: Vec<u64> = (0..60).chain(1000..1050).collect();
    for topic in [SIM_TRUTH.name, STATE.name] {
        assert_eq!(merged.ticks(topic), ticks, "{topic}");
        let sequences: Vec<u32> = merged.messages(topic).iter().map(|m| m.sequence).collect();
        assert_eq!(sequences, (0..110).collect::<Vec<u32>>(), "{topic}");
    }
    assert_eq!(
        merged.messages(SIM_TRUTH.name)[75].value,
        serde_json::to_value(samples::sim_truth(1015)).unwrap()
    );
    // Bytes and times as recorded, in segment order; only the sequence numbers continue.
    let after = raw_messages(&path);
    let strip = |v: Vec<Raw>| -> Vec<(String, u64, u64, Vec<u8>)> {
        v.into_iter().map(|(t, l, p, _, d)| (t, l, p, d)).collect()
    };
    assert_eq!(strip(after), strip(before));

    // Both run records, first segment first, then the recording record.
    let names: Vec<&str> = merged.metadata.iter().map(|m| m.name.as_str()).collect();
    assert_eq!(names, [RUN_METADATA, RUN_METADATA, RECORDING_METADATA]);
    assert_eq!(merged.metadata[0].entries["incarnation"], "1");
    assert_eq!(merged.metadata[1].entries["incarnation"], "2");
    let rec = &merged.metadata[2].entries;
    assert_eq!(rec["segments"], "2");
    assert_eq!(rec["segment.0.file"], "run.mcap");
    assert_eq!(rec["segment.0.messages"], "120");
    assert!(
        rec["segment.0.damage"].contains("reading stopped"),
        "{rec:?}"
    );
    assert_eq!(rec["segment.1.file"], "run.mcap.part1");
    assert_eq!(rec["segment.1.messages"], "100");
    assert!(!rec.contains_key("segment.1.damage"), "{rec:?}");

    // The official reader iterates the finalized file to its end.
    if let Some((n, error)) = python_reader(&path) {
        assert_eq!((n, error), (220, None));
    }

    // Finalizing again changes nothing.
    let bytes = std::fs::read(&path).unwrap();
    let again = finalize(&path, Compression::Zstd, 256).unwrap();
    assert_eq!(again.action, FinalizeAction::Untouched);
    assert_eq!(again.messages, per_topic);
    assert_eq!(std::fs::read(&path).unwrap(), bytes);
}

#[test]
fn finalize_drops_what_a_successor_repeated_from_the_publishers_history() {
    let dir = TempDir::new("repeats");
    let path = dir.join("run.mcap");
    // The first recorder flushed ticks 0..60 and was killed; its successor received the
    // publishers' last samples (from tick 40 on: the same samples, the same stamps) and
    // recorded on to tick 100.
    let (_, kept) = incarnation(&path, 1, 0..60, 20, 30);
    assert_eq!(kept, (0..60).collect::<Vec<_>>());
    incarnation(&path, 2, 40..100, 20, 0);
    let done = finalize(&path, Compression::Zstd, 256).unwrap();
    println!("{done}");
    assert_eq!(done.segments[0].duplicates, 0);
    assert_eq!(done.segments[1].duplicates, 2 * 20);
    assert_eq!(done.segments[1].messages, 2 * 40);
    assert!(
        done.to_string().contains("40 repeated messages dropped"),
        "{done}"
    );
    let merged = read_trace(&path).unwrap();
    assert!(merged.complete, "{:?}", merged.damage);
    for topic in [SIM_TRUTH.name, STATE.name] {
        let r = merged.check_ticks(topic);
        assert!(
            r.is_contiguous() && r.duplicates.is_empty(),
            "{topic}: {r:?}"
        );
        assert_eq!(merged.ticks(topic), (0..100).collect::<Vec<_>>(), "{topic}");
    }
    let rec = &merged
        .metadata
        .iter()
        .find(|m| m.name == RECORDING_METADATA)
        .unwrap()
        .entries;
    assert_eq!(rec["segment.1.duplicates"], "40");
    assert!(!rec.contains_key("segment.0.duplicates"), "{rec:?}");
}

#[test]
fn finalize_leaves_a_lone_complete_file_byte_for_byte() {
    let dir = TempDir::new("untouched");
    let path = dir.join("run.mcap");
    incarnation(&path, 1, 0..30, 7, 0);
    let bytes = std::fs::read(&path).unwrap();
    let modified = std::fs::metadata(&path).unwrap().modified().unwrap();
    let done = finalize(&path, Compression::Lz4, 64).unwrap();
    assert_eq!(done.action, FinalizeAction::Untouched);
    assert_eq!(done.segments.len(), 1);
    assert_eq!(done.segments[0].state, SegmentState::Complete);
    assert_eq!(done.segments[0].messages, 60);
    assert_eq!(
        done.messages,
        BTreeMap::from([(SIM_TRUTH.name.to_owned(), 30), (STATE.name.to_owned(), 30)])
    );
    assert_eq!(done.bytes, bytes.len() as u64);
    assert_eq!(std::fs::read(&path).unwrap(), bytes);
    assert_eq!(
        std::fs::metadata(&path).unwrap().modified().unwrap(),
        modified
    );
    assert_eq!(dir.files(), ["run.mcap"]);
}

#[test]
fn finalize_repairs_a_lone_torn_file() {
    let dir = TempDir::new("repair");
    let path = dir.join("run.mcap");
    let (_, kept) = incarnation(&path, 1, 0..45, 15, 150);
    assert_eq!(kept.len(), 45);
    let before = raw_messages(&path);
    assert_eq!(before.len(), 90);
    let python_before = python_reader(&path);
    if let Some((n, error)) = &python_before {
        println!("Python reader on the torn file: {n} messages, {error:?}");
        assert!(error.is_some() && *n < 90, "{n} messages, {error:?}");
    }

    let done = finalize(&path, Compression::Zstd, 256).unwrap();
    assert_eq!(done.action, FinalizeAction::Repaired);
    assert!(done.segments[0].damage().is_some());
    assert_eq!(done.segments[0].messages, 90);
    let trace = read_trace(&path).unwrap();
    assert!(
        trace.complete && trace.damage.is_none(),
        "{:?}",
        trace.damage
    );
    for topic in [SIM_TRUTH.name, STATE.name] {
        assert_eq!(trace.ticks(topic), kept, "{topic}");
    }
    assert_eq!(raw_messages(&path), before);
    assert_eq!(trace.metadata(RUN_METADATA).unwrap()["incarnation"], "1");
    assert_eq!(trace.metadata(RECORDING_METADATA).unwrap()["segments"], "1");
    assert_eq!(dir.files(), ["run.mcap"]);
    if let Some((n, error)) = python_reader(&path) {
        assert_eq!((n, error), (90, None));
    }
}

#[test]
fn finalize_skips_empty_and_foreign_segments() {
    let dir = TempDir::new("skip");
    let path = dir.join("run.mcap");
    incarnation(&path, 1, 0..20, 10, 0);
    // A recorder killed before its header reached the file, and something else entirely.
    std::fs::write(segment_path(&path, 1), b"").unwrap();
    std::fs::write(segment_path(&path, 2), b"[stack]\nmode = \"lockstep\"\n").unwrap();
    incarnation(&path, 4, 100..110, 10, 0);
    let done = finalize(&path, Compression::Lz4, 64).unwrap();
    assert_eq!(done.action, FinalizeAction::Merged);
    let states: Vec<&SegmentState> = done.segments.iter().map(|s| &s.state).collect();
    assert!(
        matches!(
            states[..],
            [
                SegmentState::Complete,
                SegmentState::Skipped(_),
                SegmentState::Skipped(_),
                SegmentState::Complete
            ]
        ),
        "{states:?}"
    );
    assert!(
        done.to_string()
            .contains("run.mcap.part2 skipped: not an MCAP"),
        "{done}"
    );
    let trace = read_trace(&path).unwrap();
    assert!(trace.complete);
    let ticks: Vec<u64> = (0..20).chain(100..110).collect();
    assert_eq!(trace.ticks(SIM_TRUTH.name), ticks);
    let rec = trace.metadata(RECORDING_METADATA).unwrap();
    assert!(
        rec["segment.1.damage"].starts_with("skipped: empty"),
        "{rec:?}"
    );
    assert_eq!(rec["segment.2.messages"], "0");
    assert_eq!(dir.files(), ["run.mcap"]);
}

#[test]
fn finalize_refuses_a_topic_recorded_with_two_schemas() {
    let dir = TempDir::new("mismatch");
    let path = dir.join("run.mcap");
    incarnation(&path, 1, 0..10, 5, 0);
    let mut rec = McapRecorder::create_segment(&path, Compression::Zstd, 64).unwrap();
    let ch = rec
        .add_topic_named::<State>(SIM_TRUTH.name, "rover.State.v1")
        .unwrap();
    rec.write(ch, 1, 1, 0, &samples::state(1)).unwrap();
    rec.finish().unwrap();
    let files = dir.files();
    let contents: Vec<Vec<u8>> = segments(&path)
        .iter()
        .map(|p| std::fs::read(p).unwrap())
        .collect();

    let err = finalize(&path, Compression::Zstd, 64).unwrap_err();
    assert!(matches!(err, RecorderError::TopicMismatch { .. }), "{err}");
    let text = err.to_string();
    assert!(
        text.contains(SIM_TRUTH.name) && text.contains("run.mcap.part1"),
        "{text}"
    );
    // Nothing changed, nothing left behind.
    assert_eq!(dir.files(), files);
    let after: Vec<Vec<u8>> = segments(&path)
        .iter()
        .map(|p| std::fs::read(p).unwrap())
        .collect();
    assert_eq!(after, contents);
}

#[test]
fn finalize_without_a_recording_is_an_error() {
    let dir = TempDir::new("nothing");
    let err = finalize(&dir.join("run.mcap"), Compression::Zstd, 64).unwrap_err();
    assert!(matches!(err, RecorderError::NoRecording { .. }), "{err}");
    assert!(err.to_string().contains("run.mcap"), "{err}");
}

#[test]
fn clear_removes_the_path_and_its_parts_only() {
    let dir = TempDir::new("clear");
    let path = dir.join("run.mcap");
    for k in [0, 1, 2, 7] {
        std::fs::write(segment_path(&path, k), b"x").unwrap();
    }
    let neighbours = [
        "other.mcap.part1",
        "run.mcap.part01",
        "run.mcap.partial",
        "run.mcap2",
    ];
    for n in neighbours {
        std::fs::write(dir.join(n), b"keep").unwrap();
    }
    assert_eq!(
        segments(&path),
        [0, 1, 2, 7].map(|k| segment_path(&path, k))
    );
    clear(&path).unwrap();
    assert_eq!(dir.files(), neighbours);
    assert_eq!(segments(&path), Vec::<PathBuf>::new());
    // Nothing to remove, not even the directory.
    clear(&path).unwrap();
    clear(&dir.join("missing/run.mcap")).unwrap();

    // Other failures name the file.
    std::fs::create_dir(&path).unwrap();
    let err = clear(&path).unwrap_err();
    assert!(matches!(err, RecorderError::Remove { .. }), "{err}");
    assert!(err.to_string().contains("run.mcap"), "{err}");
}

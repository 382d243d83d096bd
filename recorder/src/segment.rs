//! A recording in segments, made into one complete file once the run is over.
//!
//! Each recorder incarnation writes its own segment: [`segment_path`] `k` = 0 is the recording's
//! path itself, `k` ≥ 1 is `<path>.part<k>` (`runs/latest.mcap.part1`, ...), and
//! [`McapRecorder::create_segment`](crate::McapRecorder::create_segment) takes the first one
//! that does not exist yet, so a restarted recorder never touches what an earlier one wrote.
//! [`segments`] lists the existing ones in order.
//!
//! Once every process of the run has stopped, [`finalize`] leaves a lone complete file as it is,
//! and otherwise (several segments, or one whose recorder was killed) writes one complete MCAP
//! of every completed chunk of every segment in place of `path` and removes the parts. Before a
//! run, [`clear`] removes the previous run's segments.
//!
//! ```no_run
//! # fn main() -> Result<(), recorder::RecorderError> {
//! use rover_config::Compression;
//! let path = std::path::Path::new("runs/latest.mcap");
//! recorder::clear(path)?;
//! // ... the run: each recorder incarnation calls `McapRecorder::create_segment(path, ..)` ...
//! let done = recorder::finalize(path, Compression::Zstd, 256)?;
//! println!("{done}");
//! # Ok(()) }
//! ```

use std::collections::BTreeMap;
use std::fmt;
use std::fs::File;
use std::io::{BufWriter, ErrorKind, Read, Seek};
use std::path::{Path, PathBuf};

use mcap::records::{MessageHeader, Metadata};
use mcap::sans_io::summary_reader::{SummaryReadEvent, SummaryReader, SummaryReaderOptions};

use crate::error::{ReadError, RecorderError};
use crate::reader::{ChannelInfo, RawMessage, scan_trace};
use crate::writer::{create_new, write_options};

/// Name of the metadata record [`finalize`] adds when it rewrites a recording: per segment `i`
/// (from 0), `segment.<i>.file` (its file name), `segment.<i>.messages` (messages kept) and,
/// if it was damaged or skipped, `segment.<i>.damage`, and if it repeated messages of an earlier
/// segment, `segment.<i>.duplicates` (dropped); `segments` is their number.
pub const RECORDING_METADATA: &str = "rover.recording";

/// Segment `k` of the recording at `path`: `path` itself for `k` = 0, else `<path>.part<k>`.
pub fn segment_path(path: &Path, k: u64) -> PathBuf {
    if k == 0 {
        return path.to_path_buf();
    }
    let mut s = path.as_os_str().to_owned();
    s.push(format!(".part{k}"));
    PathBuf::from(s)
}

/// The existing segments of the recording at `path`, in order (`path` first, then the parts by
/// number). A directory that cannot be listed yields `path` alone, if it exists.
pub fn segments(path: &Path) -> Vec<PathBuf> {
    list(path).unwrap_or_else(|_| {
        exists(path)
            .then(|| path.to_path_buf())
            .into_iter()
            .collect()
    })
}

/// Removes the recording at `path` and all its segments (and a temporary file left by an
/// interrupted [`finalize`]). Nothing to remove is fine.
pub fn clear(path: &Path) -> Result<(), RecorderError> {
    let mut doomed = list(path)?;
    doomed.push(temp_path(path));
    // The parts from the last: a failure leaves segments numbered without a gap.
    for file in doomed.iter().rev() {
        remove(file)?;
    }
    Ok(())
}

/// What [`finalize`] did.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum FinalizeAction {
    /// `path` alone, complete: nothing was written.
    Untouched,
    /// One segment, rewritten as a complete file at `path` (it was torn, or was a part).
    Repaired,
    /// Several segments, written as one complete file at `path`; the parts are removed.
    Merged,
}

/// What [`finalize`] found in a segment.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum SegmentState {
    /// Finished by its recorder.
    Complete,
    /// Torn (its recorder was killed, ...): why reading stopped. Its completed chunks are kept.
    Damaged(String),
    /// Empty or not MCAP at all (a recorder killed before it wrote its header): nothing kept.
    Skipped(String),
}

/// One segment as [`finalize`] read it.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct SegmentReport {
    /// The segment's file (removed by now, unless it is the recording's path).
    pub path: PathBuf,
    /// Messages kept.
    pub messages: u64,
    /// Messages dropped because an earlier segment holds them: a restarted recorder receives
    /// the publishers' last samples, some of which its predecessor had written.
    pub duplicates: u64,
    /// Complete, damaged or skipped.
    pub state: SegmentState,
}

impl SegmentReport {
    /// Why the segment is damaged or skipped, if it is.
    pub fn damage(&self) -> Option<&str> {
        match &self.state {
            SegmentState::Complete => None,
            SegmentState::Damaged(d) | SegmentState::Skipped(d) => Some(d),
        }
    }
}

/// What [`finalize`] did and found.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Finalized {
    /// The recording (complete now).
    pub path: PathBuf,
    /// Untouched, repaired or merged.
    pub action: FinalizeAction,
    /// Every segment, in order.
    pub segments: Vec<SegmentReport>,
    /// Messages per topic in the recording (topics without messages included).
    pub messages: BTreeMap<String, u64>,
    /// Size of the recording (bytes).
    pub bytes: u64,
}

impl fmt::Display for Finalized {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let action = match self.action {
            FinalizeAction::Untouched => "complete",
            FinalizeAction::Repaired => "repaired",
            FinalizeAction::Merged => "merged",
        };
        let n = self.segments.len();
        let messages: u64 = self.messages.values().sum();
        write!(
            f,
            "{}: {action}, {n} segment{}, {messages} messages, {} bytes",
            self.path.display(),
            if n == 1 { "" } else { "s" },
            self.bytes
        )?;
        for s in &self.segments {
            if s.duplicates > 0 {
                write!(
                    f,
                    "; {}: {} repeated messages dropped",
                    s.path.display(),
                    s.duplicates
                )?;
            }
            match &s.state {
                SegmentState::Complete => {}
                SegmentState::Damaged(d) => write!(f, "; {}: {d}", s.path.display())?,
                SegmentState::Skipped(d) => write!(f, "; {} skipped: {d}", s.path.display())?,
            }
        }
        Ok(())
    }
}

/// Makes the recording at `path` one complete MCAP file; call it once every recorder of the run
/// has stopped.
///
/// `path` alone and complete (footer and summary read) is left untouched, byte for byte.
/// Otherwise every segment is read in order with [`scan_trace`] (only completed chunks count),
/// and one complete file with chunks of `chunk_kib` KiB compressed by `compression` is written
/// beside `path`, synced, renamed over `path`, and the parts are removed. Channels are unified
/// by topic (schema and encoding must match: [`RecorderError::TopicMismatch`]); messages keep
/// their bytes and times, in segment order, with sequence numbers continued across segments; a
/// message whose publish time is no later than its channel's newest in an earlier segment is a
/// repeat and is dropped;
/// every metadata record is kept, and a [`RECORDING_METADATA`] record is added. A segment that is
/// empty or not MCAP is skipped and reported. On error, the segments are left as they are.
pub fn finalize(
    path: &Path,
    compression: rover_config::Compression,
    chunk_kib: u64,
) -> Result<Finalized, RecorderError> {
    if chunk_kib == 0 {
        return Err(RecorderError::ChunkSize { path: path.into() });
    }
    let segments = list(path)?;
    if segments.is_empty() {
        return Err(RecorderError::NoRecording { path: path.into() });
    }
    if segments == [path]
        && let Some(done) = complete(path)?
    {
        return Ok(done);
    }
    let merged = replace(
        path,
        &segments,
        compression,
        chunk_kib,
        &Extras::recording(),
    )?;
    for part in segments.iter().rev().filter(|s| *s != path) {
        remove(part)?;
    }
    Ok(Finalized {
        path: path.into(),
        action: if segments.len() == 1 {
            FinalizeAction::Repaired
        } else {
            FinalizeAction::Merged
        },
        segments: merged.segments,
        messages: merged.messages,
        bytes: merged.bytes,
    })
}

fn exists(path: &Path) -> bool {
    path.symlink_metadata().is_ok()
}

/// Where [`finalize`] writes before it renames: beside `path`, not a segment name.
fn temp_path(path: &Path) -> PathBuf {
    let mut s = path.as_os_str().to_owned();
    s.push(".finalize-tmp");
    PathBuf::from(s)
}

fn remove(path: &Path) -> Result<(), RecorderError> {
    match std::fs::remove_file(path) {
        Err(e) if e.kind() != ErrorKind::NotFound => Err(RecorderError::Remove {
            path: path.into(),
            source: e,
        }),
        _ => Ok(()),
    }
}

/// Syncs the directory of `path`, so that a rename in it survives a power cut.
fn sync_dir(path: &Path) -> Result<(), RecorderError> {
    let dir = match path.parent() {
        Some(d) if !d.as_os_str().is_empty() => d,
        _ => Path::new("."),
    };
    File::open(dir)
        .and_then(|d| d.sync_all())
        .map_err(|source| RecorderError::Sync {
            path: dir.into(),
            source,
        })
}

/// The existing segments of `path`, in order.
fn list(path: &Path) -> Result<Vec<PathBuf>, RecorderError> {
    let mut found = Vec::new();
    if exists(path) {
        found.push(path.to_path_buf());
    }
    let Some(name) = path.file_name() else {
        return Ok(found);
    };
    let dir = match path.parent() {
        Some(d) if !d.as_os_str().is_empty() => d,
        _ => Path::new("."),
    };
    let list_error = |source| RecorderError::ListDir {
        path: dir.into(),
        source,
    };
    let entries = match std::fs::read_dir(dir) {
        Ok(entries) => entries,
        Err(e) if e.kind() == ErrorKind::NotFound => return Ok(found),
        Err(e) => return Err(list_error(e)),
    };
    let mut prefix = name.to_owned();
    prefix.push(".part");
    let mut parts = Vec::new();
    for entry in entries {
        let file = entry.map_err(list_error)?.file_name();
        if let Some(k) = part_number(file.as_encoded_bytes(), prefix.as_encoded_bytes()) {
            parts.push(k);
        }
    }
    parts.sort_unstable();
    found.extend(parts.into_iter().map(|k| segment_path(path, k)));
    Ok(found)
}

/// `k` of a file named `<prefix><k>`, `k` ≥ 1 written as [`segment_path`] writes it.
fn part_number(file: &[u8], prefix: &[u8]) -> Option<u64> {
    let digits = file.strip_prefix(prefix)?;
    if digits.first().is_none_or(|&d| d == b'0') || !digits.iter().all(u8::is_ascii_digit) {
        return None;
    }
    std::str::from_utf8(digits).ok()?.parse().ok()
}

/// The outcome for `path` if it is a complete MCAP file: the magic at both ends, a footer and a
/// summary with statistics. Reads only the start and the summary.
fn complete(path: &Path) -> Result<Option<Finalized>, RecorderError> {
    let io = |source| ReadError::Io {
        path: path.into(),
        source,
    };
    let mut file = File::open(path).map_err(io)?;
    let size = file.metadata().map_err(io)?.len();
    let mut magic = [0; 8];
    if file.read_exact(&mut magic).is_err() || magic[..] != *mcap::MAGIC {
        return Ok(None);
    }
    let mut reader = SummaryReader::new_with_options(
        SummaryReaderOptions::default()
            .with_file_size(size)
            .with_record_length_limit(usize::try_from(size).unwrap_or(usize::MAX)),
    );
    while let Some(event) = reader.next_event() {
        match event {
            Err(_) => return Ok(None),
            Ok(SummaryReadEvent::ReadRequest(n)) => {
                let got = read_some(&mut file, reader.insert(n)).map_err(io)?;
                reader.notify_read(got);
            }
            Ok(SummaryReadEvent::SeekRequest(to)) => {
                let pos = file.seek(to).map_err(io)?;
                reader.notify_seeked(pos);
            }
        }
    }
    let Some(summary) = reader.finish() else {
        return Ok(None);
    };
    let Some(stats) = summary.stats else {
        return Ok(None);
    };
    let mut messages = BTreeMap::new();
    for (id, channel) in &summary.channels {
        let n = stats.channel_message_counts.get(id).copied().unwrap_or(0);
        *messages.entry(channel.topic.clone()).or_insert(0) += n;
    }
    Ok(Some(Finalized {
        path: path.into(),
        action: FinalizeAction::Untouched,
        segments: vec![SegmentReport {
            path: path.into(),
            messages: stats.message_count,
            duplicates: 0,
            state: SegmentState::Complete,
        }],
        messages,
        bytes: size,
    }))
}

/// `read` that retries on interruption; 0 means end of file.
fn read_some(input: &mut impl Read, buf: &mut [u8]) -> std::io::Result<usize> {
    loop {
        match input.read(buf) {
            Err(e) if e.kind() == ErrorKind::Interrupted => continue,
            other => return other,
        }
    }
}

/// What [`merge`] wrote.
pub(crate) struct Merged {
    pub segments: Vec<SegmentReport>,
    pub messages: BTreeMap<String, u64>,
    pub bytes: u64,
}

/// A channel of the merged file.
struct OutChannel {
    id: u16,
    info: ChannelInfo,
    /// Sequence number of its next message (none before its first).
    next_sequence: Option<u32>,
    messages: u64,
    /// The newest publish time copied from the segments before the current one, and from all
    /// so far (ns, 0: none).
    before: u64,
    newest: u64,
}

/// The merged file being written.
struct Output {
    path: PathBuf,
    writer: mcap::Writer<BufWriter<File>>,
    channels: Vec<OutChannel>,
    by_topic: BTreeMap<String, usize>,
}

impl Output {
    /// The merged channel for `info`, a channel of `segment`, added on first sight of its topic.
    fn channel(&mut self, segment: &Path, info: &ChannelInfo) -> Result<usize, RecorderError> {
        if let Some(&i) = self.by_topic.get(&info.topic) {
            let known = &self.channels[i].info;
            let detail = if known.schema_name != info.schema_name {
                format!(
                    "schema `{}` here, `{}` before",
                    info.schema_name, known.schema_name
                )
            } else if known.schema_encoding != info.schema_encoding
                || known.schema_data() != info.schema_data()
            {
                format!("schema `{}` has different text", info.schema_name)
            } else if known.message_encoding != info.message_encoding {
                format!(
                    "message encoding `{}` here, `{}` before",
                    info.message_encoding, known.message_encoding
                )
            } else {
                return Ok(i);
            };
            return Err(RecorderError::TopicMismatch {
                path: segment.into(),
                topic: info.topic.clone(),
                detail,
            });
        }
        let schema_id = if info.schema_name.is_empty() && info.schema_encoding.is_empty() {
            0
        } else {
            self.writer
                .add_schema(&info.schema_name, &info.schema_encoding, info.schema_data())
                .map_err(|e| self.mcap_error(format!("schema of `{}`", info.topic), e))?
        };
        let id = self
            .writer
            .add_channel(
                schema_id,
                &info.topic,
                &info.message_encoding,
                info.metadata(),
            )
            .map_err(|e| self.mcap_error(format!("channel `{}`", info.topic), e))?;
        self.by_topic
            .insert(info.topic.clone(), self.channels.len());
        self.channels.push(OutChannel {
            id,
            info: info.clone(),
            next_sequence: None,
            messages: 0,
            before: 0,
            newest: 0,
        });
        Ok(self.channels.len() - 1)
    }

    fn mcap_error(&self, operation: String, source: mcap::McapError) -> RecorderError {
        RecorderError::Mcap {
            path: self.path.clone(),
            operation,
            source,
        }
    }
}

/// Merges `segments` with `extras` into a temporary file beside `path` and renames it over
/// `path` once it is complete and synced; on error the temporary file is removed and `path` is
/// as it was.
pub(crate) fn replace(
    path: &Path,
    segments: &[PathBuf],
    compression: rover_config::Compression,
    chunk_kib: u64,
    extras: &Extras<'_>,
) -> Result<Merged, RecorderError> {
    let tmp = temp_path(path);
    remove(&tmp)?;
    let merged = match merge(&tmp, segments, compression, chunk_kib, extras) {
        Ok(merged) => merged,
        Err(e) => {
            let _ = std::fs::remove_file(&tmp);
            return Err(e);
        }
    };
    std::fs::rename(&tmp, path).map_err(|source| {
        let _ = std::fs::remove_file(&tmp);
        RecorderError::Rename {
            from: tmp.clone(),
            to: path.into(),
            source,
        }
    })?;
    sync_dir(path)?;
    Ok(merged)
}

/// What [`merge`] adds to the messages and metadata it copies.
pub(crate) struct Extras<'a> {
    /// A [`RECORDING_METADATA`] record naming the segments.
    pub recording: bool,
    /// Attachments, each at its log time (ns).
    pub attachments: &'a [(u64, crate::Attachment)],
}

impl Extras<'_> {
    fn recording() -> Self {
        Self {
            recording: true,
            attachments: &[],
        }
    }
}

/// Writes every completed chunk of `segments` to the new file `tmp`, with `extras`, complete
/// and synced.
fn merge(
    tmp: &Path,
    segments: &[PathBuf],
    compression: rover_config::Compression,
    chunk_kib: u64,
    extras: &Extras<'_>,
) -> Result<Merged, RecorderError> {
    let file = create_new(tmp)?;
    let writer = write_options(compression, chunk_kib)
        .create(BufWriter::new(file))
        .map_err(|source| RecorderError::Mcap {
            path: tmp.into(),
            operation: "header".into(),
            source,
        })?;
    let mut out = Output {
        path: tmp.into(),
        writer,
        channels: Vec::new(),
        by_topic: BTreeMap::new(),
    };
    let mut reports = Vec::with_capacity(segments.len());
    for segment in segments {
        reports.push(copy_segment(&mut out, segment)?);
    }

    for (log_time, a) in extras.attachments {
        let attachment = mcap::Attachment {
            log_time: *log_time,
            create_time: *log_time,
            name: a.name.clone(),
            media_type: a.media_type.clone(),
            data: std::borrow::Cow::Borrowed(&a.data),
        };
        out.writer
            .attach(&attachment)
            .map_err(|e| out.mcap_error(format!("attachment `{}`", a.name), e))?;
    }
    if extras.recording {
        recording_record(&mut out, segments, &reports)?;
    }
    out.writer
        .finish()
        .map_err(|e| out.mcap_error("summary".into(), e))?;

    let Output {
        writer, channels, ..
    } = out;
    let sync = |source| RecorderError::Sync {
        path: tmp.into(),
        source,
    };
    let file = writer
        .into_inner()
        .into_inner()
        .map_err(|e| sync(e.into_error()))?;
    file.sync_all().map_err(sync)?;
    let bytes = file.metadata().map_err(sync)?.len();
    Ok(Merged {
        segments: reports,
        messages: channels
            .into_iter()
            .map(|c| (c.info.topic, c.messages))
            .collect(),
        bytes,
    })
}

/// The [`RECORDING_METADATA`] record: how many segments, and each one's file, messages and
/// damage.
fn recording_record(
    out: &mut Output,
    segments: &[PathBuf],
    reports: &[SegmentReport],
) -> Result<(), RecorderError> {
    let mut record = BTreeMap::new();
    record.insert("segments".to_owned(), segments.len().to_string());
    for (i, r) in reports.iter().enumerate() {
        let name = r.path.file_name().unwrap_or(r.path.as_os_str());
        record.insert(
            format!("segment.{i}.file"),
            name.to_string_lossy().into_owned(),
        );
        record.insert(format!("segment.{i}.messages"), r.messages.to_string());
        if r.duplicates > 0 {
            record.insert(format!("segment.{i}.duplicates"), r.duplicates.to_string());
        }
        let damage = match &r.state {
            SegmentState::Complete => continue,
            SegmentState::Damaged(d) => d.clone(),
            SegmentState::Skipped(d) => format!("skipped: {d}"),
        };
        record.insert(format!("segment.{i}.damage"), damage);
    }
    let record = Metadata {
        name: RECORDING_METADATA.to_owned(),
        metadata: record,
    };
    out.writer
        .write_metadata(&record)
        .map_err(|e| out.mcap_error(format!("metadata `{RECORDING_METADATA}`"), e))
}

/// Copies the readable messages and the metadata of `segment` to `out`.
fn copy_segment(out: &mut Output, segment: &Path) -> Result<SegmentReport, RecorderError> {
    let skipped = |why: &str| SegmentReport {
        path: segment.into(),
        messages: 0,
        duplicates: 0,
        state: SegmentState::Skipped(why.to_owned()),
    };
    let len = std::fs::metadata(segment)
        .map_err(|source| ReadError::Io {
            path: segment.into(),
            source,
        })?
        .len();
    if len == 0 {
        return Ok(skipped("empty file (its recorder wrote nothing)"));
    }
    // This segment's channel ids: (merged channel, sequence offset).
    let mut local: BTreeMap<u16, (usize, u32)> = BTreeMap::new();
    let mut messages = 0u64;
    let mut duplicates = 0u64;
    let scanned = scan_trace(segment, |m: RawMessage<'_>| {
        let (i, offset) = match local.get(&m.channel.id) {
            Some(&known) => known,
            None => {
                let i = out.channel(segment, m.channel)?;
                let offset = out.channels[i]
                    .next_sequence
                    .map_or(0, |next| next.wrapping_sub(m.sequence));
                local.insert(m.channel.id, (i, offset));
                (i, offset)
            }
        };
        let channel = &mut out.channels[i];
        // Each producer stamps its samples in order: one stamped no later than what an earlier
        // segment holds of this channel is already there (stamp 0 says nothing: kept).
        if m.publish_time_ns != 0 && m.publish_time_ns <= channel.before {
            duplicates += 1;
            return Ok(());
        }
        channel.newest = channel.newest.max(m.publish_time_ns);
        let header = MessageHeader {
            channel_id: channel.id,
            sequence: m.sequence.wrapping_add(offset),
            log_time: m.log_time_ns,
            publish_time: m.publish_time_ns,
        };
        channel.next_sequence = Some(header.sequence.wrapping_add(1));
        channel.messages += 1;
        messages += 1;
        if let Err(e) = out.writer.write_to_known_channel(&header, m.data) {
            let topic = &out.channels[i].info.topic;
            return Err(out.mcap_error(format!("message on `{topic}`"), e));
        }
        Ok::<_, RecorderError>(())
    });
    let outcome = match scanned {
        Ok(outcome) => outcome,
        Err(RecorderError::Read(ReadError::NotMcap { .. })) => {
            return Ok(skipped("not an MCAP file"));
        }
        Err(e) => return Err(e),
    };
    // Channels without a readable message still name their topic.
    for info in outcome.channels.values() {
        if !local.contains_key(&info.id) {
            out.channel(segment, info)?;
        }
    }
    for m in outcome.metadata {
        let record = Metadata {
            name: m.name,
            metadata: m.entries,
        };
        out.writer
            .write_metadata(&record)
            .map_err(|e| out.mcap_error(format!("metadata `{}`", record.name), e))?;
    }
    let state = match outcome.damage {
        Some(damage) => SegmentState::Damaged(damage),
        None if outcome.complete => SegmentState::Complete,
        None => SegmentState::Damaged("it ends before the footer".into()),
    };
    for c in &mut out.channels {
        c.before = c.before.max(c.newest);
    }
    Ok(SegmentReport {
        path: segment.into(),
        messages,
        duplicates,
        state,
    })
}

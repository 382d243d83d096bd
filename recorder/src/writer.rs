//! The MCAP writer: one channel per topic, JSON messages, small chunks.
//!
//! ```no_run
//! # fn main() -> Result<(), recorder::RecorderError> {
//! use rover_config::Compression;
//! use recorder::McapRecorder;
//!
//! let mut rec = McapRecorder::create("runs/demo.mcap".as_ref(), Compression::Zstd, 256)?;
//! let state = rec.add_topic::<shm_types::State>(shm_types::STATE.name)?;
//! # let sample = recorder::samples::state(0);
//! rec.write(state, 1_000, sample.header.stamp_ns, 0, &sample)?;
//! rec.finish()?;
//! # Ok(()) }
//! ```
//!
//! # Crash safety
//! Messages go into a chunk that is closed when it holds `chunk_kib` KiB of uncompressed
//! records, when [`McapRecorder::flush`] is called, or when the log time has advanced by the
//! flush interval (1 s by default) since the last close (a recorder of
//! [`McapRecorder::create_segment_manual`]: only by `flush`). After a flush everything written
//! is in the operating system's hands (written, not fsynced); a chunk closed by size may still
//! be partly in the file's buffer. A killed recorder loses what it wrote since its last flush,
//! and [`crate::read_trace`] returns every complete chunk. [`McapRecorder::finish`] writes the summary
//! (indexes, statistics) and fsyncs. Dropping a recorder without `finish` also writes the summary,
//! ignoring errors.
//!
//! # Segments
//! A file is created exclusively: [`McapRecorder::create`] refuses a path that exists, leaving
//! it untouched. [`McapRecorder::create_segment`] takes the first free segment of a recording
//! (`runs/latest.mcap`, `runs/latest.mcap.part1`, ...; see [`crate::segment`]), so a restarted
//! recorder writes beside what its predecessor wrote, and [`crate::finalize`] joins them.

use std::collections::BTreeMap;
use std::fmt;
use std::fs::File;
use std::io::BufWriter;
use std::marker::PhantomData;
use std::mem::take;
use std::path::{Path, PathBuf};
use std::time::Duration;

use iceoryx2::prelude::ZeroCopySend;
use mcap::records::{MessageHeader, Metadata};
use schemars::JsonSchema;
use serde::Serialize;

use crate::error::RecorderError;
use crate::schema::{
    MESSAGE_ENCODING, SCHEMA_ENCODING, has_rows, json_schema_for, to_recorded_json,
};

/// Default flush interval in log time.
pub const DEFAULT_FLUSH_INTERVAL: Duration = Duration::from_secs(1);

/// Name of the metadata record that describes the run (see [`McapRecorder::write_metadata`]).
pub const RUN_METADATA: &str = "rover.run";

/// Name of the metadata record a recorder writes when it finishes its segment: per topic,
/// `dropped.<topic>`, the samples overwritten in its buffer before it read them.
pub const RECORDER_METADATA: &str = "rover.recorder";
/// Key prefix of [`RECORDER_METADATA`]'s counts.
pub const DROPPED_PREFIX: &str = "dropped.";

/// A channel of a [`McapRecorder`], typed by its payload so a sample cannot be written to
/// another topic's channel.
pub struct ChannelId<T> {
    id: u16,
    _payload: PhantomData<fn(&T)>,
}

impl<T> ChannelId<T> {
    /// The MCAP channel id.
    pub fn id(self) -> u16 {
        self.id
    }
}

impl<T> Clone for ChannelId<T> {
    fn clone(&self) -> Self {
        *self
    }
}
impl<T> Copy for ChannelId<T> {}
impl<T> PartialEq for ChannelId<T> {
    fn eq(&self, other: &Self) -> bool {
        self.id == other.id
    }
}
impl<T> Eq for ChannelId<T> {}
impl<T> fmt::Debug for ChannelId<T> {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "ChannelId({})", self.id)
    }
}

/// A channel of JSON documents written as given ([`McapRecorder::add_json_channel`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct JsonChannel {
    id: u16,
}

/// What [`McapRecorder::finish`] wrote.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Recorded {
    /// The file.
    pub path: PathBuf,
    /// Messages per topic (every added topic, including those that got none).
    pub messages: BTreeMap<String, u64>,
    /// Messages per topic that held a non-finite number, recorded as `null` (topics with none
    /// are left out). Producers should flag bad values instead: any entry here deserves a look.
    pub non_finite: BTreeMap<String, u64>,
    /// File size (bytes).
    pub bytes: u64,
}

/// Writes samples to one MCAP file. See the [module docs](self).
pub struct McapRecorder {
    path: PathBuf,
    writer: mcap::Writer<BufWriter<File>>,
    /// The channels by id.
    channels: BTreeMap<u16, Channel>,
    /// Reused JSON buffers: the recorded JSON, and serde's output when they differ.
    json: Vec<u8>,
    scratch: Vec<u8>,
    /// JSON bytes written so far.
    payload_bytes: u64,
    flush_interval_ns: Option<u64>,
    /// Log time of the last flush, or of the first message after it.
    last_flush_ns: Option<u64>,
    /// Target uncompressed size of a chunk (bytes).
    chunk_bytes: u64,
    /// JSON bytes written since the last flush.
    open_bytes: u64,
}

/// What the recorder keeps per channel.
#[derive(Debug)]
struct Channel {
    topic: String,
    messages: u64,
    non_finite: u64,
    /// The payload has arrays of arrays, recorded as rows (see [`crate::schema`]).
    rows: bool,
}

impl fmt::Debug for McapRecorder {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.debug_struct("McapRecorder")
            .field("path", &self.path)
            .field("channels", &self.channels)
            .field("flush_interval_ns", &self.flush_interval_ns)
            .finish_non_exhaustive()
    }
}

impl McapRecorder {
    /// Creates the file at `path`, creating its directory, with chunks of `chunk_kib` KiB of
    /// uncompressed records compressed by `compression`. A file that exists already is left
    /// untouched and refused ([`RecorderError::Exists`]).
    pub fn create(
        path: &Path,
        compression: rover_config::Compression,
        chunk_kib: u64,
    ) -> Result<Self, RecorderError> {
        Self::create_with(path, compression, chunk_kib, true)
    }

    fn create_with(
        path: &Path,
        compression: rover_config::Compression,
        chunk_kib: u64,
        auto_close: bool,
    ) -> Result<Self, RecorderError> {
        if chunk_kib == 0 {
            return Err(RecorderError::ChunkSize { path: path.into() });
        }
        let file = create_new(path)?;
        let mut options = write_options(compression, chunk_kib);
        if !auto_close {
            options = options.chunk_size(None);
        }
        let writer =
            options
                .create(BufWriter::new(file))
                .map_err(|source| RecorderError::Mcap {
                    path: path.into(),
                    operation: "header".into(),
                    source,
                })?;
        Ok(Self {
            path: path.into(),
            writer,
            channels: BTreeMap::new(),
            json: Vec::with_capacity(8192),
            scratch: Vec::with_capacity(8192),
            payload_bytes: 0,
            flush_interval_ns: auto_close.then_some(DEFAULT_FLUSH_INTERVAL.as_nanos() as u64),
            last_flush_ns: None,
            chunk_bytes: chunk_kib.saturating_mul(1024),
            open_bytes: 0,
        })
    }

    /// Creates the first segment of the recording at `path` that does not exist yet
    /// ([`crate::segment_path`] `k` = 0, 1, ...), so that a restarted recorder never touches
    /// what an earlier one wrote. Creation is exclusive: a segment taken by a concurrent
    /// recorder is skipped. [`path`](Self::path) tells which segment it is.
    pub fn create_segment(
        path: &Path,
        compression: rover_config::Compression,
        chunk_kib: u64,
    ) -> Result<Self, RecorderError> {
        Self::segment_with(path, compression, chunk_kib, true)
    }

    /// [`create_segment`](Self::create_segment) whose chunks are closed only by
    /// [`flush`](Self::flush): the caller knows, after each flush, that everything written
    /// before it is in the file, and [`chunk_full`](Self::chunk_full) tells it when a chunk
    /// has reached its size.
    pub fn create_segment_manual(
        path: &Path,
        compression: rover_config::Compression,
        chunk_kib: u64,
    ) -> Result<Self, RecorderError> {
        Self::segment_with(path, compression, chunk_kib, false)
    }

    fn segment_with(
        path: &Path,
        compression: rover_config::Compression,
        chunk_kib: u64,
        auto_close: bool,
    ) -> Result<Self, RecorderError> {
        let mut k = 0;
        loop {
            let at = crate::segment_path(path, k);
            match Self::create_with(&at, compression, chunk_kib, auto_close) {
                Err(RecorderError::Exists { .. }) if k < MAX_SEGMENTS => k += 1,
                other => return other,
            }
        }
    }

    /// The file being written.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// Closes the open chunk whenever the log time has advanced by `interval` since the last
    /// close (`None`: only by size and by [`flush`](Self::flush)).
    pub fn set_flush_interval(&mut self, interval: Option<Duration>) {
        self.flush_interval_ns = interval.map(|d| d.as_nanos().min(u64::MAX as u128) as u64);
    }

    /// Adds a channel for `topic` carrying `T`, whose schema name is `T`'s iceoryx2 type name
    /// (`rover.State.v1`, ...).
    pub fn add_topic<T: Serialize + JsonSchema + ZeroCopySend>(
        &mut self,
        topic: &str,
    ) -> Result<ChannelId<T>, RecorderError> {
        // SAFETY: `type_name` is unsafe only because implementors promise a layout; calling it
        // reads a `&'static str` and has no precondition.
        let name = unsafe { <T as ZeroCopySend>::type_name() };
        self.add_topic_named::<T>(topic, name)
    }

    /// Adds a channel for `topic` carrying `T`, with an explicit schema name.
    pub fn add_topic_named<T: Serialize + JsonSchema>(
        &mut self,
        topic: &str,
        schema_name: &str,
    ) -> Result<ChannelId<T>, RecorderError> {
        let schema = json_schema_for::<T>();
        let rows = has_rows(&schema);
        let id = self.add_channel(topic, schema_name, &schema.to_string(), rows)?;
        Ok(ChannelId {
            id,
            _payload: PhantomData,
        })
    }

    /// Adds a channel for `topic` whose messages are JSON documents of the JSON schema
    /// `schema` called `schema_name` (such as Foxglove's `foxglove.FrameTransforms`), written
    /// as given by [`write_json`](Self::write_json).
    pub fn add_json_channel(
        &mut self,
        topic: &str,
        schema_name: &str,
        schema: &str,
    ) -> Result<JsonChannel, RecorderError> {
        let id = self.add_channel(topic, schema_name, schema, false)?;
        Ok(JsonChannel { id })
    }

    /// Adds the schema and the channel of `topic` (refusing a topic it has already), and
    /// returns the channel id; `rows`: its messages are rewritten with rows (see [`crate::schema`]).
    fn add_channel(
        &mut self,
        topic: &str,
        schema_name: &str,
        schema: &str,
        rows: bool,
    ) -> Result<u16, RecorderError> {
        if self.channels.values().any(|c| c.topic == topic) {
            return Err(RecorderError::DuplicateTopic {
                path: self.path.clone(),
                topic: topic.into(),
            });
        }
        let schema_id = self
            .writer
            .add_schema(schema_name, SCHEMA_ENCODING, schema.as_bytes())
            .map_err(|source| self.mcap_error(format!("schema of `{topic}`"), source))?;
        let id = self
            .writer
            .add_channel(schema_id, topic, MESSAGE_ENCODING, &BTreeMap::new())
            .map_err(|source| self.mcap_error(format!("channel `{topic}`"), source))?;
        self.channels.insert(
            id,
            Channel {
                topic: topic.to_owned(),
                messages: 0,
                non_finite: 0,
                rows,
            },
        );
        Ok(id)
    }

    /// Writes one JSON document to a channel of [`add_json_channel`](Self::add_json_channel),
    /// with the times and sequence number of [`write`](Self::write).
    pub fn write_json(
        &mut self,
        channel: JsonChannel,
        log_time_ns: u64,
        publish_time_ns: u64,
        sequence: u32,
        json: &[u8],
    ) -> Result<(), RecorderError> {
        let header = MessageHeader {
            channel_id: channel.id,
            sequence,
            log_time: log_time_ns,
            publish_time: publish_time_ns,
        };
        if let Err(source) = self.writer.write_to_known_channel(&header, json) {
            let operation = format!("message on `{}`", self.topic(channel.id));
            return Err(self.mcap_error(operation, source));
        }
        if let Some(c) = self.channels.get_mut(&channel.id) {
            c.messages += 1;
            c.non_finite += u64::from(has_null(json));
        }
        self.payload_bytes += json.len() as u64;
        self.open_bytes += json.len() as u64;
        match (self.flush_interval_ns, self.last_flush_ns) {
            (_, None) => self.last_flush_ns = Some(log_time_ns),
            (Some(interval), Some(last)) if log_time_ns.saturating_sub(last) >= interval => {
                self.flush()?;
                self.last_flush_ns = Some(log_time_ns);
            }
            _ => {}
        }
        Ok(())
    }

    /// Writes one sample as JSON. `log_time_ns` is its place on the run's timeline (see the
    /// crate docs), `publish_time_ns` the sample's own stamp; `sequence` is the MCAP sequence
    /// number.
    pub fn write<T: Serialize>(
        &mut self,
        channel: ChannelId<T>,
        log_time_ns: u64,
        publish_time_ns: u64,
        sequence: u32,
        sample: &T,
    ) -> Result<(), RecorderError> {
        // The reused buffers are taken out for the write and put back: no allocation.
        let (mut json, mut scratch) = (take(&mut self.json), take(&mut self.scratch));
        let rows = self.channels.get(&channel.id).is_some_and(|c| c.rows);
        let done = match to_recorded_json(sample, rows, &mut scratch, &mut json) {
            Ok(()) => {
                let id = JsonChannel { id: channel.id };
                self.write_json(id, log_time_ns, publish_time_ns, sequence, &json)
            }
            Err(source) => Err(RecorderError::Serialize {
                path: self.path.clone(),
                topic: self.topic(channel.id).to_owned(),
                source,
            }),
        };
        (self.json, self.scratch) = (json, scratch);
        done
    }

    /// Writes a metadata record (`name` and string pairs), e.g. [`RUN_METADATA`] with the
    /// controller mode (`controller_mode`), the seed (`seed`), the launch file's path
    /// (`launch_path`) and text (`launch_toml`). Closes the open chunk first and flushes after,
    /// so the record survives a crash. Viewers show it in their metadata panel.
    pub fn write_metadata(
        &mut self,
        name: &str,
        metadata: BTreeMap<String, String>,
    ) -> Result<(), RecorderError> {
        let record = Metadata {
            name: name.to_owned(),
            metadata,
        };
        self.writer
            .write_metadata(&record)
            .map_err(|source| self.mcap_error(format!("metadata `{name}`"), source))?;
        self.flush()
    }

    /// Closes the open chunk and hands everything written so far to the operating system: the
    /// crash-safe point.
    pub fn flush(&mut self) -> Result<(), RecorderError> {
        self.writer
            .flush()
            .map_err(|source| self.mcap_error("flush".into(), source))?;
        self.last_flush_ns = None;
        self.open_bytes = 0;
        Ok(())
    }

    /// Whether the JSON written since the last [`flush`](Self::flush) has reached the chunk
    /// size.
    pub fn chunk_full(&self) -> bool {
        self.open_bytes >= self.chunk_bytes
    }

    /// Whether anything was written since the last [`flush`](Self::flush).
    pub fn has_unflushed(&self) -> bool {
        self.open_bytes > 0
    }

    /// Messages written so far, over all topics.
    pub fn messages(&self) -> u64 {
        self.channels.values().map(|c| c.messages).sum()
    }

    /// JSON payload bytes written so far (before compression).
    pub fn payload_bytes(&self) -> u64 {
        self.payload_bytes
    }

    /// Writes the summary section and the footer, and syncs the file to disk.
    pub fn finish(mut self) -> Result<Recorded, RecorderError> {
        self.writer
            .finish()
            .map_err(|source| self.mcap_error("summary".into(), source))?;
        let Self {
            path,
            writer,
            channels,
            ..
        } = self;
        let file = writer
            .into_inner()
            .into_inner()
            .map_err(|e| RecorderError::Sync {
                path: path.clone(),
                source: e.into_error(),
            })?;
        let sync = |source| RecorderError::Sync {
            path: path.clone(),
            source,
        };
        file.sync_all().map_err(sync)?;
        let bytes = file.metadata().map_err(sync)?.len();
        Ok(Recorded {
            messages: channels
                .values()
                .map(|c| (c.topic.clone(), c.messages))
                .collect(),
            non_finite: channels
                .into_values()
                .filter(|c| c.non_finite > 0)
                .map(|c| (c.topic, c.non_finite))
                .collect(),
            bytes,
            path,
        })
    }

    fn topic(&self, id: u16) -> &str {
        self.channels.get(&id).map_or("?", |c| c.topic.as_str())
    }

    fn mcap_error(&self, operation: String, source: mcap::McapError) -> RecorderError {
        RecorderError::Mcap {
            path: self.path.clone(),
            operation,
            source,
        }
    }
}

/// Segments probed by [`McapRecorder::create_segment`] before it gives up.
const MAX_SEGMENTS: u64 = 100_000;

/// Creates `path` exclusively (never an existing file), creating its directory.
pub(crate) fn create_new(path: &Path) -> Result<File, RecorderError> {
    if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
        std::fs::create_dir_all(dir).map_err(|source| RecorderError::CreateDir {
            path: dir.into(),
            source,
        })?;
    }
    File::create_new(path).map_err(|source| {
        // A directory in the way is a bad path, not a recording to protect.
        if source.kind() == std::io::ErrorKind::AlreadyExists && !path.is_dir() {
            RecorderError::Exists { path: path.into() }
        } else {
            RecorderError::CreateFile {
                path: path.into(),
                source,
            }
        }
    })
}

/// The writer options of every file this crate writes.
pub(crate) fn write_options(
    compression: rover_config::Compression,
    chunk_kib: u64,
) -> mcap::WriteOptions {
    let compression = match compression {
        rover_config::Compression::Zstd => Some(mcap::Compression::Zstd),
        rover_config::Compression::Lz4 => Some(mcap::Compression::Lz4),
        rover_config::Compression::None => None,
    };
    mcap::WriteOptions::new()
        .compression(compression)
        // zstd level 1: a third less CPU than the default level 3 on our JSON, and no
        // larger (measured on synthetic ground truth). For lz4, levels below 3 are all its
        // default fast mode.
        .compression_level(1)
        .chunk_size(Some(chunk_kib.saturating_mul(1024)))
        // zstd would otherwise start one compression thread per CPU, competing with the
        // control processes; a chunk of a few hundred KiB compresses in well under 1 ms.
        .compression_threads(0)
}

/// Whether serde_json's output holds a `null` value. The payloads have no optional fields, so a
/// null is a non-finite number. Keys never contain `:`, `[` or `,`, so the preceding byte tells a
/// value from a key that happens to contain "null".
fn has_null(json: &[u8]) -> bool {
    // The str searcher is several times faster than a scan of byte windows.
    std::str::from_utf8(json)
        .is_ok_and(|s| s.contains(":null") || s.contains("[null") || s.contains(",null"))
}

#[cfg(test)]
mod tests {
    #[test]
    fn nulls_are_told_from_keys() {
        assert!(super::has_null(br#"{"a":null}"#));
        assert!(super::has_null(br#"{"a":[1,null]}"#));
        assert!(super::has_null(br#"{"a":[null]}"#));
        assert!(!super::has_null(br#"{"nullable":1,"x_null":2}"#));
    }
}

//! Reading recordings back, including those whose writer was killed.
//!
//! ```no_run
//! # fn main() -> Result<(), recorder::ReadError> {
//! let trace = recorder::read_trace("runs/latest.mcap".as_ref())?;
//! if let Some(damage) = &trace.damage {
//!     eprintln!("incomplete recording: {damage}");
//! }
//! let ticks = trace.check_ticks(shm_types::STATE.name);
//! assert!(ticks.is_contiguous(), "{ticks:?}");
//! # Ok(()) }
//! ```
//!
//! The file is read front to back with mcap's linear reader, never through the summary, so a file
//! without summary or footer reads the same as a finished one. Each chunk is decompressed and its
//! CRC checked before any of its records is used: a chunk cut short (the one a killed writer had
//! open, or the end of a truncated copy) contributes nothing, and every chunk before it
//! contributes everything. Whatever stopped the reading is reported in [`Trace::damage`], not as
//! an error: only a file that is not MCAP at all, or whose intact records make no sense, fails.
//!
//! These functions read one file. A recording in several segments (see [`crate::segment`]) reads
//! whole once [`crate::finalize`] has joined them: it streams each segment through
//! [`scan_trace`] and keeps exactly what this reader returns.

use std::collections::BTreeMap;
use std::io::{BufReader, Read};
use std::path::{Path, PathBuf};

use mcap::records::Record;
use mcap::sans_io::{LinearReadEvent, LinearReader, LinearReaderOptions};
use serde_json::Value;

use crate::error::ReadError;
use crate::schema::{MESSAGE_ENCODING, Rows, SCHEMA_ENCODING};
use crate::ticks::TickReport;

/// A channel as recorded: topic, encodings and schema.
#[derive(Debug, Clone, PartialEq)]
pub struct ChannelInfo {
    /// MCAP channel id.
    pub id: u16,
    /// Topic name (`rover/state`, ...).
    pub topic: String,
    /// Message encoding (`json`).
    pub message_encoding: String,
    /// Schema name (`rover.State.v1`, ...); empty without a schema.
    pub schema_name: String,
    /// Schema encoding (`jsonschema`); empty without a schema.
    pub schema_encoding: String,
    /// The schema, parsed, if it is a `jsonschema` that parses.
    pub schema: Option<Value>,
    /// Where the recorded JSON has rows, from the schema.
    rows: Rows,
    /// The schema as recorded (empty without a schema).
    schema_data: Vec<u8>,
    /// The channel's metadata as recorded.
    metadata: BTreeMap<String, String>,
}

impl ChannelInfo {
    /// Turns a message as recorded into serde's JSON of its Rust type: the rows that stand for
    /// the inner arrays of nested arrays (see [`crate::schema`]) become arrays again.
    /// [`read_trace`] does this already; [`scan_trace`] hands over the recorded bytes.
    pub fn unwrap_rows(&self, value: &mut Value) {
        self.rows.unwrap(value);
    }

    /// The schema's bytes as recorded (empty without a schema).
    pub fn schema_data(&self) -> &[u8] {
        &self.schema_data
    }

    /// The channel's metadata as recorded (the recorder writes none).
    pub fn metadata(&self) -> &BTreeMap<String, String> {
        &self.metadata
    }
}

/// A metadata record.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct MetadataRecord {
    /// Record name ([`crate::RUN_METADATA`], ...).
    pub name: String,
    /// Its key–value pairs.
    pub entries: BTreeMap<String, String>,
}

/// One message as [`scan_trace`] hands it over, borrowed from the reader: the JSON as recorded
/// (see [`ChannelInfo::unwrap_rows`]).
#[derive(Debug, Clone, Copy)]
pub struct RawMessage<'a> {
    /// Its channel.
    pub channel: &'a ChannelInfo,
    /// MCAP sequence number.
    pub sequence: u32,
    /// Receive time (ns).
    pub log_time_ns: u64,
    /// The sample's own stamp (ns).
    pub publish_time_ns: u64,
    /// The JSON bytes.
    pub data: &'a [u8],
}

/// What [`scan_trace`] found besides the messages.
#[derive(Debug, Clone, PartialEq)]
pub struct ScanOutcome {
    /// The writer finished the file: footer and end magic were read, nothing was damaged.
    pub complete: bool,
    /// Why reading stopped before the end, if it did (killed writer, truncated file, bad CRC).
    pub damage: Option<String>,
    /// Channels by id.
    pub channels: BTreeMap<u16, ChannelInfo>,
    /// Metadata records, in file order.
    pub metadata: Vec<MetadataRecord>,
    /// Messages handed to the callback.
    pub messages: u64,
}

/// Streams every readable message of the file at `path` to `on_message`, in file order, without
/// keeping them: for files too large for [`read_trace`]. Stops at the first error of the callback.
pub fn scan_trace<E: From<ReadError>>(
    path: &Path,
    on_message: impl FnMut(RawMessage<'_>) -> Result<(), E>,
) -> Result<ScanOutcome, E> {
    let io = |source| ReadError::Io {
        path: path.into(),
        source,
    };
    // Streamed: any size, but only a regular file (a FIFO or a device is refused at once).
    let file = rover_config::input::open_regular(path, u64::MAX).map_err(io)?;
    let size = file.metadata().map_err(io)?.len();
    scan(BufReader::new(file), path, size, on_message)
}

/// Messages of one topic.
#[derive(Debug, Clone, PartialEq)]
pub struct TopicTrace {
    /// Its channel.
    pub channel: ChannelInfo,
    /// Its messages, in file order.
    pub messages: Vec<TraceMessage>,
}

/// One recorded message, parsed.
#[derive(Debug, Clone, PartialEq)]
pub struct TraceMessage {
    /// Receive time (ns).
    pub log_time_ns: u64,
    /// The sample's own stamp (ns).
    pub publish_time_ns: u64,
    /// MCAP sequence number.
    pub sequence: u32,
    /// The payload.
    pub value: Value,
}

/// A whole recording in memory, by topic.
#[derive(Debug, Clone, PartialEq)]
pub struct Trace {
    /// The file read.
    pub path: PathBuf,
    /// The writer finished the file (see [`ScanOutcome::complete`]).
    pub complete: bool,
    /// Why reading stopped before the end, if it did.
    pub damage: Option<String>,
    /// Topics by name, each with its messages (topics without messages included).
    pub topics: BTreeMap<String, TopicTrace>,
    /// Metadata records, in file order.
    pub metadata: Vec<MetadataRecord>,
}

/// The largest file [`read_trace`] holds in memory (bytes); [`scan_trace`] streams any size.
pub const MAX_IN_MEMORY_BYTES: u64 = 2 << 30;

/// Reads every readable message of the file at `path` (see the [module docs](self)): a regular
/// file of at most [`MAX_IN_MEMORY_BYTES`].
pub fn read_trace(path: &Path) -> Result<Trace, ReadError> {
    let io = |source| ReadError::Io {
        path: path.into(),
        source,
    };
    let file = rover_config::input::open_regular(path, MAX_IN_MEMORY_BYTES).map_err(io)?;
    let size = file.metadata().map_err(io)?.len();
    Trace::from_reader(BufReader::new(file), path, size)
}

/// Reads a recording held in memory (a copy, a truncated prefix, ...).
pub fn read_trace_bytes(bytes: &[u8]) -> Result<Trace, ReadError> {
    Trace::from_reader(bytes, Path::new("<memory>"), bytes.len() as u64)
}

impl Trace {
    fn from_reader(input: impl Read, path: &Path, size: u64) -> Result<Self, ReadError> {
        let mut topics: BTreeMap<String, TopicTrace> = BTreeMap::new();
        let outcome = scan(input, path, size, |m: RawMessage<'_>| {
            let mut value =
                serde_json::from_slice(m.data).map_err(|source| ReadError::Payload {
                    path: path.into(),
                    topic: m.channel.topic.clone(),
                    sequence: m.sequence,
                    source,
                })?;
            m.channel.unwrap_rows(&mut value);
            let message = TraceMessage {
                log_time_ns: m.log_time_ns,
                publish_time_ns: m.publish_time_ns,
                sequence: m.sequence,
                value,
            };
            topic_entry(&mut topics, m.channel).messages.push(message);
            Ok::<_, ReadError>(())
        })?;
        for channel in outcome.channels.values() {
            topic_entry(&mut topics, channel);
        }
        Ok(Self {
            path: path.into(),
            complete: outcome.complete,
            damage: outcome.damage,
            topics,
            metadata: outcome.metadata,
        })
    }

    /// Message count per topic.
    pub fn counts(&self) -> BTreeMap<&str, usize> {
        self.topics
            .iter()
            .map(|(name, t)| (name.as_str(), t.messages.len()))
            .collect()
    }

    /// Messages of `topic` (empty if it was not recorded).
    pub fn messages(&self, topic: &str) -> &[TraceMessage] {
        self.topics.get(topic).map_or(&[], |t| &t.messages)
    }

    /// The `header.tick` of every message of `topic` that has one, in file order.
    pub fn ticks(&self, topic: &str) -> Vec<u64> {
        self.messages(topic).iter().filter_map(tick_of).collect()
    }

    /// Counts, gaps and duplicates of the ticks of `topic`.
    pub fn check_ticks(&self, topic: &str) -> TickReport {
        TickReport::from_ticks(self.messages(topic).iter().map(tick_of))
    }

    /// Entries of the last metadata record called `name`.
    pub fn metadata(&self, name: &str) -> Option<&BTreeMap<String, String>> {
        self.metadata
            .iter()
            .rev()
            .find(|m| m.name == name)
            .map(|m| &m.entries)
    }
}

fn tick_of(message: &TraceMessage) -> Option<u64> {
    message
        .value
        .pointer("/header/tick")
        .and_then(Value::as_u64)
}

fn topic_entry<'t>(
    topics: &'t mut BTreeMap<String, TopicTrace>,
    channel: &ChannelInfo,
) -> &'t mut TopicTrace {
    topics
        .entry(channel.topic.clone())
        .or_insert_with(|| TopicTrace {
            channel: channel.clone(),
            messages: Vec::new(),
        })
}

/// Largest record (or decompressed chunk) accepted, unless the file is larger.
const RECORD_LENGTH_LIMIT: usize = 1 << 30;

/// The reading loop shared by [`scan_trace`] and [`Trace`].
fn scan<E: From<ReadError>>(
    mut input: impl Read,
    path: &Path,
    size: u64,
    mut on_message: impl FnMut(RawMessage<'_>) -> Result<(), E>,
) -> Result<ScanOutcome, E> {
    let mut reader = LinearReader::new_with_options(
        LinearReaderOptions::default()
            .with_emit_chunks(false)
            .with_prevalidate_chunk_crcs(true)
            // A torn length field must not allocate without bound. Chunks are far smaller than
            // this, but a decompressed chunk may be larger than the whole (compressed) file.
            .with_record_length_limit(
                usize::try_from(size)
                    .unwrap_or(usize::MAX)
                    .max(RECORD_LENGTH_LIMIT),
            ),
    );
    let mut schemas: BTreeMap<u16, (String, String, Option<Value>, Vec<u8>)> = BTreeMap::new();
    let mut outcome = ScanOutcome {
        complete: false,
        damage: None,
        channels: BTreeMap::new(),
        metadata: Vec::new(),
        messages: 0,
    };
    let mut records = 0u64;
    let mut bytes_read = 0u64;
    let mut in_summary = false;
    let mut footer = false;
    let stop = loop {
        let event = match reader.next_event() {
            None => break None,
            Some(Ok(event)) => event,
            Some(Err(e)) => break Some(e),
        };
        let (opcode, data) = match event {
            LinearReadEvent::ReadRequest(n) => {
                let got =
                    read_some(&mut input, reader.insert(n)).map_err(|source| ReadError::Io {
                        path: path.into(),
                        source,
                    })?;
                bytes_read += got as u64;
                reader.notify_read(got);
                continue;
            }
            LinearReadEvent::Record { opcode, data } => (opcode, data),
        };
        let record = match mcap::parse_record(opcode, data) {
            Ok(record) => record,
            Err(e) => break Some(e),
        };
        records += 1;
        match record {
            // The summary section repeats schemas and channels; the data section has them all.
            Record::Schema { header, data } if !in_summary => {
                let schema = (header.encoding == SCHEMA_ENCODING)
                    .then(|| serde_json::from_slice(&data).ok())
                    .flatten();
                schemas.insert(
                    header.id,
                    (header.name, header.encoding, schema, data.into_owned()),
                );
            }
            Record::Channel(channel) if !in_summary => {
                if channel.message_encoding != MESSAGE_ENCODING {
                    return Err(ReadError::Encoding {
                        path: path.into(),
                        topic: channel.topic,
                        encoding: channel.message_encoding,
                    }
                    .into());
                }
                let (schema_name, schema_encoding, schema, schema_data) =
                    schemas.get(&channel.schema_id).cloned().unwrap_or_default();
                let rows = schema.as_ref().map(Rows::of_schema).unwrap_or_default();
                outcome.channels.insert(
                    channel.id,
                    ChannelInfo {
                        id: channel.id,
                        topic: channel.topic,
                        message_encoding: channel.message_encoding,
                        schema_name,
                        schema_encoding,
                        schema,
                        rows,
                        schema_data,
                        metadata: channel.metadata,
                    },
                );
            }
            Record::Message { header, data } => {
                let Some(channel) = outcome.channels.get(&header.channel_id) else {
                    return Err(ReadError::UnknownChannel {
                        path: path.into(),
                        channel: header.channel_id,
                    }
                    .into());
                };
                on_message(RawMessage {
                    channel,
                    sequence: header.sequence,
                    log_time_ns: header.log_time,
                    publish_time_ns: header.publish_time,
                    data: &data,
                })?;
                outcome.messages += 1;
            }
            Record::Metadata(m) if !in_summary => outcome.metadata.push(MetadataRecord {
                name: m.name,
                entries: m.metadata,
            }),
            Record::DataEnd(_) => in_summary = true,
            Record::Footer(_) => footer = true,
            _ => {}
        }
    };
    match stop {
        None => outcome.complete = footer,
        Some(mcap::McapError::BadMagic) if records == 0 => {
            return Err(ReadError::NotMcap { path: path.into() }.into());
        }
        Some(e) => {
            outcome.damage = Some(format!(
                "{e} (reading stopped after {bytes_read} of {size} bytes; \
                 {} messages before that point are kept)",
                outcome.messages
            ))
        }
    }
    Ok(outcome)
}

/// `read` that retries on interruption; 0 means end of file.
fn read_some(input: &mut impl Read, buf: &mut [u8]) -> std::io::Result<usize> {
    loop {
        match input.read(buf) {
            Err(e) if e.kind() == std::io::ErrorKind::Interrupted => continue,
            other => return other,
        }
    }
}

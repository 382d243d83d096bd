//! MCAP recording of the stack's samples, and reading recordings back.
//!
//! ```no_run
//! # fn main() -> Result<(), Box<dyn std::error::Error>> {
//! use recorder::{McapRecorder, read_trace};
//! use rover_config::Compression;
//!
//! let path = std::path::Path::new("runs/demo.mcap");
//! let mut rec = McapRecorder::create(path, Compression::Zstd, 256)?;
//! let state = rec.add_topic::<shm_types::State>(shm_types::STATE.name)?;
//! let sample = recorder::samples::state(0);
//! rec.write(state, /* received */ 1_000, sample.header.stamp_ns, 0, &sample)?;
//! rec.finish()?;
//!
//! let trace = read_trace(path)?;
//! assert_eq!(trace.ticks(shm_types::STATE.name), [0]);
//! # Ok(()) }
//! ```
//!
//! The format, for other tools: one channel per topic, message encoding `json`, schema encoding
//! `jsonschema` (draft-07, generated from the Rust type, named by its iceoryx2 type name such as
//! `rover.State.v1`), beside JSON channels of Foxglove's well-known schemas written as given
//! ([`McapRecorder::add_json_channel`]); `log_time` is the sample's place on the run's timeline
//! (ns since the Unix epoch: in lockstep the run's UTC start plus its tick's simulated time, in
//! real time the wall clock when the recorder received it), `publish_time` the sample's
//! `header.stamp_ns` (the producer's monotonic clock). The JSON is serde's, with two
//! adjustments that keep the schemas acceptable to Foxglove (see [`schema`]): non-finite numbers
//! are `null`, and the inner arrays of nested arrays are rows `{"values": [...]}`, which
//! [`read_trace`] turns back into arrays. Small chunks are closed often, so a killed recorder
//! loses only its last chunk; `mcap recover` or [`read_trace`] read such a file. This crate does
//! no IPC: the recorder process subscribes and calls [`McapRecorder::write`], which closes and
//! flushes the open chunk once it reaches its size or spans the flush interval of log time
//! ([`McapRecorder::flush`] does so at once).
//!
//! A recording is never overwritten: [`McapRecorder::create`] refuses an existing file. Each
//! recorder incarnation of a run takes its own segment with [`McapRecorder::create_segment`]
//! (`runs/latest.mcap`, then `runs/latest.mcap.part1`, ...: [`segment_path`], [`segments`]).
//! Once the run is over, [`finalize`] leaves a lone complete file as it is and otherwise writes
//! one complete file of every segment's completed chunks in place of the path, removing the
//! parts; before a run, [`clear`] removes the previous run's segments.
//!
//! - [`writer`] — [`McapRecorder`];
//! - [`reader`] — [`read_trace`], [`Trace`], [`scan_trace`] for large files;
//! - [`segment`] — [`segment_path`], [`segments`], [`finalize`], [`clear`]; [`attach`] adds
//!   files to a finished recording;
//! - [`ticks`] — [`TickReport`], one message per tick and none missing;
//! - [`compare`] — [`payloads_without_stamps`] for determinism checks;
//! - [`invariants`] — safety invariants of a recorded run (roll-back, deadline, restarts);
//! - [`schema`] — [`json_schema_for`];
//! - [`samples`] and [`throughput`] — synthetic samples and write measurements.

mod attach;
pub mod compare;
mod error;
pub mod invariants;
pub mod latency;
pub mod reader;
pub mod samples;
pub mod schema;
pub mod segment;
pub mod throughput;
pub mod ticks;
pub mod writer;

pub use attach::{Attachment, attach};
pub use compare::{Difference, WALL_CLOCK_FIELDS, first_difference, payloads_without_stamps};
pub use error::{ReadError, RecorderError};
pub use latency::{chain_latencies_us, hop_latencies_us};
pub use reader::{
    ChannelInfo, MetadataRecord, RawMessage, ScanOutcome, TopicTrace, Trace, TraceMessage,
    read_trace, read_trace_bytes, scan_trace,
};
pub use schema::{MESSAGE_ENCODING, SCHEMA_ENCODING, json_schema_for};
pub use segment::{
    FinalizeAction, Finalized, RECORDING_METADATA, SegmentReport, SegmentState, clear, finalize,
    segment_path, segments,
};
pub use ticks::TickReport;
pub use writer::{
    ChannelId, DEFAULT_FLUSH_INTERVAL, DROPPED_PREFIX, JsonChannel, McapRecorder,
    RECORDER_METADATA, RUN_METADATA, Recorded,
};

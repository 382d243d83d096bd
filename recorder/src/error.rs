//! Error types, one per side: [`RecorderError`] for writing, [`ReadError`] for reading.

use std::path::PathBuf;

/// Why a recording operation failed. Every variant names the file (and the topic, where one is
/// involved), so a binary can report it without adding context.
#[derive(Debug, thiserror::Error)]
pub enum RecorderError {
    /// The directory that should hold the recording could not be created.
    #[error("cannot create the directory {path} for the MCAP recording: {source}")]
    CreateDir {
        /// The directory.
        path: PathBuf,
        /// The I/O error.
        source: std::io::Error,
    },
    /// The recording file could not be created.
    #[error("cannot create the MCAP file {path}: {source}")]
    CreateFile {
        /// The file.
        path: PathBuf,
        /// The I/O error.
        source: std::io::Error,
    },
    /// The recording file exists already: a recorder never truncates or overwrites a file.
    #[error(
        "the MCAP file {path} exists already; a recording is never overwritten \
         (recorder::clear removes a previous run's segments)"
    )]
    Exists {
        /// The file.
        path: PathBuf,
    },
    /// `chunk_kib` was zero.
    #[error("{path}: the MCAP chunk size must be at least 1 KiB (recorder.chunk_kib = 0)")]
    ChunkSize {
        /// The file.
        path: PathBuf,
    },
    /// A topic was added twice.
    #[error("{path}: topic `{topic}` was added twice")]
    DuplicateTopic {
        /// The file.
        path: PathBuf,
        /// The topic.
        topic: String,
    },
    /// A payload could not be serialised to JSON.
    #[error("{path}: cannot serialise a `{topic}` sample to JSON: {source}")]
    Serialize {
        /// The file.
        path: PathBuf,
        /// The topic.
        topic: String,
        /// The serialisation error.
        source: serde_json::Error,
    },
    /// The MCAP writer failed (usually an I/O error underneath).
    #[error("{path}: MCAP {operation} failed: {source}")]
    Mcap {
        /// The file.
        path: PathBuf,
        /// What was being done: "schema", "channel", "message on `rover/state`", "flush", ...
        operation: String,
        /// The writer's error.
        source: mcap::McapError,
    },
    /// Flushing or syncing the finished file failed.
    #[error("{path}: cannot write the end of the MCAP file to disk: {source}")]
    Sync {
        /// The file.
        path: PathBuf,
        /// The I/O error.
        source: std::io::Error,
    },
    /// No segment of a recording exists (see [`crate::finalize`]).
    #[error("no recording at {path} (neither the file nor any {path}.part<k> segment exists)")]
    NoRecording {
        /// The recording's path.
        path: PathBuf,
    },
    /// Two segments of a recording record one topic with different schemas.
    #[error("{path}: topic `{topic}` does not match its channel in an earlier segment: {detail}")]
    TopicMismatch {
        /// The later segment.
        path: PathBuf,
        /// The topic.
        topic: String,
        /// What differs (schema name, schema text or encoding).
        detail: String,
    },
    /// A segment could not be read (damage after its start is not an error; see [`ReadError`]).
    #[error(transparent)]
    Read(#[from] ReadError),
    /// Listing the directory that holds a recording's segments failed.
    #[error("cannot list the directory {path} for the recording's segments: {source}")]
    ListDir {
        /// The directory.
        path: PathBuf,
        /// The I/O error.
        source: std::io::Error,
    },
    /// A file could not be removed.
    #[error("cannot remove {path}: {source}")]
    Remove {
        /// The file.
        path: PathBuf,
        /// The I/O error.
        source: std::io::Error,
    },
    /// The finalized recording could not be moved into place.
    #[error("cannot rename {from} to {to}: {source}")]
    Rename {
        /// The temporary file.
        from: PathBuf,
        /// The recording's path.
        to: PathBuf,
        /// The I/O error.
        source: std::io::Error,
    },
}

/// Why a recording could not be read at all. Damage after the start of the file (a writer that
/// was killed, a truncated copy) is not an error: the trace holds what came before it and says
/// what stopped the reading (see [`crate::Trace::damage`]).
#[derive(Debug, thiserror::Error)]
pub enum ReadError {
    /// The file could not be opened or read.
    #[error("cannot read the MCAP file {path}: {source}")]
    Io {
        /// The file.
        path: PathBuf,
        /// The I/O error.
        source: std::io::Error,
    },
    /// The file does not start with the MCAP magic bytes.
    #[error("{path} is not an MCAP file (it does not start with the MCAP magic bytes)")]
    NotMcap {
        /// The file.
        path: PathBuf,
    },
    /// A channel uses a message encoding other than `json`.
    #[error("{path}: topic `{topic}` has message encoding `{encoding}`; only `json` is read")]
    Encoding {
        /// The file.
        path: PathBuf,
        /// The topic.
        topic: String,
        /// Its message encoding.
        encoding: String,
    },
    /// A message in an intact chunk is not valid JSON.
    #[error("{path}: message {sequence} on `{topic}` is not valid JSON: {source}")]
    Payload {
        /// The file.
        path: PathBuf,
        /// The topic.
        topic: String,
        /// The message's sequence number.
        sequence: u32,
        /// The parse error.
        source: serde_json::Error,
    },
    /// A message refers to a channel that no earlier record defined.
    #[error("{path}: a message refers to channel {channel}, which was never defined")]
    UnknownChannel {
        /// The file.
        path: PathBuf,
        /// The channel id.
        channel: u16,
    },
}

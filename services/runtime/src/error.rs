use thiserror::Error;

/// The cause under a [`RuntimeError`]: the iceoryx2 error of the call that failed (each call has
/// its own error type), or the runtime's own reason.
pub type IpcSource = Box<dyn std::error::Error + Send + Sync + 'static>;

/// Failures of the shared-memory plumbing; every variant names the topic or node involved and
/// keeps the cause as its source (its message quotes it too, for a log line).
#[derive(Debug, Error)]
pub enum RuntimeError {
    /// The node could not be created.
    #[error("cannot create node `{node}`: {source}")]
    Node {
        /// Node name.
        node: String,
        /// Cause.
        #[source]
        source: IpcSource,
    },
    /// A service could not be opened or created.
    #[error("cannot open service `{service}`: {source}{hint}")]
    Service {
        /// Full service name.
        service: String,
        /// Cause.
        #[source]
        source: IpcSource,
        /// What usually causes it, for the reader ("" when nothing is known).
        hint: &'static str,
    },
    /// A port could not be created.
    #[error("cannot create {port} on `{service}`: {source}")]
    Port {
        /// Port kind.
        port: &'static str,
        /// Full service name.
        service: String,
        /// Cause.
        #[source]
        source: IpcSource,
    },
    /// Sending or receiving failed.
    #[error("{op} on `{service}` failed: {source}")]
    Io {
        /// Operation.
        op: &'static str,
        /// Full service name.
        service: String,
        /// Cause.
        #[source]
        source: IpcSource,
    },
    /// A sample failed validation.
    #[error("invalid sample on `{service}`: {message}")]
    BadSample {
        /// Full service name.
        service: String,
        /// What is wrong.
        message: String,
    },
    /// The process could not be restricted to the CPU cores it was given.
    #[error("cannot run on cores {cpus:?}: {message}")]
    Affinity {
        /// The cores asked for.
        cpus: Vec<u32>,
        /// Cause.
        message: String,
    },
    /// Waiting for the other processes to connect took too long.
    #[error("timed out waiting for {what}")]
    Timeout {
        /// What was awaited.
        what: String,
    },
}

use thiserror::Error;

/// Failures of the shared-memory plumbing; every variant names the topic or node involved.
#[derive(Debug, Error)]
pub enum RuntimeError {
    /// The node could not be created.
    #[error("cannot create node `{node}`: {message}")]
    Node {
        /// Node name.
        node: String,
        /// Cause.
        message: String,
    },
    /// A service could not be opened or created.
    #[error("cannot open service `{service}`: {message}")]
    Service {
        /// Full service name.
        service: String,
        /// Cause.
        message: String,
    },
    /// A port could not be created.
    #[error("cannot create {port} on `{service}`: {message}")]
    Port {
        /// Port kind.
        port: &'static str,
        /// Full service name.
        service: String,
        /// Cause.
        message: String,
    },
    /// Sending or receiving failed.
    #[error("{op} on `{service}` failed: {message}")]
    Io {
        /// Operation.
        op: &'static str,
        /// Full service name.
        service: String,
        /// Cause.
        message: String,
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

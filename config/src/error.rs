use thiserror::Error;

/// Why a launch description could not be used. Every variant names the file or the key.
#[derive(Debug, Error)]
pub enum ConfigError {
    /// The file could not be read.
    #[error("cannot read launch file {file}: {source}")]
    Read {
        /// The path as given.
        file: String,
        /// The OS error.
        source: std::io::Error,
    },
    /// TOML syntax error, unknown key or wrong type (the message carries line and key).
    #[error("invalid launch file {file}: {message}")]
    Parse {
        /// The path as given.
        file: String,
        /// The parser's message, with line, column and key.
        message: String,
    },
    /// A `--set` override is malformed or names an unknown key.
    #[error("invalid override `{overrides}`: {message}")]
    Override {
        /// The override(s) as given.
        overrides: String,
        /// What is wrong.
        message: String,
    },
    /// A value is out of its documented range.
    #[error("invalid launch file {file}: key `{key}`: {message}")]
    Invalid {
        /// The path as given.
        file: String,
        /// The dotted key.
        key: String,
        /// What is wrong.
        message: String,
    },
}

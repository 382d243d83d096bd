//! Errors of the simulator library: bad terrain files, unusable configurations, I/O.

use std::path::PathBuf;

/// Everything that can go wrong while building a world or writing a preview.
#[derive(Debug, thiserror::Error)]
pub enum SimError {
    /// A terrain file could not be read.
    #[error("{file}: cannot read terrain file: {source}")]
    Read {
        /// The file.
        file: PathBuf,
        /// The I/O error.
        source: std::io::Error,
    },
    /// A terrain file is malformed; `line` is 1-based (0 when the problem is the whole file).
    #[error("{}", fmt_file_line(file, *line, message))]
    TerrainFile {
        /// The file.
        file: PathBuf,
        /// 1-based line number (0: the whole file).
        line: usize,
        /// What is wrong.
        message: String,
    },
    /// A configuration value the simulator cannot use (the config's own validation passed).
    #[error("{key}: {message}")]
    Config {
        /// Dotted launch-file key.
        key: String,
        /// What is wrong.
        message: String,
    },
    /// The preview image could not be written.
    #[error("{file}: cannot write preview: {message}")]
    Preview {
        /// The file.
        file: PathBuf,
        /// What went wrong.
        message: String,
    },
}

fn fmt_file_line(file: &std::path::Path, line: usize, message: &str) -> String {
    if line == 0 {
        format!("{}: {message}", file.display())
    } else {
        format!("{}:{line}: {message}", file.display())
    }
}

impl SimError {
    pub(crate) fn file(file: &std::path::Path, line: usize, message: impl Into<String>) -> Self {
        SimError::TerrainFile {
            file: file.to_path_buf(),
            line,
            message: message.into(),
        }
    }
    pub(crate) fn config(key: &str, message: impl Into<String>) -> Self {
        SimError::Config {
            key: key.into(),
            message: message.into(),
        }
    }
}

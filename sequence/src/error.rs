//! Errors of sequence IO. Every variant names the file (and line or key where known).

use std::path::PathBuf;

/// Result alias for this crate.
pub type Result<T> = std::result::Result<T, Error>;

/// An error reading or writing a sequence.
#[derive(Debug, thiserror::Error)]
pub enum Error {
    /// Filesystem error on a named path.
    #[error("{path}: {source}")]
    Io {
        /// The file or directory.
        path: PathBuf,
        /// The underlying error.
        source: std::io::Error,
    },
    /// A text file whose content could not be parsed.
    #[error("{path}:{line}: {message}")]
    Parse {
        /// The file.
        path: PathBuf,
        /// 1-based line number (0 when unknown).
        line: usize,
        /// What was wrong.
        message: String,
    },
    /// An image file that could not be decoded or encoded.
    #[error("{path}: image error: {message}")]
    Image {
        /// The file.
        path: PathBuf,
        /// What was wrong.
        message: String,
    },
    /// An MCAP bag error.
    #[error("{path}: mcap error: {message}")]
    Bag {
        /// The file.
        path: PathBuf,
        /// What was wrong.
        message: String,
    },
    /// An output directory exists and is not empty.
    #[error("{path}: output directory exists and is not empty (use --force to replace it)")]
    OutputExists {
        /// The directory.
        path: PathBuf,
    },
}

impl Error {
    /// Wraps an IO error with the path it concerns.
    pub fn io(path: impl Into<PathBuf>, source: std::io::Error) -> Self {
        Error::Io { path: path.into(), source }
    }

    /// A parse error at a line of a file.
    pub fn parse(path: impl Into<PathBuf>, line: usize, message: impl Into<String>) -> Self {
        Error::Parse { path: path.into(), line, message: message.into() }
    }
}

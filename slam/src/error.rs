//! Errors of the SLAM crate.

use std::path::PathBuf;

/// Result alias of the SLAM crate.
pub type Result<T> = std::result::Result<T, SlamError>;

/// An error of the SLAM crate.
#[derive(Debug, thiserror::Error)]
pub enum SlamError {
    /// Filesystem error on a named path.
    #[error("{path}: {source}")]
    Io {
        /// The file.
        path: PathBuf,
        /// The underlying error.
        source: std::io::Error,
    },
    /// A malformed file (PLY header or body).
    #[error("{path}: {message}")]
    Format {
        /// The file.
        path: PathBuf,
        /// What is wrong.
        message: String,
    },
    /// Reading the sequence failed.
    #[error(transparent)]
    Sequence(#[from] isotherm_sequence::Error),
    /// Inconsistent inputs (image sizes, gradient buffers, parameter counts).
    #[error("{0}")]
    Invalid(String),
}

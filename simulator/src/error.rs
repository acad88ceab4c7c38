//! Errors of the simulator. Configuration errors name the file, the key and (where it can be
//! found) the line.

use std::path::PathBuf;

/// Result alias.
pub type Result<T> = std::result::Result<T, SimError>;

/// A simulator error.
#[derive(Debug, thiserror::Error)]
pub enum SimError {
    /// An invalid value in a scenario or scene file.
    #[error("{}: {key}: {message}", location(file, *line))]
    Config {
        /// The file.
        file: PathBuf,
        /// 1-based line, if located.
        line: Option<usize>,
        /// Dotted key path, e.g. `camera.microbolometer.tau_s`.
        key: String,
        /// What is wrong.
        message: String,
    },
    /// A file that could not be parsed (TOML syntax, unknown key, wrong type).
    #[error("{}: {message}", location(file, *line))]
    Parse {
        /// The file.
        file: PathBuf,
        /// 1-based line, if known.
        line: Option<usize>,
        /// The parser's message.
        message: String,
    },
    /// Filesystem error.
    #[error("{path}: {source}")]
    Io {
        /// The path.
        path: PathBuf,
        /// The error.
        source: std::io::Error,
    },
    /// The GPU backend: no adapter, a shader the device refuses, a failed dispatch.
    #[error("GPU renderer: {0}")]
    Gpu(String),
    /// The camera's frames were submitted and collected out of order (a caller's bug).
    #[error("thermal camera: {0}")]
    OutOfOrder(&'static str),
    /// Sequence IO error.
    #[error(transparent)]
    Sequence(#[from] isotherm_sequence::Error),
}

fn location(file: &std::path::Path, line: Option<usize>) -> String {
    match line {
        Some(l) => format!("{}:{l}", file.display()),
        None => file.display().to_string(),
    }
}

impl SimError {
    /// A configuration error without a line (filled in later by [`crate::config::locate`]).
    pub fn config(key: impl Into<String>, message: impl Into<String>) -> Self {
        SimError::Config { file: PathBuf::new(), line: None, key: key.into(), message: message.into() }
    }

    /// An IO error on a path.
    pub fn io(path: impl Into<PathBuf>, source: std::io::Error) -> Self {
        SimError::Io { path: path.into(), source }
    }
}

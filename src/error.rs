//! Errors of the harness library (scoring, scenarios, runs, sweeps). Every variant names the
//! file, key or line it concerns; the CLI wraps them with `anyhow`.

use std::path::PathBuf;

/// Result alias of the harness.
pub type Result<T> = std::result::Result<T, HarnessError>;

/// An error of the harness.
#[derive(Debug, thiserror::Error)]
pub enum HarnessError {
    /// Reading or writing a sequence.
    #[error(transparent)]
    Sequence(#[from] isotherm_sequence::Error),
    /// Loading or simulating a scenario.
    #[error(transparent)]
    Simulator(#[from] isotherm_sim::error::SimError),
    /// Filesystem error on a named path.
    #[error("{path}: {source}")]
    Io {
        /// The file or directory.
        path: PathBuf,
        /// The underlying error.
        source: std::io::Error,
    },
    /// A trajectory estimate that cannot be scored (bad line, NaN, too few poses, out of range).
    #[error("{path}{}: {message}", line.map(|l| format!(":{l}")).unwrap_or_default())]
    Estimate {
        /// The estimate file.
        path: PathBuf,
        /// 1-based line, where one line is at fault.
        line: Option<usize>,
        /// What is wrong.
        message: String,
        /// Whether the estimate holds a non-finite pose (a SLAM failure rather than a format error).
        non_finite: bool,
    },
    /// A harness table of a scenario (`[slam]`, `[evaluation]`, `[criteria]`, `[sweep]`) or a flag.
    #[error("{file}{}: {key}: {message}", line.map(|l| format!(":{l}")).unwrap_or_default())]
    Config {
        /// The scenario file (or `--flag`).
        file: PathBuf,
        /// 1-based line where known.
        line: Option<usize>,
        /// Dotted key.
        key: String,
        /// What is wrong.
        message: String,
    },
    /// The ground truth of a sequence cannot be evaluated.
    #[error("{dir}: ground truth: {message}")]
    GroundTruth {
        /// The sequence directory.
        dir: PathBuf,
        /// What is missing.
        message: String,
    },
    /// Anything else, with context.
    #[error("{0}")]
    Other(String),
}

impl HarnessError {
    /// Wraps an IO error with its path.
    pub fn io(path: impl Into<PathBuf>, source: std::io::Error) -> Self {
        Self::Io { path: path.into(), source }
    }

    /// An estimate error at a line.
    pub fn estimate(path: impl Into<PathBuf>, line: Option<usize>, message: impl Into<String>) -> Self {
        Self::Estimate { path: path.into(), line, message: message.into(), non_finite: false }
    }

    /// A configuration error, located in `text` when given.
    pub fn config(file: impl Into<PathBuf>, text: Option<&str>, key: &str, message: impl Into<String>) -> Self {
        let line = text.and_then(|t| isotherm_sequence::toml_text::find_key_line(t, key));
        Self::Config { file: file.into(), line, key: key.to_owned(), message: message.into() }
    }
}

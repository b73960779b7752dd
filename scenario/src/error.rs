//! Errors of the command line and the experiment layer.

use std::path::PathBuf;

use thiserror::Error;

/// Result alias of this crate.
pub type Result<T, E = CliError> = core::result::Result<T, E>;

/// What can go wrong above the numeric core.
#[derive(Debug, Error)]
#[non_exhaustive]
pub enum CliError {
    /// An error of the numeric core (parameters, simulation failure).
    #[error(transparent)]
    Core(#[from] ismh::Error),
    /// A file or folder could not be read or written.
    #[error("{action} `{}`: {source}", path.display())]
    Io {
        /// What was being done ("cannot create output folder", …).
        action: &'static str,
        /// The path involved.
        path: PathBuf,
        /// The underlying error.
        source: std::io::Error,
    },
    /// A scenario file is not valid TOML or JSON, or does not fit the schema.
    #[error("{}: {message}", path.display())]
    Parse {
        /// The file.
        path: PathBuf,
        /// What the parser said, with line and column.
        message: String,
    },
    /// A scenario parses but a value in it is unusable.
    #[error("{}: {source}", path.display())]
    Scenario {
        /// The file.
        path: PathBuf,
        /// What is wrong, naming the parameter.
        source: ismh::Error,
    },
    /// A run stopped before its end time.
    #[error("{}: run failed: {source}", path.display())]
    RunFailed {
        /// The scenario file.
        path: PathBuf,
        /// Why it stopped.
        source: ismh::Error,
    },
    /// A figure could not be drawn or written.
    #[error(transparent)]
    Figure(Box<dyn std::error::Error + Send + Sync>),
    /// A result could not be encoded (JSON, TOML).
    #[error("cannot encode {what}: {message}")]
    Encode {
        /// What was being encoded (a file name).
        what: String,
        /// What the encoder said.
        message: String,
    },
    /// A step that cannot fail did (a worker thread panicked, a result went missing):
    /// a bug to report, not bad input.
    #[error("internal error: {0}")]
    Internal(String),
    /// The command line or a setting is wrong.
    #[error("{0}")]
    Usage(String),
}

impl CliError {
    /// The process exit code: 2 for bad input, 1 for failures while running.
    pub fn exit_code(&self) -> i32 {
        match self {
            CliError::Core(ismh::Error::InvalidParameter { .. })
            | CliError::Core(ismh::Error::DimensionMismatch { .. })
            | CliError::Core(ismh::Error::Config(_))
            | CliError::Usage(_)
            | CliError::Parse { .. }
            | CliError::Scenario { .. } => 2,
            CliError::Io { action, .. }
                if action.starts_with("cannot create") || action.starts_with("cannot read") =>
            {
                2
            }
            _ => 1,
        }
    }
}

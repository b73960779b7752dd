//! The errors of sweeps: typed, each saying what is wrong, where, and how to go on.

use std::path::PathBuf;

use ismh_scenario::{CliError, IoAction};

/// What can go wrong in a sweep, a merge, a status query or a cluster submission.
#[derive(Debug, thiserror::Error)]
pub enum SweepError {
    /// An error of the scenario layer (a file that does not parse, an I/O error of a
    /// scenario or output helper).
    #[error(transparent)]
    Cli(#[from] CliError),
    /// A command-line argument or an option is wrong.
    #[error("{0}")]
    Usage(String),
    /// A file of the sweep could not be read or written.
    #[error("{action} `{}`: {source}", path.display())]
    Io {
        /// What was being done.
        action: IoAction,
        /// The file or folder.
        path: PathBuf,
        /// The underlying error.
        source: std::io::Error,
    },
    /// A results file holds a line that is not a run record (not the torn last line of
    /// an interrupted write, which is dropped).
    #[error("{}: line {line} is not a run record ({message}); the file was not written by `ismh sweep` or was edited", path.display())]
    CorruptResults {
        /// The results file.
        path: PathBuf,
        /// The line number (from 1).
        line: usize,
        /// What the parser said.
        message: String,
    },
    /// A folder holds (part of) another sweep than the one asked for.
    #[error("{} holds another sweep than this one ({}); {hint}", folder.display(), differences.join("; "))]
    NotTheSameSweep {
        /// The folder.
        folder: PathBuf,
        /// What differs, one item per field.
        differences: Vec<String>,
        /// How to go on.
        hint: &'static str,
    },
    /// A folder holds results but no `sweep.json`, so what it is cannot be checked.
    #[error("{} holds results but no sweep.json (written before sweeps recorded their identity), so it cannot be checked to be this sweep; run the sweep into a new --out", folder.display())]
    NoIdentity {
        /// The folder.
        folder: PathBuf,
    },
    /// Another process holds the folder's lock.
    #[error("{} is in use by another sweep or merge ({holder}); wait for it to end (or add --wait), or choose another --out", folder.display())]
    Locked {
        /// The folder.
        folder: PathBuf,
        /// Who holds it: process id and host, as the holder wrote them.
        holder: String,
    },
    /// The plan has more runs than the limit, or more than 2⁶⁴.
    #[error("the sweep plans {} runs, more than the limit of {limit}; lower --samples or the grid sizes, or raise the limit with --max-runs if you mean it", runs.map_or_else(|| "more than 2^64".to_string(), |n| n.to_string()))]
    PlanTooLarge {
        /// Runs planned (`None` when the count overflows 64 bits).
        runs: Option<u64>,
        /// The limit.
        limit: u64,
    },
    /// Shards are missing or incomplete in a merge.
    #[error("cannot merge: {} missing: {} ({missing_runs} runs in all); {hint}", if missing.len() == 1 { "a shard is" } else { "shards are" }, missing.join(", "))]
    IncompleteMerge {
        /// The missing or incomplete shards, each with what it lacks.
        missing: Vec<String>,
        /// Runs missing in all.
        missing_runs: u64,
        /// How to go on.
        hint: String,
    },
    /// The scheduler's environment does not say which shard to run.
    #[error("{0}")]
    Scheduler(String),
    /// A scheduler command (`sbatch`) failed.
    #[error("`{command}` failed: {message}")]
    Submit {
        /// The command line.
        command: String,
        /// What it said.
        message: String,
    },
}

impl SweepError {
    /// The process exit code: 2 for bad input or a refusal before anything is written,
    /// 1 for a failure while running or writing.
    pub fn exit_code(&self) -> i32 {
        match self {
            SweepError::Cli(e) => e.exit_code(),
            SweepError::Io { action, .. } if action.is_bad_input() => 2,
            SweepError::Io { .. } | SweepError::Submit { .. } => 1,
            _ => 2,
        }
    }
}

impl From<SweepError> for CliError {
    fn from(e: SweepError) -> CliError {
        match e {
            SweepError::Cli(e) => e,
            SweepError::Io {
                action,
                path,
                source,
            } => CliError::Io {
                action,
                path,
                source,
            },
            SweepError::Submit { command, message } => CliError::Io {
                action: IoAction::Submit,
                path: command.into(),
                source: std::io::Error::other(message),
            },
            other => CliError::Usage(other.to_string()),
        }
    }
}

/// Results of sweep functions.
pub type Result<T, E = SweepError> = std::result::Result<T, E>;

pub(crate) fn usage(msg: impl Into<String>) -> SweepError {
    SweepError::Usage(msg.into())
}

pub(crate) fn io_error(
    action: IoAction,
    path: impl Into<PathBuf>,
) -> impl FnOnce(std::io::Error) -> SweepError {
    let path = path.into();
    move |source| SweepError::Io {
        action,
        path,
        source,
    }
}

/// The error for a JSON file of the sweep that does not parse as `what`.
pub(crate) fn not_a(
    what: &'static str,
    path: PathBuf,
) -> impl FnOnce(serde_json::Error) -> SweepError {
    move |e| {
        SweepError::Usage(format!(
            "{} is not {what} ({e}): it was edited, or written by another program",
            path.display()
        ))
    }
}

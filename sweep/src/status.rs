//! Progress of a running sweep (`sweep.progress`, rewritten about once a second) and the
//! status of a sweep folder or of a cluster sweep's shards, read from the folders alone.

use std::path::{Path, PathBuf};
use std::time::{Instant, SystemTime, UNIX_EPOCH};

use serde::{Deserialize, Serialize};

use crate::cluster::{shard_folder, ClusterDeclaration};
use crate::error::{usage, Result};
use crate::identity::SweepIdentity;
use crate::lock;
use crate::plan::Shard;
use crate::results::{self, JSONL};

/// The progress file of a folder.
pub const PROGRESS_FILE: &str = "sweep.progress";

fn now() -> f64 {
    SystemTime::now()
        .duration_since(UNIX_EPOCH)
        .map_or(0.0, |d| d.as_secs_f64())
}

/// What the last sweep session in a folder did, as it wrote it.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct Progress {
    /// Process id and host of the session.
    pub holder: String,
    /// `running`, `complete` or `stopped`.
    pub state: String,
    /// When the session started (seconds since 1970).
    pub started: f64,
    /// When this was written (seconds since 1970).
    pub updated: f64,
    /// Runs of the shard.
    pub planned: u64,
    /// Runs that were still to do when the session started.
    pub pending_at_start: u64,
    /// Runs the session has recorded.
    pub ran: u64,
    /// Worker threads.
    pub threads: usize,
    #[serde(skip)]
    path: PathBuf,
    #[serde(skip)]
    last_write: Option<Instant>,
}

impl Progress {
    /// Starts the progress of a session in `dir` (and writes it).
    pub(crate) fn start(dir: &Path, planned: u64, pending: u64, threads: usize) -> Progress {
        let t = now();
        let mut p = Progress {
            holder: lock::holder_text(),
            state: "running".into(),
            started: t,
            updated: t,
            planned,
            pending_at_start: pending,
            ran: 0,
            threads,
            path: dir.join(PROGRESS_FILE),
            last_write: None,
        };
        p.write();
        p
    }

    /// Best effort: the progress is information, a full disk must not stop the sweep.
    fn write(&mut self) {
        self.updated = now();
        self.last_write = Some(Instant::now());
        if let Ok(text) = serde_json::to_string_pretty(self) {
            let _ = results::write_atomically(&self.path, (text + "\n").as_bytes());
        }
    }

    /// One more run recorded.
    pub(crate) fn ran_one(&mut self) {
        self.ran += 1;
        if self
            .last_write
            .is_none_or(|t| t.elapsed().as_secs_f64() >= 1.0)
        {
            self.write();
        }
    }

    /// Runs recorded by this session.
    pub fn ran(&self) -> u64 {
        self.ran
    }

    /// The session ends in `state`.
    pub(crate) fn finish(&mut self, state: &str) {
        self.state = state.into();
        self.write();
    }

    /// Reads a folder's progress, if any.
    pub fn read(dir: &Path) -> Option<Progress> {
        let text = std::fs::read_to_string(dir.join(PROGRESS_FILE)).ok()?;
        serde_json::from_str(&text).ok()
    }

    /// Runs per second of the session.
    pub fn rate(&self) -> Option<f64> {
        let t = self.updated - self.started;
        (t > 0.0 && self.ran > 0).then(|| self.ran as f64 / t)
    }
}

/// Where a shard stands.
#[derive(Clone, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum ShardState {
    /// No folder or no run yet.
    NotStarted,
    /// A process holds the folder's lock.
    Running,
    /// Every run recorded.
    Complete,
    /// Some runs recorded, nobody working on it (stopped, killed, failed).
    Stopped,
}

/// The status of one shard's folder.
#[derive(Clone, Debug, Serialize)]
pub struct ShardStatus {
    /// The folder.
    pub folder: PathBuf,
    /// The shard.
    pub shard: Shard,
    /// Runs of the shard.
    pub planned: u64,
    /// Runs recorded.
    pub done: u64,
    /// Of them, not `ok` (failed or invalid).
    pub not_ok: u64,
    /// Where it stands.
    pub state: ShardState,
    /// Who works on it (when running).
    pub holder: Option<String>,
    /// Runs per second of its last session.
    pub rate: Option<f64>,
    #[serde(skip)]
    session: Option<(f64, f64, u64)>,
}

/// The status of a sweep: its shards, runs done, failed and remaining, throughput, ETA.
#[derive(Clone, Debug, Serialize)]
pub struct SweepStatus {
    /// The folder asked about.
    pub folder: PathBuf,
    /// Shards of the sweep (1 for a folder of an unsharded sweep).
    pub shards_total: u64,
    /// Shards complete.
    pub shards_complete: u64,
    /// Each shard found or expected.
    pub shards: Vec<ShardStatus>,
    /// Runs of the shards shown.
    pub runs: u64,
    /// Runs recorded.
    pub done: u64,
    /// Of them, failed or invalid.
    pub failed: u64,
    /// Runs not yet recorded.
    pub remaining: u64,
    /// Runs per second: of the shards running now, or else of the last sessions together.
    pub throughput: Option<f64>,
    /// Seconds to go at that throughput (while something runs).
    pub eta_seconds: Option<f64>,
}

fn shard_status(folder: &Path, shard: Shard, runs: u64) -> Result<ShardStatus> {
    let planned = shard.runs(runs);
    let lines = results::scan(&folder.join(JSONL))?.lines;
    let done = lines.len() as u64;
    let not_ok = lines.iter().filter(|l| l.record.status != "ok").count() as u64;
    let holder = lock::holder(folder);
    let progress = Progress::read(folder);
    let state = if holder.is_some() {
        ShardState::Running
    } else if done >= planned {
        ShardState::Complete
    } else if done == 0 && progress.is_none() {
        ShardState::NotStarted
    } else {
        ShardState::Stopped
    };
    Ok(ShardStatus {
        folder: folder.to_path_buf(),
        shard,
        planned,
        done,
        not_ok,
        state,
        holder,
        rate: progress.as_ref().and_then(Progress::rate),
        session: progress.map(|p| (p.started, p.updated, p.ran)),
    })
}

/// The status of a sweep folder, or of every shard of a cluster sweep's folder (one with
/// `cluster.json`), read from the files alone.
///
/// # Errors
/// A folder that holds no sweep; unreadable files.
pub fn status(dir: &Path) -> Result<SweepStatus> {
    let (shards_total, shards) = if let Some(decl) = ClusterDeclaration::read(dir)? {
        let shards = (0..decl.shards)
            .map(|i| {
                let shard = Shard::new(i, decl.shards)?;
                shard_status(&shard_folder(dir, i), shard, decl.runs)
            })
            .collect::<Result<Vec<_>>>()?;
        (decl.shards, shards)
    } else if let Some(id) = SweepIdentity::read(dir)? {
        (
            id.shard.count,
            vec![shard_status(dir, id.shard, id.sweep.runs)?],
        )
    } else {
        return Err(usage(format!(
            "{} holds no sweep (no sweep.json or cluster.json)",
            dir.display()
        )));
    };
    let sum = |f: fn(&ShardStatus) -> u64| shards.iter().map(f).sum::<u64>();
    let (runs, done, failed) = (sum(|s| s.planned), sum(|s| s.done), sum(|s| s.not_ok));
    let remaining = runs.saturating_sub(done);
    let running: Vec<&ShardStatus> = shards
        .iter()
        .filter(|s| s.state == ShardState::Running)
        .collect();
    let throughput = if running.is_empty() {
        let sessions: Vec<(f64, f64, u64)> = shards.iter().filter_map(|s| s.session).collect();
        let start = sessions.iter().map(|s| s.0).fold(f64::INFINITY, f64::min);
        let end = sessions
            .iter()
            .map(|s| s.1)
            .fold(f64::NEG_INFINITY, f64::max);
        let ran: u64 = sessions.iter().map(|s| s.2).sum();
        (end > start && ran > 0).then(|| ran as f64 / (end - start))
    } else {
        let r: f64 = running.iter().filter_map(|s| s.rate).sum();
        (r > 0.0).then_some(r)
    };
    let eta_seconds = (!running.is_empty())
        .then(|| throughput.map(|t| remaining as f64 / t))
        .flatten();
    Ok(SweepStatus {
        folder: dir.to_path_buf(),
        shards_total,
        shards_complete: shards
            .iter()
            .filter(|s| s.state == ShardState::Complete)
            .count() as u64,
        shards,
        runs,
        done,
        failed,
        remaining,
        throughput,
        eta_seconds,
    })
}

/// The status as text for a terminal.
pub fn render_status(s: &SweepStatus) -> String {
    let mut t = format!(
        "{}: {} of {} shards complete; runs {} done ({} failed or invalid), {} remaining of {}",
        s.folder.display(),
        s.shards_complete,
        s.shards_total,
        s.done,
        s.failed,
        s.remaining,
        s.runs
    );
    if let Some(r) = s.throughput {
        t.push_str(&format!("; {r:.1} runs/s"));
    }
    if let Some(eta) = s.eta_seconds {
        t.push_str(&format!("; ETA {}", duration_text(eta)));
    }
    t.push('\n');
    for sh in &s.shards {
        let state = match sh.state {
            ShardState::NotStarted => "not started".to_string(),
            ShardState::Running => format!(
                "running ({})",
                sh.holder.as_deref().unwrap_or("unknown holder")
            ),
            ShardState::Complete => "complete".into(),
            ShardState::Stopped => "stopped before the end".into(),
        };
        t.push_str(&format!(
            "  shard {}: {}/{} runs, {} not ok, {state}{}\n",
            sh.shard,
            sh.done,
            sh.planned,
            sh.not_ok,
            sh.rate
                .map_or(String::new(), |r| format!(", {r:.1} runs/s"))
        ));
    }
    t
}

fn duration_text(secs: f64) -> String {
    let s = secs.round() as u64;
    match s {
        0..=99 => format!("{s} s"),
        100..=5999 => format!("{} min {} s", s / 60, s % 60),
        _ => format!("{} h {} min", s / 3600, (s % 3600) / 60),
    }
}

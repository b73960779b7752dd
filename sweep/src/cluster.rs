//! A sweep split over the tasks of a cluster: its folder holds `cluster.json` (the
//! declared split: the sweep's definition, the number of shards and how array task ids
//! map to shards) and one folder per shard, `shard-0000`, `shard-0001`, …
//!
//! The declared split, not the size of the array that happens to run, decides the shard
//! of a task: a re-submission of the failed tasks alone maps them to the same shards.

use ismh_scenario::IoAction;
use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use crate::error::{io_error, usage, Result, SweepError};
use crate::identity::{SweepDefinition, IDENTITY_FORMAT};
use crate::plan::Shard;

/// The declaration file of a cluster sweep.
pub const CLUSTER_FILE: &str = "cluster.json";

/// The folder of shard `index` in a cluster sweep's folder.
pub fn shard_folder(root: &Path, index: u64) -> PathBuf {
    root.join(format!("shard-{index:04}"))
}

/// The declared split of a cluster sweep (`cluster.json`).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ClusterDeclaration {
    /// Layout version.
    pub format: u32,
    /// Digest of the sweep's definition.
    pub digest: String,
    /// Number of shards.
    pub shards: u64,
    /// Runs of the whole sweep.
    pub runs: u64,
    /// The array task id of shard 0.
    pub array_first: u64,
    /// The step between the task ids of consecutive shards.
    pub array_step: u64,
    /// The sweep.
    pub sweep: SweepDefinition,
}

impl ClusterDeclaration {
    /// The declaration of a sweep in `shards` shards, shard i run by array task
    /// `first + i·step`.
    ///
    /// # Errors
    /// No shards, a step of 0, or task ids beyond 64 bits.
    pub fn new(sweep: SweepDefinition, shards: u64, first: u64, step: u64) -> Result<Self> {
        if shards == 0 || step == 0 {
            return Err(usage(format!(
                "a cluster sweep needs at least 1 shard and an array step ≥ 1 (got {shards} shards, step {step})"
            )));
        }
        (shards - 1)
            .checked_mul(step)
            .and_then(|s| s.checked_add(first))
            .ok_or_else(|| usage("the array task ids of the shards exceed 64 bits"))?;
        Ok(ClusterDeclaration {
            format: IDENTITY_FORMAT,
            digest: sweep.digest(),
            shards,
            runs: sweep.runs,
            array_first: first,
            array_step: step,
            sweep,
        })
    }

    /// Reads the declaration of `dir`, if it has one.
    ///
    /// # Errors
    /// An unreadable or invalid file.
    pub fn read(dir: &Path) -> Result<Option<ClusterDeclaration>> {
        let path = dir.join(CLUSTER_FILE);
        match std::fs::read_to_string(&path) {
            Ok(text) => serde_json::from_str(&text)
                .map(Some)
                .map_err(crate::error::not_a("a cluster sweep declaration", path)),
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => Ok(None),
            Err(e) => Err(io_error(IoAction::Read, path)(e)),
        }
    }

    /// Records the declaration in `root` unless one is there; returns the one in force.
    /// Many tasks may call this at once: the file appears whole or not at all (a hard
    /// link of a complete temporary file), and the first one wins.
    ///
    /// # Errors
    /// A declaration of another sweep or another split in `root`; I/O errors.
    pub fn declare(&self, root: &Path) -> Result<ClusterDeclaration> {
        std::fs::create_dir_all(root).map_err(io_error(IoAction::CreateFolder, root))?;
        let path = root.join(CLUSTER_FILE);
        if !path.exists() {
            let tmp = root.join(format!(".{CLUSTER_FILE}.{}.tmp", std::process::id()));
            let text = serde_json::to_string_pretty(self).unwrap_or_default() + "\n";
            std::fs::write(&tmp, text).map_err(io_error(IoAction::Write, &tmp))?;
            let linked = std::fs::hard_link(&tmp, &path);
            let _ = std::fs::remove_file(&tmp);
            match linked {
                Ok(()) => return Ok(self.clone()),
                Err(e) if e.kind() == std::io::ErrorKind::AlreadyExists => {}
                Err(e) => return Err(io_error(IoAction::Write, &path)(e)),
            }
        }
        let stored = ClusterDeclaration::read(root)?
            .ok_or_else(|| usage(format!("{} vanished", path.display())))?;
        stored.ensure_same_sweep(&self.sweep, root)?;
        Ok(stored)
    }

    /// Refuses a sweep other than the declared one.
    ///
    /// # Errors
    /// [`SweepError::NotTheSameSweep`] saying what differs.
    pub fn ensure_same_sweep(&self, sweep: &SweepDefinition, root: &Path) -> Result<()> {
        if self.digest == sweep.digest() {
            return Ok(());
        }
        let mut differences = self.sweep.differences(sweep);
        if differences.is_empty() {
            differences.push("the definitions' digests differ".into());
        }
        Err(SweepError::NotTheSameSweep {
            folder: root.to_path_buf(),
            differences,
            hint: "run the declared sweep there (same files and options), or choose another --out",
        })
    }

    /// The array task id of a shard.
    pub fn task_id(&self, index: u64) -> u64 {
        self.array_first + index * self.array_step
    }

    /// The shard of array task `task`.
    ///
    /// # Errors
    /// [`SweepError::Scheduler`] for a task id that is no shard of the declared split.
    pub fn shard_of_task(&self, task: u64) -> Result<Shard> {
        let (first, step, n) = (self.array_first, self.array_step, self.shards);
        let offset = task.checked_sub(first);
        match offset {
            Some(o) if o % step == 0 && o / step < n => Shard::new(o / step, n),
            _ => Err(SweepError::Scheduler(format!(
                "array task {task} is not a shard of the declared split ({n} shards: task ids {first} to {} in steps of {step}): submit the array the sweep was declared with, or re-submit with `ismh cluster resubmit`",
                self.task_id(n - 1)
            ))),
        }
    }
}

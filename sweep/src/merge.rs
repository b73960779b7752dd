//! Merging the folders of a sweep's shards into one: the same bytes as the unsharded
//! sweep, only from shards of that one sweep, and never a silent partial result.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use serde::Serialize;

use ismh_output::files::prepare_output_dir;

use crate::cluster::{shard_folder, ClusterDeclaration};
use crate::error::{usage, Result, SweepError};
use crate::identity::{SweepIdentity, IDENTITY_FORMAT};
use crate::lock::{self, FolderLock};
use crate::plan::Shard;
use crate::results::{self, Line, JSONL};

/// Merge settings.
#[derive(Clone, Debug, Default)]
pub struct MergeOptions {
    /// Merge what is there even if shards or runs are missing (the output is then an
    /// incomplete sweep that `ismh sweep … --resume` can complete).
    pub allow_partial: bool,
}

/// What a merge did.
#[derive(Clone, Debug, Serialize)]
pub struct MergeOutcome {
    /// Records merged.
    pub runs: u64,
    /// Runs of the sweep.
    pub planned: u64,
    /// The missing or incomplete shards (only with `allow_partial`).
    pub missing: Vec<String>,
}

/// One folder to merge: where, and which shard a cluster declaration expects there.
struct Input {
    folder: PathBuf,
    expected: Option<Shard>,
}

/// The folders of the inputs: a cluster sweep's folder stands for its shards.
fn expand(inputs: &[PathBuf]) -> Result<(Vec<Input>, Option<ClusterDeclaration>, String)> {
    let mut out = Vec::new();
    let mut decl_found = None;
    let mut hint = "run the missing shards (with --resume for a partial one) and merge again, or add --allow-partial to merge what is there".to_string();
    for dir in inputs {
        match ClusterDeclaration::read(dir)? {
            Some(decl) => {
                for i in 0..decl.shards {
                    out.push(Input {
                        folder: shard_folder(dir, i),
                        expected: Some(Shard::new(i, decl.shards)?),
                    });
                }
                hint = format!(
                    "re-submit them with `ismh cluster resubmit {}` (or run them with `ismh sweep … --shard I/N --resume`), or add --allow-partial to merge what is there",
                    dir.display()
                );
                decl_found = Some(decl);
            }
            None => out.push(Input {
                folder: dir.clone(),
                expected: None,
            }),
        }
    }
    Ok((out, decl_found, hint))
}

/// The shards found, by index: folder and whole records.
type Found = BTreeMap<u64, (PathBuf, Vec<Line>)>;

/// The shard folders found: identity and whole records, checked to be of one sweep.
fn read_shards(
    inputs: &[Input],
    decl: Option<&ClusterDeclaration>,
    missing: &mut Vec<String>,
) -> Result<(Option<SweepIdentity>, Found)> {
    let mut reference: Option<SweepIdentity> = None;
    let mut found = Found::new();
    for input in inputs {
        let dir = &input.folder;
        let identity = if dir.is_dir() {
            SweepIdentity::read(dir)?
        } else {
            None
        };
        let Some(identity) = identity else {
            if results::scan(&dir.join(JSONL))?.lines.is_empty() {
                if let Some(s) = input.expected {
                    missing.push(format!("shard {s} ({}: not started)", dir.display()));
                    continue;
                }
                return Err(usage(format!(
                    "{} holds no sweep results (no sweep.json)",
                    dir.display()
                )));
            }
            return Err(SweepError::NoIdentity {
                folder: dir.clone(),
            });
        };
        if let Some(holder) = lock::holder(dir) {
            return Err(SweepError::Locked {
                folder: dir.clone(),
                holder,
            });
        }
        if let Some(d) = decl {
            d.ensure_same_sweep(&identity.sweep, dir)?;
        }
        let hint = "merge only the shards of one sweep";
        match &reference {
            Some(r) => r.ensure_same(&identity, dir, false, hint)?,
            None => reference = Some(identity.clone()),
        }
        let count = reference.as_ref().map_or(1, |r| r.shard.count);
        let shard = identity.shard;
        if shard.count != count || input.expected.is_some_and(|e| e != shard) {
            return Err(SweepError::NotTheSameSweep {
                folder: dir.clone(),
                differences: vec![format!(
                    "it holds shard {shard}, not a shard {} of {count}",
                    input.expected.map_or("I".into(), |e| e.index.to_string())
                )],
                hint,
            });
        }
        if let Some((other, _)) = found.get(&shard.index) {
            return Err(usage(format!(
                "shard {shard} is given twice: {} and {}",
                other.display(),
                dir.display()
            )));
        }
        let lines = results::scan(&dir.join(JSONL))?.lines;
        let runs = identity.sweep.runs;
        if let Some(l) = lines.iter().find(|l| {
            let id = l.record.inputs.id;
            id >= runs || id % shard.count != shard.index
        }) {
            return Err(usage(format!(
                "{} holds run {}, which is not in its shard {shard}",
                dir.display(),
                l.record.inputs.id
            )));
        }
        found.insert(shard.index, (dir.clone(), lines));
    }
    Ok((reference, found))
}

/// Merges the results of shards into `out`: every input folder (or cluster sweep folder,
/// standing for its shards) must hold a shard of the same sweep, each shard once, and,
/// unless `allow_partial`, all of them complete. The inputs are only read.
///
/// # Errors
/// Folders of other sweeps (saying what differs), a shard still being written, missing
/// shards or runs ([`SweepError::IncompleteMerge`], listing them), unreadable inputs, an
/// unwritable output.
pub fn merge(inputs: &[PathBuf], out: &Path, options: &MergeOptions) -> Result<MergeOutcome> {
    let (inputs, decl, hint) = expand(inputs)?;
    let mut missing = Vec::new();
    let (reference, found) = read_shards(&inputs, decl.as_ref(), &mut missing)?;
    let identity = match (reference, &decl) {
        (Some(r), _) => r,
        (None, Some(d)) => SweepIdentity {
            format: IDENTITY_FORMAT,
            digest: d.digest.clone(),
            shard: Shard::new(0, d.shards)?,
            sweep: d.sweep.clone(),
        },
        (None, None) => return Err(usage("no shard folders to merge")),
    };
    let (count, runs) = (identity.shard.count, identity.sweep.runs);
    let mut missing_runs = 0;
    for i in 0..count {
        let shard = Shard::new(i, count)?;
        match found.get(&i) {
            Some((dir, lines)) if (lines.len() as u64) < shard.runs(runs) => {
                let lacking = shard.runs(runs) - lines.len() as u64;
                missing_runs += lacking;
                missing.push(format!(
                    "shard {shard} ({}: {lacking} of {} runs missing)",
                    dir.display(),
                    shard.runs(runs)
                ));
            }
            Some(_) => {}
            None => {
                missing_runs += shard.runs(runs);
                if decl.is_none() {
                    missing.push(format!("shard {shard} (no folder given)"));
                }
            }
        }
    }
    if !missing.is_empty() && !options.allow_partial {
        return Err(SweepError::IncompleteMerge {
            missing,
            missing_runs,
            hint,
        });
    }
    if found.values().any(|(dir, _)| same_folder(dir, out)) {
        return Err(usage(format!(
            "--out {} is one of the inputs: merge into another folder",
            out.display()
        )));
    }
    prepare_output_dir(out)?;
    let _lock = FolderLock::acquire(out)?;
    let merged = SweepIdentity {
        shard: Shard::WHOLE,
        ..identity
    };
    match SweepIdentity::read(out)? {
        Some(stored) => stored.ensure_same(
            &merged,
            out,
            true,
            "merge into another folder (it is overwritten only by a merge of the same sweep)",
        )?,
        None if out.join(JSONL).exists() => {
            return Err(SweepError::NoIdentity {
                folder: out.to_path_buf(),
            })
        }
        None => {}
    }
    merged.write(out)?;
    let lines: Vec<Line> = found.into_values().flat_map(|(_, l)| l).collect();
    let lines = results::write_canonical(out, lines)?;
    Ok(MergeOutcome {
        runs: lines.len() as u64,
        planned: runs,
        missing,
    })
}

fn same_folder(a: &Path, b: &Path) -> bool {
    match (a.canonicalize(), b.canonicalize()) {
        (Ok(x), Ok(y)) => x == y,
        _ => a == b,
    }
}

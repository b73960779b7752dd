//! `ismh cluster`: Slurm array jobs of a sweep's shards, their re-submission, and the
//! status of a sweep's folder.

use std::path::{Path, PathBuf};

use ismh_scenario::{CliError, IoAction, Result};
use ismh_sweep::cluster::{ClusterDeclaration, CLUSTER_FILE};
use ismh_sweep::slurm::{self, SlurmResources, SlurmScripts};
use ismh_sweep::status::{render_status, ShardState};
use ismh_sweep::{Shard, SweepDefinition};

use crate::{ClusterCommand, ClusterSubmitArgs, SweepArgs};

/// Runs an `ismh cluster` command.
pub(crate) fn command(c: &ClusterCommand, quiet: bool) -> Result<()> {
    match c {
        ClusterCommand::Submit(args) => submit(args, quiet),
        ClusterCommand::Resubmit { folder, submit } => resubmit(folder, *submit, quiet),
        ClusterCommand::Status { folder, json } => {
            let s = ismh_sweep::status(folder)?;
            if *json {
                say!("{}", serde_json::to_string_pretty(&s).unwrap_or_default());
            } else {
                say!("{}", render_status(&s).trim_end());
            }
            Ok(())
        }
    }
}

fn usage(msg: String) -> CliError {
    CliError::Usage(msg)
}

/// The `ismh sweep` command line of an array task.
fn task_command(program: &Path, a: &SweepArgs, threads: usize) -> Vec<String> {
    let mut w: Vec<String> = vec![
        program.display().to_string(),
        "--quiet".into(),
        "sweep".into(),
    ];
    w.extend(a.files.iter().map(|f| f.display().to_string()));
    for s in &a.set {
        w.extend(["--set".into(), s.clone()]);
    }
    for s in &a.sample {
        w.extend(["--sample".into(), s.clone()]);
    }
    w.extend([
        "--samples".into(),
        a.samples.to_string(),
        "--seed".into(),
        a.seed.to_string(),
        "--max-runs".into(),
        a.max_runs.to_string(),
        "--threads".into(),
        threads.to_string(),
        "--shard".into(),
        "slurm".into(),
        "--resume".into(),
        "--out".into(),
        a.out.display().to_string(),
    ]);
    w
}

fn merge_command(program: &Path, root: &Path) -> Vec<String> {
    vec![
        program.display().to_string(),
        "--quiet".into(),
        "sweep-merge".into(),
        root.display().to_string(),
        "--out".into(),
        root.join("merged").display().to_string(),
    ]
}

fn submit(args: &ClusterSubmitArgs, quiet: bool) -> Result<()> {
    let a = &args.sweep;
    if a.shard.is_some() || a.resume || a.wait {
        return Err(usage(
            "cluster submit: --shard, --resume and --wait belong to the tasks; give --shards N"
                .into(),
        ));
    }
    let plan = crate::sweep_plan(a)?;
    let sweep = SweepDefinition::of(&plan)?;
    let root = &a.out;
    let decl = ClusterDeclaration::new(sweep, args.shards, 0, 1)?.declare(root)?;
    if decl.shards != args.shards || decl.array_first != 0 || decl.array_step != 1 {
        return Err(usage(format!(
            "{} already declares this sweep in {} shards (tasks {}, {}, …); submit it with --shards {} or choose another --out",
            root.join(CLUSTER_FILE).display(),
            decl.shards,
            decl.task_id(0),
            decl.task_id(1.min(decl.shards - 1)),
            decl.shards
        )));
    }
    let threads = a.threads.unwrap_or(1).max(1);
    let mut resources = match (args.time, args.mem) {
        (Some(time_minutes), Some(mem_mb)) => SlurmResources {
            cpus: threads,
            mem_mb,
            time_minutes,
            partition: None,
            extra: Vec::new(),
        },
        _ => {
            let e = slurm::estimate(&plan)?;
            let per_shard = Shard::new(0, decl.shards)?.runs(decl.runs);
            SlurmResources::from_estimate(&e, per_shard, threads)
        }
    };
    resources.time_minutes = args.time.unwrap_or(resources.time_minutes);
    resources.mem_mb = args.mem.unwrap_or(resources.mem_mb);
    resources.partition = args.partition.clone();
    resources.extra = args.sbatch.clone();
    let program = match &args.program {
        Some(p) => p.clone(),
        None => std::env::current_exe().map_err(|source| CliError::Io {
            action: IoAction::FindProgram,
            path: PathBuf::from("the ismh program"),
            source,
        })?,
    };
    let workdir = std::env::current_dir().map_err(|source| CliError::Io {
        action: IoAction::Read,
        path: PathBuf::from("."),
        source,
    })?;
    let scripts = slurm::write_scripts(
        root,
        &decl,
        &task_command(&program, a, threads),
        &merge_command(&program, root),
        &workdir,
        &resources,
    )?;
    if !quiet {
        say!(
            "{} shards of {} runs: {} CPU(s), {} MB, {} min per task; wrote {} and {}",
            decl.shards,
            decl.runs,
            resources.cpus,
            resources.mem_mb,
            resources.time_minutes,
            scripts.array.display(),
            scripts.merge.display()
        );
    }
    let all: Vec<u64> = (0..decl.shards).collect();
    finish(
        root,
        &scripts,
        &slurm::array_ids(&decl, &all),
        args.submit,
        quiet,
    )
}

/// Submits, or prints how to.
fn finish(
    root: &Path,
    scripts: &SlurmScripts,
    array: &str,
    submit: bool,
    quiet: bool,
) -> Result<()> {
    if submit {
        let s = slurm::submit(root, scripts, array)?;
        if !quiet {
            say!(
                "submitted array job {} (tasks {array}) and merge job {} (after it); progress: ismh cluster status {}",
                s.array_job,
                s.merge_job,
                root.display()
            );
        }
    } else if !quiet {
        say!(
            "submit with:\n  job=$(sbatch --parsable --array={array} {})\n  sbatch --dependency=afterany:$job {}",
            scripts.array.display(),
            scripts.merge.display()
        );
    }
    Ok(())
}

fn resubmit(root: &Path, submit: bool, quiet: bool) -> Result<()> {
    let decl = ClusterDeclaration::read(root)?.ok_or_else(|| {
        usage(format!(
            "{} is not a cluster sweep's folder (no {CLUSTER_FILE}); see `ismh cluster submit`",
            root.display()
        ))
    })?;
    let scripts = SlurmScripts {
        array: root.join("slurm").join("array.sbatch"),
        merge: root.join("slurm").join("merge.sbatch"),
    };
    if !scripts.array.exists() || !scripts.merge.exists() {
        return Err(usage(format!(
            "{} has no slurm/array.sbatch and merge.sbatch: write them with `ismh cluster submit` (same sweep, same --out)",
            root.display()
        )));
    }
    let status = ismh_sweep::status(root)?;
    let running: Vec<String> = status
        .shards
        .iter()
        .filter(|s| s.state == ShardState::Running)
        .map(|s| s.shard.to_string())
        .collect();
    let todo: Vec<u64> = status
        .shards
        .iter()
        .filter(|s| matches!(s.state, ShardState::NotStarted | ShardState::Stopped))
        .map(|s| s.shard.index)
        .collect();
    if !running.is_empty() && !quiet {
        eprintln!("still running, left alone: shards {}", running.join(", "));
    }
    if todo.is_empty() {
        if !quiet {
            say!(
                "nothing to re-submit: every shard is complete or running; merge with `ismh sweep-merge {} --out {}`",
                root.display(),
                root.join("merged").display()
            );
        }
        return Ok(());
    }
    if !quiet {
        say!(
            "re-submitting {} of {} shards: {}",
            todo.len(),
            decl.shards,
            todo.iter()
                .map(|&i| format!("{i}/{}", decl.shards))
                .collect::<Vec<_>>()
                .join(", ")
        );
    }
    finish(
        root,
        &scripts,
        &slurm::array_ids(&decl, &todo),
        submit,
        quiet,
    )
}

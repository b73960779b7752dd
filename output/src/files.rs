//! Writing runs: trajectory CSV, `metrics.json` with the figure names of docs/method.md §9, and
//! readable tables.

use std::fs;
use std::io::BufWriter;
use std::path::{Path, PathBuf};

use ismh::Condition;
use serde_json::{Map, Value};

use serde_json::json;

use crate::figures::write_overview;
use ismh_scenario::dynrun::DynRun;
use ismh_scenario::scenario::LoadedScenario;
use ismh_scenario::{CliError, IoAction, Result};

/// Creates the output folder and proves it writable, before any run starts.
///
/// # Errors
/// [`CliError::Io`] naming the folder.
pub fn prepare_output_dir(dir: &Path) -> Result<()> {
    fs::create_dir_all(dir).map_err(CliError::io(IoAction::CreateFolder, dir))?;
    let probe = dir.join(".ismh-write-check");
    fs::write(&probe, b"").map_err(CliError::io(IoAction::CreateFiles, dir))?;
    let _ = fs::remove_file(probe);
    Ok(())
}

/// Creates a file for buffered writing.
///
/// # Errors
/// [`CliError::Io`] naming the file.
pub fn create(path: PathBuf) -> Result<BufWriter<fs::File>> {
    fs::File::create(&path)
        .map(BufWriter::new)
        .map_err(CliError::io(IoAction::Write, path))
}

fn fmt_number(v: &Value) -> String {
    match v {
        Value::Number(n) if n.is_u64() => n.to_string(),
        Value::Number(n) => {
            let x = n.as_f64().unwrap_or(f64::NAN);
            if x != 0.0 && (x.abs() < 1e-3 || x.abs() >= 1e5) {
                format!("{x:.4e}")
            } else {
                format!("{x:.5}")
            }
        }
        Value::Null => "—".into(),
        other => other.to_string(),
    }
}

/// A markdown table of named figure maps (one column each); rows follow the first map.
pub fn metrics_table_maps(columns: &[(String, Map<String, Value>)]) -> String {
    let mut out = String::from("| figure |");
    for (name, _) in columns {
        out.push_str(&format!(" {name} |"));
    }
    out.push_str("\n|---|");
    out.push_str(&"---:|".repeat(columns.len()));
    out.push('\n');
    if let Some((_, first)) = columns.first() {
        for key in first.keys() {
            out.push_str(&format!("| {key} |"));
            for (_, m) in columns {
                out.push_str(&format!(" {} |", m.get(key).map_or("—".into(), fmt_number)));
            }
            out.push('\n');
        }
    }
    out
}

/// The gain conditions as readable lines.
pub fn conditions_text(controller: &str, conditions: &[Condition]) -> String {
    conditions
        .iter()
        .map(|c| format!("  {controller}: {c}\n"))
        .collect()
}

/// Folder names for the scenarios: their names made file-safe, numbered when two agree.
pub fn unique_names(loaded: &[LoadedScenario]) -> Vec<String> {
    let mut names: Vec<String> = Vec::new();
    for l in loaded {
        let base = sanitize(&l.scenario.metadata.name);
        let mut name = base.clone();
        let mut k = 2;
        while names.contains(&name) {
            name = format!("{base}_{k}");
            k += 1;
        }
        names.push(name);
    }
    names
}

fn sanitize(name: &str) -> String {
    let s: String = name
        .chars()
        .map(|c| {
            if c.is_ascii_alphanumeric() || c == '-' || c == '_' {
                c
            } else {
                '_'
            }
        })
        .collect();
    if s.is_empty() {
        "scenario".into()
    } else {
        s
    }
}

/// Writes a JSON value, pretty-printed, to a file.
///
/// # Errors
/// [`CliError::Io`] naming the file.
pub fn write_json(path: &Path, value: &Value) -> Result<()> {
    let text = serde_json::to_string_pretty(value).map_err(|e| CliError::Encode {
        what: path.display().to_string(),
        message: e.to_string(),
    })?;
    std::fs::write(path, text + "\n").map_err(CliError::io(IoAction::Write, path))
}

/// Writes a run's files into `dir`: `trajectory.csv`, `metrics.json` (with the failure,
/// if any), `conditions.json`, and `overview.svg/png` unless `plots` is false.
///
/// The folder is written whole or not at all: the files go into a hidden staging folder
/// beside `dir`, which replaces `dir` only once every file is written. A failed write
/// (a full disk) leaves the previous `dir` as it was and no staging folder; files of an
/// earlier run never stand beside the new ones.
///
/// # Errors
/// I/O errors naming the file; plotting errors.
pub fn write_run(
    dir: &Path,
    loaded: &LoadedScenario,
    run: &DynRun,
    plots: bool,
) -> Result<Vec<PathBuf>> {
    let name = dir
        .file_name()
        .map_or_else(|| "run".into(), |n| n.to_string_lossy().into_owned());
    let staging = dir.with_file_name(format!(".{name}.partial-{}", std::process::id()));
    let retired = dir.with_file_name(format!(".{name}.replaced-{}", std::process::id()));
    let _ = fs::remove_dir_all(&staging);
    let written = write_run_files(&staging, loaded, run, plots);
    let files = match written {
        Ok(files) => files,
        Err(e) => {
            let _ = fs::remove_dir_all(&staging);
            return Err(e);
        }
    };
    if dir.exists() {
        fs::rename(dir, &retired).map_err(CliError::io(IoAction::Write, dir))?;
    }
    if let Err(source) = fs::rename(&staging, dir) {
        let _ = fs::rename(&retired, dir);
        let _ = fs::remove_dir_all(&staging);
        return Err(CliError::io(IoAction::Write, dir)(source));
    }
    let _ = fs::remove_dir_all(&retired);
    Ok(files
        .into_iter()
        .map(|f| {
            f.strip_prefix(&staging)
                .map_or(f.clone(), |rel| dir.join(rel))
        })
        .collect())
}

fn write_run_files(
    dir: &Path,
    loaded: &LoadedScenario,
    run: &DynRun,
    plots: bool,
) -> Result<Vec<PathBuf>> {
    prepare_output_dir(dir)?;
    let mut files = Vec::new();
    let csv = dir.join("trajectory.csv");
    let file = std::fs::File::create(&csv).map_err(CliError::io(IoAction::Write, &csv))?;
    let mut w = std::io::BufWriter::new(file);
    run.write_csv(&mut w)
        .and_then(|_| std::io::Write::flush(&mut w))
        .map_err(CliError::io(IoAction::Write, &csv))?;
    files.push(csv);
    let mut metrics = run.metrics_map();
    if let Some(f) = &run.failure {
        metrics.insert("failure".into(), Value::String(f.to_string()));
        metrics.insert("complete".into(), Value::Bool(false));
    } else {
        metrics.insert("complete".into(), Value::Bool(true));
    }
    metrics.insert(
        "step_dependent".into(),
        json!(ismh_scenario::dynrun::step_dependent_metrics(&run.naming)),
    );
    let mut doc = Map::new();
    doc.insert(run.controller.clone(), Value::Object(metrics));
    let path = dir.join("metrics.json");
    write_json(&path, &Value::Object(doc))?;
    files.push(path);
    let path = dir.join("conditions.json");
    write_json(&path, &json!(loaded.report))?;
    files.push(path);
    if plots {
        let title = format!(
            "{} — {}",
            loaded.scenario.metadata.name, loaded.scenario.metadata.description
        );
        files.extend(write_overview(&dir.join("overview"), &title, run)?);
    }
    Ok(files)
}

//! Writing runs: trajectory CSV, `metrics.json` with the figure names of spec §9, and
//! readable tables.

use std::fs;
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};

use ismh::{Condition, Metrics};
use serde_json::{Map, Value};

use crate::dynrun::{metrics_map, DynRun};
use crate::paper::{fjr_naming, PaperRun};
use crate::{CliError, Result};

/// Creates the output folder and proves it writable, before any run starts.
///
/// # Errors
/// [`CliError::Io`] naming the folder.
pub fn prepare_output_dir(dir: &Path) -> Result<()> {
    fs::create_dir_all(dir).map_err(|source| CliError::Io {
        action: "cannot create output folder",
        path: dir.to_path_buf(),
        source,
    })?;
    let probe = dir.join(".ismh-write-check");
    fs::write(&probe, b"").map_err(|source| CliError::Io {
        action: "cannot create files in output folder",
        path: dir.to_path_buf(),
        source,
    })?;
    let _ = fs::remove_file(probe);
    Ok(())
}

fn create(path: PathBuf) -> Result<BufWriter<fs::File>> {
    fs::File::create(&path)
        .map(BufWriter::new)
        .map_err(|source| CliError::Io {
            action: "cannot write",
            path,
            source,
        })
}

fn io_at(path: &Path) -> impl FnOnce(std::io::Error) -> CliError + '_ {
    move |source| CliError::Io {
        action: "cannot write",
        path: path.to_path_buf(),
        source,
    }
}

/// Writes `<controller>.csv` per run, `metrics.json` (controller → figures) and
/// `conditions.json` (controller → gain conditions) into `dir`; returns the files.
///
/// # Errors
/// [`CliError::Io`] naming the file.
pub fn write_runs(dir: &Path, runs: &[PaperRun]) -> Result<Vec<PathBuf>> {
    let mut written = Vec::new();
    let mut metrics = Map::new();
    let mut conditions = Map::new();
    for r in runs {
        let run = DynRun::from_run(r.run.clone(), fjr_naming());
        let name = run.controller.clone();
        let path = dir.join(format!("{name}.csv"));
        let mut w = create(path.clone())?;
        run.write_csv(&mut w).map_err(io_at(&path))?;
        w.flush().map_err(io_at(&path))?;
        written.push(path);
        metrics.insert(name.clone(), Value::Object(run.metrics_map()));
        conditions.insert(
            name,
            serde_json::to_value(&r.conditions).unwrap_or(Value::Null),
        );
    }
    for (file, value) in [("metrics.json", metrics), ("conditions.json", conditions)] {
        let path = dir.join(file);
        let text = serde_json::to_string_pretty(&Value::Object(value))
            .map_err(|e| CliError::Usage(format!("cannot encode {file}: {e}")))?;
        fs::write(&path, text + "\n").map_err(io_at(&path))?;
        written.push(path);
    }
    Ok(written)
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

/// A markdown table of FJR runs: one row per figure of merit, one column per run.
pub fn metrics_table(runs: &[(String, &Metrics)]) -> String {
    let maps: Vec<(String, Map<String, Value>)> = runs
        .iter()
        .map(|(name, m)| (name.clone(), metrics_map(m, &fjr_naming())))
        .collect();
    metrics_table_maps(&maps)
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

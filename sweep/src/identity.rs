//! The identity of a sweep: what its results folder holds, recorded in `sweep.json`
//! before the first run, so that `--resume` and `sweep-merge` never mix two sweeps.

use ismh_scenario::IoAction;
use std::path::Path;

use serde::{Deserialize, Serialize};
use serde_json::Value;

use crate::error::{io_error, Result, SweepError};
use crate::plan::{Distribution, Shard, SweepPlan};

/// The file of a folder's identity.
pub const IDENTITY_FILE: &str = "sweep.json";

/// Version of the `sweep.json` layout.
pub const IDENTITY_FORMAT: u32 = 1;

/// The program whose results a folder holds: a new version may change results.
pub fn program() -> String {
    format!("ismh {}", env!("CARGO_PKG_VERSION"))
}

/// A 64-bit FNV-1a digest in hex (a fingerprint of content, not a cryptographic hash).
pub fn digest(bytes: &[u8]) -> String {
    let h = bytes.iter().fold(0xcbf2_9ce4_8422_2325_u64, |h, &b| {
        (h ^ u64::from(b)).wrapping_mul(0x0000_0100_0000_01b3)
    });
    format!("{h:016x}")
}

/// A JSON value with the keys of every object sorted (a canonical form to hash).
fn sorted(v: &Value) -> Value {
    match v {
        Value::Object(m) => {
            let mut keys: Vec<&String> = m.keys().collect();
            keys.sort();
            Value::Object(
                keys.into_iter()
                    .map(|k| (k.clone(), sorted(&m[k])))
                    .collect(),
            )
        }
        Value::Array(a) => Value::Array(a.iter().map(sorted).collect()),
        other => other.clone(),
    }
}

/// One scenario of a sweep: its path (as the records name it) and its resolved table.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ScenarioIdentity {
    /// The path, as given on the command line and written in every record.
    pub file: String,
    /// [`digest`] of the canonical JSON text of the parsed table.
    pub digest: String,
    /// The parsed table, keys sorted (to say which keys differ).
    pub table: Value,
}

/// Everything that decides the bytes of a sweep's results, but not which part of it a
/// folder holds.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct SweepDefinition {
    /// The program (results may change between versions).
    pub program: String,
    /// The scenarios.
    pub scenarios: Vec<ScenarioIdentity>,
    /// Grid parameters and their values.
    pub grid: Vec<(String, Vec<f64>)>,
    /// Sampled parameters.
    pub samples: Vec<(String, Distribution)>,
    /// Samples per file and grid point.
    pub samples_per_point: u64,
    /// The sweep seed.
    pub seed: u64,
    /// Runs of the whole sweep.
    pub runs: u64,
}

/// The contents of `sweep.json`: the sweep, the shard the folder holds, and the digest
/// of the definition (compared as text, so that no value is trusted to survive a round
/// trip through decimal).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct SweepIdentity {
    /// [`IDENTITY_FORMAT`].
    pub format: u32,
    /// [`digest`] of the definition's JSON text.
    pub digest: String,
    /// Which part of the sweep the folder holds.
    pub shard: Shard,
    /// The sweep.
    pub sweep: SweepDefinition,
}

impl SweepDefinition {
    /// The definition of a plan.
    ///
    /// # Errors
    /// An invalid plan.
    pub fn of(plan: &SweepPlan) -> Result<SweepDefinition> {
        let runs = plan.validate()?;
        let scenarios = plan
            .files
            .iter()
            .map(|(path, table)| {
                let table = sorted(&serde_json::to_value(table).unwrap_or(Value::Null));
                let text = serde_json::to_string(&table).unwrap_or_default();
                ScenarioIdentity {
                    file: path.display().to_string(),
                    digest: digest(text.as_bytes()),
                    table,
                }
            })
            .collect();
        Ok(SweepDefinition {
            program: program(),
            scenarios,
            grid: plan.grid.clone(),
            samples: plan.samples.clone(),
            samples_per_point: plan.per_point,
            seed: plan.seed,
            runs,
        })
    }

    /// The digest of the definition.
    pub fn digest(&self) -> String {
        digest(serde_json::to_string(self).unwrap_or_default().as_bytes())
    }

    /// What differs from `other` (`self` is what the folder holds), one item per field;
    /// empty when only decimal round-off of values differs.
    pub fn differences(&self, other: &SweepDefinition) -> Vec<String> {
        let mut d = Vec::new();
        if self.program != other.program {
            d.push(format!(
                "written by {}, this is {}",
                self.program, other.program
            ));
        }
        let files = |s: &SweepDefinition| -> Vec<String> {
            s.scenarios.iter().map(|x| x.file.clone()).collect()
        };
        if files(self) != files(other) {
            d.push(format!(
                "scenario files {:?}, not {:?}",
                files(self),
                files(other)
            ));
        } else {
            for (a, b) in self.scenarios.iter().zip(&other.scenarios) {
                if a.digest != b.digest {
                    let mut keys = Vec::new();
                    diff_keys(&a.table, &b.table, "", &mut keys);
                    d.push(format!(
                        "scenario {} has changed since ({})",
                        a.file,
                        if keys.is_empty() {
                            "content differs".into()
                        } else {
                            keys.join(", ")
                        }
                    ));
                }
            }
        }
        if text(&self.grid) != text(&other.grid) {
            d.push(format!(
                "grid {}, not {}",
                describe_grid(&self.grid),
                describe_grid(&other.grid)
            ));
        }
        if text(&self.samples) != text(&other.samples) {
            d.push(format!(
                "samples {}, not {}",
                text(&self.samples),
                text(&other.samples)
            ));
        }
        if self.samples_per_point != other.samples_per_point {
            d.push(format!(
                "--samples {}, not {}",
                self.samples_per_point, other.samples_per_point
            ));
        }
        if self.seed != other.seed {
            d.push(format!("--seed {}, not {}", self.seed, other.seed));
        }
        if d.is_empty() && self.runs != other.runs {
            d.push(format!("{} runs, not {}", self.runs, other.runs));
        }
        d
    }
}

/// JSON text of anything serializable (for comparing and printing).
fn text<T: Serialize>(v: &T) -> String {
    serde_json::to_string(v).unwrap_or_default()
}

fn describe_grid(grid: &[(String, Vec<f64>)]) -> String {
    if grid.is_empty() {
        return "none".into();
    }
    grid.iter()
        .map(|(k, v)| match v.as_slice() {
            [x] => format!("{k}={x}"),
            [first, .., last] => format!("{k}={first}…{last} ({} values)", v.len()),
            [] => format!("{k}=()"),
        })
        .collect::<Vec<_>>()
        .join(" ")
}

/// Dotted keys where two tables differ (at most 5).
fn diff_keys(a: &Value, b: &Value, at: &str, out: &mut Vec<String>) {
    if out.len() >= 5 {
        return;
    }
    let key = |k: &str| {
        if at.is_empty() {
            k.to_string()
        } else {
            format!("{at}.{k}")
        }
    };
    match (a, b) {
        (Value::Object(x), Value::Object(y)) => {
            for (k, va) in x {
                match y.get(k) {
                    Some(vb) => diff_keys(va, vb, &key(k), out),
                    None => out.push(format!("{} removed", key(k))),
                }
            }
            for k in y.keys().filter(|k| !x.contains_key(*k)) {
                out.push(format!("{} added", key(k)));
            }
        }
        (Value::Array(x), Value::Array(y)) if x.len() == y.len() => {
            for (i, (va, vb)) in x.iter().zip(y).enumerate() {
                diff_keys(va, vb, &key(&i.to_string()), out);
            }
        }
        _ if a != b => out.push(format!(
            "{} was {a}, now {b}",
            if at.is_empty() { "(top)" } else { at }
        )),
        _ => {}
    }
    out.truncate(5);
}

impl SweepIdentity {
    /// The identity of shard `shard` of a plan.
    ///
    /// # Errors
    /// An invalid plan.
    pub fn of(plan: &SweepPlan, shard: Shard) -> Result<SweepIdentity> {
        let sweep = SweepDefinition::of(plan)?;
        Ok(SweepIdentity {
            format: IDENTITY_FORMAT,
            digest: sweep.digest(),
            shard,
            sweep,
        })
    }

    /// Reads a folder's `sweep.json`; `None` when there is none.
    ///
    /// # Errors
    /// An unreadable or invalid file.
    pub fn read(dir: &Path) -> Result<Option<SweepIdentity>> {
        let path = dir.join(IDENTITY_FILE);
        match std::fs::read_to_string(&path) {
            Ok(text) => serde_json::from_str(&text)
                .map(Some)
                .map_err(crate::error::not_a("a sweep identity", path)),
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => Ok(None),
            Err(e) => Err(io_error(IoAction::Read, path)(e)),
        }
    }

    /// Writes `sweep.json` into `dir` (atomically, through a temporary file).
    ///
    /// # Errors
    /// I/O errors naming the file.
    pub fn write(&self, dir: &Path) -> Result<()> {
        let text = serde_json::to_string_pretty(self).unwrap_or_default() + "\n";
        crate::results::write_atomically(&dir.join(IDENTITY_FILE), text.as_bytes())
    }

    /// Refuses unless `other` is the same sweep (and, with `same_shard`, the same shard).
    ///
    /// # Errors
    /// [`SweepError::NotTheSameSweep`] saying what differs.
    pub fn ensure_same(
        &self,
        other: &SweepIdentity,
        dir: &Path,
        same_shard: bool,
        hint: &'static str,
    ) -> Result<()> {
        let mut differences = Vec::new();
        if self.digest != other.digest {
            differences = self.sweep.differences(&other.sweep);
            if differences.is_empty() {
                differences.push(format!(
                    "definition digest {}, not {}",
                    self.digest, other.digest
                ));
            }
        }
        if same_shard && self.shard != other.shard {
            differences.push(format!(
                "shard {}, not {}",
                shard_text(self.shard),
                shard_text(other.shard)
            ));
        }
        if differences.is_empty() {
            Ok(())
        } else {
            Err(SweepError::NotTheSameSweep {
                folder: dir.to_path_buf(),
                differences,
                hint,
            })
        }
    }
}

fn shard_text(s: Shard) -> String {
    if s == Shard::WHOLE {
        "none (the whole sweep)".into()
    } else {
        s.to_string()
    }
}

//! Sweeps: many runs of one or more scenarios over parameter grids and random samples,
//! in parallel, with nothing lost.
//!
//! * `--set key=a:b:step` (inclusive grid), `--set key=v1,v2,…` (list), `--set key=v`;
//!   `--sample key=normal(mean,std)` or `uniform(low,high)` (drawn per run), and
//!   `--sample key=seed` (the run's own seed, e.g. for seeded noise disturbances).
//!   Keys are dotted paths into the scenario file; list elements by index
//!   (`disturbances.unmatched.0.amplitude`).
//! * Run `id` enumerates file × grid point × sample; its seed is a hash of the sweep seed
//!   and the id, so every run is the same whatever the thread count or shard split.
//! * Each finished run is appended to `results.jsonl` and `results.csv` and flushed, one
//!   whole line per write; a run that fails is recorded with its reason and the sweep goes
//!   on. `--resume` skips the ids already there (and drops a torn last line). When a sweep
//!   completes, both files are rewritten sorted by id, so any thread count, any shard
//!   split merged with `ismh sweep-merge`, or an interrupted and resumed sweep give the
//!   same bytes.

use std::collections::BTreeSet;
use std::fs::{File, OpenOptions};
use std::io::{BufRead, BufReader, Write};
use std::path::{Path, PathBuf};
use std::sync::Mutex;

use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use serde_json::{Map, Value};

use ismh_output::files::prepare_output_dir;
use ismh_output::plot;
use ismh_scenario::scenario::{set_dotted, Format, Scenario};
use ismh_scenario::{CliError, IoAction, Result};

/// A random distribution for `--sample`.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(tag = "type", rename_all = "snake_case")]
pub enum Distribution {
    /// Normal with the given mean and standard deviation.
    Normal {
        /// Mean.
        mean: f64,
        /// Standard deviation (≥ 0).
        std: f64,
    },
    /// Uniform on [low, high).
    Uniform {
        /// Lower end.
        low: f64,
        /// Upper end.
        high: f64,
    },
    /// The run's seed (an integer), for seeded random disturbances.
    Seed,
}

/// The deterministic generator of the sweep: splitmix64.
#[derive(Clone, Debug)]
pub struct SplitMix64(u64);

impl SplitMix64 {
    /// A generator from a seed.
    pub fn new(seed: u64) -> Self {
        SplitMix64(seed)
    }
    /// The next 64 random bits.
    pub fn next_u64(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }
    /// Uniform in [0, 1).
    pub fn next_f64(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 / (1u64 << 53) as f64
    }
    /// Standard normal (Box–Muller).
    pub fn next_normal(&mut self) -> f64 {
        let u1 = 1.0 - self.next_f64();
        let u2 = self.next_f64();
        (-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos()
    }
}

/// The seed of run `id` of a sweep with seed `seed`.
pub fn run_seed(seed: u64, id: u64) -> u64 {
    let mut g = SplitMix64::new(seed ^ SplitMix64::new(id).next_u64());
    g.next_u64()
}

fn usage(msg: String) -> CliError {
    CliError::Usage(msg)
}

fn number(text: &str, what: &str) -> Result<f64> {
    let v: f64 = text
        .trim()
        .parse()
        .map_err(|_| usage(format!("{what}: `{text}` is not a number")))?;
    if v.is_finite() {
        Ok(v)
    } else {
        Err(usage(format!("{what}: `{text}` is not finite")))
    }
}

/// Parses `key=a:b:step`, `key=v1,v2,…` or `key=v` into the grid values.
///
/// # Errors
/// [`CliError::Usage`] saying what is wrong with the argument.
pub fn parse_set(arg: &str) -> Result<(String, Vec<f64>)> {
    let (key, spec) = arg.split_once('=').ok_or_else(|| {
        usage(format!(
            "--set {arg}: expected key=a:b:step, key=v1,v2 or key=v"
        ))
    })?;
    let key = key.trim().to_string();
    if key.is_empty() {
        return Err(usage(format!("--set {arg}: empty key")));
    }
    let what = format!("--set {key}");
    let values = if spec.contains(':') {
        let parts: Vec<&str> = spec.split(':').collect();
        let [a, b, step] = parts[..] else {
            return Err(usage(format!("{what}: a range is a:b:step, got `{spec}`")));
        };
        let (a, b, step) = (number(a, &what)?, number(b, &what)?, number(step, &what)?);
        if step <= 0.0 || b < a {
            return Err(usage(format!(
                "{what}: a range a:b:step needs a ≤ b and step > 0, got {a}:{b}:{step}"
            )));
        }
        let n = ((b - a) / step + 1e-9).floor() as u64 + 1;
        if n > 1_000_000 {
            return Err(usage(format!(
                "{what}: {n} grid values are too many (at most 10⁶)"
            )));
        }
        (0..n).map(|i| a + step * i as f64).collect()
    } else {
        spec.split(',')
            .map(|v| number(v, &what))
            .collect::<Result<Vec<f64>>>()?
    };
    Ok((key, values))
}

/// Parses `key=normal(mean,std)`, `key=uniform(low,high)` or `key=seed`.
///
/// # Errors
/// [`CliError::Usage`] saying what is wrong with the argument.
pub fn parse_sample(arg: &str) -> Result<(String, Distribution)> {
    let (key, spec) = arg.split_once('=').ok_or_else(|| {
        usage(format!(
            "--sample {arg}: expected key=normal(mean,std), key=uniform(low,high) or key=seed"
        ))
    })?;
    let key = key.trim().to_string();
    let what = format!("--sample {key}");
    let spec = spec.trim();
    if spec == "seed" {
        return Ok((key, Distribution::Seed));
    }
    let (name, rest) = spec.split_once('(').ok_or_else(|| {
        usage(format!(
            "{what}: expected normal(mean,std), uniform(low,high) or seed"
        ))
    })?;
    let inner = rest
        .strip_suffix(')')
        .ok_or_else(|| usage(format!("{what}: missing `)`")))?;
    let args: Vec<f64> = inner
        .split(',')
        .map(|v| number(v, &what))
        .collect::<Result<_>>()?;
    let dist = match (name.trim(), &args[..]) {
        ("normal", &[mean, std]) if std >= 0.0 => Distribution::Normal { mean, std },
        ("uniform", &[low, high]) if low < high => Distribution::Uniform { low, high },
        _ => {
            return Err(usage(format!(
                "{what}: `{spec}` is not normal(mean, std ≥ 0) or uniform(low < high)"
            )))
        }
    };
    Ok((key, dist))
}

/// What a sweep runs.
#[derive(Clone, Debug)]
pub struct SweepPlan {
    /// The scenario files and their parsed tables.
    pub files: Vec<(PathBuf, toml::Table)>,
    /// Grid parameters (Cartesian product).
    pub grid: Vec<(String, Vec<f64>)>,
    /// Sampled parameters.
    pub samples: Vec<(String, Distribution)>,
    /// Samples per file and grid point.
    pub per_point: u64,
    /// The sweep seed.
    pub seed: u64,
}

/// The inputs of one run.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct RunInputs {
    /// Run id.
    pub id: u64,
    /// Its seed.
    pub seed: u64,
    /// The scenario file.
    pub file: String,
    /// Parameter values, in the order of the plan (grid, then samples).
    pub values: Vec<(String, Value)>,
}

fn read_table(path: &Path) -> Result<toml::Table> {
    let text = std::fs::read_to_string(path).map_err(|source| CliError::Io {
        action: IoAction::ReadScenario,
        path: path.to_path_buf(),
        source,
    })?;
    let parse = |message: String| CliError::Parse {
        path: path.to_path_buf(),
        message,
    };
    match Format::of(path)? {
        Format::Toml => toml::from_str(&text).map_err(|e| parse(e.to_string())),
        Format::Json => {
            let v: Value = serde_json::from_str(&text).map_err(|e| parse(e.to_string()))?;
            let t: toml::Value = serde_json::from_value(v).map_err(|e| parse(e.to_string()))?;
            t.as_table()
                .cloned()
                .ok_or_else(|| parse("a scenario is a table".into()))
        }
    }
}

impl SweepPlan {
    /// A plan over files; parses them (and checks the first run of each) now.
    ///
    /// # Errors
    /// Unreadable or invalid files, parameters that name no field.
    pub fn new(
        files: &[PathBuf],
        grid: Vec<(String, Vec<f64>)>,
        samples: Vec<(String, Distribution)>,
        per_point: u64,
        seed: u64,
    ) -> Result<SweepPlan> {
        if files.is_empty() {
            return Err(usage("a sweep needs at least one scenario file".into()));
        }
        let files = files
            .iter()
            .map(|p| Ok((p.clone(), read_table(p)?)))
            .collect::<Result<Vec<_>>>()?;
        let plan = SweepPlan {
            files,
            grid,
            samples,
            per_point: per_point.max(1),
            seed,
        };
        for (f, (path, _)) in plan.files.iter().enumerate() {
            // The file itself must be valid, and every key must name a field: the first
            // run of the file must parse. Its values may still be rejected (a sampled J
            // below zero): such runs are recorded as invalid, not refused.
            Scenario::load(path)?
                .check()
                .map_err(|source| CliError::Scenario {
                    path: path.clone(),
                    source,
                })?;
            let id = f as u64 * plan.points_per_file() * plan.per_point;
            plan.scenario(&plan.inputs(id))?;
        }
        Ok(plan)
    }

    fn points_per_file(&self) -> u64 {
        self.grid.iter().map(|(_, v)| v.len() as u64).product()
    }

    /// Number of runs.
    pub fn len(&self) -> u64 {
        self.files.len() as u64 * self.points_per_file() * self.per_point
    }

    /// `true` when the plan has no runs.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// The inputs of run `id` (`id < len()`).
    pub fn inputs(&self, id: u64) -> RunInputs {
        let per_file = self.points_per_file() * self.per_point;
        let file = (id / per_file.max(1)) as usize;
        let mut point = (id % per_file.max(1)) / self.per_point;
        let seed = run_seed(self.seed, id);
        let mut values = Vec::new();
        // The last grid parameter varies fastest.
        let mut picks = vec![0usize; self.grid.len()];
        for (i, (_, v)) in self.grid.iter().enumerate().rev() {
            let n = v.len() as u64;
            picks[i] = (point % n) as usize;
            point /= n;
        }
        for ((key, v), pick) in self.grid.iter().zip(picks) {
            values.push((key.clone(), Value::from(v[pick])));
        }
        let mut rng = SplitMix64::new(seed);
        for (key, dist) in &self.samples {
            let v = match dist {
                Distribution::Normal { mean, std } => Value::from(mean + std * rng.next_normal()),
                Distribution::Uniform { low, high } => {
                    Value::from(low + (high - low) * rng.next_f64())
                }
                Distribution::Seed => Value::from(seed >> 11),
            };
            values.push((key.clone(), v));
        }
        RunInputs {
            id,
            seed,
            file: self.files[file.min(self.files.len() - 1)]
                .0
                .display()
                .to_string(),
            values,
        }
    }

    /// The scenario of a run.
    ///
    /// # Errors
    /// A key that cannot be set, or values the scenario rejects when parsing.
    pub fn scenario(&self, inputs: &RunInputs) -> Result<Scenario> {
        let (path, table) = self
            .files
            .iter()
            .find(|(p, _)| p.display().to_string() == inputs.file)
            .ok_or_else(|| usage(format!("no file {}", inputs.file)))?;
        let mut table = table.clone();
        for (key, value) in &inputs.values {
            let v: toml::Value =
                serde_json::from_value(value.clone()).map_err(|e| usage(format!("{key}: {e}")))?;
            set_dotted(&mut table, key, v).map_err(usage)?;
        }
        let text = toml::to_string(&table).map_err(|e| usage(e.to_string()))?;
        Scenario::parse(&text, Format::Toml, path)
    }
}

/// One line of the results.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct RunRecord {
    /// The run's inputs.
    #[serde(flatten)]
    pub inputs: RunInputs,
    /// `ok`, `failed` (stopped early: diverged, step size underflow …) or `invalid`
    /// (the parameter values were rejected).
    pub status: String,
    /// Why it failed.
    pub error: Option<String>,
    /// The controller.
    pub controller: Option<String>,
    /// Figures of merit (also for a failed run, over the part simulated).
    pub metrics: Map<String, Value>,
}

fn execute_run(plan: &SweepPlan, id: u64) -> RunRecord {
    let inputs = plan.inputs(id);
    let invalid = |inputs: RunInputs, e: String| RunRecord {
        inputs,
        status: "invalid".into(),
        error: Some(e),
        controller: None,
        metrics: Map::new(),
    };
    let scenario = match plan.scenario(&inputs) {
        Ok(s) => s,
        Err(e) => return invalid(inputs, e.to_string()),
    };
    let outcome = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| scenario.run(None)));
    match outcome {
        Ok(Ok(run)) => RunRecord {
            status: if run.failure.is_some() {
                "failed"
            } else {
                "ok"
            }
            .into(),
            error: run.failure.as_ref().map(|e| e.to_string()),
            controller: Some(run.controller.clone()),
            metrics: run.metrics_map(),
            inputs,
        },
        Ok(Err(e)) => invalid(inputs, e.to_string()),
        Err(_) => invalid(inputs, "the run panicked (a bug: please report it)".into()),
    }
}

/// Sweep settings.
#[derive(Clone, Debug)]
pub struct SweepOptions {
    /// Output folder.
    pub out: PathBuf,
    /// Continue a sweep in `out`.
    pub resume: bool,
    /// Run only ids with id % count == index.
    pub shard: (u64, u64),
    /// Worker threads (default: all cores).
    pub threads: Option<usize>,
    /// No progress bar.
    pub quiet: bool,
}

/// Parses `I/N`.
///
/// # Errors
/// [`CliError::Usage`] unless 0 ≤ I < N.
pub fn parse_shard(arg: &str) -> Result<(u64, u64)> {
    let err = || usage(format!("--shard {arg}: expected I/N with 0 ≤ I < N"));
    let (i, n) = arg.split_once('/').ok_or_else(err)?;
    let (i, n): (u64, u64) = (
        i.trim().parse().map_err(|_| err())?,
        n.trim().parse().map_err(|_| err())?,
    );
    if n == 0 || i >= n {
        return Err(err());
    }
    Ok((i, n))
}

const JSONL: &str = "results.jsonl";
const CSV: &str = "results.csv";

/// Reads whole records from a results file, dropping a torn last line (a sweep killed
/// mid-write) from the file itself.
///
/// # Errors
/// I/O errors; a line in the middle that is not a record.
pub fn read_records(path: &Path) -> Result<Vec<RunRecord>> {
    let io = |source| CliError::Io {
        action: IoAction::ReadResults,
        path: path.to_path_buf(),
        source,
    };
    let text = std::fs::read_to_string(path).map_err(io)?;
    let mut records = Vec::new();
    let mut good_bytes = 0;
    let mut offset = 0;
    for line in text.split_inclusive('\n') {
        offset += line.len();
        if !line.ends_with('\n') {
            break;
        }
        match serde_json::from_str::<RunRecord>(line.trim_end()) {
            Ok(r) => {
                records.push(r);
                good_bytes = offset;
            }
            Err(e) if offset == text.len() => {
                let _ = e;
                break;
            }
            Err(e) => {
                return Err(CliError::Parse {
                    path: path.to_path_buf(),
                    message: format!("a results line is not a run record: {e}"),
                })
            }
        }
    }
    if good_bytes < text.len() {
        let f = OpenOptions::new().write(true).open(path).map_err(io)?;
        f.set_len(good_bytes as u64).map_err(io)?;
    }
    Ok(records)
}

fn csv_header(record: &RunRecord) -> Vec<String> {
    let mut h = vec!["id", "seed", "file", "status", "controller"]
        .into_iter()
        .map(String::from)
        .collect::<Vec<_>>();
    h.extend(record.inputs.values.iter().map(|(k, _)| k.clone()));
    h.extend(record.metrics.keys().cloned());
    h.push("error".into());
    h
}

fn csv_field(s: &str) -> String {
    if s.contains([',', '"', '\n']) {
        format!("\"{}\"", s.replace('"', "\"\""))
    } else {
        s.to_string()
    }
}

fn csv_line(header: &[String], record: &RunRecord) -> String {
    let value_text = |v: &Value| match v {
        Value::String(s) => s.clone(),
        Value::Null => String::new(),
        other => other.to_string(),
    };
    let fields: Vec<String> = header
        .iter()
        .map(|h| match h.as_str() {
            "id" => record.inputs.id.to_string(),
            "seed" => record.inputs.seed.to_string(),
            "file" => record.inputs.file.clone(),
            "status" => record.status.clone(),
            "controller" => record.controller.clone().unwrap_or_default(),
            "error" => record.error.clone().unwrap_or_default(),
            key => record
                .inputs
                .values
                .iter()
                .find(|(k, _)| k == key)
                .map(|(_, v)| value_text(v))
                .or_else(|| record.metrics.get(key).map(value_text))
                .unwrap_or_default(),
        })
        .map(|f| csv_field(&f))
        .collect();
    fields.join(",") + "\n"
}

/// Appends records as they finish: one whole line per write, flushed.
struct Appender {
    jsonl: File,
    csv: File,
    header: Option<Vec<String>>,
}

impl Appender {
    fn append(&mut self, record: &RunRecord) -> std::io::Result<()> {
        let mut line = serde_json::to_string(record).map_err(std::io::Error::other)?;
        line.push('\n');
        self.jsonl.write_all(line.as_bytes())?;
        self.jsonl.flush()?;
        if self.header.is_none() {
            let header = csv_header(record);
            self.csv.write_all((header.join(",") + "\n").as_bytes())?;
            self.header = Some(header);
        }
        if let Some(h) = &self.header {
            self.csv.write_all(csv_line(h, record).as_bytes())?;
        }
        self.csv.flush()
    }
}

/// Writes records sorted by id as the canonical `results.jsonl` and `results.csv`
/// (atomically, through a temporary file).
///
/// # Errors
/// I/O errors naming the file.
pub fn write_canonical(dir: &Path, records: &mut Vec<RunRecord>) -> Result<()> {
    records.sort_by_key(|r| r.inputs.id);
    records.dedup_by_key(|r| r.inputs.id);
    let mut jsonl = String::new();
    for r in records.iter() {
        jsonl.push_str(&serde_json::to_string(r).map_err(|e| usage(e.to_string()))?);
        jsonl.push('\n');
    }
    let header = records
        .iter()
        .find(|r| !r.metrics.is_empty())
        .or(records.first())
        .map(csv_header);
    let mut csv = String::new();
    if let Some(h) = &header {
        csv.push_str(&(h.join(",") + "\n"));
        for r in records.iter() {
            csv.push_str(&csv_line(h, r));
        }
    }
    for (name, text) in [(JSONL, jsonl), (CSV, csv)] {
        let path = dir.join(name);
        let tmp = dir.join(format!(".{name}.tmp"));
        let io = |source| CliError::Io {
            action: IoAction::Write,
            path: path.clone(),
            source,
        };
        std::fs::write(&tmp, text).map_err(io)?;
        std::fs::rename(&tmp, &path).map_err(io)?;
    }
    Ok(())
}

/// What a finished sweep did.
#[derive(Clone, Debug, Serialize)]
pub struct SweepOutcome {
    /// Runs in the plan (this shard).
    pub planned: u64,
    /// Runs done before (resume).
    pub skipped: u64,
    /// Runs done now.
    pub ran: u64,
    /// Records with status other than `ok`.
    pub not_ok: u64,
}

/// Runs a sweep into `options.out`.
///
/// # Errors
/// Bad options or an unwritable folder (before any run), I/O errors while writing.
pub fn run_sweep(plan: &SweepPlan, options: &SweepOptions) -> Result<SweepOutcome> {
    let out = &options.out;
    let jsonl_path = out.join(JSONL);
    if jsonl_path.exists() && !options.resume {
        return Err(usage(format!(
            "{} exists: add --resume to continue that sweep, or choose another --out",
            jsonl_path.display()
        )));
    }
    prepare_output_dir(out)?;
    let done: Vec<RunRecord> = if jsonl_path.exists() {
        read_records(&jsonl_path)?
    } else {
        Vec::new()
    };
    let done_ids: BTreeSet<u64> = done.iter().map(|r| r.inputs.id).collect();
    let (index, count) = options.shard;
    let mine: Vec<u64> = (0..plan.len()).filter(|id| id % count == index).collect();
    let pending: Vec<u64> = mine
        .iter()
        .copied()
        .filter(|id| !done_ids.contains(id))
        .collect();
    let open = |name: &str| {
        let path = out.join(name);
        OpenOptions::new()
            .create(true)
            .append(true)
            .open(&path)
            .map_err(|source| CliError::Io {
                action: IoAction::Write,
                path,
                source,
            })
    };
    let csv_header_existing = std::fs::File::open(out.join(CSV)).ok().and_then(|f| {
        let mut first = String::new();
        BufReader::new(f).read_line(&mut first).ok()?;
        let h: Vec<String> = first.trim_end().split(',').map(String::from).collect();
        (!first.is_empty()).then_some(h)
    });
    let appender = Mutex::new(Appender {
        jsonl: open(JSONL)?,
        csv: open(CSV)?,
        header: csv_header_existing,
    });
    let (bar, _) = ismh_output::progress::progress_for("sweep", 0.0, 0.0, true);
    bar.set_length(pending.len() as u64);
    if !options.quiet && std::io::IsTerminal::is_terminal(&std::io::stderr()) {
        if let Ok(style) = indicatif::ProgressStyle::with_template(
            "sweep [{bar:40}] {pos}/{len} runs, {per_sec}, eta {eta}",
        ) {
            bar.set_style(style.progress_chars("=> "));
        }
        bar.set_draw_target(indicatif::ProgressDrawTarget::stderr());
    }
    let write_error: Mutex<Option<CliError>> = Mutex::new(None);
    let work = || {
        pending.par_iter().for_each(|&id| {
            let record = execute_run(plan, id);
            let mut a = match appender.lock() {
                Ok(a) => a,
                Err(poisoned) => poisoned.into_inner(),
            };
            if let Err(source) = a.append(&record) {
                if let Ok(mut slot) = write_error.lock() {
                    slot.get_or_insert(CliError::Io {
                        action: IoAction::Append,
                        path: jsonl_path.clone(),
                        source,
                    });
                }
            }
            bar.inc(1);
        })
    };
    match options.threads {
        Some(n) => rayon::ThreadPoolBuilder::new()
            .num_threads(n.max(1))
            .build()
            .map_err(|e| usage(format!("--threads: {e}")))?
            .install(work),
        None => work(),
    }
    bar.finish_and_clear();
    if let Some(e) = write_error.into_inner().ok().flatten() {
        return Err(e);
    }
    drop(appender);
    let mut records = read_records(&jsonl_path)?;
    let not_ok = records.iter().filter(|r| r.status != "ok").count() as u64;
    write_canonical(out, &mut records)?;
    Ok(SweepOutcome {
        planned: mine.len() as u64,
        skipped: (mine.len() - pending.len()) as u64,
        ran: pending.len() as u64,
        not_ok,
    })
}

/// Merges the results of shards (folders with `results.jsonl`) into `out`.
///
/// # Errors
/// Unreadable inputs or an unwritable output.
pub fn merge(inputs: &[PathBuf], out: &Path) -> Result<usize> {
    let mut all = Vec::new();
    for dir in inputs {
        all.extend(read_records(&dir.join(JSONL))?);
    }
    prepare_output_dir(out)?;
    write_canonical(out, &mut all)?;
    Ok(all.len())
}

/// Quantile summary of one metric for one controller.
#[derive(Clone, Debug, Serialize)]
pub struct MetricSummary {
    /// Controller name.
    pub controller: String,
    /// Metric name.
    pub metric: String,
    /// Runs with a finite value.
    pub n: usize,
    /// Quantiles 5 %, 25 %, 50 %, 75 %, 95 %.
    pub quantiles: [f64; 5],
    /// Smallest and largest value.
    pub min: f64,
    /// Largest value (the worst case for errors, energies, sliding variables).
    pub max: f64,
    /// Inputs of the run with the largest value.
    pub worst: RunInputs,
}

fn quantile(sorted: &[f64], q: f64) -> f64 {
    if sorted.is_empty() {
        return f64::NAN;
    }
    let pos = q * (sorted.len() - 1) as f64;
    let (lo, hi) = (pos.floor() as usize, pos.ceil() as usize);
    sorted[lo] + (sorted[hi] - sorted[lo]) * (pos - lo as f64)
}

/// Per controller and metric: quantiles and the worst case with its inputs.
pub fn summarize(records: &[RunRecord]) -> Vec<MetricSummary> {
    let mut keys: Vec<(String, String)> = Vec::new();
    for r in records.iter().filter(|r| r.status == "ok") {
        let c = r.controller.clone().unwrap_or_default();
        for k in r.metrics.keys() {
            if !keys.contains(&(c.clone(), k.clone())) {
                keys.push((c.clone(), k.clone()));
            }
        }
    }
    keys.into_iter()
        .filter_map(|(c, k)| {
            let mut vals: Vec<(f64, &RunRecord)> = records
                .iter()
                .filter(|r| r.status == "ok" && r.controller.as_deref() == Some(c.as_str()))
                .filter_map(|r| r.metrics.get(&k).and_then(Value::as_f64).map(|v| (v, r)))
                .filter(|(v, _)| v.is_finite())
                .collect();
            vals.sort_by(|a, b| a.0.total_cmp(&b.0));
            let (max, worst) = *vals.last()?;
            let sorted: Vec<f64> = vals.iter().map(|(v, _)| *v).collect();
            Some(MetricSummary {
                controller: c,
                metric: k,
                n: sorted.len(),
                quantiles: [0.05, 0.25, 0.5, 0.75, 0.95].map(|q| quantile(&sorted, q)),
                min: sorted[0],
                max,
                worst: worst.inputs.clone(),
            })
        })
        .collect()
}

/// Writes `summary.md`, `summary.json` and empirical-CDF figures of the main metrics.
///
/// # Errors
/// I/O or plotting errors naming the file.
pub fn write_summary(dir: &Path, records: &[RunRecord]) -> Result<Vec<PathBuf>> {
    let summary = summarize(records);
    let mut md = String::from("# Sweep summary\n\n");
    let (ok, not_ok) = records.iter().fold((0, 0), |(a, b), r| {
        if r.status == "ok" {
            (a + 1, b)
        } else {
            (a, b + 1)
        }
    });
    md.push_str(&format!(
        "{} runs: {ok} ok, {not_ok} failed or invalid.\n\n",
        records.len()
    ));
    md.push_str("| controller | metric | n | q05 | median | q95 | max (worst) | worst case inputs |\n|---|---|---:|---:|---:|---:|---:|---|\n");
    for s in &summary {
        let inputs: Vec<String> = s
            .worst
            .values
            .iter()
            .map(|(k, v)| format!("{k}={v}"))
            .collect();
        md.push_str(&format!(
            "| {} | {} | {} | {:.4e} | {:.4e} | {:.4e} | {:.4e} | id {} {} |\n",
            s.controller,
            s.metric,
            s.n,
            s.quantiles[0],
            s.quantiles[2],
            s.quantiles[4],
            s.max,
            s.worst.id,
            inputs.join(" ")
        ));
    }
    let failed: Vec<&RunRecord> = records.iter().filter(|r| r.status != "ok").collect();
    if !failed.is_empty() {
        md.push_str("\n## Runs that did not finish\n\n");
        for r in failed.iter().take(50) {
            md.push_str(&format!(
                "* id {} ({}): {}\n",
                r.inputs.id,
                r.status,
                r.error.clone().unwrap_or_default()
            ));
        }
    }
    let mut files = Vec::new();
    let path = dir.join("summary.md");
    std::fs::write(&path, md).map_err(|source| CliError::Io {
        action: IoAction::Write,
        path: path.clone(),
        source,
    })?;
    files.push(path);
    let path = dir.join("summary.json");
    let text = serde_json::to_string_pretty(&summary).map_err(|e| usage(e.to_string()))?;
    std::fs::write(&path, text + "\n").map_err(|source| CliError::Io {
        action: IoAction::Write,
        path: path.clone(),
        source,
    })?;
    files.push(path);
    // Empirical CDFs: one panel per headline metric, one trace per controller.
    let headline = ["rms_x1", "max_abs_x3", "energy_v2", "sup_abs_s"];
    let mut series: Vec<(String, String, Vec<f64>, Vec<f64>)> = Vec::new();
    for m in headline {
        for c in summary
            .iter()
            .filter(|s| s.metric == m)
            .map(|s| s.controller.clone())
        {
            let mut v: Vec<f64> = records
                .iter()
                .filter(|r| r.status == "ok" && r.controller.as_deref() == Some(c.as_str()))
                .filter_map(|r| r.metrics.get(m).and_then(Value::as_f64))
                .filter(|v| v.is_finite())
                .collect();
            v.sort_by(f64::total_cmp);
            let n = v.len().max(1) as f64;
            let p: Vec<f64> = (1..=v.len()).map(|i| i as f64 / n).collect();
            series.push((m.to_string(), c, v, p));
        }
    }
    for m in headline {
        let traces: Vec<plot::Trace<'_>> = series
            .iter()
            .filter(|(k, ..)| k == m)
            .map(|(_, c, v, p)| plot::Trace {
                label: c,
                t: v,
                y: p,
            })
            .collect();
        if traces.is_empty() {
            continue;
        }
        let title = format!("Empirical distribution of {m} over the sweep");
        let x_label = m.to_string();
        let figure = plot::Figure {
            title: &title,
            x_label: &x_label,
            panels: vec![plot::Panel {
                title: "fraction of runs with a value ≤ x",
                y_label: "fraction of runs",
                traces,
                limits: Vec::new(),
                shade_before: None,
            }],
        };
        files.extend(
            plot::write_figure(&dir.join(format!("cdf_{m}")), &figure)
                .map_err(|e| usage(e.to_string()))?,
        );
    }
    Ok(files)
}

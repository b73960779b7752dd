//! The results files: `results.jsonl` (one run record a line) and `results.csv`, appended
//! as runs finish and rewritten sorted by id when a sweep completes.
//!
//! An append is one write of one whole line; if it fails (a full disk, a file-size limit)
//! the file is cut back to its length before the write, so a torn record can only be the
//! last line of a process that died mid-write, and readers drop it.

use ismh_scenario::IoAction;
use std::collections::HashMap;
use std::fs::{File, OpenOptions};
use std::io::Write;
use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};
use serde_json::value::RawValue;
use serde_json::{Map, Value};

use crate::error::{io_error, usage, Result, SweepError};
use crate::plan::RunInputs;

/// The records file.
pub const JSONL: &str = "results.jsonl";
/// The table of records.
pub const CSV: &str = "results.csv";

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

/// A whole line of a results file: the record and its exact text (without the newline).
#[derive(Clone, Debug)]
pub struct Line {
    /// The record.
    pub record: RunRecord,
    /// Its text as written.
    pub text: String,
}

/// The whole lines of a results file and where they end.
#[derive(Clone, Debug, Default)]
pub struct Scan {
    /// The whole records, in file order.
    pub lines: Vec<Line>,
    /// Bytes of whole lines (the file's length once a torn last line is cut).
    pub whole_bytes: u64,
    /// Bytes of the file.
    pub total_bytes: u64,
}

/// The text of a record as it is written: serialized, read back and serialized again,
/// so that copying the line (resume, merge) gives the same bytes as writing the record
/// from a parsed file (any decimal round-off happens once, here).
pub fn record_line(record: &RunRecord) -> Result<String> {
    let encode = |r: &RunRecord| {
        serde_json::to_string(r).map_err(|e| usage(format!("cannot encode a run record: {e}")))
    };
    let first = encode(record)?;
    match serde_json::from_str::<RunRecord>(&first) {
        Ok(back) => encode(&back),
        Err(_) => Ok(first),
    }
}

/// Reads the whole records of a results file without changing it; a torn last line
/// (a process killed mid-write) is left out. A missing file has no records.
///
/// # Errors
/// I/O errors; a line before the last that is not a record.
pub fn scan(path: &Path) -> Result<Scan> {
    let text = match std::fs::read(path) {
        Ok(t) => t,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(Scan::default()),
        Err(e) => return Err(io_error(IoAction::ReadResults, path)(e)),
    };
    let mut scan = Scan {
        total_bytes: text.len() as u64,
        ..Scan::default()
    };
    let mut offset = 0usize;
    for (n, line) in text.split_inclusive(|&b| b == b'\n').enumerate() {
        offset += line.len();
        let Some(body) = line.strip_suffix(b"\n") else {
            break; // torn: no newline yet
        };
        let parsed = std::str::from_utf8(body)
            .map_err(|e| e.to_string())
            .and_then(|s| {
                serde_json::from_str::<RunRecord>(s)
                    .map(|r| (r, s.to_string()))
                    .map_err(|e| e.to_string())
            });
        match parsed {
            Ok((record, text)) => {
                scan.lines.push(Line { record, text });
                scan.whole_bytes = offset as u64;
            }
            Err(message) => {
                return Err(SweepError::CorruptResults {
                    path: path.to_path_buf(),
                    line: n + 1,
                    message,
                })
            }
        }
    }
    Ok(scan)
}

/// Reads the whole records of a results file (read only; a torn last line is left out).
///
/// # Errors
/// As [`scan`].
pub fn read_records(path: &Path) -> Result<Vec<RunRecord>> {
    Ok(scan(path)?.lines.into_iter().map(|l| l.record).collect())
}

/// Reads a results file and cuts a torn last line off it (for a sweep that goes on
/// appending: the folder's lock must be held).
///
/// # Errors
/// As [`scan`], and I/O errors cutting the file.
pub(crate) fn repair(path: &Path) -> Result<Scan> {
    let scan = scan(path)?;
    if scan.whole_bytes < scan.total_bytes {
        let f = OpenOptions::new()
            .write(true)
            .open(path)
            .map_err(io_error(IoAction::Repair, path))?;
        f.set_len(scan.whole_bytes)
            .map_err(io_error(IoAction::Repair, path))?;
    }
    Ok(scan)
}

const BASE_COLUMNS: [&str; 5] = ["id", "seed", "file", "status", "controller"];

/// The columns of results.csv for records in id order: the fixed columns, the inputs,
/// the metrics in order of first appearance, then the error. It depends only on the set
/// of records, never on the order they finished in.
pub fn csv_header<'a>(records: impl IntoIterator<Item = &'a RunRecord>) -> Vec<String> {
    let mut records = records.into_iter().peekable();
    let Some(first) = records.peek() else {
        return Vec::new();
    };
    let mut h: Vec<String> = BASE_COLUMNS.iter().map(|s| s.to_string()).collect();
    h.extend(first.inputs.values.iter().map(|(k, _)| k.clone()));
    let fixed = h.len();
    for r in records {
        for k in r.metrics.keys() {
            if !h[fixed..].contains(k) {
                h.push(k.clone());
            }
        }
    }
    h.push("error".into());
    h
}

fn csv_field(s: &str) -> String {
    if s.contains([',', '"', '\n', '\r']) {
        format!("\"{}\"", s.replace('"', "\"\""))
    } else {
        s.to_string()
    }
}

/// The literal text of each input value and metric in a record's line: the CSV shows
/// numbers exactly as results.jsonl holds them (a number read back from decimal is not
/// always the same double, so formatting it again could give other digits).
#[derive(Deserialize)]
struct Literals<'a> {
    #[serde(borrow)]
    values: Vec<(String, &'a RawValue)>,
    #[serde(borrow)]
    metrics: HashMap<String, &'a RawValue>,
}

fn literal_text(raw: &RawValue) -> String {
    let text = raw.get();
    if text.starts_with('"') {
        serde_json::from_str::<String>(text).unwrap_or_default()
    } else if text == "null" {
        String::new()
    } else {
        text.to_string()
    }
}

/// One CSV row of a record whose line is `text`.
fn csv_line(header: &[String], record: &RunRecord, text: &str) -> String {
    let literals: Option<Literals<'_>> = serde_json::from_str(text).ok();
    let value_text = |key: &str| -> Option<String> {
        if let Some(l) = &literals {
            let raw = l
                .values
                .iter()
                .find(|(k, _)| k == key)
                .map(|(_, v)| *v)
                .or_else(|| l.metrics.get(key).copied());
            return raw.map(literal_text);
        }
        let value = record
            .inputs
            .values
            .iter()
            .find(|(k, _)| k == key)
            .map(|(_, v)| v)
            .or_else(|| record.metrics.get(key))?;
        Some(match value {
            Value::String(s) => s.clone(),
            Value::Null => String::new(),
            other => other.to_string(),
        })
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
            key => value_text(key).unwrap_or_default(),
        })
        .map(|f| csv_field(&f))
        .collect();
    fields.join(",") + "\n"
}

/// The CSV text of lines (in the order given).
fn csv_text(lines: &[&Line], header: &[String]) -> String {
    let mut csv = String::new();
    if !header.is_empty() {
        csv.push_str(&(header.join(",") + "\n"));
        for l in lines {
            csv.push_str(&csv_line(header, &l.record, &l.text));
        }
    }
    csv
}

/// Writes a file through a temporary one and a rename, so that it is either the old or
/// the new content; a failed write leaves the old file and removes the temporary one.
///
/// # Errors
/// I/O errors naming the file.
pub fn write_atomically(path: &Path, bytes: &[u8]) -> Result<()> {
    let name = path
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_default();
    let tmp = path.with_file_name(format!(".{name}.{}.tmp", std::process::id()));
    let result = std::fs::write(&tmp, bytes).and_then(|()| std::fs::rename(&tmp, path));
    if result.is_err() {
        let _ = std::fs::remove_file(&tmp);
    }
    result.map_err(io_error(IoAction::Write, path))
}

/// Sorts lines by run id; the same id twice is kept once if its text is the same.
///
/// # Errors
/// [`SweepError::Usage`] for one id recorded twice with different results.
pub(crate) fn sort_lines(lines: &mut Vec<Line>) -> Result<()> {
    lines.sort_by_key(|l| l.record.inputs.id);
    let mut clash = None;
    lines.dedup_by(|b, a| {
        let same = a.record.inputs.id == b.record.inputs.id;
        if same && a.text != b.text {
            clash.get_or_insert(a.record.inputs.id);
        }
        same
    });
    match clash {
        Some(id) => Err(usage(format!(
            "run {id} is recorded twice with different results: the inputs mix two sweeps"
        ))),
        None => Ok(()),
    }
}

/// Writes lines sorted by id as the canonical `results.jsonl` and `results.csv` of `dir`
/// (each atomically). The lines are copied as they are.
///
/// # Errors
/// I/O errors naming the file; one id with two different records.
pub fn write_canonical(dir: &Path, mut lines: Vec<Line>) -> Result<Vec<Line>> {
    sort_lines(&mut lines)?;
    let mut jsonl = String::new();
    for l in &lines {
        jsonl.push_str(&l.text);
        jsonl.push('\n');
    }
    write_atomically(&dir.join(JSONL), jsonl.as_bytes())?;
    drop(jsonl);
    let header = csv_header(lines.iter().map(|l| &l.record));
    let all: Vec<&Line> = lines.iter().collect();
    write_atomically(&dir.join(CSV), csv_text(&all, &header).as_bytes())?;
    Ok(lines)
}

/// Appends records as they finish: one whole line per write, cut back on failure.
pub(crate) struct Appender {
    dir: PathBuf,
    jsonl: File,
    jsonl_len: u64,
    csv: File,
    csv_len: u64,
    header: Vec<String>,
    /// Each distinct list of metric names with the smallest id that has it: enough to
    /// know the header of all records so far.
    key_lists: Vec<(Vec<String>, u64)>,
    first: Option<RunRecord>,
}

fn open_append(path: &Path) -> Result<(File, u64)> {
    let f = OpenOptions::new()
        .create(true)
        .append(true)
        .open(path)
        .map_err(io_error(IoAction::Write, path))?;
    let len = f.metadata().map_err(io_error(IoAction::Write, path))?.len();
    Ok((f, len))
}

/// Appends `bytes` to `file` of length `*len`; on failure cuts it back to `*len`.
fn append_or_cut(file: &mut File, len: &mut u64, bytes: &[u8]) -> std::io::Result<()> {
    match file.write_all(bytes).and_then(|()| file.flush()) {
        Ok(()) => {
            *len += bytes.len() as u64;
            Ok(())
        }
        Err(e) => {
            // Cutting needs no space; if even that fails the sweep stops anyway and the
            // next reader drops the torn line.
            let _ = file.set_len(*len);
            Err(e)
        }
    }
}

impl Appender {
    /// Opens the files of `dir` after `done` (the whole records already there, the torn
    /// line cut): results.csv is rewritten from them first, so that it holds the same
    /// records as results.jsonl.
    pub(crate) fn open(dir: &Path, done: &[Line]) -> Result<Appender> {
        let (jsonl, jsonl_len) = open_append(&dir.join(JSONL))?;
        let mut sorted: Vec<&RunRecord> = done.iter().map(|l| &l.record).collect();
        sorted.sort_by_key(|r| r.inputs.id);
        let mut a = Appender {
            dir: dir.to_path_buf(),
            jsonl,
            jsonl_len,
            csv: open_append(&dir.join(CSV))?.0,
            csv_len: 0,
            header: Vec::new(),
            key_lists: Vec::new(),
            first: None,
        };
        for r in &sorted {
            a.note_keys(r);
        }
        a.header = a.current_header();
        a.rewrite_csv()?;
        Ok(a)
    }

    fn note_keys(&mut self, r: &RunRecord) {
        if self
            .first
            .as_ref()
            .is_none_or(|f| r.inputs.id < f.inputs.id)
        {
            self.first = Some(r.clone());
        }
        let keys: Vec<String> = r.metrics.keys().cloned().collect();
        match self.key_lists.iter_mut().find(|(k, _)| *k == keys) {
            Some((_, id)) => *id = (*id).min(r.inputs.id),
            None => self.key_lists.push((keys, r.inputs.id)),
        }
    }

    /// The header of all records so far, as [`csv_header`] gives it for them in id order.
    fn current_header(&self) -> Vec<String> {
        let Some(first) = &self.first else {
            return Vec::new();
        };
        let mut lists: Vec<&(Vec<String>, u64)> = self.key_lists.iter().collect();
        lists.sort_by_key(|(_, id)| *id);
        let stand_ins: Vec<RunRecord> = lists
            .iter()
            .map(|(keys, _)| RunRecord {
                metrics: keys.iter().map(|k| (k.clone(), Value::Null)).collect(),
                ..first.clone()
            })
            .collect();
        csv_header(&stand_ins)
    }

    /// Rewrites results.csv from the records of results.jsonl (when the header changes).
    fn rewrite_csv(&mut self) -> Result<()> {
        let mut lines = scan(&self.dir.join(JSONL))?.lines;
        lines.sort_by_key(|l| l.record.inputs.id);
        let all: Vec<&Line> = lines.iter().collect();
        let path = self.dir.join(CSV);
        write_atomically(&path, csv_text(&all, &self.header).as_bytes())?;
        (self.csv, self.csv_len) = open_append(&path)?;
        Ok(())
    }

    /// Appends one record (its line as [`record_line`] gives it).
    pub(crate) fn append(&mut self, line: &str, record: &RunRecord) -> Result<()> {
        let jsonl_path = || self.dir.join(JSONL);
        append_or_cut(
            &mut self.jsonl,
            &mut self.jsonl_len,
            format!("{line}\n").as_bytes(),
        )
        .map_err(io_error(IoAction::Append, jsonl_path()))?;
        self.note_keys(record);
        let header = self.current_header();
        if header != self.header {
            self.header = header;
            return self.rewrite_csv();
        }
        let row = csv_line(&self.header, record, line);
        append_or_cut(&mut self.csv, &mut self.csv_len, row.as_bytes())
            .map_err(io_error(IoAction::Append, self.dir.join(CSV)))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn record(id: u64, keys: &[&str]) -> RunRecord {
        RunRecord {
            inputs: RunInputs {
                id,
                seed: id,
                file: "f.toml".into(),
                values: vec![("plant.k".into(), Value::from(1.0))],
            },
            status: if keys.is_empty() { "invalid" } else { "ok" }.into(),
            error: None,
            controller: None,
            metrics: keys
                .iter()
                .map(|k| (k.to_string(), Value::from(1.0)))
                .collect(),
        }
    }

    /// The live header after any arrival order is the header of the records in id order.
    #[test]
    fn the_live_header_is_the_header_of_the_records_in_id_order() {
        let records = [
            record(0, &[]),
            record(1, &["b", "a"]),
            record(2, &["a", "c"]),
            record(3, &[]),
            record(4, &["d"]),
        ];
        let want = csv_header(&records);
        assert_eq!(want[6..10], ["b", "a", "c", "d"]);
        // Every arrival order of the five records (120 permutations).
        let mut order: Vec<usize> = (0..records.len()).collect();
        let mut count = 0;
        loop {
            let dir = std::env::temp_dir()
                .join(format!("ismh-sweep-header-{}-{count}", std::process::id()));
            std::fs::create_dir_all(&dir).unwrap();
            let mut a = Appender::open(&dir, &[]).unwrap();
            for &i in &order {
                a.append(&record_line(&records[i]).unwrap(), &records[i])
                    .unwrap();
            }
            assert_eq!(a.header, want, "order {order:?}");
            let csv = std::fs::read_to_string(dir.join(CSV)).unwrap();
            assert_eq!(csv.lines().next().unwrap(), want.join(","));
            assert_eq!(csv.lines().count(), records.len() + 1);
            let _ = std::fs::remove_dir_all(&dir);
            count += 1;
            // Next permutation (lexicographic).
            let Some(i) = (0..order.len() - 1)
                .rev()
                .find(|&i| order[i] < order[i + 1])
            else {
                break;
            };
            let j = (i + 1..order.len())
                .rev()
                .find(|&j| order[j] > order[i])
                .unwrap();
            order.swap(i, j);
            order[i + 1..].reverse();
        }
        assert_eq!(count, 120);
    }
}

//! A hostile-input corpus made by structured mutation of every shipped scenario: each
//! value replaced by NaN, ±∞, −0, 0, −1, 1e308, a denormal, a string, a boolean, a list
//! and a table; each table given an unknown key and each key removed; the file given a
//! byte-order mark, CRLF line ends, bytes that are not UTF-8, an unknown plugin, a deep
//! nesting and a long string. For every file:
//!
//! * nothing panics (library code never panics on user input);
//! * `check` and `run` agree: a file `check` accepts runs without a set-up error (a
//!   run-time failure such as divergence is a result, kept in the run), and a file `check`
//!   rejects is rejected by `run` with the same message.
//!
//! Runs are shortened to a few hundred steps (the horizon set to twenty output samples)
//! so the corpus runs in bounded time; what the shortening changes (the step budget) is
//! exercised by the mutations of `simulation.end` themselves, which are checked as they
//! are.

use std::panic::{catch_unwind, AssertUnwindSafe};
use std::path::Path;

use ismh_suite::scenario::scenario::{Format, Scenario};

#[path = "common/shipped.rs"]
mod shipped;
use serde_json::Value;
use shipped::scenario_files;

/// Every leaf of a document, as a path of keys and indices.
fn leaves(v: &Value, path: &mut Vec<Value>, out: &mut Vec<Vec<Value>>) {
    match v {
        Value::Object(m) => {
            for (k, child) in m {
                path.push(Value::String(k.clone()));
                leaves(child, path, out);
                path.pop();
            }
        }
        Value::Array(a) if a.iter().any(|x| x.is_object()) => {
            for (i, child) in a.iter().enumerate() {
                path.push(Value::from(i));
                leaves(child, path, out);
                path.pop();
            }
        }
        _ => out.push(path.clone()),
    }
}

fn slot<'a>(doc: &'a mut Value, path: &[Value]) -> Option<&'a mut Value> {
    let mut at = doc;
    for step in path {
        at = match step {
            Value::String(k) => at.get_mut(k.as_str())?,
            Value::Number(i) => at.get_mut(i.as_u64()? as usize)?,
            _ => return None,
        };
    }
    Some(at)
}

fn tables(v: &Value, path: &mut Vec<Value>, out: &mut Vec<Vec<Value>>) {
    if let Value::Object(m) = v {
        out.push(path.clone());
        for (k, child) in m {
            path.push(Value::String(k.clone()));
            tables(child, path, out);
            path.pop();
        }
    } else if let Value::Array(a) = v {
        for (i, child) in a.iter().enumerate() {
            path.push(Value::from(i));
            tables(child, path, out);
            path.pop();
        }
    }
}

/// Numbers as TOML and JSON can hold them; NaN and ±∞ only TOML can.
fn replacements(format: Format) -> Vec<Value> {
    let mut r = vec![
        serde_json::json!(-0.0),
        serde_json::json!(0),
        serde_json::json!(-1.0),
        serde_json::json!(1e308),
        serde_json::json!(5e-324),
        serde_json::json!(1e-300),
        serde_json::json!(9_223_372_036_854_775_807i64),
        serde_json::json!("text"),
        serde_json::json!(true),
        serde_json::json!([1.0, 2.0]),
        serde_json::json!({ "type": "no_such_plugin" }),
    ];
    if format == Format::Toml {
        r.push(Value::String("__NAN__".into()));
        r.push(Value::String("__INF__".into()));
        r.push(Value::String("__NEGINF__".into()));
    }
    r
}

fn render(doc: &Value, format: Format) -> Option<String> {
    match format {
        Format::Json => serde_json::to_string_pretty(doc).ok(),
        Format::Toml => {
            let table: toml::Table = serde_json::from_value(doc.clone()).ok()?;
            let text = toml::to_string(&table).ok()?;
            Some(
                text.replace("\"__NAN__\"", "nan")
                    .replace("\"__INF__\"", "inf")
                    .replace("\"__NEGINF__\"", "-inf"),
            )
        }
    }
}

/// The same document with its horizon cut to twenty output samples (for the run half).
fn shortened(doc: &Value) -> Value {
    let mut doc = doc.clone();
    if let Some(sim) = doc.get_mut("simulation").and_then(Value::as_object_mut) {
        let start = sim.get("start").and_then(Value::as_f64).unwrap_or(0.0);
        let interval = sim
            .get("output_interval")
            .and_then(Value::as_f64)
            .unwrap_or(1e-3);
        if start.is_finite() && interval.is_finite() && interval > 0.0 {
            sim.insert("end".into(), serde_json::json!(start + 20.0 * interval));
        }
    }
    doc
}

#[derive(Default)]
struct Tally {
    files: usize,
    accepted: usize,
    ran: usize,
}

/// Parses and checks a text; for an accepted one, runs it and demands that the run
/// meets no set-up error.
fn probe(text: &str, format: Format, run: bool, tally: &mut Tally, what: &str) {
    tally.files += 1;
    let path = Path::new("mutated");
    let outcome = catch_unwind(AssertUnwindSafe(|| {
        let scenario = match Scenario::parse(text, format, path) {
            Ok(s) => s,
            Err(_) => return (false, false),
        };
        let checked = scenario.check();
        if !run {
            return (checked.is_ok(), false);
        }
        match (&checked, scenario.run(None)) {
            (Ok(_), Ok(_)) => (true, true),
            (Ok(_), Err(e)) => panic!("check accepted, run refused ({what}): {e}"),
            (Err(c), Err(r)) => {
                assert_eq!(c.to_string(), r.to_string(), "{what}");
                (false, false)
            }
            (Err(c), Ok(_)) => panic!("check refused ({c}), run accepted ({what})"),
        }
    }));
    match outcome {
        Ok((accepted, ran)) => {
            tally.accepted += usize::from(accepted);
            tally.ran += usize::from(ran);
        }
        Err(panic) => {
            let msg = panic
                .downcast_ref::<String>()
                .cloned()
                .or_else(|| panic.downcast_ref::<&str>().map(|s| s.to_string()))
                .unwrap_or_default();
            panic!("panic on {what}: {msg}\n{text}");
        }
    }
}

/// Long on purpose: the corpus is one table of mutations applied in turn; splitting it
/// would only move the loop apart from what it mutates.
#[test]
fn every_mutation_of_every_shipped_scenario_is_refused_or_runs_and_check_agrees_with_run() {
    let mut tally = Tally::default();
    for file in scenario_files() {
        let format = Format::of(&file).unwrap();
        let text = std::fs::read_to_string(&file).unwrap();
        let doc: Value = match format {
            Format::Toml => {
                serde_json::to_value(toml::from_str::<toml::Table>(&text).unwrap()).unwrap()
            }
            Format::Json => serde_json::from_str(&text).unwrap(),
        };
        let name = file.file_name().unwrap().to_string_lossy().to_string();

        // Values.
        let mut all = Vec::new();
        leaves(&doc, &mut Vec::new(), &mut all);
        for path in &all {
            for (k, replacement) in replacements(format).into_iter().enumerate() {
                let mut mutated = doc.clone();
                let Some(at) = slot(&mut mutated, path) else {
                    continue;
                };
                *at = replacement;
                let touches_horizon = path.first().and_then(Value::as_str) == Some("simulation");
                let what = format!("{name}: {path:?} := replacement {k}");
                if let Some(t) = render(&mutated, format) {
                    probe(&t, format, false, &mut tally, &what);
                }
                // The run half, on a short horizon (mutations of the horizon itself are
                // checked as they are, above).
                if !touches_horizon {
                    if let Some(t) = render(&shortened(&mutated), format) {
                        probe(&t, format, true, &mut tally, &what);
                    }
                }
            }
        }

        // Keys: an unknown key in every table, every key removed.
        let mut all_tables = Vec::new();
        tables(&doc, &mut Vec::new(), &mut all_tables);
        for path in &all_tables {
            let mut mutated = doc.clone();
            if let Some(Value::Object(m)) = slot(&mut mutated, path) {
                m.insert("no_such_key".into(), serde_json::json!(1.0));
                if let Some(t) = render(&mutated, format) {
                    probe(
                        &t,
                        format,
                        false,
                        &mut tally,
                        &format!("{name}: unknown key in {path:?}"),
                    );
                    let scenario = Scenario::parse(&t, format, Path::new("x"));
                    assert!(
                        scenario.is_err(),
                        "{name}: an unknown key in {path:?} was accepted"
                    );
                }
            }
        }
        for path in &all {
            let mut mutated = doc.clone();
            let (parent, last) = path.split_at(path.len() - 1);
            if let (Some(Value::Object(m)), Some(Value::String(k))) =
                (slot(&mut mutated, parent), last.first())
            {
                m.remove(k);
                if let Some(t) = render(&mutated, format) {
                    probe(
                        &t,
                        format,
                        false,
                        &mut tally,
                        &format!("{name}: {path:?} removed"),
                    );
                }
            }
        }

        // The file as bytes.
        let bom = format!("\u{feff}{text}");
        probe(
            &bom,
            format,
            false,
            &mut tally,
            &format!("{name}: byte-order mark"),
        );
        let crlf = text.replace('\n', "\r\n");
        probe(&crlf, format, false, &mut tally, &format!("{name}: CRLF"));
        let mut long = doc.clone();
        if let Some(m) = long.get_mut("metadata").and_then(Value::as_object_mut) {
            m.insert("description".into(), Value::String("x".repeat(1 << 20)));
        }
        if let Some(t) = render(&long, format) {
            probe(
                &t,
                format,
                false,
                &mut tally,
                &format!("{name}: 1 MiB description"),
            );
            let refused = Scenario::parse(&t, format, Path::new("x")).unwrap().check();
            assert!(
                refused.is_err(),
                "{name}: a 1 MiB description passed the limits"
            );
        }
        let mut deep = doc.clone();
        let mut nest = serde_json::json!(1.0);
        for _ in 0..200 {
            nest = serde_json::json!({ "terms": [nest], "type": "sum" });
        }
        if let Some(d) = deep.get_mut("disturbances").and_then(Value::as_object_mut) {
            d.insert("matched".into(), Value::Array(vec![nest]));
        }
        if let Some(t) = render(&deep, format) {
            probe(
                &t,
                format,
                false,
                &mut tally,
                &format!("{name}: deep nesting"),
            );
        }
    }
    // Non-UTF-8 bytes go through the loader, which reads files.
    let dir = std::env::temp_dir().join(format!("ismh-corpus-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let bad = dir.join("bad.toml");
    std::fs::write(&bad, b"[metadata]\nname = \"\xff\xfe\"\n").unwrap();
    let err = Scenario::load(&bad).unwrap_err().to_string();
    assert!(err.contains("UTF-8"), "{err}");
    std::fs::remove_dir_all(&dir).unwrap();

    // The corpus is what it claims: thousands of files, some accepted and run.
    assert!(tally.files > 2000, "only {} files", tally.files);
    assert!(tally.accepted > 100, "only {} accepted", tally.accepted);
    assert!(tally.ran > 50, "only {} ran", tally.ran);
}

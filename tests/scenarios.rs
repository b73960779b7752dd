//! Every shipped scenario loads, validates and runs; the TOML and JSON forms of one
//! scenario give identical results.

use std::path::Path;

use ismh_suite::scenario::scenario::Scenario;

#[path = "common/shipped.rs"]
mod shipped;
use shipped::scenario_files;

/// Loads a file with its horizon cut to `end` (tests may shorten runs).
fn shortened(path: &Path, end: f64) -> Scenario {
    let text = std::fs::read_to_string(path).unwrap();
    match path.extension().and_then(|e| e.to_str()) {
        Some("toml") => {
            Scenario::parse_toml_with(&text, path, &[("simulation.end", toml::Value::Float(end))])
                .unwrap()
        }
        _ => {
            let mut v: serde_json::Value = serde_json::from_str(&text).unwrap();
            v["simulation"]["end"] = end.into();
            Scenario::parse(
                &v.to_string(),
                ismh_suite::scenario::scenario::Format::Json,
                path,
            )
            .unwrap()
        }
    }
}

#[test]
fn every_shipped_scenario_loads_validates_and_runs() {
    let files = scenario_files();
    assert!(files.len() >= 10, "{files:?}");
    for path in files {
        let full = Scenario::load(&path).unwrap_or_else(|e| panic!("{e}"));
        full.check()
            .unwrap_or_else(|e| panic!("{}: {e}", path.display()));
        let s = shortened(&path, 0.05);
        let run = s
            .run(None)
            .unwrap_or_else(|e| panic!("{}: {e}", path.display()));
        assert!(
            run.failure.is_none(),
            "{}: {:?}",
            path.display(),
            run.failure
        );
        assert_eq!(run.len(), 51, "{}", path.display());
        let m = run.metrics_map();
        for key in [
            "rms_x1",
            "max_abs_x1",
            "rms_x3",
            "max_abs_x3",
            "iae_x1",
            "ise_x1",
            "peak_voltage",
            "energy_v2",
            "time_over_10v",
            "tv_voltage_per_s",
            "sup_abs_s",
            "rms_s",
            "l2_gain",
            "rhs_evals",
            "steps_accepted",
            "steps_rejected",
        ] {
            assert!(m.contains_key(key), "{}: no {key}", path.display());
        }
        assert!(m["rms_x1"].as_f64().unwrap().is_finite());
    }
}

#[test]
fn toml_and_json_forms_give_identical_results() {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("scenarios");
    let a = shortened(&dir.join("paper_sim1_ismh.toml"), 0.2)
        .run(None)
        .unwrap();
    let b = shortened(&dir.join("paper_sim1_ismh.json"), 0.2)
        .run(None)
        .unwrap();
    assert_eq!(a.columns, b.columns);
    assert_eq!(a.data, b.data, "trajectories differ");
    assert_eq!(a.metrics, b.metrics);
}

#[test]
fn a_scenario_survives_writing_and_reading_back() {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("scenarios");
    let s = Scenario::load(&dir.join("sim1_cao_xu_sampled_10khz.toml")).unwrap();
    let text = s.to_toml().unwrap();
    let again = Scenario::parse(
        &text,
        ismh_suite::scenario::scenario::Format::Toml,
        Path::new("x.toml"),
    )
    .unwrap();
    assert_eq!(
        serde_json::to_value(&s).unwrap(),
        serde_json::to_value(&again).unwrap()
    );
}

#[test]
fn embedded_scenarios_are_the_shipped_files() {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("scenarios");
    for (file, text) in ismh_suite::paper::report::SCENARIOS {
        assert_eq!(
            std::fs::read_to_string(dir.join(file)).unwrap(),
            text,
            "{file}"
        );
    }
}

//! Fault handling in single runs: a run that diverges, leaves its state bound, hits the
//! step limit or underflows its step size stops with an error naming the time, the
//! state and the cause, and keeps the partial trajectory, marked as incomplete.

mod common;

use ismh_scenario::scenario::Scenario;

fn variant(overrides: &[(&str, toml::Value)]) -> Scenario {
    let path = common::scenario_file("paper_sim1_ismh");
    let text = std::fs::read_to_string(&path).unwrap();
    Scenario::parse_toml_with(&text, &path, overrides).unwrap()
}

fn table(pairs: &[(&str, toml::Value)]) -> toml::Value {
    toml::Value::Table(
        pairs
            .iter()
            .map(|(k, v)| (k.to_string(), v.clone()))
            .collect(),
    )
}

#[test]
fn leaving_the_state_bound_stops_the_run_and_keeps_the_part_before() {
    let s = variant(&[("simulation.state_bound", toml::Value::Float(0.1))]);
    let run = s.run(None).unwrap();
    let failure = run.failure.as_ref().expect("the bound is crossed");
    let text = failure.to_string();
    assert!(text.contains("state bound exceeded at t = "), "{text}");
    assert!(
        text.contains("|q_dot|") || text.contains("|q|") || text.contains("|theta"),
        "{text}"
    );
    assert!(text.contains("state = ["), "{text}");
    // Partial: recorded up to the failure, well before the 10 s horizon.
    let t = run.column("t").unwrap();
    assert!(!t.is_empty() && *t.last().unwrap() < 1.0, "{:?}", t.last());
    assert!(run.metrics.duration < 1.0);
}

#[test]
fn divergence_names_the_time_and_the_state() {
    // RK4 at h = 5e-3 is far outside the stability region of the −6.3·10³ s⁻¹ rotor pole.
    let s = variant(&[("integrator.step", toml::Value::Float(5e-3))]);
    let run = s.run(None).unwrap();
    let text = run.failure.as_ref().expect("diverges").to_string();
    assert!(
        text.contains("non-finite") && text.contains("t = "),
        "{text}"
    );
    assert!(text.contains('['), "the state is printed: {text}");
}

#[test]
fn the_step_limit_and_step_underflow_name_time_state_and_cause() {
    // Continuous sign switching makes an adaptive step collapse; a small step budget ends it.
    let s = variant(&[(
        "integrator",
        table(&[
            ("type", toml::Value::String("dopri5".into())),
            ("rtol", toml::Value::Float(1e-10)),
            ("atol", toml::Value::Float(1e-12)),
            ("max_steps", toml::Value::Integer(2000)),
        ]),
    )]);
    let run = s.run(None).unwrap();
    let text = run.failure.as_ref().expect("stops").to_string();
    assert!(
        text.contains("run stopped at t = ") && text.contains("plant state ["),
        "{text}"
    );
    assert!(text.contains("step limit of 2000"), "{text}");
    assert!(!run.is_empty());
}

#[test]
fn the_command_line_marks_a_partial_run() {
    let dir = common::temp("faults");
    let file = dir.join("bounded.toml");
    let text = std::fs::read_to_string(common::scenario_file("paper_sim1_ismh"))
        .unwrap()
        .replace(
            "output_interval = 1e-3",
            "output_interval = 1e-3\nstate_bound = 100.0",
        )
        // RK4 at 5e-4 s is just outside the stability region of the −6.3·10³ s⁻¹ rotor pole:
        // the state grows for a few milliseconds before it crosses the bound.
        .replace("step = 1e-5", "step = 5e-4");
    std::fs::write(&file, text).unwrap();
    let out = dir.join("out");
    let o = common::ismh()
        .args(["run", "--no-plots", "--quiet", "--out"])
        .arg(&out)
        .arg(&file)
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(1), "{}", common::stderr(&o));
    assert!(common::stderr(&o).contains("state bound exceeded"));
    let run = out.join("paper_sim1_ismh");
    let metrics: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(run.join("metrics.json")).unwrap()).unwrap();
    assert_eq!(metrics["ismh"]["complete"], false);
    assert!(metrics["ismh"]["failure"]
        .as_str()
        .unwrap()
        .contains("t = "));
    assert!(
        std::fs::read_to_string(run.join("trajectory.csv"))
            .unwrap()
            .lines()
            .count()
            > 2
    );
    let _ = std::fs::remove_dir_all(&dir);
}

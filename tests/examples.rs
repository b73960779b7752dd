//! The paper examples write one CSV per controller and one metrics.json with the
//! figure names of docs/method.md §9 (run here on a short horizon through the same code path as
//! `cargo run --release --example paper_sim1`).

use clap::Parser;
use ismh_suite::paper::examples::{run_example, ExampleArgs, PaperExample};

const HEADER: &str = "t,q,q_dot,theta,theta_dot,q_d,x1,x2,x3,x4,s,u0,u1,tau,voltage,w_m,w_u";
const KEYS: [&str; 16] = [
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
];

fn run(example: PaperExample, extra: &[&str], controllers: &[&str]) {
    let out = std::env::temp_dir().join(format!(
        "ismh-example-{}-{example:?}-{}",
        std::process::id(),
        extra.len()
    ));
    let _ = std::fs::remove_dir_all(&out);
    let mut args = vec![
        "example",
        "--horizon",
        "0.2",
        "--out",
        out.to_str().unwrap(),
    ];
    args.extend_from_slice(extra);
    let parsed = ExampleArgs::try_parse_from(args).unwrap();
    let runs = run_example(example, &parsed).unwrap();
    assert_eq!(runs.len(), controllers.len());
    let metrics: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("metrics.json")).unwrap()).unwrap();
    for c in controllers {
        let csv = std::fs::read_to_string(out.join(format!("{c}.csv"))).unwrap();
        assert_eq!(csv.lines().next(), Some(HEADER), "{c}");
        assert_eq!(csv.lines().count(), 1 + 201, "{c}");
        for k in KEYS {
            assert!(metrics[c][k].is_number() || k == "l2_gain", "{c}: {k}");
        }
    }
    let _ = std::fs::remove_dir_all(&out);
}

#[test]
fn paper_examples_write_csv_and_metrics() {
    run(PaperExample::Sim1, &[], &["ismh", "cao_xu"]);
    run(PaperExample::Sim2, &[], &["ismh", "cao_xu"]);
    run(PaperExample::Figure7, &[], &["ismh"]);
    // The options: Dopri5 with a sampled controller, and oracle derivatives.
    run(
        PaperExample::Sim1,
        &["--integrator", "dopri5", "--sampled", "1e-4"],
        &["ismh", "cao_xu"],
    );
    run(
        PaperExample::Sim1,
        &["--exact-derivatives", "--saturate"],
        &["ismh", "cao_xu"],
    );
}

#[test]
fn cao_xu_columns_follow_the_issue_conventions() {
    // For Cao–Xu, u0 is 0 and u1 = τ − k(x, t).
    let out = std::env::temp_dir().join(format!("ismh-example-cx-{}", std::process::id()));
    let parsed = ExampleArgs::try_parse_from([
        "example",
        "--horizon",
        "0.05",
        "--out",
        out.to_str().unwrap(),
    ])
    .unwrap();
    run_example(PaperExample::Sim1, &parsed).unwrap();
    let csv = std::fs::read_to_string(out.join("cao_xu.csv")).unwrap();
    let header: Vec<&str> = csv.lines().next().unwrap().split(',').collect();
    let u0 = header.iter().position(|c| *c == "u0").unwrap();
    let u1 = header.iter().position(|c| *c == "u1").unwrap();
    for line in csv.lines().skip(2) {
        let v: Vec<f64> = line.split(',').map(|x| x.parse().unwrap()).collect();
        assert_eq!(v[u0], 0.0);
        assert!(
            (v[u1].abs() - 6.0).abs() < 1e-12 || v[u1] == 0.0,
            "|u1| = ρ = 6: {}",
            v[u1]
        );
    }
    let _ = std::fs::remove_dir_all(&out);
}

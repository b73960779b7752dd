//! Sweeps: determinism across threads and shards, nothing lost when killed, resume,
//! failures recorded.

mod common;

use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use common::{ismh, temp};
use ismh_sweep::{read_records, RunRecord};

/// A short paper scenario (RK4 at h = 1e-4: the sweep cost of the benchmark).
fn scenario(dir: &Path, end: f64) -> PathBuf {
    let text = common::scenario_text("paper_sim1_ismh", end).replace("step = 1e-5", "step = 1e-4");
    let path = dir.join("base.toml");
    std::fs::write(&path, text).unwrap();
    path
}

fn sweep(file: &Path, out: &Path, extra: &[&str]) -> std::process::Output {
    let mut c = ismh();
    c.args(["sweep", "--quiet"])
        .arg(file)
        .args([
            "--set",
            "plant.k=90:110:10",
            "--sample",
            "plant.J=normal(0.02,0.001)",
        ])
        .args(["--samples", "4", "--seed", "7", "--out"])
        .arg(out)
        .args(extra);
    c.output().unwrap()
}

fn bytes(dir: &Path) -> (String, String) {
    (
        std::fs::read_to_string(dir.join("results.jsonl")).unwrap(),
        std::fs::read_to_string(dir.join("results.csv")).unwrap(),
    )
}

#[test]
fn results_are_identical_for_any_thread_count_and_shard_split() {
    let dir = temp("det");
    let file = scenario(&dir, 0.2);
    let one = dir.join("one");
    let two = dir.join("two");
    assert!(sweep(&file, &one, &["--threads", "1"]).status.success());
    assert!(sweep(&file, &two, &["--threads", "2"]).status.success());
    assert_eq!(bytes(&one), bytes(&two), "1 vs 2 threads");
    let records = read_records(&one.join("results.jsonl")).unwrap();
    assert_eq!(records.len(), 12);
    assert!(records.iter().all(|r| r.status == "ok"));
    // Different samples of J really differ; the grid takes its three values.
    let j: Vec<f64> = records
        .iter()
        .map(|r| r.inputs.values[1].1.as_f64().unwrap())
        .collect();
    assert!(j.windows(2).all(|w| w[0] != w[1]));
    let ks: std::collections::BTreeSet<String> = records
        .iter()
        .map(|r| r.inputs.values[0].1.to_string())
        .collect();
    assert_eq!(ks.len(), 3);
    // Three shards merged = one run.
    let mut shards = Vec::new();
    for i in 0..3 {
        let out = dir.join(format!("shard{i}"));
        let o = sweep(&file, &out, &["--shard", &format!("{i}/3")]);
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        shards.push(out);
    }
    let merged = dir.join("merged");
    let o = ismh()
        .args(["sweep-merge", "--quiet"])
        .args(&shards)
        .arg("--out")
        .arg(&merged)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert_eq!(bytes(&one), bytes(&merged), "1 vs 3 shards merged");
    assert!(merged.join("summary.md").exists());
}

fn killed_then_resumed(signal: Option<&str>) {
    let dir = temp("kill");
    let file = scenario(&dir, 0.4);
    let reference = dir.join("reference");
    assert!(sweep(&file, &reference, &[]).status.success());
    let out = dir.join("out");
    let mut child = ismh()
        .args(["sweep", "--quiet"])
        .arg(&file)
        .args([
            "--set",
            "plant.k=90:110:10",
            "--sample",
            "plant.J=normal(0.02,0.001)",
        ])
        .args(["--samples", "4", "--seed", "7", "--threads", "1", "--out"])
        .arg(&out)
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    // Wait until a few records are there, then stop it part-way.
    let start = Instant::now();
    loop {
        let n = std::fs::read_to_string(out.join("results.jsonl")).map_or(0, |t| t.lines().count());
        if n >= 2 || start.elapsed() > Duration::from_secs(60) {
            break;
        }
        std::thread::sleep(Duration::from_millis(5));
    }
    match signal {
        None => child.kill().unwrap(),
        Some(sig) => {
            let status = Command::new("kill")
                .args([sig, &child.id().to_string()])
                .status()
                .unwrap();
            assert!(status.success());
        }
    }
    let status = child.wait().unwrap();
    assert!(
        !status.success(),
        "the sweep finished before it was stopped"
    );
    // Whole records only.
    let text = std::fs::read_to_string(out.join("results.jsonl")).unwrap();
    let partial: Vec<RunRecord> = text
        .lines()
        .map(|l| serde_json::from_str(l).expect("a torn line"))
        .collect();
    assert!(
        !partial.is_empty() && partial.len() < 12,
        "{} records",
        partial.len()
    );
    assert!(text.ends_with('\n'));
    // Without --resume the folder is not overwritten.
    let o = sweep(&file, &out, &[]);
    assert_eq!(o.status.code(), Some(2));
    // --resume completes it to the same content as the uninterrupted sweep.
    let o = sweep(&file, &out, &["--resume"]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert_eq!(bytes(&reference), bytes(&out));
}

#[test]
fn a_killed_sweep_keeps_whole_records_and_resumes_to_the_same_result() {
    killed_then_resumed(None); // SIGKILL
    killed_then_resumed(Some("-INT"));
}

#[test]
fn failed_and_invalid_runs_are_recorded_and_the_sweep_goes_on() {
    let dir = temp("fail");
    let file = scenario(&dir, 0.2);
    let out = dir.join("out");
    // J = -0.02 is rejected (invalid), J = 0.02 runs; an Euler step of 0.02 diverges.
    let o = ismh()
        .args(["sweep", "--quiet"])
        .arg(&file)
        .args([
            "--set",
            "plant.J=-0.02,0.02",
            "--set",
            "integrator.step=1e-4,0.02",
        ])
        .arg("--out")
        .arg(&out)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let records = read_records(&out.join("results.jsonl")).unwrap();
    assert_eq!(records.len(), 4);
    let status: Vec<&str> = records.iter().map(|r| r.status.as_str()).collect();
    assert_eq!(
        status,
        ["invalid", "invalid", "ok", "failed"],
        "{records:#?}"
    );
    assert!(records[0].error.as_deref().unwrap().contains("plant.J"));
    let failure = records[3].error.as_deref().unwrap();
    assert!(
        failure.contains("t = ") && failure.contains("non-finite"),
        "{failure}"
    );
    let summary = std::fs::read_to_string(out.join("summary.md")).unwrap();
    assert!(summary.contains("did not finish"));
}

#[test]
fn bad_sweep_arguments_are_refused_before_anything_is_written() {
    let dir = temp("args");
    let file = scenario(&dir, 0.2);
    for args in [
        &["--set", "plant.k=110:90:10"][..],
        &["--set", "plant.k"],
        &["--sample", "plant.J=gauss(1,2)"],
        &["--sample", "plant.J=normal(1,-2)"],
        &["--shard", "3/3"],
        &["--set", "plant.friction=1"],
        &["--set", "controller.surface.9=1"],
    ] {
        let out = dir.join("out");
        let o = ismh()
            .args(["sweep", "--quiet"])
            .arg(&file)
            .args(args)
            .arg("--out")
            .arg(&out)
            .output()
            .unwrap();
        assert_eq!(
            o.status.code(),
            Some(2),
            "{args:?}: {}",
            String::from_utf8_lossy(&o.stderr)
        );
        assert!(!out.exists(), "{args:?}");
    }
}

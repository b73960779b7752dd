//! Fault handling. In single runs: a run that diverges, leaves its state bound, hits the
//! step limit or underflows its step size stops with an error naming the time, the
//! state and the cause, and keeps the partial trajectory, marked as incomplete. In
//! sweeps: killed at random moments (SIGKILL, SIGINT), a full disk (a file-size limit:
//! EFBIG, or SIGXFSZ when not ignored), concurrent writers — each resumed to the bytes of
//! an uninterrupted sweep.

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
    let s = variant(&[
        ("integrator.step", toml::Value::Float(5e-3)),
        ("simulation.output_interval", toml::Value::Float(5e-3)),
    ]);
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

mod sweep_faults {
    use std::path::{Path, PathBuf};
    use std::process::{Command, Stdio};
    use std::time::{Duration, Instant};

    fn temp(tag: &str) -> PathBuf {
        let dir = std::env::temp_dir().join(format!("ismh-faults-{}-{tag}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).unwrap();
        dir
    }

    /// The paper's simulation 1 at h = 1e-4 over `end` seconds.
    fn scenario(dir: &Path, end: f64) -> PathBuf {
        let text = std::fs::read_to_string(
            Path::new(env!("CARGO_MANIFEST_DIR"))
                .join("..")
                .join("scenarios/paper_sim1_ismh.toml"),
        )
        .unwrap()
        .replace("end = 10.0", &format!("end = {end}"))
        .replace("step = 1e-5", "step = 1e-4");
        let path = dir.join("base.toml");
        std::fs::write(&path, text).unwrap();
        path
    }

    /// `ismh sweep` of 12 runs, optionally under a shell prefix (a file-size limit).
    fn sweep_command(file: &Path, out: &Path, shell: Option<&str>, extra: &[&str]) -> Command {
        let mut c = match shell {
            Some(prefix) => {
                let mut c = Command::new("bash");
                c.arg("-c")
                    .arg(format!("{prefix}; exec \"$@\""))
                    .arg("bash")
                    .arg(env!("CARGO_BIN_EXE_ismh"));
                c
            }
            None => Command::new(env!("CARGO_BIN_EXE_ismh")),
        };
        c.args(["sweep", "--quiet"])
            .arg(file)
            .args([
                "--set",
                "plant.k=90:110:10",
                "--sample",
                "plant.J=normal(0.02,0.001)",
                "--samples",
                "4",
                "--seed",
                "7",
                "--out",
            ])
            .arg(out)
            .args(extra)
            .stdout(Stdio::null())
            .stderr(Stdio::piped());
        c
    }

    fn bytes(dir: &Path) -> (Vec<u8>, Vec<u8>) {
        (
            std::fs::read(dir.join("results.jsonl")).unwrap(),
            std::fs::read(dir.join("results.csv")).unwrap(),
        )
    }

    /// Every line of results.jsonl is a whole record (no torn line before the last).
    fn whole_lines_only(dir: &Path) {
        let text = std::fs::read_to_string(dir.join("results.jsonl")).unwrap_or_default();
        let lines: Vec<&str> = text.split_inclusive('\n').collect();
        for (i, l) in lines.iter().enumerate() {
            let torn_last = i + 1 == lines.len() && !l.ends_with('\n');
            if !torn_last {
                let r: Result<serde_json::Value, _> = serde_json::from_str(l);
                assert!(r.is_ok(), "line {} of {} is torn: {l}", i + 1, lines.len());
            }
        }
    }

    fn reference(dir: &Path, file: &Path) -> (Vec<u8>, Vec<u8>) {
        let out = dir.join("reference");
        let o = sweep_command(file, &out, None, &[]).output().unwrap();
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        bytes(&out)
    }

    fn resume(file: &Path, out: &Path) {
        let o = sweep_command(file, out, None, &["--resume"])
            .output()
            .unwrap();
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    }

    /// Delays from a fixed splitmix sequence: random moments, the same on every run.
    fn moments(n: usize, max: Duration) -> Vec<Duration> {
        let mut g = ismh_sweep::SplitMix64::new(16);
        (0..n).map(|_| max.mul_f64(g.next_f64())).collect()
    }

    #[test]
    fn killed_at_random_moments_then_resumed_gives_the_same_bytes() {
        let dir = temp("kill");
        let file = scenario(&dir, 0.4);
        let start = Instant::now();
        let want = reference(&dir, &file);
        let full = start.elapsed();
        for (k, delay) in moments(8, full.mul_f64(1.2)).into_iter().enumerate() {
            let out = dir.join(format!("out{k}"));
            // Two interruptions in a row at the same moment, then a resume to the end.
            for _ in 0..2 {
                let mut child = sweep_command(&file, &out, None, &["--resume"])
                    .spawn()
                    .unwrap();
                std::thread::sleep(delay);
                if k % 2 == 0 {
                    let _ = child.kill(); // SIGKILL
                } else {
                    let _ = Command::new("kill")
                        .args(["-INT", &child.id().to_string()])
                        .status();
                }
                let _ = child.wait();
                whole_lines_only(&out);
            }
            resume(&file, &out);
            assert!(bytes(&out) == want, "killed after {delay:?}: other bytes");
        }
    }

    #[test]
    fn a_full_disk_then_resume_gives_the_same_bytes() {
        let dir = temp("efbig");
        let file = scenario(&dir, 0.2);
        let want = reference(&dir, &file);
        // ulimit -f counts KiB in bash: the limits fall inside records, in sweep.json and
        // in the final rewrite. With SIGXFSZ ignored a write fails with EFBIG; without,
        // the signal kills the process mid-write.
        for kib in [1, 2, 3, 5, 8, 11] {
            for ignore in [true, false] {
                let out = dir.join(format!("out{kib}-{ignore}"));
                let prefix = if ignore {
                    format!("trap '' XFSZ; ulimit -f {kib}")
                } else {
                    format!("ulimit -f {kib}")
                };
                let o = sweep_command(&file, &out, Some(&prefix), &[])
                    .output()
                    .unwrap();
                let e = String::from_utf8_lossy(&o.stderr);
                assert!(!o.status.success(), "{kib} KiB: finished under the limit");
                if ignore {
                    assert_eq!(o.status.code(), Some(1), "{kib} KiB: {e}");
                    assert!(e.contains("File too large"), "{kib} KiB: {e}");
                    assert!(!e.contains("panicked"), "{e}");
                }
                whole_lines_only(&out);
                if ignore {
                    // A failed append was cut back at once: no torn tail at all.
                    let text = std::fs::read(out.join("results.jsonl")).unwrap_or_default();
                    assert!(
                        text.is_empty() || text.ends_with(b"\n"),
                        "{kib} KiB: a failed append was left in results.jsonl"
                    );
                }
                resume(&file, &out);
                assert!(
                    bytes(&out) == want,
                    "{kib} KiB, SIGXFSZ ignored {ignore}: other bytes"
                );
            }
        }
    }

    #[test]
    fn concurrent_writers_then_resume_give_the_same_bytes() {
        let dir = temp("concurrent");
        let file = scenario(&dir, 0.2);
        let want = reference(&dir, &file);
        let out = dir.join("out");
        let children: Vec<_> = (0..4)
            .map(|i| {
                let extra: &[&str] = if i % 2 == 0 {
                    &["--resume"]
                } else {
                    &["--resume", "--wait"]
                };
                sweep_command(&file, &out, None, extra).spawn().unwrap()
            })
            .collect();
        let mut refused = 0;
        for c in children {
            let o = c.wait_with_output().unwrap();
            if !o.status.success() {
                let e = String::from_utf8_lossy(&o.stderr);
                assert!(e.contains("in use by another sweep"), "{e}");
                refused += 1;
            }
        }
        assert!(refused <= 2, "a waiting sweep was refused");
        whole_lines_only(&out);
        assert!(bytes(&out) == want, "concurrent writers: other bytes");
    }
}

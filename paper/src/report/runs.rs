//! The runs of the report: the paper's simulations and the variants that show what the
//! errata change, run and written, then picked out by their part in the report.

use std::path::Path;

use toml::Value::{Array, Float};

use ismh_output::files::write_run;
use ismh_output::progress::run_loaded;
use ismh_scenario::dynrun::DynRun;
use ismh_scenario::{CliError, Result};

use super::laws::{law_specs, run_key, Law, LawRuns, LAWS_FILE, LAW_STEPS};
use super::scenarios::variant;
use super::ReportRun;
use crate::variant::{completed, string, table, zero_reference, HINF_NEVER};

/// One run of the report: its key, the embedded file and the keys it replaces.
struct RunSpec {
    key: String,
    file: &'static str,
    overrides: Vec<(&'static str, toml::Value)>,
    /// Its own end time (s), when it has one (`--horizon` can only shorten it).
    end: Option<f64>,
    /// Whether the run may stop before its end (it shows where a loop diverges).
    may_stop: bool,
}

/// The four simulations of Figures 3–6 (key prefix, embedded file).
const SIMULATIONS: [(&str, &str); 4] = [
    ("sim1_ismh", "paper_sim1_ismh.toml"),
    ("sim1_cao_xu", "paper_sim1_cao_xu.toml"),
    ("sim2_ismh", "paper_sim2_ismh.toml"),
    ("sim2_cao_xu", "paper_sim2_cao_xu.toml"),
];

/// The runs integrated as Filippov systems (key prefix, embedded file): the four
/// simulations and simulation 1 of iSMH with Γ above its bound (docs/method.md §17).
pub(super) const FILIPPOV: [(&str, &str); 5] = [
    ("sim1_ismh", "paper_sim1_ismh.toml"),
    ("sim1_cao_xu", "paper_sim1_cao_xu.toml"),
    ("sim2_ismh", "paper_sim2_ismh.toml"),
    ("sim2_cao_xu", "paper_sim2_cao_xu.toml"),
    ("sim1_ismh_gamma_1_5", "sim1_ismh_gamma_above_bound.toml"),
];

/// The integration steps of the step study (key suffix, step): the scenarios' 10⁻⁵ s and
/// a decade either side.
pub(super) const STEP_STUDY: [(&str, f64); 3] = [("h1e-4", 1e-4), ("h1e-5", 1e-5), ("h1e-6", 1e-6)];

/// Horizon of the step study's runs (s): the transient and two seconds past it.
pub(super) const STEP_STUDY_HORIZON: f64 = 3.0;

/// The ways the 10 V limit is run (key suffix, overrides): not enforced (the scenarios
/// as shipped), enforced with the surface integral of \[9\], enforced with the
/// anti-windup integral (2.7).
fn limit_settings() -> [(&'static str, Vec<(&'static str, toml::Value)>); 2] {
    let saturate = ("actuator.saturate", toml::Value::Boolean(true));
    [
        ("limit", vec![saturate.clone()]),
        (
            "limit_aw",
            vec![
                saturate,
                ("controller.anti_windup", string("applied_input")),
            ],
        ),
    ]
}

/// The runs, in the order they are run: the four simulations of Figures 3–6, Figure 7
/// with the H∞ term switched on at 2.5 s and never, Γ above the bound of \[11\] with the
/// corrected and the printed switching law (errata E2, E1), simulation 1 without the
/// matched disturbance and with q_d = 0, H∞ term on and off (erratum E8), the four
/// simulations with the 10 V limit enforced without and with anti-windup, and the step
/// study (both controllers of both simulations at h = 10⁻⁴, 10⁻⁵ and 10⁻⁶ s, 3 s), and
/// the runs of [`FILIPPOV`] with Dopri5 (rtol 10⁻⁶, atol 10⁻⁹) and Filippov sliding, and
/// the switching laws compared ([`law_specs`]).
fn run_specs() -> Vec<RunSpec> {
    let spec = |key: String, file, overrides| RunSpec {
        key,
        file,
        overrides,
        end: None,
        may_stop: false,
    };
    let hinf_never = ("controller.hinf_from", Float(HINF_NEVER));
    let e8 = vec![
        ("disturbances.matched", Array(vec![])),
        ("reference", zero_reference()),
    ];
    let mut specs: Vec<RunSpec> = SIMULATIONS
        .iter()
        .map(|(key, file)| spec(key.to_string(), file, vec![]))
        .collect();
    specs.extend(vec![
        spec("fig7_ismh".into(), "paper_fig7_ismh.toml", vec![]),
        spec(
            "fig7_hinf_never".into(),
            "paper_fig7_ismh.toml",
            vec![hinf_never.clone()],
        ),
        spec(
            "sim1_ismh_gamma_1_5".into(),
            "sim1_ismh_gamma_above_bound.toml",
            vec![],
        ),
        spec(
            "sim1_literal_paper_law".into(),
            "sim1_ismh_gamma_above_bound.toml",
            vec![(
                "controller.switching",
                table(&[("type", string("paper_literal_sign_of_s"))]),
            )],
        ),
        spec("e8_hinf_on".into(), "paper_sim1_ismh.toml", e8.clone()),
        spec(
            "e8_hinf_off".into(),
            "paper_sim1_ismh.toml",
            [e8, vec![hinf_never]].concat(),
        ),
    ]);
    for (suffix, overrides) in limit_settings() {
        for (key, file) in SIMULATIONS {
            specs.push(spec(format!("{key}_{suffix}"), file, overrides.clone()));
        }
    }
    for (suffix, h) in STEP_STUDY {
        for (key, file) in SIMULATIONS {
            specs.push(spec(
                format!("{key}_{suffix}"),
                file,
                vec![("integrator.step", Float(h))],
            ));
        }
    }
    let dopri5 = table(&[
        ("type", string("dopri5")),
        ("rtol", Float(1e-6)),
        ("atol", Float(1e-9)),
    ]);
    for (key, file) in FILIPPOV {
        specs.push(spec(
            format!("{key}_filippov"),
            file,
            vec![
                ("integrator", dopri5.clone()),
                ("simulation.discontinuities", string("filippov")),
            ],
        ));
    }
    for s in law_specs() {
        specs.push(RunSpec {
            key: s.key,
            file: LAWS_FILE,
            overrides: s.law.overrides(s.step, s.period),
            end: Some(s.end),
            may_stop: s.may_stop,
        });
    }
    specs
}

/// Runs every run of [`run_specs`] (with `horizon`, when given, as the end time; at most
/// 5 s for Figure 7, as in the paper, and at most a run's own end) and writes each into
/// `out/runs/<key>`.
///
/// # Errors
/// A variant that does not check, a failed run or an unwritable folder.
pub(super) fn run_all(out: &Path, horizon: Option<f64>, quiet: bool) -> Result<Vec<ReportRun>> {
    let mut runs = Vec::new();
    for RunSpec {
        key,
        file,
        overrides,
        end,
        may_stop,
    } in run_specs()
    {
        let step_study = STEP_STUDY.iter().any(|(suffix, _)| key.ends_with(suffix));
        let h = if let Some(end) = end {
            Some(horizon.map_or(end, |h| h.min(end)))
        } else if step_study {
            Some(horizon.map_or(STEP_STUDY_HORIZON, |h| h.min(STEP_STUDY_HORIZON)))
        } else if key.starts_with("fig7") {
            horizon.map(|h| h.min(5.0))
        } else {
            horizon
        };
        let loaded = variant(&key, file, &overrides, h)?;
        if !quiet {
            eprintln!("running {key} ({file})");
        }
        let run = run_loaded(&loaded, quiet)?;
        let run = if may_stop {
            run
        } else {
            completed(run, &loaded.path)?
        };
        write_run(&out.join("runs").join(&key), &loaded, &run, false)?;
        runs.push(ReportRun { key, loaded, run });
    }
    Ok(runs)
}

/// The iSMH and the Cao–Xu run of one of the paper's simulations.
pub(super) struct Comparison<'a> {
    /// The iSMH run.
    pub(super) ismh: &'a ReportRun,
    /// The Cao–Xu run.
    pub(super) cao_xu: &'a ReportRun,
}

/// Both simulations run one way with the 10 V limit.
pub(super) struct LimitSetting<'a> {
    /// Column heading of the setting.
    pub(super) label: &'static str,
    /// Simulation 1 and simulation 2.
    pub(super) sims: [Comparison<'a>; 2],
}

/// A run integrated by brute force (RK4, h = 10⁻⁵ s) and as a Filippov system.
pub(super) struct FilippovRuns<'a> {
    /// The key prefix of [`FILIPPOV`].
    pub(super) key: &'static str,
    /// The scenario as shipped (RK4).
    pub(super) brute: &'a DynRun,
    /// The Filippov solution (Dopri5 with Filippov sliding).
    pub(super) ideal: &'a DynRun,
}

/// One run of the step study at each step of [`STEP_STUDY`].
pub(super) struct StepRuns<'a> {
    /// The run's key in the paper's simulations (e.g. `sim1_cao_xu`).
    pub(super) key: &'static str,
    /// The runs, in the order of [`STEP_STUDY`].
    pub(super) runs: [&'a DynRun; 3],
}

/// The runs by their part in the report.
pub(super) struct Study<'a> {
    /// Simulation 1 (Figures 3–4).
    pub(super) sim1: Comparison<'a>,
    /// Simulation 2 (Figures 5–6).
    pub(super) sim2: Comparison<'a>,
    /// Both simulations as shipped (limit reported), with the 10 V limit enforced with
    /// the integral of \[9\], and enforced with the anti-windup integral (2.7).
    pub(super) settings: [LimitSetting<'a>; 3],
    /// The step study, one entry per run of [`SIMULATIONS`].
    pub(super) steps: Vec<StepRuns<'a>>,
    /// Figure 7: H∞ term on from 2.5 s.
    pub(super) fig7: &'a DynRun,
    /// Figure 7 with the H∞ term never on.
    pub(super) fig7_never: &'a DynRun,
    /// Simulation 1 with Γ = 1.5 (erratum E2).
    pub(super) gamma_1_5: &'a DynRun,
    /// The same with the printed switching law (erratum E1).
    pub(super) literal_law: &'a DynRun,
    /// Erratum E8: w_m = 0, q_d = 0, H∞ term on.
    pub(super) e8_on: &'a DynRun,
    /// The same, H∞ term off.
    pub(super) e8_off: &'a DynRun,
    /// The runs of [`FILIPPOV`], brute force and ideal.
    pub(super) filippov: Vec<FilippovRuns<'a>>,
    /// The switching laws compared, in the order of [`Law::ALL`].
    pub(super) laws: Vec<LawRuns<'a>>,
    /// The two sampled laws at 1 kHz (law, run, which may have stopped early).
    pub(super) slow_sampling: Vec<(Law, &'a DynRun)>,
}

impl<'a> Study<'a> {
    /// Picks the runs out by their keys.
    ///
    /// # Errors
    /// [`CliError::Internal`] when one is missing.
    pub(super) fn new(runs: &'a [ReportRun]) -> Result<Self> {
        let by = |key: &str| {
            runs.iter()
                .find(|r| r.key == key)
                .ok_or_else(|| CliError::Internal("a report run is missing".into()))
        };
        let pair = |suffix: &str, sim: &str| -> Result<Comparison<'a>> {
            Ok(Comparison {
                ismh: by(&format!("{sim}_ismh{suffix}"))?,
                cao_xu: by(&format!("{sim}_cao_xu{suffix}"))?,
            })
        };
        let setting = |label, suffix: &str| -> Result<LimitSetting<'a>> {
            Ok(LimitSetting {
                label,
                sims: [pair(suffix, "sim1")?, pair(suffix, "sim2")?],
            })
        };
        let mut steps = Vec::new();
        for (key, _) in SIMULATIONS {
            let at = |i: usize| by(&format!("{key}_{}", STEP_STUDY[i].0)).map(|r| &r.run);
            steps.push(StepRuns {
                key,
                runs: [at(0)?, at(1)?, at(2)?],
            });
        }
        let mut filippov = Vec::new();
        for (key, _) in FILIPPOV {
            filippov.push(FilippovRuns {
                key,
                brute: &by(key)?.run,
                ideal: &by(&format!("{key}_filippov"))?.run,
            });
        }
        let mut laws = Vec::new();
        for law in Law::ALL {
            let at = |i: usize| by(&run_key(law, LAW_STEPS[i].0)).map(|r| &r.run);
            laws.push(LawRuns {
                law,
                runs: [at(0)?, at(1)?],
            });
        }
        let mut slow_sampling = Vec::new();
        for s in law_specs().into_iter().filter(|s| s.may_stop) {
            slow_sampling.push((s.law, &by(&s.key)?.run));
        }
        Ok(Study {
            filippov,
            laws,
            slow_sampling,
            sim1: pair("", "sim1")?,
            sim2: pair("", "sim2")?,
            settings: [
                setting(
                    "limit reported, not enforced (as the paper's scenarios)",
                    "",
                )?,
                setting("10 V enforced, integral of [9]", "_limit")?,
                setting("10 V enforced, anti-windup integral (2.7)", "_limit_aw")?,
            ],
            steps,
            fig7: &by("fig7_ismh")?.run,
            fig7_never: &by("fig7_hinf_never")?.run,
            gamma_1_5: &by("sim1_ismh_gamma_1_5")?.run,
            literal_law: &by("sim1_literal_paper_law")?.run,
            e8_on: &by("e8_hinf_on")?.run,
            e8_off: &by("e8_hinf_off")?.run,
        })
    }

    /// Both simulations.
    pub(super) fn simulations(&self) -> [&Comparison<'a>; 2] {
        [&self.sim1, &self.sim2]
    }

    /// Where Figure 7 is split: half the run (at most 2.5 s, when the H∞ term is
    /// switched on).
    pub(super) fn figure7_split(&self) -> f64 {
        self.fig7.metrics.duration.min(5.0) / 2.0
    }

    /// The two windows of Figure 7 (label, start, end): before the split and after it
    /// (to the end of the run, the last sample included).
    pub(super) fn figure7_windows(&self) -> [(&'static str, f64, f64); 2] {
        let split = self.figure7_split();
        [("before", 0.0, split), ("after", split, 2.0 * split + 1e-9)]
    }
}

//! The runs of the report: the paper's simulations and the variants that show what the
//! errata change, run and written, then picked out by their part in the report.

use std::path::Path;

use toml::Value::{Array, Float};

use ismh_output::files::write_run;
use ismh_output::progress::run_loaded;
use ismh_scenario::dynrun::DynRun;
use ismh_scenario::{CliError, Result};

use super::scenarios::variant;
use super::ReportRun;
use crate::variant::{completed, string, table, zero_reference, HINF_NEVER};

/// One run of the report: its key, the embedded file and the keys it replaces.
struct RunSpec {
    key: &'static str,
    file: &'static str,
    overrides: Vec<(&'static str, toml::Value)>,
}

/// The runs, in the order they are run: the four simulations of Figures 3–6, Figure 7
/// with the H∞ term switched on at 2.5 s and never, Γ above the bound of \[11\] with the
/// corrected and the printed switching law (errata E2, E1), and simulation 1 without
/// the matched disturbance and with q_d = 0, H∞ term on and off (erratum E8).
fn run_specs() -> Vec<RunSpec> {
    let spec = |key, file, overrides| RunSpec {
        key,
        file,
        overrides,
    };
    let hinf_never = ("controller.hinf_from", Float(HINF_NEVER));
    let e8 = vec![
        ("disturbances.matched", Array(vec![])),
        ("reference", zero_reference()),
    ];
    vec![
        spec("sim1_ismh", "paper_sim1_ismh.toml", vec![]),
        spec("sim1_cao_xu", "paper_sim1_cao_xu.toml", vec![]),
        spec("sim2_ismh", "paper_sim2_ismh.toml", vec![]),
        spec("sim2_cao_xu", "paper_sim2_cao_xu.toml", vec![]),
        spec("fig7_ismh", "paper_fig7_ismh.toml", vec![]),
        spec(
            "fig7_hinf_never",
            "paper_fig7_ismh.toml",
            vec![hinf_never.clone()],
        ),
        spec(
            "sim1_ismh_gamma_1_5",
            "sim1_ismh_gamma_above_bound.toml",
            vec![],
        ),
        spec(
            "sim1_literal_paper_law",
            "sim1_ismh_gamma_above_bound.toml",
            vec![(
                "controller.switching",
                table(&[("type", string("paper_literal_sign_of_s"))]),
            )],
        ),
        spec("e8_hinf_on", "paper_sim1_ismh.toml", e8.clone()),
        spec(
            "e8_hinf_off",
            "paper_sim1_ismh.toml",
            [e8, vec![hinf_never]].concat(),
        ),
    ]
}

/// Runs every run of [`run_specs`] (with `horizon`, when given, as the end time; at most
/// 5 s for Figure 7, as in the paper) and writes each into `out/runs/<key>`.
///
/// # Errors
/// A variant that does not check, a failed run or an unwritable folder.
pub(super) fn run_all(out: &Path, horizon: Option<f64>, quiet: bool) -> Result<Vec<ReportRun>> {
    let mut runs = Vec::new();
    for RunSpec {
        key,
        file,
        overrides,
    } in run_specs()
    {
        let h = horizon.map(|h| {
            if key.starts_with("fig7") {
                h.min(5.0)
            } else {
                h
            }
        });
        let loaded = variant(key, file, &overrides, h)?;
        if !quiet {
            eprintln!("running {key} ({file})");
        }
        let run = completed(run_loaded(&loaded, quiet)?, &loaded.path)?;
        write_run(&out.join("runs").join(key), &loaded, &run, false)?;
        runs.push(ReportRun {
            key: key.to_string(),
            loaded,
            run,
        });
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

/// The runs by their part in the report.
pub(super) struct Study<'a> {
    /// Simulation 1 (Figures 3–4).
    pub(super) sim1: Comparison<'a>,
    /// Simulation 2 (Figures 5–6).
    pub(super) sim2: Comparison<'a>,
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
        Ok(Study {
            sim1: Comparison {
                ismh: by("sim1_ismh")?,
                cao_xu: by("sim1_cao_xu")?,
            },
            sim2: Comparison {
                ismh: by("sim2_ismh")?,
                cao_xu: by("sim2_cao_xu")?,
            },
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

    /// A number of each run of the simulations: \[\[sim 1 iSMH, sim 1 Cao–Xu\],
    /// \[sim 2 iSMH, sim 2 Cao–Xu\]\].
    pub(super) fn per_simulation(&self, f: impl Fn(&DynRun) -> f64) -> [[f64; 2]; 2] {
        self.simulations()
            .map(|c| [f(&c.ismh.run), f(&c.cao_xu.run)])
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

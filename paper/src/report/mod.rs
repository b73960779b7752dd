//! `ismh reproduce`: the paper's simulation study from the embedded scenario files —
//! Figures 3–7, the metrics of both controllers in both simulations, the Figure 7
//! before/after split, a section that checks the paper's claims (docs/method.md §8) and
//! shows what errata E1, E2 and E8 change, the switching laws compared on the paper's
//! plant ([`laws`]), and the H∞ certificate with the L2 gains three ways
//! ([`crate::certify`]), all from the numbers of this run.
//!
//! # Layout
//! The embedded scenario files ([`SCENARIOS`]) and their variants; the runs of the
//! report, picked out by their part in it; the figures; the numbers taken from the
//! runs; the sections of `report.md`, one function each, in the order they appear.

use std::path::{Path, PathBuf};

use ismh_output::files::prepare_output_dir;
use ismh_scenario::dynrun::DynRun;
use ismh_scenario::scenario::LoadedScenario;
use ismh_scenario::{CliError, IoAction, Result};

use crate::certify::{certify, CertifyOptions, ScenarioCertificate};

mod claims;
mod figures;
pub mod laws;
mod numbers;
mod runs;
pub(crate) mod scenarios;
mod sections;

pub use scenarios::SCENARIOS;

use runs::Study;

/// One run of the report: a scenario (possibly varied) and its result.
pub struct ReportRun {
    /// Short key used in tables and folders.
    pub key: String,
    /// The scenario.
    pub loaded: LoadedScenario,
    /// The result.
    pub run: DynRun,
}

/// Integration step of the certificate's simulations (RK4).
const CERTIFY_STEP: f64 = 5e-5;

/// Runs everything and writes `report.md`, the figures and every run's files into
/// `out`; returns the path of the report.
///
/// # Errors
/// An unwritable folder (before anything runs) or a failed run.
pub fn reproduce(out: &Path, horizon: Option<f64>, quiet: bool) -> Result<PathBuf> {
    prepare_output_dir(out)?;
    let runs = runs::run_all(out, horizon, quiet)?;
    let study = Study::new(&runs)?;
    let figures = figures::draw_figures(out, &study)?;
    let simulated = horizon.is_none();
    let certificates = certify_both_sets(&study, simulated, quiet)?;

    let mut md = String::new();
    sections::write_intro(&mut md, &study);
    sections::write_figures_3_to_6(&mut md, &figures);
    sections::write_figure7(&mut md, &study, &figures);
    sections::write_merit(&mut md, &study);
    claims::write_claims(&mut md, &study);
    sections::write_limit_effect(&mut md, &study);
    sections::write_step_study(&mut md, &study);
    laws::write_laws(&mut md, &study);
    sections::write_ideal_sliding(&mut md, &study);
    sections::write_errata(&mut md, &study, &figures);
    sections::write_e8(&mut md, &study, &certificates);
    sections::write_certificates(&mut md, &certificates, simulated);

    let report = out.join("report.md");
    std::fs::write(&report, md).map_err(CliError::io(IoAction::Write, &report))?;
    if !quiet {
        eprintln!("wrote {}", report.display());
    }
    Ok(report)
}

/// The H∞ certificate and the L2 gains three ways, for both paper gain sets (label,
/// certificate). RK4 at 5·10⁻⁵ s instead of the scenarios' 10⁻⁵ s keeps `reproduce`
/// fast: h|λ_max| = 0.31 is well inside RK4's stability interval, and the sign law's
/// O(hΓ/J) chattering moves the peak-sine γ̂ of the table by < 0.05 % (small-signal runs
/// by a few %); without `simulate` (a quick look with `--horizon`) the simulations are
/// skipped.
///
/// # Errors
/// A failed analysis or simulation.
fn certify_both_sets(
    study: &Study<'_>,
    simulate: bool,
    quiet: bool,
) -> Result<Vec<(&'static str, ScenarioCertificate)>> {
    let options = CertifyOptions {
        step: Some(CERTIFY_STEP),
        simulate,
        ..CertifyOptions::default()
    };
    let mut certificates = Vec::new();
    for (r, label) in [
        (study.sim1.ismh, "set 1 [67]"),
        (study.sim2.ismh, "set 2 [68]"),
    ] {
        if !quiet {
            eprintln!("certifying {}", r.key);
        }
        certificates.push((label, certify(&r.loaded, &options)?));
    }
    Ok(certificates)
}

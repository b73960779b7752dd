//! The figures of the report: the paper's Figures 3–7 and those of errata E2 and E1.

use std::path::Path;

use ismh_output::figures::{write_overlay, Labelled, Quantity};
use ismh_scenario::dynrun::DynRun;
use ismh_scenario::Result;

use super::runs::{Comparison, Study};

/// The figures' paths, relative to the report.
pub(super) struct Figures {
    /// Figure 3: simulation 1, tracking errors.
    pub(super) fig3: String,
    /// Figure 4: simulation 1, sliding variables and voltage.
    pub(super) fig4: String,
    /// Figure 5: simulation 2, tracking errors.
    pub(super) fig5: String,
    /// Figure 6: simulation 2, sliding variables and voltage.
    pub(super) fig6: String,
    /// Figure 7: the H∞ term switched on at 2.5 s.
    pub(super) fig7: String,
    /// Erratum E2: the paper's Γ against Γ = 1.5.
    pub(super) e2: String,
    /// Erratum E1: the printed switching law against the corrected one.
    pub(super) e1: String,
}

/// Draws `runs` (run, legend label) into `figures/<name>.png`; returns that path.
fn figure(
    figures: &Path,
    name: &str,
    title: &str,
    runs: &[(&DynRun, &str)],
    quantities: &[Quantity],
    shade: Option<f64>,
) -> Result<String> {
    let labelled: Vec<Labelled<'_>> = runs
        .iter()
        .map(|(run, label)| Labelled {
            label: label.to_string(),
            run,
        })
        .collect();
    write_overlay(&figures.join(name), title, &labelled, quantities, shade)?;
    Ok(format!("figures/{name}.png"))
}

/// Both controllers of one simulation, labelled.
fn both<'a>(c: &Comparison<'a>) -> [(&'a DynRun, &'static str); 2] {
    [(&c.ismh.run, "iSMH"), (&c.cao_xu.run, "Cao–Xu")]
}

/// Draws every figure into `out/figures`.
///
/// # Errors
/// A figure that cannot be drawn or written.
pub(super) fn draw_figures(out: &Path, study: &Study<'_>) -> Result<Figures> {
    let figures = out.join("figures");
    let tracking = [Quantity::Error(0), Quantity::Error(2)];
    let sliding = [Quantity::Sliding, Quantity::Command];
    let (both1, both2) = (both(&study.sim1), both(&study.sim2));
    Ok(Figures {
        fig3: figure(
            &figures,
            "fig3",
            "Figure 3 — simulation 1: link error x1 and joint error x3",
            &both1,
            &tracking,
            None,
        )?,
        fig4: figure(
            &figures,
            "fig4",
            "Figure 4 — simulation 1: sliding variables s, σ and voltage",
            &both1,
            &sliding,
            None,
        )?,
        fig5: figure(
            &figures,
            "fig5",
            "Figure 5 — simulation 2: link error x1 and joint error x3",
            &both2,
            &tracking,
            None,
        )?,
        fig6: figure(
            &figures,
            "fig6",
            "Figure 6 — simulation 2: sliding variables s, σ and voltage",
            &both2,
            &sliding,
            None,
        )?,
        fig7: figure(
            &figures,
            "fig7",
            "Figure 7 — iSMH, H∞ term off for t < 2.5 s (shaded), on after",
            &[
                (study.fig7, "iSMH, H∞ on from 2.5 s"),
                (study.fig7_never, "iSMH, H∞ never on"),
            ],
            &[Quantity::Error(0), Quantity::Error(2), Quantity::Sliding],
            Some(2.5),
        )?,
        e2: figure(
            &figures,
            "errata_e2_sliding",
            "Erratum E2 — sliding variable with the paper's Γ = 0.05 and with Γ = 1.5 > W_m + (J/m)W_u",
            &[
                (&study.sim1.ismh.run, "Γ = 0.05 (paper)"),
                (study.gamma_1_5, "Γ = 1.5"),
            ],
            &[Quantity::Sliding, Quantity::Error(2)],
            None,
        )?,
        e1: figure(
            &figures,
            "errata_e1_sign",
            "Erratum E1 — the printed law −Γ sgn(s) against the corrected −Γ sgn((DB)ᵀ s), Γ = 1.5",
            &[
                (study.gamma_1_5, "corrected"),
                (study.literal_law, "as printed [10]"),
            ],
            &[Quantity::Sliding, Quantity::Error(0)],
            None,
        )?,
    })
}

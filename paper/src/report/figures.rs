//! The figures of the report: the paper's Figures 3–7, the control split and the
//! disturbances of each simulation, and the figures of errata E2 and E1.
//!
//! Every panel shows what its title says: each sliding variable on its own axis, the
//! voltage of each controller on its own panel with the range set past the initial
//! spike (which the title quotes), zooms past the transient for x1 and x3, and the
//! parts u0, u1 and τ of the control.

use std::path::Path;

use ismh::SETTLE_AFTER;
use ismh_output::figures::{write_overlay, Labelled, Quantity};
use ismh_output::plot::{write_figure, Figure, Panel, Trace};
use ismh_scenario::dynrun::DynRun;
use ismh_scenario::Result;

use super::numbers::{fmt4, metric};
use super::runs::{Comparison, Study};

/// The figures' paths, relative to the report.
pub(super) struct Figures {
    /// Figure 3: simulation 1, tracking errors.
    pub(super) fig3: String,
    /// Figure 4: simulation 1, sliding variables and voltage.
    pub(super) fig4: String,
    /// Simulation 1: u0, u1, τ and the disturbances.
    pub(super) inputs1: String,
    /// Figure 5: simulation 2, tracking errors.
    pub(super) fig5: String,
    /// Figure 6: simulation 2, sliding variables and voltage.
    pub(super) fig6: String,
    /// Simulation 2: u0, u1, τ and the disturbances.
    pub(super) inputs2: String,
    /// Figure 7: the H∞ term switched on at 2.5 s.
    pub(super) fig7: String,
    /// Erratum E2: the paper's Γ against Γ = 1.5.
    pub(super) e2: String,
    /// Erratum E1: the printed switching law against the corrected one.
    pub(super) e1: String,
}

/// Where the voltage and torque ranges start: past the spike of the first steps.
const PAST_SPIKE: f64 = 0.05;

/// One curve, its data owned.
struct Curve {
    label: String,
    t: Vec<f64>,
    y: Vec<f64>,
}

/// The curve of `column` of `run`.
fn curve(run: &DynRun, column: &str, label: &str) -> Curve {
    Curve {
        label: label.to_string(),
        t: run.column("t").unwrap_or_default(),
        y: run.column(column).unwrap_or_default(),
    }
}

/// A panel, its texts and data owned.
struct Plot {
    title: String,
    y_label: String,
    curves: Vec<Curve>,
    limits: Vec<f64>,
    shade_before: Option<f64>,
    x_range: Option<(f64, f64)>,
    y_from: Option<f64>,
    palette_from: usize,
}

impl Plot {
    fn new(title: impl Into<String>, y_label: &str, curves: Vec<Curve>) -> Self {
        Plot {
            title: title.into(),
            y_label: y_label.to_string(),
            curves,
            limits: Vec::new(),
            shade_before: None,
            x_range: None,
            y_from: None,
            palette_from: 0,
        }
    }

    /// Only t ≥ `from` (to `end`), on its own time axis.
    fn zoom(mut self, from: f64, end: f64) -> Self {
        self.x_range = Some((from, end));
        self
    }

    /// The y-range from t ≥ [`PAST_SPIKE`] on.
    fn past_spike(self) -> Self {
        self.range_from(PAST_SPIKE)
    }

    /// The y-range from t ≥ `t` on.
    fn range_from(mut self, t: f64) -> Self {
        self.y_from = Some(t);
        self
    }

    /// The ±10 V limit lines.
    fn limit(mut self, limit: f64) -> Self {
        self.limits = vec![limit, -limit];
        self
    }

    /// Shaded for t < `t`.
    fn shaded(mut self, t: Option<f64>) -> Self {
        self.shade_before = t;
        self
    }

    /// Drawn in the colour of the second run (Cao–Xu).
    fn second_colour(mut self) -> Self {
        self.palette_from = 1;
        self
    }
}

/// Draws the panels into `figures/<name>.png` (and `.svg`); returns the PNG's path.
fn draw(figures: &Path, name: &str, title: &str, plots: &[Plot]) -> Result<String> {
    let panels: Vec<Panel<'_>> = plots
        .iter()
        .map(|p| Panel {
            title: &p.title,
            y_label: &p.y_label,
            traces: p
                .curves
                .iter()
                .map(|c| Trace {
                    label: &c.label,
                    t: &c.t,
                    y: &c.y,
                })
                .collect(),
            limits: p.limits.clone(),
            shade_before: p.shade_before,
            x_range: p.x_range,
            y_from: p.y_from,
            palette_from: p.palette_from,
        })
        .collect();
    write_figure(
        &figures.join(name),
        &Figure {
            title,
            x_label: "t [s]",
            panels,
        },
    )?;
    Ok(format!("figures/{name}.png"))
}

/// The two runs of a simulation and the end of its horizon.
fn runs<'a>(c: &Comparison<'a>) -> (&'a DynRun, &'a DynRun, f64) {
    (&c.ismh.run, &c.cao_xu.run, c.ismh.run.metrics.duration)
}

/// Figures 3 and 5: x1 and x3 of both controllers, whole run and past the transient.
fn tracking(figures: &Path, name: &str, title: &str, c: &Comparison<'_>) -> Result<String> {
    let (i, x, end) = runs(c);
    let both = |col: &str| vec![curve(i, col, "iSMH"), curve(x, col, "Cao–Xu")];
    let from = SETTLE_AFTER.min(end / 2.0);
    draw(
        figures,
        name,
        title,
        &[
            Plot::new("Link error x1", "x1 [rad]", both("x1")),
            Plot::new(
                format!("Link error x1 after the transient (t ≥ {from} s)"),
                "x1 [rad]",
                both("x1"),
            )
            .zoom(from, end),
            Plot::new(
                "Joint error x3 = θ_d − θ (from x3(0) = θ_d(0) ≠ 0: the rotor starts at rest)",
                "x3 [rad]",
                both("x3"),
            ),
            Plot::new(
                format!("Joint error x3 after the transient (t ≥ {from} s)"),
                "x3 [rad]",
                both("x3"),
            )
            .zoom(from, end),
        ],
    )
}

/// Figures 4 and 6: s and σ on their own axes, the voltage of each controller on its own
/// panel past the initial spike.
fn sliding_and_voltage(
    figures: &Path,
    name: &str,
    title: &str,
    c: &Comparison<'_>,
) -> Result<String> {
    let (i, x, _) = runs(c);
    let voltage = |run: &DynRun, who: &str| {
        format!(
            "Voltage v of {who} (RMS above 100 Hz after 1 s: {} V)",
            fmt4(metric(run, "chatter_rms_voltage_after_1s"))
        )
    };
    draw(
        figures,
        name,
        title,
        &[
            Plot::new(
                "Sliding variable s of iSMH",
                "s [rad/s]",
                vec![curve(i, "s", "iSMH")],
            ),
            Plot::new(
                "Sliding variable σ of Cao–Xu",
                "σ [rad/s]",
                vec![curve(x, "s", "Cao–Xu")],
            )
            .second_colour(),
            Plot::new(
                voltage(i, "iSMH"),
                "v [V]",
                vec![curve(i, "voltage", "iSMH")],
            )
            .past_spike()
            .limit(10.0),
            Plot::new(
                voltage(x, "Cao–Xu"),
                "v [V]",
                vec![curve(x, "voltage", "Cao–Xu")],
            )
            .past_spike()
            .limit(10.0)
            .second_colour(),
        ],
    )
}

/// The control split u0, u1, τ of both controllers and the disturbances w_m, w_u.
fn inputs(figures: &Path, name: &str, title: &str, c: &Comparison<'_>) -> Result<String> {
    let (i, x, _) = runs(c);
    draw(
        figures,
        name,
        title,
        &[
            Plot::new(
                "Nominal part u0 (the H∞ term) of iSMH; Cao–Xu has none",
                "u0 [N·m]",
                vec![curve(i, "u0", "iSMH")],
            )
            .past_spike(),
            Plot::new(
                "Switching part u1 of iSMH (±Γ)",
                "u1 [N·m]",
                vec![curve(i, "u1", "iSMH")],
            ),
            Plot::new(
                "Switching part u1 of Cao–Xu (±ρ, switching at the step: the 1 ms samples fill the band)",
                "u1 [N·m]",
                vec![curve(x, "u1", "Cao–Xu")],
            )
            .second_colour(),
            Plot::new(
                "Motor torque τ of iSMH = nominal torque + u0 + u1",
                "τ [N·m]",
                vec![curve(i, "tau", "iSMH")],
            )
            .past_spike(),
            Plot::new(
                "Motor torque τ of Cao–Xu = nominal torque + u1",
                "τ [N·m]",
                vec![curve(x, "tau", "Cao–Xu")],
            )
            .past_spike()
            .second_colour(),
            Plot::new(
                "Disturbances: matched w_m (square wave), unmatched w_u = sin t",
                "w",
                vec![curve(i, "w_m", "w_m"), curve(i, "w_u", "w_u")],
            ),
        ],
    )
}

/// Figure 7: both runs of iSMH, H∞ term switched on at 2.5 s and never.
fn figure7(figures: &Path, study: &Study<'_>) -> Result<String> {
    let split = study.figure7_split();
    let (on, never) = (study.fig7, study.fig7_never);
    let labels = ("iSMH, H∞ on from 2.5 s", "iSMH, H∞ never on");
    let both = |col: &str| vec![curve(on, col, labels.0), curve(never, col, labels.1)];
    let shade = Some(split);
    draw(
        figures,
        "fig7",
        "Figure 7 — iSMH, H∞ term off for t < 2.5 s (shaded) and on after, against never on",
        &[
            Plot::new("Link error x1", "x1 [rad]", both("x1")).shaded(shade),
            Plot::new(
                "Joint error x3: the offset −w_m/k_pf while the H∞ term is off",
                "x3 [rad]",
                both("x3"),
            )
            .shaded(shade),
            Plot::new(
                "Sliding variable s of iSMH: the runs almost coincide, ṡ (2.2) does not involve u0",
                "s [rad/s]",
                both("s"),
            )
            .shaded(shade),
            Plot::new("Nominal part u0 (the H∞ term)", "u0 [N·m]", both("u0"))
                .range_from(split + PAST_SPIKE)
                .shaded(shade),
        ],
    )
}

/// Draws `runs` (run, legend label) overlaid, one panel per quantity, into
/// `figures/<name>.png`; returns that path.
fn overlay(
    figures: &Path,
    name: &str,
    title: &str,
    runs: &[(&DynRun, &str)],
    quantities: &[Quantity],
) -> Result<String> {
    let labelled: Vec<Labelled<'_>> = runs
        .iter()
        .map(|(run, label)| Labelled {
            label: label.to_string(),
            run,
        })
        .collect();
    write_overlay(&figures.join(name), title, &labelled, quantities, None)?;
    Ok(format!("figures/{name}.png"))
}

/// Draws every figure into `out/figures`.
///
/// # Errors
/// A figure that cannot be drawn or written.
pub(super) fn draw_figures(out: &Path, study: &Study<'_>) -> Result<Figures> {
    let figures = out.join("figures");
    Ok(Figures {
        fig3: tracking(
            &figures,
            "fig3",
            "Figure 3 — simulation 1: link error x1 and joint error x3",
            &study.sim1,
        )?,
        fig4: sliding_and_voltage(
            &figures,
            "fig4",
            "Figure 4 — simulation 1: sliding variables and voltage",
            &study.sim1,
        )?,
        inputs1: inputs(
            &figures,
            "inputs_sim1",
            "Simulation 1 — control split u0, u1, τ and disturbances",
            &study.sim1,
        )?,
        fig5: tracking(
            &figures,
            "fig5",
            "Figure 5 — simulation 2: link error x1 and joint error x3",
            &study.sim2,
        )?,
        fig6: sliding_and_voltage(
            &figures,
            "fig6",
            "Figure 6 — simulation 2: sliding variables and voltage",
            &study.sim2,
        )?,
        inputs2: inputs(
            &figures,
            "inputs_sim2",
            "Simulation 2 — control split u0, u1, τ and disturbances",
            &study.sim2,
        )?,
        fig7: figure7(&figures, study)?,
        e2: overlay(
            &figures,
            "errata_e2_sliding",
            "Erratum E2 — sliding variable with the paper's Γ = 0.05 and with Γ = 1.5 > W_m + (J/m)W_u",
            &[
                (&study.sim1.ismh.run, "Γ = 0.05 (paper)"),
                (study.gamma_1_5, "Γ = 1.5"),
            ],
            &[Quantity::Sliding, Quantity::Error(2)],
        )?,
        e1: overlay(
            &figures,
            "errata_e1_sign",
            "Erratum E1 — the printed law −Γ sgn(s) against the corrected −Γ sgn((DB)ᵀ s), Γ = 1.5",
            &[
                (study.gamma_1_5, "corrected"),
                (study.literal_law, "as printed [10]"),
            ],
            &[Quantity::Sliding, Quantity::Error(0)],
        )?,
    })
}

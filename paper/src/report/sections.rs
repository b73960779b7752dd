//! The sections of `report.md`, in the order they appear.

use std::fmt::Write as _;

use serde_json::{Map, Value};

use ismh_output::files::metrics_table_maps;
use ismh_scenario::dynrun::DynRun;

use super::figures::Figures;
use super::numbers::{fmt4, metric, sig7, verdict, verdict2, window};
use super::runs::Study;
use crate::certify::{markdown_section, ScenarioCertificate};

/// The title and how the runs were made (plant, disturbances, integration, horizons).
pub(super) fn write_intro(md: &mut String, study: &Study<'_>) {
    let end = |r: &DynRun| r.metrics.duration;
    let _ = writeln!(md, "# The paper's simulation study, reproduced\n");
    let _ = writeln!(
        md,
        "Produced by `ismh reproduce` from the scenario files in `scenarios/` (embedded in the \
         binary). Plant m = 1.0001, k = 100, J = 0.02, g = 9.81, zero initial state; w_m a square \
         wave (amplitude 1, 1 rad/s, MATLAB phase), w_u = sin t; voltage v = τ/11.9 with the 10 V \
         limit reported, not enforced. Integration: classical RK4 at h = 10⁻⁵ s with the \
         controller evaluated continuously; θ̇_d, θ̈_d from the nominal model (w_u := 0, erratum \
         E4); switching law −Γ sgn((DB)ᵀ s) (erratum E1). Horizons: {} s (Figures 3–6), {} s \
         (Figure 7). All figures of merit are accumulated at every integration step.\n",
        fmt4(end(&study.sim1.ismh.run)),
        fmt4(end(study.fig7))
    );
}

/// Figures 3–6, one section each.
pub(super) fn write_figures_3_to_6(md: &mut String, figures: &Figures) {
    for (title, path) in [
        ("Figure 3 — simulation 1, tracking errors", &figures.fig3),
        (
            "Figure 4 — simulation 1, sliding variables and voltage",
            &figures.fig4,
        ),
        ("Figure 5 — simulation 2, tracking errors", &figures.fig5),
        (
            "Figure 6 — simulation 2, sliding variables and voltage",
            &figures.fig6,
        ),
    ] {
        let _ = writeln!(md, "## {title}\n\n![{title}]({path})\n");
    }
}

/// Figure 7 and its before/after table (both runs, both windows).
pub(super) fn write_figure7(md: &mut String, study: &Study<'_>, figures: &Figures) {
    let _ = writeln!(
        md,
        "## Figure 7 — switching the H∞ term on at 2.5 s\n\n![Figure 7]({})\n",
        figures.fig7
    );
    let split = study.figure7_split();
    let mut t7 = String::from("| window | run | RMS x1 | RMS x3 | max abs x3 | TV(x3) per s | RMS s |\n|---|---|---:|---:|---:|---:|---:|\n");
    for (label, r) in [
        ("H∞ on from 2.5 s", study.fig7),
        ("H∞ never on", study.fig7_never),
    ] {
        for (wname, a, b) in study.figure7_windows() {
            let x1 = window(r, "x1", a, b);
            let x3 = window(r, "x3", a, b);
            let s = window(r, "s", a, b);
            let _ = writeln!(
                t7,
                "| {wname} ({}–{} s) | {label} | {} | {} | {} | {} | {} |",
                fmt4(a),
                fmt4(b.min(2.0 * split)),
                fmt4(x1.rms),
                fmt4(x3.rms),
                fmt4(x3.max_abs),
                fmt4(x3.tv_per_s),
                fmt4(s.rms)
            );
        }
    }
    let _ = writeln!(md, "{t7}\n(Window figures from the 1 ms output grid.)\n");
}

/// The figures of merit of the five paper runs and the gain conditions of the four
/// simulations.
pub(super) fn write_merit(md: &mut String, study: &Study<'_>) {
    let _ = writeln!(md, "## Figures of merit\n");
    let cols: Vec<(String, Map<String, Value>)> = [
        ("sim 1 iSMH", &study.sim1.ismh.run),
        ("sim 1 Cao–Xu", &study.sim1.cao_xu.run),
        ("sim 2 iSMH", &study.sim2.ismh.run),
        ("sim 2 Cao–Xu", &study.sim2.cao_xu.run),
        ("Fig. 7 iSMH", study.fig7),
    ]
    .iter()
    .map(|(n, r)| (n.to_string(), r.metrics_map()))
    .collect();
    let _ = writeln!(md, "{}", metrics_table_maps(&cols));
    let _ = writeln!(md, "## Gain conditions (W_m = 1, W_u = 1)\n");
    for c in study.simulations() {
        for r in [c.ismh, c.cao_xu] {
            for condition in &r.loaded.report.conditions {
                let _ = writeln!(md, "* {}: {condition}", r.key);
            }
        }
    }
}

/// A row of the claims table.
fn claim_row(md: &mut String, claim: &str, sim1: &str, sim2: &str, verdict: &str) {
    let _ = writeln!(md, "| {claim} | {sim1} | {sim2} | {verdict} |");
}

/// A claim that iSMH has the smaller number in each simulation (`values` as
/// [`Study::per_simulation`] gives them). With a `unit`, the first cell names the
/// controllers and the unit.
fn comparison_row(
    md: &mut String,
    claim: &str,
    values: [[f64; 2]; 2],
    unit: Option<&str>,
    note: &str,
) {
    let [[i1, c1], [i2, c2]] = values;
    let sim1 = match unit {
        Some(unit) => format!("iSMH {} vs Cao–Xu {} {unit}", fmt4(i1), fmt4(c1)),
        None => format!("{} vs {}", fmt4(i1), fmt4(c1)),
    };
    let sim2 = format!("{} vs {}", fmt4(i2), fmt4(c2));
    let holds = format!("{}{note}", verdict2(i1 < c1, i2 < c2));
    claim_row(md, claim, &sim1, &sim2, &holds);
}

/// The paper's claims (docs/method.md §8), each checked in both simulations from the
/// numbers of this run.
pub(super) fn write_claims(md: &mut String, study: &Study<'_>) {
    let _ = writeln!(md, "\n## The paper's claims, checked\n");
    let _ = writeln!(
        md,
        "| claim | simulation 1 | simulation 2 | verdict |\n|---|---|---|---|"
    );
    let of = |key: &'static str| study.per_simulation(move |r| metric(r, key));
    let [[x1i, x1c], [x2i, x2c]] = of("rms_x1");
    let (r1, r2) = (x1i / x1c, x2i / x2c);
    claim_row(
        md,
        "Similar tracking errors (RMS x1 within a factor 2)",
        &format!("iSMH/Cao–Xu = {}", fmt4(r1)),
        &fmt4(r2),
        verdict((0.5..=2.0).contains(&r1) && (0.5..=2.0).contains(&r2)),
    );
    comparison_row(
        md,
        "Cao–Xu more oscillatory: joint error (total variation of x3 per second)",
        study.per_simulation(|r| window(r, "x3", 0.0, f64::INFINITY).tv_per_s),
        Some("rad/s"),
        "",
    );
    comparison_row(
        md,
        "Cao–Xu more oscillatory: control (chattering index, total variation of v per second)",
        of("tv_voltage_per_s"),
        Some("V/s"),
        "",
    );
    comparison_row(
        md,
        "iSMH closer to the ideal sliding mode (sup abs s vs sup abs σ)",
        of("sup_abs_s"),
        None,
        " (erratum E2)",
    );
    comparison_row(
        md,
        "iSMH needs less energy (∫v² dt, V²s)",
        of("energy_v2"),
        None,
        "",
    );
    comparison_row(
        md,
        "iSMH needs less voltage (peak abs v, V)",
        of("peak_voltage"),
        None,
        "",
    );
    let [_, (_, a, b)] = study.figure7_windows();
    let (on, off) = (
        window(study.fig7, "x3", a, b),
        window(study.fig7_never, "x3", a, b),
    );
    claim_row(
        md,
        "Switching the H∞ term on reduces the joint vibration (Figure 7, after 2.5 s: H∞ on vs never)",
        &format!(
            "RMS x3 {} vs {}, TV(x3)/s {} vs {}",
            fmt4(on.rms),
            fmt4(off.rms),
            fmt4(on.tv_per_s),
            fmt4(off.tv_per_s)
        ),
        "—",
        verdict(on.rms < off.rms && on.tv_per_s < off.tv_per_s),
    );
    let _ = writeln!(md);
}

/// Errata E2 (the paper's Γ violates its own condition) and E1 (the printed switching
/// law diverges), with their figures.
pub(super) fn write_errata(md: &mut String, study: &Study<'_>, figures: &Figures) {
    let sim1 = &study.sim1.ismh.run;
    let g15 = study.gamma_1_5;
    let _ = writeln!(md, "## What the errata change\n");
    let _ = writeln!(
        md,
        "**E2 — the paper's Γ violates its own condition [11].** With W_m = 1 the bound is Γ > \
         1.02 (exact form: Γ > 1), yet simulation 1 uses Γ = 0.05 and simulation 2 Γ = 0.1. No \
         sliding mode exists: s drifts with the integral of the square wave (sup abs s = {} in \
         simulation 1) while the high-gain u0 rejects the matched disturbance instead. With Γ = \
         1.5 the same controller slides: sup abs s = {} (of order h(Γ + W_m)/J = {}), and RMS x1 \
         = {} against {} with the paper's gain. This is why the claim 'iSMH closer to the ideal \
         sliding mode' fails here: Cao–Xu's ρ = 6 satisfies its condition and slides.\n\n![E2]({})\n",
        fmt4(metric(sim1, "sup_abs_s")),
        fmt4(metric(g15, "sup_abs_s")),
        fmt4(1e-5 * 2.5 / 0.02),
        fmt4(metric(g15, "rms_x1")),
        fmt4(metric(sim1, "rms_x1")),
        figures.e2,
    );
    let _ = writeln!(
        md,
        "**E1 — the printed switching law diverges.** [10] u1 = −Γ sgn(s) with DB = −1/J < 0 \
         pushes s away from 0: with Γ = 1.5, sup abs s = {} (printed law) against {} (corrected \
         law −Γ sgn((DB)ᵀ s)).\n\n![E1]({})\n",
        fmt4(metric(study.literal_law, "sup_abs_s")),
        fmt4(metric(g15, "sup_abs_s")),
        figures.e1,
    );
}

/// Erratum E8 (the H∞ term cannot attenuate w_u here): the simulated γ̂ with the term on
/// and off and, from the certificates of both gain sets, the true norms that make it
/// exact.
pub(super) fn write_e8(
    md: &mut String,
    study: &Study<'_>,
    certificates: &[(&str, ScenarioCertificate)],
) {
    let e8_numbers = |i: usize| {
        certificates
            .get(i)
            .and_then(|(_, c)| c.hinf.as_ref())
            .map(|h| (h.e8.exact, h.e8.nominal, h.e8.empirical_peak))
    };
    let mut e8 = format!(
        "**E8 — the H∞ term cannot attenuate w_u in this example.** The rotor errors are not \
         driven by w_u and u0 uses only them, so with ideal sliding the gain from w_u to z = \
         (u0, ρx) is set by k_pc, k_dc alone. Empirically (simulation 1 gains, w_m = 0, q_d = 0, \
         ρ = 1, from rest, nominal derivative model, w_u = sin t): γ̂ = {} with the H∞ term and {} \
         without it.",
        fmt4(metric(study.e8_on, "l2_gain")),
        fmt4(metric(study.e8_off, "l2_gain")),
    );
    if let (Some((ex1, no1, emp1)), Some((ex2, no2, _))) = (e8_numbers(0), e8_numbers(1)) {
        let _ = write!(
            e8,
            " The true H∞ norm of the closed loop on the sliding manifold (next section) \
             makes this exact: with exact derivatives it is {} with u0 and {} without for \
             set 1 ({} and {} for set 2) — identical, as the closed form predicts. With the \
             nominal derivatives the realisable controller uses, w_u also enters the x3 \
             equation and u0 does change the gain, a little and not always for the better: \
             {} with u0 against {} without (set 1), {} against {} (set 2).",
            sig7(ex1[0]),
            sig7(ex1[1]),
            sig7(ex2[0]),
            sig7(ex2[1]),
            sig7(no1[0]),
            sig7(no1[1]),
            sig7(no2[0]),
            sig7(no2[1]),
        );
        if let Some([a, b]) = emp1 {
            let _ = write!(
                e8,
                " Simulated with a sine at the peak frequency, the steady-state γ̂ is {} with \
                 u0 and {} without (set 1), matching those norms.",
                sig7(a),
                sig7(b)
            );
        }
    }
    let _ = writeln!(
        md,
        "{e8} What u0 does is stiffen the rotor loop, which rejects the matched square \
         wave when Γ is below W_m (Figure 7).\n"
    );
}

/// The certificate section of both gain sets ([`markdown_section`]); without the
/// simulations (`--horizon`), a note that the empirical γ̂ is missing.
pub(super) fn write_certificates(
    md: &mut String,
    certificates: &[(&str, ScenarioCertificate)],
    simulated: bool,
) {
    let refs: Vec<(&str, &ScenarioCertificate)> =
        certificates.iter().map(|(l, c)| (*l, c)).collect();
    let _ = writeln!(md, "{}", markdown_section(&refs));
    if !simulated {
        let _ = writeln!(md, "(Empirical γ̂ not simulated: `--horizon` was given.)\n");
    }
}

//! The sections of `report.md`, in the order they appear.

use std::fmt::Write as _;

use serde_json::{Map, Value};

use ismh_output::files::metrics_table_maps;
use ismh_scenario::dynrun::DynRun;

use super::figures::Figures;
use super::numbers::{fmt4, metric, sig7, window};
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
         limit reported, not enforced, as in the paper's scenarios (the claims are also checked \
         with it enforced, with and without anti-windup). Integration: classical RK4 at h = 10⁻⁵ s with the \
         controller evaluated continuously; θ̇_d, θ̈_d from the nominal model (w_u := 0, erratum \
         E4); switching law −Γ sgn((DB)ᵀ s) (erratum E1). Horizons: {} s (Figures 3–6), {} s \
         (Figure 7). All figures of merit are accumulated at every integration step; the figures \
         draw the 1 ms output grid, which does not resolve the switching at the step (its \
         size is the RMS of v above 100 Hz quoted in the voltage panels).\n",
        fmt4(end(&study.sim1.ismh.run)),
        fmt4(end(study.fig7))
    );
}

/// Figures 3–6, one section each, with the control split and the disturbances of each
/// simulation after its Figure 4 or 6.
pub(super) fn write_figures_3_to_6(md: &mut String, figures: &Figures) {
    for (title, path) in [
        ("Figure 3 — simulation 1, tracking errors", &figures.fig3),
        (
            "Figure 4 — simulation 1, sliding variables and voltage",
            &figures.fig4,
        ),
        (
            "Simulation 1 — the control split u0, u1, τ and the disturbances",
            &figures.inputs1,
        ),
        ("Figure 5 — simulation 2, tracking errors", &figures.fig5),
        (
            "Figure 6 — simulation 2, sliding variables and voltage",
            &figures.fig6,
        ),
        (
            "Simulation 2 — the control split u0, u1, τ and the disturbances",
            &figures.inputs2,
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
    write_figure7_verdict(md, study);
}

/// The verdict on Figure 7 with erratum E8's explanation: before the switch x3 carries
/// the flat offset −w_m/k_pf of the matched square wave, not a vibration, and the H∞
/// term's stiff rotor loop is what removes it.
fn write_figure7_verdict(md: &mut String, study: &Study<'_>) {
    let split = study.figure7_split();
    let [_, (_, a, b)] = study.figure7_windows();
    let (on, off) = (
        window(study.fig7, "x3", a, b),
        window(study.fig7_never, "x3", a, b),
    );
    // Past the initial transient and before the switch, w_m = +1 (t < π).
    let before = window(study.fig7, "x3", 1.0_f64.min(split / 2.0), split);
    // Just before w_m flips at t = π, after the switch.
    let pi = std::f64::consts::PI;
    let after_on = window(study.fig7, "x3", (pi - 0.05).max(split), pi.max(split));
    let p = ismh_controllers::IsmhFjrParams::<f64>::paper_sim1();
    let stiff = p.k_pf + p.beta6 / (2.0 * p.model.j);
    let ratio = on.rms / off.rms;
    let holds = ratio < 1.0 / super::claims::BAND;
    let _ = writeln!(
        md,
        "| claim | criterion | numbers | verdict |\n|---|---|---|---|\n\
         | Switching the H∞ term on reduces the joint vibration (Figure 7) | RMS x3 after \
         {split} s, H∞ on / never on < 0.8 | RMS x3 {} vs {} (ratio {}); TV(x3)/s {} vs {} | \
         **{}** — but what it removes is an offset, not a vibration (erratum E8). Before \
         the switch x3 is flat: mean {} rad over {}–{} s against −w_m/k_pf = {} rad, \
         with TV(x3) {} rad/s; the matched square wave, which Γ = 0.05 < W_m cannot reject \
         (E2), pushes the rotor by w_m/k_pf. u0 = (β6 x3 + β4 x4)/(2J) stiffens the rotor \
         loop from k_pf = {} to k_pf + β6/(2J) = {}, which shrinks the offset to \
         −w_m/{} = {} rad (measured: {} rad, still settling, just before w_m flips at π). \
         The H∞ term cannot attenuate w_u here (E8). |\n",
        fmt4(on.rms),
        fmt4(off.rms),
        fmt4(ratio),
        fmt4(on.tv_per_s),
        fmt4(off.tv_per_s),
        if holds { "holds" } else { "does not hold" },
        fmt4(before.mean),
        1.0_f64.min(split / 2.0),
        split,
        fmt4(-1.0 / p.k_pf),
        fmt4(before.tv_per_s),
        p.k_pf,
        stiff,
        stiff,
        fmt4(-1.0 / stiff),
        fmt4(after_on.mean),
    );
}

/// What the anti-windup integral changes under the 10 V limit: the sliding variables
/// and the figures the claims use, in the three settings.
pub(super) fn write_limit_effect(md: &mut String, study: &Study<'_>) {
    let _ = writeln!(
        md,
        "## With the 10 V limit enforced: windup and anti-windup\n\n\
         Enforcing the limit (`actuator.saturate = true`) clips the voltage, so the applied \
         input differs from u0 + u1 and the surface integral of [9] takes the clipped part \
         δ into s (docs/method.md §2, (2.6)): s then measures the saturation, not the \
         disturbance, and winds up. The anti-windup integral (2.7) \
         (`controller.anti_windup = \"applied_input\"`) integrates the applied input less u1 \
         instead, so s again obeys ṡ = DB(u1 + w_m) + DB⊥w_u. Columns: limit reported / \
         enforced with [9] / enforced with (2.7).\n\n\
         | run | sup abs s | RMS x1 [rad] | max abs x1 [rad] | ∫v² dt [V²s] | time over 10 V [s] |\n\
         |---|---|---|---|---|---|"
    );
    let [base, windup, aw] = &study.settings;
    for k in 0..2 {
        for (name, ismh) in [("iSMH", true), ("Cao–Xu", false)] {
            let cell = |key: &str| {
                [base, windup, aw]
                    .map(|s| {
                        let c = &s.sims[k];
                        let run = if ismh { &c.ismh.run } else { &c.cao_xu.run };
                        fmt4(metric(run, key))
                    })
                    .join(" / ")
            };
            let _ = writeln!(
                md,
                "| sim {} {name} | {} | {} | {} | {} | {} |",
                k + 1,
                cell("sup_abs_s"),
                cell("rms_x1"),
                cell("max_abs_x1"),
                cell("energy_v2"),
                cell("time_over_10v"),
            );
        }
    }
    let _ = writeln!(md);
}

/// The step study: the step-independent chattering measure (9.5) and the
/// step-dependent total variation (9.3) of each paper run at three steps.
pub(super) fn write_step_study(md: &mut String, study: &Study<'_>) {
    let steps = super::runs::STEP_STUDY;
    let _ = writeln!(
        md,
        "## Chattering and the integration step\n\n\
         The total variation of v per second (9.3), the chattering index the paper's claim is \
         usually read with, counts every switch, and a sliding mode switches at the step: it \
         grows like 1/h and measures the integrator. The RMS of v above 100 Hz (9.5), a causal \
         filter run at every step, measures the size of the switching instead. Each paper run \
         for {} s (the first second left out of the t ≥ 1 s figures) at h = {:e}, {:e} and {:e} s \
         (RK4); the spread is max/min − 1 over the three steps.\n\n\
         | run | RMS v above 100 Hz, t ≥ 1 s [V] | spread | TV(v)/s, step-dependent [V/s] | spread |\n\
         |---|---|---:|---|---:|",
        study.steps.first().map_or(f64::NAN, |s| s.runs[0].metrics.duration),
        steps[0].1,
        steps[1].1,
        steps[2].1,
    );
    let spread = |v: &[f64]| {
        let (lo, hi) = v.iter().fold((f64::INFINITY, 0.0_f64), |(lo, hi), x| {
            (lo.min(*x), hi.max(*x))
        });
        hi / lo - 1.0
    };
    let mut worst = 0.0_f64;
    for s in &study.steps {
        let chatter = s.runs.map(|r| metric(r, "chatter_rms_voltage_after_1s"));
        let tv = s.runs.map(|r| metric(r, "tv_voltage_per_s"));
        worst = worst.max(spread(&chatter));
        let join = |v: [f64; 3]| v.map(fmt4).join(" / ");
        let _ = writeln!(
            md,
            "| {} | {} | {} % | {} | {} % |",
            s.key,
            join(chatter),
            format_args!("{:.1}", 100.0 * spread(&chatter)),
            join(tv),
            format_args!("{:.0}", 100.0 * spread(&tv)),
        );
    }
    let _ = writeln!(
        md,
        "\nThe RMS above 100 Hz changes by at most {:.1} % across a hundredfold change of the \
         step; metrics.json keeps the total variation, listed under `step_dependent`.\n",
        100.0 * worst
    );
}

/// The ideal sliding motion: each run as a Filippov system (docs/method.md §17) next to
/// the shipped RK4 run, and the verdict on "iSMH closer to the ideal sliding mode" measured
/// on it.
pub(super) fn write_ideal_sliding(md: &mut String, study: &Study<'_>) {
    let _ = writeln!(
        md,
        "## The ideal sliding motion\n\n\
         A switching law integrated at a fixed step chatters around its surface with \
         amplitude O(h); the sliding motion the theory speaks of is Filippov's. Each run below \
         is integrated again as a Filippov system (Dopri5, rtol 10⁻⁶, atol 10⁻⁹; crossings \
         located, the sliding motion integrated with the equivalent control, docs/method.md \
         §17), next to the shipped RK4 run at h = 10⁻⁵ s. Sliding fraction: the part of the \
         run on the surface; reaching time: the first time on it (— when never); distance: \
         the largest difference of the plant states on the 1 ms grid.\n\n\
         | run | sliding fraction | reaching time [s] | crossings | sup abs s, Filippov | \
         sup abs s, RK4 | distance RK4 − Filippov | evaluations, Filippov (integrator + \
         equivalent control) |\n\
         |---|---:|---:|---:|---:|---:|---:|---|"
    );
    let states = ["q", "q_dot", "theta", "theta_dot"];
    let distance = |a: &DynRun, b: &DynRun| {
        states.iter().fold(f64::NAN, |worst, name| {
            match (a.column(name), b.column(name)) {
                (Some(x), Some(y)) if x.len() == y.len() => x
                    .iter()
                    .zip(&y)
                    .fold(worst, |w, (p, q)| w.max((p - q).abs())),
                _ => worst,
            }
        })
    };
    let fraction = |key: &str| {
        study
            .filippov
            .iter()
            .find(|f| f.key == key)
            .map_or(f64::NAN, |f| metric(f.ideal, "sliding_fraction"))
    };
    for f in &study.filippov {
        let reach = metric(f.ideal, "reaching_time");
        let _ = writeln!(
            md,
            "| {} | {} | {} | {} | {} | {} | {} | {} + {} |",
            f.key,
            fmt4(metric(f.ideal, "sliding_fraction")),
            if reach.is_nan() {
                "—".to_string()
            } else {
                fmt4(reach)
            },
            metric(f.ideal, "switchings"),
            fmt4(metric(f.ideal, "sup_abs_s")),
            fmt4(metric(f.brute, "sup_abs_s")),
            fmt4(distance(f.brute, f.ideal)),
            metric(f.ideal, "rhs_evals"),
            metric(f.ideal, "extra_evaluations"),
        );
    }
    let (i1, c1, i2, c2, g) = (
        fraction("sim1_ismh"),
        fraction("sim1_cao_xu"),
        fraction("sim2_ismh"),
        fraction("sim2_cao_xu"),
        fraction("sim1_ismh_gamma_1_5"),
    );
    let holds = i1 >= c1 && i2 >= c2;
    let _ = writeln!(
        md,
        "\n**\"iSMH closer to the ideal sliding mode\", measured on the ideal motion: {}.** \
         With the paper's gains iSMH's ideal motion is on its surface for a fraction {} \
         (simulation 1) and {} (simulation 2) of the run, Cao–Xu's for {} and {}: iSMH's Γ is \
         below W_m (erratum E2), so its equivalent control leaves [−Γ, Γ] at once and no \
         sliding mode exists, while Cao–Xu's ρ = 6 keeps it inside. Neither controller has a \
         reaching phase where it slides: both surfaces are integral-type ([9], [62]) with \
         s(t0) = σ(t0) = 0. With Γ = 1.5 above its bound iSMH slides for a fraction {} from \
         t = 0, as ISM promises. The RK4 runs converge to these solutions at order 1 in h \
         (BENCHMARKS.md).\n",
        if holds { "holds" } else { "does not hold" },
        fmt4(i1),
        fmt4(i2),
        fmt4(c1),
        fmt4(c2),
        fmt4(g),
    );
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
    let _ = writeln!(
        md,
        "tv_voltage_per_s (9.3) is **step-dependent**: for a sliding mode that switches at the \
         step it grows like 1/h (section \"Chattering and the integration step\"); \
         chatter_rms_voltage is the RMS of v above 100 Hz (9.5), which is not. Keys ending in \
         _after_1s cover t ≥ 1 s.\n"
    );
    let _ = writeln!(md, "## Gain conditions (W_m = 1, W_u = 1)\n");
    for c in study.simulations() {
        for r in [c.ismh, c.cao_xu] {
            for condition in &r.loaded.report.conditions {
                let _ = writeln!(md, "* {}: {condition}", r.key);
            }
        }
    }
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

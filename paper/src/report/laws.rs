//! The switching laws of the ISM + H∞ controller compared on the paper's plant
//! (docs/method.md §2, §15.4, §19): the runs of the section "Switching laws compared" and
//! the section itself, every verdict computed from the runs.
//!
//! All runs are variants of `scenarios/sim1_ismh_smooth_matched.toml` (simulation 1,
//! gains \[67\], q_d = sin 3t, w_u = sin t, w_m = sin t, sign law with Γ = 1.5) that
//! replace the switching law, the controller mode and the integration step. The
//! comparison adds ten runs of [`LAWS_HORIZON`] s at h = 10⁻⁵ and 2.5·10⁻⁶ s and two
//! short runs at 1 kHz (about 1.5·10⁶ + 6·10⁶ RK4 steps in all, a few seconds in
//! release).

use std::fmt::Write as _;

use toml::Value::Float;

use ismh_scenario::dynrun::DynRun;
use ismh_scenario::scenario::LoadedScenario;
use ismh_scenario::Result;

use super::claims::BAND;
use super::numbers::{fmt4, window};
use super::runs::Study;
use super::scenarios::variant;
use crate::variant::{string, table};

/// The embedded scenario every law is a variant of.
pub const LAWS_FILE: &str = "sim1_ismh_smooth_matched.toml";

/// The switching gain Γ of [`LAWS_FILE`] (`controller.switching_gain`), which every law
/// but super-twisting uses.
pub const SWITCHING_GAIN: f64 = 1.5;

/// Width φ of the tanh boundary layer φ(ξ) = tanh(ξ/φ) on ξ = (DB)ᵀ s (DB = −50 on the
/// paper's FJR): the layer's loop ṡ ≈ −(DB)²Γ/φ · s has its pole at 7.5·10⁴ rad/s, far
/// above the closed loop and inside RK4's stability interval at h = 10⁻⁵ s
/// (h·7.5·10⁴ = 0.75 < 2.78), and holds |ξ| ≤ φ artanh(W/Γ).
pub const TANH_WIDTH: f64 = 0.05;

/// The super-twisting gains (k₁, k₂) of `scenarios/sim1_ismh_super_twisting.toml`:
/// k₁ ≈ 2√L, k₂ = 1.5L for L = 50, inside the Lyapunov condition (19.3).
pub const SUPER_TWISTING_GAINS: (f64, f64) = (14.2, 75.0);

/// The sampling period of the sampled laws (s): 10 kHz, the rate at which the paper's
/// FJR loop is run sampled (at 1 kHz it diverges with either law).
pub const SAMPLE_PERIOD: f64 = 1e-4;

/// The slow sampling period (s) at which the report checks that the paper's loop is
/// unstable: 1 kHz.
pub const SLOW_SAMPLE_PERIOD: f64 = 1e-3;

/// The two integration steps of the comparison (key suffix, RK4 step h): the scenarios'
/// 10⁻⁵ s and four times finer. For the sampled laws h is the step inside a sample.
pub const LAW_STEPS: [(&str, f64); 2] = [("coarse", 1e-5), ("fine", 2.5e-6)];

/// Horizon of the comparison's runs (s): the transient and two seconds past it, as the
/// step study.
pub const LAWS_HORIZON: f64 = 3.0;

/// Horizon of the 1 kHz runs (s): the loop diverges within a few hundredths of a second.
pub const SLOW_HORIZON: f64 = 0.5;

/// Where the settled figures start (s): [`ismh::SETTLE_AFTER`] after t0 = 0.
const SETTLED: f64 = ismh::SETTLE_AFTER;

/// The largest change (%) of the chattering measure (9.5) between the two steps that
/// the report calls step-independent.
const STEP_INDEPENDENT_PERCENT: f64 = 5.0;

/// A switching law of the comparison.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Law {
    /// The explicit sign law −Γ sgn((DB)ᵀ s), controller evaluated continuously.
    Sign,
    /// The tanh boundary layer −Γ tanh((DB)ᵀ s/φ), φ = [`TANH_WIDTH`].
    Tanh,
    /// Super-twisting (19.5) with [`SUPER_TWISTING_GAINS`].
    SuperTwisting,
    /// The explicit sign law sampled with zero-order hold.
    SampledSign,
    /// The implicit sign law (15.4) sampled with zero-order hold.
    ImplicitSign,
}

impl Law {
    /// Every law, in the order of the report's table.
    pub const ALL: [Law; 5] = [
        Law::Sign,
        Law::Tanh,
        Law::SuperTwisting,
        Law::SampledSign,
        Law::ImplicitSign,
    ];

    /// Short key, used in run keys.
    pub fn key(self) -> &'static str {
        match self {
            Law::Sign => "sign",
            Law::Tanh => "tanh",
            Law::SuperTwisting => "super_twisting",
            Law::SampledSign => "sampled_sign",
            Law::ImplicitSign => "implicit_sign",
        }
    }

    /// The law as the report's table names it, with its parameters.
    pub fn label(self) -> String {
        let (k1, k2) = SUPER_TWISTING_GAINS;
        let khz = khz(SAMPLE_PERIOD);
        match self {
            Law::Sign => format!("sign, Γ = {SWITCHING_GAIN}"),
            Law::Tanh => format!("tanh layer, Γ = {SWITCHING_GAIN}, φ = {TANH_WIDTH}"),
            Law::SuperTwisting => format!("super-twisting, k₁ = {k1}, k₂ = {k2}"),
            Law::SampledSign => format!("sign sampled at {khz} kHz, Γ = {SWITCHING_GAIN}"),
            Law::ImplicitSign => {
                format!("implicit sign (15.4) at {khz} kHz, Γ = {SWITCHING_GAIN}")
            }
        }
    }

    /// Whether the controller is sampled (zero-order hold) rather than continuous.
    pub fn sampled(self) -> bool {
        matches!(self, Law::SampledSign | Law::ImplicitSign)
    }

    /// The keys of [`LAWS_FILE`] this law replaces, with the RK4 step `step` and, for a
    /// sampled law, the sampling period `period` (ignored by the continuous laws).
    pub fn overrides(self, step: f64, period: f64) -> Vec<(&'static str, toml::Value)> {
        let switching = |entries: &[(&str, toml::Value)]| ("controller.switching", table(entries));
        let (k1, k2) = SUPER_TWISTING_GAINS;
        let mut o = vec![("integrator.step", Float(step))];
        match self {
            Law::Sign => {}
            Law::Tanh => o.push(switching(&[
                ("type", string("tanh")),
                ("width", Float(TANH_WIDTH)),
            ])),
            Law::SuperTwisting => o.push(switching(&[
                ("type", string("super_twisting")),
                ("k1", Float(k1)),
                ("k2", Float(k2)),
            ])),
            Law::SampledSign => {}
            Law::ImplicitSign => o.push(switching(&[
                ("type", string("implicit_sign")),
                ("period", Float(period)),
            ])),
        }
        if self.sampled() {
            o.push((
                "simulation.mode",
                table(&[("type", string("sampled")), ("period", Float(period))]),
            ));
        }
        o
    }
}

/// The scenario of `law` at the RK4 step `step` (and sampling period `period` for a
/// sampled law) ending at `horizon`, with output every `output_interval` s when given
/// (the file's 1 ms otherwise), named `key`, checked.
///
/// # Errors
/// A variant that does not check.
pub fn law_scenario(
    key: &str,
    law: Law,
    step: f64,
    period: f64,
    horizon: f64,
    output_interval: Option<f64>,
) -> Result<LoadedScenario> {
    let mut overrides = law.overrides(step, period);
    if let Some(dt) = output_interval {
        overrides.push(("simulation.output_interval", Float(dt)));
    }
    variant(key, LAWS_FILE, &overrides, Some(horizon))
}

/// sup |s| over the recorded samples with t ≥ `from` (NaN when there are fewer than two):
/// on the output grid, so a grid coarser than the step sees the switching band only at
/// the sampled instants.
pub fn sup_abs_s_from(run: &DynRun, from: f64) -> f64 {
    window(run, "s", from, f64::INFINITY).max_abs
}

/// A sampling period (s) as a rate in kHz, rounded to 10⁻³ kHz.
fn khz(period: f64) -> String {
    format!("{}", (1.0 / period).round() / 1000.0)
}

/// One law of the comparison at both steps of [`LAW_STEPS`].
pub(super) struct LawRuns<'a> {
    /// The law.
    pub(super) law: Law,
    /// The runs, in the order of [`LAW_STEPS`].
    pub(super) runs: [&'a DynRun; 2],
}

/// One run of the comparison.
pub(super) struct LawSpec {
    /// The run's key.
    pub(super) key: String,
    /// The law.
    pub(super) law: Law,
    /// The RK4 step (s).
    pub(super) step: f64,
    /// The sampling period of a sampled law (s).
    pub(super) period: f64,
    /// The end time (s).
    pub(super) end: f64,
    /// Whether the run may stop before its end (the 1 kHz runs, which diverge).
    pub(super) may_stop: bool,
}

/// The runs of the comparison: every law at both steps of [`LAW_STEPS`], then the two
/// sampled laws at 1 kHz.
pub(super) fn law_specs() -> Vec<LawSpec> {
    let mut specs = Vec::new();
    for law in Law::ALL {
        for (suffix, step) in LAW_STEPS {
            specs.push(LawSpec {
                key: run_key(law, suffix),
                law,
                step,
                period: SAMPLE_PERIOD,
                end: LAWS_HORIZON,
                may_stop: false,
            });
        }
    }
    for law in [Law::SampledSign, Law::ImplicitSign] {
        specs.push(LawSpec {
            key: run_key(law, "1khz"),
            law,
            step: LAW_STEPS[0].1,
            period: SLOW_SAMPLE_PERIOD,
            end: SLOW_HORIZON,
            may_stop: true,
        });
    }
    specs
}

/// The key of a run of the comparison.
pub(super) fn run_key(law: Law, suffix: &str) -> String {
    format!("law_{}_{suffix}", law.key())
}

/// The figures of one run in the table.
#[derive(Clone, Copy)]
struct Figures {
    rms_x1: f64,
    sup_s: f64,
    energy: f64,
    chatter: f64,
    tv: f64,
}

impl Figures {
    fn of(run: &DynRun) -> Self {
        let m = &run.metrics;
        Figures {
            rms_x1: m.errors.first().map_or(f64::NAN, |e| e.rms),
            sup_s: sup_abs_s_from(run, SETTLED),
            energy: m.command_energy,
            chatter: m.command_chatter_rms_settled.unwrap_or(f64::NAN),
            tv: m.command_variation_per_s,
        }
    }
}

/// `a/b` as "N× smaller" or "N× larger" (a factor ≥ 1 either way, three significant
/// digits).
fn factor(a: f64, b: f64) -> String {
    let r = a / b;
    if !r.is_finite() {
        "not measured".into()
    } else if r <= 1.0 {
        format!("{}× smaller", sig3(1.0 / r))
    } else {
        format!("{}× larger", sig3(r))
    }
}

/// A positive ratio to three significant digits (whole numbers from 100 on, exponent
/// form from 10⁴ on).
fn sig3(r: f64) -> String {
    if r >= 1e4 {
        format!("{r:.2e}")
    } else {
        let decimals = (2.0 - r.log10().floor()).max(0.0) as usize;
        format!("{r:.decimals$}")
    }
}

/// |a/b − 1| as a percentage to one decimal.
fn change(a: f64, b: f64) -> f64 {
    100.0 * (a / b - 1.0).abs()
}

/// The section "Switching laws compared": the table of the five laws at both steps and
/// the verdicts read from it.
pub(super) fn write_laws(md: &mut String, study: &Study<'_>) {
    let [(_, h1), (_, h2)] = LAW_STEPS;
    let horizon = study
        .laws
        .first()
        .map_or(f64::NAN, |l| l.runs[0].metrics.duration);
    let _ = writeln!(
        md,
        "## Switching laws compared\n\n\
         The paper's plant and the gains [67] of simulation 1 (q_d = sin 3t, w_u = sin t), with \
         the smooth matched disturbance w_m = sin t: W_m = 1, the amplitude of the paper's \
         square wave, which super-twisting's theory does not cover (it needs a bounded ẇ_m, \
         §19). Variants of `scenarios/{LAWS_FILE}`, {} s each; the continuous laws by RK4 at \
         h = {h1:e} and {h2:e} s, the sampled laws with the controller held over {} s \
         ({} kHz) and RK4 at the same two steps inside a sample. The tanh layer's width φ = \
         {TANH_WIDTH} acts on ξ = (DB)ᵀ s. sup abs s is read on the 1 ms output grid for \
         t ≥ {SETTLED} s; the chattering measure is the RMS of v above 100 Hz (9.5) for \
         t ≥ {SETTLED} s, TV(v)/s the total variation per second (9.3); `a / b` gives the \
         figure at h = {h1:e} / {h2:e} s, the other columns are at h = {h1:e} s.\n",
        fmt4(horizon),
        SAMPLE_PERIOD,
        khz(SAMPLE_PERIOD),
    );
    let _ = writeln!(
        md,
        "| law | RMS x1 [rad] | sup abs s, t ≥ 1 s [rad/s] | ∫v² dt [V²s] | RMS v above \
         100 Hz, t ≥ 1 s [V] | TV(v)/s [V/s] |\n|---|---:|---:|---:|---|---|"
    );
    for l in &study.laws {
        let [a, b] = l.runs.map(Figures::of);
        let _ = writeln!(
            md,
            "| {} | {} | {} | {} | {} / {} | {} / {} |",
            l.law.label(),
            fmt4(a.rms_x1),
            fmt4(a.sup_s),
            fmt4(a.energy),
            fmt4(a.chatter),
            fmt4(b.chatter),
            fmt4(a.tv),
            fmt4(b.tv),
        );
    }
    let _ = writeln!(md);
    write_law_verdicts(md, study);
    write_step_verdicts(md, study);
    write_slow_sampling(md, study);
}

/// The figures of `law` at the first step, when it was run.
fn figures(study: &Study<'_>, law: Law) -> Option<[Figures; 2]> {
    study
        .laws
        .iter()
        .find(|l| l.law == law)
        .map(|l| l.runs.map(Figures::of))
}

/// What the smoother laws change against their sign-law counterpart: chattering, sup abs
/// s and the tracking error.
fn write_law_verdicts(md: &mut String, study: &Study<'_>) {
    let pairs = [
        (Law::Tanh, Law::Sign),
        (Law::SuperTwisting, Law::Sign),
        (Law::ImplicitSign, Law::SampledSign),
    ];
    let mut lines = Vec::new();
    for (smooth, sign) in pairs {
        let (Some([a, _]), Some([b, _])) = (figures(study, smooth), figures(study, sign)) else {
            continue;
        };
        let ratio = a.chatter / b.chatter;
        let verdict = if !ratio.is_finite() {
            "not measured (the run is shorter than 1 s)"
        } else if ratio < 0.1 {
            "**holds**"
        } else {
            "**does not hold**"
        };
        lines.push(format!(
            "* {} against {}: \"removes the chattering\" (RMS of v above 100 Hz, t ≥ 1 s, at \
             least 10× smaller): {verdict} — {} ({} V against {} V). sup abs s: {} ({} \
             against {} rad/s). RMS x1: {} against {} rad, {}.",
            smooth.label(),
            sign.label(),
            factor(a.chatter, b.chatter),
            fmt4(a.chatter),
            fmt4(b.chatter),
            factor(a.sup_s, b.sup_s),
            fmt4(a.sup_s),
            fmt4(b.sup_s),
            fmt4(a.rms_x1),
            fmt4(b.rms_x1),
            similar(a.rms_x1, b.rms_x1),
        ));
    }
    if let (Some([st, _]), Some([tanh, _])) = (
        figures(study, Law::SuperTwisting),
        figures(study, Law::Tanh),
    ) {
        lines.push(format!(
            "* super-twisting against the tanh layer, the two continuous commands: \
             sup abs s {}, chattering {}, ∫v² dt {}.",
            factor(st.sup_s, tanh.sup_s),
            factor(st.chatter, tanh.chatter),
            factor(st.energy, tanh.energy),
        ));
    }
    let _ = writeln!(md, "{}\n", lines.join("\n"));
}

/// "similar" when the ratio lies in [1/BAND, BAND], "not similar" otherwise.
fn similar(a: f64, b: f64) -> &'static str {
    let r = a / b;
    if !r.is_finite() {
        "not measured"
    } else if (1.0 / BAND..=BAND).contains(&r) {
        "similar (ratio within [0.8, 1.25])"
    } else {
        "**not similar** (ratio outside [0.8, 1.25])"
    }
}

/// Which figure depends on the step: the chattering measure (9.5) against TV(v)/s (9.3),
/// per law, between the two steps.
fn write_step_verdicts(md: &mut String, study: &Study<'_>) {
    let [(_, h1), (_, h2)] = LAW_STEPS;
    let refinement = h1 / h2;
    let mut worst: Option<(f64, Law)> = None;
    let mut dependent = Vec::new();
    let mut independent = Vec::new();
    // Only the continuous sign law switches at the integration step.
    let mut as_expected = true;
    for l in &study.laws {
        let [a, b] = l.runs.map(Figures::of);
        let c = change(b.chatter, a.chatter);
        if c.is_finite() && worst.is_none_or(|(w, _)| c > w) {
            worst = Some((c, l.law));
        }
        let tv_ratio = b.tv / a.tv;
        let text = format!("{} (×{})", l.law.key(), sig3(tv_ratio));
        let follows_h = !(1.0 / BAND..=BAND).contains(&tv_ratio);
        as_expected &= follows_h == (l.law == Law::Sign);
        if follows_h {
            dependent.push(text);
        } else {
            independent.push(text);
        }
    }
    let Some((worst, worst_law)) = worst else {
        let _ = writeln!(
            md,
            "The chattering measure is not measured (the runs end before 1 s).\n"
        );
        return;
    };
    let measure = if worst <= STEP_INDEPENDENT_PERCENT {
        format!(
            "**step-independent**: it changes by at most {worst:.1} % ({}) when h shrinks \
             {}×",
            worst_law.label(),
            sig3(refinement)
        )
    } else {
        format!(
            "**not step-independent here**: it changes by {worst:.1} % ({}) when h shrinks \
             {}×, more than the {STEP_INDEPENDENT_PERCENT} % allowed for a consistent \
             discretisation",
            worst_law.label(),
            sig3(refinement)
        )
    };
    let sign_tv = figures(study, Law::Sign).map(|[a, b]| b.tv / a.tv);
    let tv = match sign_tv {
        Some(r) if (r / refinement - 1.0).abs() <= BAND - 1.0 => format!(
            "TV(v)/s of the continuous sign law grows ×{} when h shrinks ×{}, as the 1/h of a \
             command that switches at the step predicts",
            sig3(r),
            sig3(refinement)
        ),
        Some(r) => format!(
            "TV(v)/s of the continuous sign law changes ×{} when h shrinks ×{}, **not** the \
             1/h expected of a command that switches at the step",
            sig3(r),
            sig3(refinement)
        ),
        None => "the continuous sign law was not run".into(),
    };
    let list = |v: &[String]| {
        if v.is_empty() {
            "none".to_string()
        } else {
            v.join(", ")
        }
    };
    let why = if as_expected {
        "as expected: only the continuous sign law switches at the step; the other commands \
         are continuous (tanh, super-twisting, the implicit law) or held over a sample (the \
         sampled laws switch at the sampling rate, not the integrator's)"
    } else {
        "**not as expected**: only the continuous sign law switches at the step, so only its \
         TV(v)/s should follow h"
    };
    let _ = writeln!(
        md,
        "Across the two steps the chattering measure (9.5) is {measure}; {tv}. TV(v)/s \
         changes by more than the band [0.8, 1.25] for: {}; within it for: {} — {why}.\n",
        list(&dependent),
        list(&independent),
    );
}

/// The 1 kHz runs: where the paper's loop stops, for both sampled laws.
fn write_slow_sampling(md: &mut String, study: &Study<'_>) {
    let mut parts = Vec::new();
    let mut all_fail = true;
    for (law, run) in &study.slow_sampling {
        let end = run.metrics.duration;
        match &run.failure {
            Some(_) => parts.push(format!(
                "with the {} law it diverges (the run stops at t = {} s)",
                law.key(),
                fmt4(end)
            )),
            None => {
                all_fail = false;
                parts.push(format!(
                    "with the {} law it stays bounded to t = {} s (sup abs s = {})",
                    law.key(),
                    fmt4(end),
                    fmt4(run.metrics.sup_abs_sliding)
                ));
            }
        }
    }
    if parts.is_empty() {
        return;
    }
    let (fast, slow) = (khz(SAMPLE_PERIOD), khz(SLOW_SAMPLE_PERIOD));
    let (lead, verdict) = if all_fail {
        (
            ", the paper's loop is unstable".to_string(),
            format!("so the sampled laws are compared at {fast} kHz, the paper plant's rate"),
        )
    } else {
        (
            String::new(),
            format!(
                "**contrary to the expectation that the paper's loop is unstable at {slow} kHz**"
            ),
        )
    };
    let _ = writeln!(
        md,
        "Sampled at {slow} kHz instead (same gains, RK4 at h = {:e} s){lead}: {}; \
         {verdict}.\n",
        LAW_STEPS[0].1,
        parts.join("; "),
    );
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_law_is_a_variant_that_checks() {
        for law in Law::ALL {
            for (_, step) in LAW_STEPS {
                let loaded = law_scenario(law.key(), law, step, SAMPLE_PERIOD, 0.1, None);
                assert!(loaded.is_ok(), "{law:?} at {step}: {:?}", loaded.err());
            }
        }
        // The implicit law's period must be the sampling period, which the check enforces.
        let mut o = Law::ImplicitSign.overrides(1e-5, SAMPLE_PERIOD);
        o.push(("simulation.mode.period", Float(2.0 * SAMPLE_PERIOD)));
        assert!(variant("bad", LAWS_FILE, &o, Some(0.1)).is_err());
    }

    #[test]
    fn the_labels_name_the_files_gain() {
        let (_, text) = crate::report::SCENARIOS
            .iter()
            .find(|(f, _)| *f == LAWS_FILE)
            .unwrap();
        let file: toml::Table = text.parse().unwrap();
        assert_eq!(
            file["controller"]["switching_gain"].as_float(),
            Some(SWITCHING_GAIN)
        );
        assert_eq!(
            file["controller"]["switching"]["type"].as_str(),
            Some("sign")
        );
        assert_eq!(Law::SampledSign.label(), "sign sampled at 10 kHz, Γ = 1.5");
    }

    #[test]
    fn factors_read_both_ways_to_three_digits() {
        assert_eq!(factor(1.0, 4.0), "4.00× smaller");
        assert_eq!(factor(25.0, 2.0), "12.5× larger");
        assert_eq!(factor(1.0, 5167.1), "5167× smaller");
        assert_eq!(factor(1.0, 2.0e5), "2.00e5× smaller");
        assert_eq!(factor(f64::NAN, 1.0), "not measured");
        assert_eq!(sig3(0.5), "0.500");
    }
}

//! The paper's claims with written criteria (docs/method.md §8): each is measured on the
//! whole run and after the transient (t ≥ 1 s), in each way of running the 10 V limit,
//! and judged by a ratio band, not by which number is smaller.

use std::fmt::Write as _;

use ismh::SETTLE_AFTER;
use ismh_scenario::dynrun::DynRun;

use super::numbers::{fmt4, metric, window};
use super::runs::{Comparison, LimitSetting, Study};

/// Two figures are *similar* when their ratio lies in [1/BAND, BAND] (within 25 %);
/// one is smaller than the other when the ratio is below 1/BAND.
pub(super) const BAND: f64 = 1.25;

/// The two windows every claim is measured on.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(super) enum Window {
    /// The whole run [0, T].
    Whole,
    /// t ≥ 1 s ([`SETTLE_AFTER`]), past the initial transient.
    Settled,
}

impl Window {
    const BOTH: [Window; 2] = [Window::Whole, Window::Settled];

    fn label(self) -> &'static str {
        match self {
            Window::Whole => "whole run",
            Window::Settled => "t ≥ 1 s",
        }
    }
}

/// How a figure of a run is accumulated, for the sentence on why the windows differ.
#[derive(Clone, Copy)]
enum Accumulation {
    /// A total over time, named (its share in the first second is said).
    Total(&'static str, fn(&DynRun, Window) -> f64),
    /// A peak (whether it falls in the first second is said).
    Peak,
}

/// A figure a claim is judged by.
struct Measure {
    /// What it is, with its unit.
    name: &'static str,
    /// Its value on a run in a window (NaN where it is not measured).
    value: fn(&DynRun, Window) -> f64,
    accumulation: Accumulation,
}

/// The settled window of the output grid: t ≥ 1 s to the end.
fn settled(run: &DynRun, column: &str) -> super::numbers::WindowStats {
    window(run, column, SETTLE_AFTER, f64::INFINITY)
}

/// A figure from `metrics.json`: `key` on the whole run, `key_after_1s` after it.
fn per_step(run: &DynRun, key: &str, w: Window) -> f64 {
    match w {
        Window::Whole => metric(run, key),
        Window::Settled => metric(run, &format!("{key}_after_1s")),
    }
}

fn rms_x1(r: &DynRun, w: Window) -> f64 {
    match w {
        Window::Whole => metric(r, "rms_x1"),
        Window::Settled => settled(r, "x1").rms,
    }
}
fn ise_x1(r: &DynRun, w: Window) -> f64 {
    match w {
        Window::Whole => metric(r, "ise_x1"),
        Window::Settled => {
            let s = settled(r, "x1");
            s.rms * s.rms * s.span
        }
    }
}
fn max_x1(r: &DynRun, w: Window) -> f64 {
    match w {
        Window::Whole => metric(r, "max_abs_x1"),
        Window::Settled => settled(r, "x1").max_abs,
    }
}
fn tv_x3(r: &DynRun, w: Window) -> f64 {
    match w {
        Window::Whole => window(r, "x3", 0.0, f64::INFINITY).tv_per_s,
        Window::Settled => settled(r, "x3").tv_per_s,
    }
}
fn tv_x3_total(r: &DynRun, w: Window) -> f64 {
    let s = match w {
        Window::Whole => window(r, "x3", 0.0, f64::INFINITY),
        Window::Settled => settled(r, "x3"),
    };
    s.tv_per_s * s.span
}
fn chatter(r: &DynRun, w: Window) -> f64 {
    per_step(r, "chatter_rms_voltage", w)
}
fn chatter_energy(r: &DynRun, w: Window) -> f64 {
    let span = match w {
        Window::Whole => r.metrics.duration,
        Window::Settled => r.metrics.duration - SETTLE_AFTER,
    };
    chatter(r, w).powi(2) * span
}
fn energy(r: &DynRun, w: Window) -> f64 {
    per_step(r, "energy_v2", w)
}
fn peak(r: &DynRun, w: Window) -> f64 {
    per_step(r, "peak_voltage", w)
}
fn sup_s(r: &DynRun, w: Window) -> f64 {
    match w {
        Window::Whole => metric(r, "sup_abs_s"),
        Window::Settled => f64::NAN,
    }
}

/// What a claim says of the ratio iSMH/Cao–Xu of its figures.
#[derive(Clone, Copy, PartialEq, Eq)]
enum Kind {
    /// The ratio lies in the band.
    Similar,
    /// The ratio lies below the band: iSMH's figure is the smaller.
    IsmhSmaller,
}

/// One of the paper's claims and its criterion.
struct Claim {
    claim: &'static str,
    criterion: &'static str,
    kind: Kind,
    measures: Vec<Measure>,
}

fn claims() -> Vec<Claim> {
    vec![
        Claim {
            claim: "Similar tracking errors",
            criterion: "RMS x1 and max abs x1: iSMH/Cao–Xu within [0.8, 1.25]",
            kind: Kind::Similar,
            measures: vec![
                Measure {
                    name: "RMS x1 [rad]",
                    value: rms_x1,
                    accumulation: Accumulation::Total("∫x1² dt", ise_x1),
                },
                Measure {
                    name: "max abs x1 [rad]",
                    value: max_x1,
                    accumulation: Accumulation::Peak,
                },
            ],
        },
        Claim {
            claim: "Cao–Xu more oscillatory: joint error",
            criterion: "total variation of x3 per second (1 ms grid): iSMH/Cao–Xu < 0.8",
            kind: Kind::IsmhSmaller,
            measures: vec![Measure {
                name: "TV(x3)/s [rad/s]",
                value: tv_x3,
                accumulation: Accumulation::Total("total variation of x3", tv_x3_total),
            }],
        },
        Claim {
            claim: "Cao–Xu more oscillatory: control",
            criterion: "RMS of v above 100 Hz (every step, (9.5)): iSMH/Cao–Xu < 0.8",
            kind: Kind::IsmhSmaller,
            measures: vec![Measure {
                name: "RMS v above 100 Hz [V]",
                value: chatter,
                accumulation: Accumulation::Total("∫ of the high-passed v²", chatter_energy),
            }],
        },
        Claim {
            claim: "iSMH closer to the ideal sliding mode",
            criterion: "sup abs s vs sup abs σ, whole run: iSMH/Cao–Xu < 0.8",
            kind: Kind::IsmhSmaller,
            measures: vec![Measure {
                name: "sup abs s [rad/s]",
                value: sup_s,
                accumulation: Accumulation::Peak,
            }],
        },
        Claim {
            claim: "iSMH needs less energy",
            criterion: "∫v² dt (every step): iSMH/Cao–Xu < 0.8",
            kind: Kind::IsmhSmaller,
            measures: vec![Measure {
                name: "∫v² dt [V²s]",
                value: energy,
                accumulation: Accumulation::Total("∫v² dt", energy),
            }],
        },
        Claim {
            claim: "iSMH needs less voltage",
            criterion: "peak abs v (every step): iSMH/Cao–Xu < 0.8",
            kind: Kind::IsmhSmaller,
            measures: vec![Measure {
                name: "peak abs v [V]",
                value: peak,
                accumulation: Accumulation::Peak,
            }],
        },
    ]
}

/// The verdict of one claim in one simulation and window.
#[derive(Clone, Copy)]
enum Outcome {
    Holds,
    /// A "smaller" claim whose figures are similar.
    Similar,
    /// A "smaller" claim whose figures go the other way.
    Reversed,
    /// A "similar" claim whose figures differ by more than the band (the ratio of the
    /// measure furthest from 1).
    Differs(f64),
    /// Not measured in this window.
    Unmeasured,
}

impl Outcome {
    /// The same verdict (two "differs" are the same whatever their ratios).
    fn same(self, other: Outcome) -> bool {
        std::mem::discriminant(&self) == std::mem::discriminant(&other)
    }

    fn text(self) -> String {
        match self {
            Outcome::Holds => "holds".into(),
            Outcome::Similar => "no (similar)".into(),
            Outcome::Reversed => "no (reversed)".into(),
            Outcome::Differs(r) => format!("no (×{})", fmt4(r)),
            Outcome::Unmeasured => "—".into(),
        }
    }
}

/// The ratios iSMH/Cao–Xu of a claim's measures.
fn ratios(claim: &Claim, c: &Comparison<'_>, w: Window) -> Vec<f64> {
    claim
        .measures
        .iter()
        .map(|m| (m.value)(&c.ismh.run, w) / (m.value)(&c.cao_xu.run, w))
        .collect()
}

fn outcome(claim: &Claim, c: &Comparison<'_>, w: Window) -> Outcome {
    let r = ratios(claim, c, w);
    if r.iter().any(|r| !r.is_finite()) {
        return Outcome::Unmeasured;
    }
    let within = |r: f64| (1.0 / BAND..=BAND).contains(&r);
    match claim.kind {
        Kind::Similar => match r.iter().copied().find(|r| !within(*r)) {
            None => Outcome::Holds,
            Some(_) => {
                let worst = r
                    .iter()
                    .copied()
                    .max_by(|a, b| a.ln().abs().total_cmp(&b.ln().abs()))
                    .unwrap_or(f64::NAN);
                Outcome::Differs(worst)
            }
        },
        Kind::IsmhSmaller => {
            if r.iter().all(|r| *r < 1.0 / BAND) {
                Outcome::Holds
            } else if r.iter().all(|r| *r > BAND) {
                Outcome::Reversed
            } else {
                Outcome::Similar
            }
        }
    }
}

/// "sim 1: whole / settled; sim 2: whole / settled" for one setting.
fn verdict_cell(claim: &Claim, setting: &LimitSetting<'_>) -> String {
    let mut cell = String::new();
    for (k, c) in setting.sims.iter().enumerate() {
        let [w, s] = Window::BOTH.map(|w| outcome(claim, c, w).text());
        let sep = if k == 0 { "" } else { "; " };
        let _ = write!(cell, "{sep}sim {}: **{w}** / **{s}**", k + 1);
    }
    cell
}

/// The criteria, the verdicts in the three settings, the numbers behind them, why the
/// windows differ where they do and which verdicts the 10 V limit changes.
pub(super) fn write_claims(md: &mut String, study: &Study<'_>) {
    let claims = claims();
    let _ = writeln!(md, "\n## The paper's claims, checked\n");
    let _ = writeln!(
        md,
        "Every claim has a written criterion (docs/method.md §8) and is measured twice: on \
         the whole run and on t ≥ {} s, after the initial transient (the runs start with \
         x3(0) = θ_d(0) and a voltage spike). Two figures are *similar* when their ratio \
         iSMH/Cao–Xu lies in [0.8, 1.25]; a claim that iSMH's figure is smaller (or \
         Cao–Xu's larger) holds when the ratio is below 0.8, is *similar* inside the band and \
         *reversed* above 1.25. Each cell reads `whole run / t ≥ 1 s`. Figures marked \
         \"every step\" are accumulated at every integration step; TV(x3) uses the 1 ms \
         grid, which resolves x3 (a state, not the switching control).\n",
        SETTLE_AFTER
    );
    let mut head = String::from("| claim | criterion |");
    let mut rule = String::from("|---|---|");
    for s in &study.settings {
        let _ = write!(head, " {} |", s.label);
        rule.push_str("---|");
    }
    let _ = writeln!(md, "{head}\n{rule}");
    for claim in &claims {
        let mut row = format!("| {} | {} |", claim.claim, claim.criterion);
        for s in &study.settings {
            let _ = write!(row, " {} |", verdict_cell(claim, s));
        }
        let _ = writeln!(md, "{row}");
    }
    let _ = writeln!(
        md,
        "\n(The verdict on the ideal sliding mode here is the whole-run comparison of sup abs s \
         and sup abs σ of the RK4 runs; the section on the ideal sliding motion measures it \
         on the Filippov solutions, and erratum E2 explains it.)\n"
    );
    write_numbers(md, study, &claims);
    write_window_notes(md, study, &claims);
    write_limit_notes(md, study, &claims);
}

/// The figures behind the verdicts: iSMH vs Cao–Xu (ratio) per setting, simulation and
/// window.
fn write_numbers(md: &mut String, study: &Study<'_>, claims: &[Claim]) {
    let _ = writeln!(
        md,
        "The figures behind the verdicts (iSMH vs Cao–Xu, ratio iSMH/Cao–Xu):\n\n\
         | figure | setting | sim 1, whole run | sim 1, t ≥ 1 s | sim 2, whole run | sim 2, t ≥ 1 s |\n\
         |---|---|---|---|---|---|"
    );
    for claim in claims {
        for m in &claim.measures {
            for s in &study.settings {
                let mut row = format!("| {} | {} |", m.name, s.label);
                for c in &s.sims {
                    for w in Window::BOTH {
                        let (i, x) = ((m.value)(&c.ismh.run, w), (m.value)(&c.cao_xu.run, w));
                        if i.is_finite() && x.is_finite() {
                            let _ = write!(row, " {} vs {} ({}) |", fmt4(i), fmt4(x), fmt4(i / x));
                        } else {
                            row.push_str(" — |");
                        }
                    }
                }
                let _ = writeln!(md, "{row}");
            }
        }
    }
    let _ = writeln!(md);
}

/// Why the whole run and t ≥ 1 s disagree, where they do: the first second's share of
/// each total, or where each peak lies.
fn write_window_notes(md: &mut String, study: &Study<'_>, claims: &[Claim]) {
    let mut notes = Vec::new();
    for claim in claims {
        for s in &study.settings {
            for (k, c) in s.sims.iter().enumerate() {
                let [w, st] = Window::BOTH.map(|w| outcome(claim, c, w));
                if w.same(st) || st.same(Outcome::Unmeasured) {
                    continue;
                }
                let why: Vec<String> = claim
                    .measures
                    .iter()
                    .map(|m| transient_share(m, c))
                    .collect();
                notes.push(format!(
                    "* {} — sim {}, {}: {} on the whole run, {} for t ≥ 1 s. {}",
                    claim.claim,
                    k + 1,
                    s.label,
                    w.text(),
                    st.text(),
                    why.join(" ")
                ));
            }
        }
    }
    if !notes.is_empty() {
        let _ = writeln!(
            md,
            "Where the window changes the verdict, and why:\n\n{}\n",
            notes.join("\n")
        );
    }
}

/// What the first second holds of a measure's whole-run value, for both controllers.
fn transient_share(m: &Measure, c: &Comparison<'_>) -> String {
    let runs = [(&c.ismh.run, "iSMH"), (&c.cao_xu.run, "Cao–Xu")];
    match m.accumulation {
        Accumulation::Total(what, total) => {
            let shares: Vec<String> = runs
                .iter()
                .map(|(r, name)| {
                    let (a, b) = (total(r, Window::Whole), total(r, Window::Settled));
                    format!("{} % of {name}'s", fmt_pct(100.0 * (a - b) / a))
                })
                .collect();
            format!(
                "The first second holds {} whole-run {what}.",
                shares.join(" and "),
            )
        }
        Accumulation::Peak => {
            let parts: Vec<String> = runs
                .iter()
                .map(|(r, name)| {
                    let (a, b) = ((m.value)(r, Window::Whole), (m.value)(r, Window::Settled));
                    let place = if a > b {
                        "in the first second"
                    } else {
                        "after it"
                    };
                    format!("{name}'s {} {place} (after 1 s: {})", fmt4(a), fmt4(b))
                })
                .collect();
            format!("The whole-run peaks of {}: {}.", m.name, parts.join(", "))
        }
    }
}

/// A percentage to one decimal.
fn fmt_pct(p: f64) -> String {
    format!("{p:.1}")
}

/// Which verdicts the 10 V limit changes, per setting, simulation and window.
fn write_limit_notes(md: &mut String, study: &Study<'_>, claims: &[Claim]) {
    let [base, limited @ ..] = &study.settings;
    let _ = writeln!(md, "What enforcing the 10 V limit changes:\n");
    for s in limited {
        let mut changes = Vec::new();
        for claim in claims {
            for k in 0..2 {
                for w in Window::BOTH {
                    let (before, after) = (
                        outcome(claim, &base.sims[k], w),
                        outcome(claim, &s.sims[k], w),
                    );
                    if !before.same(after) {
                        changes.push(format!(
                            "{} (sim {}, {}): {} → {}",
                            claim.claim,
                            k + 1,
                            w.label(),
                            before.text(),
                            after.text()
                        ));
                    }
                }
            }
        }
        let list = if changes.is_empty() {
            "no verdict changes.".to_string()
        } else {
            changes.join("; ") + "."
        };
        let _ = writeln!(md, "* {}: {list}", s.label);
    }
    let _ = writeln!(md);
}

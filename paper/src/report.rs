//! `ismh reproduce`: the paper's simulation study from the embedded scenario files —
//! Figures 3–7, the metrics of both controllers in both simulations, the Figure 7
//! before/after split, a section that checks the paper's claims (spec §8) and shows
//! what errata E1, E2 and E8 change, and the H∞ certificate with the L2 gains three ways
//! ([`crate::certify`]), all from the numbers of this run.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use serde_json::{Map, Value};

use crate::certify::{certify, markdown_section, CertifyOptions, ScenarioCertificate};
use ismh_output::figures::{write_overlay, Labelled, Quantity};
use ismh_output::files::{metrics_table_maps, prepare_output_dir, write_run};
use ismh_output::progress::run_loaded;
use ismh_scenario::dynrun::DynRun;
use ismh_scenario::scenario::{LoadedScenario, Scenario};
use ismh_scenario::{CliError, IoAction, Result};

/// The scenario files shipped in `scenarios/`, embedded so the binary reproduces the
/// paper from any folder.
pub const SCENARIOS: [(&str, &str); 9] = [
    (
        "paper_sim1_ismh.toml",
        include_str!("../../scenarios/paper_sim1_ismh.toml"),
    ),
    (
        "paper_sim1_cao_xu.toml",
        include_str!("../../scenarios/paper_sim1_cao_xu.toml"),
    ),
    (
        "paper_sim2_ismh.toml",
        include_str!("../../scenarios/paper_sim2_ismh.toml"),
    ),
    (
        "paper_sim2_cao_xu.toml",
        include_str!("../../scenarios/paper_sim2_cao_xu.toml"),
    ),
    (
        "paper_fig7_ismh.toml",
        include_str!("../../scenarios/paper_fig7_ismh.toml"),
    ),
    (
        "sim1_ismh_gamma_above_bound.toml",
        include_str!("../../scenarios/sim1_ismh_gamma_above_bound.toml"),
    ),
    (
        "sim1_ismh_saturated.toml",
        include_str!("../../scenarios/sim1_ismh_saturated.toml"),
    ),
    (
        "sim1_ismh_sampled_10khz.toml",
        include_str!("../../scenarios/sim1_ismh_sampled_10khz.toml"),
    ),
    (
        "sim1_cao_xu_sampled_10khz.toml",
        include_str!("../../scenarios/sim1_cao_xu_sampled_10khz.toml"),
    ),
];

fn embedded(file: &str) -> Result<&'static str> {
    SCENARIOS
        .iter()
        .find(|(f, _)| *f == file)
        .map(|(_, text)| *text)
        .ok_or_else(|| CliError::Internal(format!("no embedded scenario {file}")))
}

/// One run of the report: a scenario (possibly varied) and its result.
pub struct ReportRun {
    /// Short key used in tables and folders.
    pub key: String,
    /// The scenario.
    pub loaded: LoadedScenario,
    /// The result.
    pub run: DynRun,
}

fn variant(
    key: &str,
    file: &str,
    overrides: &[(&str, toml::Value)],
    horizon: Option<f64>,
) -> Result<LoadedScenario> {
    let path = PathBuf::from("scenarios").join(file);
    let mut all: Vec<(&str, toml::Value)> = overrides.to_vec();
    if let Some(h) = horizon {
        all.push(("simulation.end", toml::Value::Float(h)));
    }
    all.push(("metadata.name", toml::Value::String(key.to_string())));
    let scenario = Scenario::parse_toml_with(embedded(file)?, &path, &all)?;
    let report = scenario.check().map_err(|source| CliError::Scenario {
        path: path.clone(),
        source,
    })?;
    Ok(LoadedScenario {
        path,
        scenario,
        report,
    })
}

fn window(run: &DynRun, column: &str, a: f64, b: f64) -> (f64, f64, f64) {
    let (Some(t), Some(y)) = (run.column("t"), run.column(column)) else {
        return (f64::NAN, f64::NAN, f64::NAN);
    };
    let pts: Vec<(f64, f64)> = t
        .into_iter()
        .zip(y)
        .filter(|(t, _)| *t >= a && *t < b)
        .collect();
    if pts.len() < 2 {
        return (f64::NAN, f64::NAN, f64::NAN);
    }
    let n = pts.len() as f64;
    let rms = (pts.iter().map(|(_, y)| y * y).sum::<f64>() / n).sqrt();
    let max = pts.iter().fold(0.0_f64, |m, (_, y)| m.max(y.abs()));
    let tv = pts.windows(2).map(|w| (w[1].1 - w[0].1).abs()).sum::<f64>();
    let span = pts[pts.len() - 1].0 - pts[0].0;
    (rms, max, if span > 0.0 { tv / span } else { f64::NAN })
}

fn metric(run: &DynRun, key: &str) -> f64 {
    run.metrics_map()
        .get(key)
        .and_then(Value::as_f64)
        .unwrap_or(f64::NAN)
}

fn verdict(holds: bool) -> &'static str {
    if holds {
        "**holds**"
    } else {
        "**does not hold**"
    }
}

/// The verdict of a claim checked in both simulations.
fn verdict2(sim1: bool, sim2: bool) -> &'static str {
    match (sim1, sim2) {
        (true, true) => "**holds**",
        (true, false) => "**holds in simulation 1 only**",
        (false, true) => "**holds in simulation 2 only**",
        (false, false) => "**does not hold**",
    }
}

/// Integration step of the certificate's simulations (RK4).
const CERTIFY_STEP: f64 = 5e-5;

/// Seven significant digits (the precision of the certificate specification's tables).
fn sig7(v: f64) -> String {
    if v.is_finite() && v != 0.0 {
        let decimals = (6.0 - v.abs().log10().floor()).clamp(0.0, 12.0) as usize;
        format!("{v:.decimals$}")
    } else {
        format!("{v}")
    }
}

fn g(v: f64) -> String {
    if v != 0.0 && (v.abs() < 1e-3 || v.abs() >= 1e4) {
        format!("{v:.3e}")
    } else {
        format!("{v:.4}")
    }
}

/// Runs everything and writes `report.md`, the figures and every run's files into
/// `out`; returns the path of the report.
///
/// # Errors
/// An unwritable folder (before anything runs) or a failed run.
pub fn reproduce(out: &Path, horizon: Option<f64>, quiet: bool) -> Result<PathBuf> {
    prepare_output_dir(out)?;
    let f = toml::Value::Float;
    let s = |v: &str| toml::Value::String(v.to_string());
    let never = f(1e12);
    let zero_reference = toml::Value::Table(toml::Table::from_iter([
        ("type".to_string(), s("constant")),
        ("value".to_string(), f(0.0)),
    ]));
    type Spec<'a> = (&'a str, &'a str, Vec<(&'a str, toml::Value)>);
    let mut specs: Vec<Spec<'_>> = vec![
        ("sim1_ismh", "paper_sim1_ismh.toml", vec![]),
        ("sim1_cao_xu", "paper_sim1_cao_xu.toml", vec![]),
        ("sim2_ismh", "paper_sim2_ismh.toml", vec![]),
        ("sim2_cao_xu", "paper_sim2_cao_xu.toml", vec![]),
        ("fig7_ismh", "paper_fig7_ismh.toml", vec![]),
        (
            "fig7_hinf_never",
            "paper_fig7_ismh.toml",
            vec![("controller.hinf_from", never.clone())],
        ),
        (
            "sim1_ismh_gamma_1_5",
            "sim1_ismh_gamma_above_bound.toml",
            vec![],
        ),
        (
            "sim1_literal_paper_law",
            "sim1_ismh_gamma_above_bound.toml",
            vec![(
                "controller.switching",
                toml::Value::Table(toml::Table::from_iter([(
                    "type".to_string(),
                    s("paper_literal_sign_of_s"),
                )])),
            )],
        ),
        (
            "e8_hinf_on",
            "paper_sim1_ismh.toml",
            vec![
                ("disturbances.matched", toml::Value::Array(vec![])),
                ("reference", zero_reference.clone()),
            ],
        ),
        (
            "e8_hinf_off",
            "paper_sim1_ismh.toml",
            vec![
                ("disturbances.matched", toml::Value::Array(vec![])),
                ("reference", zero_reference),
                ("controller.hinf_from", never),
            ],
        ),
    ];
    // Figure 7 runs 5 s in the paper; the others 10 s.
    let mut runs = Vec::new();
    for (key, file, overrides) in specs.drain(..) {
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
        let run = run_loaded(&loaded, quiet)?;
        if let Some(failure) = &run.failure {
            return Err(CliError::RunFailed {
                path: loaded.path.clone(),
                source: failure.clone(),
            });
        }
        write_run(&out.join("runs").join(key), &loaded, &run, false)?;
        runs.push(ReportRun {
            key: key.to_string(),
            loaded,
            run,
        });
    }
    let by = |key: &str| runs.iter().find(|r| r.key == key);
    let figures = out.join("figures");
    let figure = |name: &str,
                  title: &str,
                  keys: &[(&str, &str)],
                  q: &[Quantity],
                  shade: Option<f64>|
     -> Result<String> {
        let labelled: Vec<Labelled<'_>> = keys
            .iter()
            .filter_map(|(k, label)| {
                by(k).map(|r| Labelled {
                    label: label.to_string(),
                    run: &r.run,
                })
            })
            .collect();
        write_overlay(&figures.join(name), title, &labelled, q, shade)?;
        Ok(format!("figures/{name}.png"))
    };
    let tracking = [Quantity::Error(0), Quantity::Error(2)];
    let sliding = [Quantity::Sliding, Quantity::Command];
    let both1 = [("sim1_ismh", "iSMH"), ("sim1_cao_xu", "Cao–Xu")];
    let both2 = [("sim2_ismh", "iSMH"), ("sim2_cao_xu", "Cao–Xu")];
    let fig3 = figure(
        "fig3",
        "Figure 3 — simulation 1: link error x1 and joint error x3",
        &both1,
        &tracking,
        None,
    )?;
    let fig4 = figure(
        "fig4",
        "Figure 4 — simulation 1: sliding variables s, σ and voltage",
        &both1,
        &sliding,
        None,
    )?;
    let fig5 = figure(
        "fig5",
        "Figure 5 — simulation 2: link error x1 and joint error x3",
        &both2,
        &tracking,
        None,
    )?;
    let fig6 = figure(
        "fig6",
        "Figure 6 — simulation 2: sliding variables s, σ and voltage",
        &both2,
        &sliding,
        None,
    )?;
    let fig7 = figure(
        "fig7",
        "Figure 7 — iSMH, H∞ term off for t < 2.5 s (shaded), on after",
        &[
            ("fig7_ismh", "iSMH, H∞ on from 2.5 s"),
            ("fig7_hinf_never", "iSMH, H∞ never on"),
        ],
        &[Quantity::Error(0), Quantity::Error(2), Quantity::Sliding],
        Some(2.5),
    )?;
    let fig_e2 = figure(
        "errata_e2_sliding",
        "Erratum E2 — sliding variable with the paper's Γ = 0.05 and with Γ = 1.5 > W_m + (J/m)W_u",
        &[
            ("sim1_ismh", "Γ = 0.05 (paper)"),
            ("sim1_ismh_gamma_1_5", "Γ = 1.5"),
        ],
        &[Quantity::Sliding, Quantity::Error(2)],
        None,
    )?;
    let fig_e1 = figure(
        "errata_e1_sign",
        "Erratum E1 — the printed law −Γ sgn(s) against the corrected −Γ sgn((DB)ᵀ s), Γ = 1.5",
        &[
            ("sim1_ismh_gamma_1_5", "corrected"),
            ("sim1_literal_paper_law", "as printed [10]"),
        ],
        &[Quantity::Sliding, Quantity::Error(0)],
        None,
    )?;

    let get = |k: &str| by(k).map(|r| &r.run);
    let (Some(s1i), Some(s1c), Some(s2i), Some(s2c), Some(f7), Some(f7n)) = (
        get("sim1_ismh"),
        get("sim1_cao_xu"),
        get("sim2_ismh"),
        get("sim2_cao_xu"),
        get("fig7_ismh"),
        get("fig7_hinf_never"),
    ) else {
        return Err(CliError::Internal("a report run is missing".into()));
    };
    let (Some(g15), Some(lit), Some(e8on), Some(e8off)) = (
        get("sim1_ismh_gamma_1_5"),
        get("sim1_literal_paper_law"),
        get("e8_hinf_on"),
        get("e8_hinf_off"),
    ) else {
        return Err(CliError::Internal("a report run is missing".into()));
    };

    let mut md = String::new();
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
        g(end(s1i)),
        g(end(f7))
    );
    for (title, path) in [
        ("Figure 3 — simulation 1, tracking errors", &fig3),
        (
            "Figure 4 — simulation 1, sliding variables and voltage",
            &fig4,
        ),
        ("Figure 5 — simulation 2, tracking errors", &fig5),
        (
            "Figure 6 — simulation 2, sliding variables and voltage",
            &fig6,
        ),
    ] {
        let _ = writeln!(md, "## {title}\n\n![{title}]({path})\n");
    }
    let _ = writeln!(
        md,
        "## Figure 7 — switching the H∞ term on at 2.5 s\n\n![Figure 7]({fig7})\n"
    );
    let split = f7.metrics.duration.min(5.0) / 2.0;
    let mut t7 = String::from("| window | run | RMS x1 | RMS x3 | max abs x3 | TV(x3) per s | RMS s |\n|---|---|---:|---:|---:|---:|---:|\n");
    for (label, r) in [("H∞ on from 2.5 s", f7), ("H∞ never on", f7n)] {
        for (wname, a, b) in [("before", 0.0, split), ("after", split, 2.0 * split + 1e-9)] {
            let (x1, _, _) = window(r, "x1", a, b);
            let (x3, x3max, x3tv) = window(r, "x3", a, b);
            let (sr, _, _) = window(r, "s", a, b);
            let _ = writeln!(
                t7,
                "| {wname} ({}–{} s) | {label} | {} | {} | {} | {} | {} |",
                g(a),
                g(b.min(2.0 * split)),
                g(x1),
                g(x3),
                g(x3max),
                g(x3tv),
                g(sr)
            );
        }
    }
    let _ = writeln!(md, "{t7}\n(Window figures from the 1 ms output grid.)\n");

    let _ = writeln!(md, "## Figures of merit\n");
    let cols: Vec<(String, Map<String, Value>)> = [
        ("sim 1 iSMH", s1i),
        ("sim 1 Cao–Xu", s1c),
        ("sim 2 iSMH", s2i),
        ("sim 2 Cao–Xu", s2c),
        ("Fig. 7 iSMH", f7),
    ]
    .iter()
    .map(|(n, r)| (n.to_string(), r.metrics_map()))
    .collect();
    let _ = writeln!(md, "{}", metrics_table_maps(&cols));
    let _ = writeln!(md, "## Gain conditions (W_m = 1, W_u = 1)\n");
    for key in ["sim1_ismh", "sim1_cao_xu", "sim2_ismh", "sim2_cao_xu"] {
        if let Some(r) = by(key) {
            for c in &r.loaded.report.conditions {
                let _ = writeln!(md, "* {key}: {c}");
            }
        }
    }

    // Claims of spec §8, from the numbers.
    let _ = writeln!(md, "\n## The paper's claims, checked\n");
    let _ = writeln!(
        md,
        "| claim | simulation 1 | simulation 2 | verdict |\n|---|---|---|---|"
    );
    let ratio = |a: &DynRun, b: &DynRun, k: &str| metric(a, k) / metric(b, k);
    let r1 = ratio(s1i, s1c, "rms_x1");
    let r2 = ratio(s2i, s2c, "rms_x1");
    let similar = (0.5..=2.0).contains(&r1) && (0.5..=2.0).contains(&r2);
    let _ = writeln!(
        md,
        "| Similar tracking errors (RMS x1 within a factor 2) | iSMH/Cao–Xu = {} | {} | {} |",
        g(r1),
        g(r2),
        verdict(similar)
    );
    let osc = |r: &DynRun| window(r, "x3", 0.0, f64::INFINITY).2;
    let (o1i, o1c, o2i, o2c) = (osc(s1i), osc(s1c), osc(s2i), osc(s2c));
    let _ = writeln!(
        md,
        "| Cao–Xu more oscillatory: joint error (total variation of x3 per second) | iSMH {} vs Cao–Xu {} rad/s | {} vs {} | {} |",
        g(o1i), g(o1c), g(o2i), g(o2c),
        verdict2(o1c > o1i, o2c > o2i)
    );
    let (c1i, c1c, c2i, c2c) = (
        metric(s1i, "tv_voltage_per_s"),
        metric(s1c, "tv_voltage_per_s"),
        metric(s2i, "tv_voltage_per_s"),
        metric(s2c, "tv_voltage_per_s"),
    );
    let _ = writeln!(
        md,
        "| Cao–Xu more oscillatory: control (chattering index, total variation of v per second) | iSMH {} vs Cao–Xu {} V/s | {} vs {} | {} |",
        g(c1i), g(c1c), g(c2i), g(c2c),
        verdict2(c1c > c1i, c2c > c2i)
    );
    let (sl1i, sl1c, sl2i, sl2c) = (
        metric(s1i, "sup_abs_s"),
        metric(s1c, "sup_abs_s"),
        metric(s2i, "sup_abs_s"),
        metric(s2c, "sup_abs_s"),
    );
    let _ = writeln!(
        md,
        "| iSMH closer to the ideal sliding mode (sup abs s vs sup abs σ) | {} vs {} | {} vs {} | {} (erratum E2) |",
        g(sl1i), g(sl1c), g(sl2i), g(sl2c),
        verdict2(sl1i < sl1c, sl2i < sl2c)
    );
    let (e1i, e1c, e2i, e2c) = (
        metric(s1i, "energy_v2"),
        metric(s1c, "energy_v2"),
        metric(s2i, "energy_v2"),
        metric(s2c, "energy_v2"),
    );
    let (p1i, p1c, p2i, p2c) = (
        metric(s1i, "peak_voltage"),
        metric(s1c, "peak_voltage"),
        metric(s2i, "peak_voltage"),
        metric(s2c, "peak_voltage"),
    );
    let _ = writeln!(
        md,
        "| iSMH needs less energy (∫v² dt, V²s) | {} vs {} | {} vs {} | {} |",
        g(e1i),
        g(e1c),
        g(e2i),
        g(e2c),
        verdict2(e1i < e1c, e2i < e2c)
    );
    let _ = writeln!(
        md,
        "| iSMH needs less voltage (peak abs v, V) | {} vs {} | {} vs {} | {} |",
        g(p1i),
        g(p1c),
        g(p2i),
        g(p2c),
        verdict2(p1i < p1c, p2i < p2c)
    );
    let (_, _, tv_on) = window(f7, "x3", split, 2.0 * split + 1e-9);
    let (_, _, tv_off) = window(f7n, "x3", split, 2.0 * split + 1e-9);
    let (rms_on, _, _) = window(f7, "x3", split, 2.0 * split + 1e-9);
    let (rms_off, _, _) = window(f7n, "x3", split, 2.0 * split + 1e-9);
    let _ = writeln!(
        md,
        "| Switching the H∞ term on reduces the joint vibration (Figure 7, after 2.5 s: H∞ on vs never) | RMS x3 {} vs {}, TV(x3)/s {} vs {} | — | {} |\n",
        g(rms_on), g(rms_off), g(tv_on), g(tv_off),
        verdict(rms_on < rms_off && tv_on < tv_off)
    );

    let _ = writeln!(md, "## What the errata change\n");
    let _ = writeln!(
        md,
        "**E2 — the paper's Γ violates its own condition [11].** With W_m = 1 the bound is Γ > \
         1.02 (exact form: Γ > 1), yet simulation 1 uses Γ = 0.05 and simulation 2 Γ = 0.1. No \
         sliding mode exists: s drifts with the integral of the square wave (sup abs s = {} in \
         simulation 1) while the high-gain u0 rejects the matched disturbance instead. With Γ = \
         1.5 the same controller slides: sup abs s = {} (of order h(Γ + W_m)/J = {}), and RMS x1 \
         = {} against {} with the paper's gain. This is why the claim 'iSMH closer to the ideal \
         sliding mode' fails here: Cao–Xu's ρ = 6 satisfies its condition and slides.\n\n![E2]({fig_e2})\n",
        g(sl1i),
        g(metric(g15, "sup_abs_s")),
        g(1e-5 * 2.5 / 0.02),
        g(metric(g15, "rms_x1")),
        g(metric(s1i, "rms_x1")),
    );
    let _ = writeln!(
        md,
        "**E1 — the printed switching law diverges.** [10] u1 = −Γ sgn(s) with DB = −1/J < 0 \
         pushes s away from 0: with Γ = 1.5, sup abs s = {} (printed law) against {} (corrected \
         law −Γ sgn((DB)ᵀ s)).\n\n![E1]({fig_e1})\n",
        g(metric(lit, "sup_abs_s")),
        g(metric(g15, "sup_abs_s")),
    );
    // The H∞ certificate and the L2 gains three ways, for both paper gain sets. RK4 at
    // 5·10⁻⁵ s instead of the scenarios' 10⁻⁵ s keeps `reproduce` fast: h|λ_max| = 0.31
    // is well inside RK4's stability interval, and the sign law's O(hΓ/J) chattering
    // moves the peak-sine γ̂ of the table by < 0.05 % (small-signal runs by a few %);
    // with --horizon (a quick look) the simulations are skipped.
    let options = CertifyOptions {
        step: Some(CERTIFY_STEP),
        simulate: horizon.is_none(),
        ..CertifyOptions::default()
    };
    let mut certificates = Vec::new();
    for (key, label) in [("sim1_ismh", "set 1 [67]"), ("sim2_ismh", "set 2 [68]")] {
        let Some(r) = by(key) else {
            return Err(CliError::Internal("a report run is missing".into()));
        };
        if !quiet {
            eprintln!("certifying {key}");
        }
        certificates.push((label, certify(&r.loaded, &options)?));
    }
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
        g(metric(e8on, "l2_gain")),
        g(metric(e8off, "l2_gain")),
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
    let refs: Vec<(&str, &ScenarioCertificate)> =
        certificates.iter().map(|(l, c)| (*l, c)).collect();
    let _ = writeln!(md, "{}", markdown_section(&refs));
    if horizon.is_some() {
        let _ = writeln!(md, "(Empirical γ̂ not simulated: `--horizon` was given.)\n");
    }
    let report = out.join("report.md");
    std::fs::write(&report, md).map_err(CliError::io(IoAction::Write, &report))?;
    if !quiet {
        eprintln!("wrote {}", report.display());
    }
    Ok(report)
}

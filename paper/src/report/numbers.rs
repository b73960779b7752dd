//! The numbers of the report taken from the runs, and how they are written.

use serde_json::Value;

use ismh_scenario::dynrun::DynRun;

/// Figures of one recorded column over a time window.
#[derive(Clone, Copy, Debug)]
pub(super) struct WindowStats {
    /// Root mean square of the samples.
    pub(super) rms: f64,
    /// Largest absolute sample.
    pub(super) max_abs: f64,
    /// Total variation per second (sum of |Δy| over the span of the samples).
    pub(super) tv_per_s: f64,
}

impl WindowStats {
    const NAN: WindowStats = WindowStats {
        rms: f64::NAN,
        max_abs: f64::NAN,
        tv_per_s: f64::NAN,
    };
}

/// [`WindowStats`] of `column` over the output samples with a ≤ t < b (NaN when the
/// column is missing or fewer than two samples fall in the window).
pub(super) fn window(run: &DynRun, column: &str, a: f64, b: f64) -> WindowStats {
    let (Some(t), Some(y)) = (run.column("t"), run.column(column)) else {
        return WindowStats::NAN;
    };
    let pts: Vec<(f64, f64)> = t
        .into_iter()
        .zip(y)
        .filter(|(t, _)| *t >= a && *t < b)
        .collect();
    if pts.len() < 2 {
        return WindowStats::NAN;
    }
    let n = pts.len() as f64;
    let rms = (pts.iter().map(|(_, y)| y * y).sum::<f64>() / n).sqrt();
    let max_abs = pts.iter().fold(0.0_f64, |m, (_, y)| m.max(y.abs()));
    let tv = pts.windows(2).map(|w| (w[1].1 - w[0].1).abs()).sum::<f64>();
    let span = pts[pts.len() - 1].0 - pts[0].0;
    WindowStats {
        rms,
        max_abs,
        tv_per_s: if span > 0.0 { tv / span } else { f64::NAN },
    }
}

/// A figure of merit of a run by its key in `metrics.json` (NaN when absent).
pub(super) fn metric(run: &DynRun, key: &str) -> f64 {
    run.metrics_map()
        .get(key)
        .and_then(Value::as_f64)
        .unwrap_or(f64::NAN)
}

/// The verdict of a claim.
pub(super) fn verdict(holds: bool) -> &'static str {
    if holds {
        "**holds**"
    } else {
        "**does not hold**"
    }
}

/// The verdict of a claim checked in both simulations.
pub(super) fn verdict2(sim1: bool, sim2: bool) -> &'static str {
    match (sim1, sim2) {
        (true, true) => "**holds**",
        (true, false) => "**holds in simulation 1 only**",
        (false, true) => "**holds in simulation 2 only**",
        (false, false) => "**does not hold**",
    }
}

/// Seven significant digits (the precision of the certificate specification's tables).
pub(super) fn sig7(v: f64) -> String {
    if v.is_finite() && v != 0.0 {
        let decimals = (6.0 - v.abs().log10().floor()).clamp(0.0, 12.0) as usize;
        format!("{v:.decimals$}")
    } else {
        format!("{v}")
    }
}

/// Four decimals, or three-digit exponent form below 10⁻³ and from 10⁴ on.
pub(super) fn fmt4(v: f64) -> String {
    if v != 0.0 && (v.abs() < 1e-3 || v.abs() >= 1e4) {
        format!("{v:.3e}")
    } else {
        format!("{v:.4}")
    }
}

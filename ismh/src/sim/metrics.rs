//! Figures of merit of docs/method.md §9, accumulated at every integration step.
//!
//! Integrals use the trapezoidal rule between consecutive accepted steps, so they are as
//! fine as the integration itself, not an output grid.

use nalgebra::SVector;
use serde::{Deserialize, Serialize};

use crate::scalar::{to_f64, Scalar};
use crate::sim::chattering::{HighPassRms, CHATTER_CUTOFF_HZ, SETTLE_AFTER};
use crate::sim::integrator::StepStats;
use crate::sim::simulator::Discontinuities;

/// Per-component tracking-error figures.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct ErrorMetrics {
    /// (1/T ∫ e² dt)^½.
    pub rms: f64,
    /// sup |e|.
    pub max_abs: f64,
    /// ∫ |e| dt.
    pub iae: f64,
    /// ∫ e² dt.
    pub ise: f64,
}

/// The figures of merit of one run (docs/method.md §9).
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Metrics {
    /// Length T of the run.
    pub duration: f64,
    /// One entry per tracking-error component (x1, x2, …).
    pub errors: Vec<ErrorMetrics>,
    /// sup ‖v‖∞ of the actuator command (FJR: voltage).
    pub peak_command: f64,
    /// ∫ ‖v‖² dt.
    pub command_energy: f64,
    /// sup ‖v‖∞ over t ≥ t0 + [`SETTLE_AFTER`], past the initial transient (`None` for
    /// a shorter run).
    #[serde(default)]
    pub peak_command_settled: Option<f64>,
    /// ∫ ‖v‖² dt over t ≥ t0 + [`SETTLE_AFTER`] (`None` for a shorter run).
    #[serde(default)]
    pub command_energy_settled: Option<f64>,
    /// Time during which some |vᵢ| exceeds the actuator limit (0 without a limit).
    pub time_over_limit: f64,
    /// Chattering index: total variation of v over every control update, per second
    /// (9.3). Step-dependent: for a sliding mode that chatters at the step it grows like
    /// 1/h.
    pub command_variation_per_s: f64,
    /// Step-independent chattering: RMS of v above [`CHATTER_CUTOFF_HZ`] over the whole
    /// run (9.5).
    #[serde(default)]
    pub command_chatter_rms: f64,
    /// The same over t ≥ t0 + [`SETTLE_AFTER`] (`None` for a shorter run).
    #[serde(default)]
    pub command_chatter_rms_settled: Option<f64>,
    /// sup ‖s‖∞ of the sliding variable.
    pub sup_abs_sliding: f64,
    /// (1/T ∫ ‖s‖² dt)^½.
    pub rms_sliding: f64,
    /// ∫ ‖z‖² dt with z = (u0, ρ e).
    pub output_energy: f64,
    /// ∫ ‖w_u‖² dt.
    pub disturbance_energy: f64,
    /// Empirical L2 gain γ̂ = (∫‖z‖²/∫‖w_u‖²)^½; NaN when ∫‖w_u‖² = 0.
    pub l2_gain: f64,
    /// Integration counts.
    pub stats: StepStats,
    /// The figures of the switching, for runs with events or Filippov sliding
    /// (docs/method.md §17.7); absent otherwise.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub sliding: Option<SlidingMetrics>,
}

/// Figures of an event-driven run (docs/method.md §9, §17.7).
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct SlidingMetrics {
    /// The treatment the run had (`events` or `filippov`).
    pub treatment: Discontinuities,
    /// First time at which every channel slides (the end of the reaching phase); `None`
    /// when the run never slides on all channels. 0 for an integral sliding mode above its
    /// gain bound: no reaching phase.
    pub reaching_time: Option<f64>,
    /// Fraction of the run during which every channel slides.
    pub sliding_fraction: f64,
    /// Crossings of a switching surface (the held value changed sides).
    pub switchings: u64,
    /// Entries of a channel into sliding (including at the start).
    pub sliding_entries: u64,
    /// Exits of a channel from sliding.
    pub sliding_exits: u64,
    /// Jumps of the signals and of the controller's schedule stepped to exactly.
    pub time_events: u64,
    /// Closed-loop evaluations spent on the equivalent control and the switching
    /// functions (beyond the integrator's `rhs_evals`).
    pub extra_evaluations: u64,
}

#[derive(Clone, Copy)]
struct Point<T: Scalar, const N: usize, const M: usize> {
    t: T,
    error: SVector<T, N>,
    command: SVector<T, M>,
    sliding_sq: T,
    z_sq: T,
    w_sq: T,
    command_sq: T,
    over: bool,
}

/// Accumulates [`Metrics`] step by step without allocating.
#[derive(Clone)]
pub struct MetricsAccumulator<T: Scalar, const N: usize, const M: usize> {
    t0: T,
    limit: Option<T>,
    output_weight: T,
    last: Option<Point<T, N, M>>,
    iae: SVector<T, N>,
    ise: SVector<T, N>,
    max_abs: SVector<T, N>,
    peak_command: T,
    command_energy: T,
    time_over: T,
    variation: T,
    sliding_sq: T,
    sliding_sup: T,
    z_energy: T,
    w_energy: T,
    sliding: Option<SlidingMetrics>,
    chatter: HighPassRms<T, M>,
    settle_from: T,
    peak_settled: T,
    energy_settled: T,
}

impl<T: Scalar, const N: usize, const M: usize> MetricsAccumulator<T, N, M> {
    /// A fresh accumulator for a run starting at `t0`, with the actuator limit and the
    /// output weight ρ of z = (u0, ρ e).
    pub fn new(t0: T, limit: Option<T>, output_weight: T) -> Self {
        MetricsAccumulator {
            t0,
            limit,
            output_weight,
            last: None,
            iae: SVector::zeros(),
            ise: SVector::zeros(),
            max_abs: SVector::zeros(),
            peak_command: T::zero(),
            command_energy: T::zero(),
            time_over: T::zero(),
            variation: T::zero(),
            sliding_sq: T::zero(),
            sliding_sup: T::zero(),
            z_energy: T::zero(),
            w_energy: T::zero(),
            sliding: None,
            chatter: HighPassRms::new(t0, CHATTER_CUTOFF_HZ, SETTLE_AFTER),
            settle_from: t0 + crate::scalar::lit(SETTLE_AFTER),
            peak_settled: T::zero(),
            energy_settled: T::zero(),
        }
    }

    /// Sets the figures of the switching of an event-driven run.
    pub fn set_sliding(&mut self, sliding: SlidingMetrics) {
        self.sliding = Some(sliding);
    }

    /// Adds the instant t (non-decreasing) to the figures.
    #[inline(always)]
    pub fn record<const P: usize>(
        &mut self,
        t: T,
        error: &SVector<T, N>,
        command: &SVector<T, M>,
        nominal: &SVector<T, M>,
        sliding: &SVector<T, M>,
        unmatched: &SVector<T, P>,
    ) {
        let rho2 = self.output_weight * self.output_weight;
        let command_abs = command.amax();
        let point = Point {
            t,
            error: *error,
            command: *command,
            sliding_sq: sliding.norm_squared(),
            z_sq: nominal.norm_squared() + error.norm_squared() * rho2,
            w_sq: unmatched.norm_squared(),
            command_sq: command.norm_squared(),
            over: self.limit.is_some_and(|l| command_abs > l),
        };
        self.max_abs = self.max_abs.zip_map(error, |m, e| m.max(e.abs()));
        self.peak_command = self.peak_command.max(command_abs);
        self.sliding_sup = self.sliding_sup.max(sliding.amax());
        self.chatter.record(t, command);
        if t >= self.settle_from {
            self.peak_settled = self.peak_settled.max(command_abs);
        }
        if let Some(prev) = self.last {
            let dt = t - prev.t;
            let half = dt * crate::scalar::lit(0.5);
            self.iae += (prev.error.abs() + error.abs()) * half;
            self.ise += (prev.error.component_mul(&prev.error) + error.component_mul(error)) * half;
            let energy = (prev.command_sq + point.command_sq) * half;
            self.command_energy += energy;
            if prev.t >= self.settle_from {
                self.energy_settled += energy;
            }
            self.sliding_sq += (prev.sliding_sq + point.sliding_sq) * half;
            self.z_energy += (prev.z_sq + point.z_sq) * half;
            self.w_energy += (prev.w_sq + point.w_sq) * half;
            self.time_over += match (prev.over, point.over) {
                (true, true) => dt,
                (false, false) => T::zero(),
                _ => half,
            };
            self.variation += (command - prev.command).abs().sum();
        }
        self.last = Some(point);
    }

    /// The figures for the run so far.
    pub fn finish(&self, stats: StepStats) -> Metrics {
        let end = self.last.map_or(self.t0, |p| p.t);
        let duration = to_f64(end - self.t0);
        let per_second = |v: T| {
            if duration > 0.0 {
                to_f64(v) / duration
            } else {
                0.0
            }
        };
        let w = to_f64(self.w_energy);
        let (chatter, chatter_settled) = self.chatter.rms();
        // The settled figures exist only for a run that reached t0 + SETTLE_AFTER.
        let reached = self.last.is_some_and(|p| p.t > self.settle_from);
        let settled = |v: f64| reached.then_some(v);
        Metrics {
            duration,
            errors: (0..N)
                .map(|i| ErrorMetrics {
                    rms: per_second(self.ise[i]).sqrt(),
                    max_abs: to_f64(self.max_abs[i]),
                    iae: to_f64(self.iae[i]),
                    ise: to_f64(self.ise[i]),
                })
                .collect(),
            peak_command: to_f64(self.peak_command),
            command_energy: to_f64(self.command_energy),
            peak_command_settled: settled(to_f64(self.peak_settled)),
            command_energy_settled: settled(to_f64(self.energy_settled)),
            time_over_limit: to_f64(self.time_over),
            command_variation_per_s: per_second(self.variation),
            command_chatter_rms: chatter,
            command_chatter_rms_settled: settled(chatter_settled),
            sup_abs_sliding: to_f64(self.sliding_sup),
            rms_sliding: per_second(self.sliding_sq).sqrt(),
            output_energy: to_f64(self.z_energy),
            disturbance_energy: w,
            l2_gain: if w > 0.0 {
                (to_f64(self.z_energy) / w).sqrt()
            } else {
                f64::NAN
            },
            stats,
            sliding: self.sliding,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::{Vector1, Vector2};

    #[test]
    fn sine_error_has_rms_one_over_sqrt_two() {
        // e = sin t over [0, 2π]: RMS 1/√2, IAE 4, ISE π; v = 2: energy 8π, never over 3.
        let mut acc = MetricsAccumulator::<f64, 2, 1>::new(0.0, Some(3.0), 1.0);
        let n = 20_000;
        for k in 0..=n {
            let t = 2.0 * std::f64::consts::PI * k as f64 / n as f64;
            let e = Vector2::new(t.sin(), 0.0);
            acc.record(
                t,
                &e,
                &Vector1::new(2.0),
                &Vector1::zeros(),
                &Vector1::new(0.0),
                &Vector1::new(t.sin()),
            );
        }
        let m = acc.finish(StepStats::default());
        assert!((m.errors[0].rms - 0.5_f64.sqrt()).abs() < 1e-7);
        assert!((m.errors[0].iae - 4.0).abs() < 1e-6);
        assert!((m.errors[0].ise - std::f64::consts::PI).abs() < 1e-6);
        assert!((m.command_energy - 8.0 * std::f64::consts::PI).abs() < 1e-9);
        assert_eq!(m.time_over_limit, 0.0);
        assert_eq!(m.command_variation_per_s, 0.0);
        // z = e, w = sin: the gain is exactly 1.
        assert!((m.l2_gain - 1.0).abs() < 1e-9);
    }

    /// The settled figures count only t ≥ t0 + 1 s: a command 5 for t < 1 s and 2 after
    /// has peak 2 and energy 4·(T − 1) there, against peak 5 and 25 + 4(T − 1) (up to
    /// the one step of the jump) on the whole run.
    #[test]
    fn settled_figures_leave_out_the_first_second() {
        let mut acc = MetricsAccumulator::<f64, 1, 1>::new(0.0, None, 1.0);
        let z = Vector1::zeros();
        let h = 1e-3;
        for k in 0..=3000 {
            let t = k as f64 * h;
            let v = if t < 1.0 { 5.0 } else { 2.0 };
            acc.record(t, &z, &Vector1::new(v), &z, &z, &z);
        }
        let m = acc.finish(StepStats::default());
        assert_eq!((m.peak_command, m.peak_command_settled), (5.0, Some(2.0)));
        let energy = m.command_energy_settled.unwrap();
        assert!((energy - 4.0 * 2.0).abs() < 4.0 * h + 1e-9);
        assert!((m.command_energy - (25.0 + 8.0)).abs() < 21.0 * h);
        // The jump at 1 s is the only high-frequency content; it is past by 3 s.
        assert!(m.command_chatter_rms > 0.0 && m.command_chatter_rms_settled.unwrap() < 0.1);
    }

    #[test]
    fn time_over_limit_and_variation_count_a_jump() {
        let mut acc = MetricsAccumulator::<f64, 1, 1>::new(0.0, Some(1.0), 1.0);
        let z = Vector1::zeros();
        acc.record(0.0, &z, &Vector1::new(0.0), &z, &z, &z);
        acc.record(1.0, &z, &Vector1::new(2.0), &z, &z, &z);
        acc.record(3.0, &z, &Vector1::new(2.0), &z, &z, &z);
        let m = acc.finish(StepStats::default());
        assert_eq!(m.time_over_limit, 0.5 + 2.0);
        assert_eq!(m.command_variation_per_s, 2.0 / 3.0);
        assert!(m.l2_gain.is_nan());
    }
}

//! The plan of the empirical runs: which disturbances, how long, which windows.

use std::f64::consts::TAU;

use ismh::hinf::norm::StateSpace;
use ismh::sim::signal::{BandLimitedNoise, BandLimitedNoiseParams};
use ismh::Signal;
use ismh_controllers::certificate::{closed_loop_gain, closed_loop_system};
use ismh_controllers::IsmhFjrParams;
use toml::Value::Float;

use ismh_scenario::{CliError, Result};

use super::render::on_off;
use super::{CertifyOptions, SignalKind};
use crate::variant::{string, table};

/// Sines in the band-limited noise of the empirical runs (each costs as much as the
/// rest of the right-hand side, so fewer than the signal's default of 64).
pub(super) const NOISE_COMPONENTS: i64 = 32;

/// One planned simulation.
pub(super) struct Job {
    pub(super) key: String,
    pub(super) signal: String,
    pub(super) kind: SignalKind,
    pub(super) frequency: Option<f64>,
    pub(super) hinf_on: bool,
    pub(super) horizon: f64,
    pub(super) output_interval: f64,
    pub(super) table: toml::Value,
    pub(super) window: Option<[f64; 2]>,
    pub(super) true_norm: f64,
    pub(super) gain_at_frequency: Option<f64>,
}

/// The longest run with a sine at the peak frequency (s).
const LONGEST: f64 = 60.0;

/// The frequency the runs are scaled to: the peak frequency ω* of the matching linear
/// model, or 0.25 rad/s for a peak at (or near) ω = 0 — a constant or a step would not
/// do, since with exact derivatives x4 depends on w_u itself, so w_u must be continuous
/// and start at 0 for x(t0) = 0.
fn probe_frequency(peak: f64) -> f64 {
    if peak.is_finite() && peak > 0.25 {
        peak
    } else {
        0.25
    }
}

/// What the runs of one H∞ setting share: the switch, the matching linear model and its
/// norm, the settings.
struct Planner<'a> {
    hinf_on: bool,
    /// `on` or `off`, for the keys.
    on: &'static str,
    sys: StateSpace,
    true_norm: f64,
    options: &'a CertifyOptions,
    /// The scenario's output interval (for the runs without a steady-state window).
    default_output: f64,
}

/// The runs for one H∞ setting: sines at ω*, 1 rad/s and 4ω*, a chirp 0.2ω* → 4ω* and
/// noise below 4ω* (ω* the peak frequency of the matching linear model, at least 0.25).
pub(super) fn plan(
    params: &IsmhFjrParams<f64>,
    rho: f64,
    hinf_on: bool,
    options: &CertifyOptions,
    default_output: f64,
) -> Result<Vec<Job>> {
    let sys = closed_loop_system(params, rho, params.derivatives, hinf_on)?;
    let norm = closed_loop_gain(params, rho, params.derivatives, hinf_on)?;
    let planner = Planner {
        hinf_on,
        on: on_off(hinf_on),
        sys,
        true_norm: norm.value,
        options,
        default_output,
    };
    let scale = probe_frequency(norm.peak_frequency);
    let mut jobs = vec![planner.peak_sine(scale)?];
    for omega in [1.0, 4.0 * scale] {
        jobs.push(planner.sine_over_horizon(omega)?);
    }
    jobs.push(planner.chirp(scale));
    jobs.push(planner.noise(scale)?);
    Ok(jobs)
}

impl Planner<'_> {
    /// A run of this H∞ setting with no frequency, window or ‖G(jω)‖.
    fn job(
        &self,
        key: String,
        signal: String,
        kind: SignalKind,
        horizon: f64,
        output_interval: f64,
        table: toml::Value,
    ) -> Job {
        Job {
            key,
            signal,
            kind,
            frequency: None,
            hinf_on: self.hinf_on,
            horizon,
            output_interval,
            table,
            window: None,
            true_norm: self.true_norm,
            gain_at_frequency: None,
        }
    }

    /// w_u = sin ωt over `horizon`, recorded at P/400, with its ‖G(jω)‖.
    fn sine(&self, omega: f64, horizon: f64, window: Option<[f64; 2]>) -> Result<Job> {
        let period = TAU / omega;
        let on = self.on;
        let table = table(&[
            ("type", string("sine")),
            ("amplitude", Float(1.0)),
            ("frequency", Float(omega)),
        ]);
        Ok(Job {
            frequency: Some(omega),
            window,
            gain_at_frequency: Some(self.sys.gain_at(omega)?),
            ..self.job(
                format!("sine_{omega:.4}_{on}"),
                format!("sine, {omega:.4} rad/s"),
                SignalKind::Sine,
                horizon,
                period / 400.0,
                table,
            )
        })
    }

    /// The peak sine: `periods` periods (at most [`LONGEST`]; then as many as fit, at
    /// least 2), steady state over the last `window_periods` of them (half of them when
    /// shortened).
    fn peak_sine(&self, omega: f64) -> Result<Job> {
        let period = TAU / omega;
        let options = self.options;
        let (periods, window_periods) = if options.periods as f64 * period <= LONGEST {
            (options.periods as f64, options.window_periods as f64)
        } else {
            let periods = (LONGEST / period).floor().max(2.0);
            (periods, (periods / 2.0).floor())
        };
        let horizon = periods * period;
        let window = [horizon - window_periods * period, horizon];
        self.sine(omega, horizon, Some(window))
    }

    /// A sine over the `horizon` of the settings, with a steady-state window when a
    /// whole period fits in its second half (then the run ends on a whole period and
    /// the window is the last whole periods of that half).
    fn sine_over_horizon(&self, omega: f64) -> Result<Job> {
        let h = self.options.horizon;
        let period = TAU / omega;
        let whole = ((h / 2.0) / period).floor();
        if whole >= 1.0 {
            let horizon = (h / period).floor() * period;
            self.sine(omega, horizon, Some([horizon - whole * period, horizon]))
        } else {
            self.sine(omega, h, None)
        }
    }

    /// A linear chirp 0.2ω* → 4ω* over the horizon.
    fn chirp(&self, scale: f64) -> Job {
        let h = self.options.horizon;
        let (w0, w1) = (0.2 * scale, 4.0 * scale);
        self.job(
            format!("chirp_{}", self.on),
            format!("chirp {w0:.3} → {w1:.3} rad/s over {h} s"),
            SignalKind::Chirp,
            h,
            self.default_output,
            table(&[
                ("type", string("chirp")),
                ("amplitude", Float(1.0)),
                ("start_frequency", Float(w0)),
                ("end_frequency", Float(w1)),
                ("duration", Float(h)),
            ]),
        )
    }

    /// Band-limited noise below 4ω* over the horizon. The noise n(t) does not vanish at
    /// t = 0; with exact derivatives x4(t0) would be −k_dc n(0)/(k m) ≠ 0. An in-band
    /// cosine −n(0) cos(ω_c t/2) cancels it, so w_u(0) = 0 and the run starts from
    /// x(t0) = 0 with both derivative models.
    fn noise(&self, scale: f64) -> Result<Job> {
        let h = self.options.horizon;
        let w1 = 4.0 * scale;
        let noise_seed = self.options.noise_seed;
        let seed = i64::try_from(noise_seed).map_err(|_| {
            CliError::Usage(format!(
                "certify: noise seed {noise_seed} is too large for a scenario file (at most {})",
                i64::MAX
            ))
        })?;
        let n0 = BandLimitedNoise::new(BandLimitedNoiseParams {
            amplitude: 1.0,
            cutoff: w1,
            seed: noise_seed,
            components: NOISE_COMPONENTS as usize,
        })
        .value(0.0);
        let noise = table(&[
            ("type", string("band_limited_noise")),
            ("amplitude", Float(1.0)),
            ("cutoff", Float(w1)),
            ("seed", toml::Value::Integer(seed)),
            ("components", toml::Value::Integer(NOISE_COMPONENTS)),
        ]);
        let cancel = table(&[
            ("type", string("sine")),
            ("amplitude", Float(-n0)),
            ("frequency", Float(0.5 * w1)),
            ("phase", Float(0.5 * std::f64::consts::PI)),
        ]);
        Ok(self.job(
            format!("noise_{}", self.on),
            format!("noise < {w1:.3} rad/s, seed {seed}, {NOISE_COMPONENTS} sines, w(0) = 0"),
            SignalKind::Noise,
            h,
            self.default_output,
            table(&[
                ("type", string("sum")),
                ("terms", toml::Value::Array(vec![noise, cancel])),
            ]),
        ))
    }
}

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

#[cfg(test)]
mod tests {
    use super::*;
    use ismh_scenario::registry::SignalPlugin;

    const DEFAULT_OUTPUT: f64 = 1e-3;

    fn params() -> IsmhFjrParams<f64> {
        IsmhFjrParams::paper_sim1()
    }

    fn close(a: f64, b: f64) -> bool {
        (a - b).abs() <= 1e-12 * a.abs().max(b.abs()).max(1.0)
    }

    /// The plan for one setting and the norm of the model it is planned for.
    fn planned(options: &CertifyOptions, hinf_on: bool) -> (Vec<Job>, f64, f64) {
        let p = params();
        let norm = closed_loop_gain(&p, 1.0, p.derivatives, hinf_on).unwrap();
        let jobs = plan(&p, 1.0, hinf_on, options, DEFAULT_OUTPUT).unwrap();
        (jobs, norm.peak_frequency, norm.value)
    }

    /// The signal of a job, built from its table as the scenario file builds it.
    fn signal(job: &Job) -> ismh::sim::signal::BoxedSignal<f64> {
        let plugin: Box<dyn SignalPlugin> = job.table.clone().try_into().unwrap();
        plugin.build().unwrap()
    }

    #[test]
    fn five_runs_per_setting_scaled_to_the_peak_frequency() {
        let options = CertifyOptions::default();
        for hinf_on in [true, false] {
            let (jobs, peak, norm) = planned(&options, hinf_on);
            let kinds: Vec<SignalKind> = jobs.iter().map(|j| j.kind).collect();
            use SignalKind::{Chirp, Noise, Sine};
            assert_eq!(kinds, [Sine, Sine, Sine, Chirp, Noise]);
            assert!(jobs
                .iter()
                .all(|j| j.hinf_on == hinf_on && j.true_norm == norm));
            let frequencies: Vec<Option<f64>> = jobs.iter().map(|j| j.frequency).collect();
            assert_eq!(
                frequencies,
                [Some(peak), Some(1.0), Some(4.0 * peak), None, None]
            );
            // At the peak frequency ‖G(jω*)‖ is the norm (what `find_peak_run` relies on).
            let at_peak = jobs[0].gain_at_frequency.unwrap();
            assert!((at_peak - norm).abs() <= 1e-9 * norm, "{at_peak} vs {norm}");
            for j in &jobs[1..3] {
                assert!(j.gain_at_frequency.unwrap() < norm);
            }
        }
        let (on, _, _) = planned(&options, true);
        let (off, _, _) = planned(&options, false);
        let mut keys: Vec<&str> = on.iter().chain(&off).map(|j| j.key.as_str()).collect();
        keys.sort_unstable();
        keys.dedup();
        assert_eq!(keys.len(), 10, "every run has its own key");
    }

    #[test]
    fn the_peak_sine_runs_the_periods_and_measures_the_last_window_periods() {
        for (periods, window_periods) in [(20, 10), (6, 3), (9, 1)] {
            let options = CertifyOptions {
                periods,
                window_periods,
                ..CertifyOptions::default()
            };
            let (jobs, peak, _) = planned(&options, true);
            let period = TAU / peak;
            let sine = &jobs[0];
            assert!(close(sine.horizon, periods as f64 * period));
            let [a, b] = sine.window.unwrap();
            assert!(close(b, sine.horizon));
            assert!(close(b - a, window_periods as f64 * period));
            assert!(close(sine.output_interval, period / 400.0));
        }
    }

    #[test]
    fn a_peak_sine_longer_than_a_minute_is_cut_to_whole_periods_within_it() {
        let options = CertifyOptions {
            periods: 1000,
            window_periods: 10,
            ..CertifyOptions::default()
        };
        let (jobs, peak, _) = planned(&options, true);
        let period = TAU / peak;
        let sine = &jobs[0];
        let n = (sine.horizon / period).round();
        assert!(close(sine.horizon, n * period));
        assert!(sine.horizon <= LONGEST && sine.horizon + period > LONGEST);
        let [a, b] = sine.window.unwrap();
        assert!(close(b - a, (n / 2.0).floor() * period));
    }

    #[test]
    fn other_sines_end_on_whole_periods_with_a_window_in_the_second_half() {
        for horizon in [6.0, 2.0, 20.0] {
            let options = CertifyOptions {
                horizon,
                ..CertifyOptions::default()
            };
            let (jobs, _, _) = planned(&options, false);
            for sine in &jobs[1..3] {
                let period = TAU / sine.frequency.unwrap();
                match sine.window {
                    None => {
                        assert!(
                            period > horizon / 2.0,
                            "a whole period fits in the second half"
                        );
                        assert_eq!(sine.horizon, horizon);
                    }
                    Some([a, b]) => {
                        let n = (sine.horizon / period).round();
                        assert!(close(sine.horizon, n * period));
                        assert!(sine.horizon <= horizon && sine.horizon + period > horizon);
                        let whole = ((b - a) / period).round();
                        assert!(close(b - a, whole * period) && close(b, sine.horizon));
                        assert!(whole >= 1.0 && whole * period <= horizon / 2.0);
                        assert!((whole + 1.0) * period > horizon / 2.0);
                    }
                }
            }
            for j in &jobs[3..] {
                assert_eq!((j.horizon, j.window), (horizon, None));
                assert_eq!(j.output_interval, DEFAULT_OUTPUT);
            }
        }
    }

    #[test]
    fn the_chirp_and_the_noise_are_the_planned_signals_and_start_at_zero() {
        let options = CertifyOptions::default();
        let (jobs, peak, _) = planned(&options, true);
        let (chirp, noise) = (signal(&jobs[3]), signal(&jobs[4]));
        // Both start at w_u(0) = 0 (x(t0) = 0 with either derivative model).
        assert!(chirp.value(0.0).abs() < 1e-12);
        assert!(noise.value(0.0).abs() < 1e-12, "{}", noise.value(0.0));
        // The noise without its cancelling cosine does not.
        let n0 = BandLimitedNoise::new(BandLimitedNoiseParams {
            amplitude: 1.0,
            cutoff: 4.0 * peak,
            seed: options.noise_seed,
            components: NOISE_COMPONENTS as usize,
        })
        .value(0.0);
        assert!(n0.abs() > 1e-3);
        // The cancelling cosine is in band: half the cutoff.
        let t = 0.37;
        let cosine = -n0 * (0.5 * 4.0 * peak * t).cos();
        let bare = BandLimitedNoise::new(BandLimitedNoiseParams {
            amplitude: 1.0,
            cutoff: 4.0 * peak,
            seed: options.noise_seed,
            components: NOISE_COMPONENTS as usize,
        })
        .value(t);
        assert!((noise.value(t) - (bare + cosine)).abs() < 1e-12);
    }

    #[test]
    fn a_seed_beyond_the_scenario_file_integers_is_a_usage_error() {
        let options = CertifyOptions {
            noise_seed: u64::MAX,
            ..CertifyOptions::default()
        };
        let p = params();
        match plan(&p, 1.0, true, &options, DEFAULT_OUTPUT) {
            Err(CliError::Usage(message)) => assert!(message.contains("noise seed"), "{message}"),
            other => panic!("expected a usage error, got {:?}", other.map(|j| j.len())),
        }
    }
}

//! The plan of the empirical runs: which disturbances, how long, which windows.

use ismh::sim::signal::{BandLimitedNoise, BandLimitedNoiseParams};
use ismh::Signal;
use ismh_controllers::certificate::{closed_loop_gain, closed_loop_system};
use ismh_controllers::IsmhFjrParams;

use ismh_scenario::{CliError, Result};

use super::{CertifyOptions, SignalKind};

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

pub(super) fn table(entries: &[(&str, toml::Value)]) -> toml::Value {
    toml::Value::Table(
        entries
            .iter()
            .map(|(k, v)| (k.to_string(), v.clone()))
            .collect(),
    )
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
    let f = toml::Value::Float;
    let s = |v: &str| toml::Value::String(v.to_string());
    let sys = closed_loop_system(params, rho, params.derivatives, hinf_on)?;
    let norm = closed_loop_gain(params, rho, params.derivatives, hinf_on)?;
    let peak = norm.peak_frequency;
    let two_pi = 2.0 * std::f64::consts::PI;
    let on = if hinf_on { "on" } else { "off" };
    let mut jobs = Vec::new();
    let sine_job = |omega: f64, horizon: f64, window: Option<[f64; 2]>| -> Result<Job> {
        let period = two_pi / omega;
        Ok(Job {
            key: format!("sine_{omega:.4}_{on}"),
            signal: format!("sine, {omega:.4} rad/s"),
            kind: SignalKind::Sine,
            frequency: Some(omega),
            hinf_on,
            horizon,
            output_interval: period / 400.0,
            table: table(&[
                ("type", s("sine")),
                ("amplitude", f(1.0)),
                ("frequency", f(omega)),
            ]),
            window,
            true_norm: norm.value,
            gain_at_frequency: Some(sys.gain_at(omega)?),
        })
    };
    // The peak sine: `periods` periods (at most 60 s), steady state over the last
    // `window_periods` of them. A peak at (or near) ω = 0 is probed at 0.25 rad/s: a
    // constant or a step would not do, since with exact derivatives x4 depends on w_u
    // itself, so w_u must be continuous and start at 0 for x(t0) = 0.
    const LONGEST: f64 = 60.0;
    let scale = if peak.is_finite() && peak > 0.25 {
        peak
    } else {
        0.25
    };
    let omega = scale;
    let period = two_pi / omega;
    if options.periods as f64 * period <= LONGEST {
        let horizon = options.periods as f64 * period;
        let window = [horizon - options.window_periods as f64 * period, horizon];
        jobs.push(sine_job(omega, horizon, Some(window))?);
    } else {
        let periods = (LONGEST / period).floor().max(2.0);
        let horizon = periods * period;
        let window = [horizon - (periods / 2.0).floor() * period, horizon];
        jobs.push(sine_job(omega, horizon, Some(window))?);
    }
    // Other sines over `horizon`, with a steady-state window when a whole period fits
    // in its second half.
    let h = options.horizon;
    for omega in [1.0, 4.0 * scale] {
        let period = two_pi / omega;
        let whole = ((h / 2.0) / period).floor();
        let job = if whole >= 1.0 {
            // End on a whole period; the window is the last `whole` periods.
            let horizon = (h / period).floor() * period;
            sine_job(omega, horizon, Some([horizon - whole * period, horizon]))?
        } else {
            sine_job(omega, h, None)?
        };
        jobs.push(job);
    }
    let (w0, w1) = (0.2 * scale, 4.0 * scale);
    jobs.push(Job {
        key: format!("chirp_{on}"),
        signal: format!("chirp {w0:.3} → {w1:.3} rad/s over {h} s"),
        kind: SignalKind::Chirp,
        frequency: None,
        hinf_on,
        horizon: h,
        output_interval: default_output,
        table: table(&[
            ("type", s("chirp")),
            ("amplitude", f(1.0)),
            ("start_frequency", f(w0)),
            ("end_frequency", f(w1)),
            ("duration", f(h)),
        ]),
        window: None,
        true_norm: norm.value,
        gain_at_frequency: None,
    });
    let seed = i64::try_from(options.noise_seed).map_err(|_| {
        CliError::Usage(format!(
            "certify: noise seed {} is too large for a scenario file (at most {})",
            options.noise_seed,
            i64::MAX
        ))
    })?;
    // The noise n(t) does not vanish at t = 0; with exact derivatives x4(t0) would be
    // −k_dc n(0)/(k m) ≠ 0. An in-band cosine −n(0) cos(ω_c t/2) cancels it, so w_u(0) = 0
    // and the run starts from x(t0) = 0 with both derivative models.
    let n0 = BandLimitedNoise::new(BandLimitedNoiseParams {
        amplitude: 1.0,
        cutoff: w1,
        seed: options.noise_seed,
        components: NOISE_COMPONENTS as usize,
    })
    .value(0.0);
    jobs.push(Job {
        key: format!("noise_{on}"),
        signal: format!("noise < {w1:.3} rad/s, seed {seed}, {NOISE_COMPONENTS} sines, w(0) = 0"),
        kind: SignalKind::Noise,
        frequency: None,
        hinf_on,
        horizon: h,
        output_interval: default_output,
        table: table(&[
            ("type", s("sum")),
            (
                "terms",
                toml::Value::Array(vec![
                    table(&[
                        ("type", s("band_limited_noise")),
                        ("amplitude", f(1.0)),
                        ("cutoff", f(w1)),
                        ("seed", toml::Value::Integer(seed)),
                        ("components", toml::Value::Integer(NOISE_COMPONENTS)),
                    ]),
                    table(&[
                        ("type", s("sine")),
                        ("amplitude", f(-n0)),
                        ("frequency", f(0.5 * w1)),
                        ("phase", f(0.5 * std::f64::consts::PI)),
                    ]),
                ]),
            ),
        ]),
        window: None,
        true_norm: norm.value,
        gain_at_frequency: None,
    });
    Ok(jobs)
}

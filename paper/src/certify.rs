//! `ismh certify`: what a scenario's gains guarantee, and whether the guarantee means
//! anything for the controller as it runs.
//!
//! For every scenario: the ISM gain conditions of its controller (spec §2, \[11\]; for
//! Cao–Xu \[63\]) with their margins. For an `ismh_fjr` scenario also the H∞ certificate
//! of the certificate specification and the L2 gain w_u → z, z = (u0, ρx), three ways:
//!
//! 1. **Certified** — the smallest γ at the weight ρ certified by the exact HJI test and
//!    by the paper's sufficient \[49\] ([`smallest_gamma`]), with inf γ/ρ and the feasible
//!    ρ range, and the full certificate ([`FjrCertificate`]) at the scenario's own
//!    (γ, β2, β5) and a penalty ε.
//! 2. **True** — the H∞ norm of the linear closed loop on the ideal sliding manifold
//!    ([`closed_loop_gain`], Hamiltonian iteration), cross-checked by a frequency sweep,
//!    for both derivative models (exact: the error system \[35\]–\[36\]; nominal: the
//!    system in (x1, x2, x3, x̂4) the realisable controller actually runs, certificate
//!    specification, last section) and with the H∞ term on and off. The certificate is
//!    a statement about the exact model.
//! 3. **Empirical** — γ̂ = ‖z‖₂/‖w_u‖₂ from simulations of the scenario from rest with
//!    q_d = 0 (so every error starts at 0, x(t0) = 0) and w_m = 0, for several w_u: a
//!    sine at the peak frequency ω* of the matching linear model (20 periods), and over
//!    6 s sines at 1 rad/s and 4ω*, a chirp 0.2ω* → 4ω* and band-limited noise below 4ω*
//!    (32 sines; an in-band cosine cancels its value at t = 0, since with exact
//!    derivatives x4(t0) depends on w_u(t0)), each with the H∞ term on and off. The
//!    simulation runs the scenario's controller with its derivative model, so its γ̂ is
//!    compared with the true norm of that model. γ̂ over the whole run from x(0) = 0
//!    (accumulated at every integration step) can never exceed the true norm; for sines
//!    the steady-state gain over the last whole periods (after transients) is also
//!    measured, from the recorded trajectory on an output grid of P/400 (trapezoidal
//!    rule, [`windowed_gain`]), which approaches ‖G(jω)‖ and, at ω*, the norm itself.
//!    The runs go on as many threads as the machine has.
//!
//! The variants are made from the scenario text with [`Scenario::parse_toml_with`]:
//! `reference = {type = "constant", value = 0.0}`, `disturbances.matched = []`, one
//! unmatched signal, `simulation.start = 0`, `initial_state = []`, `output_weight = ρ`,
//! and `controller.hinf_from = 0` (on) or `1e12` (off). The integrator is the
//! scenario's own unless [`CertifyOptions::step`] replaces it by RK4 at that step.
//!
//! # Example
//! ```no_run
//! use ismh_paper::certify::{certify, render_text, CertifyOptions};
//! use ismh_scenario::scenario::load_all;
//!
//! let loaded = load_all(&["scenarios/paper_sim1_ismh.toml".into()])?;
//! let cert = certify(&loaded[0], &CertifyOptions::default())?;
//! println!("{}", render_text(&cert));
//! # Ok::<(), ismh_scenario::CliError>(())
//! ```

use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::Mutex;

use ismh::hinf::norm::StateSpace;
use ismh::sim::signal::{BandLimitedNoise, BandLimitedNoiseParams};
use ismh::{Condition, Signal};
use ismh_controllers::certificate::{
    closed_form_gain, closed_loop_gain, closed_loop_system, feasible_rho_limit,
    infimum_gamma_over_rho, smallest_gamma, CertificateTest, FjrCertificate, GammaSearch,
};
use ismh_controllers::{DerivativeModel, IsmhFjrParams};
use ismh_plants::FlexibleJointRobot;
use serde::Serialize;

use ismh_scenario::dynrun::DynRun;
use ismh_scenario::registry::{downcast_controller, downcast_plant, DisturbanceBounds};
use ismh_scenario::scenario::{LoadedScenario, Scenario};
use ismh_scenario::{CliError, Result};

/// Settings of [`certify`].
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct CertifyOptions {
    /// Output weight ρ of z = (u0, ρx); `None`: the scenario's
    /// `simulation.output_weight`.
    pub rho: Option<f64>,
    /// Penalty ε of F = ε‖x‖² at which the certificate of the scenario's own
    /// (γ, β2, β5) is evaluated (default 0.05, the certificate specification's feasible
    /// point). The γ searches do not use it (they take ε → 0⁺).
    pub epsilon: f64,
    /// Run the simulations (the empirical γ̂); without them only the analysis is done.
    pub simulate: bool,
    /// Integration step of the simulations: RK4 at this step replaces the scenario's
    /// integrator. `None` keeps the scenario's integrator (the paper's RK4 at 10⁻⁵ s).
    /// With the sign law the chattering of u1 adds O((β4/(2J))·hΓ/J)² to ‖z‖², so a
    /// coarse step raises γ̂ slightly; RK4 needs h·|λ_max| < 2.78 (λ_max ≈ −6.3·10³ s⁻¹
    /// for the paper's gains, erratum E3).
    pub step: Option<f64>,
    /// Length of the runs with a sine at the peak frequency, in periods (default 20).
    pub periods: u32,
    /// Whole periods at the end of those runs over which the steady-state gain is
    /// measured (default 10).
    pub window_periods: u32,
    /// Length of the other runs in seconds (default 6).
    pub horizon: f64,
    /// Seed of the band-limited noise (default 1).
    pub noise_seed: u64,
}

impl Default for CertifyOptions {
    fn default() -> Self {
        CertifyOptions {
            rho: None,
            epsilon: 0.05,
            simulate: true,
            step: None,
            periods: 20,
            window_periods: 10,
            horizon: 6.0,
            noise_seed: 1,
        }
    }
}

impl CertifyOptions {
    /// Checks the settings.
    ///
    /// # Errors
    /// [`CliError::Usage`] naming the setting (`--rho`, `--epsilon`, `--step`, …).
    pub fn validate(&self) -> Result<()> {
        let bad = |what: &str, v: f64, want: &str| {
            Err(CliError::Usage(format!(
                "certify: {what} = {v} is invalid: it must be {want}"
            )))
        };
        if let Some(r) = self.rho {
            if !(r.is_finite() && r > 0.0) {
                return bad("--rho", r, "finite and > 0 (the weight ρ of z = (u0, ρx))");
            }
        }
        if !self.epsilon.is_finite() {
            return bad("--epsilon", self.epsilon, "finite");
        }
        if let Some(h) = self.step {
            if !(h.is_finite() && h > 0.0) {
                return bad("--step", h, "finite and > 0 (seconds)");
            }
        }
        if self.periods < 2 || self.window_periods == 0 || self.window_periods > self.periods / 2 {
            return Err(CliError::Usage(format!(
                "certify: periods = {} and window_periods = {} are invalid: need periods ≥ 2 \
                 and 1 ≤ window_periods ≤ periods/2 (the window must start after the \
                 transient)",
                self.periods, self.window_periods
            )));
        }
        if !(self.horizon.is_finite() && self.horizon > 0.0) {
            return bad("horizon", self.horizon, "finite and > 0 (seconds)");
        }
        Ok(())
    }
}

/// One gain condition with its verdict.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct GainCondition {
    /// Identifier (`gain_exact`, `gain_paper_11`, `gain_nominal_derivatives`).
    pub id: String,
    /// The inequality in words.
    pub statement: String,
    /// The value the gain must exceed.
    pub required: f64,
    /// The gain.
    pub actual: f64,
    /// actual − required.
    pub margin: f64,
    /// Whether it holds.
    pub holds: bool,
}

impl From<&Condition> for GainCondition {
    fn from(c: &Condition) -> Self {
        GainCondition {
            id: c.id.clone(),
            statement: c.statement.clone(),
            required: c.required,
            actual: c.actual,
            margin: c.margin(),
            holds: c.holds(),
        }
    }
}

/// The smallest certified γ by one test.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct GammaBound {
    /// The test.
    pub test: CertificateTest,
    /// The infimum of the certified γ at ρ over β2, β5, ε (`None` when no γ is
    /// certified at this ρ).
    pub smallest_gamma: Option<f64>,
    /// smallest_gamma/ρ.
    pub gamma_over_rho: Option<f64>,
    /// β2 and β5 at the infimum.
    pub beta2_beta5: Option<[f64; 2]>,
    /// inf γ/ρ over all ρ (reached as ρ → 0⁺).
    pub infimum_gamma_over_rho: Option<f64>,
    /// Some γ is certified exactly for ρ below this.
    pub feasible_rho_limit: f64,
    /// Why nothing is certified, when so.
    pub failure: Option<String>,
}

impl GammaBound {
    fn search(params: &IsmhFjrParams<f64>, rho: f64, test: CertificateTest) -> Result<Self> {
        let limit = feasible_rho_limit(params, test)?;
        let infimum = infimum_gamma_over_rho(params, test).ok();
        Ok(match smallest_gamma(params, rho, test) {
            Ok(GammaSearch {
                smallest_gamma,
                gamma_over_rho,
                beta2,
                beta5,
                ..
            }) => GammaBound {
                test,
                smallest_gamma: Some(smallest_gamma),
                gamma_over_rho: Some(gamma_over_rho),
                beta2_beta5: Some([beta2, beta5]),
                infimum_gamma_over_rho: infimum,
                feasible_rho_limit: limit,
                failure: None,
            },
            Err(e) => GammaBound {
                test,
                smallest_gamma: None,
                gamma_over_rho: None,
                beta2_beta5: None,
                infimum_gamma_over_rho: infimum,
                feasible_rho_limit: limit,
                failure: Some(e.to_string()),
            },
        })
    }
}

/// The true L2 gain w_u → z of one linear closed loop.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct TrueGain {
    /// Which derivative model the linear system describes.
    pub derivatives: DerivativeModel,
    /// Whether u0 (the H∞ term) is in the loop.
    pub hinf_on: bool,
    /// ‖T_{w_u→z}‖∞ by the Hamiltonian iteration.
    pub value: f64,
    /// Its peak frequency (rad/s).
    pub peak_frequency: f64,
    /// The proved upper bound of the iteration.
    pub upper_bound: f64,
    /// The largest σ_max(G(jω)) of the frequency sweep (1e-3 rad/s grid within 1 rad/s
    /// of the peak, plus 400 log-spaced points from 10⁻³ to 10⁴ rad/s).
    pub sweep_value: f64,
    /// Where the sweep found it.
    pub sweep_peak_frequency: f64,
    /// The slowest closed-loop decay rate min |Re λ| (1/s).
    pub slowest_decay: f64,
    /// The fastest closed-loop pole max |λ| (1/s): the stiffness.
    pub fastest_pole: f64,
}

/// The kind of disturbance of an empirical run.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum SignalKind {
    /// w_u = sin ωt.
    Sine,
    /// Linear sweep.
    Chirp,
    /// Band-limited noise.
    Noise,
}

/// One simulation and its empirical gain.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct EmpiricalGain {
    /// The disturbance, in words.
    pub signal: String,
    /// Its kind.
    pub kind: SignalKind,
    /// The sine's frequency (rad/s).
    pub frequency: Option<f64>,
    /// Whether the H∞ term was on.
    pub hinf_on: bool,
    /// The derivative model the simulated controller used (the scenario's).
    pub derivatives: DerivativeModel,
    /// Length of the run (s).
    pub horizon: f64,
    /// sup |w_u| of the signal.
    pub signal_bound: f64,
    /// Whether the ISM conditions hold for W_m = 0 and this W_u (so the ideal sliding
    /// motion, which the linear analysis assumes, is guaranteed).
    pub sliding_guaranteed: bool,
    /// γ̂ = (∫‖z‖²/∫‖w_u‖²)^½ over the whole run from x(0) = 0 (accumulated at every
    /// integration step).
    pub gamma_hat: f64,
    /// The steady-state window \[a, b\] (whole periods after the transient), for sines.
    pub steady_window: Option<[f64; 2]>,
    /// γ̂ over the window, from the recorded trajectory (trapezoidal rule on the
    /// output grid, P/400).
    pub steady_gamma_hat: Option<f64>,
    /// ‖G(jω)‖ of the matching linear model at the sine's frequency.
    pub gain_at_frequency: Option<f64>,
    /// ‖G‖∞ of the matching linear model (same derivative model, same H∞ switch).
    pub true_norm: f64,
    /// Right-hand-side evaluations of the run.
    pub rhs_evals: u64,
}

/// Erratum E8 in numbers: does the H∞ term change the gain w_u → z?
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct E8Summary {
    /// True gain, exact derivatives, u0 on / off.
    pub exact: [f64; 2],
    /// |on − off|/off for the exact model.
    pub exact_relative_change: f64,
    /// True gain, nominal derivatives, u0 on / off.
    pub nominal: [f64; 2],
    /// |on − off|/off for the nominal model.
    pub nominal_relative_change: f64,
    /// The exact-model gain is unchanged by u0 (relative change < 10⁻⁶).
    pub unchanged_exact: bool,
    /// Steady-state γ̂ of the peak sine, H∞ on / off (scenario's derivative model).
    pub empirical_peak: Option<[f64; 2]>,
    /// The finding in words.
    pub statement: String,
}

/// The H∞ part of a certificate (ismh_fjr only).
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct HinfReport {
    /// Output weight ρ.
    pub rho: f64,
    /// ε of the certificate at the scenario's point.
    pub epsilon: f64,
    /// The scenario's derivative model (what the simulated controller runs).
    pub derivatives: DerivativeModel,
    /// The certificate at the scenario's γ, β2, β5 (and β4, β6, gains).
    pub point: FjrCertificate,
    /// Smallest certified γ, exact test.
    pub exact: GammaBound,
    /// Smallest certified γ, paper's \[49\].
    pub paper49: GammaBound,
    /// The closed-form true gain of the exact model (certificate specification).
    pub closed_form_gain: f64,
    /// True gains: exact and nominal models, u0 on and off.
    pub true_gains: Vec<TrueGain>,
    /// Empirical gains (empty without simulations).
    pub empirical: Vec<EmpiricalGain>,
    /// Erratum E8.
    pub e8: E8Summary,
    /// The settings used (ρ and ε as given; step, periods, horizons of the runs).
    pub options: CertifyOptions,
}

impl HinfReport {
    /// The true gain of one model with u0 on or off.
    pub fn true_gain(&self, derivatives: DerivativeModel, hinf_on: bool) -> Option<&TrueGain> {
        self.true_gains
            .iter()
            .find(|g| g.derivatives == derivatives && g.hinf_on == hinf_on)
    }

    /// The empirical run with a sine at the peak frequency, u0 on or off.
    pub fn peak_run(&self, hinf_on: bool) -> Option<&EmpiricalGain> {
        self.empirical.iter().find(|e| {
            e.hinf_on == hinf_on
                && e.kind == SignalKind::Sine
                && e.steady_window.is_some()
                && e.gain_at_frequency
                    .is_some_and(|g| (g - e.true_norm).abs() <= 1e-9 * e.true_norm)
        })
    }
}

/// Everything `ismh certify` says about one scenario.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct ScenarioCertificate {
    /// The file.
    pub scenario: PathBuf,
    /// The scenario's name.
    pub name: String,
    /// The controller's `type`.
    pub controller: String,
    /// The scenario's disturbance bounds W_m, W_u.
    pub bounds: DisturbanceBounds,
    /// The ISM (or Cao–Xu) gain conditions for these bounds.
    pub conditions: Vec<GainCondition>,
    /// The H∞ certificate and gains (ismh_fjr only).
    pub hinf: Option<HinfReport>,
    /// Findings in words: what holds, what fails and by how much, what is empty.
    pub findings: Vec<String>,
}

/// The iSMH parameters of a scenario, or `None` for another controller.
pub fn ismh_params(scenario: &Scenario) -> Option<&IsmhFjrParams<f64>> {
    downcast_controller::<IsmhFjrParams<f64>>(scenario.controller.as_ref())
}

/// Whether [`certify`] with these options simulates this scenario (it does for the
/// controllers whose H∞ certificate it knows, unless told not to).
pub fn simulates(loaded: &LoadedScenario, options: &CertifyOptions) -> bool {
    options.simulate && ismh_params(&loaded.scenario).is_some()
}

fn poles_summary(sys: &StateSpace) -> Result<(f64, f64)> {
    let poles = sys.poles()?;
    let slowest = poles
        .iter()
        .map(|p| p.re.abs())
        .fold(f64::INFINITY, f64::min);
    let fastest = poles.iter().map(|p| p.norm()).fold(0.0, f64::max);
    Ok((slowest, fastest))
}

/// The true gains of the exact and nominal models with u0 on and off, each
/// cross-checked by a frequency sweep.
///
/// # Errors
/// Invalid parameters, or a closed loop that is not stable (infinite gain).
pub fn true_gains(params: &IsmhFjrParams<f64>, rho: f64) -> Result<Vec<TrueGain>> {
    let mut out = Vec::new();
    for derivatives in [DerivativeModel::Exact, DerivativeModel::Nominal] {
        for hinf_on in [true, false] {
            let norm = closed_loop_gain(params, rho, derivatives, hinf_on)?;
            let sys = closed_loop_system(params, rho, derivatives, hinf_on)?;
            let peak = if norm.peak_frequency.is_finite() {
                norm.peak_frequency
            } else {
                0.0
            };
            let mut omegas: Vec<f64> = (0..=2000)
                .map(|k| peak - 1.0 + k as f64 * 1e-3)
                .filter(|w| *w >= 0.0)
                .collect();
            omegas.extend((0..400).map(|k| 10f64.powf(-3.0 + 7.0 * k as f64 / 399.0)));
            let (sweep_peak_frequency, sweep_value) = omegas
                .iter()
                .map(|&w| sys.gain_at(w).map(|g| (w, g)))
                .collect::<ismh::Result<Vec<_>>>()?
                .into_iter()
                .fold((0.0, 0.0), |best, wg| if wg.1 > best.1 { wg } else { best });
            let (slowest_decay, fastest_pole) = poles_summary(&sys)?;
            out.push(TrueGain {
                derivatives,
                hinf_on,
                value: norm.value,
                peak_frequency: norm.peak_frequency,
                upper_bound: norm.upper_bound,
                sweep_value,
                sweep_peak_frequency,
                slowest_decay,
                fastest_pole,
            });
        }
    }
    Ok(out)
}

/// γ̂ over \[a, b\] from a run's recorded columns: (∫‖z‖²/∫‖w_u‖²)^½ with
/// z = (u0, ρ e), by the trapezoidal rule on the output samples with a − tol ≤ t ≤
/// b + tol (tol = a quarter of the output spacing). `None` when the columns are
/// missing, fewer than two samples fall in the window, or ∫‖w_u‖² = 0.
pub fn windowed_gain(run: &DynRun, rho: f64, a: f64, b: f64) -> Option<f64> {
    let t = run.column("t")?;
    let u0: Vec<Vec<f64>> = run
        .columns
        .iter()
        .filter(|c| *c == "u0" || c.starts_with("u0_"))
        .filter_map(|c| run.column(c))
        .collect();
    let errors: Vec<Vec<f64>> = run
        .naming
        .errors
        .iter()
        .map(|c| run.column(c))
        .collect::<Option<_>>()?;
    let w: Vec<Vec<f64>> = run
        .columns
        .iter()
        .filter(|c| *c == "w_u" || c.starts_with("w_u_"))
        .filter_map(|c| run.column(c))
        .collect();
    if u0.is_empty() || errors.is_empty() || w.is_empty() || t.len() < 2 {
        return None;
    }
    let tol = 0.25 * (t[1] - t[0]).abs();
    let z2 = |k: usize| {
        u0.iter().map(|c| c[k] * c[k]).sum::<f64>()
            + rho * rho * errors.iter().map(|c| c[k] * c[k]).sum::<f64>()
    };
    let w2 = |k: usize| w.iter().map(|c| c[k] * c[k]).sum::<f64>();
    let (mut ez, mut ew, mut count) = (0.0, 0.0, 0usize);
    let mut prev: Option<usize> = None;
    for k in 0..t.len() {
        if t[k] < a - tol || t[k] > b + tol {
            continue;
        }
        if let Some(j) = prev {
            let dt = t[k] - t[j];
            ez += 0.5 * dt * (z2(j) + z2(k));
            ew += 0.5 * dt * (w2(j) + w2(k));
        }
        prev = Some(k);
        count += 1;
    }
    (count >= 2 && ew > 0.0).then(|| (ez / ew).sqrt())
}

/// Sines in the band-limited noise of the empirical runs (each costs as much as the
/// rest of the right-hand side, so fewer than the signal's default of 64).
const NOISE_COMPONENTS: i64 = 32;

/// One planned simulation.
struct Job {
    key: String,
    signal: String,
    kind: SignalKind,
    frequency: Option<f64>,
    hinf_on: bool,
    horizon: f64,
    output_interval: f64,
    table: toml::Value,
    window: Option<[f64; 2]>,
    true_norm: f64,
    gain_at_frequency: Option<f64>,
}

fn table(entries: &[(&str, toml::Value)]) -> toml::Value {
    toml::Value::Table(
        entries
            .iter()
            .map(|(k, v)| (k.to_string(), v.clone()))
            .collect(),
    )
}

/// The runs for one H∞ setting: sines at ω*, 1 rad/s and 4ω*, a chirp 0.2ω* → 4ω* and
/// noise below 4ω* (ω* the peak frequency of the matching linear model, at least 0.25).
fn plan(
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

fn run_job(
    text: &str,
    path: &Path,
    rho: f64,
    params: &IsmhFjrParams<f64>,
    options: &CertifyOptions,
    job: &Job,
) -> Result<EmpiricalGain> {
    let f = toml::Value::Float;
    let mut overrides: Vec<(&str, toml::Value)> = vec![
        ("metadata.name", toml::Value::String(job.key.clone())),
        (
            "reference",
            table(&[
                ("type", toml::Value::String("constant".into())),
                ("value", f(0.0)),
            ]),
        ),
        ("disturbances.matched", toml::Value::Array(vec![])),
        (
            "disturbances.unmatched",
            toml::Value::Array(vec![job.table.clone()]),
        ),
        ("simulation.start", f(0.0)),
        ("simulation.end", f(job.horizon)),
        ("simulation.initial_state", toml::Value::Array(vec![])),
        ("simulation.output_weight", f(rho)),
        ("simulation.output_interval", f(job.output_interval)),
        (
            "controller.hinf_from",
            f(if job.hinf_on { 0.0 } else { 1e12 }),
        ),
    ];
    if let Some(step) = options.step {
        overrides.push((
            "integrator",
            table(&[
                ("type", toml::Value::String("rk4".into())),
                ("step", f(step)),
            ]),
        ));
    }
    let scenario = Scenario::parse_toml_with(text, path, &overrides)?;
    let bounds = scenario.bounds().map_err(|source| CliError::Scenario {
        path: path.to_path_buf(),
        source,
    })?;
    let run = scenario.run(None).map_err(|source| CliError::Scenario {
        path: path.to_path_buf(),
        source,
    })?;
    if let Some(failure) = &run.failure {
        return Err(CliError::RunFailed {
            path: path.to_path_buf(),
            source: failure.clone(),
        });
    }
    let sliding_guaranteed = params
        .conditions(0.0, bounds.unmatched)?
        .iter()
        .all(Condition::holds);
    Ok(EmpiricalGain {
        signal: job.signal.clone(),
        kind: job.kind,
        frequency: job.frequency,
        hinf_on: job.hinf_on,
        derivatives: params.derivatives,
        horizon: job.horizon,
        signal_bound: bounds.unmatched,
        sliding_guaranteed,
        gamma_hat: run.metrics.l2_gain,
        steady_window: job.window,
        steady_gamma_hat: job.window.and_then(|[a, b]| windowed_gain(&run, rho, a, b)),
        gain_at_frequency: job.gain_at_frequency,
        true_norm: job.true_norm,
        rhs_evals: run.metrics.stats.rhs_evals,
    })
}

/// Runs the empirical simulations of [`certify`] (both H∞ settings), on as many
/// threads as the machine has (at most one per run).
///
/// # Errors
/// A variant that does not parse or check, or a run that fails.
pub fn empirical_gains(
    loaded: &LoadedScenario,
    params: &IsmhFjrParams<f64>,
    rho: f64,
    options: &CertifyOptions,
) -> Result<Vec<EmpiricalGain>> {
    options.validate()?;
    let text = loaded.scenario.to_toml()?;
    let default_output = loaded.scenario.simulation.output_interval;
    let mut jobs = plan(params, rho, true, options, default_output)?;
    jobs.extend(plan(params, rho, false, options, default_output)?);
    let next = AtomicUsize::new(0);
    let results: Mutex<Vec<Option<Result<EmpiricalGain>>>> =
        Mutex::new((0..jobs.len()).map(|_| None).collect());
    let workers = std::thread::available_parallelism()
        .map_or(1, |n| n.get())
        .min(jobs.len())
        .max(1);
    let path = loaded.path.as_path();
    let panicked = std::thread::scope(|scope| {
        let handles: Vec<_> = (0..workers)
            .map(|_| {
                scope.spawn(|| loop {
                    let i = next.fetch_add(1, Ordering::Relaxed);
                    let Some(job) = jobs.get(i) else { break };
                    let r = run_job(&text, path, rho, params, options, job);
                    if let Ok(mut slots) = results.lock() {
                        slots[i] = Some(r);
                    }
                })
            })
            .collect();
        handles.into_iter().any(|h| h.join().is_err())
    });
    let slots = results
        .into_inner()
        .map_err(|_| CliError::Internal("certify: a simulation thread panicked".into()))?;
    if panicked {
        return Err(CliError::Internal(
            "certify: a simulation thread panicked".into(),
        ));
    }
    slots
        .into_iter()
        .map(|r| r.unwrap_or_else(|| Err(CliError::Internal("certify: a run is missing".into()))))
        .collect()
}

/// A number with 7 significant digits (trailing zeros dropped), in exponent form when
/// very small or very large.
fn fmt_g(v: f64) -> String {
    if !v.is_finite() {
        return format!("{v}");
    }
    if v == 0.0 {
        return "0".into();
    }
    let magnitude = v.abs().log10().floor();
    if !(-3.0..6.0).contains(&magnitude) {
        return format!("{v:.6e}");
    }
    let decimals = (6.0 - magnitude).max(0.0) as usize;
    let text = format!("{v:.decimals$}");
    if text.contains('.') {
        text.trim_end_matches('0').trim_end_matches('.').to_string()
    } else {
        text
    }
}

fn model_name(d: DerivativeModel) -> &'static str {
    match d {
        DerivativeModel::Exact => "exact",
        DerivativeModel::Nominal => "nominal",
    }
}

/// The H∞ analysis (and, with `options.simulate`, the simulations) of one scenario.
///
/// # Errors
/// Invalid options or ρ, a controller whose parameters cannot be analysed, or a failed
/// simulation.
pub fn certify(loaded: &LoadedScenario, options: &CertifyOptions) -> Result<ScenarioCertificate> {
    options.validate()?;
    let scenario = &loaded.scenario;
    let report = &loaded.report;
    let conditions: Vec<GainCondition> = report.conditions.iter().map(Into::into).collect();
    let controller = scenario.controller.typetag_name().to_string();
    let mut findings = Vec::new();
    let violated: Vec<String> = conditions
        .iter()
        .filter(|c| !c.holds)
        .map(|c| {
            format!(
                "`{}` needs > {} (short by {})",
                c.statement,
                fmt_g(c.required),
                fmt_g(-c.margin)
            )
        })
        .collect();
    if let Some(first) = conditions.iter().find(|c| !c.holds) {
        findings.push(format!(
            "The switching gain {} violates {} of {} gain conditions for W_m = {}, W_u = {}: \
             {}. No sliding mode is guaranteed for this scenario's disturbances, so the H∞ \
             certificate below — a statement about the motion on the sliding manifold — does \
             not cover them.",
            fmt_g(first.actual),
            violated.len(),
            conditions.len(),
            fmt_g(report.bounds.matched),
            fmt_g(report.bounds.unmatched),
            violated.join("; ")
        ));
    }
    let params = ismh_params(scenario);
    let hinf = match params {
        None => {
            findings.push(format!(
                "The H∞ certificate and the L2-gain analysis are specific to the ismh_fjr \
                 controller; `{controller}` has only the gain conditions above."
            ));
            None
        }
        Some(params) => {
            let rho = options.rho.unwrap_or(scenario.simulation.output_weight);
            if !(rho.is_finite() && rho > 0.0) {
                return Err(CliError::Usage(format!(
                    "{}: the output weight ρ = {rho} (simulation.output_weight) is invalid \
                     for the H∞ certificate: it must be > 0; pass --rho 1",
                    loaded.path.display()
                )));
            }
            Some(hinf_report(loaded, params, rho, options, &mut findings)?)
        }
    };
    Ok(ScenarioCertificate {
        scenario: loaded.path.clone(),
        name: scenario.metadata.name.clone(),
        controller,
        bounds: report.bounds,
        conditions,
        hinf,
        findings,
    })
}

fn hinf_report(
    loaded: &LoadedScenario,
    params: &IsmhFjrParams<f64>,
    rho: f64,
    options: &CertifyOptions,
    findings: &mut Vec<String>,
) -> Result<HinfReport> {
    let point = FjrCertificate::evaluate(params, rho, options.epsilon)?;
    // The analysis uses the controller's model; say so when the plant differs.
    let scenario = &loaded.scenario;
    match downcast_plant::<FlexibleJointRobot<f64>>(scenario.plant.as_ref()) {
        None => findings.push(format!(
            "The plant is `{}`, not the flexible-joint robot the certificate is derived for: \
             the analysis describes the controller's model only.",
            scenario.plant.typetag_name()
        )),
        Some(FlexibleJointRobot { params: plant }) => {
            if *plant != params.model {
                findings.push(format!(
                    "The plant (m = {}, k = {}, J = {}, g = {}) differs from the controller's \
                     model (m = {}, k = {}, J = {}, g = {}): the certificate and the true gains \
                     describe the model; the simulations run the plant.",
                    fmt_g(plant.m),
                    fmt_g(plant.k),
                    fmt_g(plant.j),
                    fmt_g(plant.g),
                    fmt_g(params.model.m),
                    fmt_g(params.model.k),
                    fmt_g(params.model.j),
                    fmt_g(params.model.g)
                ));
            }
        }
    }
    let exact = GammaBound::search(params, rho, CertificateTest::Exact)?;
    let paper49 = GammaBound::search(params, rho, CertificateTest::Paper49)?;
    let closed = closed_form_gain(params, rho)?;
    let gains = true_gains(params, rho)?;
    let gain = |d: DerivativeModel, on: bool| {
        gains
            .iter()
            .find(|g| g.derivatives == d && g.hinf_on == on)
            .map_or(f64::NAN, |g| g.value)
    };
    let empirical = if options.simulate {
        empirical_gains(loaded, params, rho, options)?
    } else {
        Vec::new()
    };

    // The scenario's own certificate point.
    if point.certified {
        findings.push(format!(
            "The scenario's point γ = {}, β2 = {}, β5 = {} (with ε = {}, ρ = {}) is \
             certified by the exact test{}.",
            fmt_g(params.gamma),
            fmt_g(params.beta2),
            fmt_g(params.beta5),
            fmt_g(options.epsilon),
            fmt_g(rho),
            if point.paper49_holds {
                " and by [49]"
            } else {
                ", but not by the paper's sufficient [49]"
            }
        ));
    } else {
        let failed: Vec<String> = point
            .positivity
            .iter()
            .chain(&point.exact)
            .filter(|c| !c.holds)
            .map(|c| format!("{} (short by {})", c.statement, fmt_g(-c.margin)))
            .collect();
        findings.push(format!(
            "The scenario's point γ = {}, β2 = {}, β5 = {} (ε = {}, ρ = {}) is NOT \
             certified: {}. Its γ is no guarantee.",
            fmt_g(params.gamma),
            fmt_g(params.beta2),
            fmt_g(params.beta5),
            fmt_g(options.epsilon),
            fmt_g(rho),
            failed.join("; ")
        ));
    }
    let vacuous: Vec<&str> = point
        .paper49
        .iter()
        .filter(|c| c.vacuous)
        .map(|c| c.id.as_str())
        .collect();
    if !vacuous.is_empty() {
        findings.push(format!(
            "The [49] lines for {} have right-hand sides ≤ 0: they ask nothing of these gains.",
            vacuous.join(", ")
        ));
    }
    match (exact.smallest_gamma, paper49.smallest_gamma) {
        (Some(e), Some(p)) => findings.push(format!(
            "Smallest certified γ at ρ = {}: {} by the exact test, {} by [49] ({}× \
             larger); γ/ρ = {}. Some γ is certified for ρ < {} (exact test).",
            fmt_g(rho),
            fmt_g(e),
            fmt_g(p),
            fmt_g(p / e),
            fmt_g(e / rho),
            fmt_g(exact.feasible_rho_limit)
        )),
        (Some(e), None) => findings.push(format!(
            "Smallest certified γ at ρ = {}: {} by the exact test; [49] certifies nothing \
             at this ρ.",
            fmt_g(rho),
            fmt_g(e)
        )),
        (None, _) => findings.push(format!(
            "No γ is certified at ρ = {}: {}",
            fmt_g(rho),
            exact.failure.clone().unwrap_or_default()
        )),
    }
    let (ex_on, ex_off) = (
        gain(DerivativeModel::Exact, true),
        gain(DerivativeModel::Exact, false),
    );
    let (no_on, no_off) = (
        gain(DerivativeModel::Nominal, true),
        gain(DerivativeModel::Nominal, false),
    );
    if let Some(e) = exact.smallest_gamma {
        let holds = ex_on <= e * (1.0 + 1e-9);
        findings.push(format!(
            "True gain of the exact (ideal-sliding) model: {} — {} the certified {}.",
            fmt_g(ex_on),
            if holds { "below" } else { "ABOVE" },
            fmt_g(e)
        ));
        if no_on > e {
            findings.push(format!(
                "The realisable controller (nominal derivatives) runs another linear system, \
                 whose true gain is {} with u0 ({} without): above the certified γ = {}. \
                 The certificate is for the exact model only; for the controller as run it \
                 guarantees nothing.",
                fmt_g(no_on),
                fmt_g(no_off),
                fmt_g(e)
            ));
        }
    }
    let rel = |a: f64, b: f64| (a - b).abs() / b.abs();
    let peak = |on: bool| {
        empirical
            .iter()
            .find(|e| {
                e.hinf_on == on
                    && e.steady_window.is_some()
                    && e.gain_at_frequency
                        .is_some_and(|g| (g - e.true_norm).abs() <= 1e-9 * e.true_norm)
            })
            .and_then(|e| e.steady_gamma_hat)
    };
    let empirical_peak = match (peak(true), peak(false)) {
        (Some(a), Some(b)) => Some([a, b]),
        _ => None,
    };
    let unchanged_exact = rel(ex_on, ex_off) < 1e-6;
    let mut statement = if unchanged_exact {
        format!(
            "The H∞ term leaves the w_u → z gain unchanged in the exact model (erratum E8): \
             {} with u0, {} without (relative change {:.1e}); w_u → u0 is identically zero \
             and the link PD gains k_pc, k_dc set the gain.",
            fmt_g(ex_on),
            fmt_g(ex_off),
            rel(ex_on, ex_off)
        )
    } else {
        format!(
            "The H∞ term changes the w_u → z gain of the exact model: {} with u0, {} without.",
            fmt_g(ex_on),
            fmt_g(ex_off)
        )
    };
    let _ = write!(
        statement,
        " With nominal derivatives (the realisable controller) it {} it {}: {} with u0, {} \
         without ({:+.1} %).",
        if no_on < no_off { "lowers" } else { "raises" },
        if rel(no_on, no_off) < 0.05 {
            "a little"
        } else {
            "noticeably"
        },
        fmt_g(no_on),
        fmt_g(no_off),
        100.0 * (no_on - no_off) / no_off
    );
    if let Some([a, b]) = empirical_peak {
        let _ = write!(
            statement,
            " Simulated ({} derivatives, sine at the peak, steady state): γ̂ = {} with u0, {} \
             without.",
            model_name(params.derivatives),
            fmt_g(a),
            fmt_g(b)
        );
    }
    findings.push(statement.clone());
    for e in &empirical {
        if e.gamma_hat > e.true_norm * (1.0 + 1e-3) {
            findings.push(format!(
                "Empirical γ̂ = {} for {} (H∞ {}) exceeds the true norm {} of the matching \
                 linear model{}.",
                fmt_g(e.gamma_hat),
                e.signal,
                if e.hinf_on { "on" } else { "off" },
                fmt_g(e.true_norm),
                if e.sliding_guaranteed {
                    " (numerical error or plant/model mismatch)"
                } else {
                    ": the ISM condition fails for this W_u, so the ideal sliding the linear \
                     analysis assumes is not guaranteed"
                }
            ));
        }
    }
    Ok(HinfReport {
        rho,
        epsilon: options.epsilon,
        derivatives: params.derivatives,
        point,
        exact,
        paper49,
        closed_form_gain: closed.value,
        true_gains: gains,
        empirical,
        e8: E8Summary {
            exact: [ex_on, ex_off],
            exact_relative_change: rel(ex_on, ex_off),
            nominal: [no_on, no_off],
            nominal_relative_change: rel(no_on, no_off),
            unchanged_exact,
            empirical_peak,
            statement,
        },
        options: options.clone(),
    })
}

fn opt(v: Option<f64>) -> String {
    v.map_or_else(|| "—".to_string(), fmt_g)
}

/// The certificate as readable text (what `ismh certify` prints).
pub fn render_text(cert: &ScenarioCertificate) -> String {
    let mut out = String::new();
    let _ = writeln!(
        out,
        "{} — {} (controller `{}`; W_m = {}, W_u = {})",
        cert.scenario.display(),
        cert.name,
        cert.controller,
        fmt_g(cert.bounds.matched),
        fmt_g(cert.bounds.unmatched)
    );
    let _ = writeln!(out, "\nGain conditions:");
    for c in &cert.conditions {
        let _ = writeln!(
            out,
            "  {} {}: {} {} {} (margin {})",
            if c.holds { "holds   " } else { "VIOLATED" },
            c.statement,
            fmt_g(c.actual),
            if c.holds { ">" } else { "≤" },
            fmt_g(c.required),
            fmt_g(c.margin)
        );
    }
    if let Some(h) = &cert.hinf {
        render_hinf(&mut out, h);
    }
    let _ = writeln!(out, "\nFindings:");
    for f in &cert.findings {
        let _ = writeln!(out, "  * {f}");
    }
    out
}

fn render_hinf(out: &mut String, h: &HinfReport) {
    let p = &h.point;
    let _ = writeln!(
        out,
        "\nH∞ certificate at the scenario's point (ρ = {}, ε = {}, γ = {}, γ/ρ = {}; exact \
         ideal-sliding model):",
        fmt_g(h.rho),
        fmt_g(h.epsilon),
        fmt_g(p.gamma),
        fmt_g(p.gamma_over_rho)
    );
    let _ = writeln!(
        out,
        "  β1…β6 = {}",
        p.beta
            .iter()
            .map(|b| fmt_g(*b))
            .collect::<Vec<_>>()
            .join(", ")
    );
    let _ = writeln!(
        out,
        "  d1…d4 = {}",
        p.d.iter().map(|b| fmt_g(*b)).collect::<Vec<_>>().join(", ")
    );
    for (title, lines) in [
        ("positivity [44]", &p.positivity),
        ("exact HJI test", &p.exact),
        ("paper's [49]", &p.paper49),
    ] {
        let _ = writeln!(out, "  {title}:");
        for c in lines.iter() {
            let _ = writeln!(out, "    {c}");
        }
    }
    let _ = writeln!(
        out,
        "  eigenvalues of M (H = xᵀMx): {}",
        p.hji_eigenvalues
            .iter()
            .map(|v| fmt_g(*v))
            .collect::<Vec<_>>()
            .join(", ")
    );
    let _ = writeln!(
        out,
        "  verdict: {} (positivity {}, exact test {}, [49] {})",
        if p.certified {
            "CERTIFIED"
        } else {
            "NOT certified"
        },
        p.positive,
        p.exact_holds,
        p.paper49_holds
    );
    let _ = writeln!(out, "\nSmallest certified γ at ρ = {}:", fmt_g(h.rho));
    for b in [&h.exact, &h.paper49] {
        let _ = writeln!(
            out,
            "  {:<11} γ = {}, γ/ρ = {}, inf γ/ρ (ρ → 0) = {}, feasible for ρ < {}{}",
            match b.test {
                CertificateTest::Exact => "exact test:",
                CertificateTest::Paper49 => "[49]:",
            },
            opt(b.smallest_gamma),
            opt(b.gamma_over_rho),
            opt(b.infimum_gamma_over_rho),
            fmt_g(b.feasible_rho_limit),
            b.failure
                .as_ref()
                .map_or(String::new(), |f| format!(" ({f})"))
        );
    }
    let _ = writeln!(
        out,
        "\nL2 gain w_u → z = (u0, ρx), three ways (scenario's derivative model: {}):",
        model_name(h.derivatives)
    );
    let _ = writeln!(
        out,
        "  certified (exact model): {} (exact test), {} ([49])",
        opt(h.exact.smallest_gamma),
        opt(h.paper49.smallest_gamma)
    );
    let _ = writeln!(
        out,
        "  true (linear closed loop, ideal sliding; closed form for the exact model {}):",
        fmt_g(h.closed_form_gain)
    );
    let _ = writeln!(
        out,
        "    {:<9} {:<4} {:>10} {:>11} {:>10} {:>11}",
        "model", "u0", "‖T‖∞", "peak rad/s", "sweep", "sweep peak"
    );
    for g in &h.true_gains {
        let _ = writeln!(
            out,
            "    {:<9} {:<4} {:>10} {:>11} {:>10} {:>11}",
            model_name(g.derivatives),
            if g.hinf_on { "on" } else { "off" },
            fmt_g(g.value),
            format!("{:.4}", g.peak_frequency),
            fmt_g(g.sweep_value),
            format!("{:.4}", g.sweep_peak_frequency)
        );
    }
    if h.empirical.is_empty() {
        let _ = writeln!(out, "  empirical: not simulated");
    } else {
        let _ = writeln!(
            out,
            "  empirical (simulated from rest, q_d = 0, w_m = 0, {} derivatives):",
            model_name(h.derivatives)
        );
        let _ = writeln!(
            out,
            "    {:<4} {:<58} {:>9} {:>10} {:>10} {:>10}",
            "u0", "w_u", "γ̂ (run)", "γ̂ steady", "‖G(jω)‖", "‖T‖∞"
        );
        for e in &h.empirical {
            let _ = writeln!(
                out,
                "    {:<4} {:<58} {:>9} {:>10} {:>10} {:>10}{}",
                if e.hinf_on { "on" } else { "off" },
                e.signal,
                fmt_g(e.gamma_hat),
                opt(e.steady_gamma_hat),
                opt(e.gain_at_frequency),
                fmt_g(e.true_norm),
                if e.sliding_guaranteed {
                    ""
                } else {
                    "  (ISM condition fails for this W_u)"
                }
            );
        }
    }
    let _ = writeln!(out, "\nErratum E8: {}", h.e8.statement);
}

/// The "H∞ certificate and L2 gains" section of the `reproduce` report for several
/// certified scenarios (label, certificate), as markdown.
pub fn markdown_section(certs: &[(&str, &ScenarioCertificate)]) -> String {
    let mut md = String::new();
    let _ = writeln!(md, "## H∞ certificate and L2 gains\n");
    let _ = writeln!(
        md,
        "From `ismh certify` (module `certify`). z = (u0, ρx) with ρ = 1. *Certified*: the \
         smallest γ for which the corrected [43]–[47] give H ≤ 0, over the free β2, β5 and ε \
         → 0⁺, by the exact test and by the paper's sufficient [49]; it is a statement about \
         the exact, ideal-sliding error system [35]–[36]. *True*: the H∞ norm of the linear \
         closed loop on the sliding manifold (Hamiltonian iteration, checked by a frequency \
         sweep), for exact derivatives and for the nominal derivatives the realisable \
         controller uses (then the controller runs a different linear system in (x1, x2, \
         x3, x̂4)). *Empirical*: γ̂ = ‖z‖₂/‖w_u‖₂ simulated from rest with q_d = 0 and w_m = \
         0, with each scenario's own controller (its derivative model, Γ and switching \
         law){}; 'run' is over the whole run from x(0) = 0, 'steady' over the last whole \
         periods of a sine at the peak frequency of the matching model.\n",
        certs
            .iter()
            .find_map(|(_, c)| c.hinf.as_ref())
            .map_or_else(String::new, |h| {
                let step = h.options.step.map_or_else(
                    || "the scenario's integrator".to_string(),
                    |s| format!("RK4 at h = {s:e} s"),
                );
                format!(
                    ", {step}, the peak sine for {} periods with the last {} as the window, \
                     the other runs {} s",
                    h.options.periods, h.options.window_periods, h.options.horizon
                )
            })
    );
    let _ = writeln!(
        md,
        "| | {} |\n|---|{}",
        certs
            .iter()
            .map(|(l, _)| l.to_string())
            .collect::<Vec<_>>()
            .join(" | "),
        "---:|".repeat(certs.len())
    );
    let row = |md: &mut String, label: &str, f: &dyn Fn(&HinfReport) -> String| {
        let cells: Vec<String> = certs
            .iter()
            .map(|(_, c)| c.hinf.as_ref().map_or_else(|| "—".to_string(), f))
            .collect();
        let _ = writeln!(md, "| {label} | {} |", cells.join(" | "));
    };
    let tg = |h: &HinfReport, d: DerivativeModel, on: bool| {
        h.true_gain(d, on).map_or_else(
            || "—".to_string(),
            |g| format!("{} (at {:.3} rad/s)", fmt_g(g.value), g.peak_frequency),
        )
    };
    row(&mut md, "certified γ, exact test", &|h| {
        opt(h.exact.smallest_gamma)
    });
    row(&mut md, "certified γ, paper's [49]", &|h| {
        opt(h.paper49.smallest_gamma)
    });
    row(&mut md, "ρ range with a certificate (exact test)", &|h| {
        format!("ρ < {}", fmt_g(h.exact.feasible_rho_limit))
    });
    row(&mut md, "true gain, exact derivatives, with u0", &|h| {
        tg(h, DerivativeModel::Exact, true)
    });
    row(&mut md, "true gain, exact derivatives, u0 off", &|h| {
        tg(h, DerivativeModel::Exact, false)
    });
    row(&mut md, "true gain, nominal derivatives, with u0", &|h| {
        tg(h, DerivativeModel::Nominal, true)
    });
    row(&mut md, "true gain, nominal derivatives, u0 off", &|h| {
        tg(h, DerivativeModel::Nominal, false)
    });
    row(
        &mut md,
        "derivative model of the simulated controller",
        &|h| model_name(h.derivatives).to_string(),
    );
    for (on, label) in [(true, "with u0"), (false, "u0 off")] {
        row(
            &mut md,
            &format!("empirical γ̂, sine at the peak, steady state, {label}"),
            &|h| opt(h.peak_run(on).and_then(|e| e.steady_gamma_hat)),
        );
        row(
            &mut md,
            &format!("largest empirical γ̂ over the runs from rest, {label}"),
            &|h| {
                let best = h
                    .empirical
                    .iter()
                    .filter(|e| e.hinf_on == on)
                    .max_by(|a, b| a.gamma_hat.total_cmp(&b.gamma_hat));
                best.map_or_else(
                    || "—".to_string(),
                    |e| format!("{} ({})", fmt_g(e.gamma_hat), e.signal),
                )
            },
        );
    }
    let _ = writeln!(md);
    for (label, c) in certs {
        let Some(h) = &c.hinf else { continue };
        if let (Some(e), Some(ex), Some(no)) = (
            h.exact.smallest_gamma,
            h.true_gain(DerivativeModel::Exact, true),
            h.true_gain(DerivativeModel::Nominal, true),
        ) {
            let _ = writeln!(
                md,
                "* {label}: the certified γ = {} {} the true gain {} of the exact model \
                 (margin {}), {} the {} of the nominal-derivative system the controller \
                 actually runs{}",
                fmt_g(e),
                if ex.value <= e {
                    "bounds"
                } else {
                    "does NOT bound"
                },
                fmt_g(ex.value),
                fmt_g(e - ex.value),
                if no.value <= e { "and also" } else { "but not" },
                fmt_g(no.value),
                if no.value <= e {
                    "."
                } else {
                    ": for the realisable controller the certificate guarantees nothing."
                }
            );
        }
        let _ = writeln!(md, "* {label}: {}", h.e8.statement);
    }
    let _ = writeln!(md);
    md
}

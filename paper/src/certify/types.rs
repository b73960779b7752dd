//! What a certificate holds: the gain conditions, the certified γ, the true and
//! empirical gains, erratum E8 (docs/method.md §6).

use std::path::PathBuf;

use ismh::{Condition, NumericalCheck};
use ismh_controllers::certificate::{
    feasible_rho_limit, infimum_gamma_over_rho, smallest_gamma, CertificateTest, FjrCertificate,
    GammaSearch,
};
use ismh_controllers::{DerivativeModel, IsmhFjrParams};
use serde::Serialize;

use ismh_scenario::registry::DisturbanceBounds;
use ismh_scenario::Result;

use super::{CertifyOptions, StorageReport};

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
    /// What to change when it fails, for a condition on something other than the
    /// switching gain ([`Condition::fix`]).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub fix: Option<String>,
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
            fix: c.fix.clone(),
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
    pub(super) fn search(
        params: &IsmhFjrParams<f64>,
        rho: f64,
        test: CertificateTest,
    ) -> Result<Self> {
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
    /// The relative accuracy of σ_max at the peak under the rounding of the data and of
    /// its evaluation ([`ismh::hinf::norm::HinfNorm::evaluation_error`]).
    pub evaluation_error: f64,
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
    /// The closed-form true gain of the exact model (docs/method.md §6.7, (6.3)).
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
        find_true_gain(&self.true_gains, derivatives, hinf_on)
    }

    /// The empirical run with a sine at the peak frequency, u0 on or off.
    pub fn peak_run(&self, hinf_on: bool) -> Option<&EmpiricalGain> {
        find_peak_run(&self.empirical, hinf_on)
    }
}

/// The true gain of one model with u0 on or off, among `gains`.
pub(super) fn find_true_gain(
    gains: &[TrueGain],
    derivatives: DerivativeModel,
    hinf_on: bool,
) -> Option<&TrueGain> {
    gains
        .iter()
        .find(|g| g.derivatives == derivatives && g.hinf_on == hinf_on)
}

/// The run with a sine at the peak frequency (its ‖G(jω)‖ is the norm) and a
/// steady-state window, u0 on or off, among `empirical`.
pub(super) fn find_peak_run(empirical: &[EmpiricalGain], hinf_on: bool) -> Option<&EmpiricalGain> {
    empirical.iter().find(|e| {
        e.hinf_on == hinf_on
            && e.kind == SignalKind::Sine
            && e.steady_window.is_some()
            && e.gain_at_frequency
                .is_some_and(|g| (g - e.true_norm).abs() <= 1e-9 * e.true_norm)
    })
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
    /// The storage-function certificate (controllers with
    /// `ControllerPlugin::certificate`, other than ismh_fjr).
    pub storage: Option<StorageReport>,
    /// The certificates' margins next to what the numerics resolve (docs/method.md §10,
    /// §11): the controller's design equations (Riccati residual and condition
    /// estimate) and, for ismh_fjr, the exact HJI test and the certified γ against the
    /// true gain.
    pub numerics: Vec<NumericalCheck>,
    /// Findings in words: what holds, what fails and by how much, what is empty.
    pub findings: Vec<String>,
}

//! The analysis of one scenario: gain conditions, certificate, true and empirical
//! gains, and the findings in words.

use std::fmt::Write as _;

use ismh_controllers::certificate::{closed_form_gain, CertificateTest, FjrCertificate};
use ismh_controllers::{DerivativeModel, IsmhFjrParams};
use ismh_plants::FlexibleJointRobot;

use ismh_scenario::registry::{downcast_controller, downcast_plant, DisturbanceBounds};
use ismh_scenario::scenario::{LoadedScenario, Scenario};
use ismh_scenario::{CliError, Result};

use super::render::{fmt_g, model_name, on_off};
use super::types::{find_peak_run, find_true_gain};
use super::{
    empirical_gains, true_gains, CertifyOptions, E8Summary, EmpiricalGain, GainCondition,
    GammaBound, HinfReport, ScenarioCertificate, TrueGain,
};

/// The iSMH parameters of a scenario, or `None` for another controller.
pub fn ismh_params(scenario: &Scenario) -> Option<&IsmhFjrParams<f64>> {
    downcast_controller::<IsmhFjrParams<f64>>(scenario.controller.as_ref())
}

/// Whether [`certify`] with these options simulates this scenario (it does for the
/// controllers whose H∞ certificate it knows, unless told not to).
pub fn simulates(loaded: &LoadedScenario, options: &CertifyOptions) -> bool {
    options.simulate && ismh_params(&loaded.scenario).is_some()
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
    let mut findings: Vec<String> = conditions_finding(&conditions, report.bounds)
        .into_iter()
        .collect();
    let hinf = match ismh_params(scenario) {
        None => {
            findings.push(format!(
                "The H∞ certificate and the L2-gain analysis are specific to the ismh_fjr \
                 controller; `{controller}` has only the gain conditions above."
            ));
            None
        }
        Some(params) => {
            let rho = output_weight(loaded, options)?;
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

/// The finding on violated gain conditions (none when all hold).
fn conditions_finding(conditions: &[GainCondition], bounds: DisturbanceBounds) -> Option<String> {
    let first = conditions.iter().find(|c| !c.holds)?;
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
    Some(format!(
        "The switching gain {} violates {} of {} gain conditions for W_m = {}, W_u = {}: \
         {}. No sliding mode is guaranteed for this scenario's disturbances, so the H∞ \
         certificate below — a statement about the motion on the sliding manifold — does \
         not cover them.",
        fmt_g(first.actual),
        violated.len(),
        conditions.len(),
        fmt_g(bounds.matched),
        fmt_g(bounds.unmatched),
        violated.join("; ")
    ))
}

/// The output weight ρ of the certificate: `--rho`, else the scenario's
/// `simulation.output_weight`; it must be finite and > 0.
fn output_weight(loaded: &LoadedScenario, options: &CertifyOptions) -> Result<f64> {
    let rho = options
        .rho
        .unwrap_or(loaded.scenario.simulation.output_weight);
    if rho.is_finite() && rho > 0.0 {
        Ok(rho)
    } else {
        Err(CliError::Usage(format!(
            "{}: the output weight ρ = {rho} (simulation.output_weight) is invalid \
             for the H∞ certificate: it must be > 0; pass --rho 1",
            loaded.path.display()
        )))
    }
}

/// The H∞ part of an iSMH certificate: the three ways to the L2 gain (certified, true,
/// empirical) and the findings on each, in that order.
fn hinf_report(
    loaded: &LoadedScenario,
    params: &IsmhFjrParams<f64>,
    rho: f64,
    options: &CertifyOptions,
    findings: &mut Vec<String>,
) -> Result<HinfReport> {
    let point = FjrCertificate::evaluate(params, rho, options.epsilon)?;
    findings.extend(plant_finding(&loaded.scenario, params));
    let exact = GammaBound::search(params, rho, CertificateTest::Exact)?;
    let paper49 = GammaBound::search(params, rho, CertificateTest::Paper49)?;
    let closed = closed_form_gain(params, rho)?;
    let gains = true_gains(params, rho)?;
    let empirical = if options.simulate {
        empirical_gains(loaded, params, rho, options)?
    } else {
        Vec::new()
    };
    findings.push(point_finding(params, &point, options.epsilon, rho));
    findings.extend(vacuous_finding(&point));
    findings.push(smallest_gamma_finding(rho, &exact, &paper49));
    let e8 = e8_summary(params.derivatives, &gains, &empirical);
    if let Some(e) = exact.smallest_gamma {
        findings.extend(true_gain_findings(e, &e8));
    }
    findings.push(e8.statement.clone());
    findings.extend(empirical.iter().filter_map(exceeded_norm_finding));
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
        e8,
        options: options.clone(),
    })
}

/// The analysis uses the controller's model; the finding says so when the plant
/// differs (another plant, or the FJR with other constants).
fn plant_finding(scenario: &Scenario, params: &IsmhFjrParams<f64>) -> Option<String> {
    match downcast_plant::<FlexibleJointRobot<f64>>(scenario.plant.as_ref()) {
        None => Some(format!(
            "The plant is `{}`, not the flexible-joint robot the certificate is derived for: \
             the analysis describes the controller's model only.",
            scenario.plant.typetag_name()
        )),
        Some(FlexibleJointRobot { params: plant }) => (*plant != params.model).then(|| {
            format!(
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
            )
        }),
    }
}

/// The verdict on the scenario's own certificate point (γ, β2, β5 at ε, ρ).
fn point_finding(
    params: &IsmhFjrParams<f64>,
    point: &FjrCertificate,
    epsilon: f64,
    rho: f64,
) -> String {
    let point_name = |with: &str| {
        format!(
            "The scenario's point γ = {}, β2 = {}, β5 = {} ({with}ε = {}, ρ = {})",
            fmt_g(params.gamma),
            fmt_g(params.beta2),
            fmt_g(params.beta5),
            fmt_g(epsilon),
            fmt_g(rho),
        )
    };
    if point.certified {
        format!(
            "{} is certified by the exact test{}.",
            point_name("with "),
            if point.paper49_holds {
                " and by [49]"
            } else {
                ", but not by the paper's sufficient [49]"
            }
        )
    } else {
        let failed: Vec<String> = point
            .positivity
            .iter()
            .chain(&point.exact)
            .filter(|c| !c.holds)
            .map(|c| format!("{} (short by {})", c.statement, fmt_g(-c.margin)))
            .collect();
        format!(
            "{} is NOT certified: {}. Its γ is no guarantee.",
            point_name(""),
            failed.join("; ")
        )
    }
}

/// The [49] lines that ask nothing (right-hand side ≤ 0), when there are any.
fn vacuous_finding(point: &FjrCertificate) -> Option<String> {
    let vacuous: Vec<&str> = point
        .paper49
        .iter()
        .filter(|c| c.vacuous)
        .map(|c| c.id.as_str())
        .collect();
    (!vacuous.is_empty()).then(|| {
        format!(
            "The [49] lines for {} have right-hand sides ≤ 0: they ask nothing of these gains.",
            vacuous.join(", ")
        )
    })
}

/// The smallest certified γ by both tests, or why none is certified.
fn smallest_gamma_finding(rho: f64, exact: &GammaBound, paper49: &GammaBound) -> String {
    match (exact.smallest_gamma, paper49.smallest_gamma) {
        (Some(e), Some(p)) => format!(
            "Smallest certified γ at ρ = {}: {} by the exact test, {} by [49] ({}× \
             larger); γ/ρ = {}. Some γ is certified for ρ < {} (exact test).",
            fmt_g(rho),
            fmt_g(e),
            fmt_g(p),
            fmt_g(p / e),
            fmt_g(e / rho),
            fmt_g(exact.feasible_rho_limit)
        ),
        (Some(e), None) => format!(
            "Smallest certified γ at ρ = {}: {} by the exact test; [49] certifies nothing \
             at this ρ.",
            fmt_g(rho),
            fmt_g(e)
        ),
        (None, _) => format!(
            "No γ is certified at ρ = {}: {}",
            fmt_g(rho),
            exact.failure.clone().unwrap_or_default()
        ),
    }
}

/// The certified γ (exact test) against the true gains with u0: that of the exact model
/// it bounds, and that of the nominal-derivative system when it does not bound it.
fn true_gain_findings(certified: f64, e8: &E8Summary) -> Vec<String> {
    let [ex_on, _] = e8.exact;
    let [no_on, no_off] = e8.nominal;
    let holds = ex_on <= certified * (1.0 + 1e-9);
    let mut findings = vec![format!(
        "True gain of the exact (ideal-sliding) model: {} — {} the certified {}.",
        fmt_g(ex_on),
        if holds { "below" } else { "ABOVE" },
        fmt_g(certified)
    )];
    if no_on > certified {
        findings.push(format!(
            "The realisable controller (nominal derivatives) runs another linear system, \
             whose true gain is {} with u0 ({} without): above the certified γ = {}. \
             The certificate is for the exact model only; for the controller as run it \
             guarantees nothing.",
            fmt_g(no_on),
            fmt_g(no_off),
            fmt_g(certified)
        ));
    }
    findings
}

/// |a − b|/|b|.
fn relative_change(a: f64, b: f64) -> f64 {
    (a - b).abs() / b.abs()
}

/// Erratum E8 in numbers: the true gains with u0 on and off for both derivative models,
/// the steady-state γ̂ of the peak sine with u0 on and off, and the finding in words.
fn e8_summary(
    derivatives: DerivativeModel,
    gains: &[TrueGain],
    empirical: &[EmpiricalGain],
) -> E8Summary {
    let gain =
        |d: DerivativeModel, on: bool| find_true_gain(gains, d, on).map_or(f64::NAN, |g| g.value);
    let (ex_on, ex_off) = (
        gain(DerivativeModel::Exact, true),
        gain(DerivativeModel::Exact, false),
    );
    let (no_on, no_off) = (
        gain(DerivativeModel::Nominal, true),
        gain(DerivativeModel::Nominal, false),
    );
    let peak = |on: bool| find_peak_run(empirical, on).and_then(|e| e.steady_gamma_hat);
    let empirical_peak = match (peak(true), peak(false)) {
        (Some(a), Some(b)) => Some([a, b]),
        _ => None,
    };
    let unchanged_exact = relative_change(ex_on, ex_off) < 1e-6;
    let mut statement = if unchanged_exact {
        format!(
            "The H∞ term leaves the w_u → z gain unchanged in the exact model (erratum E8): \
             {} with u0, {} without (relative change {:.1e}); w_u → u0 is identically zero \
             and the link PD gains k_pc, k_dc set the gain.",
            fmt_g(ex_on),
            fmt_g(ex_off),
            relative_change(ex_on, ex_off)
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
        if relative_change(no_on, no_off) < 0.05 {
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
            model_name(derivatives),
            fmt_g(a),
            fmt_g(b)
        );
    }
    E8Summary {
        exact: [ex_on, ex_off],
        exact_relative_change: relative_change(ex_on, ex_off),
        nominal: [no_on, no_off],
        nominal_relative_change: relative_change(no_on, no_off),
        unchanged_exact,
        empirical_peak,
        statement,
    }
}

/// An empirical γ̂ above the true norm of its linear model (which a run from rest with
/// ideal sliding cannot reach), with the likely reason.
fn exceeded_norm_finding(e: &EmpiricalGain) -> Option<String> {
    (e.gamma_hat > e.true_norm * (1.0 + 1e-3)).then(|| {
        format!(
            "Empirical γ̂ = {} for {} (H∞ {}) exceeds the true norm {} of the matching \
             linear model{}.",
            fmt_g(e.gamma_hat),
            e.signal,
            on_off(e.hinf_on),
            fmt_g(e.true_norm),
            if e.sliding_guaranteed {
                " (numerical error or plant/model mismatch)"
            } else {
                ": the ISM condition fails for this W_u, so the ideal sliding the linear \
                 analysis assumes is not guaranteed"
            }
        )
    })
}

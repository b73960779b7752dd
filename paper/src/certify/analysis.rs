//! The analysis of one scenario: gain conditions, certificate, true and empirical
//! gains, and the findings in words.

use std::fmt::Write as _;

use ismh::NumericalCheck;
use ismh_controllers::certificate::{
    closed_form_gain, hji_numerics, CertificateTest, FjrCertificate,
};
use ismh_controllers::{DerivativeModel, IsmhFjrParams};
use ismh_plants::FlexibleJointRobot;

use ismh_scenario::registry::{downcast_controller, downcast_plant, DisturbanceBounds};
use ismh_scenario::scenario::{LoadedScenario, Scenario};
use ismh_scenario::{CliError, Result};

use super::render::{fmt_g, model_name, on_off};
use super::storage::storage_findings;
use super::types::{find_peak_run, find_true_gain};
use super::{
    empirical_gains, storage_report, true_gains, CertifyOptions, E8Summary, EmpiricalGain,
    GainCondition, GammaBound, HinfReport, ScenarioCertificate, TrueGain,
};
use crate::variant::in_file;

/// The iSMH parameters of a scenario, or `None` for another controller.
pub fn ismh_params(scenario: &Scenario) -> Option<&IsmhFjrParams<f64>> {
    downcast_controller::<IsmhFjrParams<f64>>(scenario.controller.as_ref())
}

/// Whether [`certify`] with these options simulates this scenario (it does for
/// `ismh_fjr` and for the controllers whose storage certificate has a set point, unless
/// told not to).
pub fn simulates(loaded: &LoadedScenario, options: &CertifyOptions) -> bool {
    options.simulate
        && (ismh_params(&loaded.scenario).is_some()
            || loaded
                .scenario
                .controller
                .certificate()
                .ok()
                .flatten()
                .is_some_and(|c| c.setpoint().is_some()))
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
    let mut numerics = report.numerics.clone();
    let mut storage = None;
    let hinf = match ismh_params(scenario) {
        None => {
            let path = loaded.path.as_path();
            match scenario.controller.certificate().map_err(in_file(path))? {
                Some(cert) => {
                    let s = storage_report(loaded, cert.as_ref(), options)?;
                    findings.extend(storage_findings(&s));
                    storage = Some(s);
                }
                None => findings.push(format!(
                    "`{controller}` has no storage function to certify \
                     (ControllerPlugin::certificate): only the gain conditions above."
                )),
            }
            None
        }
        Some(params) => {
            let rho = output_weight(loaded, options)?;
            let h = hinf_report(loaded, params, rho, options, &mut findings)?;
            numerics.extend(fjr_numerics(params, &h)?);
            Some(h)
        }
    };
    findings.extend(numerics.iter().filter_map(unresolved_finding));
    Ok(ScenarioCertificate {
        scenario: loaded.path.clone(),
        name: scenario.metadata.name.clone(),
        controller,
        bounds: report.bounds,
        conditions,
        hinf,
        storage,
        numerics,
        findings,
    })
}

/// The FJR certificate's margins next to their resolution (docs/method.md §6, §10,
/// §11): the exact HJI test at the scenario's point (when it holds) against the
/// rounding of M, and the certified γ (when the point is certified) against the
/// accuracy of the true gain of the exact loop with u0 on.
fn fjr_numerics(params: &IsmhFjrParams<f64>, h: &HinfReport) -> Result<Vec<NumericalCheck>> {
    let mut out = Vec::new();
    if h.point.exact_holds {
        out.push(hji_numerics(params, h.rho, h.epsilon)?);
    }
    if let (true, Some(g)) = (h.point.certified, h.true_gain(DerivativeModel::Exact, true)) {
        let gamma = params.gamma;
        out.push(NumericalCheck {
            id: "certified_gamma".into(),
            statement: format!(
                "the certified γ = {} exceeds the true gain {} of the exact linear loop by \
                 more than the norm resolves (relative; docs/method.md §6.7, §10)",
                fmt_g(gamma),
                fmt_g(g.value)
            ),
            margin: (gamma - g.value) / gamma,
            resolution: (g.upper_bound - g.value) / g.value + g.evaluation_error,
            residual: f64::NAN,
            condition: f64::NAN,
        });
    }
    Ok(out)
}

/// A certificate whose margin the numerics do not resolve (none when resolved).
fn unresolved_finding(check: &NumericalCheck) -> Option<String> {
    (!check.resolved()).then(|| {
        format!(
            "Numerics: {} is not resolved — margin {:.3e} against a resolution of {:.3e}; \
             the certificate cannot be told from its failure in floating point (raise the \
             margin or rescale the model).",
            check.statement, check.margin, check.resolution
        )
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
                "`{}` needs > {} (short by {}){}",
                c.statement,
                fmt_g(c.required),
                fmt_g(-c.margin),
                c.fix.as_ref().map(|f| format!(": {f}")).unwrap_or_default()
            )
        })
        .collect();
    Some(format!(
        "{} {} of {} gain conditions for W_m = {}, W_u = {}: \
         {}. No sliding mode is guaranteed for this scenario's disturbances, so the H∞ \
         certificate below — a statement about the motion on the sliding manifold — does \
         not cover them.",
        match &first.fix {
            None => format!("The switching gain {} violates", fmt_g(first.actual)),
            Some(_) => "The switching law violates".to_string(),
        },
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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::certify::fixtures::{analysis, loaded};
    use crate::certify::SignalKind;
    use toml::Value::Float;

    fn hinf(cert: &ScenarioCertificate) -> &HinfReport {
        cert.hinf.as_ref().unwrap()
    }

    #[test]
    fn the_paper_gain_sets_certify_the_published_gammas() {
        // docs/method.md §6.6: smallest γ at ρ = 1 by the exact test and by [49], inf γ/ρ
        // and the ρ for which some γ is feasible, for sets 1 [67] and 2 [68].
        for (file, exact, paper49, infimum, rho_limit) in [
            (
                "paper_sim1_ismh.toml",
                0.2020018,
                0.4079413,
                0.2019951746,
                122.91,
            ),
            (
                "paper_sim2_ismh.toml",
                0.2018224,
                0.4066237,
                0.2016627773,
                25.07,
            ),
        ] {
            let cert = certify(&loaded(file, &[]), &analysis()).unwrap();
            let h = hinf(&cert);
            assert!((h.exact.smallest_gamma.unwrap() - exact).abs() < 5e-7);
            assert!((h.paper49.smallest_gamma.unwrap() - paper49).abs() < 5e-7);
            assert!((h.exact.infimum_gamma_over_rho.unwrap() - infimum).abs() < 1e-8);
            assert!((h.exact.feasible_rho_limit - rho_limit).abs() < 5e-3);
            // §6.6: ρ = 1, γ = 0.25, ε = 0.05, β2 = 0.6, β5 = 0.03 is feasible for both sets,
            // every eigenvalue of M ≤ −0.44; [49] is not met there.
            assert!(h.point.certified && !h.point.paper49_holds);
            assert!(h.point.hji_eigenvalues.iter().all(|v| *v <= -0.44));
            // The true gain (§6.7) is below the certified γ and unchanged by u0 (E8).
            assert!(h.closed_form_gain < exact);
            // Equal in exact arithmetic; the two norms are of different closed loops.
            let [on, off] = h.e8.exact;
            assert!(h.e8.unchanged_exact && (on - off).abs() <= 1e-12 * off);
            assert!(h.empirical.is_empty());
        }
    }

    #[test]
    fn the_findings_say_what_fails() {
        let cert = certify(&loaded("paper_sim1_ismh.toml", &[]), &analysis()).unwrap();
        // Γ = 0.05 violates all three ISM conditions (erratum E2).
        assert!(cert.conditions.iter().all(|c| !c.holds));
        assert!(cert.findings[0].starts_with("The switching gain 0.05 violates 3 of 3"));
        // The [49] lines for k_pf and k_df ask nothing (erratum E5).
        assert!(cert
            .findings
            .iter()
            .any(|f| f.starts_with("The [49] lines for k_pf, k_df")));
        // The nominal-derivative system's gain is above the certified γ.
        assert!(cert
            .findings
            .iter()
            .any(|f| f.starts_with("The realisable controller (nominal derivatives)")));
        let above = certify(
            &loaded(
                "sim1_ismh_gamma_above_bound.toml",
                &[("controller.switching_gain", Float(1.5))],
            ),
            &analysis(),
        )
        .unwrap();
        assert!(above.conditions.iter().all(|c| c.holds));
        assert!(!above.findings[0].starts_with("The switching gain"));
    }

    #[test]
    fn only_the_ismh_controller_has_an_h_infinity_part() {
        let cert = certify(&loaded("paper_sim1_cao_xu.toml", &[]), &analysis()).unwrap();
        assert!(cert.hinf.is_none());
        assert!(!cert.conditions.is_empty());
        let last = cert.findings.last().unwrap();
        assert!(last.contains(&format!("`{}`", cert.controller)), "{last}");
    }

    #[test]
    fn a_plant_unlike_the_model_is_reported() {
        let same = loaded("paper_sim1_ismh.toml", &[]);
        let params = ismh_params(&same.scenario).unwrap();
        assert_eq!(plant_finding(&same.scenario, params), None);
        let heavier = loaded("paper_sim1_ismh.toml", &[("plant.m", Float(2.0))]);
        let finding = plant_finding(&heavier.scenario, params).unwrap();
        assert!(
            finding.starts_with("The plant (m = 2, k = 100"),
            "{finding}"
        );
    }

    #[test]
    fn the_output_weight_must_be_positive() {
        let zero = loaded(
            "paper_sim1_ismh.toml",
            &[("simulation.output_weight", Float(0.0))],
        );
        match certify(&zero, &analysis()) {
            Err(CliError::Usage(message)) => {
                assert!(message.contains("simulation.output_weight") && message.contains("--rho"));
            }
            other => panic!("expected a usage error, got {:?}", other.map(|c| c.name)),
        }
        let given = CertifyOptions {
            rho: Some(0.5),
            ..analysis()
        };
        assert_eq!(hinf(&certify(&zero, &given).unwrap()).rho, 0.5);
    }

    fn gain(derivatives: DerivativeModel, hinf_on: bool, value: f64) -> TrueGain {
        TrueGain {
            derivatives,
            hinf_on,
            value,
            peak_frequency: 7.0,
            upper_bound: value,
            evaluation_error: 1e-15,
            sweep_value: value,
            sweep_peak_frequency: 7.0,
            slowest_decay: 2.5,
            fastest_pole: 6280.0,
        }
    }

    fn gains(exact: [f64; 2], nominal: [f64; 2]) -> Vec<TrueGain> {
        use DerivativeModel::{Exact, Nominal};
        vec![
            gain(Exact, true, exact[0]),
            gain(Exact, false, exact[1]),
            gain(Nominal, true, nominal[0]),
            gain(Nominal, false, nominal[1]),
        ]
    }

    #[test]
    fn the_e8_summary_follows_the_numbers() {
        let e8 = e8_summary(
            DerivativeModel::Nominal,
            &gains([0.2, 0.2], [0.25, 0.28]),
            &[],
        );
        assert!(e8.unchanged_exact && e8.exact_relative_change == 0.0);
        assert!((e8.nominal_relative_change - 0.03 / 0.28).abs() < 1e-15);
        assert!(e8.statement.contains("unchanged in the exact model"));
        assert!(e8.statement.contains("it lowers it noticeably"));
        assert!(e8.statement.contains("(-10.7 %)"), "{}", e8.statement);
        assert_eq!(e8.empirical_peak, None);

        let e8 = e8_summary(
            DerivativeModel::Exact,
            &gains([0.2, 0.3], [0.29, 0.28]),
            &[],
        );
        assert!(!e8.unchanged_exact);
        assert!(e8
            .statement
            .contains("changes the w_u → z gain of the exact model"));
        assert!(e8.statement.contains("it raises it a little"));
    }

    #[test]
    fn the_e8_summary_takes_the_steady_gain_of_the_peak_sines() {
        let run = |hinf_on, kind, at: f64, steady| EmpiricalGain {
            signal: "s".into(),
            kind,
            frequency: Some(7.0),
            hinf_on,
            derivatives: DerivativeModel::Nominal,
            horizon: 1.0,
            signal_bound: 1.0,
            sliding_guaranteed: true,
            gamma_hat: 0.1,
            steady_window: Some([0.5, 1.0]),
            steady_gamma_hat: Some(steady),
            gain_at_frequency: Some(at),
            true_norm: 0.3,
            rhs_evals: 0,
        };
        let runs = [
            run(true, SignalKind::Sine, 0.2, 0.19), // not at the peak
            run(true, SignalKind::Sine, 0.3, 0.29),
            run(false, SignalKind::Sine, 0.3, 0.28),
        ];
        let e8 = e8_summary(
            DerivativeModel::Nominal,
            &gains([0.2, 0.2], [0.3, 0.3]),
            &runs,
        );
        assert_eq!(e8.empirical_peak, Some([0.29, 0.28]));
        assert!(e8.statement.contains("γ̂ = 0.29 with u0, 0.28 without."));
        // Without the peak run of one setting there is no pair.
        let e8 = e8_summary(
            DerivativeModel::Nominal,
            &gains([0.2, 0.2], [0.3, 0.3]),
            &runs[..2],
        );
        assert_eq!(e8.empirical_peak, None);
    }

    #[test]
    fn numerics_put_the_certified_margins_next_to_their_resolution() {
        // The paper's set 1 at γ = 0.25: certified, true gain 0.2019952 (E8), so the
        // relative margin of γ is (0.25 − 0.2019952)/0.25, far above the norm's accuracy.
        let cert = certify(&loaded("paper_sim1_ismh.toml", &[]), &analysis()).unwrap();
        let ids: Vec<&str> = cert.numerics.iter().map(|n| n.id.as_str()).collect();
        assert_eq!(ids, ["hji_exact", "certified_gamma"]);
        let gamma = &cert.numerics[1];
        assert!(
            (gamma.margin - (0.25 - 0.2019952) / 0.25).abs() < 1e-6,
            "{gamma:?}"
        );
        assert!(cert.numerics.iter().all(|n| n.resolved()));
        assert!(!cert.findings.iter().any(|f| f.starts_with("Numerics:")));
        // A margin below its resolution is a finding that says by how much.
        let mut weak = gamma.clone();
        weak.margin = 1e-13;
        let finding = unresolved_finding(&weak).unwrap();
        assert!(
            finding.contains("1.000e-13") && finding.contains("not resolved"),
            "{finding}"
        );
        assert_eq!(unresolved_finding(gamma), None);
    }

    #[test]
    fn a_gamma_hat_above_the_norm_is_a_finding_with_its_reason() {
        let e = |gamma_hat, sliding_guaranteed| EmpiricalGain {
            signal: "noise".into(),
            kind: SignalKind::Noise,
            frequency: None,
            hinf_on: false,
            derivatives: DerivativeModel::Nominal,
            horizon: 6.0,
            signal_bound: 4.0,
            sliding_guaranteed,
            gamma_hat,
            steady_window: None,
            steady_gamma_hat: None,
            gain_at_frequency: None,
            true_norm: 0.25,
            rhs_evals: 0,
        };
        assert_eq!(exceeded_norm_finding(&e(0.25 * 1.0009, true)), None);
        let numerical = exceeded_norm_finding(&e(0.26, true)).unwrap();
        assert!(numerical.contains("numerical error"));
        let no_sliding = exceeded_norm_finding(&e(0.26, false)).unwrap();
        assert!(no_sliding.contains("the ISM condition fails"));
    }

    #[test]
    fn the_certified_gamma_against_the_true_gains() {
        let e8 = e8_summary(
            DerivativeModel::Nominal,
            &gains([0.2, 0.2], [0.25, 0.28]),
            &[],
        );
        let bounds = true_gain_findings(0.3, &e8);
        assert_eq!(bounds.len(), 1);
        assert!(bounds[0].contains("0.2 — below the certified 0.3"));
        let between = true_gain_findings(0.22, &e8);
        assert_eq!(between.len(), 2);
        assert!(between[1].contains("whose true gain is 0.25 with u0 (0.28 without)"));
        let under = true_gain_findings(0.1, &e8);
        assert!(under[0].contains("ABOVE the certified 0.1"));
    }
}

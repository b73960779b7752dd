//! How sup |s| of the switching laws shrinks with the integration step h or the sampling
//! period T on the paper's plant (simulation 1, w_m = w_u = sin t, the variants of the
//! report's section "Switching laws compared"), against theory:
//!
//! * the explicit sign law integrated at h leaves the surface by O(h) before the next
//!   step turns it back: halving h halves sup |s|;
//! * super-twisting (19.5) discretised at h keeps s within O(h²) (Levant 2003): halving h
//!   divides sup |s| by about 4;
//! * the implicit sampled law (15.4) puts the undisturbed prediction s⁺ on the surface,
//!   so s keeps one sample's drift of the perturbation, s ≈ T·(DB (w_m + r) + DB⊥ w_u),
//!   r the matched remainder of the nominal derivatives, |r| ≤ c_r W_u (4.7); over
//!   t ∈ [1, 1.6] s, which holds the peak of sin t at π/2, sup |s|/T lies in
//!   [|DB|(1 − c_r) − |DB⊥|, |DB|(1 + c_r) + |DB⊥|]: O(T), not O(T²).

use ismh::AffineSystem;
use ismh_controllers::IsmhFjrParams;
use ismh_suite::paper::report::laws::{law_scenario, sup_abs_s_from, Law};
use ismh_suite::paper::study::PaperSimulation;
use nalgebra::SVector;

/// Horizon (s): past the transient and over the peak of sin t at π/2.
const HORIZON: f64 = 1.6;

/// sup |s| is taken from here on (s).
const SETTLED: f64 = 1.0;

/// sup |s| for t ≥ 1 s of `law` at RK4 step `step` (and period `period` when sampled),
/// recorded every 5 steps (odd, so the sign law's switching at the step shows).
fn sup_s(law: Law, step: f64, period: f64) -> f64 {
    let loaded = law_scenario(law.key(), law, step, period, HORIZON, Some(5.0 * step)).unwrap();
    let run = loaded.scenario.run(None).unwrap();
    assert!(run.failure.is_none(), "{law:?}: {:?}", run.failure);
    sup_abs_s_from(&run, SETTLED)
}

#[test]
fn halving_the_step_halves_the_sign_laws_band() {
    let (coarse, fine) = (sup_s(Law::Sign, 2e-5, 0.0), sup_s(Law::Sign, 1e-5, 0.0));
    let ratio = coarse / fine;
    assert!(
        (1.8..=2.2).contains(&ratio),
        "sup|s| {coarse:e} at h = 2e-5, {fine:e} at 1e-5: ratio {ratio}, theory 2"
    );
}

#[test]
fn halving_the_step_divides_super_twistings_sup_s_by_more_than_three() {
    let law = Law::SuperTwisting;
    let (coarse, fine) = (sup_s(law, 2e-5, 0.0), sup_s(law, 1e-5, 0.0));
    let ratio = coarse / fine;
    assert!(
        (3.0..=5.0).contains(&ratio),
        "sup|s| {coarse:e} at h = 2e-5, {fine:e} at 1e-5: ratio {ratio}, theory 4"
    );
}

#[test]
fn the_implicit_sampled_law_keeps_one_samples_drift_of_the_perturbation() {
    let sim = PaperSimulation::One;
    let params: IsmhFjrParams<f64> = sim.ismh();
    let controller = params.build(sim.reference()).unwrap();
    // DB and DB⊥ of the surface on the error system (constant for the FJR).
    let system = &controller.backstepping().error_system;
    let (x, d) = (SVector::<f64, 4>::zeros(), controller.surface().d);
    let db = (d * system.input_matrix(&x, 0.0))[(0, 0)].abs();
    let dbp = (d * system.unmatched_matrix(&x, 0.0))[(0, 0)].abs();
    // The nominal derivatives add a matched remainder of at most c_r·W_u (4.7).
    let m = &params.model;
    let (k, g) = (m.k - params.k_pc, m.g);
    let c_r = m.j * (k + g).abs().max((k - g).abs()) / (m.k * m.m);
    // sup over t ∈ [1, 1.6] s of |w_m| = |w_u| = |sin t| is 1 (at π/2).
    let (low, high) = (db * (1.0 - c_r) - dbp, db * (1.0 + c_r) + dbp);
    for period in [4e-5, 2e-5] {
        let per_t = sup_s(Law::ImplicitSign, period / 2.0, period) / period;
        assert!(
            0.995 * low <= per_t && per_t <= 1.005 * high,
            "T = {period:e}: sup|s|/T = {per_t}, theory in [{low}, {high}]"
        );
    }
}

//! Theory tests of the FJR closed loop against docs/method.md: the error
//! system \[35\]–\[36\], the sliding mode when Γ exceeds the bound of \[11\], the HJI
//! certificate of the corrected \[43\]–\[49\], and the closed-loop eigenvalues.

use ismh::{
    hji_residual, ControllerMode, HInfController, IntegralSlidingSurface, NonlinearHInf,
    QuadraticStorage, StorageFunction, SwitchingFunction, WeightedStateOutput,
};
use ismh_controllers::{CaoXuFjrParams, DerivativeModel, IsmhFjrParams};
use ismh_suite::paper::study::{
    paper_matched, paper_unmatched, simulate_fjr, PaperSimulation, RunSettings,
};
use ismh_suite::scenario::integrator::IntegratorSpec;
use nalgebra::{Matrix4, RowVector4, SVector, Vector4};

fn settings(horizon: f64, step: f64, output: f64) -> RunSettings {
    RunSettings {
        horizon,
        output_interval: output,
        integrator: IntegratorSpec::Rk4(ismh_suite::integrators::Rk4 { step }),
        derivatives: DerivativeModel::Exact,
        ..RunSettings::default()
    }
}

/// With oracle derivatives, the recorded errors obey ẋ = f(x) + B(u + w_m) + B⊥ w_u of
/// docs/method.md §4 (checked by central differences on a fine grid, smooth switching law).
#[test]
fn plant_errors_satisfy_the_error_system() {
    for sim in [PaperSimulation::One, PaperSimulation::Two] {
        let mut p = sim.ismh();
        p.derivatives = DerivativeModel::Exact;
        p.switching_gain = 1.5;
        p.switching = SwitchingFunction::Tanh { width: 5.0 };
        let system = p.error_system();
        let controller = p.build(sim.reference()).unwrap();
        // A fine grid: the closed loop has a pole near −6.3·10³ s⁻¹ (erratum E3), so the
        // central difference needs dt ≪ 1.6·10⁻⁴ s to be accurate.
        let dt = 2e-6;
        let run = simulate_fjr(
            controller,
            paper_matched(),
            paper_unmatched(),
            &settings(0.3, 1e-6, dt),
        )
        .unwrap();
        let tr = &run.trajectory;
        let (mut worst, mut scale): (f64, f64) = (0.0, 0.0);
        for k in 1..tr.len() - 1 {
            // Skip the instants next to a jump of the square-wave w_m (t = π).
            if (tr[k].t - std::f64::consts::PI).abs() < 3.0 * dt {
                continue;
            }
            let fd = (tr[k + 1].error - tr[k - 1].error) / (2.0 * dt);
            let s = &tr[k];
            let u = s.input[0] - torque_without_u(&p, s);
            let rhs = ismh::AffineSystem::dynamics(
                &system,
                &s.error,
                s.t,
                &nalgebra::Vector1::new(u),
                &s.matched,
                &s.unmatched,
            );
            worst = worst.max((fd - rhs).amax());
            scale = scale.max(rhs.amax());
        }
        // Relative to the largest |ẋ| of the run: the central difference itself is
        // accurate to about (6.3·10³·dt)²/6 ≈ 3·10⁻⁵ of the fast mode.
        assert!(
            worst < 1e-4 * scale,
            "{sim:?}: residual {worst}, scale {scale}"
        );
    }
}

/// u = τ − [k(θ − q) + k_df x4 + k_pf x3 + J θ̈_d] = u0 + u1, from the recorded parts.
fn torque_without_u(_p: &IsmhFjrParams<f64>, s: &ismh::Sample<f64, 4, 1, 1>) -> f64 {
    s.input[0] - s.nominal[0] - s.switching[0]
}

fn sup_sliding(gain: f64, step: f64, function: SwitchingFunction<f64>) -> (f64, bool) {
    let sim = PaperSimulation::One;
    let mut p = sim.ismh();
    p.switching_gain = gain;
    p.switching = function;
    let holds = p.conditions(1.0, 1.0).unwrap().iter().all(|c| c.holds());
    let controller = p.build(sim.reference()).unwrap();
    let mut st = settings(4.0, step, 1e-3);
    st.derivatives = DerivativeModel::Nominal;
    let run = simulate_fjr(controller, paper_matched(), paper_unmatched(), &st).unwrap();
    (run.metrics.sup_abs_sliding, holds)
}

/// Γ > W_m + …: the sliding variable stays O(h) for the square-wave w_m (docs/method.md §2); with
/// the paper's Γ = 0.05 it does not, and the conditions say why (erratum E2).
#[test]
fn sliding_mode_exists_exactly_when_the_gain_condition_holds() {
    let (gamma, w_m, j) = (1.5, 1.0, 0.02);
    for h in [2e-5, 1e-5] {
        let (sup, holds) = sup_sliding(gamma, h, SwitchingFunction::Sign);
        assert!(holds);
        // |ṡ| ≤ (Γ + W_m + remainder)/J: one step moves s by at most h·(Γ + W_m + 0.02)/J.
        let bound = 2.0 * h * (gamma + w_m + 0.02) / j;
        assert!(sup <= bound, "h = {h}: sup|s| = {sup} > {bound}");
    }
    let (sup_paper, holds_paper) = sup_sliding(0.05, 1e-5, SwitchingFunction::Sign);
    assert!(!holds_paper);
    assert!(sup_paper > 1.0, "paper gain: sup|s| = {sup_paper}");
    let conditions = IsmhFjrParams::<f64>::paper_sim1()
        .conditions(1.0, 1.0)
        .unwrap();
    let paper11 = conditions.iter().find(|c| c.id == "gain_paper_11").unwrap();
    // [11]: Γ > W_m + (‖B⊥‖/‖B‖) W_u = 1 + J/m.
    assert!((paper11.required - (1.0 + 0.02 / 1.0001)).abs() < 1e-12);
    assert!(paper11.to_string().contains("VIOLATED"));
}

/// The paper's printed law −Γ sgn(s) (erratum E1) makes s diverge where the corrected
/// law slides.
#[test]
fn literal_paper_switching_law_diverges() {
    let (sup_literal, _) = sup_sliding(1.5, 1e-5, SwitchingFunction::PaperLiteralSignOfS);
    let (sup_corrected, _) = sup_sliding(1.5, 1e-5, SwitchingFunction::Sign);
    assert!(
        sup_literal > 100.0 * sup_corrected,
        "{sup_literal} vs {sup_corrected}"
    );
}

/// Deterministic pseudo-random points in [−1, 1]⁴ scaled per component.
fn sample_points(n: usize, scale: [f64; 4]) -> impl Iterator<Item = Vector4<f64>> {
    let mut state: u64 = 0x9E37_79B9_7F4A_7C15;
    let mut next = move || {
        state = state
            .wrapping_mul(6_364_136_223_846_793_005)
            .wrapping_add(1_442_695_040_888_963_407);
        ((state >> 11) as f64 / (1u64 << 53) as f64) * 2.0 - 1.0
    };
    (0..n).map(move |_| Vector4::from_fn(|i, _| next() * scale[i]))
}

fn certificate(p: &IsmhFjrParams<f64>, rho: f64, eps: f64) -> impl Fn(&Vector4<f64>) -> f64 + '_ {
    let system = p.error_system();
    let surface = IntegralSlidingSurface::new(RowVector4::new(0.0, 0.0, 0.0, 1.0));
    let g1 = surface
        .reduced_disturbance_matrix(&system, &SVector::zeros(), 0.0)
        .unwrap();
    let hinf =
        NonlinearHInf::new(QuadraticStorage::new(p.storage_matrix()).unwrap(), p.gamma).unwrap();
    let perf = WeightedStateOutput {
        output_weight: rho,
        epsilon: eps,
    };
    move |x| hji_residual(&system, &g1, &hinf, &perf, x, 0.0).residual
}

/// The feasible point of the certificate spec (ρ = 1, γ = 0.25, ε = 0.05, β2 = 0.6,
/// β5 = 0.03): H ≤ −0.44‖x‖² (all eigenvalues of M ≤ −0.44), V > 0; γ = 0.1 < inf γ
/// ≈ 0.202 violates the HJI inequality somewhere.
#[test]
fn hji_residual_certifies_the_feasible_point_and_rejects_a_violating_one() {
    for sim in [PaperSimulation::One, PaperSimulation::Two] {
        let p = sim.ismh();
        assert_eq!((p.gamma, p.beta2, p.beta5), (0.25, 0.6, 0.03));
        let (b1, b3) = p.beta1_beta3();
        let (b1_ref, b3_ref) = match sim {
            PaperSimulation::One => (30.0030, 632_500.0),
            PaperSimulation::Two => (36.0024, 128_000.0),
        };
        assert!(
            (b1 - b1_ref).abs() < 1e-4 && (b3 - b3_ref).abs() < 1e-6,
            "{b1} {b3}"
        );
        let storage = QuadraticStorage::new(p.storage_matrix()).unwrap();
        assert!(storage.is_positive_definite());
        let h = certificate(&p, 1.0, 0.05);
        let scale = [1.0, 10.0, 0.1, 1.0];
        for x in sample_points(20_000, scale) {
            let bound = -0.44 * x.norm_squared();
            assert!(
                h(&x) <= bound * (1.0 - 1e-9),
                "{sim:?}: H({x:?}) = {} > {bound}",
                h(&x)
            );
            assert!(storage.value(&x, 0.0) > 0.0);
        }
        let mut bad = p.clone();
        bad.gamma = 0.1;
        let hb = certificate(&bad, 1.0, 0.05);
        let violated = sample_points(20_000, scale).filter(|x| hb(x) > 0.0).count();
        assert!(
            violated > 0,
            "{sim:?}: γ = 0.1 should violate the HJI inequality"
        );
    }
}

fn sorted_eigenvalues(a: &Matrix4<f64>) -> Vec<(f64, f64)> {
    let mut ev: Vec<(f64, f64)> = a
        .complex_eigenvalues()
        .iter()
        .map(|c| (c.re, c.im))
        .collect();
    ev.sort_by(|x, y| (x.0, x.1).partial_cmp(&(y.0, y.1)).unwrap());
    ev
}

fn assert_eigenvalues(a: &Matrix4<f64>, expected: &[(f64, f64)], what: &str) {
    let mut want = expected.to_vec();
    want.sort_by(|x, y| (x.0, x.1).partial_cmp(&(y.0, y.1)).unwrap());
    let got = sorted_eigenvalues(a);
    for (g, w) in got.iter().zip(&want) {
        // The reference values carry five significant digits.
        let tol = 6e-5 * (w.0.hypot(w.1)).max(1.0);
        assert!(
            (g.0 - w.0).abs() < tol && (g.1 - w.1).abs() < tol,
            "{what}: got {got:?}, expected {want:?}"
        );
    }
}

/// Closed-loop eigenvalues of the error system with u = u0 + u1eq, from the
/// controller's own u0 (read off by unit vectors), against the certificate spec.
#[test]
fn closed_loop_eigenvalues_match_the_certificate_spec() {
    let cases = [
        (
            PaperSimulation::One,
            vec![
                (-2.4998, 6.6141),
                (-2.4998, -6.6141),
                (-19.984, 0.0),
                (-6280.0, 0.0),
            ],
            vec![
                (-2.4998, 6.6141),
                (-2.4998, -6.6141),
                (-13.820, 0.0),
                (-36.180, 0.0),
            ],
        ),
        (
            PaperSimulation::Two,
            vec![
                (-2.4998, 7.3311),
                (-2.4998, -7.3311),
                (-4.0664, 0.0),
                (-6270.9, 0.0),
            ],
            vec![
                (-2.4998, 7.3311),
                (-2.4998, -7.3311),
                (-12.5, 18.541),
                (-12.5, -18.541),
            ],
        ),
    ];
    for (sim, with_u0, without_u0) in cases {
        let p = sim.ismh();
        let system = p.error_system();
        let controller = p.build(sim.reference()).unwrap();
        let b = Vector4::new(0.0, 0.0, 0.0, -1.0 / p.model.j);
        let mut k = nalgebra::RowVector4::zeros();
        for i in 0..4 {
            let u: SVector<f64, 1> = controller.nominal().control(
                &system,
                &Vector4::from_fn(|r, _| f64::from(r == i)),
                0.0,
            );
            k[i] = u[0];
        }
        let a = system.system_matrix();
        assert_eigenvalues(&(a + b * k), &with_u0, &format!("{sim:?} with u0"));
        assert_eigenvalues(&a, &without_u0, &format!("{sim:?} without u0"));
    }
}

/// u0 = (β6 x3 + β4 x4)/(2J) \[50\]: the generic H∞ law reproduces the paper's closed form.
#[test]
fn generic_hinf_law_reduces_to_equation_50() {
    let p = IsmhFjrParams::<f64>::paper_sim1();
    let controller = p.build(PaperSimulation::One.reference()).unwrap();
    let x = Vector4::new(0.3, -1.0, 0.02, 0.5);
    let u: SVector<f64, 1> = controller.nominal().control(&p.error_system(), &x, 0.0);
    let closed = (p.beta6 * x[2] + p.beta4 * x[3]) / (2.0 * p.model.j);
    assert!((u[0] - closed).abs() < 1e-12 * closed.abs());
}

/// Cao–Xu's condition ρ > W_m holds for the paper's gains, and σ slides.
#[test]
fn cao_xu_slides_with_its_paper_gains() {
    let sim = PaperSimulation::One;
    let p = CaoXuFjrParams::<f64>::paper_sim1();
    assert!(p.conditions(1.0, 1.0).unwrap().iter().all(|c| c.holds()));
    let mut st = settings(2.0, 1e-5, 1e-3);
    st.derivatives = DerivativeModel::Nominal;
    let run = simulate_fjr(
        p.build(sim.reference()).unwrap(),
        paper_matched(),
        paper_unmatched(),
        &st,
    )
    .unwrap();
    // |σ̇| ≤ (ρ + W_m + remainder)/J.
    assert!(run.metrics.sup_abs_sliding <= 2.0 * 1e-5 * (6.0 + 1.0 + 0.02) / 0.02);
}

/// The sampled controller at 10 kHz tracks like the continuous one, and its sliding
/// variable stays O(Ts).
#[test]
fn sampled_controller_matches_continuous_tracking() {
    let sim = PaperSimulation::One;
    let mut p = sim.ismh();
    p.switching_gain = 1.5;
    let mut st = settings(2.0, 1e-5, 1e-3);
    st.derivatives = DerivativeModel::Nominal;
    let cont = simulate_fjr(
        p.build(sim.reference()).unwrap(),
        paper_matched(),
        paper_unmatched(),
        &st,
    )
    .unwrap();
    st.mode = ControllerMode::Sampled { period: 1e-4 };
    let samp = simulate_fjr(
        p.build(sim.reference()).unwrap(),
        paper_matched(),
        paper_unmatched(),
        &st,
    )
    .unwrap();
    let (a, b) = (cont.metrics.errors[0].rms, samp.metrics.errors[0].rms);
    assert!(
        (a - b).abs() < 0.05 * a,
        "rms x1: continuous {a}, sampled {b}"
    );
    assert!(samp.metrics.sup_abs_sliding < 2.0 * 1e-4 * (1.5 + 1.0 + 0.02) / 0.02);
}

//! Closed-loop runs of the plants beyond the one-link FJR, checked against the theory of
//! docs/method.md §2–§3: the ISM keeps the sliding variable O(h) when Γ exceeds its (state
//! dependent) bound and makes the motion independent of the matched disturbance; the
//! regulators reach their set points; the time-varying storage satisfies the dissipation
//! inequality of the H∞ theorem along the closed loop. Also: the new plugins are
//! registered, their scenarios check, and the simulation loop allocates nothing.

mod common;

use ismh::ConstantReference;
use ismh::{
    AffineSystem, Controller, ControllerMode, Discontinuities, Integrator, Run, Simulator, Sine,
    SineReference, Square, StorageFunction, VectorSignal, Zero,
};
use ismh_controllers::backstepping::DerivativeModel;
use ismh_controllers::{IsmhArmParams, IsmhCartPoleParams, IsmhFjrVaryingParams};
use ismh_integrators::{Dopri5, Rk4};
use ismh_plants::{FlexibleArm2, FlexibleJointVaryingStiffness};
use ismh_suite::scenario::registry::{plugins, PluginKind};
use ismh_suite::scenario::scenario::Scenario;
use nalgebra::{Vector2, Vector4};

// ------------------------------------------------------------ allocation counting

use common::counting::{allocations_during, assert_counter_works, Counting};

#[global_allocator]
static GLOBAL: Counting = Counting;

/// Allocations made by `execute` after `prepare`.
fn loop_allocations<P, C, I, Wm, Wu, const N: usize, const M: usize, const K: usize>(
    sim: &mut Simulator<f64, P, C, I, Wm, Wu, N, M, K>,
) -> usize
where
    P: AffineSystem<f64, N, M, K>,
    C: Controller<f64, N, M, K>,
    I: Integrator<f64>,
    Wm: VectorSignal<f64, M>,
    Wu: VectorSignal<f64, K>,
{
    let mut buffers = sim.prepare().unwrap();
    let (allocations, outcome) = allocations_during(|| sim.execute(&mut buffers));
    outcome.unwrap();
    assert!(buffers.stats.steps_accepted > 10);
    allocations
}

// ------------------------------------------------------------ helpers

fn square(amplitude: f64, frequency: f64) -> Square<f64> {
    Square {
        amplitude,
        frequency,
        phase: 0.0,
    }
}

fn sine(amplitude: f64, frequency: f64) -> Sine<f64> {
    Sine {
        amplitude,
        frequency,
        phase: 0.0,
        offset: 0.0,
    }
}

/// max over the run of ‖x_a(t) − x_b(t)‖∞ (same output grid).
fn max_deviation<const N: usize, const M: usize, const P: usize>(
    a: &Run<f64, N, M, P>,
    b: &Run<f64, N, M, P>,
) -> f64 {
    assert_eq!(a.trajectory.len(), b.trajectory.len());
    a.trajectory
        .iter()
        .zip(&b.trajectory)
        .map(|(x, y)| (x.state - y.state).amax())
        .fold(0.0, f64::max)
}

// ------------------------------------------------------------ cart–pole

fn cart_pole_run<Wm: VectorSignal<f64, 1>, Wu: VectorSignal<f64, 1>>(
    params: &IsmhCartPoleParams,
    h: f64,
    end: f64,
    matched: Wm,
    unmatched: Wu,
) -> Run<f64, 4, 1, 1> {
    Simulator::new(
        params.system(),
        params.build().unwrap(),
        Rk4::new(h).unwrap(),
        matched,
        unmatched,
    )
    .initial_state(Vector4::new(0.0, 0.2, 0.0, 0.0))
    .horizon(0.0, end)
    .output_interval(1e-2)
    .run()
    .unwrap()
}

#[test]
fn cart_pole_is_stabilised_from_a_tilt_under_both_disturbances() {
    let params = IsmhCartPoleParams::default_design();
    let (w_m, w_u) = (1.0, 0.01);
    let h = 1e-4;
    let run = cart_pole_run(&params, h, 10.0, [square(w_m, 1.0)], [sine(w_u, 1.0)]);
    let controller = params.build().unwrap();
    let gamma = params.switching_gain;
    let mut band: f64 = 0.0;
    for s in &run.trajectory {
        // Γ above the bound of docs/method.md §2 at every visited state (B depends on θ).
        let bound = params.gain_requirement(&s.state, w_m, w_u).unwrap();
        assert!(gamma > bound, "Γ = {gamma} ≤ {bound} at {:?}", s.state);
        // The discrete-time sliding band: one step moves s by at most h|DB|(Γ + W).
        let db = controller.surface().db(controller.system(), &s.state, s.t)[(0, 0)];
        band = band.max(h * db.abs() * (gamma + bound));
    }
    assert!(
        run.metrics.sup_abs_sliding <= 2.0 * band,
        "sup|s| = {} > 2·{band}",
        run.metrics.sup_abs_sliding
    );
    // Halving h halves the sliding variable: it is O(h).
    let half = cart_pole_run(&params, h / 2.0, 3.0, [square(w_m, 1.0)], [sine(w_u, 1.0)]);
    let full = cart_pole_run(&params, h, 3.0, [square(w_m, 1.0)], [sine(w_u, 1.0)]);
    let ratio = half.metrics.sup_abs_sliding / full.metrics.sup_abs_sliding;
    assert!((0.3..0.7).contains(&ratio), "{ratio}");
    // Upright and bounded: the tilt is brought from 0.2 rad down to the small forced
    // oscillation of the pole torque.
    let late = run.trajectory.iter().filter(|s| s.t >= 5.0);
    let late_tilt = late.map(|s| s.state[1].abs()).fold(0.0, f64::max);
    assert!(late_tilt < 0.2 / 4.0, "{late_tilt}");
}

#[test]
fn cart_pole_motion_is_invariant_to_the_matched_disturbance() {
    // ISM: on the manifold (from t0, s(t0) = 0) the motion does not depend on w_m, so the
    // runs with and without the cart force agree up to the O(h) of the discrete sliding
    // mode — and the matched-only run converges to the upright.
    let params = IsmhCartPoleParams::default_design();
    let deviation = |h: f64| {
        let with = cart_pole_run(&params, h, 5.0, [square(1.0, 1.0)], [sine(0.01, 1.0)]);
        let without = cart_pole_run(&params, h, 5.0, [Zero {}], [sine(0.01, 1.0)]);
        max_deviation(&with, &without)
    };
    let (d1, d2) = (deviation(1e-4), deviation(5e-5));
    assert!(d1 < 1e-3, "{d1}");
    assert!((0.3..0.7).contains(&(d2 / d1)), "{d1} {d2}");
    let matched_only = cart_pole_run(&params, 1e-4, 20.0, [square(1.0, 1.0)], [Zero {}]);
    let end = matched_only.trajectory.last().unwrap().state;
    assert!(end.amax() < 1e-3, "{end}");
}

// ------------------------------------------------------------ two-link arm

fn arm_run<Wm: VectorSignal<f64, 2>, Wu: VectorSignal<f64, 2>>(
    matched: Wm,
    unmatched: Wu,
    end: f64,
    h: f64,
) -> Run<f64, 8, 2, 2> {
    let params = IsmhArmParams::default_design();
    let arm = FlexibleArm2::<f64>::default_two_link();
    let (x0, _) = arm.equilibrium(&Vector2::zeros());
    Simulator::new(
        arm,
        params.build().unwrap(),
        Rk4::new(h).unwrap(),
        matched,
        unmatched,
    )
    .initial_state(x0)
    .horizon(0.0, end)
    .output_interval(1e-2)
    .run()
    .unwrap()
}

#[test]
fn arm_moves_to_and_holds_the_set_point_under_both_disturbances() {
    let params = IsmhArmParams::default_design();
    let q_star = Vector2::from_row_slice(&params.setpoint);
    let matched = || [square(1.0, 1.0), square(1.0, 1.5)];
    let unmatched = [sine(0.5, 1.0), sine(0.5, 2.0)];
    let both = arm_run(matched(), unmatched, 10.0, 1e-4);
    // The sliding band of the multi-input ISM: DB = J⁻¹, Γ > W_m.
    let j_min = params
        .arm()
        .links
        .iter()
        .map(|l| l.rotor_inertia)
        .fold(f64::INFINITY, f64::min);
    let band = 1e-4 / j_min * (params.switching_gain + 1.0);
    assert!(
        both.metrics.sup_abs_sliding <= 2.0 * band,
        "{}",
        both.metrics.sup_abs_sliding
    );
    // Invariance to the matched motor disturbances, up to the O(h) of the discrete
    // sliding mode: small against the move, and halved with h.
    let unmatched_only = arm_run([Zero {}, Zero {}], unmatched, 10.0, 1e-4);
    let dev = max_deviation(&both, &unmatched_only);
    assert!(dev < 0.01 * (q_star - Vector2::zeros()).amax(), "{dev}");
    let dev_at = |h: f64| {
        let a = arm_run(matched(), unmatched, 2.0, h);
        let b = arm_run([Zero {}, Zero {}], unmatched, 2.0, h);
        max_deviation(&a, &b)
    };
    let ratio = dev_at(5e-5) / dev_at(1e-4);
    assert!((0.3..0.7).contains(&ratio), "{ratio}");
    // Held: with the matched disturbance alone the arm settles at the set point exactly
    // (the set point is an equilibrium of the sliding motion, asymptotically stable).
    let matched_only = arm_run(matched(), [Zero {}, Zero {}], 10.0, 1e-4);
    let end = matched_only.trajectory.last().unwrap();
    let q_end = end.state.fixed_rows::<2>(0).into_owned();
    assert!((q_end - q_star).amax() < 1e-4, "{q_end} vs {q_star}");
    // Under both, the links stay near q* once the move is over: the unmatched link
    // torques leave a forced oscillation much smaller than the move (0.5 rad).
    let late = both
        .trajectory
        .iter()
        .filter(|s| s.t >= 5.0)
        .map(|s| (s.state.fixed_rows::<2>(0) - q_star).amax())
        .fold(0.0, f64::max);
    assert!(late < 0.1, "{late}");
    println!(
        "arm: late |q − q*| ≤ {late:.4} rad, sup|s| = {:.2e}",
        both.metrics.sup_abs_sliding
    );
}

// ------------------------------------------------------------ varying stiffness

#[test]
fn varying_stiffness_loop_satisfies_the_dissipation_inequality_of_its_time_varying_storage() {
    // Exact derivatives make the error system of the controller exact; on the sliding
    // manifold the H∞ theorem (docs/method.md §3) gives, with V(x, t) = xᵀX(t)x,
    // ∫(ρ²‖x‖² + ‖u0‖² + ε‖x‖²) dt + V(x(T), T) − V(x(0), 0) ≤ γ² ∫ w_u² dt.
    // Holding q_d = 0 from rest at q = 0 starts at x(0) = 0: the L2-gain bound itself.
    let params = IsmhFjrVaryingParams {
        derivatives: DerivativeModel::Exact,
        ..IsmhFjrVaryingParams::default_design()
    };
    let design = params.design().unwrap();
    let plant = FlexibleJointVaryingStiffness::new(params.model).unwrap();
    let wu = [sine(1.0, 1.0)];
    let h = 5e-5;
    let mut sim = Simulator::new(
        plant,
        params.build(ConstantReference { value: 0.0 }).unwrap(),
        Rk4::new(h).unwrap(),
        [square(1.0, 1.0)],
        wu,
    )
    .horizon(0.0, 10.0)
    .output_interval(1e-3);
    let run = sim.run().unwrap();
    let rho2 = params.output_weight.powi(2);
    let integrand = |s: &ismh::Sample<f64, 4, 1, 1>| {
        (rho2 + params.penalty) * s.error.norm_squared() + s.nominal.norm_squared()
    };
    let (mut lhs, mut rhs) = (0.0, 0.0);
    for pair in run.trajectory.windows(2) {
        let dt = pair[1].t - pair[0].t;
        lhs += 0.5 * dt * (integrand(&pair[0]) + integrand(&pair[1]));
        let w = |s: &ismh::Sample<f64, 4, 1, 1>| s.unmatched[0].powi(2);
        rhs += 0.5 * dt * (w(&pair[0]) + w(&pair[1]));
    }
    let (first, last) = (&run.trajectory[0], run.trajectory.last().unwrap());
    let v = |s: &ismh::Sample<f64, 4, 1, 1>| design.storage.value(&s.error, s.t);
    let supply = params.gamma.powi(2) * rhs;
    let stored = v(last) - v(first);
    assert!(
        lhs + stored <= supply,
        "∫‖z‖² + F = {lhs}, ΔV = {stored}, γ²∫w² = {supply}"
    );
    // The run starts on the origin, and the disturbance supplies energy throughout.
    assert!(first.error.amax() < 1e-12 && rhs > 4.0 && lhs > 0.0);
    // Γ > W_m, so the sliding variable stays in the O(h) band h|DB|(Γ + W_m).
    let band = h / params.model.j * (params.switching_gain + 1.0);
    assert!(
        run.metrics.sup_abs_sliding <= 2.0 * band,
        "{}",
        run.metrics.sup_abs_sliding
    );
    // ∂V/∂t is at work: V(x, t) changes with t at fixed x.
    let x = Vector4::repeat(1.0);
    let quarter = core::f64::consts::FRAC_PI_2 / params.model.stiffness_frequency;
    assert!((design.storage.value(&x, 0.0) - design.storage.value(&x, quarter)).abs() > 1e-3);
}

// ------------------------------------------------------------ plugins and scenarios

#[test]
fn new_plugins_are_registered_and_their_scenarios_check() {
    let all = plugins();
    for (kind, name) in [
        (PluginKind::Plant, "cart_pole"),
        (PluginKind::Plant, "flexible_arm2"),
        (PluginKind::Plant, "flexible_joint_varying_stiffness"),
        (PluginKind::Controller, "ismh_cart_pole"),
        (PluginKind::Controller, "ismh_arm2"),
        (PluginKind::Controller, "ismh_fjr_varying"),
    ] {
        assert!(
            all.iter().any(|e| e.kind == kind && e.name == name),
            "{name}"
        );
    }
    let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("scenarios");
    for file in [
        "cart_pole_ismh.toml",
        "cart_pole_sampled_1khz.toml",
        "arm2_setpoint.toml",
        "arm2_setpoint_tanh.toml",
        "fjr_varying_stiffness.toml",
    ] {
        let s = Scenario::load(&dir.join(file)).unwrap();
        let report = s.check().unwrap_or_else(|e| panic!("{file}: {e}"));
        assert!(
            report.conditions.iter().all(|c| c.holds()),
            "{file}: {:?}",
            report.conditions
        );
    }
    // A cart–pole under the arm's controller is refused by dimension.
    let cart: toml::Table =
        toml::from_str(&std::fs::read_to_string(dir.join("cart_pole_ismh.toml")).unwrap()).unwrap();
    let arm_text = std::fs::read_to_string(dir.join("arm2_setpoint.toml")).unwrap();
    let mixed = Scenario::parse_toml_with(
        &arm_text,
        &dir.join("mixed.toml"),
        &[
            ("plant", cart["plant"].clone()),
            ("simulation.initial_state", toml::Value::Array(Vec::new())),
        ],
    )
    .unwrap();
    let err = mixed.check().unwrap_err().to_string();
    assert!(
        err.contains("cart_pole") && err.contains("ismh_arm2"),
        "{err}"
    );
}

#[test]
fn simulation_loop_allocates_nothing_for_the_new_plants() {
    let modes = [
        ControllerMode::Continuous,
        ControllerMode::Sampled { period: 1e-3 },
    ];
    for mode in modes {
        let cp = IsmhCartPoleParams::default_design();
        let mut sim = Simulator::new(
            cp.system(),
            cp.build().unwrap(),
            Rk4::new(1e-4).unwrap(),
            [square(1.0, 1.0)],
            [sine(0.01, 1.0)],
        )
        .initial_state(Vector4::new(0.0, 0.2, 0.0, 0.0))
        .horizon(0.0, 0.05)
        .mode(mode);
        assert_eq!(loop_allocations(&mut sim), 0, "cart–pole {mode:?}");

        let arm = FlexibleArm2::<f64>::default_two_link();
        let mut sim = Simulator::new(
            arm,
            IsmhArmParams::default_design().build().unwrap(),
            Dopri5::new(1e-6, 1e-9).unwrap(),
            [square(1.0, 1.0), square(1.0, 1.5)],
            [sine(0.5, 1.0), sine(0.5, 2.0)],
        )
        .initial_state(arm.equilibrium(&Vector2::zeros()).0)
        .horizon(0.0, 0.05)
        .mode(mode);
        // Brute force through the switching: nothing at all is allocated in the loop.
        sim.options.discontinuities = Discontinuities::None;
        assert_eq!(loop_allocations(&mut sim), 0, "arm {mode:?}");
        if mode == ControllerMode::Continuous {
            // Filippov sliding (the default for Dopri5): the event scan's scratch is sized
            // once per run, so a run twice as long allocates exactly as often.
            sim.options.discontinuities = Discontinuities::Filippov;
            sim.options.end = 1.0;
            let short = loop_allocations(&mut sim);
            sim.options.end = 2.0;
            assert_eq!(loop_allocations(&mut sim), short, "arm, Filippov sliding");
        }

        let vp = IsmhFjrVaryingParams::default_design();
        let mut sim = Simulator::new(
            FlexibleJointVaryingStiffness::new(vp.model).unwrap(),
            vp.build(SineReference::paper()).unwrap(),
            Rk4::new(1e-5).unwrap(),
            [square(1.0, 1.0)],
            [sine(1.0, 1.0)],
        )
        .horizon(0.0, 0.05)
        .mode(mode);
        assert_eq!(loop_allocations(&mut sim), 0, "varying FJR {mode:?}");
    }
    // The counter works on this thread.
    assert_counter_works();
}

//! The new plants obey physics that is independent of how they are coded: power balance
//! (the rate of the total energy equals the power of the inputs), the textbook
//! linearisation of the point-mass cart–pole, and the orthogonality of the channels.

use ismh::{AffineSystem, Linearizable, Linearization};
use ismh_plants::{
    ArmLink, CartPole, CartPoleParameters, FlexibleArm, FlexibleArm2,
    FlexibleJointVaryingStiffness, VaryingStiffnessParameters,
};
use nalgebra::{SVector, Vector1, Vector2, Vector4};

/// A deterministic pseudo-random number in (−1, 1).
fn rnd(seed: &mut u64) -> f64 {
    *seed = seed
        .wrapping_mul(6364136223846793005)
        .wrapping_add(1442695040888963407);
    ((*seed >> 11) as f64 / (1u64 << 53) as f64) * 2.0 - 1.0
}

/// d/dt E(x(t), t) along ẋ by a central difference.
fn energy_rate<const N: usize>(
    energy: impl Fn(&SVector<f64, N>, f64) -> f64,
    x: &SVector<f64, N>,
    xdot: &SVector<f64, N>,
    t: f64,
) -> f64 {
    let h = 1e-6;
    (energy(&(x + xdot * h), t + h) - energy(&(x - xdot * h), t - h)) / (2.0 * h)
}

#[test]
fn cart_pole_power_balance() {
    let plant = CartPole::<f64>::classic();
    let sys = plant.system();
    let mut seed = 1;
    for _ in 0..100 {
        let x = Vector4::new(
            rnd(&mut seed),
            2.0 * rnd(&mut seed),
            rnd(&mut seed),
            3.0 * rnd(&mut seed),
        );
        let (f, d, tau) = (5.0 * rnd(&mut seed), rnd(&mut seed), 0.2 * rnd(&mut seed));
        let xdot = sys.dynamics(
            &x,
            0.0,
            &Vector1::new(f),
            &Vector1::new(d),
            &Vector1::new(tau),
        );
        let rate = energy_rate(|x, _| plant.energy(x), &x, &xdot, 0.0);
        let power = x[2] * (f + d) + x[3] * tau;
        assert!(
            (rate - power).abs() < 1e-6 * (1.0 + power.abs()),
            "{rate} vs {power}"
        );
    }
}

#[test]
fn point_mass_cart_pole_linearises_to_the_textbook_model() {
    // I = 0: p̈ = −(m g/M) θ + F/M, θ̈ = (M + m) g/(M l) θ − F/(M l).
    let params = CartPoleParameters {
        cart_mass: 2.0,
        pole_mass: 0.3,
        pole_com: 0.7,
        pole_inertia: 0.0,
        gravity: 9.81,
    };
    let plant = CartPole::new(params).unwrap();
    let sys = plant.system();
    let lin: Linearization<f64, 4, 1, 1> =
        Linearization::analytic(&sys, &Vector4::zeros(), &Vector1::zeros(), 0.0).unwrap();
    let (mc, m, l, g) = (2.0_f64, 0.3, 0.7, 9.81);
    assert!((lin.a[(2, 1)] + m * g / mc).abs() < 1e-14);
    assert!((lin.a[(3, 1)] - (mc + m) * g / (mc * l)).abs() < 1e-13);
    assert!((lin.b[(2, 0)] - 1.0 / mc).abs() < 1e-15);
    assert!((lin.b[(3, 0)] + 1.0 / (mc * l)).abs() < 1e-15);
    assert_eq!(lin.equilibrium_residual, 0.0);
    // Away from the upright the analytic Jacobian agrees with finite differences.
    let mut seed = 3;
    for _ in 0..50 {
        let x = Vector4::new(
            rnd(&mut seed),
            3.0 * rnd(&mut seed),
            rnd(&mut seed),
            2.0 * rnd(&mut seed),
        );
        let u = Vector1::new(4.0 * rnd(&mut seed));
        let a = plant.state_jacobian(&x, &u, 0.0);
        let n = ismh::model::linearize::numerical_jacobian(&sys, &x, &u, 0.0);
        assert!((a - n).amax() < 1e-7 * a.amax().max(1.0), "{a} {n}");
    }
}

#[test]
fn cart_pole_pole_torque_has_a_matched_part_and_the_split_is_exact() {
    let sys = CartPole::<f64>::classic().system();
    for theta in [-0.6, -0.2, 0.0, 0.3, 1.0] {
        let x = Vector4::new(0.0, theta, 0.0, 0.0);
        let split: ismh::ChannelSplit<f64, 4, 1, 1> = sys.split(&x, 0.0).unwrap();
        // 𝐌⁻¹ is not diagonal, so the pole torque is not orthogonal to B.
        assert!(split.matched_map[(0, 0)].abs() > 1.0);
        let b = sys.input_matrix(&x, 0.0);
        let bp = AffineSystem::<f64, 4, 1, 1>::unmatched_matrix(&sys, &x, 0.0);
        assert!((b.transpose() * bp)[(0, 0)].abs() < 1e-14 * b.norm() * bp.norm());
    }
}

#[test]
fn flexible_arm_power_balance() {
    let arm = FlexibleArm2::<f64>::default_two_link();
    let mut seed = 5;
    for _ in 0..100 {
        let x = SVector::<f64, 8>::from_fn(|_, _| 2.0 * rnd(&mut seed));
        let tau = Vector2::new(3.0 * rnd(&mut seed), 3.0 * rnd(&mut seed));
        let wm = Vector2::new(rnd(&mut seed), rnd(&mut seed));
        let wu = Vector2::new(rnd(&mut seed), rnd(&mut seed));
        let xdot = arm.dynamics(&x, 0.0, &tau, &wm, &wu);
        let rate = energy_rate(|x, _| arm.energy(x), &x, &xdot, 0.0);
        let b = FlexibleArm2::blocks(&x);
        let power = b.q_dot.dot(&wu) + b.theta_dot.dot(&(tau + wm));
        assert!(
            (rate - power).abs() < 1e-5 * (1.0 + power.abs()),
            "{rate} vs {power}"
        );
    }
}

#[test]
fn three_link_arm_also_balances_power() {
    // The model is generic in n: a different instance with unequal links.
    let links = [
        ArmLink::uniform(1.5, 0.6, 120.0, 0.04),
        ArmLink::uniform(1.0, 0.4, 80.0, 0.03),
        ArmLink::uniform(0.5, 0.3, 50.0, 0.02),
    ];
    let arm = FlexibleArm::<f64, 3, 12>::new(links, 9.81).unwrap();
    let mut seed = 11;
    for _ in 0..50 {
        let x = SVector::<f64, 12>::from_fn(|_, _| 2.0 * rnd(&mut seed));
        let tau = SVector::<f64, 3>::from_fn(|_, _| rnd(&mut seed));
        let wu = SVector::<f64, 3>::from_fn(|_, _| rnd(&mut seed));
        let xdot = arm.dynamics(&x, 0.0, &tau, &SVector::zeros(), &wu);
        let rate = energy_rate(|x, _| arm.energy(x), &x, &xdot, 0.0);
        let b = FlexibleArm::<f64, 3, 12>::blocks(&x);
        let power = b.q_dot.dot(&wu) + b.theta_dot.dot(&tau);
        assert!(
            (rate - power).abs() < 1e-5 * (1.0 + power.abs()),
            "{rate} vs {power}"
        );
        let m = arm.mass_matrix(&b.q);
        assert!(m.cholesky().is_some());
    }
}

#[test]
fn varying_stiffness_power_balance_includes_the_explicit_time_term() {
    let plant =
        FlexibleJointVaryingStiffness::new(VaryingStiffnessParameters::paper_with_variation())
            .unwrap();
    let p = plant.params;
    let mut seed = 9;
    for _ in 0..100 {
        let x = Vector4::new(
            rnd(&mut seed),
            2.0 * rnd(&mut seed),
            rnd(&mut seed),
            2.0 * rnd(&mut seed),
        );
        let t = 5.0 * (rnd(&mut seed) + 1.0);
        let (tau, wm, wu) = (rnd(&mut seed), rnd(&mut seed), rnd(&mut seed));
        let xdot = plant.dynamics(
            &x,
            t,
            &Vector1::new(tau),
            &Vector1::new(wm),
            &Vector1::new(wu),
        );
        let rate = energy_rate(|x, t| plant.energy(x, t), &x, &xdot, t);
        let stretch = x[0] - x[2];
        let power = x[1] * wu + x[3] * (tau + wm) + 0.5 * p.stiffness_rate(t) * stretch * stretch;
        assert!(
            (rate - power).abs() < 1e-5 * (1.0 + power.abs()),
            "{rate} vs {power}"
        );
    }
    // With a = 0 the plant is the constant-stiffness FJR of docs/method.md §4.
    let fjr = ismh_plants::FlexibleJointRobot::paper();
    let flat = FlexibleJointVaryingStiffness::new(VaryingStiffnessParameters::from_fjr(
        fjr.params, 0.0, 2.0,
    ))
    .unwrap();
    let x = Vector4::new(0.3, -0.1, 0.2, 0.4);
    assert_eq!(flat.drift(&x, 1.7), fjr.drift(&x, 1.7));
}

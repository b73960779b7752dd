//! The designs of the cart–pole, two-link-arm and varying-stiffness controllers, checked
//! against theory: the Riccati storage makes the linear HJI residual exactly −δ‖x‖², the
//! ISM gain bound of the cart–pole at the upright has a closed form, the arm's surface is
//! multi-input with D B⊥ = 0, the periodic storage certifies the time-varying error
//! system only thanks to ∂V/∂t, and the backstepping with k(t) yields the claimed error
//! system. The certified regions are printed (run with `--nocapture`).

use ismh::hinf::region::{largest_certified_region, RegionSearch};
use ismh::hinf::verify::{
    max_symmetric_eigenvalue, quadratic_hji_matrix, symmetric_eigenvalues, verify_hji, Region,
    VerifyOptions,
};
use ismh::{AffineSystem, NonlinearHInf, SlidingSurface};
use ismh_controllers::backstepping::{Backstepping, DerivativeModel};
use ismh_controllers::varying::VaryingBackstepping;
use ismh_controllers::{IsmhArmParams, IsmhCartPoleParams, IsmhFjrVaryingParams};
use ismh_plants::{FlexibleJointVaryingStiffness, VaryingStiffnessParameters};
use nalgebra::{Matrix2, Matrix4, SMatrix, SVector, Vector1, Vector4};

fn options() -> VerifyOptions {
    VerifyOptions {
        samples: 4000,
        refine_starts: 6,
        refine_evaluations: 1500,
        ..VerifyOptions::default()
    }
}

/// H/‖x‖² of the linearisation: M = ARE residual − δI = −δI for the design's storage.
fn assert_linear_hji_is_minus_margin<const N: usize, const M: usize, const P: usize>(
    design: &ismh_controllers::regulator::RegulatorDesign<N, M, P>,
    weights: &SVector<f64, N>,
    margin: f64,
) {
    let lin = &design.linearization;
    let c = SMatrix::<f64, N, N>::from_diagonal(&weights.map(f64::sqrt));
    let m = quadratic_hji_matrix(
        &lin.a,
        &lin.b,
        &design.g1,
        &design.storage.p,
        design.solution.gamma,
        &c,
        &design.performance.penalty,
    )
    .unwrap();
    let scale = design.solution.x.norm();
    for l in symmetric_eigenvalues(&m).unwrap().iter() {
        assert!((l + margin).abs() <= 1e-9 * scale, "{l} vs −{margin}");
    }
    assert!(
        design.solution.residual <= 1e-9,
        "{}",
        design.solution.residual
    );
}

#[test]
fn cart_pole_storage_zeroes_the_linear_hji_up_to_the_margin_and_refuses_small_gamma() {
    let params = IsmhCartPoleParams::default_design();
    let d = params.design().unwrap();
    let w = Vector4::from_row_slice(&params.state_weights);
    assert_linear_hji_is_minus_margin(&d.design, &w, params.margin);
    // D = B(0)⁺ annihilates the unmatched channel at the upright: g1(0) = B⊥(0).
    let zero = Vector4::zeros();
    let bp = AffineSystem::<f64, 4, 1, 1>::unmatched_matrix(d.controller.system(), &zero, 0.0);
    assert!((d.design.g1 - bp).amax() < 1e-14 * bp.amax());
    // Below γ* the design is refused, naming the parameter.
    let bracket = d.design.problem.optimal_gamma(1e-4).unwrap();
    assert!(params.gamma > bracket.feasible);
    let low = IsmhCartPoleParams {
        gamma: 0.9 * bracket.infeasible,
        ..params.clone()
    };
    let err = low.design().unwrap_err().to_string();
    assert!(err.contains("hinf.gamma"), "{err}");
    println!(
        "cart–pole γ* ∈ ({:.4}, {:.4}]",
        bracket.infeasible, bracket.feasible
    );
}

#[test]
fn cart_pole_gain_bound_at_the_upright_matches_the_closed_form() {
    let params = IsmhCartPoleParams::default_design();
    let p = params.model;
    // 𝐌(0)⁻¹ ∝ [[I + ml², −ml], [−ml, M_c + m]]: B ∝ (I + ml², −ml), E ∝ (−ml, M_c + m), so
    // L_m = BᵀE/BᵀB = −ml (I + ml² + M_c + m)/((I + ml²)² + (ml)²) (the determinant cancels).
    let ml = p.pole_mass * p.pole_com;
    let jp = p.pole_inertia + ml * p.pole_com;
    let lm = -ml * (jp + p.cart_mass + p.pole_mass) / (jp * jp + ml * ml);
    let (w_m, w_u) = (1.0, 0.01);
    let conditions = params.conditions(w_m, w_u).unwrap();
    // With D = B(0)⁺, D B⊥(0) = 0: the bound is W_m + |L_m| W_u exactly.
    let expected = w_m + lm.abs() * w_u;
    assert!(
        (conditions[0].required - expected).abs() < 1e-12,
        "{conditions:?}"
    );
    assert!(conditions[1].required >= conditions[0].required);
    assert!(conditions.iter().all(|c| c.holds()));
}

#[test]
fn cart_pole_certified_region_is_bracketed_consistently() {
    let params = IsmhCartPoleParams::default_design();
    let d = params.design().unwrap();
    // Base region: the unit level set xᵀXx ≤ 1 of the storage V = xᵀXx.
    let x = d.design.storage.p * 0.5;
    let base = Region::Ellipsoid {
        center: Vector4::zeros(),
        shape: x,
    };
    let search = RegionSearch {
        max_scale: 10.0,
        rel_tol: 1e-2,
        max_checks: 40,
    };
    let found = d
        .certificate
        .certified_region(&base, &options(), &search)
        .unwrap();
    assert!(found.scale > 0.0 && found.scale < search.max_scale);
    assert!(found.report.as_ref().is_some_and(|r| r.pass));
    // The counterexample violates H ≤ 0 and lies outside the certified region.
    let ce = found.counterexample.unwrap();
    let g1 = d
        .certificate
        .surface
        .reduced_disturbance_matrix(&d.certificate.system, &ce, 0.0)
        .unwrap();
    let h = ismh::hji_residual(
        &d.certificate.system,
        &g1,
        &d.certificate.hinf,
        &d.certificate.performance,
        &ce,
        0.0,
    );
    assert!(h.residual > 0.0);
    assert!(ce.dot(&(x * ce)).sqrt() > found.scale);
    // Near the operating point H/‖x‖² tends to λ_max(M) = −δ.
    let tiny = verify_hji(
        &d.certificate.system,
        &|e: &SVector<f64, 4>, t: f64| {
            d.certificate
                .surface
                .reduced_disturbance_matrix(&d.certificate.system, e, t)
                .unwrap()
        },
        &d.certificate.hinf,
        &d.certificate.performance,
        &ismh::hinf::region::scaled_region(&base, 1e-6),
        (0.0, 0.0),
        &options(),
    )
    .unwrap();
    assert!(
        (tiny.margin - params.margin).abs() < 1e-3,
        "{}",
        tiny.margin
    );
    let inv = x.try_inverse().unwrap();
    let c = found.scale;
    println!(
        "cart–pole certified: V = xᵀXx ≤ {:.4}; extents |p| ≤ {:.3} m, |θ| ≤ {:.3} rad, |ṗ| ≤ {:.3} m/s, |θ̇| ≤ {:.3} rad/s; fails at xᵀXx = {:.4}",
        c * c,
        c * inv[(0, 0)].sqrt(),
        c * inv[(1, 1)].sqrt(),
        c * inv[(2, 2)].sqrt(),
        c * inv[(3, 3)].sqrt(),
        found.failing_scale.unwrap().powi(2)
    );
    // The same in a box with half-widths r·(1 m, 1 rad, 1 m/s, 1 rad/s).
    let boxed = d
        .certificate
        .certified_region(
            &Region::symmetric_box(Vector4::repeat(1.0)),
            &options(),
            &RegionSearch {
                max_scale: 1.0,
                ..search
            },
        )
        .unwrap();
    assert!(boxed.scale > 0.0);
    println!("cart–pole certified box: |xᵢ| ≤ {:.4}", boxed.scale);
}

#[test]
fn arm_design_is_multi_input_with_orthogonal_surface_and_certified_near_the_set_point() {
    let params = IsmhArmParams::default_design();
    let d = params.design().unwrap();
    let arm = params.arm();
    let surface = d.controller.surface();
    // DB = J⁻¹ (2 × 2) and D B⊥ = 0 at any state: Γ > W_m is the exact condition.
    let mut seed = 17u64;
    for _ in 0..20 {
        let x = SVector::<f64, 8>::from_fn(|_, _| {
            seed = seed.wrapping_mul(6364136223846793005).wrapping_add(1);
            ((seed >> 11) as f64 / (1u64 << 53) as f64) * 2.0 - 1.0
        });
        let db = surface.db(&arm, &x, 0.0);
        let j = arm.rotor_inertia_matrix();
        assert!((db - j.try_inverse().unwrap()).amax() < 1e-12);
        let dbp = surface.d * AffineSystem::<f64, 8, 2, 2>::unmatched_matrix(&arm, &x, 0.0);
        assert_eq!(dbp, Matrix2::zeros());
    }
    let c = params.conditions(1.0, 0.5).unwrap();
    assert_eq!(c[0].required, 1.0);
    // g1 = B⊥(x*) = (0, M(q*)⁻¹, 0, 0).
    let minv = arm
        .mass_matrix(&SVector::<f64, 2>::from_row_slice(&params.setpoint))
        .try_inverse()
        .unwrap();
    assert!((d.design.g1.fixed_view::<2, 2>(2, 0) - minv).amax() < 1e-12);
    let w = SVector::<f64, 8>::from_fn(|i, _| [10.0, 10.0, 1.0, 1.0, 1.0, 1.0, 0.1, 0.1][i]);
    assert_linear_hji_is_minus_margin(&d.design, &w, params.margin);
    let bracket = d.design.problem.optimal_gamma(1e-3).unwrap();
    let low = IsmhArmParams {
        gamma: 0.9 * bracket.infeasible,
        ..params.clone()
    };
    assert!(low.design().unwrap_err().to_string().contains("hinf.gamma"));
    println!(
        "arm γ* ∈ ({:.4}, {:.4}]",
        bracket.infeasible, bracket.feasible
    );
    // The certified neighbourhood of the loaded set point.
    let x = d.design.storage.p * 0.5;
    let found = d
        .certificate
        .certified_region(
            &Region::Ellipsoid {
                center: SVector::zeros(),
                shape: x,
            },
            &options(),
            &RegionSearch {
                max_scale: 10.0,
                rel_tol: 2e-2,
                max_checks: 40,
            },
        )
        .unwrap();
    assert!(found.scale > 0.0 && found.failing_scale.is_some());
    let inv = x.try_inverse().unwrap();
    let r = found.scale;
    println!(
        "arm certified: eᵀXe ≤ {:.3e}; extents |q1 − q1*| ≤ {:.2e}, |q2 − q2*| ≤ {:.2e}, |θ1 − θ1*| ≤ {:.2e} rad",
        r * r,
        r * inv[(0, 0)].sqrt(),
        r * inv[(1, 1)].sqrt(),
        r * inv[(4, 4)].sqrt()
    );
}

/// max over a grid of one period of λ_max of the exact HJI matrix of the linear
/// time-varying error system, M(t) = quadratic_hji_matrix(A(t), B, g1, P(t), …) + ½Ṗ(t).
fn worst_hji_eigenvalue(
    params: &IsmhFjrVaryingParams,
    matrix: impl Fn(f64) -> (Matrix4<f64>, Matrix4<f64>),
) -> f64 {
    let d = params.design().unwrap();
    let period = 2.0 * core::f64::consts::PI / params.model.stiffness_frequency;
    let b = d.error_system.input_matrix(&Vector4::zeros(), 0.0);
    let rho = params.output_weight;
    (0..2000)
        .map(|k| {
            let t = period * k as f64 / 2000.0;
            let (p, pdot) = matrix(t);
            let m = quadratic_hji_matrix(
                &d.error_system.system_matrix_at(t),
                &b,
                &d.g1,
                &p,
                params.gamma,
                &(Matrix4::identity() * rho),
                &(Matrix4::identity() * params.penalty),
            )
            .unwrap()
                + pdot * 0.5;
            max_symmetric_eigenvalue(&m).unwrap()
        })
        .fold(f64::NEG_INFINITY, f64::max)
}

#[test]
fn varying_stiffness_design_is_certified_only_with_the_time_derivative() {
    let params = IsmhFjrVaryingParams::default_design();
    let d = params.design().unwrap();
    let period = 2.0 * core::f64::consts::PI / params.model.stiffness_frequency;
    assert!(d.storage.min_eigenvalue_over_period(512).unwrap() > 0.0);
    let harmonic = NonlinearHInf::new(d.storage, params.gamma).unwrap();
    let frozen = NonlinearHInf::new(d.storage.frozen(), params.gamma).unwrap();
    let ball = Region::ball(1.0);
    let opts = VerifyOptions {
        samples: 20_000,
        ..options()
    };
    let with_rate = verify_hji(
        &d.error_system,
        &d.g1,
        &harmonic,
        &d.performance,
        &ball,
        (0.0, period),
        &opts,
    )
    .unwrap();
    let without = verify_hji(
        &d.error_system,
        &d.g1,
        &frozen,
        &d.performance,
        &ball,
        (0.0, period),
        &opts,
    )
    .unwrap();
    assert!(with_rate.pass && with_rate.margin > 0.0, "{with_rate:?}");
    assert!(!without.pass && without.margin < 0.0, "{without:?}");
    // The verifier's margin agrees with the exact matrix test over the period.
    let exact = worst_hji_eigenvalue(&params, |t| (d.storage.matrix(t), d.storage.matrix_rate(t)));
    assert!(
        (with_rate.max_normalized - exact).abs() <= 1e-3 * exact.abs(),
        "{} vs {exact}",
        with_rate.max_normalized
    );
    let exact_frozen = worst_hji_eigenvalue(&params, |_| (d.storage.p0, Matrix4::zeros()));
    assert!((without.max_normalized - exact_frozen).abs() <= 1e-3 * exact_frozen.abs());
    println!(
        "varying FJR certified globally (linear error system) over one period: H ≤ −{:.4}‖x‖² with ∂V/∂t; the frozen storage violates it (H/‖x‖² up to {:.3})",
        with_rate.margin, without.max_normalized
    );
    // Linear ⇒ the certificate scales: any ball passes.
    let big = largest_certified_region(
        &d.error_system,
        &d.g1,
        &harmonic,
        &d.performance,
        &ball,
        (0.0, period),
        &VerifyOptions {
            samples: 2000,
            ..options()
        },
        &RegionSearch {
            max_scale: 100.0,
            ..RegionSearch::default()
        },
    )
    .unwrap();
    assert_eq!(big.scale, 100.0);
}

#[test]
fn periodic_riccati_residual_is_second_order_in_the_stiffness_variation() {
    let worst = |a: f64| {
        let mut params = IsmhFjrVaryingParams::default_design();
        params.model.stiffness_amplitude = a;
        let d = params.design().unwrap();
        let period = 2.0 * core::f64::consts::PI / params.model.stiffness_frequency;
        (0..400)
            .map(|k| {
                let r = d
                    .problem
                    .residual_matrix(&d.solution, period * k as f64 / 400.0);
                r.amax()
            })
            .fold(0.0, f64::max)
    };
    let (r1, r2) = (worst(0.1), worst(0.05));
    assert!((r1 / r2 - 4.0).abs() < 0.2, "{r1} {r2}");
}

#[test]
fn backstepping_with_varying_stiffness_gives_the_claimed_error_system() {
    let params = IsmhFjrVaryingParams {
        derivatives: DerivativeModel::Exact,
        ..IsmhFjrVaryingParams::default_design()
    };
    let bs = VaryingBackstepping {
        error_system: params.error_system(),
        derivatives: DerivativeModel::Exact,
    };
    let plant = FlexibleJointVaryingStiffness::new(params.model).unwrap();
    let reference = ismh::SineReference::<f64>::paper();
    let w = |t: f64| (t.sin(), t.cos()); // w_u = sin t
    let wm = 0.3;
    let errors = |x: &Vector4<f64>, t: f64| {
        let (wu, wud) = w(t);
        bs.errors(x, &ismh::Reference::jet(&reference, t), t, wu, wud)
    };
    for (x, t, tau) in [
        (Vector4::new(0.2, -0.5, 0.3, 1.0), 0.4, 1.5),
        (Vector4::new(-1.0, 2.0, -0.7, -3.0), 2.2, -4.0),
    ] {
        let (wu, _) = w(t);
        let e = errors(&x, t);
        let u = tau - bs.nominal_torque(&x, &e, t);
        let xdot = plant.dynamics(
            &x,
            t,
            &Vector1::new(tau),
            &Vector1::new(wm),
            &Vector1::new(wu),
        );
        let h = 1e-4;
        let fd = (errors(&(x + xdot * h), t + h).x - errors(&(x - xdot * h), t - h).x) / (2.0 * h);
        let claimed = bs.error_system.dynamics(
            &e.x,
            t,
            &Vector1::new(u),
            &Vector1::new(wm),
            &Vector1::new(wu),
        );
        assert!(
            (fd - claimed).amax() < 1e-5 * claimed.amax().max(1.0),
            "{fd} vs {claimed}"
        );
    }
    // With a = 0 the errors are those of the constant-stiffness backstepping of docs/method.md §4.
    let flat = VaryingStiffnessParameters::from_fjr(ismh_plants::FjrParameters::paper(), 0.0, 2.0);
    let vb = VaryingBackstepping {
        error_system: ismh_controllers::varying::VaryingFjrErrorSystem {
            model: flat,
            gains: params.gains(),
        },
        derivatives: DerivativeModel::Nominal,
    };
    let cb = Backstepping {
        error_system: ismh_controllers::FjrErrorSystem {
            model: flat.mean(),
            gains: params.gains(),
        },
        derivatives: DerivativeModel::Nominal,
    };
    let x = Vector4::new(0.3, 0.1, -0.2, 0.5);
    let jet = ismh::Reference::jet(&reference, 1.3);
    let (a, b) = (
        vb.errors(&x, &jet, 1.3, 0.0, 0.0),
        cb.errors(&x, &jet, 0.0, 0.0),
    );
    assert!((a.x - b.x).amax() < 1e-12 && (a.theta_d_ddot - b.theta_d_ddot).abs() < 1e-10);
    // The sliding surface of the controller is the rotor-velocity error.
    let c = params.build(reference).unwrap();
    let (x0, s0) = ismh::Controller::start(
        &c,
        0.0,
        &x,
        &ismh::Exogenous {
            matched: Vector1::zeros(),
            unmatched: Vector1::zeros(),
            unmatched_rate: Vector1::new(1.0),
        },
    );
    assert_eq!(c.surface().value(&x0, &x0, &s0.integral)[0], 0.0);
}

#[test]
fn the_regulator_storage_certificate_agrees_with_its_parts() {
    use ismh::hinf::norm::dense;
    use ismh_controllers::storage_certificate::LinearLoop;
    use ismh_controllers::{regulator_certificate, StorageCertificate};
    let params = IsmhCartPoleParams::default_design();
    let d = params.design().unwrap();
    let (a, b, k) = (
        d.design.linearization.a,
        d.design.linearization.b,
        d.design.solution.feedback_gain.clone(),
    );
    let w = d.design.performance.output_weight;
    let cert: Box<dyn StorageCertificate> = regulator_certificate(d.design, d.certificate);
    assert_eq!(cert.states(), 4);
    assert_eq!(cert.gamma(), params.gamma);
    // The verifier's largest residual is H at its own maximiser, recomputed pointwise.
    let report = cert.verify(0.1, &options()).unwrap();
    let h = cert.residual(&report.argmax, report.t_at_max).unwrap();
    assert_eq!(h, report.max_residual);
    assert!(report.pass);
    // A point of the wrong length is an error naming the sizes, not a panic.
    let err = cert.residual(&[0.0; 3], 0.0).unwrap_err().to_string();
    assert!(err.contains('4') && err.contains('3'), "{err}");
    // The linear loop is A + BK with input g1 and output (W^½ e, K e): ‖z‖² = eᵀWe + ‖Ke‖².
    let LinearLoop::Lti(sys) = cert.linear_loop().unwrap() else {
        panic!("the cart–pole regulator has a linearisation")
    };
    let closed = dense(&a) + dense(&b) * &k;
    assert!((sys.a.clone() - closed).amax() < 1e-12);
    let e = Vector4::new(0.1, -0.2, 0.3, 0.05);
    let z = &sys.c * nalgebra::DVector::from_column_slice(e.as_slice());
    let u0 = &k * nalgebra::DVector::from_column_slice(e.as_slice());
    let expected = e.dot(&(w * e)) + u0.norm_squared();
    assert!((z.norm_squared() - expected).abs() < 1e-12 * expected);
    assert!((cert.output_squared(e.as_slice(), u0.as_slice()) - expected).abs() < 1e-12 * expected);
}

//! The H∞ numerics against independent truths (docs/method.md §10, §11): closed forms of
//! γ* and of norms, a dense frequency sweep evaluated with nalgebra's SVD (tests/common),
//! and hard cases of the kinds peer codes are tested on — lightly damped, stiff, nearly
//! uncontrollable, badly scaled, random MIMO.

mod common;

use common::{swept_norm, Rng};
use ismh::hinf::norm::{NormTest, StateSpace};
use ismh::hinf::riccati::{HinfRiccatiProblem, RiccatiFailure};
use nalgebra::DMatrix;

fn m(rows: usize, cols: usize, v: &[f64]) -> DMatrix<f64> {
    DMatrix::from_row_slice(rows, cols, v)
}

/// The swept ‖T_zw‖∞ of the loop a design closes (z = (Q^½x, Kx)).
fn swept_loop_norm(p: &HinfRiccatiProblem, k: &DMatrix<f64>) -> f64 {
    let sys = p.closed_loop(k).unwrap();
    swept_norm(&sys.a, &sys.b, &sys.c, &sys.d)
}

/// Every accepted level: the design's loop, swept independently, has ‖T_zw‖∞ ≤ γ, and
/// its poles lie left of −stability_margin < 0.
fn assert_achieved(p: &HinfRiccatiProblem, gamma: f64) -> bool {
    match p.classify(gamma) {
        Ok(s) => {
            let swept = swept_loop_norm(p, &s.feedback_gain);
            assert!(swept <= gamma, "γ = {gamma}: swept ‖T_zw‖∞ = {swept}");
            assert!(s.achieved.value <= gamma && s.achieved.value >= swept * (1.0 - 1e-9));
            assert!(s.stability_margin > 0.0, "{}", s.stability_margin);
            let sys = p.closed_loop(&s.feedback_gain).unwrap();
            for pole in sys.a.complex_eigenvalues().iter() {
                assert!(
                    pole.re <= -s.stability_margin * (1.0 - 1e-6),
                    "{pole} vs {s:?}"
                );
            }
            true
        }
        Err(f) => {
            assert!(f.means_gamma_too_small(), "γ = {gamma}: {f}");
            false
        }
    }
}

/// The minimal case of the issue: a lightly damped mode (ζ = 10⁻³ at ω = 2) with a
/// control channel too weak to help, so γ* is the open-loop norm, ≈ 397.256264.
fn weak_control() -> HinfRiccatiProblem {
    HinfRiccatiProblem::new(
        m(2, 2, &[-0.002, 2.0, -2.0, -0.002]),
        m(2, 1, &[1e-7, 3e-8]),
        m(2, 1, &[1.0, 0.5]),
        DMatrix::identity(2, 2),
        DMatrix::identity(2, 2) * 0.01,
    )
    .unwrap()
}

#[test]
fn weak_control_gamma_star_is_the_swept_open_loop_norm() {
    let p = weak_control();
    let zero = DMatrix::zeros(1, 2);
    let open = swept_loop_norm(&p, &zero);
    assert!((open - 397.256264).abs() < 1e-6 * 397.256264, "{open}");
    // Verdicts around γ*: nothing below the open-loop norm is accepted (the weak
    // channel cannot lower it by more than ~10⁻¹³), and what is accepted is achieved.
    let mut verdicts = Vec::new();
    for factor in [
        0.99, 0.9998, 0.9999, 0.99995, 0.99999, 1.00001, 1.0001, 1.001, 1.1,
    ] {
        let gamma = factor * open;
        let ok = assert_achieved(&p, gamma);
        if factor < 1.0 {
            assert!(!ok, "γ = {factor}·γ* accepted");
        }
        verdicts.push(ok);
    }
    assert!(
        verdicts.windows(2).all(|w| w[0] <= w[1]),
        "not monotone: {verdicts:?}"
    );
    assert!(verdicts.last().copied().unwrap());
    let bracket = p.optimal_gamma(1e-6).unwrap();
    assert!(bracket.infeasible > 0.0 && bracket.feasible / bracket.infeasible <= 1.0 + 1e-6);
    assert!(bracket.feasible >= open * (1.0 - 1e-9), "{bracket:?}");
    assert!(bracket.feasible <= open * (1.0 + 2e-6), "{bracket:?}");
    assert!(swept_loop_norm(&p, &bracket.design.feedback_gain) <= bracket.feasible);
    // Both ends were tested: the infeasible one is refused with a reason.
    assert!(p.classify(bracket.infeasible).is_err());
    assert!(bracket.infeasible_reason.is_some());
}

/// Scalar ẋ = a x + b u + g w with q = c² + f: γ* = g/√(b² + a²/q) for a < 0 and g/b for
/// a > 0 (docs/method.md §11); the bracket holds it to its relative tolerance.
#[test]
fn scalar_gamma_star_matches_the_closed_form() {
    for (a, b, g, q) in [
        (-1.0, 1.0, 2.0, 1.0),
        (-3.0, 0.2, 1.0, 0.5),
        (1.0, 1.0, 2.0, 1.0),
        (0.5, 2.0, 0.3, 4.0),
    ] {
        let p = HinfRiccatiProblem::new(
            m(1, 1, &[a]),
            m(1, 1, &[b]),
            m(1, 1, &[g]),
            m(1, 1, &[q]),
            m(1, 1, &[0.0]),
        )
        .unwrap();
        let gstar = if a < 0.0 {
            g / (b * b + a * a / q).sqrt()
        } else {
            g / b
        };
        let rel_tol = 1e-7;
        let bracket = p.optimal_gamma(rel_tol).unwrap();
        assert!(
            bracket.feasible >= gstar * (1.0 - 1e-12),
            "{a}: {bracket:?} vs {gstar}"
        );
        assert!(
            bracket.feasible <= gstar * (1.0 + 1e-6),
            "{a}: {bracket:?} vs {gstar}"
        );
        assert!(bracket.infeasible <= gstar * (1.0 + 1e-8));
        assert!(bracket.feasible / bracket.infeasible <= 1.0 + rel_tol);
        for factor in [0.5, 0.999, 1.001, 2.0] {
            let ok = assert_achieved(&p, factor * gstar);
            assert_eq!(ok, factor > 1.0, "{a}: γ = {factor}·γ*");
        }
    }
}

/// A 2×2 problem with known γ*: two scalar channels, decoupled and then rotated by an
/// orthogonal change of coordinates (which leaves γ* alone), so γ* = max of the two
/// scalar closed forms while every matrix is full.
#[test]
fn rotated_two_channel_gamma_star_is_the_larger_scalar_one() {
    let (a1, b1, g1, q1) = (-1.0f64, 1.0f64, 2.0f64, 1.0f64);
    let (a2, b2, g2, q2) = (0.5f64, 1.0f64, 1.5f64, 2.0f64);
    let gstar = (g1 / (b1 * b1 + a1 * a1 / q1).sqrt()).max(g2 / b2);
    let (c, s) = (0.6f64, 0.8f64);
    let t = m(2, 2, &[c, -s, s, c]);
    let rot = |d: &DMatrix<f64>| &t * d * t.transpose();
    let p = HinfRiccatiProblem::new(
        rot(&m(2, 2, &[a1, 0.0, 0.0, a2])),
        &t * m(2, 2, &[b1, 0.0, 0.0, b2]),
        &t * m(2, 2, &[g1, 0.0, 0.0, g2]),
        rot(&m(2, 2, &[q1, 0.0, 0.0, q2])),
        DMatrix::zeros(2, 2),
    )
    .unwrap();
    let bracket = p.optimal_gamma(1e-7).unwrap();
    assert!(
        bracket.feasible >= gstar * (1.0 - 1e-12),
        "{bracket:?} vs {gstar}"
    );
    assert!(
        bracket.feasible <= gstar * (1.0 + 1e-6),
        "{bracket:?} vs {gstar}"
    );
    assert!(swept_loop_norm(&p, &bracket.design.feedback_gain) <= bracket.feasible);
    let mut last = false;
    for factor in [0.9, 0.99999, 1.00001, 1.001, 1.5] {
        let ok = assert_achieved(&p, factor * gstar);
        assert!(ok >= last, "not monotone at {factor}");
        assert_eq!(ok, factor > 1.0, "γ = {factor}·γ*");
        last = ok;
    }
}

/// The norm of a system, with the checks every hard case shares: it runs, its attained
/// value is within 10⁻⁸ of the swept norm, and its upper bound is never below it.
fn check_norm(sys: &StateSpace, what: &str) {
    let norm = sys
        .hinf_norm(1e-10)
        .unwrap_or_else(|e| panic!("{what}: {e}"));
    let swept = swept_norm(&sys.a, &sys.b, &sys.c, &sys.d);
    let slack = 1e-12 + norm.evaluation_error;
    assert!(
        norm.upper_bound >= swept * (1.0 - slack),
        "{what}: {norm:?} below swept {swept}"
    );
    assert!(
        norm.value >= swept * (1.0 - 1e-8),
        "{what}: {norm:?} vs swept {swept}"
    );
    assert!(norm.value <= norm.upper_bound);
    assert!(norm.relative_gap() <= 1e-7, "{what}: {norm:?}");
}

/// A lightly damped slow mode (ζ = 10⁻³, ω = 0.01 … 0.1) beside a pole near −6280 (as in
/// the FJR), coupled through both channels.
#[test]
fn stiff_lightly_damped_family_keeps_the_upper_bound_above_the_norm() {
    for k in 0..=20 {
        let omega = 0.01 * 10f64.powf(k as f64 / 20.0);
        for zeta in [1e-3, 1e-5] {
            let a = m(
                3,
                3,
                &[
                    0.0,
                    1.0,
                    0.0,
                    -omega * omega,
                    -2.0 * zeta * omega,
                    0.3,
                    0.0,
                    0.0,
                    -6280.0,
                ],
            );
            let b = m(3, 2, &[0.0, 0.0, 1.0, 0.2, 0.5, 6280.0]);
            let c = m(2, 3, &[1.0, 0.0, 0.5, 0.0, omega, 1.0]);
            let d = m(2, 2, &[0.0, 0.01, 0.0, 0.0]);
            let sys = StateSpace::new(a, b, c, d).unwrap();
            check_norm(&sys, &format!("ω = {omega}, ζ = {zeta}"));
        }
    }
}

/// A random stable system with lightly damped modes: resonances ω·(−ζ ± j) with
/// ζ ∈ {10⁻³, 10⁻⁵} and ω over four decades, and a pole near −6280, in coordinates
/// mixed by a random well-conditioned T.
fn lightly_damped(rng: &mut Rng, n: usize) -> DMatrix<f64> {
    let mut a = DMatrix::zeros(n, n);
    let mut i = 0;
    while i < n {
        if i + 1 < n {
            let omega = 10f64.powf(rng.range(-2.0, 2.0));
            let zeta = if rng.uniform() < 0.5 { 1e-3 } else { 1e-5 };
            a[(i, i)] = -zeta * omega;
            a[(i + 1, i + 1)] = -zeta * omega;
            a[(i, i + 1)] = omega;
            a[(i + 1, i)] = -omega;
            i += 2;
        } else {
            a[(i, i)] = -6280.0 * rng.range(0.5, 1.5);
            i += 1;
        }
    }
    let t = DMatrix::identity(n, n) + rng.matrix(n, n) * 0.2;
    let ti = t.clone().try_inverse().unwrap();
    &t * a * ti
}

/// Random stable systems with 7 states, 2 inputs and 3 outputs (the size on which a
/// Schur iteration used to fail near the norm), 2 … 8 states with D ≠ 0, and lightly
/// damped stiff ones: the norm runs on every one and its upper bound is sound.
#[test]
fn random_mimo_systems_have_a_norm_with_a_sound_upper_bound() {
    let mut rng = Rng::new(0x5EED_0018);
    for case in 0..240 {
        let (n, mi, p) = match case % 3 {
            0 => (7, 2, 3),
            _ => (2 + case % 7, 1 + case % 3, 1 + (case / 3) % 3),
        };
        let a = if case % 3 == 2 {
            lightly_damped(&mut rng, n)
        } else {
            rng.stable(n)
        };
        let b = rng.matrix(n, mi);
        let c = rng.matrix(p, n);
        let d = if case % 2 == 0 {
            rng.matrix(p, mi) * 0.3
        } else {
            DMatrix::zeros(p, mi)
        };
        let sys = StateSpace::new(a, b, c, d).unwrap();
        check_norm(&sys, &format!("random case {case}"));
        if case % 3 == 0 {
            // Single levels within ±1 % of the norm (where the balanced Hamiltonian's
            // Schur form used to fail): each is decided, and never the wrong way.
            let swept = swept_norm(&sys.a, &sys.b, &sys.c, &sys.d);
            for f in [0.99, 0.999999, 1.000001, 1.01] {
                let verdict = sys.norm_test(f * swept).unwrap();
                match verdict {
                    NormTest::Proved { .. } => assert!(f > 1.0, "case {case}: {f}"),
                    NormTest::Refuted { gain, .. } => {
                        assert!(f < 1.0 && gain > f * swept, "case {case}: {f}")
                    }
                    NormTest::Undecided => {}
                }
            }
        }
    }
}

/// Nearly uncontrollable (a mode reached through 10⁻⁶) and badly scaled (states
/// scaled by 10⁻⁴ … 10⁴, which leaves the norm alone) versions of a resonant system.
#[test]
fn nearly_uncontrollable_and_badly_scaled_systems() {
    let a = m(3, 3, &[-0.01, 3.0, 0.0, -3.0, -0.01, 0.0, 0.0, 0.0, -0.5]);
    let c = m(1, 3, &[1.0, 0.0, 1.0]);
    let d = m(1, 1, &[0.0]);
    for eps in [1e-6, 1e-3] {
        let b = m(3, 1, &[eps, 0.0, 1.0]);
        check_norm(
            &StateSpace::new(a.clone(), b, c.clone(), d.clone()).unwrap(),
            "uncontrollable",
        );
    }
    let b = m(3, 1, &[1.0, 0.0, 1.0]);
    let base = StateSpace::new(a.clone(), b.clone(), c.clone(), d.clone()).unwrap();
    let reference = base.hinf_norm(1e-10).unwrap();
    let t = DMatrix::from_diagonal(&nalgebra::DVector::from_vec(vec![1e-4, 1.0, 1e4]));
    let ti = t.clone().try_inverse().unwrap();
    let scaled = StateSpace::new(&t * &a * &ti, &t * &b, &c * &ti, d).unwrap();
    check_norm(&scaled, "badly scaled");
    let norm = scaled.hinf_norm(1e-10).unwrap();
    assert!(
        (norm.value - reference.value).abs() <= 1e-8 * reference.value,
        "{norm:?} vs {reference:?}"
    );
}

/// Hard design problems: lightly damped, stiff, nearly uncontrollable, badly scaled.
/// Every verdict on a grid of levels is monotone, and every accepted level achieved.
#[test]
fn hard_design_problems_have_monotone_achieved_verdicts() {
    let cases = [
        (
            "lightly damped",
            m(2, 2, &[0.0, 1.0, -4.0, -0.004]),
            m(2, 1, &[0.0, 1.0]),
            m(2, 1, &[0.0, 0.3]),
        ),
        (
            "stiff",
            m(
                3,
                3,
                &[0.0, 1.0, 0.0, -0.0025, -1e-4, 1.0, 0.0, 0.0, -6280.0],
            ),
            m(3, 1, &[0.0, 0.0, 6280.0]),
            m(3, 1, &[0.0, 1.0, 0.0]),
        ),
        (
            "nearly uncontrollable",
            m(2, 2, &[0.1, 0.0, 0.0, -1.0]),
            m(2, 1, &[1e-4, 1.0]),
            m(2, 1, &[1.0, 1.0]),
        ),
        (
            "badly scaled",
            m(2, 2, &[-1.0, 1e4, -1e-4, -0.5]),
            m(2, 1, &[0.0, 1e-3]),
            m(2, 1, &[1e2, 0.0]),
        ),
    ];
    for (what, a, b, g) in cases {
        let n = a.nrows();
        let p = HinfRiccatiProblem::new(
            a,
            b,
            g,
            DMatrix::identity(n, n),
            DMatrix::identity(n, n) * 0.01,
        )
        .unwrap();
        let bracket = p
            .optimal_gamma(1e-6)
            .unwrap_or_else(|e| panic!("{what}: {e}"));
        assert!(
            bracket.feasible / bracket.infeasible <= 1.0 + 1e-6,
            "{what}: {bracket:?}"
        );
        assert!(
            swept_loop_norm(&p, &bracket.design.feedback_gain) <= bracket.feasible,
            "{what}"
        );
        let gstar = bracket.feasible;
        let mut last = false;
        for factor in [0.99, 0.999, 0.9999, 1.0, 1.0001, 1.001, 1.01, 1.5] {
            let ok = assert_achieved(&p, factor * gstar);
            assert!(ok >= last, "{what}: not monotone at {factor}·γ*");
            last = ok;
        }
        assert!(last, "{what}");
        if let Some(reason) = &bracket.infeasible_reason {
            let _: &RiccatiFailure = reason;
            assert!(!reason.to_string().is_empty());
        }
    }
}

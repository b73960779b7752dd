//! The Dormand–Prince 5(4) Butcher tableau, its error weights and Hairer's dense-output
//! coefficients, as `f64` constants.
//!
//! Every constant is written as the exact rational of the reference, so the compiler
//! rounds it correctly to the nearest `f64`. Generic code converts them with
//! [`ismh::lit`] when stepping.
//!
//! ## Reference
//! J. R. Dormand and P. J. Prince, "A family of embedded Runge–Kutta formulae",
//! J. Comput. Appl. Math. 6 (1980) 19–26; E. Hairer, S. P. Nørsett and G. Wanner,
//! *Solving Ordinary Differential Equations I*, 2nd ed., Springer 1993, §II.5, Table 5.2,
//! and the subroutine `CDOPRI` of Hairer's `dopri5.f` (error weights `E1..E7`, dense
//! output `D1..D7`).

use ismh::{lit, OdeState, RightHandSide, Scalar};

/// Number of stages (the seventh is first-same-as-last: it is the next step's first).
pub const STAGES: usize = 7;

/// Nodes `c_i`.
pub const C: [f64; STAGES] = [0.0, 1.0 / 5.0, 3.0 / 10.0, 4.0 / 5.0, 8.0 / 9.0, 1.0, 1.0];

/// Runge–Kutta matrix `a_ij` (row `i`, strictly lower triangular; only the first six
/// columns can be non-zero). The last row equals [`B`], which makes the method FSAL.
pub const A: [[f64; STAGES - 1]; STAGES] = [
    [0.0, 0.0, 0.0, 0.0, 0.0, 0.0],
    [1.0 / 5.0, 0.0, 0.0, 0.0, 0.0, 0.0],
    [3.0 / 40.0, 9.0 / 40.0, 0.0, 0.0, 0.0, 0.0],
    [44.0 / 45.0, -56.0 / 15.0, 32.0 / 9.0, 0.0, 0.0, 0.0],
    [
        19372.0 / 6561.0,
        -25360.0 / 2187.0,
        64448.0 / 6561.0,
        -212.0 / 729.0,
        0.0,
        0.0,
    ],
    [
        9017.0 / 3168.0,
        -355.0 / 33.0,
        46732.0 / 5247.0,
        49.0 / 176.0,
        -5103.0 / 18656.0,
        0.0,
    ],
    [
        35.0 / 384.0,
        0.0,
        500.0 / 1113.0,
        125.0 / 192.0,
        -2187.0 / 6784.0,
        11.0 / 84.0,
    ],
];

/// Weights `b_i` of the fifth-order solution (the one that is propagated: local
/// extrapolation). `b_7 = 0`.
pub const B: [f64; STAGES] = [
    35.0 / 384.0,
    0.0,
    500.0 / 1113.0,
    125.0 / 192.0,
    -2187.0 / 6784.0,
    11.0 / 84.0,
    0.0,
];

/// Error weights `e_i = b_i − b̂_i` (fifth minus embedded fourth order), Hairer's
/// `E1..E7`. The local error estimate is `h · Σ e_i k_i`.
pub const E: [f64; STAGES] = [
    71.0 / 57600.0,
    0.0,
    -71.0 / 16695.0,
    71.0 / 1920.0,
    -17253.0 / 339200.0,
    22.0 / 525.0,
    -1.0 / 40.0,
];

/// Dense-output weights `d_i` of Hairer's `CONTD5` (the fifth coefficient of the
/// continuous extension is `h · Σ d_i k_i`).
pub const D: [f64; STAGES] = [
    -12715105075.0 / 11282082432.0,
    0.0,
    87487479700.0 / 32700410799.0,
    -10690763975.0 / 1880347072.0,
    701980252875.0 / 199316789632.0,
    -1453857185.0 / 822651844.0,
    69997945.0 / 29380423.0,
];

/// The first six stages of one Dormand–Prince step and the fifth-order solution.
#[derive(Clone, Copy, Debug)]
pub(crate) struct Stages<S> {
    /// `k_1 … k_6`.
    pub(crate) k: [S; STAGES - 1],
    /// `y + h Σ b_i k_i`.
    pub(crate) y_new: S,
}

/// `Σ_j w_j k_j` over the given weights, skipping zero weights.
#[inline(always)]
pub(crate) fn combine<T: Scalar, S: OdeState<T>>(weights: &[f64], k: &[S]) -> S {
    weights
        .iter()
        .zip(k)
        .filter(|(w, _)| **w != 0.0)
        .fold(S::zero(), |acc, (w, kj)| acc.add_scaled(lit(*w), kj))
}

/// `y + Σ_j (h w_j) k_j` over the given weights, skipping zero weights.
#[inline(always)]
fn step_to<T: Scalar, S: OdeState<T>>(y: &S, h: T, weights: &[f64], k: &[S]) -> S {
    weights
        .iter()
        .zip(k)
        .filter(|(w, _)| **w != 0.0)
        .fold(*y, |acc, (w, kj)| acc.add_scaled(h * lit::<T>(*w), kj))
}

/// Computes stages `k_2 … k_6` (five right-hand-side evaluations) from `k_1 = f(t, y)` and
/// the fifth-order solution at `t_new = t + h`. Shared by [`crate::Dopri5`] and
/// [`crate::Dp5Fixed`]; `t_new` is passed separately so that a step landing on an output
/// time evaluates its last stages exactly there.
#[inline(always)]
pub(crate) fn stages<T, S, F>(rhs: &mut F, t: T, t_new: T, y: &S, h: T, k1: S) -> Stages<S>
where
    T: Scalar,
    S: OdeState<T>,
    F: RightHandSide<T, S>,
{
    let mut k = [k1; STAGES - 1];
    for i in 1..STAGES - 1 {
        let t_i = if C[i] == 1.0 {
            t_new
        } else {
            t + lit::<T>(C[i]) * h
        };
        k[i] = rhs.eval(t_i, &step_to(y, h, &A[i][..i], &k[..i]));
    }
    let y_new = step_to(y, h, &B[..STAGES - 1], &k);
    Stages { k, y_new }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn last_row_of_a_is_b_and_rows_sum_to_c() {
        assert_eq!(&A[STAGES - 1][..], &B[..STAGES - 1]);
        for (row, c) in A.iter().zip(C) {
            let sum: f64 = row.iter().sum();
            assert!((sum - c).abs() < 1e-14, "row sum {sum} vs c {c}");
        }
        let e_sum: f64 = E.iter().sum();
        assert!(e_sum.abs() < 1e-15);
    }
}

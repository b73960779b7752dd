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

/// The argument `y + h Σ_j a_ij k_j` of stage `i` (0-based) from the stages before it,
/// computed as [`stages`] computes it; stage 5's is Hairer's `YSTI` of the stiffness
/// test.
#[inline]
pub(crate) fn stage_argument<T: Scalar, S: OdeState<T>>(y: &S, h: T, i: usize, k: &[S]) -> S {
    step_to(y, h, &A[i][..i], &k[..i])
}

/// Hairer's `CONTD5`: the continuous extension of one Dormand–Prince step, order 4
/// (docs/method.md §16.5, (16.9)).
#[derive(Clone, Copy, Debug)]
pub(crate) struct Contd5<T, S> {
    /// Start of the step.
    pub(crate) t_old: T,
    /// End of the step (exactly the time the step reached).
    pub(crate) t_new: T,
    /// Step size.
    pub(crate) h: T,
    /// `RCONT1 … RCONT5`.
    rcont: [S; 5],
}

impl<T: Scalar, S: OdeState<T>> Contd5<T, S> {
    /// The coefficients from the step `(t_old, y) → (t_new, y_new)` of size `h` and its
    /// seven stages (`k[6] = f(t_new, y_new)`).
    #[inline(always)]
    pub(crate) fn new(t_old: T, t_new: T, h: T, y: &S, y_new: &S, k: &[S; STAGES]) -> Self {
        let y_diff = y_new.add_scaled(-T::one(), y);
        let bspl = S::zero()
            .add_scaled(h, &k[0])
            .add_scaled(-T::one(), &y_diff);
        let rcont4 = y_diff.add_scaled(-T::one(), &bspl).add_scaled(-h, &k[6]);
        let rcont5 = S::zero().add_scaled(h, &combine(&D, k));
        Contd5 {
            t_old,
            t_new,
            h,
            rcont: [*y, y_diff, bspl, rcont4, rcont5],
        }
    }

    /// The extension at `t` (any `t`; meaningful inside the step).
    #[inline]
    pub(crate) fn at(&self, t: T) -> S {
        let theta = (t - self.t_old) / self.h;
        let theta1 = T::one() - theta;
        let [r1, r2, r3, r4, r5] = &self.rcont;
        let inner = r4.add_scaled(theta1, r5);
        let inner = r3.add_scaled(theta, &inner);
        let inner = r2.add_scaled(theta1, &inner);
        r1.add_scaled(theta, &inner)
    }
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

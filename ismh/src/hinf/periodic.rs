//! Storage functions with explicit time dependence, and an H∞ design for periodically
//! time-varying linearisations — the ∂V/∂t term of the HJI residual (docs/method.md §3 \[19\]).
//!
//! ## The storage
//!
//! [`HarmonicQuadraticStorage`] is V(x,t) = ½ xᵀ P(t) x with one harmonic,
//!
//! ```text
//! P(t) = P0 + sin(ωt) Ps + cos(ωt) Pc,     ∂V/∂t = ½ xᵀ Ṗ(t) x,   Ṗ = ω (cos(ωt) Ps − sin(ωt) Pc)
//! ```
//!
//! allocation-free and `Copy`, usable by [`NonlinearHInf`](crate::hinf::storage::NonlinearHInf) (then
//! u0 = −½Bᵀ P(t) x is time-varying) and by [`verify_hji`](crate::hinf::verify::verify_hji)
//! over a time window.
//!
//! ## The design
//!
//! For ẋ = A(t) x + B u0 + g1 w_u with A(t) = A0 + sin(ωt) As + cos(ωt) Ac and the
//! storage V = xᵀ X(t) x (P = 2X), the HJI \[19\] is H = xᵀ[Ẋ + A(t)ᵀX + XA(t) − XGX + Q]x
//! with G = BBᵀ − g1g1ᵀ/γ², Q = CᵀC + F (see [`crate::hinf::riccati`]): the Riccati
//! *differential* equation. [`PeriodicHinfProblem::solve_first_order`] solves it to first
//! order in (As, Ac) by harmonic balance: X0 is the stabilising solution of the ARE of
//! A0, A_cl = A0 − G X0, 𝓛(Y) = A_clᵀY + Y A_cl, and X(t) = X0 + sin(ωt) S + cos(ωt) C
//! with
//!
//! ```text
//! 𝓛(S) − ω C = −(AsᵀX0 + X0As)          (sin terms)
//! 𝓛(C) + ω S = −(AcᵀX0 + X0Ac)          (cos terms)
//! ```
//!
//! a linear system of 2N² unknowns, nonsingular because A_cl is Hurwitz (the eigenvalues
//! of 𝓛 are λi + λj, never ±jω). The Riccati residual is then O(‖As‖² + ‖Ac‖²):
//! ∂V/∂t cancels the first-order time variation that a frozen storage V = xᵀX0x would
//! leave in H. Design with the penalty F + δI and the margin δ covers the second-order
//! remainder for small enough variations; [`verify_hji`](crate::hinf::verify::verify_hji)
//! over one period tells whether it does.
//!
//! # Example
//! ```
//! use ismh::hinf::periodic::HarmonicQuadraticStorage;
//! use ismh::StorageFunction;
//! use nalgebra::{Matrix1, Vector1};
//!
//! let v = HarmonicQuadraticStorage::<f64, 1>::new(Matrix1::new(2.0), Matrix1::new(0.5), Matrix1::new(0.0), 3.0)?;
//! let x = Vector1::new(1.0);
//! // V = ½(2 + 0.5 sin 3t) x², ∂V/∂t = ½·0.5·3 cos 3t x².
//! assert!((v.value(&x, 0.0) - 1.0).abs() < 1e-15);
//! assert!((v.time_derivative(&x, 0.0) - 0.75).abs() < 1e-15);
//! # Ok::<(), ismh::Error>(())
//! ```

use nalgebra::{DMatrix, SMatrix, SVector};
use serde::{Deserialize, Serialize};

use crate::error::{Error, Result};
use crate::hinf::care::{lyapunov_operator, MAX_KRONECKER_DIM};
use crate::hinf::riccati::{HinfRiccatiProblem, HinfRiccatiSolution, RiccatiFailure};
use crate::hinf::storage::{QuadraticStorage, StorageFunction};
use crate::scalar::{lit, to_f64, Scalar};

/// V(x, t) = ½ xᵀ (P0 + sin(ωt) Ps + cos(ωt) Pc) x (module docs).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct HarmonicQuadraticStorage<T: Scalar, const N: usize> {
    /// P0 (symmetric).
    pub p0: SMatrix<T, N, N>,
    /// Ps, the sin(ωt) coefficient (symmetric).
    pub p_sin: SMatrix<T, N, N>,
    /// Pc, the cos(ωt) coefficient (symmetric).
    pub p_cos: SMatrix<T, N, N>,
    /// ω (rad per unit time).
    pub omega: T,
}

impl<T: Scalar, const N: usize> HarmonicQuadraticStorage<T, N> {
    /// A harmonic storage with checked (finite, symmetric) coefficients.
    ///
    /// # Errors
    /// [`Error::InvalidParameter`] naming `storage.P0`, `storage.Ps`, `storage.Pc` or
    /// `storage.omega`.
    pub fn new(
        p0: SMatrix<T, N, N>,
        p_sin: SMatrix<T, N, N>,
        p_cos: SMatrix<T, N, N>,
        omega: T,
    ) -> Result<Self> {
        for (name, m) in [
            ("storage.P0", &p0),
            ("storage.Ps", &p_sin),
            ("storage.Pc", &p_cos),
        ] {
            QuadraticStorage::new(*m).map_err(|e| match e {
                Error::InvalidParameter {
                    name: inner,
                    value,
                    expected,
                } => Error::InvalidParameter {
                    name: inner.replacen("storage.P", name, 1),
                    value,
                    expected,
                },
                other => other,
            })?;
        }
        if !omega.is_finite() {
            return Err(Error::invalid("storage.omega", to_f64(omega), "finite"));
        }
        Ok(HarmonicQuadraticStorage {
            p0,
            p_sin,
            p_cos,
            omega,
        })
    }

    /// P(t).
    #[inline]
    pub fn matrix(&self, t: T) -> SMatrix<T, N, N> {
        let (s, c) = (self.omega * t).sin_cos();
        self.p0 + self.p_sin * s + self.p_cos * c
    }

    /// Ṗ(t).
    #[inline]
    pub fn matrix_rate(&self, t: T) -> SMatrix<T, N, N> {
        let (s, c) = (self.omega * t).sin_cos();
        (self.p_sin * c - self.p_cos * s) * self.omega
    }

    /// The frozen storage ½ xᵀ P0 x (the time average), for comparison.
    pub fn frozen(&self) -> QuadraticStorage<T, N> {
        QuadraticStorage { p: self.p0 }
    }

    /// min over `samples` phases in one period of λ_min(P(t)): positive when V is
    /// positive definite and decrescent (docs/method.md §3) up to the sampling.
    ///
    /// # Errors
    /// [`Error::Config`] when an eigenvalue iteration fails.
    pub fn min_eigenvalue_over_period(&self, samples: usize) -> Result<T> {
        let samples = samples.max(1);
        let mut best: Option<T> = None;
        for k in 0..samples {
            let phase = lit::<T>(2.0 * core::f64::consts::PI * k as f64 / samples as f64);
            let t = if self.omega == T::zero() {
                T::zero()
            } else {
                phase / self.omega
            };
            let lmin = crate::hinf::verify::symmetric_eigenvalues(&self.matrix(t))?
                .iter()
                .copied()
                .reduce(T::min)
                .unwrap_or_else(T::zero);
            best = Some(match best {
                Some(b) if b <= lmin => b,
                _ => lmin,
            });
        }
        Ok(best.unwrap_or_else(T::zero))
    }
}

impl<T: Scalar, const N: usize> StorageFunction<T, N> for HarmonicQuadraticStorage<T, N> {
    #[inline]
    fn value(&self, x: &SVector<T, N>, t: T) -> T {
        x.dot(&(self.matrix(t) * x)) * lit::<T>(0.5)
    }
    #[inline]
    fn gradient(&self, x: &SVector<T, N>, t: T) -> SVector<T, N> {
        self.matrix(t) * x
    }
    #[inline]
    fn time_derivative(&self, x: &SVector<T, N>, t: T) -> T {
        x.dot(&(self.matrix_rate(t) * x)) * lit::<T>(0.5)
    }
}

/// The periodic H∞ design problem of the module docs (docs/method.md §14), of any size.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct PeriodicHinfProblem {
    /// The problem of the mean system A0 (with B, g1 and the weights).
    pub nominal: HinfRiccatiProblem,
    /// As (n × n): A(t) = A0 + sin(ωt) As + cos(ωt) Ac.
    pub a_sin: DMatrix<f64>,
    /// Ac (n × n).
    pub a_cos: DMatrix<f64>,
    /// ω > 0.
    pub omega: f64,
}

/// The first-order periodic solution X(t) = X0 + sin(ωt) S + cos(ωt) C.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct PeriodicHinfSolution {
    /// The certified ARE solution of the mean system.
    pub nominal: HinfRiccatiSolution,
    /// S (n × n).
    pub x_sin: DMatrix<f64>,
    /// C (n × n).
    pub x_cos: DMatrix<f64>,
    /// ω.
    pub omega: f64,
}

impl PeriodicHinfProblem {
    /// A(t).
    pub fn a_at(&self, t: f64) -> DMatrix<f64> {
        let (s, c) = (self.omega * t).sin_cos();
        &self.nominal.a + &self.a_sin * s + &self.a_cos * c
    }

    /// Solves the Riccati differential equation to first order in (As, Ac) (module docs).
    ///
    /// # Errors
    /// [`Error::InvalidParameter`] for ω not finite and > 0, or a non-finite As/Ac;
    /// [`Error::DimensionMismatch`] for As/Ac not n × n; the errors of
    /// [`HinfRiccatiProblem::solve`] for the mean system; [`Error::Config`] when
    /// n > [`MAX_KRONECKER_DIM`] or X(t) is not positive definite over the period (the
    /// variation is too large for the first-order design: reduce it or raise γ).
    pub fn solve_first_order(&self, gamma: f64) -> Result<PeriodicHinfSolution> {
        crate::error::require_positive("periodic.omega", self.omega)?;
        let n = self.nominal.a.nrows();
        for (name, m) in [
            ("periodic.a_sin", &self.a_sin),
            ("periodic.a_cos", &self.a_cos),
        ] {
            if m.shape() != (n, n) {
                return Err(Error::DimensionMismatch {
                    what: format!("entries of {name} (n × n)"),
                    expected: n * n,
                    found: m.len(),
                });
            }
            if let Some(v) = m.iter().find(|v| !v.is_finite()) {
                return Err(Error::invalid(name, *v, "finite"));
            }
        }
        if n > MAX_KRONECKER_DIM {
            return Err(Error::Config(format!(
                "periodic H∞ design: n = {n} states exceed the Kronecker limit \
                 {MAX_KRONECKER_DIM}"
            )));
        }
        let nominal = self.nominal.solve(gamma)?;
        let x0 = &nominal.x;
        let acl = &self.nominal.a - self.nominal.quadratic_term(gamma) * x0;
        let n2 = n * n;
        let l = lyapunov_operator(&acl);
        let mut big = DMatrix::<f64>::zeros(2 * n2, 2 * n2);
        big.view_mut((0, 0), (n2, n2)).copy_from(&l);
        big.view_mut((n2, n2), (n2, n2)).copy_from(&l);
        for i in 0..n2 {
            big[(i, n2 + i)] = -self.omega;
            big[(n2 + i, i)] = self.omega;
        }
        let ns = self.a_sin.transpose() * x0 + x0 * &self.a_sin;
        let nc = self.a_cos.transpose() * x0 + x0 * &self.a_cos;
        let mut rhs = DMatrix::<f64>::zeros(2 * n2, 1);
        for k in 0..n2 {
            rhs[k] = -ns.as_slice()[k];
            rhs[n2 + k] = -nc.as_slice()[k];
        }
        let sol = big.lu().solve(&rhs).ok_or_else(|| {
            Error::from(RiccatiFailure::Numerical {
                gamma,
                what: "the harmonic-balance system is singular".into(),
            })
        })?;
        let half_sum = |m: DMatrix<f64>| (&m + m.transpose()) * 0.5;
        let solution = PeriodicHinfSolution {
            x_sin: half_sum(DMatrix::from_column_slice(n, n, &sol.as_slice()[..n2])),
            x_cos: half_sum(DMatrix::from_column_slice(n, n, &sol.as_slice()[n2..])),
            nominal,
            omega: self.omega,
        };
        let lmin = solution.min_eigenvalue_over_period(256);
        if !greater(lmin, 0.0) {
            return Err(Error::Config(format!(
                "periodic H∞ design: X(t) is not positive definite over the period \
                 (λ_min = {lmin:.3e}); the time variation is too large for the first-order \
                 design — reduce it or raise γ"
            )));
        }
        Ok(solution)
    }

    /// The Riccati differential-equation residual Ẋ + A(t)ᵀX + XA(t) − XGX + Q of a
    /// periodic solution at t: H(x,t) = xᵀ(this)x for V = xᵀX(t)x.
    pub fn residual_matrix(&self, solution: &PeriodicHinfSolution, t: f64) -> DMatrix<f64> {
        let (s, c) = (self.omega * t).sin_cos();
        let x = solution.matrix(t);
        let xdot = (&solution.x_sin * c - &solution.x_cos * s) * self.omega;
        let a = self.a_at(t);
        let g = self.nominal.quadratic_term(solution.nominal.gamma);
        xdot + a.transpose() * &x + &x * a - &x * g * &x + self.nominal.state_weight()
    }
}

impl PeriodicHinfSolution {
    /// X(t) = X0 + sin(ωt) S + cos(ωt) C.
    pub fn matrix(&self, t: f64) -> DMatrix<f64> {
        let (s, c) = (self.omega * t).sin_cos();
        &self.nominal.x + &self.x_sin * s + &self.x_cos * c
    }

    /// min over `samples` phases in one period of λ_min(X(t)) (NaN if an eigenvalue
    /// iteration fails).
    pub fn min_eigenvalue_over_period(&self, samples: usize) -> f64 {
        let samples = samples.max(1);
        (0..samples)
            .map(|k| {
                let t = 2.0 * core::f64::consts::PI * k as f64 / (samples as f64 * self.omega);
                nalgebra::SymmetricEigen::try_new(self.matrix(t), f64::EPSILON, 10_000)
                    .map_or(f64::NAN, |e| e.eigenvalues.min())
            })
            .fold(f64::INFINITY, |m, v| {
                if v.is_nan() || m.is_nan() {
                    f64::NAN
                } else {
                    m.min(v)
                }
            })
    }

    /// The storage V = xᵀX(t)x as a [`HarmonicQuadraticStorage`] (P(t) = 2X(t)).
    ///
    /// # Errors
    /// [`Error::DimensionMismatch`] when N is not the number of states; non-finite
    /// coefficients.
    pub fn storage<const N: usize>(&self) -> Result<HarmonicQuadraticStorage<f64, N>> {
        let fixed = |m: &DMatrix<f64>| -> Result<SMatrix<f64, N, N>> {
            if m.shape() != (N, N) {
                return Err(Error::DimensionMismatch {
                    what: "states of the periodic Riccati solution".into(),
                    expected: N,
                    found: m.nrows(),
                });
            }
            Ok(SMatrix::from_fn(|i, j| m[(i, j)]))
        };
        HarmonicQuadraticStorage::new(
            fixed(&self.nominal.x)? * 2.0,
            fixed(&self.x_sin)? * 2.0,
            fixed(&self.x_cos)? * 2.0,
            self.omega,
        )
    }
}

/// `a > b`, with NaN on either side giving `false` (so `!greater(a, b)` catches NaN).
#[inline]
fn greater<T: PartialOrd>(a: T, b: T) -> bool {
    matches!(a.partial_cmp(&b), Some(core::cmp::Ordering::Greater))
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::{Matrix1, Matrix2, Vector2};

    #[test]
    fn time_derivative_is_the_derivative_of_the_value() {
        let v = HarmonicQuadraticStorage::new(
            Matrix2::new(3.0, 0.5, 0.5, 2.0),
            Matrix2::new(0.4, -0.1, -0.1, 0.2),
            Matrix2::new(-0.3, 0.2, 0.2, 0.1),
            2.5,
        )
        .unwrap();
        let x = Vector2::new(0.7, -1.3);
        for k in 0..20 {
            let t = 0.37 * k as f64;
            let h = 1e-6;
            let fd = (v.value(&x, t + h) - v.value(&x, t - h)) / (2.0 * h);
            assert!((fd - v.time_derivative(&x, t)).abs() < 1e-8, "{t}");
            // The gradient is ∂V/∂x.
            let e = Vector2::new(h, 0.0);
            let gx = (v.value(&(x + e), t) - v.value(&(x - e), t)) / (2.0 * h);
            assert!((gx - v.gradient(&x, t)[0]).abs() < 1e-8);
        }
        assert!(v.min_eigenvalue_over_period(64).unwrap() > 0.0);
        assert!(HarmonicQuadraticStorage::new(
            Matrix2::identity(),
            Matrix2::new(0.0, 1.0, 0.0, 0.0),
            Matrix2::zeros(),
            1.0
        )
        .unwrap_err()
        .to_string()
        .contains("storage.Ps"));
    }

    #[test]
    fn scalar_periodic_solution_matches_harmonic_balance_and_residual_is_second_order() {
        // ẋ = (a0 + ε sin ωt) x + u + w. Scalar harmonic balance: with λ = a0 − G x0,
        // 2λ s − ω c = −2 x0 ε, 2λ c + ω s = 0 ⇒ s = −4λ x0 ε/(4λ² + ω²),
        // c = 2ω x0 ε/(4λ² + ω²).
        let (a0, gamma, omega) = (0.5, 3.0, 2.0);
        let residual_at = |eps: f64| -> (f64, f64, f64) {
            let nominal = HinfRiccatiProblem::from_fixed(
                &Matrix1::new(a0),
                &Matrix1::new(1.0),
                &Matrix1::new(1.0),
                &Matrix1::new(1.0),
                &Matrix1::new(0.1),
            )
            .unwrap();
            let problem = PeriodicHinfProblem {
                nominal,
                a_sin: DMatrix::from_element(1, 1, eps),
                a_cos: DMatrix::from_element(1, 1, 0.0),
                omega,
            };
            let sol = problem.solve_first_order(gamma).unwrap();
            let x0 = sol.nominal.x[(0, 0)];
            let g = 1.0 - 1.0 / (gamma * gamma);
            let lam = a0 - g * x0;
            let den = 4.0 * lam * lam + omega * omega;
            assert!((sol.x_sin[(0, 0)] + 4.0 * lam * x0 * eps / den).abs() < 1e-12);
            assert!((sol.x_cos[(0, 0)] - 2.0 * omega * x0 * eps / den).abs() < 1e-12);
            let worst = (0..200)
                .map(|k| {
                    let t = k as f64 * core::f64::consts::PI / 100.0;
                    problem.residual_matrix(&sol, t)[(0, 0)].abs()
                })
                .fold(0.0, f64::max);
            (worst, sol.x_sin[(0, 0)], sol.x_cos[(0, 0)])
        };
        let (r1, _, _) = residual_at(0.1);
        let (r2, _, _) = residual_at(0.05);
        // Halving the variation quarters the residual (second order).
        assert!((r1 / r2 - 4.0).abs() < 0.1, "{r1} {r2}");
    }
}

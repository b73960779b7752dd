//! Generic H∞ design from a linearisation: the H∞ algebraic Riccati equation, solved for
//! a quadratic storage function that [`NonlinearHInf`] and
//! [`verify_hji`](crate::hinf::verify::verify_hji) use directly.
//!
//! ## From the HJI of spec §3 \[19\] to the Riccati equation
//!
//! For the linear reduced system ẋ = A x + B u0 + g1 w_u, ‖h1‖² = xᵀ CᵀC x,
//! F(x) = xᵀ F x and the quadratic storage V = xᵀ X x = ½ xᵀ P x with **P = 2X**:
//! ∇ₓV = P x, α1 = g1ᵀPx/(2γ²), α2 = −½BᵀPx, and the residual \[19\] is
//!
//! ```text
//! H(x) = xᵀ [ ½(PA + AᵀP) + P g1g1ᵀ P/(4γ²) − P BBᵀ P/4 + CᵀC + F ] x
//!      = xᵀ [ AᵀX + XA + X (g1g1ᵀ/γ² − BBᵀ) X + CᵀC + F ] x          (P = 2X)
//! ```
//!
//! so H ≡ 0 exactly when X solves the H∞ algebraic Riccati equation
//!
//! ```text
//! AᵀX + XA + X (g1g1ᵀ/γ² − BBᵀ) X + CᵀC + F = 0                                   (ARE)
//! ```
//!
//! and the feedback is u0 = α2 = −BᵀX x, the worst disturbance α1 = g1ᵀX x/γ². The
//! solver returns P = 2X as a [`QuadraticStorage`] (which stores V = ½xᵀPx), so
//! V = xᵀXx. Designing with the penalty F + δI and certifying with F leaves the strict
//! margin H = −δ‖x‖² on the linearisation, which is what absorbs the nonlinear terms on
//! a neighbourhood of the operating point — [`verify_hji`](crate::hinf::verify::verify_hji)
//! and [`crate::hinf::region`] then tell how large it is. γ = ∞ gives the LQR equation
//! (weights CᵀC + F and Iᵤ).
//!
//! ## Method: the matrix sign function
//!
//! With G = BBᵀ − g1g1ᵀ/γ² (symmetric, indefinite in general) and Q = CᵀC + F, the
//! stabilising solution spans the stable invariant subspace of the Hamiltonian
//!
//! ```text
//! H = [  A   −G  ]
//!     [ −Q   −Aᵀ ]          stable subspace = range [I; X],  A − G X Hurwitz
//! ```
//!
//! nalgebra has a real Schur form but no eigenvalue reordering, so the Schur-vector
//! method of Laub is not available. Newton–Kleinman needs a stabilising start and, with
//! the indefinite G of H∞, is neither monotone nor guaranteed to converge. The matrix
//! sign function Z = sign(H) needs neither: the Newton iteration
//! Z ← ½(cZ + (cZ)⁻¹) with Byers' determinant scaling c = |det Z|^{−1/2n} converges
//! globally and quadratically whenever H has no eigenvalue on the imaginary axis (and
//! does not converge when it has), it is backward stable enough for small dense
//! problems, and (Z + I)[I; X] = 0 gives X from the overdetermined system
//! [Z12; Z22 + I] X = −[Z11 + I; Z21] (Roberts 1971, Byers 1987), solved by QR. Two
//! Newton steps on the ARE (each a Lyapunov equation, solved by Kronecker products for
//! N ≤ 30) then polish X to the rounding level.
//!
//! ## When γ is too small
//!
//! Below the optimal level γ* the design fails in one of three ways, reported as a
//! [`RiccatiFailure`] and as an [`Error::InvalidParameter`] on `hinf.gamma`:
//!
//! * [`RiccatiFailure::ImaginaryAxisEigenvalues`] — the Hamiltonian has eigenvalues on
//!   the imaginary axis (the sign iteration does not converge, or the closed loop is not
//!   strictly stable): no stabilising solution exists;
//! * [`RiccatiFailure::Unbounded`] — the stable subspace is not a graph over x
//!   ([Z12; Z22 + I] is singular): the stabilising solution has escaped to infinity;
//! * [`RiccatiFailure::NotPositiveDefinite`] — a stabilising X exists but is not
//!   positive definite, so xᵀXx is no storage function.
//!
//! Within a relative ~1e-8 of γ* the problem is too ill-conditioned for floating point
//! and may be reported infeasible although γ > γ*; [`HinfRiccatiProblem::optimal_gamma`]
//! brackets γ* to that accuracy.
//!
//! For the scalar problem ẋ = a x + b u + g w, q = c² + f these happen exactly as the
//! closed form predicts: X = (a + √(a² + (b² − g²/γ²) q))/(b² − g²/γ²); for a < 0,
//! γ* = g/√(b² + a²/q) with imaginary-axis eigenvalues below it; for a > 0, γ* = g/b,
//! X → ∞ as γ ↓ γ* and X < 0 below it. The tests check both.
//!
//! # Example
//! ```
//! use ismh::hinf::riccati::HinfRiccatiProblem;
//! use nalgebra::{Matrix1, Matrix2, Vector2};
//!
//! // Double integrator, LQR limit γ = ∞ with CᵀC + F = I: X = [[√3, 1], [1, √3]].
//! let problem = HinfRiccatiProblem::new(
//!     Matrix2::new(0.0, 1.0, 0.0, 0.0), Vector2::new(0.0, 1.0), Vector2::new(1.0, 0.0),
//!     Matrix2::identity(), Matrix2::zeros())?;
//! let lqr = problem.solve(f64::INFINITY)?;
//! let s3 = 3f64.sqrt();
//! assert!((lqr.x - Matrix2::new(s3, 1.0, 1.0, s3)).amax() < 1e-12);
//! // A finite γ costs more: X grows; below γ* the design is refused.
//! let bracket = problem.optimal_gamma(100.0, 1e-6)?;
//! assert!(problem.solve(2.0 * bracket.feasible)?.x[(0, 0)] > s3);
//! assert!(problem.solve(0.9 * bracket.infeasible).is_err());
//! let storage = lqr.storage()?; // V = ½ xᵀ (2X) x
//! assert_eq!(storage.p, lqr.x * 2.0);
//! # let _ = Matrix1::new(0.0);
//! # Ok::<(), ismh::Error>(())
//! ```

use core::fmt;

use nalgebra::{DMatrix, SMatrix, SVector};
use serde::{Deserialize, Serialize};

use crate::error::{Error, Result};
use crate::hinf::storage::{NonlinearHInf, PerformanceOutput, QuadraticStorage};
use crate::model::linearize::Linearization;
use crate::scalar::Scalar;

/// Largest state dimension for the Kronecker-product Lyapunov solves (polishing and the
/// periodic design): N² unknowns.
pub const MAX_KRONECKER_DIM: usize = 30;

const MAX_SIGN_ITERATIONS: usize = 100;

/// ‖h1‖² = xᵀ W x and F(x) = xᵀ F x with symmetric weights: the performance data of a
/// Riccati design, for the HJI residual and [`verify_hji`](crate::hinf::verify::verify_hji).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct QuadraticPerformance<T: Scalar, const N: usize> {
    /// W = CᵀC (h1 = C x).
    pub output_weight: SMatrix<T, N, N>,
    /// F (positive definite for the stability part of spec §3).
    pub penalty: SMatrix<T, N, N>,
}

impl<T: Scalar, const N: usize> PerformanceOutput<T, N> for QuadraticPerformance<T, N> {
    #[inline]
    fn h1_norm_squared(&self, x: &SVector<T, N>, _t: T) -> T {
        x.dot(&(self.output_weight * x))
    }
    #[inline]
    fn penalty(&self, x: &SVector<T, N>, _t: T) -> T {
        x.dot(&(self.penalty * x))
    }
}

/// The H∞ state-feedback design problem of the module docs, in f64:
/// ẋ = A x + B u0 + g1 w_u, ‖h1‖² = xᵀ(CᵀC)x, F(x) = xᵀFx.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct HinfRiccatiProblem<const N: usize, const M: usize, const P: usize> {
    /// A.
    pub a: SMatrix<f64, N, N>,
    /// B (control channel).
    pub b: SMatrix<f64, N, M>,
    /// g1 (unmatched channel on the sliding manifold, spec \[14\]–\[15\]).
    pub g1: SMatrix<f64, N, P>,
    /// CᵀC: symmetric positive semidefinite.
    pub output_weight: SMatrix<f64, N, N>,
    /// F: symmetric positive semidefinite (definite for a strict storage).
    pub penalty: SMatrix<f64, N, N>,
}

/// The solution of the H∞ ARE at one γ.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct HinfRiccatiSolution<const N: usize, const M: usize, const P: usize> {
    /// The attenuation level γ (∞ for LQR).
    pub gamma: f64,
    /// X of the ARE: V = xᵀXx, P = 2X.
    pub x: SMatrix<f64, N, N>,
    /// u0 = K x with K = −BᵀX (= α2).
    pub feedback_gain: SMatrix<f64, M, N>,
    /// w* = L x with L = g1ᵀX/γ² (= α1; zero for γ = ∞).
    pub worst_case_gain: SMatrix<f64, P, N>,
    /// ‖AᵀX + XA − XGX + Q‖_F / (‖AᵀX‖_F + ‖XA‖_F + ‖XGX‖_F + ‖Q‖_F).
    pub residual: f64,
    /// max Re λ(A − GX) (< 0: stabilising).
    pub closed_loop_abscissa: f64,
    /// λ_min(X) (> 0).
    pub min_eigenvalue: f64,
    /// Sign-function iterations used.
    pub sign_iterations: usize,
    /// Newton polishing steps used.
    pub newton_steps: usize,
}

impl<const N: usize, const M: usize, const P: usize> HinfRiccatiSolution<N, M, P> {
    /// The storage V = xᵀXx as a [`QuadraticStorage`] (which stores V = ½xᵀPx: P = 2X).
    ///
    /// # Errors
    /// Only if X is not symmetric or finite (never for a returned solution).
    pub fn storage(&self) -> Result<QuadraticStorage<f64, N>> {
        QuadraticStorage::new(self.x * 2.0)
    }

    /// The nonlinear H∞ feedback u0 = −½Bᵀ∇V of spec \[20\] with this storage and γ.
    ///
    /// # Errors
    /// γ = ∞ (LQR) has no H∞ level: [`Error::InvalidParameter`].
    pub fn controller(&self) -> Result<NonlinearHInf<f64, QuadraticStorage<f64, N>>> {
        NonlinearHInf::new(self.storage()?, self.gamma)
    }
}

/// Why the H∞ Riccati design failed at a given γ (module docs).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub enum RiccatiFailure {
    /// The Hamiltonian has eigenvalues on (numerically at) the imaginary axis.
    ImaginaryAxisEigenvalues {
        /// The level tried.
        gamma: f64,
        /// Real part of the Hamiltonian eigenvalue closest to the axis.
        re: f64,
        /// Its imaginary part.
        im: f64,
    },
    /// The stable subspace is not a graph over x: X is unbounded.
    Unbounded {
        /// The level tried.
        gamma: f64,
        /// Reciprocal condition estimate of [Z12; Z22 + I] (≈ 0).
        rcond: f64,
    },
    /// The stabilising X exists but is not positive definite.
    NotPositiveDefinite {
        /// The level tried.
        gamma: f64,
        /// λ_min(X) ≤ 0.
        min_eigenvalue: f64,
    },
    /// A numerical failure unrelated to γ (non-finite data, iteration limit).
    Numerical {
        /// The level tried.
        gamma: f64,
        /// What failed.
        detail: String,
    },
}

impl RiccatiFailure {
    /// `true` for the three failures that mean γ < γ* (not [`RiccatiFailure::Numerical`]).
    pub fn means_gamma_too_small(&self) -> bool {
        !matches!(self, RiccatiFailure::Numerical { .. })
    }

    /// The level that was tried.
    pub fn gamma(&self) -> f64 {
        match self {
            RiccatiFailure::ImaginaryAxisEigenvalues { gamma, .. }
            | RiccatiFailure::Unbounded { gamma, .. }
            | RiccatiFailure::NotPositiveDefinite { gamma, .. }
            | RiccatiFailure::Numerical { gamma, .. } => *gamma,
        }
    }
}

impl fmt::Display for RiccatiFailure {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            RiccatiFailure::ImaginaryAxisEigenvalues { re, im, .. } => write!(
                f,
                "the Hamiltonian matrix has eigenvalues on the imaginary axis (closest: \
                 {re:.3e} {im:+.3e}j), so no stabilising Riccati solution exists"
            ),
            RiccatiFailure::Unbounded { rcond, .. } => write!(
                f,
                "the stable invariant subspace of the Hamiltonian is not a graph over x \
                 (reciprocal condition {rcond:.1e}): the Riccati solution has escaped to \
                 infinity (γ at or below γ*, or (A, B) not stabilisable)"
            ),
            RiccatiFailure::NotPositiveDefinite { min_eigenvalue, .. } => write!(
                f,
                "the stabilising Riccati solution is not positive definite (smallest \
                 eigenvalue {min_eigenvalue:.3e}), so xᵀXx is no storage function"
            ),
            RiccatiFailure::Numerical { detail, .. } => write!(f, "{detail}"),
        }
    }
}

impl From<RiccatiFailure> for Error {
    fn from(failure: RiccatiFailure) -> Self {
        if failure.means_gamma_too_small() {
            Error::invalid(
                "hinf.gamma",
                failure.gamma(),
                format!(
                    "above the achievable attenuation level γ*: {failure}; raise γ \
                     (HinfRiccatiProblem::optimal_gamma brackets γ*)"
                ),
            )
        } else {
            Error::Config(format!(
                "H∞ Riccati design at γ = {}: {failure}",
                failure.gamma()
            ))
        }
    }
}

/// γ* bracketed: infeasible < γ* ≤ feasible.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct GammaBracket {
    /// The largest level found infeasible.
    pub infeasible: f64,
    /// The smallest level found feasible.
    pub feasible: f64,
    /// Designs solved.
    pub solves: usize,
}

fn to_dyn<const R: usize, const C: usize>(m: &SMatrix<f64, R, C>) -> DMatrix<f64> {
    DMatrix::from_column_slice(R, C, m.as_slice())
}

fn require_symmetric_psd<const N: usize>(name: &str, m: &SMatrix<f64, N, N>) -> Result<()> {
    for i in 0..N {
        for j in 0..N {
            let v = m[(i, j)];
            if !v.is_finite() {
                return Err(Error::invalid(format!("{name}[{i}][{j}]"), v, "finite"));
            }
            let scale = v.abs().max(m[(j, i)].abs()).max(1e-300);
            if (v - m[(j, i)]).abs() > 1e-12 * scale {
                return Err(Error::invalid(
                    format!("{name}[{i}][{j}]"),
                    v,
                    format!("equal to {name}[{j}][{i}] (the weight must be symmetric)"),
                ));
            }
        }
    }
    if N > 0 {
        let lmin = crate::hinf::verify::symmetric_eigenvalues(m)?[0];
        let lmax = m.amax();
        if lmin < -1e-12 * lmax.max(1e-300) {
            return Err(Error::invalid(
                name,
                lmin,
                "positive semidefinite (its smallest eigenvalue is the value shown)",
            ));
        }
    }
    Ok(())
}

impl<const N: usize, const M: usize, const P: usize> HinfRiccatiProblem<N, M, P> {
    /// A problem with checked data.
    ///
    /// # Errors
    /// [`Error::InvalidParameter`] for a non-finite entry, or a weight that is not
    /// symmetric positive semidefinite (named `riccati.output_weight`/`riccati.penalty`).
    pub fn new(
        a: SMatrix<f64, N, N>,
        b: SMatrix<f64, N, M>,
        g1: SMatrix<f64, N, P>,
        output_weight: SMatrix<f64, N, N>,
        penalty: SMatrix<f64, N, N>,
    ) -> Result<Self> {
        for (name, values) in [("riccati.A", a.as_slice()), ("riccati.B", b.as_slice())] {
            if let Some(v) = values.iter().find(|v| !v.is_finite()) {
                return Err(Error::invalid(name, *v, "finite"));
            }
        }
        if let Some(v) = g1.iter().find(|v| !v.is_finite()) {
            return Err(Error::invalid("riccati.g1", *v, "finite"));
        }
        require_symmetric_psd("riccati.output_weight", &output_weight)?;
        require_symmetric_psd("riccati.penalty", &penalty)?;
        Ok(HinfRiccatiProblem {
            a,
            b,
            g1,
            output_weight,
            penalty,
        })
    }

    /// The problem for a linearisation (A, B from it) with the projected unmatched
    /// channel g1 (e.g. from
    /// [`IntegralSlidingSurface::reduced_disturbance_matrix`](crate::IntegralSlidingSurface::reduced_disturbance_matrix)
    /// at the operating point).
    ///
    /// # Errors
    /// As [`HinfRiccatiProblem::new`].
    pub fn from_linearization(
        lin: &Linearization<f64, N, M, P>,
        g1: SMatrix<f64, N, P>,
        output_weight: SMatrix<f64, N, N>,
        penalty: SMatrix<f64, N, N>,
    ) -> Result<Self> {
        Self::new(lin.a, lin.b, g1, output_weight, penalty)
    }

    /// G = BBᵀ − g1g1ᵀ/γ² (γ = ∞: BBᵀ).
    pub fn quadratic_term(&self, gamma: f64) -> SMatrix<f64, N, N> {
        let bb = self.b * self.b.transpose();
        if gamma.is_infinite() {
            bb
        } else {
            bb - self.g1 * self.g1.transpose() / (gamma * gamma)
        }
    }

    /// The Hamiltonian matrix [A, −G; −Q, −Aᵀ] (2N × 2N), Q = CᵀC + F.
    pub fn hamiltonian(&self, gamma: f64) -> DMatrix<f64> {
        let g = self.quadratic_term(gamma);
        let q = self.output_weight + self.penalty;
        let mut h = DMatrix::<f64>::zeros(2 * N, 2 * N);
        h.view_mut((0, 0), (N, N)).copy_from(&self.a);
        h.view_mut((0, N), (N, N)).copy_from(&(-g));
        h.view_mut((N, 0), (N, N)).copy_from(&(-q));
        h.view_mut((N, N), (N, N)).copy_from(&(-self.a.transpose()));
        h
    }

    /// The ARE residual AᵀX + XA − XGX + Q for a candidate X.
    pub fn residual_matrix(&self, x: &SMatrix<f64, N, N>, gamma: f64) -> SMatrix<f64, N, N> {
        let g = self.quadratic_term(gamma);
        let q = self.output_weight + self.penalty;
        self.a.transpose() * x + x * self.a - x * g * x + q
    }

    /// Solves the H∞ ARE at level γ (module docs).
    ///
    /// # Errors
    /// γ ≤ 0 or NaN: [`Error::InvalidParameter`]; γ below γ*: [`Error::InvalidParameter`]
    /// on `hinf.gamma` saying which of the three failures occurred; a numerical failure:
    /// [`Error::Config`].
    pub fn solve(&self, gamma: f64) -> Result<HinfRiccatiSolution<N, M, P>> {
        if !greater(gamma, 0.0) {
            return Err(Error::invalid("hinf.gamma", gamma, "> 0 (or +∞ for LQR)"));
        }
        self.classify(gamma).map_err(Error::from)
    }

    /// As [`HinfRiccatiProblem::solve`], with the failure as data.
    ///
    /// # Errors
    /// The [`RiccatiFailure`].
    pub fn classify(
        &self,
        gamma: f64,
    ) -> core::result::Result<HinfRiccatiSolution<N, M, P>, RiccatiFailure> {
        let g = self.quadratic_term(gamma);
        let q = self.output_weight + self.penalty;
        let care = solve_care(&to_dyn(&self.a), &to_dyn(&g), &to_dyn(&q), gamma)?;
        let x = SMatrix::<f64, N, N>::from_column_slice(care.x.as_slice());
        let feedback_gain = -(self.b.transpose() * x);
        let worst_case_gain = if gamma.is_infinite() {
            SMatrix::zeros()
        } else {
            self.g1.transpose() * x / (gamma * gamma)
        };
        Ok(HinfRiccatiSolution {
            gamma,
            x,
            feedback_gain,
            worst_case_gain,
            residual: care.residual,
            closed_loop_abscissa: care.abscissa,
            min_eigenvalue: care.min_eigenvalue,
            sign_iterations: care.sign_iterations,
            newton_steps: care.newton_steps,
        })
    }

    /// Brackets the optimal level γ* by bisection on feasibility (feasible ⇔ a positive
    /// definite stabilising solution exists; monotone in γ), between 0 and `upper`, to
    /// relative width `rel_tol` (geometric bisection once both ends are positive).
    ///
    /// # Errors
    /// [`Error::InvalidParameter`] when `upper` is not finite and > 0, `rel_tol` not in
    /// (0, 1), or `upper` itself is infeasible (raise it); a numerical failure.
    pub fn optimal_gamma(&self, upper: f64, rel_tol: f64) -> Result<GammaBracket> {
        crate::error::require_positive("riccati.gamma_upper", upper)?;
        if !(greater(rel_tol, 0.0) && rel_tol < 1.0) {
            return Err(Error::invalid("riccati.rel_tol", rel_tol, "in (0, 1)"));
        }
        let mut solves = 1;
        match self.classify(upper) {
            Ok(_) => {}
            Err(f) if f.means_gamma_too_small() => {
                return Err(Error::invalid(
                    "riccati.gamma_upper",
                    upper,
                    format!("a feasible level ({f}); raise it"),
                ))
            }
            Err(f) => return Err(f.into()),
        }
        let (mut lo, mut hi) = (0.0_f64, upper);
        while hi - lo > rel_tol * hi && solves < 400 {
            let mid = if lo > 0.0 { (lo * hi).sqrt() } else { 0.5 * hi };
            // Give up halving towards 0 once the level is negligible.
            if lo == 0.0 && mid < 1e-12 * upper {
                lo = mid;
                break;
            }
            solves += 1;
            match self.classify(mid) {
                Ok(_) => hi = mid,
                Err(f) if f.means_gamma_too_small() => lo = mid,
                Err(f) => return Err(f.into()),
            }
        }
        Ok(GammaBracket {
            infeasible: lo,
            feasible: hi,
            solves,
        })
    }
}

/// The stabilising solution of AᵀX + XA − XGX + Q = 0 with diagnostics.
pub(crate) struct CareSolution {
    pub x: DMatrix<f64>,
    pub residual: f64,
    pub abscissa: f64,
    pub min_eigenvalue: f64,
    pub sign_iterations: usize,
    pub newton_steps: usize,
}

fn numerical(gamma: f64, detail: impl Into<String>) -> RiccatiFailure {
    RiccatiFailure::Numerical {
        gamma,
        detail: detail.into(),
    }
}

/// Eigenvalues (re, im) of a real square matrix via the real Schur form.
pub(crate) fn eigenvalues(m: &DMatrix<f64>) -> Option<Vec<(f64, f64)>> {
    if m.is_empty() {
        return Some(Vec::new());
    }
    if m.nrows() == 1 {
        return Some(vec![(m[(0, 0)], 0.0)]);
    }
    let schur = nalgebra::Schur::try_new(m.clone(), f64::EPSILON, 100_000)?;
    Some(
        schur
            .complex_eigenvalues()
            .iter()
            .map(|c| (c.re, c.im))
            .collect(),
    )
}

/// The Hamiltonian eigenvalue closest to the imaginary axis (relative to its modulus).
fn closest_to_axis(h: &DMatrix<f64>, gamma: f64) -> RiccatiFailure {
    match eigenvalues(h) {
        Some(ev) => {
            let best = ev
                .into_iter()
                .min_by(|a, b| a.0.abs().total_cmp(&b.0.abs()))
                .unwrap_or((0.0, 0.0));
            RiccatiFailure::ImaginaryAxisEigenvalues {
                gamma,
                re: best.0,
                im: best.1,
            }
        }
        None => numerical(
            gamma,
            "eigenvalues of the Hamiltonian: Schur iteration failed",
        ),
    }
}

/// The Lyapunov operator Y ↦ AᵀY + YA as an n² × n² matrix on column-major vec(Y).
pub(crate) fn lyapunov_operator(a: &DMatrix<f64>) -> DMatrix<f64> {
    let n = a.nrows();
    let eye = DMatrix::<f64>::identity(n, n);
    let at = a.transpose();
    eye.kronecker(&at) + at.kronecker(&eye)
}

/// Solves AᵀY + YA + C = 0 by Kronecker products (N ≤ [`MAX_KRONECKER_DIM`]).
///
/// # Errors
/// [`Error::Config`] when the dimension is too large or the operator is singular (A has
/// eigenvalues λi + λj = 0).
pub fn solve_lyapunov<const N: usize>(
    a: &SMatrix<f64, N, N>,
    c: &SMatrix<f64, N, N>,
) -> Result<SMatrix<f64, N, N>> {
    let y = lyapunov_dyn(&to_dyn(a), &to_dyn(c))
        .ok_or_else(|| Error::Config("Lyapunov equation AᵀY + YA + C = 0: A has eigenvalues with λi + λj = 0 (or N is above MAX_KRONECKER_DIM), so it has no unique solution".into()))?;
    let y = SMatrix::<f64, N, N>::from_column_slice(y.as_slice());
    Ok((y + y.transpose()) * 0.5)
}

fn lyapunov_dyn(a: &DMatrix<f64>, c: &DMatrix<f64>) -> Option<DMatrix<f64>> {
    let n = a.nrows();
    if n > MAX_KRONECKER_DIM {
        return None;
    }
    let op = lyapunov_operator(a);
    let rhs = DMatrix::from_column_slice(n * n, 1, (-c).as_slice());
    let sol = op.lu().solve(&rhs)?;
    let y = DMatrix::from_column_slice(n, n, sol.as_slice());
    y.iter().all(|v| v.is_finite()).then_some(y)
}

fn care_residual(
    a: &DMatrix<f64>,
    g: &DMatrix<f64>,
    q: &DMatrix<f64>,
    x: &DMatrix<f64>,
) -> (DMatrix<f64>, f64) {
    let atx = a.transpose() * x;
    let xa = x * a;
    let xgx = x * g * x;
    let r = &atx + &xa - &xgx + q;
    let scale = atx.norm() + xa.norm() + xgx.norm() + q.norm();
    let rel = if scale > 0.0 {
        r.norm() / scale
    } else {
        r.norm()
    };
    (r, rel)
}

/// The matrix sign function of `h` by the scaled Newton iteration; `None` when an
/// iterate is singular or it does not converge.
fn sign_function(h: &DMatrix<f64>) -> Option<(DMatrix<f64>, usize)> {
    let dim = h.nrows() as f64;
    let mut z = h.clone();
    let mut scaling = true;
    let mut previous = f64::INFINITY;
    for k in 1..=MAX_SIGN_ITERATIONS {
        let lu = z.clone().lu();
        let u = lu.u();
        let mut log_det = 0.0;
        for i in 0..u.nrows() {
            let d = u[(i, i)].abs();
            if !(greater(d, 0.0) && d.is_finite()) {
                return None;
            }
            log_det += d.ln();
        }
        let inv = lu.try_inverse()?;
        let c = if scaling { (-log_det / dim).exp() } else { 1.0 };
        let next = (&z * c + inv / c) * 0.5;
        let delta = (&next - &z).norm() / next.norm().max(f64::MIN_POSITIVE);
        z = next;
        if !delta.is_finite() {
            return None;
        }
        if delta < 1e-2 {
            scaling = false;
        }
        // Quadratic convergence: stop once the change is at rounding level or stops
        // decreasing near it.
        if delta <= 1e-13 * dim || (delta < 1e-8 && delta >= previous) {
            return Some((z, k));
        }
        previous = delta;
    }
    None
}

/// Solves AᵀX + XA − XGX + Q = 0 for the stabilising solution (module docs).
pub(crate) fn solve_care(
    a: &DMatrix<f64>,
    g: &DMatrix<f64>,
    q: &DMatrix<f64>,
    gamma: f64,
) -> core::result::Result<CareSolution, RiccatiFailure> {
    let n = a.nrows();
    if n == 0 {
        return Ok(CareSolution {
            x: DMatrix::zeros(0, 0),
            residual: 0.0,
            abscissa: f64::NEG_INFINITY,
            min_eigenvalue: f64::INFINITY,
            sign_iterations: 0,
            newton_steps: 0,
        });
    }
    if a.iter()
        .chain(g.iter())
        .chain(q.iter())
        .any(|v| !v.is_finite())
    {
        return Err(numerical(gamma, "non-finite Riccati data"));
    }
    let mut h = DMatrix::<f64>::zeros(2 * n, 2 * n);
    h.view_mut((0, 0), (n, n)).copy_from(a);
    h.view_mut((0, n), (n, n)).copy_from(&(-g));
    h.view_mut((n, 0), (n, n)).copy_from(&(-q));
    h.view_mut((n, n), (n, n)).copy_from(&(-a.transpose()));

    let Some((z, sign_iterations)) = sign_function(&h) else {
        return Err(closest_to_axis(&h, gamma));
    };
    // sign(H) has n eigenvalues −1 and n eigenvalues +1 exactly when no eigenvalue of H
    // is on the imaginary axis (trace 0, Z² = I).
    let z2 = &z * &z - DMatrix::<f64>::identity(2 * n, 2 * n);
    if z.trace().abs() > 0.5 || z2.norm() > 1e-6 * z.norm().powi(2).max(1.0) {
        return Err(closest_to_axis(&h, gamma));
    }
    let eye = DMatrix::<f64>::identity(n, n);
    let mut lhs = DMatrix::<f64>::zeros(2 * n, n);
    lhs.view_mut((0, 0), (n, n))
        .copy_from(&z.view((0, n), (n, n)));
    lhs.view_mut((n, 0), (n, n))
        .copy_from(&(z.view((n, n), (n, n)) + &eye));
    let mut rhs = DMatrix::<f64>::zeros(2 * n, n);
    rhs.view_mut((0, 0), (n, n))
        .copy_from(&(-(z.view((0, 0), (n, n)) + &eye)));
    rhs.view_mut((n, 0), (n, n))
        .copy_from(&(-z.view((n, 0), (n, n))));
    let qr = lhs.qr();
    let r = qr.r();
    let diag: Vec<f64> = (0..n).map(|i| r[(i, i)].abs()).collect();
    let dmax = diag.iter().copied().fold(0.0, f64::max);
    let dmin = diag.iter().copied().fold(f64::INFINITY, f64::min);
    let rcond = if dmax > 0.0 { dmin / dmax } else { 0.0 };
    if !greater(rcond, 1e-12) {
        return Err(RiccatiFailure::Unbounded { gamma, rcond });
    }
    let qt_rhs = qr.q().transpose() * rhs;
    let Some(x) = r.solve_upper_triangular(&qt_rhs) else {
        return Err(RiccatiFailure::Unbounded { gamma, rcond });
    };
    let mut x = (&x + x.transpose()) * 0.5;
    if x.iter().any(|v| !v.is_finite()) {
        return Err(RiccatiFailure::Unbounded { gamma, rcond });
    }

    // Newton polishing: (A − GX)ᵀΔ + Δ(A − GX) = −R(X).
    let (mut res, mut rel) = care_residual(a, g, q, &x);
    let mut newton_steps = 0;
    if n <= MAX_KRONECKER_DIM {
        for _ in 0..3 {
            if rel < 1e-15 {
                break;
            }
            let ac = a - g * &x;
            let Some(delta) = lyapunov_dyn(&ac, &res) else {
                break;
            };
            let candidate = &x + &delta;
            let candidate = (&candidate + candidate.transpose()) * 0.5;
            let (r2, rel2) = care_residual(a, g, q, &candidate);
            if rel2 < rel {
                x = candidate;
                res = r2;
                rel = rel2;
                newton_steps += 1;
            } else {
                break;
            }
        }
    }

    let ac = a - g * &x;
    let abscissa = eigenvalues(&ac)
        .ok_or_else(|| numerical(gamma, "closed-loop eigenvalues: Schur iteration failed"))?
        .iter()
        .map(|e| e.0)
        .fold(f64::NEG_INFINITY, f64::max);
    if !greater(0.0, abscissa) {
        return Err(closest_to_axis(&h, gamma));
    }
    let sym = nalgebra::SymmetricEigen::try_new(x.clone(), f64::EPSILON, 10_000)
        .ok_or_else(|| numerical(gamma, "eigenvalues of X did not converge"))?;
    let min_eigenvalue = sym
        .eigenvalues
        .iter()
        .copied()
        .fold(f64::INFINITY, f64::min);
    let max_eigenvalue = sym.eigenvalues.iter().copied().fold(0.0, f64::max);
    if !greater(
        min_eigenvalue,
        1e-13 * max_eigenvalue.max(f64::MIN_POSITIVE),
    ) {
        return Err(RiccatiFailure::NotPositiveDefinite {
            gamma,
            min_eigenvalue,
        });
    }
    if !greater(1e-6, rel) {
        // The sign iteration can converge spuriously when H has imaginary-axis
        // eigenvalues (rounding pushes them off the axis to either side); the residual
        // exposes it.
        let failure = closest_to_axis(&h, gamma);
        if let RiccatiFailure::ImaginaryAxisEigenvalues { re, im, .. } = failure {
            if re.abs() <= 1e-8 * (re.abs() + im.abs()).max(h.norm() * 1e-8) {
                return Err(failure);
            }
        }
        return Err(numerical(
            gamma,
            format!("the Riccati solution is inaccurate (relative residual {rel:.1e})"),
        ));
    }
    Ok(CareSolution {
        x,
        residual: rel,
        abscissa,
        min_eigenvalue,
        sign_iterations,
        newton_steps,
    })
}

/// `a > b`, with NaN on either side giving `false` (so `!greater(a, b)` catches NaN).
#[inline]
fn greater<T: PartialOrd>(a: T, b: T) -> bool {
    matches!(a.partial_cmp(&b), Some(core::cmp::Ordering::Greater))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::hinf::verify::{max_symmetric_eigenvalue, quadratic_hji_matrix};
    use nalgebra::{Matrix1, Matrix2, Matrix4, Matrix4x2, Vector2, Vector4};

    fn scalar(a: f64, b: f64, g: f64, c2: f64, f: f64) -> HinfRiccatiProblem<1, 1, 1> {
        HinfRiccatiProblem::new(
            Matrix1::new(a),
            Matrix1::new(b),
            Matrix1::new(g),
            Matrix1::new(c2),
            Matrix1::new(f),
        )
        .unwrap()
    }

    /// The stabilising root of w x² + 2 a x + q = 0, w = g²/γ² − b²: a + w x = −√(a² − wq).
    fn closed_form(a: f64, b: f64, g: f64, q: f64, gamma: f64) -> f64 {
        let w = g * g / (gamma * gamma) - b * b;
        (-a - (a * a - w * q).sqrt()) / w
    }

    #[test]
    fn scalar_solutions_match_the_closed_form_and_zero_the_hji() {
        for (a, b, g, c2, f) in [
            (-1.0, 1.0, 1.0, 1.0, 0.5),
            (2.0, 0.5, 1.5, 0.1, 0.2),
            (0.0, 3.0, 0.2, 4.0, 1.0),
        ] {
            let p = scalar(a, b, g, c2, f);
            // γ* = g/b = 3 for the unstable second case: stay above it.
            for gamma in [10.0, 4.0, f64::INFINITY] {
                let s = p.solve(gamma).unwrap();
                let expect = if gamma.is_infinite() {
                    (a + (a * a + b * b * (c2 + f)).sqrt()) / (b * b)
                } else {
                    closed_form(a, b, g, c2 + f, gamma)
                };
                assert!(
                    (s.x[(0, 0)] - expect).abs() <= 1e-12 * expect.abs(),
                    "{a} {gamma}: {} vs {expect}",
                    s.x[(0, 0)]
                );
                assert!(s.residual <= 1e-9);
                if gamma.is_finite() {
                    // HJI [19] with V = xᵀXx, P = 2X: H ≡ 0.
                    let m = quadratic_hji_matrix(
                        &p.a,
                        &p.b,
                        &p.g1,
                        &(s.x * 2.0),
                        gamma,
                        &Matrix1::new(c2.sqrt()),
                        &p.penalty,
                    )
                    .unwrap();
                    assert!(m[(0, 0)].abs() <= 1e-12 * s.x[(0, 0)].max(1.0), "{m:?}");
                }
                assert_eq!(s.feedback_gain[(0, 0)], -b * s.x[(0, 0)]);
            }
        }
    }

    #[test]
    fn below_the_optimal_level_the_failure_is_the_predicted_one() {
        // Stable a < 0: γ* = g/√(b² + a²/q); below it the Hamiltonian has imaginary
        // eigenvalues ±j√(wq − a²).
        let (a, b, g, q) = (-1.0, 1.0, 2.0, 1.0);
        let p = scalar(a, b, g, q, 0.0);
        let gstar = g / (b * b + a * a / q).sqrt();
        assert!(p.solve(gstar * 1.001).is_ok());
        let gamma = 0.8 * gstar;
        match p.classify(gamma) {
            Err(RiccatiFailure::ImaginaryAxisEigenvalues { im, .. }) => {
                let w = g * g / (gamma * gamma) - b * b;
                assert!((im.abs() - (w * q - a * a).sqrt()).abs() < 1e-8, "{im}");
            }
            other => panic!("{other:?}"),
        }
        let err = p.solve(gamma).unwrap_err().to_string();
        assert!(
            err.contains("hinf.gamma") && err.contains("imaginary axis"),
            "{err}"
        );
        // At γ* the problem is singular: within ~1e-9 of it the sign iteration cannot
        // converge in floating point, so the bracket is as sharp as the conditioning.
        let bracket = p.optimal_gamma(100.0, 1e-9).unwrap();
        assert!(bracket.feasible >= gstar && bracket.infeasible <= gstar * (1.0 + 1e-6));
        assert!((bracket.feasible - gstar) < 1e-6 * gstar, "{bracket:?}");

        // Unstable a > 0: γ* = g/b; X → ∞ as γ ↓ γ*, and X < 0 below it.
        let (a, b, g, q) = (1.0, 1.0, 2.0, 1.0);
        let p = scalar(a, b, g, q, 0.0);
        let gstar = g / b;
        let near = p.solve(gstar * (1.0 + 1e-4)).unwrap();
        assert!(near.x[(0, 0)] > 1e3);
        match p.classify(0.9 * gstar) {
            Err(RiccatiFailure::NotPositiveDefinite { min_eigenvalue, .. }) => {
                let expect = closed_form(a, b, g, q, 0.9 * gstar);
                assert!(expect < 0.0);
                assert!((min_eigenvalue - expect).abs() < 1e-9 * expect.abs());
            }
            other => panic!("{other:?}"),
        }
        let bracket = p.optimal_gamma(100.0, 1e-9).unwrap();
        assert!(bracket.feasible >= gstar, "{bracket:?}");
        assert!((bracket.feasible - gstar) < 1e-6 * gstar, "{bracket:?}");
    }

    #[test]
    fn mimo_solution_has_small_residual_zero_hji_and_closed_loop_gain_below_gamma() {
        // A lightly damped 4-state chain with two inputs and two disturbances.
        let a = Matrix4::new(
            0.0, 1.0, 0.0, 0.0, //
            -2.0, -0.1, 1.0, 0.0, //
            0.0, 0.0, 0.0, 1.0, //
            1.0, 0.0, -3.0, 0.2,
        );
        let b = Matrix4x2::new(0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 2.0);
        let g1 = Matrix4x2::new(1.0, 0.0, 0.0, 0.5, 0.0, 0.0, 0.3, 0.0);
        let c = Matrix4::from_diagonal(&Vector4::new(1.0, 0.5, 1.0, 0.5));
        let f = Matrix4::identity() * 0.01;
        let p = HinfRiccatiProblem::new(a, b, g1, c.transpose() * c, f).unwrap();
        let bracket = p.optimal_gamma(1e3, 1e-6).unwrap();
        for factor in [1.05, 2.0, 10.0] {
            let gamma = factor * bracket.feasible;
            let s = p.solve(gamma).unwrap();
            assert!(s.residual <= 1e-9, "{}", s.residual);
            let m = quadratic_hji_matrix(&a, &b, &g1, &(s.x * 2.0), gamma, &c, &f).unwrap();
            let scale = s.x.norm().max(1.0);
            assert!(max_symmetric_eigenvalue(&m).unwrap().abs() <= 1e-8 * scale);
            // Independent check by the Hamiltonian H∞-norm algorithm of `linear`: the
            // closed loop ẋ = (A + BK)x + g1 w, z = (Cx, Kx, F^½x) has ‖T_zw‖∞ ≤ γ.
            let acl = a + b * s.feedback_gain;
            let mut cz = DMatrix::<f64>::zeros(10, 4);
            cz.view_mut((0, 0), (4, 4)).copy_from(&c);
            cz.view_mut((4, 0), (2, 4)).copy_from(&s.feedback_gain);
            cz.view_mut((6, 0), (4, 4))
                .copy_from(&(Matrix4::identity() * 0.1));
            let norm = crate::hinf::norm::hinf_norm(
                &to_dyn(&acl),
                &to_dyn(&g1),
                &cz,
                &DMatrix::zeros(10, 2),
                1e-9,
            )
            .unwrap();
            assert!(norm.value < gamma, "{} vs {gamma}", norm.value);
        }
        assert!(p.solve(0.95 * bracket.infeasible).is_err());
    }

    #[test]
    fn lyapunov_solver_and_lqr_closed_form() {
        let a = Matrix2::new(-1.0, 2.0, 0.0, -3.0);
        let c = Matrix2::new(1.0, 0.2, 0.2, 2.0);
        let y = solve_lyapunov(&a, &c).unwrap();
        assert!((a.transpose() * y + y * a + c).amax() < 1e-14);
        // Double integrator LQR: X = [[√3, 1], [1, √3]].
        let p = HinfRiccatiProblem::new(
            Matrix2::new(0.0, 1.0, 0.0, 0.0),
            Vector2::new(0.0, 1.0),
            Vector2::new(0.0, 0.0),
            Matrix2::identity(),
            Matrix2::zeros(),
        )
        .unwrap();
        let s = p.solve(f64::INFINITY).unwrap();
        let s3 = 3f64.sqrt();
        assert!((s.x - Matrix2::new(s3, 1.0, 1.0, s3)).amax() < 1e-13);
        // g1 = 0: every γ gives the LQR solution.
        assert!((p.solve(0.01).unwrap().x - s.x).amax() < 1e-12);
    }

    #[test]
    fn invalid_data_is_named() {
        let e = HinfRiccatiProblem::new(
            Matrix1::new(1.0),
            Matrix1::new(1.0),
            Matrix1::new(1.0),
            Matrix1::new(-1.0),
            Matrix1::new(0.0),
        )
        .unwrap_err()
        .to_string();
        assert!(e.contains("riccati.output_weight"), "{e}");
        let p = scalar(1.0, 1.0, 1.0, 1.0, 0.0);
        assert!(p.solve(0.0).unwrap_err().to_string().contains("hinf.gamma"));
        assert!(p.solve(f64::NAN).is_err());
        // Unstabilisable (b = 0, a > 0): no stabilising solution at any γ.
        let p = scalar(1.0, 0.0, 1.0, 1.0, 0.0);
        assert!(p.solve(f64::INFINITY).is_err());
    }
}

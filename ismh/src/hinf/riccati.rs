//! Generic H∞ design from a linearisation (docs/method.md §11): the H∞ algebraic Riccati
//! equation, solved for a quadratic storage function that [`NonlinearHInf`] and
//! [`verify_hji`](crate::hinf::verify::verify_hji) use directly, and certified a
//! posteriori by the H∞ norm of the loop it closes ([`crate::hinf::norm`], §10).
//!
//! ## From the HJI of §3 \[19\] to the Riccati equation
//!
//! For the linear reduced system ẋ = A x + B u0 + g1 w_u, ‖h1‖² = xᵀ CᵀC x,
//! F(x) = xᵀ F x and the quadratic storage V = xᵀ X x = ½ xᵀ P x with **P = 2X**:
//! ∇ₓV = P x, α1 = g1ᵀPx/(2γ²), α2 = −½BᵀPx, and the residual \[19\] is
//!
//! ```text
//! H(x) = xᵀ [ AᵀX + XA + X (g1g1ᵀ/γ² − BBᵀ) X + CᵀC + F ] x          (11.1)
//! ```
//!
//! so H ≡ 0 exactly when X solves the H∞ algebraic Riccati equation (11.2)
//! AᵀX + XA − XGX + Q = 0 with G = BBᵀ − g1g1ᵀ/γ², Q = CᵀC + F, and the feedback is
//! u0 = α2 = −BᵀX x, the worst disturbance α1 = g1ᵀX x/γ² (11.3). This is the CARE
//! (11.10) of [`crate::hinf::care`] with inputs [B g1] and R = diag(I, −γ²I)
//! ([`HinfRiccatiProblem::care`]); it is solved by the same sign-function solver.
//! Designing with the penalty F + δI and certifying with F leaves the strict margin
//! H = −δ‖x‖² on the linearisation, which is what absorbs the nonlinear terms on a
//! neighbourhood of the operating point — [`verify_hji`](crate::hinf::verify::verify_hji)
//! and [`crate::hinf::region`] then tell how large it is. γ = ∞ gives the LQR equation.
//!
//! ## When a level is feasible
//!
//! [`HinfRiccatiProblem::classify`] reports γ feasible only when the design it returns
//! *achieves* it, checked on the loop itself rather than inferred from the equation:
//!
//! 1. the stabilising X of (11.2) exists (no imaginary-axis Hamiltonian eigenvalue, a
//!    graph over x) with relative residual ≤ 10⁻⁶, and X ≻ 0 (λ_min > 10⁻¹³ λ_max);
//! 2. the loop A + BK, K = −BᵀX, is stable **with margin**: every pole λ has
//!    Re λ + e(λ) < 0, e(λ) its eigenvalue error bound
//!    ([`StateSpace::poles_with_error_bounds`]);
//! 3. T_zw of ẋ = (A + BK)x + g1 w, z = (Q^½x, Kx) has ‖T_zw‖∞ ≤ γ **proved** by the
//!    norm's upper bound at relative tolerance [`CERTIFICATE_NORM_TOL`] (the HJI gives
//!    ‖T_zw‖∞ < γ for every γ > γ*; z with Q^½ includes F, which is stronger than §3).
//!
//! Otherwise a [`RiccatiFailure`] says which step failed. Steps 2 and 3 fail only for
//! borderline levels (within the numerics' resolution above γ*, where the equation is
//! ill-conditioned): [`RiccatiFailure::is_borderline`]. Since every accepted level is
//! achieved by its own design, and γ* = inf{γ : some stabilising K achieves ‖T‖∞ < γ},
//! no level below γ* is ever accepted; acceptance is monotone in γ up to the width of the
//! borderline band.
//!
//! ## γ*
//!
//! [`HinfRiccatiProblem::optimal_gamma`] needs no bracket from the caller: the LQR design
//! (γ = ∞) and, when A is Hurwitz, the open loop (K = 0) are stabilising designs, so
//! their certified norms bound γ* from above; from there it doubles until a level is
//! certified, halves until one is refused, and bisects geometrically. Every end it
//! returns was tested; a refused point (borderline or not) is an infeasible end with
//! its reason, never an abort. The result: feasible/infeasible ≤ 1 + rel_tol with the
//! feasible end's design, so γ* ≤ feasible ≤ γ*(1 + rel_tol) unless the infeasible end
//! was a borderline refusal above γ*.
//!
//! For the scalar problem ẋ = a x + b u + g w, q = c² + f (11.9):
//! X = (a + √(a² + (b² − g²/γ²) q))/(b² − g²/γ²); for a < 0, γ* = g/√(b² + a²/q) with
//! imaginary-axis eigenvalues below it; for a > 0, γ* = g/b, X → ∞ as γ ↓ γ* and X < 0
//! below it. The tests check both.
//!
//! # Example
//! ```
//! use ismh::hinf::riccati::HinfRiccatiProblem;
//! use nalgebra::{Matrix2, Vector2};
//!
//! // Double integrator, LQR limit γ = ∞ with CᵀC + F = I: X = [[√3, 1], [1, √3]].
//! let problem = HinfRiccatiProblem::from_fixed(
//!     &Matrix2::new(0.0, 1.0, 0.0, 0.0), &Vector2::new(0.0, 1.0), &Vector2::new(1.0, 0.0),
//!     &Matrix2::identity(), &Matrix2::zeros())?;
//! let lqr = problem.solve(f64::INFINITY)?;
//! let s3 = 3f64.sqrt();
//! assert!((lqr.x_fixed::<2>()? - Matrix2::new(s3, 1.0, 1.0, s3)).amax() < 1e-12);
//! // γ* without a caller's bracket; the feasible end's design achieves its level.
//! let bracket = problem.optimal_gamma(1e-6)?;
//! assert!(bracket.design.achieved.upper_bound <= bracket.feasible);
//! assert!(problem.solve(2.0 * bracket.feasible)?.x[(0, 0)] > s3);
//! assert!(problem.solve(0.9 * bracket.infeasible).is_err());
//! let storage = lqr.storage::<2>()?; // V = ½ xᵀ (2X) x
//! assert_eq!(storage.p, lqr.x_fixed::<2>()? * 2.0);
//! # Ok::<(), ismh::Error>(())
//! ```

use nalgebra::{Complex, DMatrix, SMatrix, SVector};
use serde::{Deserialize, Serialize};
use thiserror::Error;

use crate::condition::NumericalCheck;
use crate::error::{Error, Result};
use crate::hinf::care::{self, Care, CareError};
use crate::hinf::norm::{dense, HinfNorm, StateSpace};
use crate::hinf::storage::{NonlinearHInf, PerformanceOutput, QuadraticStorage};
use crate::model::linearize::Linearization;
use crate::scalar::Scalar;

pub use crate::hinf::care::{solve_lyapunov, MAX_KRONECKER_DIM};

/// Relative tolerance of the a posteriori ‖T_zw‖∞ that certifies a design (module docs).
pub const CERTIFICATE_NORM_TOL: f64 = 1e-10;

/// Most designs one [`HinfRiccatiProblem::optimal_gamma`] solves.
const MAX_GAMMA_SOLVES: usize = 400;

/// ‖h1‖² = xᵀ W x and F(x) = xᵀ F x with symmetric weights: the performance data of a
/// Riccati design, for the HJI residual and [`verify_hji`](crate::hinf::verify::verify_hji).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct QuadraticPerformance<T: Scalar, const N: usize> {
    /// W = CᵀC (h1 = C x).
    pub output_weight: SMatrix<T, N, N>,
    /// F (positive definite for the stability part of §3).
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

/// The H∞ state-feedback design problem of the module docs (docs/method.md §11):
/// ẋ = A x + B u0 + g1 w_u, ‖h1‖² = xᵀ(CᵀC)x, F(x) = xᵀFx, of any size (the sizes are
/// those of the matrices; [`HinfRiccatiProblem::from_fixed`] takes fixed-size ones).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct HinfRiccatiProblem {
    /// A (n × n).
    pub a: DMatrix<f64>,
    /// B (n × m), the control channel.
    pub b: DMatrix<f64>,
    /// g1 (n × p), the unmatched channel on the sliding manifold (§2, \[14\]–\[15\]).
    pub g1: DMatrix<f64>,
    /// CᵀC (n × n): symmetric positive semidefinite.
    pub output_weight: DMatrix<f64>,
    /// F (n × n): symmetric positive semidefinite (definite for a strict storage).
    pub penalty: DMatrix<f64>,
}

/// The certified solution of the H∞ ARE at one γ (module docs).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct HinfRiccatiSolution {
    /// The attenuation level γ (∞ for LQR).
    pub gamma: f64,
    /// X of the ARE (n × n): V = xᵀXx, P = 2X.
    pub x: DMatrix<f64>,
    /// u0 = K x with K = −BᵀX (= α2), m × n.
    pub feedback_gain: DMatrix<f64>,
    /// w* = L x with L = g1ᵀX/γ² (= α1; zero for γ = ∞), p × n.
    pub worst_case_gain: DMatrix<f64>,
    /// ‖AᵀX + XA − XGX + Q‖_F / (‖AᵀX‖_F + ‖XA‖_F + ‖XGX‖_F + ‖Q‖_F).
    pub residual: f64,
    /// The denominator of `residual`: the scale of the terms of (11.2).
    pub residual_scale: f64,
    /// The relative condition estimate κ of X (11.11) (NaN above
    /// [`MAX_KRONECKER_DIM`] states).
    pub condition: f64,
    /// max Re λ(A − GX) (< 0: stabilising for the worst disturbance too).
    pub closed_loop_abscissa: f64,
    /// max over the poles of A + BK of Re λ + (its error bound): < 0, the stability
    /// margin of the certificate.
    pub certified_abscissa: f64,
    /// λ_min(X) (> 0).
    pub min_eigenvalue: f64,
    /// ‖T_zw‖∞ of the loop A + BK, z = (Q^½x, Kx): upper_bound ≤ γ.
    pub achieved: HinfNorm,
    /// Sign-function iterations used.
    pub sign_iterations: usize,
    /// Newton steps used.
    pub newton_steps: usize,
}

impl HinfRiccatiSolution {
    /// The number of states n.
    pub fn states(&self) -> usize {
        self.x.nrows()
    }

    /// X as a fixed-size matrix.
    ///
    /// # Errors
    /// [`Error::DimensionMismatch`] when N is not the number of states.
    pub fn x_fixed<const N: usize>(&self) -> Result<SMatrix<f64, N, N>> {
        if self.states() != N {
            return Err(Error::DimensionMismatch {
                what: "states of the Riccati solution".into(),
                expected: N,
                found: self.states(),
            });
        }
        Ok(SMatrix::from_fn(|i, j| self.x[(i, j)]))
    }

    /// The storage V = xᵀXx as a [`QuadraticStorage`] (which stores V = ½xᵀPx: P = 2X).
    ///
    /// # Errors
    /// As [`HinfRiccatiSolution::x_fixed`].
    pub fn storage<const N: usize>(&self) -> Result<QuadraticStorage<f64, N>> {
        QuadraticStorage::new(self.x_fixed::<N>()? * 2.0)
    }

    /// The nonlinear H∞ feedback u0 = −½Bᵀ∇V of §3 \[20\] with this storage and γ.
    ///
    /// # Errors
    /// As [`HinfRiccatiSolution::x_fixed`]; γ = ∞ (LQR) has no H∞ level:
    /// [`Error::InvalidParameter`].
    pub fn controller<const N: usize>(
        &self,
    ) -> Result<NonlinearHInf<f64, QuadraticStorage<f64, N>>> {
        NonlinearHInf::new(self.storage::<N>()?, self.gamma)
    }

    /// The estimated relative error of X, κ · max(residual, ε) (11.11).
    pub fn relative_error(&self) -> f64 {
        care::relative_error(self.condition, self.residual)
    }

    /// (γ − the certified ‖T_zw‖∞)/γ: how far inside its level the design is (+∞ for
    /// LQR).
    pub fn certified_margin(&self) -> f64 {
        if self.gamma.is_finite() {
            (self.gamma - self.achieved.upper_bound) / self.gamma
        } else {
            f64::INFINITY
        }
    }

    /// The certificate's margins next to what the numerics resolve (docs/method.md §11):
    /// `hinf_level`, (γ − ‖T_zw‖∞)/γ against the relative accuracy of X and of the norm;
    /// with `hji_margin` = δ (a design with penalty F + δI), `hji_margin`, δ against the
    /// absolute accuracy 10·max(residual, ε)·residual_scale of the HJI matrix −δI.
    pub fn numerics(&self, hji_margin: Option<f64>) -> Vec<NumericalCheck> {
        let norm_accuracy = self.achieved.relative_gap() + self.achieved.evaluation_error;
        let mut out = vec![NumericalCheck {
            id: "hinf_level".into(),
            statement: format!(
                "(γ − ‖T_zw‖∞)/γ at γ = {} exceeds the relative accuracy of X and of \
                 ‖T_zw‖∞ (docs/method.md §11)",
                self.gamma
            ),
            margin: self.certified_margin(),
            resolution: self.relative_error().max(norm_accuracy),
            residual: self.residual,
            condition: self.condition,
        }];
        if let Some(delta) = hji_margin {
            out.push(NumericalCheck {
                id: "hji_margin".into(),
                statement: "the designed HJI margin δ (H = −δ‖x‖² on the linearisation) \
                            exceeds the absolute accuracy of the Riccati residual \
                            (docs/method.md §11)"
                    .into(),
                margin: delta,
                resolution: 10.0 * self.residual.max(f64::EPSILON) * self.residual_scale,
                residual: self.residual,
                condition: self.condition,
            });
        }
        out
    }
}

/// Why a level γ is not (certifiably) feasible (module docs), as data.
#[derive(Clone, Debug, PartialEq, Error, Serialize, Deserialize)]
pub enum RiccatiFailure {
    /// γ is not > 0.
    #[error("γ = {gamma} is not a level (it must be > 0, or +∞ for LQR)")]
    InvalidLevel {
        /// The level tried.
        gamma: f64,
    },
    /// The Hamiltonian has eigenvalues on (numerically at) the imaginary axis.
    #[error(
        "the Hamiltonian matrix has eigenvalues on the imaginary axis (closest: {re:.3e} \
         {im:+.3e}j), so no stabilising Riccati solution exists"
    )]
    ImaginaryAxisEigenvalues {
        /// The level tried.
        gamma: f64,
        /// Real part of the Hamiltonian eigenvalue closest to the axis.
        re: f64,
        /// Its imaginary part.
        im: f64,
    },
    /// The stable subspace is not a graph over x: X is unbounded.
    #[error(
        "the stable invariant subspace of the Hamiltonian is not a graph over x (reciprocal \
         condition {rcond:.1e}): the Riccati solution has escaped to infinity (γ at or \
         below γ*, or (A, B) not stabilisable)"
    )]
    Unbounded {
        /// The level tried.
        gamma: f64,
        /// Reciprocal condition estimate of [Z12; Z22 + I] (≈ 0).
        rcond: f64,
    },
    /// The stabilising X exists but is not positive definite.
    #[error(
        "the stabilising Riccati solution is not positive definite (smallest eigenvalue \
         {min_eigenvalue:.3e}), so xᵀXx is no storage function"
    )]
    NotPositiveDefinite {
        /// The level tried.
        gamma: f64,
        /// λ_min(X) ≤ 0.
        min_eigenvalue: f64,
    },
    /// The computed X does not satisfy (11.2) to 10⁻⁶ (borderline).
    #[error(
        "the Riccati solution is inaccurate (relative residual {residual:.1e}): the equation \
         is too ill-conditioned at this level, just above or below γ*"
    )]
    Inaccurate {
        /// The level tried.
        gamma: f64,
        /// The relative residual.
        residual: f64,
    },
    /// A pole of A + BK is not certifiably in the open left half-plane (borderline).
    #[error(
        "the closed loop A + BK has the pole {re:.3e} {im:+.3e}j, within its error bound \
         {bound:.1e} of the imaginary axis: stability is not certified"
    )]
    NotStable {
        /// The level tried.
        gamma: f64,
        /// Real part of the pole.
        re: f64,
        /// Its imaginary part.
        im: f64,
        /// Its eigenvalue error bound.
        bound: f64,
    },
    /// The design's ‖T_zw‖∞ is not proved ≤ γ (borderline).
    #[error(
        "the design's closed loop has ‖T_zw‖∞ ≤ {achieved} (certified upper bound), not ≤ γ: \
         the level is not achieved by its own design"
    )]
    NotAchieved {
        /// The level tried.
        gamma: f64,
        /// The certified upper bound of ‖T_zw‖∞.
        achieved: f64,
    },
    /// A computation failed on the data, not because of γ (non-finite or extreme data).
    #[error("{what}")]
    Numerical {
        /// The level tried.
        gamma: f64,
        /// What failed.
        what: String,
    },
}

impl RiccatiFailure {
    /// `true` for the failures that mean γ is not achievable here (all but
    /// [`RiccatiFailure::Numerical`] and [`RiccatiFailure::InvalidLevel`]).
    pub fn means_gamma_too_small(&self) -> bool {
        !matches!(
            self,
            RiccatiFailure::Numerical { .. } | RiccatiFailure::InvalidLevel { .. }
        )
    }

    /// `true` when the refusal comes from the resolution of the numerics (inaccurate X,
    /// stability or ‖T_zw‖∞ not certified) rather than from the structure of the
    /// problem: the level is within the borderline band around γ*.
    pub fn is_borderline(&self) -> bool {
        matches!(
            self,
            RiccatiFailure::Inaccurate { .. }
                | RiccatiFailure::NotStable { .. }
                | RiccatiFailure::NotAchieved { .. }
        )
    }

    /// The level that was tried.
    pub fn gamma(&self) -> f64 {
        match self {
            RiccatiFailure::InvalidLevel { gamma }
            | RiccatiFailure::ImaginaryAxisEigenvalues { gamma, .. }
            | RiccatiFailure::Unbounded { gamma, .. }
            | RiccatiFailure::NotPositiveDefinite { gamma, .. }
            | RiccatiFailure::Inaccurate { gamma, .. }
            | RiccatiFailure::NotStable { gamma, .. }
            | RiccatiFailure::NotAchieved { gamma, .. }
            | RiccatiFailure::Numerical { gamma, .. } => *gamma,
        }
    }

    fn from_care(gamma: f64, e: CareError) -> Self {
        match e {
            CareError::ImaginaryAxisEigenvalues { re, im } => {
                RiccatiFailure::ImaginaryAxisEigenvalues { gamma, re, im }
            }
            CareError::Unbounded { rcond } => RiccatiFailure::Unbounded { gamma, rcond },
            CareError::Inaccurate { residual } => RiccatiFailure::Inaccurate { gamma, residual },
            other => RiccatiFailure::Numerical {
                gamma,
                what: other.to_string(),
            },
        }
    }
}

impl From<RiccatiFailure> for Error {
    fn from(failure: RiccatiFailure) -> Self {
        let gamma = failure.gamma();
        match failure {
            RiccatiFailure::InvalidLevel { .. } => {
                Error::invalid("hinf.gamma", gamma, "> 0 (or +∞ for LQR)")
            }
            RiccatiFailure::Numerical { .. } => Error::Riccati(failure),
            f => Error::invalid(
                "hinf.gamma",
                gamma,
                format!(
                    "above the achievable attenuation level γ*: {f}; raise γ \
                     (HinfRiccatiProblem::optimal_gamma finds γ*)"
                ),
            ),
        }
    }
}

/// γ* bracketed by tested levels (module docs): infeasible < γ* ≤ feasible, the
/// feasible end with its certified design.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct GammaBracket {
    /// The largest level refused; 0 when every level tried down to 10⁻¹² × the first
    /// certified one was feasible (γ* is then below `feasible`, treated as 0).
    pub infeasible: f64,
    /// Why `infeasible` was refused (`None` for 0).
    pub infeasible_reason: Option<RiccatiFailure>,
    /// The smallest level certified.
    pub feasible: f64,
    /// The certified design at `feasible`.
    pub design: HinfRiccatiSolution,
    /// The level the search started from: the smallest certified ‖T_zw‖∞ of the LQR
    /// design and (A Hurwitz) of the open loop — an upper bound of γ*.
    pub start: f64,
    /// Designs solved.
    pub solves: usize,
}

fn require_weight(name: &str, m: &DMatrix<f64>) -> Result<()> {
    care::check_symmetric(name, m).map_err(|e| match e {
        CareError::NotSymmetric { row, col, .. } => Error::invalid(
            format!("{name}[{row}][{col}]"),
            m[(row, col)],
            format!("equal to {name}[{col}][{row}] (the weight must be symmetric)"),
        ),
        other => Error::Care(other),
    })?;
    if m.nrows() > 0 {
        let eig = nalgebra::SymmetricEigen::try_new(m.clone(), f64::EPSILON, 10_000)
            .ok_or_else(|| Error::invalid(name, f64::NAN, "a matrix with finite eigenvalues"))?;
        let lmin = eig.eigenvalues.min();
        if lmin < -1e-12 * m.amax().max(1e-300) {
            return Err(Error::invalid(
                name,
                lmin,
                "positive semidefinite (its smallest eigenvalue is the value shown)",
            ));
        }
    }
    Ok(())
}

/// The symmetric square root of a symmetric positive semidefinite matrix (negative
/// rounding-level eigenvalues clipped to 0).
fn symmetric_sqrt(m: &DMatrix<f64>) -> Option<DMatrix<f64>> {
    if m.is_empty() {
        return Some(m.clone());
    }
    let eig = nalgebra::SymmetricEigen::try_new(m.clone(), f64::EPSILON, 10_000)?;
    let d = DMatrix::from_diagonal(&eig.eigenvalues.map(|l| l.max(0.0).sqrt()));
    Some(&eig.eigenvectors * d * eig.eigenvectors.transpose())
}

impl HinfRiccatiProblem {
    /// A problem with checked data.
    ///
    /// # Errors
    /// [`Error::DimensionMismatch`] naming the matrix; [`Error::InvalidParameter`] for a
    /// non-finite entry (`riccati.A` …), or a weight that is not symmetric positive
    /// semidefinite (`riccati.output_weight`, `riccati.penalty`).
    pub fn new(
        a: DMatrix<f64>,
        b: DMatrix<f64>,
        g1: DMatrix<f64>,
        output_weight: DMatrix<f64>,
        penalty: DMatrix<f64>,
    ) -> Result<Self> {
        let n = a.nrows();
        for (what, expected, found) in [
            ("columns of riccati.A", n, a.ncols()),
            ("rows of riccati.B", n, b.nrows()),
            ("rows of riccati.g1", n, g1.nrows()),
            ("rows of riccati.output_weight", n, output_weight.nrows()),
            ("columns of riccati.output_weight", n, output_weight.ncols()),
            ("rows of riccati.penalty", n, penalty.nrows()),
            ("columns of riccati.penalty", n, penalty.ncols()),
        ] {
            if expected != found {
                return Err(Error::DimensionMismatch {
                    what: what.into(),
                    expected,
                    found,
                });
            }
        }
        for (name, m) in [
            ("riccati.A", &a),
            ("riccati.B", &b),
            ("riccati.g1", &g1),
            ("riccati.output_weight", &output_weight),
            ("riccati.penalty", &penalty),
        ] {
            if let Some(v) = m.iter().find(|v| !v.is_finite()) {
                return Err(Error::invalid(name, *v, "finite"));
            }
        }
        require_weight("riccati.output_weight", &output_weight)?;
        require_weight("riccati.penalty", &penalty)?;
        Ok(HinfRiccatiProblem {
            a,
            b,
            g1,
            output_weight,
            penalty,
        })
    }

    /// [`HinfRiccatiProblem::new`] from fixed-size matrices.
    ///
    /// # Errors
    /// As [`HinfRiccatiProblem::new`].
    pub fn from_fixed<const N: usize, const M: usize, const P: usize>(
        a: &SMatrix<f64, N, N>,
        b: &SMatrix<f64, N, M>,
        g1: &SMatrix<f64, N, P>,
        output_weight: &SMatrix<f64, N, N>,
        penalty: &SMatrix<f64, N, N>,
    ) -> Result<Self> {
        Self::new(
            dense(a),
            dense(b),
            dense(g1),
            dense(output_weight),
            dense(penalty),
        )
    }

    /// The problem for a linearisation (A, B from it) with the projected unmatched
    /// channel g1 (e.g. from
    /// [`IntegralSlidingSurface::reduced_disturbance_matrix`](crate::IntegralSlidingSurface::reduced_disturbance_matrix)
    /// at the operating point).
    ///
    /// # Errors
    /// As [`HinfRiccatiProblem::new`].
    pub fn from_linearization<const N: usize, const M: usize, const P: usize>(
        lin: &Linearization<f64, N, M, P>,
        g1: &SMatrix<f64, N, P>,
        output_weight: &SMatrix<f64, N, N>,
        penalty: &SMatrix<f64, N, N>,
    ) -> Result<Self> {
        Self::from_fixed(&lin.a, &lin.b, g1, output_weight, penalty)
    }

    /// G = BBᵀ − g1g1ᵀ/γ² (γ = ∞: BBᵀ).
    pub fn quadratic_term(&self, gamma: f64) -> DMatrix<f64> {
        let bb = &self.b * self.b.transpose();
        if gamma.is_infinite() {
            bb
        } else {
            bb - &self.g1 * self.g1.transpose() / (gamma * gamma)
        }
    }

    /// Q = CᵀC + F.
    pub fn state_weight(&self) -> DMatrix<f64> {
        &self.output_weight + &self.penalty
    }

    /// The Hamiltonian matrix [A, −G; −Q, −Aᵀ] (2n × 2n), (11.4).
    pub fn hamiltonian(&self, gamma: f64) -> DMatrix<f64> {
        care::hamiltonian(&self.a, &self.quadratic_term(gamma), &self.state_weight())
    }

    /// The ARE residual AᵀX + XA − XGX + Q for a candidate X.
    pub fn residual_matrix(&self, x: &DMatrix<f64>, gamma: f64) -> DMatrix<f64> {
        self.a.transpose() * x + x * &self.a - x * self.quadratic_term(gamma) * x
            + self.state_weight()
    }

    /// The H∞ ARE as the CARE (11.10): inputs [B g1], R = diag(I, −γ²I), S = 0, Q = CᵀC
    /// + F (γ = ∞: inputs B, R = I).
    ///
    /// # Errors
    /// [`Error::InvalidParameter`] for γ not > 0.
    pub fn care(&self, gamma: f64) -> Result<Care> {
        if gamma.is_nan() || gamma <= 0.0 {
            return Err(Error::invalid("hinf.gamma", gamma, "> 0 (or +∞ for LQR)"));
        }
        let (n, m) = (self.a.nrows(), self.b.ncols());
        let (b, r) = if gamma.is_infinite() {
            (self.b.clone(), DMatrix::identity(m, m))
        } else {
            let p = self.g1.ncols();
            let mut b = DMatrix::zeros(n, m + p);
            b.view_mut((0, 0), (n, m)).copy_from(&self.b);
            b.view_mut((0, m), (n, p)).copy_from(&self.g1);
            let mut r = DMatrix::identity(m + p, m + p);
            for i in m..m + p {
                r[(i, i)] = -gamma * gamma;
            }
            (b, r)
        };
        Ok(Care::new(self.a.clone(), b, self.state_weight(), r)?)
    }

    /// The loop a feedback u0 = K x closes: ẋ = (A + BK)x + g1 w, z = (Q^½x, Kx), whose
    /// ‖T_zw‖∞ < γ a design at level γ must achieve (module docs).
    ///
    /// # Errors
    /// [`Error::DimensionMismatch`] for a K that is not m × n.
    pub fn closed_loop(&self, k: &DMatrix<f64>) -> Result<StateSpace> {
        let (n, m) = (self.a.nrows(), self.b.ncols());
        if k.shape() != (m, n) {
            return Err(Error::DimensionMismatch {
                what: "entries of the feedback gain K (m × n)".into(),
                expected: m * n,
                found: k.len(),
            });
        }
        let root = symmetric_sqrt(&self.state_weight())
            .ok_or_else(|| Error::invalid("riccati.penalty", f64::NAN, "finite"))?;
        let mut cz = DMatrix::zeros(n + m, n);
        cz.view_mut((0, 0), (n, n)).copy_from(&root);
        cz.view_mut((n, 0), (m, n)).copy_from(k);
        let d = DMatrix::zeros(n + m, self.g1.ncols());
        StateSpace::new(&self.a + &self.b * k, self.g1.clone(), cz, d)
    }

    /// Solves the H∞ ARE at level γ and certifies the design (module docs).
    ///
    /// # Errors
    /// γ not > 0 or a level that is not (certifiably) achieved: [`Error::InvalidParameter`]
    /// on `hinf.gamma` saying which check failed; a failure on the data:
    /// [`Error::Riccati`].
    pub fn solve(&self, gamma: f64) -> Result<HinfRiccatiSolution> {
        self.classify(gamma).map_err(Error::from)
    }

    /// As [`HinfRiccatiProblem::solve`], with the failure as data.
    ///
    /// # Errors
    /// The [`RiccatiFailure`].
    pub fn classify(
        &self,
        gamma: f64,
    ) -> core::result::Result<HinfRiccatiSolution, RiccatiFailure> {
        if gamma.is_nan() || gamma <= 0.0 {
            return Err(RiccatiFailure::InvalidLevel { gamma });
        }
        let numerical = |what: String| RiccatiFailure::Numerical { gamma, what };
        let g = self.quadratic_term(gamma);
        let std = care::solve_standard(&self.a, &g, &self.state_weight())
            .map_err(|e| RiccatiFailure::from_care(gamma, e))?;
        let x = std.x;
        let eig = nalgebra::SymmetricEigen::try_new(x.clone(), f64::EPSILON, 10_000)
            .ok_or_else(|| numerical("eigenvalues of X did not converge".into()))?;
        let min_eigenvalue = eig
            .eigenvalues
            .iter()
            .copied()
            .fold(f64::INFINITY, f64::min);
        let max_eigenvalue = eig.eigenvalues.iter().copied().fold(0.0, f64::max);
        if min_eigenvalue.is_nan()
            || min_eigenvalue <= 1e-13 * max_eigenvalue.max(f64::MIN_POSITIVE)
        {
            return Err(RiccatiFailure::NotPositiveDefinite {
                gamma,
                min_eigenvalue,
            });
        }
        let feedback_gain = -(self.b.transpose() * &x);
        let worst_case_gain = if gamma.is_infinite() {
            DMatrix::zeros(self.g1.ncols(), x.nrows())
        } else {
            self.g1.transpose() * &x / (gamma * gamma)
        };
        let (certified_abscissa, achieved) = self.certify_loop(gamma, &feedback_gain)?;
        Ok(HinfRiccatiSolution {
            gamma,
            x,
            feedback_gain,
            worst_case_gain,
            residual: std.residual,
            residual_scale: std.residual_scale,
            condition: std.condition,
            closed_loop_abscissa: std.abscissa,
            certified_abscissa,
            min_eigenvalue,
            achieved,
            sign_iterations: std.sign_iterations,
            newton_steps: std.newton_steps,
        })
    }

    /// Steps 2 and 3 of the module docs for the feedback K: the certified abscissa of
    /// A + BK and ‖T_zw‖∞ (≤ γ).
    fn certify_loop(
        &self,
        gamma: f64,
        k: &DMatrix<f64>,
    ) -> core::result::Result<(f64, HinfNorm), RiccatiFailure> {
        let numerical = |e: Error| RiccatiFailure::Numerical {
            gamma,
            what: e.to_string(),
        };
        let sys = self.closed_loop(k).map_err(numerical)?;
        let (abscissa, worst) = certified_abscissa(&sys).map_err(numerical)?;
        if abscissa.is_nan() || abscissa >= 0.0 {
            let (p, bound) = worst;
            return Err(RiccatiFailure::NotStable {
                gamma,
                re: p.re,
                im: p.im,
                bound,
            });
        }
        let mut achieved = sys.hinf_norm(CERTIFICATE_NORM_TOL).map_err(numerical)?;
        if gamma.is_finite() && achieved.upper_bound > gamma && achieved.value < gamma {
            // Borderline: the central design's margin vanishes like (γ − γ*)² near γ*;
            // resolve the norm as far as floating point allows before refusing.
            achieved = sys.hinf_norm(1e-14).map_err(numerical)?;
        }
        if gamma.is_finite() && (achieved.upper_bound.is_nan() || achieved.upper_bound > gamma) {
            return Err(RiccatiFailure::NotAchieved {
                gamma,
                achieved: achieved.upper_bound,
            });
        }
        Ok((abscissa, achieved))
    }

    /// The smallest certified ‖T_zw‖∞ among the LQR design and (A certifiably Hurwitz)
    /// the open loop: an upper bound of γ*.
    ///
    /// # Errors
    /// [`Error::Riccati`] with the LQR failure when neither loop is certifiably stable
    /// ((A, B) not stabilisable, or an unobservable mode of (Q, A) on the axis).
    pub fn achievable_level(&self) -> Result<f64> {
        let lqr = self.classify(f64::INFINITY);
        let zero = DMatrix::zeros(self.b.ncols(), self.a.nrows());
        let open = self
            .certify_loop(f64::INFINITY, &zero)
            .map(|(_, n)| n.upper_bound);
        match (lqr, open) {
            (Ok(l), Ok(o)) => Ok(l.achieved.upper_bound.min(o)),
            (Ok(l), Err(_)) => Ok(l.achieved.upper_bound),
            (Err(_), Ok(o)) => Ok(o),
            (Err(f), Err(_)) => Err(Error::Riccati(f)),
        }
    }

    /// Brackets the optimal level γ* (module docs): from [`achievable_level`]
    /// (doubling until a level is certified), halving until one is refused, then
    /// geometric bisection to feasible/infeasible ≤ 1 + `rel_tol`.
    ///
    /// [`achievable_level`]: HinfRiccatiProblem::achievable_level
    ///
    /// # Errors
    /// [`Error::InvalidParameter`] for `rel_tol` not in (0, 1); the errors of
    /// [`HinfRiccatiProblem::achievable_level`]; [`Error::Riccati`] when no level up to
    /// 2⁶⁰ × the start is certified.
    pub fn optimal_gamma(&self, rel_tol: f64) -> Result<GammaBracket> {
        if rel_tol.is_nan() || rel_tol <= 0.0 || rel_tol >= 1.0 {
            return Err(Error::invalid("riccati.rel_tol", rel_tol, "in (0, 1)"));
        }
        let start = self.achievable_level()?;
        let solves = core::cell::Cell::new(0);
        let try_level = |gamma: f64| {
            solves.set(solves.get() + 1);
            self.classify(gamma)
        };
        // The feasible end: just above the start (feasible in exact arithmetic), doubling
        // past borderline refusals.
        let mut hi = if start > 0.0 { start * 1.01 } else { 1.0 };
        let mut design = loop {
            match try_level(hi) {
                Ok(d) => break d,
                Err(f) if hi > start.max(1.0) * 2f64.powi(60) => return Err(Error::Riccati(f)),
                Err(_) => hi *= 2.0,
            }
        };
        // The infeasible end: halving from the feasible one.
        let floor = 1e-12 * hi;
        let (mut lo, mut reason) = (0.0, None);
        while hi / 2.0 >= floor {
            match try_level(hi / 2.0) {
                Ok(d) => (hi, design) = (hi / 2.0, d),
                Err(f) => {
                    (lo, reason) = (hi / 2.0, Some(f));
                    break;
                }
            }
        }
        // Geometric bisection between two tested ends.
        while lo > 0.0 && hi / lo - 1.0 > rel_tol && solves.get() < MAX_GAMMA_SOLVES {
            let mid = (lo * hi).sqrt();
            match try_level(mid) {
                Ok(d) => (hi, design) = (mid, d),
                Err(f) => (lo, reason) = (mid, Some(f)),
            }
        }
        Ok(GammaBracket {
            infeasible: lo,
            infeasible_reason: reason,
            feasible: hi,
            design,
            start,
            solves: solves.get(),
        })
    }
}

/// max over the poles of Re λ + (its error bound), and the pole attaining it.
fn certified_abscissa(sys: &StateSpace) -> Result<(f64, (Complex<f64>, f64))> {
    let mut worst = (f64::NEG_INFINITY, (Complex::new(0.0, 0.0), 0.0));
    for (p, bound) in sys.poles_with_error_bounds()? {
        let v = p.re + bound;
        if v.is_nan() || v > worst.0 {
            worst = (v, (p, bound));
        }
    }
    Ok(worst)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::hinf::verify::{max_symmetric_eigenvalue, quadratic_hji_matrix};
    use nalgebra::{Matrix1, Matrix2, Matrix4, Matrix4x2, Vector2, Vector4};

    fn scalar(a: f64, b: f64, g: f64, c2: f64, f: f64) -> HinfRiccatiProblem {
        HinfRiccatiProblem::from_fixed(
            &Matrix1::new(a),
            &Matrix1::new(b),
            &Matrix1::new(g),
            &Matrix1::new(c2),
            &Matrix1::new(f),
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
                        &Matrix1::new(a),
                        &Matrix1::new(b),
                        &Matrix1::new(g),
                        &(s.x_fixed::<1>().unwrap() * 2.0),
                        gamma,
                        &Matrix1::new(c2.sqrt()),
                        &Matrix1::new(f),
                    )
                    .unwrap();
                    assert!(m[(0, 0)].abs() <= 1e-12 * s.x[(0, 0)].max(1.0), "{m:?}");
                    assert!(s.achieved.upper_bound <= gamma);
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
        let bracket = p.optimal_gamma(1e-9).unwrap();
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
        let bracket = p.optimal_gamma(1e-9).unwrap();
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
        let p = HinfRiccatiProblem::from_fixed(&a, &b, &g1, &(c.transpose() * c), &f).unwrap();
        let bracket = p.optimal_gamma(1e-6).unwrap();
        for factor in [1.05, 2.0, 10.0] {
            let gamma = factor * bracket.feasible;
            let s = p.solve(gamma).unwrap();
            assert!(s.residual <= 1e-9, "{}", s.residual);
            let x = s.x_fixed::<4>().unwrap();
            let m = quadratic_hji_matrix(&a, &b, &g1, &(x * 2.0), gamma, &c, &f).unwrap();
            let scale = x.norm().max(1.0);
            assert!(max_symmetric_eigenvalue(&m).unwrap().abs() <= 1e-8 * scale);
            // Independent check by a dense frequency sweep of the closed loop
            // ẋ = (A + BK)x + g1 w, z = (Cx, Kx, F^½x): below γ everywhere.
            let k = SMatrix::<f64, 2, 4>::from_fn(|i, j| s.feedback_gain[(i, j)]);
            let acl = dense(&(a + b * k));
            let mut cz = DMatrix::<f64>::zeros(10, 4);
            cz.view_mut((0, 0), (4, 4)).copy_from(&c);
            cz.view_mut((4, 0), (2, 4)).copy_from(&k);
            cz.view_mut((6, 0), (4, 4))
                .copy_from(&(Matrix4::identity() * 0.1));
            let omegas: Vec<f64> = (0..4000).map(|i| 1e-3 * 1.004f64.powi(i)).collect();
            let sweep = crate::hinf::norm::frequency_sweep(
                &acl,
                &dense(&g1),
                &cz,
                &DMatrix::zeros(10, 2),
                &omegas,
            )
            .unwrap();
            let peak = sweep.iter().map(|(_, g)| *g).fold(0.0, f64::max);
            assert!(peak <= s.achieved.upper_bound && s.achieved.upper_bound <= gamma);
        }
        assert!(p.solve(0.95 * bracket.infeasible).is_err());
    }

    #[test]
    fn lqr_closed_form_and_gamma_independence_without_disturbance() {
        // Double integrator LQR: X = [[√3, 1], [1, √3]].
        let p = HinfRiccatiProblem::from_fixed(
            &Matrix2::new(0.0, 1.0, 0.0, 0.0),
            &Vector2::new(0.0, 1.0),
            &Vector2::new(0.0, 0.0),
            &Matrix2::identity(),
            &Matrix2::zeros(),
        )
        .unwrap();
        let s = p.solve(f64::INFINITY).unwrap();
        let s3 = 3f64.sqrt();
        assert!((s.x_fixed::<2>().unwrap() - Matrix2::new(s3, 1.0, 1.0, s3)).amax() < 1e-13);
        // g1 = 0: every γ gives the LQR solution (and T_zw ≡ 0).
        assert!((p.solve(0.01).unwrap().x - &s.x).amax() < 1e-12);
        // The H∞ ARE is the CARE with inputs [B g1] and R = diag(I, −γ²I).
        let care = p.care(0.5).unwrap().solve().unwrap();
        assert!((care.x - &s.x).amax() < 1e-12);
    }

    #[test]
    fn invalid_data_is_named() {
        let e = HinfRiccatiProblem::from_fixed(
            &Matrix1::new(1.0),
            &Matrix1::new(1.0),
            &Matrix1::new(1.0),
            &Matrix1::new(-1.0),
            &Matrix1::new(0.0),
        )
        .unwrap_err()
        .to_string();
        assert!(e.contains("riccati.output_weight"), "{e}");
        let p = scalar(1.0, 1.0, 1.0, 1.0, 0.0);
        assert!(p.solve(0.0).unwrap_err().to_string().contains("hinf.gamma"));
        assert!(p.solve(f64::NAN).is_err());
        assert!(p.solve(2.0).unwrap().x_fixed::<2>().is_err());
        // Unstabilisable (b = 0, a > 0): no stabilising solution at any γ, and no γ*.
        let p = scalar(1.0, 0.0, 1.0, 1.0, 0.0);
        assert!(p.solve(f64::INFINITY).is_err());
        assert!(matches!(p.optimal_gamma(1e-3), Err(Error::Riccati(_))));
    }
}

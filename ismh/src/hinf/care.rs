//! The continuous-time algebraic Riccati equation (docs/method.md §11) with a cross term
//! and a general (symmetric, nonsingular, possibly indefinite) weight R:
//!
//! ```text
//! AᵀX + XA − (XB + S) R⁻¹ (BᵀX + Sᵀ) + Q = 0,     K = R⁻¹(BᵀX + Sᵀ),  A − BK Hurwitz   (11.10)
//! ```
//!
//! [`Care::solve`] returns the stabilising solution with its accuracy: the relative
//! residual, an estimate of the relative condition number and their product, the
//! estimated relative error of X ([`CareSolution::relative_error`]). With R ≻ 0 this is
//! the LQR equation (u = −Kx minimises ∫ xᵀQx + 2xᵀSu + uᵀRu); the H∞ design of
//! [`crate::hinf::riccati`] is the case B → [B g1], R = diag(I, −γ²I), S = 0.
//!
//! ## Method
//!
//! With Ã = A − BR⁻¹Sᵀ, G = BR⁻¹Bᵀ and Q̃ = Q − SR⁻¹Sᵀ the equation is
//! ÃᵀX + XÃ − XGX + Q̃ = 0 and the stabilising X spans the stable invariant subspace of
//! the Hamiltonian [Ã, −G; −Q̃, −Ãᵀ] (11.4). It is found by the matrix sign function with
//! Byers' determinant scaling (11.5), which converges globally and quadratically when the
//! Hamiltonian has no imaginary-axis eigenvalue, X from the overdetermined system (11.6)
//! by QR, then Newton steps (11.7) on the equation, each a Lyapunov equation solved by
//! Kronecker products (n ≤ [`MAX_KRONECKER_DIM`]).
//!
//! ## Accuracy
//!
//! With A_c = Ã − GX and the Lyapunov operator Ω(Z) = A_cᵀZ + ZA_c, a perturbation of the
//! data moves X by Ω⁻¹ of the perturbed residual to first order, so (Byers; Kenney–Hewer)
//!
//! ```text
//! κ = ‖Ω⁻¹‖ (‖Q̃‖ + 2‖Ã‖‖X‖ + ‖G‖‖X‖²) / ‖X‖,     ‖ΔX‖/‖X‖ ≲ κ · max(residual, ε)      (11.11)
//! ```
//!
//! (Frobenius norms; ‖Ω⁻¹‖ by Hager's 1-norm estimator on the Kronecker matrix, so κ is
//! an estimate within a factor n). A large κ is a property of the data — no solver does
//! better — and is reported, not hidden.
//!
//! # Example
//! ```
//! use ismh::hinf::care::Care;
//! use nalgebra::DMatrix;
//!
//! // Double integrator, Q = I, R = 1: X = [[√3, 1], [1, √3]], K = [1, √3].
//! let a = DMatrix::from_row_slice(2, 2, &[0.0, 1.0, 0.0, 0.0]);
//! let b = DMatrix::from_row_slice(2, 1, &[0.0, 1.0]);
//! let care = Care::new(a, b, DMatrix::identity(2, 2), DMatrix::identity(1, 1))?;
//! let sol = care.solve()?;
//! let s3 = 3f64.sqrt();
//! assert!((sol.x[(0, 0)] - s3).abs() < 1e-12 && (sol.gain[(0, 1)] - s3).abs() < 1e-12);
//! assert!(sol.residual < 1e-14 && sol.relative_error() < 1e-12);
//! # Ok::<(), ismh::hinf::care::CareError>(())
//! ```

use nalgebra::{Complex, DMatrix, DVector, SMatrix};
use serde::{Deserialize, Serialize};
use thiserror::Error;

use crate::hinf::eigen;
use crate::hinf::norm::dense;

/// Largest state dimension for the Kronecker-product Lyapunov solves (Newton steps, the
/// condition estimate and the periodic design of §14): n² unknowns.
pub const MAX_KRONECKER_DIM: usize = 30;

const MAX_SIGN_ITERATIONS: usize = 100;

/// Relative residual above which a solution is refused as inaccurate.
pub const MAX_RELATIVE_RESIDUAL: f64 = 1e-6;

/// Why a CARE has no (computable) stabilising solution.
#[derive(Clone, Debug, PartialEq, Error, Serialize, Deserialize)]
pub enum CareError {
    /// A matrix has the wrong size.
    #[error("CARE: {what} must have {expected} {dimension}, found {found}")]
    Dimension {
        /// Which matrix (`A`, `B`, `Q`, `R`, `S`).
        what: String,
        /// `rows` or `columns`.
        dimension: String,
        /// The size required.
        expected: usize,
        /// The size given.
        found: usize,
    },
    /// An entry is NaN or infinite.
    #[error("CARE: {what}[{row}][{col}] = {value} is not finite")]
    NonFinite {
        /// Which matrix.
        what: String,
        /// Row.
        row: usize,
        /// Column.
        col: usize,
        /// The entry.
        value: f64,
    },
    /// Q or R is not symmetric.
    #[error("CARE: {what}[{row}][{col}] differs from {what}[{col}][{row}]; the weight must be symmetric")]
    NotSymmetric {
        /// Which matrix.
        what: String,
        /// Row.
        row: usize,
        /// Column.
        col: usize,
    },
    /// R is singular.
    #[error(
        "CARE: R is singular (reciprocal condition {rcond:.1e}); the input weight must be \
         invertible"
    )]
    SingularR {
        /// σ_min(R)/σ_max(R).
        rcond: f64,
    },
    /// The Hamiltonian has eigenvalues on (numerically at) the imaginary axis.
    #[error(
        "the Hamiltonian matrix has eigenvalues on the imaginary axis (closest: {re:.3e} \
         {im:+.3e}j), so no stabilising Riccati solution exists"
    )]
    ImaginaryAxisEigenvalues {
        /// Real part of the Hamiltonian eigenvalue closest to the axis.
        re: f64,
        /// Its imaginary part.
        im: f64,
    },
    /// The stable invariant subspace is not a graph over x.
    #[error(
        "the stable invariant subspace of the Hamiltonian is not a graph over x (reciprocal \
         condition {rcond:.1e}): the Riccati solution has escaped to infinity"
    )]
    Unbounded {
        /// Reciprocal condition estimate of [Z12; Z22 + I] (≈ 0).
        rcond: f64,
    },
    /// The computed solution does not satisfy the equation.
    #[error(
        "the Riccati solution is inaccurate (relative residual {residual:.1e} > \
         {MAX_RELATIVE_RESIDUAL:.0e}): the equation is too ill-conditioned here"
    )]
    Inaccurate {
        /// The relative residual reached.
        residual: f64,
    },
    /// An eigenvalue computation failed.
    #[error("eigenvalues of {what} did not converge (non-finite or extreme data)")]
    Eigen {
        /// Which matrix.
        what: String,
    },
}

impl From<eigen::EigenError> for CareError {
    fn from(e: eigen::EigenError) -> Self {
        CareError::Eigen { what: e.what }
    }
}

/// The CARE (11.10): AᵀX + XA − (XB + S) R⁻¹ (BᵀX + Sᵀ) + Q = 0.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Care {
    /// A (n × n).
    pub a: DMatrix<f64>,
    /// B (n × m).
    pub b: DMatrix<f64>,
    /// Q (n × n, symmetric).
    pub q: DMatrix<f64>,
    /// R (m × m, symmetric and nonsingular; indefinite allowed).
    pub r: DMatrix<f64>,
    /// S (n × m), the cross term (zero without one).
    pub s: DMatrix<f64>,
}

/// The stabilising solution of a [`Care`] and its accuracy (module docs).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct CareSolution {
    /// X (symmetric).
    pub x: DMatrix<f64>,
    /// K = R⁻¹(BᵀX + Sᵀ): A − BK is Hurwitz (u = −Kx for R ≻ 0).
    pub gain: DMatrix<f64>,
    /// ‖AᵀX + XA − (XB + S)K + Q‖_F divided by the sum of the Frobenius norms of the
    /// four terms.
    pub residual: f64,
    /// That sum (the scale the relative residual refers to).
    pub residual_scale: f64,
    /// The relative condition estimate κ of (11.11) (NaN above [`MAX_KRONECKER_DIM`]
    /// states).
    pub condition: f64,
    /// max Re λ(A − BK) (< 0).
    pub closed_loop_abscissa: f64,
    /// Sign-function iterations used.
    pub sign_iterations: usize,
    /// Newton steps used.
    pub newton_steps: usize,
}

impl CareSolution {
    /// The estimated relative error of X, κ · max(residual, ε) (11.11).
    pub fn relative_error(&self) -> f64 {
        relative_error(self.condition, self.residual)
    }
}

/// κ · max(residual, ε), NaN-free (∞ when κ was not estimated).
pub(crate) fn relative_error(condition: f64, residual: f64) -> f64 {
    if condition.is_nan() {
        f64::INFINITY
    } else {
        condition * residual.max(f64::EPSILON)
    }
}

fn check_finite(what: &str, m: &DMatrix<f64>) -> Result<(), CareError> {
    for j in 0..m.ncols() {
        for i in 0..m.nrows() {
            if !m[(i, j)].is_finite() {
                return Err(CareError::NonFinite {
                    what: what.into(),
                    row: i,
                    col: j,
                    value: m[(i, j)],
                });
            }
        }
    }
    Ok(())
}

/// Fails unless `m` is symmetric to 10⁻¹² relative (entry by entry).
pub(crate) fn check_symmetric(what: &str, m: &DMatrix<f64>) -> Result<(), CareError> {
    for j in 0..m.ncols() {
        for i in 0..j {
            let (u, v) = (m[(i, j)], m[(j, i)]);
            if (u - v).abs() > 1e-12 * u.abs().max(v.abs()) {
                return Err(CareError::NotSymmetric {
                    what: what.into(),
                    row: i,
                    col: j,
                });
            }
        }
    }
    Ok(())
}

fn check_size(what: &str, dimension: &str, expected: usize, found: usize) -> Result<(), CareError> {
    if expected == found {
        Ok(())
    } else {
        Err(CareError::Dimension {
            what: what.into(),
            dimension: dimension.into(),
            expected,
            found,
        })
    }
}

impl Care {
    /// The CARE without cross term (S = 0), checked: sizes, finiteness, Q and R
    /// symmetric.
    ///
    /// # Errors
    /// [`CareError::Dimension`], [`CareError::NonFinite`], [`CareError::NotSymmetric`].
    pub fn new(
        a: DMatrix<f64>,
        b: DMatrix<f64>,
        q: DMatrix<f64>,
        r: DMatrix<f64>,
    ) -> Result<Self, CareError> {
        let s = DMatrix::zeros(a.nrows(), b.ncols());
        Care { a, b, q, r, s }.validated()
    }

    /// The same equation with the cross term S (n × m).
    ///
    /// # Errors
    /// As [`Care::new`] for S.
    pub fn with_cross_term(self, s: DMatrix<f64>) -> Result<Self, CareError> {
        Care { s, ..self }.validated()
    }

    fn validated(self) -> Result<Self, CareError> {
        let (n, m) = (self.a.nrows(), self.b.ncols());
        check_size("A", "columns", n, self.a.ncols())?;
        check_size("B", "rows", n, self.b.nrows())?;
        check_size("Q", "rows", n, self.q.nrows())?;
        check_size("Q", "columns", n, self.q.ncols())?;
        check_size("R", "rows", m, self.r.nrows())?;
        check_size("R", "columns", m, self.r.ncols())?;
        check_size("S", "rows", n, self.s.nrows())?;
        check_size("S", "columns", m, self.s.ncols())?;
        for (what, mat) in [
            ("A", &self.a),
            ("B", &self.b),
            ("Q", &self.q),
            ("R", &self.r),
            ("S", &self.s),
        ] {
            check_finite(what, mat)?;
        }
        check_symmetric("Q", &self.q)?;
        check_symmetric("R", &self.r)?;
        Ok(self)
    }

    /// The residual matrix AᵀX + XA − (XB + S)R⁻¹(BᵀX + Sᵀ) + Q for a candidate X.
    ///
    /// # Errors
    /// [`CareError::SingularR`].
    pub fn residual_matrix(&self, x: &DMatrix<f64>) -> Result<DMatrix<f64>, CareError> {
        let r_inv = self.r_inverse()?;
        let xbs = x * &self.b + &self.s;
        Ok(self.a.transpose() * x + x * &self.a - &xbs * r_inv * xbs.transpose() + &self.q)
    }

    /// R⁻¹ (symmetrised), refusing a numerically singular R.
    fn r_inverse(&self) -> Result<DMatrix<f64>, CareError> {
        let m = self.r.nrows();
        if m == 0 {
            return Ok(DMatrix::zeros(0, 0));
        }
        let sv = self.r.clone().singular_values();
        let (smax, smin) = (sv.max(), sv.min());
        let rcond = if smax > 0.0 { smin / smax } else { 0.0 };
        if rcond.is_nan() || rcond <= 1e3 * f64::EPSILON {
            return Err(CareError::SingularR { rcond });
        }
        let inv = self
            .r
            .clone()
            .try_inverse()
            .ok_or(CareError::SingularR { rcond })?;
        Ok((&inv + inv.transpose()) * 0.5)
    }

    /// The stabilising solution (module docs).
    ///
    /// # Errors
    /// [`CareError::SingularR`]; [`CareError::ImaginaryAxisEigenvalues`] or
    /// [`CareError::Unbounded`] when no stabilising solution exists ((A, B) not
    /// stabilisable, or an unobservable mode of (Q, A) on the axis);
    /// [`CareError::Inaccurate`]; [`CareError::Eigen`].
    pub fn solve(&self) -> Result<CareSolution, CareError> {
        let r_inv = self.r_inverse()?;
        let br = &self.b * &r_inv;
        let a_t = &self.a - &br * self.s.transpose();
        let g = symmetric_part(&(&br * self.b.transpose()));
        let q_t = symmetric_part(&(&self.q - &self.s * &r_inv * self.s.transpose()));
        let std = solve_standard(&a_t, &g, &q_t)?;
        let gain = &r_inv * (self.b.transpose() * &std.x + self.s.transpose());
        // The residual of the equation as given (not of the reduced form).
        let xbs = &std.x * &self.b + &self.s;
        let terms = [
            self.a.transpose() * &std.x,
            &std.x * &self.a,
            &xbs * &gain,
            self.q.clone(),
        ];
        let r = &terms[0] + &terms[1] - &terms[2] + &terms[3];
        let scale: f64 = terms.iter().map(|t| t.norm()).sum();
        Ok(CareSolution {
            residual: relative(r.norm(), scale),
            residual_scale: scale,
            x: std.x,
            gain,
            condition: std.condition,
            closed_loop_abscissa: std.abscissa,
            sign_iterations: std.sign_iterations,
            newton_steps: std.newton_steps,
        })
    }
}

fn relative(num: f64, scale: f64) -> f64 {
    if scale > 0.0 {
        num / scale
    } else {
        num
    }
}

fn symmetric_part(m: &DMatrix<f64>) -> DMatrix<f64> {
    (m + m.transpose()) * 0.5
}

/// The stabilising solution of AᵀX + XA − XGX + Q = 0 (G, Q symmetric) with diagnostics.
#[derive(Clone, Debug)]
pub(crate) struct StandardSolution {
    pub x: DMatrix<f64>,
    pub residual: f64,
    pub residual_scale: f64,
    pub condition: f64,
    pub abscissa: f64,
    pub sign_iterations: usize,
    pub newton_steps: usize,
}

/// Solves AᵀX + XA − XGX + Q = 0 for the stabilising solution (module docs).
pub(crate) fn solve_standard(
    a: &DMatrix<f64>,
    g: &DMatrix<f64>,
    q: &DMatrix<f64>,
) -> Result<StandardSolution, CareError> {
    let n = a.nrows();
    if n == 0 {
        return Ok(StandardSolution {
            x: DMatrix::zeros(0, 0),
            residual: 0.0,
            residual_scale: 0.0,
            condition: 0.0,
            abscissa: f64::NEG_INFINITY,
            sign_iterations: 0,
            newton_steps: 0,
        });
    }
    for (what, m) in [("A", a), ("G", g), ("Q", q)] {
        check_finite(what, m)?;
    }
    let h = hamiltonian(a, g, q);
    let Some((z, sign_iterations)) = sign_function(&h) else {
        return Err(closest_to_axis(&h));
    };
    // sign(H) has n eigenvalues −1 and n eigenvalues +1 exactly when no eigenvalue of H
    // is on the imaginary axis (trace 0, Z² = I).
    let z2 = &z * &z - DMatrix::<f64>::identity(2 * n, 2 * n);
    if z.trace().abs() > 0.5 || z2.norm() > 1e-6 * z.norm().powi(2).max(1.0) {
        return Err(closest_to_axis(&h));
    }
    let x = graph_of_stable_subspace(&z)?;
    let (x, residual, residual_scale, newton_steps) = newton_polish(a, g, q, x);
    let ac = a - g * &x;
    let abscissa = eigen::eigenvalues(&ac, "the closed loop A − GX")?
        .iter()
        .map(|e| e.re)
        .fold(f64::NEG_INFINITY, f64::max);
    if abscissa.is_nan() || abscissa >= 0.0 {
        return Err(closest_to_axis(&h));
    }
    if residual.is_nan() || residual > MAX_RELATIVE_RESIDUAL {
        // The sign iteration can converge spuriously when H has imaginary-axis
        // eigenvalues (rounding pushes them off the axis to either side); the residual
        // exposes it.
        if let Err(CareError::ImaginaryAxisEigenvalues { re, im }) = closest_axis_eigenvalue(&h) {
            if re.abs() <= 1e-8 * (re.abs() + im.abs()).max(h.norm() * 1e-8) {
                return Err(CareError::ImaginaryAxisEigenvalues { re, im });
            }
        }
        return Err(CareError::Inaccurate { residual });
    }
    let condition = condition_estimate(a, g, q, &x, &ac);
    Ok(StandardSolution {
        x,
        residual,
        residual_scale,
        condition,
        abscissa,
        sign_iterations,
        newton_steps,
    })
}

/// [A, −G; −Q, −Aᵀ] (11.4).
pub(crate) fn hamiltonian(a: &DMatrix<f64>, g: &DMatrix<f64>, q: &DMatrix<f64>) -> DMatrix<f64> {
    let n = a.nrows();
    let mut h = DMatrix::<f64>::zeros(2 * n, 2 * n);
    h.view_mut((0, 0), (n, n)).copy_from(a);
    h.view_mut((0, n), (n, n)).copy_from(&(-g));
    h.view_mut((n, 0), (n, n)).copy_from(&(-q));
    h.view_mut((n, n), (n, n)).copy_from(&(-a.transpose()));
    h
}

/// X from (Z + I)[I; X] = 0: [Z12; Z22 + I] X = −[Z11 + I; Z21] by QR (11.6).
fn graph_of_stable_subspace(z: &DMatrix<f64>) -> Result<DMatrix<f64>, CareError> {
    let n = z.nrows() / 2;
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
    if rcond.is_nan() || rcond <= 1e-12 {
        return Err(CareError::Unbounded { rcond });
    }
    let x = r
        .solve_upper_triangular(&(qr.q().transpose() * rhs))
        .ok_or(CareError::Unbounded { rcond })?;
    let x = symmetric_part(&x);
    if x.iter().any(|v| !v.is_finite()) {
        return Err(CareError::Unbounded { rcond });
    }
    Ok(x)
}

/// Newton steps (A − GX)ᵀΔ + Δ(A − GX) = −R(X) while they lower the residual (11.7);
/// returns X, its relative residual and scale, and the steps taken.
fn newton_polish(
    a: &DMatrix<f64>,
    g: &DMatrix<f64>,
    q: &DMatrix<f64>,
    mut x: DMatrix<f64>,
) -> (DMatrix<f64>, f64, f64, usize) {
    let (mut res, mut rel, mut scale) = care_residual(a, g, q, &x);
    let mut steps = 0;
    if a.nrows() > MAX_KRONECKER_DIM {
        return (x, rel, scale, steps);
    }
    for _ in 0..3 {
        if rel < 1e-15 {
            break;
        }
        let ac = a - g * &x;
        let Some(delta) = lyapunov_dyn(&ac, &res) else {
            break;
        };
        let candidate = symmetric_part(&(&x + &delta));
        let (r2, rel2, scale2) = care_residual(a, g, q, &candidate);
        if rel2 < rel {
            (x, res, rel, scale) = (candidate, r2, rel2, scale2);
            steps += 1;
        } else {
            break;
        }
    }
    (x, rel, scale, steps)
}

/// R(X) = AᵀX + XA − XGX + Q, ‖R‖_F over the sum of the terms' norms, and that sum.
fn care_residual(
    a: &DMatrix<f64>,
    g: &DMatrix<f64>,
    q: &DMatrix<f64>,
    x: &DMatrix<f64>,
) -> (DMatrix<f64>, f64, f64) {
    let atx = a.transpose() * x;
    let xa = x * a;
    let xgx = x * g * x;
    let r = &atx + &xa - &xgx + q;
    let scale = atx.norm() + xa.norm() + xgx.norm() + q.norm();
    let rel = relative(r.norm(), scale);
    (r, rel, scale)
}

/// κ of (11.11), NaN above [`MAX_KRONECKER_DIM`] states.
fn condition_estimate(
    a: &DMatrix<f64>,
    g: &DMatrix<f64>,
    q: &DMatrix<f64>,
    x: &DMatrix<f64>,
    ac: &DMatrix<f64>,
) -> f64 {
    if ac.nrows() > MAX_KRONECKER_DIM {
        return f64::NAN;
    }
    let inverse_norm = inverse_norm_estimate(&lyapunov_operator(ac));
    let xn = x.norm();
    let data = q.norm() + 2.0 * a.norm() * xn + g.norm() * xn * xn;
    if xn > 0.0 {
        inverse_norm * data / xn
    } else {
        inverse_norm * data
    }
}

/// ‖M⁻¹‖₁ by Hager's estimator (Higham's LACON without the parallel-vector test): a
/// lower bound that is almost always within a small factor of the truth; ∞ for a
/// singular M.
fn inverse_norm_estimate(m: &DMatrix<f64>) -> f64 {
    let dim = m.nrows();
    let (lu, lu_t) = (m.clone().lu(), m.transpose().lu());
    let mut x = DVector::from_element(dim, 1.0 / dim as f64);
    let mut estimate = 0.0;
    for _ in 0..5 {
        let Some(y) = lu.solve(&x) else {
            return f64::INFINITY;
        };
        let norm = y.iter().map(|v| v.abs()).sum::<f64>();
        if !norm.is_finite() {
            return f64::INFINITY;
        }
        if norm <= estimate {
            break;
        }
        estimate = norm;
        let xi = y.map(|v| if v >= 0.0 { 1.0 } else { -1.0 });
        let Some(z) = lu_t.solve(&xi) else {
            return f64::INFINITY;
        };
        let (j, zmax) =
            z.iter().enumerate().fold(
                (0, 0.0),
                |best, (i, v)| if v.abs() > best.1 { (i, v.abs()) } else { best },
            );
        if zmax <= z.dot(&x) {
            break;
        }
        x = DVector::zeros(dim);
        x[j] = 1.0;
    }
    estimate
}

/// The matrix sign function of `h` by the scaled Newton iteration (11.5); `None` when an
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
            if d.is_nan() || d <= 0.0 || !d.is_finite() {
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

/// The Hamiltonian eigenvalue closest to the imaginary axis, as the failure it means.
fn closest_to_axis(h: &DMatrix<f64>) -> CareError {
    match closest_axis_eigenvalue(h) {
        Ok(()) => CareError::ImaginaryAxisEigenvalues { re: 0.0, im: 0.0 },
        Err(e) => e,
    }
}

/// `Err(ImaginaryAxisEigenvalues)` with the eigenvalue of `h` closest to the axis, or
/// the eigenvalue failure (`Ok` only for an empty matrix).
fn closest_axis_eigenvalue(h: &DMatrix<f64>) -> Result<(), CareError> {
    let ev = eigen::eigenvalues(h, "the Hamiltonian matrix (11.4)")?;
    match ev
        .into_iter()
        .min_by(|a, b| a.re.abs().total_cmp(&b.re.abs()))
    {
        Some(Complex { re, im }) => Err(CareError::ImaginaryAxisEigenvalues { re, im }),
        None => Ok(()),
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
/// [`crate::Error::Config`] when the dimension is too large or the operator is singular
/// (A has eigenvalues with λi + λj = 0).
pub fn solve_lyapunov<const N: usize>(
    a: &SMatrix<f64, N, N>,
    c: &SMatrix<f64, N, N>,
) -> crate::Result<SMatrix<f64, N, N>> {
    let y = lyapunov_dyn(&dense(a), &dense(c)).ok_or_else(|| {
        crate::Error::Config(format!(
            "Lyapunov equation AᵀY + YA + C = 0: A has eigenvalues with λi + λj = 0 (or N = \
             {N} is above MAX_KRONECKER_DIM = {MAX_KRONECKER_DIM}), so it has no unique \
             solution"
        ))
    })?;
    let y = SMatrix::<f64, N, N>::from_column_slice(y.as_slice());
    Ok((y + y.transpose()) * 0.5)
}

/// AᵀY + YA + C = 0 for dynamic sizes; `None` above [`MAX_KRONECKER_DIM`] or singular.
fn lyapunov_dyn(a: &DMatrix<f64>, c: &DMatrix<f64>) -> Option<DMatrix<f64>> {
    let n = a.nrows();
    if n > MAX_KRONECKER_DIM {
        return None;
    }
    let rhs = DMatrix::from_column_slice(n * n, 1, (-c).as_slice());
    let sol = lyapunov_operator(a).lu().solve(&rhs)?;
    let y = DMatrix::from_column_slice(n, n, sol.as_slice());
    y.iter().all(|v| v.is_finite()).then_some(y)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn m(r: usize, c: usize, v: &[f64]) -> DMatrix<f64> {
        DMatrix::from_row_slice(r, c, v)
    }

    #[test]
    fn scalar_lqr_with_cross_term_matches_the_closed_form() {
        // a x + b u, cost q x² + 2 s x u + r u²: r⁻¹(b x + s)² = 2 a x + q, the positive
        // root of b² x² + 2(s b − a r) x + s² − q r = 0 (divided by r).
        for (a, b, q, r, s) in [
            (1.0, 1.0, 1.0, 1.0, 0.0),
            (-2.0, 0.5, 3.0, 2.0, 0.4),
            (0.3, 2.0, 1.0, 0.5, -0.2),
        ] {
            let care = Care::new(m(1, 1, &[a]), m(1, 1, &[b]), m(1, 1, &[q]), m(1, 1, &[r]))
                .unwrap()
                .with_cross_term(m(1, 1, &[s]))
                .unwrap();
            let sol = care.solve().unwrap();
            let (qa, qb, qc) = (b * b, 2.0 * (s * b - a * r), s * s - q * r);
            let x = (-qb + (qb * qb - 4.0 * qa * qc).sqrt()) / (2.0 * qa);
            assert!(
                (sol.x[(0, 0)] - x).abs() < 1e-13 * x.abs().max(1.0),
                "{sol:?} vs {x}"
            );
            assert!((sol.gain[(0, 0)] - (b * x + s) / r).abs() < 1e-13);
            assert!(sol.closed_loop_abscissa < 0.0);
            assert!(sol.relative_error() < 1e-12, "{sol:?}");
        }
    }

    #[test]
    fn lyapunov_solver_and_lqr_closed_form() {
        let a = nalgebra::Matrix2::new(-1.0, 2.0, 0.0, -3.0);
        let c = nalgebra::Matrix2::new(1.0, 0.2, 0.2, 2.0);
        let y = solve_lyapunov(&a, &c).unwrap();
        assert!((a.transpose() * y + y * a + c).amax() < 1e-14);
        // Double integrator LQR: X = [[√3, 1], [1, √3]].
        let care = Care::new(
            m(2, 2, &[0.0, 1.0, 0.0, 0.0]),
            m(2, 1, &[0.0, 1.0]),
            DMatrix::identity(2, 2),
            DMatrix::identity(1, 1),
        )
        .unwrap();
        let s = care.solve().unwrap();
        let s3 = 3f64.sqrt();
        assert!((s.x.clone() - m(2, 2, &[s3, 1.0, 1.0, s3])).amax() < 1e-13);
        assert!(care.residual_matrix(&s.x).unwrap().amax() < 1e-13);
    }

    #[test]
    fn condition_estimate_matches_the_measured_sensitivity() {
        // Undamped oscillator, Q = qI: as q → 0 the closed loop nears the imaginary axis and
        // X becomes sensitive. Independent truth: the relative change of X under random
        // relative perturbations δ of A, G = BR⁻¹Bᵀ and Q (the perturbations κ refers to).
        let mut seed = 11u64;
        let mut rnd = move || {
            seed = seed
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            ((seed >> 11) as f64 / (1u64 << 53) as f64) * 2.0 - 1.0
        };
        let a = m(2, 2, &[0.0, 1.0, -1.0, 0.0]);
        let b = m(2, 1, &[0.0, 1.0]);
        let mut previous = 0.0;
        for q in [1.0, 1e-3, 1e-6] {
            let solve = |a: &DMatrix<f64>, g: &DMatrix<f64>, qm: &DMatrix<f64>| {
                solve_standard(a, g, qm).unwrap()
            };
            let (g, qm) = (&b * b.transpose(), DMatrix::identity(2, 2) * q);
            let base = solve(&a, &g, &qm);
            let delta = 1e-7;
            let mut measured: f64 = 0.0;
            for _ in 0..8 {
                let mut pert = |x: &DMatrix<f64>, sym: bool| {
                    let mut e = DMatrix::from_fn(2, 2, |_, _| rnd());
                    if sym {
                        e = symmetric_part(&e);
                    }
                    x + e.clone() * (delta * x.norm() / e.norm())
                };
                let x2 = solve(&pert(&a, false), &pert(&g, true), &pert(&qm, true)).x;
                measured = measured.max((&x2 - &base.x).norm() / base.x.norm() / delta);
            }
            assert!(
                base.condition >= 0.5 * measured,
                "{q}: κ {} < {measured}",
                base.condition
            );
            assert!(
                base.condition <= 100.0 * measured,
                "{q}: κ {} ≫ {measured}",
                base.condition
            );
            assert!(base.condition > previous);
            previous = base.condition;
        }
        assert!(previous > 1e2, "{previous}");
    }

    #[test]
    fn bad_data_and_unsolvable_equations_are_typed_errors() {
        let one = |v: f64| m(1, 1, &[v]);
        let e = Care::new(one(1.0), one(1.0), one(1.0), one(0.0))
            .unwrap()
            .solve();
        assert!(matches!(e, Err(CareError::SingularR { .. })), "{e:?}");
        let e = Care::new(m(2, 2, &[0.0; 4]), one(1.0), one(1.0), one(1.0));
        assert!(matches!(e, Err(CareError::Dimension { .. })), "{e:?}");
        let e = Care::new(one(f64::NAN), one(1.0), one(1.0), one(1.0));
        assert!(matches!(e, Err(CareError::NonFinite { .. })), "{e:?}");
        let e = Care::new(
            m(2, 2, &[0.0; 4]),
            m(2, 1, &[1.0, 0.0]),
            m(2, 2, &[1.0, 0.5, 0.0, 1.0]),
            one(1.0),
        );
        assert!(matches!(e, Err(CareError::NotSymmetric { .. })), "{e:?}");
        // Unstabilisable (b = 0, a > 0).
        let e = Care::new(one(1.0), one(0.0), one(1.0), one(1.0))
            .unwrap()
            .solve();
        assert!(
            matches!(
                e,
                Err(CareError::ImaginaryAxisEigenvalues { .. } | CareError::Unbounded { .. })
            ),
            "{e:?}"
        );
    }
}

//! The H∞ certificate of the iSMH controller for the flexible-joint robot (docs/method.md §4, §6
//! and docs/method.md §6: corrected \[43\]–\[49\]), and the true L2 gain it
//! bounds.
//!
//! Storage V = ½β1x1² + ½β2x2² + ½β3x3² + ½β4x4² + β5x1x2 + β6x3x4 \[42\], output
//! z = (u0, ρx) \[39\]–\[40\], penalty F = ε‖x‖² \[41\]. With β1, β3 from \[43\] the HJI
//! residual is \[46\]–\[47\]
//!
//! ```text
//! H = −d1x1² − d2x2² − d3x3² − d4x4² + (β5k/m) x1x3 + (β2k/m) x2x3
//! d1 = β5k_pc/m − β5²/(4γ²m²)        − ρ² − ε
//! d2 = β2k_dc/m − β2²/(4γ²m²) − β5   − ρ² − ε
//! d3 = β6k_pf/J + β6²/(4J²)          − ρ² − ε
//! d4 = β4k_df/J + β4²/(4J²) − β6     − ρ² − ε
//! ```
//!
//! * **Exact test** (replaces the paper's sufficient one): H ≤ 0 ⇔ d4 ≥ 0, d1 > 0,
//!   d2 > 0 and d3 ≥ (k²/(4m²))(β5²/d1 + β2²/d2).
//! * **Paper's test** \[48\]–\[49\]: completing squares,
//!   H ≤ −(d1 − β5k_pc/(2m))x1² − (d2 − β2k_dc/(2m))x2²
//!   − (d3 − β5k²/(2mk_pc) − β2k²/(2mk_dc))x3² − d4x4² \[48\], and \[49\] asks each bracket
//!   to be ≥ 0, written as lower bounds on the four gains:
//!
//! ```text
//! k_pc ≥ (2m/β5) [β5²/(4γ²m²) + ρ² + ε]
//! k_dc ≥ (2m/β2) [β2²/(4γ²m²) + β5 + ρ² + ε]
//! k_pf ≥ (J/β6)  [β5k²/(2mk_pc) + β2k²/(2mk_dc) − β6²/(4J²) + ρ² + ε]
//! k_df ≥ (J/β4)  [β6 + ρ² + ε − β4²/(4J²)]                                  [49]
//! ```
//!
//!   It is sufficient only; it loses a factor ≈ 2 in γ (it is the exact link test with
//!   k_pc, k_dc halved).
//! * **Positivity** \[44\]: β2 > 0, β4 > 0, β1β2 − β5² > 0, β3β4 − β6² > 0, and ε > 0.
//!
//! [`FjrCertificate::evaluate`] checks one point. [`smallest_gamma`] finds the smallest
//! certified γ at a given ρ over the free β2, β5, ε; [`infimum_gamma_over_rho`] its limit
//! as ρ → 0⁺ (γ alone means nothing: it scales with ρ); [`feasible_rho_limit`] the ρ
//! beyond which no γ works. [`closed_form_gain`] and [`closed_loop_gain`] give the true
//! L2 gain w_u → z the certificate bounds (erratum E8: it does not depend on u0 with
//! exact derivatives), the latter also for the realisable nominal-derivative model.
//!
//! # Example
//! ```
//! use ismh_controllers::certificate::{smallest_gamma, closed_form_gain, CertificateTest};
//! use ismh_controllers::IsmhFjrParams;
//!
//! let p = IsmhFjrParams::<f64>::paper_sim1();
//! let exact = smallest_gamma(&p, 1.0, CertificateTest::Exact)?;
//! let paper = smallest_gamma(&p, 1.0, CertificateTest::Paper49)?;
//! let truth = closed_form_gain(&p, 1.0)?;
//! assert!(truth.value <= exact.smallest_gamma && exact.smallest_gamma < paper.smallest_gamma);
//! assert!(exact.witness.certified);
//! # Ok::<(), ismh::Error>(())
//! ```

use core::fmt;

use ismh::hinf::norm::{HinfNorm, StateSpace};
use ismh::hinf::verify::{quadratic_hji_matrix, quadratic_hji_rounding, symmetric_eigenvalues};
use ismh::{AffineSystem, Error, NumericalCheck, Result, Validate};
use nalgebra::{DMatrix, Matrix4, SVector};
use serde::{Deserialize, Serialize};

use crate::backstepping::DerivativeModel;
use crate::ismh_fjr::IsmhFjrParams;

/// Which sufficient condition certifies H ≤ 0.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum CertificateTest {
    /// The exact test: d4 ≥ 0, d1 > 0, d2 > 0, d3 ≥ (k²/(4m²))(β5²/d1 + β2²/d2).
    Exact,
    /// The paper's gain inequalities \[49\] (sufficient only).
    Paper49,
}

/// One checked inequality `lhs > rhs` (strict) or `lhs ≥ rhs`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Inequality {
    /// Short identifier, e.g. `"d3_coupling"`.
    pub id: String,
    /// The inequality in words, with its equation number.
    pub statement: String,
    /// Left-hand side value.
    pub lhs: f64,
    /// Right-hand side value (+∞ when it cannot be met, e.g. a division by β5 ≤ 0).
    pub rhs: f64,
    /// `true` for `>`, `false` for `≥`.
    pub strict: bool,
    /// lhs − rhs: positive (or zero for `≥`) when the inequality holds.
    pub margin: f64,
    /// Whether the inequality holds.
    pub holds: bool,
    /// `true` when the right-hand side is ≤ 0 while the left-hand side is a positive
    /// gain: the line asks nothing (the paper's k_pf and k_df lines for its gains).
    pub vacuous: bool,
}

impl Inequality {
    fn new(id: &str, statement: &str, lhs: f64, rhs: f64, strict: bool) -> Self {
        let margin = lhs - rhs;
        let holds = if strict { lhs > rhs } else { lhs >= rhs };
        Inequality {
            id: id.into(),
            statement: statement.into(),
            lhs,
            rhs,
            strict,
            margin,
            holds,
            vacuous: false,
        }
    }

    fn gain_line(id: &str, statement: &str, gain: f64, rhs: f64) -> Self {
        let mut line = Inequality::new(id, statement, gain, rhs, false);
        line.vacuous = rhs <= 0.0 && gain > 0.0;
        line
    }
}

impl fmt::Display for Inequality {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let op = if self.strict { ">" } else { "≥" };
        let state = if self.holds { "holds" } else { "FAILS" };
        write!(
            f,
            "{state}: {} ({:.6e} {op} {:.6e}, margin {:.6e}{})",
            self.statement,
            self.lhs,
            self.rhs,
            self.margin,
            if self.vacuous { ", vacuous" } else { "" }
        )
    }
}

/// The certificate of one parameter point: every quantity of \[43\]–\[49\], each
/// condition with its margin, and the verdicts.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct FjrCertificate {
    /// Output weight ρ of z = (u0, ρx) \[39\].
    pub rho: f64,
    /// Penalty weight ε of F = ε‖x‖² \[41\].
    pub epsilon: f64,
    /// Attenuation level γ.
    pub gamma: f64,
    /// γ/ρ, the scale-free figure.
    pub gamma_over_rho: f64,
    /// β1 … β6 of \[42\] (β1, β3 from \[43\]).
    pub beta: [f64; 6],
    /// d1 … d4 of \[47\].
    pub d: [f64; 4],
    /// The cross-term coefficients of \[46\]: (β5k/m for x1x3, β2k/m for x2x3).
    pub cross_terms: [f64; 2],
    /// Positivity of V and F \[44\].
    pub positivity: Vec<Inequality>,
    /// The exact HJI test.
    pub exact: Vec<Inequality>,
    /// The paper's sufficient test \[49\] (in gain form).
    pub paper49: Vec<Inequality>,
    /// The eigenvalues of M (H = xᵀMx), ascending, computed independently of d1…d4 by
    /// [`quadratic_hji_matrix`] on the error system \[35\]–\[36\].
    pub hji_eigenvalues: [f64; 4],
    /// Largest |entry| of (M from the error system) − (M from d1…d4), relative to the
    /// largest |entry| of M: a consistency check of the two routes (≈ 1e-16).
    pub hji_matrix_discrepancy: f64,
    /// All positivity conditions hold.
    pub positive: bool,
    /// The exact test holds.
    pub exact_holds: bool,
    /// The paper's \[49\] holds.
    pub paper49_holds: bool,
    /// V, F positive definite and H ≤ 0: the L2 gain w_u → z is below γ on the
    /// sliding manifold.
    pub certified: bool,
}

/// The model and gain constants the certificate needs, in the notation of the module
/// docs.
#[derive(Clone, Copy, Debug)]
struct Constants {
    m: f64,
    k: f64,
    j: f64,
    k_pc: f64,
    k_dc: f64,
    k_pf: f64,
    k_df: f64,
    beta4: f64,
    beta6: f64,
}

impl Constants {
    fn of(params: &IsmhFjrParams<f64>) -> Result<Self> {
        params.validate()?;
        Ok(Constants {
            m: params.model.m,
            k: params.model.k,
            j: params.model.j,
            k_pc: params.k_pc,
            k_dc: params.k_dc,
            k_pf: params.k_pf,
            k_df: params.k_df,
            beta4: params.beta4,
            beta6: params.beta6,
        })
    }

    /// k_pc/m.
    fn a(&self) -> f64 {
        self.k_pc / self.m
    }
    /// k_dc/m.
    fn b(&self) -> f64 {
        self.k_dc / self.m
    }
    /// k²/(4m²), the coupling weight of the exact test.
    fn kappa(&self) -> f64 {
        self.k * self.k / (4.0 * self.m * self.m)
    }
    /// d3 + ρ² + ε.
    fn c3(&self) -> f64 {
        self.beta6 * self.k_pf / self.j + self.beta6 * self.beta6 / (4.0 * self.j * self.j)
    }
    /// d4 + ρ² + ε.
    fn c4(&self) -> f64 {
        self.beta4 * self.k_df / self.j + self.beta4 * self.beta4 / (4.0 * self.j * self.j)
            - self.beta6
    }
    /// β3 of \[43\].
    fn beta3(&self) -> f64 {
        (self.k_pf * self.beta4 + self.k_df * self.beta6) / self.j
            + self.beta4 * self.beta6 / (2.0 * self.j * self.j)
    }
    /// The rotor part of positivity \[44\] (independent of the free parameters).
    fn rotor_positive(&self) -> bool {
        self.beta4 > 0.0 && self.beta3() * self.beta4 - self.beta6 * self.beta6 > 0.0
    }
}

fn require_rho(rho: f64) -> Result<()> {
    ismh::error::require_positive("certificate.rho", rho)
}

impl FjrCertificate {
    /// Evaluates the certificate at the point given by `params` (its γ, β2, β5 and the
    /// controller's β4, β6, gains and model) with output weight ρ and penalty ε.
    ///
    /// ε ≤ 0 is reported as a failed positivity condition, not an error.
    ///
    /// # Errors
    /// Invalid `params` ([`IsmhFjrParams::validate`]), ρ not finite and > 0, or ε not
    /// finite.
    ///
    /// One function on purpose: it evaluates the certificate of docs/method.md §6.2–§6.5
    /// in the order the section states it, each quantity named as there.
    pub fn evaluate(params: &IsmhFjrParams<f64>, rho: f64, epsilon: f64) -> Result<Self> {
        let c = Constants::of(params)?;
        require_rho(rho)?;
        ismh::error::require_finite("certificate.epsilon", epsilon)?;
        let (m, k, j) = (c.m, c.k, c.j);
        let (gamma, b2, b5, b4, b6) = (
            params.gamma,
            params.beta2,
            params.beta5,
            params.beta4,
            params.beta6,
        );
        let (b1, b3) = params.beta1_beta3();
        let r = rho * rho + epsilon;
        let g2m2 = gamma * gamma * m * m;
        let d1 = b5 * c.k_pc / m - b5 * b5 / (4.0 * g2m2) - r;
        let d2 = b2 * c.k_dc / m - b2 * b2 / (4.0 * g2m2) - b5 - r;
        let d3 = c.c3() - r;
        let d4 = c.c4() - r;

        let positivity = vec![
            Inequality::new("beta2_positive", "β2 > 0 [44]", b2, 0.0, true),
            Inequality::new("beta4_positive", "β4 > 0 [44]", b4, 0.0, true),
            Inequality::new(
                "link_storage_positive",
                "β1β2 − β5² > 0 [44] (β1 from [43] depends on γ)",
                b1 * b2 - b5 * b5,
                0.0,
                true,
            ),
            Inequality::new(
                "rotor_storage_positive",
                "β3β4 − β6² > 0 [44]",
                b3 * b4 - b6 * b6,
                0.0,
                true,
            ),
            Inequality::new("epsilon_positive", "ε > 0 (F > 0) [41]", epsilon, 0.0, true),
        ];

        let coupling = if d1 > 0.0 && d2 > 0.0 {
            c.kappa() * (b5 * b5 / d1 + b2 * b2 / d2)
        } else {
            f64::INFINITY
        };
        let exact = vec![
            Inequality::new("d1_positive", "d1 > 0 [47]", d1, 0.0, true),
            Inequality::new("d2_positive", "d2 > 0 [47]", d2, 0.0, true),
            Inequality::new("d4_nonnegative", "d4 ≥ 0 [47]", d4, 0.0, false),
            Inequality::new(
                "d3_coupling",
                "d3 ≥ (k²/(4m²))(β5²/d1 + β2²/d2) (exact HJI test)",
                d3,
                coupling,
                false,
            ),
        ];

        let rhs_pc = if b5 > 0.0 {
            (2.0 * m / b5) * (b5 * b5 / (4.0 * g2m2) + r)
        } else {
            f64::INFINITY
        };
        let rhs_dc = (2.0 * m / b2) * (b2 * b2 / (4.0 * g2m2) + b5 + r);
        let rhs_pf = (j / b6)
            * (b5 * k * k / (2.0 * m * c.k_pc) + b2 * k * k / (2.0 * m * c.k_dc)
                - b6 * b6 / (4.0 * j * j)
                + r);
        let rhs_df = (j / b4) * (b6 + r - b4 * b4 / (4.0 * j * j));
        let paper49 = vec![
            Inequality::gain_line(
                "k_pc",
                "k_pc ≥ (2m/β5)[β5²/(4γ²m²) + ρ² + ε] [49]",
                c.k_pc,
                rhs_pc,
            ),
            Inequality::gain_line(
                "k_dc",
                "k_dc ≥ (2m/β2)[β2²/(4γ²m²) + β5 + ρ² + ε] [49]",
                c.k_dc,
                rhs_dc,
            ),
            Inequality::gain_line(
                "k_pf",
                "k_pf ≥ (J/β6)[β5k²/(2mk_pc) + β2k²/(2mk_dc) − β6²/(4J²) + ρ² + ε] [49]",
                c.k_pf,
                rhs_pf,
            ),
            Inequality::gain_line(
                "k_df",
                "k_df ≥ (J/β4)[β6 + ρ² + ε − β4²/(4J²)] [49]",
                c.k_df,
                rhs_df,
            ),
        ];

        // Independent route: M from the error system's matrices and the storage matrix.
        let m_system = hji_matrix(params, rho, epsilon)?;
        let m_closed = Matrix4::new(
            -d1,
            0.0,
            b5 * k / (2.0 * m),
            0.0,
            0.0,
            -d2,
            b2 * k / (2.0 * m),
            0.0,
            b5 * k / (2.0 * m),
            b2 * k / (2.0 * m),
            -d3,
            0.0,
            0.0,
            0.0,
            0.0,
            -d4,
        );
        let scale = m_system.amax().max(f64::MIN_POSITIVE);
        let hji_matrix_discrepancy = (m_system - m_closed).amax() / scale;
        let eig = symmetric_eigenvalues(&m_system)?;

        let positive = positivity.iter().all(|c| c.holds);
        let exact_holds = exact.iter().all(|c| c.holds);
        let paper49_holds = paper49.iter().all(|c| c.holds);
        Ok(FjrCertificate {
            rho,
            epsilon,
            gamma,
            gamma_over_rho: gamma / rho,
            beta: [b1, b2, b3, b4, b5, b6],
            d: [d1, d2, d3, d4],
            cross_terms: [b5 * k / m, b2 * k / m],
            positivity,
            exact,
            paper49,
            hji_eigenvalues: [eig[0], eig[1], eig[2], eig[3]],
            hji_matrix_discrepancy,
            positive,
            exact_holds,
            paper49_holds,
            certified: positive && exact_holds,
        })
    }

    /// `true` when positivity and the chosen test hold.
    pub fn passes(&self, test: CertificateTest) -> bool {
        self.positive
            && match test {
                CertificateTest::Exact => self.exact_holds,
                CertificateTest::Paper49 => self.paper49_holds,
            }
    }
}

/// M with H = xᵀMx for the point `params` (γ, β2, β5, β4, β6), ρ and ε, computed by
/// [`quadratic_hji_matrix`] from the error system \[35\]–\[36\] (A, B, g1 = B⊥ for
/// D = (0 0 0 1) \[38\]) and the storage matrix \[42\]–\[43\], with h1 = ρx and F = εI.
///
/// # Errors
/// γ not finite and > 0.
pub fn hji_matrix(params: &IsmhFjrParams<f64>, rho: f64, epsilon: f64) -> Result<Matrix4<f64>> {
    let sys = params.error_system();
    let x0 = SVector::<f64, 4>::zeros();
    quadratic_hji_matrix(
        &sys.system_matrix(),
        &sys.input_matrix(&x0, 0.0),
        &sys.unmatched_matrix(&x0, 0.0),
        &params.storage_matrix(),
        params.gamma,
        &(Matrix4::identity() * rho),
        &(Matrix4::identity() * epsilon),
    )
}

/// The margin of the exact HJI test at the point `params`, ρ and ε — −λ_max(M) of
/// [`hji_matrix`] — next to the rounding of M and of its eigenvalues
/// ([`quadratic_hji_rounding`], docs/method.md §11): a margin at or below it is a
/// certificate the numerics cannot tell from its failure. M comes from closed-form
/// matrices, so there is no equation residual or condition estimate (NaN).
///
/// # Errors
/// γ not finite and > 0.
pub fn hji_numerics(params: &IsmhFjrParams<f64>, rho: f64, epsilon: f64) -> Result<NumericalCheck> {
    let sys = params.error_system();
    let x0 = SVector::<f64, 4>::zeros();
    let (a, b, g1) = (
        sys.system_matrix(),
        sys.input_matrix(&x0, 0.0),
        sys.unmatched_matrix(&x0, 0.0),
    );
    let (c, f) = (Matrix4::identity() * rho, Matrix4::identity() * epsilon);
    let p = params.storage_matrix();
    let m = hji_matrix(params, rho, epsilon)?;
    let top = symmetric_eigenvalues(&m)?
        .iter()
        .copied()
        .fold(f64::NEG_INFINITY, f64::max);
    Ok(NumericalCheck {
        id: "hji_exact".into(),
        statement: format!(
            "the exact HJI test holds by more than its rounding (−λ_max(M) with H = xᵀMx) \
             at γ = {} (docs/method.md §6, §11)",
            ismh::error::significant(params.gamma)
        ),
        margin: -top,
        resolution: quadratic_hji_rounding(&a, &b, &g1, &p, params.gamma, &c, &f)?,
        residual: f64::NAN,
        condition: f64::NAN,
    })
}

/// The result of [`smallest_gamma`].
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct GammaSearch {
    /// The test the search used.
    pub test: CertificateTest,
    /// The output weight ρ.
    pub rho: f64,
    /// The infimum of the certified γ over β2 > 0, β5, ε > 0. It is approached as
    /// ε → 0⁺ and not attained (F must be positive definite); every γ above it is
    /// certified (see `witness`).
    pub smallest_gamma: f64,
    /// `smallest_gamma`/ρ.
    pub gamma_over_rho: f64,
    /// β2 at the infimum (ε → 0⁺).
    pub beta2: f64,
    /// β5 at the infimum (ε → 0⁺).
    pub beta5: f64,
    /// ε at the infimum: 0 (the limit ε → 0⁺).
    pub epsilon: f64,
    /// The supremum of ρ for which some γ is certified ([`feasible_rho_limit`]).
    pub feasible_rho_limit: f64,
    /// A certified point just above the infimum: γ = smallest_gamma·(1 + 10⁻⁶) with the
    /// β2, β5 and ε > 0 found for it. It passes positivity and the test.
    pub witness: FjrCertificate,
}

/// Relative excess of the witness γ over the infimum.
const WITNESS_EXCESS: f64 = 1e-6;

/// The smallest γ certified by `test` at output weight ρ, over the free β2 > 0, β5 and
/// ε > 0 (β4, β6, gains and model from `params`; its γ, β2, β5 are ignored).
///
/// Method: the feasible set grows with γ, so bisection on q = 1/(4γ²m²). For fixed γ:
/// every condition loosens as ε decreases, so ε → 0⁺; for the exact test β2 is optimal
/// at β2 = 2(β5 + ρ² + ε)m/k_dc (the minimiser of β2²/d2), which leaves the convex
/// one-dimensional problem min over β5 of (k²/(4m²))(β5²/d1 + β2²/d2) ≤ d3, solved by
/// golden section; for \[49\] the smallest roots of the k_pc and k_dc lines are optimal.
/// Positivity of β1β2 − β5² is implied by d1, d2 > 0.
///
/// # Errors
/// Invalid `params` or ρ; [`Error::Config`] when no γ is certified at this ρ (ρ at or
/// above [`feasible_rho_limit`], or β3β4 ≤ β6²).
pub fn smallest_gamma(
    params: &IsmhFjrParams<f64>,
    rho: f64,
    test: CertificateTest,
) -> Result<GammaSearch> {
    let c = Constants::of(params)?;
    require_rho(rho)?;
    let limit = feasible_rho_limit(params, test)?;
    let r0 = rho * rho;
    let feasible = |q: f64, r: f64| -> Option<(f64, f64)> {
        match test {
            CertificateTest::Exact => exact_feasible(&c, q, r, true),
            CertificateTest::Paper49 => paper_feasible(&c, q, r, true),
        }
    };
    if feasible(0.0, r0).is_none() {
        return Err(Error::Config(format!(
            "no γ is certified by the {test:?} test at ρ = {rho}: certificates exist only for \
             ρ < {limit:.6} with these gains (raise β4, β6 or the rotor gains, or lower ρ)"
        )));
    }
    let q_max = c.a() * c.a() / (4.0 * r0);
    let q_star = bisect_sup(0.0, q_max, |q| feasible(q, r0).is_some());
    if q_star <= 0.0 {
        return Err(Error::Config(format!(
            "the certified γ is unbounded at ρ = {rho} (at the feasibility limit {limit:.6})"
        )));
    }
    let (beta5, beta2) = feasible(q_star, r0).unwrap_or((f64::NAN, f64::NAN));
    let gamma = gamma_of_q(c.m, q_star);

    // A strictly feasible witness just above the infimum.
    let gamma_w = gamma * (1.0 + WITNESS_EXCESS);
    let q_w = 1.0 / (4.0 * gamma_w * gamma_w * c.m * c.m);
    let r_hi = c.a() * c.a() / (4.0 * q_w);
    let r_max = bisect_sup(r0, r_hi.max(r0), |r| feasible(q_w, r).is_some());
    let eps_w = (r_max - r0) / 3.0;
    let (b5_w, b2_w) = feasible(q_w, r0 + 2.0 * eps_w).ok_or_else(|| {
        Error::Config(format!(
            "internal: no witness found at γ = {gamma_w} (ρ = {rho}); please report"
        ))
    })?;
    let witness_params = IsmhFjrParams {
        gamma: gamma_w,
        beta2: b2_w,
        beta5: b5_w,
        ..params.clone()
    };
    let witness = FjrCertificate::evaluate(&witness_params, rho, eps_w)?;
    Ok(GammaSearch {
        test,
        rho,
        smallest_gamma: gamma,
        gamma_over_rho: gamma / rho,
        beta2,
        beta5,
        epsilon: 0.0,
        feasible_rho_limit: limit,
        witness,
    })
}

/// inf γ/ρ certified by `test` (attained in the limit ρ → 0⁺, ε → 0⁺). In that limit
/// the rotor conditions are slack and only the link subsystem matters.
///
/// # Errors
/// Invalid `params`; [`Error::Config`] when the rotor part of positivity fails or
/// d3, d4 cannot be made non-negative (then no ρ is certified).
pub fn infimum_gamma_over_rho(params: &IsmhFjrParams<f64>, test: CertificateTest) -> Result<f64> {
    let c = Constants::of(params)?;
    if !c.rotor_positive() || c.c3() <= 0.0 || c.c4() <= 0.0 {
        return Err(Error::Config(
            "no ρ is certified: the rotor terms (β3β4 − β6², d3, d4 at ρ = 0) are not positive"
                .into(),
        ));
    }
    // Scaled problem: r = ρ² + ε = 1, rotor conditions dropped.
    let feasible = |q: f64| match test {
        CertificateTest::Exact => exact_feasible(&c, q, 1.0, false).is_some(),
        CertificateTest::Paper49 => paper_feasible(&c, q, 1.0, false).is_some(),
    };
    let q_star = bisect_sup(0.0, c.a() * c.a() / 4.0, feasible);
    Ok(gamma_of_q(c.m, q_star))
}

/// The supremum of ρ for which `test` certifies some γ (reached as γ → ∞, ε → 0⁺);
/// 0 when none is.
///
/// # Errors
/// Invalid `params`.
pub fn feasible_rho_limit(params: &IsmhFjrParams<f64>, test: CertificateTest) -> Result<f64> {
    let c = Constants::of(params)?;
    if !c.rotor_positive() || c.c3() <= 0.0 || c.c4() <= 0.0 {
        return Ok(0.0);
    }
    let (a, b) = (c.a(), c.b());
    // At q = 0 every condition is homogeneous in r = ρ² + ε: r ≤ c3/(1 + weight), r ≤ c4.
    let weight = match test {
        CertificateTest::Exact => {
            // β5 = r t, β2 = 2(β5 + r)/b: coupling = κ r [t²/(a t − 1) + 4(t + 1)/b²].
            let phi = |t: f64| {
                let d = a * t - 1.0;
                if d > 0.0 {
                    t * t / d + 4.0 * (t + 1.0) / (b * b)
                } else {
                    f64::INFINITY
                }
            };
            let reference = phi(2.0 / a);
            let (_, v) = golden_min(phi, 1.0 / a, a * reference + 2.0 / a);
            c.kappa() * v
        }
        CertificateTest::Paper49 => {
            // β5 = 2r/a, β2 = 2(β5 + r)/b, k_pf line: (k²/(2m))(β5/k_pc + β2/k_dc).
            let t5 = 2.0 / a;
            let t2 = 2.0 * (t5 + 1.0) / b;
            c.k * c.k / (2.0 * c.m) * (t5 / c.k_pc + t2 / c.k_dc)
        }
    };
    let r_max = (c.c3() / (1.0 + weight)).min(c.c4());
    Ok(r_max.max(0.0).sqrt())
}

fn gamma_of_q(m: f64, q: f64) -> f64 {
    1.0 / (2.0 * m * q.sqrt())
}

/// Exact test at q = 1/(4γ²m²), r = ρ² + ε: the minimising (β5, β2) if feasible.
/// Without `rotor`, only the link conditions d1 > 0, d2 > 0 are asked.
fn exact_feasible(c: &Constants, q: f64, r: f64, rotor: bool) -> Option<(f64, f64)> {
    let (a, b) = (c.a(), c.b());
    if rotor && (!c.rotor_positive() || c.c4() - r < 0.0) {
        return None;
    }
    let disc = a * a - 4.0 * q * r;
    if disc <= 0.0 {
        return None;
    }
    let root = disc.sqrt();
    // d1 > 0 ⇔ β5 ∈ (lo, hi); d2 can be made > 0 ⇔ b² > 4q(β5 + r).
    let lo = 2.0 * r / (a + root);
    let mut hi = if q > 0.0 {
        ((a + root) / (2.0 * q)).min(b * b / (4.0 * q) - r)
    } else {
        f64::INFINITY
    };
    if hi <= lo || hi.is_nan() {
        return None;
    }
    let beta2_of = |b5: f64| 2.0 * (b5 + r) / b;
    // Coupling over κ with β2 at its optimum: β5²/d1 + 4s/(b² − 4qs), s = β5 + r.
    let phi = |b5: f64| {
        let d1 = a * b5 - q * b5 * b5 - r;
        let s = b5 + r;
        let den = b * b - 4.0 * q * s;
        if d1 > 0.0 && den > 0.0 {
            b5 * b5 / d1 + 4.0 * s / den
        } else {
            f64::INFINITY
        }
    };
    if hi.is_infinite() {
        // Φ/κ > β5/a, so the minimiser lies below a·Φ(2r/a).
        hi = a * phi(2.0 * r / a) + 2.0 * r / a;
    }
    let (b5, value) = golden_min(phi, lo, hi);
    if !value.is_finite() {
        return None;
    }
    if rotor && c.kappa() * value > c.c3() - r {
        return None;
    }
    Some((b5, beta2_of(b5)))
}

/// Paper's \[49\] at q, r: the minimising (β5, β2) (smallest roots of the k_pc and k_dc
/// lines) if feasible.
fn paper_feasible(c: &Constants, q: f64, r: f64, rotor: bool) -> Option<(f64, f64)> {
    let (a, b) = (c.a(), c.b());
    if rotor && (!c.rotor_positive() || c.c4() - r < 0.0) {
        return None;
    }
    // k_pc line: (a/2)β5 − qβ5² − r ≥ 0.
    let disc1 = a * a / 4.0 - 4.0 * q * r;
    if disc1 < 0.0 {
        return None;
    }
    let b5 = 2.0 * r / (a / 2.0 + disc1.sqrt());
    // k_dc line: (b/2)β2 − qβ2² − β5 − r ≥ 0.
    let s = b5 + r;
    let disc2 = b * b / 4.0 - 4.0 * q * s;
    if disc2 < 0.0 {
        return None;
    }
    let b2 = 2.0 * s / (b / 2.0 + disc2.sqrt());
    if rotor {
        let need = c.k * c.k / (2.0 * c.m) * (b5 / c.k_pc + b2 / c.k_dc);
        if c.c3() - r < need {
            return None;
        }
    }
    Some((b5, b2))
}

/// The supremum of {x ∈ \[lo, hi\] : feasible(x)} for a feasible set that is an interval
/// starting at `lo` (`feasible(lo)` assumed).
fn bisect_sup(mut lo: f64, mut hi: f64, feasible: impl Fn(f64) -> bool) -> f64 {
    if feasible(hi) {
        return hi;
    }
    for _ in 0..400 {
        let mid = 0.5 * (lo + hi);
        if mid <= lo || mid >= hi {
            break;
        }
        if feasible(mid) {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    lo
}

/// Golden-section minimum of a convex function on the open interval (lo, hi).
fn golden_min(f: impl Fn(f64) -> f64, lo: f64, hi: f64) -> (f64, f64) {
    let ratio = 0.5 * (5f64.sqrt() - 1.0);
    let (mut a, mut b) = (lo, hi);
    let mut x1 = b - ratio * (b - a);
    let mut x2 = a + ratio * (b - a);
    let (mut f1, mut f2) = (f(x1), f(x2));
    for _ in 0..300 {
        if b - a <= 1e-15 * b.abs().max(a.abs()) {
            break;
        }
        if f1 <= f2 {
            b = x2;
            x2 = x1;
            f2 = f1;
            x1 = b - ratio * (b - a);
            f1 = f(x1);
        } else {
            a = x1;
            x1 = x2;
            f1 = f2;
            x2 = a + ratio * (b - a);
            f2 = f(x2);
        }
    }
    if f1 <= f2 {
        (x1, f1)
    } else {
        (x2, f2)
    }
}

/// The true L2 gain ‖T_{w_u→z}‖∞ of the closed loop on the ideal sliding manifold with
/// exact derivatives, in closed form (certificate spec, "True gain"):
///
/// ```text
/// ρ · sup_ω sqrt( (1 + ω²) / ((k_pc − mω²)² + k_dc²ω²) )
/// ```
///
/// with the peak at ω² = √((m + k_pc)² − k_dc²)/m − 1 when that is positive, else at
/// ω = 0. It does not depend on u0 (erratum E8).
///
/// # Errors
/// Invalid `params` or ρ.
pub fn closed_form_gain(params: &IsmhFjrParams<f64>, rho: f64) -> Result<HinfNorm> {
    let c = Constants::of(params)?;
    require_rho(rho)?;
    let (m, kp, kd) = (c.m, c.k_pc, c.k_dc);
    let f = |u: f64| (1.0 + u) / ((kp - m * u).powi(2) + kd * kd * u);
    let disc = (m + kp).powi(2) - kd * kd;
    let u = if disc > 0.0 {
        (disc.sqrt() / m - 1.0).max(0.0)
    } else {
        0.0
    };
    let value = rho * f(u).sqrt();
    Ok(HinfNorm {
        value,
        peak_frequency: u.sqrt(),
        upper_bound: value,
        evaluation_error: 0.0,
        iterations: 0,
    })
}

/// The closed loop on the ideal sliding manifold as an LTI system w_u → z, z = (u0, ρx)
/// (5 outputs; the u0 row is zero when `hinf_on` is false).
///
/// * [`DerivativeModel::Exact`]: the error system \[35\]–\[36\] with u = u0 + u1eq,
///   A = A_err + B K, K = (0, 0, β6, β4)/(2J) from u0 \[50\], B_w = B⊥ = (0, −1/m, 0, 0)ᵀ.
/// * [`DerivativeModel::Nominal`]: the state the controller actually sees,
///   (x1, x2, x3, x̂4) with x̂4 = x4 + c w_u, c = k_dc/(km); w_u enters through
///   (0, −1/m, −c, 0)ᵀ (certificate spec, last section), u0 = K (x1, x2, x3, x̂4).
///
/// # Errors
/// Invalid `params` or ρ.
pub fn closed_loop_system(
    params: &IsmhFjrParams<f64>,
    rho: f64,
    derivatives: DerivativeModel,
    hinf_on: bool,
) -> Result<StateSpace> {
    let c = Constants::of(params)?;
    require_rho(rho)?;
    let sys = params.error_system();
    let a_err = sys.system_matrix();
    let gain = if hinf_on {
        [0.0, 0.0, c.beta6 / (2.0 * c.j), c.beta4 / (2.0 * c.j)]
    } else {
        [0.0; 4]
    };
    let b = sys.input_matrix(&SVector::zeros(), 0.0);
    let mut a = DMatrix::<f64>::zeros(4, 4);
    for i in 0..4 {
        for jj in 0..4 {
            a[(i, jj)] = a_err[(i, jj)] + b[i] * gain[jj];
        }
    }
    let cw = match derivatives {
        DerivativeModel::Exact => 0.0,
        DerivativeModel::Nominal => c.k_dc / (c.k * c.m),
    };
    let bw = DMatrix::from_column_slice(4, 1, &[0.0, -1.0 / c.m, -cw, 0.0]);
    let mut cz = DMatrix::<f64>::zeros(5, 4);
    for jj in 0..4 {
        cz[(0, jj)] = gain[jj];
        cz[(jj + 1, jj)] = rho;
    }
    StateSpace::new(a, bw, cz, DMatrix::zeros(5, 1))
}

/// ‖T_{w_u→z}‖∞ of [`closed_loop_system`] by [`ismh::hinf::norm::hinf_norm`] (relative
/// accuracy 10⁻¹²).
///
/// # Errors
/// As [`closed_loop_system`]; [`Error::Config`] if the closed loop is not Hurwitz.
pub fn closed_loop_gain(
    params: &IsmhFjrParams<f64>,
    rho: f64,
    derivatives: DerivativeModel,
    hinf_on: bool,
) -> Result<HinfNorm> {
    closed_loop_system(params, rho, derivatives, hinf_on)?.hinf_norm(1e-12)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn golden_and_bisection_helpers() {
        let (x, v) = golden_min(|x| (x - 0.3).powi(2) + 1.0, 0.0, 1.0);
        assert!((x - 0.3).abs() < 1e-7 && (v - 1.0).abs() < 1e-14);
        let s = bisect_sup(0.0, 10.0, |x| x <= 2.5);
        assert!((s - 2.5).abs() < 1e-14);
        assert_eq!(bisect_sup(0.0, 1.0, |_| true), 1.0);
    }

    #[test]
    fn witness_is_strictly_feasible_for_both_tests() {
        let p = IsmhFjrParams::<f64>::paper_sim2();
        for test in [CertificateTest::Exact, CertificateTest::Paper49] {
            let s = smallest_gamma(&p, 2.0, test).unwrap();
            assert!(s.witness.passes(test), "{test:?}: {:?}", s.witness);
            assert!(s.witness.certified);
            assert!(s.witness.epsilon > 0.0);
            assert!(s.witness.gamma > s.smallest_gamma);
        }
    }
}

//! H∞ norm of a stable LTI system (docs/method.md §10), for checking the L2-gain
//! certificates of §3 and the Riccati designs of §11 against the true gain of a
//! linear(ised) closed loop.
//!
//! For ẋ = A x + B_w w, z = C x + D w with A Hurwitz, G(s) = C (sI − A)⁻¹ B_w + D and
//! ‖G‖∞ = sup_ω σ_max(G(jω)) (the L2 gain w → z from x(0) = 0), (10.1).
//!
//! * [`hinf_norm`] — the Hamiltonian iteration of Bruinsma and Steinbuch (1990), a
//!   quadratically convergent refinement of the Boyd–Balakrishnan–Kabamba bisection:
//!   γ > σ_max(D) is a singular value of G(jω) iff jω is an eigenvalue of
//!
//! ```text
//! H(γ) = [ A + B R⁻¹DᵀC          B R⁻¹Bᵀ           ]     R = γ²I − DᵀD          (10.2)
//!        [ −Cᵀ(I + D R⁻¹Dᵀ)C     −(A + B R⁻¹DᵀC)ᵀ ]
//! ```
//!
//!   so γ bounds the norm from above iff H(γ) has no eigenvalue on the imaginary axis.
//!   Each step tests σ_max at every candidate crossing and at the midpoints between
//!   consecutive ones, which raises the lower bound; a final golden-section search
//!   sharpens the peak frequency.
//! * [`frequency_sweep`] — σ_max(G(jω)) on a grid of frequencies, by complex LU solve and
//!   complex SVD; an independent cross-check.
//!
//! ## What is guaranteed
//!
//! The returned [`HinfNorm::value`] is attained, σ_max(G(j·peak_frequency)), so it is a
//! lower bound up to the rounding of one frequency-response evaluation. The
//! [`HinfNorm::upper_bound`] comes from a level γ at which no *candidate* crossing raises
//! σ_max above γ. A computed eigenvalue counts as a candidate when its distance from the
//! imaginary axis is within its own error bound
//! ([`eigen::eigenvalue_error_bound`]: 2·10·2n·ε·‖H‖·κ(λ), κ(λ) its condition number,
//! docs/method.md (10.4)), and it is then located only to within that bound: a candidate
//! whose window is wider than a rounding error is searched over the window (golden
//! section; a window wider than 10⁻³ of its frequency is sampled, at the lightly damped
//! pole frequencies inside it too, then refined). Extra candidates only cost
//! evaluations: the candidates split the frequency axis into intervals on each of which
//! σ_max − γ keeps its sign, and each interval is tested at its midpoint and its ends. A
//! wide window in which σ_max comes within 10⁻⁸ of γ leaves γ undecided, and γ is raised
//! (×4 in its excess) until the crossings separate from the axis. Hence, for the data as
//! given,
//!
//! ```text
//! value ≤ ‖G‖∞ ≤ upper_bound,   upper_bound ≤ value · (1 + 2 rel_tol) for well-conditioned crossings
//! ```
//!
//! and [`HinfNorm::relative_gap`] reports the accuracy reached otherwise (≤ 1.3·10⁻⁸ for
//! rel_tol = 10⁻¹⁰ on stiff systems with ζ = 10⁻³…10⁻⁵ slow modes, docs/method.md §10);
//! rel_tol ≥ 10⁻¹⁴, and all of it up to the first-order validity of the eigenvalue
//! error bounds.
//! Evaluating σ_max(G(jω)) is itself subject to rounding, bounded (pessimistically) by
//! [`HinfNorm::evaluation_error`]: at lightly damped or nearly uncontrollable peaks
//! (ζ = 10⁻⁵, a 10⁻⁶-controllable mode) a frequency sweep — of this or another code —
//! scatters by up to 10⁻⁸ relative around the curve, and the norm of the data cannot
//! be stated more sharply than that. The eigenvalues come from [`eigen::eigenvalues`]
//! (QR iteration with exceptional shifts, balanced, with unbalanced and nalgebra
//! fallbacks), which does not give up on the symmetric spectra of Hamiltonian
//! matrices.
//!
//! These are analysis tools: they allocate ([`DMatrix`]) and are not meant for the
//! simulation loop.
//!
//! # Example
//! ```
//! use ismh::hinf::norm::hinf_norm;
//! use nalgebra::DMatrix;
//!
//! // 1/(s + 2): the norm is 1/2, at ω = 0.
//! let one = |v: f64| DMatrix::from_element(1, 1, v);
//! let norm = hinf_norm(&one(-2.0), &one(1.0), &one(1.0), &one(0.0), 1e-10)?;
//! assert!((norm.value - 0.5).abs() < 1e-12);
//! assert!(norm.value <= norm.upper_bound);
//! assert!(norm.upper_bound <= 0.5 * (1.0 + 2e-10));
//! assert_eq!(norm.peak_frequency, 0.0);
//! # Ok::<(), ismh::Error>(())
//! ```

use nalgebra::{Complex, DMatrix, Dim, Matrix, RawStorage};
use serde::{Deserialize, Serialize};
use thiserror::Error;

use crate::error::{Error, Result};
use crate::hinf::eigen::{self, EigenError};

/// A crossing window located too coarsely by its eigenvalue leaves the level undecided
/// only when σ_max in it comes within this relative band of the level (module docs).
const UNDECIDED_BAND: f64 = 1e-8;

/// Most Hamiltonian eigenvalue problems one norm computation may solve.
const MAX_NORM_ITERATIONS: usize = 200;

/// Why an H∞ norm could not be computed (docs/method.md §10).
#[derive(Clone, Debug, PartialEq, Error)]
pub enum NormError {
    /// A has an eigenvalue with Re λ ≥ 0: the norm is infinite.
    #[error(
        "A is not Hurwitz: eigenvalue {re:.6e} {im:+.6e}j has real part >= 0, so the H∞ norm \
         is infinite (stabilise the loop first)"
    )]
    NotHurwitz {
        /// Real part of the offending eigenvalue.
        re: f64,
        /// Its imaginary part.
        im: f64,
    },
    /// An eigenvalue problem failed (non-finite or extreme data).
    #[error(transparent)]
    Eigen(#[from] EigenError),
    /// The singular value decomposition of G(jω) failed.
    #[error(
        "the singular values of G(jω) at ω = {omega} did not converge (non-finite or extreme \
         data)"
    )]
    SingularValues {
        /// The frequency.
        omega: f64,
    },
    /// The iteration did not prove an upper bound in its step budget.
    #[error(
        "the H∞ norm iteration proved no upper bound in {iterations} steps (lower bound \
         {lower}); loosen rel_tol"
    )]
    NoConvergence {
        /// The lower bound reached.
        lower: f64,
        /// Steps taken.
        iterations: usize,
    },
}

/// The H∞ norm of an LTI system and where it is attained.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct HinfNorm {
    /// ‖G‖∞ = sup_ω σ_max(G(jω)) (an attained value σ_max(G(j·peak_frequency)): a lower
    /// bound).
    pub value: f64,
    /// The frequency ω ≥ 0 (rad/s) of the peak; +∞ when the supremum is σ_max(D) at
    /// ω → ∞ (written `"inf"` in JSON, which has no infinity).
    #[serde(with = "extended_float")]
    pub peak_frequency: f64,
    /// The upper bound proved by the last Hamiltonian test (module docs):
    /// value ≤ ‖G‖∞ ≤ upper_bound, ≤ value·(1 + 2 rel_tol) when the crossings are
    /// well-conditioned ([`HinfNorm::relative_gap`] otherwise).
    pub upper_bound: f64,
    /// The relative accuracy of σ_max(G(jω)) at the peak under the rounding of the data
    /// and of its evaluation: the first-order change under componentwise relative
    /// perturbations of 4n·ε of A, B, C, D (module docs). Any code working in floating
    /// point on these data — a frequency sweep, another norm algorithm — can disagree
    /// with `value` by this much, and a certificate γ must clear the norm by more.
    pub evaluation_error: f64,
    /// Number of Hamiltonian eigenvalue problems solved.
    pub iterations: usize,
}

impl HinfNorm {
    /// (upper_bound − value)/value: the relative accuracy achieved (0 for a zero norm).
    pub fn relative_gap(&self) -> f64 {
        if self.value > 0.0 {
            (self.upper_bound - self.value) / self.value
        } else {
            0.0
        }
    }

    fn zero() -> Self {
        HinfNorm {
            value: 0.0,
            peak_frequency: 0.0,
            upper_bound: 0.0,
            evaluation_error: 0.0,
            iterations: 0,
        }
    }
}

/// Serde for an f64 that may be infinite or NaN: finite values as numbers, the others as
/// the strings `"inf"`, `"-inf"`, `"nan"` (JSON has no infinity; a bare `null` would
/// lose the meaning).
pub mod extended_float {
    use serde::{Deserialize, Deserializer, Serializer};

    #[derive(Deserialize)]
    #[serde(untagged)]
    enum Repr {
        Number(f64),
        Text(String),
    }

    /// Writes `v` (module docs).
    ///
    /// # Errors
    /// The serializer's.
    pub fn serialize<S: Serializer>(v: &f64, s: S) -> Result<S::Ok, S::Error> {
        if v.is_finite() {
            s.serialize_f64(*v)
        } else if v.is_nan() {
            s.serialize_str("nan")
        } else if *v > 0.0 {
            s.serialize_str("inf")
        } else {
            s.serialize_str("-inf")
        }
    }

    /// Reads a number or one of `"inf"`, `"-inf"`, `"nan"`.
    ///
    /// # Errors
    /// Any other string.
    pub fn deserialize<'de, D: Deserializer<'de>>(d: D) -> Result<f64, D::Error> {
        match Repr::deserialize(d)? {
            Repr::Number(v) => Ok(v),
            Repr::Text(t) => match t.as_str() {
                "inf" | "+inf" | "infinity" => Ok(f64::INFINITY),
                "-inf" | "-infinity" => Ok(f64::NEG_INFINITY),
                "nan" => Ok(f64::NAN),
                other => Err(serde::de::Error::custom(format!(
                    "expected a number, \"inf\", \"-inf\" or \"nan\", found \"{other}\""
                ))),
            },
        }
    }
}

/// Any nalgebra matrix (fixed or dynamic size, owned or a view) as a [`DMatrix`]: where
/// the fixed sizes of a design meet the dynamic [`StateSpace`].
pub fn dense<R: Dim, C: Dim, S: RawStorage<f64, R, C>>(m: &Matrix<f64, R, C, S>) -> DMatrix<f64> {
    DMatrix::from_fn(m.nrows(), m.ncols(), |i, j| m[(i, j)])
}

/// The answer of [`StateSpace::norm_test`].
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub enum NormTest {
    /// ‖G‖∞ ≤ level is proved; σ_max(G(jω)) = gain at ω = omega was the largest value
    /// met (a lower bound of the norm).
    Proved {
        /// The frequency.
        omega: f64,
        /// σ_max there.
        gain: f64,
    },
    /// σ_max(G(jω)) = gain > level at ω = omega.
    Refuted {
        /// The frequency.
        omega: f64,
        /// σ_max there.
        gain: f64,
    },
    /// The crossings could not be placed (ill-conditioned Hamiltonian eigenvalues).
    Undecided,
}

/// One Hamiltonian test: the best point found, whether some crossing window was too
/// wide to decide, and the candidate frequencies (with 0).
struct Probe {
    best: (f64, f64),
    unresolved: bool,
    points: Vec<f64>,
}

/// A candidate imaginary-axis eigenvalue jω of H(γ), located to within ±radius.
struct Crossing {
    omega: f64,
    radius: f64,
}

/// A continuous-time LTI system ẋ = A x + B w, z = C x + D w.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct StateSpace {
    /// A (n × n).
    pub a: DMatrix<f64>,
    /// B (n × m).
    pub b: DMatrix<f64>,
    /// C (p × n).
    pub c: DMatrix<f64>,
    /// D (p × m).
    pub d: DMatrix<f64>,
}

impl StateSpace {
    /// The checks of [`StateSpace::new`] again, for a value built from its public fields:
    /// every computation starts with them, so mismatched sizes are an error, never a panic.
    fn checked(&self) -> Result<()> {
        StateSpace::new(
            self.a.clone(),
            self.b.clone(),
            self.c.clone(),
            self.d.clone(),
        )
        .map(|_| ())
    }

    /// Checks dimensions and finiteness.
    ///
    /// # Errors
    /// [`Error::DimensionMismatch`] when the sizes do not fit, [`Error::InvalidParameter`]
    /// for a non-finite entry.
    pub fn new(a: DMatrix<f64>, b: DMatrix<f64>, c: DMatrix<f64>, d: DMatrix<f64>) -> Result<Self> {
        let n = a.nrows();
        let checks = [
            ("columns of A", n, a.ncols()),
            ("rows of B", n, b.nrows()),
            ("columns of C", n, c.ncols()),
            ("rows of D (= rows of C)", c.nrows(), d.nrows()),
            ("columns of D (= columns of B)", b.ncols(), d.ncols()),
        ];
        for (what, expected, found) in checks {
            if expected != found {
                return Err(Error::DimensionMismatch {
                    what: what.into(),
                    expected,
                    found,
                });
            }
        }
        for (name, m) in [("A", &a), ("B", &b), ("C", &c), ("D", &d)] {
            if let Some((k, v)) = m.iter().enumerate().find(|(_, v)| !v.is_finite()) {
                return Err(Error::invalid(
                    format!("{name}[{}][{}]", k % m.nrows(), k / m.nrows()),
                    *v,
                    "finite",
                ));
            }
        }
        Ok(StateSpace { a, b, c, d })
    }

    /// The eigenvalues of A (the poles).
    ///
    /// # Errors
    /// [`NormError::Eigen`] when the eigenvalue iteration does not converge.
    pub fn poles(&self) -> Result<Vec<Complex<f64>>> {
        Ok(eigen::eigenvalues(&self.a, "A").map_err(NormError::from)?)
    }

    /// Fails unless every pole has a negative real part.
    ///
    /// # Errors
    /// [`NormError::NotHurwitz`] naming the first pole with Re λ ≥ 0.
    pub fn require_hurwitz(&self) -> Result<()> {
        self.checked()?;
        match self.poles()?.into_iter().find(|p| p.re >= 0.0) {
            Some(p) => Err(NormError::NotHurwitz { re: p.re, im: p.im }.into()),
            None => Ok(()),
        }
    }

    /// The poles with their error bounds ([`eigen::eigenvalue_error_bound`] on the
    /// balanced A): the system is *certifiably* stable when Re λ + bound < 0 for every
    /// pole, the stability margin of the Riccati certificates (docs/method.md §11).
    ///
    /// # Errors
    /// [`NormError::Eigen`].
    pub fn poles_with_error_bounds(&self) -> Result<Vec<(Complex<f64>, f64)>> {
        let balanced = crate::hinf::eigen::balanced(&self.a).unwrap_or_else(|| self.a.clone());
        Ok(self
            .poles()?
            .into_iter()
            .map(|p| (p, eigen::eigenvalue_error_bound(&balanced, p)))
            .collect())
    }

    /// G(jω) = C (jωI − A)⁻¹ B + D.
    ///
    /// # Errors
    /// [`Error::Singular`] when jω is an eigenvalue of A.
    pub fn frequency_response(&self, omega: f64) -> Result<DMatrix<Complex<f64>>> {
        self.checked()?;
        let n = self.a.nrows();
        let to_c = |m: &DMatrix<f64>| m.map(|v| Complex::new(v, 0.0));
        let mut shifted = -to_c(&self.a);
        for i in 0..n {
            shifted[(i, i)] += Complex::new(0.0, omega);
        }
        let x = shifted
            .lu()
            .solve(&to_c(&self.b))
            .ok_or_else(|| Error::Singular {
                what: format!("jωI − A at ω = {omega}"),
                t: 0.0,
                hint: "jω is a pole of the system; the frequency response is unbounded".into(),
            })?;
        Ok(to_c(&self.c) * x + to_c(&self.d))
    }

    /// σ_max(G(jω)).
    ///
    /// # Errors
    /// As [`StateSpace::frequency_response`]; [`NormError::SingularValues`] if the SVD
    /// fails.
    pub fn gain_at(&self, omega: f64) -> Result<f64> {
        Ok(max_singular_value(self.frequency_response(omega)?)
            .ok_or(NormError::SingularValues { omega })?)
    }

    /// ‖G‖∞ by the Bruinsma–Steinbuch iteration with the guarantees of the module docs;
    /// see [`hinf_norm`].
    ///
    /// # Errors
    /// As [`hinf_norm`].
    pub fn hinf_norm(&self, rel_tol: f64) -> Result<HinfNorm> {
        self.require_hurwitz()?;
        crate::error::require_positive("hinf_norm.rel_tol", rel_tol)?;
        let rel_tol = rel_tol.max(1e-14);
        if self.c.nrows() == 0 || self.b.ncols() == 0 {
            return Ok(HinfNorm::zero());
        }
        let (mut lower, mut peak) = self.initial_lower_bound()?;
        if lower == 0.0 {
            return Ok(HinfNorm::zero());
        }
        let mut iterations = 0;
        let mut points;
        let mut gamma = lower * (1.0 + 2.0 * rel_tol);
        let mut step = 2.0 * rel_tol;
        let level = loop {
            if iterations >= MAX_NORM_ITERATIONS {
                return Err(NormError::NoConvergence { lower, iterations }.into());
            }
            iterations += 1;
            let probe = self.probe(gamma, (peak, lower))?;
            points = probe.points;
            (peak, lower) = probe.best;
            if lower > gamma {
                // A crossing interval was found: a new level just above it.
                step = 2.0 * rel_tol;
                gamma = lower * (1.0 + step);
            } else if probe.unresolved {
                // Eigenvalues too ill-conditioned to place the crossings: γ is not proved;
                // try a higher level, where they separate from the axis (module docs).
                step *= 4.0;
                gamma = lower * (1.0 + step);
            } else {
                break gamma;
            }
        };
        // Sharpen the peak between the candidates around it (golden section on σ_max).
        let left = points
            .iter()
            .copied()
            .filter(|w| *w < peak)
            .reduce(f64::max);
        let right = points
            .iter()
            .copied()
            .filter(|w| *w > peak)
            .reduce(f64::min);
        if let (Some(lo), Some(hi)) = (left, right) {
            let (w, g) = self.golden_peak(lo, hi)?;
            if g > lower {
                lower = g;
                peak = w;
            }
        }
        // σ_max(G(jω)) itself is only known to the accuracy of the solve with jωI − A
        // (module docs): reported, as the limit of any comparison with another code.
        let evaluation_error = self.evaluation_error(peak, lower)?;
        Ok(HinfNorm {
            value: lower,
            peak_frequency: peak,
            upper_bound: level.max(lower),
            evaluation_error,
            iterations,
        })
    }

    /// The first-order relative change of σ_max(G(jω)) = `value` under componentwise
    /// relative perturbations of size 4n·ε of A (with jω), B, C and D — the rounding of
    /// the data and of the LU solve: with the top singular pair (u, v) of G,
    /// y = (jωI − A)⁻ᴴCᴴu and q = (jωI − A)⁻¹Bv,
    /// e = 4n·ε·(|y|ᵀ|jωI − A||q| + |u|ᵀ|C||q| + |y|ᵀ|B||v| + |u|ᵀ|D||v|)/value. 0 at
    /// ω = ∞, where G = D exactly.
    ///
    /// # Errors
    /// [`NormError::SingularValues`] when jω is a pole or a decomposition fails.
    pub fn evaluation_error(&self, omega: f64, value: f64) -> Result<f64> {
        let n = self.a.nrows();
        if !omega.is_finite() || n == 0 || value <= 0.0 {
            return Ok(0.0);
        }
        let c = |m: &DMatrix<f64>| m.map(|v| Complex::new(v, 0.0));
        let mut shifted = -c(&self.a);
        for i in 0..n {
            shifted[(i, i)] += Complex::new(0.0, omega);
        }
        let fail = NormError::SingularValues { omega };
        let lu = shifted.clone().lu();
        let x = lu.solve(&c(&self.b)).ok_or(fail.clone())?;
        let g = c(&self.c) * &x + c(&self.d);
        let svd =
            nalgebra::SVD::try_new(g, true, true, f64::EPSILON, 10_000).ok_or(fail.clone())?;
        let (Some(u), Some(v_t)) = (svd.u, svd.v_t) else {
            return Err(fail.into());
        };
        let top = svd.singular_values.imax();
        let u1 = u.column(top).into_owned();
        let v1 = v_t.row(top).adjoint();
        let q = &x * &v1;
        let y = shifted
            .adjoint()
            .lu()
            .solve(&(c(&self.c).adjoint() * &u1))
            .ok_or(fail)?;
        let abs_v = |m: &nalgebra::DVector<Complex<f64>>| m.map(|z| z.norm());
        let abs_m = |m: &DMatrix<Complex<f64>>| m.map(|z| z.norm());
        let (ay, aq, au, av) = (abs_v(&y), abs_v(&q), abs_v(&u1), abs_v(&v1));
        let (ac, ab, ad) = (self.c.abs(), self.b.abs(), self.d.abs());
        let sensitivity = ay.dot(&(abs_m(&shifted) * &aq))
            + au.dot(&(&ac * &aq))
            + ay.dot(&(&ab * &av))
            + au.dot(&(&ad * &av));
        Ok(4.0 * n as f64 * f64::EPSILON * sensitivity / value)
    }

    /// Whether ‖G‖∞ ≤ `level`, by one Hamiltonian test at that level (docs/method.md
    /// §10): [`NormTest::Proved`] when no candidate crossing raises σ_max above it (up to
    /// the eigenvalue error bounds of the module docs),
    /// [`NormTest::Refuted`] with a frequency where σ_max exceeds it,
    /// [`NormTest::Undecided`] when the Hamiltonian eigenvalues are too ill-conditioned
    /// to place the crossings. Cheaper than [`StateSpace::hinf_norm`] when only a bound
    /// is needed (the certificates of §11).
    ///
    /// # Errors
    /// As [`StateSpace::hinf_norm`]; `level` must be > σ_max(D) and finite.
    pub fn norm_test(&self, level: f64) -> Result<NormTest> {
        self.require_hurwitz()?;
        crate::error::require_positive("norm_test.level", level)?;
        if self.c.nrows() == 0 || self.b.ncols() == 0 {
            return Ok(NormTest::Proved {
                omega: 0.0,
                gain: 0.0,
            });
        }
        let (lower, at) = self.initial_lower_bound()?;
        if lower > level {
            return Ok(NormTest::Refuted {
                omega: at,
                gain: lower,
            });
        }
        let probe = self.probe(level, (at, lower))?;
        Ok(if probe.best.1 > level {
            NormTest::Refuted {
                omega: probe.best.0,
                gain: probe.best.1,
            }
        } else if probe.unresolved {
            NormTest::Undecided
        } else {
            NormTest::Proved {
                omega: probe.best.0,
                gain: probe.best.1,
            }
        })
    }

    /// One Hamiltonian test at level γ: 0 and every candidate crossing, ascending
    /// (σ_max − γ keeps its sign between two consecutive points, so testing each point
    /// and each midpoint finds every interval where σ_max > γ, module docs), each
    /// candidate known only to within a window searched over the window; the best
    /// (ω, σ_max) found, starting from `best`.
    fn probe(&self, gamma: f64, mut best: (f64, f64)) -> Result<Probe> {
        let candidates = self.crossing_candidates(gamma)?;
        let mut points = vec![0.0];
        points.extend(candidates.iter().map(|c| c.omega));
        points.sort_by(f64::total_cmp);
        points.dedup();
        for pair in points.windows(2) {
            for w in [0.5 * (pair[0] + pair[1]), pair[1]] {
                let g = self.gain_at(w)?;
                if g > best.1 {
                    best = (w, g);
                }
            }
        }
        // A wide window leaves γ undecided only where σ_max comes close to γ in it: a
        // crossing there would need a spike between the samples, and spikes sit at
        // near-axis eigenvalues, which are tested points themselves.
        let mut unresolved = false;
        for c in candidates.iter().filter(|c| c.radius > 1e-9 * c.omega) {
            let (lo, hi) = ((c.omega - c.radius).max(0.0), c.omega + c.radius);
            let wide = c.radius > 1e-3 * hi;
            let (w, g) = if wide {
                self.sampled_peak(lo, hi)?
            } else {
                self.golden_peak(lo, hi)?
            };
            unresolved |= wide && g * (1.0 + UNDECIDED_BAND) > gamma;
            if g > best.1 {
                best = (w, g);
            }
        }
        Ok(Probe {
            best,
            unresolved,
            points,
        })
    }

    /// max{σ_max(D), σ_max(G(jω))} over ω = 0 and the pole frequencies |p| and |Im p|
    /// (with a coarse sweep when all of these vanish), and where it is attained.
    fn initial_lower_bound(&self) -> Result<(f64, f64)> {
        let sigma_d = if self.d.is_empty() {
            0.0
        } else {
            max_singular_value(self.d.map(|v| Complex::new(v, 0.0))).ok_or(
                NormError::SingularValues {
                    omega: f64::INFINITY,
                },
            )?
        };
        let mut best = (f64::INFINITY, sigma_d);
        let mut candidates = vec![0.0];
        for p in self.poles()? {
            candidates.push(p.norm());
            if p.im > 0.0 {
                candidates.push(p.im);
            }
        }
        for w in candidates {
            let g = self.gain_at(w)?;
            if g > best.1 || (g >= best.1 && best.0.is_infinite()) {
                best = (w, g);
            }
        }
        if best.1 == 0.0 {
            // G vanishes at these frequencies: look for any gain on a coarse sweep.
            for k in -40..=40 {
                let w = 10f64.powf(k as f64 / 8.0);
                let g = self.gain_at(w)?;
                if g > best.1 {
                    best = (w, g);
                }
            }
        }
        Ok((best.1, best.0))
    }

    /// H(γ) of (10.2).
    fn hamiltonian(&self, gamma: f64) -> Result<DMatrix<f64>> {
        let n = self.a.nrows();
        let m_in = self.b.ncols();
        let (a, b, c, d) = (&self.a, &self.b, &self.c, &self.d);
        let r = DMatrix::<f64>::identity(m_in, m_in) * (gamma * gamma) - d.transpose() * d;
        let r_inv = r.try_inverse().ok_or_else(|| Error::Singular {
            what: "γ²I − DᵀD".into(),
            t: 0.0,
            hint: "γ equals a singular value of D".into(),
        })?;
        let a_h = a + b * &r_inv * d.transpose() * c;
        let p_out = c.nrows();
        let mut h = DMatrix::<f64>::zeros(2 * n, 2 * n);
        h.view_mut((0, 0), (n, n)).copy_from(&a_h);
        h.view_mut((0, n), (n, n))
            .copy_from(&(b * &r_inv * b.transpose()));
        h.view_mut((n, 0), (n, n)).copy_from(
            &(-(c.transpose()
                * (DMatrix::identity(p_out, p_out) + d * &r_inv * d.transpose())
                * c)),
        );
        h.view_mut((n, n), (n, n)).copy_from(&(-a_h.transpose()));
        Ok(h)
    }

    /// The eigenvalues of H(γ) that may lie on the imaginary axis — |Re λ| within the
    /// eigenvalue's error estimate (module docs) — as frequencies with that error.
    fn crossing_candidates(&self, gamma: f64) -> Result<Vec<Crossing>> {
        let h = self.hamiltonian(gamma)?;
        let h = crate::hinf::eigen::balanced(&h).unwrap_or(h);
        let backward = eigen::backward_error(&h);
        let mut out = Vec::new();
        for l in eigen::eigenvalues(&h, "the Hamiltonian matrix (10.2)").map_err(NormError::from)? {
            if l.im < 0.0 {
                continue;
            }
            let re = l.re.abs();
            let radius = if re <= 1e-10 * l.norm() + backward {
                re.max(backward)
            } else {
                // Every eigenvalue has |λ| ≤ ‖H‖: no window need reach beyond it.
                let error = eigen::eigenvalue_error_bound(&h, l).min(h.norm());
                if error.is_nan() || re > error {
                    continue;
                }
                error
            };
            // The true eigenvalue jω lies within `radius` of λ, so ω within
            // Im λ ± radius (a real λ near 0: ω ∈ [0, radius]).
            out.push(Crossing {
                omega: l.im,
                radius,
            });
        }
        Ok(out)
    }

    /// The largest σ_max(G(jω)) on \[lo, hi\] over 64 logarithmically spaced samples
    /// (from hi·10⁻⁶ when lo is smaller) and, for every pole p of A with Im p in the
    /// window, 33 samples across Im p ± 8|Re p| (where a lightly damped pole puts a
    /// peak narrower than the logarithmic spacing); the best sample refined by golden
    /// section between its neighbours: for windows too wide for σ_max to be unimodal in
    /// them.
    fn sampled_peak(&self, lo: f64, hi: f64) -> Result<(f64, f64)> {
        let start = lo.max(hi * 1e-6);
        let ratio = (hi / start).powf(1.0 / 63.0);
        let mut grid: Vec<f64> = (0..64).map(|k| start * ratio.powi(k)).collect();
        grid.push(lo);
        for p in self.poles()? {
            if p.im > 0.0 && p.im >= lo && p.im <= hi {
                let width = 8.0 * p.re.abs();
                grid.extend(
                    (-16..=16)
                        .map(|k| p.im + width * k as f64 / 16.0)
                        .filter(|w| (lo..=hi).contains(w)),
                );
            }
        }
        grid.sort_by(f64::total_cmp);
        grid.dedup();
        let mut best = (lo, f64::NEG_INFINITY);
        let mut at = 0;
        for (k, &w) in grid.iter().enumerate() {
            let g = self.gain_at(w)?;
            if g > best.1 {
                (best, at) = ((w, g), k);
            }
        }
        let left = grid[at.saturating_sub(1)];
        let right = grid[(at + 1).min(grid.len() - 1)];
        let refined = self.golden_peak(left, right)?;
        Ok(if refined.1 > best.1 { refined } else { best })
    }

    /// Maximises σ_max(G(jω)) on \[lo, hi\] by golden section.
    fn golden_peak(&self, lo: f64, hi: f64) -> Result<(f64, f64)> {
        let ratio = 0.5 * (5f64.sqrt() - 1.0);
        let (mut a, mut b) = (lo, hi);
        let mut x1 = b - ratio * (b - a);
        let mut x2 = a + ratio * (b - a);
        let (mut f1, mut f2) = (self.gain_at(x1)?, self.gain_at(x2)?);
        for _ in 0..200 {
            if (b - a) <= 1e-13 * b.abs().max(1e-300) {
                break;
            }
            if f1 > f2 {
                b = x2;
                x2 = x1;
                f2 = f1;
                x1 = b - ratio * (b - a);
                f1 = self.gain_at(x1)?;
            } else {
                a = x1;
                x1 = x2;
                f1 = f2;
                x2 = a + ratio * (b - a);
                f2 = self.gain_at(x2)?;
            }
        }
        Ok(if f1 > f2 { (x1, f1) } else { (x2, f2) })
    }
}

/// ‖G‖∞ of ẋ = A x + B_w w, z = C x + D w for Hurwitz A, to relative accuracy
/// 2·`rel_tol` (`rel_tol` clamped to ≥ 1e-14), by the Bruinsma–Steinbuch Hamiltonian
/// iteration with the guarantees of the module docs (docs/method.md §10).
///
/// # Errors
/// [`Error::DimensionMismatch`] for inconsistent sizes, [`Error::InvalidParameter`] for a
/// non-finite entry or `rel_tol` ≤ 0, [`NormError::NotHurwitz`] naming the eigenvalue,
/// [`NormError::Eigen`] when an eigenvalue iteration fails.
pub fn hinf_norm(
    a: &DMatrix<f64>,
    bw: &DMatrix<f64>,
    c: &DMatrix<f64>,
    d: &DMatrix<f64>,
    rel_tol: f64,
) -> Result<HinfNorm> {
    StateSpace::new(a.clone(), bw.clone(), c.clone(), d.clone())?.hinf_norm(rel_tol)
}

/// (ω, σ_max(G(jω))) for each ω of `omegas`, with G(jω) = C (jωI − A)⁻¹ B_w + D in
/// complex arithmetic: an independent cross-check of [`hinf_norm`].
///
/// # Errors
/// As [`hinf_norm`] (A must be Hurwitz).
pub fn frequency_sweep(
    a: &DMatrix<f64>,
    bw: &DMatrix<f64>,
    c: &DMatrix<f64>,
    d: &DMatrix<f64>,
    omegas: &[f64],
) -> Result<Vec<(f64, f64)>> {
    let sys = StateSpace::new(a.clone(), bw.clone(), c.clone(), d.clone())?;
    sys.require_hurwitz()?;
    omegas.iter().map(|&w| Ok((w, sys.gain_at(w)?))).collect()
}

/// The largest singular value of a complex matrix; `None` when the SVD fails.
fn max_singular_value(m: DMatrix<Complex<f64>>) -> Option<f64> {
    if m.is_empty() {
        return Some(0.0);
    }
    if m.iter().any(|v| !(v.re.is_finite() && v.im.is_finite())) {
        return None;
    }
    let svd = nalgebra::SVD::try_new(m, false, false, f64::EPSILON, 10_000)?;
    Some(svd.singular_values.iter().copied().fold(0.0, f64::max))
}

#[cfg(test)]
mod tests {
    /// A value built from the public fields with sizes that do not fit is refused by
    /// every computation (it used to panic inside the LU solve).
    #[test]
    fn mismatched_public_fields_are_an_error_not_a_panic() {
        let sys = StateSpace {
            a: DMatrix::from_element(2, 2, -1.0),
            b: DMatrix::from_element(3, 1, 1.0),
            c: DMatrix::from_element(1, 2, 1.0),
            d: DMatrix::zeros(1, 1),
        };
        assert!(sys.gain_at(1.0).is_err());
        assert!(sys.hinf_norm(1e-9).is_err());
    }

    use super::*;

    fn m(rows: usize, cols: usize, v: &[f64]) -> DMatrix<f64> {
        DMatrix::from_row_slice(rows, cols, v)
    }

    #[test]
    fn first_order_peak_is_at_dc() {
        let n = hinf_norm(
            &m(1, 1, &[-3.0]),
            &m(1, 1, &[1.0]),
            &m(1, 1, &[1.0]),
            &m(1, 1, &[0.0]),
            1e-10,
        )
        .unwrap();
        assert!((n.value - 1.0 / 3.0).abs() < 1e-12, "{n:?}");
        assert_eq!(n.peak_frequency, 0.0);
        assert!(n.upper_bound >= n.value && n.upper_bound <= n.value * (1.0 + 1e-9));
    }

    #[test]
    fn lightly_damped_second_order_peak_matches_the_closed_form() {
        for (wn, zeta) in [(2.0, 0.05), (10.0, 0.2), (0.5, 0.6)] {
            // ω_n²/(s² + 2ζω_n s + ω_n²) in controllable form.
            let a = m(2, 2, &[0.0, 1.0, -wn * wn, -2.0 * zeta * wn]);
            let b = m(2, 1, &[0.0, 1.0]);
            let c = m(1, 2, &[wn * wn, 0.0]);
            let d = m(1, 1, &[0.0]);
            let n = hinf_norm(&a, &b, &c, &d, 1e-12).unwrap();
            let value = 1.0 / (2.0 * zeta * (1.0 - zeta * zeta).sqrt());
            let freq = wn * (1.0 - 2.0 * zeta * zeta).sqrt();
            assert!((n.value - value).abs() < 1e-10 * value, "{n:?} vs {value}");
            assert!(
                (n.peak_frequency - freq).abs() < 1e-6 * freq,
                "{n:?} vs {freq}"
            );
            let sweep = frequency_sweep(&a, &b, &c, &d, &[freq]).unwrap();
            assert!((sweep[0].1 - value).abs() < 1e-10 * value);
        }
    }

    #[test]
    fn mimo_with_feedthrough_matches_a_dense_sweep() {
        let a = m(3, 3, &[-1.0, 2.0, 0.0, -2.0, -1.0, 0.5, 0.0, 0.3, -4.0]);
        let b = m(3, 2, &[1.0, 0.0, 0.0, 1.0, 0.5, -0.5]);
        let c = m(2, 3, &[1.0, 0.0, 1.0, 0.0, 2.0, 0.0]);
        let d = m(2, 2, &[0.1, 0.0, 0.0, 0.2]);
        let n = hinf_norm(&a, &b, &c, &d, 1e-10).unwrap();
        let omegas: Vec<f64> = (0..=20_000).map(|k| k as f64 * 5e-4).collect();
        let best = frequency_sweep(&a, &b, &c, &d, &omegas)
            .unwrap()
            .into_iter()
            .fold(0.0, |acc: f64, (_, g)| acc.max(g));
        assert!(n.value >= best - 1e-12, "{n:?} vs {best}");
        assert!((n.value - best) < 1e-6 * best, "{n:?} vs {best}");
    }

    #[test]
    fn feedthrough_dominated_peak_is_at_infinity() {
        // G = 1/(s+1) − 2·... : D = 3 with a small dynamic part, sup at ω → ∞? Use
        // G(s) = 3 − 1/(s + 1): |G(jω)| rises from 2 to 3.
        let n = hinf_norm(
            &m(1, 1, &[-1.0]),
            &m(1, 1, &[1.0]),
            &m(1, 1, &[-1.0]),
            &m(1, 1, &[3.0]),
            1e-10,
        )
        .unwrap();
        assert!((n.value - 3.0).abs() < 1e-9, "{n:?}");
        assert!(
            n.peak_frequency.is_infinite() || n.peak_frequency > 1e4,
            "{n:?}"
        );
    }

    #[test]
    fn unstable_or_inconsistent_systems_are_errors() {
        let err = hinf_norm(
            &m(2, 2, &[0.0, 1.0, 2.0, -1.0]),
            &m(2, 1, &[0.0, 1.0]),
            &m(1, 2, &[1.0, 0.0]),
            &m(1, 1, &[0.0]),
            1e-8,
        )
        .unwrap_err();
        assert!(err.to_string().contains("not Hurwitz"), "{err}");
        let err = hinf_norm(
            &m(2, 2, &[-1.0, 0.0, 0.0, -1.0]),
            &m(1, 1, &[1.0]),
            &m(1, 2, &[1.0, 0.0]),
            &m(1, 1, &[0.0]),
            1e-8,
        )
        .unwrap_err();
        assert!(matches!(err, Error::DimensionMismatch { .. }), "{err}");
    }
}

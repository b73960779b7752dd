//! H∞ norm of a stable LTI system, for checking the L2-gain certificates of spec §3
//! against the true gain of a linear(ised) closed loop.
//!
//! For ẋ = A x + B_w w, z = C x + D w with A Hurwitz, G(s) = C (sI − A)⁻¹ B_w + D and
//! ‖G‖∞ = sup_ω σ_max(G(jω)) (the L2 gain w → z from x(0) = 0).
//!
//! * [`hinf_norm`] — the two-step Hamiltonian iteration of Bruinsma and Steinbuch (1990),
//!   a quadratically convergent refinement of the Boyd–Balakrishnan–Kabamba bisection:
//!   γ > σ_max(D) is a singular value of G(jω) iff jω is an eigenvalue of
//!
//! ```text
//! H(γ) = [ A + B R⁻¹DᵀC          B R⁻¹Bᵀ           ]     R = γ²I − DᵀD
//!        [ −Cᵀ(I + D R⁻¹Dᵀ)C     −(A + B R⁻¹DᵀC)ᵀ ]
//! ```
//!
//!   so γ bounds the norm from above iff H(γ) has no eigenvalue on the imaginary axis.
//!   Each step evaluates σ_max at the midpoints between consecutive imaginary
//!   eigenvalues, which raises the lower bound; a final golden-section search sharpens
//!   the peak frequency.
//! * [`frequency_sweep`] — σ_max(G(jω)) on a grid of frequencies, by complex LU solve and
//!   complex SVD; an independent cross-check.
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
//! assert_eq!(norm.peak_frequency, 0.0);
//! # Ok::<(), ismh::Error>(())
//! ```

use nalgebra::{Complex, DMatrix};
use serde::{Deserialize, Serialize};

use crate::error::{Error, Result};

/// The H∞ norm of an LTI system and where it is attained.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct HinfNorm {
    /// ‖G‖∞ = sup_ω σ_max(G(jω)) (an attained value σ_max(G(j·peak_frequency))).
    pub value: f64,
    /// The frequency ω ≥ 0 (rad/s) of the peak; +∞ when the supremum is σ_max(D) at
    /// ω → ∞.
    pub peak_frequency: f64,
    /// The upper bound proved by the last Hamiltonian test (no imaginary eigenvalue):
    /// value ≤ ‖G‖∞ ≤ upper_bound.
    pub upper_bound: f64,
    /// Number of Hamiltonian eigenvalue problems solved.
    pub iterations: usize,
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
    /// [`Error::Config`] when the eigenvalue iteration does not converge.
    pub fn poles(&self) -> Result<Vec<Complex<f64>>> {
        eigenvalues(&self.a, "A")
    }

    /// Fails unless every pole has a negative real part.
    ///
    /// # Errors
    /// [`Error::Config`] naming the first pole with Re λ ≥ 0.
    pub fn require_hurwitz(&self) -> Result<()> {
        for p in self.poles()? {
            if p.re >= 0.0 {
                return Err(Error::Config(format!(
                    "A is not Hurwitz: eigenvalue {:.6e} {:+.6e}j has real part >= 0, so the \
                     H∞ norm is infinite (stabilise the loop first)",
                    p.re, p.im
                )));
            }
        }
        Ok(())
    }

    /// G(jω) = C (jωI − A)⁻¹ B + D.
    ///
    /// # Errors
    /// [`Error::Singular`] when jω is an eigenvalue of A.
    pub fn frequency_response(&self, omega: f64) -> Result<DMatrix<Complex<f64>>> {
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
    /// As [`StateSpace::frequency_response`]; [`Error::Config`] if the SVD fails.
    pub fn gain_at(&self, omega: f64) -> Result<f64> {
        max_singular_value(self.frequency_response(omega)?)
    }

    /// ‖G‖∞ by the Bruinsma–Steinbuch iteration; see [`hinf_norm`].
    ///
    /// # Errors
    /// As [`hinf_norm`].
    pub fn hinf_norm(&self, rel_tol: f64) -> Result<HinfNorm> {
        self.require_hurwitz()?;
        crate::error::require_positive("hinf_norm.rel_tol", rel_tol)?;
        let rel_tol = rel_tol.max(1e-14);
        let (p_out, m_in) = (self.c.nrows(), self.b.ncols());
        if p_out == 0 || m_in == 0 {
            return Ok(HinfNorm {
                value: 0.0,
                peak_frequency: 0.0,
                upper_bound: 0.0,
                iterations: 0,
            });
        }
        let sigma_d = if self.d.is_empty() {
            0.0
        } else {
            max_singular_value(self.d.map(|v| Complex::new(v, 0.0)))?
        };
        // Initial lower bound: ω = 0, ω = ∞ and the "most resonant" pole frequency.
        let poles = self.poles()?;
        let mut lower = sigma_d;
        let mut peak = f64::INFINITY;
        let mut candidates = vec![0.0];
        let resonant = poles
            .iter()
            .filter(|p| p.im.abs() > 0.0)
            .max_by(|x, y| {
                let score = |p: &Complex<f64>| (p.im / p.re).abs() / p.norm();
                score(x).total_cmp(&score(y))
            })
            .map(|p| p.norm())
            .or_else(|| poles.iter().map(|p| p.norm()).reduce(f64::min));
        candidates.extend(resonant);
        for w in candidates {
            let g = self.gain_at(w)?;
            if g > lower || (g >= lower && peak.is_infinite()) {
                lower = g;
                peak = w;
            }
        }
        if lower == 0.0 {
            // G ≡ 0 at these frequencies: fall back to a coarse sweep to find any gain.
            for k in -40..=40 {
                let w = 10f64.powf(k as f64 / 8.0);
                let g = self.gain_at(w)?;
                if g > lower {
                    lower = g;
                    peak = w;
                }
            }
            if lower == 0.0 {
                return Ok(HinfNorm {
                    value: 0.0,
                    peak_frequency: 0.0,
                    upper_bound: 0.0,
                    iterations: 0,
                });
            }
        }
        let mut bracket: Option<(f64, f64)> = None;
        let mut iterations = 0;
        let upper;
        loop {
            if iterations >= 200 {
                return Err(Error::Config(format!(
                    "H∞ norm iteration did not converge in 200 steps (bounds {lower} .. ?)"
                )));
            }
            let gamma = lower * (1.0 + 2.0 * rel_tol);
            iterations += 1;
            let crossings = self.imaginary_axis_crossings(gamma)?;
            if crossings.is_empty() {
                upper = gamma;
                break;
            }
            // σ_max exceeds γ between consecutive crossings; test the midpoints.
            let mut points = crossings;
            if points.len() % 2 == 1 {
                points.insert(0, 0.0);
            }
            let mut improved = false;
            for pair in points.windows(2) {
                let mid = 0.5 * (pair[0] + pair[1]);
                let g = self.gain_at(mid)?;
                if g > lower {
                    lower = g;
                    peak = mid;
                    bracket = Some((pair[0], pair[1]));
                    improved = true;
                }
            }
            if !improved {
                // Crossings that raise no midpoint are numerical: γ is an upper bound up to
                // the eigenvalue accuracy.
                upper = gamma;
                break;
            }
        }
        // Sharpen the peak frequency inside the last bracket (golden section on σ_max).
        if let Some((lo, hi)) = bracket {
            let (w, g) = self.golden_peak(lo, hi)?;
            if g > lower {
                lower = g;
                peak = w;
            }
        }
        Ok(HinfNorm {
            value: lower,
            peak_frequency: peak,
            upper_bound: upper.max(lower),
            iterations,
        })
    }

    /// The frequencies ω ≥ 0, ascending, where jω is an eigenvalue of H(γ).
    fn imaginary_axis_crossings(&self, gamma: f64) -> Result<Vec<f64>> {
        let n = self.a.nrows();
        let m_in = self.b.ncols();
        let (a, b, c, d) = (&self.a, &self.b, &self.c, &self.d);
        let r = DMatrix::<f64>::identity(m_in, m_in) * (gamma * gamma) - d.transpose() * d;
        let r_inv = r.clone().try_inverse().ok_or_else(|| Error::Singular {
            what: "γ²I − DᵀD".into(),
            t: 0.0,
            hint: "γ equals a singular value of D".into(),
        })?;
        let a_h = a + b * &r_inv * d.transpose() * c;
        let top_right = b * &r_inv * b.transpose();
        let p_out = c.nrows();
        let bottom_left =
            -(c.transpose() * (DMatrix::identity(p_out, p_out) + d * &r_inv * d.transpose()) * c);
        let mut h = DMatrix::<f64>::zeros(2 * n, 2 * n);
        h.view_mut((0, 0), (n, n)).copy_from(&a_h);
        h.view_mut((0, n), (n, n)).copy_from(&top_right);
        h.view_mut((n, 0), (n, n)).copy_from(&bottom_left);
        h.view_mut((n, n), (n, n)).copy_from(&(-a_h.transpose()));
        nalgebra::linalg::balancing::balance_parlett_reinsch(&mut h);
        let scale = h.norm().max(f64::MIN_POSITIVE);
        let mut out: Vec<f64> = eigenvalues(&h, "the Hamiltonian matrix")?
            .into_iter()
            .filter(|l| l.im >= 0.0 && l.re.abs() <= 1e-7 * l.norm() + 1e-13 * scale)
            .map(|l| l.im)
            .collect();
        out.sort_by(f64::total_cmp);
        out.dedup_by(|x, y| (*x - *y).abs() <= 1e-12 * x.abs().max(1.0));
        Ok(out)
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

/// ‖G‖∞ of ẋ = A x + B_w w, z = C x + D w for Hurwitz A, to relative accuracy `rel_tol`
/// (clamped to ≥ 1e-14), by the Bruinsma–Steinbuch Hamiltonian iteration (module docs).
///
/// # Errors
/// [`Error::DimensionMismatch`] for inconsistent sizes, [`Error::InvalidParameter`] for a
/// non-finite entry or `rel_tol` ≤ 0, [`Error::Config`] when A is not Hurwitz (naming
/// the eigenvalue) or an eigenvalue iteration fails.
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

/// The largest singular value of a complex matrix.
fn max_singular_value(m: DMatrix<Complex<f64>>) -> Result<f64> {
    if m.is_empty() {
        return Ok(0.0);
    }
    let svd = nalgebra::SVD::try_new(m, false, false, f64::EPSILON, 10_000)
        .ok_or_else(|| Error::Config("singular value decomposition did not converge".into()))?;
    Ok(svd.singular_values.iter().copied().fold(0.0, f64::max))
}

/// Eigenvalues of a real square matrix via a bounded Schur iteration.
fn eigenvalues(m: &DMatrix<f64>, what: &str) -> Result<Vec<Complex<f64>>> {
    if m.is_empty() {
        return Ok(Vec::new());
    }
    if m.nrows() == 1 {
        return Ok(vec![Complex::new(m[(0, 0)], 0.0)]);
    }
    let schur = nalgebra::Schur::try_new(m.clone(), f64::EPSILON, 100_000)
        .ok_or_else(|| Error::Config(format!("eigenvalues of {what}: Schur iteration failed")))?;
    Ok(schur.complex_eigenvalues().iter().copied().collect())
}

#[cfg(test)]
mod tests {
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

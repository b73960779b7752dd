//! Eigenvalues of a real square matrix that do not give up: the shifted Hessenberg QR
//! iteration with exceptional shifts and the conservative deflation test of Ahues and
//! Tisseur (the algorithm of LAPACK's `DLAHQR`), after Parlett–Reinsch balancing
//! (docs/method.md §10, "Eigenvalues").
//!
//! nalgebra's real Schur form uses the plain Francis double shift: on matrices whose
//! spectrum is symmetric about the imaginary axis — every Hamiltonian matrix of
//! docs/method.md (10.2) and (11.4) — the shifts can cycle without deflating, and the
//! iteration stops without an answer. Exceptional shifts (every 10th step without
//! deflation, LAPACK's `KEXSH`) break such cycles. [`eigenvalues`] tries, in order, the
//! balanced matrix, the unbalanced one and nalgebra's Schur form, and fails only when all
//! three fail, with an [`EigenError`] naming the matrix.
//!
//! Accuracy: the QR iteration is backward stable, so each computed eigenvalue is exact
//! for a matrix within ≈ n·ε·‖M‖ of the (balanced) input; its error is about that times
//! the eigenvalue's condition number ([`eigenvalue_condition`]).
//!
//! # Example
//! ```
//! use ismh::hinf::eigen::eigenvalues;
//! use nalgebra::DMatrix;
//!
//! // [[0, 1], [−4, 0]]: ±2j.
//! let m = DMatrix::from_row_slice(2, 2, &[0.0, 1.0, -4.0, 0.0]);
//! let mut ev = eigenvalues(&m, "M")?;
//! ev.sort_by(|a, b| a.im.total_cmp(&b.im));
//! assert!((ev[1].im - 2.0).abs() < 1e-15 && ev[1].re.abs() < 1e-15);
//! # Ok::<(), ismh::hinf::eigen::EigenError>(())
//! ```

use nalgebra::{Complex, DMatrix};
use thiserror::Error;

/// The eigenvalue iteration failed on every variant of the matrix.
#[derive(Clone, Debug, PartialEq, Error)]
#[error(
    "eigenvalues of {what} ({n}×{n}): the QR iteration did not converge, balanced or not \
     (a matrix with non-finite entries, or entries spanning more than the floating-point \
     range — rescale the data)"
)]
pub struct EigenError {
    /// Which matrix.
    pub what: String,
    /// Its dimension.
    pub n: usize,
}

/// The eigenvalues of a real square matrix `m` (module docs), in no particular order;
/// complex ones come in conjugate pairs.
///
/// # Errors
/// [`EigenError`] when no variant converged (non-finite entries, or `m` not square).
pub fn eigenvalues(m: &DMatrix<f64>, what: &str) -> Result<Vec<Complex<f64>>, EigenError> {
    let fail = || EigenError {
        what: what.into(),
        n: m.nrows(),
    };
    if !m.is_square() || m.iter().any(|v| !v.is_finite()) {
        return Err(fail());
    }
    match m.nrows() {
        0 => return Ok(Vec::new()),
        1 => return Ok(vec![Complex::new(m[(0, 0)], 0.0)]),
        _ => {}
    }
    if let Some(balanced) = balanced(m) {
        if let Some(ev) = hessenberg_qr(balanced) {
            return Ok(ev);
        }
    }
    if let Some(ev) = hessenberg_qr(m.clone()) {
        return Ok(ev);
    }
    nalgebra::Schur::try_new(m.clone(), f64::EPSILON, 100_000)
        .map(|s| s.complex_eigenvalues().iter().copied().collect())
        .ok_or_else(fail)
}

/// `m` balanced by Parlett and Reinsch's diagonal similarity (powers of two, so exact),
/// in at most 100 sweeps; `None` when the row and column norms leave the range of f64
/// (the iteration would not end: nalgebra's own balancing loops forever on such input).
pub(crate) fn balanced(m: &DMatrix<f64>) -> Option<DMatrix<f64>> {
    const RADIX: f64 = 2.0;
    let n = m.nrows();
    let mut b = m.clone();
    for _ in 0..100 {
        let mut converged = true;
        for i in 0..n {
            let mut c = 0.0;
            let mut r = 0.0;
            for j in (0..n).filter(|&j| j != i) {
                c += b[(j, i)].abs();
                r += b[(i, j)].abs();
            }
            if !(c.is_finite() && r.is_finite()) {
                return None;
            }
            if c == 0.0 || r == 0.0 {
                continue;
            }
            // EISPACK's balanc: the column scales by f and the row by 1/f, so the two
            // balance when c·f² ≈ r.
            let mut f = 1.0;
            let mut scaled = c;
            let mut guard = 0;
            while scaled < r / RADIX && guard < 1100 {
                f *= RADIX;
                scaled *= RADIX * RADIX;
                guard += 1;
            }
            while scaled >= r * RADIX && guard < 2200 {
                f /= RADIX;
                scaled /= RADIX * RADIX;
                guard += 1;
            }
            let total = c + r;
            let (c_new, r_new) = (c * f, r / f);
            if (c_new + r_new) < 0.95 * total && f.is_finite() && f > 0.0 {
                converged = false;
                for j in 0..n {
                    b[(i, j)] /= f;
                    b[(j, i)] *= f;
                }
            }
        }
        if converged {
            return b.iter().all(|v| v.is_finite()).then_some(b);
        }
    }
    b.iter().all(|v| v.is_finite()).then_some(b)
}

/// The condition number of a simple eigenvalue λ of `m`, ‖x‖‖y‖/|yᴴx| for its right
/// and left eigenvectors x, y (two steps of inverse iteration each): the factor by which
/// a perturbation of `m` moves λ. +∞ when λ is (numerically) defective.
pub fn eigenvalue_condition(m: &DMatrix<f64>, lambda: Complex<f64>) -> f64 {
    let n = m.nrows();
    if n == 0 {
        return 1.0;
    }
    let scale = m.norm().max(f64::MIN_POSITIVE);
    // Shift slightly off λ so the factorisation is not exactly singular.
    let shift = lambda + Complex::new(scale * 1e-14, scale * 1e-14);
    let mut shifted = m.map(|v| Complex::new(v, 0.0));
    for i in 0..n {
        shifted[(i, i)] -= shift;
    }
    let adjoint = shifted.adjoint();
    let iterate = |op: DMatrix<Complex<f64>>| -> Option<nalgebra::DVector<Complex<f64>>> {
        let lu = op.lu();
        let mut v = nalgebra::DVector::from_fn(n, |i, _| Complex::new(1.0 + 0.1 * i as f64, 0.0));
        for _ in 0..2 {
            v = lu.solve(&v)?;
            let norm = v.norm();
            if !(norm.is_finite() && norm > 0.0) {
                return None;
            }
            v /= Complex::new(norm, 0.0);
        }
        Some(v)
    };
    match (iterate(shifted), iterate(adjoint)) {
        (Some(x), Some(y)) => {
            let overlap = y.dotc(&x).norm();
            if overlap > 0.0 {
                1.0 / overlap
            } else {
                f64::INFINITY
            }
        }
        _ => f64::INFINITY,
    }
}

/// The backward error of [`eigenvalues`] on `m`: 10·n·ε·‖m‖_F.
pub fn backward_error(m: &DMatrix<f64>) -> f64 {
    10.0 * m.nrows() as f64 * f64::EPSILON * m.norm()
}

/// A first-order bound on the error of a computed eigenvalue λ of `m` (the matrix the
/// iteration ran on, e.g. a balanced one): 2·b·κ(λ), b the [`backward_error`] — +∞
/// for a (numerically) defective λ. Used to decide what counts as "on the imaginary
/// axis" (docs/method.md §10, §11).
pub fn eigenvalue_error_bound(m: &DMatrix<f64>, lambda: Complex<f64>) -> f64 {
    2.0 * backward_error(m) * eigenvalue_condition(m, lambda)
}

/// Eigenvalues by the double-shift Hessenberg QR iteration of LAPACK's `DLAHQR`
/// (eigenvalues only); `None` when it does not converge in 30·n iterations per
/// eigenvalue.
fn hessenberg_qr(m: DMatrix<f64>) -> Option<Vec<Complex<f64>>> {
    let n = m.nrows();
    let mut h = nalgebra::Hessenberg::new(m).unpack_h();
    for j in 0..n {
        for i in (j + 2)..n {
            h[(i, j)] = 0.0;
        }
    }
    let ulp = f64::EPSILON;
    let smlnum = f64::MIN_POSITIVE * (n as f64 / ulp);
    let itmax = 30 * n.max(10);
    let mut out = vec![Complex::new(0.0, 0.0); n];
    // `i` is one past the last row of the active block (LAPACK's I, 1-based).
    let mut i = n;
    let mut kdefl = 0usize;
    while i > 0 {
        let mut l = 0;
        let mut converged = false;
        for _ in 0..=itmax {
            l = deflation_point(&h, l, i, ulp, smlnum);
            if l > 0 {
                h[(l, l - 1)] = 0.0;
            }
            if l + 2 >= i {
                converged = true;
                break;
            }
            kdefl += 1;
            let shifts = francis_shifts(&h, l, i, kdefl);
            double_shift_step(&mut h, l, i, shifts, ulp);
        }
        if !converged {
            return None;
        }
        if l + 1 == i {
            out[i - 1] = Complex::new(h[(i - 1, i - 1)], 0.0);
        } else {
            let (e1, e2) = standard_2x2(
                h[(i - 2, i - 2)],
                h[(i - 2, i - 1)],
                h[(i - 1, i - 2)],
                h[(i - 1, i - 1)],
            );
            out[i - 2] = e1;
            out[i - 1] = e2;
        }
        kdefl = 0;
        i = l;
    }
    out.iter()
        .all(|c| c.re.is_finite() && c.im.is_finite())
        .then_some(out)
}

/// The start of the active block ending at row `i − 1`: the last k > `l` with a
/// negligible subdiagonal h[k][k−1] (Ahues–Tisseur test), or `l`.
fn deflation_point(h: &DMatrix<f64>, l: usize, i: usize, ulp: f64, smlnum: f64) -> usize {
    let n = h.nrows();
    let mut k = i - 1;
    while k > l {
        let sub = h[(k, k - 1)].abs();
        if sub <= smlnum {
            break;
        }
        let mut tst = h[(k - 1, k - 1)].abs() + h[(k, k)].abs();
        if tst == 0.0 {
            if k >= 2 {
                tst += h[(k - 1, k - 2)].abs();
            }
            if k + 1 < n {
                tst += h[(k + 1, k)].abs();
            }
        }
        if sub <= ulp * tst {
            let sup = h[(k - 1, k)].abs();
            let (ab, ba) = (sub.max(sup), sub.min(sup));
            let diff = (h[(k - 1, k - 1)] - h[(k, k)]).abs();
            let hkk = h[(k, k)].abs();
            let (aa, bb) = (hkk.max(diff), hkk.min(diff));
            let s = aa + ab;
            if ba * (ab / s) <= smlnum.max(ulp * (bb * (aa / s))) {
                break;
            }
        }
        k -= 1;
    }
    k
}

/// The two shifts (r1, i1, r2, i2) for the block [l, i): the eigenvalues of the trailing
/// 2×2, or LAPACK's exceptional shifts every 10th (and 20th) step without deflation.
fn francis_shifts(h: &DMatrix<f64>, l: usize, i: usize, kdefl: usize) -> [f64; 4] {
    const KEXSH: usize = 10;
    const DAT1: f64 = 0.75;
    const DAT2: f64 = -0.4375;
    let (h11, h12, h21, h22) = if kdefl.is_multiple_of(2 * KEXSH) {
        let s = h[(i - 1, i - 2)].abs() + h[(i - 2, i - 3)].abs();
        let h11 = DAT1 * s + h[(i - 1, i - 1)];
        (h11, DAT2 * s, s, h11)
    } else if kdefl.is_multiple_of(KEXSH) {
        let s = h[(l + 1, l)].abs() + h[(l + 2, l + 1)].abs();
        let h11 = DAT1 * s + h[(l, l)];
        (h11, DAT2 * s, s, h11)
    } else {
        (
            h[(i - 2, i - 2)],
            h[(i - 2, i - 1)],
            h[(i - 1, i - 2)],
            h[(i - 1, i - 1)],
        )
    };
    let s = h11.abs() + h12.abs() + h21.abs() + h22.abs();
    if s == 0.0 {
        return [0.0; 4];
    }
    let (h11, h12, h21, h22) = (h11 / s, h12 / s, h21 / s, h22 / s);
    let tr = 0.5 * (h11 + h22);
    let det = (h11 - tr) * (h22 - tr) - h12 * h21;
    let rtdisc = det.abs().sqrt();
    if det >= 0.0 {
        [tr * s, rtdisc * s, tr * s, -rtdisc * s]
    } else {
        // Two real shifts: use the one closer to h22 twice.
        let (r1, r2) = (tr + rtdisc, tr - rtdisc);
        let r = if (r1 - h22).abs() <= (r2 - h22).abs() {
            r1
        } else {
            r2
        } * s;
        [r, 0.0, r, 0.0]
    }
}

/// One implicit double-shift QR sweep on rows/columns [l, i) (eigenvalues only: the
/// transformations are applied to the active block).
fn double_shift_step(h: &mut DMatrix<f64>, l: usize, i: usize, shifts: [f64; 4], ulp: f64) {
    let [rt1r, rt1i, rt2r, rt2i] = shifts;
    // Look for two consecutive small subdiagonals (the start m of the bulge).
    let mut m = i - 3;
    let mut v = [0.0; 3];
    loop {
        let s = (h[(m, m)] - rt2r).abs() + rt2i.abs() + h[(m + 1, m)].abs();
        let h21s = h[(m + 1, m)] / s;
        v[0] = h21s * h[(m, m + 1)] + (h[(m, m)] - rt1r) * ((h[(m, m)] - rt2r) / s)
            - rt1i * (rt2i / s);
        v[1] = h21s * (h[(m, m)] + h[(m + 1, m + 1)] - rt1r - rt2r);
        v[2] = h21s * h[(m + 2, m + 1)];
        let s = v[0].abs() + v[1].abs() + v[2].abs();
        v.iter_mut().for_each(|x| *x /= s);
        if m == l {
            break;
        }
        let h00 = h[(m, m - 1)].abs() * (v[1].abs() + v[2].abs());
        let h01 =
            v[0].abs() * (h[(m - 1, m - 1)].abs() + h[(m, m)].abs() + h[(m + 1, m + 1)].abs());
        if h00 <= ulp * h01 {
            break;
        }
        m -= 1;
    }
    let last = i - 1;
    for k in m..last {
        let nr = 3.min(i - k);
        if k > m {
            for (r, slot) in v.iter_mut().enumerate().take(nr) {
                *slot = h[(k + r, k - 1)];
            }
        }
        let t1 = householder(&mut v, nr);
        if k > m {
            h[(k, k - 1)] = v[0];
            h[(k + 1, k - 1)] = 0.0;
            if k + 2 < i {
                h[(k + 2, k - 1)] = 0.0;
            }
        } else if m > l {
            h[(k, k - 1)] *= 1.0 - t1;
        }
        let (v2, v3) = (v[1], if nr == 3 { v[2] } else { 0.0 });
        let (t2, t3) = (t1 * v2, t1 * v3);
        for j in k..i {
            let mut sum = h[(k, j)] + v2 * h[(k + 1, j)];
            if nr == 3 {
                sum += v3 * h[(k + 2, j)];
            }
            h[(k, j)] -= sum * t1;
            h[(k + 1, j)] -= sum * t2;
            if nr == 3 {
                h[(k + 2, j)] -= sum * t3;
            }
        }
        for j in l..(k + 4).min(i) {
            let mut sum = h[(j, k)] + v2 * h[(j, k + 1)];
            if nr == 3 {
                sum += v3 * h[(j, k + 2)];
            }
            h[(j, k)] -= sum * t1;
            h[(j, k + 1)] -= sum * t2;
            if nr == 3 {
                h[(j, k + 2)] -= sum * t3;
            }
        }
    }
}

/// LAPACK's `DLARFG` on v[..nr]: a reflector I − τ[1; u][1; u]ᵀ mapping v to (β, 0, …);
/// v becomes (β, u), τ is returned.
fn householder(v: &mut [f64; 3], nr: usize) -> f64 {
    let alpha = v[0];
    let xnorm = v[1..nr].iter().map(|x| x * x).sum::<f64>().sqrt();
    if xnorm == 0.0 {
        return 0.0;
    }
    let beta = -alpha.hypot(xnorm).copysign(alpha);
    let tau = (beta - alpha) / beta;
    let scale = 1.0 / (alpha - beta);
    v[1..nr].iter_mut().for_each(|x| *x *= scale);
    v[0] = beta;
    tau
}

/// The eigenvalues of [[a, b], [c, d]] as LAPACK's `DLANV2` computes them (a real pair,
/// or a complex-conjugate pair with equal real parts).
fn standard_2x2(a: f64, b: f64, c: f64, d: f64) -> (Complex<f64>, Complex<f64>) {
    const MULTPL: f64 = 4.0;
    let eps = f64::EPSILON;
    let (mut a, mut b, mut c, mut d) = (a, b, c, d);
    if c == 0.0 {
    } else if b == 0.0 {
        core::mem::swap(&mut a, &mut d);
        b = -c;
        c = 0.0;
    } else if (a - d) == 0.0 && b.signum() != c.signum() {
    } else {
        let temp = a - d;
        let p = 0.5 * temp;
        let bcmax = b.abs().max(c.abs());
        let bcmis = b.abs().min(c.abs()) * b.signum() * c.signum();
        let scale = p.abs().max(bcmax);
        let z = (p / scale) * p + (bcmax / scale) * bcmis;
        if z >= MULTPL * eps {
            // Real eigenvalues.
            let z = p + (scale.sqrt() * z.sqrt()).copysign(p);
            a = d + z;
            d -= (bcmax / z) * bcmis;
            c = 0.0;
        } else {
            // Complex, or real and (almost) equal: make the diagonal equal.
            let sigma = b + c;
            let tau = sigma.hypot(temp);
            let cs = (0.5 * (1.0 + sigma.abs() / tau)).sqrt();
            let sn = -(p / (tau * cs)) * sigma.signum();
            let (aa, bb) = (a * cs + b * sn, -a * sn + b * cs);
            let (cc, dd) = (c * cs + d * sn, -c * sn + d * cs);
            a = aa * cs + cc * sn;
            b = bb * cs + dd * sn;
            c = -aa * sn + cc * cs;
            d = -bb * sn + dd * cs;
            let temp = 0.5 * (a + d);
            a = temp;
            d = temp;
            if c != 0.0 && b != 0.0 && b.signum() == c.signum() {
                // Real eigenvalues after all.
                let p = (b.abs().sqrt() * c.abs().sqrt()).copysign(c);
                a = temp + p;
                d = temp - p;
                c = 0.0;
            } else if c != 0.0 && b == 0.0 {
                b = -c;
                c = 0.0;
            }
        }
    }
    if c == 0.0 {
        (Complex::new(a, 0.0), Complex::new(d, 0.0))
    } else {
        let im = b.abs().sqrt() * c.abs().sqrt();
        (Complex::new(a, im), Complex::new(d, -im))
    }
}

#[cfg(test)]
mod tests {
    /// Entries across the whole range of f64 (a hostile scenario's design): the answer
    /// comes back, where nalgebra's Parlett–Reinsch balancing never returns.
    #[test]
    fn extreme_entries_end_with_an_answer() {
        let m = DMatrix::from_row_slice(
            3,
            3,
            &[1e308, 1e-300, 0.0, 5e-324, 1.0, 1e300, 0.0, 1e-308, -1e308],
        );
        let _ = eigenvalues(&m, "extreme");
        let b = balanced(&DMatrix::from_row_slice(2, 2, &[1.0, 1e-6, 1e6, 1.0])).expect("balances");
        // Balanced: with power-of-two scalings the off-diagonal entries of this matrix
        // (10⁻⁶ and 10⁶) end within a factor 4 of each other.
        let ratio = b[(0, 1)].abs() / b[(1, 0)].abs();
        assert!((0.25..=4.0).contains(&ratio), "{ratio}");
    }

    use super::*;

    fn sorted(mut v: Vec<Complex<f64>>) -> Vec<Complex<f64>> {
        v.sort_by(|a, b| a.re.total_cmp(&b.re).then(a.im.total_cmp(&b.im)));
        v
    }

    #[test]
    fn known_spectra_are_recovered() {
        // Companion matrix of (s + 1)(s + 2)(s² + 2s + 5): −1, −2, −1 ± 2j.
        // p(s) = s⁴ + 5s³ + 13s² + 19s + 10.
        let m = DMatrix::from_row_slice(
            4,
            4,
            &[
                -5.0, -13.0, -19.0, -10.0, 1.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 1.0,
                0.0,
            ],
        );
        let ev = eigenvalues(&m, "companion").unwrap();
        for w in [(-2.0, 0.0), (-1.0, -2.0), (-1.0, 0.0), (-1.0, 2.0)] {
            let w = Complex::new(w.0, w.1);
            assert!(ev.iter().any(|e| (e - w).norm() < 1e-12), "{w} in {ev:?}");
        }
        // A rotation-like block with a symmetric spectrum ±j, ±2j (trace zero everywhere).
        let m = DMatrix::from_row_slice(
            4,
            4,
            &[
                0.0, 1.0, 0.0, 0.0, -1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 2.0, 0.0, 0.0, -2.0, 0.0,
            ],
        );
        let ev = sorted(eigenvalues(&m, "rotation").unwrap());
        for (e, w) in ev.iter().zip([-2.0, -1.0, 1.0, 2.0]) {
            assert!(e.re.abs() < 1e-14 && (e.im - w).abs() < 1e-14, "{ev:?}");
        }
    }

    #[test]
    fn trace_and_determinant_match_on_random_matrices() {
        let mut seed = 7u64;
        let mut next = || {
            seed = seed
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            ((seed >> 11) as f64 / (1u64 << 53) as f64) * 2.0 - 1.0
        };
        for n in 2..=16 {
            let m = DMatrix::from_fn(n, n, |_, _| next());
            let ev = eigenvalues(&m, "random").unwrap();
            let trace: Complex<f64> = ev.iter().sum();
            let det: Complex<f64> = ev.iter().product();
            assert!((trace.re - m.trace()).abs() < 1e-12 * n as f64, "{n}");
            assert!(trace.im.abs() < 1e-12 * n as f64);
            let d = m.clone().determinant();
            assert!(
                (det.re - d).abs() < 1e-10 * d.abs().max(1.0),
                "{n}: {det} vs {d}"
            );
        }
    }

    #[test]
    fn condition_numbers_of_normal_and_nearly_defective_eigenvalues() {
        // Symmetric: κ = 1.
        let m = DMatrix::from_row_slice(2, 2, &[2.0, 1.0, 1.0, 3.0]);
        for e in eigenvalues(&m, "sym").unwrap() {
            assert!((eigenvalue_condition(&m, e) - 1.0).abs() < 1e-8);
        }
        // [[1, t], [0, 1 + d]]: κ = √(1 + (t/d)²) for both eigenvalues.
        let (t, d) = (1.0_f64, 1e-4_f64);
        let m = DMatrix::from_row_slice(2, 2, &[1.0, t, 0.0, 1.0 + d]);
        let want = (1.0 + (t / d).powi(2)).sqrt();
        for e in eigenvalues(&m, "jordan-like").unwrap() {
            let k = eigenvalue_condition(&m, e);
            assert!((k - want).abs() < 1e-3 * want, "{k} vs {want}");
        }
    }

    #[test]
    fn non_finite_input_is_an_error_naming_the_matrix() {
        let m = DMatrix::from_row_slice(2, 2, &[1.0, f64::NAN, 0.0, 1.0]);
        let e = eigenvalues(&m, "the test matrix").unwrap_err();
        assert!(e.to_string().contains("the test matrix"), "{e}");
    }
}

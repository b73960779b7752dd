//! Numerical verification of the HJI inequality H(x, t) ≤ 0 of docs/method.md §3 \[19\] over a
//! region of the state space and a time window.
//!
//! Two routes:
//!
//! * [`verify_hji`] — for any [`AffineSystem`], [`StorageFunction`] and
//!   [`PerformanceOutput`]: dense deterministic quasi-random sampling (a Halton sequence)
//!   of the region × time window, then a compass (pattern) search with shrinking steps
//!   from the worst samples, staying inside the region. It reports the largest residual
//!   found, where, and the largest H/‖x‖² — the meaningful margin when V is quadratic
//!   and the data are linear, since then H(0) = 0 and H scales with ‖x‖².
//!   Sampling cannot prove H ≤ 0; it finds violations and measures the margin.
//! * [`quadratic_hji_matrix`] — the exact test for V = ½ xᵀPx, linear drift f = Ax,
//!   constant B and g1, ‖h1‖² = xᵀCᵀCx and F(x) = xᵀFx: then H = xᵀMx with
//!
//! ```text
//! M = ½(PA + AᵀP) + P g1 g1ᵀ P/(4γ²) − P B Bᵀ P/4 + CᵀC + ½(F + Fᵀ)
//! ```
//!
//! and H ≤ 0 everywhere ⇔ λ_max(M) ≤ 0 ([`symmetric_eigenvalues`]).
//!
//! # Example
//! ```
//! use ismh::hinf::verify::{verify_hji, Region, VerifyOptions};
//! use ismh::{AffineSystem, NonlinearHInf, QuadraticStorage, WeightedStateOutput};
//! use nalgebra::{Matrix1, SMatrix, SVector, Vector1};
//!
//! /// ẋ = −x + u + w.
//! struct Stable;
//! impl AffineSystem<f64, 1, 1, 1> for Stable {
//!     fn drift(&self, x: &SVector<f64, 1>, _: f64) -> SVector<f64, 1> { -x }
//!     fn input_matrix(&self, _: &SVector<f64, 1>, _: f64) -> SMatrix<f64, 1, 1> { Matrix1::new(1.0) }
//!     fn unmatched_matrix(&self, _: &SVector<f64, 1>, _: f64) -> SMatrix<f64, 1, 1> { Matrix1::new(1.0) }
//! }
//! // V = x², γ = 1: H/x² = −2 + 1 − 1 + ρ² + ε = −1.75.
//! let hinf = NonlinearHInf::new(QuadraticStorage::new(Matrix1::new(2.0))?, 1.0)?;
//! let perf = WeightedStateOutput { output_weight: 0.5, epsilon: 0.0 };
//! let region = Region::symmetric_box(Vector1::new(1.0));
//! let report = verify_hji(&Stable, &Matrix1::new(1.0), &hinf, &perf, &region, (0.0, 0.0),
//!     &VerifyOptions { samples: 1000, ..VerifyOptions::default() })?;
//! assert!(report.pass);
//! assert!((report.margin - 1.75).abs() < 1e-9);
//! # Ok::<(), ismh::Error>(())
//! ```

use nalgebra::{DMatrix, SMatrix, SVector};
use serde::{Deserialize, Serialize};

use crate::error::{Error, Result};
use crate::hinf::storage::{
    hji_residual, HjiTerms, NonlinearHInf, PerformanceOutput, StorageFunction,
};
use crate::model::system::AffineSystem;
use crate::scalar::{lit, to_f64, Scalar};

/// The projected unmatched channel g1(x, t) of the reduced system ẋ = f + B u0 + g1 w_u
/// (spec \[14\]–\[15\]).
///
/// Implemented for a constant matrix (e.g. from
/// [`IntegralSlidingSurface::reduced_disturbance_matrix`](crate::IntegralSlidingSurface::reduced_disturbance_matrix))
/// and for closures `Fn(&SVector<T, N>, T) -> SMatrix<T, N, P>` when g1 depends on the
/// state or on time.
pub trait DisturbanceMatrix<T: Scalar, const N: usize, const P: usize> {
    /// g1 at (x, t).
    fn at(&self, x: &SVector<T, N>, t: T) -> SMatrix<T, N, P>;
}

impl<T: Scalar, const N: usize, const P: usize> DisturbanceMatrix<T, N, P> for SMatrix<T, N, P> {
    #[inline]
    fn at(&self, _x: &SVector<T, N>, _t: T) -> SMatrix<T, N, P> {
        *self
    }
}

impl<T, F, const N: usize, const P: usize> DisturbanceMatrix<T, N, P> for F
where
    T: Scalar,
    F: Fn(&SVector<T, N>, T) -> SMatrix<T, N, P>,
{
    #[inline]
    fn at(&self, x: &SVector<T, N>, t: T) -> SMatrix<T, N, P> {
        self(x, t)
    }
}

/// The region of the state space on which H ≤ 0 is checked.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(bound(
    serialize = "T: Scalar + Serialize",
    deserialize = "T: Scalar + Deserialize<'de>"
))]
pub enum Region<T: Scalar, const N: usize> {
    /// The box lower ≤ x ≤ upper (componentwise; lower\[i\] = upper\[i\] fixes x_i).
    Box {
        /// Lower corner.
        lower: SVector<T, N>,
        /// Upper corner.
        upper: SVector<T, N>,
    },
    /// The ellipsoid (x − c)ᵀ Q (x − c) ≤ 1 with Q symmetric positive definite.
    Ellipsoid {
        /// The centre c.
        center: SVector<T, N>,
        /// The shape matrix Q.
        shape: SMatrix<T, N, N>,
    },
}

impl<T: Scalar, const N: usize> Region<T, N> {
    /// The box −h ≤ x ≤ h for half-widths h ≥ 0.
    pub fn symmetric_box(half_widths: SVector<T, N>) -> Self {
        Region::Box {
            lower: -half_widths,
            upper: half_widths,
        }
    }

    /// The ball ‖x‖ ≤ r (an ellipsoid with Q = I/r²).
    pub fn ball(radius: T) -> Self {
        Region::Ellipsoid {
            center: SVector::zeros(),
            shape: SMatrix::<T, N, N>::identity() / (radius * radius),
        }
    }

    /// `true` when x lies in the region (up to a relative 1e-12 on the ellipsoid).
    pub fn contains(&self, x: &SVector<T, N>) -> bool {
        match self {
            Region::Box { lower, upper } => (0..N).all(|i| x[i] >= lower[i] && x[i] <= upper[i]),
            Region::Ellipsoid { center, shape } => {
                let d = x - center;
                d.dot(&(shape * d)) <= T::one() + lit(1e-12)
            }
        }
    }
}

/// Sampling and local-search settings of [`verify_hji`].
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct VerifyOptions {
    /// Number of quasi-random samples of region × time window (≥ 1).
    pub samples: usize,
    /// Number of worst samples each local search starts from (for H and for H/‖x‖²).
    pub refine_starts: usize,
    /// Evaluation budget of each local search.
    pub refine_evaluations: usize,
    /// Pass when max H ≤ `tolerance`.
    pub tolerance: f64,
    /// H/‖x‖² is taken only over points with ‖x‖ > `min_norm_fraction` × (largest ‖x‖
    /// in the region), so that rounding near x = 0 does not dominate it.
    pub min_norm_fraction: f64,
}

impl Default for VerifyOptions {
    fn default() -> Self {
        VerifyOptions {
            samples: 100_000,
            refine_starts: 8,
            refine_evaluations: 20_000,
            tolerance: 0.0,
            min_norm_fraction: 1e-6,
        }
    }
}

impl VerifyOptions {
    /// Checks the settings.
    ///
    /// # Errors
    /// [`Error::InvalidParameter`] naming the offending field.
    pub fn validate(&self) -> Result<()> {
        if self.samples == 0 {
            return Err(Error::invalid("verify.samples", 0.0, ">= 1"));
        }
        crate::error::require_finite("verify.tolerance", self.tolerance)?;
        let f = self.min_norm_fraction;
        if !(f.is_finite() && (0.0..1.0).contains(&f)) {
            return Err(Error::invalid(
                "verify.min_norm_fraction",
                f,
                "finite, >= 0 and < 1",
            ));
        }
        Ok(())
    }
}

/// What [`verify_hji`] found.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(bound(
    serialize = "T: Scalar + Serialize",
    deserialize = "T: Scalar + Deserialize<'de>"
))]
pub struct HjiReport<T: Scalar, const N: usize> {
    /// The largest residual H(x, t) of \[19\] found (samples and local searches).
    pub max_residual: T,
    /// Where it was found.
    pub argmax: SVector<T, N>,
    /// At which time.
    pub t_at_max: T,
    /// The terms of H at the maximiser, to read which term dominates.
    pub terms_at_max: HjiTerms<T>,
    /// The largest H/‖x‖² found over points with ‖x‖ above the small threshold of
    /// [`VerifyOptions::min_norm_fraction`]; for quadratic V and linear data this tends
    /// to λ_max(M) of [`quadratic_hji_matrix`] (when the region surrounds the origin).
    pub max_normalized: T,
    /// Where H/‖x‖² is largest.
    pub argmax_normalized: SVector<T, N>,
    /// At which time.
    pub t_at_max_normalized: T,
    /// −`max_normalized`: H ≤ −margin·‖x‖² at every point checked; positive is good.
    pub margin: T,
    /// Number of quasi-random samples.
    pub samples: usize,
    /// Number of residual evaluations in total (samples + local searches).
    pub evaluations: usize,
    /// The tolerance `pass` was decided with.
    pub tolerance: T,
    /// `true` when `max_residual` ≤ `tolerance`.
    pub pass: bool,
}

/// Checks the HJI inequality H(x, t) ≤ 0 of docs/method.md §3 \[19\] on `region` × `time`
/// (t0 ≤ t ≤ t1; pass (t0, t0) for time-invariant data) by Halton sampling followed by
/// compass searches from the worst samples.
///
/// `g1` is the projected unmatched channel (a matrix or a closure, see
/// [`DisturbanceMatrix`]); `hinf` carries V and γ; `performance` gives ‖h1‖² and F.
///
/// # Errors
/// [`Error::InvalidParameter`] for bad options, a region with non-finite or inverted
/// bounds, an ellipsoid whose shape matrix is not positive definite, or t1 < t0;
/// [`Error::NonFinite`] when H evaluates to NaN or ±∞ somewhere;
/// [`Error::Config`] when the region holds no point with ‖x‖ above the threshold.
///
/// One function on purpose: the sampling, the local refinement and the verdict of
/// docs/method.md §13.2 share their state and read as one procedure.
pub fn verify_hji<T, S, G, V, Z, const N: usize, const M: usize, const P: usize>(
    system: &S,
    g1: &G,
    hinf: &NonlinearHInf<T, V>,
    performance: &Z,
    region: &Region<T, N>,
    time: (T, T),
    options: &VerifyOptions,
) -> Result<HjiReport<T, N>>
where
    T: Scalar,
    S: AffineSystem<T, N, M, P>,
    G: DisturbanceMatrix<T, N, P>,
    V: StorageFunction<T, N>,
    Z: PerformanceOutput<T, N>,
{
    options.validate()?;
    let map = RegionMap::new(region)?;
    let (t0, t1) = time;
    if !(t0.is_finite() && t1.is_finite() && t1 >= t0) {
        return Err(Error::invalid(
            "verify.time",
            to_f64(t1) - to_f64(t0),
            "a finite window t0 <= t1",
        ));
    }
    let timed = t1 > t0;
    let dims = map.coordinate_count() + usize::from(timed);
    let evaluate = |x: &SVector<T, N>, t: T| -> Result<HjiTerms<T>> {
        let terms = hji_residual(system, &g1.at(x, t), hinf, performance, x, t);
        if terms.residual.is_finite() {
            Ok(terms)
        } else {
            Err(Error::NonFinite {
                what: "HJI residual".into(),
                t: to_f64(t),
                detail: format!(", x = {:?}", x.as_slice()),
            })
        }
    };
    let min_norm = lit::<T>(options.min_norm_fraction) * map.radius();
    let normalized = |x: &SVector<T, N>, h: T| -> Option<T> {
        let n2 = x.norm_squared();
        (n2.sqrt() > min_norm && n2 > T::zero()).then(|| h / n2)
    };

    let starts = options.refine_starts.max(1);
    let mut worst = Worst::new(starts);
    let mut worst_normalized = Worst::new(starts);
    let primes = first_primes(dims);
    let mut coords = vec![0.0_f64; dims];
    for index in 1..=options.samples {
        for (c, &base) in coords.iter_mut().zip(&primes) {
            *c = radical_inverse(index as u64, base);
        }
        let point = map.point_from_unit_cube(&coords[..map.coordinate_count()]);
        let tau = if timed { coords[dims - 1] } else { 0.0 };
        let x = map.to_state(&point);
        let t = t0 + (t1 - t0) * lit::<T>(tau);
        let h = evaluate(&x, t)?.residual;
        worst.offer(h, &point, tau);
        if let Some(v) = normalized(&x, h) {
            worst_normalized.offer(v, &point, tau);
        }
    }
    let mut evaluations = options.samples;

    // Local maximisation of H and of H/‖x‖² from the worst samples.
    let mut best = worst
        .best()
        .ok_or_else(|| Error::Config("no samples".into()))?;
    for start in worst.entries.clone() {
        let (found, used) = compass_search(
            &map,
            start,
            timed,
            options.refine_evaluations,
            |point, tau| {
                let x = map.to_state(point);
                let t = t0 + (t1 - t0) * lit::<T>(tau);
                Ok(Some(evaluate(&x, t)?.residual))
            },
        )?;
        evaluations += used;
        if found.value > best.value {
            best = found;
        }
    }
    let mut best_normalized = worst_normalized.best();
    for start in worst_normalized.entries.clone() {
        let (found, used) = compass_search(
            &map,
            start,
            timed,
            options.refine_evaluations,
            |point, tau| {
                let x = map.to_state(point);
                let t = t0 + (t1 - t0) * lit::<T>(tau);
                let h = evaluate(&x, t)?.residual;
                Ok(normalized(&x, h))
            },
        )?;
        evaluations += used;
        let better = match &best_normalized {
            Some(b) => found.value > b.value,
            None => true,
        };
        if better {
            best_normalized = Some(found);
        }
    }
    let best_normalized = best_normalized.ok_or_else(|| {
        Error::Config(
            "the verification region holds no point with ‖x‖ above the small-norm threshold; \
             enlarge the region or lower `min_norm_fraction`"
                .into(),
        )
    })?;

    let argmax = map.to_state(&best.point);
    let t_at_max = t0 + (t1 - t0) * lit::<T>(best.tau);
    let terms_at_max = evaluate(&argmax, t_at_max)?;
    let tolerance = lit::<T>(options.tolerance);
    Ok(HjiReport {
        max_residual: best.value,
        argmax,
        t_at_max,
        terms_at_max,
        max_normalized: best_normalized.value,
        argmax_normalized: map.to_state(&best_normalized.point),
        t_at_max_normalized: t0 + (t1 - t0) * lit::<T>(best_normalized.tau),
        margin: -best_normalized.value,
        samples: options.samples,
        evaluations,
        tolerance,
        pass: best.value <= tolerance,
    })
}

/// The matrix M of H = xᵀMx for quadratic storage V = ½ xᵀPx and linear data (docs/method.md §3
/// \[19\] with f = Ax, constant B, g1, h1 = Cx, F(x) = xᵀFx):
///
/// ```text
/// M = ½(PA + AᵀP) + P g1 g1ᵀ P/(4γ²) − P B Bᵀ P/4 + CᵀC + ½(F + Fᵀ)
/// ```
///
/// (∇V = Px, α1 = g1ᵀPx/(2γ²), α2 = −½BᵀPx.) H ≤ 0 for all x ⇔ every eigenvalue of M
/// is ≤ 0 ([`symmetric_eigenvalues`]). P is symmetrised before use.
///
/// # Errors
/// [`Error::InvalidParameter`] when γ is not finite and > 0 or an entry is non-finite.
#[allow(clippy::too_many_arguments)]
pub fn quadratic_hji_matrix<T, const N: usize, const M: usize, const P: usize, const R: usize>(
    a: &SMatrix<T, N, N>,
    b: &SMatrix<T, N, M>,
    g1: &SMatrix<T, N, P>,
    p: &SMatrix<T, N, N>,
    gamma: T,
    c: &SMatrix<T, R, N>,
    f: &SMatrix<T, N, N>,
) -> Result<SMatrix<T, N, N>>
where
    T: Scalar,
{
    if !(gamma.is_finite() && gamma > T::zero()) {
        return Err(Error::invalid("hji.gamma", to_f64(gamma), "finite and > 0"));
    }
    let half = lit::<T>(0.5);
    let quarter = lit::<T>(0.25);
    let p = (p + p.transpose()) * half;
    let pa = p * a;
    let pg = p * g1;
    let pb = p * b;
    let m = (pa + pa.transpose()) * half + pg * pg.transpose() * (quarter / (gamma * gamma))
        - pb * pb.transpose() * quarter
        + c.transpose() * c
        + (f + f.transpose()) * half;
    let m = (m + m.transpose()) * half;
    if let Some(v) = m.iter().find(|v| !v.is_finite()) {
        return Err(Error::invalid(
            "hji.M",
            to_f64(*v),
            "finite (check A, B, g1, P, C, F)",
        ));
    }
    Ok(m)
}

/// A bound on the rounding of [`quadratic_hji_matrix`] and of its largest eigenvalue,
/// in the units of M (docs/method.md §11): 2(n + m + 4)ε‖T‖_F + 2nε‖M‖_F with the
/// entrywise magnitudes T = ½(|P||A| + |A|ᵀ|P|) + |Pg1||Pg1|ᵀ/(4γ²) + |PB||PB|ᵀ/4 +
/// |C|ᵀ|C| + |F| of the terms M is summed from. A margin −λ_max(M) at or below it is
/// not resolved: H ≤ 0 cannot be told from its failure in floating point.
///
/// # Errors
/// As [`quadratic_hji_matrix`].
#[allow(clippy::too_many_arguments)]
pub fn quadratic_hji_rounding<const N: usize, const M: usize, const P: usize, const R: usize>(
    a: &SMatrix<f64, N, N>,
    b: &SMatrix<f64, N, M>,
    g1: &SMatrix<f64, N, P>,
    p: &SMatrix<f64, N, N>,
    gamma: f64,
    c: &SMatrix<f64, R, N>,
    f: &SMatrix<f64, N, N>,
) -> Result<f64> {
    let m = quadratic_hji_matrix(a, b, g1, p, gamma, c, f)?;
    let ap = p.abs();
    let (pg, pb) = ((p * g1).abs(), (p * b).abs());
    let terms = (ap * a.abs() + a.abs().transpose() * ap) * 0.5
        + pg * pg.transpose() * (0.25 / (gamma * gamma))
        + pb * pb.transpose() * 0.25
        + c.abs().transpose() * c.abs()
        + f.abs();
    let eps = f64::EPSILON;
    Ok(2.0 * (N + M + 4) as f64 * eps * terms.norm() + 2.0 * N as f64 * eps * m.norm())
}

/// The eigenvalues of a symmetric matrix (only the lower triangle is read), ascending.
///
/// # Errors
/// [`Error::Config`] when the symmetric eigenvalue iteration does not converge (it
/// always does for finite input).
pub fn symmetric_eigenvalues<T: Scalar, const N: usize>(
    m: &SMatrix<T, N, N>,
) -> Result<SVector<T, N>> {
    let dm = DMatrix::from_column_slice(N, N, m.as_slice());
    let eig = nalgebra::SymmetricEigen::try_new(dm, T::default_epsilon(), 10_000)
        .ok_or_else(|| Error::Config("symmetric eigenvalue iteration did not converge".into()))?;
    let mut values: Vec<T> = eig.eigenvalues.iter().copied().collect();
    values.sort_by(|x, y| x.partial_cmp(y).unwrap_or(core::cmp::Ordering::Equal));
    Ok(SVector::from_iterator(values))
}

/// The largest eigenvalue of a symmetric matrix (for [`quadratic_hji_matrix`]: H ≤ 0 ⇔
/// this is ≤ 0); zero for an empty (0 × 0) matrix.
///
/// # Errors
/// As [`symmetric_eigenvalues`].
pub fn max_symmetric_eigenvalue<T: Scalar, const N: usize>(m: &SMatrix<T, N, N>) -> Result<T> {
    let values = symmetric_eigenvalues(m)?;
    Ok(values
        .iter()
        .copied()
        .reduce(T::max)
        .unwrap_or_else(T::zero))
}

// ---------------------------------------------------------------------------------------
// Sampling machinery.

/// Maps coordinates of the unit cube (sampling) and of the search space onto the region.
///
/// Box: search coordinates u ∈ \[0,1\]ᴺ, x = lower + u ∘ (upper − lower).
/// Ellipsoid: search coordinates v in the unit ball, x = c + L⁻ᵀ v with Q = L Lᵀ.
struct RegionMap<T: Scalar, const N: usize> {
    kind: MapKind<T, N>,
}

enum MapKind<T: Scalar, const N: usize> {
    Box {
        lower: SVector<T, N>,
        width: SVector<T, N>,
    },
    Ellipsoid {
        center: SVector<T, N>,
        /// L⁻ᵀ.
        transform: SMatrix<T, N, N>,
    },
}

impl<T: Scalar, const N: usize> RegionMap<T, N> {
    fn new(region: &Region<T, N>) -> Result<Self> {
        match region {
            Region::Box { lower, upper } => {
                for i in 0..N {
                    let (lo, hi) = (lower[i], upper[i]);
                    if !(lo.is_finite() && hi.is_finite() && hi >= lo) {
                        return Err(Error::invalid(
                            format!("verify.region.upper[{i}]"),
                            to_f64(hi),
                            format!("finite and >= lower[{i}] = {}", to_f64(lo)),
                        ));
                    }
                }
                Ok(RegionMap {
                    kind: MapKind::Box {
                        lower: *lower,
                        width: upper - lower,
                    },
                })
            }
            Region::Ellipsoid { center, shape } => {
                if let Some(v) = center.iter().chain(shape.iter()).find(|v| !v.is_finite()) {
                    return Err(Error::invalid("verify.region", to_f64(*v), "finite"));
                }
                let sym = (shape + shape.transpose()) * lit::<T>(0.5);
                let chol = sym.cholesky().ok_or_else(|| {
                    Error::invalid(
                        "verify.region.shape",
                        to_f64(shape[(0, 0)]),
                        "symmetric positive definite",
                    )
                })?;
                let l = chol.l();
                let transform = l.transpose().try_inverse().ok_or_else(|| Error::Singular {
                    what: "ellipsoid shape factor".into(),
                    t: 0.0,
                    hint: "use a well-conditioned positive definite shape matrix".into(),
                })?;
                Ok(RegionMap {
                    kind: MapKind::Ellipsoid {
                        center: *center,
                        transform,
                    },
                })
            }
        }
    }

    /// Number of unit-cube coordinates one sample needs.
    fn coordinate_count(&self) -> usize {
        match self.kind {
            MapKind::Box { .. } => N,
            // Box–Muller pairs for a Gaussian direction, plus one radius coordinate.
            MapKind::Ellipsoid { .. } => 2 * N.div_ceil(2) + 1,
        }
    }

    /// A search point from unit-cube coordinates (uniform in the region).
    fn point_from_unit_cube(&self, u: &[f64]) -> SVector<T, N> {
        match self.kind {
            MapKind::Box { .. } => SVector::from_fn(|i, _| lit(u[i])),
            MapKind::Ellipsoid { .. } => {
                let mut g = [0.0_f64; N];
                for (i, gi) in g.iter_mut().enumerate() {
                    let (u1, u2) = (u[2 * (i / 2)], u[2 * (i / 2) + 1]);
                    let r = (-2.0 * u1.max(f64::MIN_POSITIVE).ln()).sqrt();
                    let angle = 2.0 * core::f64::consts::PI * u2;
                    *gi = if i % 2 == 0 {
                        r * angle.cos()
                    } else {
                        r * angle.sin()
                    };
                }
                let norm = g.iter().map(|v| v * v).sum::<f64>().sqrt();
                let radius = u[u.len() - 1].powf(1.0 / N as f64);
                let scale = if norm > 0.0 { radius / norm } else { 0.0 };
                SVector::from_fn(|i, _| lit(g[i] * scale))
            }
        }
    }

    /// Projects a search point back into the region's search space.
    fn project(&self, point: &mut SVector<T, N>) {
        match self.kind {
            MapKind::Box { .. } => {
                for v in point.iter_mut() {
                    *v = v.clamp(T::zero(), T::one());
                }
            }
            MapKind::Ellipsoid { .. } => {
                let n = point.norm();
                if n > T::one() {
                    *point /= n;
                }
            }
        }
    }

    fn to_state(&self, point: &SVector<T, N>) -> SVector<T, N> {
        match &self.kind {
            MapKind::Box { lower, width } => lower + point.component_mul(width),
            MapKind::Ellipsoid { center, transform } => center + transform * point,
        }
    }

    /// The largest ‖x‖ over the region (a bound for the box).
    fn radius(&self) -> T {
        match &self.kind {
            MapKind::Box { lower, width } => {
                let far = SVector::<T, N>::from_fn(|i, _| {
                    lower[i].abs().max((lower[i] + width[i]).abs())
                });
                far.norm()
            }
            MapKind::Ellipsoid { center, transform } => {
                center.norm() + crate::sliding::surface::spectral_norm(transform)
            }
        }
    }
}

/// A candidate maximiser in search coordinates.
#[derive(Clone, Debug)]
struct Candidate<T: Scalar, const N: usize> {
    value: T,
    point: SVector<T, N>,
    tau: f64,
}

/// The `capacity` largest values seen, unordered.
struct Worst<T: Scalar, const N: usize> {
    capacity: usize,
    entries: Vec<Candidate<T, N>>,
}

impl<T: Scalar, const N: usize> Worst<T, N> {
    fn new(capacity: usize) -> Self {
        Worst {
            capacity,
            entries: Vec::with_capacity(capacity),
        }
    }

    #[inline]
    fn offer(&mut self, value: T, point: &SVector<T, N>, tau: f64) {
        if self.entries.len() < self.capacity {
            self.entries.push(Candidate {
                value,
                point: *point,
                tau,
            });
            return;
        }
        let mut low = 0;
        for (i, e) in self.entries.iter().enumerate() {
            if e.value < self.entries[low].value {
                low = i;
            }
        }
        if value > self.entries[low].value {
            self.entries[low] = Candidate {
                value,
                point: *point,
                tau,
            };
        }
    }

    fn best(&self) -> Option<Candidate<T, N>> {
        self.entries
            .iter()
            .max_by(|a, b| {
                a.value
                    .partial_cmp(&b.value)
                    .unwrap_or(core::cmp::Ordering::Equal)
            })
            .cloned()
    }
}

/// Local maximisation of `objective` from `start` by a coordinate search with one
/// adaptive step per coordinate (doubled on success, halved and reversed on failure,
/// from 1/16 of the search space down to 1e-10) and a Hooke–Jeeves pattern move after
/// every sweep, so that badly scaled and mildly rotated ridges are followed;
/// `objective` returns `None` where it is undefined.
fn compass_search<T, F, const N: usize>(
    map: &RegionMap<T, N>,
    start: Candidate<T, N>,
    timed: bool,
    budget: usize,
    mut objective: F,
) -> Result<(Candidate<T, N>, usize)>
where
    T: Scalar,
    F: FnMut(&SVector<T, N>, f64) -> Result<Option<T>>,
{
    let dims = N + usize::from(timed);
    let mut steps = vec![1.0_f64 / 16.0; dims];
    let mut best = start;
    let mut used = 0;
    let moved = |c: &Candidate<T, N>, d: usize, delta: f64| -> (SVector<T, N>, f64) {
        let mut point = c.point;
        let mut tau = c.tau;
        if d < N {
            point[d] += lit::<T>(delta);
            map.project(&mut point);
        } else {
            tau = (tau + delta).clamp(0.0, 1.0);
        }
        (point, tau)
    };
    while used < budget && steps.iter().any(|s| s.abs() > 1e-10) {
        let base = best.clone();
        for (d, step) in steps.iter_mut().enumerate() {
            if used >= budget {
                break;
            }
            if step.abs() <= 1e-10 {
                continue;
            }
            let mut success = false;
            for delta in [*step, -*step] {
                let (point, tau) = moved(&best, d, delta);
                used += 1;
                if let Some(value) = objective(&point, tau)? {
                    if value > best.value {
                        best = Candidate { value, point, tau };
                        *step = 2.0 * delta;
                        success = true;
                        break;
                    }
                }
            }
            if !success {
                *step *= 0.5;
            }
            *step = step.clamp(-0.5, 0.5);
        }
        // Pattern move: extrapolate the sweep's net displacement.
        if best.value > base.value && used < budget {
            let mut point = best.point * lit::<T>(2.0) - base.point;
            map.project(&mut point);
            let tau = (2.0 * best.tau - base.tau).clamp(0.0, 1.0);
            used += 1;
            if let Some(value) = objective(&point, tau)? {
                if value > best.value {
                    best = Candidate { value, point, tau };
                }
            }
        }
    }
    Ok((best, used))
}

/// The first `count` primes (Halton bases).
fn first_primes(count: usize) -> Vec<u64> {
    let mut primes: Vec<u64> = Vec::with_capacity(count);
    let mut candidate = 2_u64;
    while primes.len() < count {
        if primes
            .iter()
            .take_while(|&&p| p * p <= candidate)
            .all(|&p| !candidate.is_multiple_of(p))
        {
            primes.push(candidate);
        }
        candidate += 1;
    }
    primes
}

/// The radical inverse of `index` in `base` (one Halton coordinate), in (0, 1) for
/// index ≥ 1.
#[inline]
fn radical_inverse(mut index: u64, base: u64) -> f64 {
    let inv = 1.0 / base as f64;
    let mut f = inv;
    let mut r = 0.0;
    while index > 0 {
        r += f * (index % base) as f64;
        index /= base;
        f *= inv;
    }
    r
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::hinf::storage::{QuadraticStorage, WeightedStateOutput};
    use nalgebra::{Matrix1, Matrix2, Vector1, Vector2};

    /// ẋ = a(t) x + u + w with a(t) = a0 + a1 sin t: the HJI is a scalar Riccati
    /// inequality, H/x² = a(t) p + p²/(4γ²) − p²/4 + ρ² + ε for V = ½ p x².
    struct Scalar1 {
        a0: f64,
        a1: f64,
    }
    impl AffineSystem<f64, 1, 1, 1> for Scalar1 {
        fn drift(&self, x: &SVector<f64, 1>, t: f64) -> SVector<f64, 1> {
            x * (self.a0 + self.a1 * t.sin())
        }
        fn input_matrix(&self, _: &SVector<f64, 1>, _: f64) -> SMatrix<f64, 1, 1> {
            Matrix1::new(1.0)
        }
        fn unmatched_matrix(&self, _: &SVector<f64, 1>, _: f64) -> SMatrix<f64, 1, 1> {
            Matrix1::new(1.0)
        }
    }

    fn closed_form(a: f64, p: f64, gamma: f64, rho: f64, eps: f64) -> f64 {
        a * p + p * p / (4.0 * gamma * gamma) - p * p / 4.0 + rho * rho + eps
    }

    fn options(samples: usize) -> VerifyOptions {
        VerifyOptions {
            samples,
            ..VerifyOptions::default()
        }
    }

    #[test]
    fn scalar_certificate_passes_with_the_closed_form_margin() {
        let (a, p, gamma, rho, eps) = (-1.0, 3.0, 2.0, 0.5, 0.1);
        let sys = Scalar1 { a0: a, a1: 0.0 };
        let hinf =
            NonlinearHInf::new(QuadraticStorage::new(Matrix1::new(p)).unwrap(), gamma).unwrap();
        let perf = WeightedStateOutput {
            output_weight: rho,
            epsilon: eps,
        };
        let region = Region::symmetric_box(Vector1::new(2.0));
        let r = verify_hji(
            &sys,
            &Matrix1::new(1.0),
            &hinf,
            &perf,
            &region,
            (0.0, 0.0),
            &options(2000),
        )
        .unwrap();
        let c = closed_form(a, p, gamma, rho, eps);
        assert!(c < 0.0);
        assert!(r.pass, "{r:?}");
        assert!(r.max_residual <= 0.0 && r.max_residual > -1e-6, "{r:?}");
        assert!((r.max_normalized - c).abs() < 1e-12, "{r:?}");
        assert!((r.margin + c).abs() < 1e-12);
        // The exact matrix test agrees: M = c.
        let m = quadratic_hji_matrix(
            &Matrix1::new(a),
            &Matrix1::new(1.0),
            &Matrix1::new(1.0),
            &Matrix1::new(p),
            gamma,
            &Matrix1::new(rho),
            &Matrix1::new(eps),
        )
        .unwrap();
        assert!((m[(0, 0)] - c).abs() < 1e-14);
        assert!((max_symmetric_eigenvalue(&m).unwrap() - c).abs() < 1e-14);
    }

    #[test]
    fn violation_is_found_at_the_boundary_and_the_worst_time() {
        // a(t) = −1 + 2 sin t: H/x² is largest at t = π/2, on |x| = 2.
        let (p, gamma, rho, eps) = (3.0, 2.0, 0.5, 0.1);
        let sys = Scalar1 { a0: -1.0, a1: 2.0 };
        let hinf =
            NonlinearHInf::new(QuadraticStorage::new(Matrix1::new(p)).unwrap(), gamma).unwrap();
        let perf = WeightedStateOutput {
            output_weight: rho,
            epsilon: eps,
        };
        let region = Region::symmetric_box(Vector1::new(2.0));
        // A closure g1 (constant here) exercises the state-dependent route.
        let g1 = |_: &SVector<f64, 1>, _: f64| Matrix1::new(1.0);
        let r = verify_hji(&sys, &g1, &hinf, &perf, &region, (0.0, 3.0), &options(500)).unwrap();
        let c = closed_form(1.0, p, gamma, rho, eps);
        assert!(!r.pass);
        assert!(
            (r.max_residual - 4.0 * c).abs() < 1e-9,
            "{r:?} vs {}",
            4.0 * c
        );
        assert!((r.argmax[0].abs() - 2.0).abs() < 1e-12);
        assert!(
            (r.t_at_max - core::f64::consts::FRAC_PI_2).abs() < 1e-4,
            "{r:?}"
        );
        assert!((r.max_normalized - c).abs() < 1e-9);
        assert!((r.terms_at_max.residual - r.max_residual).abs() < 1e-12);
    }

    #[test]
    fn ellipsoid_maximum_matches_the_generalised_eigenvalue() {
        // ẋ = A x + B u + g1 w with an indefinite M; on xᵀQx ≤ 1 the maximum of xᵀMx is
        // λ_max(L⁻¹ M L⁻ᵀ) for Q = L Lᵀ (diagonal Q here: scale by Q^{-1/2}).
        struct Lin;
        impl AffineSystem<f64, 2, 1, 1> for Lin {
            fn drift(&self, x: &SVector<f64, 2>, _: f64) -> SVector<f64, 2> {
                Matrix2::new(0.5, 1.0, 0.0, -2.0) * x
            }
            fn input_matrix(&self, _: &SVector<f64, 2>, _: f64) -> SMatrix<f64, 2, 1> {
                Vector2::new(0.0, 1.0)
            }
            fn unmatched_matrix(&self, _: &SVector<f64, 2>, _: f64) -> SMatrix<f64, 2, 1> {
                Vector2::new(1.0, 0.0)
            }
        }
        let p = Matrix2::new(2.0, 0.3, 0.3, 1.0);
        let gamma = 1.5;
        let hinf = NonlinearHInf::new(QuadraticStorage::new(p).unwrap(), gamma).unwrap();
        let perf = WeightedStateOutput {
            output_weight: 0.3,
            epsilon: 0.05,
        };
        let m = quadratic_hji_matrix(
            &Matrix2::new(0.5, 1.0, 0.0, -2.0),
            &Vector2::new(0.0, 1.0),
            &Vector2::new(1.0, 0.0),
            &p,
            gamma,
            &(Matrix2::identity() * 0.3),
            &(Matrix2::identity() * 0.05),
        )
        .unwrap();
        // The matrix reproduces H pointwise.
        let x = Vector2::new(0.4, -0.7);
        let h = hji_residual(&Lin, &Vector2::new(1.0, 0.0), &hinf, &perf, &x, 0.0);
        assert!((h.residual - x.dot(&(m * x))).abs() < 1e-13);
        let q = Matrix2::new(4.0, 0.0, 0.0, 0.25);
        let s = Matrix2::new(0.5, 0.0, 0.0, 2.0); // Q^{-1/2}
        let expected = max_symmetric_eigenvalue(&(s * m * s)).unwrap();
        assert!(expected > 0.0);
        let region = Region::Ellipsoid {
            center: Vector2::zeros(),
            shape: q,
        };
        let r = verify_hji(
            &Lin,
            &Vector2::new(1.0, 0.0),
            &hinf,
            &perf,
            &region,
            (0.0, 0.0),
            &options(4000),
        )
        .unwrap();
        assert!(
            (r.max_residual - expected).abs() < 1e-8,
            "{r:?} vs {expected}"
        );
        assert!(region.contains(&r.argmax));
        let lmax = max_symmetric_eigenvalue(&m).unwrap();
        assert!((r.max_normalized - lmax).abs() < 1e-8, "{r:?} vs {lmax}");
        let eig = symmetric_eigenvalues(&m).unwrap();
        assert!(eig[0] <= eig[1]);
    }

    #[test]
    fn bad_inputs_are_errors() {
        let sys = Scalar1 { a0: -1.0, a1: 0.0 };
        let hinf =
            NonlinearHInf::new(QuadraticStorage::new(Matrix1::new(1.0)).unwrap(), 1.0).unwrap();
        let perf = WeightedStateOutput {
            output_weight: 1.0,
            epsilon: 0.0,
        };
        let g1 = Matrix1::new(1.0);
        let inverted = Region::Box {
            lower: Vector1::new(1.0),
            upper: Vector1::new(-1.0),
        };
        let o = options(10);
        assert!(verify_hji(&sys, &g1, &hinf, &perf, &inverted, (0.0, 0.0), &o).is_err());
        let not_pd = Region::Ellipsoid {
            center: Vector1::zeros(),
            shape: Matrix1::new(-1.0),
        };
        assert!(verify_hji(&sys, &g1, &hinf, &perf, &not_pd, (0.0, 0.0), &o).is_err());
        let region = Region::ball(1.0);
        assert!(verify_hji(&sys, &g1, &hinf, &perf, &region, (1.0, 0.0), &o).is_err());
        assert!(verify_hji(&sys, &g1, &hinf, &perf, &region, (0.0, 0.0), &options(0)).is_err());
        let m1 = Matrix1::new(1.0);
        assert!(quadratic_hji_matrix(&m1, &m1, &m1, &m1, 0.0, &m1, &m1).is_err());
        assert_eq!(first_primes(5), vec![2, 3, 5, 7, 11]);
        assert_eq!(radical_inverse(3, 2), 0.75);
    }
}

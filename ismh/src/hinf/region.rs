//! The largest region on which the HJI inequality H ≤ 0 of docs/method.md §3 \[19\] holds: a
//! bisection on the size of a box or ellipsoid around an operating point, each size
//! checked by [`verify_hji`].
//!
//! A storage function from a linearisation (e.g. [`crate::hinf::riccati`]) certifies the
//! nonlinear plant only near the operating point. Given a base region Ω (a box or an
//! ellipsoid centred at the operating point) this module finds the largest scale r
//! such that H ≤ 0 on r·Ω (scaled about its centre) as far as [`verify_hji`]'s sampling
//! and local searches can tell: a failing scale is definite (a point with H > 0 was
//! found), a passing one is evidence, not proof. Regions are nested in r, so the
//! bisection is well defined.
//!
//! # Example
//! ```
//! use ismh::hinf::region::{largest_certified_region, RegionSearch};
//! use ismh::hinf::verify::{Region, VerifyOptions};
//! use ismh::{AffineSystem, NonlinearHInf, QuadraticStorage, WeightedStateOutput};
//! use nalgebra::{Matrix1, SMatrix, SVector, Vector1};
//!
//! /// ẋ = −x + x³ + u + w: the cubic term defeats V = x² for |x| large.
//! struct Cubic;
//! impl AffineSystem<f64, 1, 1, 1> for Cubic {
//!     fn drift(&self, x: &SVector<f64, 1>, _: f64) -> SVector<f64, 1> { Vector1::new(-x[0] + x[0].powi(3)) }
//!     fn input_matrix(&self, _: &SVector<f64, 1>, _: f64) -> SMatrix<f64, 1, 1> { Matrix1::new(1.0) }
//!     fn unmatched_matrix(&self, _: &SVector<f64, 1>, _: f64) -> SMatrix<f64, 1, 1> { Matrix1::new(1.0) }
//! }
//! // V = x² (P = 2), γ = 1, ρ = 0, ε = 0: H = 2x(−x + x³) + x² − x² = 2x²(x² − 1) ≤ 0 ⇔ |x| ≤ 1.
//! let hinf = NonlinearHInf::new(QuadraticStorage::new(Matrix1::new(2.0))?, 1.0)?;
//! let perf = WeightedStateOutput { output_weight: 0.0, epsilon: 0.0 };
//! let base = Region::symmetric_box(Vector1::new(1.0));
//! let options = VerifyOptions { samples: 200, refine_evaluations: 500, ..VerifyOptions::default() };
//! let found = largest_certified_region(&Cubic, &Matrix1::new(1.0), &hinf, &perf, &base, (0.0, 0.0),
//!     &options, &RegionSearch { max_scale: 4.0, rel_tol: 1e-4, ..RegionSearch::default() })?;
//! assert!((found.scale - 1.0).abs() < 2e-4);
//! # Ok::<(), ismh::Error>(())
//! ```

use nalgebra::SVector;
use serde::{Deserialize, Serialize};

use crate::error::{Error, Result};
use crate::hinf::storage::{NonlinearHInf, PerformanceOutput, StorageFunction};
use crate::hinf::verify::{verify_hji, DisturbanceMatrix, HjiReport, Region, VerifyOptions};
use crate::model::system::AffineSystem;
use crate::scalar::{lit, Scalar};

/// Settings of [`largest_certified_region`].
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct RegionSearch {
    /// The largest scale tried (the base region times this).
    pub max_scale: f64,
    /// Stop when (failing − passing) ≤ `rel_tol` × passing.
    pub rel_tol: f64,
    /// At most this many checks.
    pub max_checks: usize,
}

impl Default for RegionSearch {
    fn default() -> Self {
        RegionSearch {
            max_scale: 1.0,
            rel_tol: 1e-3,
            max_checks: 60,
        }
    }
}

/// What [`largest_certified_region`] found.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(bound(
    serialize = "T: Scalar + Serialize",
    deserialize = "T: Scalar + Deserialize<'de>"
))]
pub struct CertifiedRegion<T: Scalar, const N: usize> {
    /// The largest scale r that passed (0 when none did).
    pub scale: f64,
    /// The region r·Ω.
    pub region: Region<T, N>,
    /// The smallest scale that failed (`None` when `max_scale` passed).
    pub failing_scale: Option<f64>,
    /// A point with H > 0 at the failing scale.
    pub counterexample: Option<SVector<T, N>>,
    /// The verification at the certified scale (`None` when no positive scale passed).
    pub report: Option<HjiReport<T, N>>,
    /// Number of verifications run.
    pub checks: usize,
}

/// The base region scaled by r about its centre: a box's half-widths times r, an
/// ellipsoid's semi-axes times r (shape matrix / r²).
pub fn scaled_region<T: Scalar, const N: usize>(base: &Region<T, N>, r: f64) -> Region<T, N> {
    let r_t: T = lit(r);
    match base {
        Region::Box { lower, upper } => {
            let center = (lower + upper) * lit::<T>(0.5);
            let half = (upper - lower) * lit::<T>(0.5);
            Region::Box {
                lower: center - half * r_t,
                upper: center + half * r_t,
            }
        }
        Region::Ellipsoid { center, shape } => Region::Ellipsoid {
            center: *center,
            shape: shape / (r_t * r_t),
        },
    }
}

/// The largest scale r ≤ `search.max_scale` with H ≤ `options.tolerance` on r·`base`
/// found by [`verify_hji`] (module docs), by bisection.
///
/// # Errors
/// Invalid search settings ([`Error::InvalidParameter`] naming `region.max_scale`,
/// `region.rel_tol` or `region.max_checks`) and every error of [`verify_hji`].
#[allow(clippy::too_many_arguments)]
pub fn largest_certified_region<T, S, G, V, Z, const N: usize, const M: usize, const P: usize>(
    system: &S,
    g1: &G,
    hinf: &NonlinearHInf<T, V>,
    performance: &Z,
    base: &Region<T, N>,
    time: (T, T),
    options: &VerifyOptions,
    search: &RegionSearch,
) -> Result<CertifiedRegion<T, N>>
where
    T: Scalar,
    S: AffineSystem<T, N, M, P>,
    G: DisturbanceMatrix<T, N, P>,
    V: StorageFunction<T, N>,
    Z: PerformanceOutput<T, N>,
{
    crate::error::require_positive("region.max_scale", search.max_scale)?;
    if !(search.rel_tol > 0.0 && search.rel_tol < 1.0) {
        return Err(Error::invalid(
            "region.rel_tol",
            search.rel_tol,
            "in (0, 1)",
        ));
    }
    if search.max_checks == 0 {
        return Err(Error::invalid("region.max_checks", 0.0, ">= 1"));
    }
    // A region passes when neither search found H > tolerance: the largest residual,
    // and H at the maximiser of H/‖x‖² (which finds violations near the boundary that
    // the search for the largest H, drawn to H ≈ 0 at the origin, can miss).
    let tolerance: T = lit(options.tolerance);
    let check = |r: f64| -> Result<(bool, HjiReport<T, N>)> {
        let report = verify_hji(
            system,
            g1,
            hinf,
            performance,
            &scaled_region(base, r),
            time,
            options,
        )?;
        let at_normalized = report.max_normalized * report.argmax_normalized.norm_squared();
        let pass = report.pass && at_normalized <= tolerance;
        Ok((pass, report))
    };
    let mut checks = 1;
    let (top_pass, top) = check(search.max_scale)?;
    if top_pass {
        return Ok(CertifiedRegion {
            scale: search.max_scale,
            region: scaled_region(base, search.max_scale),
            failing_scale: None,
            counterexample: None,
            report: Some(top),
            checks,
        });
    }
    let (mut lo, mut hi) = (0.0_f64, search.max_scale);
    let mut passing: Option<HjiReport<T, N>> = None;
    let worst_point = |report: &HjiReport<T, N>| {
        if report.max_residual > tolerance {
            report.argmax
        } else {
            report.argmax_normalized
        }
    };
    let mut counterexample = worst_point(&top);
    while checks < search.max_checks && (hi - lo) > search.rel_tol * lo.max(hi * 1e-12) {
        let mid = 0.5 * (lo + hi);
        checks += 1;
        let (pass, report) = check(mid)?;
        if pass {
            lo = mid;
            passing = Some(report);
        } else {
            hi = mid;
            counterexample = worst_point(&report);
        }
    }
    Ok(CertifiedRegion {
        scale: lo,
        region: scaled_region(base, lo),
        failing_scale: Some(hi),
        counterexample: Some(counterexample),
        report: passing,
        checks,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::hinf::storage::{QuadraticStorage, WeightedStateOutput};
    use nalgebra::{Matrix1, Matrix2, SMatrix, Vector1, Vector2};

    /// ẋ = −x + x³ + u + w.
    struct Cubic;
    impl AffineSystem<f64, 1, 1, 1> for Cubic {
        fn drift(&self, x: &SVector<f64, 1>, _: f64) -> SVector<f64, 1> {
            Vector1::new(-x[0] + x[0].powi(3))
        }
        fn input_matrix(&self, _: &SVector<f64, 1>, _: f64) -> SMatrix<f64, 1, 1> {
            Matrix1::new(1.0)
        }
        fn unmatched_matrix(&self, _: &SVector<f64, 1>, _: f64) -> SMatrix<f64, 1, 1> {
            Matrix1::new(1.0)
        }
    }

    #[test]
    fn bisection_finds_the_closed_form_boundary() {
        // H = 2x²(x² − 1) + ε x² with ε = 0.5: H ≤ 0 ⇔ x² ≤ 1 − ε/2 = 0.75.
        let hinf =
            NonlinearHInf::new(QuadraticStorage::new(Matrix1::new(2.0)).unwrap(), 1.0).unwrap();
        let perf = WeightedStateOutput {
            output_weight: 0.0,
            epsilon: 0.5,
        };
        let options = VerifyOptions {
            samples: 500,
            refine_evaluations: 1000,
            ..VerifyOptions::default()
        };
        let search = RegionSearch {
            max_scale: 3.0,
            rel_tol: 1e-5,
            max_checks: 60,
        };
        let base = Region::symmetric_box(Vector1::new(1.0));
        let found = largest_certified_region(
            &Cubic,
            &Matrix1::new(1.0),
            &hinf,
            &perf,
            &base,
            (0.0, 0.0),
            &options,
            &search,
        )
        .unwrap();
        let exact = 0.75f64.sqrt();
        assert!(
            found.scale <= exact && found.scale > exact * (1.0 - 2e-5),
            "{found:?}"
        );
        assert!(found.failing_scale.unwrap() >= exact);
        assert!(found.counterexample.unwrap()[0].abs() > exact);
        // An ellipsoid scales by its semi-axes.
        let ell = Region::<f64, 2>::Ellipsoid {
            center: Vector2::new(1.0, 0.0),
            shape: Matrix2::new(4.0, 0.0, 0.0, 1.0),
        };
        match scaled_region(&ell, 2.0) {
            Region::Ellipsoid { shape, center } => {
                assert_eq!(shape, Matrix2::new(1.0, 0.0, 0.0, 0.25));
                assert_eq!(center, Vector2::new(1.0, 0.0));
            }
            other => panic!("{other:?}"),
        }
        let bad = RegionSearch {
            rel_tol: 0.0,
            ..search
        };
        assert!(largest_certified_region(
            &Cubic,
            &Matrix1::new(1.0),
            &hinf,
            &perf,
            &base,
            (0.0, 0.0),
            &options,
            &bad
        )
        .is_err());
    }
}

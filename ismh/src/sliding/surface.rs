//! The integral sliding surface of docs/method.md §2, equations \[9\]–\[15\].
//!
//! ```text
//! s(t) = D [ x(t) − x(t0) − ∫_{t0}^{t} ( f(x,τ) + B(x,τ) u0(τ) ) dτ ],   s(t0) = 0
//! ṡ    = DB (u1 + w_m) + D B⊥ w_u
//! ```
//!
//! The integral is carried as a controller state of dimension M, ζ = D∫(f + B u0) dτ,
//! advanced by the simulator with rate [`IntegralSlidingSurface::integral_rate`], so that
//! s = D(x − x(t0)) − ζ. The surface is settings only (D): x(t0) belongs to the run and is
//! passed in, as a controller keeps it in its run context (docs/method.md §2).

use nalgebra::{SMatrix, SVector};
use serde::{Deserialize, Serialize};

use crate::error::{Error, Result};
use crate::model::system::{AffineSystem, LinearSystem};
use crate::scalar::Scalar;

/// A sliding surface s(x, ζ) with an internal integral state ζ ∈ Rᴹ, anchored at the
/// run's initial error x(t0) so that s(t0) = 0 with ζ(t0) = 0 (docs/method.md §2 \[9\]).
pub trait SlidingSurface<T: Scalar, const N: usize, const M: usize> {
    /// The sliding variable s for the error x and the integral state ζ, in the run that
    /// started at the error `x0` = x(t0).
    fn value(
        &self,
        x0: &SVector<T, N>,
        x: &SVector<T, N>,
        integral: &SVector<T, M>,
    ) -> SVector<T, M>;

    /// ζ̇ = D (f(x,t) + B(x,t) u0), the rate of the integral state.
    fn integral_rate<S, const P: usize>(
        &self,
        system: &S,
        x: &SVector<T, N>,
        t: T,
        u0: &SVector<T, M>,
    ) -> SVector<T, M>
    where
        S: AffineSystem<T, N, M, P>;

    /// The direction the switching law acts on, ξ = (DB)ᵀ s (docs/method.md §2, erratum E1).
    fn switching_direction<S, const P: usize>(
        &self,
        system: &S,
        x: &SVector<T, N>,
        t: T,
        s: &SVector<T, M>,
    ) -> SVector<T, M>
    where
        S: AffineSystem<T, N, M, P>;
}

/// The linear integral sliding surface of spec \[9\] with a constant D ∈ R^{M×N}.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct IntegralSlidingSurface<T: Scalar, const N: usize, const M: usize> {
    /// The surface matrix D (DB must be nonsingular).
    pub d: SMatrix<T, M, N>,
}

impl<T: Scalar, const N: usize, const M: usize> IntegralSlidingSurface<T, N, M> {
    /// A surface with matrix D.
    pub fn new(d: SMatrix<T, M, N>) -> Self {
        IntegralSlidingSurface { d }
    }

    /// (DA, DB) on a linear time-invariant system: then ζ̇ = D(Ax + B u0) =
    /// DA x + DB u0 (\[9\]) and ξ = (DB)ᵀ s (\[10\]) need no N-vector products.
    pub fn projections<const P: usize>(
        &self,
        system: &LinearSystem<T, N, M, P>,
    ) -> (SMatrix<T, M, N>, SMatrix<T, M, M>) {
        (self.d * system.a, self.d * system.b)
    }

    /// DB(x, t) (M × M).
    pub fn db<S, const P: usize>(&self, system: &S, x: &SVector<T, N>, t: T) -> SMatrix<T, M, M>
    where
        S: AffineSystem<T, N, M, P>,
    {
        self.d * system.input_matrix(x, t)
    }

    /// (DB)⁻¹ at (x, t).
    ///
    /// # Errors
    /// [`Error::Singular`] when DB is not invertible: choose D with DB nonsingular.
    pub fn db_inverse<S, const P: usize>(
        &self,
        system: &S,
        x: &SVector<T, N>,
        t: T,
    ) -> Result<SMatrix<T, M, M>>
    where
        S: AffineSystem<T, N, M, P>,
    {
        self.db(system, x, t)
            .try_inverse()
            .ok_or_else(|| Error::Singular {
                what: "DB (sliding surface matrix times input matrix)".into(),
                t: crate::scalar::to_f64(t),
                hint: "choose the surface matrix D so that D·B(x,t) is nonsingular".into(),
            })
    }

    /// The projection of the unmatched channel onto the sliding manifold,
    /// g1 = [I − B (DB)⁻¹ D] B⊥ (spec \[14\]–\[15\]).
    ///
    /// # Errors
    /// [`Error::Singular`] when DB is singular.
    pub fn reduced_disturbance_matrix<S, const P: usize>(
        &self,
        system: &S,
        x: &SVector<T, N>,
        t: T,
    ) -> Result<SMatrix<T, N, P>>
    where
        S: AffineSystem<T, N, M, P>,
    {
        let b = system.input_matrix(x, t);
        let inv = self.db_inverse(system, x, t)?;
        let projector = SMatrix::<T, N, N>::identity() - b * inv * self.d;
        Ok(projector * system.unmatched_matrix(x, t))
    }

    /// The equivalent control u1eq = −w_m − (DB)⁻¹ D B⊥ w_u (docs/method.md §2).
    ///
    /// # Errors
    /// [`Error::Singular`] when DB is singular.
    pub fn equivalent_control<S, const P: usize>(
        &self,
        system: &S,
        x: &SVector<T, N>,
        t: T,
        w_m: &SVector<T, M>,
        w_u: &SVector<T, P>,
    ) -> Result<SVector<T, M>>
    where
        S: AffineSystem<T, N, M, P>,
    {
        let inv = self.db_inverse(system, x, t)?;
        Ok(-w_m - inv * self.d * system.unmatched_matrix(x, t) * w_u)
    }

    /// The ISM gain bounds at (x, t) for disturbance bounds W_m, W_u (docs/method.md §2).
    ///
    /// # Errors
    /// [`Error::Singular`] when DB is singular.
    pub fn gain_bounds<S, const P: usize>(
        &self,
        system: &S,
        x: &SVector<T, N>,
        t: T,
        w_m_bound: T,
        w_u_bound: T,
    ) -> Result<GainBounds<T>>
    where
        S: AffineSystem<T, N, M, P>,
    {
        let inv = self.db_inverse(system, x, t)?;
        let coupling = inv * self.d * system.unmatched_matrix(x, t);
        let b = system.input_matrix(x, t);
        let bp = system.unmatched_matrix(x, t);
        let (b_norm, bp_norm) = (spectral_norm(&b), spectral_norm(&bp));
        let ratio = if b_norm > T::zero() {
            bp_norm / b_norm
        } else {
            T::zero()
        };
        Ok(GainBounds {
            exact: w_m_bound + infinity_norm(&coupling) * w_u_bound,
            paper: w_m_bound + ratio * w_u_bound,
        })
    }
}

/// Lower bounds a switching gain Γ must exceed (docs/method.md §2).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct GainBounds<T> {
    /// W_m + ‖(DB)⁻¹ D B⊥‖∞ W_u: from V̇ ≤ −‖ξ‖₁(Γ − W_m − ‖(DB)⁻¹DB⊥‖∞ W_u).
    pub exact: T,
    /// The paper's more conservative form \[11\]: W_m + (‖B⊥‖/‖B‖) W_u (spectral norms).
    pub paper: T,
}

/// The spectral norm (largest singular value) of a matrix. Allocates: for set-up and
/// validation, not for the simulation loop.
pub fn spectral_norm<T: Scalar, const R: usize, const C: usize>(a: &SMatrix<T, R, C>) -> T {
    if R == 0 || C == 0 {
        return T::zero();
    }
    nalgebra::DMatrix::from_column_slice(R, C, a.as_slice())
        .singular_values()
        .max()
}

/// The induced ∞-norm of a matrix: the largest absolute row sum.
pub fn infinity_norm<T: Scalar, const R: usize, const C: usize>(a: &SMatrix<T, R, C>) -> T {
    let mut best = T::zero();
    for i in 0..R {
        let mut sum = T::zero();
        for j in 0..C {
            sum += a[(i, j)].abs();
        }
        if sum > best {
            best = sum;
        }
    }
    best
}

impl<T: Scalar, const N: usize, const M: usize> SlidingSurface<T, N, M>
    for IntegralSlidingSurface<T, N, M>
{
    #[inline]
    fn value(
        &self,
        x0: &SVector<T, N>,
        x: &SVector<T, N>,
        integral: &SVector<T, M>,
    ) -> SVector<T, M> {
        self.d * (x - x0) - integral
    }

    #[inline]
    fn integral_rate<S, const P: usize>(
        &self,
        system: &S,
        x: &SVector<T, N>,
        t: T,
        u0: &SVector<T, M>,
    ) -> SVector<T, M>
    where
        S: AffineSystem<T, N, M, P>,
    {
        self.d * (system.drift(x, t) + system.input_matrix(x, t) * u0)
    }

    #[inline]
    fn switching_direction<S, const P: usize>(
        &self,
        system: &S,
        x: &SVector<T, N>,
        t: T,
        s: &SVector<T, M>,
    ) -> SVector<T, M>
    where
        S: AffineSystem<T, N, M, P>,
    {
        self.db(system, x, t).transpose() * s
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::{Matrix2, RowVector2, Vector1, Vector2};

    /// ẋ1 = x2 + w_u, ẋ2 = −x1 + 2(u + w_m): B = (0, 2), B⊥ = (1, 0).
    struct Toy;
    impl AffineSystem<f64, 2, 1, 1> for Toy {
        fn drift(&self, x: &SVector<f64, 2>, _t: f64) -> SVector<f64, 2> {
            Vector2::new(x[1], -x[0])
        }
        fn input_matrix(&self, _x: &SVector<f64, 2>, _t: f64) -> SMatrix<f64, 2, 1> {
            Vector2::new(0.0, 2.0)
        }
        fn unmatched_matrix(&self, _x: &SVector<f64, 2>, _t: f64) -> SMatrix<f64, 2, 1> {
            Vector2::new(1.0, 0.0)
        }
    }

    #[test]
    fn surface_vanishes_at_start_and_projection_removes_input_direction() {
        let s = IntegralSlidingSurface::new(RowVector2::new(1.0, 1.0));
        let x0 = Vector2::new(0.3, -0.2);
        assert_eq!(s.value(&x0, &x0, &Vector1::zeros()), Vector1::new(0.0));
        // DB = 2, (DB)⁻¹ D B⊥ = 1/2, g1 = B⊥ − B·(1/2) = (1, −1).
        let g1 = s.reduced_disturbance_matrix(&Toy, &x0, 0.0).unwrap();
        assert_eq!(g1, Vector2::new(1.0, -1.0));
        // D g1 = 0: on the manifold the unmatched channel does not move s.
        assert_eq!((s.d * g1)[0], 0.0);
        let bounds = s.gain_bounds(&Toy, &x0, 0.0, 1.0, 2.0).unwrap();
        assert_eq!(bounds.exact, 1.0 + 0.5 * 2.0);
        assert_eq!(bounds.paper, 1.0 + 0.5 * 2.0);
        let ueq = s
            .equivalent_control(&Toy, &x0, 0.0, &Vector1::new(0.4), &Vector1::new(1.0))
            .unwrap();
        assert_eq!(ueq, Vector1::new(-0.4 - 0.5));
        assert_eq!(
            s.switching_direction(&Toy, &x0, 0.0, &Vector1::new(3.0)),
            Vector1::new(6.0)
        );
    }

    #[test]
    fn singular_db_is_an_error_not_a_panic() {
        let s = IntegralSlidingSurface::new(RowVector2::new(1.0, 0.0));
        let err = s.db_inverse(&Toy, &Vector2::zeros(), 0.5).unwrap_err();
        assert!(err.to_string().contains("DB"), "{err}");
        assert!(infinity_norm(&Matrix2::new(1.0, -2.0, 0.5, 0.5)) == 3.0);
    }

    #[test]
    fn projections_give_the_rate_and_direction_on_a_linear_system() {
        // Toy as stored matrices: A = (0 1; −1 0), B = (0, 2), B⊥ = (1, 0).
        let sys = LinearSystem::new(
            Matrix2::new(0.0, 1.0, -1.0, 0.0),
            Vector2::new(0.0, 2.0),
            Vector2::new(1.0, 0.0),
        );
        let s = IntegralSlidingSurface::new(RowVector2::new(0.5, 1.0));
        let (da, db) = s.projections(&sys);
        // DA = (−1, 0.5), DB = 2 by hand.
        assert_eq!((da[0], da[1], db[0]), (-1.0, 0.5, 2.0));
        let (x, u0, sv) = (
            Vector2::new(0.3, -1.2),
            Vector1::new(0.7),
            Vector1::new(-0.4),
        );
        let rate = s.integral_rate(&Toy, &x, 0.0, &u0);
        assert!((da * x + db * u0 - rate).amax() < 1e-15);
        let xi = s.switching_direction(&Toy, &x, 0.0, &sv);
        assert!((db.transpose() * sv - xi).amax() < 1e-15);
    }
}

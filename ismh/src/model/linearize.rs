//! Linearisation of a control-affine system about an operating point, for the Riccati
//! design of [`crate::hinf::riccati`].
//!
//! About (x*, u*, t) the system of docs/method.md §1 is approximated by
//!
//! ```text
//! δẋ = A δx + B δu + B⊥ w_u,   A = ∂/∂x [f(x,t) + B(x,t) u] at (x*, u*),  B = B(x*,t),  B⊥ = B⊥(x*,t)
//! ```
//!
//! (∂B/∂x · u* belongs to A when u* ≠ 0.) A plant that knows its Jacobian implements
//! [`Linearizable`] and is linearised by [`Linearization::analytic`]; any
//! [`AffineSystem`] is linearised by central finite differences with
//! [`Linearization::numerical`]. (x*, u*) is usually an equilibrium, f + B u* = 0;
//! [`Linearization::equilibrium_residual`] says how far it is from one.
//!
//! # Example
//! ```
//! use ismh::model::linearize::Linearization;
//! use ismh::AffineSystem;
//! use nalgebra::{Matrix2, SMatrix, SVector, Vector1, Vector2};
//!
//! /// Pendulum ẍ = −sin x + u.
//! struct Pendulum;
//! impl AffineSystem<f64, 2, 1, 1> for Pendulum {
//!     fn drift(&self, x: &SVector<f64, 2>, _: f64) -> SVector<f64, 2> { Vector2::new(x[1], -x[0].sin()) }
//!     fn input_matrix(&self, _: &SVector<f64, 2>, _: f64) -> SMatrix<f64, 2, 1> { Vector2::new(0.0, 1.0) }
//!     fn unmatched_matrix(&self, _: &SVector<f64, 2>, _: f64) -> SMatrix<f64, 2, 1> { Vector2::new(1.0, 0.0) }
//! }
//! // About the inverted position x = π: A = [[0, 1], [1, 0]].
//! let lin = Linearization::numerical(&Pendulum, &Vector2::new(std::f64::consts::PI, 0.0), &Vector1::zeros(), 0.0)?;
//! assert!((lin.a - Matrix2::new(0.0, 1.0, 1.0, 0.0)).amax() < 1e-9);
//! assert!(lin.equilibrium_residual < 1e-15);
//! # Ok::<(), ismh::Error>(())
//! ```

use nalgebra::{SMatrix, SVector};
use serde::{Deserialize, Serialize};

use crate::error::{Error, Result};
use crate::model::system::AffineSystem;
use crate::scalar::{to_f64, Scalar};

/// A system that provides its own state Jacobian ∂/∂x [f(x,t) + B(x,t) u].
pub trait Linearizable<T: Scalar, const N: usize, const M: usize> {
    /// ∂/∂x [f(x,t) + B(x,t) u] at (x, u, t).
    fn state_jacobian(&self, x: &SVector<T, N>, u: &SVector<T, M>, t: T) -> SMatrix<T, N, N>;
}

impl<T, S, const N: usize, const M: usize> Linearizable<T, N, M> for Box<S>
where
    T: Scalar,
    S: Linearizable<T, N, M> + ?Sized,
{
    #[inline]
    fn state_jacobian(&self, x: &SVector<T, N>, u: &SVector<T, M>, t: T) -> SMatrix<T, N, N> {
        (**self).state_jacobian(x, u, t)
    }
}

/// ∂/∂x [f(x,t) + B(x,t) u] by central differences, with step
/// h_j = ε^{1/3} max(1, |x_j|) (ε the machine epsilon): truncation and rounding errors
/// are then both O(ε^{2/3}) relative, about 1e-11 in f64.
pub fn numerical_jacobian<T, S, const N: usize, const M: usize, const P: usize>(
    system: &S,
    x: &SVector<T, N>,
    u: &SVector<T, M>,
    t: T,
) -> SMatrix<T, N, N>
where
    T: Scalar,
    S: AffineSystem<T, N, M, P>,
{
    let field = |x: &SVector<T, N>| system.drift(x, t) + system.input_matrix(x, t) * u;
    let base_step = T::default_epsilon().cbrt();
    let mut jac = SMatrix::<T, N, N>::zeros();
    for j in 0..N {
        let h0 = base_step * x[j].abs().max(T::one());
        let (mut plus, mut minus) = (*x, *x);
        plus[j] += h0;
        minus[j] -= h0;
        // The steps actually taken, after rounding of x ± h.
        let h = plus[j] - minus[j];
        let column = (field(&plus) - field(&minus)) / h;
        jac.set_column(j, &column);
    }
    jac
}

/// The linear model δẋ = A δx + B δu + B⊥ w_u about (x*, u*, t).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Linearization<T: Scalar, const N: usize, const M: usize, const P: usize> {
    /// The operating state x*.
    pub state: SVector<T, N>,
    /// The operating input u*.
    pub input: SVector<T, M>,
    /// The time it was taken at.
    pub t: T,
    /// A = ∂/∂x [f + B u*] at x*.
    pub a: SMatrix<T, N, N>,
    /// B(x*, t).
    pub b: SMatrix<T, N, M>,
    /// B⊥(x*, t).
    pub b_perp: SMatrix<T, N, P>,
    /// ‖f(x*,t) + B(x*,t) u*‖∞: zero at an equilibrium.
    pub equilibrium_residual: T,
}

impl<T: Scalar, const N: usize, const M: usize, const P: usize> Linearization<T, N, M, P> {
    /// Linearisation with the system's own Jacobian ([`Linearizable`]).
    ///
    /// # Errors
    /// [`Error::NonFinite`] when a matrix has a non-finite entry at the point.
    pub fn analytic<S>(system: &S, x: &SVector<T, N>, u: &SVector<T, M>, t: T) -> Result<Self>
    where
        S: AffineSystem<T, N, M, P> + Linearizable<T, N, M>,
    {
        Self::assemble(system, x, u, t, system.state_jacobian(x, u, t))
    }

    /// Linearisation by central finite differences ([`numerical_jacobian`]).
    ///
    /// # Errors
    /// [`Error::NonFinite`] when a matrix has a non-finite entry at the point.
    pub fn numerical<S>(system: &S, x: &SVector<T, N>, u: &SVector<T, M>, t: T) -> Result<Self>
    where
        S: AffineSystem<T, N, M, P>,
    {
        Self::assemble(system, x, u, t, numerical_jacobian(system, x, u, t))
    }

    fn assemble<S>(
        system: &S,
        x: &SVector<T, N>,
        u: &SVector<T, M>,
        t: T,
        a: SMatrix<T, N, N>,
    ) -> Result<Self>
    where
        S: AffineSystem<T, N, M, P>,
    {
        let b = system.input_matrix(x, t);
        let b_perp = system.unmatched_matrix(x, t);
        let residual = (system.drift(x, t) + b * u).amax();
        let finite = a
            .iter()
            .chain(b.iter())
            .chain(b_perp.iter())
            .all(|v| v.is_finite())
            && residual.is_finite();
        if !finite {
            return Err(Error::NonFinite {
                what: "linearisation".into(),
                t: to_f64(t),
                detail: format!(
                    ", at x = {:?}: the plant's A, B or B⊥ is not finite there; choose \
                     another operating point",
                    x.as_slice()
                ),
            });
        }
        Ok(Linearization {
            state: *x,
            input: *u,
            t,
            a,
            b,
            b_perp,
            equilibrium_residual: residual,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::{Matrix2, Vector1, Vector2};

    /// ẋ1 = x2, ẋ2 = −sin x1 + (1 + x1²) u: B depends on x, so ∂B/∂x·u belongs to A.
    struct Pendulum;
    impl AffineSystem<f64, 2, 1, 1> for Pendulum {
        fn drift(&self, x: &SVector<f64, 2>, _: f64) -> SVector<f64, 2> {
            Vector2::new(x[1], -x[0].sin())
        }
        fn input_matrix(&self, x: &SVector<f64, 2>, _: f64) -> SMatrix<f64, 2, 1> {
            Vector2::new(0.0, 1.0 + x[0] * x[0])
        }
        fn unmatched_matrix(&self, _: &SVector<f64, 2>, _: f64) -> SMatrix<f64, 2, 1> {
            Vector2::new(1.0, 0.0)
        }
    }
    impl Linearizable<f64, 2, 1> for Pendulum {
        fn state_jacobian(&self, x: &SVector<f64, 2>, u: &SVector<f64, 1>, _: f64) -> Matrix2<f64> {
            Matrix2::new(0.0, 1.0, -x[0].cos() + 2.0 * x[0] * u[0], 0.0)
        }
    }

    #[test]
    fn finite_differences_agree_with_the_analytic_jacobian() {
        for (x1, u) in [(0.0, 0.0), (0.7, 0.3), (-2.0, 1.5), (30.0, -2.0)] {
            let x = Vector2::new(x1, 0.4);
            let u = Vector1::new(u);
            let a = Linearization::analytic(&Pendulum, &x, &u, 0.0).unwrap();
            let n = Linearization::numerical(&Pendulum, &x, &u, 0.0).unwrap();
            let scale = a.a.amax().max(1.0);
            assert!((a.a - n.a).amax() < 1e-8 * scale, "{:?} vs {:?}", a.a, n.a);
            assert_eq!(a.b, n.b);
        }
        // Equilibrium at x = (π/2, 0) with u = sin(π/2)/(1 + π²/4).
        let x = Vector2::new(core::f64::consts::FRAC_PI_2, 0.0);
        let u = Vector1::new(1.0 / (1.0 + x[0] * x[0]));
        let lin = Linearization::analytic(&Pendulum, &x, &u, 0.0).unwrap();
        assert!(lin.equilibrium_residual < 1e-15);
    }

    #[test]
    fn non_finite_data_is_an_error() {
        let x = Vector2::new(f64::NAN, 0.0);
        let err = Linearization::numerical(&Pendulum, &x, &Vector1::zeros(), 0.0).unwrap_err();
        assert!(err.to_string().contains("linearisation"), "{err}");
    }
}

//! Nonlinear H∞ state feedback from a storage function, docs/method.md §3, equations \[16\]–\[21\].
//!
//! For the reduced (sliding-mode) system ẋ = f + B u0 + g1 w_u with performance output
//! z = h1(x,t) + k12 u0 (‖z‖² = ‖h1‖² + ‖u0‖²), a storage function V(x,t), γ > 0 and a
//! positive definite F(x):
//!
//! ```text
//! α1 = (1/(2γ²)) g1ᵀ ∇ₓVᵀ        worst-case disturbance
//! α2 = −½ Bᵀ ∇ₓVᵀ                control, u0 = α2
//! H(x,t) = ∂V/∂t + ∇ₓV f + γ²‖α1‖² − ‖α2‖² + ‖h1‖² + F(x)           [19]
//! ```
//!
//! H ≤ 0 everywhere certifies asymptotic stability for w_u = 0 and an L2 gain from w_u
//! to z below γ.

use nalgebra::{SMatrix, SVector};
use serde::{Deserialize, Serialize};

use crate::error::{Error, Result};
use crate::model::system::{AffineSystem, LinearSystem};
use crate::scalar::Scalar;

/// A storage function V(x, t) of docs/method.md §3: positive definite, decrescent, radially
/// unbounded and locally Lipschitz.
pub trait StorageFunction<T: Scalar, const N: usize> {
    /// V(x, t).
    fn value(&self, x: &SVector<T, N>, t: T) -> T;
    /// ∇ₓV(x, t) as a column vector.
    fn gradient(&self, x: &SVector<T, N>, t: T) -> SVector<T, N>;
    /// ∂V/∂t (zero for time-invariant storage functions).
    fn time_derivative(&self, _x: &SVector<T, N>, _t: T) -> T {
        T::zero()
    }
    /// The constant symmetric P with ∇ₓV = P x for every (x, t), when V is a
    /// time-invariant quadratic form ½ xᵀPx; `None` (the default) otherwise.
    fn quadratic_form(&self) -> Option<SMatrix<T, N, N>> {
        None
    }
}

/// V(x) = ½ xᵀ P x with P symmetric (e.g. \[42\] of the flexible-joint example).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct QuadraticStorage<T: Scalar, const N: usize> {
    /// The symmetric matrix P.
    pub p: SMatrix<T, N, N>,
}

impl<T: Scalar, const N: usize> QuadraticStorage<T, N> {
    /// V = ½ xᵀ P x.
    ///
    /// # Errors
    /// [`Error::InvalidParameter`] when P has a non-finite entry or is not symmetric.
    pub fn new(p: SMatrix<T, N, N>) -> Result<Self> {
        for i in 0..N {
            for j in 0..N {
                let v = p[(i, j)];
                if !v.is_finite() {
                    return Err(Error::invalid(
                        format!("storage.P[{i}][{j}]"),
                        crate::scalar::to_f64(v),
                        "finite",
                    ));
                }
                let scale = v.abs().max(p[(j, i)].abs()).max(T::one());
                if (v - p[(j, i)]).abs() > scale * crate::scalar::lit(1e-12) {
                    return Err(Error::invalid(
                        format!("storage.P[{i}][{j}]"),
                        crate::scalar::to_f64(v),
                        format!("equal to P[{j}][{i}] (P must be symmetric)"),
                    ));
                }
            }
        }
        Ok(QuadraticStorage { p })
    }

    /// `true` when P is positive definite (Cholesky succeeds), i.e. V > 0 for x ≠ 0.
    pub fn is_positive_definite(&self) -> bool {
        self.p.cholesky().is_some()
    }
}

impl<T: Scalar, const N: usize> StorageFunction<T, N> for QuadraticStorage<T, N> {
    #[inline]
    fn value(&self, x: &SVector<T, N>, _t: T) -> T {
        x.dot(&(self.p * x)) * crate::scalar::lit(0.5)
    }
    #[inline]
    fn gradient(&self, x: &SVector<T, N>, _t: T) -> SVector<T, N> {
        self.p * x
    }
    fn quadratic_form(&self) -> Option<SMatrix<T, N, N>> {
        Some(self.p)
    }
}

/// A state feedback u0 = α(x, t) for the nominal (reduced) system.
pub trait HInfController<T: Scalar, const N: usize, const M: usize> {
    /// The nominal control u0 at (x, t) for the given system.
    fn control<S, const P: usize>(&self, system: &S, x: &SVector<T, N>, t: T) -> SVector<T, M>
    where
        S: AffineSystem<T, N, M, P>;

    /// The constant gain K with u0 = K x at every (x, t) on the linear time-invariant
    /// `system`, when the feedback is linear there; `None` (the default) otherwise. A
    /// controller may then evaluate u0 as one matrix–vector product.
    fn linear_gain<const P: usize>(
        &self,
        _system: &LinearSystem<T, N, M, P>,
    ) -> Option<SMatrix<T, M, N>> {
        None
    }
}

/// No nominal control: u0 = 0 (e.g. Cao–Xu, or iSMH with the H∞ term off).
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct ZeroFeedback;

impl<T: Scalar, const N: usize, const M: usize> HInfController<T, N, M> for ZeroFeedback {
    #[inline]
    fn control<S, const P: usize>(&self, _: &S, _: &SVector<T, N>, _: T) -> SVector<T, M>
    where
        S: AffineSystem<T, N, M, P>,
    {
        SVector::zeros()
    }

    fn linear_gain<const P: usize>(
        &self,
        _: &LinearSystem<T, N, M, P>,
    ) -> Option<SMatrix<T, M, N>> {
        Some(SMatrix::zeros())
    }
}

/// The nonlinear H∞ feedback u0 = α2 = −½ Bᵀ∇ₓVᵀ of spec \[20\]–\[21\] for a storage
/// function V and attenuation level γ.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct NonlinearHInf<T: Scalar, V> {
    /// The storage function V.
    pub storage: V,
    /// The attenuation level γ > 0 (used by α1 and the HJI residual, not by u0).
    pub gamma: T,
}

impl<T: Scalar, V> NonlinearHInf<T, V> {
    /// u0 = −½ Bᵀ∇V for storage V at level γ.
    ///
    /// # Errors
    /// [`Error::InvalidParameter`] when γ is not finite and > 0.
    pub fn new(storage: V, gamma: T) -> Result<Self> {
        if !(gamma.is_finite() && gamma > T::zero()) {
            return Err(Error::invalid(
                "hinf.gamma",
                crate::scalar::to_f64(gamma),
                "finite and > 0",
            ));
        }
        Ok(NonlinearHInf { storage, gamma })
    }

    /// The worst-case disturbance α1 = (1/(2γ²)) g1ᵀ∇ₓVᵀ.
    pub fn worst_case_disturbance<const N: usize, const P: usize>(
        &self,
        g1: &SMatrix<T, N, P>,
        x: &SVector<T, N>,
        t: T,
    ) -> SVector<T, P>
    where
        V: StorageFunction<T, N>,
    {
        g1.transpose() * self.storage.gradient(x, t)
            / (self.gamma * self.gamma * crate::scalar::lit(2.0))
    }
}

impl<T: Scalar, V: StorageFunction<T, N>, const N: usize, const M: usize> HInfController<T, N, M>
    for NonlinearHInf<T, V>
{
    #[inline]
    fn control<S, const P: usize>(&self, system: &S, x: &SVector<T, N>, t: T) -> SVector<T, M>
    where
        S: AffineSystem<T, N, M, P>,
    {
        -(system.input_matrix(x, t).transpose() * self.storage.gradient(x, t))
            * crate::scalar::lit::<T>(0.5)
    }

    /// K = −½ BᵀP when V = ½ xᵀPx (B is constant on a linear time-invariant system).
    fn linear_gain<const P: usize>(
        &self,
        system: &LinearSystem<T, N, M, P>,
    ) -> Option<SMatrix<T, M, N>> {
        self.storage
            .quadratic_form()
            .map(|p| -(system.b.transpose() * p) * crate::scalar::lit::<T>(0.5))
    }
}

/// The performance data of the HJI inequality: ‖h1(x,t)‖² and the penalty F(x).
pub trait PerformanceOutput<T: Scalar, const N: usize> {
    /// ‖h1(x, t)‖².
    fn h1_norm_squared(&self, x: &SVector<T, N>, t: T) -> T;
    /// F(x) > 0 for x ≠ 0.
    fn penalty(&self, x: &SVector<T, N>, t: T) -> T;
}

/// h1 = ρ x and F = ε‖x‖², the choice of the flexible-joint example \[39\]–\[41\].
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct WeightedStateOutput<T> {
    /// Output weight ρ (the H∞ `output_weight`, not the Cao–Xu gain; erratum E7).
    pub output_weight: T,
    /// Penalty weight ε > 0.
    pub epsilon: T,
}

impl<T: Scalar, const N: usize> PerformanceOutput<T, N> for WeightedStateOutput<T> {
    fn h1_norm_squared(&self, x: &SVector<T, N>, _t: T) -> T {
        x.norm_squared() * self.output_weight * self.output_weight
    }
    fn penalty(&self, x: &SVector<T, N>, _t: T) -> T {
        x.norm_squared() * self.epsilon
    }
}

/// The terms of the HJI residual H(x, t) of spec \[19\], so a failing point can be read.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct HjiTerms<T> {
    /// ∂V/∂t.
    pub storage_rate: T,
    /// ∇ₓV f.
    pub drift: T,
    /// γ²‖α1‖².
    pub disturbance: T,
    /// −‖α2‖².
    pub control: T,
    /// ‖h1‖².
    pub output: T,
    /// F(x).
    pub penalty: T,
    /// H = the sum of the above; H ≤ 0 is the certificate.
    pub residual: T,
}

/// Evaluates the HJI residual H(x, t) of spec \[19\] for the reduced system
/// ẋ = f + B u0 + g1 w_u, storage `hinf.storage`, level `hinf.gamma`, and performance
/// data `performance`.
pub fn hji_residual<T, S, V, Z, const N: usize, const M: usize, const P: usize>(
    system: &S,
    g1: &SMatrix<T, N, P>,
    hinf: &NonlinearHInf<T, V>,
    performance: &Z,
    x: &SVector<T, N>,
    t: T,
) -> HjiTerms<T>
where
    T: Scalar,
    S: AffineSystem<T, N, M, P>,
    V: StorageFunction<T, N>,
    Z: PerformanceOutput<T, N>,
{
    let grad = hinf.storage.gradient(x, t);
    let alpha1 = hinf.worst_case_disturbance(g1, x, t);
    let alpha2: SVector<T, M> = HInfController::<T, N, M>::control(hinf, system, x, t);
    let storage_rate = hinf.storage.time_derivative(x, t);
    let drift = grad.dot(&system.drift(x, t));
    let disturbance = alpha1.norm_squared() * hinf.gamma * hinf.gamma;
    let control = -alpha2.norm_squared();
    let output = performance.h1_norm_squared(x, t);
    let penalty = performance.penalty(x, t);
    HjiTerms {
        storage_rate,
        drift,
        disturbance,
        control,
        output,
        penalty,
        residual: storage_rate + drift + disturbance + control + output + penalty,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::{Matrix1, Vector1};

    /// ẋ = a x + u + w: scalar LTI, where the HJI reduces to a Riccati inequality.
    struct Scalar1 {
        a: f64,
    }
    impl AffineSystem<f64, 1, 1, 1> for Scalar1 {
        fn drift(&self, x: &SVector<f64, 1>, _t: f64) -> SVector<f64, 1> {
            x * self.a
        }
        fn input_matrix(&self, _: &SVector<f64, 1>, _: f64) -> SMatrix<f64, 1, 1> {
            Matrix1::new(1.0)
        }
        fn unmatched_matrix(&self, _: &SVector<f64, 1>, _: f64) -> SMatrix<f64, 1, 1> {
            Matrix1::new(1.0)
        }
    }

    #[test]
    fn scalar_hji_matches_the_riccati_closed_form() {
        // V = ½ p x²: H/x² = a p + p²/(4γ²) − p²/4 + ρ² + ε (closed form).
        let (a, p, gamma, rho, eps) = (-1.0, 3.0, 2.0, 0.5, 0.1);
        let sys = Scalar1 { a };
        let hinf =
            NonlinearHInf::new(QuadraticStorage::new(Matrix1::new(p)).unwrap(), gamma).unwrap();
        let perf = WeightedStateOutput {
            output_weight: rho,
            epsilon: eps,
        };
        let x = Vector1::new(0.7);
        let h = hji_residual(&sys, &Matrix1::new(1.0), &hinf, &perf, &x, 0.0);
        let closed = (a * p + p * p / (4.0 * gamma * gamma) - p * p / 4.0 + rho * rho + eps) * 0.49;
        assert!((h.residual - closed).abs() < 1e-12, "{h:?} vs {closed}");
        let u: SVector<f64, 1> = hinf.control(&sys, &x, 0.0);
        assert!((u[0] + 0.5 * p * 0.7).abs() < 1e-15);
    }

    #[test]
    fn asymmetric_or_non_finite_storage_is_rejected() {
        assert!(QuadraticStorage::new(nalgebra::Matrix2::new(1.0, 2.0, 0.0, 1.0)).is_err());
        assert!(QuadraticStorage::new(Matrix1::new(f64::NAN)).is_err());
        assert!(NonlinearHInf::new(ZeroFeedback, 0.0).is_err());
        assert!(QuadraticStorage::new(Matrix1::new(2.0))
            .unwrap()
            .is_positive_definite());
    }

    #[test]
    fn linear_gain_is_the_feedback_on_a_linear_system() {
        use nalgebra::{Matrix2, Vector2};
        // u0 = −½ Bᵀ P x, so K = −½ BᵀP: compare the product with the feedback itself.
        let sys = LinearSystem::new(
            Matrix2::new(0.0, 1.0, -4.0, -0.5),
            Vector2::new(0.0, 3.0),
            Vector2::new(1.0, 0.0),
        );
        let p = Matrix2::new(2.0, 0.5, 0.5, 1.5);
        let hinf = NonlinearHInf::new(QuadraticStorage::new(p).unwrap(), 1.0).unwrap();
        let k: SMatrix<f64, 1, 2> = HInfController::<f64, 2, 1>::linear_gain(&hinf, &sys).unwrap();
        assert_eq!(k, SMatrix::<f64, 1, 2>::new(-0.75, -2.25));
        for x in [Vector2::new(1.0, -2.0), Vector2::new(-0.3, 0.7)] {
            let u0: SVector<f64, 1> = hinf.control(&sys, &x, 0.0);
            assert!((k * x - u0).abs().max() < 1e-15);
        }
        let zero: SMatrix<f64, 1, 2> =
            HInfController::<f64, 2, 1>::linear_gain(&ZeroFeedback, &sys).unwrap();
        assert_eq!(zero, SMatrix::<f64, 1, 2>::zeros());
        // A storage that is not a constant quadratic form gives no gain.
        struct Quartic;
        impl StorageFunction<f64, 2> for Quartic {
            fn value(&self, x: &SVector<f64, 2>, _: f64) -> f64 {
                x.norm_squared().powi(2)
            }
            fn gradient(&self, x: &SVector<f64, 2>, _: f64) -> SVector<f64, 2> {
                x * (4.0 * x.norm_squared())
            }
        }
        let nonlinear = NonlinearHInf::new(Quartic, 1.0).unwrap();
        assert!(HInfController::<f64, 2, 1>::linear_gain(&nonlinear, &sys).is_none());
    }
}

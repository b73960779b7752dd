//! The one-link flexible-joint robot of spec §4 with a periodically varying joint
//! stiffness — explicitly time-varying data for the ∂V/∂t term of spec §3:
//!
//! ```text
//! m q̈ + g sin q + k(t) (q − θ) = w_u,      J θ̈ − k(t) (q − θ) = τ + w_m
//! k(t) = k0 (1 + a sin ω_k t),             |a| < 1 (so k(t) > 0)
//! ```
//!
//! State X = (q, q̇, θ, θ̇): f(X, t) = (q̇, (−g sin q − k(t)(q−θ))/m, θ̇, k(t)(q−θ)/J),
//! B = (0, 0, 0, 1/J), B⊥ = (0, 1/m, 0, 0). The time dependence is in the drift; the
//! input and disturbance channels of this plant do not depend on t.

use ismh::{lit, AffineSystem, Error, Result, Scalar};
use nalgebra::{SMatrix, SVector, Vector4};
use serde::{Deserialize, Serialize};

use crate::FjrParameters;

/// Constants of the varying-stiffness FJR (`k` is the mean stiffness k0).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct VaryingStiffnessParameters<T> {
    /// Link inertia coefficient m.
    pub m: T,
    /// Mean joint stiffness k0.
    pub k: T,
    /// Rotor inertia J.
    #[serde(rename = "J")]
    pub j: T,
    /// Gravity-torque coefficient g.
    pub g: T,
    /// Relative amplitude a of the stiffness variation, |a| < 1.
    pub stiffness_amplitude: T,
    /// Angular frequency ω_k of the variation (rad/s).
    pub stiffness_frequency: T,
}

impl<T: Scalar> VaryingStiffnessParameters<T> {
    /// The paper's FJR constants (spec §4) with a 20 % stiffness variation at 2 rad/s.
    pub fn paper_with_variation() -> Self {
        Self::from_fjr(FjrParameters::paper(), lit(0.2), lit(2.0))
    }

    /// FJR constants with mean stiffness `p.k` and the given variation.
    pub fn from_fjr(p: FjrParameters<T>, amplitude: T, frequency: T) -> Self {
        VaryingStiffnessParameters {
            m: p.m,
            k: p.k,
            j: p.j,
            g: p.g,
            stiffness_amplitude: amplitude,
            stiffness_frequency: frequency,
        }
    }

    /// The constant-stiffness FJR with k = k0.
    pub fn mean(&self) -> FjrParameters<T> {
        FjrParameters {
            m: self.m,
            k: self.k,
            j: self.j,
            g: self.g,
        }
    }

    /// k(t) = k0 (1 + a sin ω_k t).
    #[inline]
    pub fn stiffness(&self, t: T) -> T {
        self.k * (T::one() + self.stiffness_amplitude * (self.stiffness_frequency * t).sin())
    }

    /// k̇(t) = k0 a ω_k cos ω_k t.
    #[inline]
    pub fn stiffness_rate(&self, t: T) -> T {
        let w = self.stiffness_frequency;
        self.k * self.stiffness_amplitude * w * (w * t).cos()
    }

    /// k̈(t) = −k0 a ω_k² sin ω_k t.
    #[inline]
    pub fn stiffness_acceleration(&self, t: T) -> T {
        let w = self.stiffness_frequency;
        -self.k * self.stiffness_amplitude * w * w * (w * t).sin()
    }

    /// Checks the FJR constants as [`FjrParameters::validate`], |a| < 1 and ω_k finite
    /// and ≥ 0; `prefix` names the owner.
    ///
    /// # Errors
    /// [`Error::InvalidParameter`] naming the parameter.
    pub fn validate(&self, prefix: &str) -> Result<()> {
        self.mean().validate(prefix)?;
        let a = ismh::to_f64(self.stiffness_amplitude);
        if !(a.is_finite() && a.abs() < 1.0) {
            return Err(Error::invalid(
                format!("{prefix}.stiffness_amplitude"),
                a,
                "finite with |a| < 1 (so that k(t) > 0)",
            ));
        }
        ismh::error::require_non_negative(
            &format!("{prefix}.stiffness_frequency"),
            ismh::to_f64(self.stiffness_frequency),
        )
    }
}

impl<T: Scalar> Default for VaryingStiffnessParameters<T> {
    fn default() -> Self {
        Self::paper_with_variation()
    }
}

/// The FJR with stiffness k(t) (module docs).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(transparent)]
pub struct FlexibleJointVaryingStiffness<T> {
    /// Constants.
    pub params: VaryingStiffnessParameters<T>,
}

impl<T: Scalar> FlexibleJointVaryingStiffness<T> {
    /// A plant with validated parameters.
    ///
    /// # Errors
    /// [`Error::InvalidParameter`] for an invalid constant.
    pub fn new(params: VaryingStiffnessParameters<T>) -> Result<Self> {
        params.validate("plant")?;
        Ok(FlexibleJointVaryingStiffness { params })
    }

    /// The total energy ½m q̇² + ½J θ̇² + ½k(t)(q − θ)² − g cos q; along the motion
    /// Ė = q̇ w_u + θ̇ (τ + w_m) + ½k̇(t)(q − θ)² (the spring's explicit time dependence).
    pub fn energy(&self, x: &SVector<T, 4>, t: T) -> T {
        let p = &self.params;
        let half = lit::<T>(0.5);
        let stretch = x[0] - x[2];
        half * p.m * x[1] * x[1]
            + half * p.j * x[3] * x[3]
            + half * p.stiffness(t) * stretch * stretch
            - p.g * x[0].cos()
    }
}

impl<T: Scalar> AffineSystem<T, 4, 1, 1> for FlexibleJointVaryingStiffness<T> {
    #[inline]
    fn drift(&self, x: &SVector<T, 4>, t: T) -> SVector<T, 4> {
        let p = &self.params;
        let spring = p.stiffness(t) * (x[0] - x[2]);
        Vector4::new(x[1], (-p.g * x[0].sin() - spring) / p.m, x[3], spring / p.j)
    }

    #[inline]
    fn input_matrix(&self, _x: &SVector<T, 4>, _t: T) -> SMatrix<T, 4, 1> {
        Vector4::new(T::zero(), T::zero(), T::zero(), T::one() / self.params.j)
    }

    #[inline]
    fn unmatched_matrix(&self, _x: &SVector<T, 4>, _t: T) -> SMatrix<T, 4, 1> {
        Vector4::new(T::zero(), T::one() / self.params.m, T::zero(), T::zero())
    }

    fn state_name(&self, i: usize) -> String {
        ["q", "q_dot", "theta", "theta_dot"]
            .get(i)
            .map_or_else(|| format!("x{}", i + 1), |s| s.to_string())
    }

    fn input_name(&self, _i: usize) -> String {
        "tau".into()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn stiffness_derivatives_and_validation() {
        let p = VaryingStiffnessParameters::<f64>::paper_with_variation();
        for k in 0..10 {
            let t = 0.3 * k as f64;
            let h = 1e-5;
            let fd = (p.stiffness(t + h) - p.stiffness(t - h)) / (2.0 * h);
            assert!((fd - p.stiffness_rate(t)).abs() < 1e-6);
            let fd2 = (p.stiffness_rate(t + h) - p.stiffness_rate(t - h)) / (2.0 * h);
            assert!((fd2 - p.stiffness_acceleration(t)).abs() < 1e-5);
        }
        let bad = VaryingStiffnessParameters {
            stiffness_amplitude: 1.0,
            ..p
        };
        let e = FlexibleJointVaryingStiffness::new(bad)
            .unwrap_err()
            .to_string();
        assert!(e.contains("plant.stiffness_amplitude"), "{e}");
    }
}

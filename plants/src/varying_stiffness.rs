//! The one-link flexible-joint robot of docs/method.md §4 with a periodically varying joint
//! stiffness — explicitly time-varying data for the ∂V/∂t term of docs/method.md §3:
//!
//! ```text
//! m q̈ + g sin q + k(t) (q − θ) = w_u,      J θ̈ − k(t) (q − θ) = τ + w_m
//! k(t) = k0 (1 + a sin ω_k t),             |a| < 1 (so k(t) > 0)
//! ```
//!
//! State X = (q, q̇, θ, θ̇): f(X, t) = (q̇, (−g sin q − k(t)(q−θ))/m, θ̇, k(t)(q−θ)/J),
//! B = (0, 0, 0, 1/J), B⊥ = (0, 1/m, 0, 0). The time dependence is in the drift; the
//! input and disturbance channels of this plant do not depend on t. The equations are
//! those of [`FlexibleJoint`], evaluated with k = k(t).

use ismh::{lit, Error, Result, Scalar};
use serde::{Deserialize, Serialize};

use crate::flexible_joint::{FjrConstants, FlexibleJoint};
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
    /// The paper's FJR constants (docs/method.md §4) with a 20 % stiffness variation at 2 rad/s.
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

/// The FJR with stiffness k(t) (module docs): [`FlexibleJoint`] with these constants.
pub type FlexibleJointVaryingStiffness<T> = FlexibleJoint<VaryingStiffnessParameters<T>>;

impl<T: Scalar> FjrConstants for VaryingStiffnessParameters<T> {
    type Scalar = T;
    /// The assembled form f + B(u + w_m) + B⊥ w_u.
    const SOLVED_FORM: bool = false;

    #[inline]
    fn mean(&self) -> FjrParameters<T> {
        VaryingStiffnessParameters::mean(self)
    }

    #[inline]
    fn stiffness(&self, t: T) -> T {
        VaryingStiffnessParameters::stiffness(self, t)
    }

    fn validate(&self, prefix: &str) -> Result<()> {
        VaryingStiffnessParameters::validate(self, prefix)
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

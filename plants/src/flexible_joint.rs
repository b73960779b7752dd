//! The one-link flexible-joint robot (FJR), docs/method.md §4 equations \[28\]–\[29\]:
//!
//! ```text
//! m q̈ + g sin q + k (q − θ) = w_u        (link, unmatched disturbance)
//! J θ̈ − k (q − θ)          = τ + w_m     (rotor, matched disturbance)
//! ```
//!
//! State X = (q, q̇, θ, θ̇), input τ. In affine form f = (q̇, (−g sin q − k(q−θ))/m, θ̇,
//! k(q−θ)/J), B = (0, 0, 0, 1/J), B⊥ = (0, 1/m, 0, 0).

use ismh::{lit, Actuator, AffineSystem, Result, Scalar};
use nalgebra::{SMatrix, SVector, Vector4};
use serde::{Deserialize, Serialize};

/// Physical constants of the FJR. `m` and `g` act as inertia and gravity-torque
/// coefficients, as in the paper.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FjrParameters<T> {
    /// Link inertia coefficient m (paper: 1.0001).
    pub m: T,
    /// Joint stiffness k (paper: 100).
    pub k: T,
    /// Rotor inertia J (paper: 0.02).
    #[serde(rename = "J")]
    pub j: T,
    /// Gravity-torque coefficient g (paper: 9.81).
    pub g: T,
}

impl<T: Scalar> FjrParameters<T> {
    /// The paper's values: m = 1.0001, k = 100, J = 0.02, g = 9.81.
    pub fn paper() -> Self {
        FjrParameters {
            m: lit(1.0001),
            k: lit(100.0),
            j: lit(0.02),
            g: lit(9.81),
        }
    }

    /// Checks m, k, J finite and > 0, g finite and ≥ 0; `prefix` names the owner in
    /// messages (e.g. `plant` gives `plant.J`).
    ///
    /// # Errors
    /// [`ismh::Error::InvalidParameter`] naming the parameter and its range.
    pub fn validate(&self, prefix: &str) -> Result<()> {
        use ismh::error::{require_non_negative, require_positive};
        let f = ismh::to_f64::<T>;
        require_positive(&format!("{prefix}.m"), f(self.m))?;
        require_positive(&format!("{prefix}.k"), f(self.k))?;
        require_positive(&format!("{prefix}.J"), f(self.j))?;
        require_non_negative(&format!("{prefix}.g"), f(self.g))
    }
}

impl<T: Scalar> Default for FjrParameters<T> {
    fn default() -> Self {
        Self::paper()
    }
}

/// The constants of a one-link FJR whose joint stiffness may depend on time: the plant
/// [`FlexibleJoint`] evaluates \[28\]–\[29\] once for every such law, the constant
/// [`FjrParameters`] and the periodic
/// [`VaryingStiffnessParameters`](crate::VaryingStiffnessParameters).
pub trait FjrConstants: Copy {
    /// The scalar type.
    type Scalar: Scalar;

    /// How [`AffineSystem::dynamics`] evaluates \[28\]–\[29\]: solved for the
    /// accelerations, q̈ = (w_u − g sin q − k(q − θ))/m and θ̈ = (k(q − θ) + τ + w_m)/J
    /// (`true`), or assembled as f + B(u + w_m) + B⊥ w_u from the drift and the two
    /// channels (`false`). The two are the same equations and differ only in rounding; each
    /// law keeps the form its published results were computed with.
    const SOLVED_FORM: bool;

    /// m, J, g and the mean stiffness k (the constant-stiffness FJR, docs/method.md §4).
    fn mean(&self) -> FjrParameters<Self::Scalar>;

    /// The joint stiffness k(t).
    fn stiffness(&self, t: Self::Scalar) -> Self::Scalar;

    /// Checks every constant; `prefix` names the owner in messages (e.g. `plant` gives
    /// `plant.J`).
    ///
    /// # Errors
    /// [`ismh::Error::InvalidParameter`] naming the parameter and its range.
    fn validate(&self, prefix: &str) -> Result<()>;
}

impl<T: Scalar> FjrConstants for FjrParameters<T> {
    type Scalar = T;
    const SOLVED_FORM: bool = true;

    #[inline]
    fn mean(&self) -> FjrParameters<T> {
        *self
    }

    #[inline]
    fn stiffness(&self, _t: T) -> T {
        self.k
    }

    fn validate(&self, prefix: &str) -> Result<()> {
        FjrParameters::validate(self, prefix)
    }
}

/// The one-link flexible-joint robot of \[28\]–\[29\] with the constants `P`: the
/// paper's plant [`FlexibleJointRobot`] (constant stiffness) or
/// [`FlexibleJointVaryingStiffness`](crate::FlexibleJointVaryingStiffness) (periodic k(t)).
/// In a scenario file it is its constants, field by field.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(transparent)]
pub struct FlexibleJoint<P> {
    /// Physical constants.
    pub params: P,
}

/// The flexible-joint robot plant of \[28\]–\[29\] with constant stiffness.
pub type FlexibleJointRobot<T> = FlexibleJoint<FjrParameters<T>>;

/// The names of the state components (q, q̇, θ, θ̇), shared by the flexible-joint plants.
pub(crate) const JOINT_STATE_NAMES: [&str; 4] = ["q", "q_dot", "theta", "theta_dot"];

impl<T: Scalar, P: FjrConstants<Scalar = T>> FlexibleJoint<P> {
    /// A plant with validated parameters.
    ///
    /// # Errors
    /// [`ismh::Error::InvalidParameter`] for a non-finite or out-of-range constant.
    pub fn new(params: P) -> Result<Self> {
        params.validate("plant")?;
        Ok(FlexibleJoint { params })
    }

    /// The total energy ½m q̇² + ½J θ̇² + ½k(t)(q − θ)² − g cos q; along the motion
    /// Ė = q̇ w_u + θ̇ (τ + w_m) + ½k̇(t)(q − θ)² (the last term from the spring's explicit
    /// time dependence, zero for constant stiffness).
    pub fn energy(&self, x: &SVector<T, 4>, t: T) -> T {
        let FjrParameters { m, j, g, .. } = self.params.mean();
        let half = lit::<T>(0.5);
        let stretch = x[0] - x[2];
        half * m * x[1] * x[1]
            + half * j * x[3] * x[3]
            + half * self.params.stiffness(t) * stretch * stretch
            - g * x[0].cos()
    }
}

impl<T: Scalar> FlexibleJointRobot<T> {
    /// The plant with the paper's constants.
    pub fn paper() -> Self {
        FlexibleJoint {
            params: FjrParameters::paper(),
        }
    }
}

/// The paper's actuator (docs/method.md §8): voltage v = τ/(k_m g_r) with k_m = 0.119 N·m/A and
/// g_r = 100, so v = τ/11.9, and a 10 V limit, reported but not enforced.
pub fn paper_actuator<T: Scalar>() -> Actuator<T> {
    motor_actuator(lit(0.119), lit(100.0), Some(lit(10.0)), false)
}

/// An actuator with motor constant `k_m` (N·m/A) and gear ratio `g_r`:
/// v = τ/(k_m g_r).
pub fn motor_actuator<T: Scalar>(k_m: T, g_r: T, limit: Option<T>, saturate: bool) -> Actuator<T> {
    Actuator {
        command_per_input: T::one() / (k_m * g_r),
        limit,
        saturate,
    }
}

impl<T: Scalar, P: FjrConstants<Scalar = T>> AffineSystem<T, 4, 1, 1> for FlexibleJoint<P> {
    #[inline]
    fn drift(&self, x: &SVector<T, 4>, t: T) -> SVector<T, 4> {
        let FjrParameters { m, j, g, .. } = self.params.mean();
        let (q, q_dot, theta, theta_dot) = (x[0], x[1], x[2], x[3]);
        let spring = self.params.stiffness(t) * (q - theta);
        Vector4::new(q_dot, (-g * q.sin() - spring) / m, theta_dot, spring / j)
    }

    #[inline]
    fn input_matrix(&self, _x: &SVector<T, 4>, _t: T) -> SMatrix<T, 4, 1> {
        let j = self.params.mean().j;
        Vector4::new(T::zero(), T::zero(), T::zero(), T::one() / j)
    }

    #[inline]
    fn unmatched_matrix(&self, _x: &SVector<T, 4>, _t: T) -> SMatrix<T, 4, 1> {
        let m = self.params.mean().m;
        Vector4::new(T::zero(), T::one() / m, T::zero(), T::zero())
    }

    /// \[28\]–\[29\] solved for the accelerations: m q̈ = −g sin q − k(q − θ) + w_u,
    /// J θ̈ = k(q − θ) + τ + w_m (the same right-hand side as f + B(u + w_m) + B⊥ w_u,
    /// without forming B and B⊥), or assembled from f, B and B⊥, as
    /// [`FjrConstants::SOLVED_FORM`] says.
    #[inline]
    fn dynamics(
        &self,
        x: &SVector<T, 4>,
        t: T,
        u: &SVector<T, 1>,
        w_m: &SVector<T, 1>,
        w_u: &SVector<T, 1>,
    ) -> SVector<T, 4> {
        if !P::SOLVED_FORM {
            return self.drift(x, t)
                + self.input_matrix(x, t) * (u + w_m)
                + self.unmatched_matrix(x, t) * w_u;
        }
        let FjrParameters { m, j, g, .. } = self.params.mean();
        let (q, q_dot, theta, theta_dot) = (x[0], x[1], x[2], x[3]);
        let spring = self.params.stiffness(t) * (q - theta);
        Vector4::new(
            q_dot,
            (w_u[0] - g * q.sin() - spring) / m,
            theta_dot,
            (spring + (u[0] + w_m[0])) / j,
        )
    }

    fn state_name(&self, i: usize) -> String {
        JOINT_STATE_NAMES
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
    use nalgebra::Vector1;

    #[test]
    fn equations_of_motion_match_28_29() {
        let plant = FlexibleJointRobot::<f64>::paper();
        let x = Vector4::new(0.3, -0.2, 0.1, 0.5);
        let (tau, wm, wu) = (1.5, 0.25, -0.4);
        let xd = plant.dynamics(
            &x,
            0.0,
            &Vector1::new(tau),
            &Vector1::new(wm),
            &Vector1::new(wu),
        );
        let p = plant.params;
        // m q̈ + g sin q + k(q − θ) = w_u ; J θ̈ − k(q − θ) = τ + w_m
        assert!((p.m * xd[1] + p.g * x[0].sin() + p.k * (x[0] - x[2]) - wu).abs() < 1e-12);
        assert!((p.j * xd[3] - p.k * (x[0] - x[2]) - tau - wm).abs() < 1e-12);
        assert_eq!((xd[0], xd[2]), (x[1], x[3]));
        assert_eq!(ismh::channel_coupling(&plant, &x, 0.0), 0.0);
    }

    #[test]
    fn solved_and_assembled_forms_agree_and_energy_balances() {
        // One set of equations for both stiffness laws: the solved right-hand side of the
        // constant FJR equals f + B(u + w_m) + B⊥ w_u to rounding, and along the motion
        // Ė = q̇ w_u + θ̇ (τ + w_m) (no explicit time term for constant k).
        let plant = FlexibleJointRobot::<f64>::paper();
        let x = Vector4::new(0.7, 1.3, -0.4, -2.1);
        let (t, tau, wm, wu) = (0.9, -0.8, 0.3, 0.6);
        let (u, w_m, w_u) = (Vector1::new(tau), Vector1::new(wm), Vector1::new(wu));
        let xd = plant.dynamics(&x, t, &u, &w_m, &w_u);
        let assembled = plant.drift(&x, t)
            + plant.input_matrix(&x, t) * (u + w_m)
            + plant.unmatched_matrix(&x, t) * w_u;
        assert!(
            (xd - assembled).amax() < 1e-12 * (1.0 + xd.amax()),
            "{xd} {assembled}"
        );
        let h = 1e-6;
        let rate = (plant.energy(&(x + xd * h), t) - plant.energy(&(x - xd * h), t)) / (2.0 * h);
        let power = x[1] * wu + x[3] * (tau + wm);
        assert!(
            (rate - power).abs() < 1e-6 * (1.0 + power.abs()),
            "{rate} vs {power}"
        );
    }

    #[test]
    fn invalid_constants_are_named() {
        let bad = FjrParameters {
            j: -0.02,
            ..FjrParameters::<f64>::paper()
        };
        let e = FlexibleJointRobot::new(bad).unwrap_err().to_string();
        assert!(e.contains("plant.J") && e.contains("> 0"), "{e}");
        let a = paper_actuator::<f64>();
        assert!((a.command_per_input - 1.0 / 11.9).abs() < 1e-15);
    }
}

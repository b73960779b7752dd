//! The backstepping structure shared by the iSMH and Cao–Xu controllers for the FJR
//! (docs/method.md §4 \[31\]–\[36\], §5 \[53\], \[56\]).
//!
//! From the link reference q_d and the PD gains (k_pc, k_dc) the controller builds a
//! desired rotor angle θ_d \[34\]; the tracking errors \[32\]
//! x1 = q_d − q, x2 = q̇_d − q̇, x3 = θ_d − θ, x4 = θ̇_d − θ̇ then obey the linear error
//! system \[35\]–\[36\] under the torque \[31\] τ = k(θ − q) + k_df x4 + k_pf x3 + J θ̈_d + u.

use ismh::{AffineSystem, Error, LinearSystem, Result, Scalar};
use ismh_plants::{FjrConstants, FjrParameters};
use nalgebra::{SMatrix, SVector, Vector4};
use serde::{Deserialize, Serialize};

/// How θ̇_d and θ̈_d are computed (erratum E4: the paper does not say).
///
/// Both differentiate \[34\] along the motion, which needs q̈ and q⃛; these contain the
/// unmatched disturbance w_u.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum DerivativeModel {
    /// Realisable: evaluate q̈, q⃛ on the nominal model with w_u := 0 (docs/method.md §4). The
    /// mismatch acts as a small extra disturbance, O(k_dc w_u/(k m)).
    #[default]
    Nominal,
    /// Oracle: feed the true w_u and ẇ_u, so the error system \[35\]–\[36\] holds exactly.
    /// For analysis and tests; a real controller cannot measure w_u.
    Exact,
}

/// The four gains of the backstepping design.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct BacksteppingGains<T> {
    /// Link proportional gain inside θ_d (iSMH k_pc, Cao–Xu k_p2).
    pub link_p: T,
    /// Link derivative gain inside θ_d (iSMH k_dc, Cao–Xu k_d2).
    pub link_d: T,
    /// Rotor proportional gain in τ (iSMH k_pf, Cao–Xu k_p1).
    pub rotor_p: T,
    /// Rotor derivative gain in τ (iSMH k_df, Cao–Xu k_d1).
    pub rotor_d: T,
}

impl<T: Scalar> BacksteppingGains<T> {
    /// Checks every gain finite and > 0; `names` are the user's names for the four gains.
    ///
    /// # Errors
    /// [`Error::InvalidParameter`] naming the gain.
    pub fn validate(&self, names: [&str; 4]) -> Result<()> {
        let values = [self.link_p, self.link_d, self.rotor_p, self.rotor_d];
        for (name, v) in names.iter().zip(values) {
            ismh::error::require_positive(name, ismh::to_f64(v))?;
        }
        Ok(())
    }
}

/// The error system \[35\]–\[36\] as an [`AffineSystem`]:
///
/// ```text
/// f = (x2, (−k_pc x1 − k_dc x2 + k(t) x3)/m, x4, −(k_pf x3 + k_df x4)/J)
/// B = (0, 0, 0, −1/J),   B⊥ = (0, −1/m, 0, 0)
/// ```
///
/// Linear: the backstepping cancelled the gravity term. The model `C` gives m, J and the
/// stiffness k(t): the constant-stiffness FJR ([`FjrParameters`], the default; then the
/// system is time-invariant, [`FjrErrorSystem::linear`]) or the periodic stiffness of
/// [`crate::varying`] ([`VaryingFjrErrorSystem`](crate::varying::VaryingFjrErrorSystem)).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct FjrErrorSystem<T, C = FjrParameters<T>> {
    /// The controller's model of the plant.
    pub model: C,
    /// The backstepping gains.
    pub gains: BacksteppingGains<T>,
}

impl<T: Scalar, C: FjrConstants<Scalar = T>> FjrErrorSystem<T, C> {
    /// The system matrix A(t) of ẋ = A(t) x + B(u + w_m) + B⊥ w_u.
    pub fn system_matrix_at(&self, t: T) -> SMatrix<T, 4, 4> {
        let FjrParameters { m, j, .. } = self.model.mean();
        let k = self.model.stiffness(t);
        let BacksteppingGains {
            link_p,
            link_d,
            rotor_p,
            rotor_d,
        } = self.gains;
        let (z, one) = (T::zero(), T::one());
        SMatrix::<T, 4, 4>::new(
            z,
            one,
            z,
            z, //
            -link_p / m,
            -link_d / m,
            k / m,
            z, //
            z,
            z,
            z,
            one, //
            z,
            z,
            -rotor_p / j,
            -rotor_d / j,
        )
    }
}

impl<T: Scalar> FjrErrorSystem<T> {
    /// The system matrix A of ẋ = A x + B(u + w_m) + B⊥ w_u (constant stiffness).
    pub fn system_matrix(&self) -> SMatrix<T, 4, 4> {
        self.system_matrix_at(T::zero())
    }

    /// The error system as stored matrices (A, B, B⊥), for evaluation in a loop.
    pub fn linear(&self) -> LinearSystem<T, 4, 1, 1> {
        let origin = SVector::zeros();
        LinearSystem::new(
            self.system_matrix(),
            self.input_matrix(&origin, T::zero()),
            self.unmatched_matrix(&origin, T::zero()),
        )
    }
}

impl<T: Scalar, C: FjrConstants<Scalar = T>> AffineSystem<T, 4, 1, 1> for FjrErrorSystem<T, C> {
    #[inline]
    fn drift(&self, x: &SVector<T, 4>, t: T) -> SVector<T, 4> {
        let FjrParameters { m, j, .. } = self.model.mean();
        let k = self.model.stiffness(t);
        let g = &self.gains;
        Vector4::new(
            x[1],
            (-g.link_p * x[0] - g.link_d * x[1] + k * x[2]) / m,
            x[3],
            -(g.rotor_p * x[2] + g.rotor_d * x[3]) / j,
        )
    }

    #[inline]
    fn input_matrix(&self, _x: &SVector<T, 4>, _t: T) -> SMatrix<T, 4, 1> {
        Vector4::new(
            T::zero(),
            T::zero(),
            T::zero(),
            -T::one() / self.model.mean().j,
        )
    }

    #[inline]
    fn unmatched_matrix(&self, _x: &SVector<T, 4>, _t: T) -> SMatrix<T, 4, 1> {
        Vector4::new(
            T::zero(),
            -T::one() / self.model.mean().m,
            T::zero(),
            T::zero(),
        )
    }
}

/// The backstepping map from plant state and reference to tracking errors and the
/// nominal torque.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Backstepping<T> {
    /// The error system (model and gains).
    pub error_system: FjrErrorSystem<T>,
    /// How θ̇_d, θ̈_d are computed.
    pub derivatives: DerivativeModel,
}

/// Tracking errors \[32\] and the second derivative of θ_d at one instant.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TrackingErrors<T: Scalar> {
    /// (x1, x2, x3, x4).
    pub x: SVector<T, 4>,
    /// θ_d \[34\].
    pub theta_d: T,
    /// θ̈_d.
    pub theta_d_ddot: T,
}

impl<T: Scalar> Backstepping<T> {
    /// Errors \[32\] for plant state `plant = (q, q̇, θ, θ̇)`, reference jet
    /// `(q_d, q̇_d, q̈_d, q_d⁽³⁾, q_d⁽⁴⁾)`, and — for [`DerivativeModel::Exact`] only —
    /// the true w_u, ẇ_u.
    #[inline]
    pub fn errors(
        &self,
        plant: &SVector<T, 4>,
        reference: &[T; 5],
        w_u: T,
        w_u_rate: T,
    ) -> TrackingErrors<T> {
        let FjrParameters { m, k, g, .. } = self.error_system.model;
        let gains = &self.error_system.gains;
        let (kp, kd) = (gains.link_p, gains.link_d);
        let (q, q_dot, theta, theta_dot) = (plant[0], plant[1], plant[2], plant[3]);
        let [qd, qd1, qd2, qd3, qd4] = *reference;
        let (w, w_dot) = match self.derivatives {
            DerivativeModel::Nominal => (T::zero(), T::zero()),
            DerivativeModel::Exact => (w_u, w_u_rate),
        };
        let (sin_q, cos_q) = (q.sin(), q.cos());
        // Link acceleration and jerk from [28].
        let q_ddot = (-g * sin_q - k * (q - theta) + w) / m;
        let q_dddot = (-g * cos_q * q_dot - k * (q_dot - theta_dot) + w_dot) / m;
        let x1 = qd - q;
        let x2 = qd1 - q_dot;
        let x2_dot = qd2 - q_ddot;
        let x2_ddot = qd3 - q_dddot;
        // [34] and its first two derivatives along the motion.
        let theta_d = q + (g * sin_q + m * qd2 + kp * x1 + kd * x2) / k;
        let theta_d_dot = q_dot + (g * cos_q * q_dot + m * qd3 + kp * x2 + kd * x2_dot) / k;
        let theta_d_ddot = q_ddot
            + (g * (cos_q * q_ddot - sin_q * q_dot * q_dot) + m * qd4 + kp * x2_dot + kd * x2_ddot)
                / k;
        TrackingErrors {
            x: Vector4::new(x1, x2, theta_d - theta, theta_d_dot - theta_dot),
            theta_d,
            theta_d_ddot,
        }
    }

    /// The nominal torque of \[31\] without u: k(θ − q) + k_df x4 + k_pf x3 + J θ̈_d
    /// (Cao–Xu's k(x,t) of \[53\]).
    #[inline]
    pub fn nominal_torque(&self, plant: &SVector<T, 4>, e: &TrackingErrors<T>) -> T {
        let FjrParameters { k, j, .. } = self.error_system.model;
        let gains = &self.error_system.gains;
        k * (plant[2] - plant[0])
            + gains.rotor_d * e.x[3]
            + gains.rotor_p * e.x[2]
            + j * e.theta_d_ddot
    }
}

/// Rejects parameters that would make the controller meaningless.
pub(crate) fn validate_model<T: Scalar>(model: &FjrParameters<T>) -> Result<()> {
    model.validate("controller.model")
}

/// Shorthand used by controllers for a non-finite number in their parameters.
pub(crate) fn finite(name: &str, v: f64) -> Result<()> {
    if v.is_finite() {
        Ok(())
    } else {
        Err(Error::invalid(name, v, "finite"))
    }
}

/// Checks the sliding-mode parts every FJR controller shares: a finite surface matrix D
/// with DB nonsingular, and a switching law with a valid gain and width; errors name the
/// scenario fields (`controller.surface[i]`, `controller.switching_gain`, …).
pub(crate) fn validate_sliding<T: Scalar>(
    system: &FjrErrorSystem<T>,
    surface: &[T; 4],
    gain: T,
    switching: ismh::SwitchingFunction<T>,
) -> Result<()> {
    for (i, d) in surface.iter().enumerate() {
        finite(&format!("controller.surface[{i}]"), ismh::to_f64(*d))?;
    }
    ismh::SwitchingLaw::<T, 1>::new(gain, switching).map_err(|e| match e {
        Error::InvalidParameter {
            name,
            value,
            expected,
        } => Error::InvalidParameter {
            name: if name.starts_with("switching.gain") {
                "controller.switching_gain".to_string()
            } else {
                name.replace("switching.", "controller.switching.")
            },
            value,
            expected,
        },
        other => other,
    })?;
    ismh::IntegralSlidingSurface::new(nalgebra::RowVector4::from_row_slice(surface)).db_inverse(
        system,
        &SVector::zeros(),
        T::zero(),
    )?;
    Ok(())
}

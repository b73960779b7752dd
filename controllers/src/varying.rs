//! The iSMH tracking controller for the flexible-joint robot with periodic stiffness
//! k(t) = k0(1 + a sin ω_k t): the backstepping of docs/method.md §4 with the model's k(t), an
//! integral sliding surface, and a nonlinear H∞ feedback from a **time-varying** storage
//! V(x,t) = ½xᵀP(t)x designed by [`ismh::hinf::periodic`] — the ∂V/∂t term of the HJI
//! residual \[19\] at work.
//!
//! ## Backstepping with k(t)
//!
//! With N = g sin q + m q̈_d + k_pc x1 + k_dc x2 (spec \[34\] times k) the desired rotor
//! angle is θ_d = q + N/k(t), and
//!
//! ```text
//! θ̇_d = q̇ + Ṅ/k − N k̇/k²
//! θ̈_d = q̈ + N̈/k − 2Ṅk̇/k² − N k̈/k² + 2N k̇²/k³
//! Ṅ = g cos q q̇ + m q_d⁽³⁾ + k_pc x2 + k_dc ẋ2,     ẋ2 = q̈_d − q̈
//! N̈ = g(cos q q̈ − sin q q̇²) + m q_d⁽⁴⁾ + k_pc ẋ2 + k_dc (q_d⁽³⁾ − q⃛)
//! q̈ = (−g sin q − k(q−θ) + w_u)/m,   q⃛ = (−g cos q q̇ − k̇(q−θ) − k(q̇−θ̇) + ẇ_u)/m
//! ```
//!
//! (nominal derivatives: w_u := 0, as in docs/method.md §4; exact: the oracle). The torque
//! τ = k(t)(θ − q) + k_df x4 + k_pf x3 + J θ̈_d + u gives the error system
//!
//! ```text
//! ẋ = A(t) x + B (u + w_m) + B⊥ w_u,   A(t) = A0 + a sin(ω_k t) A1,   A1 = (k0/m) e2 e3ᵀ
//! B = (0, 0, 0, −1/J),   B⊥ = (0, −1/m, 0, 0)
//! ```
//!
//! exactly as spec \[35\]–\[36\] with k replaced by k(t).
//!
//! ## H∞ part
//!
//! V = xᵀX(t)x with X(t) = X0 + sin(ω_k t) S + cos(ω_k t) C, the first-order periodic
//! solution of the Riccati differential equation for ‖h1‖² = ρ²‖x‖², F = εI (designed
//! with F + δI), u0 = −½Bᵀ P(t) x. With D = (0 0 0 1), DB⊥ = 0 and g1 = B⊥. The
//! certificate is checked over one period of k(t) by [`ismh::hinf::verify::verify_hji`]; the
//! error system is linear, so a quadratic certificate on a ball holds everywhere.

use ismh::hinf::norm::dense;
use ismh::hinf::periodic::{HarmonicQuadraticStorage, PeriodicHinfProblem, PeriodicHinfSolution};
use ismh::hinf::riccati::HinfRiccatiProblem;
use ismh::{
    AffineSystem, Build, Checked, Condition, IntegralSlidingSurface, NonlinearHInf,
    QuadraticStorage, Reference, Result, Scalar, StorageFunction, SwitchingFunction, SwitchingLaw,
    Validate, WeightedStateOutput,
};
use ismh_plants::VaryingStiffnessParameters;
use nalgebra::{DMatrix, Matrix4, RowVector4, SMatrix, SVector, Vector4};
use serde::{Deserialize, Serialize};

use crate::backstepping::{BacksteppingGains, DerivativeModel, FjrErrorSystem, TrackingErrors};
use crate::sliding::{FjrBackstepping, ReferenceBackstepping};
use crate::tracking::IsmHinfTracker;

/// The error system of the module docs, with A(t): the FJR error system of
/// docs/method.md §4 on the model with k(t).
pub type VaryingFjrErrorSystem<T> = FjrErrorSystem<T, VaryingStiffnessParameters<T>>;

/// The backstepping with k(t) (module docs).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct VaryingBackstepping<T> {
    /// Model and gains.
    pub error_system: VaryingFjrErrorSystem<T>,
    /// How θ̇_d, θ̈_d are computed.
    pub derivatives: DerivativeModel,
}

impl<T: Scalar> VaryingBackstepping<T> {
    /// Errors (x1, x2, x3, x4) for the plant state (q, q̇, θ, θ̇), the reference jet, the
    /// time, and — for [`DerivativeModel::Exact`] only — w_u, ẇ_u.
    #[inline]
    pub fn errors(
        &self,
        plant: &SVector<T, 4>,
        reference: &[T; 5],
        t: T,
        w_u: T,
        w_u_rate: T,
    ) -> TrackingErrors<T> {
        let model = &self.error_system.model;
        let VaryingStiffnessParameters { m, g, .. } = *model;
        let gains = &self.error_system.gains;
        let (kp, kd) = (gains.link_p, gains.link_d);
        let (k, k1, k2) = (
            model.stiffness(t),
            model.stiffness_rate(t),
            model.stiffness_acceleration(t),
        );
        let (q, q_dot, theta, theta_dot) = (plant[0], plant[1], plant[2], plant[3]);
        let [qd, qd1, qd2, qd3, qd4] = *reference;
        let (w, w_dot) = match self.derivatives {
            DerivativeModel::Nominal => (T::zero(), T::zero()),
            DerivativeModel::Exact => (w_u, w_u_rate),
        };
        let (sin_q, cos_q) = q.sin_cos();
        let q_ddot = (-g * sin_q - k * (q - theta) + w) / m;
        let q_dddot = (-g * cos_q * q_dot - k1 * (q - theta) - k * (q_dot - theta_dot) + w_dot) / m;
        let x1 = qd - q;
        let x2 = qd1 - q_dot;
        let x2_dot = qd2 - q_ddot;
        let x2_ddot = qd3 - q_dddot;
        let n0 = g * sin_q + m * qd2 + kp * x1 + kd * x2;
        let n1 = g * cos_q * q_dot + m * qd3 + kp * x2 + kd * x2_dot;
        let n2 =
            g * (cos_q * q_ddot - sin_q * q_dot * q_dot) + m * qd4 + kp * x2_dot + kd * x2_ddot;
        let two: T = ismh::lit(2.0);
        let theta_d = q + n0 / k;
        let theta_d_dot = q_dot + n1 / k - n0 * k1 / (k * k);
        let theta_d_ddot = q_ddot + n2 / k - two * n1 * k1 / (k * k) - n0 * k2 / (k * k)
            + two * n0 * k1 * k1 / (k * k * k);
        TrackingErrors {
            x: Vector4::new(x1, x2, theta_d - theta, theta_d_dot - theta_dot),
            theta_d,
            theta_d_ddot,
        }
    }

    /// k(t)(θ − q) + k_df x4 + k_pf x3 + J θ̈_d (the torque without u).
    #[inline]
    pub fn nominal_torque(&self, plant: &SVector<T, 4>, e: &TrackingErrors<T>, t: T) -> T {
        let model = &self.error_system.model;
        let gains = &self.error_system.gains;
        model.stiffness(t) * (plant[2] - plant[0])
            + gains.rotor_d * e.x[3]
            + gains.rotor_p * e.x[2]
            + model.j * e.theta_d_ddot
    }
}

impl<T: Scalar> FjrBackstepping<T> for VaryingBackstepping<T> {
    type ErrorSystem = VaryingFjrErrorSystem<T>;

    fn error_system(&self) -> &VaryingFjrErrorSystem<T> {
        &self.error_system
    }

    #[inline(always)]
    fn errors(
        &self,
        plant: &SVector<T, 4>,
        jet: &[T; 5],
        t: T,
        w_u: T,
        w_u_rate: T,
    ) -> TrackingErrors<T> {
        VaryingBackstepping::errors(self, plant, jet, t, w_u, w_u_rate)
    }

    #[inline(always)]
    fn nominal_torque(&self, plant: &SVector<T, 4>, errors: &TrackingErrors<T>, t: T) -> T {
        VaryingBackstepping::nominal_torque(self, plant, errors, t)
    }

    fn derivatives(&self) -> DerivativeModel {
        self.derivatives
    }
}

/// The controller: backstepping with k(t), ISM on x4, H∞ feedback from storage `V`
/// ([`HarmonicQuadraticStorage`] for the periodic design, [`QuadraticStorage`] for the
/// frozen one) — the [`IsmHinfTracker`] of the backstepping law with k(t)
/// ([`ReferenceBackstepping`] of [`VaryingBackstepping`]).
pub type FjrVaryingController<T, R, V> = IsmHinfTracker<
    T,
    ReferenceBackstepping<VaryingBackstepping<T>, R>,
    NonlinearHInf<T, V>,
    4,
    1,
    1,
>;

impl<T: Scalar, R: Reference<T>, V: StorageFunction<T, 4>> FjrVaryingController<T, R, V> {
    /// Assembles the controller: its name for files and tables, the backstepping with
    /// k(t), the integral sliding surface on the error system, the switching law u1,
    /// the nominal H∞ feedback u0 = −½Bᵀ∇V(x, t) and the link reference q_d.
    pub fn varying(
        name: impl Into<String>,
        backstepping: VaryingBackstepping<T>,
        surface: IntegralSlidingSurface<T, 4, 1>,
        switching: SwitchingLaw<T, 1>,
        nominal: NonlinearHInf<T, V>,
        reference: R,
    ) -> Self {
        IsmHinfTracker::new(
            name,
            ReferenceBackstepping {
                backstepping,
                reference,
            },
            surface,
            switching,
            nominal,
        )
    }
}

fn paper_model() -> VaryingStiffnessParameters<f64> {
    VaryingStiffnessParameters::paper_with_variation()
}
fn sign_law() -> SwitchingFunction<f64> {
    SwitchingFunction::Sign
}
fn yes() -> bool {
    true
}

/// Parameters of the varying-stiffness controller, as written in a scenario file.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct IsmhFjrVaryingParams {
    /// The controller's model, with k(t) (default: the paper's FJR, a = 0.2, ω_k = 2).
    #[serde(default = "paper_model")]
    pub model: VaryingStiffnessParameters<f64>,
    /// Link proportional gain k_pc.
    pub k_pc: f64,
    /// Link derivative gain k_dc.
    pub k_dc: f64,
    /// Rotor proportional gain k_pf.
    pub k_pf: f64,
    /// Rotor derivative gain k_df.
    pub k_df: f64,
    /// H∞ output weight ρ: ‖h1‖² = ρ²‖x‖².
    pub output_weight: f64,
    /// ε of F = εI.
    pub penalty: f64,
    /// δ: the design uses F + δI.
    pub margin: f64,
    /// The attenuation level γ.
    pub gamma: f64,
    /// Switching gain Γ.
    pub switching_gain: f64,
    /// Switching function (default: the corrected sign law).
    #[serde(default = "sign_law")]
    pub switching: SwitchingFunction<f64>,
    /// Derivative model for θ̇_d, θ̈_d (default: nominal, realisable).
    #[serde(default)]
    pub derivatives: DerivativeModel,
    /// Use the periodic storage P(t) (default); `false` uses the frozen P0, whose
    /// certificate ignores ∂V/∂t (for comparison).
    #[serde(default = "yes")]
    pub time_varying_storage: bool,
}

/// The periodic H∞ design of a varying-stiffness controller.
#[derive(Clone, Debug)]
pub struct VaryingDesign {
    /// The error system (the certificate's system).
    pub error_system: VaryingFjrErrorSystem<f64>,
    /// The periodic problem.
    pub problem: PeriodicHinfProblem,
    /// Its first-order solution.
    pub solution: PeriodicHinfSolution,
    /// V(x,t) = xᵀX(t)x.
    pub storage: HarmonicQuadraticStorage<f64, 4>,
    /// g1 = B⊥ (D B⊥ = 0).
    pub g1: SMatrix<f64, 4, 1>,
    /// ‖h1‖² = ρ²‖x‖², F = εI (without the margin), for the certificate.
    pub performance: WeightedStateOutput<f64>,
}

impl IsmhFjrVaryingParams {
    /// The shipped design: gains of simulation 1 \[67\] (k_pc = 50, k_dc = 5, k_pf = 10,
    /// k_df = 1), ρ = 1, ε = 0.01, δ = 5, γ = 0.5 (γ* ≈ 0.23 for the mean system),
    /// Γ = 1.5 (above W_m = 1).
    pub fn default_design() -> Self {
        IsmhFjrVaryingParams {
            model: paper_model(),
            k_pc: 50.0,
            k_dc: 5.0,
            k_pf: 10.0,
            k_df: 1.0,
            output_weight: 1.0,
            penalty: 0.01,
            margin: 5.0,
            gamma: 0.5,
            switching_gain: 1.5,
            switching: SwitchingFunction::Sign,
            derivatives: DerivativeModel::Nominal,
            time_varying_storage: true,
        }
    }

    /// The backstepping gains.
    pub fn gains(&self) -> BacksteppingGains<f64> {
        BacksteppingGains {
            link_p: self.k_pc,
            link_d: self.k_dc,
            rotor_p: self.k_pf,
            rotor_d: self.k_df,
        }
    }

    /// The error system.
    pub fn error_system(&self) -> VaryingFjrErrorSystem<f64> {
        VaryingFjrErrorSystem {
            model: self.model,
            gains: self.gains(),
        }
    }

    /// Checks the parameters ([`Validate::check`]) and makes the periodic H∞ design
    /// ([`Checked::build`]).
    ///
    /// # Errors
    /// Invalid parameters, γ below γ* of the mean system, or a variation too large for
    /// the first-order design.
    pub fn design(&self) -> Result<VaryingDesign> {
        self.clone().check()?.build(())
    }

    fn parts(
        &self,
    ) -> Result<(
        VaryingBackstepping<f64>,
        IntegralSlidingSurface<f64, 4, 1>,
        SwitchingLaw<f64, 1>,
    )> {
        let surface = IntegralSlidingSurface::new(RowVector4::new(0.0, 0.0, 0.0, 1.0));
        Ok((
            VaryingBackstepping {
                error_system: self.error_system(),
                derivatives: self.derivatives,
            },
            surface,
            SwitchingLaw::new(self.switching_gain, self.switching)?,
        ))
    }

    /// The controller with the periodic storage P(t).
    ///
    /// # Errors
    /// As [`IsmhFjrVaryingParams::design`].
    pub fn build<R: Reference<f64>>(
        &self,
        reference: R,
    ) -> Result<FjrVaryingController<f64, R, HarmonicQuadraticStorage<f64, 4>>> {
        let design = self.design()?;
        let (backstepping, surface, switching) = self.parts()?;
        Ok(FjrVaryingController::varying(
            "ismh_fjr_varying",
            backstepping,
            surface,
            switching,
            NonlinearHInf::new(design.storage, self.gamma)?,
            reference,
        ))
    }

    /// The controller with the frozen storage P0 (the time average of P(t)).
    ///
    /// # Errors
    /// As [`IsmhFjrVaryingParams::design`].
    pub fn build_frozen<R: Reference<f64>>(
        &self,
        reference: R,
    ) -> Result<FjrVaryingController<f64, R, QuadraticStorage<f64, 4>>> {
        let design = self.design()?;
        let (backstepping, surface, switching) = self.parts()?;
        Ok(FjrVaryingController::varying(
            "ismh_fjr_varying_frozen",
            backstepping,
            surface,
            switching,
            NonlinearHInf::new(design.storage.frozen(), self.gamma)?,
            reference,
        ))
    }

    /// The ISM gain condition Γ > W_m + ‖(DB)⁻¹DB⊥‖∞ W_u (= W_m here: D B⊥ = 0), exact
    /// with exact derivatives; the nominal derivative model adds a matched remainder of
    /// order k_dc W_u/(k m) (docs/method.md §4), which the margin of Γ must cover.
    ///
    /// # Errors
    /// Invalid parameters.
    pub fn conditions(&self, w_m: f64, w_u: f64) -> Result<Vec<Condition>> {
        self.validate()?;
        let (backstepping, surface, _) = self.parts()?;
        let bounds =
            surface.gain_bounds(&backstepping.error_system, &Vector4::zeros(), 0.0, w_m, w_u)?;
        Ok(vec![Condition {
            id: "gain_exact".into(),
            statement: "Γ > W_m + ‖(DB)⁻¹DB⊥‖∞·W_u (docs/method.md §2; D B⊥ = 0 here)".into(),
            required: bounds.exact,
            actual: self.switching_gain,
            fix: None,
        }])
    }
}

impl Validate for IsmhFjrVaryingParams {
    /// Checks every parameter: [`ismh::Error::InvalidParameter`] naming the parameter.
    fn validate(&self) -> Result<()> {
        use ismh::error::{require_non_negative, require_positive};
        self.model.validate("controller.model")?;
        ismh::error::require_positive(
            "controller.model.stiffness_frequency",
            self.model.stiffness_frequency,
        )?;
        self.gains().validate([
            "controller.k_pc",
            "controller.k_dc",
            "controller.k_pf",
            "controller.k_df",
        ])?;
        require_non_negative("controller.output_weight", self.output_weight)?;
        require_positive("controller.penalty", self.penalty)?;
        require_non_negative("controller.margin", self.margin)?;
        require_positive("controller.gamma", self.gamma)?;
        require_positive("controller.switching_gain", self.switching_gain)
    }
}

impl Build<()> for IsmhFjrVaryingParams {
    type Output = VaryingDesign;

    /// The periodic H∞ design (module docs).
    fn build_checked(params: &Checked<Self>, _: ()) -> Result<VaryingDesign> {
        let p = params.get();
        let error_system = p.error_system();
        let a0 = {
            let mut mean = error_system;
            mean.model.stiffness_amplitude = 0.0;
            mean.system_matrix_at(0.0)
        };
        let mut a_sin = Matrix4::zeros();
        a_sin[(1, 2)] = p.model.k * p.model.stiffness_amplitude / p.model.m;
        let b = error_system.input_matrix(&Vector4::zeros(), 0.0);
        let g1 = error_system.unmatched_matrix(&Vector4::zeros(), 0.0);
        let rho2 = p.output_weight * p.output_weight;
        let nominal = HinfRiccatiProblem::from_fixed(
            &a0,
            &b,
            &g1,
            &(Matrix4::identity() * rho2),
            &(Matrix4::identity() * (p.penalty + p.margin)),
        )?;
        let problem = PeriodicHinfProblem {
            nominal,
            a_sin: dense(&a_sin),
            a_cos: DMatrix::zeros(4, 4),
            omega: p.model.stiffness_frequency,
        };
        let solution = problem.solve_first_order(p.gamma)?;
        let storage = solution.storage::<4>()?;
        Ok(VaryingDesign {
            error_system,
            problem,
            solution,
            storage,
            g1,
            performance: WeightedStateOutput {
                output_weight: p.output_weight,
                epsilon: p.penalty,
            },
        })
    }
}

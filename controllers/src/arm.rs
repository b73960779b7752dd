//! ISM + H∞ set-point control of the n-link flexible-joint arm, from the same parts as
//! the cart–pole: the generic [`IsmHinfRegulator`], a Riccati storage, a multi-input
//! [`IntegralSlidingSurface`] and a [`SwitchingLaw`] per motor.
//!
//! * Set point: link angles q*, held by θ* = q* + K⁻¹g(q*) and the motor torques
//!   τ* = g(q*) ([`FlexibleArm::equilibrium`]).
//! * Pre-feedback: PD on the motors with constant gravity compensation (Tomei 1991),
//!   τ = g(q*) − K_P(θ − θ*) − K_D θ̇ + u0 + u1.
//! * Surface D = [0 0 0 I] (n × 4n) selecting the rotor-velocity errors: DB = J⁻¹ is
//!   n × n and D B⊥ = 0, so the ISM is genuinely multi-input, rejects the matched motor
//!   disturbances w_m channel by channel and needs Γᵢ > W_m only (docs/method.md §2), and
//!   g1 = B⊥ = (0, M(q)⁻¹, 0, 0).
//! * u0 = −½Bᵀ∇V with V = eᵀXe from the H∞ ARE of the numerically linearised error
//!   system (the arm provides no analytic Jacobian: finite differences,
//!   [`Linearization::numerical`](ismh::model::linearize::Linearization::numerical)), with block weights on (q, q̇, θ, θ̇) errors.
//!
//! The parts allow set points; tracking a link trajectory would need the n-link
//! backstepping of docs/method.md §4 (θ_d and its derivatives through M(q)⁻¹), which is not here.

use ismh::sliding::super_twisting::{ism_conditions, DisturbanceRates};
use ismh::{
    Build, Checked, Condition, Error, IntegralSlidingSurface, NonlinearHInf, QuadraticStorage,
    Result, SwitchingFunction, SwitchingLaw, Validate,
};
use ismh_plants::flexible_arm::{serde_array, ArmLink};
use ismh_plants::FlexibleArm;
use nalgebra::{SMatrix, SVector};
use serde::{Deserialize, Serialize};

use crate::design::IsmHinfBuilder;
use crate::regulator::{
    AssembledRegulator, HinfWeights, IsmHinfRegulator, RegulatorCertificate, RegulatorDesign,
};

/// The arm controller: [`IsmHinfRegulator`] on the arm with a Riccati storage.
pub type IsmhArm<const N: usize, const S: usize> = IsmHinfRegulator<
    f64,
    FlexibleArm<f64, N, S>,
    NonlinearHInf<f64, QuadraticStorage<f64, S>>,
    S,
    N,
    N,
>;

/// Weights of ‖h1‖² on the four error blocks (the diagonal of CᵀC, block by block).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BlockWeights {
    /// On the link-angle errors q − q*.
    pub link_angle: f64,
    /// On the link velocities q̇.
    pub link_velocity: f64,
    /// On the motor-angle errors θ − θ*.
    pub rotor_angle: f64,
    /// On the motor velocities θ̇.
    pub rotor_velocity: f64,
}

fn sign_law() -> SwitchingFunction<f64> {
    SwitchingFunction::Sign
}

/// Parameters of the arm controller, as written in a scenario file.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct IsmhArmParams<const N: usize, const S: usize> {
    /// The controller's model of the arm (default: N links of
    /// [`FlexibleArm::default_two_link`]'s kind).
    #[serde(default)]
    pub model: Option<FlexibleArm<f64, N, S>>,
    /// The link angles q* to hold (rad).
    #[serde(with = "serde_array")]
    pub setpoint: [f64; N],
    /// Motor PD proportional gain K_P (N·m/rad, every joint).
    pub rotor_p: f64,
    /// Motor PD derivative gain K_D (N·m·s/rad, every joint).
    pub rotor_d: f64,
    /// H∞ output weights.
    pub weights: BlockWeights,
    /// ε of the penalty F = εI.
    pub penalty: f64,
    /// δ: the design uses F + δI.
    pub margin: f64,
    /// The attenuation level γ.
    pub gamma: f64,
    /// Switching gain Γ (every motor).
    pub switching_gain: f64,
    /// Switching function (default: the corrected sign law).
    #[serde(default = "sign_law")]
    pub switching: SwitchingFunction<f64>,
}

/// Everything an arm design produces.
#[derive(Clone, Debug)]
pub struct ArmDesign<const N: usize, const S: usize> {
    /// The controller.
    pub controller: IsmhArm<N, S>,
    /// The Riccati design.
    pub design: RegulatorDesign<S, N, N>,
    /// The HJI certificate pieces.
    pub certificate: RegulatorCertificate<FlexibleArm<f64, N, S>, S, N>,
    /// The set-point state x*.
    pub setpoint_state: SVector<f64, S>,
    /// The holding torques τ* = g(q*).
    pub holding_torque: SVector<f64, N>,
}

impl IsmhArmParams<2, 8> {
    /// The shipped two-link design: q* = (0.5, −0.4) rad, K_P = 20, K_D = 2, weights
    /// (10, 1, 1, 0.1), ε = 0.01, δ = 1, γ = 5 (γ* ≈ 2.5), Γ = 1.5 (above W_m = 1).
    pub fn default_design() -> Self {
        IsmhArmParams {
            model: None,
            setpoint: [0.5, -0.4],
            rotor_p: 20.0,
            rotor_d: 2.0,
            weights: BlockWeights {
                link_angle: 10.0,
                link_velocity: 1.0,
                rotor_angle: 1.0,
                rotor_velocity: 0.1,
            },
            penalty: 0.01,
            margin: 1.0,
            gamma: 5.0,
            switching_gain: 1.5,
            switching: SwitchingFunction::Sign,
        }
    }
}

impl<const N: usize, const S: usize> IsmhArmParams<N, S> {
    /// The controller's arm model.
    pub fn arm(&self) -> FlexibleArm<f64, N, S> {
        self.model.unwrap_or(FlexibleArm {
            links: [ArmLink::uniform(1.0, 0.5, 100.0, 0.05); N],
            gravity: 9.81,
        })
    }

    /// D = [0 0 0 I].
    pub fn surface_matrix() -> SMatrix<f64, N, S> {
        let mut d = SMatrix::<f64, N, S>::zeros();
        for i in 0..N {
            d[(i, 3 * N + i)] = 1.0;
        }
        d
    }

    /// Checks the parameters ([`Validate::check`]) and designs the controller and its
    /// certificate ([`Checked::build`]).
    ///
    /// # Errors
    /// Invalid parameters, or γ below γ* (`hinf.gamma`).
    pub fn design(&self) -> Result<ArmDesign<N, S>> {
        self.clone().check()?.build(())
    }

    /// The controller.
    ///
    /// # Errors
    /// As [`IsmhArmParams::design`].
    pub fn build(&self) -> Result<IsmhArm<N, S>> {
        Ok(self.design()?.controller)
    }

    /// The gain condition Γ > W_m + ‖(DB)⁻¹DB⊥‖∞ W_u (= W_m: D B⊥ = 0 for every q) at
    /// the set point.
    ///
    /// # Errors
    /// Invalid parameters.
    pub fn conditions(&self, w_m: f64, w_u: f64) -> Result<Vec<Condition>> {
        self.validate()?;
        let arm = self.arm();
        let q_star = SVector::<f64, N>::from_row_slice(&self.setpoint);
        let (x_star, _) = arm.equilibrium(&q_star);
        let surface = IntegralSlidingSurface::new(Self::surface_matrix());
        let bounds = surface
            .gain_bounds(&arm, &x_star, 0.0, w_m, w_u)
            .map_err(|e| Error::Config(format!("arm surface: {e}")))?;
        Ok(vec![Condition {
            id: "gain_exact".into(),
            statement:
                "Γ > W_m + ‖(DB)⁻¹DB⊥‖∞·W_u on every motor (docs/method.md §2; D B⊥ = 0 here)"
                    .into(),
            required: bounds.exact,
            actual: self.switching_gain,
            fix: None,
        }])
    }
}

impl<const N: usize, const S: usize> IsmhArmParams<N, S> {
    /// With the super-twisting law, its Lyapunov condition (19.3) of docs/method.md §19
    /// at the set point; `None` for the other laws.
    ///
    /// # Errors
    /// Invalid parameters, or a singular DB at the set point.
    pub fn super_twisting_conditions(
        &self,
        rates: DisturbanceRates,
    ) -> Result<Option<Vec<Condition>>> {
        self.validate()?;
        let arm = self.arm();
        let (x_star, _) = arm.equilibrium(&SVector::<f64, N>::from_row_slice(&self.setpoint));
        ism_conditions(
            &self.switching,
            &IntegralSlidingSurface::new(Self::surface_matrix()),
            &arm,
            &[x_star],
            0.0,
            "at the set point",
            |_| Ok(rates.matched),
            rates,
        )
    }
}

impl<const N: usize, const S: usize> Validate for IsmhArmParams<N, S> {
    /// Checks every parameter: [`Error::InvalidParameter`] naming the parameter.
    fn validate(&self) -> Result<()> {
        use ismh::error::{require_finite, require_non_negative, require_positive};
        self.arm().validate("controller.model")?;
        for (i, q) in self.setpoint.iter().enumerate() {
            require_finite(&format!("controller.setpoint[{i}]"), *q)?;
        }
        require_non_negative("controller.rotor_p", self.rotor_p)?;
        require_non_negative("controller.rotor_d", self.rotor_d)?;
        let w = &self.weights;
        for (name, v) in [
            ("controller.weights.link_angle", w.link_angle),
            ("controller.weights.link_velocity", w.link_velocity),
            ("controller.weights.rotor_angle", w.rotor_angle),
            ("controller.weights.rotor_velocity", w.rotor_velocity),
        ] {
            require_non_negative(name, v)?;
        }
        require_positive("controller.penalty", self.penalty)?;
        require_non_negative("controller.margin", self.margin)?;
        require_positive("controller.gamma", self.gamma)?;
        require_positive("controller.switching_gain", self.switching_gain)
    }
}

impl<const N: usize, const S: usize> Build<()> for IsmhArmParams<N, S> {
    type Output = ArmDesign<N, S>;

    /// The controller and its certificate (module docs).
    fn build_checked(params: &Checked<Self>, _: ()) -> Result<ArmDesign<N, S>> {
        let p = params.get();
        let arm = p.arm();
        let q_star = SVector::<f64, N>::from_row_slice(&p.setpoint);
        let (x_star, tau_star) = arm.equilibrium(&q_star);
        // u = τ* − K_P (θ − θ*) − K_D θ̇ = τ* − K e with K = [0 0 K_P I K_D I].
        let mut gain = SMatrix::<f64, N, S>::zeros();
        for i in 0..N {
            gain[(i, 2 * N + i)] = p.rotor_p;
            gain[(i, 3 * N + i)] = p.rotor_d;
        }
        let w = &p.weights;
        let diag = SVector::<f64, S>::from_fn(|i, _| match i / N {
            0 => w.link_angle,
            1 => w.link_velocity,
            2 => w.rotor_angle,
            _ => w.rotor_velocity,
        });
        let AssembledRegulator {
            controller,
            design,
            certificate,
        } = IsmHinfBuilder::regulator("ismh_arm", arm)
            .setpoint(x_star)
            .holding_input(tau_star)
            .pre_feedback(gain)
            .surface(Self::surface_matrix())
            .weights(HinfWeights {
                output_weight: SMatrix::from_diagonal(&diag),
                penalty: SMatrix::<f64, S, S>::identity() * p.penalty,
                margin: p.margin,
                gamma: p.gamma,
            })
            .switching(SwitchingLaw::new(p.switching_gain, p.switching)?)
            .build()?;
        Ok(ArmDesign {
            controller,
            design,
            certificate,
            setpoint_state: x_star,
            holding_torque: tau_star,
        })
    }
}

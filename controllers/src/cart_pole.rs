//! ISM + H∞ regulation of the cart–pole about the upright, from the core's parts: the
//! plant's physical channels split by [`ismh::SplitChannels`], the analytic
//! linearisation ([`ismh::Linearizable`]), a Riccati storage ([`ismh::hinf::riccati`]), an
//! [`IntegralSlidingSurface`] with [`SwitchingLaw`], and the generic
//! [`IsmHinfRegulator`].
//!
//! * Set point x* = 0 (upright, cart at the origin), u* = 0, no pre-feedback.
//! * Surface D = B(0)⁺ = B(0)ᵀ/‖B(0)‖² by default: at the upright D B⊥ = 0, so the
//!   unmatched pole torque neither enters ṡ nor is amplified on the manifold
//!   (g1 = B⊥ there; Castaños and Fridman, IEEE TAC 51(5), 2006). DB(x) = B(0)ᵀB(x)/‖B(0)‖²
//!   stays positive for every tilt.
//! * u0 = −½B(x)ᵀ∇V with V = xᵀXx from the H∞ ARE of the linearisation, with
//!   ‖h1‖² = Σ wᵢxᵢ², F = εI, designed with the margin δ (F + δI).
//! * The matched disturbance of docs/method.md §1 is the cart force d plus the matched part
//!   L_m(θ) τ_d of the pole torque, so the gain condition is
//!   Γ > W_d + |L_m(θ)| W_τ + |(DB)⁻¹ D B⊥| W_τ, state dependent through θ:
//!   [`IsmhCartPoleParams::gain_requirement`] evaluates it at a state,
//!   [`IsmhCartPoleParams::conditions`] at the upright and over a tilt range.

use ismh::model::linearize::Linearization;
use ismh::sliding::super_twisting::{ism_conditions, DisturbanceRates};
use ismh::{
    Build, Checked, Condition, Error, IntegralSlidingSurface, NonlinearHInf, QuadraticStorage,
    Result, SwitchingFunction, SwitchingLaw, Validate,
};
use ismh_plants::{CartPole, CartPoleParameters, CartPoleSystem};
use nalgebra::{Matrix4, RowVector4, SVector, Vector1, Vector4};
use serde::{Deserialize, Serialize};

use crate::design::IsmHinfBuilder;
use crate::regulator::{
    AssembledRegulator, HinfWeights, IsmHinfRegulator, RegulatorCertificate, RegulatorDesign,
};

/// The cart–pole regulator: [`IsmHinfRegulator`] on the split-channel cart–pole with a
/// Riccati storage.
pub type IsmhCartPole = IsmHinfRegulator<
    f64,
    CartPoleSystem<f64>,
    NonlinearHInf<f64, QuadraticStorage<f64, 4>>,
    4,
    1,
    1,
>;

fn classic() -> CartPoleParameters<f64> {
    CartPoleParameters::classic()
}
fn sign_law() -> SwitchingFunction<f64> {
    SwitchingFunction::Sign
}
fn default_tilt() -> f64 {
    0.5
}

/// Parameters of the cart–pole regulator, as written in a scenario file.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct IsmhCartPoleParams {
    /// The controller's model of the plant (default: the classic benchmark).
    #[serde(default = "classic")]
    pub model: CartPoleParameters<f64>,
    /// Diagonal of CᵀC for (p, θ, ṗ, θ̇): ‖h1‖² = Σ wᵢ xᵢ².
    pub state_weights: [f64; 4],
    /// ε of the penalty F = εI.
    pub penalty: f64,
    /// δ: the design uses F + δI (the strict margin of the certificate).
    pub margin: f64,
    /// The attenuation level γ (above γ*, see `ismh::hinf::riccati`).
    pub gamma: f64,
    /// Switching gain Γ.
    pub switching_gain: f64,
    /// Switching function (default: the corrected sign law).
    #[serde(default = "sign_law")]
    pub switching: SwitchingFunction<f64>,
    /// Surface matrix D (default B(0)⁺).
    #[serde(default)]
    pub surface: Option<[f64; 4]>,
    /// |θ| range over which [`IsmhCartPoleParams::conditions`] evaluates the
    /// state-dependent gain condition (rad, default 0.5).
    #[serde(default = "default_tilt")]
    pub gain_check_tilt: f64,
}

/// Everything a cart–pole design produces.
#[derive(Clone, Debug)]
pub struct CartPoleDesign {
    /// The controller.
    pub controller: IsmhCartPole,
    /// The Riccati design (linearisation, g1, problem, solution).
    pub design: RegulatorDesign<4, 1, 1>,
    /// The HJI certificate pieces, for [`RegulatorCertificate::certified_region`].
    pub certificate: RegulatorCertificate<CartPoleSystem<f64>, 4, 1>,
}

impl Default for IsmhCartPoleParams {
    fn default() -> Self {
        Self::default_design()
    }
}

impl IsmhCartPoleParams {
    /// The shipped design for the classic plant: weights (1, 1, 0.1, 0.1), ε = 0.01,
    /// δ = 3, γ = 70 (about 2γ*, γ* ≈ 35), Γ = 2 (above the bound 1.16 for |d| ≤ 1 N and
    /// |τ_d| ≤ 0.01 N·m over |θ| ≤ 0.5 rad).
    pub fn default_design() -> Self {
        IsmhCartPoleParams {
            model: classic(),
            state_weights: [1.0, 1.0, 0.1, 0.1],
            penalty: 0.01,
            margin: 3.0,
            gamma: 70.0,
            switching_gain: 2.0,
            switching: SwitchingFunction::Sign,
            surface: None,
            gain_check_tilt: default_tilt(),
        }
    }

    /// The plant model as an [`ismh::AffineSystem`].
    pub fn system(&self) -> CartPoleSystem<f64> {
        CartPole { params: self.model }.system()
    }

    /// D: the configured surface, or B(0)⁺.
    pub fn surface_matrix(&self) -> RowVector4<f64> {
        match self.surface {
            Some(d) => RowVector4::from_row_slice(&d),
            None => {
                let b = ismh::AffineSystem::<f64, 4, 1, 1>::input_matrix(
                    &self.system(),
                    &Vector4::zeros(),
                    0.0,
                );
                b.transpose() / b.norm_squared()
            }
        }
    }

    /// Checks the parameters ([`Validate::check`]) and designs the controller and its
    /// certificate ([`Checked::build`]).
    ///
    /// # Errors
    /// Invalid parameters, DB singular, or γ below γ* (`hinf.gamma`).
    pub fn design(&self) -> Result<CartPoleDesign> {
        self.clone().check()?.build(())
    }

    /// The controller.
    ///
    /// # Errors
    /// As [`IsmhCartPoleParams::design`].
    pub fn build(&self) -> Result<IsmhCartPole> {
        Ok(self.design()?.controller)
    }

    /// The exact ISM gain bound at the plant state x (docs/method.md §2 with the total matched
    /// disturbance of the module docs):
    /// W_d + ‖L_m(x)‖∞ W_τ + ‖(DB)⁻¹ D B⊥‖∞ W_τ, computed with
    /// [`IntegralSlidingSurface::gain_bounds`] and [`ismh::SplitChannels::matched_bound`].
    ///
    /// # Errors
    /// DB singular at x.
    pub fn gain_requirement(&self, x: &SVector<f64, 4>, w_m: f64, w_u: f64) -> Result<f64> {
        let system = self.system();
        let matched = system.matched_bound(x, 0.0, w_m, w_u)?;
        let surface = IntegralSlidingSurface::new(self.surface_matrix());
        Ok(surface.gain_bounds(&system, x, 0.0, matched, w_u)?.exact)
    }

    /// The gain conditions for |d| ≤ W_m (cart force) and |τ_d| ≤ W_u (pole torque): at
    /// the upright, and the largest requirement over |θ| ≤ `gain_check_tilt` (the bound
    /// depends on θ only, through 𝐌(θ); evaluated on 201 tilts).
    ///
    /// # Errors
    /// DB singular at some tilt.
    pub fn conditions(&self, w_m: f64, w_u: f64) -> Result<Vec<Condition>> {
        let at_zero = self.gain_requirement(&Vector4::zeros(), w_m, w_u)?;
        let mut worst = at_zero;
        for k in 0..=200 {
            let theta = self.gain_check_tilt * (k as f64 / 100.0 - 1.0);
            worst =
                worst.max(self.gain_requirement(&Vector4::new(0.0, theta, 0.0, 0.0), w_m, w_u)?);
        }
        let split = self
            .system()
            .split::<f64, 4, 1, 1>(&Vector4::zeros(), 0.0)
            .map_err(|e| Error::Config(format!("cart–pole channel split: {e}")))?;
        Ok(vec![
            Condition {
                id: "gain_exact_upright".into(),
                statement: format!(
                    "Γ > W_d + (|L_m| + |(DB)⁻¹DB⊥|)·W_τ at θ = 0 (docs/method.md §2; the pole torque's \
                     matched part L_m = {:.4})",
                    split.matched_map[(0, 0)]
                ),
                required: at_zero,
                actual: self.switching_gain,
                fix: None,
            },
            Condition {
                id: "gain_exact_tilt_range".into(),
                statement: format!(
                    "Γ > W_d + (|L_m(θ)| + |(DB)⁻¹DB⊥(θ)|)·W_τ for |θ| ≤ {} rad",
                    self.gain_check_tilt
                ),
                required: worst,
                actual: self.switching_gain,
                fix: None,
            },
        ])
    }
}

impl IsmhCartPoleParams {
    /// With the super-twisting law, its Lyapunov condition (19.3) of docs/method.md §19
    /// over the tilt range the first-order conditions use, with the rate of the total
    /// matched disturbance W_ḋ + |L_m(θ)|·W_τ̇; `None` for the other laws.
    ///
    /// # Errors
    /// A singular DB or channel split in the tilt range.
    pub fn super_twisting_conditions(
        &self,
        rates: DisturbanceRates,
    ) -> Result<Option<Vec<Condition>>> {
        let system = self.system();
        let tilts: Vec<Vector4<f64>> = (0..=200)
            .map(|k| {
                Vector4::new(
                    0.0,
                    self.gain_check_tilt * (k as f64 / 100.0 - 1.0),
                    0.0,
                    0.0,
                )
            })
            .collect();
        ism_conditions(
            &self.switching,
            &IntegralSlidingSurface::new(self.surface_matrix()),
            &system,
            &tilts,
            0.0,
            &format!("for |θ| ≤ {} rad", self.gain_check_tilt),
            |x| {
                rates
                    .matched
                    .zip(rates.unmatched)
                    .map(|(d, tau)| system.matched_bound(x, 0.0, d, tau))
                    .transpose()
            },
            rates,
        )
    }
}

impl Validate for IsmhCartPoleParams {
    /// Checks every parameter: [`Error::InvalidParameter`] naming the parameter (e.g. `controller.gamma`).
    fn validate(&self) -> Result<()> {
        use ismh::error::{require_non_negative, require_positive};
        self.model.validate("controller.model")?;
        for (i, w) in self.state_weights.iter().enumerate() {
            require_non_negative(&format!("controller.state_weights[{i}]"), *w)?;
        }
        require_positive("controller.penalty", self.penalty)?;
        require_non_negative("controller.margin", self.margin)?;
        require_positive("controller.gamma", self.gamma)?;
        require_positive("controller.switching_gain", self.switching_gain)?;
        require_non_negative("controller.gain_check_tilt", self.gain_check_tilt)?;
        if let Some(d) = &self.surface {
            for (i, v) in d.iter().enumerate() {
                ismh::error::require_finite(&format!("controller.surface[{i}]"), *v)?;
            }
        }
        Ok(())
    }
}

impl Build<()> for IsmhCartPoleParams {
    type Output = CartPoleDesign;

    /// The controller and its certificate (module docs).
    fn build_checked(params: &Checked<Self>, _: ()) -> Result<CartPoleDesign> {
        let p = params.get();
        let lin: Linearization<f64, 4, 1, 1> =
            Linearization::analytic(&p.system(), &Vector4::zeros(), &Vector1::zeros(), 0.0)?;
        let AssembledRegulator {
            controller,
            design,
            certificate,
        } = IsmHinfBuilder::regulator("ismh_cart_pole", p.system())
            .surface(p.surface_matrix())
            .plant_linearization(lin)
            .weights(HinfWeights {
                output_weight: Matrix4::from_diagonal(&Vector4::from_row_slice(&p.state_weights)),
                penalty: Matrix4::identity() * p.penalty,
                margin: p.margin,
                gamma: p.gamma,
            })
            .switching(SwitchingLaw::new(p.switching_gain, p.switching)?)
            .build()?;
        Ok(CartPoleDesign {
            controller,
            design,
            certificate,
        })
    }
}

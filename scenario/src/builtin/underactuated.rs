//! Plugins for the underactuated plants beyond the one-link FJR, and their controllers:
//!
//! | role | `type` | what |
//! |---|---|---|
//! | plant | `cart_pole` | [`CartPole`] with split channels (4 states, force, pole torque) |
//! | plant | `flexible_arm2` | [`FlexibleArm2`] (8 states, 2 motor torques, 2 link torques) |
//! | plant | `flexible_joint_varying_stiffness` | [`FlexibleJointVaryingStiffness`] |
//! | controller | `ismh_cart_pole` | [`IsmhCartPoleParams`]: ISM + Riccati H∞ about the upright |
//! | controller | `ismh_arm2` | [`IsmhArmParams`]`<2, 8>`: ISM + Riccati H∞ about a set point |
//! | controller | `ismh_fjr_varying` | [`IsmhFjrVaryingParams`]: iSMH with the periodic storage |
//!
//! Same patterns as [`crate::builtin`]: each plugin is its parameter type tagged with
//! `typetag`, builds the statically typed object and runs it through
//! [`simulate_static`].

use std::any::Any;

use ismh::{Condition, NumericalCheck, Result};
use ismh_controllers::{
    regulator_certificate, IsmhArmParams, IsmhCartPoleParams, IsmhFjrVaryingParams,
    StorageCertificate,
};
use ismh_plants::{CartPole, FlexibleArm2, FlexibleJointVaryingStiffness};

use crate::builtin::reference_for;
use crate::dynrun::{simulate_static, simulate_tracker, DynRun};
use crate::plugin;
use crate::registry::{boxed_plant, Dims, DisturbanceBounds, RunSetup};

const CART_POLE_DIMS: Dims = Dims {
    states: 4,
    inputs: 1,
    unmatched: 1,
};
const ARM2_DIMS: Dims = Dims {
    states: 8,
    inputs: 2,
    unmatched: 2,
};
const FJR_DIMS: Dims = Dims {
    states: 4,
    inputs: 1,
    unmatched: 1,
};

fn units(names: &[&str], sliding: &str) -> (Vec<String>, String) {
    (
        names.iter().map(|s| s.to_string()).collect(),
        sliding.to_string(),
    )
}

// ---------------------------------------------------------------- plants

plugin! {
    Plant "cart_pole" = CartPole<f64>,
    summary: "cart-pole: states (p, theta, p_dot, theta_dot), input force on the cart, matched cart \
     force, pole torque split into matched part + orthogonal remainder",
    example: CartPole::<f64>::classic(),
    {
        fn dims(&self) -> Dims {
            CART_POLE_DIMS
        }
        fn validate(&self) -> Result<()> {
            self.params.validate("plant")
        }
        fn build(&self) -> Result<Box<dyn Any + Send>> {
            Ok(boxed_plant(CartPole::new(self.params)?.system()))
        }
    }
}

plugin! {
    Plant "flexible_arm2" = FlexibleArm2<f64>,
    summary: "two-link flexible-joint arm (Spong): states (q, q_dot, theta, theta_dot), 2 motor \
     torques, 2 link-torque disturbances",
    example: FlexibleArm2::<f64>::default_two_link(),
    {
        fn dims(&self) -> Dims {
            ARM2_DIMS
        }
        fn validate(&self) -> Result<()> {
            FlexibleArm2::validate(self, "plant")
        }
        fn build(&self) -> Result<Box<dyn Any + Send>> {
            Ok(boxed_plant(FlexibleArm2::new(self.links, self.gravity)?))
        }
    }
}

plugin! {
    Plant "flexible_joint_varying_stiffness" = FlexibleJointVaryingStiffness<f64>,
    summary: "one-link FJR with joint stiffness k(t) = k (1 + stiffness_amplitude sin(stiffness_frequency t))",
    example: FlexibleJointVaryingStiffness {
        params: ismh_plants::VaryingStiffnessParameters::<f64>::paper_with_variation()
    },
    {
        fn dims(&self) -> Dims {
            FJR_DIMS
        }
        fn family(&self) -> &'static str {
            "flexible_joint"
        }
        fn validate(&self) -> Result<()> {
            self.params.validate("plant")
        }
        fn build(&self) -> Result<Box<dyn Any + Send>> {
            Ok(boxed_plant(FlexibleJointVaryingStiffness::new(
                self.params,
            )?))
        }
    }
}

// ---------------------------------------------------------------- controllers

plugin! {
    Controller "ismh_cart_pole" = IsmhCartPoleParams,
    summary: "ISM + nonlinear H-infinity regulator for the cart-pole about the upright (Riccati storage)",
    example: IsmhCartPoleParams::default_design(),
    {
        fn dims(&self) -> Dims {
            CART_POLE_DIMS
        }
        fn plant_family(&self) -> Option<&'static str> {
            Some("cart_pole")
        }
        fn validate(&self) -> Result<()> {
            ismh::Validate::validate(self)
        }
        fn units(&self) -> (Vec<String>, String) {
            units(&["m", "rad", "m/s", "rad/s"], "")
        }
        fn conditions(&self, bounds: DisturbanceBounds) -> Result<Vec<Condition>> {
            match self.super_twisting_conditions(bounds.rates())? {
                Some(conditions) => Ok(conditions),
                None => IsmhCartPoleParams::conditions(self, bounds.matched, bounds.unmatched),
            }
        }
        fn numerics(&self) -> Result<Vec<NumericalCheck>> {
            Ok(self.design()?.design.numerics())
        }
        fn certificate(&self) -> Result<Option<Box<dyn StorageCertificate>>> {
            let d = self.design()?;
            Ok(Some(regulator_certificate(d.design, d.certificate)))
        }
        fn simulate(&self, plant: Box<dyn Any + Send>, setup: RunSetup<'_>) -> Result<DynRun> {
            simulate_tracker(plant, self.build()?, setup)
        }
    }
}

plugin! {
    Controller "ismh_arm2" = IsmhArmParams<2, 8>,
    summary: "multi-input ISM + nonlinear H-infinity set-point controller for the two-link arm \
     (motor PD + gravity compensation, Riccati storage)",
    example: IsmhArmParams::<2, 8>::default_design(),
    {
        fn dims(&self) -> Dims {
            ARM2_DIMS
        }
        fn plant_family(&self) -> Option<&'static str> {
            Some("flexible_arm2")
        }
        fn validate(&self) -> Result<()> {
            ismh::Validate::validate(self)
        }
        fn units(&self) -> (Vec<String>, String) {
            units(
                &[
                    "rad", "rad", "rad/s", "rad/s", "rad", "rad", "rad/s", "rad/s",
                ],
                "rad/s",
            )
        }
        fn conditions(&self, bounds: DisturbanceBounds) -> Result<Vec<Condition>> {
            match self.super_twisting_conditions(bounds.rates())? {
                Some(conditions) => Ok(conditions),
                None => IsmhArmParams::conditions(self, bounds.matched, bounds.unmatched),
            }
        }
        fn numerics(&self) -> Result<Vec<NumericalCheck>> {
            Ok(self.design()?.design.numerics())
        }
        fn certificate(&self) -> Result<Option<Box<dyn StorageCertificate>>> {
            let d = self.design()?;
            Ok(Some(regulator_certificate(d.design, d.certificate)))
        }
        fn simulate(&self, plant: Box<dyn Any + Send>, setup: RunSetup<'_>) -> Result<DynRun> {
            simulate_tracker(plant, self.build()?, setup)
        }
    }
}

plugin! {
    Controller "ismh_fjr_varying" = IsmhFjrVaryingParams,
    summary: "iSMH tracking controller for the varying-stiffness FJR: backstepping with k(t), ISM, \
     H-infinity from the periodic storage V = x'X(t)x",
    example: IsmhFjrVaryingParams::default_design(),
    {
        fn dims(&self) -> Dims {
            FJR_DIMS
        }
        fn plant_family(&self) -> Option<&'static str> {
            Some("flexible_joint")
        }
        fn validate(&self) -> Result<()> {
            ismh::Validate::validate(self)
        }
        fn needs_reference(&self) -> bool {
            true
        }
        fn units(&self) -> (Vec<String>, String) {
            units(&["rad", "rad/s", "rad", "rad/s"], "rad/s")
        }
        fn conditions(&self, bounds: DisturbanceBounds) -> Result<Vec<Condition>> {
            IsmhFjrVaryingParams::conditions(self, bounds.matched, bounds.unmatched)
        }
        fn certificate(&self) -> Result<Option<Box<dyn StorageCertificate>>> {
            Ok(Some(Box::new(self.storage_certificate()?)))
        }
        fn simulate(&self, plant: Box<dyn Any + Send>, setup: RunSetup<'_>) -> Result<DynRun> {
            let reference = reference_for(&setup, "ismh_fjr_varying")?;
            if self.time_varying_storage {
                simulate_static(plant, self.build(reference)?, setup)
            } else {
                simulate_static(plant, self.build_frozen(reference)?, setup)
            }
        }
    }
}

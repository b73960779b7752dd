//! # ismh-plants — plants for the ismh framework
//!
//! Each plant implements [`ismh::AffineSystem`], declaring its matched and unmatched
//! disturbance channels. Shipped:
//!
//! * [`flexible_joint::FlexibleJointRobot`] — the one-link flexible-joint robot of the
//!   paper's application (docs/method.md §4, \[28\]–\[29\]).
//! * [`cart_pole::CartPole`] — the cart–pole, declared by its physical channels (force
//!   on the cart, torque on the pole) and split by [`ismh::SplitChannels`].
//! * [`flexible_arm::FlexibleArm`] — Spong's n-link flexible-joint arm (n motor torques);
//!   [`FlexibleArm2`] is the two-link instance.
//! * [`varying_stiffness::FlexibleJointVaryingStiffness`] — the FJR with a periodic joint
//!   stiffness k(t), explicitly time-varying.
#![cfg_attr(
    not(test),
    deny(clippy::unwrap_used, clippy::expect_used, clippy::panic)
)]

pub mod cart_pole;
pub mod flexible_arm;
pub mod flexible_joint;
pub mod varying_stiffness;

pub use cart_pole::{CartPole, CartPoleParameters, CartPoleSystem};
pub use flexible_arm::{ArmLink, FlexibleArm, FlexibleArm2};
pub use flexible_joint::{FjrConstants, FjrParameters, FlexibleJoint, FlexibleJointRobot};
pub use varying_stiffness::{FlexibleJointVaryingStiffness, VaryingStiffnessParameters};

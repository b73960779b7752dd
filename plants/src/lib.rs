//! # ismh-plants — plants for the ismh framework
//!
//! Each plant implements [`ismh::AffineSystem`], declaring its matched and unmatched
//! disturbance channels. Shipped:
//!
//! * [`flexible_joint::FlexibleJointRobot`] — the one-link flexible-joint robot of the
//!   paper's application (spec §4, \[28\]–\[29\]).
#![cfg_attr(
    not(test),
    deny(clippy::unwrap_used, clippy::expect_used, clippy::panic)
)]

pub mod flexible_joint;

pub use flexible_joint::{FjrParameters, FlexibleJointRobot};

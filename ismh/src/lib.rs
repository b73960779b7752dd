//! # ismh — integral sliding-mode control with nonlinear H∞ state feedback
//!
//! (crate documentation is completed below as modules land)
#![cfg_attr(not(test), deny(clippy::unwrap_used, clippy::expect_used, clippy::panic))]

pub mod error;
pub mod integrator;
pub mod scalar;
pub mod state;

pub use error::{Error, Result};
pub use integrator::{integrate, Integrator, StepStats};
pub use scalar::{lit, sgn, to_f64, Scalar};
pub use state::{Augmented, OdeState};

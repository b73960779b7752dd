//! # ismh-integrators — ODE integrators for ismh
//!
//! Implementations of [`ismh::Integrator`]:
//!
//! | type | method | order | rhs evaluations per step |
//! |---|---|---|---|
//! | [`Euler`] | explicit Euler, fixed step | 1 | 1 |
//! | [`Rk4`] | classical Runge–Kutta, fixed step | 4 | 4 |
//! | [`Dp5Fixed`] | Dormand–Prince fifth-order formula, fixed step | 5 | 6 |
//! | [`Dopri5`] | Dormand–Prince 5(4), Hairer's step-size control and dense output | 5 | 6 (FSAL) |
//!
//! The configurations are plain `f64` data that (de)serialize with `serde`; all state of a
//! run lives in the integrator's workspace, created once per run, and stepping allocates
//! nothing. Every step stops exactly at the requested end time, never beyond it.
//!
//! ```
//! use ismh::{integrate, StepStats};
//! use ismh_integrators::{Dopri5, Rk4};
//! use nalgebra::Vector1;
//!
//! // ẏ = −y, y(0) = 1, so y(1) = e⁻¹.
//! let rhs = |_t: f64, y: &Vector1<f64>| -y;
//! let exact = (-1.0_f64).exp();
//!
//! let mut stats = StepStats::default();
//! let y = integrate(&Rk4::new(0.01)?, rhs, 0.0, Vector1::new(1.0), 1.0, &mut stats)?;
//! assert!((y[0] - exact).abs() < 1e-9);
//! assert_eq!(stats.rhs_evals, 400);
//!
//! let mut stats = StepStats::default();
//! let dopri5 = Dopri5::new(1e-8, 1e-10)?;
//! let y = integrate(&dopri5, rhs, 0.0, Vector1::new(1.0), 1.0, &mut stats)?;
//! assert!((y[0] - exact).abs() < 1e-8);
//! assert_eq!(stats.rhs_evals, 6 * (stats.steps_accepted + stats.steps_rejected) + 2);
//! # Ok::<(), ismh::Error>(())
//! ```
//!
//! ## Reference
//! E. Hairer, S. P. Nørsett and G. Wanner, *Solving Ordinary Differential Equations I:
//! Nonstiff Problems*, 2nd ed., Springer 1993: §II.1 (Euler, RK4), §II.4 (step-size
//! control, starting step), §II.5 (Dormand–Prince 5(4), dense output); and Hairer's
//! Fortran code `dopri5.f`.
#![cfg_attr(
    not(test),
    deny(clippy::unwrap_used, clippy::expect_used, clippy::panic)
)]

mod dopri5;
mod fixed;
pub mod tableau;

pub use dopri5::{Dopri5, Dopri5Workspace, Tolerance};
pub use fixed::{Dp5Fixed, Euler, FixedStepWorkspace, Rk4};

/// `a > b`, written so that NaN on either side gives `false`.
#[inline(always)]
pub(crate) fn greater<T: PartialOrd>(a: T, b: T) -> bool {
    matches!(a.partial_cmp(&b), Some(core::cmp::Ordering::Greater))
}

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
//! **Events** ([`events`]): every integrator locates sign changes of scalar event
//! functions g(t, y) on its continuous extension of each step (Dopri5: Hairer's
//! `CONTD5`, no extra right-hand-side evaluation), direction-aware, several functions at
//! once with the earliest taken, double crossings inside a step included, to a bracket a
//! few units in the last place wide; known discontinuity times ([`TimeEvents`]) are
//! landed on instead of rejected down to. [`EventDriver`] runs from event to event and
//! restarts cleanly after the caller changed the state or the vector field; the
//! step-level interface is [`ismh::Integrator::locate_event`].
//!
//! **The contract** (as Hairer's `dopri5.f` where it defines one): non-finite times are
//! refused; the underflow test uses the scalar type's epsilon; a non-finite right-hand
//! side is reported as such with its time; [`Dopri5::max_steps`] bounds the steps of one
//! integration towards an end time; configuration is validated wherever it comes from
//! (private fields, checked setters); [`Dopri5`] has Hairer's stiffness detection
//! ([`Stiffness`]) and pure relative tolerances (`atol = 0`); [`ismh::integrate`]
//! integrates backwards when `t1 < t0`.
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
pub mod events;
mod fixed;
pub mod tableau;

pub use dopri5::{Dopri5, Dopri5Workspace, Stiffness, Tolerance};
pub use events::{EventDriver, EventSet, NoEvents, Stop, TimeEvents};
pub use fixed::{Dp5Fixed, Euler, FixedStepWorkspace, Rk4};
pub use ismh::sim::integrator::{Direction, Event, EventFunctions};

/// `a > b`, written so that NaN on either side gives `false`.
#[inline(always)]
pub(crate) fn greater<T: PartialOrd>(a: T, b: T) -> bool {
    matches!(a.partial_cmp(&b), Some(core::cmp::Ordering::Greater))
}

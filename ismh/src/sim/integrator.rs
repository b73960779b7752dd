//! The [`Integrator`] trait: one accepted step at a time, with scratch memory allocated
//! once per run.
//!
//! An integrator value is pure configuration (step size, tolerances); everything that
//! changes during a run lives in its [`Integrator::Workspace`], created when the run
//! starts and never inside a step. Steps never pass the requested end time, so the
//! simulator can stop exactly at output times or controller samples.

use crate::error::{Error, Result};
use crate::scalar::Scalar;
use crate::sim::state::OdeState;

/// Counts kept during a run, as every ODE library reports them.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub struct StepStats {
    /// Right-hand-side evaluations.
    pub rhs_evals: u64,
    /// Accepted steps.
    pub steps_accepted: u64,
    /// Rejected steps (adaptive integrators only).
    pub steps_rejected: u64,
}

/// The right-hand side f of ẏ = f(t, y), as an integrator evaluates it.
///
/// Every closure `FnMut(T, &S) -> S` is one. The simulator's closed loop implements it
/// directly, so that its evaluation is compiled into each stage of the integrator (as a
/// hand-written loop would be) instead of being called.
pub trait RightHandSide<T, S> {
    /// f(t, y).
    fn eval(&mut self, t: T, y: &S) -> S;
}

impl<T, S, F: FnMut(T, &S) -> S> RightHandSide<T, S> for F {
    #[inline(always)]
    fn eval(&mut self, t: T, y: &S) -> S {
        self(t, y)
    }
}

/// A one-step ODE integrator for `ẏ = rhs(t, y)`.
pub trait Integrator<T: Scalar> {
    /// Per-run scratch memory (cached derivatives, step-size history, dense output).
    type Workspace<S: OdeState<T>>;

    /// Short name, e.g. `"rk4"`.
    fn name(&self) -> &'static str;

    /// Classical order of accuracy.
    fn order(&self) -> u32;

    /// Creates the scratch memory for states of type `S`; checks configuration that
    /// depends on the state size (e.g. per-component tolerances).
    fn workspace<S: OdeState<T>>(&self) -> Result<Self::Workspace<S>>;

    /// Forgets anything carried from the previous step that assumed a smooth right-hand
    /// side (e.g. a first-same-as-last derivative). Call it after the right-hand side
    /// changes discontinuously, such as at a controller sample.
    fn restart<S: OdeState<T>>(&self, workspace: &mut Self::Workspace<S>);

    /// Takes one accepted step from `(t, y)` towards `t_end`, never beyond it, updating
    /// `t` and `y` in place. `t_end` must be greater than `t`.
    ///
    /// `first`, when given, is `rhs(t, y)` already evaluated by the caller (a simulator
    /// evaluates the closed loop at every step end anyway): methods whose first stage is
    /// f(t, y) take it instead of evaluating it again, and count it among the step's
    /// right-hand-side evaluations. It must be exactly `rhs(t, y)`.
    ///
    /// # Errors
    /// Step-size underflow, the step limit, or a non-finite state.
    #[allow(clippy::too_many_arguments)]
    fn step_from<S, F>(
        &self,
        workspace: &mut Self::Workspace<S>,
        rhs: &mut F,
        first: Option<&S>,
        t: &mut T,
        y: &mut S,
        t_end: T,
        stats: &mut StepStats,
    ) -> Result<()>
    where
        S: OdeState<T>,
        F: RightHandSide<T, S>;

    /// [`Integrator::step_from`] without a known first stage.
    ///
    /// # Errors
    /// As [`Integrator::step_from`].
    #[inline(always)]
    fn step<S, F>(
        &self,
        workspace: &mut Self::Workspace<S>,
        rhs: &mut F,
        t: &mut T,
        y: &mut S,
        t_end: T,
        stats: &mut StepStats,
    ) -> Result<()>
    where
        S: OdeState<T>,
        F: RightHandSide<T, S>,
    {
        self.step_from(workspace, rhs, None, t, y, t_end, stats)
    }

    /// `true` when [`Integrator::interpolate`] gives values inside the last step.
    fn has_dense_output(&self) -> bool {
        false
    }

    /// The state at time `t` inside the last accepted step, for integrators with dense
    /// output; `None` otherwise or outside the step.
    fn interpolate<S: OdeState<T>>(&self, _workspace: &Self::Workspace<S>, _t: T) -> Option<S> {
        None
    }
}

/// Integrates `ẏ = rhs(t, y)` from `(t0, y0)` to `t1` and returns `y(t1)`.
///
/// A convenience for tests and small problems; simulations use the
/// [`Simulator`](crate::sim::simulator::Simulator).
///
/// # Errors
/// Whatever the integrator reports, and [`Error::Config`] when `t1 < t0`.
pub fn integrate<T, I, S, F>(
    integrator: &I,
    mut rhs: F,
    t0: T,
    y0: S,
    t1: T,
    stats: &mut StepStats,
) -> Result<S>
where
    T: Scalar,
    I: Integrator<T>,
    S: OdeState<T>,
    F: FnMut(T, &S) -> S,
{
    if t1 < t0 {
        return Err(Error::Config(format!(
            "integration interval is reversed: t1 = {t1} < t0 = {t0}"
        )));
    }
    let mut workspace = integrator.workspace::<S>()?;
    let (mut t, mut y) = (t0, y0);
    while t < t1 {
        integrator.step(&mut workspace, &mut rhs, &mut t, &mut y, t1, stats)?;
    }
    Ok(y)
}

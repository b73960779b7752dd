//! The [`Integrator`] trait: one accepted step at a time, with scratch memory allocated
//! once per run.
//!
//! An integrator value is pure configuration (step size, tolerances); everything that
//! changes during a run lives in its [`Integrator::Workspace`], created when the run
//! starts and never inside a step. Steps never pass the requested end time, so the
//! simulator can stop exactly at output times or controller samples.
//!
//! Event location (docs/method.md §16.5, dense output): integrators that support it
//! watch scalar [`EventFunctions`] g(t, y) over each accepted step on their continuous
//! extension and report the earliest sign change as an [`Event`]
//! ([`Integrator::locate_event`]); the caller decides what happens there (stop, change
//! the state or the vector field and [`Integrator::restart`], or go on). Known
//! discontinuity times are handled by stepping to them as `t_end` and restarting.

use crate::error::{require_finite, Error, Result};
use crate::scalar::{to_f64, Scalar};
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

/// Which sign changes of an event function count as events.
///
/// `Rising` is a change from g < 0 to g ≥ 0, `Falling` from g > 0 to g ≤ 0; a function
/// that is exactly zero where a scan starts takes its sign from the first non-zero value
/// after it (so an event at which the integration restarts is not found again).
#[derive(
    Clone, Copy, Debug, Default, PartialEq, Eq, Hash, serde::Serialize, serde::Deserialize,
)]
#[serde(rename_all = "snake_case")]
pub enum Direction {
    /// From negative to non-negative.
    Rising,
    /// From positive to non-positive.
    Falling,
    /// Either way.
    #[default]
    Either,
}

impl Direction {
    /// Whether a crossing that is rising (`true`) or falling (`false`) counts.
    #[inline]
    pub fn admits(self, rising: bool) -> bool {
        match self {
            Direction::Rising => rising,
            Direction::Falling => !rising,
            Direction::Either => true,
        }
    }
}

/// Scalar event functions gᵢ(t, y), i = 0 … count − 1, watched by
/// [`Integrator::locate_event`] (docs/method.md §16.5).
///
/// All functions are evaluated together (they often share work, as the components of a
/// switching function do). An event is a sign change of one of them, in its
/// [`EventFunctions::direction`], on the integrator's continuous extension of a step.
pub trait EventFunctions<T, S> {
    /// Number of functions (fixed for a workspace made by [`Integrator::event_workspace`]).
    fn count(&self) -> usize;

    /// Which sign changes of function `index` are events; [`Direction::Either`] unless
    /// overridden.
    fn direction(&self, _index: usize) -> Direction {
        Direction::Either
    }

    /// Number of equal sub-intervals each step is sampled in (at least 1; 4 unless
    /// overridden). A pair of crossings inside one step is found when the samples show
    /// it: a sign change between two samples, or a sampled minimum of |g| that a
    /// one-dimensional minimisation pushes through zero.
    fn samples(&self) -> usize {
        4
    }

    /// Writes gᵢ(t, y) into `values[i]` for every function (`values.len() == count()`).
    fn eval(&mut self, t: T, y: &S, values: &mut [T]);
}

/// An event located by [`Integrator::locate_event`]: function `index` changed sign
/// between `t_before` and `t`.
///
/// `t` is the first point found on the new side (g has its new sign there, or is 0) and
/// `t_before` the last on the old side; the bracket is a few units in the last place wide
/// (each integrator states its tolerance). `y` is the continuous extension at `t`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Event<T, S> {
    /// Which event function changed sign.
    pub index: usize,
    /// The event time: the right end of the bracket.
    pub t: T,
    /// The left end of the bracket.
    pub t_before: T,
    /// The state at `t` (dense output).
    pub y: S,
    /// `true` for a rising crossing (− to +), `false` for a falling one.
    pub rising: bool,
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
    /// Step-size underflow, the step limit, a non-finite state or right-hand side (naming
    /// the time), stiffness where the integrator is asked to stop on it, and
    /// [`Error::Config`] when `t_end` is not a finite time after `t`.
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

    /// `true` for an integrator that chooses its own step size (error control), where
    /// `discontinuities = "auto"` means Filippov sliding (docs/method.md §17).
    fn is_adaptive(&self) -> bool {
        false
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

    /// A workspace that can also locate the given event functions: the scratch of
    /// [`Integrator::locate_event`] is sized here, so that stepping with events allocates
    /// nothing.
    ///
    /// # Errors
    /// As [`Integrator::workspace`]; [`Error::Config`] for integrators without event
    /// location (the default).
    fn event_workspace<S, G>(&self, _events: &G) -> Result<Self::Workspace<S>>
    where
        S: OdeState<T>,
        G: EventFunctions<T, S>,
    {
        Err(no_event_location(self.name()))
    }

    /// Locates the earliest event in the last accepted step, after any event already
    /// reported in that step; `None` when there is none (the scan then covers the whole
    /// step, and its end values are kept for the next step).
    ///
    /// Call it after each [`Integrator::step_from`]. At an event the caller chooses:
    /// go on (call it again for later events in the same step, then step on as usual), or
    /// stop there: set `(t, y)` to `(event.t, event.y)`, change the state or the vector
    /// field as needed and call [`Integrator::restart`] before the next step. Call
    /// `restart` too after changing the event functions. `rhs` is the right-hand side of
    /// the step (used by methods whose continuous extension needs f at the step end).
    ///
    /// # Errors
    /// A non-finite event function value (naming the function and the time);
    /// [`Error::Config`] for a workspace not made by [`Integrator::event_workspace`] or
    /// an integrator without event location (the default).
    fn locate_event<S, F, G>(
        &self,
        _workspace: &mut Self::Workspace<S>,
        _rhs: &mut F,
        _events: &mut G,
        _stats: &mut StepStats,
    ) -> Result<Option<Event<T, S>>>
    where
        S: OdeState<T>,
        F: RightHandSide<T, S>,
        G: EventFunctions<T, S>,
    {
        Err(no_event_location(self.name()))
    }
}

/// A time strictly below `t` by at most two units in the last place: where a step towards
/// a time event at `t` ends, so that its last stages see the right-hand side before the
/// jump (docs/method.md §17.5).
pub fn just_below<T: Scalar>(t: T) -> T {
    let eps = T::default_epsilon();
    let below = t - t.abs() * eps;
    if below < t {
        below
    } else {
        t - eps * eps
    }
}

/// The error of the default event methods.
fn no_event_location(name: &str) -> Error {
    Error::Config(format!(
        "integrator `{name}` cannot locate events: use one of the integrators of \
         ismh-integrators (euler, rk4, dp5, dopri5)"
    ))
}

/// Integrates `ẏ = rhs(t, y)` from `(t0, y0)` to `t1` and returns `y(t1)`.
///
/// `t1 < t0` integrates backwards, as the forward integration of the time-reversed
/// problem dy/ds = −rhs(−s, y) from s = −t0 to −t1: for Runge–Kutta methods this takes
/// the same steps, in the same floating-point arithmetic, as stepping with h < 0 (Hairer's
/// `dopri5.f` with `XEND < X`). `t1 = t0` returns `y0`.
///
/// A convenience for tests and small problems; simulations use the
/// [`Simulator`](crate::sim::simulator::Simulator).
///
/// # Errors
/// Whatever the integrator reports, and [`Error::InvalidParameter`] naming `t0` or `t1`
/// when it is not finite.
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
    require_finite("t0", to_f64(t0))?;
    require_finite("t1", to_f64(t1))?;
    if t1 < t0 {
        let reversed = |s: T, y: &S| S::zero().add_scaled(-T::one(), &rhs(-s, y));
        return integrate_forward(integrator, reversed, -t0, y0, -t1, stats);
    }
    integrate_forward(integrator, rhs, t0, y0, t1, stats)
}

/// [`integrate`] with `t0 ≤ t1`.
fn integrate_forward<T, I, S, F>(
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
    let mut workspace = integrator.workspace::<S>()?;
    let (mut t, mut y) = (t0, y0);
    while t < t1 {
        integrator.step(&mut workspace, &mut rhs, &mut t, &mut y, t1, stats)?;
    }
    Ok(y)
}

//! The closed-loop controller interface the [`Simulator`](crate::sim::simulator::Simulator) drives.
//!
//! A controller reads the plant state and returns the plant input together with the
//! quantities the theory talks about (tracking error, sliding variable s, the nominal
//! part u0 and the switching part u1), so that every figure of merit of docs/method.md §9 can be
//! computed without knowing the controller.
//!
//! Settings apart from run state (the System/Context split of Drake's systems framework):
//! a controller is read-only once built — [`Controller::start`] takes `&self` — and what
//! belongs to one run the simulator owns: the run's constants ([`Controller::Context`],
//! e.g. the initial error x(t0) that anchors the integral sliding surface, docs/method.md
//! §2 \[9\]) and the internal state advanced with the plant ([`Controller::State`], for
//! ISM the integral ζ of \[9\], an explicit [`OdeState`]), as an integrator keeps its
//! settings apart from its per-run workspace.

use nalgebra::SVector;

use crate::scalar::Scalar;
use crate::sim::state::OdeState;
use crate::sliding::switching::SwitchingLaw;

/// The disturbances at time t, as the simulator applies them to the plant.
///
/// A realisable controller ignores this. Controllers with an *oracle* option (e.g. exact
/// derivatives of a backstepping reference, docs/method.md §4) may read it; they must say so in
/// their documentation.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Exogenous<T: Scalar, const M: usize, const P: usize> {
    /// Matched disturbance w_m(t).
    pub matched: SVector<T, M>,
    /// Unmatched disturbance w_u(t).
    pub unmatched: SVector<T, P>,
    /// Its derivative ẇ_u(t).
    pub unmatched_rate: SVector<T, P>,
}

/// What a controller computes at one instant.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ControlOutput<T: Scalar, const N: usize, const M: usize> {
    /// The plant input (e.g. the motor torque τ of \[31\]) before actuator limits.
    pub input: SVector<T, M>,
    /// The nominal (H∞) part u0.
    pub nominal: SVector<T, M>,
    /// The switching part u1.
    pub switching: SVector<T, M>,
    /// The sliding variable s (or σ).
    pub sliding: SVector<T, M>,
    /// The tracking error in the controller's coordinates (e.g. x1…x4 of \[32\]).
    pub error: SVector<T, N>,
    /// The reference the primary output should follow (e.g. q_d).
    pub reference: T,
}

/// What [`Controller::switched`] returns: the control formed with a given u1, the rate of
/// the internal state, and the switching law's argument ψ.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Switched<T: Scalar, const N: usize, const M: usize, S> {
    /// The control output with `switching` = the given u1.
    pub output: ControlOutput<T, N, M>,
    /// The internal state's rate.
    pub rate: S,
    /// The law's argument ψ (ξ = (DB)ᵀ s for the corrected law, docs/method.md §2).
    pub argument: SVector<T, M>,
}

/// A feedback controller for a plant with N states, M inputs and P unmatched
/// disturbance channels.
pub trait Controller<T: Scalar, const N: usize, const M: usize, const P: usize> {
    /// Internal state advanced by the simulator (use `SVector<T, 0>` for none).
    type State: OdeState<T>;

    /// What a run fixes at its start and keeps to its end, owned by the simulator and
    /// passed to every evaluation (use `()` for nothing). For ISM: the initial error
    /// x(t0) with s(t0) = 0 (docs/method.md §2 \[9\]).
    type Context;

    /// Short name for files and tables, e.g. `"ismh"`.
    fn name(&self) -> &str;

    /// The run's context and initial internal state for a run starting at (t0, x0); the
    /// controller itself is not changed, so one controller serves any number of runs.
    /// For ISM the context is x(t0), so that s(t0) = 0 with ζ(t0) = 0 (docs/method.md §2
    /// \[9\]).
    fn start(
        &self,
        t0: T,
        x0: &SVector<T, N>,
        exogenous: &Exogenous<T, M, P>,
    ) -> (Self::Context, Self::State);

    /// What the controller computes from the time alone, e.g. its reference and the
    /// reference's derivatives (use `()` for nothing). The simulator computes it once per
    /// distinct time and passes it to [`Controller::evaluate_with`], so right-hand-side
    /// stages that share a time (RK4's two midpoint stages, a step's last stage and its
    /// end) share it.
    type TimeTerms: Copy;

    /// The time terms at t (for `TimeTerms = ()`: `fn time_terms(&self, _: T) {}`).
    fn time_terms(&self, t: T) -> Self::TimeTerms;

    /// The control at (t, x) and the rate of the internal state, in the run of `context`
    /// (from [`Controller::start`]), with the time terms `terms = self.time_terms(t)`
    /// already computed.
    fn evaluate_with(
        &self,
        context: &Self::Context,
        t: T,
        terms: &Self::TimeTerms,
        x: &SVector<T, N>,
        state: &Self::State,
        exogenous: &Exogenous<T, M, P>,
    ) -> (ControlOutput<T, N, M>, Self::State);

    /// The control at (t, x) and the rate of the internal state, in the run of `context`.
    #[inline(always)]
    fn evaluate(
        &self,
        context: &Self::Context,
        t: T,
        x: &SVector<T, N>,
        state: &Self::State,
        exogenous: &Exogenous<T, M, P>,
    ) -> (ControlOutput<T, N, M>, Self::State) {
        self.evaluate_with(context, t, &self.time_terms(t), x, state, exogenous)
    }

    /// The switching law u1 = −Γ φ(ψ) of a sliding-mode controller, when it has one.
    ///
    /// With a discontinuous law (sign, unit vector) and [`Controller::switched`]
    /// implemented, the simulator can integrate the closed loop as a Filippov system:
    /// the switching functions ψ are located as events and the ideal sliding motion is
    /// integrated with the equivalent control (docs/method.md §17). `None` (the default)
    /// for controllers without a switching term.
    fn switching_law(&self) -> Option<&SwitchingLaw<T, M>> {
        None
    }

    /// The control at (t, x) with the switching term u1 *given* instead of computed from
    /// the law, and the law's argument ψ (the u1 of [`Controller::evaluate_with`] is
    /// −Γ φ(ψ)): the affine dependence of the closed loop on u1 that the Filippov
    /// integration needs (docs/method.md §17.1). The returned output has `switching =
    /// *u1` and `input` formed with it; the internal state's rate is the one of
    /// [`Controller::evaluate_with`] with that u1.
    ///
    /// `None` (the default) for controllers that do not expose it; controllers with a
    /// [`Controller::switching_law`] should implement it.
    #[allow(clippy::too_many_arguments)]
    fn switched(
        &self,
        _context: &Self::Context,
        _t: T,
        _terms: &Self::TimeTerms,
        _x: &SVector<T, N>,
        _state: &Self::State,
        _exogenous: &Exogenous<T, M, P>,
        _u1: &SVector<T, M>,
    ) -> Option<Switched<T, N, M, Self::State>> {
        None
    }

    /// The first time after `t` at which the controller's own law jumps in time (e.g. a
    /// feedback term switched on at a set time), a time event of the event-driven
    /// simulation (docs/method.md §17.5); `None` (the default) when there is none.
    fn next_jump(&self, _t: T) -> Option<T> {
        None
    }

    /// Whether the rate of the internal state jumps with the plant state, as the
    /// super-twisting law's v̇ = −k₂ sgn s does at every crossing of s = 0 (docs/method.md
    /// §19); the simulator then refuses an adaptive integrator, whose steps would collapse
    /// where those crossings accumulate. `false` (the default) for a smooth state rate.
    fn state_rate_jumps(&self) -> bool {
        false
    }

    /// Whether [`Controller::evaluate`] reads `exogenous.unmatched_rate` (ẇ_u), as an
    /// oracle option may. When `false` the simulator does not compute ẇ_u and passes
    /// zero. The default `true` is always correct; realisable controllers return `false`
    /// and save the derivative's evaluation at every right-hand side.
    fn reads_unmatched_rate(&self) -> bool {
        true
    }

    /// Name of tracking-error component `i` (default `x1`, `x2`, …).
    fn error_name(&self, i: usize) -> String {
        format!("x{}", i + 1)
    }

    /// Name of sliding-variable component `i` (default `s` for one input, `s_1`, `s_2`, …
    /// for several).
    fn sliding_name(&self, i: usize) -> String {
        crate::sim::columns::channel_name("s", i, M)
    }

    /// Name of the reference column (default `r`).
    fn reference_name(&self) -> String {
        "r".into()
    }
}

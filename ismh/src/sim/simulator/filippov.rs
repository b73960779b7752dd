//! Event-driven integration of the switching law: crossings located on the dense output,
//! the ideal (Filippov) sliding motion integrated with the equivalent control, time
//! events at the jumps of the signals (docs/method.md §17).
//!
//! The closed loop with a switching law u1 = −Γ φ(ψ) is affine in u1:
//! ẏ = F(t, y) + G(t, y) u1 (the plant is input-affine and the ISM integral does not read
//! u1). Between events the switching input is *held* — channel i at ±Γᵢ for the
//! componentwise laws, or the law's own smooth value away from ψ = 0 for the unit-vector
//! law — so every step sees a smooth right-hand side, and the switching functions ψᵢ are
//! watched as event functions. At a zero of ψᵢ the two one-sided vector fields decide:
//!
//! * **crossing** (both push ψᵢ the same way): the held value changes sides;
//! * **sliding** (both push ψᵢ towards 0): channel i slides, with the equivalent control
//!   u_eq that keeps ψ̇ = 0 on the sliding channels (Utkin's equivalent control, the
//!   Filippov convex combination for an affine loop, \[17.2\]);
//! * **exit**: a sliding channel leaves when its u_eq reaches the boundary of the law's
//!   set (|u_eq,i| = Γᵢ for the sign law, ‖u_eq ⊘ Γ‖ = 1 for the unit-vector law), located
//!   as an event.
//!
//! ψ̇ = a + Ĝ u1 is formed from the controller's ψ(t, y) by central differences along the
//! closed loop's vector fields (\[17.3\]); the sliding motion is kept on ψ = 0 by a
//! stabilising term −λψ with λ = 100 / (T − t0) (\[17.4\]).

use core::cell::Cell;

use nalgebra::{SMatrix, SVector};
use serde::{Deserialize, Serialize};

use super::{
    exogenous, state_text, stopped, ClosedLoop, Evaluation, LoopState, Recorder, Simulator,
};
use crate::error::{Error, Result};
use crate::model::system::AffineSystem;
use crate::scalar::{lit, to_f64, Scalar};
use crate::sim::controller::Controller;
use crate::sim::integrator::{
    just_below, Direction, EventFunctions, Integrator, RightHandSide, StepStats,
};
use crate::sim::metrics::SlidingMetrics;
use crate::sim::signal::{earliest, VectorSignal};
use crate::sim::state::{Augmented, OdeState};
use crate::sliding::switching::{SwitchingFunction, SwitchingLaw};

/// How the simulator treats the discontinuities of a continuous run (docs/method.md
/// §17): the switching law's and the signals' jumps.
///
/// In files: `discontinuities = "filippov"` in `[simulation]`.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Discontinuities {
    /// `filippov` for an adaptive integrator (e.g. Dopri5), `none` for a fixed-step one
    /// and for a sampled controller.
    #[default]
    Auto,
    /// Brute force: the integrator steps through every jump (the fixed-step behaviour,
    /// with its O(h) chattering; an adaptive integrator collapses on a sign law).
    None,
    /// Crossings of the switching surfaces located and switched exactly, the signals'
    /// jumps stepped to; no sliding motion (a sliding motion ends the run as a Zeno
    /// point).
    Events,
    /// Events, and on the surfaces the ideal sliding motion with the equivalent control.
    Filippov,
}

impl Discontinuities {
    /// The treatment a run gets: `Auto` resolved for the integrator and the controller
    /// mode.
    pub fn resolve(self, adaptive: bool, sampled: bool) -> Discontinuities {
        match self {
            Discontinuities::Auto if adaptive && !sampled => Discontinuities::Filippov,
            Discontinuities::Auto => Discontinuities::None,
            other => other,
        }
    }

    /// The name used in files.
    pub fn name(self) -> &'static str {
        match self {
            Discontinuities::Auto => "auto",
            Discontinuities::None => "none",
            Discontinuities::Events => "events",
            Discontinuities::Filippov => "filippov",
        }
    }
}

/// Events within this fraction of the run length count towards a Zeno point.
const ZENO_SPAN: f64 = 1e-6;
/// More than this many events within [`ZENO_SPAN`] end the run (docs/method.md §17.6).
const ZENO_COUNT: usize = 64;
/// More events than this in one run end it as well, however they are spaced
/// (docs/method.md §17.6): every run is bounded.
const MAX_EVENTS: usize = 100_000;
/// λ·(T − t0) of the stabilising term −λψ of the sliding motion \[17.4\].
const STABILISATION: f64 = 100.0;
/// The unit-vector law (codimension M ≥ 2) enters sliding when ‖ψ‖ falls to this
/// fraction of its scale max(1, ‖ψ(t0)‖) \[17.2\].
const REACH: f64 = 1e-10;

/// The discrete state of one channel of a componentwise law.
#[derive(Clone, Copy, Debug, PartialEq)]
enum Channel<T> {
    /// u1ᵢ held at ±Γᵢ (the side ψᵢ is on: −Γᵢ for ψᵢ > 0).
    Held(T),
    /// On ψᵢ = 0 with the equivalent control.
    Sliding,
}

/// The discrete state of the unit-vector law with M ≥ 2 (codimension M).
#[derive(Clone, Copy, Debug, PartialEq)]
enum Vector<T: Scalar, const M: usize> {
    /// Away from ψ = 0: the law's smooth value −Γ ψ/‖ψ‖.
    Law,
    /// On ψ = 0 with the equivalent control.
    Sliding,
    /// Just left ψ = 0: u1 held at its exit value until ‖ψ‖ is above the reach level.
    Leaving(SVector<T, M>),
}

/// What kind of law the run switches.
#[derive(Clone, Copy, Debug, PartialEq)]
enum Shape {
    /// sign (also the unit vector for M = 1) and the paper's literal law: M surfaces of
    /// codimension 1.
    Componentwise,
    /// The unit-vector law for M ≥ 2: one surface ψ = 0 of codimension M.
    Vector,
    /// A continuous law (or none): time events only.
    Smooth,
}

/// The discrete state of the switching.
#[derive(Clone, Copy, Debug)]
struct Modes<T: Scalar, const M: usize> {
    channels: [Channel<T>; M],
    vector: Vector<T, M>,
}

impl<T: Scalar, const M: usize> Modes<T, M> {
    fn all_sliding(&self, shape: Shape) -> bool {
        match shape {
            Shape::Componentwise => self.channels.iter().all(|c| *c == Channel::Sliding),
            Shape::Vector => self.vector == Vector::Sliding,
            Shape::Smooth => false,
        }
    }

    fn any_sliding(&self, shape: Shape) -> bool {
        match shape {
            Shape::Componentwise => self.channels.contains(&Channel::Sliding),
            Shape::Vector => self.vector == Vector::Sliding,
            Shape::Smooth => false,
        }
    }
}

/// ψ̇ = a + Ĝ u1 at one point, and ψ there \[17.3\].
struct Affine<T: Scalar, S, const M: usize> {
    a: SVector<T, M>,
    g: SMatrix<T, M, M>,
    psi: SVector<T, M>,
    /// ẏ at u1 = 0 and the columns of the vector field's affine part per unit of u1:
    /// ẏ(u1) = f0 + Σⱼ columnⱼ u1ⱼ.
    f0: S,
    columns: [S; M],
}

impl<T: Scalar, S: OdeState<T>, const M: usize> Affine<T, S, M> {
    /// ẏ with the switching input u1, from the affine form (no evaluation).
    fn field(&self, u1: &SVector<T, M>) -> S {
        (0..M).fold(self.f0, |acc, j| acc.add_scaled(u1[j], &self.columns[j]))
    }
}

/// u1 under the modes, with the affine form it was solved on when some channel slides.
type Input<T, S, const N: usize, const M: usize> =
    (SVector<T, M>, Option<Affine<T, LoopState<T, S, N>, M>>);

/// The switching of one run: the closed loop, the law and its discrete state, shared by
/// the right-hand side and the event functions.
struct Switching<'a, 'b, T, Pl, C, Wm, Wu, const N: usize, const M: usize, const P: usize>
where
    T: Scalar,
    C: Controller<T, N, M, P>,
{
    lp: &'b ClosedLoop<'a, T, Pl, C, Wm, Wu, N, M, P>,
    law: SwitchingLaw<T, M>,
    shape: Shape,
    sliding: bool,
    lambda: T,
    reach: T,
    modes: Cell<Modes<T, M>>,
    extra: Cell<u64>,
}

impl<T, Pl, C, Wm, Wu, const N: usize, const M: usize, const P: usize>
    Switching<'_, '_, T, Pl, C, Wm, Wu, N, M, P>
where
    T: Scalar,
    Pl: AffineSystem<T, N, M, P>,
    C: Controller<T, N, M, P>,
    Wm: VectorSignal<T, M>,
    Wu: VectorSignal<T, P>,
{
    /// The controller at (t, y) with u1 given: its evaluation and the law's argument ψ.
    #[inline]
    fn with_input(
        &self,
        t: T,
        y: &LoopState<T, C::State, N>,
        u1: &SVector<T, M>,
    ) -> (Evaluation<T, C::State, N, M, P>, SVector<T, M>) {
        let lp = self.lp;
        let (exo, terms) = lp.at_time(t);
        // `run_event_driven` checked that the controller implements `switched`; one that
        // stops doing so breaks its contract and gets its law's own u1.
        match lp
            .controller
            .switched(lp.context, t, &terms, &y.plant, &y.controller, &exo, u1)
        {
            Some(s) => (
                Evaluation {
                    t,
                    y: *y,
                    exo,
                    out: s.output,
                    rate: s.rate,
                },
                s.argument,
            ),
            None => {
                let e = lp.evaluate(t, y);
                let psi = e.out.sliding;
                (e, psi)
            }
        }
    }

    /// ẏ with u1 given.
    #[inline]
    fn field(
        &self,
        t: T,
        y: &LoopState<T, C::State, N>,
        u1: &SVector<T, M>,
    ) -> LoopState<T, C::State, N> {
        let (e, _) = self.with_input(t, y, u1);
        self.lp.derivative(t, y, &e.exo, &e.out, e.rate)
    }

    /// ψ(t, y).
    fn argument(&self, t: T, y: &LoopState<T, C::State, N>) -> SVector<T, M> {
        self.extra.set(self.extra.get() + 1);
        self.with_input(t, y, &SVector::zeros()).1
    }

    /// ψ̇ = a + Ĝ u1 at (t, y) by central differences of ψ along the vector fields
    /// \[17.3\]; ψ there is the mean of the two probes of the drift (error O(δ²)).
    fn affine(
        &self,
        t: T,
        y: &LoopState<T, C::State, N>,
    ) -> Affine<T, LoopState<T, C::State, N>, M> {
        let inf = |v: &LoopState<T, C::State, N>| {
            (0..<LoopState<T, C::State, N> as OdeState<T>>::DIM)
                .fold(T::zero(), |m, i| m.max(v.component(i).abs()))
        };
        let scale = T::one() + inf(y);
        let cbrt_eps = T::default_epsilon().cbrt();
        let f0 = self.field(t, y, &SVector::zeros());
        // Probe length in time: δ‖v‖∞ ≈ ∛ε (1 + ‖y‖∞).
        let delta = |v: &LoopState<T, C::State, N>| cbrt_eps * scale / (T::one() + inf(v));
        let d0 = delta(&f0);
        let plus = self.argument(t + d0, &y.add_scaled(d0, &f0));
        let minus = self.argument(t - d0, &y.add_scaled(-d0, &f0));
        let two = lit::<T>(2.0);
        let a = (plus - minus) / (two * d0);
        let psi = (plus + minus) / two;
        let mut g = SMatrix::<T, M, M>::zeros();
        let mut columns = [f0; M];
        for (j, column) in columns.iter_mut().enumerate() {
            let mut e = SVector::<T, M>::zeros();
            e[j] = self.law.gain[j];
            // The affine part G Γⱼ eⱼ of the vector field, exact up to rounding.
            let dj = self.field(t, y, &e).add_scaled(-T::one(), &f0);
            let h = delta(&dj);
            let p = self.argument(t, &y.add_scaled(h, &dj));
            let m = self.argument(t, &y.add_scaled(-h, &dj));
            g.set_column(j, &((p - m) / (two * h * self.law.gain[j])));
            *column = LoopState::<T, C::State, N>::zero().add_scaled(T::one() / e[j], &dj);
        }
        self.extra.set(self.extra.get() + 1 + M as u64);
        Affine {
            a,
            g,
            psi,
            f0,
            columns,
        }
    }

    /// u1 under `modes` at (t, y), with ψ̇ = a + Ĝ u1 when some channel slides.
    fn input(
        &self,
        t: T,
        y: &LoopState<T, C::State, N>,
        modes: &Modes<T, M>,
    ) -> Input<T, C::State, N, M> {
        match self.shape {
            Shape::Componentwise if modes.any_sliding(self.shape) => {
                let f = self.affine(t, y);
                (self.solve(&f, modes), Some(f))
            }
            Shape::Componentwise => (
                SVector::from_fn(|i, _| match modes.channels[i] {
                    Channel::Held(v) => v,
                    Channel::Sliding => T::zero(),
                }),
                None,
            ),
            Shape::Vector => match modes.vector {
                Vector::Sliding => {
                    let f = self.affine(t, y);
                    (self.solve(&f, modes), Some(f))
                }
                Vector::Leaving(u) => (u, None),
                Vector::Law => {
                    let psi = self.argument(t, y);
                    (self.law.apply(&psi, &psi), None)
                }
            },
            Shape::Smooth => (SVector::zeros(), None),
        }
    }

    /// The equivalent control on the sliding channels, the held values on the others
    /// \[17.2\]: Ĝ_AA u_A = −a_A − Ĝ_AĀ u_Ā − λ ψ_A, solved as the full M×M system with
    /// the rows of the held channels replaced by u_i = held value.
    fn solve(
        &self,
        f: &Affine<T, LoopState<T, C::State, N>, M>,
        modes: &Modes<T, M>,
    ) -> SVector<T, M> {
        let mut m = f.g;
        let mut rhs = -f.a - f.psi * self.lambda;
        for i in 0..M {
            let held = match (self.shape, modes.channels[i]) {
                (Shape::Componentwise, Channel::Held(v)) => Some(v),
                _ => None,
            };
            if let Some(v) = held {
                m.set_row(i, &SMatrix::<T, 1, M>::zeros());
                m[(i, i)] = T::one();
                rhs[i] = v;
            }
        }
        m.try_inverse().map(|inv| inv * rhs).unwrap_or_else(|| {
            // Ĝ_AA singular: no equivalent control; held at the boundary, which the
            // exit events then resolve.
            SVector::from_fn(|i, _| self.law.gain[i] * rhs[i].signum())
        })
    }

    /// The evaluation at (t, y) under the current modes and, when `record`, the full
    /// equivalent control (every channel on its surface) recorded as `u_eq`, from the same
    /// affine form where the modes needed one.
    fn observed(
        &self,
        t: T,
        y: &LoopState<T, C::State, N>,
        record: bool,
    ) -> (Evaluation<T, C::State, N, M, P>, Option<SVector<T, M>>) {
        let modes = self.modes.get();
        let smooth = match self.shape {
            Shape::Smooth => true,
            Shape::Vector => modes.vector == Vector::Law,
            Shape::Componentwise => false,
        };
        let (e, f) = if smooth {
            (self.lp.evaluate(t, y), None)
        } else {
            let (u, f) = self.input(t, y, &modes);
            (self.with_input(t, y, &u).0, f)
        };
        let all = Modes {
            channels: [Channel::Sliding; M],
            vector: Vector::Sliding,
        };
        let equivalent = (record && self.shape != Shape::Smooth).then(|| {
            let f = f.unwrap_or_else(|| self.affine(t, y));
            self.solve(&f, &all)
        });
        (e, equivalent)
    }

    /// The evaluation of the closed loop at (t, y) under the current modes.
    fn evaluate(&self, t: T, y: &LoopState<T, C::State, N>) -> Evaluation<T, C::State, N, M, P> {
        match self.shape {
            Shape::Smooth => self.lp.evaluate(t, y),
            Shape::Vector if self.modes.get().vector == Vector::Law => self.lp.evaluate(t, y),
            _ => {
                let (u, _) = self.input(t, y, &self.modes.get());
                self.with_input(t, y, &u).0
            }
        }
    }

    /// Where channel i goes from the surface: sliding when Ĝᵢᵢ > 0 and |u_eq,i| ≤ Γᵢ,
    /// otherwise held at Γᵢ sgn(u_eq,i Ĝᵢᵢ), the side both fields point to (\[17.2\]).
    fn settle(
        &self,
        t: T,
        y: &LoopState<T, C::State, N>,
        mut modes: Modes<T, M>,
        candidates: [bool; M],
        counts: &mut SlidingMetrics,
    ) -> Modes<T, M> {
        match self.shape {
            Shape::Smooth => modes,
            Shape::Componentwise => {
                let before = modes;
                for (i, c) in candidates.iter().enumerate() {
                    if *c {
                        modes.channels[i] = Channel::Sliding;
                    }
                }
                let f = self.affine(t, y);
                for _ in 0..=M {
                    if !modes.any_sliding(self.shape) {
                        break;
                    }
                    let u = self.solve(&f, &modes);
                    let worst = (0..M)
                        .filter(|&i| modes.channels[i] == Channel::Sliding)
                        .map(|i| {
                            let g = self.law.gain[i];
                            let excess = if self.sliding && f.g[(i, i)] > T::zero() {
                                u[i].abs() / g - T::one()
                            } else {
                                lit::<T>(f64::INFINITY)
                            };
                            (i, excess)
                        })
                        .filter(|(_, e)| *e > T::zero())
                        .max_by(|a, b| a.1.partial_cmp(&b.1).unwrap_or(core::cmp::Ordering::Equal));
                    match worst {
                        None => break,
                        Some((i, _)) => {
                            let side = u[i] * f.g[(i, i)];
                            let s = if side < T::zero() {
                                -T::one()
                            } else {
                                T::one()
                            };
                            modes.channels[i] = Channel::Held(self.law.gain[i] * s);
                        }
                    }
                }
                for i in 0..M {
                    match (before.channels[i], modes.channels[i]) {
                        (Channel::Held(_), Channel::Sliding) => counts.sliding_entries += 1,
                        (Channel::Sliding, Channel::Held(_)) => counts.sliding_exits += 1,
                        (Channel::Held(a), Channel::Held(b)) if a != b => counts.switchings += 1,
                        _ => {}
                    }
                }
                modes
            }
            Shape::Vector => {
                let f = self.affine(t, y);
                let all = Modes {
                    channels: [Channel::Sliding; M],
                    vector: Vector::Sliding,
                };
                let u = self.solve(&f, &all);
                let inside = u.component_div(&self.law.gain).norm() <= T::one();
                let next = if self.sliding && inside {
                    Vector::Sliding
                } else if modes.vector == Vector::Sliding {
                    Vector::Leaving(u)
                } else {
                    Vector::Law
                };
                match (modes.vector, next) {
                    (Vector::Sliding, Vector::Sliding) => {}
                    (_, Vector::Sliding) => counts.sliding_entries += M as u64,
                    (Vector::Sliding, _) => counts.sliding_exits += M as u64,
                    _ => {}
                }
                modes.vector = next;
                modes
            }
        }
    }
}

/// The right-hand side under the current modes.
struct FilippovRhs<'s, 'a, 'b, T, Pl, C, Wm, Wu, const N: usize, const M: usize, const P: usize>
where
    T: Scalar,
    C: Controller<T, N, M, P>,
{
    sw: &'s Switching<'a, 'b, T, Pl, C, Wm, Wu, N, M, P>,
}

impl<T, Pl, C, Wm, Wu, const N: usize, const M: usize, const P: usize>
    RightHandSide<T, LoopState<T, C::State, N>>
    for FilippovRhs<'_, '_, '_, T, Pl, C, Wm, Wu, N, M, P>
where
    T: Scalar,
    Pl: AffineSystem<T, N, M, P>,
    C: Controller<T, N, M, P>,
    Wm: VectorSignal<T, M>,
    Wu: VectorSignal<T, P>,
{
    #[inline]
    fn eval(&mut self, t: T, y: &LoopState<T, C::State, N>) -> LoopState<T, C::State, N> {
        let sw = self.sw;
        if sw.modes.get().any_sliding(sw.shape) {
            // The sliding field from the affine form the equivalent control was solved on.
            let (u, f) = sw.input(t, y, &sw.modes.get());
            if let Some(f) = f {
                return f.field(&u);
            }
        }
        let e = sw.evaluate(t, y);
        sw.lp.derivative(t, y, &e.exo, &e.out, e.rate)
    }
}

/// The event functions under the current modes (all falling through zero):
/// componentwise, 2i ↦ −sgn(held)·ψᵢ (reaching the surface) for a held channel and
/// (Γᵢ ∓ u_eq,i)/Γᵢ (exit) for a sliding one; for the vector law ‖ψ‖ − reach (reaching),
/// 1 − ‖u_eq ⊘ Γ‖ (exit) and 2·reach − ‖ψ‖ (left the surface).
struct FilippovEvents<'s, 'a, 'b, T, Pl, C, Wm, Wu, const N: usize, const M: usize, const P: usize>
where
    T: Scalar,
    C: Controller<T, N, M, P>,
{
    sw: &'s Switching<'a, 'b, T, Pl, C, Wm, Wu, N, M, P>,
}

impl<T, Pl, C, Wm, Wu, const N: usize, const M: usize, const P: usize>
    EventFunctions<T, LoopState<T, C::State, N>>
    for FilippovEvents<'_, '_, '_, T, Pl, C, Wm, Wu, N, M, P>
where
    T: Scalar,
    Pl: AffineSystem<T, N, M, P>,
    C: Controller<T, N, M, P>,
    Wm: VectorSignal<T, M>,
    Wu: VectorSignal<T, P>,
{
    fn count(&self) -> usize {
        2 * M
    }

    fn direction(&self, _index: usize) -> Direction {
        Direction::Falling
    }

    /// Two samples per step: the switching functions and the equivalent control vary on
    /// the time scale of the step (a pair of crossings inside one step shows as a dip).
    fn samples(&self) -> usize {
        2
    }

    fn eval(&mut self, t: T, y: &LoopState<T, C::State, N>, values: &mut [T]) {
        values.fill(T::one());
        let sw = self.sw;
        let modes = sw.modes.get();
        match sw.shape {
            Shape::Smooth => {}
            Shape::Componentwise => {
                let (u, f) = sw.input(t, y, &modes);
                let psi = match f {
                    Some(f) => f.psi,
                    None => sw.argument(t, y),
                };
                for i in 0..M {
                    match modes.channels[i] {
                        Channel::Held(v) => values[2 * i] = -v.signum() * psi[i],
                        Channel::Sliding => {
                            let g = sw.law.gain[i];
                            values[2 * i] = (g - u[i]) / g;
                            values[2 * i + 1] = (g + u[i]) / g;
                        }
                    }
                }
            }
            Shape::Vector => {
                values[0] = match modes.vector {
                    Vector::Law => sw.argument(t, y).norm() - sw.reach,
                    Vector::Leaving(_) => lit::<T>(2.0) * sw.reach - sw.argument(t, y).norm(),
                    Vector::Sliding => {
                        let (u, _) = sw.input(t, y, &modes);
                        T::one() - u.component_div(&sw.law.gain).norm()
                    }
                };
            }
        }
    }
}

/// The last event times, for the Zeno test.
struct ZenoWatch<T> {
    times: [T; ZENO_COUNT],
    next: usize,
    seen: usize,
    span: T,
}

impl<T: Scalar> ZenoWatch<T> {
    /// Records an event at t; `true` when the last [`ZENO_COUNT`] events fall within the
    /// span.
    fn accumulates(&mut self, t: T) -> bool {
        let oldest = self.times[self.next];
        self.times[self.next] = t;
        self.next = (self.next + 1) % ZENO_COUNT;
        self.seen += 1;
        self.seen > ZENO_COUNT && t - oldest <= self.span
    }

    /// Records an event at t and ends the run (docs/method.md (17.6)) when events
    /// accumulate or the run has had more than [`MAX_EVENTS`]; `what` names the event
    /// function.
    fn check<const N: usize>(
        &mut self,
        t: T,
        t0: T,
        state: &SVector<T, N>,
        what: impl FnOnce() -> String,
    ) -> Result<()> {
        let dense = self.accumulates(t);
        if !dense && self.seen <= MAX_EVENTS {
            return Ok(());
        }
        let (count, window) = if dense {
            (ZENO_COUNT, self.span)
        } else {
            (self.seen, t - t0)
        };
        Err(Error::Zeno {
            t: to_f64(t),
            count,
            span: to_f64(window),
            function: what(),
            state: state_text(state),
        })
    }
}

impl<T, Pl, C, I, Wm, Wu, const N: usize, const M: usize, const P: usize>
    Simulator<T, Pl, C, I, Wm, Wu, N, M, P>
where
    T: Scalar,
    Pl: AffineSystem<T, N, M, P>,
    C: Controller<T, N, M, P>,
    I: Integrator<T>,
    Wm: VectorSignal<T, M>,
    Wu: VectorSignal<T, P>,
{
    /// The first jump of the signals or the controller's schedule after `t`.
    fn next_time_event(&self, t: T) -> Option<T> {
        earliest([
            self.matched.next_jump(t),
            self.unmatched.next_jump(t),
            self.controller.next_jump(t),
        ])
        .filter(|&te| te > t)
    }

    /// A continuous run with events (and sliding, for `filippov`); docs/method.md §17.
    #[allow(clippy::too_many_lines)]
    pub(super) fn run_event_driven(
        &self,
        lp: &ClosedLoop<'_, T, Pl, C, Wm, Wu, N, M, P>,
        state0: C::State,
        treatment: Discontinuities,
        rec: &mut Recorder<'_, T, N, M, P>,
        stats: &mut StepStats,
    ) -> Result<()> {
        let options = &self.options;
        let (t0, end) = (options.start, options.end);
        let law = self.controller.switching_law().copied();
        let shape = match law {
            Some(l) if l.is_discontinuous() => match l.function {
                SwitchingFunction::UnitVector if M > 1 => Shape::Vector,
                _ => Shape::Componentwise,
            },
            _ => Shape::Smooth,
        };
        let mut y = Augmented {
            plant: self.initial_state,
            controller: state0,
        };
        if shape != Shape::Smooth {
            let terms = lp.controller.time_terms(t0);
            let exo = exogenous(lp.matched, lp.unmatched, t0, lp.with_rate);
            let probe = lp.controller.switched(
                lp.context,
                t0,
                &terms,
                &y.plant,
                &y.controller,
                &exo,
                &SVector::zeros(),
            );
            if probe.is_none() {
                return Err(Error::Config(format!(
                    "simulation.discontinuities = \"{}\": controller `{}` has a discontinuous \
                     switching law but does not implement Controller::switched, which the \
                     event-driven integration needs; use discontinuities = \"none\"",
                    treatment.name(),
                    self.controller.name()
                )));
            }
        }
        let law = law.unwrap_or(SwitchingLaw {
            gain: SVector::repeat(T::one()),
            function: SwitchingFunction::Sign,
        });
        let span = end - t0;
        let sw = Switching {
            lp,
            law,
            shape,
            sliding: treatment == Discontinuities::Filippov,
            lambda: lit::<T>(STABILISATION) / span,
            reach: T::zero(),
            modes: Cell::new(Modes {
                channels: [Channel::Held(T::zero()); M],
                vector: Vector::Law,
            }),
            extra: Cell::new(0),
        };
        let mut counts = SlidingMetrics {
            treatment,
            ..SlidingMetrics::default()
        };
        // The start: each channel on the side ψ(t0) is on, or settled where ψᵢ(t0) = 0.
        let mut sw = sw;
        if shape != Shape::Smooth {
            let psi = sw.argument(t0, &y);
            sw.reach = lit::<T>(REACH) * T::one().max(psi.norm());
            let mut modes = sw.modes.get();
            let mut candidates = [false; M];
            for i in 0..M {
                if psi[i] == T::zero() {
                    candidates[i] = true;
                    // Counted as an entry only if it then slides.
                    modes.channels[i] = Channel::Held(sw.law.gain[i]);
                } else {
                    modes.channels[i] = Channel::Held(-sw.law.gain[i] * psi[i].signum());
                }
            }
            // Only entries count at the start: a channel on ψᵢ = 0 that does not slide was
            // never on a side, so taking one is no crossing.
            let mut start = SlidingMetrics::default();
            let settled = match shape {
                Shape::Vector if psi.norm() <= sw.reach => {
                    sw.settle(t0, &y, modes, candidates, &mut start)
                }
                Shape::Componentwise if candidates.contains(&true) => {
                    sw.settle(t0, &y, modes, candidates, &mut start)
                }
                _ => modes,
            };
            counts.sliding_entries = start.sliding_entries;
            sw.modes.set(settled);
        }
        let sw = sw;
        let mut rhs = FilippovRhs { sw: &sw };
        let mut events = FilippovEvents { sw: &sw };
        let integrator = &self.integrator;
        let mut workspace = integrator.event_workspace::<LoopState<T, C::State, N>, _>(&events)?;
        let actuator = &options.actuator;
        let bound = options.state_bound;
        let names = |i: usize| self.plant.state_name(i);
        let record_equivalent = treatment == Discontinuities::Filippov && shape != Shape::Smooth;
        // The closed loop at (t, y): its evaluation and the checked observation.
        let look = |t: T, y: &LoopState<T, C::State, N>| {
            let (e, equivalent) = sw.observed(t, y, record_equivalent);
            let mut o = e.observed(actuator, bound, &names)?;
            o.equivalent = equivalent;
            Ok::<_, Error>((e, o))
        };
        let mut zeno = ZenoWatch {
            times: [t0; ZENO_COUNT],
            next: 0,
            seen: 0,
            span: lit::<T>(ZENO_SPAN) * span,
        };
        // Time with every channel sliding.
        let mut slide_since: Option<T> = None;
        let mut slide_time = T::zero();
        let mut t = t0;
        let mut mark_sliding = |t: T, modes: &Modes<T, M>, counts: &mut SlidingMetrics| {
            let all = modes.all_sliding(shape);
            match (all, slide_since) {
                (true, None) => {
                    slide_since = Some(t);
                    counts.reaching_time.get_or_insert(to_f64(t));
                }
                (false, Some(from)) => {
                    slide_time += t - from;
                    slide_since = None;
                }
                _ => {}
            }
        };
        mark_sliding(t, &sw.modes.get(), &mut counts);
        let (e, first) = look(t, &y)?;
        rec.step(&first);
        rec.output_due(&first);
        let mut derivative = lp.derivative(t, &y, &e.exo, &e.out, e.rate);
        let dense = integrator.has_dense_output();
        let mut next_jump = self.next_time_event(t);
        while t < end {
            let time_event = next_jump.filter(|&te| te <= end && te < end);
            let stop = time_event.map_or(end, just_below);
            let target = if dense {
                stop
            } else {
                rec.next_output_time().min(stop)
            };
            if target > t {
                integrator
                    .step_from(
                        &mut workspace,
                        &mut rhs,
                        Some(&derivative),
                        &mut t,
                        &mut y,
                        target,
                        stats,
                    )
                    .map_err(|e| stopped(e, t, &y.plant))?;
                if shape != Shape::Smooth {
                    if let Some(event) =
                        integrator.locate_event(&mut workspace, &mut rhs, &mut events, stats)?
                    {
                        if dense {
                            rec.interpolated_outputs(integrator, &workspace, event.t, |tk, yk| {
                                look(tk, yk).map(|(_, o)| o)
                            })?;
                        }
                        (t, y) = (event.t, event.y);
                        let modes = sw.modes.get();
                        let i = event.index / 2;
                        let next = match shape {
                            Shape::Componentwise => match modes.channels[i] {
                                Channel::Held(v) if !sw.sliding => {
                                    let mut m = modes;
                                    m.channels[i] = Channel::Held(-v);
                                    counts.switchings += 1;
                                    m
                                }
                                Channel::Held(_) => {
                                    let mut c = [false; M];
                                    c[i] = true;
                                    sw.settle(t, &y, modes, c, &mut counts)
                                }
                                Channel::Sliding => {
                                    let (u, _) = sw.input(t, &y, &modes);
                                    let mut m = modes;
                                    m.channels[i] = Channel::Held(sw.law.gain[i] * u[i].signum());
                                    counts.sliding_exits += 1;
                                    sw.settle(t, &y, m, [false; M], &mut counts)
                                }
                            },
                            _ => match modes.vector {
                                Vector::Leaving(_) => Modes {
                                    vector: Vector::Law,
                                    ..modes
                                },
                                _ => sw.settle(t, &y, modes, [true; M], &mut counts),
                            },
                        };
                        sw.modes.set(next);
                        mark_sliding(t, &next, &mut counts);
                        integrator.restart(&mut workspace);
                        zeno.check(t, t0, &y.plant, || {
                            format!("switching function ψ_{}", i + 1)
                        })?;
                        let (e, now) = look(t, &y)?;
                        derivative = lp.derivative(t, &y, &e.exo, &e.out, e.rate);
                        rec.step(&now);
                        rec.output_due(&now);
                        continue;
                    }
                }
            } else {
                // A time event within two ulps: no step to take.
                t = target;
            }
            let (e, now) = look(t, &y)?;
            derivative = lp.derivative(t, &y, &e.exo, &e.out, e.rate);
            rec.step(&now);
            if dense {
                rec.interpolated_outputs(integrator, &workspace, t, |tk, yk| {
                    look(tk, yk).map(|(_, o)| o)
                })?;
            }
            rec.output_due(&now);
            if let Some(te) = time_event.filter(|_| t == target && target == stop) {
                // Stand at the jump, on its right side, with a fresh first stage.
                t = te;
                counts.time_events += 1;
                zeno.check(t, t0, &y.plant, || {
                    "the jumps of the signals or the controller's schedule (time events)".into()
                })?;
                integrator.restart(&mut workspace);
                next_jump = self.next_time_event(t);
                // A jump of the field can end sliding on a channel.
                let modes = sw.modes.get();
                if modes.any_sliding(shape) {
                    let c = match shape {
                        Shape::Componentwise => modes.channels.map(|c| c == Channel::Sliding),
                        _ => [true; M],
                    };
                    let next = sw.settle(t, &y, modes, c, &mut counts);
                    sw.modes.set(next);
                    mark_sliding(t, &next, &mut counts);
                }
                let (e, now) = look(t, &y)?;
                derivative = lp.derivative(t, &y, &e.exo, &e.out, e.rate);
                rec.step(&now);
                rec.output_due(&now);
            }
        }
        mark_sliding(
            end,
            &Modes {
                channels: [Channel::Held(T::zero()); M],
                vector: Vector::Law,
            },
            &mut counts,
        );
        counts.sliding_fraction = to_f64(slide_time) / to_f64(span);
        counts.extra_evaluations = sw.extra.get();
        rec.metrics.set_sliding(counts);
        Ok(())
    }
}

//! Event location on a step's continuous extension, and known discontinuity times.
//!
//! Every integrator of the crate implements [`Integrator::event_workspace`] and
//! [`Integrator::locate_event`] with the scan below, on its own continuous extension of
//! the last accepted step (docs/method.md §16.5):
//!
//! | integrator | continuous extension | order | extra rhs evaluations |
//! |---|---|---|---|
//! | [`crate::Dopri5`] | Hairer's `CONTD5` | 4 | none |
//! | [`crate::Dp5Fixed`] | Hairer's `CONTD5` | 4 | one per step (f at the step end, reused as the next first stage) |
//! | [`crate::Rk4`] | the free cubic extension of RK4 (Hairer–Nørsett–Wanner §II.6) | 3 | none |
//! | [`crate::Euler`] | the straight line of the step | 1 | none |
//!
//! ## The scan
//! Each step is sampled at [`EventFunctions::samples`] equal sub-intervals (4 unless the
//! event functions say otherwise): the continuous extension and all event functions are
//! evaluated at the interior points; the values at the step start are those the previous
//! step ended with. For each function the first admitted crossing is sought in time
//! order: a sign change between two samples, or a *dip* — three samples of one sign whose
//! middle one is the smallest in magnitude, where a golden-section minimisation of |g|
//! over the two sub-intervals finds a point of the other sign (two crossings in one
//! sub-interval, invisible to the samples themselves). The bracket of the earliest
//! crossing is then narrowed by the Illinois variant of regula falsi, with a bisection
//! whenever three iterations did not halve it, until it is at most
//! `2ε·max(|t|, |h|)` wide (ε the scalar's machine epsilon: a few units in the last
//! place). The located time is that of the interpolant's zero; its distance from the true
//! event is the error of the continuous extension, of the order of the tolerance
//! (Dopri5) or of the local error (fixed-step methods).
//!
//! Not found: crossings that come in pairs closer to each other than the samples resolve
//! *and* without a sampled minimum of |g| between them (e.g. a pair within the first or
//! last sub-interval of a step whose |g| is smallest at the step end); more samples find
//! them.
//!
//! ## Events at work
//! ```
//! use ismh::sim::integrator::{Direction, Integrator};
//! use ismh::StepStats;
//! use ismh_integrators::{Dopri5, EventSet};
//! use nalgebra::Vector2;
//!
//! // A ball dropped from 1 m (g = 9.81): it hits the floor at t = √(2/9.81).
//! let dopri5 = Dopri5::new(1e-10, 1e-12)?;
//! let mut rhs = |_t: f64, y: &Vector2<f64>| Vector2::new(y[1], -9.81);
//! let mut floor = EventSet::new([Direction::Falling], |_t: f64, y: &Vector2<f64>| [y[0]]);
//! let mut ws = dopri5.event_workspace::<Vector2<f64>, _>(&floor)?;
//! let (mut t, mut y) = (0.0, Vector2::new(1.0, 0.0));
//! let mut stats = StepStats::default();
//! let hit = loop {
//!     dopri5.step(&mut ws, &mut rhs, &mut t, &mut y, 10.0, &mut stats)?;
//!     if let Some(event) = dopri5.locate_event(&mut ws, &mut rhs, &mut floor, &mut stats)? {
//!         break event;
//!     }
//! };
//! assert!((hit.t - (2.0 / 9.81_f64).sqrt()).abs() < 1e-15);
//! // Bounce: stop there, change the state and restart.
//! (t, y) = (hit.t, Vector2::new(0.0, -0.9 * hit.y[1]));
//! dopri5.restart(&mut ws);
//! # let _ = (t, y);
//! # Ok::<(), ismh::Error>(())
//! ```
//! [`EventDriver`] wraps this loop, with time events.

use ismh::sim::integrator::{just_below, Direction, Event, EventFunctions};
use ismh::{lit, to_f64, Error, Integrator, OdeState, Result, RightHandSide, Scalar, StepStats};

/// The probe after the start of a fresh window, in bracket tolerances `2ε·max(|t|, |h|)`.
const PROBE: f64 = 8.0;
/// Most iterations of the root finder (it needs about 3·53 in the worst case).
const MAX_BRACKET_ITERATIONS: usize = 200;
/// Most iterations of the dip minimisation.
const MAX_DIP_ITERATIONS: usize = 60;
/// The dip minimisation stops when its bracket is this fraction of where it started.
const DIP_RESOLUTION: f64 = 1e-9;
/// 1 − 1/φ, the golden-section fraction.
const GOLDEN: f64 = 0.381_966_011_250_105_1;

/// Scratch memory of the event scan, kept in an integrator's workspace.
#[derive(Clone, Debug)]
pub(crate) struct EventScratch<T> {
    ready: bool,
    times: Vec<T>,
    values: Vec<T>,
    from: Vec<T>,
    probe: Vec<T>,
    step: Option<u64>,
    scan_from: T,
    valid: bool,
    closed: bool,
}

impl<T: Scalar> EventScratch<T> {
    /// No event location (a workspace made by [`Integrator::workspace`]).
    pub(crate) fn none() -> Self {
        EventScratch {
            ready: false,
            times: Vec::new(),
            values: Vec::new(),
            from: Vec::new(),
            probe: Vec::new(),
            step: None,
            scan_from: T::zero(),
            valid: false,
            closed: false,
        }
    }

    /// Scratch for `count` functions sampled at `samples` sub-intervals.
    pub(crate) fn sized(count: usize, samples: usize) -> Self {
        let mut scratch = EventScratch::none();
        scratch.ready = true;
        scratch.fit(count, samples.max(1));
        scratch
    }

    /// Whether the workspace was made for event location.
    pub(crate) fn is_ready(&self) -> bool {
        self.ready
    }

    /// After a restart: the step end values no longer describe the state, and the rest of
    /// the current step is not scanned.
    pub(crate) fn restart(&mut self) {
        self.valid = false;
        self.closed = true;
    }

    /// Sizes the buffers for `samples + 1` points and a probe (allocates only when the
    /// functions or samples grow).
    fn fit(&mut self, count: usize, samples: usize) {
        let points = samples + 2;
        if self.from.len() != count || self.times.capacity() < points {
            self.times.reserve(points);
            self.values.resize(count * points, T::zero());
            self.from.resize(count, T::zero());
            self.probe.resize(count, T::zero());
            self.valid = false;
        } else if self.values.len() != count * points {
            self.values.resize(count * points, T::zero());
        }
    }
}

/// The error of a workspace without event scratch.
pub(crate) fn not_an_event_workspace(name: &str) -> Error {
    Error::Config(format!(
        "the {name} workspace was not made for events: create it with \
         Integrator::event_workspace(&events)"
    ))
}

/// Evaluates the event functions on the continuous extension, one probe at a time.
struct Probe<'a, T, G, D> {
    dense: &'a D,
    events: &'a mut G,
    buf: &'a mut [T],
}

impl<T: Scalar, G, D> Probe<'_, T, G, D> {
    /// All functions at `t` into `out`, checked finite.
    fn all<S>(&mut self, t: T, out: &mut [T]) -> Result<S>
    where
        S: OdeState<T>,
        G: EventFunctions<T, S>,
        D: Fn(T) -> S,
    {
        let y = (self.dense)(t);
        self.events.eval(t, &y, out);
        match out.iter().position(|v| !v.is_finite()) {
            None => Ok(y),
            Some(i) => Err(non_finite(i, t)),
        }
    }

    /// Function `i` at `t`.
    fn one<S>(&mut self, t: T, i: usize) -> Result<T>
    where
        S: OdeState<T>,
        G: EventFunctions<T, S>,
        D: Fn(T) -> S,
    {
        let y = (self.dense)(t);
        self.events.eval(t, &y, self.buf);
        let v = self.buf[i];
        if v.is_finite() {
            Ok(v)
        } else {
            Err(non_finite(i, t))
        }
    }
}

fn non_finite<T: Scalar>(i: usize, t: T) -> Error {
    Error::NonFinite {
        what: format!("event function {i}"),
        t: to_f64(t),
        detail: ", evaluated on the continuous extension of a step".into(),
    }
}

/// A crossing bracket of one function.
#[derive(Clone, Copy)]
struct Crossing<T> {
    index: usize,
    lo: T,
    hi: T,
    rising: bool,
}

/// Scans the step `[t_old, t_new]` (size `h`, identified by `step`) with continuous
/// extension `dense` for the earliest admitted crossing after the last one reported in
/// this step; see the module documentation.
#[allow(clippy::too_many_arguments)]
pub(crate) fn locate<T, S, G, D>(
    scratch: &mut EventScratch<T>,
    dense: D,
    t_old: T,
    t_new: T,
    h: T,
    step: u64,
    events: &mut G,
) -> Result<Option<Event<T, S>>>
where
    T: Scalar,
    S: OdeState<T>,
    G: EventFunctions<T, S>,
    D: Fn(T) -> S,
{
    let n = events.count();
    let m = events.samples().max(1);
    scratch.fit(n, m);
    // A window that does not continue a fully scanned step starts with a probe just
    // after its start (see below).
    let mut fresh = true;
    if scratch.step != Some(step) {
        let carried = scratch.valid && scratch.scan_from == t_old;
        fresh = !carried;
        scratch.step = Some(step);
        scratch.closed = false;
        scratch.scan_from = t_old;
        if !carried && n > 0 {
            let EventScratch { from, probe, .. } = scratch;
            let mut p = Probe {
                dense: &dense,
                events,
                buf: probe,
            };
            p.all(t_old, from)?;
        }
        scratch.valid = true;
    }
    let start = scratch.scan_from;
    if n == 0 || scratch.closed || !crate::greater(t_new, start) {
        return Ok(None);
    }
    let EventScratch {
        times,
        values,
        from,
        probe,
        scan_from,
        ..
    } = scratch;
    let mut p = Probe {
        dense: &dense,
        events,
        buf: probe,
    };

    // The samples: the window start, the step's grid points after it, the step end. A
    // fresh window (after a restart, or after an event in this step) also samples
    // `PROBE` bracket tolerances after its start: a function that is 0 there takes its
    // sign from the probe, and one that starts a hair on the other side (a state moved
    // at an event) shows its crossing between the start and the probe, so that a pair
    // of crossings in the first sample interval is not missed.
    times.clear();
    times.push(start);
    let probe_at = start + lit::<T>(2.0 * PROBE) * T::default_epsilon() * start.abs().max(h.abs());
    for j in 1..m {
        let t_j = t_old + h * lit::<T>(j as f64 / m as f64);
        if t_j > start && t_j < t_new {
            times.push(t_j);
        }
    }
    times.push(t_new);
    if fresh && probe_at > start && probe_at < times[1] {
        times.insert(1, probe_at);
    }
    values[..n].copy_from_slice(from);
    for (k, &t_k) in times.iter().enumerate().skip(1) {
        p.all::<S>(t_k, &mut values[k * n..(k + 1) * n])?;
    }

    let mut best: Option<Crossing<T>> = None;
    for i in 0..n {
        let bound = best.map(|b| b.hi);
        let dir = p.events.direction(i);
        if let Some(c) = first_crossing(&mut p, times, values, n, i, dir, h, bound)? {
            if best.is_none_or(|b| c.hi < b.hi) {
                best = Some(c);
            }
        }
    }
    let end = times.len() - 1;
    match best {
        None => {
            from.copy_from_slice(&values[end * n..(end + 1) * n]);
            *scan_from = t_new;
            Ok(None)
        }
        Some(c) => {
            let y = p.all(c.hi, from)?;
            *scan_from = c.hi;
            Ok(Some(Event {
                index: c.index,
                t: c.hi,
                t_before: c.lo,
                y,
                rising: c.rising,
            }))
        }
    }
}

/// The first crossing of function `i` in direction `dir` among the samples, located to
/// its bracket; only crossings starting before `bound` are of interest.
#[allow(clippy::too_many_arguments)]
fn first_crossing<T, S, G, D>(
    p: &mut Probe<'_, T, G, D>,
    times: &[T],
    values: &[T],
    n: usize,
    i: usize,
    dir: Direction,
    h: T,
    bound: Option<T>,
) -> Result<Option<Crossing<T>>>
where
    T: Scalar,
    S: OdeState<T>,
    G: EventFunctions<T, S>,
    D: Fn(T) -> S,
{
    let g = |k: usize| values[k * n + i];
    let last = times.len() - 1;
    // A function that is zero where the scan starts takes its sign from later samples.
    let mut k = match (0..=last).find(|&k| g(k) != T::zero()) {
        Some(k) => k,
        None => return Ok(None),
    };
    let found = |lo, hi, rising| {
        Some(Crossing {
            index: i,
            lo,
            hi,
            rising,
        })
    };
    while k < last {
        if bound.is_some_and(|b| times[k] >= b) {
            return Ok(None);
        }
        let (ga, gb) = (g(k), g(k + 1));
        if gb == T::zero() || (ga > T::zero()) != (gb > T::zero()) {
            let rising = ga < T::zero();
            if dir.admits(rising) {
                let (lo, hi) = bracket(p, i, times[k], ga, times[k + 1], gb, h)?;
                return Ok(found(lo, hi, rising));
            }
            // Skip a crossing in the other direction (and zeros after it).
            k += 1;
            while k < last && g(k) == T::zero() {
                k += 1;
            }
            continue;
        }
        if k + 2 <= last {
            let gc = g(k + 2);
            let same_sign = (gc > T::zero()) == (ga > T::zero()) && gc != T::zero();
            if same_sign && gb.abs() < ga.abs() && gb.abs() < gc.abs() {
                let s = if ga > T::zero() { T::one() } else { -T::one() };
                let (a, m, b) = (times[k], times[k + 1], times[k + 2]);
                if let Some((t_m, g_m)) = dip(p, i, s, a, m, gb, b, h)? {
                    let rising = ga < T::zero();
                    if dir.admits(rising) {
                        let (lo, hi) = bracket(p, i, a, ga, t_m, g_m, h)?;
                        return Ok(found(lo, hi, rising));
                    }
                    if g_m != T::zero() && dir.admits(!rising) {
                        let (lo, hi) = bracket(p, i, t_m, g_m, b, gc, h)?;
                        return Ok(found(lo, hi, !rising));
                    }
                    k += 2;
                    continue;
                }
            }
        }
        k += 1;
    }
    Ok(None)
}

/// Narrows the bracket `[lo, hi]` of function `i` (`g_lo ≠ 0`; `g_hi` of the other sign
/// or zero) by Illinois regula falsi with bisection safeguard, to width
/// `2ε·max(|lo|, |hi|, |h|)` or until no floating-point number lies between.
#[allow(clippy::too_many_arguments)]
fn bracket<T, S, G, D>(
    p: &mut Probe<'_, T, G, D>,
    i: usize,
    mut lo: T,
    mut g_lo: T,
    mut hi: T,
    mut g_hi: T,
    h: T,
) -> Result<(T, T)>
where
    T: Scalar,
    S: OdeState<T>,
    G: EventFunctions<T, S>,
    D: Fn(T) -> S,
{
    let positive = g_lo > T::zero();
    let half = lit::<T>(0.5);
    let two_eps = lit::<T>(2.0) * T::default_epsilon();
    let mut side = 0_i8;
    let mut width_then = hi - lo;
    for iteration in 1..=MAX_BRACKET_ITERATIONS {
        let tol = two_eps * lo.abs().max(hi.abs()).max(h.abs());
        if hi - lo <= tol {
            break;
        }
        let mid = lo + (hi - lo) * half;
        let mut t = if g_hi == T::zero() {
            mid
        } else {
            hi - g_hi * (hi - lo) / (g_hi - g_lo)
        };
        if iteration % 3 == 0 {
            if hi - lo > half * width_then {
                t = mid;
            }
            width_then = hi - lo;
        }
        let margin = tol * half;
        if !(t > lo + margin && t < hi - margin) {
            t = mid;
        }
        if !(t > lo && t < hi) {
            break;
        }
        let g = p.one::<S>(t, i)?;
        if g != T::zero() && (g > T::zero()) == positive {
            lo = t;
            g_lo = g;
            if side == -1 {
                g_hi *= half;
            }
            side = -1;
        } else {
            hi = t;
            g_hi = g;
            if side == 1 {
                g_lo *= half;
            }
            side = 1;
        }
    }
    Ok((lo, hi))
}

/// Golden-section minimisation of `s·gᵢ` over `[a, b]` from the interior sample `m`
/// (where `s·gᵢ(m) = s·g_m` is below both ends); stops at the first point where `s·gᵢ ≤ 0`
/// and returns it with `gᵢ` there, or `None` when the minimum stays positive.
#[allow(clippy::too_many_arguments)]
fn dip<T, S, G, D>(
    p: &mut Probe<'_, T, G, D>,
    i: usize,
    s: T,
    mut a: T,
    m: T,
    g_m: T,
    mut b: T,
    h: T,
) -> Result<Option<(T, T)>>
where
    T: Scalar,
    S: OdeState<T>,
    G: EventFunctions<T, S>,
    D: Fn(T) -> S,
{
    let resolution = (lit::<T>(DIP_RESOLUTION) * (b - a))
        .max(lit::<T>(2.0) * T::default_epsilon() * a.abs().max(b.abs()).max(h.abs()));
    let golden = lit::<T>(GOLDEN);
    let (mut x, mut fx) = (m, s * g_m);
    for _ in 0..MAX_DIP_ITERATIONS {
        if b - a <= resolution {
            break;
        }
        let u = if x - a > b - x {
            x - golden * (x - a)
        } else {
            x + golden * (b - x)
        };
        let g_u = p.one::<S>(u, i)?;
        let fu = s * g_u;
        if fu <= T::zero() {
            return Ok(Some((u, g_u)));
        }
        if fu < fx {
            if u < x {
                b = x;
            } else {
                a = x;
            }
            (x, fx) = (u, fu);
        } else if u < x {
            a = u;
        } else {
            b = u;
        }
    }
    Ok(None)
}

/// Several event functions computed together by one closure returning `[T; N]`, with
/// their directions: the ready-made [`EventFunctions`].
///
/// ```
/// use ismh::sim::integrator::{Direction, EventFunctions};
/// use ismh_integrators::EventSet;
/// use nalgebra::Vector2;
///
/// // x₁ = 0 falling, and x₂ = 1 either way.
/// let mut events = EventSet::new(
///     [Direction::Falling, Direction::Either],
///     |_t: f64, y: &Vector2<f64>| [y[0], y[1] - 1.0],
/// );
/// let mut g = [0.0; 2];
/// events.eval(0.0, &Vector2::new(0.5, 3.0), &mut g);
/// assert_eq!(g, [0.5, 2.0]);
/// assert_eq!(EventFunctions::<f64, Vector2<f64>>::count(&events), 2);
/// ```
#[derive(Clone, Debug)]
pub struct EventSet<F, const N: usize> {
    directions: [Direction; N],
    samples: usize,
    g: F,
}

impl<F, const N: usize> EventSet<F, N> {
    /// The functions `g` with their directions, sampled at 4 sub-intervals per step.
    pub fn new(directions: [Direction; N], g: F) -> Self {
        EventSet {
            directions,
            samples: 4,
            g,
        }
    }

    /// Samples each step at `samples` sub-intervals instead (at least 1).
    pub fn with_samples(mut self, samples: usize) -> Self {
        self.samples = samples.max(1);
        self
    }

    /// The directions.
    pub fn directions(&self) -> &[Direction; N] {
        &self.directions
    }

    /// Changes the direction of function `index` (no-op beyond `N`); call
    /// [`Integrator::restart`] afterwards if it changes during a run.
    pub fn set_direction(&mut self, index: usize, direction: Direction) {
        if let Some(d) = self.directions.get_mut(index) {
            *d = direction;
        }
    }
}

impl<T, S, F, const N: usize> EventFunctions<T, S> for EventSet<F, N>
where
    T: Copy,
    F: FnMut(T, &S) -> [T; N],
{
    fn count(&self) -> usize {
        N
    }

    fn direction(&self, index: usize) -> Direction {
        self.directions
            .get(index)
            .copied()
            .unwrap_or(Direction::Either)
    }

    fn samples(&self) -> usize {
        self.samples
    }

    fn eval(&mut self, t: T, y: &S, values: &mut [T]) {
        let g = (self.g)(t, y);
        for (v, gi) in values.iter_mut().zip(g) {
            *v = gi;
        }
    }
}

/// No event functions: [`EventDriver`] with time events only.
#[derive(Clone, Copy, Debug, Default)]
pub struct NoEvents;

impl<T, S> EventFunctions<T, S> for NoEvents {
    fn count(&self) -> usize {
        0
    }

    fn eval(&mut self, _t: T, _y: &S, _values: &mut [T]) {}
}

/// Known discontinuity times of the right-hand side (square-wave edges, step times, a
/// switch-on time), in increasing order: the integration steps exactly to each and
/// restarts after it with a fresh first stage, instead of rejecting its way down to it.
#[derive(Clone, Debug, PartialEq)]
pub struct TimeEvents<T> {
    times: Vec<T>,
    next: usize,
}

impl<T: Scalar> TimeEvents<T> {
    /// The times, which must be finite and strictly increasing.
    ///
    /// # Errors
    /// [`Error::InvalidParameter`] naming `time_events[i]` for a non-finite time or one
    /// not after its predecessor.
    pub fn new(times: impl IntoIterator<Item = T>) -> Result<Self> {
        let times: Vec<T> = times.into_iter().collect();
        for (i, &t) in times.iter().enumerate() {
            let after = i == 0 || t > times[i - 1];
            if !t.is_finite() || !after {
                return Err(Error::invalid(
                    format!("time_events[{i}]"),
                    to_f64(t),
                    "finite and after the previous time event",
                ));
            }
        }
        Ok(TimeEvents { times, next: 0 })
    }

    /// No time events.
    pub fn none() -> Self {
        TimeEvents {
            times: Vec::new(),
            next: 0,
        }
    }

    /// All times.
    pub fn times(&self) -> &[T] {
        &self.times
    }

    /// The first time event after `t`, with its index (and skips those not after `t`).
    pub fn next_after(&mut self, t: T) -> Option<(usize, T)> {
        while self.next < self.times.len() && self.times[self.next] <= t {
            self.next += 1;
        }
        self.times.get(self.next).map(|&te| (self.next, te))
    }
}

/// Where [`EventDriver::advance`] stopped.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Stop<T, S> {
    /// The requested end time was reached.
    End,
    /// Time event `index` was reached exactly, at `t`; the integrator restarts there.
    TimeEvent {
        /// Its index in the [`TimeEvents`].
        index: usize,
        /// Its time.
        t: T,
    },
    /// An event function changed sign; the driver stands at the event.
    Event(Event<T, S>),
}

/// The step in which the last event was found, while the driver stands at that event.
#[derive(Clone, Copy, Debug)]
struct Pending<T, S> {
    t: T,
    y: S,
    target: T,
    time_event: Option<(usize, T)>,
}

/// Integration from event to event: steps towards an end time, stops exactly at time
/// events and at located state events, and restarts cleanly after the caller has changed
/// the state or the vector field (docs/method.md §16.5).
///
/// Inside a step the right-hand side must be smooth: a discontinuous law is integrated
/// with its mode held (e.g. the sign of a switching function, captured in a `Cell`), the
/// switching function is watched as an event function, and the mode changes at the
/// event.
///
/// Time events: the step before a time event `t_e` ends just below it (at most two units
/// in the last place), so that its last stages see the right-hand side before the jump,
/// and the driver then stands at `t_e` exactly with the state reached (a shift of the
/// state by at most 2 ulp(t_e)·|f|) and restarts with a fresh first stage, evaluated
/// after the jump. So a right-hand side that is right-continuous in t at its time events
/// (`t >= t_s`, `t mod T < T/2`) is evaluated on the right side of each jump at every
/// stage; one that switches a held mode at [`Stop::TimeEvent`] works as well.
///
/// After [`Stop::Event`] the driver stands at the event (`t()`, `y()`). Calling
/// [`EventDriver::reset`] (new state) or [`EventDriver::restart`] (same state, new
/// vector field or event functions) continues from there with a fresh first stage;
/// calling [`EventDriver::advance`] directly goes on as if nothing happened — later
/// events in the same step are still reported, and the step is not repeated.
///
/// ```
/// use ismh::sim::integrator::Direction;
/// use ismh_integrators::{Dopri5, EventDriver, EventSet, Stop, TimeEvents};
/// use nalgebra::Vector1;
///
/// // The relay ẋ = −sign(x) from x = 1 reaches x = 0 at t = 1 and then slides there.
/// // Inside a step the right-hand side is smooth: it uses the held sign `mode`, which
/// // changes at the event (to the sliding motion ẋ = 0).
/// let mode = std::cell::Cell::new(1.0);
/// let mut rhs = |_t: f64, _x: &Vector1<f64>| Vector1::new(-mode.get());
/// let mut surface = EventSet::new([Direction::Falling], |_t: f64, x: &Vector1<f64>| [x[0]]);
/// let dopri5 = Dopri5::new(1e-8, 1e-10)?;
/// let mut driver = EventDriver::new(&dopri5, 0.0, Vector1::new(1.0), &surface)?;
/// let stop = driver.advance(&mut rhs, &mut surface, 5.0)?;
/// let Stop::Event(event) = stop else { panic!("{stop:?}") };
/// assert!((event.t - 1.0).abs() < 1e-14);
/// mode.set(0.0);
/// driver.reset(Vector1::new(0.0));
/// assert_eq!(driver.advance(&mut rhs, &mut surface, 5.0)?, Stop::End);
/// assert_eq!((driver.t(), driver.y()[0]), (5.0, 0.0));
/// # Ok::<(), ismh::Error>(())
/// ```
#[derive(Debug)]
pub struct EventDriver<'i, T: Scalar, S: OdeState<T>, I: Integrator<T>> {
    integrator: &'i I,
    workspace: I::Workspace<S>,
    t: T,
    y: S,
    pending: Option<Pending<T, S>>,
    time_events: TimeEvents<T>,
    stats: StepStats,
}

impl<'i, T: Scalar, S: OdeState<T>, I: Integrator<T>> EventDriver<'i, T, S, I> {
    /// A driver at `(t0, y0)` for the given event functions (they size the scratch).
    ///
    /// # Errors
    /// As [`Integrator::event_workspace`], and [`Error::InvalidParameter`] naming `t0`
    /// when it is not finite.
    pub fn new<G: EventFunctions<T, S>>(
        integrator: &'i I,
        t0: T,
        y0: S,
        events: &G,
    ) -> Result<Self> {
        ismh::error::require_finite("t0", to_f64(t0))?;
        Ok(EventDriver {
            integrator,
            workspace: integrator.event_workspace::<S, G>(events)?,
            t: t0,
            y: y0,
            pending: None,
            time_events: TimeEvents::none(),
            stats: StepStats::default(),
        })
    }

    /// Lands exactly on these discontinuity times (and restarts after each).
    pub fn with_time_events(mut self, time_events: TimeEvents<T>) -> Self {
        self.time_events = time_events;
        self
    }

    /// The current time.
    pub fn t(&self) -> T {
        self.t
    }

    /// The current state.
    pub fn y(&self) -> &S {
        &self.y
    }

    /// Counts so far.
    pub fn stats(&self) -> StepStats {
        self.stats
    }

    /// The integrator's workspace (step size, counters, dense output of the last step).
    pub fn workspace(&self) -> &I::Workspace<S> {
        &self.workspace
    }

    /// Continues from the current time with state `y` (e.g. after an impact), with a
    /// fresh first stage.
    pub fn reset(&mut self, y: S) {
        self.y = y;
        self.restart();
    }

    /// Continues from the current time and state with a fresh first stage, after the
    /// vector field or the event functions changed.
    pub fn restart(&mut self) {
        self.pending = None;
        self.integrator.restart(&mut self.workspace);
    }

    /// Integrates towards `t_end` until the first of: `t_end`, a time event (one at
    /// `t_end` is reported as [`Stop::TimeEvent`]), an event. Never beyond `t_end`.
    ///
    /// # Errors
    /// What the integrator reports, and [`Error::Config`] when `t_end` is not after the
    /// current time.
    pub fn advance<F, G>(&mut self, rhs: &mut F, events: &mut G, t_end: T) -> Result<Stop<T, S>>
    where
        F: RightHandSide<T, S>,
        G: EventFunctions<T, S>,
    {
        if self.pending.is_some_and(|p| p.t > t_end) {
            // The step of the last event goes beyond the new end: integrate afresh from
            // the event instead.
            self.restart();
        }
        if let Some(p) = self.pending.take() {
            // Still inside the step of the last event: later events of the same step.
            if let Some(stop) = self.locate(rhs, events, p)? {
                return Ok(stop);
            }
            (self.t, self.y) = (p.t, p.y);
            if let Some(stop) = self.landed(t_end, p.target, p.time_event) {
                return Ok(stop);
            }
        }
        if !crate::greater(t_end, self.t) {
            return Err(Error::Config(format!(
                "events: advance towards t_end = {t_end}, which is not after t = {}",
                self.t
            )));
        }
        loop {
            let time_event = self
                .time_events
                .next_after(self.t)
                .filter(|&(_, te)| te <= t_end);
            let target = match time_event {
                Some((_, te)) => just_below(te),
                None => t_end,
            };
            if target > self.t {
                let (integrator, ws, stats) =
                    (self.integrator, &mut self.workspace, &mut self.stats);
                integrator.step(ws, rhs, &mut self.t, &mut self.y, target, stats)?;
                let p = Pending {
                    t: self.t,
                    y: self.y,
                    target,
                    time_event,
                };
                if let Some(stop) = self.locate(rhs, events, p)? {
                    return Ok(stop);
                }
            } else {
                // A time event within two ulps: no step to take.
                self.t = target;
            }
            if let Some(stop) = self.landed(t_end, target, time_event) {
                return Ok(stop);
            }
        }
    }

    /// The next event in the step `p` ends, standing at it.
    fn locate<F, G>(
        &mut self,
        rhs: &mut F,
        events: &mut G,
        p: Pending<T, S>,
    ) -> Result<Option<Stop<T, S>>>
    where
        F: RightHandSide<T, S>,
        G: EventFunctions<T, S>,
    {
        let (integrator, ws, stats) = (self.integrator, &mut self.workspace, &mut self.stats);
        Ok(integrator
            .locate_event(ws, rhs, events, stats)?
            .map(|event| {
                self.pending = Some(p);
                (self.t, self.y) = (event.t, event.y);
                Stop::Event(event)
            }))
    }

    /// The stop after a step that reached `target` (on the way to `time_event`), if any.
    fn landed(
        &mut self,
        t_end: T,
        target: T,
        time_event: Option<(usize, T)>,
    ) -> Option<Stop<T, S>> {
        match time_event {
            Some((index, te)) if self.t == target => {
                self.t = te;
                self.time_events.next = index + 1;
                self.integrator.restart(&mut self.workspace);
                Some(Stop::TimeEvent { index, t: te })
            }
            _ => (self.t >= t_end).then_some(Stop::End),
        }
    }
}

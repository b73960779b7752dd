//! ISM + H∞ around a nominal tracking law: the one composition every sliding-mode
//! controller of the framework is an instance of (docs/method.md §18, (18.1)–(18.4)).
//!
//! The user supplies the nominal law through [`TrackingLaw`]: from the plant state x and
//! the reference it forms error coordinates e and a nominal input u_n such that, under
//! u = u_n + v, the errors obey an [`AffineSystem`] of docs/method.md §1,
//!
//! ```text
//! ė = f_e(e,t) + B_e(e,t)(v + w_m) + B⊥_e(e,t) w_u          the error system (18.2)
//! v = u0 + u1,   u0 = H(e,t) = −½ B_eᵀ ∇V(e,t)   (t ≥ t_on)   (18.3), spec [20]
//! s = D(e − e(t0)) − ζ,  ζ̇ = D(f_e + B_e u0),  u1 = −Γ φ((DB_e)ᵀ s)   (18.4), [9], [10] (E1)
//! ```
//!
//! [`IsmHinfTracker`] is that controller, generic over the law `L`, the nominal feedback
//! `H` and the dimensions. Set-point regulation is the law
//! [`PreFeedbackSystem`](crate::regulator::PreFeedbackSystem) (e = x − x*, u_n = u* − K e);
//! the paper's iSMH and Cao–Xu controllers are the law
//! [`ReferenceBackstepping`](crate::sliding::ReferenceBackstepping) (the backstepping
//! errors \[32\] with the torque \[31\]) with the H∞ feedback or none.
//!
//! When the error system is linear and time-invariant ([`TrackingLaw::linear_error_system`])
//! the controller forms DA, DB and a linear u0 = K e once, at assembly; otherwise it
//! evaluates the surface and the feedback on the error system at every call.
//!
//! # Example: a tracking controller for a double integrator
//!
//! ```
//! use ismh::{AffineSystem, Controller, Exogenous, IntegralSlidingSurface, NonlinearHInf,
//!            QuadraticStorage, SwitchingFunction, SwitchingLaw};
//! use ismh_controllers::tracking::{IsmHinfTracker, TrackingLaw};
//! use nalgebra::{Matrix2, RowVector2, SMatrix, SVector, Vector1, Vector2};
//!
//! /// ÿ = u + w_m, tracking y_d = sin t with a PD law: e = (y − y_d, ẏ − ẏ_d).
//! #[derive(Clone, Copy, Debug)]
//! struct Errors;
//! impl AffineSystem<f64, 2, 1, 1> for Errors {
//!     // ė = (e2, −e1 − 2 e2) + (0, 1)(v + w_m) under u = ÿ_d − e1 − 2 e2 + v
//!     fn drift(&self, e: &SVector<f64, 2>, _: f64) -> SVector<f64, 2> {
//!         Vector2::new(e[1], -e[0] - 2.0 * e[1])
//!     }
//!     fn input_matrix(&self, _: &SVector<f64, 2>, _: f64) -> SMatrix<f64, 2, 1> {
//!         Vector2::new(0.0, 1.0)
//!     }
//!     fn unmatched_matrix(&self, _: &SVector<f64, 2>, _: f64) -> SMatrix<f64, 2, 1> {
//!         Vector2::new(1.0, 0.0)
//!     }
//! }
//! #[derive(Clone, Copy, Debug)]
//! struct SineTracking;
//! impl TrackingLaw<f64, 2, 1, 1> for SineTracking {
//!     type TimeTerms = [f64; 3]; // y_d, ẏ_d, ÿ_d
//!     type Errors = SVector<f64, 2>;
//!     type ErrorSystem = Errors;
//!     fn error_system(&self) -> &Errors { &Errors }
//!     fn time_terms(&self, t: f64) -> [f64; 3] { [t.sin(), t.cos(), -t.sin()] }
//!     fn errors(&self, x: &SVector<f64, 2>, _: f64, r: &[f64; 3], _: &Exogenous<f64, 1, 1>)
//!         -> SVector<f64, 2> { Vector2::new(x[0] - r[0], x[1] - r[1]) }
//!     fn coordinates(&self, e: &SVector<f64, 2>) -> SVector<f64, 2> { *e }
//!     fn nominal_input(&self, _: &SVector<f64, 2>, e: &SVector<f64, 2>, _: f64, r: &[f64; 3])
//!         -> SVector<f64, 1> { Vector1::new(r[2] - e[0] - 2.0 * e[1]) }
//!     fn reference_value(&self, r: &[f64; 3]) -> f64 { r[0] }
//! }
//! let controller = IsmHinfTracker::new(
//!     "pd_ism",
//!     SineTracking,
//!     IntegralSlidingSurface::new(RowVector2::new(0.0, 1.0)),
//!     SwitchingLaw::new(1.5, SwitchingFunction::Sign)?,
//!     NonlinearHInf::new(QuadraticStorage::new(Matrix2::identity())?, 2.0)?,
//! );
//! let exo = Exogenous { matched: Vector1::zeros(), unmatched: Vector1::zeros(),
//!                       unmatched_rate: Vector1::zeros() };
//! let x0 = Vector2::new(0.1, 1.0);
//! let (e0, zeta) = controller.start(0.0, &x0, &exo);
//! let (out, _) = controller.evaluate(&e0, 0.0, &x0, &zeta, &exo);
//! assert_eq!(out.sliding[0], 0.0); // s(t0) = 0
//! // u0 = −½Bᵀ∇V with V = ½eᵀPe, P = I: ∇V = e, so u0 = −½e2.
//! assert!((out.nominal[0] + 0.5 * out.error[1]).abs() < 1e-15);
//! # Ok::<(), ismh::Error>(())
//! ```

use ismh::{
    Actuator, AffineSystem, ControlOutput, Controller, Error, Exogenous, HInfController,
    IntegralSlidingSurface, LinearSystem, OdeState, Result, Scalar, SlidingModeLaw, SlidingSurface,
    Switched, SwitchingLaw,
};
use nalgebra::{SMatrix, SVector};

use crate::sliding::AntiWindup;

/// A nominal tracking law (18.1): error coordinates and the input that makes them an
/// error system (18.2) of docs/method.md §1 (module docs). The FJR backstepping of docs/method.md §4,
/// a set-point pre-feedback, or a user's law for their own plant.
pub trait TrackingLaw<T: Scalar, const N: usize, const M: usize, const P: usize> {
    /// What the law computes from the time alone: its reference and the reference's
    /// derivatives (`()` for a set point). The simulator computes it once per distinct
    /// time ([`Controller::time_terms`]).
    type TimeTerms: Copy;
    /// The errors at one instant, with whatever else the nominal input needs (for the FJR:
    /// θ_d and θ̈_d besides x1…x4); [`TrackingLaw::coordinates`] gives e.
    type Errors: Copy;
    /// The error system ė = f_e + B_e(v + w_m) + B⊥_e w_u.
    type ErrorSystem: AffineSystem<T, N, M, P>;

    /// The error system.
    fn error_system(&self) -> &Self::ErrorSystem;

    /// The error system as constant matrices when it is linear and time-invariant (so
    /// the controller forms DA, DB and a linear u0 once); `None` (the default) otherwise.
    fn linear_error_system(&self) -> Option<LinearSystem<T, N, M, P>> {
        None
    }

    /// The time terms at t.
    fn time_terms(&self, t: T) -> Self::TimeTerms;

    /// The errors at plant state x and time t; `exogenous` is there for oracle laws that
    /// read the true disturbance ([`TrackingLaw::reads_unmatched_rate`]).
    fn errors(
        &self,
        x: &SVector<T, N>,
        t: T,
        terms: &Self::TimeTerms,
        exogenous: &Exogenous<T, M, P>,
    ) -> Self::Errors;

    /// The error coordinates e of `errors`.
    fn coordinates(&self, errors: &Self::Errors) -> SVector<T, N>;

    /// The nominal input u_n (the plant input is u = u_n + u0 + u1).
    fn nominal_input(
        &self,
        x: &SVector<T, N>,
        errors: &Self::Errors,
        t: T,
        terms: &Self::TimeTerms,
    ) -> SVector<T, M>;

    /// The reference value recorded with each sample (its first component).
    fn reference_value(&self, terms: &Self::TimeTerms) -> T;

    /// The reference's name in files (default `reference`).
    fn reference_name(&self) -> String {
        "reference".into()
    }

    /// The name of error coordinate `i` in files and figures (default `x1`, `x2`, …).
    fn error_name(&self, i: usize) -> String {
        format!("x{}", i + 1)
    }

    /// Whether the errors read the exact ẇ_u (an oracle); default `false`.
    fn reads_unmatched_rate(&self) -> bool {
        false
    }
}

/// The state of an ISM controller, integrated with the plant: the surface integral ζ of
/// \[9\] and the switching law's own state (none for the first-order laws, v for
/// super-twisting, docs/method.md §19).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct IsmState<T: Scalar, const M: usize, Q> {
    /// ζ.
    pub integral: SVector<T, M>,
    /// The switching law's state.
    pub law: Q,
}

impl<T: Scalar, const M: usize> IsmState<T, M, SVector<T, 0>> {
    /// The state of a controller with a first-order (memoryless) switching law: ζ alone.
    pub fn first_order(integral: SVector<T, M>) -> Self {
        IsmState {
            integral,
            law: SVector::zeros(),
        }
    }
}

impl<T: Scalar, const M: usize, Q: OdeState<T>> OdeState<T> for IsmState<T, M, Q> {
    const DIM: usize = M + Q::DIM;

    #[inline(always)]
    fn zero() -> Self {
        IsmState {
            integral: SVector::zeros(),
            law: Q::zero(),
        }
    }

    #[inline(always)]
    fn add_scaled(&self, a: T, x: &Self) -> Self {
        IsmState {
            integral: self.integral.add_scaled(a, &x.integral),
            law: self.law.add_scaled(a, &x.law),
        }
    }

    #[inline(always)]
    fn component(&self, i: usize) -> T {
        if i < M {
            self.integral[i]
        } else {
            self.law.component(i - M)
        }
    }

    #[inline(always)]
    fn is_finite(&self) -> bool {
        self.integral.is_finite() && self.law.is_finite()
    }
}

/// What a linear time-invariant error system lets the controller form once.
#[derive(Clone, Copy, Debug)]
struct Compiled<T: Scalar, const N: usize, const M: usize, const P: usize> {
    /// The error system as stored matrices (A, B, B⊥).
    linear: LinearSystem<T, N, M, P>,
    /// K with u0 = K e, when the nominal feedback is linear on it.
    gain: Option<SMatrix<T, M, N>>,
    /// DA: ζ̇ = DA e + DB u0 \[9\].
    da: SMatrix<T, M, N>,
    /// DB: ξ = (DB)ᵀ s \[10\].
    db: SMatrix<T, M, M>,
}

/// The ISM + H∞ controller around a nominal tracking law (module docs), generic over the
/// law `L`, the nominal feedback `H` (usually [`ismh::NonlinearHInf`], or
/// [`ismh::ZeroFeedback`] for none) and the dimensions.
///
/// Read-only once assembled: the parts are reached through accessors and what is derived
/// from them is formed by [`IsmHinfTracker::new`]. The initial error e(t0) anchoring the
/// surface and the integral ζ belong to a run ([`Controller::start`]; docs/method.md §2).
#[derive(Clone, Debug)]
pub struct IsmHinfTracker<
    T: Scalar,
    L,
    H,
    const N: usize,
    const M: usize,
    const P: usize,
    W = SwitchingLaw<T, M>,
> {
    name: String,
    law: L,
    surface: IntegralSlidingSurface<T, N, M>,
    switching: W,
    nominal: H,
    nominal_from: Option<T>,
    /// The saturating actuator whose clipped part the surface integral takes into u0
    /// ([`AntiWindup::AppliedInput`]).
    anti_windup: Option<Actuator<T>>,
    compiled: Option<Compiled<T, N, M, P>>,
}

impl<T, L, H, W, const N: usize, const M: usize, const P: usize> IsmHinfTracker<T, L, H, N, M, P, W>
where
    T: Scalar,
    L: TrackingLaw<T, N, M, P>,
    H: HInfController<T, N, M>,
    W: SlidingModeLaw<T, M>,
{
    /// Assembles the controller: its name for files and tables, the nominal tracking law,
    /// the integral sliding surface on the law's error system, the switching law u1 and
    /// the nominal feedback u0.
    pub fn new(
        name: impl Into<String>,
        law: L,
        surface: IntegralSlidingSurface<T, N, M>,
        switching: W,
        nominal: H,
    ) -> Self {
        let compiled = law.linear_error_system().map(|linear| {
            let (da, db) = surface.projections(&linear);
            Compiled {
                gain: nominal.linear_gain(&linear),
                linear,
                da,
                db,
            }
        });
        IsmHinfTracker {
            name: name.into(),
            law,
            surface,
            switching,
            nominal,
            nominal_from: None,
            anti_windup: None,
            compiled,
        }
    }

    /// The same controller with another switching law, e.g. super-twisting
    /// ([`ismh::SuperTwisting`], docs/method.md §19) in place of the first-order law.
    pub fn with_switching<W2: SlidingModeLaw<T, M>>(
        self,
        switching: W2,
    ) -> IsmHinfTracker<T, L, H, N, M, P, W2> {
        IsmHinfTracker {
            name: self.name,
            law: self.law,
            surface: self.surface,
            switching,
            nominal: self.nominal,
            nominal_from: self.nominal_from,
            anti_windup: self.anti_windup,
            compiled: self.compiled,
        }
    }

    /// The same controller with u0 applied only for t ≥ `t_on` (Figure 7 switches the H∞
    /// term on at 2.5 s); the simulator lands on t_on exactly ([`Controller::next_jump`]).
    pub fn with_nominal_from(mut self, t_on: Option<T>) -> Self {
        self.nominal_from = t_on;
        self
    }

    /// The same controller with the surface integral chosen by `anti_windup` for the
    /// plant's `actuator` (docs/method.md §2, (2.7)).
    ///
    /// # Errors
    /// [`Error::Config`] for [`AntiWindup::AppliedInput`] with an actuator that does not
    /// saturate: nothing is clipped, so there is nothing to wind up.
    pub fn with_anti_windup(
        mut self,
        anti_windup: AntiWindup,
        actuator: &Actuator<T>,
    ) -> Result<Self> {
        self.anti_windup = match anti_windup {
            AntiWindup::None => None,
            AntiWindup::AppliedInput => {
                if !(actuator.saturate && actuator.limit.is_some()) {
                    return Err(Error::Config(
                        "controller.anti_windup = \"applied_input\" needs a saturating \
                         actuator: set actuator.saturate = true and actuator.limit, or drop \
                         anti_windup (docs/method.md §2)"
                            .into(),
                    ));
                }
                Some(actuator.clone())
            }
        };
        Ok(self)
    }
}

impl<T: Scalar, L, H, W, const N: usize, const M: usize, const P: usize>
    IsmHinfTracker<T, L, H, N, M, P, W>
{
    /// Name used in files and tables.
    pub fn name(&self) -> &str {
        &self.name
    }

    /// The nominal tracking law.
    pub fn law(&self) -> &L {
        &self.law
    }

    /// The integral sliding surface on the error system.
    pub fn surface(&self) -> &IntegralSlidingSurface<T, N, M> {
        &self.surface
    }

    /// The switching law u1.
    pub fn switching(&self) -> &W {
        &self.switching
    }

    /// The nominal feedback u0.
    pub fn nominal(&self) -> &H {
        &self.nominal
    }

    /// From when u0 is applied (always when `None`).
    pub fn nominal_from(&self) -> Option<T> {
        self.nominal_from
    }

    /// The saturating actuator the surface integral accounts for, if any
    /// ([`Self::with_anti_windup`]).
    pub fn anti_windup(&self) -> Option<&Actuator<T>> {
        self.anti_windup.as_ref()
    }
}

impl<T, L, H, W, const N: usize, const M: usize, const P: usize> IsmHinfTracker<T, L, H, N, M, P, W>
where
    T: Scalar,
    L: TrackingLaw<T, N, M, P>,
    H: HInfController<T, N, M>,
    W: SlidingModeLaw<T, M>,
{
    /// The control, the rate of ζ and the law's argument ψ; u1 from the law unless given
    /// (docs/method.md §17.1).
    #[allow(clippy::too_many_arguments)]
    #[inline(always)]
    fn parts(
        &self,
        e0: &SVector<T, N>,
        t: T,
        terms: &L::TimeTerms,
        x: &SVector<T, N>,
        state: &IsmState<T, M, W::State>,
        exo: &Exogenous<T, M, P>,
        given: Option<&SVector<T, M>>,
    ) -> (
        ControlOutput<T, N, M>,
        IsmState<T, M, W::State>,
        SVector<T, M>,
    ) {
        let errors = self.law.errors(x, t, terms, exo);
        let e = self.law.coordinates(&errors);
        let on = self.nominal_from.is_none_or(|t_on| t >= t_on);
        let system = self.law.error_system();
        let u0: SVector<T, M> = match (on, &self.compiled) {
            (false, _) => SVector::zeros(),
            (true, Some(c)) => match &c.gain {
                Some(k) => k * e,
                None => self.nominal.control(&c.linear, &e, t),
            },
            (true, None) => self.nominal.control(system, &e, t),
        };
        let s = self.surface.value(e0, &e, &state.integral);
        let db = match &self.compiled {
            Some(c) => c.db,
            None => self.surface.db(system, &e, t),
        };
        let xi = db.transpose() * s;
        let u1 = match given {
            Some(u1) => *u1,
            None => self.switching.input(&s, &xi, &db, &state.law),
        };
        let input = self.law.nominal_input(x, &errors, t, terms) + u0 + u1;
        // The input the integral takes: u0, plus the part the actuator clips (2.7).
        let integrated = match &self.anti_windup {
            None => u0,
            Some(actuator) => {
                let (applied, _) = actuator.apply(&input);
                u0 + (applied - input)
            }
        };
        let rate = IsmState {
            integral: match &self.compiled {
                Some(c) => c.da * e + c.db * integrated,
                None => self.surface.integral_rate(system, &e, t, &integrated),
            },
            law: self.switching.state_rate(&s, &state.law),
        };
        (
            ControlOutput {
                input,
                nominal: u0,
                switching: u1,
                sliding: s,
                error: e,
                reference: self.law.reference_value(terms),
            },
            rate,
            self.switching
                .memoryless()
                .map_or(xi, |l| l.argument(&xi, &s)),
        )
    }
}

impl<T, L, H, W, const N: usize, const M: usize, const P: usize> Controller<T, N, M, P>
    for IsmHinfTracker<T, L, H, N, M, P, W>
where
    T: Scalar,
    L: TrackingLaw<T, N, M, P>,
    H: HInfController<T, N, M>,
    W: SlidingModeLaw<T, M>,
{
    /// The surface integral ζ and the switching law's own state.
    type State = IsmState<T, M, W::State>;
    /// The initial error e(t0) the surface is anchored at.
    type Context = SVector<T, N>;
    type TimeTerms = L::TimeTerms;

    fn name(&self) -> &str {
        &self.name
    }

    #[inline(always)]
    fn time_terms(&self, t: T) -> L::TimeTerms {
        self.law.time_terms(t)
    }

    fn start(
        &self,
        t0: T,
        x0: &SVector<T, N>,
        exo: &Exogenous<T, M, P>,
    ) -> (SVector<T, N>, Self::State) {
        let terms = self.law.time_terms(t0);
        let errors = self.law.errors(x0, t0, &terms, exo);
        let state = IsmState {
            integral: SVector::zeros(),
            law: self.switching.initial_state(),
        };
        (self.law.coordinates(&errors), state)
    }

    /// The control at (t, x) with surface integral ζ = `integral`, in the run that
    /// started at the error `e0` = e(t0).
    #[inline(always)]
    fn evaluate_with(
        &self,
        e0: &SVector<T, N>,
        t: T,
        terms: &L::TimeTerms,
        x: &SVector<T, N>,
        integral: &Self::State,
        exo: &Exogenous<T, M, P>,
    ) -> (ControlOutput<T, N, M>, Self::State) {
        let (out, rate, _) = self.parts(e0, t, terms, x, integral, exo, None);
        (out, rate)
    }

    fn switching_law(&self) -> Option<&SwitchingLaw<T, M>> {
        self.switching.memoryless()
    }

    fn state_rate_jumps(&self) -> bool {
        self.switching.state_rate_jumps()
    }

    fn switched(
        &self,
        e0: &SVector<T, N>,
        t: T,
        terms: &L::TimeTerms,
        x: &SVector<T, N>,
        integral: &Self::State,
        exo: &Exogenous<T, M, P>,
        u1: &SVector<T, M>,
    ) -> Option<Switched<T, N, M, Self::State>> {
        let (output, rate, argument) = self.parts(e0, t, terms, x, integral, exo, Some(u1));
        Some(Switched {
            output,
            rate,
            argument,
        })
    }

    fn next_jump(&self, t: T) -> Option<T> {
        self.nominal_from.filter(|&t_on| t_on > t)
    }

    fn reads_unmatched_rate(&self) -> bool {
        self.law.reads_unmatched_rate()
    }

    fn reference_name(&self) -> String {
        self.law.reference_name()
    }

    fn error_name(&self, i: usize) -> String {
        self.law.error_name(i)
    }
}

//! Dormand–Prince 5(4) with Hairer's step-size control and dense output.
//!
//! A port of the step logic of Hairer's `DOPCOR` (the core of `dopri5.f`) to the
//! one-step-at-a-time [`Integrator`] interface: the same tableau, error norm, PI step-size
//! controller (Lund stabilisation), starting-step heuristic `HINIT`, step-size underflow
//! test, stiffness detection and continuous extension `CONTD5`, with event location on
//! the continuous extension (see [`crate::events`]).
//!
//! ## Reference
//! E. Hairer, S. P. Nørsett and G. Wanner, *Solving Ordinary Differential Equations I:
//! Nonstiff Problems*, 2nd ed., Springer 1993, §II.4 (automatic step-size control,
//! starting step size), §II.5 (the Dormand–Prince pair, Table 5.2; dense output); Hairer's
//! Fortran code `dopri5.f` (subroutines `DOPCOR`, `HINIT`, `CONTD5`); for the stabilised
//! (PI) step-size control, K. Gustafsson, ACM TOMS 17 (1991) 533–554.

use ismh::error::{require_non_negative, require_positive};
use ismh::sim::integrator::{Event, EventFunctions};
use ismh::{lit, to_f64, Error, Integrator, OdeState, Result, RightHandSide, Scalar, StepStats};
use serde::{Deserialize, Serialize};

use crate::events::{self, not_an_event_workspace, EventScratch};
use crate::tableau::{self, combine, Contd5, C, E, STAGES};

/// A relative or absolute tolerance: one value for every component, or one per component.
///
/// Deserializes from a number or from a list of numbers.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(untagged)]
pub enum Tolerance {
    /// The same tolerance for every component (Hairer's `ITOL = 0`).
    Scalar(f64),
    /// One tolerance per state component, in [`OdeState::component`] order (`ITOL = 1`).
    PerComponent(Vec<f64>),
}

impl Tolerance {
    /// The tolerance of component `i`; NaN for an index beyond a per-component list
    /// (which [`Integrator::workspace`] rules out by checking the length).
    #[inline]
    pub fn get(&self, i: usize) -> f64 {
        match self {
            Tolerance::Scalar(v) => *v,
            Tolerance::PerComponent(v) => v.get(i).copied().unwrap_or(f64::NAN),
        }
    }

    /// Checks that every value is finite and > 0; `name` is used in the error.
    ///
    /// # Errors
    /// [`Error::InvalidParameter`] naming `name` (with the index of a bad entry).
    pub fn validate(&self, name: &str) -> Result<()> {
        self.check_each(name, require_positive)
    }

    /// Checks that every value is finite and ≥ 0 (an absolute tolerance may be 0: a pure
    /// relative tolerance); `name` is used in the error.
    ///
    /// # Errors
    /// [`Error::InvalidParameter`] naming `name` (with the index of a bad entry).
    pub fn validate_non_negative(&self, name: &str) -> Result<()> {
        self.check_each(name, require_non_negative)
    }

    fn check_each(&self, name: &str, check: fn(&str, f64) -> Result<()>) -> Result<()> {
        match self {
            Tolerance::Scalar(v) => check(name, *v),
            Tolerance::PerComponent(values) => values
                .iter()
                .enumerate()
                .try_for_each(|(i, v)| check(&format!("{name}[{i}]"), *v)),
        }
    }

    /// Checks that a per-component tolerance has `dim` entries.
    ///
    /// # Errors
    /// [`Error::DimensionMismatch`] for `what` when the length differs.
    pub fn check_len(&self, what: &str, dim: usize) -> Result<()> {
        match self {
            Tolerance::PerComponent(values) if values.len() != dim => {
                Err(Error::DimensionMismatch {
                    what: what.into(),
                    expected: dim,
                    found: values.len(),
                })
            }
            _ => Ok(()),
        }
    }
}

impl From<f64> for Tolerance {
    fn from(value: f64) -> Self {
        Tolerance::Scalar(value)
    }
}

impl From<Vec<f64>> for Tolerance {
    fn from(values: Vec<f64>) -> Self {
        Tolerance::PerComponent(values)
    }
}

impl<const N: usize> From<[f64; N]> for Tolerance {
    fn from(values: [f64; N]) -> Self {
        Tolerance::PerComponent(values.to_vec())
    }
}

/// What [`Dopri5`] does when its stiffness test fires (Hairer's `dopri5.f`: `IPRINT > 0`
/// prints a warning and goes on, otherwise the integration stops with `IDID = -4`).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Stiffness {
    /// No test.
    Off,
    /// Record the time and h·λ in the workspace ([`Dopri5Workspace::stiffness`]) and go
    /// on: the step sequence is that of a run without the test.
    #[default]
    Warn,
    /// Stop with [`Error::Stiff`], leaving the state at the start of the step.
    Stop,
}

/// The Dormand–Prince 5(4) pair with adaptive step size, order 5, as in Hairer's
/// `dopri5.f` (docs/method.md §16.4).
///
/// Each attempted step costs six right-hand-side evaluations (the seventh stage is the
/// first of the next step, FSAL); the first step of a workspace costs one more for
/// `f(t₀, y₀)` and, without [`Dopri5::initial_step`], one more for the starting-step
/// heuristic — so a run of `n` attempted steps uses `6n + 2` evaluations, as Hairer's
/// `NFCN` counts them, plus one per [`Integrator::restart`].
///
/// The local error of the embedded fourth-order solution is measured in the norm
/// `err = sqrt((1/n) Σ (eᵢ/skᵢ)²)`, `skᵢ = atolᵢ + rtolᵢ·max(|yᵢ|, |ŷᵢ|)`; a step is
/// accepted when `err ≤ 1`, and the fifth-order solution is propagated. The new step size
/// comes from Hairer's PI controller: `fac = err^(0.2 − 0.75β) / facold^β / safety`,
/// clamped so that `fac_min ≤ h_new/h ≤ fac_max`; a step right after a rejection may not
/// grow, and `h ≤ max_step`. `atol = 0` is a pure relative tolerance, valid while no
/// component of the state is exactly 0 (a step on which one is reports it).
///
/// As in `dopri5.f`: at most [`Dopri5::max_steps`] attempted steps per call — here per
/// integration towards one `t_end` (the count starts again when a different `t_end` is
/// requested); a step size with `0.1·|h| ≤ |t|·uround` is an
/// underflow, `uround` being the scalar's machine epsilon unless set; the stiffness test
/// (`NSTIFF`): every [`Dopri5::stiffness_interval`] accepted steps, and at every step
/// once it fired, `h·λ ≈ |h|·‖k₇ − k₆‖/‖y₁ − y_stage6‖` (both stages are evaluated at
/// `t + h`) is compared with 3.25, the boundary of the stability region; 15 such steps
/// without 6 in a row below it are reported as set by [`Dopri5::stiffness`]. Backward
/// integration is [`ismh::integrate`] with `t1 < t0`.
///
/// Differences from `dopri5.f`, all forced by stepping towards many successive `t_end`:
/// the step size, FSAL derivative and controller state persist in the workspace between
/// calls; after a step that was shortened to land on `t_end`, the next one starts from
/// the step the controller had proposed before the shortening (or Hairer's `h_new` if that
/// is larger, or if the shortened step's error asks for a smaller step), so closely
/// spaced output times do not throttle the step size; a trial step with a non-finite
/// result is rejected with the largest decrease instead of being compared with the
/// tolerance, and when the step size underflows after such rejections the error is a
/// non-finite right-hand side at the time where it was evaluated; and the
/// right-hand-side count only includes evaluations that happen (`dopri5.f` adds 2 even
/// when it skips `HINIT`).
///
/// Every parameter is checked when it is set and again by [`Integrator::workspace`] (a
/// configuration read from a file); the fields are private.
///
/// ## Reference
/// Hairer, Nørsett & Wanner, *Solving Ordinary Differential Equations I*, 2nd ed., 1993,
/// §II.4–II.5 and §IV.2 (stiffness detection), and `dopri5.f` (`DOPCOR`, `HINIT`,
/// `CONTD5`).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct Dopri5 {
    rtol: Tolerance,
    atol: Tolerance,
    #[serde(skip_serializing_if = "Option::is_none")]
    max_step: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    initial_step: Option<f64>,
    max_steps: u64,
    safety: f64,
    fac_min: f64,
    fac_max: f64,
    beta: f64,
    #[serde(skip_serializing_if = "Option::is_none")]
    uround: Option<f64>,
    stiffness: Stiffness,
    stiffness_interval: u64,
}

impl Default for Dopri5 {
    /// `rtol = 1e-6`, `atol = 1e-9` and Hairer's defaults for everything else.
    fn default() -> Self {
        Dopri5 {
            rtol: Tolerance::Scalar(1e-6),
            atol: Tolerance::Scalar(1e-9),
            max_step: None,
            initial_step: None,
            max_steps: 100_000,
            safety: 0.9,
            fac_min: 0.2,
            fac_max: 10.0,
            beta: 0.04,
            uround: None,
            stiffness: Stiffness::Warn,
            stiffness_interval: 1000,
        }
    }
}

impl Dopri5 {
    /// The integrator with the given tolerances and Hairer's defaults otherwise.
    ///
    /// # Errors
    /// [`Error::InvalidParameter`] unless every `rtol` is finite and > 0 and every `atol`
    /// finite and ≥ 0.
    pub fn new(rtol: impl Into<Tolerance>, atol: impl Into<Tolerance>) -> Result<Self> {
        Dopri5 {
            rtol: rtol.into(),
            atol: atol.into(),
            ..Dopri5::default()
        }
        .checked()
    }

    /// `self` if every parameter is valid.
    fn checked(self) -> Result<Self> {
        self.validate()?;
        Ok(self)
    }

    /// Limits the step size to `max_step` (`WORK(6)`, `HMAX`).
    ///
    /// # Errors
    /// [`Error::InvalidParameter`] unless `max_step` is finite and > 0.
    pub fn with_max_step(mut self, max_step: f64) -> Result<Self> {
        self.max_step = Some(max_step);
        self.checked()
    }

    /// Starts with step size `initial_step` (`H` on entry) instead of `HINIT`.
    ///
    /// # Errors
    /// [`Error::InvalidParameter`] unless `initial_step` is finite and > 0.
    pub fn with_initial_step(mut self, initial_step: f64) -> Result<Self> {
        self.initial_step = Some(initial_step);
        self.checked()
    }

    /// Allows at most `max_steps` attempted steps per integration towards one `t_end`
    /// (`NMAX`).
    ///
    /// # Errors
    /// [`Error::InvalidParameter`] when `max_steps` is 0.
    pub fn with_max_steps(mut self, max_steps: u64) -> Result<Self> {
        self.max_steps = max_steps;
        self.checked()
    }

    /// The controller's safety factor (`WORK(2)`).
    ///
    /// # Errors
    /// [`Error::InvalidParameter`] unless `safety` is in (1e-4, 1).
    pub fn with_safety(mut self, safety: f64) -> Result<Self> {
        self.safety = safety;
        self.checked()
    }

    /// The bounds `fac_min ≤ h_new/h ≤ fac_max` (`WORK(3)`, `WORK(4)`).
    ///
    /// # Errors
    /// [`Error::InvalidParameter`] unless `fac_min` is in (0, 1] and `fac_max` finite and
    /// ≥ 1.
    pub fn with_step_ratios(mut self, fac_min: f64, fac_max: f64) -> Result<Self> {
        self.fac_min = fac_min;
        self.fac_max = fac_max;
        self.checked()
    }

    /// The Lund stabilisation exponent β (`WORK(5)`); 0 is the classical controller.
    ///
    /// # Errors
    /// [`Error::InvalidParameter`] unless `beta` is in [0, 0.2].
    pub fn with_beta(mut self, beta: f64) -> Result<Self> {
        self.beta = beta;
        self.checked()
    }

    /// The unit roundoff of the underflow test (`WORK(1)`) instead of the scalar's
    /// machine epsilon.
    ///
    /// # Errors
    /// [`Error::InvalidParameter`] unless `uround` is in (1e-35, 1).
    pub fn with_uround(mut self, uround: f64) -> Result<Self> {
        self.uround = Some(uround);
        self.checked()
    }

    /// What the stiffness test does, and every how many accepted steps it runs
    /// (`NSTIFF`, Hairer's default 1000).
    ///
    /// # Errors
    /// [`Error::InvalidParameter`] when `interval` is 0.
    pub fn with_stiffness(mut self, stiffness: Stiffness, interval: u64) -> Result<Self> {
        self.stiffness = stiffness;
        self.stiffness_interval = interval;
        self.checked()
    }

    /// Relative tolerance (`RTOL`).
    pub fn rtol(&self) -> &Tolerance {
        &self.rtol
    }

    /// Absolute tolerance (`ATOL`).
    pub fn atol(&self) -> &Tolerance {
        &self.atol
    }

    /// Largest step size; `None` = unlimited.
    pub fn max_step(&self) -> Option<f64> {
        self.max_step
    }

    /// First step size; `None` = Hairer's `HINIT` heuristic.
    pub fn initial_step(&self) -> Option<f64> {
        self.initial_step
    }

    /// Largest number of attempted steps per integration towards one `t_end`.
    pub fn max_steps(&self) -> u64 {
        self.max_steps
    }

    /// Safety factor of the controller.
    pub fn safety(&self) -> f64 {
        self.safety
    }

    /// Smallest ratio `h_new/h`.
    pub fn fac_min(&self) -> f64 {
        self.fac_min
    }

    /// Largest ratio `h_new/h`.
    pub fn fac_max(&self) -> f64 {
        self.fac_max
    }

    /// Lund stabilisation exponent β.
    pub fn beta(&self) -> f64 {
        self.beta
    }

    /// Unit roundoff of the underflow test; `None` = the scalar's machine epsilon.
    pub fn uround(&self) -> Option<f64> {
        self.uround
    }

    /// What the stiffness test does.
    pub fn stiffness(&self) -> Stiffness {
        self.stiffness
    }

    /// Every how many accepted steps the stiffness test runs (`NSTIFF`).
    pub fn stiffness_interval(&self) -> u64 {
        self.stiffness_interval
    }

    /// Checks every parameter (also done by [`Integrator::workspace`], so a configuration
    /// read from a file is checked before it is used).
    ///
    /// # Errors
    /// [`Error::InvalidParameter`] naming the first bad parameter.
    pub fn validate(&self) -> Result<()> {
        self.rtol.validate("integrator.rtol")?;
        self.atol.validate_non_negative("integrator.atol")?;
        if let Some(h) = self.max_step {
            require_positive("integrator.max_step", h)?;
        }
        if let Some(h) = self.initial_step {
            require_positive("integrator.initial_step", h)?;
        }
        if self.max_steps == 0 {
            return Err(Error::invalid("integrator.max_steps", 0.0, "at least 1"));
        }
        if self.stiffness_interval == 0 {
            return Err(Error::invalid(
                "integrator.stiffness_interval",
                0.0,
                "at least 1",
            ));
        }
        let in_range = |name: &str, v: f64, ok: bool, expected: &str| {
            if v.is_finite() && ok {
                Ok(())
            } else {
                Err(Error::invalid(name, v, expected))
            }
        };
        let s = self.safety;
        in_range("integrator.safety", s, s > 1e-4 && s < 1.0, "in (1e-4, 1)")?;
        let f = self.fac_min;
        in_range("integrator.fac_min", f, f > 0.0 && f <= 1.0, "in (0, 1]")?;
        let f = self.fac_max;
        in_range("integrator.fac_max", f, f >= 1.0, "finite and >= 1")?;
        let b = self.beta;
        in_range(
            "integrator.beta",
            b,
            (0.0..=0.2).contains(&b),
            "in [0, 0.2]",
        )?;
        if let Some(u) = self.uround {
            in_range(
                "integrator.uround",
                u,
                u > 1e-35 && u < 1.0,
                "in (1e-35, 1)",
            )?;
        }
        Ok(())
    }

    /// The error scale `skᵢ = atolᵢ + rtolᵢ·magnitude` of component `i`.
    #[inline(always)]
    fn scale<T: Scalar>(&self, i: usize, magnitude: T) -> T {
        lit::<T>(self.atol.get(i)) + lit::<T>(self.rtol.get(i)) * magnitude
    }

    /// Hairer's `HINIT` with `IORD = 5`: a first guess `h₀ = 0.01‖y₀‖/‖f₀‖`, one explicit
    /// Euler step to estimate the second derivative, then `h` such that
    /// `h⁵ · max(‖f₀‖, ‖y''‖) = 0.01`, at most `100 h₀` and `hmax`. One rhs evaluation.
    fn hinit<T, S, F>(&self, rhs: &mut F, t: T, y: &S, f0: &S, hmax: T, stats: &mut StepStats) -> T
    where
        T: Scalar,
        S: OdeState<T>,
        F: RightHandSide<T, S>,
    {
        let (mut dnf, mut dny) = (T::zero(), T::zero());
        for i in 0..S::DIM {
            let sk = self.scale(i, y.component(i).abs());
            dnf += (f0.component(i) / sk).powi(2);
            dny += (y.component(i) / sk).powi(2);
        }
        let tiny = lit::<T>(1e-10);
        let mut h = if dnf <= tiny || dny <= tiny {
            lit::<T>(1e-6)
        } else {
            (dny / dnf).sqrt() * lit::<T>(0.01)
        };
        h = h.min(hmax);
        let f1 = rhs.eval(t + h, &y.add_scaled(h, f0));
        stats.rhs_evals += 1;
        let mut der2 = T::zero();
        for i in 0..S::DIM {
            let sk = self.scale(i, y.component(i).abs());
            der2 += ((f1.component(i) - f0.component(i)) / sk).powi(2);
        }
        let der2 = der2.sqrt() / h;
        let der12 = der2.abs().max(dnf.sqrt());
        let h1 = if der12 <= lit::<T>(1e-15) {
            lit::<T>(1e-6).max(h.abs() * lit::<T>(1e-3))
        } else {
            (lit::<T>(0.01) / der12).powf(lit::<T>(0.2))
        };
        let h = (h * lit::<T>(100.0)).min(h1).min(hmax);
        if h.is_finite() && h > T::zero() {
            h
        } else {
            lit::<T>(1e-6).min(hmax)
        }
    }

    /// Why a trial step from `(t0, y)` of size `h` with stages `k` and result `y_new`
    /// came out non-finite: the time of the first non-finite stage (`None` when every
    /// stage and the result are finite), or the error of a zero error scale (a component
    /// that is 0 under `atol = 0`).
    fn diagnose<T: Scalar, S: OdeState<T>>(
        &self,
        t0: T,
        h: T,
        t_new: T,
        y: &S,
        y_new: &S,
        k: &[S; STAGES],
    ) -> Result<Option<f64>> {
        if let Some(i) = k.iter().position(|ki| !ki.is_finite()) {
            let t_i = if C[i] == 1.0 {
                t_new
            } else {
                t0 + lit::<T>(C[i]) * h
            };
            return Ok(Some(to_f64(t_i)));
        }
        if !y_new.is_finite() {
            return Ok(Some(to_f64(t_new)));
        }
        for i in 0..S::DIM {
            let magnitude = y.component(i).abs().max(y_new.component(i).abs());
            if self.scale(i, magnitude) == T::zero() {
                let name = match self.atol {
                    Tolerance::Scalar(_) => "integrator.atol".to_string(),
                    Tolerance::PerComponent(_) => format!("integrator.atol[{i}]"),
                };
                return Err(Error::invalid(
                    name,
                    self.atol.get(i),
                    format!(
                        "> 0 here: component {i} of the state is 0 at t = {}, where a pure \
                         relative tolerance cannot measure its error",
                        to_f64(t0)
                    ),
                ));
            }
        }
        Ok(None)
    }
}

impl Dopri5 {
    /// The checks on entry to a step towards `t_end` from `(t0, y)`; a new `t_end` starts
    /// a new integration (the step count of `max_steps` starts again, and the lengths of
    /// per-component tolerances are checked against the state).
    #[inline(always)]
    fn enter<T: Scalar, S: OdeState<T>>(
        &self,
        ws: &mut Dopri5Workspace<T, S>,
        t0: T,
        y: &S,
        t_end: T,
    ) -> Result<()> {
        let not_after = || {
            Error::Config(format!(
                "a step was requested towards t_end = {t_end}, which is not a finite time \
                 after t = {t0}"
            ))
        };
        if !crate::greater(t_end, t0) {
            return Err(not_after());
        }
        if !y.is_finite() {
            return Err(Error::NonFinite {
                what: "state".into(),
                t: to_f64(t0),
                detail: ", on entry to a dopri5 step".into(),
            });
        }
        if ws.call_end != t_end {
            if !t_end.is_finite() {
                return Err(not_after());
            }
            self.rtol.check_len("dopri5 rtol", S::DIM)?;
            self.atol.check_len("dopri5 atol", S::DIM)?;
            ws.call_end = t_end;
            ws.call_attempts = 0;
        }
        Ok(())
    }

    /// Why no further trial step from `t0` is taken: the step limit, or step-size
    /// underflow at `h` (a non-finite right-hand side when the trials failed on one at
    /// `non_finite_at`).
    #[cold]
    #[inline(never)]
    fn no_step<T: Scalar>(
        &self,
        limit_hit: bool,
        t0: T,
        h: T,
        non_finite_at: Option<f64>,
    ) -> Error {
        match (limit_hit, non_finite_at) {
            (true, _) => Error::StepLimit {
                t: to_f64(t0),
                limit: self.max_steps,
            },
            (false, Some(t_bad)) => Error::NonFinite {
                what: "right-hand side".into(),
                t: t_bad,
                detail: format!(
                    ", in every trial step from t = {t0} down to h = {:e}",
                    to_f64(h)
                ),
            },
            (false, None) => Error::StepSizeUnderflow {
                t: to_f64(t0),
                step: to_f64(h),
            },
        }
    }

    /// The error estimate `h·Σ eᵢkᵢ` of a trial step in Hairer's RMS norm (16.6).
    #[inline(always)]
    fn error_norm<T: Scalar, S: OdeState<T>>(&self, h: T, y: &S, y_new: &S, k: &[S; STAGES]) -> T {
        let err_dir = combine(&E, k);
        let mut sum = T::zero();
        let magnitude = |i: usize| y.component(i).abs().max(y_new.component(i).abs());
        if let (Tolerance::Scalar(atol), Tolerance::Scalar(rtol)) = (&self.atol, &self.rtol) {
            let (atol, rtol) = (lit::<T>(*atol), lit::<T>(*rtol));
            for i in 0..S::DIM {
                let sk = atol + rtol * magnitude(i);
                sum += (h * err_dir.component(i) / sk).powi(2);
            }
        } else {
            for i in 0..S::DIM {
                let sk = self.scale(i, magnitude(i));
                sum += (h * err_dir.component(i) / sk).powi(2);
            }
        }
        if S::DIM == 0 {
            T::zero()
        } else {
            (sum / lit::<T>(S::DIM as f64)).sqrt()
        }
    }
}

/// The step-size controller's constants in the scalar type (Hairer's `SAFE`, `FACC1`,
/// `FACC2`, `BETA`, `EXPO1`, `UROUND`, `HMAX`).
struct Control<T> {
    safe: T,
    facc1: T,
    facc2: T,
    beta: T,
    expo1: T,
    uround: T,
    hmax: Option<T>,
}

impl<T: Scalar> Control<T> {
    #[inline(always)]
    fn new(d: &Dopri5) -> Self {
        Control {
            safe: lit(d.safety),
            facc1: lit(1.0 / d.fac_min),
            facc2: lit(1.0 / d.fac_max),
            beta: lit(d.beta),
            expo1: lit(0.2 - d.beta * 0.75),
            uround: d.uround.map_or_else(T::default_epsilon, lit),
            hmax: d.max_step.map(lit),
        }
    }

    /// `h` limited to `HMAX`.
    #[inline(always)]
    fn limit(&self, h: T) -> T {
        self.hmax.map_or(h, |m| h.min(m))
    }

    /// The next step size after an accepted step of size `h` with error `err` (Hairer's
    /// PI controller, (16.7)); `h_proposed` is the size before a shortening to land on
    /// `t_end` (`last`).
    #[inline(always)]
    fn after_accepted<S>(
        &self,
        ws: &Dopri5Workspace<T, S>,
        err: T,
        h: T,
        h_proposed: T,
        last: bool,
    ) -> T {
        let fac11 = err.powf(self.expo1);
        let fac_raw = fac11 / ws.facold.powf(self.beta) / self.safe;
        let fac = self.facc2.max(self.facc1.min(fac_raw));
        let mut h_new = h / fac;
        if last && fac_raw <= T::one() {
            // A step shortened to land on t_end says little about the step size the
            // solution allows (for a very short one its error estimate is rounding
            // noise), so unless it asks for a smaller step, continue from the step
            // proposed before the shortening.
            h_new = h_new.max(h_proposed);
        }
        h_new = self.limit(h_new);
        if ws.last_rejected {
            h_new = h_new.min(h.max(h_proposed));
        }
        h_new
    }
}

/// The stiffness test's state (Hairer's `HLAMB`, `IASTI`, `NONSTI`).
#[derive(Clone, Copy, Debug)]
struct StiffnessTest<T> {
    h_lambda: T,
    stiff_steps: u32,
    calm_steps: u32,
    /// Every how many accepted steps the test runs (`NSTIFF`); 0: never.
    interval: u64,
    /// The accepted step after which the test runs next: the next multiple of the
    /// interval (`MOD(NACCPT, NSTIFF) = 0`), or the next step while the problem looks
    /// stiff (`IASTI > 0`).
    next: u64,
    fired: Option<(T, T)>,
}

impl<T: Scalar> StiffnessTest<T> {
    /// The test every `interval` accepted steps (`None`: no test).
    fn new(interval: Option<u64>) -> Self {
        StiffnessTest {
            h_lambda: T::zero(),
            stiff_steps: 0,
            calm_steps: 0,
            interval: interval.unwrap_or(0),
            next: interval.unwrap_or(u64::MAX),
            fired: None,
        }
    }

    /// Whether the test runs after accepted step number `accepted`.
    #[inline(always)]
    fn due(&self, accepted: u64) -> bool {
        accepted >= self.next
    }

    /// One test after accepted step number `accepted`, `t0 → t0 + h` from `y` with
    /// stages `k`: `Some(h·λ)` when the 15th stiff step is reached.
    #[cold]
    #[inline(never)]
    #[allow(clippy::too_many_arguments)]
    fn update<S: OdeState<T>>(
        &mut self,
        accepted: u64,
        t0: T,
        h: T,
        y: &S,
        k: &[S; STAGES],
        y_new: &S,
    ) -> Option<T> {
        let fired = self.test(t0, h, y, k, y_new);
        self.next = if self.stiff_steps > 0 {
            accepted + 1
        } else {
            (accepted / self.interval + 1) * self.interval
        };
        fired
    }

    /// Hairer's test proper.
    fn test<S: OdeState<T>>(
        &mut self,
        t0: T,
        h: T,
        y: &S,
        k: &[S; STAGES],
        y_new: &S,
    ) -> Option<T> {
        let y_stage6 = tableau::stage_argument(y, h, 5, k);
        let (mut num, mut den) = (T::zero(), T::zero());
        for i in 0..S::DIM {
            num += (k[6].component(i) - k[5].component(i)).powi(2);
            den += (y_new.component(i) - y_stage6.component(i)).powi(2);
        }
        if den > T::zero() {
            self.h_lambda = h.abs() * (num / den).sqrt();
        }
        if self.h_lambda > lit(3.25) {
            self.calm_steps = 0;
            self.stiff_steps += 1;
            if self.stiff_steps == 15 {
                self.fired.get_or_insert((t0, self.h_lambda));
                return Some(self.h_lambda);
            }
        } else {
            self.calm_steps += 1;
            if self.calm_steps == 6 {
                self.stiff_steps = 0;
            }
        }
        None
    }
}

/// Scratch memory of [`Dopri5`]: the step size, FSAL derivative and controller state
/// carried from step to step, counters, the stiffness test, the dense-output
/// coefficients of the last accepted step and the event scan.
#[derive(Clone, Debug)]
pub struct Dopri5Workspace<T, S> {
    k1: S,
    k1_valid: bool,
    h: Option<T>,
    facold: T,
    last_rejected: bool,
    attempts: u64,
    accepted: u64,
    rejected: u64,
    /// The `t_end` of the current integration (NaN: none).
    call_end: T,
    call_attempts: u64,
    stiffness: StiffnessTest<T>,
    dense: Option<Contd5<T, S>>,
    events: EventScratch<T>,
}

impl<T: Scalar, S: OdeState<T>> Dopri5Workspace<T, S> {
    fn new(stiffness_interval: Option<u64>, events: EventScratch<T>) -> Self {
        Dopri5Workspace {
            k1: S::zero(),
            k1_valid: false,
            h: None,
            facold: lit(1e-4),
            last_rejected: false,
            attempts: 0,
            accepted: 0,
            rejected: 0,
            call_end: lit(f64::NAN),
            call_attempts: 0,
            stiffness: StiffnessTest::new(stiffness_interval),
            dense: None,
            events,
        }
    }

    /// The step size the next attempt will start from (`None` before the first step).
    pub fn step_size(&self) -> Option<T> {
        self.h
    }

    /// Attempted steps so far over the workspace's life (Hairer's `NSTEP`).
    pub fn attempts(&self) -> u64 {
        self.attempts
    }

    /// Attempted steps of the current integration towards one `t_end`, the quantity
    /// limited by [`Dopri5::max_steps`].
    pub fn call_attempts(&self) -> u64 {
        self.call_attempts
    }

    /// Accepted steps so far (`NACCPT`).
    pub fn accepted(&self) -> u64 {
        self.accepted
    }

    /// Rejected steps so far, counted as Hairer's `NREJCT`: rejections before the first
    /// accepted step (a too-optimistic starting step) are not counted.
    pub fn rejected(&self) -> u64 {
        self.rejected
    }

    /// `(t_old, h)` of the last accepted step, the interval covered by dense output.
    pub fn last_step(&self) -> Option<(T, T)> {
        self.dense.as_ref().map(|d| (d.t_old, d.h))
    }

    /// `(t, h·λ)` where the stiffness test first fired ([`Stiffness::Warn`]): the start of
    /// the 15th stiff step, and its estimate of h·λ.
    pub fn stiffness(&self) -> Option<(T, T)> {
        self.stiffness.fired
    }
}

impl<T: Scalar> Integrator<T> for Dopri5 {
    type Workspace<S: OdeState<T>> = Dopri5Workspace<T, S>;

    fn name(&self) -> &'static str {
        "dopri5"
    }

    fn order(&self) -> u32 {
        5
    }

    fn workspace<S: OdeState<T>>(&self) -> Result<Dopri5Workspace<T, S>> {
        self.validate()?;
        self.rtol.check_len("dopri5 rtol", S::DIM)?;
        self.atol.check_len("dopri5 atol", S::DIM)?;
        let interval = (self.stiffness != Stiffness::Off).then_some(self.stiffness_interval);
        Ok(Dopri5Workspace::new(interval, EventScratch::none()))
    }

    /// Invalidates the FSAL derivative, so the next step evaluates `f(t, y)` afresh (one
    /// extra rhs evaluation). The step size and controller state are kept.
    fn restart<S: OdeState<T>>(&self, workspace: &mut Dopri5Workspace<T, S>) {
        workspace.k1_valid = false;
        workspace.events.restart();
    }

    fn step_from<S, F>(
        &self,
        ws: &mut Dopri5Workspace<T, S>,
        rhs: &mut F,
        first: Option<&S>,
        t: &mut T,
        y: &mut S,
        t_end: T,
        stats: &mut StepStats,
    ) -> Result<()>
    where
        S: OdeState<T>,
        F: RightHandSide<T, S>,
    {
        let t0 = *t;
        self.enter(ws, t0, y, t_end)?;

        let control = Control::<T>::new(self);
        let limit = |h: T| control.limit(h);

        // With a valid first-same-as-last derivative `first` is the same value.
        if !ws.k1_valid {
            ws.k1 = match first {
                Some(f) => *f,
                None => rhs.eval(t0, y),
            };
            stats.rhs_evals += 1;
            if !ws.k1.is_finite() {
                return Err(Error::NonFinite {
                    what: "derivative".into(),
                    t: to_f64(t0),
                    detail: ", evaluated at the start of a dopri5 step".into(),
                });
            }
            ws.k1_valid = true;
        }

        let mut h = match ws.h {
            Some(h) => h,
            None => limit(match self.initial_step {
                Some(h0) => lit(h0),
                None => self.hinit(rhs, t0, y, &ws.k1, limit(t_end - t0), stats),
            }),
        };
        // The time of a non-finite stage of the last trial, while trials keep failing so.
        let mut non_finite_at: Option<f64> = None;

        loop {
            let limit_hit = ws.call_attempts >= self.max_steps;
            if limit_hit
                || !crate::greater(h, T::zero())
                || lit::<T>(0.1) * h <= t0.abs() * control.uround
            {
                ws.h = Some(h);
                return Err(self.no_step(limit_hit, t0, h, non_finite_at));
            }
            let h_proposed = h;
            let last = t0 + lit::<T>(1.01) * h >= t_end;
            let t_new = if last {
                h = t_end - t0;
                t_end
            } else {
                t0 + h
            };
            ws.attempts += 1;
            ws.call_attempts += 1;

            let stages = tableau::stages(rhs, t0, t_new, y, h, ws.k1);
            let y_new = stages.y_new;
            let k7 = rhs.eval(t_new, &y_new);
            stats.rhs_evals += 6;
            let k: [S; STAGES] = [
                stages.k[0],
                stages.k[1],
                stages.k[2],
                stages.k[3],
                stages.k[4],
                stages.k[5],
                k7,
            ];

            let err = self.error_norm(h, y, &y_new, &k);
            // A non-finite k7 makes err non-finite (its error weight e₇ ≠ 0).
            let finite = err.is_finite() && y_new.is_finite();

            if finite && err <= T::one() {
                // Accepted.
                let h_new = control.after_accepted(ws, err, h, h_proposed, last);
                ws.facold = err.max(lit(1e-4));
                ws.last_rejected = false;
                ws.accepted += 1;
                stats.steps_accepted += 1;
                ws.h = Some(h_new);

                if ws.stiffness.due(ws.accepted) {
                    let fired = ws.stiffness.update(ws.accepted, t0, h, y, &k, &y_new);
                    if let (Some(h_lambda), Stiffness::Stop) = (fired, self.stiffness) {
                        return Err(Error::Stiff {
                            t: to_f64(t0),
                            h_lambda: to_f64(h_lambda),
                        });
                    }
                }

                ws.dense = Some(Contd5::new(t0, t_new, h, y, &y_new, &k));
                ws.k1 = k7;
                *y = y_new;
                *t = t_new;
                return Ok(());
            }

            // Rejected.
            let shrink = if finite {
                non_finite_at = None;
                control.facc1.min(err.powf(control.expo1) / control.safe)
            } else {
                non_finite_at = self.diagnose(t0, h, t_new, y, &y_new, &k)?;
                control.facc1
            };
            h /= shrink;
            ws.last_rejected = true;
            if ws.accepted >= 1 {
                ws.rejected += 1;
                stats.steps_rejected += 1;
            }
        }
    }

    fn has_dense_output(&self) -> bool {
        true
    }

    fn is_adaptive(&self) -> bool {
        true
    }

    /// Hairer's `CONTD5`: the fourth-order continuous extension over the last accepted
    /// step `[t_old, t_old + h]` (with a relative slack of 1e-12 at both ends).
    fn interpolate<S: OdeState<T>>(&self, ws: &Dopri5Workspace<T, S>, t: T) -> Option<S> {
        let d = ws.dense.as_ref()?;
        let slack = lit::<T>(1e-12) * d.t_old.abs().max(d.t_new.abs()).max(d.h);
        if !(t >= d.t_old - slack && t <= d.t_new + slack) {
            return None;
        }
        Some(d.at(t))
    }

    /// A workspace with the event scan's scratch sized for `events`.
    fn event_workspace<S, G>(&self, events: &G) -> Result<Dopri5Workspace<T, S>>
    where
        S: OdeState<T>,
        G: EventFunctions<T, S>,
    {
        let mut ws = Integrator::<T>::workspace::<S>(self)?;
        ws.events = EventScratch::sized(events.count(), events.samples());
        Ok(ws)
    }

    /// Events on Hairer's `CONTD5` (order 4), without right-hand-side evaluations; the
    /// bracket is at most `2ε·max(|t|, |h|)` wide (see [`crate::events`]).
    fn locate_event<S, F, G>(
        &self,
        ws: &mut Dopri5Workspace<T, S>,
        _rhs: &mut F,
        events: &mut G,
        _stats: &mut StepStats,
    ) -> Result<Option<Event<T, S>>>
    where
        S: OdeState<T>,
        F: RightHandSide<T, S>,
        G: EventFunctions<T, S>,
    {
        if !ws.events.is_ready() {
            return Err(not_an_event_workspace("dopri5"));
        }
        let Some(d) = ws.dense else {
            return Ok(None);
        };
        events::locate(
            &mut ws.events,
            |t| d.at(t),
            d.t_old,
            d.t_new,
            d.h,
            ws.accepted,
            events,
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::{Vector1, Vector2};

    #[test]
    fn defaults_are_hairers() {
        let d = Dopri5::default();
        assert_eq!(
            (d.safety, d.fac_min, d.fac_max, d.beta),
            (0.9, 0.2, 10.0, 0.04)
        );
        assert_eq!(d.max_steps(), 100_000);
        assert_eq!(d.uround(), None);
        assert_eq!(
            (d.stiffness(), d.stiffness_interval()),
            (Stiffness::Warn, 1000)
        );
        assert!(d.validate().is_ok());
        assert_eq!(Dopri5::new(1e-6, 1e-9).unwrap(), d);
    }

    #[test]
    fn bad_parameters_are_named() {
        let name_of = |e: Error| match e {
            Error::InvalidParameter { name, .. } => name,
            other => panic!("unexpected {other}"),
        };
        assert_eq!(
            name_of(Dopri5::new(-1.0, 1e-9).unwrap_err()),
            "integrator.rtol"
        );
        assert_eq!(
            name_of(Dopri5::new(1e-6, vec![1e-9, f64::NAN]).unwrap_err()),
            "integrator.atol[1]"
        );
        let d = Dopri5::default();
        assert_eq!(
            name_of(d.clone().with_max_step(0.0).unwrap_err()),
            "integrator.max_step"
        );
        assert_eq!(
            name_of(d.clone().with_initial_step(f64::NAN).unwrap_err()),
            "integrator.initial_step"
        );
        assert_eq!(
            name_of(d.clone().with_max_steps(0).unwrap_err()),
            "integrator.max_steps"
        );
        assert_eq!(
            name_of(d.clone().with_beta(0.5).unwrap_err()),
            "integrator.beta"
        );
        let bad = Dopri5 {
            fac_min: 2.0,
            ..Dopri5::default()
        };
        assert!(Integrator::<f64>::workspace::<Vector1<f64>>(&bad).is_err());
        assert_eq!(
            name_of(d.clone().with_step_ratios(2.0, 10.0).unwrap_err()),
            "integrator.fac_min"
        );
        assert_eq!(
            name_of(d.clone().with_uround(0.0).unwrap_err()),
            "integrator.uround"
        );
        assert_eq!(
            name_of(d.clone().with_stiffness(Stiffness::Stop, 0).unwrap_err()),
            "integrator.stiffness_interval"
        );
        // A pure relative tolerance is valid; a negative one is not.
        assert!(Dopri5::new(1e-6, 0.0).is_ok());
        assert_eq!(
            name_of(Dopri5::new(1e-6, -1e-9).unwrap_err()),
            "integrator.atol"
        );
    }

    #[test]
    fn hinit_is_hairers_formula() {
        // y' = -y, y0 = 1, rtol = atol = 1e-6: sk = 2e-6, ‖f0‖ = ‖y0‖ = 5e5 → h0 = 0.01;
        // the Euler probe gives f1 - f0 = 0.01 → der2 = 0.01/2e-6/0.01 = 5e5;
        // h1 = (0.01/5e5)^(1/5); h = min(100 h0, h1).
        let d = Dopri5::new(1e-6, 1e-6).unwrap();
        let mut stats = StepStats::default();
        let y = Vector1::new(1.0);
        let f0 = -y;
        let h = d.hinit(
            &mut |_t: f64, y: &Vector1<f64>| -y,
            0.0,
            &y,
            &f0,
            10.0,
            &mut stats,
        );
        let expected = (0.01_f64 / 5e5).powf(0.2);
        assert!((h - expected).abs() < 1e-12 * expected, "{h} vs {expected}");
        assert_eq!(stats.rhs_evals, 1);
        // Zero state: the fallback guess 1e-6 and h ≤ hmax.
        let y = Vector2::zeros();
        let h = d.hinit(
            &mut |_t: f64, y: &Vector2<f64>| *y,
            0.0,
            &y,
            &y,
            1e-7,
            &mut stats,
        );
        assert_eq!(h, 1e-7);
    }

    #[test]
    fn interpolation_is_none_before_any_step_and_outside_the_step() {
        let d = Dopri5::default();
        let mut ws = Integrator::<f64>::workspace::<Vector1<f64>>(&d).unwrap();
        assert!(d.interpolate(&ws, 0.0).is_none());
        let (mut t, mut y) = (0.0, Vector1::new(1.0));
        let mut stats = StepStats::default();
        let mut rhs = |_t: f64, y: &Vector1<f64>| -y;
        d.step(&mut ws, &mut rhs, &mut t, &mut y, 1.0, &mut stats)
            .unwrap();
        let (t_old, h) = ws.last_step().unwrap();
        assert_eq!((t_old, t_old + h), (0.0, t));
        assert_eq!(d.interpolate(&ws, 0.0), Some(Vector1::new(1.0)));
        assert!((d.interpolate(&ws, t).unwrap()[0] - y[0]).abs() < 1e-15);
        assert!(d.interpolate(&ws, -1e-3).is_none());
        assert!(d.interpolate(&ws, t * 1.001).is_none());
    }
}

//! The closed-loop simulator: plant + controller + disturbances + actuator, integrated
//! by any [`Integrator`], with the figures of merit of docs/method.md §9 accumulated at every step.
//!
//! Two controller modes:
//! * [`ControllerMode::Continuous`] — the controller state (the ISM integral) is
//!   integrated together with the plant as one [`Augmented`] state;
//! * [`ControllerMode::Sampled`] — the controller runs at period Ts with zero-order hold:
//!   at each sample it reads the plant, its state advances by one forward-Euler step
//!   (as a digital implementation does), and the plant is integrated smoothly between
//!   samples with the held input. This is the answer to sign switching collapsing an
//!   adaptive step size.
//!
//! All memory is allocated when [`Simulator::run`] starts; the loop allocates nothing.
//! Observers ([`Simulator::add_observer`]) see every recorded sample, once each; the
//! recorded trajectory is itself the built-in observer.

use core::cell::Cell;
use core::marker::PhantomData;
use std::io::Write;

use nalgebra::SVector;
use serde::{Deserialize, Serialize};

use crate::error::{Error, Result};
use crate::model::system::AffineSystem;
use crate::scalar::{to_f64, Scalar};
use crate::sim::actuator::Actuator;
use crate::sim::columns::{channel_name, csv_header, ColumnRole};
use crate::sim::controller::{ControlOutput, Controller, Exogenous};
use crate::sim::integrator::{Integrator, RightHandSide, StepStats};
use crate::sim::metrics::{Metrics, MetricsAccumulator};
use crate::sim::observer::Observer;
use crate::sim::signal::VectorSignal;
use crate::sim::state::{Augmented, OdeState};

mod filippov;

pub use filippov::Discontinuities;

/// The most samples a run records (the trajectory is allocated before the run starts).
pub const MAX_OUTPUT_SAMPLES: f64 = 1e8;

/// How the controller is executed.
///
/// In files: `{ type = "continuous" }` or `{ type = "sampled", period = 1e-4 }`; a key
/// the variant does not have is refused.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(
    tag = "type",
    rename_all = "snake_case",
    deny_unknown_fields,
    from = "ControllerModeFile<T>",
    bound(deserialize = "T: Deserialize<'de>")
)]
pub enum ControllerMode<T> {
    /// Evaluated inside every right-hand-side call; its state is integrated with the plant.
    #[default]
    Continuous,
    /// Sampled at `period` with zero-order hold.
    Sampled {
        /// Sample period Ts > 0.
        period: T,
    },
}

/// The file form of [`ControllerMode`]: every variant a table, so that serde refuses keys
/// a variant does not have.
#[derive(Deserialize)]
#[serde(tag = "type", rename_all = "snake_case", deny_unknown_fields)]
enum ControllerModeFile<T> {
    Continuous {},
    Sampled { period: T },
}

impl<T> From<ControllerModeFile<T>> for ControllerMode<T> {
    fn from(m: ControllerModeFile<T>) -> Self {
        match m {
            ControllerModeFile::Continuous {} => ControllerMode::Continuous,
            ControllerModeFile::Sampled { period } => ControllerMode::Sampled { period },
        }
    }
}

/// Run settings.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SimulationOptions<T> {
    /// Start time t0.
    pub start: T,
    /// End time T.
    pub end: T,
    /// Spacing of the recorded trajectory (metrics use every step regardless).
    pub output_interval: T,
    /// Continuous or sampled controller.
    pub mode: ControllerMode<T>,
    /// Input-to-command conversion and limit.
    pub actuator: Actuator<T>,
    /// Name of the actuator command column (FJR: `voltage`).
    pub command_name: String,
    /// Output weight ρ of the performance output z = (u0, ρ e) for the empirical L2 gain.
    pub output_weight: T,
    /// Stop the run when some |xᵢ| of the plant state exceeds this (divergence guard).
    #[serde(default)]
    pub state_bound: Option<T>,
    /// The treatment of the switching law's and the signals' jumps (docs/method.md §17).
    #[serde(default)]
    pub discontinuities: Discontinuities,
}

impl<T: Scalar> Default for SimulationOptions<T> {
    fn default() -> Self {
        SimulationOptions {
            start: T::zero(),
            end: T::one(),
            output_interval: crate::scalar::lit(1e-3),
            mode: ControllerMode::Continuous,
            actuator: Actuator::default(),
            command_name: "command".into(),
            output_weight: T::one(),
            state_bound: None,
            discontinuities: Discontinuities::Auto,
        }
    }
}

impl<T: Scalar> SimulationOptions<T> {
    /// Checks times, intervals, the sample period and the actuator.
    ///
    /// # Errors
    /// [`Error::InvalidParameter`] naming the setting and its valid range.
    pub fn validate(&self) -> Result<()> {
        let f = to_f64::<T>;
        crate::error::require_finite("simulation.start", f(self.start))?;
        crate::error::require_finite("simulation.end", f(self.end))?;
        if self.end <= self.start {
            return Err(Error::invalid(
                "simulation.end",
                f(self.end),
                format!("greater than simulation.start = {}", self.start),
            ));
        }
        crate::error::require_positive("simulation.output_interval", f(self.output_interval))?;
        let span = f(self.end) - f(self.start);
        if f(self.output_interval) > span {
            return Err(Error::invalid(
                "simulation.output_interval",
                f(self.output_interval),
                format!("at most the run length end − start = {span}"),
            ));
        }
        let samples = span / f(self.output_interval);
        if samples > MAX_OUTPUT_SAMPLES {
            return Err(Error::invalid(
                "simulation.output_interval",
                f(self.output_interval),
                format!(
                    "large enough that the run records at most {MAX_OUTPUT_SAMPLES:e} samples \
                     ({samples:.3e} requested): raise it or shorten the run"
                ),
            ));
        }
        if let ControllerMode::Sampled { period } = self.mode {
            crate::error::require_positive("simulation.mode.period", f(period))?;
            if matches!(
                self.discontinuities,
                Discontinuities::Events | Discontinuities::Filippov
            ) {
                return Err(Error::Config(format!(
                    "simulation.discontinuities = \"{}\" needs a continuous controller: a \
                     sampled controller holds its input between samples, so it has no \
                     switching events or sliding motion; use \"none\" or \"auto\", or \
                     mode = {{ type = \"continuous\" }}",
                    self.discontinuities.name()
                )));
            }
        }
        if self.discontinuities == Discontinuities::Filippov && self.actuator.saturate {
            return Err(Error::Config(
                "simulation.discontinuities = \"filippov\" with actuator.saturate = true: the \
                 limit makes the closed loop non-affine in the switching input, so the \
                 equivalent control is not defined; use \"events\" or \"none\", or \
                 saturate = false"
                    .into(),
            ));
        }
        crate::error::require_non_negative("simulation.output_weight", f(self.output_weight))?;
        if let Some(b) = self.state_bound {
            crate::error::require_positive("simulation.state_bound", f(b))?;
        }
        self.actuator.validate()
    }
}

/// One recorded instant of a run.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Sample<T: Scalar, const N: usize, const M: usize, const P: usize> {
    /// Time.
    pub t: T,
    /// Plant state.
    pub state: SVector<T, N>,
    /// Reference value.
    pub reference: T,
    /// Tracking error.
    pub error: SVector<T, N>,
    /// Sliding variable.
    pub sliding: SVector<T, M>,
    /// Nominal control u0.
    pub nominal: SVector<T, M>,
    /// Switching control u1.
    pub switching: SVector<T, M>,
    /// Input applied to the plant (after saturation).
    pub input: SVector<T, M>,
    /// Actuator command (after saturation).
    pub command: SVector<T, M>,
    /// Matched disturbance.
    pub matched: SVector<T, M>,
    /// Unmatched disturbance.
    pub unmatched: SVector<T, P>,
    /// The equivalent control u_eq (every channel on its surface), recorded by runs with
    /// Filippov sliding (docs/method.md §17.2).
    pub equivalent: Option<SVector<T, M>>,
}

impl<T: Scalar, const N: usize, const M: usize, const P: usize> Sample<T, N, M, P> {
    /// Appends the sample's values in the order of [`Run::columns`].
    pub fn push_values(&self, row: &mut Vec<f64>) {
        row.push(to_f64(self.t));
        row.extend(self.state.iter().map(|v| to_f64(*v)));
        row.push(to_f64(self.reference));
        row.extend(self.error.iter().map(|v| to_f64(*v)));
        for v in [
            &self.sliding,
            &self.nominal,
            &self.switching,
            &self.input,
            &self.command,
            &self.matched,
        ] {
            row.extend(v.iter().map(|v| to_f64(*v)));
        }
        row.extend(self.unmatched.iter().map(|v| to_f64(*v)));
        if let Some(u) = &self.equivalent {
            row.extend(u.iter().map(|v| to_f64(*v)));
        }
    }
}

/// Writes one CSV row of numbers (shortest round-trip form, exponent for the very small
/// and very large).
///
/// # Errors
/// Any I/O error of the writer.
pub fn write_csv_row<W: Write>(w: &mut W, row: &[f64]) -> std::io::Result<()> {
    for (i, v) in row.iter().enumerate() {
        if i > 0 {
            w.write_all(b",")?;
        }
        write!(w, "{}", fmt_value(*v))?;
    }
    w.write_all(b"\n")
}

/// The outcome of a run: the trajectory on the output grid and the figures of merit.
#[derive(Clone, Debug)]
pub struct Run<T: Scalar, const N: usize, const M: usize, const P: usize> {
    /// The controller's name.
    pub controller: String,
    /// Column names of [`Run::write_csv`], in order (unique, [`crate::sim::columns`]).
    pub columns: Vec<String>,
    /// What each column holds, in the same order.
    pub roles: Vec<ColumnRole>,
    /// The recorded samples.
    pub trajectory: Vec<Sample<T, N, M, P>>,
    /// Figures of merit over the part of the run that was simulated.
    pub metrics: Metrics,
    /// Why the run stopped early, if it did; the trajectory and metrics then cover
    /// [start, time of failure].
    pub failure: Option<Error>,
}

fn fmt_value(v: f64) -> String {
    let a = v.abs();
    if a == 0.0 || (1e-4..1e15).contains(&a) {
        format!("{v}")
    } else {
        format!("{v:e}")
    }
}

impl<T: Scalar, const N: usize, const M: usize, const P: usize> Run<T, N, M, P> {
    /// Writes the trajectory as CSV with a header row of [`Run::columns`].
    ///
    /// # Errors
    /// Any I/O error of the writer.
    pub fn write_csv<W: Write>(&self, mut w: W) -> std::io::Result<()> {
        writeln!(w, "{}", csv_header(&self.columns))?;
        let mut row: Vec<f64> = Vec::with_capacity(self.columns.len());
        for s in &self.trajectory {
            row.clear();
            s.push_values(&mut row);
            write_csv_row(&mut w, &row)?;
        }
        Ok(())
    }

    /// `Ok(self)` when the run reached its end time, the failure otherwise.
    ///
    /// # Errors
    /// The error that stopped the run.
    pub fn completed(self) -> Result<Self> {
        match self.failure {
            None => Ok(self),
            Some(e) => Err(e),
        }
    }
}

/// Memory of one run, allocated by [`Simulator::prepare`] before it starts.
#[derive(Clone)]
pub struct RunBuffers<T: Scalar, const N: usize, const M: usize, const P: usize> {
    /// The recorded samples (capacity for the whole output grid): the built-in
    /// [`Observer`] of the run.
    pub trajectory: Vec<Sample<T, N, M, P>>,
    /// The figures of merit so far.
    pub metrics: MetricsAccumulator<T, N, M>,
    /// Integration counts so far.
    pub stats: StepStats,
}

/// The closed-loop simulator; configure with the builder methods, then [`Simulator::run`].
///
/// ```
/// # use ismh::*;
/// # use nalgebra::{SMatrix, SVector, Vector1, Vector2};
/// // A double integrator regulated by a PD controller, integrated by a tiny Euler.
/// struct Plant;
/// impl AffineSystem<f64, 2, 1, 1> for Plant {
///     fn drift(&self, x: &SVector<f64, 2>, _: f64) -> SVector<f64, 2> { Vector2::new(x[1], 0.0) }
///     fn input_matrix(&self, _: &SVector<f64, 2>, _: f64) -> SMatrix<f64, 2, 1> { Vector2::new(0.0, 1.0) }
///     fn unmatched_matrix(&self, _: &SVector<f64, 2>, _: f64) -> SMatrix<f64, 2, 1> { Vector2::new(1.0, 0.0) }
/// }
/// struct Pd;
/// impl Controller<f64, 2, 1, 1> for Pd {
///     type State = SVector<f64, 0>;
///     type TimeTerms = ();
///     fn time_terms(&self, _: f64) {}
///     fn name(&self) -> &str { "pd" }
///     type Context = ();
///     fn start(&self, _: f64, _: &SVector<f64, 2>, _: &Exogenous<f64, 1, 1>) -> ((), Self::State) {
///         ((), SVector::zeros())
///     }
///     fn evaluate_with(&self, _: &(), _: f64, _: &(), x: &SVector<f64, 2>, _: &Self::State,
///         _: &Exogenous<f64, 1, 1>) -> (ControlOutput<f64, 2, 1>, Self::State) {
///         let u = Vector1::new(-4.0 * x[0] - 4.0 * x[1]);
///         (ControlOutput { input: u, nominal: u, switching: Vector1::zeros(), sliding: Vector1::zeros(),
///                          error: -x, reference: 0.0 }, SVector::zeros())
///     }
/// }
/// struct Euler(f64);
/// impl Integrator<f64> for Euler {
///     type Workspace<S: OdeState<f64>> = ();
///     fn name(&self) -> &'static str { "euler" }
///     fn order(&self) -> u32 { 1 }
///     fn workspace<S: OdeState<f64>>(&self) -> Result<()> { Ok(()) }
///     fn restart<S: OdeState<f64>>(&self, _: &mut ()) {}
///     fn step_from<S: OdeState<f64>, F: RightHandSide<f64, S>>(&self, _: &mut (), f: &mut F,
///         first: Option<&S>, t: &mut f64, y: &mut S, t_end: f64, stats: &mut StepStats)
///         -> Result<()> {
///         let last = t_end - *t <= self.0 * (1.0 + 1e-9); // land exactly on t_end
///         let h = if last { t_end - *t } else { self.0 };
///         let slope = first.copied().unwrap_or_else(|| f.eval(*t, y));
///         *y = y.add_scaled(h, &slope);
///         *t = if last { t_end } else { *t + h };
///         stats.rhs_evals += 1; stats.steps_accepted += 1; Ok(())
///     }
/// }
/// let run = Simulator::new(Plant, Pd, Euler(1e-3), [Zero {}], [Zero {}])
///     .initial_state(Vector2::new(1.0, 0.0))
///     .horizon(0.0, 10.0)
///     .run()
///     .unwrap();
/// assert!(run.trajectory.last().unwrap().state.norm() < 1e-2);
/// assert_eq!(run.metrics.stats.steps_accepted, 10_000);
/// ```
pub struct Simulator<T, Pl, C, I, Wm, Wu, const N: usize, const M: usize, const P: usize>
where
    T: Scalar,
{
    /// The plant.
    pub plant: Pl,
    /// The controller.
    pub controller: C,
    /// The integrator.
    pub integrator: I,
    /// The matched disturbance w_m.
    pub matched: Wm,
    /// The unmatched disturbance w_u.
    pub unmatched: Wu,
    /// The plant state at the start time.
    pub initial_state: SVector<T, N>,
    /// Run settings.
    pub options: SimulationOptions<T>,
    observers: Vec<SampleObserver<T, N, M, P>>,
    _dims: PhantomData<([T; M], [T; P])>,
}

/// An observer of a run's recorded samples, as [`Simulator::add_observer`] keeps it.
pub type SampleObserver<T, const N: usize, const M: usize, const P: usize> =
    Box<dyn Observer<Sample<T, N, M, P>> + Send>;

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
    /// A simulator with default options (t ∈ [0, 1], output every 1 ms, continuous
    /// controller, unit actuator, x(0) = 0).
    pub fn new(plant: Pl, controller: C, integrator: I, matched: Wm, unmatched: Wu) -> Self {
        Simulator {
            plant,
            controller,
            integrator,
            matched,
            unmatched,
            initial_state: SVector::zeros(),
            options: SimulationOptions::default(),
            observers: Vec::new(),
            _dims: PhantomData,
        }
    }

    /// Adds an observer of every run: told [start, end] when a run starts, then given
    /// each recorded output sample with its simulated time (one dynamic call per output
    /// sample, none per step), then told the run's end — also when it fails. Observers
    /// are called in the order they were added, after the trajectory is recorded.
    pub fn add_observer(
        mut self,
        observer: impl Observer<Sample<T, N, M, P>> + Send + 'static,
    ) -> Self {
        self.observers.push(Box::new(observer));
        self
    }

    /// Sets the initial plant state.
    pub fn initial_state(mut self, x0: SVector<T, N>) -> Self {
        self.initial_state = x0;
        self
    }

    /// Sets the time interval [start, end].
    pub fn horizon(mut self, start: T, end: T) -> Self {
        self.options.start = start;
        self.options.end = end;
        self
    }

    /// Sets the spacing of the recorded trajectory.
    pub fn output_interval(mut self, dt: T) -> Self {
        self.options.output_interval = dt;
        self
    }

    /// Sets the controller mode.
    pub fn mode(mut self, mode: ControllerMode<T>) -> Self {
        self.options.mode = mode;
        self
    }

    /// Sets the actuator and the name of its command.
    pub fn actuator(mut self, actuator: Actuator<T>, command_name: &str) -> Self {
        self.options.actuator = actuator;
        self.options.command_name = command_name.into();
        self
    }

    /// Sets the output weight ρ of z = (u0, ρ e).
    pub fn output_weight(mut self, rho: T) -> Self {
        self.options.output_weight = rho;
        self
    }

    /// Replaces all options at once.
    pub fn options(mut self, options: SimulationOptions<T>) -> Self {
        self.options = options;
        self
    }

    /// Column names of the trajectory file: every signal under the name its plant,
    /// controller or actuator gives it, made unique by the rule of
    /// [`crate::sim::columns`] (a clash is qualified by its role: `torque`,
    /// `actuator_torque`).
    pub fn columns(&self) -> Vec<String> {
        crate::sim::columns::unique_columns(&self.labelled_columns())
    }

    /// What each column of [`Simulator::columns`] holds, in the same order.
    pub fn column_roles(&self) -> Vec<ColumnRole> {
        self.labelled_columns()
            .into_iter()
            .map(|(r, _)| r)
            .collect()
    }

    /// The columns' roles and the names their plugins give them, before the uniqueness
    /// rule.
    fn labelled_columns(&self) -> Vec<(ColumnRole, String)> {
        use ColumnRole as R;
        let fixed = |role: ColumnRole, base: &str, k: usize| -> Vec<(ColumnRole, String)> {
            (0..k).map(|i| (role, channel_name(base, i, k))).collect()
        };
        let mut c = vec![(R::Time, "t".to_string())];
        c.extend((0..N).map(|i| (R::State, self.plant.state_name(i))));
        c.push((R::Reference, self.controller.reference_name()));
        c.extend((0..N).map(|i| (R::Error, self.controller.error_name(i))));
        c.extend((0..M).map(|i| (R::Sliding, self.controller.sliding_name(i))));
        c.extend(fixed(R::Nominal, "u0", M));
        c.extend(fixed(R::Switching, "u1", M));
        c.extend((0..M).map(|i| (R::Input, self.plant.input_name(i))));
        c.extend(fixed(R::Command, &self.options.command_name, M));
        c.extend((0..M).map(|i| (R::Matched, self.plant.matched_name(i))));
        c.extend((0..P).map(|i| (R::Unmatched, self.plant.unmatched_name(i))));
        if self.records_equivalent() {
            c.extend(fixed(R::Equivalent, "u_eq", M));
        }
        c
    }

    /// The discontinuity treatment the run gets (docs/method.md §17): the option with
    /// `auto` resolved for the integrator and the controller mode.
    pub fn discontinuities(&self) -> Discontinuities {
        self.options.discontinuities.resolve(
            self.integrator.is_adaptive(),
            matches!(self.options.mode, ControllerMode::Sampled { .. }),
        )
    }

    /// Whether the trajectory has the `u_eq` columns: Filippov sliding of a discontinuous
    /// law.
    fn records_equivalent(&self) -> bool {
        self.discontinuities() == Discontinuities::Filippov
            && self
                .controller
                .switching_law()
                .is_some_and(|l| l.is_discontinuous())
    }

    /// Checks the set-up without allocating or integrating: the options, the initial
    /// state, and that an implicit switching law runs sampled at its own period.
    ///
    /// # Errors
    /// The first invalid setting, named.
    pub fn validate(&self) -> Result<()> {
        self.options.validate()?;
        self.check_implicit_law()?;
        if self.controller.state_rate_jumps()
            && self.integrator.is_adaptive()
            && matches!(self.options.mode, ControllerMode::Continuous)
        {
            return Err(Error::Config(format!(
                "controller `{}` has a switching law whose state rate jumps (super-twisting: \
                 v̇ = −k₂ sgn s at every crossing of s = 0, crossings that accumulate in \
                 finite time where s and ṡ reach zero, docs/method.md §19), and an adaptive \
                 integrator's steps collapse there (the Filippov solver of §17 handles the \
                 first-order laws only): set integrator = {{ type = \"rk4\", step = … }}, \
                 a fixed step with which sup |s| is O(h²)",
                self.controller.name()
            )));
        }
        if !self.initial_state.iter().all(|v| v.is_finite()) {
            return Err(Error::Config(format!(
                "initial state {:?} has a non-finite component",
                self.initial_state.as_slice()
            )));
        }
        Ok(())
    }

    /// An implicit switching law (docs/method.md §15.4) predicts one sample ahead: it
    /// needs the sampled mode with its own period.
    fn check_implicit_law(&self) -> Result<()> {
        if self
            .controller
            .switching_law()
            .is_some_and(|l| l.super_twisting().is_some())
        {
            return Err(Error::Config(format!(
                "controller `{}` was built with the super-twisting law as a memoryless law: \
                 build it with the law's state (IsmHinfTracker::with_switching with \
                 SwitchingLaw::super_twisting, docs/method.md §19)",
                self.controller.name()
            )));
        }
        let Some(period) = self
            .controller
            .switching_law()
            .and_then(|l| l.implicit_period())
        else {
            return Ok(());
        };
        let matches = match self.options.mode {
            ControllerMode::Sampled { period: sampled } => {
                (sampled - period).abs() <= crate::scalar::lit::<T>(1e-9) * sampled.abs()
            }
            ControllerMode::Continuous => false,
        };
        if matches {
            return Ok(());
        }
        let period = to_f64(period);
        Err(Error::invalid(
            "switching.period",
            period,
            format!(
                "the sampling period of the controller: an implicit law predicts the surface \
                 one sample ahead, so it needs simulation.mode = {{ type = \"sampled\", \
                 period = {} }} (or the explicit law for a continuous controller)",
                crate::error::readable(period)
            ),
        ))
    }

    /// Runs the simulation; a run-time failure is an error.
    ///
    /// # Errors
    /// Invalid options, or the failure that stopped the run.
    pub fn run(&mut self) -> Result<Run<T, N, M, P>> {
        self.run_keeping_partial()?.completed()
    }

    /// Runs the simulation and keeps what was computed when it fails: the result's
    /// `failure` says why and when.
    ///
    /// # Errors
    /// Only set-up errors (invalid options, integrator configuration).
    pub fn run_keeping_partial(&mut self) -> Result<Run<T, N, M, P>> {
        let mut buffers = self.prepare()?;
        let outcome = self.execute(&mut buffers);
        Ok(Run {
            controller: self.controller.name().to_string(),
            columns: self.columns(),
            roles: self.column_roles(),
            metrics: buffers.metrics.finish(buffers.stats),
            trajectory: buffers.trajectory,
            failure: outcome.err(),
        })
    }

    /// Validates the options and allocates everything a run needs. Together with
    /// [`Simulator::execute`] this is [`Simulator::run_keeping_partial`], split so that
    /// the allocation-free part can be measured on its own.
    ///
    /// # Errors
    /// Invalid options or a non-finite initial state.
    pub fn prepare(&self) -> Result<RunBuffers<T, N, M, P>> {
        self.validate()?;
        let opts = &self.options;
        let span = to_f64(opts.end - opts.start);
        let n_outputs = (span / to_f64(opts.output_interval) + 1e-9).floor() as usize + 2;
        Ok(RunBuffers {
            trajectory: Vec::with_capacity(n_outputs),
            metrics: MetricsAccumulator::new(opts.start, opts.actuator.limit, opts.output_weight),
            stats: StepStats::default(),
        })
    }

    /// The simulator as a run that can be repeated without allocating: the buffers are
    /// made once ([`Simulator::prepare`]) and each call integrates the whole horizon
    /// again from the initial state ([`Simulator::execute`] into fresh buffers of the
    /// same capacity), returning the run's figures of merit. This is what a benchmark of
    /// a closed loop times:
    ///
    /// ```ignore
    /// let mut run = simulator.into_repeatable()?;
    /// c.bench_function("my_loop/1s", |b| b.iter(|| run()));   // criterion
    /// ```
    ///
    /// # Errors
    /// Those of [`Simulator::prepare`]; each call returns the failure that stopped the
    /// run, if one did.
    pub fn into_repeatable(mut self) -> Result<impl FnMut() -> Result<Metrics>> {
        let mut buffers = self.prepare()?;
        let start = self.options.start;
        let (limit, weight) = (self.options.actuator.limit, self.options.output_weight);
        Ok(move || {
            buffers.trajectory.clear();
            buffers.metrics = MetricsAccumulator::new(start, limit, weight);
            buffers.stats = StepStats::default();
            self.execute(&mut buffers)?;
            Ok(buffers.metrics.finish(buffers.stats))
        })
    }

    /// Runs the simulation into buffers from [`Simulator::prepare`]. Allocates nothing
    /// unless it fails (the error message is allocated).
    ///
    /// # Errors
    /// The failure that stopped the run; the buffers hold everything up to it.
    pub fn execute(&mut self, buffers: &mut RunBuffers<T, N, M, P>) -> Result<()> {
        let mut observers = core::mem::take(&mut self.observers);
        let (start, end) = (to_f64(self.options.start), to_f64(self.options.end));
        for o in observers.iter_mut() {
            o.observe_init(start, end);
        }
        let outcome = self.execute_inner(buffers, &mut observers);
        for o in observers.iter_mut() {
            o.observe_final();
        }
        self.observers = observers;
        outcome
    }

    fn execute_inner(
        &self,
        buffers: &mut RunBuffers<T, N, M, P>,
        observers: &mut [SampleObserver<T, N, M, P>],
    ) -> Result<()> {
        let opts = &self.options;
        let mut recorder = Recorder {
            observers,
            trajectory: &mut buffers.trajectory,
            metrics: &mut buffers.metrics,
            t0: opts.start,
            dt: opts.output_interval,
            next_output: 0,
            next_time: output_time(opts.start, opts.output_interval, 0, opts.end),
            end: opts.end,
            done: false,
        };
        let t0 = opts.start;
        let exo0 = exogenous(&self.matched, &self.unmatched, t0, true);
        let (context, state0) = self.controller.start(t0, &self.initial_state, &exo0);
        let stats = &mut buffers.stats;
        match self.options.mode {
            ControllerMode::Continuous => {
                self.run_continuous(&context, state0, &mut recorder, stats)
            }
            ControllerMode::Sampled { period } => {
                self.run_sampled(&context, state0, period, &mut recorder, stats)
            }
        }
    }

    fn run_continuous(
        &self,
        context: &C::Context,
        state0: C::State,
        rec: &mut Recorder<'_, T, N, M, P>,
        stats: &mut StepStats,
    ) -> Result<()> {
        let Simulator {
            plant,
            controller,
            integrator,
            matched,
            unmatched,
            options,
            ..
        } = self;
        let actuator = &options.actuator;
        let bound = options.state_bound;
        let names = |i: usize| plant.state_name(i);
        let closed_loop = ClosedLoop {
            plant,
            controller,
            context,
            actuator,
            matched,
            unmatched,
            with_rate: controller.reads_unmatched_rate(),
            time_at: Cell::new(None),
        };
        let treatment = self.discontinuities();
        if treatment != Discontinuities::None {
            return self.run_event_driven(&closed_loop, state0, treatment, rec, stats);
        }
        let observe = |e: &Evaluation<T, C::State, N, M, P>| e.observed(actuator, bound, &names);
        let mut workspace = integrator.workspace::<Augmented<SVector<T, N>, C::State>>()?;
        let mut t = options.start;
        let mut y = Augmented {
            plant: self.initial_state,
            controller: state0,
        };
        let mut stages = Stages {
            lp: &closed_loop,
            cache: None,
        };
        let e = closed_loop.evaluate_cached(&mut stages.cache, t, &y);
        let first = observe(&e)?;
        rec.step(&first);
        rec.output_due(&first);
        // The step-end evaluation gives the next step's first stage f(t, y).
        let mut derivative = closed_loop.derivative(t, &y, &e.exo, &e.out, e.rate);
        let dense = integrator.has_dense_output();
        while t < options.end {
            let target = if dense {
                options.end
            } else {
                rec.next_output_time().min(options.end)
            };
            integrator
                .step_from(
                    &mut workspace,
                    &mut stages,
                    Some(&derivative),
                    &mut t,
                    &mut y,
                    target,
                    stats,
                )
                .map_err(|e| stopped(e, t, &y.plant))?;
            let e = closed_loop.evaluate_cached(&mut stages.cache, t, &y);
            // Built in place and checked by reference (no checked copy passed through a
            // `Result`); its applied input also gives the next step's first stage.
            let now = e.observation(actuator);
            now.check(bound, &names)?;
            derivative = closed_loop.dynamics(t, &y, &e.exo, &now.input, e.rate);
            rec.step(&now);
            if dense {
                rec.interpolated_outputs(integrator, &workspace, t, |tk, yk| {
                    observe(&closed_loop.evaluate(tk, yk))
                })?;
            }
            rec.output_due(&now);
        }
        Ok(())
    }

    fn run_sampled(
        &self,
        context: &C::Context,
        mut state: C::State,
        period: T,
        rec: &mut Recorder<'_, T, N, M, P>,
        stats: &mut StepStats,
    ) -> Result<()> {
        let Simulator {
            plant,
            controller,
            integrator,
            matched,
            unmatched,
            options,
            ..
        } = self;
        let actuator = &options.actuator;
        let bound = options.state_bound;
        let names = |i: usize| plant.state_name(i);
        let with_rate = controller.reads_unmatched_rate();
        let mut workspace = integrator.workspace::<SVector<T, N>>()?;
        let dense = integrator.has_dense_output();
        let (t0, end) = (options.start, options.end);
        let mut x = self.initial_state;
        let mut t = t0;
        let mut k: u64 = 0;
        // The controller sampled at (t, x) with its state: the checked observation and the
        // state's rate.
        let sample_at = |t: T, x: &SVector<T, N>, state: &C::State| {
            let exo = exogenous(matched, unmatched, t, with_rate);
            let (out, rate) = controller.evaluate(context, t, x, state, &exo);
            let (input, command) = actuator.apply(&out.input);
            let o = Observation {
                t,
                state: *x,
                out,
                input,
                command,
                exo,
                equivalent: None,
            };
            o.check(bound, &names).map(|()| (o, rate))
        };
        while t < end {
            // Controller sample at t_k: compute and hold.
            let (now, rate) = sample_at(t, &x, &state)?;
            let (held, input, command) = (now.out, now.input, now.command);
            // At k > 0 this repeats the instant t with the new command: the jump counts
            // in the command variation, nothing in the integrals.
            rec.step(&now);
            rec.output_due(&now);
            k += 1;
            let next_sample = (t0 + period * crate::scalar::lit(k as f64)).min(end);
            let held_state = state;
            state = state.add_scaled(next_sample - t, &rate);
            integrator.restart(&mut workspace);
            let mut rhs = |tau: T, x: &SVector<T, N>| {
                let w = exogenous(matched, unmatched, tau, false);
                plant.dynamics(x, tau, &input, &w.matched, &w.unmatched)
            };
            // Between samples only the plant moves; diagnostics use the held control, and
            // the controller state on the line of its Euler update (what the controller
            // would read if it sampled at τ).
            let sample_time = t;
            let observe = |tau: T, x: &SVector<T, N>| {
                let w = exogenous(matched, unmatched, tau, with_rate);
                let between = held_state.add_scaled(tau - sample_time, &rate);
                let (out, _) = controller.evaluate(context, tau, x, &between, &w);
                let o = Observation {
                    t: tau,
                    state: *x,
                    out: ControlOutput {
                        input: held.input,
                        nominal: held.nominal,
                        switching: held.switching,
                        ..out
                    },
                    input,
                    command,
                    exo: w,
                    equivalent: None,
                };
                o.check(bound, &names).map(|()| o)
            };
            while t < next_sample {
                let target = if dense {
                    next_sample
                } else {
                    rec.next_output_time().min(next_sample)
                };
                integrator
                    .step(&mut workspace, &mut rhs, &mut t, &mut x, target, stats)
                    .map_err(|e| stopped(e, t, &x))?;
                let now = observe(t, &x)?;
                rec.step(&now);
                if dense {
                    rec.interpolated_outputs(integrator, &workspace, t, observe)?;
                }
                if t < next_sample {
                    rec.output_due(&now);
                }
            }
            t = next_sample;
        }
        // The final instant: the state reached at the end with the state of the last sample.
        let (last, _) = sample_at(t, &x, &state)?;
        rec.output_due(&last);
        Ok(())
    }
}

/// The disturbances at `t`; ẇ_u only when the controller reads it (zero otherwise).
#[inline(always)]
fn exogenous<T: Scalar, Wm, Wu, const M: usize, const P: usize>(
    matched: &Wm,
    unmatched: &Wu,
    t: T,
    with_rate: bool,
) -> Exogenous<T, M, P>
where
    Wm: VectorSignal<T, M>,
    Wu: VectorSignal<T, P>,
{
    Exogenous {
        matched: matched.value(t),
        unmatched: unmatched.value(t),
        unmatched_rate: if with_rate {
            unmatched.derivative(t)
        } else {
            SVector::zeros()
        },
    }
}

/// The continuous closed loop as the integrator evaluates it: disturbances, controller
/// (with its integral state), actuator and plant.
///
/// The disturbances and the controller's time terms are evaluated once per distinct time
/// (RK4's two midpoint stages, a step's last stage and its end share one), with
/// bit-identical results; the evaluation at a step's end also gives the next step's
/// first stage ([`Integrator::step_from`]).
struct ClosedLoop<'a, T, Pl, C, Wm, Wu, const N: usize, const M: usize, const P: usize>
where
    T: Scalar,
    C: Controller<T, N, M, P>,
{
    plant: &'a Pl,
    controller: &'a C,
    /// The run's context from [`Controller::start`].
    context: &'a C::Context,
    actuator: &'a Actuator<T>,
    matched: &'a Wm,
    unmatched: &'a Wu,
    with_rate: bool,
    time_at: Cell<Option<TimeEvaluation<T, C::TimeTerms, M, P>>>,
}

impl<T, Pl, C, Wm, Wu, const N: usize, const M: usize, const P: usize>
    ClosedLoop<'_, T, Pl, C, Wm, Wu, N, M, P>
where
    T: Scalar,
    Pl: AffineSystem<T, N, M, P>,
    C: Controller<T, N, M, P>,
    Wm: VectorSignal<T, M>,
    Wu: VectorSignal<T, P>,
{
    /// The disturbances and the controller's time terms at t, from `cache` when it holds
    /// t, else formed into it.
    #[inline(always)]
    fn time_evaluation<'c>(
        &self,
        cache: &'c mut TimeCache<T, C::TimeTerms, M, P>,
        t: T,
    ) -> &'c TimeEvaluation<T, C::TimeTerms, M, P> {
        if !matches!(cache, Some(e) if e.t == t) {
            *cache = None;
        }
        cache.get_or_insert_with(|| TimeEvaluation {
            t,
            exo: exogenous(self.matched, self.unmatched, t, self.with_rate),
            terms: self.controller.time_terms(t),
        })
    }

    /// `f` with the loop's own cache of the time terms, taken out of its `Cell` and put
    /// back afterwards.
    #[inline(always)]
    fn with_own_cache<R>(&self, f: impl FnOnce(&mut TimeCache<T, C::TimeTerms, M, P>) -> R) -> R {
        let mut cache = self.time_at.take();
        let found = f(&mut cache);
        self.time_at.set(cache);
        found
    }

    /// The disturbances and the controller's time terms at t, through the loop's own cache.
    #[inline(always)]
    fn at_time(&self, t: T) -> (Exogenous<T, M, P>, C::TimeTerms) {
        self.with_own_cache(|cache| {
            let e = self.time_evaluation(cache, t);
            (e.exo, e.terms)
        })
    }

    /// The controller at (t, y), with the time terms from `cache`.
    #[inline(always)]
    fn evaluate_cached(
        &self,
        cache: &mut TimeCache<T, C::TimeTerms, M, P>,
        t: T,
        y: &LoopState<T, C::State, N>,
    ) -> Evaluation<T, C::State, N, M, P> {
        let e = self.time_evaluation(cache, t);
        let (out, rate) = self.controller.evaluate_with(
            self.context,
            t,
            &e.terms,
            &y.plant,
            &y.controller,
            &e.exo,
        );
        Evaluation {
            t,
            y: *y,
            exo: e.exo,
            out,
            rate,
        }
    }

    /// The controller at (t, y).
    #[inline(always)]
    fn evaluate(&self, t: T, y: &LoopState<T, C::State, N>) -> Evaluation<T, C::State, N, M, P> {
        self.with_own_cache(|cache| self.evaluate_cached(cache, t, y))
    }

    /// ẏ from the controller's output at (t, y).
    #[inline(always)]
    fn derivative(
        &self,
        t: T,
        y: &LoopState<T, C::State, N>,
        exo: &Exogenous<T, M, P>,
        out: &ControlOutput<T, N, M>,
        rate: C::State,
    ) -> LoopState<T, C::State, N> {
        let (u, _) = self.actuator.apply(&out.input);
        self.dynamics(t, y, exo, &u, rate)
    }

    /// ẏ at (t, y) from the input `u` the actuator applies and the controller state's rate.
    #[inline(always)]
    fn dynamics(
        &self,
        t: T,
        y: &LoopState<T, C::State, N>,
        exo: &Exogenous<T, M, P>,
        u: &SVector<T, M>,
        rate: C::State,
    ) -> LoopState<T, C::State, N> {
        Augmented {
            plant: self
                .plant
                .dynamics(&y.plant, t, u, &exo.matched, &exo.unmatched),
            controller: rate,
        }
    }
}

/// The closed loop as a continuous run's integrator evaluates it: the loop with a cache of
/// the time terms held by value, so that a stage reads them in place.
struct Stages<'l, 'a, T, Pl, C, Wm, Wu, const N: usize, const M: usize, const P: usize>
where
    T: Scalar,
    C: Controller<T, N, M, P>,
{
    lp: &'l ClosedLoop<'a, T, Pl, C, Wm, Wu, N, M, P>,
    cache: TimeCache<T, C::TimeTerms, M, P>,
}

impl<T, Pl, C, Wm, Wu, const N: usize, const M: usize, const P: usize>
    RightHandSide<T, LoopState<T, C::State, N>> for Stages<'_, '_, T, Pl, C, Wm, Wu, N, M, P>
where
    T: Scalar,
    Pl: AffineSystem<T, N, M, P>,
    C: Controller<T, N, M, P>,
    Wm: VectorSignal<T, M>,
    Wu: VectorSignal<T, P>,
{
    #[inline(always)]
    fn eval(&mut self, t: T, y: &LoopState<T, C::State, N>) -> LoopState<T, C::State, N> {
        let e = self.lp.evaluate_cached(&mut self.cache, t, y);
        self.lp.derivative(t, y, &e.exo, &e.out, e.rate)
    }
}

/// The disturbances and time terms of the last distinct time a run evaluated.
type TimeCache<T, R, const M: usize, const P: usize> = Option<TimeEvaluation<T, R, M, P>>;

/// What a continuous run evaluates once per distinct time.
#[derive(Clone, Copy)]
struct TimeEvaluation<T: Scalar, R, const M: usize, const P: usize> {
    t: T,
    exo: Exogenous<T, M, P>,
    terms: R,
}

/// The state a continuous run integrates: the plant's and the controller's.
type LoopState<T, S, const N: usize> = Augmented<SVector<T, N>, S>;

/// One controller evaluation of a continuous run at the point (t, y).
#[derive(Clone, Copy)]
struct Evaluation<T: Scalar, S, const N: usize, const M: usize, const P: usize> {
    t: T,
    y: Augmented<SVector<T, N>, S>,
    exo: Exogenous<T, M, P>,
    out: ControlOutput<T, N, M>,
    rate: S,
}

impl<T: Scalar, S, const N: usize, const M: usize, const P: usize> Evaluation<T, S, N, M, P> {
    /// The observation of the loop at this evaluation, checked.
    #[inline(always)]
    fn observed(
        &self,
        actuator: &Actuator<T>,
        bound: Option<T>,
        names: &dyn Fn(usize) -> String,
    ) -> Result<Observation<T, N, M, P>> {
        let o = self.observation(actuator);
        o.check(bound, names).map(|()| o)
    }

    /// The observation of the loop at this evaluation, unchecked.
    #[inline(always)]
    fn observation(&self, actuator: &Actuator<T>) -> Observation<T, N, M, P> {
        let (input, command) = actuator.apply(&self.out.input);
        Observation {
            t: self.t,
            state: self.y.plant,
            out: self.out,
            input,
            command,
            exo: self.exo,
            equivalent: None,
        }
    }
}

/// The closed loop at one instant, as the figures of merit read it; becomes a [`Sample`]
/// only at output times.
#[derive(Clone, Copy)]
struct Observation<T: Scalar, const N: usize, const M: usize, const P: usize> {
    t: T,
    state: SVector<T, N>,
    out: ControlOutput<T, N, M>,
    input: SVector<T, M>,
    command: SVector<T, M>,
    exo: Exogenous<T, M, P>,
    equivalent: Option<SVector<T, M>>,
}

impl<T: Scalar, const N: usize, const M: usize, const P: usize> Observation<T, N, M, P> {
    /// The recorded sample.
    #[inline]
    fn sample(&self) -> Sample<T, N, M, P> {
        Sample {
            t: self.t,
            state: self.state,
            reference: self.out.reference,
            error: self.out.error,
            sliding: self.out.sliding,
            nominal: self.out.nominal,
            switching: self.out.switching,
            input: self.input,
            command: self.command,
            matched: self.exo.matched,
            unmatched: self.exo.unmatched,
            equivalent: self.equivalent,
        }
    }

    /// Rejects a state outside the bound and any non-finite recorded quantity: the test
    /// inline (it runs at every step), the error formed out of line.
    #[inline(always)]
    fn check(&self, bound: Option<T>, names: &dyn Fn(usize) -> String) -> Result<()> {
        let finite = |v: &[T]| v.iter().all(|x| x.is_finite());
        let within = bound.is_none_or(|b| !self.state.iter().any(|v| v.abs() > b));
        if within
            && finite(self.state.as_slice())
            && finite(self.input.as_slice())
            && finite(self.command.as_slice())
            && finite(self.out.sliding.as_slice())
            && finite(self.out.error.as_slice())
        {
            return Ok(());
        }
        self.rejection(bound, names)
    }

    /// The error of [`Observation::check`] for an observation it does not pass.
    #[cold]
    #[inline(never)]
    fn rejection(&self, bound: Option<T>, names: &dyn Fn(usize) -> String) -> Result<()> {
        if let Some(b) = bound {
            if let Some((i, v)) = self.state.iter().enumerate().find(|(_, v)| v.abs() > b) {
                return Err(Error::BoundExceeded {
                    t: to_f64(self.t),
                    what: names(i),
                    value: to_f64(*v),
                    bound: to_f64(b),
                    state: state_text(&self.state),
                });
            }
        }
        let finite = |v: &[T]| v.iter().all(|x| x.is_finite());
        let what = if !finite(self.state.as_slice()) {
            "plant state"
        } else if !finite(self.input.as_slice()) || !finite(self.command.as_slice()) {
            "control input"
        } else if !finite(self.out.sliding.as_slice()) || !finite(self.out.error.as_slice()) {
            "controller output"
        } else {
            return Ok(());
        };
        Err(Error::NonFinite {
            what: what.into(),
            t: to_f64(self.t),
            detail: format!(", state = {:?}", self.state.as_slice()),
        })
    }
}

fn state_text<T: Scalar, const N: usize>(x: &SVector<T, N>) -> String {
    let v: Vec<f64> = x.iter().map(|v| to_f64(*v)).collect();
    format!("{v:?}")
}

/// Attaches the plant state to an integrator's error.
fn stopped<T: Scalar, const N: usize>(e: Error, t: T, x: &SVector<T, N>) -> Error {
    Error::Stopped {
        t: to_f64(t),
        state: state_text(x),
        cause: Box::new(e),
    }
}

/// Output `k` of the grid t0 + k·dt, at most `end`.
fn output_time<T: Scalar>(t0: T, dt: T, k: u64, end: T) -> T {
    (t0 + dt * crate::scalar::lit(k as f64)).min(end)
}

/// Writes samples on the output grid and feeds the metrics at every step.
struct Recorder<'a, T: Scalar, const N: usize, const M: usize, const P: usize> {
    observers: &'a mut [SampleObserver<T, N, M, P>],
    trajectory: &'a mut Vec<Sample<T, N, M, P>>,
    metrics: &'a mut MetricsAccumulator<T, N, M>,
    t0: T,
    dt: T,
    next_output: u64,
    /// The time of output `next_output`, t0 + next_output·dt (at most `end`): formed
    /// when `next_output` advances, read at every step.
    next_time: T,
    end: T,
    done: bool,
}

impl<T: Scalar, const N: usize, const M: usize, const P: usize> Recorder<'_, T, N, M, P> {
    #[inline(always)]
    fn next_output_time(&self) -> T {
        self.next_time
    }

    /// Moves on to the next output time.
    fn advance_output(&mut self) {
        self.next_output += 1;
        self.next_time = output_time(self.t0, self.dt, self.next_output, self.end);
    }

    #[inline(always)]
    fn step(&mut self, o: &Observation<T, N, M, P>) {
        self.metrics.record(
            o.t,
            &o.out.error,
            &o.command,
            &o.out.nominal,
            &o.out.sliding,
            &o.exo.unmatched,
        );
    }

    /// Records the dense-output samples due strictly inside the step that ended at `t`.
    fn interpolated_outputs<I, S, F>(
        &mut self,
        integrator: &I,
        workspace: &I::Workspace<S>,
        t: T,
        observe: F,
    ) -> Result<()>
    where
        I: Integrator<T>,
        S: OdeState<T>,
        F: Fn(T, &S) -> Result<Observation<T, N, M, P>>,
    {
        while self.next_output_time() < t {
            let tk = self.next_output_time();
            match integrator.interpolate(workspace, tk) {
                Some(yk) => self.output_due(&observe(tk, &yk)?),
                None => break,
            }
        }
        Ok(())
    }

    #[inline]
    fn output_due(&mut self, o: &Observation<T, N, M, P>) {
        if self.done || o.t < self.next_output_time() {
            return;
        }
        self.push_output(o);
    }

    #[inline(never)]
    fn push_output(&mut self, o: &Observation<T, N, M, P>) {
        // The trajectory's capacity was sized for the whole grid: it never grows here.
        let (sample, t) = (o.sample(), to_f64(o.t));
        self.trajectory.observe(t, &sample);
        for observer in self.observers.iter_mut() {
            observer.observe(t, &sample);
        }
        if o.t >= self.end {
            self.done = true;
            return;
        }
        while self.next_output_time() <= o.t {
            self.advance_output();
        }
    }
}

//! Progress of long computations: a bar on the terminal that is an [`Observer`] — of a
//! run's recorded samples (position: the simulated time) or of a sweep's finished runs
//! (position: the runs done).

use std::io::IsTerminal;
use std::time::{Duration, Instant};

use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};
use ismh::Observer;
use ismh_scenario::dynrun::DynRun;
use ismh_scenario::registry::RunObserver;
use ismh_scenario::scenario::LoadedScenario;
use ismh_scenario::{CliError, Result};

/// A progress bar on standard error, fed as an [`Observer`]: sized by
/// [`Observer::observe_init`], moved by [`Observer::observe`], cleared by
/// [`Observer::observe_final`]. It appears only once the computation has taken its delay.
#[derive(Debug)]
pub struct ProgressObserver {
    bar: ProgressBar,
    /// Bar units per unit of position (1000: milliseconds of simulated time).
    scale: f64,
    /// How long the computation runs before the bar appears.
    delay: Duration,
    origin: f64,
    started: Instant,
    visible: bool,
}

impl ProgressObserver {
    /// A bar for one simulated run, `name [===>  ] 42% simulated, eta 3s`, shown once the
    /// run has taken a second; `None` when `quiet` or when standard error is not a
    /// terminal (then the run has no observer at all).
    pub fn run(name: &str, quiet: bool) -> Option<Self> {
        let bar = terminal_bar(
            quiet,
            "{prefix:>24} [{bar:40}] {percent:>3}% simulated, eta {eta}",
        )?;
        bar.set_prefix(name.to_string());
        Some(Self::new(bar, 1000.0, Duration::from_secs(1)))
    }

    /// A bar for a sweep, `sweep [===>  ] 3/8 runs, 2.1/s, eta 3s`, shown at once; its
    /// positions are the runs done (an observer of the sweep's run records). `None` as
    /// for [`ProgressObserver::run`].
    pub fn sweep(quiet: bool) -> Option<Self> {
        let bar = terminal_bar(
            quiet,
            "sweep [{bar:40}] {pos}/{len} runs, {per_sec}, eta {eta}",
        )?;
        Some(Self::new(bar, 1.0, Duration::ZERO))
    }

    fn new(bar: ProgressBar, scale: f64, delay: Duration) -> Self {
        ProgressObserver {
            bar,
            scale,
            delay,
            origin: 0.0,
            started: Instant::now(),
            visible: false,
        }
    }

    /// The bar (a shared handle).
    pub fn bar(&self) -> &ProgressBar {
        &self.bar
    }

    /// Sizes the bar for positions in [start, end] and restarts its delay.
    pub fn span(&mut self, start: f64, end: f64) {
        self.origin = start;
        self.bar
            .set_length(((end - start) * self.scale).max(1.0) as u64);
        self.started = Instant::now();
    }
}

/// A hidden bar with the style `template`, or `None` when `quiet` or when standard error
/// is not a terminal.
fn terminal_bar(quiet: bool, template: &str) -> Option<ProgressBar> {
    if quiet || !std::io::stderr().is_terminal() {
        return None;
    }
    let bar = ProgressBar::with_draw_target(Some(1), ProgressDrawTarget::hidden());
    if let Ok(style) = ProgressStyle::with_template(template) {
        bar.set_style(style.progress_chars("=> "));
    }
    Some(bar)
}

impl<S: ?Sized> Observer<S> for ProgressObserver {
    fn observe_init(&mut self, start: f64, end: f64) {
        self.span(start, end);
    }

    fn observe(&mut self, position: f64, _: &S) {
        if !self.visible && self.started.elapsed() >= self.delay {
            self.bar.set_draw_target(ProgressDrawTarget::stderr());
            self.visible = true;
        }
        self.bar
            .set_position(((position - self.origin) * self.scale).max(0.0) as u64);
    }

    fn observe_final(&mut self) {
        self.bar.finish_and_clear();
    }
}

/// A progress bar for `[start, end]` and, unless `quiet` or off a terminal, the observer
/// that feeds it ([`ProgressObserver::run`]); the bar handle is hidden when there is no
/// observer.
pub fn progress_for(
    name: &str,
    start: f64,
    end: f64,
    quiet: bool,
) -> (ProgressBar, Option<RunObserver>) {
    match ProgressObserver::run(name, quiet) {
        Some(mut observer) => {
            observer.span(start, end);
            (observer.bar().clone(), Some(Box::new(observer)))
        }
        None => {
            let length = ((end - start) * 1000.0).max(1.0) as u64;
            let bar = ProgressBar::with_draw_target(Some(length), ProgressDrawTarget::hidden());
            (bar, None)
        }
    }
}

/// Runs one loaded scenario with a progress bar.
///
/// # Errors
/// Set-up errors of the run (the scenario was checked already, so rare).
pub fn run_loaded(loaded: &LoadedScenario, quiet: bool) -> Result<DynRun> {
    let observer = ProgressObserver::run(&loaded.scenario.metadata.name, quiet);
    let bar = observer.as_ref().map(|o| o.bar().clone());
    let run = loaded
        .scenario
        .run(observer.map(|o| Box::new(o) as RunObserver))
        .map_err(|source| CliError::Scenario {
            path: loaded.path.clone(),
            source,
        });
    // Cleared by the run's end already, unless set-up failed before the run started.
    if let Some(bar) = bar {
        bar.finish_and_clear();
    }
    run
}

//! Progress of long runs: a bar on the terminal, fed by the simulator's per-sample
//! callback.

use std::io::IsTerminal;
use std::time::{Duration, Instant};

use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};
use ismh_scenario::dynrun::DynRun;
use ismh_scenario::registry::Progress;
use ismh_scenario::scenario::LoadedScenario;
use ismh_scenario::{CliError, Result};

/// A progress bar that appears only on a terminal and only once a run has taken a
/// second.
pub fn progress_for(
    name: &str,
    start: f64,
    end: f64,
    quiet: bool,
) -> (ProgressBar, Option<Progress>) {
    let length = ((end - start) * 1000.0).max(1.0) as u64;
    let bar = ProgressBar::with_draw_target(Some(length), ProgressDrawTarget::hidden());
    if quiet || !std::io::stderr().is_terminal() {
        return (bar, None);
    }
    if let Ok(style) =
        ProgressStyle::with_template("{prefix:>24} [{bar:40}] {percent:>3}% simulated, eta {eta}")
    {
        bar.set_style(style.progress_chars("=> "));
    }
    bar.set_prefix(name.to_string());
    let handle = bar.clone();
    let started = Instant::now();
    let mut visible = false;
    let callback = move |t: f64| {
        if !visible && started.elapsed() > Duration::from_secs(1) {
            handle.set_draw_target(ProgressDrawTarget::stderr());
            visible = true;
        }
        handle.set_position(((t - start) * 1000.0).max(0.0) as u64);
    };
    (bar, Some(Box::new(callback)))
}

/// Runs one loaded scenario with a progress bar.
///
/// # Errors
/// Set-up errors of the run (the scenario was checked already, so rare).
pub fn run_loaded(loaded: &LoadedScenario, quiet: bool) -> Result<DynRun> {
    let sim = &loaded.scenario.simulation;
    let (bar, progress) = progress_for(&loaded.scenario.metadata.name, sim.start, sim.end, quiet);
    let run = loaded
        .scenario
        .run(progress)
        .map_err(|source| CliError::Scenario {
            path: loaded.path.clone(),
            source,
        });
    bar.finish_and_clear();
    run
}

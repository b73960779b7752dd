//! The empirical gains: the planned runs simulated, γ̂ over the whole run and over
//! a steady-state window (docs/method.md §9).

use std::path::Path;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::Mutex;

use ismh::Condition;
use ismh_controllers::IsmhFjrParams;
use toml::Value::{Array, Float};

use ismh_scenario::dynrun::DynRun;
use ismh_scenario::scenario::{LoadedScenario, Scenario};
use ismh_scenario::{CliError, Result};

use super::plan::{plan, Job};
use super::{CertifyOptions, EmpiricalGain};
use crate::variant::{completed, in_file, string, table, zero_reference, HINF_NEVER};

/// γ̂ over \[a, b\] from a run's recorded columns: (∫‖z‖²/∫‖w_u‖²)^½ with
/// z = (u0, ρ e), by the trapezoidal rule on the output samples with a − tol ≤ t ≤
/// b + tol (tol = a quarter of the output spacing). `None` when the columns are
/// missing, fewer than two samples fall in the window, or ∫‖w_u‖² = 0.
pub fn windowed_gain(run: &DynRun, rho: f64, a: f64, b: f64) -> Option<f64> {
    let t = run.column("t")?;
    let u0 = channel_columns(run, "u0");
    let errors: Vec<Vec<f64>> = run
        .naming
        .errors
        .iter()
        .map(|c| run.column(c))
        .collect::<Option<_>>()?;
    let w = channel_columns(run, "w_u");
    if u0.is_empty() || errors.is_empty() || w.is_empty() || t.len() < 2 {
        return None;
    }
    let tol = 0.25 * (t[1] - t[0]).abs();
    let z2 = |k: usize| {
        u0.iter().map(|c| c[k] * c[k]).sum::<f64>()
            + rho * rho * errors.iter().map(|c| c[k] * c[k]).sum::<f64>()
    };
    let w2 = |k: usize| w.iter().map(|c| c[k] * c[k]).sum::<f64>();
    let (mut ez, mut ew, mut count) = (0.0, 0.0, 0usize);
    let mut prev: Option<usize> = None;
    for k in 0..t.len() {
        if t[k] < a - tol || t[k] > b + tol {
            continue;
        }
        if let Some(j) = prev {
            let dt = t[k] - t[j];
            ez += 0.5 * dt * (z2(j) + z2(k));
            ew += 0.5 * dt * (w2(j) + w2(k));
        }
        prev = Some(k);
        count += 1;
    }
    (count >= 2 && ew > 0.0).then(|| (ez / ew).sqrt())
}

/// The columns of a signal: `name` itself or its components `name_1`, `name_2`, ….
fn channel_columns(run: &DynRun, name: &str) -> Vec<Vec<f64>> {
    let prefix = format!("{name}_");
    run.columns
        .iter()
        .filter(|c| *c == name || c.starts_with(&prefix))
        .filter_map(|c| run.column(c))
        .collect()
}

/// The keys of the scenario that a job replaces: q_d = 0, w_m = 0, its w_u, from rest at
/// t = 0 to its horizon, the weight ρ, its output grid, the H∞ switch and (with
/// [`CertifyOptions::step`]) RK4 at that step.
fn job_overrides(
    job: &Job,
    rho: f64,
    options: &CertifyOptions,
) -> Vec<(&'static str, toml::Value)> {
    let mut overrides = vec![
        ("metadata.name", string(&job.key)),
        ("reference", zero_reference()),
        ("disturbances.matched", Array(vec![])),
        ("disturbances.unmatched", Array(vec![job.table.clone()])),
        ("simulation.start", Float(0.0)),
        ("simulation.end", Float(job.horizon)),
        ("simulation.initial_state", Array(vec![])),
        ("simulation.output_weight", Float(rho)),
        ("simulation.output_interval", Float(job.output_interval)),
        (
            "controller.hinf_from",
            Float(if job.hinf_on { 0.0 } else { HINF_NEVER }),
        ),
    ];
    if let Some(step) = options.step {
        overrides.push((
            "integrator",
            table(&[("type", string("rk4")), ("step", Float(step))]),
        ));
    }
    overrides
}

/// One planned run: the variant simulated, γ̂ over the run and over its window.
fn run_job(
    text: &str,
    path: &Path,
    rho: f64,
    params: &IsmhFjrParams<f64>,
    options: &CertifyOptions,
    job: &Job,
) -> Result<EmpiricalGain> {
    let scenario = Scenario::parse_toml_with(text, path, &job_overrides(job, rho, options))?;
    let bounds = scenario.bounds().map_err(in_file(path))?;
    let run = completed(scenario.run(None).map_err(in_file(path))?, path)?;
    let sliding_guaranteed = params
        .conditions(0.0, bounds.unmatched)?
        .iter()
        .all(Condition::holds);
    Ok(EmpiricalGain {
        signal: job.signal.clone(),
        kind: job.kind,
        frequency: job.frequency,
        hinf_on: job.hinf_on,
        derivatives: params.derivatives,
        horizon: job.horizon,
        signal_bound: bounds.unmatched,
        sliding_guaranteed,
        gamma_hat: run.metrics.l2_gain,
        steady_window: job.window,
        steady_gamma_hat: job.window.and_then(|[a, b]| windowed_gain(&run, rho, a, b)),
        gain_at_frequency: job.gain_at_frequency,
        true_norm: job.true_norm,
        rhs_evals: run.metrics.stats.rhs_evals,
    })
}

/// Runs the empirical simulations of [`certify`](super::certify) (both H∞ settings), on as many
/// threads as the machine has (at most one per run).
///
/// # Errors
/// A variant that does not parse or check, or a run that fails.
pub fn empirical_gains(
    loaded: &LoadedScenario,
    params: &IsmhFjrParams<f64>,
    rho: f64,
    options: &CertifyOptions,
) -> Result<Vec<EmpiricalGain>> {
    options.validate()?;
    let text = loaded.scenario.to_toml()?;
    let default_output = loaded.scenario.simulation.output_interval;
    let mut jobs = plan(params, rho, true, options, default_output)?;
    jobs.extend(plan(params, rho, false, options, default_output)?);
    let next = AtomicUsize::new(0);
    let results: Mutex<Vec<Option<Result<EmpiricalGain>>>> =
        Mutex::new((0..jobs.len()).map(|_| None).collect());
    let workers = std::thread::available_parallelism()
        .map_or(1, |n| n.get())
        .min(jobs.len())
        .max(1);
    let path = loaded.path.as_path();
    let panicked = std::thread::scope(|scope| {
        let handles: Vec<_> = (0..workers)
            .map(|_| {
                scope.spawn(|| loop {
                    let i = next.fetch_add(1, Ordering::Relaxed);
                    let Some(job) = jobs.get(i) else { break };
                    let r = run_job(&text, path, rho, params, options, job);
                    if let Ok(mut slots) = results.lock() {
                        slots[i] = Some(r);
                    }
                })
            })
            .collect();
        handles.into_iter().any(|h| h.join().is_err())
    });
    let slots = results
        .into_inner()
        .map_err(|_| CliError::Internal("certify: a simulation thread panicked".into()))?;
    if panicked {
        return Err(CliError::Internal(
            "certify: a simulation thread panicked".into(),
        ));
    }
    slots
        .into_iter()
        .map(|r| r.unwrap_or_else(|| Err(CliError::Internal("certify: a run is missing".into()))))
        .collect()
}

//! The paper's simulation study (docs/method.md §8): plant, disturbances, references and gains of
//! simulations 1 and 2 and of Figure 7, and a runner with the integrator and controller
//! mode as options.

use ismh::{
    Condition, Controller, ControllerMode, Reference, Run, SimulationOptions, Simulator, Sine,
    SineReference, Square, SumOfSines, VectorSignal,
};
use ismh_controllers::{CaoXuFjrParams, DerivativeModel, IsmhFjrParams};
use ismh_plants::{flexible_joint::paper_actuator, FlexibleJointRobot};
use nalgebra::SVector;
use serde::{Deserialize, Serialize};

use std::fs;
use std::io::Write;
use std::path::{Path, PathBuf};

use ismh::Metrics;
use ismh_output::files::{create, metrics_table_maps};
use ismh_scenario::dynrun::{metrics_map, DynRun};
use ismh_scenario::integrator::IntegratorSpec;
use ismh_scenario::{with_integrator, CliError, IoAction, Result};
use serde_json::{Map, Value};

/// A run of the FJR closed loop.
pub type FjrRun = Run<f64, 4, 1, 1>;

/// Settings shared by every paper run.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct RunSettings {
    /// End time (s); the paper's Figures 3–6 use 10 s, Figure 7 5 s (erratum E6).
    pub horizon: f64,
    /// Spacing of the written trajectory (s).
    pub output_interval: f64,
    /// The integrator.
    pub integrator: IntegratorSpec,
    /// Continuous or sampled controller.
    pub mode: ControllerMode<f64>,
    /// How θ̇_d, θ̈_d are computed (erratum E4).
    pub derivatives: DerivativeModel,
    /// Clip the voltage at 10 V (the paper does not say whether it does, erratum E6).
    pub saturate: bool,
    /// Output weight ρ of z = (u0, ρx) for the empirical L2 gain.
    pub output_weight: f64,
}

impl Default for RunSettings {
    fn default() -> Self {
        RunSettings {
            horizon: 10.0,
            output_interval: 1e-3,
            integrator: IntegratorSpec::default(),
            mode: ControllerMode::Continuous,
            derivatives: DerivativeModel::Nominal,
            saturate: false,
            output_weight: 1.0,
        }
    }
}

/// The paper's two simulations.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub enum PaperSimulation {
    /// Simulation 1: reference \[64\] q_d = sin 3t, gains \[67\] (Figures 3–4).
    One,
    /// Simulation 2: reference \[65\] q_d = π sin 2t + 1.5 sin 3t + 2 sin 5t, gains \[68\]
    /// (Figures 5–6).
    Two,
}

impl PaperSimulation {
    /// The link reference of this simulation.
    pub fn reference(self) -> Box<dyn Reference<f64> + Send + Sync> {
        match self {
            PaperSimulation::One => Box::new(SineReference::paper()),
            PaperSimulation::Two => Box::new(SumOfSines::paper()),
        }
    }

    /// The iSMH gains of this simulation.
    pub fn ismh(self) -> IsmhFjrParams<f64> {
        match self {
            PaperSimulation::One => IsmhFjrParams::paper_sim1(),
            PaperSimulation::Two => IsmhFjrParams::paper_sim2(),
        }
    }

    /// The Cao–Xu gains of this simulation.
    pub fn cao_xu(self) -> CaoXuFjrParams<f64> {
        match self {
            PaperSimulation::One => CaoXuFjrParams::paper_sim1(),
            PaperSimulation::Two => CaoXuFjrParams::paper_sim2(),
        }
    }
}

/// The paper's matched disturbance: a square wave of amplitude 1 at 1 rad/s (docs/method.md §8).
pub fn paper_matched() -> [Square<f64>; 1] {
    [Square {
        amplitude: 1.0,
        frequency: 1.0,
        phase: 0.0,
    }]
}

/// The paper's unmatched disturbance: w_u = sin t (docs/method.md §8).
pub fn paper_unmatched() -> [Sine<f64>; 1] {
    [Sine {
        amplitude: 1.0,
        frequency: 1.0,
        phase: 0.0,
        offset: 0.0,
    }]
}

/// Simulates the FJR (paper constants, zero initial state) under `controller` with the
/// given disturbances and settings.
///
/// # Errors
/// Invalid settings, or the failure that stopped the run.
pub fn simulate_fjr<C, Wm, Wu>(
    controller: C,
    matched: Wm,
    unmatched: Wu,
    settings: &RunSettings,
) -> Result<FjrRun>
where
    C: Controller<f64, 4, 1, 1>,
    Wm: VectorSignal<f64, 1>,
    Wu: VectorSignal<f64, 1>,
{
    settings.integrator.validate()?;
    let mut actuator = paper_actuator::<f64>();
    actuator.saturate = settings.saturate;
    let options = SimulationOptions {
        start: 0.0,
        end: settings.horizon,
        output_interval: settings.output_interval,
        mode: settings.mode,
        actuator,
        command_name: "voltage".into(),
        output_weight: settings.output_weight,
        state_bound: None,
        discontinuities: Default::default(),
    };
    let plant = FlexibleJointRobot::paper();
    let x0 = SVector::<f64, 4>::zeros();
    Ok(with_integrator!(&settings.integrator, |i| {
        Simulator::new(plant, controller, i.clone(), matched, unmatched)
            .initial_state(x0)
            .options(options)
            .run()?
    }))
}

/// A finished paper run with the gain conditions of its controller.
#[derive(Clone, Debug)]
pub struct PaperRun {
    /// The simulation.
    pub run: FjrRun,
    /// The controller's gain conditions for the paper's disturbance bounds.
    pub conditions: Vec<Condition>,
}

/// Runs one of the paper's simulations for both controllers (iSMH first).
///
/// # Errors
/// Invalid settings or a failed run.
pub fn run_simulation(sim: PaperSimulation, settings: &RunSettings) -> Result<Vec<PaperRun>> {
    let (w_m, w_u) = (paper_matched(), paper_unmatched());
    let mut ismh = sim.ismh();
    ismh.derivatives = settings.derivatives;
    let mut cao_xu = sim.cao_xu();
    cao_xu.derivatives = settings.derivatives;
    let bounds = (1.0, 1.0);
    let ismh_conditions = ismh.conditions(bounds.0, bounds.1)?;
    let cao_xu_conditions = cao_xu.conditions(bounds.0, bounds.1)?;
    let ismh_controller = ismh.build(sim.reference())?;
    let cao_xu_controller = cao_xu.build(sim.reference())?;
    Ok(vec![
        PaperRun {
            run: simulate_fjr(ismh_controller, w_m, w_u, settings)?,
            conditions: ismh_conditions,
        },
        PaperRun {
            run: simulate_fjr(cao_xu_controller, w_m, w_u, settings)?,
            conditions: cao_xu_conditions,
        },
    ])
}

/// Figure 7: iSMH with the gains of simulation 1 and reference \[64\], the H∞ term off
/// for t < `switch_on` (the paper: 2.5 s of 5 s).
///
/// # Errors
/// Invalid settings or a failed run.
pub fn run_figure7(settings: &RunSettings, switch_on: f64) -> Result<PaperRun> {
    let mut ismh = PaperSimulation::One.ismh();
    ismh.derivatives = settings.derivatives;
    ismh.hinf_from = Some(switch_on);
    let conditions = ismh.conditions(1.0, 1.0)?;
    let controller = ismh.build(PaperSimulation::One.reference())?;
    let run = simulate_fjr(controller, paper_matched(), paper_unmatched(), settings)?;
    Ok(PaperRun { run, conditions })
}

/// Writes `<controller>.csv` per run, `metrics.json` (controller → figures) and
/// `conditions.json` (controller → gain conditions) into `dir`; returns the files.
///
/// # Errors
/// [`CliError::Io`] naming the file.
pub fn write_runs(dir: &Path, runs: &[PaperRun]) -> Result<Vec<PathBuf>> {
    let mut written = Vec::new();
    let mut metrics = Map::new();
    let mut conditions = Map::new();
    for r in runs {
        let run = DynRun::from_run(r.run.clone(), ismh_scenario::builtin::fjr::fjr_naming());
        let name = run.controller.clone();
        let path = dir.join(format!("{name}.csv"));
        let mut w = create(path.clone())?;
        run.write_csv(&mut w)
            .map_err(CliError::io(IoAction::Write, &path))?;
        w.flush().map_err(CliError::io(IoAction::Write, &path))?;
        written.push(path);
        metrics.insert(name.clone(), Value::Object(run.metrics_map()));
        conditions.insert(
            name,
            serde_json::to_value(&r.conditions).unwrap_or(Value::Null),
        );
    }
    for (file, value) in [("metrics.json", metrics), ("conditions.json", conditions)] {
        let path = dir.join(file);
        let text =
            serde_json::to_string_pretty(&Value::Object(value)).map_err(|e| CliError::Encode {
                what: file.to_string(),
                message: e.to_string(),
            })?;
        fs::write(&path, text + "\n").map_err(CliError::io(IoAction::Write, &path))?;
        written.push(path);
    }
    Ok(written)
}

/// A markdown table of FJR runs: one row per figure of merit, one column per run.
pub fn metrics_table(runs: &[(String, &Metrics)]) -> String {
    let maps: Vec<(String, Map<String, Value>)> = runs
        .iter()
        .map(|(name, m)| {
            (
                name.clone(),
                metrics_map(m, &ismh_scenario::builtin::fjr::fjr_naming()),
            )
        })
        .collect();
    metrics_table_maps(&maps)
}

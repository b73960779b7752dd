//! The command line shared by the paper examples (`cargo run --release --example
//! paper_sim1 -- --help`).

use std::path::PathBuf;
use std::process::ExitCode;

use clap::Parser;
use ismh::ControllerMode;
use ismh_controllers::DerivativeModel;

use crate::study::{metrics_table, write_runs};
use crate::study::{run_figure7, run_simulation, PaperRun, PaperSimulation, RunSettings};
use ismh_output::files::conditions_text;
use ismh_output::files::prepare_output_dir;
use ismh_scenario::integrator::IntegratorSpec;
use ismh_scenario::registry::{plugins, PluginKind};
use ismh_scenario::{CliError, Result};

/// The `type` names of the integrators a scenario file can name.
fn integrator_names() -> Vec<&'static str> {
    plugins()
        .into_iter()
        .filter(|p| p.kind == PluginKind::Integrator)
        .map(|p| p.name)
        .collect()
}

fn parse_integrator(name: &str) -> std::result::Result<String, String> {
    let names = integrator_names();
    if names.contains(&name) {
        Ok(name.to_string())
    } else {
        Err(format!(
            "unknown integrator `{name}`; one of {}",
            names.join(", ")
        ))
    }
}

/// Options of the paper examples.
#[derive(Clone, Debug, Parser)]
#[command(about = "Reproduce one of the paper's simulations and write CSV + metrics.json")]
pub struct ExampleArgs {
    /// Output folder (default: `out/<example>/`).
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Integrator: a scenario file's `[integrator] type` (euler, rk4, dp5, dopri5).
    #[arg(long, default_value = "rk4", value_parser = parse_integrator)]
    pub integrator: String,
    /// Fixed step size of a fixed-step integrator (s).
    #[arg(long, default_value_t = 1e-5)]
    pub step: f64,
    /// Relative tolerance for dopri5.
    #[arg(long, default_value_t = 1e-6)]
    pub rtol: f64,
    /// Absolute tolerance for dopri5.
    #[arg(long, default_value_t = 1e-8)]
    pub atol: f64,
    /// Largest step for dopri5 (s).
    #[arg(long)]
    pub max_step: Option<f64>,
    /// Run the controller sampled at this period (s) with zero-order hold.
    #[arg(long)]
    pub sampled: Option<f64>,
    /// Compute θ̇_d, θ̈_d with the true w_u (oracle) instead of the nominal model.
    #[arg(long)]
    pub exact_derivatives: bool,
    /// Clip the voltage at 10 V.
    #[arg(long)]
    pub saturate: bool,
    /// Simulated time (s); default 10 (Figure 7: 5).
    #[arg(long)]
    pub horizon: Option<f64>,
    /// Spacing of the written trajectory (s).
    #[arg(long, default_value_t = 1e-3)]
    pub output_interval: f64,
    /// Output weight ρ of z = (u0, ρx) for the empirical L2 gain.
    #[arg(long, default_value_t = 1.0)]
    pub rho: f64,
}

impl ExampleArgs {
    /// The integrator these options describe: the listed example of the chosen type
    /// with every setting it has (`step`, `rtol`, `atol`, `max_step`) taken from the
    /// options, and no limit on the number of steps (an example runs to its end).
    ///
    /// # Errors
    /// [`CliError::Usage`] for an integrator that is not listed or settings it rejects.
    pub fn integrator(&self) -> Result<IntegratorSpec> {
        let entry = plugins()
            .into_iter()
            .find(|p| p.kind == PluginKind::Integrator && p.name == self.integrator)
            .ok_or_else(|| CliError::Usage(format!("unknown integrator `{}`", self.integrator)))?;
        let mut value = (entry.example)().map_err(|e| CliError::Encode {
            what: format!("integrator `{}`", self.integrator),
            message: e.to_string(),
        })?;
        if let Some(map) = value.as_object_mut() {
            let options = [
                ("step", serde_json::json!(self.step)),
                ("rtol", serde_json::json!(self.rtol)),
                ("atol", serde_json::json!(self.atol)),
                ("max_step", serde_json::json!(self.max_step)),
                ("max_steps", serde_json::json!(u64::MAX / 4)),
            ];
            for (key, v) in options {
                if let Some(slot) = map.get_mut(key) {
                    *slot = v;
                }
            }
        }
        serde_json::from_value(value)
            .map_err(|e| CliError::Usage(format!("--integrator {}: {e}", self.integrator)))
    }

    /// The run settings these options describe; `default_horizon` when none is given.
    ///
    /// # Errors
    /// Integrator settings that do not form an integrator ([`ExampleArgs::integrator`]).
    pub fn settings(&self, default_horizon: f64) -> Result<RunSettings> {
        Ok(RunSettings {
            horizon: self.horizon.unwrap_or(default_horizon),
            output_interval: self.output_interval,
            integrator: self.integrator()?,
            mode: match self.sampled {
                Some(period) => ControllerMode::Sampled { period },
                None => ControllerMode::Continuous,
            },
            derivatives: if self.exact_derivatives {
                DerivativeModel::Exact
            } else {
                DerivativeModel::Nominal
            },
            saturate: self.saturate,
            output_weight: self.rho,
        })
    }
}

/// Which paper example to run.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum PaperExample {
    /// Simulation 1 (Figures 3–4).
    Sim1,
    /// Simulation 2 (Figures 5–6).
    Sim2,
    /// Figure 7 (H∞ term switched on at 2.5 s).
    Figure7,
}

impl PaperExample {
    fn name(self) -> &'static str {
        match self {
            PaperExample::Sim1 => "paper_sim1",
            PaperExample::Sim2 => "paper_sim2",
            PaperExample::Figure7 => "paper_fig7",
        }
    }
}

/// Runs an example with the given options: validates, prepares the folder, simulates,
/// writes and prints.
///
/// # Errors
/// Bad options (before anything is written), a failed run, or an unwritable folder.
pub fn run_example(example: PaperExample, args: &ExampleArgs) -> Result<Vec<PaperRun>> {
    let default_horizon = if example == PaperExample::Figure7 {
        5.0
    } else {
        10.0
    };
    let settings = args.settings(default_horizon)?;
    validate_settings(&settings)?;
    let out = args
        .out
        .clone()
        .unwrap_or_else(|| PathBuf::from("out").join(example.name()));
    prepare_output_dir(&out)?;
    let runs = match example {
        PaperExample::Sim1 => run_simulation(PaperSimulation::One, &settings)?,
        PaperExample::Sim2 => run_simulation(PaperSimulation::Two, &settings)?,
        PaperExample::Figure7 => vec![run_figure7(&settings, 2.5)?],
    };
    let files = write_runs(&out, &runs)?;
    let named: Vec<(String, &ismh::Metrics)> = runs
        .iter()
        .map(|r| (r.run.controller.clone(), &r.run.metrics))
        .collect();
    println!("{} — {:?}\n", example.name(), settings.integrator);
    println!("{}", metrics_table(&named));
    println!("Gain conditions (W_m = 1, W_u = 1):");
    for r in &runs {
        print!("{}", conditions_text(&r.run.controller, &r.conditions));
    }
    println!("\nWrote:");
    for f in files {
        println!("  {}", f.display());
    }
    Ok(runs)
}

/// Rejects settings the simulator would reject, before any file is touched.
///
/// # Errors
/// [`CliError::Core`] naming the setting.
pub fn validate_settings(settings: &RunSettings) -> Result<()> {
    let options = ismh::SimulationOptions::<f64> {
        end: settings.horizon,
        output_interval: settings.output_interval,
        mode: settings.mode,
        output_weight: settings.output_weight,
        ..Default::default()
    };
    options.validate()?;
    settings.integrator.validate()?;
    Ok(())
}

/// `main` of an example: parses the process arguments and runs.
pub fn example_main(example: PaperExample) -> ExitCode {
    let args = ExampleArgs::parse();
    match run_example(example, &args) {
        Ok(_) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e}");
            ExitCode::from(exit_byte(&e))
        }
    }
}

fn exit_byte(e: &CliError) -> u8 {
    u8::try_from(e.exit_code()).unwrap_or(1)
}

//! Resource bounds: what `check` refuses before a run starts, so that no scenario it
//! accepts can run for days or exhaust the memory.
//!
//! | bound | default | what it counts |
//! |---|---|---|
//! | `limits.max_steps` | 2·10⁸ | integration steps of a fixed-step method, controller samples of a sampled run, `max_steps` of an adaptive one |
//! | `limits.max_trajectory_mib` | 2048 | memory of the recorded trajectory: samples × columns × 16 bytes (the typed run and its table) |
//! | `limits.max_signal_terms` | 1000 | terms of all disturbance signals together (a `sum` counts its terms) |
//! | `limits.max_text_bytes` | 65 536 | length of the metadata name and description (they go into figure titles) |
//!
//! A scenario that means more sets the bound it needs in a `[limits]` table
//! (`[limits] max_steps = 1e10`); the table is left out of files that keep the defaults.

use ismh::{Error, Result};
use serde::{Deserialize, Serialize};

/// The bounds, with the defaults of the table above.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Limits {
    /// Most integration steps (or controller samples) a run may take.
    pub max_steps: f64,
    /// Most memory, in MiB, the recorded trajectory may take.
    pub max_trajectory_mib: f64,
    /// Most terms of the disturbance signals together.
    pub max_signal_terms: f64,
    /// Longest metadata name or description, in bytes.
    pub max_text_bytes: f64,
}

impl Default for Limits {
    fn default() -> Self {
        Limits {
            max_steps: 2e8,
            max_trajectory_mib: 2048.0,
            max_signal_terms: 1000.0,
            max_text_bytes: 65_536.0,
        }
    }
}

/// What a run would take, estimated from the scenario before it runs.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Demand {
    /// Integration steps or controller samples (the larger), the setting that decides
    /// them (`integrator.step`, `simulation.mode.period`, `integrator.max_steps`) and
    /// that setting's value.
    pub steps: (f64, &'static str, f64),
    /// Recorded samples.
    pub samples: f64,
    /// Their spacing (s), the setting that decides them.
    pub output_interval: f64,
    /// Columns of the trajectory.
    pub columns: f64,
    /// Terms of the disturbance signals.
    pub signal_terms: f64,
    /// Longest metadata text, in bytes.
    pub text_bytes: f64,
}

impl Limits {
    /// Whether these are the defaults (the `[limits]` table is then not written).
    pub fn is_default(&self) -> bool {
        *self == Limits::default()
    }

    /// Checks the bounds themselves.
    ///
    /// # Errors
    /// A bound that is not a positive number, named `limits.<field>`.
    pub fn validate(&self) -> Result<()> {
        for (name, v) in [
            ("limits.max_steps", self.max_steps),
            ("limits.max_trajectory_mib", self.max_trajectory_mib),
            ("limits.max_signal_terms", self.max_signal_terms),
            ("limits.max_text_bytes", self.max_text_bytes),
        ] {
            ismh::error::require_positive(name, v)?;
        }
        Ok(())
    }

    /// Refuses a demand over a bound, naming the setting that causes it and the bound
    /// that would allow it.
    ///
    /// # Errors
    /// [`Error::InvalidParameter`] naming the setting, with the fix.
    pub fn admit(&self, demand: &Demand) -> Result<()> {
        let (steps, setting, value) = demand.steps;
        if !within(steps, self.max_steps) {
            return Err(Error::invalid(
                setting,
                value,
                format!(
                    "a run of at most limits.max_steps = {:e} steps or samples ({steps:.3e} \
                     requested): raise the setting, shorten the run, or set \
                     [limits] max_steps = {:e} if you mean it",
                    self.max_steps,
                    steps.ceil()
                ),
            ));
        }
        let mib = demand.samples * demand.columns * 16.0 / (1024.0 * 1024.0);
        if !within(mib, self.max_trajectory_mib) {
            return Err(Error::invalid(
                "simulation.output_interval",
                demand.output_interval,
                format!(
                    "a recorded trajectory of at most limits.max_trajectory_mib = {} MiB \
                     ({mib:.0} MiB for {:.3e} samples of {} columns): raise \
                     simulation.output_interval, shorten the run, or set [limits] \
                     max_trajectory_mib = {:.0} if you mean it",
                    self.max_trajectory_mib,
                    demand.samples,
                    demand.columns,
                    mib.ceil()
                ),
            ));
        }
        if !within(demand.signal_terms, self.max_signal_terms) {
            return Err(Error::invalid(
                "disturbances",
                demand.signal_terms,
                format!(
                    "at most limits.max_signal_terms = {} signal terms in all: use fewer \
                     terms or set [limits] max_signal_terms = {} if you mean it",
                    self.max_signal_terms, demand.signal_terms
                ),
            ));
        }
        if !within(demand.text_bytes, self.max_text_bytes) {
            return Err(Error::invalid(
                "metadata.description",
                demand.text_bytes,
                format!(
                    "at most limits.max_text_bytes = {} bytes of name or description: \
                     shorten it or set [limits] max_text_bytes = {} if you mean it",
                    self.max_text_bytes, demand.text_bytes
                ),
            ));
        }
        Ok(())
    }
}

/// `value ≤ bound`, false for NaN.
fn within(value: f64, bound: f64) -> bool {
    value <= bound
}

//! The built-in plugins: every plant, controller, integrator, reference, disturbance and
//! switching law of the workspace under its stable scenario-file name (one module per
//! plant family: [`fjr`], [`underactuated`]; the integrators, references, disturbances and
//! switching laws here).

pub mod fjr;
pub mod underactuated;

use ismh::sim::signal::{BandLimitedNoise, BandLimitedNoiseParams, Chirp};
use ismh::{
    BoxedSignal, Constant, Error, Reference, Result, Signal, SignalSum, Sine, Square, Step,
    SumOfSines, SwitchingFunction, Zero,
};
use serde::{Deserialize, Serialize};

use crate::plugin;
use crate::registry::{PluginEntry, PluginKind, RunSetup, SignalPlugin};

/// The scenario's reference, or an error saying a tracking controller needs one.
pub fn reference_for(
    setup: &RunSetup<'_>,
    controller: &str,
) -> Result<Box<dyn Reference<f64> + Send + Sync>> {
    match setup.reference {
        Some(r) => r.build(),
        None => Err(Error::Config(format!(
            "controller `{controller}` tracks a link reference: add a [reference] table \
             (e.g. type = \"sine\", amplitude = 1.0, frequency = 3.0)"
        ))),
    }
}

// ---------------------------------------------------------------- references

// A reference is a signal with derivatives up to order 4: the constant and the sine are
// the same types as the disturbances of those names, registered under both kinds.
macro_rules! reference_plugin {
    ($ty:ty, $name:literal, $summary:literal, $example:expr) => {
        plugin! {
            Reference $name = $ty,
            summary: $summary,
            example: $example,
            {
                fn build(&self) -> Result<Box<dyn Reference<f64> + Send + Sync>> {
                    Signal::<f64>::validate(self, "reference")?;
                    Ok(Box::new(self.clone()))
                }
            }
        }
    };
}

reference_plugin!(
    Constant<f64>,
    "constant",
    "set point r = value",
    Constant { value: 0.5 }
);
reference_plugin!(
    Sine<f64>,
    "sine",
    "r = amplitude sin(frequency t + phase) + offset ([64] is sin 3t)",
    Sine::<f64>::paper()
);
reference_plugin!(
    SumOfSines<f64>,
    "sum_of_sines",
    "r = sum of amplitude sin(frequency t + phase) terms + offset ([65])",
    SumOfSines::<f64>::paper()
);

// ---------------------------------------------------------------- disturbances

macro_rules! signal_plugin {
    ($ty:ty, $name:literal, $summary:literal, $example:expr) => {
        plugin! {
            Disturbance $name = $ty,
            summary: $summary,
            example: $example,
            {
                fn build(&self) -> Result<BoxedSignal<f64>> {
                    Signal::<f64>::validate(self, $name)?;
                    Ok(Box::new(self.clone()))
                }
            }
        }
    };
}

signal_plugin!(Zero, "zero", "w = 0", Zero {});
signal_plugin!(
    Constant<f64>,
    "constant",
    "w = value",
    Constant { value: 0.1 }
);
signal_plugin!(
    Sine<f64>,
    "sine",
    "w = amplitude sin(frequency t + phase) + offset (the paper's w_u = sin t)",
    Sine {
        amplitude: 1.0,
        frequency: 1.0,
        phase: 0.0,
        offset: 0.0
    }
);
signal_plugin!(
    Square<f64>,
    "square",
    "square wave with MATLAB's square() phase (the paper's w_m: amplitude 1, 1 rad/s)",
    Square {
        amplitude: 1.0,
        frequency: 1.0,
        phase: 0.0
    }
);
signal_plugin!(
    Step<f64>,
    "step",
    "w = before for t < time, after from then on",
    Step {
        time: 1.0,
        before: 0.0,
        after: 0.5
    }
);

signal_plugin!(
    Chirp<f64>,
    "chirp",
    "linear sweep w = amplitude sin(phase), frequency rising from start_frequency to \
     end_frequency (rad/s) over duration s, then held",
    Chirp {
        amplitude: 1.0,
        start_frequency: 0.5,
        end_frequency: 30.0,
        duration: 20.0
    }
);
signal_plugin!(
    BandLimitedNoise<f64>,
    "band_limited_noise",
    "deterministic noise: components sines below cutoff (rad/s), seeded phases, RMS \
     amplitude/sqrt(2)",
    BandLimitedNoise::new(BandLimitedNoiseParams {
        amplitude: 1.0,
        cutoff: 30.0,
        seed: 1,
        components: 64
    })
);

/// The sum of other disturbance signals (`type = "sum"`, `terms = [...]`).
#[derive(Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SumSignal {
    /// The terms, each a disturbance plugin.
    pub terms: Vec<Box<dyn SignalPlugin>>,
}

plugin! {
    Disturbance "sum" = SumSignal,
    summary: "sum of the disturbance signals in `terms`",
    example: SumSignal {
        terms: vec![
            Box::new(Sine {
                amplitude: 1.0,
                frequency: 1.0,
                phase: 0.0,
                offset: 0.0
            }),
            Box::new(Step {
                time: 2.0,
                before: 0.0,
                after: 0.2
            }),
        ]
    },
    {
        fn build(&self) -> Result<BoxedSignal<f64>> {
            let terms = self
                .terms
                .iter()
                .map(|t| t.build())
                .collect::<Result<_>>()?;
            Ok(Box::new(SignalSum { terms }))
        }
        fn terms(&self) -> usize {
            self.terms.iter().map(|t| t.terms()).sum()
        }
    }
}

// ---------------------------------------------------------------- switching laws

macro_rules! switching_entry {
    ($name:literal, $summary:literal, $example:expr) => {
        inventory::submit! {
            PluginEntry {
                kind: PluginKind::SwitchingLaw,
                name: $name,
                summary: $summary,
                example: || serde_json::to_value(&$example),
                crate_name: env!("CARGO_PKG_NAME"),
            }
        }
    };
}

switching_entry!(
    "sign",
    "u1 = -Gamma sgn((DB)^T s): the corrected law (erratum E1)",
    SwitchingFunction::<f64>::Sign
);
switching_entry!(
    "unit_vector",
    "u1 = -Gamma xi/|xi| (Cao-Xu [61])",
    SwitchingFunction::<f64>::UnitVector
);
switching_entry!(
    "saturation",
    "boundary layer u1 = -Gamma sat(xi/width)",
    SwitchingFunction::<f64>::Saturation { width: 0.01 }
);
switching_entry!(
    "tanh",
    "smooth u1 = -Gamma tanh(xi/width)",
    SwitchingFunction::<f64>::Tanh { width: 0.01 }
);
switching_entry!(
    "paper_literal_sign_of_s",
    "the paper's printed [10], -Gamma sgn(s): diverges when DB < 0 (erratum E1)",
    SwitchingFunction::<f64>::PaperLiteralSignOfS
);
switching_entry!(
    "implicit_sign",
    "the sign law discretised implicitly for a controller sampled with period T (15.4): no chattering",
    SwitchingFunction::<f64>::ImplicitSign { period: 1e-3 }
);
switching_entry!(
    "implicit_unit_vector",
    "the unit-vector law discretised implicitly for a controller sampled with period T (15.5)",
    SwitchingFunction::<f64>::ImplicitUnitVector { period: 1e-3 }
);
switching_entry!(
    "super_twisting",
    "second-order sliding mode u = -k1 |s|^1/2 sgn s + v, dv/dt = -k2 sgn s (19.1); rate_bound = L gives Levant's k1 = 1.5 sqrt(L), k2 = 1.1 L",
    SwitchingFunction::<f64>::SuperTwisting { k1: 15.0, k2: 110.0, rate_bound: Some(100.0) }
);

// ---------------------------------------------------------------- discontinuities

macro_rules! discontinuities_entry {
    ($name:literal, $summary:literal, $value:expr) => {
        inventory::submit! {
            PluginEntry {
                kind: PluginKind::Discontinuities,
                name: $name,
                summary: $summary,
                example: || serde_json::to_value($value),
                crate_name: env!("CARGO_PKG_NAME"),
            }
        }
    };
}

discontinuities_entry!(
    "auto",
    "the default: filippov for an adaptive integrator (dopri5) with a continuous controller, none otherwise",
    ismh::Discontinuities::Auto
);
discontinuities_entry!(
    "none",
    "brute force through every jump (fixed step: O(h) chattering; dopri5 collapses on a sign law)",
    ismh::Discontinuities::None
);
discontinuities_entry!(
    "events",
    "switching-surface crossings located and switched exactly, signal jumps stepped to; a sliding motion ends the run (Zeno)",
    ismh::Discontinuities::Events
);
discontinuities_entry!(
    "filippov",
    "events, and on the surfaces the ideal sliding motion with the equivalent control u_eq (docs/method.md §17)",
    ismh::Discontinuities::Filippov
);

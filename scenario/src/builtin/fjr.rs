//! The flexible-joint robot plant \[28\]–\[29\] and its two tracking controllers,
//! iSMH and Cao–Xu, under their scenario-file names, with the names and units of their
//! signals (docs/method.md §4, §5, §9).

use std::any::Any;

use super::reference_for;
use crate::dynrun::{simulate_tracker, DynRun, MetricNaming};
use crate::plugin;
use crate::registry::{boxed_plant, Dims, DisturbanceBounds, RunSetup};
use ismh::{Condition, Result};
use ismh_controllers::{CaoXuFjrParams, IsmhFjrParams};
use ismh_plants::FlexibleJointRobot;

const FJR_DIMS: Dims = Dims {
    states: 4,
    inputs: 1,
    unmatched: 1,
};

// ---------------------------------------------------------------- plants

plugin! {
    Plant "flexible_joint" = FlexibleJointRobot<f64>,
    summary: "one-link flexible-joint robot [28]-[29]: states (q, q_dot, theta, theta_dot), input tau",
    example: FlexibleJointRobot::<f64>::paper(),
    {
        fn dims(&self) -> Dims {
            FJR_DIMS
        }
        fn family(&self) -> &'static str {
            "flexible_joint"
        }
        fn validate(&self) -> Result<()> {
            self.params.validate("plant")
        }
        fn build(&self) -> Result<Box<dyn Any + Send>> {
            Ok(boxed_plant(FlexibleJointRobot::new(self.params)?))
        }
    }
}

// ---------------------------------------------------------------- controllers

/// Units of the FJR errors (x1, x3 in rad; x2, x4 in rad/s) and of s (rad/s, like x4).
fn fjr_units() -> (Vec<String>, String) {
    let naming = fjr_naming();
    (naming.error_units, naming.sliding_unit)
}

/// A tracking controller of the FJR family: the plugin methods the two share, and the
/// sliding-variable symbol each names.
macro_rules! fjr_tracking_plugin {
    ($name:literal = $ty:ty, $symbol:literal, summary: $summary:literal, example: $example:expr) => {
        plugin! {
            Controller $name = $ty,
            summary: $summary,
            example: $example,
            {
                fn dims(&self) -> Dims {
                    FJR_DIMS
                }
                fn plant_family(&self) -> Option<&'static str> {
                    Some("flexible_joint")
                }
                fn sliding_symbol(&self) -> Option<&'static str> {
                    Some($symbol)
                }
                fn validate(&self) -> Result<()> {
                    ismh::Validate::validate(self)
                }
                fn needs_reference(&self) -> bool {
                    true
                }
                fn units(&self) -> (Vec<String>, String) {
                    fjr_units()
                }
                fn conditions(&self, bounds: DisturbanceBounds) -> Result<Vec<Condition>> {
                    // Super-twisting: the Lyapunov condition on (k₁, k₂) (§19); DB is
                    // constant on the FJR's error system.
                    let surface = ismh::IntegralSlidingSurface::new(
                        nalgebra::RowVector4::from_row_slice(&self.surface),
                    );
                    let rates = bounds.rates();
                    match ismh::sliding::super_twisting::ism_conditions(
                        &self.switching,
                        &surface,
                        &self.error_system(),
                        &[nalgebra::SVector::zeros()],
                        0.0,
                        "at e = 0",
                        |_| Ok(rates.matched),
                        rates,
                    )? {
                        Some(conditions) => Ok(conditions),
                        None => <$ty>::conditions(self, bounds.matched, bounds.unmatched),
                    }
                }
                fn simulate(
                    &self,
                    plant: Box<dyn Any + Send>,
                    setup: RunSetup<'_>,
                ) -> Result<DynRun> {
                    // The surface integral under saturation needs the actuator, which
                    // the run knows (docs/method.md §2, (2.7)).
                    let controller = self
                        .build(reference_for(&setup, $name)?)?
                        .with_anti_windup(self.anti_windup, &setup.options.actuator)?;
                    simulate_tracker(plant, controller, setup)
                }
            }
        }
    };
}

fjr_tracking_plugin!(
    "ismh_fjr" = IsmhFjrParams<f64>, "s",
    summary: "iSMH tracking controller for the FJR: ISM (corrected [10]) + nonlinear H-infinity [50]",
    example: IsmhFjrParams::<f64>::paper_sim1()
);

fjr_tracking_plugin!(
    "cao_xu_fjr" = CaoXuFjrParams<f64>, "σ",
    summary: "Cao-Xu comparison controller for the FJR [53], [56], [61]-[62]",
    example: CaoXuFjrParams::<f64>::paper_sim1()
);

/// The names of the FJR figures of merit (docs/method.md §9): errors x1…x4, command `voltage`
/// (symbol `v`, unit V) with the 10 V limit.
pub fn fjr_naming() -> MetricNaming {
    let s = |v: &str| v.to_string();
    MetricNaming {
        errors: vec![s("x1"), s("x2"), s("x3"), s("x4")],
        command: s("voltage"),
        symbol: s("v"),
        limit: Some(10.0),
        error_units: vec![s("rad"), s("rad/s"), s("rad"), s("rad/s")],
        sliding_unit: s("rad/s"),
        sliding_symbol: s("s"),
        command_unit: s("V"),
    }
}

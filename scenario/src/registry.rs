//! The plugin registry: the dynamic edge of the framework.
//!
//! The numeric core is generic and static. Scenario files need the opposite: a plant,
//! controller, integrator, reference or disturbance chosen by name at run time. Each role
//! has an object-safe trait on `f64`, tagged with [`typetag`] so a `Box<dyn …>` reads and
//! writes itself with a `type = "name"` field; its `build`/`simulate` method hands back
//! the statically typed object, so the simulation loop stays monomorphised.
//!
//! Every plugin is also entered in a listing ([`plugins`]) with an example instance, so
//! `ismh plugins` can show its parameters and the tests can round-trip every one.
//!
//! ## Adding a plugin in your own crate
//!
//! ```ignore
//! #[typetag::serde(name = "my_plant")]
//! impl ismh_scenario::registry::PlantPlugin for MyPlant { /* dims, validate, build */ }
//! ismh_scenario::register_plugin!(Plant, "my_plant", "what it is", MyPlant::default());
//! ```
//!
//! Registration works through link-time sections: a plugin crate that the final binary
//! never references contributes nothing. So a plugin crate declares itself once,
//! `ismh_scenario::plugin_crate!();` (a `pub static PLUGINS:` [`PluginCrate`]), and the
//! binary's `main` names it:
//!
//! ```ignore
//! fn main() -> std::process::ExitCode {
//!     ismh_cli::main_with(&[&my_plugins::PLUGINS])
//! }
//! ```
//!
//! Naming it links the crate; `main_with` refuses to start when a named crate has no
//! registered plugin in the binary (each [`PluginEntry`] records its crate), so a plugin
//! crate cannot drop out silently.

use std::any::Any;
use std::fmt::Debug;

use ismh::{
    AffineSystem, BoxedSignal, Condition, NumericalCheck, Observer, Reference, Result, SampleRow,
};
use ismh_controllers::storage_certificate::StorageCertificate;
use serde::Serialize;

pub use inventory;
pub use serde_json;

/// State, input and unmatched-disturbance dimensions (N, M, P) of docs/method.md §1.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
pub struct Dims {
    /// N: plant states.
    pub states: usize,
    /// M: inputs (= matched disturbance channels).
    pub inputs: usize,
    /// P: unmatched disturbance channels.
    pub unmatched: usize,
}

impl Dims {
    /// N states, M inputs, P unmatched channels.
    pub const fn new(states: usize, inputs: usize, unmatched: usize) -> Self {
        Dims {
            states,
            inputs,
            unmatched,
        }
    }
}

impl std::fmt::Display for Dims {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "{} states, {} inputs, {} unmatched channels",
            self.states, self.inputs, self.unmatched
        )
    }
}

/// A plant built from a scenario: `Box<dyn AffineSystem<f64, N, M, P> + Send + Sync>`.
pub type DynPlant<const N: usize, const M: usize, const P: usize> =
    Box<dyn AffineSystem<f64, N, M, P> + Send + Sync>;

/// Wraps a plant for [`PlantPlugin::build`].
pub fn boxed_plant<S, const N: usize, const M: usize, const P: usize>(
    plant: S,
) -> Box<dyn Any + Send>
where
    S: AffineSystem<f64, N, M, P> + Send + Sync + 'static,
{
    let plant: DynPlant<N, M, P> = Box::new(plant);
    Box::new(plant)
}

/// The concrete type behind a plugin trait object, for code that knows it (for example a
/// certificate report written for one controller type): a type test, never a name test.
///
/// Implemented for every `'static` type; reach it through [`downcast_controller`] or
/// [`downcast_plant`], which call it on the trait object and not on a box around it.
pub trait AsAny {
    /// `self` as [`Any`].
    fn as_any(&self) -> &dyn Any;
}

impl<T: Any> AsAny for T {
    fn as_any(&self) -> &dyn Any {
        self
    }
}

/// The controller plugin's parameters as their concrete type `C`, or `None` for a
/// controller of another type.
pub fn downcast_controller<C: Any>(controller: &dyn ControllerPlugin) -> Option<&C> {
    controller.as_any().downcast_ref::<C>()
}

/// The plant plugin as its concrete type `S`, or `None` for a plant of another type.
pub fn downcast_plant<S: Any>(plant: &dyn PlantPlugin) -> Option<&S> {
    plant.as_any().downcast_ref::<S>()
}

/// A plant that can be named in a scenario file.
#[typetag::serde(tag = "type")]
pub trait PlantPlugin: AsAny + Debug + Send + Sync {
    /// Its dimensions.
    fn dims(&self) -> Dims;
    /// The family of plants it belongs to: plants of one family share their equations
    /// and differ in parameters (default: its own `type` name).
    fn family(&self) -> &'static str {
        self.typetag_name()
    }
    /// Checks the parameters (names and ranges in the error).
    ///
    /// # Errors
    /// The first invalid parameter.
    fn validate(&self) -> Result<()>;
    /// The plant, as [`boxed_plant`] wraps it.
    ///
    /// # Errors
    /// Invalid parameters.
    fn build(&self) -> Result<Box<dyn Any + Send>>;
}

/// What a controller needs to know to run: everything in the scenario but the plant.
pub struct RunSetup<'a> {
    /// The reference, if the scenario has one.
    pub reference: Option<&'a dyn ReferencePlugin>,
    /// Matched disturbances (one per input, or none for zero).
    pub matched: &'a [Box<dyn SignalPlugin>],
    /// Unmatched disturbances (one per channel, or none for zero).
    pub unmatched: &'a [Box<dyn SignalPlugin>],
    /// The integrator.
    pub integrator: &'a crate::integrator::IntegratorSpec,
    /// Run settings.
    pub options: ismh::SimulationOptions<f64>,
    /// Initial plant state (empty for zero).
    pub initial_state: &'a [f64],
    /// Naming of the figures of merit.
    pub naming: crate::dynrun::MetricNaming,
    /// Watches the run: its extent, each recorded output sample, its end.
    pub observer: Option<RunObserver>,
    /// Build everything (controller design, signals, simulator set-up) and integrate
    /// nothing: the returned run is empty. `check` uses it so that it meets every
    /// set-up error a run would meet.
    pub dry_run: bool,
}

/// An observer of a run of any dimensions ([`ismh::Observer`] of dimension-free samples,
/// e.g. a progress bar): told the run's [start, end], then given each recorded output
/// sample with its simulated time, then told the run's end.
pub type RunObserver = Box<dyn Observer<dyn SampleRow> + Send>;

/// Disturbance bounds W_m, W_u (docs/method.md §1), for gain conditions.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct DisturbanceBounds {
    /// ‖w_m‖∞ bound.
    pub matched: f64,
    /// ‖w_u‖∞ bound.
    pub unmatched: f64,
    /// ‖ẇ_m‖∞ bound, `None` when a matched signal jumps or has no closed-form bound on
    /// its derivative (the L of super-twisting, docs/method.md §19).
    pub matched_rate: Option<f64>,
    /// ‖ẇ_u‖∞ bound, as `matched_rate`.
    pub unmatched_rate: Option<f64>,
}

impl DisturbanceBounds {
    /// The derivative bounds, as the super-twisting conditions take them.
    pub fn rates(&self) -> ismh::sliding::super_twisting::DisturbanceRates {
        ismh::sliding::super_twisting::DisturbanceRates {
            matched: self.matched_rate,
            unmatched: self.unmatched_rate,
        }
    }
}

/// A controller that can be named in a scenario file.
///
/// Besides building and running itself, a controller plugin says what it is: the plant
/// family it was designed for ([`ControllerPlugin::plant_family`]), how its signals are named
/// ([`ControllerPlugin::units`], [`ControllerPlugin::sliding_symbol`]) and the gain
/// conditions of its theory. Code that knows a plugin's concrete type reaches it by
/// [`downcast_controller`], never by comparing names.
#[typetag::serde(tag = "type")]
pub trait ControllerPlugin: AsAny + Debug + Send + Sync {
    /// The plant dimensions it is designed for.
    fn dims(&self) -> Dims;
    /// Checks the parameters.
    ///
    /// # Errors
    /// The first invalid parameter.
    fn validate(&self) -> Result<()>;
    /// Units of its tracking-error components and of its sliding variable, for plot
    /// labels (default: none).
    fn units(&self) -> (Vec<String>, String) {
        (Vec::new(), String::new())
    }
    /// Whether it needs a `reference` in the scenario.
    fn needs_reference(&self) -> bool {
        false
    }
    /// The symbol of its sliding variable in figures and reports when it differs from the
    /// name of its sliding column (Cao–Xu's conventional integral surface is `σ`, recorded
    /// as `s`). `None` (the default): the column's name, [`ismh::Controller::sliding_name`].
    fn sliding_symbol(&self) -> Option<&'static str> {
        None
    }
    /// The plant family it was designed for ([`PlantPlugin::family`]), if one; a
    /// scenario that pairs it with a plant of another family is refused by `check`,
    /// while plants of the same family with other parameters (a nominal design against
    /// a perturbed plant) are accepted. `None` (the default) accepts any plant of the
    /// right dimensions.
    fn plant_family(&self) -> Option<&'static str> {
        None
    }
    /// The gain conditions of its theory for the given disturbance bounds (reported, not
    /// enforced).
    ///
    /// # Errors
    /// Parameters for which the conditions cannot be evaluated.
    fn conditions(&self, _bounds: DisturbanceBounds) -> Result<Vec<Condition>> {
        Ok(Vec::new())
    }
    /// The margins of its design's certificates next to what the numerics behind them
    /// resolve (docs/method.md §10, §11): for a Riccati design, the level γ against the
    /// certified ‖T_zw‖∞ and the HJI margin δ, with the equation's residual and
    /// condition estimate. Default: none (no design equation).
    ///
    /// # Errors
    /// Parameters for which the design fails.
    fn numerics(&self) -> Result<Vec<NumericalCheck>> {
        Ok(Vec::new())
    }
    /// The certificate of its storage function, if it has one: the HJI verification,
    /// the certified region, γ* and γ, and the linear loop w_u → z that `ismh certify`
    /// reports (docs/method.md §3, §13). Default: none. A regulator built on
    /// `ismh_controllers::regulator::assemble_regulator` has it in one line:
    /// `Ok(Some(ismh_controllers::regulator_certificate(d.design, d.certificate)))`.
    ///
    /// # Errors
    /// Parameters for which the design fails.
    fn certificate(&self) -> Result<Option<Box<dyn StorageCertificate>>> {
        Ok(None)
    }
    /// Builds itself and simulates the plant (from [`PlantPlugin::build`]); most
    /// implementations are one call of [`crate::dynrun::simulate_static`].
    ///
    /// # Errors
    /// Set-up errors; a run-time failure is kept in the returned run.
    fn simulate(
        &self,
        plant: Box<dyn Any + Send>,
        setup: RunSetup<'_>,
    ) -> Result<crate::dynrun::DynRun>;
}

/// A reference signal that can be named in a scenario file.
#[typetag::serde(tag = "type")]
pub trait ReferencePlugin: Debug + Send + Sync {
    /// The reference.
    ///
    /// # Errors
    /// Invalid parameters.
    fn build(&self) -> Result<Box<dyn Reference<f64> + Send + Sync>>;
}

/// A disturbance signal that can be named in a scenario file.
#[typetag::serde(tag = "type")]
pub trait SignalPlugin: Debug + Send + Sync {
    /// The signal.
    ///
    /// # Errors
    /// Invalid parameters.
    fn build(&self) -> Result<BoxedSignal<f64>>;
    /// How many elementary signals it sums (1, or the terms of a sum), for the resource
    /// bounds of [`crate::limits`].
    fn terms(&self) -> usize {
        1
    }
}

/// The roles a plugin can play.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum PluginKind {
    /// [`PlantPlugin`].
    Plant,
    /// [`ControllerPlugin`].
    Controller,
    /// [`IntegratorSpec`](crate::integrator::IntegratorSpec).
    Integrator,
    /// [`ReferencePlugin`].
    Reference,
    /// [`SignalPlugin`] (disturbances).
    Disturbance,
    /// Switching laws (the `switching` field of the sliding-mode controllers).
    SwitchingLaw,
    /// Treatments of the discontinuities (the `discontinuities` field of `[simulation]`,
    /// docs/method.md §17).
    Discontinuities,
}

impl PluginKind {
    /// The role in words, for messages (`plant`, `switching law`).
    pub fn noun(self) -> &'static str {
        match self {
            PluginKind::Plant => "plant",
            PluginKind::Controller => "controller",
            PluginKind::Integrator => "integrator",
            PluginKind::Reference => "reference",
            PluginKind::Disturbance => "disturbance",
            PluginKind::SwitchingLaw => "switching law",
            PluginKind::Discontinuities => "treatment of discontinuities",
        }
    }

    /// Where the plugin goes in a scenario file.
    pub fn section(self) -> &'static str {
        match self {
            PluginKind::Plant => "[plant]",
            PluginKind::Controller => "[controller]",
            PluginKind::Integrator => "[integrator]",
            PluginKind::Reference => "[reference]",
            PluginKind::Disturbance => "[disturbances] matched/unmatched",
            PluginKind::SwitchingLaw => "controller.switching",
            PluginKind::Discontinuities => "simulation.discontinuities",
        }
    }
}

/// One entry of the plugin listing.
pub struct PluginEntry {
    /// Its role.
    pub kind: PluginKind,
    /// The `type` name used in files.
    pub name: &'static str,
    /// One line on what it is.
    pub summary: &'static str,
    /// An example instance, serialised exactly as a scenario file holds it.
    pub example: fn() -> serde_json::Result<serde_json::Value>,
    /// The package name of the crate that registered it (`CARGO_PKG_NAME`, filled in by
    /// [`register_plugin!`](crate::register_plugin) and [`plugin!`](crate::plugin) in that crate).
    pub crate_name: &'static str,
}

inventory::collect!(PluginEntry);

/// Every registered plugin, sorted by role and name.
pub fn plugins() -> Vec<&'static PluginEntry> {
    let mut all: Vec<&'static PluginEntry> = inventory::iter::<PluginEntry>.into_iter().collect();
    all.sort_by_key(|e| (e.kind, e.name));
    all
}

/// A crate that contributes plugins, as its `main` names it so that the crate is linked
/// and a crate without registered plugins is refused, not silently dropped (see the
/// module documentation). Declared in the plugin crate by [`plugin_crate!`](crate::plugin_crate).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct PluginCrate {
    /// The crate's package name (`CARGO_PKG_NAME`), as its [`PluginEntry::crate_name`]s
    /// record it.
    pub name: &'static str,
}

impl PluginCrate {
    /// The registered plugins of this crate (empty when the crate's registrations did
    /// not reach the binary).
    pub fn plugins(&self) -> Vec<&'static PluginEntry> {
        plugins()
            .into_iter()
            .filter(|e| e.crate_name == self.name)
            .collect()
    }
}

/// Declares the crate that invokes it as a plugin crate: expands to
/// `pub static PLUGINS: `[`PluginCrate`] carrying the crate's package name, for the
/// binary's `main` to name (`ismh_cli::main_with(&[&my_plugins::PLUGINS])`).
#[macro_export]
macro_rules! plugin_crate {
    () => {
        /// The plugins of this crate, for `ismh_cli::main_with(&[&…::PLUGINS])`: naming
        /// it in `main` links the crate, and the command line refuses to start when none
        /// of its plugins is registered.
        pub static PLUGINS: $crate::registry::PluginCrate = $crate::registry::PluginCrate {
            name: ::core::env!("CARGO_PKG_NAME"),
        };
    };
}

/// Declares a plugin once: its role, its scenario-file `type` name, its type, a one-line
/// summary, an example value and the body of its trait implementation. The name is
/// given to typetag (so files can name it) and to the listing (so `ismh plugins` shows
/// it and the tests round-trip it) from this one place.
///
/// ```ignore
/// ismh_scenario::plugin! {
///     Plant "my_plant" = MyPlant,
///     summary: "what it is",
///     example: MyPlant::default(),
///     {
///         fn dims(&self) -> Dims { /* … */ }
///         fn validate(&self) -> ismh::Result<()> { /* … */ }
///         fn build(&self) -> ismh::Result<Box<dyn std::any::Any + Send>> { /* … */ }
///     }
/// }
/// ```
///
/// The crate that uses it depends on `typetag` (its generated code names it).
#[macro_export]
macro_rules! plugin {
    ($kind:ident $name:literal = $ty:ty, summary: $summary:literal, example: $example:expr, { $($body:tt)* }) => {
        $crate::plugin!(@impl $kind, $name, $ty, { $($body)* });
        $crate::register_plugin!($kind, $name, $summary, $example);
    };
    (@impl Plant, $name:literal, $ty:ty, { $($body:tt)* }) => {
        #[typetag::serde(name = $name)]
        impl $crate::registry::PlantPlugin for $ty { $($body)* }
    };
    (@impl Controller, $name:literal, $ty:ty, { $($body:tt)* }) => {
        #[typetag::serde(name = $name)]
        impl $crate::registry::ControllerPlugin for $ty { $($body)* }
    };
    (@impl Reference, $name:literal, $ty:ty, { $($body:tt)* }) => {
        #[typetag::serde(name = $name)]
        impl $crate::registry::ReferencePlugin for $ty { $($body)* }
    };
    (@impl Disturbance, $name:literal, $ty:ty, { $($body:tt)* }) => {
        #[typetag::serde(name = $name)]
        impl $crate::registry::SignalPlugin for $ty { $($body)* }
    };
}

/// Registers a plugin in the listing only (the lower half of [`plugin!`](crate::plugin), for an
/// implementation written out by hand): role (`Plant`, `Controller`, `Integrator`,
/// `Reference`, `Disturbance`), the `type` name given to `#[typetag::serde(name = …)]`,
/// a one-line summary and an example value.
#[macro_export]
macro_rules! register_plugin {
    (Plant, $name:literal, $summary:literal, $example:expr) => {
        $crate::register_plugin!(@entry Plant, PlantPlugin, $name, $summary, $example);
    };
    (Controller, $name:literal, $summary:literal, $example:expr) => {
        $crate::register_plugin!(@entry Controller, ControllerPlugin, $name, $summary, $example);
    };
    (Reference, $name:literal, $summary:literal, $example:expr) => {
        $crate::register_plugin!(@entry Reference, ReferencePlugin, $name, $summary, $example);
    };
    (Disturbance, $name:literal, $summary:literal, $example:expr) => {
        $crate::register_plugin!(@entry Disturbance, SignalPlugin, $name, $summary, $example);
    };
    (@entry $kind:ident, $trait:ident, $name:literal, $summary:literal, $example:expr) => {
        $crate::registry::inventory::submit! {
            $crate::registry::PluginEntry {
                kind: $crate::registry::PluginKind::$kind,
                name: $name,
                summary: $summary,
                example: || {
                    let boxed: Box<dyn $crate::registry::$trait> = Box::new($example);
                    $crate::registry::serde_json::to_value(&boxed)
                },
                crate_name: ::core::env!("CARGO_PKG_NAME"),
            }
        }
    };
}

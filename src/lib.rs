//! # ismh-cli — experiments, files and the `ismh` command line
//!
//! The facade of the workspace: re-exports the core ([`ismh`]), the plants, controllers
//! and integrators, and provides the paper's simulation study ([`paper`]), file output
//! ([`output`]) and the shared command line of the paper examples ([`examples`]).
#![cfg_attr(
    not(test),
    deny(clippy::unwrap_used, clippy::expect_used, clippy::panic)
)]

pub mod builtin;
pub mod builtin_underactuated;
pub mod certify;
pub mod cli;
pub mod dynrun;
pub mod error;
pub mod examples;
pub mod figures;
pub mod output;
pub mod paper;
pub mod plot;
pub mod registry;
pub mod report;
pub mod scenario;
pub mod sweep;

pub use error::{CliError, Result};
pub use ismh;
pub use ismh_controllers as controllers;
pub use ismh_integrators as integrators;
pub use ismh_plants as plants;

/// The README's code blocks, compiled and run as doc tests.
#[cfg(doctest)]
#[doc = include_str!("../README.md")]
pub struct ReadmeDoctests;

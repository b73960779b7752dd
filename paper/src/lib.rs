//! # ismh-paper — the paper's simulation study
//!
//! The study's simulations ([`study`], docs/method.md §8), the `reproduce` report of
//! Figures 3–7 ([`report`]), the FJR H∞ certificate report ([`certify`], §6) and the
//! command line of the paper examples ([`examples`]). This is the only crate that
//! singles out the paper's plugins (the flexible-joint robot, iSMH, Cao–Xu); the generic
//! crates reach every plugin through its traits.
#![cfg_attr(
    not(test),
    deny(clippy::unwrap_used, clippy::expect_used, clippy::panic)
)]

pub mod certify;
pub mod examples;
pub mod report;
pub mod study;
mod variant;

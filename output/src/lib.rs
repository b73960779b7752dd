//! # ismh-output — what a run leaves behind
//!
//! Result files (trajectory CSV, `metrics.json` with the figure names of docs/method.md
//! §9, conditions), figures (stacked time-series panels as SVG and PNG, overlays in the
//! layout of the paper's Figures 3–6) and progress bars for long runs.
#![cfg_attr(
    not(test),
    deny(clippy::unwrap_used, clippy::expect_used, clippy::panic)
)]

pub mod figures;
pub mod files;
pub mod plot;
pub mod progress;

//! The scenario files of the report, embedded, and the variants made from them.

use std::path::PathBuf;

use ismh_scenario::scenario::{LoadedScenario, Scenario};
use ismh_scenario::{CliError, Result};

use crate::variant::in_file;

/// The scenario files shipped in `scenarios/`, embedded so the binary reproduces the
/// paper from any folder.
pub const SCENARIOS: [(&str, &str); 10] = [
    (
        "paper_sim1_ismh.toml",
        include_str!("../../../scenarios/paper_sim1_ismh.toml"),
    ),
    (
        "paper_sim1_cao_xu.toml",
        include_str!("../../../scenarios/paper_sim1_cao_xu.toml"),
    ),
    (
        "paper_sim2_ismh.toml",
        include_str!("../../../scenarios/paper_sim2_ismh.toml"),
    ),
    (
        "paper_sim2_cao_xu.toml",
        include_str!("../../../scenarios/paper_sim2_cao_xu.toml"),
    ),
    (
        "paper_fig7_ismh.toml",
        include_str!("../../../scenarios/paper_fig7_ismh.toml"),
    ),
    (
        "sim1_ismh_gamma_above_bound.toml",
        include_str!("../../../scenarios/sim1_ismh_gamma_above_bound.toml"),
    ),
    (
        "sim1_ismh_saturated.toml",
        include_str!("../../../scenarios/sim1_ismh_saturated.toml"),
    ),
    (
        "sim1_ismh_sampled_10khz.toml",
        include_str!("../../../scenarios/sim1_ismh_sampled_10khz.toml"),
    ),
    (
        "sim1_cao_xu_sampled_10khz.toml",
        include_str!("../../../scenarios/sim1_cao_xu_sampled_10khz.toml"),
    ),
    (
        "sim1_ismh_smooth_matched.toml",
        include_str!("../../../scenarios/sim1_ismh_smooth_matched.toml"),
    ),
];

/// The text of an embedded scenario file.
fn embedded(file: &str) -> Result<&'static str> {
    SCENARIOS
        .iter()
        .find(|(f, _)| *f == file)
        .map(|(_, text)| *text)
        .ok_or_else(|| CliError::Internal(format!("no embedded scenario {file}")))
}

/// The embedded `file` with these keys replaced, `simulation.end` set to `horizon`
/// (when given) and `metadata.name` to `key`, checked.
pub(crate) fn variant(
    key: &str,
    file: &str,
    overrides: &[(&str, toml::Value)],
    horizon: Option<f64>,
) -> Result<LoadedScenario> {
    let path = PathBuf::from("scenarios").join(file);
    let mut all: Vec<(&str, toml::Value)> = overrides.to_vec();
    if let Some(h) = horizon {
        all.push(("simulation.end", toml::Value::Float(h)));
    }
    all.push(("metadata.name", toml::Value::String(key.to_string())));
    let scenario = Scenario::parse_toml_with(embedded(file)?, &path, &all)?;
    let report = scenario.check().map_err(in_file(&path))?;
    Ok(LoadedScenario {
        path,
        scenario,
        report,
    })
}

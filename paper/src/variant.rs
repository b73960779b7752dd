//! Variants of a scenario text for the report and the certificate: the TOML values that
//! override its keys (`Scenario::parse_toml_with`), and the errors of checking and
//! running a variant, named by its file.

use std::path::Path;

use ismh_scenario::dynrun::DynRun;
use ismh_scenario::{CliError, Result};

/// `controller.hinf_from` of a run whose H∞ term is never switched on (s).
pub(crate) const HINF_NEVER: f64 = 1e12;

/// A TOML table of these entries, in this order.
pub(crate) fn table(entries: &[(&str, toml::Value)]) -> toml::Value {
    toml::Value::Table(
        entries
            .iter()
            .map(|(k, v)| (k.to_string(), v.clone()))
            .collect(),
    )
}

/// A TOML string.
pub(crate) fn string(v: &str) -> toml::Value {
    toml::Value::String(v.to_string())
}

/// `reference = {type = "constant", value = 0.0}`: q_d = 0.
pub(crate) fn zero_reference() -> toml::Value {
    table(&[
        ("type", string("constant")),
        ("value", toml::Value::Float(0.0)),
    ])
}

/// The wrapper of a scenario error of the variant of the file `path`, for `map_err`.
pub(crate) fn in_file(path: &Path) -> impl FnOnce(ismh::Error) -> CliError + '_ {
    move |source| CliError::Scenario {
        path: path.to_path_buf(),
        source,
    }
}

/// The run, unless it stopped before its end time ([`CliError::RunFailed`] naming the
/// file `path`).
pub(crate) fn completed(run: DynRun, path: &Path) -> Result<DynRun> {
    match &run.failure {
        Some(failure) => Err(CliError::RunFailed {
            path: path.to_path_buf(),
            source: failure.clone(),
        }),
        None => Ok(run),
    }
}

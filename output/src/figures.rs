//! Figures of runs: one overview per run, and overlays of several runs in the layout of
//! the paper's Figures 3–6 (errors; sliding variable and command).

use std::path::{Path, PathBuf};

use crate::plot::{write_figure, Figure, Panel, PlotError, Trace};
use ismh_scenario::dynrun::{DynRun, MetricNaming};

/// A run with the label it gets in legends.
pub struct Labelled<'a> {
    /// Legend label.
    pub label: String,
    /// The run.
    pub run: &'a DynRun,
}

/// The columns a figure needs, extracted once.
struct Columns {
    label: String,
    t: Vec<f64>,
    errors: Vec<(String, String, Vec<f64>)>,
    sliding: Vec<f64>,
    command: Vec<f64>,
    naming: MetricNaming,
}

fn columns(l: &Labelled<'_>) -> Columns {
    let run = l.run;
    let get = |name: &str| run.column(name).unwrap_or_default();
    let naming = run.naming.clone();
    let errors = naming
        .errors
        .iter()
        .enumerate()
        .map(|(i, e)| {
            let unit = naming.error_units.get(i).cloned().unwrap_or_default();
            (e.clone(), unit, get(e))
        })
        .collect();
    let sliding = run
        .column("s")
        .or_else(|| run.column("s_1"))
        .unwrap_or_default();
    let command = run
        .column(&naming.command)
        .or_else(|| run.column(&format!("{}_1", naming.command)))
        .unwrap_or_default();
    Columns {
        label: l.label.clone(),
        t: get("t"),
        errors,
        sliding,
        command,
        naming,
    }
}

/// What a panel of an overlay figure shows.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Quantity {
    /// Tracking-error component `i` (x1 is 0).
    Error(usize),
    /// The sliding variable (each run's symbol: s, or σ for Cao–Xu).
    Sliding,
    /// The actuator command (with its limit drawn).
    Command,
}

/// The title and y label of a sliding-variable panel, true to the runs drawn: one
/// symbol when they share it, else each run's symbol with its label.
fn sliding_texts(cols: &[Columns]) -> (String, String) {
    let unit = cols
        .first()
        .map(|c| c.naming.sliding_unit.clone())
        .unwrap_or_default();
    let symbols: Vec<&str> = cols
        .iter()
        .map(|c| c.naming.sliding_symbol.as_str())
        .collect();
    match symbols.split_first() {
        Some((one, rest)) if rest.iter().all(|s| s == one) => (
            format!("Sliding variable {one}"),
            MetricNaming::label(one, &unit),
        ),
        _ => {
            let each: Vec<String> = cols
                .iter()
                .map(|c| format!("{} for {}", c.naming.sliding_symbol, c.label))
                .collect();
            (
                format!("Sliding variables ({})", each.join(", ")),
                MetricNaming::label(&symbols.join(", "), &unit),
            )
        }
    }
}

/// Writes `<stem>.svg/png` with one panel per quantity, every run overlaid in each.
///
/// # Errors
/// Plotting or I/O errors naming the file.
pub fn write_overlay(
    stem: &Path,
    title: &str,
    runs: &[Labelled<'_>],
    quantities: &[Quantity],
    shade_before: Option<f64>,
) -> Result<Vec<PathBuf>, PlotError> {
    let cols: Vec<Columns> = runs.iter().map(columns).collect();
    let Some(first) = cols.first() else {
        return Ok(Vec::new());
    };
    let quantities: Vec<Quantity> = quantities
        .iter()
        .copied()
        .filter(|q| !matches!(q, Quantity::Error(i) if *i >= first.errors.len()))
        .collect();
    let texts: Vec<(String, String)> = quantities
        .iter()
        .map(|q| match q {
            Quantity::Error(i) => {
                let (name, unit, _) = &first.errors[*i];
                (
                    format!("Tracking error {name}"),
                    MetricNaming::label(name, unit),
                )
            }
            Quantity::Sliding => sliding_texts(&cols),
            Quantity::Command => (
                format!("Actuator {}", first.naming.command),
                MetricNaming::label(&first.naming.command, &first.naming.command_unit),
            ),
        })
        .collect();
    let panels: Vec<Panel<'_>> = quantities
        .iter()
        .zip(&texts)
        .map(|(q, (title, y_label))| Panel {
            title,
            y_label,
            traces: cols
                .iter()
                .filter_map(|c| {
                    let y = match q {
                        Quantity::Error(i) => &c.errors.get(*i)?.2,
                        Quantity::Sliding => &c.sliding,
                        Quantity::Command => &c.command,
                    };
                    Some(Trace {
                        label: &c.label,
                        t: &c.t,
                        y,
                    })
                })
                .collect(),
            limits: match (q, first.naming.limit) {
                (Quantity::Command, Some(l)) => vec![l, -l],
                _ => Vec::new(),
            },
            shade_before,
            x_range: None,
            y_from: None,
            palette_from: 0,
        })
        .collect();
    write_figure(
        stem,
        &Figure {
            title,
            x_label: "t [s]",
            panels,
        },
    )
}

/// The overview of one run: every error component, the sliding variable and the command.
pub fn write_overview(stem: &Path, title: &str, run: &DynRun) -> Result<Vec<PathBuf>, PlotError> {
    let runs = [Labelled {
        label: run.controller.clone(),
        run,
    }];
    let mut quantities: Vec<Quantity> = (0..run.naming.errors.len()).map(Quantity::Error).collect();
    quantities.extend([Quantity::Sliding, Quantity::Command]);
    write_overlay(stem, title, &runs, &quantities, None)
}

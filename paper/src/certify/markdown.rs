//! The certificate section of the `reproduce` report, as markdown.

use std::fmt::Write as _;

use ismh_controllers::DerivativeModel;

use super::render::{fmt_g, model_name, opt};
use super::{HinfReport, ScenarioCertificate};

/// The "H∞ certificate and L2 gains" section of the `reproduce` report for several
/// certified scenarios (label, certificate), as markdown.
pub fn markdown_section(certs: &[(&str, &ScenarioCertificate)]) -> String {
    let mut md = String::new();
    let _ = writeln!(md, "## H∞ certificate and L2 gains\n");
    write_intro(&mut md, certs);
    write_table(&mut md, certs);
    let _ = writeln!(md);
    write_findings(&mut md, certs);
    let _ = writeln!(md);
    md
}

/// What the three gains are, and the settings of the simulations (those of the first
/// certificate with an H∞ part).
fn write_intro(md: &mut String, certs: &[(&str, &ScenarioCertificate)]) {
    let settings = certs
        .iter()
        .find_map(|(_, c)| c.hinf.as_ref())
        .map_or_else(String::new, |h| {
            let step = h.options.step.map_or_else(
                || "the scenario's integrator".to_string(),
                |s| format!("RK4 at h = {s:e} s"),
            );
            format!(
                ", {step}, the peak sine for {} periods with the last {} as the window, \
                 the other runs {} s",
                h.options.periods, h.options.window_periods, h.options.horizon
            )
        });
    let _ = writeln!(
        md,
        "From `ismh certify` (module `certify`). z = (u0, ρx) with ρ = 1. *Certified*: the \
         smallest γ for which the corrected [43]–[47] give H ≤ 0, over the free β2, β5 and ε \
         → 0⁺, by the exact test and by the paper's sufficient [49]; it is a statement about \
         the exact, ideal-sliding error system [35]–[36]. *True*: the H∞ norm of the linear \
         closed loop on the sliding manifold (Hamiltonian iteration, checked by a frequency \
         sweep), for exact derivatives and for the nominal derivatives the realisable \
         controller uses (then the controller runs a different linear system in (x1, x2, \
         x3, x̂4)). *Empirical*: γ̂ = ‖z‖₂/‖w_u‖₂ simulated from rest with q_d = 0 and w_m = \
         0, with each scenario's own controller (its derivative model, Γ and switching \
         law){settings}; 'run' is over the whole run from x(0) = 0, 'steady' over the last whole \
         periods of a sine at the peak frequency of the matching model.\n",
    );
}

/// One row of the table: a label and a cell per certificate (`—` without an H∞ part).
fn write_row(
    md: &mut String,
    certs: &[(&str, &ScenarioCertificate)],
    label: &str,
    cell: &dyn Fn(&HinfReport) -> String,
) {
    let cells: Vec<String> = certs
        .iter()
        .map(|(_, c)| c.hinf.as_ref().map_or_else(|| "—".to_string(), cell))
        .collect();
    let _ = writeln!(md, "| {label} | {} |", cells.join(" | "));
}

/// A true gain with its peak frequency.
fn true_gain_cell(h: &HinfReport, derivatives: DerivativeModel, hinf_on: bool) -> String {
    h.true_gain(derivatives, hinf_on).map_or_else(
        || "—".to_string(),
        |g| format!("{} (at {:.3} rad/s)", fmt_g(g.value), g.peak_frequency),
    )
}

/// The largest γ̂ over the runs from rest with u0 on or off, with its signal.
fn largest_gamma_hat_cell(h: &HinfReport, hinf_on: bool) -> String {
    h.empirical
        .iter()
        .filter(|e| e.hinf_on == hinf_on)
        .max_by(|a, b| a.gamma_hat.total_cmp(&b.gamma_hat))
        .map_or_else(
            || "—".to_string(),
            |e| format!("{} ({})", fmt_g(e.gamma_hat), e.signal),
        )
}

/// The table: one column per certificate; the certified γ, the true gains and the
/// empirical γ̂.
fn write_table(md: &mut String, certs: &[(&str, &ScenarioCertificate)]) {
    let _ = writeln!(
        md,
        "| | {} |\n|---|{}",
        certs
            .iter()
            .map(|(l, _)| l.to_string())
            .collect::<Vec<_>>()
            .join(" | "),
        "---:|".repeat(certs.len())
    );
    let mut row = |label: &str, cell: &dyn Fn(&HinfReport) -> String| {
        write_row(md, certs, label, cell);
    };
    row("certified γ, exact test", &|h| opt(h.exact.smallest_gamma));
    row("certified γ, paper's [49]", &|h| {
        opt(h.paper49.smallest_gamma)
    });
    row("ρ range with a certificate (exact test)", &|h| {
        format!("ρ < {}", fmt_g(h.exact.feasible_rho_limit))
    });
    for derivatives in [DerivativeModel::Exact, DerivativeModel::Nominal] {
        let model = model_name(derivatives);
        for (on, u0) in [(true, "with u0"), (false, "u0 off")] {
            row(&format!("true gain, {model} derivatives, {u0}"), &|h| {
                true_gain_cell(h, derivatives, on)
            });
        }
    }
    row("derivative model of the simulated controller", &|h| {
        model_name(h.derivatives).to_string()
    });
    for (on, label) in [(true, "with u0"), (false, "u0 off")] {
        row(
            &format!("empirical γ̂, sine at the peak, steady state, {label}"),
            &|h| opt(h.peak_run(on).and_then(|e| e.steady_gamma_hat)),
        );
        row(
            &format!("largest empirical γ̂ over the runs from rest, {label}"),
            &|h| largest_gamma_hat_cell(h, on),
        );
    }
}

/// Per certificate: whether the certified γ bounds the true gains with u0, and E8.
fn write_findings(md: &mut String, certs: &[(&str, &ScenarioCertificate)]) {
    for (label, c) in certs {
        let Some(h) = &c.hinf else { continue };
        if let (Some(e), Some(ex), Some(no)) = (
            h.exact.smallest_gamma,
            h.true_gain(DerivativeModel::Exact, true),
            h.true_gain(DerivativeModel::Nominal, true),
        ) {
            let _ = writeln!(
                md,
                "* {label}: the certified γ = {} {} the true gain {} of the exact model \
                 (margin {}), {} the {} of the nominal-derivative system the controller \
                 actually runs{}",
                fmt_g(e),
                if ex.value <= e {
                    "bounds"
                } else {
                    "does NOT bound"
                },
                fmt_g(ex.value),
                fmt_g(e - ex.value),
                if no.value <= e { "and also" } else { "but not" },
                fmt_g(no.value),
                if no.value <= e {
                    "."
                } else {
                    ": for the realisable controller the certificate guarantees nothing."
                }
            );
        }
        let _ = writeln!(md, "* {label}: {}", h.e8.statement);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::certify::fixtures::{certificate_with_runs, numbers_not_in_json};

    #[test]
    fn every_number_of_the_table_is_in_the_json_it_came_from() {
        let cert = certificate_with_runs();
        let md = markdown_section(&[("set 1 [67]", &cert)]);
        let json = serde_json::to_value(&cert).unwrap();
        let h = cert.hinf.as_ref().unwrap();
        // The margin of the first bullet is a difference of two JSON numbers.
        let exact = h.true_gain(DerivativeModel::Exact, true).unwrap().value;
        let margin = fmt_g(h.exact.smallest_gamma.unwrap() - exact);
        let text = md.replace(&format!("(margin {margin})"), "");
        let missing = numbers_not_in_json(&text, &json);
        // The intro's fixed ρ = 1, x(0) = 0, q_d = 0, w_m = 0 are values of the JSON too.
        assert!(missing.is_empty(), "not in the JSON: {missing:?}\n{md}");
    }

    #[test]
    fn one_column_per_certificate_and_a_dash_without_an_h_infinity_part() {
        let ismh = certificate_with_runs();
        let mut other = ismh.clone();
        other.hinf = None;
        let md = markdown_section(&[("a", &ismh), ("b", &other)]);
        let rows: Vec<&str> = md.lines().filter(|l| l.starts_with("| ")).collect();
        assert_eq!(rows[0], "| | a | b |");
        // Header, 3 certified rows, 4 true gains, the derivative model, 2 × 2 empirical.
        assert_eq!(rows.len(), 1 + 3 + 4 + 1 + 4);
        for row in &rows[1..] {
            assert_eq!(row.matches(" | ").count(), 2, "{row}");
            assert!(row.ends_with(" | — |"), "{row}");
        }
        let largest = rows
            .iter()
            .find(|r| r.contains("largest empirical γ̂ over the runs from rest, with u0"))
            .unwrap();
        let h = ismh.hinf.as_ref().unwrap();
        let best = h
            .empirical
            .iter()
            .filter(|e| e.hinf_on)
            .map(|e| e.gamma_hat);
        let best = best.fold(f64::NEG_INFINITY, f64::max);
        assert!(largest.contains(&fmt_g(best)));
        // Bullets only for the certificate with an H∞ part.
        assert_eq!(md.matches("\n* a: ").count(), 2);
        assert_eq!(md.matches("\n* b: ").count(), 0);
    }
}

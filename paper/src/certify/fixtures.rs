//! Scenarios and certificates the unit tests of the certificate share.

use std::f64::consts::TAU;

use ismh_controllers::DerivativeModel;
use ismh_scenario::scenario::LoadedScenario;

use super::{certify, CertifyOptions, EmpiricalGain, ScenarioCertificate, SignalKind};
use crate::report::scenarios::variant;

/// An embedded scenario file with these keys replaced, checked.
pub(super) fn loaded(file: &str, overrides: &[(&str, toml::Value)]) -> LoadedScenario {
    variant("test", file, overrides, None).unwrap()
}

/// The analysis only (no simulations) with the default settings.
pub(super) fn analysis() -> CertifyOptions {
    CertifyOptions {
        simulate: false,
        ..CertifyOptions::default()
    }
}

/// The certificate of simulation 1 without simulations, with two made-up empirical
/// runs (one sine with a window, one noise run whose ISM condition fails) so that every
/// part of the text and the markdown has numbers in it.
pub(super) fn certificate_with_runs() -> ScenarioCertificate {
    let mut cert = certify(&loaded("paper_sim1_ismh.toml", &[]), &analysis()).unwrap();
    let Some(h) = cert.hinf.as_mut() else {
        panic!("simulation 1 has an H∞ part")
    };
    let norm = h.true_gain(DerivativeModel::Nominal, true).unwrap().value;
    let peak = h
        .true_gain(DerivativeModel::Nominal, true)
        .unwrap()
        .peak_frequency;
    h.empirical = vec![
        EmpiricalGain {
            signal: format!("sine, {peak:.4} rad/s"),
            kind: SignalKind::Sine,
            frequency: Some(peak),
            hinf_on: true,
            derivatives: DerivativeModel::Nominal,
            horizon: 20.0 * TAU / peak,
            signal_bound: 1.0,
            sliding_guaranteed: true,
            gamma_hat: 0.2468013,
            steady_window: Some([10.0 * TAU / peak, 20.0 * TAU / peak]),
            steady_gamma_hat: Some(0.2531357),
            gain_at_frequency: Some(norm),
            true_norm: norm,
            rhs_evals: 1234,
        },
        EmpiricalGain {
            signal: "noise < 28.068 rad/s, seed 1, 32 sines, w(0) = 0".into(),
            kind: SignalKind::Noise,
            frequency: None,
            hinf_on: false,
            derivatives: DerivativeModel::Nominal,
            horizon: 6.0,
            signal_bound: 3.918265,
            sliding_guaranteed: false,
            gamma_hat: 0.1262214,
            steady_window: None,
            steady_gamma_hat: None,
            gain_at_frequency: None,
            true_norm: 0.2863781,
            rhs_evals: 5678,
        },
    ];
    cert
}

/// Every number in `text`: runs of digits with an optional fraction and exponent, not
/// part of a name (`x1`, `β6`, `u0`, `d4`, `x̂4`) or of an equation label (`[44]`).
pub(super) fn numbers_in(text: &str) -> Vec<String> {
    let chars: Vec<char> = text.chars().collect();
    let is_name = |c: char| c.is_alphanumeric() || c == '_' || ('\u{300}'..='\u{36f}').contains(&c);
    let mut out = Vec::new();
    let mut i = 0;
    while i < chars.len() {
        let starts = chars[i].is_ascii_digit()
            && (i == 0 || !(is_name(chars[i - 1]) || matches!(chars[i - 1], '[' | '.' | '§')));
        if !starts {
            i += 1;
            continue;
        }
        let begin = if i > 0 && chars[i - 1] == '-' {
            i - 1
        } else {
            i
        };
        let mut j = i;
        let digits = |j: &mut usize| {
            while *j < chars.len() && chars[*j].is_ascii_digit() {
                *j += 1;
            }
        };
        digits(&mut j);
        if j + 1 < chars.len() && chars[j] == '.' && chars[j + 1].is_ascii_digit() {
            j += 1;
            digits(&mut j);
        }
        if j + 1 < chars.len() && chars[j] == 'e' {
            let k = if chars[j + 1] == '-' { j + 2 } else { j + 1 };
            if k < chars.len() && chars[k].is_ascii_digit() {
                j = k;
                digits(&mut j);
            }
        }
        let label = j < chars.len() && (is_name(chars[j]) || chars[j] == ']');
        if !label {
            out.push(chars[begin..j].iter().collect());
        }
        i = j;
    }
    out
}

/// The numbers and the strings of a JSON value, all the way down.
pub(super) fn json_leaves(
    v: &serde_json::Value,
    numbers: &mut Vec<f64>,
    strings: &mut Vec<String>,
) {
    match v {
        serde_json::Value::Number(n) => numbers.extend(n.as_f64()),
        serde_json::Value::String(s) => strings.push(s.clone()),
        serde_json::Value::Array(a) => a.iter().for_each(|x| json_leaves(x, numbers, strings)),
        serde_json::Value::Object(o) => o.values().for_each(|x| json_leaves(x, numbers, strings)),
        _ => {}
    }
}

/// Whether the printed number `token` shows `value` (up to sign) to the precision it is
/// printed with: half a unit in its last decimal place, or 7 significant digits for a
/// whole number.
pub(super) fn shows(token: &str, value: f64) -> bool {
    let Ok(t) = token.parse::<f64>() else {
        return false;
    };
    let (mantissa, exponent) = match token.split_once('e') {
        Some((m, e)) => (m, e.parse::<i32>().unwrap_or(0)),
        None => (token, 0),
    };
    let tolerance = match mantissa.split_once('.') {
        Some((_, fraction)) => 0.5 * 10f64.powi(exponent - fraction.len() as i32),
        None => 5e-7 * t.abs(),
    };
    (t.abs() - value.abs()).abs() <= tolerance * (1.0 + 1e-9) + 1e-300
}

/// The numbers of `text` that no number of `json` shows, once the strings of `json`
/// (statements, signals, findings, names) are taken out of the text.
pub(super) fn numbers_not_in_json(text: &str, json: &serde_json::Value) -> Vec<String> {
    let (mut numbers, mut strings) = (Vec::new(), Vec::new());
    json_leaves(json, &mut numbers, &mut strings);
    strings.sort_by_key(|s| std::cmp::Reverse(s.len()));
    let mut rest = text.to_string();
    for s in strings.iter().filter(|s| s.len() >= 3) {
        rest = rest.replace(s.as_str(), " ");
    }
    numbers_in(&rest)
        .into_iter()
        .filter(|token| !numbers.iter().any(|v| shows(token, *v)))
        .collect()
}

#[test]
fn numbers_are_found_where_they_are_values_only() {
    let found = numbers_in("β1…β6 = 30.00301, 0.6 [44] x1 -0.95 (1.5e-3 > 0.000000e0) u0 x̂4 §2 7.");
    assert_eq!(
        found,
        ["30.00301", "0.6", "-0.95", "1.5e-3", "0.000000e0", "7"]
    );
    assert!(shows("0.2019952", 0.20199517));
    assert!(!shows("0.2019952", 0.2019958));
    assert!(shows("7.0533", 7.05334) && !shows("7.0533", 7.0536));
    assert!(shows("632500", 632500.2) && !shows("632500", 632510.0));
    assert!(shows("-0.95", 0.95) && shows("6.000000e-1", 0.6));
}

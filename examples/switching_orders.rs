//! Convergence orders of the switching laws on the paper's plant: sup |s| for t ≥ 1 s
//! against the integration step h (continuous controller) or the sampling period T
//! (sampled controller), and the slopes fitted in log–log.
//!
//! ```text
//! cargo run --release --example switching_orders
//! ```
//!
//! Every run is a variant of `scenarios/sim1_ismh_smooth_matched.toml` (simulation 1,
//! gains [67], q_d = sin 3t, w_m = w_u = sin t, Γ = 1.5; the report's section "Switching
//! laws compared" uses the same variants), 3 s long, recorded every 5 steps (an odd
//! number, so that the sign law's switching at the step shows on the grid):
//!
//! * `sign` — the explicit sign law, RK4 at h; theory O(h): s leaves the surface by
//!   h·|ṡ| ≈ h|DB|(Γ ± w) before the next step turns it back;
//! * `super_twisting` — (19.5) with k₁ = 14.2, k₂ = 75, RK4 at h; theory (Levant 1993,
//!   2003) O(h²) for s and O(h) for ṡ;
//! * `sampled_sign` — the explicit sign law sampled with period T (RK4 at T/2 inside a
//!   sample); theory O(T), the band T|DB|Γ;
//! * `implicit_sign` — the implicit law (15.4) sampled with period T (RK4 at T/2); it
//!   puts s⁺ = 0 for the undisturbed prediction, so s is left with one sample's drift
//!   of the perturbation, T·DB(w_m + r), r the matched remainder of the nominal
//!   derivatives (|r| ≤ c_r W_u, (4.7)): O(T), set by the perturbation instead of Γ.
//!   The O(T²) of the perturbation's change over a sample is what a law that also
//!   predicted the perturbation would leave.
//!
//! The last column is the constant C of sup |s| ≈ C·h^p (p the theory's order) at the
//! finest step.

use std::time::Instant;

use ismh_suite::paper::report::laws::{law_scenario, sup_abs_s_from, Law};

type Error = Box<dyn std::error::Error>;

/// The steps h (or periods T) of the table: a decade, halving.
const STEPS: [f64; 5] = [4e-5, 2e-5, 1e-5, 5e-6, 2.5e-6];

/// Horizon of each run (s).
const HORIZON: f64 = 3.0;

/// Where sup |s| starts (s): past the transient.
const SETTLED: f64 = 1.0;

/// Output every this many integration steps (odd).
const STRIDE: f64 = 5.0;

/// The least-squares slope of log y against log x.
fn slope(x: &[f64], y: &[f64]) -> f64 {
    let (lx, ly): (Vec<f64>, Vec<f64>) = x.iter().zip(y).map(|(a, b)| (a.ln(), b.ln())).unzip();
    let n = lx.len() as f64;
    let (mx, my) = (lx.iter().sum::<f64>() / n, ly.iter().sum::<f64>() / n);
    let sxy: f64 = lx.iter().zip(&ly).map(|(a, b)| (a - mx) * (b - my)).sum();
    let sxx: f64 = lx.iter().map(|a| (a - mx) * (a - mx)).sum();
    sxy / sxx
}

/// sup |s| for t ≥ 1 s of `law` at step (or period) `h`.
fn sup_s(law: Law, h: f64) -> Result<f64, Error> {
    // A sampled law: period h, RK4 at h/2 inside a sample.
    let (step, period) = if law.sampled() { (h / 2.0, h) } else { (h, h) };
    let key = format!("{}_{h:e}", law.key());
    let loaded = law_scenario(&key, law, step, period, HORIZON, Some(STRIDE * step))?;
    let run = loaded.scenario.run(None)?;
    if let Some(failure) = &run.failure {
        return Err(format!("{key}: {failure}").into());
    }
    Ok(sup_abs_s_from(&run, SETTLED))
}

fn main() -> Result<(), Error> {
    let laws = [
        (Law::Sign, "h", 1.0),
        (Law::SuperTwisting, "h", 2.0),
        (Law::SampledSign, "T", 1.0),
        (Law::ImplicitSign, "T", 1.0),
    ];
    let start = Instant::now();
    println!(
        "sup |s| for t >= {SETTLED} s, {HORIZON} s runs of sim1_ismh_smooth_matched (w_m = sin t)\n"
    );
    let mut head = String::from("| law | against |");
    let mut rule = String::from("|---|---|");
    for h in STEPS {
        head.push_str(&format!(" {h:e} |"));
        rule.push_str("---:|");
    }
    head.push_str(" local slopes | fitted slope | theory | C at the finest |");
    rule.push_str("---|---:|---:|---:|");
    println!("{head}\n{rule}");
    for (law, against, theory) in laws {
        let mut sups = Vec::new();
        for h in STEPS {
            sups.push(sup_s(law, h)?);
        }
        let local: Vec<String> = STEPS
            .windows(2)
            .zip(sups.windows(2))
            .map(|(h, s)| format!("{:.2}", (s[0] / s[1]).ln() / (h[0] / h[1]).ln()))
            .collect();
        let cells: String = sups.iter().map(|s| format!(" {s:.3e} |")).collect();
        let finest = STEPS.len() - 1;
        println!(
            "| {} | {against} |{cells} {} | {:.2} | {theory} | {:.4} |",
            law.key(),
            local.join(", "),
            slope(&STEPS, &sups),
            sups[finest] / STEPS[finest].powf(theory),
        );
    }
    eprintln!("\n({:.1} s)", start.elapsed().as_secs_f64());
    Ok(())
}

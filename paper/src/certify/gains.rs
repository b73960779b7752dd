//! The true L2 gain w_u → z: the H∞ norm of the linear closed loop on the sliding
//! manifold, cross-checked by a frequency sweep (docs/method.md §6.7–§6.8, §10).

use ismh::hinf::norm::StateSpace;
use ismh_controllers::certificate::{closed_loop_gain, closed_loop_system};
use ismh_controllers::{DerivativeModel, IsmhFjrParams};

use ismh_scenario::Result;

use super::TrueGain;

/// The slowest decay rate min |Re λ| and the fastest pole max |λ| of a linear system.
fn poles_summary(sys: &StateSpace) -> Result<(f64, f64)> {
    let poles = sys.poles()?;
    let slowest = poles
        .iter()
        .map(|p| p.re.abs())
        .fold(f64::INFINITY, f64::min);
    let fastest = poles.iter().map(|p| p.norm()).fold(0.0, f64::max);
    Ok((slowest, fastest))
}

/// The frequencies of the cross-check (rad/s): a 10⁻³ rad/s grid within 1 rad/s of the
/// peak (clipped at 0; a peak that is not finite counts as 0), then 400 log-spaced
/// points from 10⁻³ to 10⁴ rad/s.
fn sweep_frequencies(peak: f64) -> Vec<f64> {
    let peak = if peak.is_finite() { peak } else { 0.0 };
    let mut omegas: Vec<f64> = (0..=2000)
        .map(|k| peak - 1.0 + k as f64 * 1e-3)
        .filter(|w| *w >= 0.0)
        .collect();
    omegas.extend((0..400).map(|k| 10f64.powf(-3.0 + 7.0 * k as f64 / 399.0)));
    omegas
}

/// The largest σ_max(G(jω)) over `omegas` and where it is (the first of equal ones;
/// (0, 0) for no frequencies).
fn sweep_peak(sys: &StateSpace, omegas: &[f64]) -> Result<(f64, f64)> {
    Ok(omegas
        .iter()
        .map(|&w| sys.gain_at(w).map(|g| (w, g)))
        .collect::<ismh::Result<Vec<_>>>()?
        .into_iter()
        .fold((0.0, 0.0), |best, wg| if wg.1 > best.1 { wg } else { best }))
}

/// The true gains of the exact and nominal models with u0 on and off, each
/// cross-checked by a frequency sweep.
///
/// # Errors
/// Invalid parameters, or a closed loop that is not stable (infinite gain).
pub fn true_gains(params: &IsmhFjrParams<f64>, rho: f64) -> Result<Vec<TrueGain>> {
    let mut out = Vec::new();
    for derivatives in [DerivativeModel::Exact, DerivativeModel::Nominal] {
        for hinf_on in [true, false] {
            let norm = closed_loop_gain(params, rho, derivatives, hinf_on)?;
            let sys = closed_loop_system(params, rho, derivatives, hinf_on)?;
            let (sweep_peak_frequency, sweep_value) =
                sweep_peak(&sys, &sweep_frequencies(norm.peak_frequency))?;
            let (slowest_decay, fastest_pole) = poles_summary(&sys)?;
            out.push(TrueGain {
                derivatives,
                hinf_on,
                value: norm.value,
                peak_frequency: norm.peak_frequency,
                upper_bound: norm.upper_bound,
                sweep_value,
                sweep_peak_frequency,
                slowest_decay,
                fastest_pole,
            });
        }
    }
    Ok(out)
}

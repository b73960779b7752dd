//! Work–precision diagrams: error against right-hand-side evaluations and against wall
//! time for Euler, RK4, Dp5Fixed and Dopri5, written with the project's plotting module
//! to `out/work_precision/` (SVG and PNG, plus `work_precision.csv`).
//!
//! ```text
//! cargo run --release --example work_precision             # horizon 2 s for the FJR
//! cargo run --release --example work_precision -- --quick  # (or ISMH_BENCH_QUICK=1)
//! ```
//!
//! Problems:
//! * `oscillator` — ÿ = −y on [0, 10], error = max |y(10) − exact|;
//! * `fjr_continuous` — the paper's simulation 1 (iSMH, sign law, continuous controller)
//!   through the `Simulator`, error = max |plant state at T − reference|, the reference
//!   being RK4 with h = 2.5e-7;
//! * `fjr_sampled` — the same with the controller sampled at 1e-4 s (zero-order hold),
//!   the reference being the fifth-order Dormand–Prince formula with four fixed steps
//!   per sample period in the same mode (a sampled loop converges to the sampled
//!   system's solution, not to the continuous one). Dopri5 takes one step per sample
//!   period at every tolerance;
//! * `fjr_sliding` — simulation 1 with iSMH at Γ = 1.5 above its gain bound
//!   (`scenarios/sim1_ismh_gamma_above_bound.toml`), which slides from t = 0: plain
//!   Dopri5 (`discontinuities = none`, it collapses and is bounded by a step limit), RK4
//!   at several h, Dopri5 with Filippov sliding (docs/method.md §17; its evaluations
//!   include the equivalent control's), and SciPy's `solve_ivp` RK45 on the same loop
//!   (`scripts/fjr_reference.py --sliding`, bounded in wall time), all against Dopri5
//!   with Filippov sliding at tolerance 1e-12.
//!
//! The plotting module draws linear axes, so the diagrams plot log10 values on linear
//! axes, labelled "log10 …". Each point is one run; times are the best of a few runs.

#[path = "../benches/common/mod.rs"]
mod common;

use std::fmt::Write as _;
use std::path::Path;
use std::time::{Duration, Instant};

use ismh::{integrate, ControllerMode, Discontinuities, Integrator, SineReference, StepStats};
use ismh_controllers::{IsmhFjr, IsmhFjrParams};
use ismh_integrators::{Dopri5, Dp5Fixed, Euler, Rk4};
use ismh_suite::output::plot::{write_figure, Figure, Panel, Trace};
use nalgebra::Vector2;

type Error = Box<dyn std::error::Error>;

/// One run of one method.
#[derive(Clone, Debug)]
struct Point {
    method: &'static str,
    parameter: String,
    evals: u64,
    accepted: u64,
    rejected: u64,
    seconds: f64,
    error: f64,
}

impl Point {
    /// The point of a run that took `time` and made `error`, with its counts.
    fn new(
        method: &'static str,
        parameter: String,
        stats: &StepStats,
        time: Duration,
        error: f64,
    ) -> Self {
        Point {
            method,
            parameter,
            evals: stats.rhs_evals,
            accepted: stats.steps_accepted,
            rejected: stats.steps_rejected,
            seconds: time.as_secs_f64(),
            error,
        }
    }
}

fn best_time<R>(repeats: usize, mut f: impl FnMut() -> R) -> (Duration, R) {
    let mut best = Duration::MAX;
    let mut out = None;
    for _ in 0..repeats.max(1) {
        let start = Instant::now();
        out = Some(f());
        best = best.min(start.elapsed());
    }
    match out {
        Some(out) => (best, out),
        None => unreachable!("at least one repeat"),
    }
}

// ------------------------------------------------------------------ oscillator

fn oscillator_rhs(_t: f64, y: &Vector2<f64>) -> Vector2<f64> {
    Vector2::new(y[1], -y[0])
}

fn oscillator_point<I: Integrator<f64>>(
    method: &'static str,
    parameter: String,
    integrator: &I,
) -> Result<Point, Error> {
    let t1 = 10.0;
    let run = || -> Result<(Vector2<f64>, StepStats), ismh::Error> {
        let mut stats = StepStats::default();
        let y = integrate(
            integrator,
            oscillator_rhs,
            0.0,
            Vector2::new(1.0, 0.0),
            t1,
            &mut stats,
        )?;
        Ok((y, stats))
    };
    let (time, out) = best_time(5, run);
    let (y, stats) = out?;
    let error = (y[0] - t1.cos()).abs().max((y[1] + t1.sin()).abs());
    Ok(Point::new(method, parameter, &stats, time, error))
}

fn oscillator() -> Result<Vec<Point>, Error> {
    let mut points = Vec::new();
    for h in [1e-2, 3e-3, 1e-3, 3e-4, 1e-4, 3e-5, 1e-5] {
        points.push(oscillator_point("euler", step_label(h), &Euler::new(h)?)?);
    }
    for h in [2e-1, 1e-1, 5e-2, 2e-2, 1e-2, 5e-3, 2e-3] {
        points.push(oscillator_point("rk4", step_label(h), &Rk4::new(h)?)?);
        points.push(oscillator_point(
            "dp5_fixed",
            step_label(h),
            &Dp5Fixed::new(h)?,
        )?);
    }
    for tol in [
        1e-3, 1e-4, 1e-5, 1e-6, 1e-7, 1e-8, 1e-9, 1e-10, 1e-11, 1e-12,
    ] {
        let d = Dopri5::new(tol, tol)?;
        points.push(oscillator_point("dopri5", tol_label(tol), &d)?);
    }
    Ok(points)
}

// ------------------------------------------------------------------ FJR

/// The iSMH controller of simulation 1 with the switching gain Γ.
fn ismh_with_gain(gamma: f64) -> Result<IsmhFjr<f64, SineReference<f64>>, Error> {
    let mut p = IsmhFjrParams::<f64>::paper_sim1();
    p.switching_gain = gamma;
    Ok(p.build(SineReference::paper())?)
}

/// Final plant state and counts of one paper run (the evaluations include those of the
/// equivalent control in a Filippov run).
fn fjr_run<I: Integrator<f64>>(
    integrator: I,
    mode: ControllerMode<f64>,
    horizon: f64,
    gamma: Option<f64>,
    discontinuities: Discontinuities,
) -> Result<([f64; 4], StepStats), Error> {
    let controller = match gamma {
        Some(g) => ismh_with_gain(g)?,
        None => common::ismh(),
    };
    let mut sim = common::simulator(controller, integrator, mode, horizon);
    sim.options.discontinuities = discontinuities;
    let run = sim.run()?;
    let last = run.trajectory.last().ok_or("empty trajectory")?;
    let mut x = [0.0; 4];
    x.copy_from_slice(last.state.as_slice());
    let mut stats = run.metrics.stats;
    if let Some(sl) = &run.metrics.sliding {
        stats.rhs_evals += sl.extra_evaluations;
    }
    Ok((x, stats))
}

/// One FJR problem: the controller mode, the horizon, the switching gain (the paper's
/// when `None`) and the reference final state.
struct FjrCase {
    mode: ControllerMode<f64>,
    horizon: f64,
    gamma: Option<f64>,
    reference: [f64; 4],
}

impl FjrCase {
    /// The problem, its reference computed with `integrator` (brute force through the
    /// discontinuities, as the fixed-step methods integrate).
    fn new<I: Integrator<f64>>(
        mode: ControllerMode<f64>,
        horizon: f64,
        integrator: I,
    ) -> Result<Self, Error> {
        let (reference, _) = fjr_run(integrator, mode, horizon, None, Discontinuities::None)?;
        Ok(FjrCase {
            mode,
            horizon,
            gamma: None,
            reference,
        })
    }

    /// The point of `method` with `parameter`: the best time of two runs and the largest
    /// distance of the final plant state from the reference.
    fn point<I: Integrator<f64> + Clone>(
        &self,
        method: &'static str,
        parameter: String,
        integrator: I,
    ) -> Result<Point, Error> {
        self.point_with(method, parameter, integrator, Discontinuities::None)
    }

    /// [`FjrCase::point`] with a treatment of the discontinuities.
    fn point_with<I: Integrator<f64> + Clone>(
        &self,
        method: &'static str,
        parameter: String,
        integrator: I,
        discontinuities: Discontinuities,
    ) -> Result<Point, Error> {
        let run = || {
            fjr_run(
                integrator.clone(),
                self.mode,
                self.horizon,
                self.gamma,
                discontinuities,
            )
        };
        let (time, out) = best_time(2, run);
        let (x, stats) = out?;
        let error = (0..4).fold(0.0_f64, |m, i| m.max((x[i] - self.reference[i]).abs()));
        Ok(Point::new(method, parameter, &stats, time, error))
    }
}

/// The label of a fixed step h.
fn step_label(h: f64) -> String {
    format!("h={h:e}")
}

/// The label of a tolerance.
fn tol_label(tol: f64) -> String {
    format!("tol={tol:e}")
}

fn dopri5(tol: f64) -> Result<Dopri5, Error> {
    Ok(Dopri5::new(tol, tol)?.with_max_steps(5_000_000)?)
}

fn fjr_continuous(horizon: f64, quick: bool) -> Result<Vec<Point>, Error> {
    let mode = ControllerMode::Continuous;
    let h_ref = if quick { 1e-6 } else { 2.5e-7 };
    println!("fjr_continuous: reference RK4 h = {h_ref:e} over {horizon} s …");
    let case = FjrCase::new(mode, horizon, Rk4::new(h_ref)?)?;
    let mut points = Vec::new();
    for h in [1e-4, 5e-5, 2e-5, 1e-5, 5e-6, 2e-6] {
        points.push(case.point("euler", step_label(h), Euler::new(h)?)?);
    }
    for h in [2e-4, 1e-4, 5e-5, 2e-5, 1e-5, 5e-6] {
        points.push(case.point("rk4", step_label(h), Rk4::new(h)?)?);
    }
    // The sign law makes the right-hand side discontinuous in the state: Dopri5 has to
    // shrink its step at every switch of sgn(s); runs that exceed the step limit are
    // reported and left out.
    for tol in [1e-4, 1e-5, 1e-6, 1e-7, 1e-8] {
        // Plain Dopri5, brute force through the switching (no discontinuity treatment).
        match case.point("dopri5", tol_label(tol), dopri5(tol)?) {
            Ok(p) => points.push(p),
            Err(e) => println!("  dopri5 tol={tol:e} continuous: {e} (left out)"),
        }
    }
    Ok(points)
}

fn fjr_sampled(horizon: f64) -> Result<Vec<Point>, Error> {
    let mode = ControllerMode::Sampled { period: 1e-4 };
    // One Dopri5 step per sample period meets every tolerance down to 1e-12 here, so the
    // reference is the fifth-order formula with four steps per sample (finer steps only
    // add round-off: 50 steps per sample drift by 1e-10 over 2 s).
    println!("fjr_sampled: reference Dp5Fixed h = 2.5e-5 over {horizon} s …");
    let case = FjrCase::new(mode, horizon, Dp5Fixed::new(2.5e-5)?)?;
    let mut points = Vec::new();
    for h in [1e-4, 5e-5, 2.5e-5, 1e-5, 5e-6] {
        points.push(case.point("euler", step_label(h), Euler::new(h)?)?);
        points.push(case.point("rk4", step_label(h), Rk4::new(h)?)?);
    }
    for tol in [1e-3, 1e-4, 1e-5, 1e-6, 1e-7, 1e-8, 1e-9, 1e-10] {
        points.push(case.point("dopri5", tol_label(tol), dopri5(tol)?)?);
    }
    Ok(points)
}

/// The switching gain of `scenarios/sim1_ismh_gamma_above_bound.toml`.
const GAMMA_ABOVE_BOUND: f64 = 1.5;

fn fjr_sliding(horizon: f64, quick: bool) -> Result<Vec<Point>, Error> {
    let mode = ControllerMode::Continuous;
    println!("fjr_sliding: reference Dopri5 with Filippov sliding, tol 1e-12, over {horizon} s …");
    let (reference, _) = fjr_run(
        dopri5(1e-12)?,
        mode,
        horizon,
        Some(GAMMA_ABOVE_BOUND),
        Discontinuities::Filippov,
    )?;
    let case = FjrCase {
        mode,
        horizon,
        gamma: Some(GAMMA_ABOVE_BOUND),
        reference,
    };
    let mut points = Vec::new();
    let steps: &[f64] = if quick {
        &[2e-4, 1e-4, 3e-5, 1e-5]
    } else {
        &[2e-4, 1e-4, 5e-5, 2e-5, 1e-5, 5e-6, 2e-6, 1e-6]
    };
    for &h in steps {
        points.push(case.point("rk4", step_label(h), Rk4::new(h)?)?);
    }
    for tol in [1e-4, 1e-6, 1e-8, 1e-10] {
        points.push(case.point_with(
            "dopri5_filippov",
            tol_label(tol),
            dopri5(tol)?,
            Discontinuities::Filippov,
        )?);
    }
    // Plain Dopri5 rejects its way down at every switch of sgn(ξ): bounded by a step
    // limit, the runs that exceed it are reported and left out.
    for tol in [1e-3, 1e-4, 1e-6] {
        let limited = Dopri5::new(tol, tol)?.with_max_steps(200_000)?;
        match case.point_with("dopri5", tol_label(tol), limited, Discontinuities::None) {
            Ok(p) => points.push(p),
            Err(e) => {
                println!("  dopri5 tol={tol:e} without discontinuity treatment: {e} (left out)")
            }
        }
    }
    match scipy_sliding(horizon, &reference) {
        Ok(p) => points.push(p),
        Err(e) => println!("  scipy: {e} (left out)"),
    }
    Ok(points)
}

/// SciPy's `solve_ivp` RK45 on the same loop (sign law, Γ above its bound), bounded in
/// wall time; a point only when it reaches the horizon.
fn scipy_sliding(horizon: f64, reference: &[f64; 4]) -> Result<Point, Error> {
    let limit = 120.0;
    let out = std::process::Command::new("python3")
        .args(["scripts/fjr_reference.py", "--skip-rk4", "--sliding"])
        .args(["--ivp-horizon", &horizon.to_string()])
        .args(["--rtol", "1e-6", "--atol", "1e-9", "--gamma"])
        .arg(GAMMA_ABOVE_BOUND.to_string())
        .args(["--wall-limit", &limit.to_string()])
        .output()
        .map_err(|e| format!("python3 not found ({e})"))?;
    if !out.status.success() {
        return Err(format!(
            "python3 lacks numpy/scipy or failed: {}",
            String::from_utf8_lossy(&out.stderr)
                .lines()
                .last()
                .unwrap_or("")
        )
        .into());
    }
    let v: serde_json::Value = serde_json::from_slice(&out.stdout)?;
    let r = &v["rk45"];
    let reached = r["t_reached"].as_f64().unwrap_or(0.0);
    let nfev = r["nfev"].as_u64().unwrap_or(0);
    if reached < horizon {
        return Err(format!(
            "solve_ivp RK45 (rtol 1e-6, atol 1e-9) reached only t = {reached:.4} s of {horizon} \
             in {limit} s of wall time, after {nfev} evaluations"
        )
        .into());
    }
    let x: Vec<f64> = r["final_state"]
        .as_array()
        .ok_or("no final state")?
        .iter()
        .filter_map(serde_json::Value::as_f64)
        .collect();
    let error = (0..4).fold(0.0_f64, |m, i| m.max((x[i] - reference[i]).abs()));
    let stats = StepStats {
        rhs_evals: nfev,
        steps_accepted: r["steps_accepted"].as_u64().unwrap_or(0),
        steps_rejected: r["steps_rejected"].as_u64().unwrap_or(0),
    };
    let seconds = r["seconds"].as_f64().unwrap_or(0.0);
    Ok(Point::new(
        "scipy_rk45",
        tol_label(1e-6),
        &stats,
        Duration::from_secs_f64(seconds),
        error,
    ))
}

// ------------------------------------------------------------------ output

const METHODS: [&str; 6] = [
    "euler",
    "rk4",
    "dp5_fixed",
    "dopri5",
    "dopri5_filippov",
    "scipy_rk45",
];

/// One method's curve: name, log10 evaluations, log10 seconds, log10 error.
type Series<'a> = (&'a str, Vec<f64>, Vec<f64>, Vec<f64>);

/// Writes `<problem>_evals` and `<problem>_time` (SVG + PNG).
fn plot(dir: &Path, problem: &str, title: &str, points: &[Point]) -> Result<(), Error> {
    // error 0 (exact to rounding) has no logarithm: plot it at the smallest error seen.
    let floor = points
        .iter()
        .map(|p| p.error)
        .filter(|e| *e > 0.0)
        .fold(f64::INFINITY, f64::min);
    let log_err = |p: &Point| p.error.max(floor).log10();
    let series: Vec<Series<'_>> = METHODS
        .iter()
        .filter_map(|m| {
            let mut pts: Vec<&Point> = points.iter().filter(|p| p.method == *m).collect();
            if pts.is_empty() {
                return None;
            }
            pts.sort_by_key(|p| p.evals);
            Some((
                *m,
                pts.iter().map(|p| (p.evals as f64).log10()).collect(),
                pts.iter().map(|p| p.seconds.log10()).collect(),
                pts.iter().map(|p| log_err(p)).collect(),
            ))
        })
        .collect();
    for (suffix, x_label, which) in [
        ("evals", "log10 right-hand-side evaluations", 0),
        ("time", "log10 wall time [s]", 1),
    ] {
        let traces: Vec<Trace<'_>> = series
            .iter()
            .map(|(m, evals, secs, err)| Trace {
                label: m,
                t: if which == 0 { evals } else { secs },
                y: err,
            })
            .collect();
        let panel_title = format!("{title}: error against {suffix}");
        let figure = Figure {
            title,
            x_label,
            panels: vec![Panel {
                title: &panel_title,
                y_label: "log10 error",
                traces,
                limits: Vec::new(),
                shade_before: None,
                x_range: None,
                y_from: None,
                palette_from: 0,
            }],
        };
        let written = write_figure(&dir.join(format!("{problem}_{suffix}")), &figure)?;
        for p in written {
            println!("wrote {}", p.display());
        }
    }
    Ok(())
}

fn print_table(problem: &str, points: &[Point], csv: &mut String) {
    println!("\n{problem}");
    println!(
        "{:<10} {:>12} {:>10} {:>9} {:>6} {:>10} {:>10}",
        "method", "parameter", "evals", "accepted", "rej", "ms", "error"
    );
    for p in points {
        println!(
            "{:<10} {:>12} {:>10} {:>9} {:>6} {:>10.3} {:>10.2e}",
            p.method,
            p.parameter,
            p.evals,
            p.accepted,
            p.rejected,
            p.seconds * 1e3,
            p.error
        );
        let _ = writeln!(
            csv,
            "{problem},{},{},{},{},{},{:e},{:e}",
            p.method, p.parameter, p.evals, p.accepted, p.rejected, p.seconds, p.error
        );
    }
}

fn main() -> Result<(), Error> {
    let quick = std::env::args().any(|a| a == "--quick") || common::quick();
    let horizon = if quick { 0.5 } else { 2.0 };
    let dir = Path::new("out/work_precision");
    std::fs::create_dir_all(dir)?;
    let mut csv =
        String::from("problem,method,parameter,rhs_evals,accepted,rejected,seconds,error\n");

    let osc = oscillator()?;
    print_table("oscillator", &osc, &mut csv);
    plot(dir, "oscillator", "Harmonic oscillator on [0, 10]", &osc)?;

    let cont = fjr_continuous(horizon, quick)?;
    print_table("fjr_continuous", &cont, &mut csv);
    let title = format!("Paper sim. 1, iSMH, continuous controller, {horizon} s");
    plot(dir, "fjr_continuous", &title, &cont)?;

    let sampled = fjr_sampled(horizon)?;
    print_table("fjr_sampled", &sampled, &mut csv);
    let title = format!("Paper sim. 1, iSMH, controller sampled at 1e-4 s, {horizon} s");
    plot(dir, "fjr_sampled", &title, &sampled)?;

    let sliding = fjr_sliding(horizon, quick)?;
    print_table("fjr_sliding", &sliding, &mut csv);
    let title = format!("Paper sim. 1, iSMH with Γ = 1.5 (sliding from t = 0), {horizon} s");
    plot(dir, "fjr_sliding", &title, &sliding)?;

    let path = dir.join("work_precision.csv");
    std::fs::write(&path, csv)?;
    println!("wrote {}", path.display());
    Ok(())
}

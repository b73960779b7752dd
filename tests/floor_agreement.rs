//! The hand-written floor of the benchmarks (`benches/floor/mod.rs`) computes the same
//! closed loop as the framework: paper simulation 1, iSMH, RK4 at h = 1e-5, over 1.2 s
//! (past the start of the settled window at 1 s) — final state, sliding variable, voltage
//! and every figure of merit, the settled ones and the chattering measure included.
//!
//! On the framework's own time grid ([`floor::Grid::LandOnOutputs`]) the two agree to
//! the last bit (checked here at 1e-12 relative); on the uniform grid t = i·h that the
//! benchmarks use as the bound, the step sizes differ by rounding and the results by
//! < 1e-12 relative in the state and rms_x1, < 1e-11 in the integrated figures (a sum
//! of 10⁵ trapezoids whose widths differ in the last bit).

#[path = "../benches/floor/mod.rs"]
mod floor;

use ismh::{Run, Simulator, SineReference};
use ismh_controllers::IsmhFjrParams;
use ismh_integrators::Rk4;
use ismh_plants::{flexible_joint::paper_actuator, FlexibleJointRobot};
use ismh_suite::paper::study::{paper_matched, paper_unmatched};

const HORIZON: f64 = 1.2;
const STEP: f64 = 1e-5;
const OUTPUT_INTERVAL: f64 = 1e-3;

fn framework_run() -> Run<f64, 4, 1, 1> {
    let controller = IsmhFjrParams::paper_sim1()
        .build(SineReference::paper())
        .unwrap();
    Simulator::new(
        FlexibleJointRobot::paper(),
        controller,
        Rk4::new(STEP).unwrap(),
        paper_matched(),
        paper_unmatched(),
    )
    .horizon(0.0, HORIZON)
    .output_interval(OUTPUT_INTERVAL)
    .actuator(paper_actuator(), "voltage")
    .run()
    .unwrap()
}

fn close(what: &str, framework: f64, floor: f64, tol: f64) {
    let scale = framework.abs().max(1.0);
    assert!(
        (framework - floor).abs() <= tol * scale,
        "{what}: framework {framework:e} vs floor {floor:e} (difference {:e})",
        (framework - floor).abs()
    );
}

/// Compares a floor run with the framework's: `tol` for the state, s, v and rms_x1,
/// `metric_tol` for the other figures.
fn compare(run: &Run<f64, 4, 1, 1>, floor: &floor::FloorRun, tol: f64, metric_tol: f64) {
    let last = run.trajectory.last().unwrap();
    assert_eq!(last.t, HORIZON);
    for i in 0..4 {
        close(
            &format!("state[{i}]"),
            last.state[i],
            floor.final_state[i],
            tol,
        );
    }
    let floor_last = floor.outputs.last().unwrap();
    assert_eq!(floor_last.t, HORIZON);
    close("s", last.sliding[0], floor_last.sliding, tol);
    close("voltage", last.command[0], floor_last.command, tol);
    assert_eq!(run.trajectory.len(), floor.outputs.len());

    let (m, f) = (&run.metrics, &floor.metrics);
    assert_eq!(m.stats.steps_accepted, floor.steps);
    assert_eq!(m.stats.rhs_evals, floor.rhs_evals);
    assert_eq!(m.duration, f.duration);
    close("rms_x1", m.errors[0].rms, f.rms[0], tol);
    for i in 0..4 {
        let e = &m.errors[i];
        close(&format!("rms_x{}", i + 1), e.rms, f.rms[i], metric_tol);
        close(
            &format!("max_abs_x{}", i + 1),
            e.max_abs,
            f.max_abs[i],
            metric_tol,
        );
        close(&format!("iae_x{}", i + 1), e.iae, f.iae[i], metric_tol);
        close(&format!("ise_x{}", i + 1), e.ise, f.ise[i], metric_tol);
    }
    close("peak_voltage", m.peak_command, f.peak_command, metric_tol);
    close("energy_v2", m.command_energy, f.command_energy, metric_tol);
    close(
        "time_over_10v",
        m.time_over_limit,
        f.time_over_limit,
        metric_tol,
    );
    let (tv, tv_floor) = (m.command_variation_per_s, f.command_variation_per_s);
    close("tv_voltage_per_s", tv, tv_floor, metric_tol);
    close(
        "sup_abs_s",
        m.sup_abs_sliding,
        f.sup_abs_sliding,
        metric_tol,
    );
    close("rms_s", m.rms_sliding, f.rms_sliding, metric_tol);
    close(
        "output_energy",
        m.output_energy,
        f.output_energy,
        metric_tol,
    );
    let (w, w_floor) = (m.disturbance_energy, f.disturbance_energy);
    close("disturbance_energy", w, w_floor, metric_tol);
    close("l2_gain", m.l2_gain, f.l2_gain, metric_tol);
    let settled = |what: &str, framework: Option<f64>, floor: Option<f64>| match (framework, floor)
    {
        (Some(a), Some(b)) => close(what, a, b, metric_tol),
        other => panic!("{what}: a run past 1 s has the settled figure, found {other:?}"),
    };
    settled(
        "peak_voltage_settled",
        m.peak_command_settled,
        f.peak_command_settled,
    );
    settled(
        "energy_v2_settled",
        m.command_energy_settled,
        f.command_energy_settled,
    );
    close(
        "chatter_rms",
        m.command_chatter_rms,
        f.command_chatter_rms,
        metric_tol,
    );
    settled(
        "chatter_rms_settled",
        m.command_chatter_rms_settled,
        f.command_chatter_rms_settled,
    );
}

#[test]
fn floor_on_the_framework_grid_reproduces_the_framework() {
    let floor =
        floor::simulate_on(floor::Grid::LandOnOutputs, HORIZON, STEP, OUTPUT_INTERVAL).unwrap();
    compare(&framework_run(), &floor, 1e-12, 1e-12);
}

#[test]
fn floor_on_the_uniform_grid_agrees_with_the_framework() {
    let floor = floor::simulate(HORIZON, STEP, OUTPUT_INTERVAL).unwrap();
    compare(&framework_run(), &floor, 1e-12, 1e-11);
}

//! The simulation loop allocates nothing: a counting global allocator sees zero heap
//! allocations during [`Simulator::execute`] for every integrator with every controller,
//! in both controller modes (set-up in [`Simulator::prepare`] is excluded). With events
//! and Filippov sliding on, the event scan's scratch is sized once when the run starts:
//! a run twice as long allocates exactly as often (zero per step).

mod common;

use common::counting::{allocations_during, assert_counter_works, Counting};
use ismh::{Controller, ControllerMode, Discontinuities, Integrator, Simulator};
use ismh_integrators::{Dopri5, Dp5Fixed, Euler, Rk4};
use ismh_plants::{flexible_joint::paper_actuator, FlexibleJointRobot};
use ismh_suite::paper::study::{paper_matched, paper_unmatched, PaperSimulation};

#[global_allocator]
static GLOBAL: Counting = Counting;

/// Heap allocations made by `execute` (after `prepare`), and the steps it took.
fn loop_allocations<C, I>(controller: C, integrator: I, mode: ControllerMode<f64>) -> (usize, u64)
where
    C: Controller<f64, 4, 1, 1>,
    I: Integrator<f64>,
{
    run_allocations(controller, integrator, mode, Discontinuities::None, 0.05)
}

/// Heap allocations made by `execute` over [0, end] with the given treatment of the
/// discontinuities, and the steps it took.
fn run_allocations<C, I>(
    controller: C,
    integrator: I,
    mode: ControllerMode<f64>,
    discontinuities: Discontinuities,
    end: f64,
) -> (usize, u64)
where
    C: Controller<f64, 4, 1, 1>,
    I: Integrator<f64>,
{
    let (w_m, w_u) = (paper_matched(), paper_unmatched());
    let mut sim = Simulator::new(
        FlexibleJointRobot::paper(),
        controller,
        integrator,
        w_m,
        w_u,
    )
    .horizon(0.0, end)
    .output_interval(1e-3)
    .mode(mode)
    .actuator(paper_actuator(), "voltage");
    sim.options.discontinuities = discontinuities;
    let mut buffers = sim.prepare().unwrap();
    let (allocations, outcome) = allocations_during(|| sim.execute(&mut buffers));
    outcome.unwrap();
    let samples = (end / 1e-3).round() as usize + 1;
    assert_eq!(
        buffers.trajectory.len(),
        samples,
        "the output grid was recorded"
    );
    (allocations, buffers.stats.steps_accepted)
}

#[test]
fn simulation_loop_allocates_nothing() {
    let sim = PaperSimulation::One;
    let modes = [
        ControllerMode::Continuous,
        ControllerMode::Sampled { period: 1e-4 },
    ];
    // The counter works: a Vec made while counting is seen.
    assert_counter_works();
    let mut checked = 0;
    for mode in modes {
        macro_rules! each_integrator {
            ($make:expr) => {{
                let integrators: (Euler, Rk4, Dp5Fixed, Dopri5) = (
                    Euler::new(1e-6).unwrap(),
                    Rk4::new(2e-5).unwrap(),
                    Dp5Fixed::new(2e-5).unwrap(),
                    Dopri5::new(1e-6, 1e-8)
                        .unwrap()
                        .with_max_steps(2_000_000)
                        .unwrap(),
                );
                for (name, (allocs, steps)) in [
                    ("euler", loop_allocations($make, integrators.0, mode)),
                    ("rk4", loop_allocations($make, integrators.1, mode)),
                    ("dp5", loop_allocations($make, integrators.2, mode)),
                    ("dopri5", loop_allocations($make, integrators.3, mode)),
                ] {
                    assert!(steps > 100, "{name}: only {steps} steps");
                    assert_eq!(
                        allocs, 0,
                        "{name} {mode:?}: {allocs} allocations in {steps} steps"
                    );
                    checked += 1;
                }
            }};
        }
        each_integrator!(sim.ismh().build(sim.reference()).unwrap());
        each_integrator!(sim.cao_xu().build(sim.reference()).unwrap());
    }
    assert_eq!(checked, 16);
}

/// The implicit switching law of a sampled controller (docs/method.md §15.4) solves its
/// problem (15.4) in fixed-size storage.
#[test]
fn implicit_switching_law_allocates_nothing() {
    let sim = PaperSimulation::One;
    let period = 1e-4;
    let mut params = sim.ismh();
    params.switching = ismh::SwitchingFunction::ImplicitSign { period };
    let controller = params.build(sim.reference()).unwrap();
    let (allocs, steps) = loop_allocations(
        controller,
        Rk4::new(2e-5).unwrap(),
        ControllerMode::Sampled { period },
    );
    assert!(steps > 100, "only {steps} steps");
    assert_eq!(allocs, 0, "{allocs} allocations in {steps} steps");
}

/// The super-twisting law's state v (docs/method.md (19.5)) is integrated with the plant in
/// the loop's own fixed-size state: no allocation per step.
#[test]
fn super_twisting_law_allocates_nothing() {
    let sim = PaperSimulation::One;
    let controller = sim.ismh().build(sim.reference()).unwrap().with_switching(
        ismh::sliding::super_twisting::SuperTwisting::new(
            nalgebra::Vector1::new(14.2),
            nalgebra::Vector1::new(75.0),
        )
        .unwrap(),
    );
    let (allocs, steps) = loop_allocations(
        controller,
        Rk4::new(1e-5).unwrap(),
        ControllerMode::Continuous,
    );
    assert!(steps > 100, "only {steps} steps");
    assert_eq!(allocs, 0, "{allocs} allocations in {steps} steps");
}

#[test]
fn event_driven_loop_allocates_nothing_per_step() {
    let sim = PaperSimulation::One;
    assert_counter_works();
    let dopri5 = || Dopri5::new(1e-6, 1e-9).unwrap();
    let filippov = |end: f64, cao_xu: bool| {
        let (c, s) = (ControllerMode::Continuous, Discontinuities::Filippov);
        if cao_xu {
            run_allocations(
                sim.cao_xu().build(sim.reference()).unwrap(),
                dopri5(),
                c,
                s,
                end,
            )
        } else {
            run_allocations(
                sim.ismh().build(sim.reference()).unwrap(),
                dopri5(),
                c,
                s,
                end,
            )
        }
    };
    // Both slide from t = 0 (s(t0) = 0); the longer runs also cross the square wave's
    // jump at t = π, a time event.
    for cao_xu in [false, true] {
        let (short, long) = (filippov(2.0, cao_xu), filippov(4.0, cao_xu));
        assert!(long.1 > short.1 + 10, "{} vs {} steps", long.1, short.1);
        assert_eq!(
            long.0, short.0,
            "cao_xu = {cao_xu}: {} allocations in {} steps, {} in {}",
            long.0, long.1, short.0, short.1
        );
    }
}

//! The simulation loop allocates nothing: a counting global allocator sees zero heap
//! allocations during [`Simulator::execute`] for every integrator with every controller,
//! in both controller modes (set-up in [`Simulator::prepare`] is excluded).

mod common;

use common::counting::{allocations_during, assert_counter_works, Counting};
use ismh::{Controller, ControllerMode, Integrator, Simulator};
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
    let (w_m, w_u) = (paper_matched(), paper_unmatched());
    let mut sim = Simulator::new(
        FlexibleJointRobot::paper(),
        controller,
        integrator,
        w_m,
        w_u,
    )
    .horizon(0.0, 0.05)
    .output_interval(1e-3)
    .mode(mode)
    .actuator(paper_actuator(), "voltage");
    let mut buffers = sim.prepare().unwrap();
    let (allocations, outcome) = allocations_during(|| sim.execute(&mut buffers));
    outcome.unwrap();
    assert_eq!(buffers.trajectory.len(), 51, "the output grid was recorded");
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

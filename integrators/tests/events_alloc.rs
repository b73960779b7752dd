//! Stepping with events allocates nothing: a counting global allocator sees no heap
//! allocation while an [`EventDriver`] integrates with state events (continued through,
//! and stopped at with a reset) and time events, for every integrator (the workspace is
//! made, and its event scratch sized, before counting starts).

#[path = "../../tests/common/counting.rs"]
mod counting;

use counting::{allocations_during, assert_counter_works, Counting};
use ismh::Integrator;
use ismh_integrators::{
    Direction, Dopri5, Dp5Fixed, Euler, EventDriver, EventSet, Rk4, Stop, TimeEvents,
};
use nalgebra::Vector2;

#[global_allocator]
static GLOBAL: Counting = Counting;

type V2 = Vector2<f64>;

/// A damped oscillator with a kick at every falling zero crossing and a forcing that
/// switches at time events: allocations during the run, and the number of events.
fn run<I: Integrator<f64>>(integrator: &I) -> (usize, usize, u64) {
    let forcing = |t: f64| if t.rem_euclid(2.0) < 1.0 { 0.2 } else { -0.2 };
    let mut rhs = |t: f64, y: &V2| V2::new(y[1], -y[0] - 0.01 * y[1] + forcing(t));
    let mut events = EventSet::new(
        [Direction::Falling, Direction::Either],
        |_t: f64, y: &V2| [y[0], y[1] - 0.5],
    );
    let edges = TimeEvents::new((1..40).map(f64::from)).unwrap();
    let mut driver = EventDriver::new(integrator, 0.0, V2::new(1.0, 0.0), &events)
        .unwrap()
        .with_time_events(edges);
    let (allocations, count) = allocations_during(|| {
        let mut count = 0;
        loop {
            match driver.advance(&mut rhs, &mut events, 40.0).unwrap() {
                Stop::End => break,
                Stop::TimeEvent { .. } => count += 1,
                Stop::Event(hit) => {
                    count += 1;
                    if hit.index == 0 {
                        driver.reset(V2::new(hit.y[0], 1.05 * hit.y[1]));
                    }
                }
            }
        }
        count
    });
    (allocations, count, driver.stats().steps_accepted)
}

#[test]
fn event_driven_integration_allocates_nothing() {
    assert_counter_works();
    for (name, (allocations, events, steps)) in [
        ("dopri5", run(&Dopri5::new(1e-8, 1e-10).unwrap())),
        ("dp5", run(&Dp5Fixed::new(1e-2).unwrap())),
        ("rk4", run(&Rk4::new(1e-2).unwrap())),
        ("euler", run(&Euler::new(1e-3).unwrap())),
    ] {
        assert!(
            events > 50 && steps > 100,
            "{name}: {events} events, {steps} steps"
        );
        assert_eq!(
            allocations, 0,
            "{name}: {allocations} allocations, {events} events"
        );
    }
}

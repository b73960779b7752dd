//! Observers of a run (`ismh::Observer`): told the run's span once, given every recorded
//! output sample once — the output grid t_k = t0 + k·Δt, no integration stage — with its
//! simulated time, and told the end once, also when the run fails.

use std::sync::{Arc, Mutex};

use ismh::{ControllerMode, Observer, Sample, Simulator};
use ismh_integrators::Rk4;
use ismh_plants::{flexible_joint::paper_actuator, FlexibleJointRobot};
use ismh_suite::paper::study::{paper_matched, paper_unmatched, PaperSimulation};

/// What an observer was told, shared with the test (the simulator owns the observer).
#[derive(Default)]
struct Log {
    inits: Vec<(f64, f64)>,
    positions: Vec<f64>,
    sample_times: Vec<f64>,
    finals: usize,
}

struct Logger(Arc<Mutex<Log>>);

impl Observer<Sample<f64, 4, 1, 1>> for Logger {
    fn observe_init(&mut self, start: f64, end: f64) {
        self.0.lock().unwrap().inits.push((start, end));
    }
    fn observe(&mut self, position: f64, sample: &Sample<f64, 4, 1, 1>) {
        let mut log = self.0.lock().unwrap();
        log.positions.push(position);
        log.sample_times.push(sample.t);
    }
    fn observe_final(&mut self) {
        self.0.lock().unwrap().finals += 1;
    }
}

/// One run of simulation 1 on [0, 0.1] with output every 1 ms, observed.
fn observed_run(mode: ControllerMode<f64>, bound: Option<f64>) -> (ismh::Run<f64, 4, 1, 1>, Log) {
    let sim = PaperSimulation::One;
    let log = Arc::new(Mutex::new(Log::default()));
    let mut simulator = Simulator::new(
        FlexibleJointRobot::paper(),
        sim.ismh().build(sim.reference()).unwrap(),
        Rk4::new(1e-4).unwrap(),
        paper_matched(),
        paper_unmatched(),
    )
    .horizon(0.0, 0.1)
    .output_interval(1e-3)
    .mode(mode)
    .actuator(paper_actuator(), "voltage")
    .add_observer(Logger(Arc::clone(&log)));
    simulator.options.state_bound = bound;
    let run = simulator.run_keeping_partial().unwrap();
    drop(simulator);
    let log = Arc::try_unwrap(log).ok().unwrap().into_inner().unwrap();
    (run, log)
}

#[test]
fn an_observer_sees_each_output_sample_once_with_its_time() {
    for mode in [
        ControllerMode::Continuous,
        ControllerMode::Sampled { period: 1e-4 },
    ] {
        let (run, log) = observed_run(mode, None);
        assert!(run.failure.is_none(), "{mode:?}: {:?}", run.failure);
        assert_eq!(log.inits, vec![(0.0, 0.1)], "{mode:?}: the span, once");
        assert_eq!(log.finals, 1, "{mode:?}: the end, once");
        // The output grid of [0, 0.1] at 1 ms: 101 instants t_k = k·1e-3.
        assert_eq!(log.positions.len(), 101, "{mode:?}");
        for (k, t) in log.positions.iter().enumerate() {
            assert!((t - k as f64 * 1e-3).abs() < 1e-12, "{mode:?}: t_{k} = {t}");
        }
        assert_eq!(log.positions, log.sample_times, "{mode:?}: position = t");
        let recorded: Vec<f64> = run.trajectory.iter().map(|s| s.t).collect();
        assert_eq!(log.sample_times, recorded, "{mode:?}: as recorded");
    }
}

#[test]
fn an_observer_is_told_the_end_of_a_failed_run() {
    // |xᵢ| ≤ 1e-3 fails early: the link follows the paper's reference away from 0.
    let (run, log) = observed_run(ControllerMode::Continuous, Some(1e-3));
    assert!(run.failure.is_some());
    assert_eq!(log.finals, 1);
    let recorded: Vec<f64> = run.trajectory.iter().map(|s| s.t).collect();
    assert_eq!(log.sample_times, recorded, "what was recorded, and no more");
}

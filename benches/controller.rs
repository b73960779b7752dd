//! Benches of the smallest units of the closed loop, per controller: one controller
//! evaluation (`Controller::evaluate`) and one closed-loop right-hand side (disturbances,
//! controller, actuator and plant dynamics, as `Simulator` evaluates it in continuous
//! mode), each beside the hand-written floor for iSMH.
//!
//! Bench ids: `controller_step/evaluate/{ismh,cao_xu}`, `controller_step/floor/ismh`,
//! `closed_loop_rhs/framework/{ismh,cao_xu}`, `closed_loop_rhs/floor/ismh`.

mod common;
mod floor;

use std::hint::black_box;

use criterion::{criterion_main, BenchmarkGroup, BenchmarkId, Criterion};
use ismh::{Actuator, AffineSystem, Augmented, Controller, Exogenous, VectorSignal};
use ismh_plants::{flexible_joint::paper_actuator, FlexibleJointRobot};
use ismh_suite::paper::study::{paper_matched, paper_unmatched};
use nalgebra::{SVector, Vector1, Vector4};

/// A representative instant: mid-run time, non-trivial state and integral.
const T: f64 = 1.234;
const STATE: [f64; 4] = [0.1, 0.2, 0.15, -0.3];
const INTEGRAL: f64 = 0.05;

fn exogenous(t: f64) -> Exogenous<f64, 1, 1> {
    let (w_m, w_u) = (paper_matched(), paper_unmatched());
    Exogenous {
        matched: w_m.value(t),
        unmatched: w_u.value(t),
        unmatched_rate: w_u.derivative(t),
    }
}

/// The context of a run from x(0) = 0.
fn started<C: Controller<f64, 4, 1, 1>>(controller: &C) -> C::Context {
    controller.start(0.0, &SVector::zeros(), &exogenous(0.0)).0
}

fn evaluate_one<C>(group: &mut BenchmarkGroup<'_, common::Clock>, name: &str, controller: C)
where
    C: Controller<f64, 4, 1, 1, State = SVector<f64, 1>>,
{
    let context = started(&controller);
    let x = Vector4::from(STATE);
    let z = Vector1::new(INTEGRAL);
    let exo = exogenous(T);
    group.bench_function(BenchmarkId::new("evaluate", name), |b| {
        b.iter(|| {
            controller.evaluate(
                black_box(&context),
                black_box(T),
                black_box(&x),
                black_box(&z),
                black_box(&exo),
            )
        })
    });
}

fn controller_step(c: &mut Criterion<common::Clock>) {
    let mut group = c.benchmark_group("controller_step");
    evaluate_one(&mut group, "ismh", common::ismh());
    evaluate_one(&mut group, "cao_xu", common::cao_xu());
    let y = [STATE[0], STATE[1], STATE[2], STATE[3], INTEGRAL];
    let x4_start = floor::controller_step(0.0, &[0.0; 5], 0.0).2;
    group.bench_function(BenchmarkId::new("floor", "ismh"), |b| {
        b.iter(|| floor::controller_step(black_box(T), black_box(&y), black_box(x4_start)))
    });
    group.finish();
}

type LoopState = Augmented<SVector<f64, 4>, SVector<f64, 1>>;

/// The right-hand side `Simulator::run_continuous` integrates.
fn closed_loop<'a, C>(
    plant: &'a FlexibleJointRobot<f64>,
    controller: &'a C,
    context: &'a C::Context,
    actuator: &'a Actuator<f64>,
) -> impl Fn(f64, &LoopState) -> LoopState + 'a
where
    C: Controller<f64, 4, 1, 1, State = SVector<f64, 1>>,
{
    let (w_m, w_u) = (paper_matched(), paper_unmatched());
    move |t, y| {
        // As the simulator passes them: ẇ_u only for a controller that reads it.
        let exo = Exogenous {
            matched: w_m.value(t),
            unmatched: w_u.value(t),
            unmatched_rate: if controller.reads_unmatched_rate() {
                w_u.derivative(t)
            } else {
                SVector::zeros()
            },
        };
        let (out, rate) = controller.evaluate(context, t, &y.plant, &y.controller, &exo);
        let (u, _) = actuator.apply(&out.input);
        Augmented {
            plant: plant.dynamics(&y.plant, t, &u, &exo.matched, &exo.unmatched),
            controller: rate,
        }
    }
}

fn rhs_one<C>(group: &mut BenchmarkGroup<'_, common::Clock>, name: &str, controller: C)
where
    C: Controller<f64, 4, 1, 1, State = SVector<f64, 1>>,
{
    let context = started(&controller);
    let plant = FlexibleJointRobot::paper();
    let actuator = paper_actuator();
    let rhs = closed_loop(&plant, &controller, &context, &actuator);
    let y = Augmented {
        plant: Vector4::from(STATE),
        controller: Vector1::new(INTEGRAL),
    };
    group.bench_function(BenchmarkId::new("framework", name), |b| {
        b.iter(|| rhs(black_box(T), black_box(&y)))
    });
}

fn closed_loop_rhs(c: &mut Criterion<common::Clock>) {
    let mut group = c.benchmark_group("closed_loop_rhs");
    rhs_one(&mut group, "ismh", common::ismh());
    rhs_one(&mut group, "cao_xu", common::cao_xu());
    let y = [STATE[0], STATE[1], STATE[2], STATE[3], INTEGRAL];
    let x4_start = floor::controller_step(0.0, &[0.0; 5], 0.0).2;
    group.bench_function(BenchmarkId::new("floor", "ismh"), |b| {
        b.iter(|| floor::closed_loop_rhs(black_box(T), black_box(&y), black_box(x4_start)))
    });
    group.finish();
}

/// The generated group function lives in a private module (it has no doc comment).
mod group {
    criterion::criterion_group! {
        name = benches;
        config = super::common::fast_config();
        targets = super::controller_step, super::closed_loop_rhs
    }
}
criterion_main!(group::benches);

//! Benches of the paper's simulation 1 (10 s; 0.5 s with `ISMH_BENCH_QUICK=1`), per
//! controller, in one group so that the ratios come from one run:
//!
//! * `paper_sim1/rk4_static/{ismh,cao_xu}` — `Simulator` with every type static
//!   (reference `SineReference`), RK4 at h = 1e-5, continuous controller;
//! * `paper_sim1/rk4_floor/ismh` — the hand-written floor (`benches/floor/mod.rs`) on the
//!   uniform grid t = i·h, the bound; `paper_sim1/rk4_floor_framework_grid/ismh` — the
//!   floor on the framework's time grid (lands exactly on each output time);
//! * `paper_sim1/rk4_simulate_fjr/{ismh,cao_xu}` — `ismh_suite::paper::study::simulate_fjr` with
//!   the paper's boxed reference, as the paper examples run;
//! * `paper_sim1/rk4_file/{ismh,cao_xu}` — the file-driven path,
//!   `Scenario::load("scenarios/paper_sim1_<controller>.toml")?.run(None)`: parse, check,
//!   build through the registry (boxed plant, signals and reference), run, convert;
//! * `paper_sim1/dopri5_sampled/{ismh,cao_xu}` — Dopri5 (rtol 1e-6, atol 1e-8) with the
//!   controller sampled at 1e-4 s (zero-order hold).

#[macro_use]
mod common;
mod floor;

use std::hint::black_box;

use criterion::{BenchmarkGroup, BenchmarkId, Criterion};
use ismh::{Controller, ControllerMode};
use ismh_integrators::Dopri5;
use ismh_suite::paper::study::PaperSimulation;

fn dopri5() -> Dopri5 {
    Dopri5::new(1e-6, 1e-8)
        .and_then(|d| d.with_max_steps(u64::MAX / 4))
        .expect("valid tolerances")
}

fn file_run(name: &str, horizon: f64) -> ismh_suite::scenario::dynrun::DynRun {
    common::file_run(name, horizon).expect("scenario runs")
}

/// The three paths compute the same run: checked once before timing.
fn check_paths_agree(horizon: f64) {
    let static_run = common::simulator(
        common::ismh(),
        common::rk4(),
        ControllerMode::Continuous,
        horizon,
    )
    .run()
    .expect("static run");
    let file = file_run("paper_sim1_ismh", horizon);
    let sim = PaperSimulation::One;
    let paper = common::simulate_paper(
        sim.ismh().build(sim.reference()).expect("gains"),
        &common::rk4_settings(horizon),
    )
    .expect("paper run");
    assert_eq!(static_run.metrics, file.metrics, "file-driven path differs");
    assert_eq!(static_run.metrics, paper.metrics, "simulate_fjr differs");
}

fn paper_sim1(c: &mut Criterion<common::Clock>) {
    let horizon = common::horizon();
    check_paths_agree(horizon);
    let mut group = c.benchmark_group("paper_sim1");
    group.sampling_mode(common::SLOW_SAMPLING);

    group.bench_function(BenchmarkId::new("rk4_floor", "ismh"), |b| {
        b.iter(|| floor::simulate(black_box(horizon), common::STEP, 1e-3).expect("finite"))
    });
    group.bench_function(BenchmarkId::new("rk4_floor_framework_grid", "ismh"), |b| {
        b.iter(|| {
            floor::simulate_on(
                floor::Grid::LandOnOutputs,
                black_box(horizon),
                common::STEP,
                1e-3,
            )
            .expect("finite")
        })
    });

    let sim = PaperSimulation::One;
    controller_paths(&mut group, "ismh", horizon, common::ismh, || {
        sim.ismh().build(sim.reference()).expect("gains")
    });
    controller_paths(&mut group, "cao_xu", horizon, common::cao_xu, || {
        sim.cao_xu().build(sim.reference()).expect("gains")
    });
    group.finish();
}

/// The benches of one controller on every path: `rk4_static` (built by `statically`, all
/// types static), `rk4_simulate_fjr` (built by `boxed`, with the paper's boxed
/// reference), `rk4_file` and `dopri5_sampled`; each builds its controller inside the
/// timed call, as a run does.
fn controller_paths<C, D>(
    group: &mut BenchmarkGroup<'_, common::Clock>,
    name: &str,
    horizon: f64,
    statically: impl Fn() -> C,
    boxed: impl Fn() -> D,
) where
    C: Controller<f64, 4, 1, 1>,
    D: Controller<f64, 4, 1, 1>,
{
    group.bench_function(BenchmarkId::new("rk4_static", name), |b| {
        b.iter(|| {
            common::simulator(
                statically(),
                common::rk4(),
                ControllerMode::Continuous,
                horizon,
            )
            .run()
            .expect("run")
        })
    });
    let settings = common::rk4_settings(horizon);
    group.bench_function(BenchmarkId::new("rk4_simulate_fjr", name), |b| {
        b.iter(|| common::simulate_paper(boxed(), &settings).expect("run"))
    });
    let file = format!("paper_sim1_{name}");
    group.bench_function(BenchmarkId::new("rk4_file", name), |b| {
        b.iter(|| file_run(&file, horizon))
    });
    let sampled = ControllerMode::Sampled { period: 1e-4 };
    group.bench_function(BenchmarkId::new("dopri5_sampled", name), |b| {
        b.iter(|| {
            common::simulator(statically(), dopri5(), sampled, horizon)
                .run()
                .expect("run")
        })
    });
}

bench_main!(slow_config; paper_sim1);

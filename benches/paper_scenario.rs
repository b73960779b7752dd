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

mod common;
mod floor;

use std::hint::black_box;

use criterion::{criterion_main, BenchmarkId, Criterion};
use ismh::ControllerMode;
use ismh_integrators::{Dopri5, Rk4};
use ismh_suite::paper::study::{
    paper_matched, paper_unmatched, simulate_fjr, PaperSimulation, RunSettings,
};
use ismh_suite::scenario::integrator::IntegratorSpec;
use ismh_suite::scenario::scenario::Scenario;

const STEP: f64 = 1e-5;

fn rk4() -> Rk4 {
    Rk4::new(STEP).expect("valid step")
}

fn dopri5() -> Dopri5 {
    Dopri5::new(1e-6, 1e-8)
        .and_then(|d| d.with_max_steps(u64::MAX / 4))
        .expect("valid tolerances")
}

fn file_run(name: &str, horizon: f64) -> ismh_suite::scenario::dynrun::DynRun {
    let mut scenario = Scenario::load(&common::scenario_path(name)).expect("scenario loads");
    scenario.simulation.end = horizon;
    let run = scenario.run(None).expect("scenario runs");
    assert!(run.failure.is_none(), "{:?}", run.failure);
    run
}

fn settings(horizon: f64) -> RunSettings {
    RunSettings {
        horizon,
        integrator: IntegratorSpec::Rk4(ismh_suite::integrators::Rk4 { step: STEP }),
        ..RunSettings::default()
    }
}

/// The three paths compute the same run: checked once before timing.
fn check_paths_agree(horizon: f64) {
    let static_run = common::simulator(common::ismh(), rk4(), ControllerMode::Continuous, horizon)
        .run()
        .expect("static run");
    let file = file_run("paper_sim1_ismh", horizon);
    let sim = PaperSimulation::One;
    let paper = simulate_fjr(
        sim.ismh().build(sim.reference()).expect("gains"),
        paper_matched(),
        paper_unmatched(),
        &settings(horizon),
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
        b.iter(|| floor::simulate(black_box(horizon), STEP, 1e-3).expect("finite"))
    });
    group.bench_function(BenchmarkId::new("rk4_floor_framework_grid", "ismh"), |b| {
        b.iter(|| {
            floor::simulate_on(floor::Grid::LandOnOutputs, black_box(horizon), STEP, 1e-3)
                .expect("finite")
        })
    });
    group.bench_function(BenchmarkId::new("rk4_static", "ismh"), |b| {
        b.iter(|| {
            common::simulator(common::ismh(), rk4(), ControllerMode::Continuous, horizon)
                .run()
                .expect("run")
        })
    });
    group.bench_function(BenchmarkId::new("rk4_static", "cao_xu"), |b| {
        b.iter(|| {
            common::simulator(common::cao_xu(), rk4(), ControllerMode::Continuous, horizon)
                .run()
                .expect("run")
        })
    });

    let sim = PaperSimulation::One;
    let run_settings = settings(horizon);
    group.bench_function(BenchmarkId::new("rk4_simulate_fjr", "ismh"), |b| {
        b.iter(|| {
            let controller = sim.ismh().build(sim.reference()).expect("gains");
            simulate_fjr(
                controller,
                paper_matched(),
                paper_unmatched(),
                &run_settings,
            )
            .expect("run")
        })
    });
    group.bench_function(BenchmarkId::new("rk4_simulate_fjr", "cao_xu"), |b| {
        b.iter(|| {
            let controller = sim.cao_xu().build(sim.reference()).expect("gains");
            simulate_fjr(
                controller,
                paper_matched(),
                paper_unmatched(),
                &run_settings,
            )
            .expect("run")
        })
    });

    for name in ["ismh", "cao_xu"] {
        let file = format!("paper_sim1_{name}");
        group.bench_function(BenchmarkId::new("rk4_file", name), |b| {
            b.iter(|| file_run(&file, horizon))
        });
    }

    let sampled = ControllerMode::Sampled { period: 1e-4 };
    group.bench_function(BenchmarkId::new("dopri5_sampled", "ismh"), |b| {
        b.iter(|| {
            common::simulator(common::ismh(), dopri5(), sampled, horizon)
                .run()
                .expect("run")
        })
    });
    group.bench_function(BenchmarkId::new("dopri5_sampled", "cao_xu"), |b| {
        b.iter(|| {
            common::simulator(common::cao_xu(), dopri5(), sampled, horizon)
                .run()
                .expect("run")
        })
    });
    group.finish();
}

/// The generated group function lives in a private module (it has no doc comment).
mod group {
    criterion::criterion_group! {
        name = benches;
        config = super::common::slow_config();
        targets = super::paper_sim1
    }
}
criterion_main!(group::benches);

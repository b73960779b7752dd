//! Benches of each integrator (Euler, Rk4, Dp5Fixed, Dopri5) on ODEs with closed-form
//! solutions (`benches/problems/mod.rs`), at several step sizes and tolerances, through
//! `ismh::integrate`.
//!
//! Bench ids: `ode_<problem>/<method>/<h or tol>`, e.g. `ode_oscillator/rk4/h=1e-3`,
//! `ode_oscillator/dopri5/tol=1e-8` (Dopri5 with rtol = atol = tol).

#[macro_use]
mod common;
mod problems;

use std::hint::black_box;

use criterion::{BenchmarkId, Criterion};
use ismh::{integrate, Integrator, StepStats};
use ismh_integrators::{Dopri5, Dp5Fixed, Euler, Rk4};
use problems::Problem;

fn run<I: Integrator<f64>, const D: usize>(integrator: &I, p: &Problem<D>) -> f64 {
    let mut stats = StepStats::default();
    let y = integrate(integrator, p.rhs, p.t0, p.initial(), p.t1, &mut stats)
        .expect("integration succeeds");
    p.error(&y)
}

fn problem<const D: usize>(c: &mut Criterion<common::Clock>, p: &Problem<D>) {
    let quick = common::quick();
    let mut group = c.benchmark_group(format!("ode_{}", p.name));
    // Euler takes ten times smaller steps than the higher-order methods.
    let steps: &[(f64, f64)] = if quick {
        &[(1e-2, 1e-3)]
    } else {
        &[(1e-1, 1e-2), (1e-2, 1e-3), (1e-3, 1e-4)]
    };
    for &(h, h_euler) in steps {
        let id = |m: &str, h: f64| BenchmarkId::new(m, format!("h={h:e}"));
        let euler = Euler::new(h_euler).expect("step");
        group.bench_function(id("euler", h_euler), |b| {
            b.iter(|| run(black_box(&euler), p))
        });
        let rk4 = Rk4::new(h).expect("step");
        group.bench_function(id("rk4", h), |b| b.iter(|| run(black_box(&rk4), p)));
        let dp5 = Dp5Fixed::new(h).expect("step");
        group.bench_function(id("dp5_fixed", h), |b| b.iter(|| run(black_box(&dp5), p)));
    }
    let tols: &[f64] = if quick {
        &[1e-6]
    } else {
        &[1e-4, 1e-6, 1e-8, 1e-10]
    };
    for &tol in tols {
        let dopri5 = Dopri5::new(tol, tol).expect("tolerances");
        group.bench_function(BenchmarkId::new("dopri5", format!("tol={tol:e}")), |b| {
            b.iter(|| run(black_box(&dopri5), p))
        });
    }
    group.finish();
}

fn integrators(c: &mut Criterion<common::Clock>) {
    problem(c, &problems::DECAY);
    problem(c, &problems::OSCILLATOR);
    problem(c, &problems::LOGISTIC);
    problem(c, &problems::GAUSSIAN);
}

bench_main!(fast_config; integrators);

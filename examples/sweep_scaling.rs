//! Sweep throughput on every core against one thread, measured in one run.
//!
//! `cargo run --release --example sweep_scaling [-- RUNS]` sweeps the paper's
//! simulation 1 (iSMH, RK4 at h = 10⁻⁴ s, 10 s) over `RUNS` samples of the rotor inertia J
//! (default 200), first on one thread, then on all cores, and prints runs per second and
//! the ratio. Results of the two sweeps are checked to be byte-identical.

use std::path::PathBuf;
use std::time::Instant;

use ismh_suite::sweep::{parse_sample, run_sweep, SweepOptions, SweepPlan};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let runs: u64 = std::env::args().nth(1).map_or(Ok(200), |a| a.parse())?;
    let root = PathBuf::from(env!("CARGO_MANIFEST_DIR"));
    let work = std::env::temp_dir().join(format!("ismh-sweep-scaling-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&work);
    std::fs::create_dir_all(&work)?;
    let base = work.join("sim1_h1e-4.toml");
    let text = std::fs::read_to_string(root.join("scenarios/paper_sim1_ismh.toml"))?
        .replace("step = 1e-5", "step = 1e-4");
    std::fs::write(&base, text)?;
    let plan = SweepPlan::new(
        std::slice::from_ref(&base),
        Vec::new(),
        vec![parse_sample("plant.J=normal(0.02,0.001)")?],
        runs,
        1,
    )?;
    let cores = std::thread::available_parallelism().map_or(1, |n| n.get());
    let mut rates = Vec::new();
    for threads in [1, cores] {
        let out = work.join(format!("threads{threads}"));
        let options = SweepOptions {
            out: out.clone(),
            resume: false,
            shard: (0, 1),
            threads: Some(threads),
            quiet: true,
        };
        let start = Instant::now();
        let outcome = run_sweep(&plan, &options)?;
        let secs = start.elapsed().as_secs_f64();
        let rate = outcome.ran as f64 / secs;
        println!(
            "{threads} thread(s): {} runs in {secs:.2} s = {rate:.1} runs/s",
            outcome.ran
        );
        rates.push((out, rate));
    }
    let same = std::fs::read(rates[0].0.join("results.jsonl"))?
        == std::fs::read(rates[1].0.join("results.jsonl"))?;
    println!(
        "throughput ratio {} cores / 1 thread: {:.2}× (results identical: {same})",
        cores,
        rates[1].1 / rates[0].1
    );
    let _ = std::fs::remove_dir_all(&work);
    Ok(())
}

//! Set-ups shared by the benches: the quick profile, the paper's simulation 1 with each
//! controller, and the scenario files.
#![allow(dead_code)] // each bench uses a part

use std::path::PathBuf;
use std::time::{Duration, Instant};

use criterion::measurement::{Measurement, ValueFormatter, WallTime};
use criterion::{Criterion, SamplingMode};
use ismh::{ControllerMode, Integrator, Simulator, Sine, SineReference, Square};
use ismh_controllers::{CaoXuFjr, CaoXuFjrParams, IsmhFjr, IsmhFjrParams};
use ismh_plants::{flexible_joint::paper_actuator, FlexibleJointRobot};
use ismh_suite::paper::study::{paper_matched, paper_unmatched};

/// `true` when `ISMH_BENCH_QUICK` is set (to anything but `0`): short horizons and short
/// measurements, for a smoke run of every bench in well under a minute.
pub fn quick() -> bool {
    std::env::var("ISMH_BENCH_QUICK").is_ok_and(|v| !v.is_empty() && v != "0")
}

/// The simulated time of a full-scenario bench: the paper's 10 s, or 0.5 s when quick.
pub fn horizon() -> f64 {
    if quick() {
        0.5
    } else {
        10.0
    }
}

/// The clock of every bench: [`ThreadCpuTime`].
pub type Clock = ThreadCpuTime;

/// The CPU time of the benchmarking thread (`CLOCK_THREAD_CPUTIME_ID`), in nanoseconds —
/// or wall time with `ISMH_BENCH_WALL=1`. The machine the figures in BENCHMARKS.md come
/// from has 2 cores shared with other builds; CPU time leaves out the time the thread
/// waits for a core, which wall time counts.
pub struct ThreadCpuTime {
    wall: bool,
}

impl ThreadCpuTime {
    /// The clock chosen by `ISMH_BENCH_WALL`.
    pub fn from_env() -> Self {
        ThreadCpuTime {
            wall: std::env::var("ISMH_BENCH_WALL").is_ok_and(|v| !v.is_empty() && v != "0"),
        }
    }
}

/// CPU time of the calling thread in nanoseconds.
pub fn thread_cpu_ns() -> u64 {
    let mut ts = libc::timespec {
        tv_sec: 0,
        tv_nsec: 0,
    };
    // SAFETY: clock_gettime writes one timespec through a valid, exclusive pointer.
    #[allow(unsafe_code)]
    let rc = unsafe { libc::clock_gettime(libc::CLOCK_THREAD_CPUTIME_ID, &mut ts) };
    if rc != 0 {
        return 0;
    }
    (ts.tv_sec as u64) * 1_000_000_000 + ts.tv_nsec as u64
}

static WALL: WallTime = WallTime;

impl Measurement for ThreadCpuTime {
    type Intermediate = (Instant, u64);
    type Value = u64;

    fn start(&self) -> Self::Intermediate {
        (Instant::now(), thread_cpu_ns())
    }
    fn end(&self, (wall, cpu): Self::Intermediate) -> u64 {
        if self.wall {
            wall.elapsed().as_nanos() as u64
        } else {
            thread_cpu_ns().saturating_sub(cpu)
        }
    }
    fn add(&self, a: &u64, b: &u64) -> u64 {
        a + b
    }
    fn zero(&self) -> u64 {
        0
    }
    fn to_f64(&self, v: &u64) -> f64 {
        *v as f64
    }
    fn formatter(&self) -> &dyn ValueFormatter {
        WALL.formatter()
    }
}

/// Criterion settings for cheap functions (controller, right-hand side, small ODEs).
pub fn fast_config() -> Criterion<Clock> {
    let c = Criterion::default()
        .with_measurement(ThreadCpuTime::from_env())
        .configure_from_args();
    if quick() {
        c.warm_up_time(Duration::from_millis(200))
            .measurement_time(Duration::from_millis(500))
            .sample_size(10)
    } else {
        c.warm_up_time(Duration::from_secs(1))
            .measurement_time(Duration::from_secs(3))
    }
}

/// Criterion settings for whole simulations (one iteration takes 0.1–1 s).
pub fn slow_config() -> Criterion<Clock> {
    let c = Criterion::default()
        .with_measurement(ThreadCpuTime::from_env())
        .configure_from_args()
        .sample_size(10);
    if quick() {
        c.warm_up_time(Duration::from_millis(200))
            .measurement_time(Duration::from_millis(500))
    } else {
        c.warm_up_time(Duration::from_secs(1))
            .measurement_time(Duration::from_secs(4))
    }
}

/// Flat sampling: every sample runs the same number of iterations (one, for a 10 s run).
pub const SLOW_SAMPLING: SamplingMode = SamplingMode::Flat;

/// The paper's iSMH controller of simulation 1 with the reference sin 3t, fully static.
pub fn ismh() -> IsmhFjr<f64, SineReference<f64>> {
    IsmhFjrParams::paper_sim1()
        .build(SineReference::paper())
        .expect("the paper's iSMH gains are valid")
}

/// The paper's Cao–Xu controller of simulation 1 with the reference sin 3t.
pub fn cao_xu() -> CaoXuFjr<f64, SineReference<f64>> {
    CaoXuFjrParams::paper_sim1()
        .build(SineReference::paper())
        .expect("the paper's Cao-Xu gains are valid")
}

/// The statically typed closed loop of simulation 1.
pub type PaperLoop<C, I> =
    Simulator<f64, FlexibleJointRobot<f64>, C, I, [Square<f64>; 1], [Sine<f64>; 1], 4, 1, 1>;

/// The statically typed closed loop of simulation 1: FJR, the paper's disturbances and
/// actuator, output every 1 ms, over `[0, horizon]`.
pub fn simulator<C, I>(
    controller: C,
    integrator: I,
    mode: ControllerMode<f64>,
    horizon: f64,
) -> PaperLoop<C, I>
where
    C: ismh::Controller<f64, 4, 1, 1>,
    I: Integrator<f64>,
{
    Simulator::new(
        FlexibleJointRobot::paper(),
        controller,
        integrator,
        paper_matched(),
        paper_unmatched(),
    )
    .horizon(0.0, horizon)
    .output_interval(1e-3)
    .mode(mode)
    .actuator(paper_actuator(), "voltage")
}

/// A scenario file of the repository, e.g. `paper_sim1_ismh`.
pub fn scenario_path(name: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("scenarios")
        .join(format!("{name}.toml"))
}

//! The floor: the FJR iSMH closed loop of the paper's simulation 1 written by hand, with
//! no framework types at all — plain `f64` arrays, constants, the same equations and the
//! same classical RK4 — as the bound the framework's abstraction cost is measured against.
//!
//! Scenario (docs/method.md §4, §8): plant m = 1.0001, k = 100, J = 0.02, g = 9.81, zero initial
//! state; reference q_d = sin 3t; w_m = square wave of amplitude 1 at 1 rad/s with
//! MATLAB's phase, w_u = sin t; gains k_pc = 50, k_dc = 5, k_pf = 10, k_df = 1, β4 = 5,
//! β6 = 100, Γ = 0.05; D = (0 0 0 1); the corrected sign law u1 = +Γ sgn(s) (written as
//! the framework computes it, −Γ sgn((DB)ᵀ s) with DB = −1/J); θ̇_d, θ̈_d from the
//! nominal model (w_u := 0); actuator v = τ/11.9, limit 10 V reported, not enforced.
//!
//! **The same work as the framework.** `ismh::Simulator::run_continuous` integrates the
//! augmented state (q, q̇, θ, θ̇, ζ) — ζ the ISM integral — and after every accepted step
//! evaluates the controller once more (`observe`) to feed the figures of merit of docs/method.md §9
//! and checks every recorded quantity for finiteness; that evaluation also serves the next
//! step's first stage, and the disturbances are evaluated once per distinct stage time;
//! every `output_interval` it stores one sample. The floor does exactly that per step: 4
//! RK4 stages, of which the first is the previous step-end evaluation, formed whole at
//! that instant (so 4 controller and 4 plant evaluations per step, and the plant's sin q
//! of that stage is the controller's), the finiteness check, the trapezoid
//! updates of every figure of merit of `ismh::MetricsAccumulator` (RMS, max, IAE, ISE of
//! all four errors, voltage energy, peak, time over 10 V, total variation, sup and RMS of
//! s, ∫‖z‖², ∫w_u², the peak and energy over t ≥ 1 s, and the high-pass chattering
//! measure (9.5) over the run and over t ≥ 1 s), and one stored sample per output
//! interval into a pre-allocated vector. What it does *not* do is what is pure abstraction: no generic matrices (the
//! H∞ gain, the surface's projections DA, DB and the plant are written out with their
//! nonzero entries only), the reference jet from one `sin_cos`, no `ẇ_u` (the nominal
//! model never reads it), a step size fixed at `h` with `t = i·h` instead of the
//! framework's "land exactly on each output time" logic, all constants known at compile
//! time, and one function the compiler sees whole (so it shares sin/cos of equal
//! arguments between stages).
//!
//! Arithmetic is written in the framework's order (including the zero entries it skips
//! only where they cannot change a result), so the two trajectories agree to rounding;
//! `tests/floor_agreement.rs` checks 1e-12.
#![allow(dead_code)] // shared by a bench, a test and an example; each uses a part

use std::f64::consts::PI;

/// Link inertia coefficient m.
pub const M: f64 = 1.0001;
/// Joint stiffness k.
pub const K: f64 = 100.0;
/// Rotor inertia J.
pub const J: f64 = 0.02;
/// Gravity-torque coefficient g.
pub const G: f64 = 9.81;
/// Link proportional gain k_pc.
pub const K_PC: f64 = 50.0;
/// Link derivative gain k_dc.
pub const K_DC: f64 = 5.0;
/// Rotor proportional gain k_pf.
pub const K_PF: f64 = 10.0;
/// Rotor derivative gain k_df.
pub const K_DF: f64 = 1.0;
/// Storage coefficient β4.
pub const BETA4: f64 = 5.0;
/// Storage coefficient β6.
pub const BETA6: f64 = 100.0;
/// Switching gain Γ.
pub const GAMMA: f64 = 0.05;
/// Volts per N·m: 1/(k_m g_r) with k_m = 0.119, g_r = 100.
pub const VOLTS_PER_NM: f64 = 1.0 / (0.119 * 100.0);
/// Reported voltage limit.
pub const LIMIT: f64 = 10.0;
/// Output weight ρ of z = (u0, ρ x).
pub const RHO: f64 = 1.0;

/// The last entry of the error system's B: −1/J.
const B4: f64 = -1.0 / J;
/// The H∞ gain K = −½ BᵀP: only its last two entries are nonzero.
const K3: f64 = -(B4 * BETA6) * 0.5;
const K4: f64 = -(B4 * BETA4) * 0.5;
/// Row 4 of the error system's A: −k_pf/J, −k_df/J.
const A43: f64 = -K_PF / J;
const A44: f64 = -K_DF / J;

/// One stored sample: the columns of the framework's trajectory.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Sample {
    /// Time.
    pub t: f64,
    /// Plant state (q, q̇, θ, θ̇).
    pub state: [f64; 4],
    /// q_d.
    pub reference: f64,
    /// (x1, x2, x3, x4).
    pub error: [f64; 4],
    /// s.
    pub sliding: f64,
    /// u0.
    pub nominal: f64,
    /// u1.
    pub switching: f64,
    /// τ.
    pub input: f64,
    /// v.
    pub command: f64,
    /// w_m.
    pub matched: f64,
    /// w_u.
    pub unmatched: f64,
}

/// The figures of merit, as `ismh::Metrics` defines them.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct FloorMetrics {
    /// Length of the run.
    pub duration: f64,
    /// RMS of x1…x4.
    pub rms: [f64; 4],
    /// sup |x1|…|x4|.
    pub max_abs: [f64; 4],
    /// ∫|xᵢ| dt.
    pub iae: [f64; 4],
    /// ∫xᵢ² dt.
    pub ise: [f64; 4],
    /// sup |v|.
    pub peak_command: f64,
    /// ∫v² dt.
    pub command_energy: f64,
    /// Time with |v| > 10 V.
    pub time_over_limit: f64,
    /// TV(v)/T.
    pub command_variation_per_s: f64,
    /// sup |s|.
    pub sup_abs_sliding: f64,
    /// RMS of s.
    pub rms_sliding: f64,
    /// ∫‖z‖² dt.
    pub output_energy: f64,
    /// ∫w_u² dt.
    pub disturbance_energy: f64,
    /// (∫‖z‖²/∫w_u²)^½.
    pub l2_gain: f64,
    /// sup |v| over t ≥ 1 s (`None` for a run that ends by 1 s).
    pub peak_command_settled: Option<f64>,
    /// ∫v² dt over t ≥ 1 s.
    pub command_energy_settled: Option<f64>,
    /// RMS of v above 100 Hz (docs/method.md (9.5)).
    pub command_chatter_rms: f64,
    /// The same over t ≥ 1 s.
    pub command_chatter_rms_settled: Option<f64>,
}

/// A finished floor run.
#[derive(Clone, Debug)]
pub struct FloorRun {
    /// (q, q̇, θ, θ̇) at the end.
    pub final_state: [f64; 4],
    /// The ISM integral ζ at the end.
    pub final_integral: f64,
    /// The figures of merit.
    pub metrics: FloorMetrics,
    /// One sample per output interval (and the first and last instants).
    pub outputs: Vec<Sample>,
    /// Steps taken.
    pub steps: u64,
    /// Right-hand-side evaluations (4 per step).
    pub rhs_evals: u64,
}

/// The controller's quantities at one instant.
#[derive(Clone, Copy)]
struct Control {
    reference: f64,
    x: [f64; 4],
    s: f64,
    u0: f64,
    u1: f64,
    tau: f64,
    rate: f64,
}

/// The backstepping errors [32], [34] with the nominal derivative model, the H∞ law [50],
/// the surface s = x4 − x4(t0) − ζ and the sign law, and the torque [31].
#[inline(always)]
fn control(t: f64, y: &[f64; 5], x4_start: f64) -> Control {
    // Reference jet of sin 3t: (sin, 3 cos, −9 sin, −27 cos, 81 sin).
    let (s3, c3) = (3.0 * t).sin_cos();
    let (qd, qd1, qd2, qd3, qd4) = (s3, 3.0 * c3, -(9.0 * s3), -(27.0 * c3), 81.0 * s3);
    let (q, q_dot, theta, theta_dot) = (y[0], y[1], y[2], y[3]);
    let (sin_q, cos_q) = q.sin_cos();
    let q_ddot = (-G * sin_q - K * (q - theta)) / M;
    let q_dddot = (-G * cos_q * q_dot - K * (q_dot - theta_dot)) / M;
    let x1 = qd - q;
    let x2 = qd1 - q_dot;
    let x2_dot = qd2 - q_ddot;
    let x2_ddot = qd3 - q_dddot;
    let theta_d = q + (G * sin_q + M * qd2 + K_PC * x1 + K_DC * x2) / K;
    let theta_d_dot = q_dot + (G * cos_q * q_dot + M * qd3 + K_PC * x2 + K_DC * x2_dot) / K;
    let theta_d_ddot = q_ddot
        + (G * (cos_q * q_ddot - sin_q * q_dot * q_dot) + M * qd4 + K_PC * x2_dot + K_DC * x2_ddot)
            / K;
    let x3 = theta_d - theta;
    let x4 = theta_d_dot - theta_dot;
    // u0 = K x with K = −½ BᵀP = (0, 0, −½ b4 β6, −½ b4 β4), B = (0, 0, 0, b4).
    let b4 = B4;
    let u0 = K3 * x3 + K4 * x4;
    // s = D(x − x(t0)) − ζ, ξ = (DB)ᵀ s, u1 = −Γ sgn ξ.
    let s = (x4 - x4_start) - y[4];
    let xi = b4 * s;
    let sgn = if xi > 0.0 {
        1.0
    } else if xi < 0.0 {
        -1.0
    } else {
        0.0
    };
    let u1 = -(GAMMA * sgn);
    let nominal_torque = K * (theta - q) + K_DF * x4 + K_PF * x3 + J * theta_d_ddot;
    let tau = nominal_torque + u0 + u1;
    // ζ̇ = D(f + B u0) of the error system: the last row of A is (0, 0, −k_pf/J, −k_df/J).
    let rate = (A43 * x3 + A44 * x4) + b4 * u0;
    Control {
        reference: qd,
        x: [x1, x2, x3, x4],
        s,
        u0,
        u1,
        tau,
        rate,
    }
}

/// The paper's w_m: MATLAB's square(t).
#[inline(always)]
fn square(t: f64) -> f64 {
    let two_pi = 2.0 * PI;
    let r = t - (t / two_pi).floor() * two_pi;
    if r < PI {
        1.0
    } else {
        -1.0
    }
}

/// The closed-loop right-hand side on (q, q̇, θ, θ̇, ζ) from the control `c` at (t, y):
/// [28]–[29] solved for the accelerations, and ζ̇.
#[inline(always)]
fn rhs_with(c: &Control, y: &[f64; 5], w_m: f64, w_u: f64) -> [f64; 5] {
    let (q, q_dot, theta, theta_dot) = (y[0], y[1], y[2], y[3]);
    let spring = K * (q - theta);
    [
        q_dot,
        (w_u - G * q.sin() - spring) / M,
        theta_dot,
        (spring + (c.tau + w_m)) / J,
        c.rate,
    ]
}

/// The closed-loop right-hand side on (q, q̇, θ, θ̇, ζ).
#[inline(always)]
fn rhs(t: f64, y: &[f64; 5], x4_start: f64) -> [f64; 5] {
    let c = control(t, y, x4_start);
    rhs_with(&c, y, square(t), t.sin())
}

/// One controller evaluation (errors, u0, s, u1, τ and ζ̇) at (t, y) for a surface
/// anchored at x4(t0) = `x4_start`: returns (τ, ζ̇, s).
#[inline]
pub fn controller_step(t: f64, y: &[f64; 5], x4_start: f64) -> (f64, f64, f64) {
    let c = control(t, y, x4_start);
    (c.tau, c.rate, c.s)
}

/// One closed-loop right-hand side on (q, q̇, θ, θ̇, ζ).
#[inline]
pub fn closed_loop_rhs(t: f64, y: &[f64; 5], x4_start: f64) -> [f64; 5] {
    rhs(t, y, x4_start)
}

#[inline(always)]
fn axpy(y: &[f64; 5], a: f64, x: &[f64; 5]) -> [f64; 5] {
    [
        y[0] + x[0] * a,
        y[1] + x[1] * a,
        y[2] + x[2] * a,
        y[3] + x[3] * a,
        y[4] + x[4] * a,
    ]
}

/// What the metrics keep of the previous step.
#[derive(Clone, Copy)]
struct Point {
    t: f64,
    e: [f64; 4],
    v: f64,
    s_sq: f64,
    z_sq: f64,
    w_sq: f64,
    v_sq: f64,
    over: bool,
}

/// Start of the settled window, t0 + 1 s (`ismh::SETTLE_AFTER`).
const SETTLE_FROM: f64 = 1.0;
/// ω_c = 2π·100 Hz of the chattering measure (`ismh::CHATTER_CUTOFF_HZ`).
const OMEGA_C: f64 = std::f64::consts::TAU * 100.0;

/// The chattering measure (9.5) of one command: two first-order high-pass sections
/// y ← a y + g Δu with a = e^{−ω_c Δt}, g = (1 − a)/(ω_c Δt), the last four step sizes'
/// coefficients kept, and the trapezoid of the output's square.
struct Chatter {
    last: Option<(f64, f64)>,
    first: f64,
    second: f64,
    cached: [(f64, f64, f64); 4],
    energy: f64,
    duration: f64,
    settled_energy: f64,
    settled_duration: f64,
}

impl Default for Chatter {
    fn default() -> Self {
        Chatter {
            last: None,
            first: 0.0,
            second: 0.0,
            cached: [(-1.0, 0.0, 0.0); 4],
            energy: 0.0,
            duration: 0.0,
            settled_energy: 0.0,
            settled_duration: 0.0,
        }
    }
}

impl Chatter {
    #[inline(always)]
    fn record(&mut self, t: f64, v: f64) {
        let Some((t_prev, v_prev)) = self.last else {
            self.last = Some((t, v));
            return;
        };
        let dt = t - t_prev;
        let (a, g) = if dt <= 0.0 {
            (1.0, 1.0)
        } else if let Some(&(_, a, g)) = self.cached.iter().find(|c| c.0 == dt) {
            (a, g)
        } else {
            let x = OMEGA_C * dt;
            let one_minus_a = -(-x).exp_m1();
            let (a, g) = (1.0 - one_minus_a, one_minus_a / x);
            self.cached.copy_within(..3, 1);
            self.cached[0] = (dt, a, g);
            (a, g)
        };
        let first = self.first * a + (v - v_prev) * g;
        let second = self.second * a + (first - self.first) * g;
        let area = (self.second * self.second + second * second) * dt * 0.5;
        self.energy += area;
        self.duration += dt;
        if t_prev >= SETTLE_FROM {
            self.settled_energy += area;
            self.settled_duration += dt;
        }
        self.first = first;
        self.second = second;
        self.last = Some((t, v));
    }
}

#[derive(Default)]
struct Accumulator {
    chatter: Chatter,
    peak_settled: f64,
    energy_settled: f64,
    iae: [f64; 4],
    ise: [f64; 4],
    max_abs: [f64; 4],
    peak: f64,
    energy: f64,
    time_over: f64,
    variation: f64,
    s_sq: f64,
    s_sup: f64,
    z: f64,
    w: f64,
}

impl Accumulator {
    #[inline(always)]
    fn record(&mut self, prev: Option<&Point>, t: f64, c: &Control, v: f64, w_u: f64) -> Point {
        let e = c.x;
        let e_sq = ((e[0] * e[0] + e[1] * e[1]) + e[2] * e[2]) + e[3] * e[3];
        let point = Point {
            t,
            e,
            v,
            s_sq: c.s * c.s,
            z_sq: c.u0 * c.u0 + e_sq * (RHO * RHO),
            w_sq: w_u * w_u,
            v_sq: v * v,
            over: v.abs() > LIMIT,
        };
        for (m, x) in self.max_abs.iter_mut().zip(e) {
            *m = m.max(x.abs());
        }
        self.peak = self.peak.max(v.abs());
        self.s_sup = self.s_sup.max(c.s.abs());
        self.chatter.record(t, v);
        if t >= SETTLE_FROM {
            self.peak_settled = self.peak_settled.max(v.abs());
        }
        if let Some(p) = prev {
            let dt = t - p.t;
            let half = dt * 0.5;
            for (i, (pe, x)) in p.e.iter().zip(e).enumerate() {
                self.iae[i] += (pe.abs() + x.abs()) * half;
                self.ise[i] += (pe * pe + x * x) * half;
            }
            let energy = (p.v_sq + point.v_sq) * half;
            self.energy += energy;
            if p.t >= SETTLE_FROM {
                self.energy_settled += energy;
            }
            self.s_sq += (p.s_sq + point.s_sq) * half;
            self.z += (p.z_sq + point.z_sq) * half;
            self.w += (p.w_sq + point.w_sq) * half;
            self.time_over += match (p.over, point.over) {
                (true, true) => dt,
                (false, false) => 0.0,
                _ => half,
            };
            self.variation += (v - p.v).abs();
        }
        point
    }

    fn finish(&self, duration: f64) -> FloorMetrics {
        let per_s = |v: f64| if duration > 0.0 { v / duration } else { 0.0 };
        let rms = |e: f64, d: f64| if d > 0.0 { (e / d).sqrt() } else { f64::NAN };
        let settled = |v: f64| (duration > SETTLE_FROM).then_some(v);
        let c = &self.chatter;
        FloorMetrics {
            peak_command_settled: settled(self.peak_settled),
            command_energy_settled: settled(self.energy_settled),
            command_chatter_rms: rms(c.energy, c.duration),
            command_chatter_rms_settled: settled(rms(c.settled_energy, c.settled_duration)),
            duration,
            rms: self.ise.map(|v| per_s(v).sqrt()),
            max_abs: self.max_abs,
            iae: self.iae,
            ise: self.ise,
            peak_command: self.peak,
            command_energy: self.energy,
            time_over_limit: self.time_over,
            command_variation_per_s: per_s(self.variation),
            sup_abs_sliding: self.s_sup,
            rms_sliding: per_s(self.s_sq).sqrt(),
            output_energy: self.z,
            disturbance_energy: self.w,
            l2_gain: if self.w > 0.0 {
                (self.z / self.w).sqrt()
            } else {
                f64::NAN
            },
        }
    }
}

/// The loop at one instant, as the framework's step-end evaluation sees it.
struct Observed {
    c: Control,
    /// The command v.
    v: f64,
    w_m: f64,
    w_u: f64,
    /// Whether every recorded quantity is finite.
    finite: bool,
    /// The right-hand side there: the next step's first stage, formed with the
    /// evaluation it comes from (so the plant's sin q is the controller's, as in the
    /// framework's step-end derivative).
    k1: [f64; 5],
}

/// Observes the loop at (t, y): the step-end evaluation of the framework.
#[inline(always)]
fn observe(t: f64, y: &[f64; 5], x4_start: f64) -> Observed {
    let c = control(t, y, x4_start);
    let v = c.tau * VOLTS_PER_NM;
    let (w_m, w_u) = (square(t), t.sin());
    let finite = y[..4].iter().all(|v| v.is_finite())
        && c.tau.is_finite()
        && v.is_finite()
        && c.s.is_finite()
        && c.x.iter().all(|v| v.is_finite());
    let k1 = rhs_with(&c, y, w_m, w_u);
    Observed {
        c,
        v,
        w_m,
        w_u,
        finite,
        k1,
    }
}

fn sample(t: f64, y: &[f64; 5], c: &Control, v: f64, w_m: f64, w_u: f64) -> Sample {
    Sample {
        t,
        state: [y[0], y[1], y[2], y[3]],
        reference: c.reference,
        error: c.x,
        sliding: c.s,
        nominal: c.u0,
        switching: c.u1,
        input: c.tau,
        command: v,
        matched: w_m,
        unmatched: w_u,
    }
}

/// How the floor places its steps.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Grid {
    /// `t_i = i·h` (the horizon should be a multiple of h): the cheapest, what a
    /// hand-written loop does. The bound of the benchmarks.
    Uniform,
    /// The framework's fixed-step driver (`integrators/src/fixed.rs`): towards each
    /// output time it plans n steps of h' = (t_out − t)/n when the time left is a whole
    /// number n of steps, so it lands exactly on each output time, and the i-th step
    /// ends at t + i·h'. Same time grid as the framework to the last bit.
    LandOnOutputs,
}

/// The framework's fixed-step plan towards one output time (`integrators/src/fixed.rs`):
/// n steps of h', the i-th ending at start + i·h', the last exactly at `end`.
#[derive(Clone, Copy)]
struct Segment {
    start: f64,
    end: f64,
    h: f64,
    n: u64,
    taken: u64,
}

impl Segment {
    fn plan(step: f64, t0: f64, t_end: f64) -> Self {
        let remaining = t_end - t0;
        let ratio = remaining / step;
        let whole = ratio.round();
        let nearly_whole = whole >= 1.0 && (ratio - whole).abs() <= whole * 1e-6;
        let (h, n) = if nearly_whole {
            (remaining / whole, whole)
        } else {
            (step, ratio.ceil())
        };
        let n = if t0 + h >= t_end {
            1
        } else {
            n.max(1.0) as u64
        };
        Segment {
            start: t0,
            end: t_end,
            h,
            n,
            taken: 0,
        }
    }

    #[inline(always)]
    fn time(&self, i: u64) -> f64 {
        if i >= self.n {
            return self.end;
        }
        let t = self.start + self.h * i as f64;
        if t < self.end {
            t
        } else {
            self.end
        }
    }
}

/// Runs the closed loop on [0, horizon] with RK4 of step `step` on the uniform grid (the
/// horizon should be a multiple of the step), storing a sample every `output_interval`.
///
/// # Errors
/// The time at which a recorded quantity stopped being finite.
pub fn simulate(horizon: f64, step: f64, output_interval: f64) -> Result<FloorRun, f64> {
    simulate_on(Grid::Uniform, horizon, step, output_interval)
}

/// [`simulate`] with a choice of time grid.
///
/// # Errors
/// The time at which a recorded quantity stopped being finite.
pub fn simulate_on(
    grid: Grid,
    horizon: f64,
    step: f64,
    output_interval: f64,
) -> Result<FloorRun, f64> {
    let n = match grid {
        Grid::Uniform => (horizon / step).round().max(1.0) as u64,
        Grid::LandOnOutputs => u64::MAX,
    };
    let n_outputs = (horizon / output_interval + 1e-9).floor() as usize + 2;
    let mut outputs = Vec::with_capacity(n_outputs);
    let mut y = [0.0_f64; 5];
    // x(t0): the surface is anchored at the initial error (s(t0) = 0).
    let x4_start = control(0.0, &y, 0.0).x[3];
    let mut acc = Accumulator::default();
    let Observed {
        c,
        v,
        w_m,
        w_u,
        finite,
        mut k1,
    } = observe(0.0, &y, x4_start);
    if !finite {
        return Err(0.0);
    }
    let mut prev = acc.record(None, 0.0, &c, v, w_u);
    outputs.push(sample(0.0, &y, &c, v, w_m, w_u));
    let mut next_output: u64 = 1;
    let mut t = 0.0;
    let mut steps: u64 = 0;
    let mut segment: Option<Segment> = None;
    for i in 0..n {
        if t >= horizon {
            break;
        }
        let (h, t_new) = match grid {
            Grid::Uniform if i + 1 == n => (horizon - t, horizon),
            Grid::Uniform => {
                let t_new = (i + 1) as f64 * step;
                (t_new - t, t_new)
            }
            Grid::LandOnOutputs => {
                let target = (next_output as f64 * output_interval).min(horizon);
                let mut seg = match segment {
                    Some(seg) if seg.end == target => seg,
                    _ => Segment::plan(step, t, target),
                };
                seg.taken += 1;
                let t_new = seg.time(seg.taken);
                segment = if t_new == target { None } else { Some(seg) };
                (t_new - t, t_new)
            }
        };
        steps += 1;
        let half = h * 0.5;
        let t_mid = t + half;
        // k1 is the step-end evaluation of the previous step.
        let k2 = rhs(t_mid, &axpy(&y, half, &k1), x4_start);
        let k3 = rhs(t_mid, &axpy(&y, half, &k2), x4_start);
        let k4 = rhs(t_new, &axpy(&y, h, &k3), x4_start);
        let sum = axpy(&axpy(&axpy(&k1, 2.0, &k2), 2.0, &k3), 1.0, &k4);
        y = axpy(&y, h / 6.0, &sum);
        t = t_new;
        let Observed {
            c,
            v,
            w_m,
            w_u,
            finite,
            k1: k1_end,
        } = observe(t, &y, x4_start);
        if !finite {
            return Err(t);
        }
        k1 = k1_end;
        prev = acc.record(Some(&prev), t, &c, v, w_u);
        let due = (next_output as f64 * output_interval).min(horizon);
        if t >= due && outputs.len() < outputs.capacity() {
            outputs.push(sample(t, &y, &c, v, w_m, w_u));
            while (next_output as f64 * output_interval).min(horizon) <= t && t < horizon {
                next_output += 1;
            }
        }
    }
    Ok(FloorRun {
        final_state: [y[0], y[1], y[2], y[3]],
        final_integral: y[4],
        metrics: acc.finish(t),
        outputs,
        steps,
        rhs_evals: 4 * steps,
    })
}

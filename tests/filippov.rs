//! Filippov sliding and switching events against closed forms (docs/method.md §17).
//!
//! The plant is ẋ = B u + w with u = u1 = −Γ φ(ψ), ψ = x, and a matched disturbance w:
//! a relay system whose reaching times, sliding motion, exits and crossings are known in
//! closed form. The event-driven Dopri5 runs are compared with them at several
//! tolerances.

use ismh::{
    AffineSystem, ControlOutput, Controller, ControllerMode, Discontinuities, Error, Exogenous,
    Run, Simulator, Sine, Switched, SwitchingFunction, SwitchingLaw, Zero,
};
use ismh_integrators::{Dopri5, Rk4};
use nalgebra::{SMatrix, SVector};
use std::f64::consts::PI;

/// ẋ = B (u + w_m): M states, M inputs.
struct Relay<const M: usize> {
    b: SMatrix<f64, M, M>,
}

impl<const M: usize> AffineSystem<f64, M, M, 1> for Relay<M> {
    fn drift(&self, _: &SVector<f64, M>, _: f64) -> SVector<f64, M> {
        SVector::zeros()
    }
    fn input_matrix(&self, _: &SVector<f64, M>, _: f64) -> SMatrix<f64, M, M> {
        self.b
    }
    fn unmatched_matrix(&self, _: &SVector<f64, M>, _: f64) -> SMatrix<f64, M, 1> {
        SMatrix::zeros()
    }
}

/// u = −Γ φ(x): a conventional surface ψ = x (σ = x).
struct SwitchOnState<const M: usize> {
    law: SwitchingLaw<f64, M>,
}

impl<const M: usize> SwitchOnState<M> {
    fn output(&self, x: &SVector<f64, M>, u1: SVector<f64, M>) -> ControlOutput<f64, M, M> {
        ControlOutput {
            input: u1,
            nominal: SVector::zeros(),
            switching: u1,
            sliding: *x,
            error: *x,
            reference: 0.0,
        }
    }
}

impl<const M: usize> Controller<f64, M, M, 1> for SwitchOnState<M> {
    type State = SVector<f64, 0>;
    type Context = ();
    type TimeTerms = ();
    fn name(&self) -> &str {
        "relay"
    }
    fn time_terms(&self, _: f64) {}
    fn start(&self, _: f64, _: &SVector<f64, M>, _: &Exogenous<f64, M, 1>) -> ((), Self::State) {
        ((), SVector::zeros())
    }
    fn evaluate_with(
        &self,
        _: &(),
        _: f64,
        _: &(),
        x: &SVector<f64, M>,
        _: &Self::State,
        _: &Exogenous<f64, M, 1>,
    ) -> (ControlOutput<f64, M, M>, Self::State) {
        (self.output(x, self.law.apply(x, x)), SVector::zeros())
    }
    fn switching_law(&self) -> Option<&SwitchingLaw<f64, M>> {
        Some(&self.law)
    }
    fn switched(
        &self,
        _: &(),
        _: f64,
        _: &(),
        x: &SVector<f64, M>,
        _: &Self::State,
        _: &Exogenous<f64, M, 1>,
        u1: &SVector<f64, M>,
    ) -> Option<Switched<f64, M, M, Self::State>> {
        Some(Switched {
            output: self.output(x, *u1),
            rate: SVector::zeros(),
            argument: *x,
        })
    }
}

fn sine(amplitude: f64, phase: f64) -> Sine<f64> {
    Sine {
        amplitude,
        frequency: 1.0,
        phase,
        offset: 0.0,
    }
}

/// The scalar relay ẋ = −Γ sgn(x) + w(t) from x0 over [0, end].
fn relay_1d(
    w: Sine<f64>,
    x0: f64,
    end: f64,
    rtol: f64,
    treatment: Discontinuities,
) -> ismh::Result<Run<f64, 1, 1, 1>> {
    let law = SwitchingLaw::new(1.0, SwitchingFunction::Sign)?;
    let dopri5 = Dopri5::new(rtol, rtol * 1e-3)?;
    let mut sim = Simulator::new(
        Relay {
            b: SMatrix::identity(),
        },
        SwitchOnState { law },
        dopri5,
        [w],
        [Zero {}],
    )
    .initial_state(SVector::from([x0]))
    .horizon(0.0, end)
    .output_interval(1e-3);
    sim.options.discontinuities = treatment;
    sim.run()
}

/// The root of f in [a, b] (f(a), f(b) of opposite signs) by bisection to rounding.
fn root(f: impl Fn(f64) -> f64, mut a: f64, mut b: f64) -> f64 {
    assert!(f(a) * f(b) <= 0.0);
    for _ in 0..200 {
        let m = 0.5 * (a + b);
        if m <= a || m >= b {
            break;
        }
        if f(a) * f(m) <= 0.0 {
            b = m;
        } else {
            a = m;
        }
    }
    0.5 * (a + b)
}

/// ẋ = −sgn(x) + a sin t, |a| < 1, x(0) = 1: x(t) = 1 − t + a(1 − cos t) until it
/// reaches 0 at t_r; then sliding at 0 with the equivalent control u_eq = −a sin t.
#[test]
fn relay_reaches_at_the_closed_form_time_and_slides_with_the_equivalent_control() {
    let a = 0.5;
    let x = |t: f64| 1.0 - t + a * (1.0 - t.cos());
    let t_r = root(x, 0.0, 3.0);
    for rtol in [1e-6, 1e-9, 1e-12] {
        let run = relay_1d(sine(a, 0.0), 1.0, 6.0, rtol, Discontinuities::Filippov).unwrap();
        let sl = run.metrics.sliding.expect("sliding figures");
        let reach = sl.reaching_time.expect("it slides");
        assert!(
            (reach - t_r).abs() < 50.0 * rtol.max(1e-13),
            "rtol {rtol}: reaching time {reach} against {t_r}"
        );
        assert_eq!(
            (sl.switchings, sl.sliding_entries, sl.sliding_exits),
            (0, 1, 0)
        );
        assert!(
            (sl.sliding_fraction - (6.0 - reach) / 6.0).abs() < 1e-12,
            "fraction {} against {}",
            sl.sliding_fraction,
            (6.0 - reach) / 6.0
        );
        for s in &run.trajectory {
            let (xt, u1) = (s.state[0], s.switching[0]);
            let u_eq = s.equivalent.expect("u_eq recorded")[0];
            if s.t < t_r - 1e-6 {
                assert!((xt - x(s.t)).abs() < 20.0 * rtol, "x({}) = {xt}", s.t);
                assert_eq!(u1, -1.0);
            } else if s.t > t_r + 1e-6 {
                // Held at 0 to the integration tolerance atol = 1e-3 rtol.
                assert!(
                    xt.abs() < 1e-12 + 1e-3 * rtol,
                    "x({}) = {xt} while sliding",
                    s.t
                );
                // On the surface u1 is the equivalent control −a sin t.
                assert!((u1 + a * s.t.sin()).abs() < 1e-7, "u1({}) = {u1}", s.t);
                assert!((u_eq - u1).abs() < 1e-9);
            }
        }
    }
}

/// ẋ = −sgn(x) + 2 sin t from x(0) = 0: sliding while |2 sin t| ≤ 1, so the motion leaves
/// at t = π/6 upwards (u_eq = −2 sin t reaches −1); then x(t) = −(t − π/6) + 2(cos π/6 −
/// cos t) until it returns to 0.
#[test]
fn relay_leaves_the_surface_where_the_equivalent_control_reaches_its_bound() {
    let t_exit = PI / 6.0;
    let x = |t: f64| -(t - t_exit) + 2.0 * (t_exit.cos() - t.cos());
    let t_back = root(x, 1.0, 4.0);
    for rtol in [1e-7, 1e-10] {
        let run = relay_1d(
            sine(2.0, 0.0),
            0.0,
            t_back - 0.05,
            rtol,
            Discontinuities::Filippov,
        )
        .unwrap();
        let sl = run.metrics.sliding.unwrap();
        assert_eq!(sl.reaching_time, Some(0.0), "x(0) = 0 is on the surface");
        assert_eq!((sl.sliding_entries, sl.sliding_exits), (1, 1));
        assert!((sl.sliding_fraction * (t_back - 0.05) - t_exit).abs() < 1e-8);
        for s in run.trajectory.iter().filter(|s| s.t > t_exit + 1e-3) {
            assert!(
                (s.state[0] - x(s.t)).abs() < 50.0 * rtol,
                "rtol {rtol}: x({}) = {} against {}",
                s.t,
                s.state[0],
                x(s.t)
            );
        }
        for s in run.trajectory.iter().filter(|s| s.t < t_exit - 1e-3) {
            assert!(s.state[0].abs() < 1e-12);
        }
    }
}

/// ẋ = −sgn(x) + 2 from x(0) = −1: a crossing at t = 1/3 (ẋ = 3, then 1), no sliding.
#[test]
fn relay_crosses_when_both_fields_point_the_same_way() {
    let w = Sine {
        amplitude: 0.0,
        frequency: 1.0,
        phase: 0.0,
        offset: 2.0,
    };
    for treatment in [Discontinuities::Events, Discontinuities::Filippov] {
        let run = relay_1d(w, -1.0, 1.0, 1e-9, treatment).unwrap();
        let sl = run.metrics.sliding.unwrap();
        assert_eq!(sl.switchings, 1, "{treatment:?}");
        assert_eq!(sl.reaching_time, None);
        let last = run.trajectory.last().unwrap();
        assert!(
            (last.state[0] - 2.0 / 3.0).abs() < 1e-12,
            "{}",
            last.state[0]
        );
        // One crossing, a handful of steps: the discontinuity costs nothing.
        assert!(
            run.metrics.stats.rhs_evals < 200,
            "{}",
            run.metrics.stats.rhs_evals
        );
    }
}

/// The sliding motion with events only is a Zeno point: the run ends with an error that
/// names the time, the switching function and the remedy.
#[test]
fn sliding_without_filippov_ends_as_a_zeno_point() {
    let a = 0.5;
    let t_r = root(|t: f64| 1.0 - t + a * (1.0 - t.cos()), 0.0, 3.0);
    let e = relay_1d(sine(a, 0.0), 1.0, 6.0, 1e-8, Discontinuities::Events).unwrap_err();
    let Error::Zeno { t, function, .. } = &e else {
        panic!("{e}")
    };
    assert!((t - t_r).abs() < 1e-6, "{t} against {t_r}");
    assert!(function.contains("ψ_1"));
    assert!(e.to_string().contains("filippov"), "{e}");
}

/// Two coupled surfaces (codimension 2): ẋ = B(u + w) with u = −Γ sgn(x) componentwise.
/// Channel 1 has the smaller disturbance and a shorter way and reaches first; then it
/// slides alone (x1 ≡ 0) while x2 still moves, then on both (x ≡ 0) with
/// u_eq = −w exactly (B cancels: B u_eq = −B w).
#[test]
fn two_surfaces_slide_one_after_the_other() {
    let b = SMatrix::<f64, 2, 2>::new(1.0, 0.2, 0.1, 1.0);
    let law = SwitchingLaw::diagonal(SVector::from([1.0, 1.0]), SwitchingFunction::Sign).unwrap();
    let w = [sine(0.3, 0.0), sine(0.2, 1.0)];
    let mut sim = Simulator::new(
        Relay { b },
        SwitchOnState { law },
        Dopri5::new(1e-10, 1e-13).unwrap(),
        w,
        [Zero {}],
    )
    .initial_state(SVector::from([0.2, 1.0]))
    .horizon(0.0, 4.0)
    .output_interval(1e-3);
    sim.options.discontinuities = Discontinuities::Filippov;
    let run = sim.run().unwrap();
    let sl = run.metrics.sliding.unwrap();
    assert_eq!((sl.sliding_entries, sl.sliding_exits), (2, 0), "{sl:?}");
    let reach = sl.reaching_time.expect("slides on both");
    // Before channel 2 arrives x2 moves with u = (u_eq1, −1): ẋ2 = b21 u1 + b22 u2 + (Bw)2,
    // and channel 1 holds x1 = 0: ẋ1 = 0 gives u_eq1 = −(b12 u2 + (Bw)1)/b11.
    let mut x2 = 1.0;
    let mut sliding_one = 0;
    for pair in run.trajectory.windows(2) {
        let (s, n) = (&pair[0], &pair[1]);
        if s.t > 0.3 && n.t < reach - 1e-3 && s.state[0].abs() < 1e-10 {
            sliding_one += 1;
            let wt = SVector::from([0.3 * s.t.sin(), 0.2 * (s.t + 1.0).sin()]);
            let u2 = -1.0;
            let bw = b * wt;
            let u1 = -(b[(0, 1)] * u2 + bw[0]) / b[(0, 0)];
            let rate = b[(1, 0)] * u1 + b[(1, 1)] * u2 + bw[1];
            // Compare ẋ2 with the trajectory's own difference quotient.
            let slope = (n.state[1] - s.state[1]) / (n.t - s.t);
            assert!(
                (slope - rate).abs() < 1e-3,
                "t = {}: {slope} vs {rate}",
                s.t
            );
            x2 = n.state[1];
        }
        if s.t > reach + 1e-3 {
            assert!(s.state.amax() < 1e-10, "x({}) = {:?}", s.t, s.state);
            let wt = SVector::from([0.3 * s.t.sin(), 0.2 * (s.t + 1.0).sin()]);
            assert!(
                (s.switching + wt).amax() < 1e-7,
                "u1({}) = {:?}",
                s.t,
                s.switching
            );
        }
    }
    assert!(
        sliding_one > 100,
        "a stretch with channel 1 alone sliding: {sliding_one}"
    );
    assert!(x2 < 1.0);
}

/// The unit-vector law with M = 2 and no disturbance: ẋ = −Γ x/‖x‖ runs straight to 0 at
/// t = ‖x0‖/Γ and stays there (codimension 2).
#[test]
fn unit_vector_law_reaches_in_norm_over_gain() {
    let law = SwitchingLaw::new(2.0, SwitchingFunction::UnitVector).unwrap();
    let x0 = SVector::from([0.6, -0.8]);
    let mut sim = Simulator::new(
        Relay {
            b: SMatrix::identity(),
        },
        SwitchOnState { law },
        Dopri5::new(1e-9, 1e-12).unwrap(),
        [Zero {}, Zero {}],
        [Zero {}],
    )
    .initial_state(x0)
    .horizon(0.0, 1.0)
    .output_interval(1e-3);
    sim.options.discontinuities = Discontinuities::Filippov;
    let run = sim.run().unwrap();
    let reach = run.metrics.sliding.unwrap().reaching_time.unwrap();
    assert!((reach - 0.5).abs() < 1e-9, "{reach}");
    let last = run.trajectory.last().unwrap();
    assert!(last.state.norm() < 1e-9, "{:?}", last.state);
}

/// Fixed-step RK4 runs converge to the Filippov solution as h → 0 (the chattering is
/// O(h)): on the sliding stretch t ∈ [2, 3], where the Filippov solution is x ≡ 0, the
/// distance sup |x_h| falls in proportion to h.
#[test]
fn fixed_step_runs_converge_to_the_filippov_solution() {
    let a = 0.5;
    let filippov = relay_1d(sine(a, 0.0), 1.0, 3.0, 1e-12, Discontinuities::Filippov).unwrap();
    let distance = |run: &Run<f64, 1, 1, 1>| {
        run.trajectory
            .iter()
            .filter(|s| s.t >= 2.0)
            .map(|s| s.state[0].abs())
            .fold(0.0, f64::max)
    };
    assert!(distance(&filippov) < 1e-12);
    let mut last = f64::INFINITY;
    for h in [1e-2, 1e-3, 1e-4] {
        let law = SwitchingLaw::new(1.0, SwitchingFunction::Sign).unwrap();
        let mut sim = Simulator::new(
            Relay {
                b: SMatrix::identity(),
            },
            SwitchOnState { law },
            Rk4::new(h).unwrap(),
            [sine(a, 0.0)],
            [Zero {}],
        )
        .initial_state(SVector::from([1.0]))
        .horizon(0.0, 3.0)
        .output_interval(1e-2);
        sim.options.discontinuities = Discontinuities::None;
        let d = distance(&sim.run().unwrap());
        assert!(d <= 2.0 * h && d > 0.0, "h = {h}: distance {d}");
        assert!(d < 0.5 * last, "h = {h}: distance {d} after {last}");
        last = d;
    }
}

/// A sampled controller is piecewise constant: asking it for Filippov sliding is refused
/// with a message that names the setting.
#[test]
fn filippov_is_refused_for_a_sampled_controller() {
    let law = SwitchingLaw::new(1.0, SwitchingFunction::Sign).unwrap();
    let mut sim = Simulator::new(
        Relay {
            b: SMatrix::<f64, 1, 1>::identity(),
        },
        SwitchOnState { law },
        Dopri5::new(1e-6, 1e-9).unwrap(),
        [sine(0.5, 0.0)],
        [Zero {}],
    )
    .horizon(0.0, 1.0)
    .mode(ControllerMode::Sampled { period: 1e-3 });
    sim.options.discontinuities = Discontinuities::Filippov;
    let e = sim.run().unwrap_err().to_string();
    assert!(
        e.contains("simulation.discontinuities") && e.contains("sampled"),
        "{e}"
    );
}

// ------------------------------------------------------------------ shipped scenarios

mod scenarios {
    use std::path::Path;

    use ismh_suite::scenario::dynrun::DynRun;
    use ismh_suite::scenario::scenario::Scenario;
    use toml::Value;

    fn load(name: &str, overrides: &[(&str, Value)]) -> Scenario {
        let path = Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("scenarios")
            .join(name);
        let text = std::fs::read_to_string(&path).unwrap();
        Scenario::parse_toml_with(&text, &path, overrides).unwrap_or_else(|e| panic!("{e}"))
    }

    fn run(s: &Scenario) -> DynRun {
        let r = s.run(None).unwrap_or_else(|e| panic!("{e}"));
        assert!(r.failure.is_none(), "{:?}", r.failure);
        r
    }

    fn metric(r: &DynRun, key: &str) -> f64 {
        r.metrics_map()[key]
            .as_f64()
            .unwrap_or_else(|| panic!("{key}"))
    }

    fn final_state(r: &DynRun, names: &[&str]) -> Vec<f64> {
        names
            .iter()
            .map(|n| *r.column(n).unwrap().last().unwrap())
            .collect()
    }

    fn distance(a: &[f64], b: &[f64]) -> f64 {
        a.iter().zip(b).fold(0.0, |m, (x, y)| m.max((x - y).abs()))
    }

    const FJR: [&str; 4] = ["q", "q_dot", "theta", "theta_dot"];

    /// The shipped Filippov runs of simulation 1 against the brute-force RK4 runs at
    /// h = 1e-5 (whose chattering is O(h)) and against themselves at rtol 1e-10: the
    /// targets of docs/method.md §17 and BENCHMARKS.md.
    #[test]
    fn paper_filippov_runs_agree_with_fine_rk4_and_slide_at_the_tolerance() {
        for (filippov, brute) in [
            ("sim1_cao_xu_filippov.toml", "paper_sim1_cao_xu.toml"),
            (
                "sim1_ismh_gamma_above_bound_filippov.toml",
                "sim1_ismh_gamma_above_bound.toml",
            ),
        ] {
            let f = run(&load(filippov, &[]));
            let rk4 = run(&load(brute, &[]));
            for key in ["rms_x1", "rms_x3"] {
                let (a, b) = (metric(&f, key), metric(&rk4, key));
                assert!(
                    (a - b).abs() <= 1e-3 * b,
                    "{filippov} {key}: {a} against RK4 {b}"
                );
            }
            // ISM slides from t = 0 (s(t0) = 0, Γ above its bound), at the tolerance.
            assert_eq!(metric(&f, "reaching_time"), 0.0, "{filippov}");
            assert_eq!(metric(&f, "sliding_fraction"), 1.0, "{filippov}");
            assert!(metric(&f, "sup_abs_s") <= 1e-8, "{filippov}");
            assert!(metric(&rk4, "sup_abs_s") > 1e-4, "{brute} chatters at O(h)");
            let fine = run(&load(
                filippov,
                &[
                    ("integrator.rtol", Value::Float(1e-10)),
                    ("integrator.atol", Value::Float(1e-13)),
                ],
            ));
            let d = distance(&final_state(&f, &FJR), &final_state(&fine, &FJR));
            assert!(d <= 1e-5, "{filippov}: state at 10 s {d} from rtol 1e-10");
        }
        let cao_xu = run(&load("sim1_cao_xu_filippov.toml", &[]));
        let work = metric(&cao_xu, "rhs_evals") + metric(&cao_xu, "extra_evaluations");
        assert!(work <= 3e5, "Cao–Xu 10 s: {work} closed-loop evaluations");
    }

    /// The two-link arm (DB is 2×2): sliding on both surfaces from t = 0 with the
    /// componentwise sign law and with the unit-vector law (codimension 2), against RK4 at
    /// h = 1e-5.
    #[test]
    fn two_link_arm_slides_on_both_surfaces() {
        let horizon = ("simulation.end", Value::Float(2.0));
        let names = ["q_1", "q_2", "q_dot_1", "q_dot_2"];
        for law in ["sign", "unit_vector"] {
            let mut switching = toml::Table::new();
            switching.insert("type".into(), Value::String(law.into()));
            let mut dopri5 = toml::Table::new();
            dopri5.insert("type".into(), Value::String("dopri5".into()));
            dopri5.insert("rtol".into(), Value::Float(1e-8));
            dopri5.insert("atol".into(), Value::Float(1e-11));
            let law_value = ("controller.switching", Value::Table(switching.clone()));
            let f = run(&load(
                "arm2_setpoint.toml",
                &[
                    horizon.clone(),
                    law_value.clone(),
                    ("integrator", Value::Table(dopri5)),
                    (
                        "simulation.discontinuities",
                        Value::String("filippov".into()),
                    ),
                ],
            ));
            let rk4 = run(&load(
                "arm2_setpoint.toml",
                &[
                    horizon.clone(),
                    law_value,
                    ("integrator.step", Value::Float(1e-5)),
                ],
            ));
            assert_eq!(metric(&f, "reaching_time"), 0.0, "{law}");
            assert_eq!(metric(&f, "sliding_exits"), 0.0, "{law}");
            assert!(metric(&f, "sup_abs_s") <= 1e-8, "{law}");
            let names: Vec<&str> = names
                .iter()
                .copied()
                .filter(|n| f.column(n).is_some())
                .collect();
            assert_eq!(names.len(), 4, "columns {:?}", f.columns);
            let d = distance(&final_state(&f, &names), &final_state(&rk4, &names));
            assert!(d <= 1e-4, "{law}: final state {d} from RK4 h = 1e-5");
        }
    }
}

/// Jumps denser than the floating-point grid (a square wave of 10³⁰⁰ rad/s) cannot be
/// stepped to one by one: the run ends with the Zeno error naming the time events, and
/// nothing hangs.
#[test]
fn time_events_denser_than_the_time_grid_end_the_run() {
    let law = SwitchingLaw::new(1.0, SwitchingFunction::Sign).unwrap();
    let w = ismh::Square {
        amplitude: 0.5,
        frequency: 1e300,
        phase: 0.0,
    };
    let mut sim = Simulator::new(
        Relay {
            b: SMatrix::<f64, 1, 1>::identity(),
        },
        SwitchOnState { law },
        Dopri5::new(1e-6, 1e-9).unwrap(),
        [w],
        [Zero {}],
    )
    .initial_state(SVector::from([1.0]))
    .horizon(0.0, 1.0);
    sim.options.discontinuities = Discontinuities::Filippov;
    let e = sim.run().unwrap_err();
    let Error::Zeno { function, .. } = &e else {
        panic!("{e}")
    };
    assert!(function.contains("time events"), "{e}");
}

//! Super-twisting as the switching law of the paper's ISM + H∞ controller
//! (docs/method.md §19) on the flexible-joint robot, against the first-order sign law at
//! the same step, with a smooth matched disturbance w_m = sin t (|w_m| ≤ 1, |ẇ_m| ≤ 1).
//!
//! Theory: on the manifold ṡ = DB(u1 + w_m) + DB⊥ w_u. The sign law holds s in a band of
//! width O(h·|DB|Γ) with |ṡ| ≈ |DB|·|Γ ± w_m| switching at every step; super-twisting
//! drives s and ṡ to zero in finite time (up to O(h²) and O(h)) with u1 → −w_m − (DB)⁻¹DB⊥w_u,
//! a continuous input.

use ismh::sliding::super_twisting::{moreno_osorio, SuperTwisting};
use ismh::{AffineSystem, Simulator, Sine};
use ismh_controllers::IsmhFjrParams;
use ismh_integrators::Rk4;
use ismh_plants::{flexible_joint::paper_actuator, FlexibleJointRobot};
use ismh_suite::paper::study::PaperSimulation;
use nalgebra::{SVector, Vector1};

const STEP: f64 = 1e-5;
const SETTLED: f64 = 1.0;

/// sup |s| and sup |ṡ| over t ≥ 1 s, ṡ = DB(u1 + w_m) + DB⊥w_u at each output sample, and
/// the largest jump of u1 between consecutive samples.
fn settled_figures<C>(controller: C, db: f64, dbp: f64) -> (f64, f64, f64)
where
    C: ismh::Controller<f64, 4, 1, 1>,
{
    let run = Simulator::new(
        FlexibleJointRobot::paper(),
        controller,
        Rk4::new(STEP).unwrap(),
        [Sine::new(1.0, 1.0)],
        [Sine::new(1.0, 1.0)],
    )
    .horizon(0.0, 3.0)
    // Every third step (an odd number: the sign law's period-2 switching shows).
    .output_interval(3.0 * STEP)
    .actuator(paper_actuator(), "voltage")
    .run()
    .unwrap();
    let settled: Vec<_> = run.trajectory.iter().filter(|s| s.t >= SETTLED).collect();
    let sup_s = settled
        .iter()
        .map(|s| s.sliding[0].abs())
        .fold(0.0, f64::max);
    let sup_s_dot = settled
        .iter()
        .map(|s| (db * (s.switching[0] + s.matched[0]) + dbp * s.unmatched[0]).abs())
        .fold(0.0, f64::max);
    let jump = settled
        .windows(2)
        .map(|w| (w[1].switching[0] - w[0].switching[0]).abs())
        .fold(0.0, f64::max);
    (sup_s, sup_s_dot, jump)
}

#[test]
fn super_twisting_holds_s_and_its_rate_ten_times_closer_to_zero_than_the_sign_law() {
    let sim = PaperSimulation::One;
    let mut params: IsmhFjrParams<f64> = sim.ismh();
    let paper = params.build(sim.reference()).unwrap();
    // DB and DB⊥ of the surface on the error system (constant for the FJR).
    let system = &paper.backstepping().error_system;
    let (x, d) = (SVector::<f64, 4>::zeros(), paper.surface().d);
    let db = (d * system.input_matrix(&x, 0.0))[(0, 0)];
    let dbp = (d * system.unmatched_matrix(&x, 0.0))[(0, 0)];
    // The sign law with a gain above the ISM condition Γ > W_m + |(DB)⁻¹DB⊥| W_u (§2),
    // so that it slides.
    params.switching_gain = 1.2 * (1.0 + (dbp / db).abs());
    let sign = params.build(sim.reference()).unwrap();
    // The perturbation seen by s is DB·w_m + DB⊥·w_u: its derivative is at most L.
    let bound = db.abs() + dbp.abs();
    let (k1, k2) = (2.0 * bound.sqrt(), 1.5 * bound);
    assert!(
        moreno_osorio(k1, k2, bound).holds(),
        "the gains meet (19.3)"
    );
    let twisting = params
        .build(sim.reference())
        .unwrap()
        .with_switching(SuperTwisting::new(Vector1::new(k1), Vector1::new(k2)).unwrap());

    let (s_sign, s_dot_sign, jump_sign) = settled_figures(sign, db, dbp);
    let (s_st, s_dot_st, jump_st) = settled_figures(twisting, db, dbp);
    assert!(
        10.0 * s_st <= s_sign,
        "sup|s|: super-twisting {s_st:e}, sign {s_sign:e}"
    );
    assert!(
        10.0 * s_dot_st <= s_dot_sign,
        "sup|ṡ|: super-twisting {s_dot_st:e}, sign {s_dot_sign:e}"
    );
    // A continuous control: u1 moves by little between samples three steps apart, while
    // the sign law's jumps by 2Γ.
    let gamma = params.switching_gain;
    assert!(jump_sign > gamma, "sign law jumps {jump_sign}");
    assert!(jump_st < 0.05 * gamma, "super-twisting u1 jumps {jump_st}");
}

fn scenario(
    file: &str,
    overrides: &[(&str, toml::Value)],
) -> ismh_suite::scenario::scenario::Scenario {
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("scenarios")
        .join(file);
    let text = std::fs::read_to_string(&path).unwrap();
    ismh_suite::scenario::scenario::Scenario::parse_toml_with(&text, &path, overrides).unwrap()
}

/// The law from a scenario file: `switching = { type = "super_twisting", k1, k2 }`; its
/// Lyapunov condition (19.3) in `check`, and the statement that a square wave is outside
/// the theory.
#[test]
fn super_twisting_from_a_scenario_file_with_its_condition() {
    let short = [("simulation.end", toml::Value::Float(2.0))];
    let st = scenario("sim1_ismh_super_twisting.toml", &short);
    let report = st.check().unwrap();
    let lyapunov = &report.conditions[0];
    assert_eq!(lyapunov.id, "super_twisting_lyapunov");
    assert!(lyapunov.holds(), "{lyapunov}");
    let first_order = scenario("sim1_ismh_smooth_matched.toml", &short);
    let (a, b) = (st.run(None).unwrap(), first_order.run(None).unwrap());
    assert!(a.failure.is_none() && b.failure.is_none());
    // sup |s| over the run: super-twisting starts on the surface (ISM) and stays.
    assert!(
        10.0 * a.metrics.sup_abs_sliding <= b.metrics.sup_abs_sliding,
        "super-twisting {} vs sign {}",
        a.metrics.sup_abs_sliding,
        b.metrics.sup_abs_sliding
    );
    let square = scenario(
        "sim1_ismh_super_twisting.toml",
        &[(
            "disturbances.matched",
            toml::Value::Array(vec![toml::Value::Table(
                toml::toml! { type = "square" amplitude = 1.0 frequency = 1.0 },
            )]),
        )],
    );
    let report = square.check().unwrap();
    assert!(!report.conditions[0].holds());
    assert!(report.conditions[0].statement.contains("does not cover"));
    for (key, bad) in [
        ("controller.switching.k1", -1.0),
        ("controller.switching.k2", f64::NAN),
    ] {
        let s = scenario(
            "sim1_ismh_super_twisting.toml",
            &[(key, toml::Value::Float(bad))],
        );
        let err = s.check().unwrap_err().to_string();
        assert!(err.contains(key), "{key}: {err}");
    }
}

/// `rate_bound = L` alone gives Levant's gains k₁ = 1.5√L, k₂ = 1.1L (docs/method.md §19)
/// on the cart–pole and on the two-link arm; `check` holds the scenario's disturbances to
/// L, with the L of the plant's own numbers: on the arm DB = 1/J_rotor = 20 per motor
/// (D B⊥ = 0) and ‖ẇ_m‖∞ = 1.5 (sines of amplitude 1 at 1 and 1.5 rad/s), so L = 30.
#[test]
fn rate_bound_gives_levant_gains_and_check_holds_the_disturbances_to_it() {
    let cart_pole = scenario("cart_pole_super_twisting.toml", &[]);
    let params = ismh_suite::scenario::registry::downcast_controller::<
        ismh_controllers::IsmhCartPoleParams,
    >(cart_pole.controller.as_ref())
    .unwrap();
    let ismh::SwitchingFunction::SuperTwisting { k1, k2, rate_bound } = params.switching else {
        panic!("{:?}", params.switching);
    };
    assert_eq!(rate_bound, Some(1.3));
    assert!((k1 - 1.5 * 1.3f64.sqrt()).abs() < 1e-15 && (k2 - 1.1 * 1.3).abs() < 1e-15);
    let report = cart_pole.check().unwrap();
    assert!(
        report.conditions.iter().all(|c| c.holds()),
        "{:?}",
        report.conditions
    );

    let arm = "arm2_setpoint_super_twisting.toml";
    let report = scenario(arm, &[]).check().unwrap();
    let stated = report
        .conditions
        .iter()
        .find(|c| c.id == "super_twisting_rate_bound")
        .unwrap();
    assert!((stated.required - 30.0).abs() < 1e-9, "{stated}");
    assert!(
        report.conditions.iter().all(|c| c.holds()),
        "{:?}",
        report.conditions
    );
    // A bound below the disturbances' L: both conditions fail, each with its fix.
    let low = scenario(
        arm,
        &[("controller.switching.rate_bound", toml::Value::Float(20.0))],
    );
    let report = low.check().unwrap();
    assert!(report.conditions.iter().all(|c| !c.holds()));
    let text: Vec<String> = report.conditions.iter().map(|c| c.to_string()).collect();
    assert!(text[0].contains("raise k₂ above"), "{}", text[0]);
    assert!(
        text[1].contains("raise rate_bound to at least 30"),
        "{}",
        text[1]
    );
}

/// Super-twisting on the cart–pole and the arm with Levant's gains: s stays on the surface
/// (sup |s| after 1 s at least 10× below the sign law's at the same step) with a continuous
/// command, the tracking the same.
#[test]
fn super_twisting_on_the_cart_pole_and_the_arm_holds_s_at_zero() {
    fn short(extra: &[(&'static str, toml::Value)]) -> Vec<(&'static str, toml::Value)> {
        let mut v = vec![("simulation.end", toml::Value::Float(3.0))];
        v.extend_from_slice(extra);
        v
    }
    let smooth = |amplitudes: &[(f64, f64)]| {
        toml::Value::Array(
            amplitudes
                .iter()
                .map(|&(a, w)| {
                    toml::Value::Table(toml::toml! { type = "sine" amplitude = a frequency = w })
                })
                .collect(),
        )
    };
    for (file, first_order, matched) in [
        (
            "cart_pole_super_twisting.toml",
            "cart_pole_ismh.toml",
            smooth(&[(1.0, 1.0)]),
        ),
        (
            "arm2_setpoint_super_twisting.toml",
            "arm2_setpoint.toml",
            smooth(&[(1.0, 1.0), (1.0, 1.5)]),
        ),
    ] {
        let st = scenario(file, &short(&[])).run(None).unwrap();
        let sign = scenario(first_order, &short(&[("disturbances.matched", matched)]))
            .run(None)
            .unwrap();
        assert!(st.failure.is_none() && sign.failure.is_none(), "{file}");
        let (a, b) = (&st.metrics, &sign.metrics);
        assert!(
            10.0 * a.sup_abs_sliding <= b.sup_abs_sliding,
            "{file}: sup|s| {} vs {}",
            a.sup_abs_sliding,
            b.sup_abs_sliding
        );
        let chatter = |m: &ismh::Metrics| m.command_chatter_rms_settled.unwrap();
        assert!(
            10.0 * chatter(a) <= chatter(b),
            "{file}: chattering {} vs {}",
            chatter(a),
            chatter(b)
        );
        for (x, y) in a.errors.iter().zip(&b.errors) {
            assert!(
                (x.rms - y.rms).abs() <= 0.05 * y.rms + 1e-6,
                "{file}: rms {} vs {}",
                x.rms,
                y.rms
            );
        }
    }
}

/// Hostile super-twisting tables are refused with the key path and the fix.
#[test]
fn hostile_super_twisting_tables_are_refused_at_their_key() {
    let file = "cart_pole_super_twisting.toml";
    for bad in [0.0, -1.0, f64::NAN, f64::INFINITY] {
        let s = scenario(
            file,
            &[("controller.switching.rate_bound", toml::Value::Float(bad))],
        );
        let err = s.check().unwrap_err().to_string();
        assert!(
            err.contains("controller.switching.rate_bound"),
            "{bad}: {err}"
        );
        assert!(err.contains("finite and > 0"), "{bad}: {err}");
    }
    let text = |table: &str| {
        let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("scenarios")
            .join(file);
        let original = std::fs::read_to_string(&path).unwrap();
        let changed = original.replace(
            "switching = { type = \"super_twisting\", rate_bound = 1.3 }",
            &format!("switching = {table}"),
        );
        assert_ne!(original, changed);
        match ismh_suite::scenario::scenario::Scenario::parse_toml_with(&changed, &path, &[]) {
            Ok(s) => s.check().map(drop).map_err(|e| e.to_string()),
            Err(e) => Err(e.to_string()),
        }
    };
    let none = text("{ type = \"super_twisting\" }").unwrap_err();
    assert!(
        none.contains("controller.switching") && none.contains("rate_bound = L"),
        "{none}"
    );
    let half = text("{ type = \"super_twisting\", k1 = 2.0 }").unwrap_err();
    assert!(half.contains("has `k1` but not `k2`"), "{half}");
    let negative = text("{ type = \"super_twisting\", k1 = 2.0, k2 = -4.0 }").unwrap_err();
    assert!(negative.contains("controller.switching.k2"), "{negative}");
}

/// `certify` carries the super-twisting conditions: they hold for the arm's file, and a
/// square-wave motor disturbance is reported as outside the theory, with the fix, in the
/// certificate's findings.
#[test]
fn certify_states_the_super_twisting_conditions() {
    use ismh_suite::paper::certify::{certify, CertifyOptions};
    let options = CertifyOptions {
        simulate: false,
        ..CertifyOptions::default()
    };
    let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("scenarios");
    let file = dir.join("arm2_setpoint_super_twisting.toml");
    let loaded = ismh_suite::scenario::scenario::load_all(std::slice::from_ref(&file)).unwrap();
    let cert = certify(&loaded[0], &options).unwrap();
    assert!(cert
        .conditions
        .iter()
        .any(|c| c.id == "super_twisting_lyapunov"));
    assert!(
        cert.conditions.iter().all(|c| c.holds),
        "{:?}",
        cert.conditions
    );

    let text = std::fs::read_to_string(&file).unwrap().replacen(
        "{ type = \"sine\", amplitude = 1.0, frequency = 1.0 },",
        "{ type = \"square\", amplitude = 1.0, frequency = 1.0 },",
        1,
    );
    let square = std::env::temp_dir().join(format!("st_square_{}.toml", std::process::id()));
    std::fs::write(&square, text).unwrap();
    let loaded = ismh_suite::scenario::scenario::load_all(std::slice::from_ref(&square)).unwrap();
    std::fs::remove_file(&square).unwrap();
    let cert = certify(&loaded[0], &options).unwrap();
    assert!(!cert.conditions[0].holds);
    let finding = &cert.findings[0];
    assert!(
        finding.starts_with("The switching law violates"),
        "{finding}"
    );
    assert!(finding.contains("does not cover") && finding.contains("smooth disturbances"));
}

/// ẍ = u + w(t) as ẋ1 = x2, ẋ2 = u + w_m: a double integrator with a matched disturbance.
struct DoubleIntegrator;

impl ismh::AffineSystem<f64, 2, 1, 1> for DoubleIntegrator {
    fn drift(&self, x: &nalgebra::Vector2<f64>, _: f64) -> nalgebra::Vector2<f64> {
        nalgebra::Vector2::new(x[1], 0.0)
    }
    fn input_matrix(&self, _: &nalgebra::Vector2<f64>, _: f64) -> nalgebra::Matrix2x1<f64> {
        nalgebra::Matrix2x1::new(0.0, 1.0)
    }
    fn unmatched_matrix(&self, _: &nalgebra::Vector2<f64>, _: f64) -> nalgebra::Matrix2x1<f64> {
        nalgebra::Matrix2x1::new(1.0, 0.0)
    }
}

/// Super-twisting on a conventional surface σ = c·x1 + x2 (no integral term):
/// u = −c·x2 + u_st makes σ̇ = u_st + w, the loop (19.1); its state v is the controller's.
struct ConventionalSuperTwisting {
    c: f64,
    law: SuperTwisting<f64, 1>,
}

impl ismh::Controller<f64, 2, 1, 1> for ConventionalSuperTwisting {
    type State = Vector1<f64>;
    type Context = ();
    type TimeTerms = ();
    fn name(&self) -> &str {
        "super_twisting_conventional"
    }
    fn time_terms(&self, _: f64) {}
    fn start(
        &self,
        _: f64,
        _: &nalgebra::Vector2<f64>,
        _: &ismh::Exogenous<f64, 1, 1>,
    ) -> ((), Vector1<f64>) {
        ((), Vector1::zeros())
    }
    fn evaluate_with(
        &self,
        _: &(),
        _: f64,
        _: &(),
        x: &nalgebra::Vector2<f64>,
        v: &Vector1<f64>,
        _: &ismh::Exogenous<f64, 1, 1>,
    ) -> (ismh::ControlOutput<f64, 2, 1>, Vector1<f64>) {
        let sigma = Vector1::new(self.c * x[0] + x[1]);
        let u_st = self.law.output(&sigma, v);
        let nominal = Vector1::new(-self.c * x[1]);
        (
            ismh::ControlOutput {
                input: nominal + u_st,
                nominal,
                switching: u_st,
                sliding: sigma,
                error: *x,
                reference: 0.0,
            },
            self.law.rate(&sigma),
        )
    }
}

/// On the conventional surface the super-twisting loop reaches σ = 0 within the
/// Moreno–Osorio bound (19.4) and stays there to O(h²); on it x1 obeys ẋ1 = −c·x1, so it
/// decays as e^{−c(t − t_r)} from the reaching time t_r, while v → −w rejects the matched
/// disturbance with a continuous input.
#[test]
fn super_twisting_on_a_conventional_surface_reaches_it_within_the_bound() {
    let (c, k1, k2, bound) = (2.0, 3.0, 4.0, 1.0);
    // w = 0.8 sin(1.25 t): |ẇ| ≤ 1 = L.
    let w = Sine::new(0.8, 1.25);
    let law = SuperTwisting::new(Vector1::new(k1), Vector1::new(k2)).unwrap();
    assert!(moreno_osorio(k1, k2, bound).holds());
    let x0 = nalgebra::Vector2::new(1.0, 0.5);
    let sigma0 = c * x0[0] + x0[1];
    // z = v + w at t = 0: v(0) = 0, w(0) = 0.
    let reach =
        ismh::sliding::super_twisting::reaching_time_bound(k1, k2, bound, sigma0, 0.0).unwrap();
    let step = 1e-4;
    let run = Simulator::new(
        DoubleIntegrator,
        ConventionalSuperTwisting { c, law },
        Rk4::new(step).unwrap(),
        [w],
        [ismh::Zero {}],
    )
    .initial_state(x0)
    .horizon(0.0, reach + 4.0)
    .output_interval(1e-3)
    .run()
    .unwrap();
    assert!(run.failure.is_none());
    let on_surface = |s: &&ismh::Sample<f64, 2, 1, 1>| s.sliding[0].abs() < 1e-6;
    let reached = run.trajectory.iter().find(on_surface).unwrap();
    assert!(
        reached.t <= reach,
        "reached at {} > bound {reach}",
        reached.t
    );
    let after: Vec<_> = run.trajectory.iter().filter(|s| s.t >= reached.t).collect();
    assert!(after.iter().all(on_surface), "left the surface");
    // x1 on the surface: x1(t) = x1(t_r) e^{−c (t − t_r)}.
    let last = after.last().unwrap();
    let predicted = reached.state[0] * (-c * (last.t - reached.t)).exp();
    assert!(
        (last.state[0] - predicted).abs() <= 1e-5 * reached.state[0].abs().max(1e-3),
        "x1 = {} against {predicted}",
        last.state[0]
    );
    // v rejects the disturbance: u_st = −w on the surface, and it is continuous.
    for s in after.iter().skip(100) {
        let wt = 0.8 * (1.25 * s.t).sin();
        assert!(
            (s.switching[0] + wt).abs() < 1e-3,
            "u_st {} at w {wt}",
            s.switching[0]
        );
    }
}

/// An adaptive integrator with super-twisting is refused before the run: v̇ = −k₂ sgn s
/// jumps at crossings that accumulate in finite time, where its steps would collapse.
#[test]
fn super_twisting_with_an_adaptive_integrator_is_refused_with_the_fix() {
    let dopri5 = toml::Value::Table(toml::toml! { type = "dopri5" rtol = 1e-6 atol = 1e-9 });
    let s = scenario("sim1_ismh_super_twisting.toml", &[("integrator", dopri5)]);
    let err = s.check().unwrap_err().to_string();
    assert!(
        err.contains("state rate jumps") && err.contains("rk4"),
        "{err}"
    );
    // The first-order law with the same integrator is accepted (Filippov sliding, §17).
    let dopri5 = toml::Value::Table(toml::toml! { type = "dopri5" rtol = 1e-6 atol = 1e-9 });
    assert!(
        scenario("sim1_ismh_smooth_matched.toml", &[("integrator", dopri5)])
            .check()
            .is_ok()
    );
}

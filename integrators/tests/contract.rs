//! The integrators' contract, against Hairer's `dopri5.f` where it defines the
//! behaviour: non-finite times refused, `uround` from the scalar type, a non-finite
//! right-hand side reported as such, `max_steps` per integration towards one end (`NMAX`
//! per call), validation that configuration cannot bypass, stiffness detection (`NSTIFF`,
//! h·λ > 3.25 on 15 steps, `IDID = -4`), backward integration (`XEND < X`) and pure
//! relative tolerances (`ATOL = 0`).

use ismh::{integrate, Error, Integrator, StepStats};
use ismh_integrators::{Dopri5, Dp5Fixed, Euler, Rk4, Stiffness, Tolerance};
use nalgebra::{Vector1, Vector2};

type V1 = Vector1<f64>;
type V2 = Vector2<f64>;

fn oscillator(_t: f64, y: &V2) -> V2 {
    V2::new(y[1], -y[0])
}

/// `integrate` of ẏ = −y over the given times, with its counts.
fn decay<I: Integrator<f64>>(integrator: &I, t0: f64, t1: f64) -> (Result<V1, Error>, StepStats) {
    let mut stats = StepStats::default();
    let y = integrate(
        integrator,
        |_t, y: &V1| -y,
        t0,
        V1::new(1.0),
        t1,
        &mut stats,
    );
    (y, stats)
}

#[test]
fn non_finite_times_are_refused_by_name() {
    fn check<I: Integrator<f64>>(integrator: &I) {
        for (t0, t1, name) in [
            (f64::NAN, 1.0, "t0"),
            (0.0, f64::NAN, "t1"),
            (0.0, f64::INFINITY, "t1"),
            (f64::NEG_INFINITY, 0.0, "t0"),
        ] {
            let (result, stats) = decay(integrator, t0, t1);
            match result {
                Err(Error::InvalidParameter { name: n, .. }) => assert_eq!(n, name),
                other => panic!("{} ({t0}, {t1}): {other:?}", integrator.name()),
            }
            assert_eq!(stats, StepStats::default());
        }
    }
    check(&Euler::new(0.1).unwrap());
    check(&Rk4::new(0.1).unwrap());
    check(&Dp5Fixed::new(0.1).unwrap());
    check(&Dopri5::default());
    // An empty interval is the initial value, with no work.
    let (y, stats) = decay(&Dopri5::default(), 2.0, 2.0);
    assert_eq!((y.unwrap()[0], stats.rhs_evals), (1.0, 0));
}

#[test]
fn uround_is_the_scalars_epsilon_so_f32_far_from_zero_underflows() {
    // Around t = 10⁶ f32 resolves times to 0.0625: steps of the size rtol = 1e-5 asks for
    // (≈ 0.1) cannot be represented. dopri5.f's test 0.1·|h| ≤ |t|·UROUND with f32's
    // epsilon says so; with f64's the run "succeeds" with a result hundreds of tolerances
    // off.
    let t0 = 1.0e6_f32;
    let rhs = |_t: f32, y: &Vector2<f32>| Vector2::new(y[1], -y[0]);
    let dopri5 = Dopri5::new(1e-5, 1e-5).unwrap();
    let mut stats = StepStats::default();
    let result = integrate(
        &dopri5,
        rhs,
        t0,
        Vector2::new(1.0, 0.0),
        t0 + 2.0,
        &mut stats,
    );
    match result {
        Err(Error::StepSizeUnderflow { t, step }) => {
            assert!((t - 1e6).abs() < 1.0, "{t}");
            assert!(0.1 * step <= t * f64::from(f32::EPSILON), "{step}");
        }
        other => panic!("{other:?}"),
    }
    let forced = dopri5.clone().with_uround(2.3e-16).unwrap();
    let y = integrate(
        &forced,
        rhs,
        t0,
        Vector2::new(1.0, 0.0),
        t0 + 2.0,
        &mut stats,
    )
    .unwrap();
    let error = (y[0] - 2.0_f32.cos())
        .abs()
        .max((y[1] + 2.0_f32.sin()).abs());
    eprintln!("f32 at t0 = 1e6 with uround = 2.3e-16: error {error:.2}");
    assert!(error > 100.0 * 1e-5, "{error}");
    // The same in f64 is accurate.
    let mut stats = StepStats::default();
    let y = integrate(
        &dopri5,
        oscillator,
        1e6,
        V2::new(1.0, 0.0),
        1e6 + 2.0,
        &mut stats,
    )
    .unwrap();
    assert!((y[0] - 2.0_f64.cos()).abs() < 1e-4);
}

#[test]
fn a_non_finite_right_hand_side_is_reported_at_its_time() {
    for t_bad in [0.5, 3.0] {
        let mut stats = StepStats::default();
        let err = integrate(
            &Dopri5::default(),
            |t, y: &V1| if t > t_bad { V1::new(f64::NAN) } else { -y },
            0.0,
            V1::new(1.0),
            10.0,
            &mut stats,
        )
        .unwrap_err();
        match &err {
            Error::NonFinite { what, t, .. } => {
                assert_eq!(what, "right-hand side");
                assert!(*t > t_bad && *t < t_bad + 1e-9, "{t}");
            }
            other => panic!("{other:?}"),
        }
        let text = err.to_string();
        assert!(!text.contains("stiff or discontinuous"), "{text}");
    }
}

#[test]
fn max_steps_counts_per_integration_towards_one_end() {
    // Hairer's NMAX bounds the steps of one call: 200 output times with a budget of 100
    // steps each are fine, although the run takes far more than 100 in all.
    let dopri5 = Dopri5::new(1e-8, 1e-8)
        .unwrap()
        .with_max_steps(100)
        .unwrap();
    let mut ws = Integrator::<f64>::workspace::<V2>(&dopri5).unwrap();
    let (mut t, mut y) = (0.0, V2::new(1.0, 0.0));
    let mut stats = StepStats::default();
    let mut f = oscillator;
    for k in 1..=200 {
        let t_end = 0.25 * f64::from(k);
        while t < t_end {
            dopri5
                .step(&mut ws, &mut f, &mut t, &mut y, t_end, &mut stats)
                .unwrap();
            assert!(ws.call_attempts() <= 100);
        }
    }
    assert!(ws.attempts() > 100, "{}", ws.attempts());
    assert!((y[0] - 50.0_f64.cos()).abs() < 1e-6);
    // One end that needs more than 100 steps stops after exactly 100 attempts.
    let mut stats = StepStats::default();
    let err = integrate(
        &dopri5,
        oscillator,
        0.0,
        V2::new(1.0, 0.0),
        200.0,
        &mut stats,
    )
    .unwrap_err();
    assert!(matches!(err, Error::StepLimit { limit: 100, .. }), "{err}");
    assert_eq!(stats.steps_accepted + stats.steps_rejected, 100);
}

/// ẏ = −λ(y − cos t), λ = 10⁴: a smooth solution (≈ cos t) that an explicit method can
/// only follow at h·λ ≈ 3.3, the edge of its stability region.
fn stiff(t: f64, y: &V1) -> V1 {
    V1::new(-1e4 * (y[0] - t.cos()))
}

/// Steps to `t_end` with one workspace: the result, the counts and what the stiffness
/// test recorded.
fn run_stiff(d: &Dopri5, t_end: f64) -> (Result<(), Error>, StepStats, Option<(f64, f64)>) {
    let mut ws = Integrator::<f64>::workspace::<V1>(d).unwrap();
    let (mut t, mut y) = (0.0, V1::new(1.0));
    let mut stats = StepStats::default();
    let mut f = stiff;
    let mut result = Ok(());
    while t < t_end && result.is_ok() {
        result = d.step(&mut ws, &mut f, &mut t, &mut y, t_end, &mut stats);
    }
    (result, stats, ws.stiffness())
}

#[test]
fn stiffness_is_detected_as_in_dopri5() {
    let base = Dopri5::new(1e-6, 1e-6)
        .unwrap()
        .with_max_steps(1_000_000)
        .unwrap();
    // IPRINT ≤ 0: the run stops (IDID = -4) once 15 tests in a row found h·λ > 3.25; the
    // test runs at accepted step NSTIFF and then at every step.
    for interval in [1000, 100] {
        let stop = base
            .clone()
            .with_stiffness(Stiffness::Stop, interval)
            .unwrap();
        let (result, stats, _) = run_stiff(&stop, 5.0);
        match result {
            Err(Error::Stiff { t, h_lambda }) => {
                eprintln!(
                    "stiff (NSTIFF = {interval}): stopped at t = {t:.4} after {} accepted \
                     steps, h·λ = {h_lambda:.3}",
                    stats.steps_accepted
                );
                assert!((3.25..4.0).contains(&h_lambda), "{h_lambda}");
                assert_eq!(stats.steps_accepted, interval + 14);
            }
            other => panic!("{other:?}"),
        }
    }
    // IPRINT > 0: a warning with the time, and the same steps as without the test.
    let (warned, warn_stats, fired) = run_stiff(
        &base.clone().with_stiffness(Stiffness::Warn, 1000).unwrap(),
        5.0,
    );
    let (plain, off_stats, none) = run_stiff(
        &base.clone().with_stiffness(Stiffness::Off, 1000).unwrap(),
        5.0,
    );
    assert!(warned.is_ok() && plain.is_ok());
    assert_eq!(warn_stats, off_stats);
    let (t, h_lambda) = fired.expect("the warning is recorded");
    assert!(t > 0.0 && t < 5.0 && h_lambda > 3.25);
    assert_eq!(none, None);
    // A non-stiff problem never fires.
    let d = base.with_stiffness(Stiffness::Stop, 10).unwrap();
    let mut stats = StepStats::default();
    integrate(&d, oscillator, 0.0, V2::new(1.0, 0.0), 100.0, &mut stats).unwrap();
}

#[test]
fn backward_integration_as_in_dopri5_with_negative_steps() {
    // ẏ = −y + sin t from its exact value at t = 5 back to t = 0, where y = 1.
    let exact = |t: f64| 0.5 * (t.sin() - t.cos()) + 1.5 * (-t).exp();
    let rhs = |t: f64, y: &V1| V1::new(-y[0] + t.sin());
    let mut stats = StepStats::default();
    let dopri5 = Dopri5::new(1e-10, 1e-10).unwrap();
    let y = integrate(&dopri5, rhs, 5.0, V1::new(exact(5.0)), 0.0, &mut stats).unwrap();
    assert!((y[0] - 1.0).abs() < 1e-8, "{}", y[0]);
    // Hairer's count, 6n + 2, holds backwards too.
    assert_eq!(
        stats.rhs_evals,
        6 * (stats.steps_accepted + stats.steps_rejected) + 2
    );
    // RK4 steps of −h on ẏ = −y multiply by the stability function R(h): exactly ten
    // steps from 1 back to 0.
    let r = |z: f64| 1.0 + z + z * z / 2.0 + z.powi(3) / 6.0 + z.powi(4) / 24.0;
    let (y, stats) = decay(&Rk4::new(0.1).unwrap(), 1.0, 0.0);
    let expected = r(0.1).powi(10);
    assert!((y.unwrap()[0] - expected).abs() < 4e-15 * expected);
    assert_eq!(stats.steps_accepted, 10);
    // There and back again.
    let mut stats = StepStats::default();
    let y1 = integrate(&dopri5, oscillator, 0.0, V2::new(1.0, 0.0), 7.0, &mut stats).unwrap();
    let y0 = integrate(&dopri5, oscillator, 7.0, y1, 0.0, &mut stats).unwrap();
    assert!((y0 - V2::new(1.0, 0.0)).amax() < 1e-8);
}

#[test]
fn a_pure_relative_tolerance_works_while_no_component_vanishes() {
    // y = e^{−t} decays over 30 orders of magnitude: atol = 0 keeps the relative error.
    let d = Dopri5::new(1e-8, 0.0).unwrap();
    let (y, _) = decay(&d, 0.0, 70.0);
    let rel = (y.unwrap()[0] / (-70.0_f64).exp() - 1.0).abs();
    assert!(rel < 1e-6, "{rel:e}");
    // With a (small) absolute tolerance the relative error is lost at the end.
    let (y, _) = decay(&Dopri5::new(1e-8, 1e-20).unwrap(), 0.0, 70.0);
    let rel_abs = (y.unwrap()[0] / (-70.0_f64).exp() - 1.0).abs();
    eprintln!("relative error at e^-70: atol = 0: {rel:.1e}; atol = 1e-20: {rel_abs:.1e}");
    // A component that stays 0 cannot be measured relatively: the error names the
    // parameter, the component and the time.
    let mut stats = StepStats::default();
    let err = integrate(
        &d,
        |_t, y: &V2| V2::new(-y[0], 0.0),
        0.0,
        V2::new(1.0, 0.0),
        1.0,
        &mut stats,
    )
    .unwrap_err();
    match &err {
        Error::InvalidParameter { name, expected, .. } => {
            assert_eq!(name, "integrator.atol");
            assert!(
                expected.contains("component 1") && expected.contains("t = 0"),
                "{err}"
            );
        }
        other => panic!("{other:?}"),
    }
    // Per component: only the vanishing component needs an absolute tolerance.
    let d = Dopri5::new(1e-8, Tolerance::from([0.0, 1e-12])).unwrap();
    integrate(
        &d,
        |_t, y: &V2| V2::new(-y[0], 0.0),
        0.0,
        V2::new(1.0, 0.0),
        1.0,
        &mut stats,
    )
    .unwrap();
}

#[test]
fn configuration_is_validated_wherever_it_comes_from() {
    use serde::de::value::{Error as DeError, MapDeserializer};
    use serde::Deserialize;
    // A configuration read from a file with a bad value: refused before any step.
    let read = Dopri5::deserialize(MapDeserializer::<_, DeError>::new(
        [("fac_max", 0.5)].into_iter(),
    ))
    .unwrap();
    let err = Integrator::<f64>::workspace::<V1>(&read).unwrap_err();
    assert!(
        matches!(err, Error::InvalidParameter { ref name, .. } if name == "integrator.fac_max")
    );
    // Every setter checks its value; a valid integrator stays valid.
    let d = Dopri5::default();
    assert!(d.clone().with_safety(1.5).is_err());
    assert!(d.clone().with_beta(-0.1).is_err());
    assert!(d.clone().with_max_steps(0).is_err());
    assert!(d.clone().with_max_step(-1.0).is_err());
    assert!(d.clone().with_initial_step(f64::NAN).is_err());
    assert!(d.validate().is_ok());
    // Fixed-step methods check their step at every step.
    let bad = Rk4 { step: f64::NAN };
    let mut ws = Integrator::<f64>::workspace::<V1>(&Rk4::new(0.1).unwrap()).unwrap();
    let (mut t, mut y) = (0.0, V1::new(1.0));
    let mut stats = StepStats::default();
    let err = bad
        .step(
            &mut ws,
            &mut |_t, y: &V1| -y,
            &mut t,
            &mut y,
            1.0,
            &mut stats,
        )
        .unwrap_err();
    assert!(matches!(err, Error::InvalidParameter { .. }), "{err}");
}

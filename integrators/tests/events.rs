//! Event location against problems with known event times: a bouncing ball (analytic
//! impact times), a harmonic oscillator's zero crossings (t = kπ/ω), double crossings
//! inside one step, direction filtering, the relay ẋ = −sign(x) + a sin t handled with
//! events (reaching time of a closed-form motion), time events on a square-wave
//! right-hand side, and the right-hand-side counts.

use std::cell::Cell;
use std::f64::consts::PI;

use ismh::{integrate, Error, Integrator, StepStats};
use ismh_integrators::{
    Direction, Dopri5, Dp5Fixed, Euler, EventDriver, EventFunctions, EventSet, NoEvents, Rk4, Stop,
    TimeEvents,
};
use nalgebra::{Vector1, Vector2};

type V2 = Vector2<f64>;

const G: f64 = 9.81;

/// Impact times of a ball dropped from `h0` with restitution `e`: t₁ = √(2h₀/g), then
/// flights of 2 eᵏ v₁/g with v₁ = g t₁.
fn impact_times(h0: f64, e: f64, n: usize) -> Vec<f64> {
    let t1 = (2.0 * h0 / G).sqrt();
    let v1 = G * t1;
    let mut times = vec![t1];
    for k in 1..n {
        let last = times[k - 1];
        times.push(last + 2.0 * e.powi(k as i32) * v1 / G);
    }
    times
}

/// Drops the ball and bounces it `n` times with the driver; returns the impact times and
/// the counts.
fn bounce<I: Integrator<f64>>(integrator: &I, n: usize) -> (Vec<f64>, StepStats) {
    let e = 0.8;
    let mut rhs = |_t: f64, y: &V2| V2::new(y[1], -G);
    let mut floor = EventSet::new([Direction::Falling], |_t: f64, y: &V2| [y[0]]);
    let mut driver = EventDriver::new(integrator, 0.0, V2::new(1.0, 0.0), &floor).unwrap();
    let mut times = Vec::new();
    while times.len() < n {
        match driver.advance(&mut rhs, &mut floor, 100.0).unwrap() {
            Stop::Event(hit) => {
                assert_eq!((hit.index, hit.rising), (0, false));
                assert!(hit.t_before <= hit.t);
                times.push(hit.t);
                driver.reset(V2::new(0.0, -e * hit.y[1]));
            }
            other => panic!("{}: {other:?} before {n} impacts", integrator.name()),
        }
    }
    (times, driver.stats())
}

#[test]
fn bouncing_ball_impacts_at_the_analytic_times() {
    // The flight is a quadratic in t: Dopri5, DP5 and RK4 and their continuous extensions
    // are exact on it, so the impacts are found to rounding (ten bounces).
    let exact = impact_times(1.0, 0.8, 10);
    let dopri5 = Dopri5::new(1e-10, 1e-12).unwrap();
    let rk4 = Rk4::new(0.01).unwrap();
    let dp5 = Dp5Fixed::new(0.01).unwrap();
    for (name, (times, stats)) in [
        ("dopri5", bounce(&dopri5, 10)),
        ("rk4", bounce(&rk4, 10)),
        ("dp5", bounce(&dp5, 10)),
    ] {
        let worst = times
            .iter()
            .zip(&exact)
            .map(|(t, e)| (t - e).abs() / e)
            .fold(0.0, f64::max);
        eprintln!(
            "bouncing ball, {name}: worst relative impact-time error {worst:.2e} over 10 \
             impacts, {} rhs evaluations",
            stats.rhs_evals
        );
        assert!(worst < 1e-13, "{name}: {worst:e}");
    }
    // Euler's line is first order: the impact times converge like h.
    let errors: Vec<f64> = [1e-3, 5e-4]
        .iter()
        .map(|&h| {
            let (times, _) = bounce(&Euler::new(h).unwrap(), 3);
            (times[2] - exact[2]).abs()
        })
        .collect();
    let order = (errors[0] / errors[1]).log2();
    eprintln!("bouncing ball, euler: errors {errors:?}, order {order:.2}");
    assert!((0.8..1.3).contains(&order), "{order}");
}

/// x = sin ωt as [x, ẋ]: zero crossings at kπ/ω, rising for even k.
fn oscillator(omega: f64) -> impl FnMut(f64, &V2) -> V2 {
    move |_t, y| V2::new(y[1], -omega * omega * y[0])
}

/// Every crossing of x = 0 in `direction` up to `t_end`, found by continuing through
/// events (no restart), with the counts.
fn crossings<I: Integrator<f64>>(
    integrator: &I,
    omega: f64,
    direction: Direction,
    t_end: f64,
) -> (Vec<(f64, bool)>, StepStats, V2) {
    let mut rhs = oscillator(omega);
    let mut zero = EventSet::new([direction], |_t: f64, y: &V2| [y[0]]);
    let mut driver = EventDriver::new(integrator, 0.0, V2::new(0.0, omega), &zero).unwrap();
    let mut found = Vec::new();
    loop {
        match driver.advance(&mut rhs, &mut zero, t_end).unwrap() {
            Stop::Event(hit) => found.push((hit.t, hit.rising)),
            Stop::End => break,
            other => panic!("{other:?}"),
        }
    }
    (found, driver.stats(), *driver.y())
}

#[test]
fn oscillator_zero_crossings_at_k_pi_over_omega_without_extra_rhs_evaluations() {
    let omega = 2.0;
    let t_end = 20.0;
    let n_exact = (t_end * omega / PI).floor() as usize;
    for tol in [1e-6, 1e-9, 1e-12] {
        let dopri5 = Dopri5::new(tol, tol).unwrap();
        let (found, stats, y_end) = crossings(&dopri5, omega, Direction::Either, t_end);
        assert_eq!(found.len(), n_exact, "tol {tol:e}");
        let worst = found
            .iter()
            .enumerate()
            .map(|(k, (t, rising))| {
                let kk = k + 1;
                assert_eq!(*rising, kk % 2 == 0, "crossing {kk}");
                (t - kk as f64 * PI / omega).abs()
            })
            .fold(0.0, f64::max);
        // The same run without events: the same steps, the same evaluations, the same end.
        let mut plain = StepStats::default();
        let y_plain = integrate(
            &dopri5,
            oscillator(omega),
            0.0,
            V2::new(0.0, omega),
            t_end,
            &mut plain,
        )
        .unwrap();
        eprintln!(
            "oscillator ω = 2, dopri5 tol {tol:.0e}: {} crossings, worst |t − kπ/ω| = \
             {worst:.2e}; rhs evaluations {} with events, {} without",
            found.len(),
            stats.rhs_evals,
            plain.rhs_evals
        );
        assert_eq!(stats, plain, "events cost no rhs evaluation and no step");
        assert_eq!(y_end, y_plain);
        // The crossing error is the solution's: x's global error over |ẋ| = ω.
        assert!(worst < 50.0 * tol, "tol {tol:e}: {worst:e}");
    }
}

#[test]
fn the_bracket_is_a_few_ulps_wide_and_straddles_the_interpolants_zero() {
    let omega = 3.0;
    let dopri5 = Dopri5::new(1e-8, 1e-8).unwrap();
    let mut rhs = oscillator(omega);
    let mut zero = EventSet::new([Direction::Either], |_t: f64, y: &V2| [y[0]]);
    let mut ws = dopri5.event_workspace::<V2, _>(&zero).unwrap();
    let (mut t, mut y) = (0.0, V2::new(0.0, omega));
    let mut stats = StepStats::default();
    let mut seen = 0;
    while t < 10.0 {
        dopri5
            .step(&mut ws, &mut rhs, &mut t, &mut y, 10.0, &mut stats)
            .unwrap();
        while let Some(hit) = dopri5
            .locate_event(&mut ws, &mut rhs, &mut zero, &mut stats)
            .unwrap()
        {
            let (_, h) = ws.last_step().unwrap();
            let width = hit.t - hit.t_before;
            assert!(width >= 0.0);
            assert!(
                width <= 2.0 * f64::EPSILON * hit.t.abs().max(h),
                "bracket {width:e} at t = {}",
                hit.t
            );
            let before = dopri5.interpolate(&ws, hit.t_before).unwrap()[0];
            let after = dopri5.interpolate(&ws, hit.t).unwrap()[0];
            assert_eq!(after, hit.y[0]);
            if hit.rising {
                assert!(before < 0.0 && after >= 0.0, "{before:e} {after:e}");
            } else {
                assert!(before > 0.0 && after <= 0.0, "{before:e} {after:e}");
            }
            seen += 1;
        }
    }
    assert_eq!(seen, (10.0 * omega / PI).floor() as usize);
}

#[test]
fn direction_filtering_keeps_only_rising_or_falling_crossings() {
    let omega = 2.0;
    let dopri5 = Dopri5::new(1e-10, 1e-10).unwrap();
    for (direction, parity) in [(Direction::Rising, 0), (Direction::Falling, 1)] {
        let (found, _, _) = crossings(&dopri5, omega, direction, 20.0);
        let expected: Vec<f64> = (1..=12)
            .filter(|k| k % 2 == parity)
            .map(|k| k as f64 * PI / omega)
            .collect();
        assert_eq!(found.len(), expected.len(), "{direction:?}");
        for ((t, rising), te) in found.iter().zip(&expected) {
            assert_eq!(*rising, direction == Direction::Rising);
            assert!((t - te).abs() < 1e-8, "{direction:?}: {t} vs {te}");
        }
    }
}

/// ẏ = 1 (y = t) in one step from 0 to 1 (the step control sees no error).
fn one_big_step(events: &mut impl EventFunctions<f64, Vector1<f64>>) -> Vec<(f64, bool)> {
    let dopri5 = Dopri5::new(1e-8, 1e-8)
        .unwrap()
        .with_initial_step(1.0)
        .unwrap();
    let mut rhs = |_t: f64, _y: &Vector1<f64>| Vector1::new(1.0);
    let mut driver = EventDriver::new(&dopri5, 0.0, Vector1::new(0.0), events).unwrap();
    let mut found = Vec::new();
    while let Stop::Event(hit) = driver.advance(&mut rhs, events, 1.0).unwrap() {
        found.push((hit.t, hit.rising));
    }
    assert_eq!(driver.stats().steps_accepted, 1, "one step");
    found
}

#[test]
fn double_crossings_inside_one_step_are_found() {
    // g = (y − c)² − δ²: two crossings at c ∓ δ inside one step of size 1.
    let pair = |c: f64, delta: f64, direction: Direction| {
        EventSet::new([direction], move |_t: f64, y: &Vector1<f64>| {
            [(y[0] - c) * (y[0] - c) - delta * delta]
        })
    };
    // Between different samples (sign changes show), and inside one sample interval
    // (only the dip of |g| at the sample 0.5 shows): both pairs are found, in order.
    for (c, delta) in [(0.5, 0.2), (0.6, 1e-3), (0.43, 1e-4)] {
        let found = one_big_step(&mut pair(c, delta, Direction::Either));
        assert_eq!(found.len(), 2, "c = {c}, δ = {delta}: {found:?}");
        assert!((found[0].0 - (c - delta)).abs() < 1e-14 && !found[0].1);
        assert!((found[1].0 - (c + delta)).abs() < 1e-14 && found[1].1);
        // Direction filtering inside the dip: only the second, or only the first.
        let rising = one_big_step(&mut pair(c, delta, Direction::Rising));
        assert_eq!(rising.len(), 1);
        assert!((rising[0].0 - (c + delta)).abs() < 1e-14);
        let falling = one_big_step(&mut pair(c, delta, Direction::Falling));
        assert_eq!(falling.len(), 1);
        assert!((falling[0].0 - (c - delta)).abs() < 1e-14);
    }
    // No crossing: a dip that stays positive is no event.
    let none = one_big_step(&mut EventSet::new(
        [Direction::Either],
        |_t: f64, y: &Vector1<f64>| [(y[0] - 0.6) * (y[0] - 0.6) + 1e-6],
    ));
    assert!(none.is_empty());
}

#[test]
fn advancing_to_an_earlier_end_after_an_event_stops_there() {
    // One step covers [0, 1]; events at y = 0.3 and 0.7. After the first, ask for t = 0.5:
    // the driver stops at 0.5 (not at the step end), then finds 0.7 later.
    let mut events = EventSet::new([Direction::Either; 2], |_t: f64, y: &Vector1<f64>| {
        [y[0] - 0.3, y[0] - 0.7]
    });
    let dopri5 = Dopri5::new(1e-8, 1e-8)
        .unwrap()
        .with_initial_step(1.0)
        .unwrap();
    let mut rhs = |_t: f64, _y: &Vector1<f64>| Vector1::new(1.0);
    let mut driver = EventDriver::new(&dopri5, 0.0, Vector1::new(0.0), &events).unwrap();
    let Stop::Event(first) = driver.advance(&mut rhs, &mut events, 1.0).unwrap() else {
        panic!()
    };
    assert_eq!(first.index, 0);
    assert_eq!(
        driver.advance(&mut rhs, &mut events, 0.5).unwrap(),
        Stop::End
    );
    assert_eq!(driver.t(), 0.5);
    assert!((driver.y()[0] - 0.5).abs() < 1e-15);
    let Stop::Event(second) = driver.advance(&mut rhs, &mut events, 1.0).unwrap() else {
        panic!()
    };
    assert_eq!(second.index, 1);
    assert!((second.t - 0.7).abs() < 1e-15);
}

#[test]
fn several_functions_per_step_take_the_earliest() {
    // Thresholds y = 0.7, 0.3, 0.5 in one step: reported in time order, with their index.
    let mut events = EventSet::new([Direction::Either; 3], |_t: f64, y: &Vector1<f64>| {
        [y[0] - 0.7, y[0] - 0.3, y[0] - 0.5]
    });
    let dopri5 = Dopri5::new(1e-8, 1e-8)
        .unwrap()
        .with_initial_step(1.0)
        .unwrap();
    let mut rhs = |_t: f64, _y: &Vector1<f64>| Vector1::new(1.0);
    let mut driver = EventDriver::new(&dopri5, 0.0, Vector1::new(0.0), &events).unwrap();
    let mut order = Vec::new();
    while let Stop::Event(hit) = driver.advance(&mut rhs, &mut events, 1.0).unwrap() {
        assert!(hit.rising);
        order.push((hit.index, hit.t));
    }
    assert_eq!(order.iter().map(|o| o.0).collect::<Vec<_>>(), [1, 2, 0]);
    for (i, t) in order {
        assert!((t - [0.7, 0.3, 0.5][i]).abs() < 1e-15);
    }
}

#[test]
fn near_crest_pairs_of_the_oscillator_are_all_found_with_loose_steps() {
    // x = cos t crosses 0.999 twice around every crest, 2 acos(0.999) ≈ 0.089 apart, far
    // less than Dopri5's step at rtol 1e-6.
    let dopri5 = Dopri5::new(1e-6, 1e-6).unwrap();
    let mut rhs = oscillator(1.0);
    let level = 0.999_f64;
    let mut events = EventSet::new([Direction::Either], move |_t: f64, y: &V2| [y[0] - level]);
    let mut driver = EventDriver::new(&dopri5, 0.0, V2::new(1.0, 0.0), &events).unwrap();
    let mut found = Vec::new();
    while let Stop::Event(hit) = driver.advance(&mut rhs, &mut events, 30.0).unwrap() {
        found.push(hit.t);
    }
    let a = level.acos();
    let mut exact = vec![a];
    for k in 1..5 {
        let c = 2.0 * PI * f64::from(k);
        exact.extend([c - a, c + a]);
    }
    let (_, h) = driver.workspace().last_step().unwrap();
    eprintln!(
        "crest pairs: {} crossings, last step size {h:.3}",
        found.len()
    );
    assert!(h > 4.0 * a, "the steps are longer than a pair");
    assert_eq!(found.len(), exact.len(), "{found:?}");
    // x's global error (~1e-5 after four periods) over |ẋ| = sin(acos 0.999) ≈ 0.045.
    for (t, te) in found.iter().zip(&exact) {
        assert!((t - te).abs() < 5e-4, "{t} vs {te}");
    }
}

/// The relay ẋ = −sign(x) + a sin t from x₀ > 0: x = x₀ − t + a(1 − cos t) until it
/// reaches 0 at t_r (Newton on the closed form); then Filippov sliding (both vector
/// fields point at x = 0, since |a| < 1): ẋ = 0.
fn reaching_time(x0: f64, a: f64) -> f64 {
    let mut t = x0;
    for _ in 0..50 {
        let f = x0 - t + a * (1.0 - t.cos());
        let df = -1.0 + a * t.sin();
        t -= f / df;
    }
    t
}

#[test]
fn the_relay_reaches_the_surface_at_the_closed_form_time_and_slides() {
    let (x0, a) = (1.5, 0.5);
    let t_r = reaching_time(x0, a);
    let mut errors = Vec::new();
    for tol in [1e-6, 1e-8, 1e-10] {
        // The held sign; 0 while sliding (the equivalent control cancels a sin t).
        let mode = Cell::new(1.0_f64);
        let mut rhs = |t: f64, _x: &Vector1<f64>| {
            let m = mode.get();
            Vector1::new(if m == 0.0 { 0.0 } else { -m + a * t.sin() })
        };
        let mut surface = EventSet::new([Direction::Either], |_t: f64, x: &Vector1<f64>| [x[0]]);
        let dopri5 = Dopri5::new(tol, tol * 1e-2).unwrap();
        let mut driver = EventDriver::new(&dopri5, 0.0, Vector1::new(x0), &surface).unwrap();
        let Stop::Event(hit) = driver.advance(&mut rhs, &mut surface, 10.0).unwrap() else {
            panic!("no reaching")
        };
        assert!(!hit.rising);
        // Both sides point at the surface: sliding, with the state on it.
        let (f_plus, f_minus) = (-1.0 + a * hit.t.sin(), 1.0 + a * hit.t.sin());
        assert!(f_plus < 0.0 && f_minus > 0.0);
        mode.set(0.0);
        driver.reset(Vector1::new(0.0));
        assert_eq!(
            driver.advance(&mut rhs, &mut surface, 10.0).unwrap(),
            Stop::End
        );
        assert_eq!(driver.y()[0], 0.0);
        let stats = driver.stats();
        // Without events Dopri5 chatters across x = 0: a step budget of 100 times the
        // event run's evaluations does not reach t = 10.
        let budget = 100 * stats.rhs_evals / 6;
        let mut plain = StepStats::default();
        let brute = integrate(
            &dopri5.clone().with_max_steps(budget).unwrap(),
            |t, x: &Vector1<f64>| Vector1::new(-x[0].signum() + a * t.sin()),
            0.0,
            Vector1::new(x0),
            10.0,
            &mut plain,
        );
        eprintln!(
            "relay, tol {tol:.0e}: reaching time {:.15} vs {t_r:.15} (error {:.1e}); {} rhs \
             evaluations with events; without: {} evaluations, {:?}",
            hit.t,
            (hit.t - t_r).abs(),
            stats.rhs_evals,
            plain.rhs_evals,
            brute.as_ref().map(|_| "reached").map_err(|e| e.to_string())
        );
        assert!(matches!(brute, Err(Error::StepLimit { .. })), "{brute:?}");
        errors.push((hit.t - t_r).abs());
    }
    // The reaching time is as accurate as the solution: it follows the tolerance.
    assert!(errors[2] < 1e-9, "{errors:?}");
    assert!(errors[0] > errors[2], "{errors:?}");
}

/// A square wave ±1 with edges every 0.5 (right-continuous: +1 on [k, k + 0.5)).
fn square(t: f64) -> f64 {
    if t.rem_euclid(1.0) < 0.5 {
        1.0
    } else {
        -1.0
    }
}

/// ∫₀ᵗ square: a triangle wave of amplitude 0.5.
fn triangle(t: f64) -> f64 {
    let r = t.rem_euclid(1.0);
    if r < 0.5 {
        r
    } else {
        1.0 - r
    }
}

#[test]
fn time_events_land_on_square_wave_edges_without_rejections() {
    let t_end = 10.2;
    let edges: Vec<f64> = (1..=20).map(|k| 0.5 * f64::from(k)).collect();
    let mut rhs = |t: f64, _y: &Vector1<f64>| Vector1::new(square(t));
    // Steps of at most half an edge spacing, so that no step jumps over a whole period
    // unseen (which a run without time events otherwise does).
    let dopri5 = Dopri5::new(1e-8, 1e-10)
        .unwrap()
        .with_max_step(0.25)
        .unwrap();

    let mut plain = StepStats::default();
    let y_plain = integrate(&dopri5, rhs, 0.0, Vector1::new(0.0), t_end, &mut plain).unwrap();

    let mut driver = EventDriver::new(&dopri5, 0.0, Vector1::new(0.0), &NoEvents)
        .unwrap()
        .with_time_events(TimeEvents::new(edges.clone()).unwrap());
    let mut landed = Vec::new();
    loop {
        match driver.advance(&mut rhs, &mut NoEvents, t_end).unwrap() {
            Stop::TimeEvent { index, t } => {
                assert_eq!(driver.t(), t);
                landed.push((index, t));
            }
            Stop::End => break,
            Stop::Event(e) => panic!("{e:?}"),
        }
    }
    let stats = driver.stats();
    let exact = triangle(t_end);
    eprintln!(
        "square wave to t = {t_end}: without time events {} rejected of {} steps, {} rhs \
         evaluations, error {:.1e}; with time events {} rejected of {} steps, {} rhs \
         evaluations, error {:.1e}",
        plain.steps_rejected,
        plain.steps_accepted,
        plain.rhs_evals,
        (y_plain[0] - exact).abs(),
        stats.steps_rejected,
        stats.steps_accepted,
        stats.rhs_evals,
        (driver.y()[0] - exact).abs()
    );
    assert_eq!(
        landed,
        edges.iter().copied().enumerate().collect::<Vec<_>>()
    );
    assert_eq!(stats.steps_rejected, 0, "no rejection at the edges");
    assert!(plain.steps_rejected >= 3 * edges.len() as u64, "{plain:?}");
    // Piecewise linear: integrated exactly up to the ulp shifts at the edges.
    assert!((driver.y()[0] - exact).abs() < 1e-13);
}

#[test]
fn the_fixed_step_extensions_converge_with_their_order() {
    // The first falling crossing of x = sin 2t, at π/2, with h and h/2.
    let omega = 2.0;
    fn error<I: Integrator<f64>>(integrator: &I, omega: f64) -> f64 {
        let (found, _, _) = crossings(integrator, omega, Direction::Falling, 2.0);
        (found[0].0 - PI / omega).abs()
    }
    let order = |e: [f64; 2]| (e[0] / e[1]).log2();
    let orders = [
        (
            "euler",
            order([1e-3, 5e-4].map(|h| error(&Euler::new(h).unwrap(), omega))),
            0.8,
        ),
        (
            "rk4",
            order([0.04, 0.02].map(|h| error(&Rk4::new(h).unwrap(), omega))),
            3.5,
        ),
        (
            "dp5",
            order([0.08, 0.04].map(|h| error(&Dp5Fixed::new(h).unwrap(), omega))),
            4.5,
        ),
    ];
    for (name, order, least) in orders {
        eprintln!("event-time convergence order of {name}: {order:.2}");
        assert!(order > least, "{name}: {order}");
    }
}

#[test]
fn fixed_step_events_cost_no_evaluation_beyond_the_run() {
    let omega = 2.0;
    for (name, (with, without)) in [
        ("euler", run_counts(&Euler::new(1e-3).unwrap(), omega)),
        ("rk4", run_counts(&Rk4::new(1e-2).unwrap(), omega)),
        ("dp5", run_counts(&Dp5Fixed::new(1e-2).unwrap(), omega)),
    ] {
        eprintln!(
            "{name}: rhs evaluations {} with events, {} without",
            with.rhs_evals, without.rhs_evals
        );
        assert_eq!(with.steps_accepted, without.steps_accepted, "{name}");
        // DP5 evaluates f at each step end for CONTD5 and reuses it as the next first
        // stage: one evaluation more in all (the last step's).
        let extra = u64::from(name == "dp5");
        assert_eq!(with.rhs_evals, without.rhs_evals + extra, "{name}");
    }
}

/// Counts of the oscillator to t = 5 with crossing events (continued through) and
/// without.
fn run_counts<I: Integrator<f64>>(integrator: &I, omega: f64) -> (StepStats, StepStats) {
    let (found, with, _) = crossings(integrator, omega, Direction::Either, 5.0);
    assert_eq!(found.len(), 3);
    let mut without = StepStats::default();
    integrate(
        integrator,
        oscillator(omega),
        0.0,
        V2::new(0.0, omega),
        5.0,
        &mut without,
    )
    .unwrap();
    (with, without)
}

#[test]
fn workspaces_not_made_for_events_and_non_finite_event_functions_are_errors() {
    let dopri5 = Dopri5::default();
    let mut ws = Integrator::<f64>::workspace::<V2>(&dopri5).unwrap();
    let mut rhs = oscillator(1.0);
    let mut zero = EventSet::new([Direction::Either], |_t: f64, y: &V2| [y[0]]);
    let mut stats = StepStats::default();
    let err = dopri5
        .locate_event(&mut ws, &mut rhs, &mut zero, &mut stats)
        .unwrap_err();
    assert!(
        matches!(err, Error::Config(ref m) if m.contains("event_workspace")),
        "{err}"
    );
    let rk4 = Rk4::new(0.1).unwrap();
    let mut ws = Integrator::<f64>::workspace::<V2>(&rk4).unwrap();
    assert!(matches!(
        rk4.locate_event(&mut ws, &mut rhs, &mut zero, &mut stats),
        Err(Error::Config(_))
    ));

    let mut bad = EventSet::new([Direction::Either], |t: f64, _y: &V2| {
        [if t > 0.3 { f64::NAN } else { 1.0 }]
    });
    let mut driver = EventDriver::new(&dopri5, 0.0, V2::new(1.0, 0.0), &bad).unwrap();
    match driver.advance(&mut rhs, &mut bad, 5.0) {
        Err(Error::NonFinite { what, t, .. }) => {
            assert_eq!(what, "event function 0");
            assert!(t > 0.3, "{t}");
        }
        other => panic!("{other:?}"),
    }
    assert!(TimeEvents::new([1.0, 1.0]).is_err());
    assert!(TimeEvents::new([f64::NAN]).is_err());
}

//! Conformance suite for every integrator of the crate, plus the method-specific checks:
//! measured convergence orders, the Dormand–Prince tableau in exact arithmetic, Dopri5's
//! tolerance proportionality, step-size control, dense output, restarts and errors.

use std::f64::consts::PI;

use ismh::{integrate, Augmented, Error, Integrator, OdeState, StepStats};
use ismh_integrators::{tableau, Dopri5, Dp5Fixed, Euler, Rk4, Tolerance};
use nalgebra::{SVector, Vector1, Vector2};

// ---------------------------------------------------------------------------------------
// Test problems with closed-form solutions, all starting at t = 0 from exact(0).
// ---------------------------------------------------------------------------------------

struct Problem<const D: usize> {
    name: &'static str,
    rhs: ProblemRhs<D>,
    exact: fn(f64) -> SVector<f64, D>,
    t1: f64,
}

/// ẏ = −y + sin t, y(0) = 1: y = (sin t − cos t)/2 + (3/2) e^{−t}. Non-autonomous, so it
/// also tests the nodes c_i.
const FORCED_LINEAR: Problem<1> = Problem {
    name: "y' = -y + sin t",
    rhs: |t, y| Vector1::new(-y[0] + t.sin()),
    exact: |t| Vector1::new(0.5 * (t.sin() - t.cos()) + 1.5 * (-t).exp()),
    t1: 5.0,
};

/// ẍ = −x as [x, v], x(0) = 1, v(0) = 0: x = cos t, v = −sin t.
const OSCILLATOR: Problem<2> = Problem {
    name: "x'' = -x",
    rhs: |_t, y| Vector2::new(y[1], -y[0]),
    exact: |t| Vector2::new(t.cos(), -t.sin()),
    t1: 6.0,
};

/// ẏ = y², y(0) = 1: y = 1/(1 − t), on [0, 0.5] (y grows to 2; singular at t = 1).
const RICCATI: Problem<1> = Problem {
    name: "y' = y^2",
    rhs: |_t, y| Vector1::new(y[0] * y[0]),
    exact: |t| Vector1::new(1.0 / (1.0 - t)),
    t1: 0.5,
};

fn max_abs<const D: usize>(v: SVector<f64, D>) -> f64 {
    v.iter().fold(0.0, |m: f64, x| m.max(x.abs()))
}

/// `integrate` of ẏ = rhs(t, y) from (0, y0) to t1, with its counts.
fn solve<I, S, F>(integrator: &I, rhs: F, y0: S, t1: f64) -> (Result<S, Error>, StepStats)
where
    I: Integrator<f64>,
    S: OdeState<f64>,
    F: FnMut(f64, &S) -> S,
{
    let mut stats = StepStats::default();
    let y = integrate(integrator, rhs, 0.0, y0, t1, &mut stats);
    (y, stats)
}

/// An integration from (0, y0) driven one step at a time, as the simulator drives an
/// integrator: the workspace, the state and the counts in one place.
struct Stepping<'a, I: Integrator<f64>, S: OdeState<f64>, F> {
    integrator: &'a I,
    ws: I::Workspace<S>,
    rhs: F,
    t: f64,
    y: S,
    stats: StepStats,
}

impl<'a, I, S, F> Stepping<'a, I, S, F>
where
    I: Integrator<f64>,
    S: OdeState<f64>,
    F: FnMut(f64, &S) -> S,
{
    fn new(integrator: &'a I, rhs: F, y0: S) -> Self {
        Stepping {
            integrator,
            ws: integrator.workspace::<S>().unwrap(),
            rhs,
            t: 0.0,
            y: y0,
            stats: StepStats::default(),
        }
    }

    /// One step towards `t_end`.
    fn step(&mut self, t_end: f64) -> Result<(), Error> {
        self.integrator.step(
            &mut self.ws,
            &mut self.rhs,
            &mut self.t,
            &mut self.y,
            t_end,
            &mut self.stats,
        )
    }
}

/// The right-hand side of a [`Problem`].
type ProblemRhs<const D: usize> = fn(f64, &SVector<f64, D>) -> SVector<f64, D>;

/// `p` from its exact initial value, one step at a time.
fn stepping<'a, I: Integrator<f64>, const D: usize>(
    integrator: &'a I,
    p: &Problem<D>,
) -> Stepping<'a, I, SVector<f64, D>, ProblemRhs<D>> {
    Stepping::new(integrator, p.rhs, (p.exact)(0.0))
}

/// Global error at the end of the problem's interval, and the counts.
fn global_error<I: Integrator<f64>, const D: usize>(
    integrator: &I,
    p: &Problem<D>,
) -> (f64, StepStats) {
    let (y, stats) = solve(integrator, p.rhs, (p.exact)(0.0), p.t1);
    let y = y.unwrap_or_else(|e| panic!("{} on {}: {e}", integrator.name(), p.name));
    (max_abs(y - (p.exact)(p.t1)), stats)
}

/// Least-squares slope of log(error) against log(h) with h = t1/n.
fn measured_order<I: Integrator<f64>, const D: usize>(
    make: impl Fn(f64) -> I,
    p: &Problem<D>,
    steps: &[u32],
) -> f64 {
    let points: Vec<(f64, f64)> = steps
        .iter()
        .map(|&n| {
            let h = p.t1 / f64::from(n);
            let (err, stats) = global_error(&make(h), p);
            assert_eq!(stats.steps_accepted, u64::from(n), "h = {h} must divide t1");
            (h.ln(), err.ln())
        })
        .collect();
    let m = points.len() as f64;
    let (sx, sy) = points
        .iter()
        .fold((0.0, 0.0), |(a, b), (x, y)| (a + x, b + y));
    let (mx, my) = (sx / m, sy / m);
    let (num, den) = points.iter().fold((0.0, 0.0), |(n, d), (x, y)| {
        (n + (x - mx) * (y - my), d + (x - mx) * (x - mx))
    });
    let slope = num / den;
    let errors: Vec<String> = points
        .iter()
        .map(|(_, e)| format!("{:.2e}", e.exp()))
        .collect();
    eprintln!(
        "measured order of {:>5} on {:<16}: {slope:.3}   (n = {steps:?}, errors {})",
        make(1.0).name(),
        p.name,
        errors.join(" ")
    );
    slope
}

// ---------------------------------------------------------------------------------------
// The conformance suite: the same checks for every integrator.
// ---------------------------------------------------------------------------------------

/// ẏ = −y to t = 1, accurate to `accuracy`.
fn conf_basics<I: Integrator<f64>>(integrator: &I, accuracy: f64) {
    assert!(!integrator.name().is_empty());
    assert!((1..=5).contains(&integrator.order()));
    let (y, stats) = solve(
        integrator,
        |_t, y: &Vector1<f64>| -y,
        Vector1::new(1.0),
        1.0,
    );
    let y = y.unwrap();
    assert!((y[0] - (-1.0_f64).exp()).abs() < accuracy, "{}", y[0]);
    assert!(stats.steps_accepted > 0 && stats.rhs_evals >= stats.steps_accepted);
}

/// Steps towards successive output times t_k = 0.37 k (not multiples of any step size):
/// never beyond t_k, and landing on it exactly.
fn conf_output_times<I: Integrator<f64>>(integrator: &I, accuracy: f64) {
    let p = &OSCILLATOR;
    let mut run = stepping(integrator, p);
    for k in 1..=20 {
        let t_end = 0.37 * f64::from(k);
        while run.t < t_end {
            run.step(t_end).unwrap();
            let t = run.t;
            assert!(
                t <= t_end,
                "{} overshot: t = {t} > {t_end}",
                integrator.name()
            );
        }
        let t = run.t;
        assert_eq!(t, t_end, "{} missed the output time", integrator.name());
        let err = max_abs(run.y - (p.exact)(t));
        assert!(
            err < accuracy,
            "{} at t = {t}: error {err:e}",
            integrator.name()
        );
    }
    // A request that does not move forward is an error, not a silent no-op.
    let err = run.step(run.t).unwrap_err();
    assert!(matches!(err, Error::Config(_)), "{err}");
}

/// The closed-loop state shape: a plant state augmented with a controller state
/// (here ż = x, so z = sin t).
fn conf_augmented<I: Integrator<f64>>(integrator: &I, accuracy: f64) {
    type Aug = Augmented<Vector2<f64>, Vector1<f64>>;
    assert_eq!(<Aug as OdeState<f64>>::DIM, 3);
    let rhs = |_t: f64, s: &Aug| Augmented {
        plant: Vector2::new(s.plant[1], -s.plant[0]),
        controller: Vector1::new(s.plant[0]),
    };
    let y0 = Augmented {
        plant: Vector2::new(1.0, 0.0),
        controller: Vector1::new(0.0),
    };
    let y = solve(integrator, rhs, y0, 3.0).0.unwrap();
    let err = (y.plant[0] - 3.0_f64.cos())
        .abs()
        .max((y.plant[1] + 3.0_f64.sin()).abs())
        .max((y.controller[0] - 3.0_f64.sin()).abs());
    assert!(err < accuracy, "{}: error {err:e}", integrator.name());
}

/// A larger SVector: five decoupled decays ẏᵢ = −(i+1)/2 · yᵢ.
fn conf_wide_state<I: Integrator<f64>>(integrator: &I, accuracy: f64) {
    let rates = SVector::<f64, 5>::from_fn(|i, _| 0.5 * (i as f64 + 1.0));
    let rhs = |_t: f64, y: &SVector<f64, 5>| -y.component_mul(&rates);
    let y = solve(integrator, rhs, SVector::repeat(1.0), 2.0).0.unwrap();
    let exact = rates.map(|r| (-2.0 * r).exp());
    let err = max_abs(y - exact);
    assert!(err < accuracy, "{}: error {err:e}", integrator.name());
}

/// A solution that blows up (ẏ = y², y(0) = 1, past the singularity at t = 1): an error,
/// never a panic or a silently infinite state.
fn conf_blow_up<I: Integrator<f64>>(integrator: &I) {
    match solve(integrator, RICCATI.rhs, Vector1::new(1.0), 2.0).0 {
        Err(Error::StepSizeUnderflow { t, .. }) | Err(Error::NonFinite { t, .. }) => {
            assert!(
                t > 0.9 && t <= 2.0,
                "{} failed at t = {t}",
                integrator.name()
            );
        }
        Err(Error::StepLimit { .. }) => {}
        other => panic!(
            "{}: expected a blow-up error, got {other:?}",
            integrator.name()
        ),
    }
}

macro_rules! conformance_suite {
    ($($module:ident: $make:expr, accuracy $accuracy:expr;)*) => {$(
        mod $module {
            use super::*;

            #[test]
            fn basics() {
                conf_basics(&$make, $accuracy);
            }

            #[test]
            fn output_times_are_hit_exactly_and_never_passed() {
                conf_output_times(&$make, $accuracy);
            }

            #[test]
            fn augmented_states() {
                conf_augmented(&$make, $accuracy);
            }

            #[test]
            fn wide_states() {
                conf_wide_state(&$make, $accuracy);
            }

            #[test]
            fn blow_up_is_an_error() {
                conf_blow_up(&$make);
            }
        }
    )*};
}

conformance_suite! {
    euler: Euler::new(1e-4).unwrap(), accuracy 2e-3;
    rk4: Rk4::new(1e-2).unwrap(), accuracy 1e-7;
    dp5_fixed: Dp5Fixed::new(2e-2).unwrap(), accuracy 1e-8;
    dopri5: Dopri5::new(1e-9, 1e-9).unwrap(), accuracy 1e-7;
}

// ---------------------------------------------------------------------------------------
// Convergence orders.
// ---------------------------------------------------------------------------------------

/// ẏ = y − y³, y(0) = 1/2: y = 1/√(1 + 3e^{−2t}) (a Bernoulli equation), on [0, 3].
const BERNOULLI: Problem<1> = Problem {
    name: "y' = y - y^3",
    rhs: |_t, y| Vector1::new(y[0] - y[0].powi(3)),
    exact: |t| Vector1::new(1.0 / (1.0 + 3.0 * (-2.0 * t).exp()).sqrt()),
    t1: 3.0,
};

/// ẏ = 1 − y², y(0) = 0: y = tanh t (a Riccati equation), on [0, 2].
const TANH: Problem<1> = Problem {
    name: "y' = 1 - y^2",
    rhs: |_t, y| Vector1::new(1.0 - y[0] * y[0]),
    exact: |t| Vector1::new(t.tanh()),
    t1: 2.0,
};

/// Asserts the measured order of the method `make` builds is `order` ± `slack` on every
/// problem with a closed form (y' = y² only when `with_riccati`), with n = `steps`.
fn assert_order<I: Integrator<f64>>(
    make: impl Fn(f64) -> I + Copy,
    steps: &[u32],
    with_riccati: bool,
    order: f64,
    slack: f64,
) {
    let mut measured = vec![
        measured_order(make, &FORCED_LINEAR, steps),
        measured_order(make, &OSCILLATOR, steps),
        measured_order(make, &BERNOULLI, steps),
        measured_order(make, &TANH, steps),
    ];
    if with_riccati {
        measured.push(measured_order(make, &RICCATI, steps));
    }
    for m in measured {
        assert!((m - order).abs() <= slack, "order {m}, expected {order}");
    }
}

#[test]
fn euler_converges_with_order_1() {
    let make = |h| Euler::new(h).unwrap();
    assert_order(make, &[50, 100, 200, 400, 800, 1600], true, 1.0, 0.1);
}

#[test]
fn rk4_converges_with_order_4() {
    let make = |h| Rk4::new(h).unwrap();
    assert_order(make, &[20, 40, 80, 160, 320], true, 4.0, 0.2);
}

#[test]
fn dp5_fixed_converges_with_order_5() {
    // Errors stay between ~1e-7 and ~1e-13 here, well clear of rounding.
    let make = |h| Dp5Fixed::new(h).unwrap();
    assert_order(make, &[20, 40, 80, 160], false, 5.0, 0.3);
    // Not asserted for y' = y² on [0, 0.5]: there the sixth-order error terms of DP5 (whose
    // fifth-order error coefficients are deliberately small) dominate until h ≈ 1e-3,
    // where the errors are at rounding level in f64 (in 50-digit arithmetic the local
    // slopes are 5.9, 6.7, 3.0 (sign change), 4.5, 4.8, 4.9, 5.0 for n = 5 … 640).
    let order = measured_order(make, &RICCATI, &[40, 80, 160]);
    eprintln!("  (y' = y^2 with DP5 is pre-asymptotic in f64; {order:.2} is not asserted)");
}

// ---------------------------------------------------------------------------------------
// The Dormand–Prince tableau in exact rational arithmetic.
// ---------------------------------------------------------------------------------------

/// A tiny exact fraction over i128 (overflow panics, which would fail the test).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
struct Frac {
    n: i128,
    d: i128,
}

fn gcd(a: i128, b: i128) -> i128 {
    if b == 0 {
        a.abs()
    } else {
        gcd(b, a % b)
    }
}

impl Frac {
    fn new(n: i128, d: i128) -> Frac {
        assert!(d != 0);
        let g = gcd(n, d).max(1);
        let s = if d < 0 { -1 } else { 1 };
        Frac {
            n: s * n / g,
            d: s * d / g,
        }
    }
    fn int(n: i128) -> Frac {
        Frac::new(n, 1)
    }
    fn to_f64(self) -> f64 {
        self.n as f64 / self.d as f64
    }
}

impl std::ops::Add for Frac {
    type Output = Frac;
    fn add(self, o: Frac) -> Frac {
        let g = gcd(self.d, o.d);
        let n = (self.n.checked_mul(o.d / g).unwrap())
            .checked_add(o.n.checked_mul(self.d / g).unwrap())
            .unwrap();
        Frac::new(n, (self.d / g).checked_mul(o.d).unwrap())
    }
}

impl std::ops::Sub for Frac {
    type Output = Frac;
    fn sub(self, o: Frac) -> Frac {
        self + Frac::new(-o.n, o.d)
    }
}

impl std::ops::Mul for Frac {
    type Output = Frac;
    fn mul(self, o: Frac) -> Frac {
        let (g1, g2) = (gcd(self.n, o.d).max(1), gcd(o.n, self.d).max(1));
        Frac::new(
            (self.n / g1).checked_mul(o.n / g2).unwrap(),
            (self.d / g2).checked_mul(o.d / g1).unwrap(),
        )
    }
}

type Pair = (i128, i128);

const C_Q: [Pair; 7] = [(0, 1), (1, 5), (3, 10), (4, 5), (8, 9), (1, 1), (1, 1)];
const A_Q: [[Pair; 6]; 7] = [
    [(0, 1); 6],
    [(1, 5), (0, 1), (0, 1), (0, 1), (0, 1), (0, 1)],
    [(3, 40), (9, 40), (0, 1), (0, 1), (0, 1), (0, 1)],
    [(44, 45), (-56, 15), (32, 9), (0, 1), (0, 1), (0, 1)],
    [
        (19372, 6561),
        (-25360, 2187),
        (64448, 6561),
        (-212, 729),
        (0, 1),
        (0, 1),
    ],
    [
        (9017, 3168),
        (-355, 33),
        (46732, 5247),
        (49, 176),
        (-5103, 18656),
        (0, 1),
    ],
    [
        (35, 384),
        (0, 1),
        (500, 1113),
        (125, 192),
        (-2187, 6784),
        (11, 84),
    ],
];
const B_Q: [Pair; 7] = [
    (35, 384),
    (0, 1),
    (500, 1113),
    (125, 192),
    (-2187, 6784),
    (11, 84),
    (0, 1),
];
const E_Q: [Pair; 7] = [
    (71, 57600),
    (0, 1),
    (-71, 16695),
    (71, 1920),
    (-17253, 339200),
    (22, 525),
    (-1, 40),
];
const D_Q: [Pair; 7] = [
    (-12715105075, 11282082432),
    (0, 1),
    (87487479700, 32700410799),
    (-10690763975, 1880347072),
    (701980252875, 199316789632),
    (-1453857185, 822651844),
    (69997945, 29380423),
];

fn fracs(pairs: &[Pair]) -> Vec<Frac> {
    pairs.iter().map(|&(n, d)| Frac::new(n, d)).collect()
}

fn a_matrix() -> Vec<Vec<Frac>> {
    A_Q.iter()
        .map(|row| {
            let mut r = fracs(row);
            r.push(Frac::int(0));
            r
        })
        .collect()
}

fn dot(u: &[Frac], v: &[Frac]) -> Frac {
    u.iter()
        .zip(v)
        .fold(Frac::int(0), |acc, (&x, &y)| acc + x * y)
}

fn mat_vec(a: &[Vec<Frac>], v: &[Frac]) -> Vec<Frac> {
    a.iter().map(|row| dot(row, v)).collect()
}

fn had(u: &[Frac], v: &[Frac]) -> Vec<Frac> {
    u.iter().zip(v).map(|(&x, &y)| x * y).collect()
}

/// `true` when `x` is the f64 nearest to n/d: |x − n/d| ≤ ulp(x)/2, in exact integer
/// arithmetic on x = m·2^e.
fn is_correctly_rounded(x: f64, (n, d): Pair) -> bool {
    if x == 0.0 {
        return n == 0;
    }
    let bits = x.abs().to_bits();
    let exp = ((bits >> 52) & 0x7ff) as i32;
    let mantissa = (bits & ((1 << 52) - 1)) | (1 << 52);
    let e = exp - 1075; // x = mantissa · 2^e
    assert!(e < 0 && e > -120, "exponent {e} out of the tested range");
    let shift = -e as u32;
    // |m·d − |n|·2^shift| ≤ d/2 (both sides times 2^shift, signs handled separately).
    let sign_ok = (x > 0.0) == (n > 0);
    let lhs = (mantissa as i128 * d.abs() - n.abs().checked_shl(shift).unwrap()).abs();
    sign_ok && 2 * lhs <= d.abs()
}

#[test]
fn tableau_constants_are_the_exact_rationals_correctly_rounded() {
    let mut checked = 0;
    let mut check = |value: f64, pair: Pair, what: String| {
        let q = Frac::new(pair.0, pair.1).to_f64();
        let rel = if q == 0.0 {
            value.abs()
        } else {
            ((value - q) / q).abs()
        };
        assert!(rel <= 1e-16, "{what} = {value:e} vs {q:e}");
        assert!(
            is_correctly_rounded(value, pair),
            "{what} is not correctly rounded"
        );
        checked += 1;
    };
    for i in 0..7 {
        check(tableau::C[i], C_Q[i], format!("c{}", i + 1));
        check(tableau::B[i], B_Q[i], format!("b{}", i + 1));
        check(tableau::E[i], E_Q[i], format!("e{}", i + 1));
        check(tableau::D[i], D_Q[i], format!("d{}", i + 1));
        for (j, (&value, &pair)) in tableau::A[i].iter().zip(&A_Q[i]).enumerate() {
            check(value, pair, format!("a{}{}", i + 1, j + 1));
        }
    }
    assert_eq!(checked, 7 * 4 + 7 * 6);
}

#[test]
fn tableau_satisfies_the_order_conditions_exactly() {
    let a = a_matrix();
    let b = fracs(&B_Q);
    let c = fracs(&C_Q);
    let e = fracs(&E_Q);
    let one = vec![Frac::int(1); 7];
    let q = |n: i128, d: i128| Frac::new(n, d);

    // Row sums of A equal c; FSAL: the last row of A is b.
    for (row, ci) in a.iter().zip(&c) {
        assert_eq!(dot(row, &one), *ci);
    }
    assert_eq!(&a[6][..6], &b[..6]);

    let c2 = had(&c, &c);
    let c3 = had(&c2, &c);
    let c4 = had(&c3, &c);
    let ac = mat_vec(&a, &c);
    let ac2 = mat_vec(&a, &c2);
    let ac3 = mat_vec(&a, &c3);
    let aac = mat_vec(&a, &ac);
    // The elementary weights Φ of all 17 rooted trees of order ≤ 5 with 1/γ.
    let trees: Vec<(u32, &str, Vec<Frac>, Frac)> = vec![
        (1, "1", one.clone(), q(1, 1)),
        (2, "c", c.clone(), q(1, 2)),
        (3, "c²", c2.clone(), q(1, 3)),
        (3, "Ac", ac.clone(), q(1, 6)),
        (4, "c³", c3.clone(), q(1, 4)),
        (4, "c·Ac", had(&c, &ac), q(1, 8)),
        (4, "Ac²", ac2.clone(), q(1, 12)),
        (4, "AAc", aac.clone(), q(1, 24)),
        (5, "c⁴", c4, q(1, 5)),
        (5, "c²·Ac", had(&c2, &ac), q(1, 10)),
        (5, "c·Ac²", had(&c, &ac2), q(1, 15)),
        (5, "c·AAc", had(&c, &aac), q(1, 30)),
        (5, "(Ac)²", had(&ac, &ac), q(1, 20)),
        (5, "Ac³", ac3, q(1, 20)),
        (5, "A(c·Ac)", mat_vec(&a, &had(&c, &ac)), q(1, 40)),
        (5, "AAc²", mat_vec(&a, &ac2), q(1, 60)),
        (5, "AAAc", mat_vec(&a, &aac), q(1, 120)),
    ];
    for (order, name, phi, inv_gamma) in &trees {
        assert_eq!(dot(&b, phi), *inv_gamma, "b, tree {name} (order {order})");
        if *order <= 4 {
            // b̂ = b − e is the embedded fourth-order solution.
            assert_eq!(dot(&e, phi), Frac::int(0), "e, tree {name}");
        }
    }
    // ... and it is not fifth order (otherwise there would be no error estimate).
    assert!(trees
        .iter()
        .filter(|t| t.0 == 5)
        .any(|(_, _, phi, _)| dot(&e, phi) != Frac::int(0)));
}

#[test]
fn dense_output_coefficients_give_a_fourth_order_continuous_extension() {
    // CONTD5 is y₀ + h Σ bᵢ(θ) kᵢ with
    // bᵢ(θ) = θbᵢ + θ(1−θ)(δᵢ₁ − bᵢ) + θ²(1−θ)(2bᵢ − δᵢ₁ − δᵢ₇) + θ²(1−θ)² dᵢ.
    // Order 4 means Σ bᵢ(θ) Φᵢ(τ) = θ^ρ(τ)/γ(τ) for all trees with ρ ≤ 4: polynomials of
    // degree ≤ 4 in θ, so five distinct θ prove the identity.
    let a = a_matrix();
    let b = fracs(&B_Q);
    let c = fracs(&C_Q);
    let d = fracs(&D_Q);
    let one = vec![Frac::int(1); 7];
    let c2 = had(&c, &c);
    let ac = mat_vec(&a, &c);
    let trees = [
        (1, one.clone(), 1),
        (2, c.clone(), 2),
        (3, c2.clone(), 3),
        (3, ac.clone(), 6),
        (4, had(&c2, &c), 4),
        (4, had(&c, &ac), 8),
        (4, mat_vec(&a, &c2), 12),
        (4, mat_vec(&a, &ac), 24),
    ];
    let delta = |i: usize, j: usize| Frac::int(i128::from(i == j));
    for theta in [
        Frac::new(1, 3),
        Frac::new(1, 2),
        Frac::new(2, 3),
        Frac::new(3, 7),
        Frac::int(1),
    ] {
        let th1 = Frac::int(1) - theta;
        let weights: Vec<Frac> = (0..7)
            .map(|i| {
                theta * b[i]
                    + theta * th1 * (delta(i, 0) - b[i])
                    + theta * theta * th1 * (Frac::int(2) * b[i] - delta(i, 0) - delta(i, 6))
                    + theta * theta * th1 * th1 * d[i]
            })
            .collect();
        for (rho, phi, gamma) in &trees {
            let mut expected = Frac::new(1, *gamma);
            for _ in 0..*rho {
                expected = expected * theta;
            }
            assert_eq!(dot(&weights, phi), expected, "θ = {theta:?}, ρ = {rho}");
        }
    }
}

#[test]
fn one_dp5_step_on_a_linear_problem_is_the_stability_function() {
    // R(z) = 1 + Σ_k z^{k+1} bᵀA^k 1 exactly (A is nilpotent).
    let a = a_matrix();
    let b = fracs(&B_Q);
    let mut v = vec![Frac::int(1); 7];
    let mut coefficients = vec![Frac::int(1)];
    for _ in 0..7 {
        coefficients.push(dot(&b, &v));
        v = mat_vec(&a, &v);
    }
    // Degree-5 Taylor polynomial of exp, then the sixth-order term 1/600 of DP5, then 0.
    let expected: Vec<Frac> = [1, 1, 2, 6, 24, 120, 600]
        .iter()
        .map(|&d| Frac::new(1, d))
        .chain([Frac::int(0)])
        .collect();
    assert_eq!(coefficients, expected);

    for (lambda, h) in [(-1.0, 0.1), (-2.5, 0.4), (0.7, 0.3), (-4.0, 0.5)] {
        let z: f64 = lambda * h;
        let r = coefficients
            .iter()
            .rev()
            .fold(0.0, |acc, q| acc * z + q.to_f64());
        let rhs = |_t: f64, y: &Vector1<f64>| y * lambda;
        let dp5 = Dp5Fixed::new(h).unwrap();
        let mut fixed = Stepping::new(&dp5, rhs, Vector1::new(1.0));
        fixed.step(10.0).unwrap();
        let y = fixed.y;
        // Rounding only: the step sums 21 products y + Σ (h aᵢⱼ) kⱼ over six stages, so a
        // few ulps of |R| (a wrong coefficient would show at 1e-6 or worse).
        let ulps = (y[0] - r).abs() / (f64::EPSILON * r.abs().max(1.0));
        assert!(
            ulps <= 16.0,
            "z = {z}: {} vs R = {r} ({ulps:.1} ulps)",
            y[0]
        );
        assert_eq!(fixed.stats.rhs_evals, 6);

        // Dopri5 propagates the same fifth-order solution through the same stage code.
        let dopri5 = Dopri5::new(1.0, 1.0).unwrap().with_initial_step(h).unwrap();
        let mut adaptive = Stepping::new(&dopri5, rhs, Vector1::new(1.0));
        adaptive.step(10.0).unwrap();
        assert_eq!((adaptive.t, adaptive.y), (fixed.t, y));
    }
}

// ---------------------------------------------------------------------------------------
// Dopri5: tolerances, step-size control, counts.
// ---------------------------------------------------------------------------------------

#[test]
fn dopri5_global_error_follows_the_tolerance() {
    // The controller bounds the *local* error of the embedded 4th-order solution per step
    // (in the norm scaled by atol + rtol·|y|), and the 5th-order solution is propagated
    // (local extrapolation), so the local errors actually committed are much smaller.
    // The global error is the sum of the local errors carried forward by the flow. That
    // sum is not bounded by tol in general (it grows with the number of steps and with
    // the problem's Lipschitz constant over the interval), but for these problems the
    // flow is contractive (y' = −y + sin t), conservative (oscillator) or amplifies by at
    // most 4 (y' = y² on [0, 0.5]), the intervals are a few time units, and the error
    // scale atol + rtol·|y| is at most 3·tol. A bound of 10·tol therefore leaves room for
    // the accumulation without being vacuous (measured: at most 1.8·tol).
    fn check<const D: usize>(p: &Problem<D>) {
        let mut previous = f64::INFINITY;
        for tol in [1e-4, 1e-6, 1e-8, 1e-10] {
            let (err, stats) = global_error(&Dopri5::new(tol, tol).unwrap(), p);
            eprintln!(
                "dopri5 on {:<16} tol {tol:.0e}: global error {err:.2e} = {:6.3}·tol, \
                 {} accepted, {} rejected, {} rhs",
                p.name,
                err / tol,
                stats.steps_accepted,
                stats.steps_rejected,
                stats.rhs_evals
            );
            assert!(err <= 10.0 * tol, "{}: tol {tol:e}, error {err:e}", p.name);
            assert!(
                err < previous,
                "{}: error did not decrease at {tol:e}",
                p.name
            );
            previous = err;
        }
    }
    check(&FORCED_LINEAR);
    check(&OSCILLATOR);
    check(&RICCATI);
}

/// ẏ = −y + 50·exp(−400 (t − 2)²): smooth and slow except for a narrow pulse at t = 2.
fn pulse_rhs(t: f64, y: &Vector1<f64>) -> Vector1<f64> {
    Vector1::new(-y[0] + 50.0 * (-400.0 * (t - 2.0).powi(2)).exp())
}

#[test]
fn dopri5_rejects_steps_where_the_solution_changes_fast() {
    let dopri5 = Dopri5::new(1e-6, 1e-6).unwrap();
    let mut run = Stepping::new(&dopri5, pulse_rhs, Vector1::new(1.0));
    let mut rejection_starts = Vec::new();
    while run.t < 4.0 {
        let before = run.ws.rejected();
        let t_start = run.t;
        run.step(4.0).unwrap();
        if run.ws.rejected() > before {
            rejection_starts.push(t_start);
        }
    }
    let (ws, stats) = (&run.ws, run.stats);
    eprintln!(
        "pulse: {} accepted, {} rejected (steps starting at {rejection_starts:.3?}), {} rhs",
        stats.steps_accepted, stats.steps_rejected, stats.rhs_evals
    );
    assert!(stats.steps_rejected >= 1);
    // Rejections happen on the way into the pulse, nowhere else.
    assert!(rejection_starts.iter().all(|&t| (1.5..2.1).contains(&t)));
    // Counts: the workspace and the stats agree; HINIT's first step was accepted here, so
    // every attempt is counted as accepted or rejected, and NFCN = 6·(acc + rej) + 2.
    assert_eq!(
        (ws.accepted(), ws.rejected()),
        (stats.steps_accepted, stats.steps_rejected)
    );
    assert_eq!(ws.attempts(), stats.steps_accepted + stats.steps_rejected);
    assert_eq!(
        stats.rhs_evals,
        6 * (stats.steps_accepted + stats.steps_rejected) + 2
    );
}

#[test]
fn dopri5_does_not_count_rejections_of_an_overly_large_initial_step() {
    // Hairer counts NREJCT only after the first accepted step; NFCN counts every attempt.
    let dopri5 = Dopri5::new(1e-8, 1e-8)
        .unwrap()
        .with_initial_step(1.0)
        .unwrap();
    let mut run = stepping(&dopri5, &OSCILLATOR);
    run.step(10.0).unwrap();
    let (ws, stats) = (&run.ws, run.stats);
    assert_eq!(stats.steps_accepted, 1);
    assert_eq!(stats.steps_rejected, 0);
    assert!(
        ws.attempts() > 1,
        "h = 1 should have been rejected at tol 1e-8"
    );
    // No HINIT call with an explicit initial step: 1 (k1) + 6 per attempt.
    assert_eq!(stats.rhs_evals, 6 * ws.attempts() + 1);
}

/// Steps with `integrator` from t = 0 towards each of `outputs` in turn on `p`; returns
/// the workspace, the final state and the counts.
fn step_through<const D: usize>(
    integrator: &Dopri5,
    p: &Problem<D>,
    outputs: &[f64],
) -> (
    ismh_integrators::Dopri5Workspace<f64, SVector<f64, D>>,
    SVector<f64, D>,
    StepStats,
) {
    let mut run = stepping(integrator, p);
    for &t_end in outputs {
        while run.t < t_end {
            let t_old = run.t;
            run.step(t_end).unwrap();
            let t = run.t;
            assert!(t > t_old && t <= t_end);
            if let Some(h_max) = integrator.max_step() {
                assert!(t - t_old <= h_max * (1.0 + 1e-12));
            }
        }
        assert_eq!(run.t, t_end);
    }
    (run.ws, run.y, run.stats)
}

#[test]
fn dopri5_respects_max_step_and_keeps_its_step_size_across_output_times() {
    let p = &OSCILLATOR;

    // Output times spaced 0.1, closer than the controlled step (≈ 0.23 at tol 1e-6):
    // one step per output time (the conservative starting step may need two for the
    // first), and the step size is not throttled.
    let dopri5 = Dopri5::new(1e-6, 1e-6).unwrap();
    let outputs: Vec<f64> = (1..=60).map(|k| 0.1 * f64::from(k)).collect();
    let (ws, y, stats) = step_through(&dopri5, p, &outputs);
    assert_eq!(stats.steps_rejected, 0);
    assert!(stats.steps_accepted <= 61, "{} steps", stats.steps_accepted);
    assert!(
        ws.step_size().unwrap() > 0.1,
        "step size throttled by output times"
    );
    assert!(max_abs(y - (p.exact)(6.0)) < 1e-5);

    // A tiny interval between two output times (1e-9 after t = 1) costs one extra step,
    // not the ~8 steps needed to grow back from 1e-9 by the factor fac_max = 10.
    let tol = 1e-10;
    let dopri5 = Dopri5::new(tol, tol).unwrap();
    let (_, _, single) = step_through(&dopri5, p, &[6.0]);
    let (_, y, split) = step_through(&dopri5, p, &[1.0, 1.0 + 1e-9, 6.0]);
    eprintln!(
        "oscillator to t = 6, tol 1e-10: {} steps in one go, {} with outputs at 1 and 1 + 1e-9",
        single.steps_accepted, split.steps_accepted
    );
    assert!(split.steps_accepted <= single.steps_accepted + 3);
    assert!(max_abs(y - (p.exact)(6.0)) < 100.0 * tol);

    // Output times spaced 1.5, farther apart than the controlled step: at most one extra
    // (shortened) step per output time.
    let (_, _, spaced) = step_through(&dopri5, p, &[1.5, 3.0, 4.5, 6.0]);
    assert!(spaced.steps_accepted <= single.steps_accepted + 4);

    // max_step bounds every step (checked inside step_through).
    let capped = Dopri5::new(tol, tol).unwrap().with_max_step(0.05).unwrap();
    let (_, _, stats) = step_through(&capped, p, &[1.0]);
    assert!(stats.steps_accepted >= 20);
}

#[test]
fn dopri5_restart_costs_exactly_one_rhs_evaluation() {
    let dopri5 = Dopri5::new(1e-8, 1e-8).unwrap();
    let p = &OSCILLATOR;
    let run = |restart: bool| {
        let mut run = stepping(&dopri5, p);
        let mut restarts = 0;
        for k in 1..=30 {
            let t_end = 0.2 * f64::from(k);
            if restart {
                // Twice in a row still costs one evaluation.
                dopri5.restart(&mut run.ws);
                dopri5.restart(&mut run.ws);
                if k > 1 {
                    restarts += 1; // before the first step k1 is not computed yet anyway
                }
            }
            while run.t < t_end {
                run.step(t_end).unwrap();
            }
        }
        (run.t, run.y, run.stats, restarts)
    };
    let (t_a, y_a, plain, _) = run(false);
    let (t_b, y_b, restarted, restarts) = run(true);
    // f(t, y) recomputed equals the FSAL value bit for bit, so the runs are identical …
    assert_eq!((t_a, y_a), (t_b, y_b));
    assert_eq!(plain.steps_accepted, restarted.steps_accepted);
    // … except for one evaluation per restart.
    assert_eq!(restarted.rhs_evals, plain.rhs_evals + restarts);
    assert_eq!(restarts, 29);
}

// ---------------------------------------------------------------------------------------
// Dopri5 dense output.
// ---------------------------------------------------------------------------------------

fn check_dense_output<const D: usize>(p: &Problem<D>, t1: f64, tol: f64) {
    let dopri5 = Dopri5::new(tol, tol).unwrap();
    assert!(Integrator::<f64>::has_dense_output(&dopri5));
    let mut run = stepping(&dopri5, p);
    let mut worst: f64 = 0.0;
    let mut points = 0;
    while run.t < t1 {
        let (t_old, y_old) = (run.t, run.y);
        run.step(t1).unwrap();
        let (ws, t, y) = (&run.ws, run.t, run.y);
        // The ends reproduce the step's states.
        assert_eq!(dopri5.interpolate(ws, t_old), Some(y_old));
        assert!(max_abs(dopri5.interpolate(ws, t).unwrap() - y) <= 1e-14);
        for k in 1..20 {
            let s = t_old + (t - t_old) * f64::from(k) / 20.0;
            let err = max_abs(dopri5.interpolate(ws, s).unwrap() - (p.exact)(s));
            worst = worst.max(err);
            points += 1;
        }
        assert!(dopri5.interpolate(ws, t + (t - t_old) * 1e-6).is_none());
        assert!(dopri5.interpolate(ws, t_old - (t - t_old) * 1e-6).is_none());
    }
    eprintln!(
        "dense output on {:<16} tol {tol:.0e}: worst error {worst:.2e} = {:.3}·tol at {points} interior points",
        p.name,
        worst / tol
    );
    assert!(worst <= 10.0 * tol, "{}: {worst:e}", p.name);
}

#[test]
fn dopri5_dense_output_is_accurate_inside_every_step() {
    const DECAY: Problem<1> = Problem {
        name: "y' = -y",
        rhs: |_t, y| -y,
        exact: |t| Vector1::new((-t).exp()),
        t1: 5.0,
    };
    for tol in [1e-5, 1e-8] {
        check_dense_output(&DECAY, 5.0, tol);
        check_dense_output(&OSCILLATOR, 4.0 * PI, tol);
    }
}

// ---------------------------------------------------------------------------------------
// Errors.
// ---------------------------------------------------------------------------------------

#[test]
fn invalid_step_sizes_name_integrator_step() {
    for bad in [-0.1, 0.0, f64::NAN, f64::INFINITY] {
        for err in [
            Euler::new(bad).unwrap_err(),
            Rk4::new(bad).unwrap_err(),
            Dp5Fixed::new(bad).unwrap_err(),
        ] {
            match err {
                Error::InvalidParameter { name, .. } => assert_eq!(name, "integrator.step"),
                other => panic!("unexpected {other:?}"),
            }
        }
    }
    // A configuration built (or deserialized) without the constructor fails at the start.
    let bad = Euler { step: -1.0 };
    let err = solve(&bad, |_t, y: &Vector1<f64>| -y, Vector1::new(1.0), 1.0)
        .0
        .unwrap_err();
    assert!(matches!(err, Error::InvalidParameter { .. }));
}

#[test]
fn per_component_tolerances_must_match_the_state_size() {
    let wrong_atol = Dopri5::new(1e-6, vec![1e-9; 3]).unwrap();
    let err = Integrator::<f64>::workspace::<Vector2<f64>>(&wrong_atol).unwrap_err();
    assert_eq!(
        err,
        Error::DimensionMismatch {
            what: "dopri5 atol".into(),
            expected: 2,
            found: 3
        }
    );
    let wrong_rtol = Dopri5::new(Tolerance::PerComponent(vec![1e-6]), 1e-9).unwrap();
    let err = Integrator::<f64>::workspace::<Vector2<f64>>(&wrong_rtol).unwrap_err();
    assert!(matches!(err, Error::DimensionMismatch { ref what, .. } if what == "dopri5 rtol"));

    // The right length works, and per-component tolerances act per component: a loose
    // tolerance on v only still gives an accurate x.
    let per = Dopri5::new([1e-9, 1e-3], [1e-9, 1e-3]).unwrap();
    let (err, stats) = global_error(&per, &OSCILLATOR);
    let (_, tight) = global_error(&Dopri5::new(1e-9, 1e-9).unwrap(), &OSCILLATOR);
    assert!(err < 1e-6, "{err:e}");
    assert!(stats.rhs_evals <= tight.rhs_evals);
}

#[test]
fn dopri5_step_limit() {
    let dopri5 = Dopri5::new(1e-10, 1e-10)
        .unwrap()
        .with_max_steps(10)
        .unwrap();
    let (result, stats) = solve(&dopri5, OSCILLATOR.rhs, (OSCILLATOR.exact)(0.0), 100.0);
    let err = result.unwrap_err();
    match err {
        Error::StepLimit { t, limit } => {
            assert_eq!(limit, 10);
            assert!(t > 0.0 && t < 100.0);
        }
        other => panic!("expected StepLimit, got {other:?}"),
    }
    assert_eq!(stats.steps_accepted + stats.steps_rejected, 10);
}

#[test]
fn dopri5_blow_up_is_reported() {
    let err = solve(&Dopri5::default(), RICCATI.rhs, Vector1::new(1.0), 2.0)
        .0
        .unwrap_err();
    eprintln!("dopri5 on y' = y^2 to t = 2: {err}");
    assert!(matches!(
        err,
        Error::StepSizeUnderflow { .. } | Error::StepLimit { .. } | Error::NonFinite { .. }
    ));
    // A right-hand side that returns NaN is reported too, not looped on forever.
    let nan_after_half = |t, y: &Vector1<f64>| if t > 0.5 { Vector1::new(f64::NAN) } else { -y };
    let (result, _) = solve(&Dopri5::default(), nan_after_half, Vector1::new(1.0), 1.0);
    assert!(result.is_err());
}

#[test]
fn non_finite_fixed_step_results_name_the_step_start() {
    let infinite_from = |t, y: &Vector1<f64>| {
        if t >= 0.3 {
            Vector1::new(f64::INFINITY)
        } else {
            *y
        }
    };
    let err = solve(
        &Rk4::new(0.1).unwrap(),
        infinite_from,
        Vector1::new(1.0),
        1.0,
    )
    .0
    .unwrap_err();
    match err {
        Error::NonFinite { what, t, detail } => {
            assert_eq!(what, "state");
            assert!(
                (t - 0.3).abs() < 1e-12 || (t - 0.2).abs() < 1e-12,
                "t = {t}"
            );
            assert!(detail.contains("h = "), "{detail}");
        }
        other => panic!("expected NonFinite, got {other:?}"),
    }
}

// ---------------------------------------------------------------------------------------
// Other scalars and configurations.
// ---------------------------------------------------------------------------------------

#[test]
fn rk4_and_dopri5_work_in_f32() {
    let rhs = |_t: f32, y: &Vector2<f32>| Vector2::new(y[1], -y[0]);
    let exact = Vector2::new(2.0_f32.cos(), -(2.0_f32.sin()));
    let mut stats = StepStats::default();
    let rk4 = Rk4::new(0.03).unwrap();
    let y = integrate(&rk4, rhs, 0.0_f32, Vector2::new(1.0, 0.0), 2.0, &mut stats).unwrap();
    assert!((y - exact).amax() < 1e-5, "{y:?}");

    // Hitting output times exactly in f32 too.
    let mut ws = Integrator::<f32>::workspace::<Vector2<f32>>(&rk4).unwrap();
    let (mut t, mut y) = (0.0_f32, Vector2::new(1.0, 0.0));
    let mut f = rhs;
    for k in 1..=10 {
        let t_end = 0.1_f32 * k as f32;
        while t < t_end {
            rk4.step(&mut ws, &mut f, &mut t, &mut y, t_end, &mut stats)
                .unwrap();
        }
        assert_eq!(t, t_end);
    }

    // The underflow test uses f32's epsilon by default.
    let dopri5 = Dopri5::new(1e-5, 1e-5).unwrap();
    let y = integrate(
        &dopri5,
        rhs,
        0.0_f32,
        Vector2::new(1.0, 0.0),
        2.0,
        &mut stats,
    )
    .unwrap();
    assert!((y - exact).amax() < 1e-4, "{y:?}");
}

#[test]
fn configurations_deserialize_from_numbers_lists_and_partial_maps() {
    use serde::de::value::{Error as DeError, F64Deserializer, MapDeserializer, SeqDeserializer};
    use serde::Deserialize;

    let scalar = Tolerance::deserialize(F64Deserializer::<DeError>::new(1e-6)).unwrap();
    assert_eq!(scalar, Tolerance::Scalar(1e-6));
    let list = Tolerance::deserialize(SeqDeserializer::<_, DeError>::new([1e-6, 1e-7].into_iter()))
        .unwrap();
    assert_eq!(list, Tolerance::PerComponent(vec![1e-6, 1e-7]));

    // Missing fields take the defaults; unknown fields are rejected.
    let partial = Dopri5::deserialize(MapDeserializer::<_, DeError>::new(
        [("safety", 0.8), ("fac_max", 5.0)].into_iter(),
    ))
    .unwrap();
    assert_eq!(
        partial,
        Dopri5::default()
            .with_safety(0.8)
            .and_then(|d| d.with_step_ratios(0.2, 5.0))
            .unwrap()
    );
    let unknown = Dopri5::deserialize(MapDeserializer::<_, DeError>::new(
        [("tolerance", 1e-6)].into_iter(),
    ));
    assert!(unknown.is_err());
    let euler = Euler::deserialize(MapDeserializer::<_, DeError>::new(
        [("step", 0.5)].into_iter(),
    ))
    .unwrap();
    assert_eq!(euler, Euler::new(0.5).unwrap());
}

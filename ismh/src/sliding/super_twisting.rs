//! The super-twisting algorithm (Levant 1993), a second-order sliding mode, and its
//! Lyapunov gain condition (Moreno & Osorio 2012), docs/method.md §19.
//!
//! On a channel whose sliding variable obeys σ̇ = u + w(t) with |ẇ| ≤ L, the law
//!
//! ```text
//! u = −k₁ |σ|^½ sgn σ + v,     v̇ = −k₂ sgn σ                                              (19.1)
//! ```
//!
//! is continuous in time (only v̇ switches) and drives σ and σ̇ to zero in finite time.
//! With z = v + w the loop is σ̇ = −k₁|σ|^½ sgn σ + z, ż = −k₂ sgn σ + ẇ, and in
//! ζ = (|σ|^½ sgn σ, z) it is ζ̇ = (A ζ + B ϱ)/|ζ₁| with
//!
//! ```text
//! A = [−k₁/2  1/2; −k₂  0],   B = (0, 1)ᵀ,   C = (1, 0),   ϱ = |ζ₁| ẇ,  |ϱ| ≤ L |C ζ|.   (19.2)
//! ```
//!
//! A quadratic V = ζᵀPζ with V̇ ≤ −ε V/|ζ₁| exists if and only if (S-procedure, then the
//! bounded-real lemma) AᵀP + PA + εP + L²CᵀC + PBBᵀP ≤ 0 has a solution P ≻ 0, ε > 0,
//! i.e. iff A is Hurwitz and L·‖C(sI − A)⁻¹B‖∞ < 1. Here C(sI − A)⁻¹B = 1/(2s² + k₁s + k₂),
//! whose peak gives the closed form of [`moreno_osorio`]:
//!
//! ```text
//! k₂ > L                        when k₁² ≥ 4k₂,
//! k₂ > k₁²/8 + 2L²/k₁²          when k₁² < 4k₂.                                           (19.3)
//! ```
//!
//! Since |ζ₁| ≤ (V/λ_min(P))^½, V^½ then falls at rate ≥ ε λ_min(P)^½/2, so σ = 0 is
//! reached by T ≤ 2 V(ζ₀)^½/(ε λ_min(P)^½) ((19.4), [`reaching_time_bound`]).
//! Levant's recommended choice k₁ = 1.5√L, k₂ = 1.1L ([`levant`]) is the usual default;
//! (19.3) does not cover it (it needs k₂ > 1.17L at that k₁), which a check of it states.

use nalgebra::{DMatrix, SMatrix, SVector};

use crate::condition::Condition;
use crate::error::{Error, Result};
use crate::scalar::{sgn, Scalar};
use crate::sliding::switching::{SlidingModeLaw, SwitchingLaw};

/// The gains (k₁, k₂) of (19.1), per channel.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SuperTwisting<T: Scalar, const M: usize> {
    /// k₁ of each channel (> 0).
    pub k1: SVector<T, M>,
    /// k₂ of each channel (> 0).
    pub k2: SVector<T, M>,
}

impl<T: Scalar, const M: usize> SuperTwisting<T, M> {
    /// The law with gains `k1`, `k2` on every channel.
    ///
    /// # Errors
    /// [`Error::InvalidParameter`] on `switching.k1` / `switching.k2` when a gain is not
    /// finite and > 0.
    pub fn new(k1: SVector<T, M>, k2: SVector<T, M>) -> Result<Self> {
        for (name, gains) in [("k1", &k1), ("k2", &k2)] {
            for (i, g) in gains.iter().enumerate() {
                if !(g.is_finite() && *g > T::zero()) {
                    let key = if M == 1 {
                        format!("switching.{name}")
                    } else {
                        format!("switching.{name}[{i}]")
                    };
                    return Err(Error::invalid(
                        key,
                        crate::scalar::to_f64(*g),
                        "finite and > 0",
                    ));
                }
            }
        }
        Ok(SuperTwisting { k1, k2 })
    }

    /// u = −k₁∘|σ|^½ sgn σ + v of (19.1).
    #[inline]
    pub fn output(&self, sigma: &SVector<T, M>, v: &SVector<T, M>) -> SVector<T, M> {
        v - self.k1.zip_map(sigma, |k, s| k * s.abs().sqrt() * sgn(s))
    }

    /// v̇ = −k₂∘sgn σ of (19.1).
    #[inline]
    pub fn rate(&self, sigma: &SVector<T, M>) -> SVector<T, M> {
        -self.k2.zip_map(sigma, |k, s| k * sgn(s))
    }
}

/// Super-twisting as the switching law of an integral sliding mode (docs/method.md
/// (19.5)): on the manifold ṡ = DB(u1 + w_m), u1 = (DB)⁻¹(−k₁∘|s|^½ sgn s + v) with
/// v̇ = −k₂∘sgn s makes every channel of s the loop (19.1) with the perturbation
/// DB·w_m. Its state is v, integrated with the plant.
impl<T: Scalar, const M: usize> SlidingModeLaw<T, M> for SuperTwisting<T, M> {
    type State = SVector<T, M>;

    fn initial_state(&self) -> SVector<T, M> {
        SVector::zeros()
    }

    /// u1 = (DB)⁻¹(−k₁∘|s|^½ sgn s + v); zero when DB is singular (a surface the design
    /// rejects).
    #[inline]
    fn input(
        &self,
        s: &SVector<T, M>,
        _xi: &SVector<T, M>,
        db: &SMatrix<T, M, M>,
        v: &SVector<T, M>,
    ) -> SVector<T, M> {
        let channel = self.output(s, v);
        if M == 1 {
            return channel / db[(0, 0)];
        }
        db.try_inverse()
            .map_or_else(SVector::zeros, |inverse| inverse * channel)
    }

    #[inline]
    fn state_rate(&self, s: &SVector<T, M>, _v: &SVector<T, M>) -> SVector<T, M> {
        self.rate(s)
    }

    fn memoryless(&self) -> Option<&SwitchingLaw<T, M>> {
        None
    }

    /// v̇ = −k₂∘sgn s jumps at every crossing of s = 0.
    fn state_rate_jumps(&self) -> bool {
        true
    }
}

/// Levant's classical gains for a perturbation-derivative bound L > 0: k₁ = 1.5√L,
/// k₂ = 1.1L, the default design of docs/method.md §19. They converge in practice but lie
/// just outside the quadratic Lyapunov condition (19.3) (which needs k₂ > 1.17L at
/// k₁ = 1.5√L): [`moreno_osorio`] states that, with the k₂ it would need.
pub fn levant<T: Scalar>(bound: T) -> (T, T) {
    let c = |v: f64| T::from_f64(v).unwrap_or_else(T::one);
    (c(1.5) * bound.sqrt(), c(1.1) * bound)
}

/// The k₂ that (19.3) requires at k₁ for the bound L: the quadratic Lyapunov function of
/// Moreno & Osorio exists iff k₂ exceeds it. For k₁² ≥ 4k₂ the requirement is k₂ > L; for
/// k₁² < 4k₂ it is k₂ > k₁²/8 + 2L²/k₁²; the returned value is the one of the branch that
/// applies to (k₁, k₂).
pub fn required_k2(k1: f64, k2: f64, bound: f64) -> f64 {
    if k1 * k1 >= 4.0 * k2 {
        bound
    } else {
        k1 * k1 / 8.0 + 2.0 * bound * bound / (k1 * k1)
    }
}

/// The Moreno–Osorio condition (19.3) on (k₁, k₂) for the bound L on the derivative of
/// the matched perturbation seen by σ, as a [`Condition`] on k₂.
pub fn moreno_osorio(k1: f64, k2: f64, bound: f64) -> Condition {
    Condition {
        id: "super_twisting_lyapunov".into(),
        statement: format!(
            "k₂ > {} for a quadratic Lyapunov function of the super-twisting loop with \
             |dw/dt| ≤ L = {} at k₁ = {} (Moreno–Osorio; docs/method.md (19.3))",
            if k1 * k1 >= 4.0 * k2 {
                "L".to_string()
            } else {
                "k₁²/8 + 2L²/k₁²".to_string()
            },
            crate::error::readable(bound),
            crate::error::readable(k1)
        ),
        required: required_k2(k1, k2, bound),
        actual: k2,
        fix: Some(format!(
            "no quadratic Lyapunov function proves that the super-twisting loop converges — \
             raise k₂ above {} at this k₁ (docs/method.md (19.3))",
            required_k2(k1, k2, bound)
        )),
    }
}

/// Bounds on the disturbances' derivatives, sup‖ẇ_m‖∞ and sup‖ẇ_u‖∞ (docs/method.md
/// §19); `None` for a disturbance without one (a square wave or a step jumps).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct DisturbanceRates {
    /// sup‖ẇ_m‖∞, the derivative of the matched disturbance.
    pub matched: Option<f64>,
    /// sup‖ẇ_u‖∞, the derivative of the unmatched disturbance.
    pub unmatched: Option<f64>,
}

/// The Lyapunov condition (19.3) for super-twisting on an integral sliding surface
/// (docs/method.md (19.5)), when `function` is the super-twisting law; `None` for the
/// other laws (their conditions are those of §2).
///
/// On the manifold ṡ = u_st + φ with φ = DB·w_m + DB⊥·w_u, so L = ‖DB‖∞·W_ṁ +
/// ‖DB⊥‖∞·W_u̇, taken at its worst over `states` (at time `t`; `region` says which
/// states in words, e.g. "at e = 0"). `matched_rate(x)` is W_ṁ at x: the scenario's
/// bound, or for a plant with a physical disturbance split by
/// [`crate::SplitChannels`] the rate of the total matched disturbance
/// W_ḋ + ‖L_m(x)‖∞·W_u̇. Where DB, DB⊥ or L_m vary with the state, φ̇ also holds their
/// rates times the disturbances, which depend on the motion: L is then taken at frozen
/// matrices, and the statement says so. A disturbance without a bounded derivative is
/// outside the theory: the condition says so and does not hold (NaN requirement). When the
/// file states the `rate_bound` the gains are designed for, a bound below the scenario's
/// L is reported as a second condition that fails.
///
/// # Errors
/// [`Error::Singular`] when DB is singular at one of the states; an error of
/// `matched_rate`.
#[allow(clippy::too_many_arguments)]
pub fn ism_conditions<T, S, const N: usize, const M: usize, const P: usize>(
    function: &crate::sliding::switching::SwitchingFunction<f64>,
    surface: &crate::sliding::surface::IntegralSlidingSurface<T, N, M>,
    system: &S,
    states: &[SVector<T, N>],
    t: T,
    region: &str,
    matched_rate: impl Fn(&SVector<T, N>) -> Result<Option<f64>>,
    rates: DisturbanceRates,
) -> Result<Option<Vec<Condition>>>
where
    T: Scalar,
    S: crate::model::system::AffineSystem<T, N, M, P>,
{
    let crate::sliding::switching::SwitchingFunction::SuperTwisting { k1, k2, rate_bound } =
        *function
    else {
        return Ok(None);
    };
    let row_sum = |m: &[T], rows: usize, cols: usize| {
        (0..rows)
            .map(|r| {
                (0..cols)
                    .map(|c| crate::scalar::to_f64(m[r + c * rows]).abs())
                    .sum::<f64>()
            })
            .fold(0.0, f64::max)
    };
    // The worst L over the states, with its parts, and whether the parts vary.
    let mut worst: Option<(f64, f64, f64, f64)> = None;
    let mut parts_vary = false;
    let mut first_parts: Option<(f64, f64, Option<f64>)> = None;
    let mut covered = true;
    for x in states {
        surface.db_inverse(system, x, t)?;
        let db = row_sum(surface.db(system, x, t).as_slice(), M, M);
        let dbp = row_sum((surface.d * system.unmatched_matrix(x, t)).as_slice(), M, P);
        // A DB⊥ at the rounding level of DB (a surface with D B⊥ = 0 computed in floating
        // point) is zero.
        let dbp = if dbp <= 1e-12 * db { 0.0 } else { dbp };
        let wm = matched_rate(x)?;
        match first_parts {
            None => first_parts = Some((db, dbp, wm)),
            Some(f) => parts_vary |= f != (db, dbp, wm),
        }
        // The unmatched rate matters only where the unmatched channel reaches s.
        let unmatched_part = if dbp > 0.0 {
            rates.unmatched.map(|wu| dbp * wu)
        } else {
            Some(0.0)
        };
        let Some(bound) = wm.zip(unmatched_part).map(|(wm, part)| db * wm + part) else {
            covered = false;
            break;
        };
        if worst.is_none_or(|w| bound > w.0) {
            worst = Some((bound, db, wm.unwrap_or(f64::NAN), dbp));
        }
    }
    let id = "super_twisting_lyapunov";
    let Some((bound, db, wm, dbp)) = worst.filter(|_| covered) else {
        return Ok(Some(vec![Condition {
            id: id.into(),
            statement:
                "super-twisting needs disturbances with a bounded derivative (docs/method.md \
                 §19): a square wave or a step jumps, so no L bounds dw/dt and the theory does \
                 not cover this scenario"
                    .into(),
            required: f64::NAN,
            actual: k2,
            fix: Some(
                "no gains are proven for it — use smooth disturbances (e.g. a sine of the \
                 same amplitude), or a first-order switching law with Γ above their bound"
                    .into(),
            ),
        }]));
    };
    let r = crate::error::readable;
    let mut lyapunov = moreno_osorio(k1, k2, bound);
    let holds = lyapunov.holds();
    lyapunov.statement = format!(
        "{} — L = ‖DB‖∞·W_ṁ + ‖DB⊥‖∞·W_u̇ = {}·{} + {}·{} {region}{}{}",
        lyapunov.statement,
        r(db),
        r(wm),
        r(dbp),
        r(rates.unmatched.unwrap_or(0.0)),
        if parts_vary {
            " (its worst point; DB, DB⊥ or L_m vary with the state here, and L is taken at \
             frozen matrices: their rates along the motion add to dφ/dt and are not bounded \
             by this check)"
        } else {
            ""
        },
        match rate_bound {
            Some(l) if levant(l) == (k1, k2) && !holds => format!(
                "; the gains are Levant's k₁ = 1.5√L, k₂ = 1.1L for rate_bound = {}, which \
                 (19.3) alone does not cover at that L (it needs k₂ > 1.17L)",
                r(l)
            ),
            _ => String::new(),
        }
    );
    let mut conditions = vec![lyapunov];
    if let Some(stated) = rate_bound {
        conditions.push(Condition {
            id: "super_twisting_rate_bound".into(),
            statement: format!(
                "the file's rate_bound = {} bounds the derivative of the perturbation this \
                 scenario's disturbances put on s (L = {} {region}, docs/method.md §19)",
                r(stated),
                r(bound)
            ),
            // rate_bound ≥ L suffices: the strict test of a condition with L less one part
            // in 10¹², so that a bound stated exactly holds.
            required: bound * (1.0 - 1e-12),
            actual: stated,
            fix: Some(format!(
                "the gains are designed for too small an L — raise rate_bound to at least {}",
                r(bound)
            )),
        });
    }
    Ok(Some(conditions))
}

/// The reaching-time bound (19.4) from (σ₀, z₀) = (σ(0), v(0) + w(0)):
/// T = 2 V(ζ₀)^½/(ε λ_min(P)^½) with P the stabilising solution of the Riccati equation
/// (A + ε/2·I)ᵀP + P(A + ε/2·I) + PBBᵀP + L²CᵀC = 0, minimised over decay rates ε up to
/// the largest for which it exists. `None` when (19.3) fails.
pub fn reaching_time_bound(k1: f64, k2: f64, bound: f64, sigma0: f64, z0: f64) -> Option<f64> {
    if !moreno_osorio(k1, k2, bound).holds() {
        return None;
    }
    let solve = |eps: f64| {
        let a = DMatrix::from_row_slice(2, 2, &[-k1 / 2.0 + eps / 2.0, 0.5, -k2, eps / 2.0]);
        let g = DMatrix::from_row_slice(2, 2, &[0.0, 0.0, 0.0, -1.0]);
        let q = DMatrix::from_row_slice(2, 2, &[bound * bound, 0.0, 0.0, 0.0]);
        let p = crate::hinf::care::solve_standard(&a, &g, &q).ok()?.x;
        let eig = nalgebra::SymmetricEigen::try_new(p.clone(), 1e-14, 10_000)?;
        let lmin = eig.eigenvalues.min();
        (lmin > 0.0 && lmin.is_finite()).then_some((p, lmin))
    };
    // The largest feasible ε, by bisection below the decay rate of A (ε/2 < k₁/4 keeps
    // A + ε/2·I Hurwitz when k₁² ≥ 8k₂; in general the equation itself decides).
    let (mut lo, mut hi) = (0.0, k1);
    for _ in 0..60 {
        let mid = 0.5 * (lo + hi);
        if solve(mid).is_some() {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    // The bound at 64 decay rates in (0, ε_max): the smallest is reported.
    let zeta = nalgebra::Vector2::new(sigma0.abs().sqrt() * sgn(sigma0), z0);
    (1..64)
        .filter_map(|i| {
            let eps = lo * f64::from(i) / 64.0;
            let (p, lmin) = solve(eps)?;
            let v0 = zeta.dot(&(nalgebra::Matrix2::from_iterator(p.iter().copied()) * zeta));
            Some(2.0 * v0.sqrt() / (eps * lmin.sqrt()))
        })
        .filter(|t| t.is_finite())
        .reduce(f64::min)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// ‖1/(2s² + k₁s + k₂)‖∞ by a dense frequency sweep: (19.3) is L times it < 1.
    fn swept_peak(k1: f64, k2: f64) -> f64 {
        (0..200_000)
            .map(|i| {
                let w = i as f64 * 1e-4;
                1.0 / ((k2 - 2.0 * w * w).powi(2) + (k1 * w).powi(2)).sqrt()
            })
            .fold(0.0, f64::max)
    }

    #[test]
    fn closed_form_condition_matches_the_swept_bounded_real_test() {
        for (k1, k2, l) in [
            (1.5, 1.1, 1.0),
            (3.0, 4.0, 1.0),
            (3.0, 1.0, 0.9),
            (0.5, 2.0, 0.3),
            (2.0, 1.2, 1.0),
            (6.0, 2.0, 3.0),
        ] {
            let by_sweep = l * swept_peak(k1, k2) < 1.0;
            let c = moreno_osorio(k1, k2, l);
            assert_eq!(c.holds(), by_sweep, "k1 = {k1}, k2 = {k2}, L = {l}: {c}");
        }
        // Levant's choice is outside (19.3): it needs k₂ > 1.17 L at k₁ = 1.5√L.
        let (k1, k2) = levant(2.0);
        assert!(!moreno_osorio(k1, k2, 2.0).holds());
    }

    /// σ̇ = u + w(t), w = 0.8 sin(1.25 t) (|ẇ| ≤ L = 1), integrated with RK4 at a small
    /// step: σ reaches a band of the step's size before the bound (19.4) and stays.
    #[test]
    fn the_loop_converges_within_the_reaching_time_bound() {
        let (k1, k2, l) = (3.0, 4.0, 1.0);
        let st = SuperTwisting::<f64, 1>::new(SVector::from([k1]), SVector::from([k2])).unwrap();
        let w = |t: f64| 0.8 * (1.25 * t).sin();
        let (sigma0, v0) = (1.0, 0.0);
        let bound = reaching_time_bound(k1, k2, l, sigma0, v0 + w(0.0)).unwrap();
        assert!(bound.is_finite() && bound > 0.0);
        let h = 1e-5;
        let f = |t: f64, y: [f64; 2]| {
            let (s, v) = (SVector::from([y[0]]), SVector::from([y[1]]));
            [st.output(&s, &v)[0] + w(t), st.rate(&s)[0]]
        };
        // The last time σ was outside the band |σ| < 10⁻⁶ (σ crosses 0 several times as
        // the trajectory twists in, so the first crossing is not the reaching time).
        let (mut t, mut y, mut last_outside) = (0.0, [sigma0, v0], 0.0);
        while t < bound + 2.0 {
            let k1_ = f(t, y);
            let k2_ = f(
                t + h / 2.0,
                [y[0] + h / 2.0 * k1_[0], y[1] + h / 2.0 * k1_[1]],
            );
            let k3_ = f(
                t + h / 2.0,
                [y[0] + h / 2.0 * k2_[0], y[1] + h / 2.0 * k2_[1]],
            );
            let k4_ = f(t + h, [y[0] + h * k3_[0], y[1] + h * k3_[1]]);
            for i in 0..2 {
                y[i] += h / 6.0 * (k1_[i] + 2.0 * k2_[i] + 2.0 * k3_[i] + k4_[i]);
            }
            t += h;
            if y[0].abs() >= 1e-6 {
                last_outside = t;
            }
        }
        assert!(
            last_outside <= bound,
            "σ left the band at {last_outside}, after the bound {bound}"
        );
        // Second-order sliding: σ and σ̇ = z − k₁|σ|^½ sgn σ both vanish, up to the step.
        let sigma_dot = f(t, y)[0];
        assert!(
            y[0].abs() < 1e-6 && sigma_dot.abs() < 1e-2,
            "σ = {}, σ̇ = {sigma_dot}",
            y[0]
        );
    }

    /// With k₂ < L the perturbation ẇ = L sgn σ (|ẇ| ≤ L) beats the integral term: z
    /// grows without bound and σ does not converge.
    #[test]
    fn it_fails_when_k2_is_below_the_bound() {
        let (k1, k2, l) = (3.0, 0.8, 1.0);
        let st = SuperTwisting::<f64, 1>::new(SVector::from([k1]), SVector::from([k2])).unwrap();
        // The loop in (σ, z): σ̇ = −k₁|σ|^½ sgn σ + z, ż = −k₂ sgn σ + L sgn σ.
        let h = 1e-4;
        let (mut s, mut z) = (0.5, 0.0);
        for _ in 0..200_000 {
            let sigma = SVector::from([s]);
            let ds = st.output(&sigma, &SVector::from([z]))[0];
            let dz = st.rate(&sigma)[0] + l * sgn(s);
            s += h * ds;
            z += h * dz;
        }
        assert!(
            s.abs() > 1.0 && z.abs() > 1.0,
            "σ = {s}, z = {z} after 20 s"
        );
    }

    #[test]
    fn invalid_gains_are_named() {
        let err = SuperTwisting::<f64, 1>::new(SVector::from([-1.0]), SVector::from([1.0]))
            .unwrap_err()
            .to_string();
        assert!(err.contains("switching.k1"), "{err}");
        let err =
            SuperTwisting::<f64, 2>::new(SVector::from([1.0, 1.0]), SVector::from([1.0, f64::NAN]))
                .unwrap_err()
                .to_string();
        assert!(err.contains("switching.k2[1]"), "{err}");
    }
}

//! The FJR tracking controller assembled from the core's generic pieces: backstepping
//! errors, an [`IntegralSlidingSurface`] on the error system, a [`SwitchingLaw`] and a
//! nominal feedback u0 (the nonlinear H∞ law for iSMH, none for Cao–Xu).
//!
//! ```text
//! x   = backstepping errors [32]            u0 = H(x, t)           (t ≥ nominal_from)
//! s   = D(x − x(t0)) − ζ,  ζ̇ = D(f + B u0)  u1 = −Γ φ((DB)ᵀ s)     [9], [10] (E1)
//! τ   = k(θ − q) + k_df x4 + k_pf x3 + J θ̈_d + u0 + u1             [31]
//! ```
//!
//! With [`AntiWindup::AppliedInput`] and a saturating actuator the integral takes the
//! clipped part δ = τ_applied − τ into u0 (docs/method.md §2, (2.7)):
//! ζ̇ = D(f + B(u0 + δ)), so that s keeps measuring the disturbance, not the saturation.

use ismh::{
    Actuator, ControlOutput, Controller, Error, Exogenous, HInfController, IntegralSlidingSurface,
    LinearSystem, Reference, Result, Scalar, SlidingSurface, Switched, SwitchingLaw,
};
use nalgebra::{SMatrix, SVector, Vector1};
use serde::{Deserialize, Serialize};

use crate::backstepping::{Backstepping, DerivativeModel};

/// What the integral of the sliding surface integrates when the actuator clips the
/// input (docs/method.md §2, (2.6)–(2.7)); a scenario's `controller.anti_windup`.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum AntiWindup {
    /// ζ̇ = D(f + B u0), the commanded nominal input of \[9\]: under saturation s also
    /// integrates the clipped part of the input (2.6), and winds up.
    #[default]
    None,
    /// ζ̇ = D(f + B(u0 + δ)) with δ = u_applied − (u0 + u1) the clipped part (2.7): s
    /// measures the disturbance alone, as without a limit. Needs a saturating actuator
    /// (`actuator.saturate = true` with `actuator.limit`).
    AppliedInput,
}

/// A sliding-mode tracking controller for the flexible-joint robot, generic over the
/// reference `R` and the nominal feedback `H`.
///
/// Read-only once assembled: the parts are reached through accessors, and the linear
/// algebra derived from them is formed once by [`FjrSlidingController::new`], so it
/// cannot go stale. What belongs to a run — the initial error x(t0) anchoring the surface
/// and the integral ζ — is the simulator's ([`Controller::start`]; docs/method.md §2, §4).
#[derive(Clone, Debug)]
pub struct FjrSlidingController<T: Scalar, R, H> {
    name: String,
    backstepping: Backstepping<T>,
    surface: IntegralSlidingSurface<T, 4, 1>,
    switching: SwitchingLaw<T, 1>,
    nominal: H,
    nominal_from: Option<T>,
    reference: R,
    /// The saturating actuator whose clipped part the surface integral takes into u0
    /// ([`AntiWindup::AppliedInput`]); `None` for the integral of \[9\] as printed.
    anti_windup: Option<Actuator<T>>,
    /// The linear algebra of u0, ξ and ζ̇ on the error system, formed from the parts
    /// by [`FjrSlidingController::new`].
    compiled: Compiled<T>,
}

/// What the error system being linear and time-invariant (\[35\]–\[36\]) lets the
/// controller form once instead of at every evaluation.
#[derive(Clone, Copy, Debug)]
struct Compiled<T: Scalar> {
    /// The error system as stored matrices (A, B, B⊥).
    linear: LinearSystem<T, 4, 1, 1>,
    /// K with u0 = K x, when the nominal feedback is linear on it.
    gain: Option<SMatrix<T, 1, 4>>,
    /// DA: ζ̇ = DA x + DB u0 \[9\].
    da: SMatrix<T, 1, 4>,
    /// DB: ξ = (DB)ᵀ s \[10\].
    db: SMatrix<T, 1, 1>,
}

impl<T: Scalar> Compiled<T> {
    fn new<H: HInfController<T, 4, 1>>(
        backstepping: &Backstepping<T>,
        surface: &IntegralSlidingSurface<T, 4, 1>,
        nominal: &H,
    ) -> Self {
        let linear = backstepping.error_system.linear();
        let (da, db) = surface.projections(&linear);
        Compiled {
            gain: nominal.linear_gain(&linear),
            linear,
            da,
            db,
        }
    }
}

impl<T: Scalar, R, H: HInfController<T, 4, 1>> FjrSlidingController<T, R, H> {
    /// Assembles the controller from its parts: the backstepping errors and nominal
    /// torque, the integral sliding surface on the error system, the switching law u1,
    /// the nominal feedback u0 — applied only for t ≥ `nominal_from` when that is set
    /// (Figure 7 switches the H∞ term on at 2.5 s) — and the link reference q_d.
    pub fn new(
        name: impl Into<String>,
        backstepping: Backstepping<T>,
        surface: IntegralSlidingSurface<T, 4, 1>,
        switching: SwitchingLaw<T, 1>,
        nominal: H,
        nominal_from: Option<T>,
        reference: R,
    ) -> Self {
        FjrSlidingController {
            name: name.into(),
            compiled: Compiled::new(&backstepping, &surface, &nominal),
            backstepping,
            surface,
            switching,
            nominal,
            nominal_from,
            reference,
            anti_windup: None,
        }
    }

    /// The same controller with the surface integral chosen by `anti_windup` for the
    /// plant's `actuator` (docs/method.md §2, (2.7)).
    ///
    /// # Errors
    /// [`Error::Config`] for [`AntiWindup::AppliedInput`] with an actuator that does not
    /// saturate: nothing is clipped, so there is nothing to wind up.
    pub fn with_anti_windup(
        mut self,
        anti_windup: AntiWindup,
        actuator: &Actuator<T>,
    ) -> Result<Self> {
        self.anti_windup = match anti_windup {
            AntiWindup::None => None,
            AntiWindup::AppliedInput => {
                if !(actuator.saturate && actuator.limit.is_some()) {
                    return Err(Error::Config(
                        "controller.anti_windup = \"applied_input\" needs a saturating \
                         actuator: set actuator.saturate = true and actuator.limit, or drop \
                         anti_windup (docs/method.md §2)"
                            .into(),
                    ));
                }
                Some(actuator.clone())
            }
        };
        Ok(self)
    }
}

impl<T: Scalar, R, H> FjrSlidingController<T, R, H> {
    /// Name used in files and tables.
    pub fn name(&self) -> &str {
        &self.name
    }

    /// Backstepping errors and nominal torque.
    pub fn backstepping(&self) -> &Backstepping<T> {
        &self.backstepping
    }

    /// The integral sliding surface on the error system.
    pub fn surface(&self) -> &IntegralSlidingSurface<T, 4, 1> {
        &self.surface
    }

    /// The switching law u1.
    pub fn switching(&self) -> &SwitchingLaw<T, 1> {
        &self.switching
    }

    /// The nominal feedback u0.
    pub fn nominal(&self) -> &H {
        &self.nominal
    }

    /// From when u0 is applied (always when `None`).
    pub fn nominal_from(&self) -> Option<T> {
        self.nominal_from
    }

    /// The link reference q_d.
    pub fn reference(&self) -> &R {
        &self.reference
    }

    /// The saturating actuator the surface integral accounts for, if any
    /// ([`Self::with_anti_windup`]).
    pub fn anti_windup(&self) -> Option<&Actuator<T>> {
        self.anti_windup.as_ref()
    }
}

impl<T, R, H> FjrSlidingController<T, R, H>
where
    T: Scalar,
    R: Reference<T>,
    H: HInfController<T, 4, 1>,
{
    /// The control, the rate of ζ and the law's argument ψ; u1 from the law unless given
    /// (docs/method.md §17.1).
    #[allow(clippy::too_many_arguments)]
    #[inline(always)]
    fn parts(
        &self,
        x0: &SVector<T, 4>,
        t: T,
        jet: &[T; 5],
        x: &SVector<T, 4>,
        state: &SVector<T, 1>,
        exo: &Exogenous<T, 1, 1>,
        given: Option<&SVector<T, 1>>,
    ) -> (ControlOutput<T, 4, 1>, SVector<T, 1>, SVector<T, 1>) {
        let e = self
            .backstepping
            .errors(x, jet, exo.unmatched[0], exo.unmatched_rate[0]);
        let c = &self.compiled;
        let u0: SVector<T, 1> = if self.nominal_from.is_none_or(|t_on| t >= t_on) {
            match &c.gain {
                Some(k) => k * e.x,
                None => self.nominal.control(&c.linear, &e.x, t),
            }
        } else {
            SVector::zeros()
        };
        let s = self.surface.value(x0, &e.x, state);
        let xi = c.db.transpose() * s;
        let u1 = match given {
            Some(u1) => *u1,
            None => self.switching.apply(&xi, &s),
        };
        let tau = self.backstepping.nominal_torque(x, &e) + u0[0] + u1[0];
        let rate = match &self.anti_windup {
            None => c.da * e.x + c.db * u0,
            Some(actuator) => {
                // δ = τ_applied − τ, the part the actuator clips (2.7).
                let requested = Vector1::new(tau);
                let (applied, _) = actuator.apply(&requested);
                c.da * e.x + c.db * (u0 + (applied - requested))
            }
        };
        (
            ControlOutput {
                input: Vector1::new(tau),
                nominal: u0,
                switching: u1,
                sliding: s,
                error: e.x,
                reference: jet[0],
            },
            rate,
            self.switching.argument(&xi, &s),
        )
    }
}

impl<T, R, H> Controller<T, 4, 1, 1> for FjrSlidingController<T, R, H>
where
    T: Scalar,
    R: Reference<T>,
    H: HInfController<T, 4, 1>,
{
    type State = SVector<T, 1>;
    /// The initial tracking error x(t0) the surface is anchored at.
    type Context = SVector<T, 4>;
    /// The reference jet (q_d, q̇_d, q̈_d, q_d⁽³⁾, q_d⁽⁴⁾).
    type TimeTerms = [T; 5];

    fn name(&self) -> &str {
        &self.name
    }

    #[inline(always)]
    fn time_terms(&self, t: T) -> [T; 5] {
        self.reference.jet(t)
    }

    fn start(
        &self,
        t0: T,
        x0: &SVector<T, 4>,
        exo: &Exogenous<T, 1, 1>,
    ) -> (SVector<T, 4>, Self::State) {
        let jet = self.time_terms(t0);
        let e = self
            .backstepping
            .errors(x0, &jet, exo.unmatched[0], exo.unmatched_rate[0]);
        (e.x, SVector::zeros())
    }

    /// The control at (t, X) with surface integral ζ = `state`, in the run that started
    /// at the error `x0` = x(t0).
    #[inline(always)]
    fn evaluate_with(
        &self,
        x0: &SVector<T, 4>,
        t: T,
        jet: &[T; 5],
        x: &SVector<T, 4>,
        state: &Self::State,
        exo: &Exogenous<T, 1, 1>,
    ) -> (ControlOutput<T, 4, 1>, Self::State) {
        let (out, rate, _) = self.parts(x0, t, jet, x, state, exo, None);
        (out, rate)
    }

    fn switching_law(&self) -> Option<&SwitchingLaw<T, 1>> {
        Some(&self.switching)
    }

    fn switched(
        &self,
        x0: &SVector<T, 4>,
        t: T,
        jet: &[T; 5],
        x: &SVector<T, 4>,
        state: &Self::State,
        exo: &Exogenous<T, 1, 1>,
        u1: &SVector<T, 1>,
    ) -> Option<Switched<T, 4, 1, Self::State>> {
        let (output, rate, argument) = self.parts(x0, t, jet, x, state, exo, Some(u1));
        Some(Switched {
            output,
            rate,
            argument,
        })
    }

    fn next_jump(&self, t: T) -> Option<T> {
        self.nominal_from.filter(|&t_on| t_on > t)
    }

    fn reads_unmatched_rate(&self) -> bool {
        self.backstepping.derivatives == DerivativeModel::Exact
    }

    fn reference_name(&self) -> String {
        "q_d".into()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{CaoXuFjrParams, IsmhFjrParams};
    use ismh::{AffineSystem, SineReference};
    use nalgebra::Vector4;

    /// The stored matrices and gains give what the generic parts give on the error system
    /// itself (with its divisions by m and J): u0 = −½Bᵀ∇V, ξ = (DB)ᵀs, ζ̇ = D(f + B u0).
    #[test]
    fn compiled_algebra_agrees_with_the_generic_parts() {
        let c = IsmhFjrParams::<f64>::paper_sim1()
            .build(SineReference::paper())
            .unwrap();
        let exo = Exogenous {
            matched: Vector1::new(1.0),
            unmatched: Vector1::new(0.3),
            unmatched_rate: Vector1::new(-0.2),
        };
        let (x0, _) = c.start(0.0, &Vector4::new(0.1, 0.0, -0.1, 0.2), &exo);
        let system = c.backstepping().error_system;
        let lin = system.linear();
        for x in [
            Vector4::new(0.3, -0.2, 0.1, 0.5),
            Vector4::new(-1.0, 2.0, 0.7, -3.0),
        ] {
            assert!((lin.drift(&x, 0.0) - system.drift(&x, 0.0)).amax() < 1e-12);
        }
        for (t, x, zeta) in [
            (0.0, Vector4::new(0.0, 0.0, 0.0, 0.0), 0.0),
            (0.7, Vector4::new(0.2, -0.5, 0.4, 1.5), 0.03),
            (2.9, Vector4::new(-0.4, 1.1, -0.9, -2.0), -0.2),
        ] {
            let (out, rate) = c.evaluate(&x0, t, &x, &Vector1::new(zeta), &exo);
            // The contract of the time terms: evaluate_with(t, time_terms(t)) = evaluate(t).
            let jet = c.time_terms(t);
            assert_eq!(jet, c.reference().jet(t));
            let with = c.evaluate_with(&x0, t, &jet, &x, &Vector1::new(zeta), &exo);
            assert_eq!(with, (out, rate), "evaluate_with at t = {t}");
            let e = out.error;
            let u0: SVector<f64, 1> = c.nominal().control(&system, &e, t);
            let s = c.surface().value(&x0, &e, &Vector1::new(zeta));
            let xi = c.surface().switching_direction(&system, &e, t, &s);
            let rate_generic = c.surface().integral_rate(&system, &e, t, &u0);
            let scale = 1.0 + u0[0].abs() + rate_generic[0].abs();
            assert!((out.nominal - u0).amax() <= 1e-13 * scale, "u0 at t = {t}");
            assert!(
                (rate - rate_generic).amax() <= 1e-13 * scale,
                "ζ̇ at t = {t}"
            );
            assert_eq!(out.switching, c.switching().apply(&xi, &s), "u1 at t = {t}");
        }
        // Cao–Xu has no nominal feedback: u0 = 0 everywhere.
        let cx = CaoXuFjrParams::<f64>::paper_sim1()
            .build(SineReference::paper())
            .unwrap();
        let (out, _) = cx.evaluate(
            &Vector4::zeros(),
            0.4,
            &Vector4::new(0.2, 0.1, 0.0, 0.3),
            &Vector1::new(0.0),
            &exo,
        );
        assert_eq!(out.nominal, Vector1::new(0.0));
    }

    /// The anti-windup integral (2.7) is the integral of [9] plus DB·δ, δ the part the
    /// actuator clips: identical where nothing is clipped, and refused for an actuator
    /// that never clips.
    #[test]
    fn anti_windup_adds_the_clipped_part_to_the_integral() {
        use ismh_plants::flexible_joint::motor_actuator;
        let plain = IsmhFjrParams::<f64>::paper_sim1()
            .build(SineReference::paper())
            .unwrap();
        let limited = motor_actuator(0.119, 100.0, Some(10.0), true);
        let aw = plain
            .clone()
            .with_anti_windup(AntiWindup::AppliedInput, &limited)
            .unwrap();
        let exo = Exogenous {
            matched: Vector1::new(1.0),
            unmatched: Vector1::new(0.3),
            unmatched_rate: Vector1::new(0.0),
        };
        let x0 = Vector4::zeros();
        let zeta = Vector1::new(0.01);
        let db = plain
            .surface()
            .db(&plain.backstepping().error_system, &x0, 0.0);
        let tau_max = 10.0 * 11.9;
        let mut clipped = 0;
        for x in [
            Vector4::new(0.001, 0.0, 0.0, 0.0),
            Vector4::new(0.3, -0.2, 0.1, 0.5),
            Vector4::new(-1.0, 2.0, 0.7, -3.0),
        ] {
            let (out, rate) = plain.evaluate(&x0, 0.7, &x, &zeta, &exo);
            let (out_aw, rate_aw) = aw.evaluate(&x0, 0.7, &x, &zeta, &exo);
            assert_eq!(out, out_aw, "the control itself does not change");
            let tau = out.input[0];
            let delta = tau.clamp(-tau_max, tau_max) - tau;
            if delta == 0.0 {
                assert_eq!(rate, rate_aw, "nothing clipped: (2.7) is (2.1)");
            } else {
                clipped += 1;
                let expected = rate[0] + db[(0, 0)] * delta;
                assert!((rate_aw[0] - expected).abs() <= 1e-9 * expected.abs().max(1.0));
            }
        }
        assert!(clipped > 0, "a state far from the reference saturates");
        let unlimited = motor_actuator(0.119, 100.0, Some(10.0), false);
        let e = plain
            .clone()
            .with_anti_windup(AntiWindup::AppliedInput, &unlimited)
            .unwrap_err()
            .to_string();
        assert!(e.contains("actuator.saturate = true"), "{e}");
        assert!(plain
            .with_anti_windup(AntiWindup::None, &unlimited)
            .unwrap()
            .anti_windup()
            .is_none());
    }

    /// The run's state is not in the controller: one built controller serves two runs at
    /// once, each with s(t0) = 0 at its own start (docs/method.md §2 \[9\]).
    #[test]
    fn one_controller_serves_runs_from_different_starts() {
        let c = IsmhFjrParams::<f64>::paper_sim1()
            .build(SineReference::paper())
            .unwrap();
        let exo = Exogenous {
            matched: Vector1::new(0.5),
            unmatched: Vector1::new(0.3),
            unmatched_rate: Vector1::new(-0.2),
        };
        let (xa, xb) = (
            Vector4::new(0.1, 0.0, -0.1, 0.2),
            Vector4::new(-0.4, 0.3, 0.2, -1.0),
        );
        let (ca, za) = c.start(0.0, &xa, &exo);
        let (cb, zb) = c.start(0.0, &xb, &exo);
        assert_ne!(ca, cb);
        let (a, _) = c.evaluate(&ca, 0.0, &xa, &za, &exo);
        let (b, _) = c.evaluate(&cb, 0.0, &xb, &zb, &exo);
        assert_eq!((a.sliding[0], b.sliding[0]), (0.0, 0.0));
        // Run A's s away from its start is D(x − x(t0)) − ζ with its own x(t0).
        let (a2, _) = c.evaluate(&ca, 0.0, &xb, &za, &exo);
        assert_eq!(a2.sliding, c.surface().d * (b.error - ca));
    }
}

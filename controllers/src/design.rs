//! The way to make an ISM + H∞ controller for a plant of your own: a builder from the
//! H∞ weights, the level γ and the switching gain Γ (docs/method.md §18, steps 1–4).
//!
//! * [`IsmHinfBuilder::regulator`] regulates any [`AffineSystem`] to a set point x* with
//!   holding input u* and an optional pre-feedback u = u* − K e + v (the
//!   [`PreFeedbackSystem`]);
//! * [`IsmHinfBuilder::tracking`] wraps a nominal tracking law of your own
//!   ([`TrackingLaw`]: error coordinates, a nominal input, a reference).
//!
//! Either way the builder linearises the error system at e = 0 (the plant's own
//! linearisation when given, else central differences), takes the surface
//! D = B_e(0)⁺ = (B_eᵀB_e)⁻¹B_eᵀ unless told otherwise (so D B⊥ vanishes where B⊥ ⟂ B,
//! and the unmatched disturbance is not amplified on the manifold), solves the H∞
//! Riccati equation with penalty F + δI at level γ — refusing a γ its design does not
//! certifiably achieve (docs/method.md §11) — and assembles the controller with the
//! storage V = eᵀXe, u0 = −½B_eᵀ∇V, and the certificate of that design
//! ([`RegulatorCertificate`]). [`Assembled::gain_conditions`] states the ISM condition
//! Γ > W_m + ‖(DB)⁻¹DB⊥‖∞ W_u (docs/method.md §2) at the states you name.
//!
//! # Example: the inverted pendulum on its upright
//!
//! ```
//! use ismh::{AffineSystem, Controller, Exogenous};
//! use ismh_controllers::design::IsmHinfBuilder;
//! use nalgebra::{SMatrix, SVector, Vector1, Vector2};
//!
//! /// θ̈ = sin θ + u + w_m, with a disturbance torque w_u on θ̇'s companion state.
//! #[derive(Clone, Copy, Debug)]
//! struct Pendulum;
//! impl AffineSystem<f64, 2, 1, 1> for Pendulum {
//!     fn drift(&self, x: &SVector<f64, 2>, _: f64) -> SVector<f64, 2> {
//!         Vector2::new(x[1], x[0].sin())
//!     }
//!     fn input_matrix(&self, _: &SVector<f64, 2>, _: f64) -> SMatrix<f64, 2, 1> {
//!         Vector2::new(0.0, 1.0)
//!     }
//!     fn unmatched_matrix(&self, _: &SVector<f64, 2>, _: f64) -> SMatrix<f64, 2, 1> {
//!         Vector2::new(1.0, 0.0)
//!     }
//! }
//! let assembled = IsmHinfBuilder::regulator("pendulum_ismh", Pendulum)
//!     .gamma(5.0)
//!     .switching_gain(1.5)
//!     .build()?;
//! // γ is above the best level the weights allow, and the design proves it:
//! assert!(assembled.design.problem.optimal_gamma(1e-6)?.feasible < 5.0);
//! // Γ = 1.5 beats |w_m| ≤ 1 and |w_u| ≤ 0.1 at the upright (D B⊥ = 0 there):
//! let conditions = assembled.gain_conditions(1.0, 0.1, &[SVector::zeros()])?;
//! assert!(conditions.iter().all(|c| c.holds()));
//! let controller = &assembled.controller;
//! let exo = Exogenous { matched: Vector1::zeros(), unmatched: Vector1::zeros(),
//!                       unmatched_rate: Vector1::zeros() };
//! let (e0, zeta) = controller.start(0.0, &Vector2::new(0.1, 0.0), &exo);
//! let (out, _) = controller.evaluate(&e0, 0.0, &Vector2::new(0.1, 0.0), &zeta, &exo);
//! assert!(out.input[0] < 0.0); // pushes the pendulum back to the upright
//! # Ok::<(), ismh::Error>(())
//! ```

use ismh::model::linearize::Linearization;
use ismh::{
    Actuator, AffineSystem, Condition, Error, IntegralSlidingSurface, Result, SwitchingFunction,
    SwitchingLaw,
};
use nalgebra::{SMatrix, SVector};

use crate::regulator::{assemble, Assembled, HinfWeights, PreFeedbackSystem};
use crate::sliding::AntiWindup;
use crate::tracking::TrackingLaw;

pub use crate::regulator::RegulatorCertificate;

/// What the builder makes: a set-point regulator of the plant `S`.
#[derive(Clone, Debug)]
pub struct Regulation<S, const N: usize, const M: usize, const P: usize> {
    system: PreFeedbackSystem<f64, S, N, M>,
    plant_linearization: Option<Linearization<f64, N, M, P>>,
}

/// What the builder makes: a tracking controller around the law `L`.
#[derive(Clone, Debug)]
pub struct Tracking<L> {
    law: L,
}

/// Builds an ISM + H∞ controller (module docs). Start from
/// [`IsmHinfBuilder::regulator`] or [`IsmHinfBuilder::tracking`]; the level
/// [`IsmHinfBuilder::gamma`] and the switching gain are required, the rest has
/// defaults: W = CᵀC = I, F = 10⁻²I, δ = 10⁻², D = B_e(0)⁺, the sign law.
#[derive(Clone, Debug)]
pub struct IsmHinfBuilder<K, const N: usize, const M: usize, const P: usize> {
    name: String,
    kind: K,
    surface: Option<SMatrix<f64, M, N>>,
    output_weight: SMatrix<f64, N, N>,
    penalty: SMatrix<f64, N, N>,
    margin: f64,
    gamma: Option<f64>,
    switching: Option<SwitchingLaw<f64, M>>,
    switching_gain: Option<f64>,
    nominal_from: Option<f64>,
    anti_windup: Option<Actuator<f64>>,
    time: f64,
}

impl<K, const N: usize, const M: usize, const P: usize> IsmHinfBuilder<K, N, M, P> {
    fn with_kind(name: &str, kind: K) -> Self {
        IsmHinfBuilder {
            name: name.into(),
            kind,
            surface: None,
            output_weight: SMatrix::identity(),
            penalty: SMatrix::identity() * 1e-2,
            margin: 1e-2,
            gamma: None,
            switching: None,
            switching_gain: None,
            nominal_from: None,
            anti_windup: None,
            time: 0.0,
        }
    }

    /// The surface matrix D (default B_e(0)⁺; DB must be nonsingular).
    pub fn surface(mut self, d: SMatrix<f64, M, N>) -> Self {
        self.surface = Some(d);
        self
    }

    /// W = CᵀC of the performance output, ‖h1(e)‖² = eᵀWe (default I).
    pub fn output_weight(mut self, w: SMatrix<f64, N, N>) -> Self {
        self.output_weight = w;
        self
    }

    /// W = diag(w): one weight per error coordinate.
    pub fn state_weights(self, w: [f64; N]) -> Self {
        self.output_weight(SMatrix::from_diagonal(&SVector::from(w)))
    }

    /// The penalty F of the HJI inequality (default 10⁻²I).
    pub fn penalty(mut self, f: SMatrix<f64, N, N>) -> Self {
        self.penalty = f;
        self
    }

    /// The margin δ ≥ 0 designed in: the Riccati equation uses F + δI, so that the HJI
    /// holds strictly, by δ‖e‖², on the linearisation (default 10⁻²).
    pub fn margin(mut self, delta: f64) -> Self {
        self.margin = delta;
        self
    }

    /// All the H∞ weights at once (W, F, δ, γ).
    pub fn weights(mut self, weights: HinfWeights<N>) -> Self {
        self.output_weight = weights.output_weight;
        self.penalty = weights.penalty;
        self.margin = weights.margin;
        self.gamma = Some(weights.gamma);
        self
    }

    /// The attenuation level γ (required; above γ*, which
    /// [`HinfRiccatiProblem::optimal_gamma`](ismh::hinf::riccati::HinfRiccatiProblem::optimal_gamma)
    /// computes — the error of a γ below it names γ*).
    pub fn gamma(mut self, gamma: f64) -> Self {
        self.gamma = Some(gamma);
        self
    }

    /// The switching gain Γ with the sign law u1 = −Γ sgn((DB)ᵀs) (docs/method.md §2, E1).
    pub fn switching_gain(mut self, gain: f64) -> Self {
        self.switching_gain = Some(gain);
        self.switching = None;
        self
    }

    /// The switching law u1 = −Γ φ(ψ) in full (gain per channel, shape).
    pub fn switching(mut self, law: SwitchingLaw<f64, M>) -> Self {
        self.switching = Some(law);
        self.switching_gain = None;
        self
    }

    /// Apply u0 only from t_on on (the simulator lands on t_on exactly).
    pub fn nominal_from(mut self, t_on: f64) -> Self {
        self.nominal_from = Some(t_on);
        self
    }

    /// Integrate the clipped part of the input into the surface integral for this
    /// saturating actuator ([`AntiWindup::AppliedInput`], docs/method.md (2.7)).
    pub fn anti_windup(mut self, actuator: Actuator<f64>) -> Self {
        self.anti_windup = Some(actuator);
        self
    }

    /// The time at which the error system is linearised (default 0).
    pub fn linearise_at_time(mut self, t: f64) -> Self {
        self.time = t;
        self
    }

    fn weights_checked(&self) -> Result<HinfWeights<N>> {
        let gamma = self.gamma.ok_or_else(|| {
            Error::Config(format!(
                "controller `{}`: no attenuation level: call .gamma(γ) with γ above γ* \
                 (HinfRiccatiProblem::optimal_gamma computes γ*)",
                self.name
            ))
        })?;
        ismh::error::require_positive("gamma", gamma)?;
        ismh::error::require_non_negative("margin", self.margin)?;
        for (name, m) in [
            ("output_weight", &self.output_weight),
            ("penalty", &self.penalty),
        ] {
            for (i, v) in m.iter().enumerate() {
                ismh::error::require_finite(&format!("{name}[{i}]"), *v)?;
            }
        }
        Ok(HinfWeights {
            output_weight: self.output_weight,
            penalty: self.penalty,
            margin: self.margin,
            gamma,
        })
    }

    fn switching_checked(&self) -> Result<SwitchingLaw<f64, M>> {
        match (&self.switching, self.switching_gain) {
            (Some(law), _) => SwitchingLaw::diagonal(law.gain, law.function),
            (None, Some(gain)) => SwitchingLaw::new(gain, SwitchingFunction::Sign),
            (None, None) => Err(Error::Config(format!(
                "controller `{}`: no switching gain: call .switching_gain(Γ) with Γ above \
                 the matched-disturbance bound (Assembled::gain_conditions states it)",
                self.name
            ))),
        }
    }

    /// D: the given surface, or B_e(0)⁺ of the error system.
    fn surface_for<E>(&self, system: &E) -> Result<IntegralSlidingSurface<f64, N, M>>
    where
        E: AffineSystem<f64, N, M, P>,
    {
        let d = match self.surface {
            Some(d) => {
                for (i, v) in d.iter().enumerate() {
                    ismh::error::require_finite(&format!("surface[{i}]"), *v)?;
                }
                d
            }
            None => {
                let b = system.input_matrix(&SVector::zeros(), self.time);
                let gram = b.transpose() * b;
                let inverse = gram.try_inverse().ok_or_else(|| {
                    Error::Config(format!(
                        "controller `{}`: BᵀB is singular at the set point, so the default \
                         surface D = B⁺ is not defined: give the surface matrix D with DB \
                         nonsingular",
                        self.name
                    ))
                })?;
                inverse * b.transpose()
            }
        };
        let surface = IntegralSlidingSurface::new(d);
        surface.db_inverse(system, &SVector::zeros(), self.time)?;
        Ok(surface)
    }
}

/// The run-time options of the builder applied to the assembled controller.
fn finish<L, E, const N: usize, const M: usize, const P: usize>(
    mut assembled: Assembled<L, E, N, M, P>,
    nominal_from: Option<f64>,
    anti_windup: Option<&Actuator<f64>>,
) -> Result<Assembled<L, E, N, M, P>>
where
    L: TrackingLaw<f64, N, M, P>,
{
    let mut controller = assembled.controller.with_nominal_from(nominal_from);
    if let Some(actuator) = anti_windup {
        controller = controller.with_anti_windup(AntiWindup::AppliedInput, actuator)?;
    }
    assembled.controller = controller;
    Ok(assembled)
}

impl<S, const N: usize, const M: usize, const P: usize>
    IsmHinfBuilder<Regulation<S, N, M, P>, N, M, P>
where
    S: AffineSystem<f64, N, M, P> + Copy,
{
    /// A set-point regulator `name` for `plant`: by default to x* = 0 with u* = 0 and no
    /// pre-feedback.
    pub fn regulator(name: &str, plant: S) -> Self {
        let system = PreFeedbackSystem {
            plant,
            setpoint: SVector::zeros(),
            input_offset: SVector::zeros(),
            gain: SMatrix::zeros(),
        };
        Self::with_kind(
            name,
            Regulation {
                system,
                plant_linearization: None,
            },
        )
    }

    /// The set point x* (default 0).
    pub fn setpoint(mut self, x: SVector<f64, N>) -> Self {
        self.kind.system.setpoint = x;
        self
    }

    /// The holding input u* at the set point (default 0): f(x*) + B(x*)u* = 0 for an
    /// equilibrium.
    pub fn holding_input(mut self, u: SVector<f64, M>) -> Self {
        self.kind.system.input_offset = u;
        self
    }

    /// A static pre-feedback u = u* − K e + v (e.g. a PD law that makes the linearisation
    /// stabilisable with a better-conditioned Riccati equation; default K = 0).
    pub fn pre_feedback(mut self, gain: SMatrix<f64, M, N>) -> Self {
        self.kind.system.gain = gain;
        self
    }

    /// The plant's own linearisation at (x*, u*) (e.g. [`Linearization::analytic`]);
    /// default: central differences of the plant.
    pub fn plant_linearization(mut self, linearization: Linearization<f64, N, M, P>) -> Self {
        self.kind.plant_linearization = Some(linearization);
        self
    }

    /// Designs and assembles the regulator with its certificate.
    ///
    /// # Errors
    /// A missing γ or Γ, invalid weights, DB singular, a γ below γ* or one its design
    /// does not certifiably achieve (`hinf.gamma`), a plant linearisation taken elsewhere
    /// than (x*, u*).
    pub fn build(self) -> Result<Assembled<PreFeedbackSystem<f64, S, N, M>, S, N, M, P>> {
        let system = self.kind.system;
        let weights = self.weights_checked()?;
        let switching = self.switching_checked()?;
        let surface = self.surface_for(&system)?;
        let linearization = match &self.kind.plant_linearization {
            Some(given) => *given,
            None => Linearization::numerical(
                &system.plant,
                &system.setpoint,
                &system.input_offset,
                self.time,
            )?,
        };
        let assembled = assemble(
            &self.name,
            system,
            system,
            &linearization,
            surface,
            &weights,
            switching,
        )?;
        finish(assembled, self.nominal_from, self.anti_windup.as_ref())
    }
}

impl<L, const N: usize, const M: usize, const P: usize> IsmHinfBuilder<Tracking<L>, N, M, P>
where
    L: TrackingLaw<f64, N, M, P>,
    L::ErrorSystem: Copy,
{
    /// A tracking controller `name` around the nominal law `law`.
    pub fn tracking(name: &str, law: L) -> Self {
        Self::with_kind(name, Tracking { law })
    }

    /// Designs and assembles the tracking controller with its certificate; the storage
    /// is designed on the error system's linearisation at e = 0 (its matrices when
    /// [`TrackingLaw::linear_error_system`] gives them, else central differences).
    ///
    /// # Errors
    /// As [`IsmHinfBuilder::build`] for the regulator.
    pub fn build(self) -> Result<Assembled<L, L::ErrorSystem, N, M, P>> {
        let errors = *self.kind.law.error_system();
        let system = PreFeedbackSystem {
            plant: errors,
            setpoint: SVector::zeros(),
            input_offset: SVector::zeros(),
            gain: SMatrix::zeros(),
        };
        let weights = self.weights_checked()?;
        let switching = self.switching_checked()?;
        let surface = self.surface_for(&system)?;
        let zero = SVector::<f64, N>::zeros();
        let linearization = match self.kind.law.linear_error_system() {
            Some(linear) => Linearization {
                state: zero,
                input: SVector::zeros(),
                t: self.time,
                a: linear.a,
                b: linear.b,
                b_perp: linear.b_perp,
                equilibrium_residual: 0.0,
            },
            None => Linearization::numerical(&errors, &zero, &SVector::zeros(), self.time)?,
        };
        let IsmHinfBuilder {
            name,
            kind: Tracking { law },
            nominal_from,
            anti_windup,
            ..
        } = self;
        let assembled = assemble(
            &name,
            law,
            system,
            &linearization,
            surface,
            &weights,
            switching,
        )?;
        finish(assembled, nominal_from, anti_windup.as_ref())
    }
}

impl<L, E, const N: usize, const M: usize, const P: usize> Assembled<L, E, N, M, P>
where
    E: AffineSystem<f64, N, M, P>,
{
    /// The ISM gain condition Γ > W_m + ‖(DB)⁻¹DB⊥‖∞ W_u (docs/method.md §2) for
    /// |w_m| ≤ `w_m`, |w_u| ≤ `w_u`, evaluated at each plant state of `states` (the
    /// bound depends on the state through B and B⊥); the smallest switching gain is
    /// compared.
    ///
    /// # Errors
    /// DB singular at one of the states.
    pub fn gain_conditions(
        &self,
        w_m: f64,
        w_u: f64,
        states: &[SVector<f64, N>],
    ) -> Result<Vec<Condition>> {
        let system = &self.certificate.system;
        let gain = self.controller.switching().gain.min();
        states
            .iter()
            .map(|x| {
                let e = x - system.setpoint;
                let bound = self
                    .certificate
                    .surface
                    .gain_bounds(system, &e, 0.0, w_m, w_u)?;
                Ok(Condition {
                    id: "ism_gain_exact".into(),
                    statement: format!(
                        "Γ > W_m + ‖(DB)⁻¹DB⊥‖∞·W_u at x = ({}) (docs/method.md §2)",
                        x.iter()
                            .map(|v| ismh::error::readable(*v))
                            .collect::<Vec<_>>()
                            .join(", ")
                    ),
                    required: bound.exact,
                    actual: gain,
                    fix: None,
                })
            })
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::backstepping::{Backstepping, BacksteppingGains, DerivativeModel, FjrErrorSystem};
    use crate::sliding::ReferenceBackstepping;
    use ismh::hinf::norm::frequency_sweep;
    use ismh::{Controller, Exogenous, LinearSystem, SineReference};
    use ismh_plants::FjrParameters;
    use nalgebra::{DMatrix, Matrix2, SVector, Vector1, Vector2, Vector4};

    /// ẋ1 = x2 + w_u, ẋ2 = u + w_m: B = (0, 1) ⟂ B⊥ = (1, 0).
    #[derive(Clone, Copy, Debug)]
    struct DoubleIntegrator;
    impl AffineSystem<f64, 2, 1, 1> for DoubleIntegrator {
        fn drift(&self, x: &SVector<f64, 2>, _: f64) -> SVector<f64, 2> {
            Vector2::new(x[1], 0.0)
        }
        fn input_matrix(&self, _: &SVector<f64, 2>, _: f64) -> SMatrix<f64, 2, 1> {
            Vector2::new(0.0, 1.0)
        }
        fn unmatched_matrix(&self, _: &SVector<f64, 2>, _: f64) -> SMatrix<f64, 2, 1> {
            Vector2::new(1.0, 0.0)
        }
    }

    fn exo<const M: usize, const P: usize>() -> Exogenous<f64, M, P> {
        Exogenous {
            matched: SVector::zeros(),
            unmatched: SVector::zeros(),
            unmatched_rate: SVector::zeros(),
        }
    }

    /// The gain K of u0 = K e read off the built controller itself: its (e, u0) at N
    /// states around `offset`, K = U E⁻¹.
    fn gain_of<C: Controller<f64, N, M, P>, const N: usize, const M: usize, const P: usize>(
        c: &C,
        offset: &SVector<f64, N>,
    ) -> DMatrix<f64> {
        let (mut e, mut u) = (DMatrix::zeros(N, N), DMatrix::zeros(M, N));
        let (ctx, zeta) = c.start(0.0, offset, &exo());
        for j in 0..N {
            let mut x = *offset;
            x[j] += 1.0;
            let (out, _) = c.evaluate(&ctx, 0.0, &x, &zeta, &exo());
            for i in 0..N {
                e[(i, j)] = out.error[i];
            }
            for i in 0..M {
                u[(i, j)] = out.nominal[i];
            }
        }
        u * e.try_inverse().unwrap()
    }

    /// The loop the built controller closes meets its level: the frequency response of
    /// (A + BK, g1, (W + F)^½, K), swept densely with complex arithmetic, stays below γ,
    /// and A + BK is Hurwitz (docs/method.md §11).
    fn assert_level_met(
        problem: &ismh::hinf::riccati::HinfRiccatiProblem,
        k: &DMatrix<f64>,
        gamma: f64,
    ) {
        let sys = problem.closed_loop(k).unwrap();
        let omegas: Vec<f64> = (0..=4000)
            .map(|i| 10f64.powf(-3.0 + 6.0 * i as f64 / 4000.0))
            .collect();
        let sweep = frequency_sweep(&sys.a, &sys.b, &sys.c, &sys.d, &omegas).unwrap();
        let peak = sweep.iter().map(|&(_, g)| g).fold(0.0, f64::max);
        assert!(peak <= gamma, "swept peak {peak} above γ = {gamma}");
        let eig = sys.a.complex_eigenvalues();
        assert!(eig.iter().all(|l| l.re < 0.0), "{eig:?}");
    }

    #[test]
    fn a_regulator_from_weights_meets_its_level_and_rejects_a_low_one() {
        let built = IsmHinfBuilder::regulator("di", DoubleIntegrator)
            .state_weights([1.0, 0.5])
            .gamma(3.0)
            .switching_gain(2.0)
            .build()
            .unwrap();
        let k = gain_of(&built.controller, &SVector::zeros());
        assert_level_met(&built.design.problem, &k, 3.0);
        // D = B⁺ = (0, 1): s measures the velocity channel only.
        assert_eq!(
            built.controller.surface().d,
            nalgebra::RowVector2::new(0.0, 1.0)
        );
        // B⊥ ⟂ B and D = B⁺: D B⊥ = 0, so the bound is W_m alone.
        let c = built
            .gain_conditions(1.2, 5.0, &[SVector::zeros()])
            .unwrap();
        assert!((c[0].required - 1.2).abs() < 1e-15 && c[0].holds());
        // Below γ* the design is refused, naming the level.
        let gamma_star = built.design.problem.optimal_gamma(1e-6).unwrap().feasible;
        let low = IsmHinfBuilder::regulator("di", DoubleIntegrator)
            .state_weights([1.0, 0.5])
            .gamma(0.5 * gamma_star)
            .switching_gain(2.0)
            .build();
        let e = low.err().map(|e| e.to_string()).unwrap_or_default();
        assert!(e.contains("gamma"), "{e}");
        // Missing settings are named.
        let e = IsmHinfBuilder::regulator("di", DoubleIntegrator)
            .switching_gain(1.0)
            .build()
            .err()
            .map(|e| e.to_string())
            .unwrap_or_default();
        assert!(e.contains(".gamma("), "{e}");
    }

    /// A set point away from 0 with its holding input: the design at (x*, u*) equals the
    /// design of the shifted plant, and u = u* at x = x*.
    #[test]
    fn a_set_point_and_pre_feedback_shift_the_design() {
        let xs = Vector2::new(0.7, 0.0);
        let built = IsmHinfBuilder::regulator("di", DoubleIntegrator)
            .setpoint(xs)
            .holding_input(Vector1::new(0.0))
            .pre_feedback(nalgebra::RowVector2::new(1.0, 1.0))
            .gamma(4.0)
            .switching_gain(1.0)
            .build()
            .unwrap();
        let (ctx, zeta) = built.controller.start(0.0, &xs, &exo());
        let (out, _) = built.controller.evaluate(&ctx, 0.0, &xs, &zeta, &exo());
        assert_eq!(out.input[0], 0.0);
        // The design's A is the pre-fed-back A − BK.
        let a = built.design.linearization.a;
        assert!(
            (a - Matrix2::new(0.0, 1.0, -1.0, -1.0)).amax() < 1e-8,
            "{a}"
        );
        let k = gain_of(&built.controller, &xs);
        assert_level_met(&built.design.problem, &k, 4.0);
    }

    fn paper_law() -> ReferenceBackstepping<Backstepping<f64>, SineReference<f64>> {
        ReferenceBackstepping {
            backstepping: Backstepping {
                error_system: FjrErrorSystem {
                    model: FjrParameters::paper(),
                    gains: BacksteppingGains {
                        link_p: 50.0,
                        link_d: 5.0,
                        rotor_p: 20.0,
                        rotor_d: 2.0,
                    },
                },
                derivatives: DerivativeModel::Nominal,
            },
            reference: SineReference::paper(),
        }
    }

    /// The same law with its linearity hidden, so the controller takes the generic path.
    #[derive(Clone, Copy, Debug)]
    struct Opaque(ReferenceBackstepping<Backstepping<f64>, SineReference<f64>>);
    impl TrackingLaw<f64, 4, 1, 1> for Opaque {
        type TimeTerms = [f64; 5];
        type Errors = crate::backstepping::TrackingErrors<f64>;
        type ErrorSystem = FjrErrorSystem<f64>;
        fn error_system(&self) -> &FjrErrorSystem<f64> {
            self.0.error_system()
        }
        fn time_terms(&self, t: f64) -> [f64; 5] {
            self.0.time_terms(t)
        }
        fn errors(
            &self,
            x: &SVector<f64, 4>,
            t: f64,
            r: &[f64; 5],
            e: &Exogenous<f64, 1, 1>,
        ) -> Self::Errors {
            self.0.errors(x, t, r, e)
        }
        fn coordinates(&self, e: &Self::Errors) -> SVector<f64, 4> {
            e.x
        }
        fn nominal_input(
            &self,
            x: &SVector<f64, 4>,
            e: &Self::Errors,
            t: f64,
            r: &[f64; 5],
        ) -> SVector<f64, 1> {
            self.0.nominal_input(x, e, t, r)
        }
        fn reference_value(&self, r: &[f64; 5]) -> f64 {
            r[0]
        }
    }

    /// A tracking design on the FJR's backstepping law meets its level, and the
    /// controller's fast path for a linear error system (DA, DB, K formed once) agrees
    /// with the generic evaluation on the error system.
    #[test]
    fn a_tracking_design_meets_its_level_and_both_paths_agree() {
        let built = IsmHinfBuilder::tracking("fjr", paper_law())
            .gamma(2.0)
            .margin(0.1)
            .switching_gain(1.5)
            .build()
            .unwrap();
        let lin: LinearSystem<f64, 4, 1, 1> = paper_law().linear_error_system().unwrap();
        // D = B⁺ = (0, 0, 0, −J): D B⊥ = 0.
        assert!((built.controller.surface().d * lin.b_perp)[0].abs() < 1e-15);
        let opaque = IsmHinfBuilder::tracking("fjr", Opaque(paper_law()))
            .gamma(2.0)
            .margin(0.1)
            .switching_gain(1.5)
            .build()
            .unwrap();
        let (fast, slow) = (&built.controller, &opaque.controller);
        let x0 = Vector4::new(0.1, -0.2, 0.05, 0.3);
        let (c0, _) = fast.start(0.0, &x0, &exo());
        for (t, x, zeta) in [
            (0.3, Vector4::new(0.2, -0.1, 0.4, 1.0), 0.01),
            (2.1, Vector4::new(-0.5, 0.9, -0.3, -2.0), -0.2),
        ] {
            let z = crate::IsmState::first_order(Vector1::new(zeta));
            let (a, ra) = fast.evaluate(&c0, t, &x, &z, &exo());
            let (b, rb) = slow.evaluate(&c0, t, &x, &z, &exo());
            let scale = 1.0 + a.input.amax() + ra.integral.amax();
            assert!((a.input - b.input).amax() < 1e-12 * scale);
            assert!((ra.integral - rb.integral).amax() < 1e-12 * scale);
            assert_eq!(a.sliding, b.sliding);
        }
        let k = gain_of(&built.controller, &x0);
        assert_level_met(&built.design.problem, &k, 2.0);
    }
}

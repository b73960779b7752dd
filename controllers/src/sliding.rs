//! The FJR tracking controller assembled from the core's generic pieces: backstepping
//! errors, an [`IntegralSlidingSurface`] on the error system, a [`SwitchingLaw`] and a
//! nominal feedback u0 (the nonlinear H∞ law for iSMH, none for Cao–Xu).
//!
//! ```text
//! x   = backstepping errors [32]            u0 = H(x, t)           (t ≥ nominal_from)
//! s   = D(x − x(t0)) − ζ,  ζ̇ = D(f + B u0)  u1 = −Γ φ((DB)ᵀ s)     [9], [10] (E1)
//! τ   = k(θ − q) + k_df x4 + k_pf x3 + J θ̈_d + u0 + u1             [31]
//! ```

use ismh::{
    ControlOutput, Controller, Exogenous, HInfController, IntegralSlidingSurface, Reference,
    Scalar, SlidingSurface, SwitchingLaw,
};
use nalgebra::{SVector, Vector1};

use crate::backstepping::Backstepping;

/// A sliding-mode tracking controller for the flexible-joint robot, generic over the
/// reference `R` and the nominal feedback `H`.
#[derive(Clone, Debug)]
pub struct FjrSlidingController<T: Scalar, R, H> {
    /// Name used in files and tables.
    pub name: String,
    /// Backstepping errors and nominal torque.
    pub backstepping: Backstepping<T>,
    /// The integral sliding surface on the error system.
    pub surface: IntegralSlidingSurface<T, 4, 1>,
    /// The switching law u1.
    pub switching: SwitchingLaw<T, 1>,
    /// The nominal feedback u0.
    pub nominal: H,
    /// When set, u0 is applied only for t ≥ `nominal_from` and is zero before (Figure 7
    /// switches the H∞ term on at 2.5 s).
    pub nominal_from: Option<T>,
    /// The link reference q_d.
    pub reference: R,
}

impl<T, R, H> FjrSlidingController<T, R, H>
where
    T: Scalar,
    R: Reference<T>,
    H: HInfController<T, 4, 1>,
{
    /// The control at (t, X) with surface integral ζ.
    #[inline]
    fn control(
        &self,
        t: T,
        plant: &SVector<T, 4>,
        integral: &SVector<T, 1>,
        exo: &Exogenous<T, 1, 1>,
    ) -> (ControlOutput<T, 4, 1>, SVector<T, 1>) {
        let jet = self.reference.jet(t);
        let e = self
            .backstepping
            .errors(plant, &jet, exo.unmatched[0], exo.unmatched_rate[0]);
        let system = &self.backstepping.error_system;
        let u0: SVector<T, 1> = if self.nominal_from.is_none_or(|t_on| t >= t_on) {
            self.nominal.control(system, &e.x, t)
        } else {
            SVector::zeros()
        };
        let s = self.surface.value(&e.x, integral);
        let xi = self.surface.switching_direction(system, &e.x, t, &s);
        let u1 = self.switching.apply(&xi, &s);
        let tau = self.backstepping.nominal_torque(plant, &e) + u0[0] + u1[0];
        let rate = self.surface.integral_rate(system, &e.x, t, &u0);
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

    fn name(&self) -> &str {
        &self.name
    }

    fn start(&mut self, t0: T, x0: &SVector<T, 4>, exo: &Exogenous<T, 1, 1>) -> Self::State {
        let jet = self.reference.jet(t0);
        let e = self
            .backstepping
            .errors(x0, &jet, exo.unmatched[0], exo.unmatched_rate[0]);
        self.surface.start(&e.x);
        SVector::zeros()
    }

    #[inline]
    fn evaluate(
        &self,
        t: T,
        x: &SVector<T, 4>,
        state: &Self::State,
        exo: &Exogenous<T, 1, 1>,
    ) -> (ControlOutput<T, 4, 1>, Self::State) {
        self.control(t, x, state, exo)
    }

    fn reference_name(&self) -> String {
        "q_d".into()
    }
}

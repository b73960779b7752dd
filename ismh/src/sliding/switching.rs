//! Switching laws u1 = −Γ φ(ξ) of docs/method.md §2, acting on ξ = (DB)ᵀ s.
//!
//! The corrected law (erratum E1) is u1 = −Γ sgn((DB)ᵀ s), componentwise. The paper's
//! printed law \[10\], u1 = −Γ sgn(s), is available only as
//! [`SwitchingFunction::PaperLiteralSignOfS`], for reproducing the sign error: it
//! diverges whenever DB < 0, as in the flexible-joint example.
//!
//! For a controller sampled with period T, [`SwitchingFunction::ImplicitSign`] and
//! [`SwitchingFunction::ImplicitUnitVector`] evaluate the set-valued law implicitly
//! (docs/method.md §15.4): u1 is taken at the next sample's predicted surface value
//! s⁺ = s + T·DB·u1, which makes it the solution of a small least-squares problem
//! ([`SwitchingLaw::apply_implicit`]).

use nalgebra::{SMatrix, SVector};
use serde::{Deserialize, Serialize};

use crate::error::{Error, Result};
use crate::scalar::{sgn, Scalar};
use crate::sim::state::OdeState;
use crate::sliding::implicit;

/// The shape φ of the switching law.
///
/// In files: `{ type = "sign" }`, `{ type = "tanh", width = 0.01 }`, …; a key the variant
/// does not have (`{ type = "sign", width = 0.05 }`) is refused.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(
    tag = "type",
    rename_all = "snake_case",
    deny_unknown_fields,
    try_from = "SwitchingFunctionFile<T>",
    bound(deserialize = "T: Scalar + Deserialize<'de>")
)]
pub enum SwitchingFunction<T> {
    /// φ(ξ) = sgn(ξ) componentwise: the corrected law of docs/method.md §2.
    Sign,
    /// φ(ξ) = ξ/‖ξ‖ (0 at ξ = 0): the unit-vector law of Cao–Xu \[61\].
    UnitVector,
    /// Boundary layer φ(ξ) = sat(ξ/φ) componentwise, width `width` > 0.
    Saturation {
        /// Boundary-layer width φ.
        width: T,
    },
    /// Smooth φ(ξ) = tanh(ξ/φ) componentwise, width `width` > 0.
    Tanh {
        /// Width φ.
        width: T,
    },
    /// The paper's printed law \[10\]: φ = sgn(s), ignoring the sign of DB. Wrong whenever
    /// DB is not positive definite (erratum E1); offered only to reproduce that error.
    PaperLiteralSignOfS,
    /// The sign law discretised implicitly for a controller sampled with period
    /// `period` (docs/method.md (15.4)): u1 ∈ −Γ Sgn((DB)ᵀ s⁺), s⁺ = s + T·DB·u1 — the
    /// box-constrained least squares u1 = argmin { ‖s + T·DB·u‖ : |uᵢ| ≤ Γᵢ }. It
    /// reaches s⁺ = 0 whenever that needs no more than Γ, and so does not chatter.
    ImplicitSign {
        /// The sampling period T (s), equal to the simulation's `mode.period`.
        period: T,
    },
    /// The unit-vector law discretised implicitly (docs/method.md (15.5)):
    /// u1 = Γ v, v = argmin { ‖s + T·DB·Γ v‖ : ‖v‖ ≤ 1 }.
    ImplicitUnitVector {
        /// The sampling period T (s), equal to the simulation's `mode.period`.
        period: T,
    },
    /// The super-twisting law (19.5) of docs/method.md §19, with the same (k₁, k₂) on
    /// every channel. It has a state, so a [`SwitchingLaw`] only carries it: a
    /// controller takes its working form from [`SwitchingLaw::super_twisting`] (the
    /// switching gain Γ is not used).
    ///
    /// In files either the gains, `{ type = "super_twisting", k1 = 14.2, k2 = 75 }`, or
    /// the bound L on the derivative of the perturbation seen by s that they are designed
    /// for, `{ type = "super_twisting", rate_bound = 50 }`, which gives Levant's gains
    /// k₁ = 1.5√L, k₂ = 1.1L ([`crate::sliding::super_twisting::levant`]); with both, the
    /// gains are used and L is the bound `check` holds the scenario's disturbances to.
    SuperTwisting {
        /// k₁ of (19.1) (> 0).
        k1: T,
        /// k₂ of (19.1) (> 0).
        k2: T,
        /// The bound L the gains are designed for (> 0), if the file states one.
        #[serde(default, skip_serializing_if = "Option::is_none")]
        rate_bound: Option<T>,
    },
}

/// The file form of [`SwitchingFunction`]: every variant a table, so that serde refuses
/// keys a variant does not have (it ignores them on unit variants).
#[derive(Deserialize)]
#[serde(tag = "type", rename_all = "snake_case", deny_unknown_fields)]
enum SwitchingFunctionFile<T> {
    Sign {},
    UnitVector {},
    Saturation {
        width: T,
    },
    Tanh {
        width: T,
    },
    PaperLiteralSignOfS {},
    ImplicitSign {
        period: T,
    },
    ImplicitUnitVector {
        period: T,
    },
    // Missing Option fields deserialize as None.
    SuperTwisting {
        k1: Option<T>,
        k2: Option<T>,
        rate_bound: Option<T>,
    },
}

impl<T: Copy> SwitchingFunction<T> {
    /// The sampling period T of an implicit law, `None` for the others.
    pub fn implicit_period(&self) -> Option<T> {
        match self {
            SwitchingFunction::ImplicitSign { period }
            | SwitchingFunction::ImplicitUnitVector { period } => Some(*period),
            _ => None,
        }
    }
}

impl<T: Scalar> TryFrom<SwitchingFunctionFile<T>> for SwitchingFunction<T> {
    type Error = String;

    fn try_from(f: SwitchingFunctionFile<T>) -> core::result::Result<Self, String> {
        Ok(match f {
            SwitchingFunctionFile::Sign {} => SwitchingFunction::Sign,
            SwitchingFunctionFile::UnitVector {} => SwitchingFunction::UnitVector,
            SwitchingFunctionFile::Saturation { width } => SwitchingFunction::Saturation { width },
            SwitchingFunctionFile::Tanh { width } => SwitchingFunction::Tanh { width },
            SwitchingFunctionFile::PaperLiteralSignOfS {} => SwitchingFunction::PaperLiteralSignOfS,
            SwitchingFunctionFile::ImplicitSign { period } => {
                SwitchingFunction::ImplicitSign { period }
            }
            SwitchingFunctionFile::ImplicitUnitVector { period } => {
                SwitchingFunction::ImplicitUnitVector { period }
            }
            SwitchingFunctionFile::SuperTwisting { k1, k2, rate_bound } => match (k1, k2) {
                (Some(k1), Some(k2)) => SwitchingFunction::SuperTwisting { k1, k2, rate_bound },
                (None, None) => {
                    let Some(bound) = rate_bound else {
                        return Err("super_twisting needs its gains: `rate_bound = L`, a bound \
                                    on the derivative of the perturbation seen by s, for \
                                    Levant's k1 = 1.5√L, k2 = 1.1L, or both `k1` and `k2` \
                                    (docs/method.md §19)"
                            .into());
                    };
                    // An invalid L gives invalid gains: the law's constructor names L.
                    let (k1, k2) = crate::sliding::super_twisting::levant(bound);
                    SwitchingFunction::SuperTwisting {
                        k1,
                        k2,
                        rate_bound: Some(bound),
                    }
                }
                (Some(_), None) | (None, Some(_)) => {
                    return Err(format!(
                        "super_twisting has `{}` but not `{}`: give both gains, or neither \
                         and `rate_bound = L` for Levant's k1 = 1.5√L, k2 = 1.1L \
                         (docs/method.md §19)",
                        if k1.is_some() { "k1" } else { "k2" },
                        if k1.is_some() { "k2" } else { "k1" }
                    ))
                }
            },
        })
    }
}

/// A switching law u1 on the sliding variable: memoryless (the first-order laws of §2,
/// [`SwitchingLaw`]) or with an internal state integrated with the plant (the
/// super-twisting law of docs/method.md §19, [`crate::sliding::super_twisting::SuperTwisting`]).
pub trait SlidingModeLaw<T: Scalar, const M: usize>:
    Clone + core::fmt::Debug + Send + Sync
{
    /// The law's own state (`SVector<T, 0>` for a memoryless law).
    type State: OdeState<T>;

    /// The state at the start of a run.
    fn initial_state(&self) -> Self::State;

    /// u1 from the surface value s, ξ = (DB)ᵀ s, DB and the law's state.
    fn input(
        &self,
        s: &SVector<T, M>,
        xi: &SVector<T, M>,
        db: &SMatrix<T, M, M>,
        state: &Self::State,
    ) -> SVector<T, M>;

    /// The rate of the law's state at s.
    fn state_rate(&self, s: &SVector<T, M>, state: &Self::State) -> Self::State;

    /// The memoryless law this is, whose discontinuity the event-driven solver handles
    /// (docs/method.md §17); `None` for a law with a state.
    fn memoryless(&self) -> Option<&SwitchingLaw<T, M>>;

    /// Whether the state's rate jumps with s (super-twisting's v̇ = −k₂ sgn s); `false`
    /// by default.
    fn state_rate_jumps(&self) -> bool {
        false
    }
}

impl<T: Scalar, const M: usize> SlidingModeLaw<T, M> for SwitchingLaw<T, M> {
    type State = SVector<T, 0>;

    fn initial_state(&self) -> SVector<T, 0> {
        SVector::zeros()
    }

    /// −Γ φ(ξ), or the implicit law of a sampled controller (§15.4).
    #[inline(always)]
    fn input(
        &self,
        s: &SVector<T, M>,
        xi: &SVector<T, M>,
        db: &SMatrix<T, M, M>,
        _state: &SVector<T, 0>,
    ) -> SVector<T, M> {
        if self.function.implicit_period().is_some() {
            self.apply_implicit(db, s)
        } else {
            self.apply(xi, s)
        }
    }

    #[inline(always)]
    fn state_rate(&self, _s: &SVector<T, M>, _state: &SVector<T, 0>) -> SVector<T, 0> {
        SVector::zeros()
    }

    fn memoryless(&self) -> Option<&SwitchingLaw<T, M>> {
        Some(self)
    }
}

/// u1 = −Γ φ(ξ) with a diagonal gain Γ (docs/method.md §2).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct SwitchingLaw<T: Scalar, const M: usize> {
    /// The diagonal of Γ (all entries > 0).
    pub gain: SVector<T, M>,
    /// The shape φ.
    pub function: SwitchingFunction<T>,
}

impl<T: Scalar, const M: usize> SwitchingLaw<T, M> {
    /// A law with the same gain on every channel.
    ///
    /// # Errors
    /// [`Error::InvalidParameter`] when the gain or a width is not finite and > 0.
    pub fn new(gain: T, function: SwitchingFunction<T>) -> Result<Self> {
        Self::diagonal(SVector::repeat(gain), function)
    }

    /// A law with a per-channel gain.
    ///
    /// # Errors
    /// [`Error::InvalidParameter`] when a gain or a width is not finite and > 0.
    pub fn diagonal(gain: SVector<T, M>, function: SwitchingFunction<T>) -> Result<Self> {
        for (i, g) in gain.iter().enumerate() {
            if !(g.is_finite() && *g > T::zero()) {
                return Err(Error::invalid(
                    format!("switching.gain[{i}]"),
                    crate::scalar::to_f64(*g),
                    "finite and > 0",
                ));
            }
        }
        if let SwitchingFunction::Saturation { width } | SwitchingFunction::Tanh { width } =
            function
        {
            if !(width.is_finite() && width > T::zero()) {
                return Err(Error::invalid(
                    "switching.width",
                    crate::scalar::to_f64(width),
                    "finite and > 0",
                ));
            }
        }
        if matches!(function, SwitchingFunction::ImplicitSign { .. })
            && M > crate::sliding::implicit::MAX_BOX_INPUTS
        {
            return Err(Error::invalid(
                "switching.type",
                M as f64,
                format!(
                    "an implicit sign law for at most {} inputs (its problem (15.4) is solved \
                     by enumeration): use implicit_unit_vector for more",
                    crate::sliding::implicit::MAX_BOX_INPUTS
                ),
            ));
        }
        if let SwitchingFunction::SuperTwisting { k1, k2, rate_bound } = function {
            if let Some(bound) = rate_bound {
                if !(bound.is_finite() && bound > T::zero()) {
                    return Err(Error::invalid(
                        "switching.rate_bound",
                        crate::scalar::to_f64(bound),
                        "finite and > 0: a bound L on the derivative of the perturbation \
                         seen by s (docs/method.md (19.3)); a disturbance without one is \
                         outside the theory of super-twisting",
                    ));
                }
            }
            crate::sliding::super_twisting::SuperTwisting::new(
                SVector::<T, M>::repeat(k1),
                SVector::<T, M>::repeat(k2),
            )
            .map_err(|e| match e {
                // The same gain on every channel: name the file's key.
                Error::InvalidParameter {
                    name,
                    value,
                    expected,
                } => Error::InvalidParameter {
                    name: name.split('[').next().unwrap_or(&name).to_string(),
                    value,
                    expected,
                },
                other => other,
            })?;
        }
        if let Some(period) = function.implicit_period() {
            if !(period.is_finite() && period > T::zero()) {
                return Err(Error::invalid(
                    "switching.period",
                    crate::scalar::to_f64(period),
                    "finite and > 0: the controller's sampling period",
                ));
            }
        }
        Ok(SwitchingLaw { gain, function })
    }

    /// The sampling period T of an implicit law, `None` for the others.
    pub fn implicit_period(&self) -> Option<T> {
        self.function.implicit_period()
    }

    /// The super-twisting law this carries ([`SwitchingFunction::SuperTwisting`]), in the
    /// form with a state that a controller integrates; `None` for the other laws.
    pub fn super_twisting(&self) -> Option<crate::sliding::super_twisting::SuperTwisting<T, M>> {
        match self.function {
            SwitchingFunction::SuperTwisting { k1, k2, .. } => {
                Some(crate::sliding::super_twisting::SuperTwisting {
                    k1: SVector::repeat(k1),
                    k2: SVector::repeat(k2),
                })
            }
            _ => None,
        }
    }

    /// The smallest entry of Γ, the one the gain condition of docs/method.md §2 is about.
    pub fn min_gain(&self) -> T {
        self.gain.min()
    }

    /// Whether φ jumps (sign, unit vector, the literal law): the laws whose closed loop is
    /// a Filippov system (docs/method.md §17).
    pub fn is_discontinuous(&self) -> bool {
        matches!(
            self.function,
            SwitchingFunction::Sign
                | SwitchingFunction::UnitVector
                | SwitchingFunction::PaperLiteralSignOfS
        )
    }

    /// The argument ψ the law acts on: ξ, or s for
    /// [`SwitchingFunction::PaperLiteralSignOfS`]; u1 = −Γ φ(ψ).
    #[inline]
    pub fn argument(&self, xi: &SVector<T, M>, s: &SVector<T, M>) -> SVector<T, M> {
        match self.function {
            SwitchingFunction::PaperLiteralSignOfS => *s,
            _ => *xi,
        }
    }

    /// u1 = −Γ φ(ξ); `s` is used only by [`SwitchingFunction::PaperLiteralSignOfS`]. The
    /// implicit laws need DB ([`SwitchingLaw::apply_implicit`]); here they give the
    /// explicit law they discretise.
    #[inline(always)]
    pub fn apply(&self, xi: &SVector<T, M>, s: &SVector<T, M>) -> SVector<T, M> {
        let phi = match self.function {
            SwitchingFunction::Sign | SwitchingFunction::ImplicitSign { .. } => xi.map(sgn),
            SwitchingFunction::PaperLiteralSignOfS => s.map(sgn),
            SwitchingFunction::UnitVector | SwitchingFunction::ImplicitUnitVector { .. } => {
                let norm = xi.norm();
                if norm > T::zero() {
                    xi / norm
                } else {
                    SVector::zeros()
                }
            }
            SwitchingFunction::Saturation { width } => xi.map(|v| {
                let r = v / width;
                r.clamp(-T::one(), T::one())
            }),
            SwitchingFunction::Tanh { width } => xi.map(|v| (v / width).tanh()),
            // Only carried (the law needs its state): a run refuses it (`Simulator::validate`).
            SwitchingFunction::SuperTwisting { .. } => SVector::zeros(),
        };
        -self.gain.component_mul(&phi)
    }

    /// u1 of an implicit law (docs/method.md (15.4)–(15.5)) from the surface value s and
    /// DB at the sample; for the explicit laws, [`SwitchingLaw::apply`] with ξ = (DB)ᵀ s.
    /// A singular T·DB·Γ leaves the explicit law.
    pub fn apply_implicit(&self, db: &SMatrix<T, M, M>, s: &SVector<T, M>) -> SVector<T, M> {
        let xi = db.transpose() * s;
        let (period, ball) = match self.function {
            SwitchingFunction::ImplicitSign { period } => (period, false),
            SwitchingFunction::ImplicitUnitVector { period } => (period, true),
            _ => return self.apply(&xi, s),
        };
        // s⁺ = s + A v with u1 = Γ v: A = T·DB·diag(Γ).
        let a = db * SMatrix::<T, M, M>::from_diagonal(&self.gain) * period;
        let v = if ball {
            implicit::ball(&a, s)
        } else {
            implicit::boxed(&a, s)
        };
        match v {
            Some(v) => self.gain.component_mul(&v),
            None => self.apply(&xi, s),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::{Vector1, Vector2};

    #[test]
    fn every_law_opposes_xi_and_is_bounded_by_gamma() {
        let laws = [
            SwitchingFunction::Sign,
            SwitchingFunction::UnitVector,
            SwitchingFunction::Saturation { width: 0.1 },
            SwitchingFunction::Tanh { width: 0.1 },
        ];
        let xi = Vector2::new(0.3, -2.0);
        for f in laws {
            let law = SwitchingLaw::new(2.0, f).unwrap();
            let u = law.apply(&xi, &Vector2::zeros());
            assert!(u.dot(&xi) < 0.0, "{f:?}");
            assert!(u.amax() <= 2.0 + 1e-15, "{f:?}");
        }
        let sat = SwitchingLaw::new(1.0, SwitchingFunction::Saturation { width: 1.0 }).unwrap();
        assert_eq!(
            sat.apply(&Vector2::new(0.5, 3.0), &Vector2::zeros()),
            Vector2::new(-0.5, -1.0)
        );
        let unit = SwitchingLaw::new(1.0, SwitchingFunction::UnitVector).unwrap();
        assert_eq!(
            unit.apply(&Vector2::zeros(), &Vector2::zeros()),
            Vector2::zeros()
        );
    }

    #[test]
    fn literal_paper_law_uses_s_not_xi() {
        let law = SwitchingLaw::new(1.0, SwitchingFunction::PaperLiteralSignOfS).unwrap();
        // DB < 0: ξ and s have opposite signs; the literal law pushes the wrong way.
        assert_eq!(
            law.apply(&Vector1::new(-1.0), &Vector1::new(1.0)),
            Vector1::new(-1.0)
        );
    }

    #[test]
    fn invalid_gains_are_rejected_with_their_name() {
        let e = SwitchingLaw::<f64, 1>::new(-1.0, SwitchingFunction::Sign).unwrap_err();
        assert!(e.to_string().contains("switching.gain[0]"));
        let e =
            SwitchingLaw::<f64, 1>::new(1.0, SwitchingFunction::Tanh { width: 0.0 }).unwrap_err();
        assert!(e.to_string().contains("switching.width"));
    }

    /// σ̇ = b u held over samples of period T is exactly σ_{k+1} = σ_k + T b u_k. The
    /// implicit law reaches σ = 0 in finitely many samples (each moves σ by at most
    /// T|b|Γ towards 0) and stays there; the explicit law ends in a limit cycle of
    /// amplitude ≈ T|b|Γ about 0 and never reaches it.
    #[test]
    fn implicit_sign_reaches_zero_in_finitely_many_samples_and_the_explicit_one_chatters() {
        use nalgebra::Matrix1;
        let (period, b, gain) = (1e-3, -2.0, 1.5);
        let db = Matrix1::new(b);
        let implicit =
            SwitchingLaw::<f64, 1>::new(gain, SwitchingFunction::ImplicitSign { period }).unwrap();
        let explicit = SwitchingLaw::<f64, 1>::new(gain, SwitchingFunction::Sign).unwrap();
        let run = |law: &SwitchingLaw<f64, 1>| {
            let mut sigma = Vector1::new(0.0101);
            let mut trace = Vec::new();
            for _ in 0..20 {
                let u = law.apply_implicit(&db, &sigma);
                sigma += db * u * period;
                trace.push(sigma[0]);
            }
            trace
        };
        // Each sample moves σ by T|b|Γ = 3e-3 at most: σ0 = 0.0101 needs 4.
        let steps_needed = (0.0101 / (period * b.abs() * gain)).ceil() as usize;
        let implicit_trace = run(&implicit);
        assert!(implicit_trace[..steps_needed - 1]
            .iter()
            .all(|s| s.abs() > 0.0));
        assert!(
            implicit_trace[steps_needed - 1..]
                .iter()
                .all(|s| s.abs() <= 1e-17),
            "σ = 0 (to rounding) from sample {steps_needed} on: {implicit_trace:?}"
        );
        let explicit_trace = run(&explicit);
        let tail = &explicit_trace[steps_needed..];
        assert!(tail.iter().all(|s| s.abs() > 0.0), "{explicit_trace:?}");
        let amplitude = tail.iter().fold(0.0f64, |m, s| m.max(s.abs()));
        assert!(amplitude > 0.5 * period * b.abs() * gain && amplitude <= period * b.abs() * gain);
    }

    #[test]
    fn implicit_laws_need_a_valid_period() {
        for period in [0.0, -1e-3, f64::NAN, f64::INFINITY] {
            let err = SwitchingLaw::<f64, 1>::new(1.0, SwitchingFunction::ImplicitSign { period })
                .unwrap_err()
                .to_string();
            assert!(err.contains("switching.period"), "{err}");
        }
    }
}

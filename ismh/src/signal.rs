//! Exogenous signals: disturbances w_m, w_u (value, derivative, bound) and smooth
//! references with derivatives up to order 4 (spec §4 needs q_d⁽⁴⁾).

use nalgebra::SVector;
use serde::{Deserialize, Serialize};

use crate::{lit, Error, Result, Scalar};

/// A scalar signal w(t) with its derivative and a bound sup |w|.
pub trait Signal<T: Scalar> {
    /// w(t).
    fn value(&self, t: T) -> T;
    /// ẇ(t) (zero between the jumps of a discontinuous signal).
    fn derivative(&self, t: T) -> T;
    /// A bound on |w(t)| over all t (the W of spec §1).
    fn bound(&self) -> T;
    /// Checks every parameter is usable; `what` names the signal in messages.
    ///
    /// # Errors
    /// [`Error::InvalidParameter`] naming the field.
    fn validate(&self, _what: &str) -> Result<()> {
        Ok(())
    }
}

/// w = 0.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Zero {}

impl<T: Scalar> Signal<T> for Zero {
    #[inline]
    fn value(&self, _t: T) -> T {
        T::zero()
    }
    #[inline]
    fn derivative(&self, _t: T) -> T {
        T::zero()
    }
    fn bound(&self) -> T {
        T::zero()
    }
}

/// w = c.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(bound(
    deserialize = "T: Scalar + Deserialize<'de>",
    serialize = "T: Serialize"
))]
#[serde(deny_unknown_fields)]
pub struct Constant<T> {
    /// The value c.
    pub value: T,
}

impl<T: Scalar> Signal<T> for Constant<T> {
    #[inline]
    fn value(&self, _t: T) -> T {
        self.value
    }
    #[inline]
    fn derivative(&self, _t: T) -> T {
        T::zero()
    }
    fn bound(&self) -> T {
        self.value.abs()
    }
    fn validate(&self, what: &str) -> Result<()> {
        finite(&format!("{what}.value"), self.value)
    }
}

/// w = a sin(ω t + φ) + offset (the paper's w_u = sin t).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(bound(
    deserialize = "T: Scalar + Deserialize<'de>",
    serialize = "T: Serialize"
))]
#[serde(deny_unknown_fields)]
pub struct Sine<T> {
    /// Amplitude a.
    pub amplitude: T,
    /// Angular frequency ω (rad/s).
    pub frequency: T,
    /// Phase φ (rad).
    #[serde(default = "zero_f")]
    pub phase: T,
    /// Constant offset.
    #[serde(default = "zero_f")]
    pub offset: T,
}

impl<T: Scalar> Signal<T> for Sine<T> {
    #[inline]
    fn value(&self, t: T) -> T {
        self.amplitude * (self.frequency * t + self.phase).sin() + self.offset
    }
    #[inline]
    fn derivative(&self, t: T) -> T {
        self.amplitude * self.frequency * (self.frequency * t + self.phase).cos()
    }
    fn bound(&self) -> T {
        self.amplitude.abs() + self.offset.abs()
    }
    fn validate(&self, what: &str) -> Result<()> {
        Sinusoid {
            amplitude: self.amplitude,
            frequency: self.frequency,
            phase: self.phase,
        }
        .validate(what)?;
        finite(&format!("{what}.offset"), self.offset)
    }
}

/// Square wave with MATLAB's `square` phase: +a while (ω t + φ) mod 2π < π, −a after
/// (spec §8: the paper's w_m has amplitude 1 at ω = 1 rad/s).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(bound(
    deserialize = "T: Scalar + Deserialize<'de>",
    serialize = "T: Serialize"
))]
#[serde(deny_unknown_fields)]
pub struct Square<T> {
    /// Amplitude a.
    pub amplitude: T,
    /// Angular frequency ω (rad/s); the period is 2π/ω.
    pub frequency: T,
    /// Phase φ (rad).
    #[serde(default = "zero_f")]
    pub phase: T,
}

impl<T: Scalar> Signal<T> for Square<T> {
    #[inline]
    fn value(&self, t: T) -> T {
        let two_pi = T::two_pi();
        let arg = self.frequency * t + self.phase;
        let r = arg - (arg / two_pi).floor() * two_pi;
        if r < T::pi() {
            self.amplitude
        } else {
            -self.amplitude
        }
    }
    #[inline]
    fn derivative(&self, _t: T) -> T {
        T::zero()
    }
    fn bound(&self) -> T {
        self.amplitude.abs()
    }
    fn validate(&self, what: &str) -> Result<()> {
        Sinusoid {
            amplitude: self.amplitude,
            frequency: self.frequency,
            phase: self.phase,
        }
        .validate(what)
    }
}

/// w = before for t < time, after for t ≥ time.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(bound(
    deserialize = "T: Scalar + Deserialize<'de>",
    serialize = "T: Serialize"
))]
#[serde(deny_unknown_fields)]
pub struct Step<T> {
    /// Switching time.
    pub time: T,
    /// Value before.
    #[serde(default = "zero_f")]
    pub before: T,
    /// Value after.
    pub after: T,
}

impl<T: Scalar> Signal<T> for Step<T> {
    #[inline]
    fn value(&self, t: T) -> T {
        if t < self.time {
            self.before
        } else {
            self.after
        }
    }
    #[inline]
    fn derivative(&self, _t: T) -> T {
        T::zero()
    }
    fn bound(&self) -> T {
        self.before.abs().max(self.after.abs())
    }
    fn validate(&self, what: &str) -> Result<()> {
        finite(&format!("{what}.time"), self.time)?;
        finite(&format!("{what}.before"), self.before)?;
        finite(&format!("{what}.after"), self.after)
    }
}

/// A boxed signal that can cross threads.
pub type BoxedSignal<T> = Box<dyn Signal<T> + Send + Sync>;

/// The sum of other signals.
pub struct SignalSum<T> {
    /// The terms.
    pub terms: Vec<BoxedSignal<T>>,
}

impl<T: Scalar> Signal<T> for SignalSum<T> {
    #[inline]
    fn value(&self, t: T) -> T {
        self.terms.iter().fold(T::zero(), |acc, w| acc + w.value(t))
    }
    #[inline]
    fn derivative(&self, t: T) -> T {
        self.terms
            .iter()
            .fold(T::zero(), |acc, w| acc + w.derivative(t))
    }
    fn bound(&self) -> T {
        self.terms.iter().fold(T::zero(), |acc, w| acc + w.bound())
    }
    fn validate(&self, what: &str) -> Result<()> {
        self.terms
            .iter()
            .enumerate()
            .try_for_each(|(i, w)| w.validate(&format!("{what}.terms[{i}]")))
    }
}

impl<T: Scalar, S: Signal<T> + ?Sized> Signal<T> for Box<S> {
    #[inline]
    fn value(&self, t: T) -> T {
        (**self).value(t)
    }
    #[inline]
    fn derivative(&self, t: T) -> T {
        (**self).derivative(t)
    }
    fn bound(&self) -> T {
        (**self).bound()
    }
    fn validate(&self, what: &str) -> Result<()> {
        (**self).validate(what)
    }
}

/// A vector signal with K components, e.g. the matched disturbance w_m ∈ Rᴹ.
pub trait VectorSignal<T: Scalar, const K: usize> {
    /// w(t).
    fn value(&self, t: T) -> SVector<T, K>;
    /// ẇ(t).
    fn derivative(&self, t: T) -> SVector<T, K>;
    /// ‖w‖∞ bound: the largest component bound.
    fn bound(&self) -> T;
    /// Checks every component; `what` names the signal in messages.
    ///
    /// # Errors
    /// [`Error::InvalidParameter`] naming the field.
    fn validate(&self, what: &str) -> Result<()>;
}

impl<T: Scalar, W: Signal<T>, const K: usize> VectorSignal<T, K> for [W; K] {
    #[inline]
    fn value(&self, t: T) -> SVector<T, K> {
        SVector::from_fn(|i, _| self[i].value(t))
    }
    #[inline]
    fn derivative(&self, t: T) -> SVector<T, K> {
        SVector::from_fn(|i, _| self[i].derivative(t))
    }
    fn bound(&self) -> T {
        self.iter().fold(T::zero(), |b, w| b.max(w.bound()))
    }
    fn validate(&self, what: &str) -> Result<()> {
        self.iter()
            .enumerate()
            .try_for_each(|(i, w)| w.validate(&format!("{what}[{i}]")))
    }
}

/// a sin(ω t + φ): the building block of sine disturbances and references.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(bound(
    deserialize = "T: Scalar + Deserialize<'de>",
    serialize = "T: Serialize"
))]
#[serde(deny_unknown_fields)]
pub struct Sinusoid<T> {
    /// Amplitude a.
    pub amplitude: T,
    /// Angular frequency ω in rad/s.
    pub frequency: T,
    /// Phase φ in rad.
    #[serde(default = "zero_f")]
    pub phase: T,
}

fn zero_f<T: Scalar>() -> T {
    T::zero()
}

impl<T: Scalar> Sinusoid<T> {
    /// The k-th time derivative: a ωᵏ sin(ω t + φ + k π/2).
    #[inline]
    pub fn derivative_of_order(&self, t: T, k: u32) -> T {
        let arg = self.frequency * t + self.phase;
        let scale = self.amplitude * self.frequency.powi(k as i32);
        match k % 4 {
            0 => scale * arg.sin(),
            1 => scale * arg.cos(),
            2 => -scale * arg.sin(),
            _ => -scale * arg.cos(),
        }
    }

    fn validate(&self, what: &str) -> Result<()> {
        finite(&format!("{what}.amplitude"), self.amplitude)?;
        finite(&format!("{what}.frequency"), self.frequency)?;
        finite(&format!("{what}.phase"), self.phase)
    }
}

fn finite<T: Scalar>(name: &str, v: T) -> Result<()> {
    if v.is_finite() {
        Ok(())
    } else {
        Err(Error::invalid(name, crate::to_f64(v), "finite"))
    }
}

/// A smooth reference r(t) with derivatives up to order 4.
pub trait Reference<T: Scalar> {
    /// (r, ṙ, r̈, r⁽³⁾, r⁽⁴⁾) at t.
    fn jet(&self, t: T) -> [T; 5];
    /// Checks every parameter is usable; `what` names the reference in messages.
    ///
    /// # Errors
    /// [`Error::InvalidParameter`] naming the field.
    fn validate(&self, _what: &str) -> Result<()> {
        Ok(())
    }
}

impl<T: Scalar, R: Reference<T> + ?Sized> Reference<T> for Box<R> {
    #[inline]
    fn jet(&self, t: T) -> [T; 5] {
        (**self).jet(t)
    }
    fn validate(&self, what: &str) -> Result<()> {
        (**self).validate(what)
    }
}

/// r = value: a set point.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(bound(
    deserialize = "T: Scalar + Deserialize<'de>",
    serialize = "T: Serialize"
))]
#[serde(deny_unknown_fields)]
pub struct ConstantReference<T> {
    /// The set point.
    pub value: T,
}

impl<T: Scalar> Reference<T> for ConstantReference<T> {
    fn jet(&self, _t: T) -> [T; 5] {
        [self.value, T::zero(), T::zero(), T::zero(), T::zero()]
    }
    fn validate(&self, what: &str) -> Result<()> {
        finite(&format!("{what}.value"), self.value)
    }
}

/// r = a sin(ω t + φ) + offset; the paper's \[64\] is [`SineReference::paper`].
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(bound(
    deserialize = "T: Scalar + Deserialize<'de>",
    serialize = "T: Serialize"
))]
#[serde(deny_unknown_fields)]
pub struct SineReference<T> {
    /// Amplitude a.
    pub amplitude: T,
    /// Angular frequency ω (rad/s).
    pub frequency: T,
    /// Phase φ (rad).
    #[serde(default = "zero_f")]
    pub phase: T,
    /// Constant offset.
    #[serde(default = "zero_f")]
    pub offset: T,
}

impl<T: Scalar> SineReference<T> {
    /// The paper's reference \[64\]: q_d = sin 3t.
    pub fn paper() -> Self {
        SineReference {
            amplitude: T::one(),
            frequency: lit(3.0),
            phase: T::zero(),
            offset: T::zero(),
        }
    }

    fn sinusoid(&self) -> Sinusoid<T> {
        Sinusoid {
            amplitude: self.amplitude,
            frequency: self.frequency,
            phase: self.phase,
        }
    }
}

impl<T: Scalar> Reference<T> for SineReference<T> {
    fn jet(&self, t: T) -> [T; 5] {
        let s = self.sinusoid();
        let mut jet = [T::zero(); 5];
        for (k, slot) in jet.iter_mut().enumerate() {
            *slot = s.derivative_of_order(t, k as u32);
        }
        jet[0] += self.offset;
        jet
    }
    fn validate(&self, what: &str) -> Result<()> {
        self.sinusoid().validate(what)?;
        finite(&format!("{what}.offset"), self.offset)
    }
}

/// r = Σ aᵢ sin(ωᵢ t + φᵢ) + offset; the paper's \[65\] is [`SumOfSines::paper`].
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(bound(
    deserialize = "T: Scalar + Deserialize<'de>",
    serialize = "T: Serialize"
))]
#[serde(deny_unknown_fields)]
pub struct SumOfSines<T> {
    /// The terms.
    pub terms: Vec<Sinusoid<T>>,
    /// Constant offset.
    #[serde(default = "zero_f")]
    pub offset: T,
}

impl<T: Scalar> SumOfSines<T> {
    /// The paper's reference \[65\]: q_d = π sin 2t + 1.5 sin 3t + 2 sin 5t.
    pub fn paper() -> Self {
        let term = |a: T, w: f64| Sinusoid {
            amplitude: a,
            frequency: lit(w),
            phase: T::zero(),
        };
        SumOfSines {
            terms: vec![term(T::pi(), 2.0), term(lit(1.5), 3.0), term(lit(2.0), 5.0)],
            offset: T::zero(),
        }
    }
}

impl<T: Scalar> Reference<T> for SumOfSines<T> {
    fn jet(&self, t: T) -> [T; 5] {
        let mut jet = [T::zero(); 5];
        for s in &self.terms {
            for (k, slot) in jet.iter_mut().enumerate() {
                *slot += s.derivative_of_order(t, k as u32);
            }
        }
        jet[0] += self.offset;
        jet
    }
    fn validate(&self, what: &str) -> Result<()> {
        for (i, s) in self.terms.iter().enumerate() {
            s.validate(&format!("{what}.terms[{i}]"))?;
        }
        finite(&format!("{what}.offset"), self.offset)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn square_wave_follows_matlab_phase() {
        let w = Square {
            amplitude: 1.0,
            frequency: 1.0,
            phase: 0.0,
        };
        assert_eq!(w.value(0.0), 1.0);
        assert_eq!(w.value(3.0), 1.0);
        assert_eq!(w.value(3.2), -1.0);
        assert_eq!(w.value(2.0 * std::f64::consts::PI + 0.1), 1.0);
        assert_eq!(w.value(-0.1), -1.0);
        assert_eq!(w.bound(), 1.0);
    }

    #[test]
    fn reference_derivatives_match_finite_differences() {
        let sum = SumOfSines::<f64>::paper();
        let sine = SineReference::<f64>::paper();
        let refs: [&dyn Reference<f64>; 2] = [&sum, &sine];
        let h = 1e-4;
        for r in refs {
            for &t in &[0.0, 0.37, 2.0] {
                let j = r.jet(t);
                let (jp, jm) = (r.jet(t + h), r.jet(t - h));
                for k in 0..4 {
                    let fd = (jp[k] - jm[k]) / (2.0 * h);
                    assert!(
                        (fd - j[k + 1]).abs() < 1e-5 * (1.0 + j[k + 1].abs()),
                        "k={k} t={t}"
                    );
                }
            }
        }
        // q̇_d(0) = 2π + 4.5 + 10 by hand; sin 3t has q⁽⁴⁾_d(t) = 81 sin 3t.
        assert!((sum.jet(0.0)[1] - (2.0 * std::f64::consts::PI + 4.5 + 10.0)).abs() < 1e-12);
        assert!((sine.jet(0.2)[4] - 81.0 * 0.6_f64.sin()).abs() < 1e-12);
        assert_eq!(
            ConstantReference { value: 0.5 }.jet(3.0),
            [0.5, 0.0, 0.0, 0.0, 0.0]
        );
    }

    #[test]
    fn sine_disturbance_derivative_and_sum_bound() {
        let w = SignalSum::<f64> {
            terms: vec![
                Box::new(Sine {
                    amplitude: 2.0,
                    frequency: 3.0,
                    phase: 0.0,
                    offset: 0.0,
                }),
                Box::new(Step {
                    time: 1.0,
                    before: 0.0,
                    after: -0.5,
                }),
            ],
        };
        assert!((w.derivative(0.0) - 6.0).abs() < 1e-15);
        assert_eq!(w.bound(), 2.5);
        assert_eq!(w.value(1.0), 2.0 * 3.0_f64.sin() - 0.5);
        assert!(Constant { value: f64::NAN }.validate("w_m").is_err());
        let v: [BoxedSignal<f64>; 2] = [Box::new(Zero {}), Box::new(w)];
        assert_eq!(VectorSignal::<f64, 2>::bound(&v), 2.5);
        assert!(VectorSignal::<f64, 2>::validate(&v, "w_m").is_ok());
    }
}

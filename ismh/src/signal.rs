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
}

/// A vector signal with K components, e.g. the matched disturbance w_m ∈ Rᴹ.
pub trait VectorSignal<T: Scalar, const K: usize> {
    /// w(t).
    fn value(&self, t: T) -> SVector<T, K>;
    /// ẇ(t).
    fn derivative(&self, t: T) -> SVector<T, K>;
    /// ‖w‖∞ bound: the largest component bound.
    fn bound(&self) -> T;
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

/// The built-in disturbance waveforms.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(bound(
    deserialize = "T: Scalar + Deserialize<'de>",
    serialize = "T: Serialize"
))]
#[serde(tag = "type", rename_all = "snake_case", deny_unknown_fields)]
pub enum Waveform<T> {
    /// w = 0.
    Zero,
    /// w = c.
    Constant {
        /// The value c.
        value: T,
    },
    /// w = a sin(ω t + φ) + offset.
    Sine {
        /// Amplitude a.
        amplitude: T,
        /// Angular frequency ω (rad/s).
        frequency: T,
        /// Phase φ (rad).
        #[serde(default = "zero_f")]
        phase: T,
        /// Constant offset.
        #[serde(default = "zero_f")]
        offset: T,
    },
    /// Square wave with MATLAB's `square` phase: +a while (ω t + φ) mod 2π < π, −a after
    /// (spec §8: the paper's w_m is amplitude 1 at ω = 1 rad/s).
    Square {
        /// Amplitude a.
        amplitude: T,
        /// Angular frequency ω (rad/s); the period is 2π/ω.
        frequency: T,
        /// Phase φ (rad).
        #[serde(default = "zero_f")]
        phase: T,
    },
    /// w = before for t < time, after for t ≥ time.
    Step {
        /// Switching time.
        time: T,
        /// Value before.
        #[serde(default = "zero_f")]
        before: T,
        /// Value after.
        after: T,
    },
    /// The sum of other waveforms.
    Sum {
        /// The terms.
        terms: Vec<Waveform<T>>,
    },
}

impl<T: Scalar> Waveform<T> {
    /// Checks every number is finite; `what` names the signal in messages.
    ///
    /// # Errors
    /// [`Error::InvalidParameter`] naming the field.
    pub fn validate(&self, what: &str) -> Result<()> {
        match self {
            Waveform::Zero => Ok(()),
            Waveform::Constant { value } => finite(&format!("{what}.value"), *value),
            Waveform::Sine {
                amplitude,
                frequency,
                phase,
                offset,
            } => {
                Sinusoid {
                    amplitude: *amplitude,
                    frequency: *frequency,
                    phase: *phase,
                }
                .validate(what)?;
                finite(&format!("{what}.offset"), *offset)
            }
            Waveform::Square {
                amplitude,
                frequency,
                phase,
            } => Sinusoid {
                amplitude: *amplitude,
                frequency: *frequency,
                phase: *phase,
            }
            .validate(what),
            Waveform::Step {
                time,
                before,
                after,
            } => {
                finite(&format!("{what}.time"), *time)?;
                finite(&format!("{what}.before"), *before)?;
                finite(&format!("{what}.after"), *after)
            }
            Waveform::Sum { terms } => terms
                .iter()
                .enumerate()
                .try_for_each(|(i, w)| w.validate(&format!("{what}.terms[{i}]"))),
        }
    }
}

impl<T: Scalar> Signal<T> for Waveform<T> {
    fn value(&self, t: T) -> T {
        match self {
            Waveform::Zero => T::zero(),
            Waveform::Constant { value } => *value,
            Waveform::Sine {
                amplitude,
                frequency,
                phase,
                offset,
            } => *amplitude * (*frequency * t + *phase).sin() + *offset,
            Waveform::Square {
                amplitude,
                frequency,
                phase,
            } => {
                let two_pi = T::two_pi();
                let arg = *frequency * t + *phase;
                let r = arg - (arg / two_pi).floor() * two_pi;
                if r < T::pi() {
                    *amplitude
                } else {
                    -*amplitude
                }
            }
            Waveform::Step {
                time,
                before,
                after,
            } => {
                if t < *time {
                    *before
                } else {
                    *after
                }
            }
            Waveform::Sum { terms } => terms.iter().fold(T::zero(), |acc, w| acc + w.value(t)),
        }
    }

    fn derivative(&self, t: T) -> T {
        match self {
            Waveform::Sine {
                amplitude,
                frequency,
                phase,
                ..
            } => *amplitude * *frequency * (*frequency * t + *phase).cos(),
            Waveform::Sum { terms } => terms.iter().fold(T::zero(), |acc, w| acc + w.derivative(t)),
            _ => T::zero(),
        }
    }

    fn bound(&self) -> T {
        match self {
            Waveform::Zero => T::zero(),
            Waveform::Constant { value } => value.abs(),
            Waveform::Sine {
                amplitude, offset, ..
            } => amplitude.abs() + offset.abs(),
            Waveform::Square { amplitude, .. } => amplitude.abs(),
            Waveform::Step { before, after, .. } => before.abs().max(after.abs()),
            Waveform::Sum { terms } => terms.iter().fold(T::zero(), |acc, w| acc + w.bound()),
        }
    }
}

/// A smooth reference r(t) with derivatives up to order 4.
pub trait Reference<T: Scalar> {
    /// (r, ṙ, r̈, r⁽³⁾, r⁽⁴⁾) at t.
    fn jet(&self, t: T) -> [T; 5];
}

/// The built-in references: the paper's \[64\] is a sine, \[65\] a sum of sines.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(bound(
    deserialize = "T: Scalar + Deserialize<'de>",
    serialize = "T: Serialize"
))]
#[serde(tag = "type", rename_all = "snake_case")]
pub enum ReferenceSignal<T> {
    /// r = value.
    Constant {
        /// The set point.
        value: T,
    },
    /// r = a sin(ω t + φ) + offset.
    Sine {
        /// The sinusoid.
        #[serde(flatten)]
        sinusoid: Sinusoid<T>,
        /// Constant offset.
        #[serde(default = "zero_f")]
        offset: T,
    },
    /// r = Σ aᵢ sin(ωᵢ t + φᵢ) + offset.
    SumOfSines {
        /// The terms.
        terms: Vec<Sinusoid<T>>,
        /// Constant offset.
        #[serde(default = "zero_f")]
        offset: T,
    },
}

impl<T: Scalar> ReferenceSignal<T> {
    /// The paper's reference \[64\]: q_d = sin 3t.
    pub fn paper_single_sine() -> Self {
        ReferenceSignal::Sine {
            sinusoid: Sinusoid {
                amplitude: T::one(),
                frequency: lit(3.0),
                phase: T::zero(),
            },
            offset: T::zero(),
        }
    }

    /// The paper's reference \[65\]: q_d = π sin 2t + 1.5 sin 3t + 2 sin 5t.
    pub fn paper_sum_of_sines() -> Self {
        let term = |a: T, w: f64| Sinusoid {
            amplitude: a,
            frequency: lit(w),
            phase: T::zero(),
        };
        ReferenceSignal::SumOfSines {
            terms: vec![term(T::pi(), 2.0), term(lit(1.5), 3.0), term(lit(2.0), 5.0)],
            offset: T::zero(),
        }
    }

    /// Checks every number is finite.
    ///
    /// # Errors
    /// [`Error::InvalidParameter`] naming the field.
    pub fn validate(&self, what: &str) -> Result<()> {
        match self {
            ReferenceSignal::Constant { value } => finite(&format!("{what}.value"), *value),
            ReferenceSignal::Sine { sinusoid, offset } => {
                sinusoid.validate(what)?;
                finite(&format!("{what}.offset"), *offset)
            }
            ReferenceSignal::SumOfSines { terms, offset } => {
                for (i, s) in terms.iter().enumerate() {
                    s.validate(&format!("{what}.terms[{i}]"))?;
                }
                finite(&format!("{what}.offset"), *offset)
            }
        }
    }
}

impl<T: Scalar> Reference<T> for ReferenceSignal<T> {
    fn jet(&self, t: T) -> [T; 5] {
        let mut jet = [T::zero(); 5];
        let mut add = |s: &Sinusoid<T>| {
            for (k, slot) in jet.iter_mut().enumerate() {
                *slot += s.derivative_of_order(t, k as u32);
            }
        };
        let offset = match self {
            ReferenceSignal::Constant { value } => *value,
            ReferenceSignal::Sine { sinusoid, offset } => {
                add(sinusoid);
                *offset
            }
            ReferenceSignal::SumOfSines { terms, offset } => {
                terms.iter().for_each(&mut add);
                *offset
            }
        };
        jet[0] += offset;
        jet
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn square_wave_follows_matlab_phase() {
        let w = Waveform::Square {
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
        let r = ReferenceSignal::<f64>::paper_sum_of_sines();
        let h = 1e-4;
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
        let q0 = r.jet(0.0);
        // q̇_d(0) = 2π + 4.5 + 10 by hand.
        assert!((q0[1] - (2.0 * std::f64::consts::PI + 4.5 + 10.0)).abs() < 1e-12);
    }

    #[test]
    fn sine_disturbance_derivative_and_sum_bound() {
        let w = Waveform::<f64>::Sum {
            terms: vec![
                Waveform::Sine {
                    amplitude: 2.0,
                    frequency: 3.0,
                    phase: 0.0,
                    offset: 0.0,
                },
                Waveform::Step {
                    time: 1.0,
                    before: 0.0,
                    after: -0.5,
                },
            ],
        };
        assert!((w.derivative(0.0) - 6.0).abs() < 1e-15);
        assert_eq!(w.bound(), 2.5);
        assert_eq!(w.value(1.0), 2.0 * 3.0_f64.sin() - 0.5);
        assert!(Waveform::Constant { value: f64::NAN }
            .validate("w_m")
            .is_err());
        let v: [Waveform<f64>; 2] = [Waveform::Zero, w];
        assert_eq!(VectorSignal::<f64, 2>::bound(&v), 2.5);
    }
}

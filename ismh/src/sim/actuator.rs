//! The actuator between controller and plant: converts the plant input into the
//! command the hardware sees (the FJR voltage v = τ/(k_m g_r), docs/method.md §8) and optionally
//! saturates it.

use nalgebra::SVector;
use serde::{Deserialize, Serialize};

use crate::error::{Error, Result};
use crate::scalar::Scalar;

/// Input-to-command conversion with an optional limit.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Actuator<T> {
    /// Command per unit of plant input (FJR: 1/(k_m g_r) = 1/11.9 V per N·m).
    pub command_per_input: T,
    /// The allowed |command| (FJR: 10 V); reported by the metrics in any case.
    pub limit: Option<T>,
    /// Clip the command at the limit (otherwise the limit is only reported).
    #[serde(default)]
    pub saturate: bool,
}

impl<T: Scalar> Default for Actuator<T> {
    fn default() -> Self {
        Actuator {
            command_per_input: T::one(),
            limit: None,
            saturate: false,
        }
    }
}

impl<T: Scalar> Actuator<T> {
    /// Checks the gain is finite and non-zero and the limit finite and > 0.
    ///
    /// # Errors
    /// [`Error::InvalidParameter`] naming the field.
    pub fn validate(&self) -> Result<()> {
        let c = self.command_per_input;
        if !(c.is_finite() && c != T::zero()) {
            return Err(Error::invalid(
                "actuator.command_per_input",
                crate::scalar::to_f64(c),
                "finite and non-zero",
            ));
        }
        if let Some(l) = self.limit {
            if !(l.is_finite() && l > T::zero()) {
                return Err(Error::invalid(
                    "actuator.limit",
                    crate::scalar::to_f64(l),
                    "finite and > 0",
                ));
            }
        }
        if self.saturate && self.limit.is_none() {
            return Err(Error::Config(
                "actuator.saturate is true but actuator.limit is not set: give the limit".into(),
            ));
        }
        Ok(())
    }

    /// (applied input, command) for a requested input.
    #[inline]
    pub fn apply<const M: usize>(&self, input: &SVector<T, M>) -> (SVector<T, M>, SVector<T, M>) {
        let command = input * self.command_per_input;
        match (self.saturate, self.limit) {
            (true, Some(l)) => {
                let clipped = command.map(|v| v.clamp(-l, l));
                (clipped / self.command_per_input, clipped)
            }
            _ => (*input, command),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::Vector1;

    #[test]
    fn saturation_clips_command_and_input_consistently() {
        let a = Actuator::<f64> {
            command_per_input: 1.0 / 11.9,
            limit: Some(10.0),
            saturate: true,
        };
        let (u, v) = a.apply(&Vector1::new(238.0));
        assert!((v[0] - 10.0).abs() < 1e-12 && (u[0] - 119.0).abs() < 1e-9);
        let b = Actuator {
            saturate: false,
            ..a.clone()
        };
        assert_eq!(b.apply(&Vector1::new(238.0)).0[0], 238.0);
        assert!(Actuator { limit: None, ..a }.validate().is_err());
    }
}

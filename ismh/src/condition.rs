//! Gain conditions the theory asks for, reported rather than enforced: the paper's own
//! gains violate them (erratum E2) and must still run.

use core::fmt;

use serde::{Deserialize, Serialize};

/// One checked inequality `actual > required`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Condition {
    /// Short identifier, e.g. `"ism_gain_exact"`.
    pub id: String,
    /// The inequality in words, with its equation number.
    pub statement: String,
    /// The value the parameter must exceed.
    pub required: f64,
    /// The parameter's value.
    pub actual: f64,
}

impl Condition {
    /// `true` when `actual > required`.
    pub fn holds(&self) -> bool {
        self.actual > self.required
    }

    /// actual − required: positive when the condition holds.
    pub fn margin(&self) -> f64 {
        self.actual - self.required
    }
}

impl fmt::Display for Condition {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        if self.holds() {
            write!(
                f,
                "holds: {} ({} > {}, margin {:.4})",
                self.statement,
                self.actual,
                self.required,
                self.margin()
            )
        } else {
            write!(
                f,
                "VIOLATED: {} ({} ≤ {}, short by {:.4}); no sliding mode is guaranteed — \
                 raise the gain above {}",
                self.statement,
                self.actual,
                self.required,
                -self.margin(),
                self.required
            )
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn violated_condition_says_by_how_much() {
        let c = Condition {
            id: "g".into(),
            statement: "Γ > W_m [11]".into(),
            required: 1.0,
            actual: 0.05,
        };
        assert!(!c.holds());
        let text = c.to_string();
        assert!(
            text.starts_with("VIOLATED") && text.contains("0.9500"),
            "{text}"
        );
    }
}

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
    /// What to change when it fails, in words; `None` for a gain condition, whose fix is
    /// to raise the gain above `required`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub fix: Option<String>,
}

impl Condition {
    /// `true` when `actual > required`.
    pub fn holds(&self) -> bool {
        self.actual > self.required
    }

    /// What to change when it fails: the `fix` field's text, or "no sliding mode is
    /// guaranteed — raise the gain above …".
    pub fn remedy(&self) -> String {
        self.fix.clone().unwrap_or_else(|| {
            format!(
                "no sliding mode is guaranteed — raise the gain above {}",
                self.required
            )
        })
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
                "VIOLATED: {} ({} ≤ {}, short by {:.4}); {}",
                self.statement,
                self.actual,
                self.required,
                -self.margin(),
                self.remedy()
            )
        }
    }
}

/// A certified margin next to what the floating-point computation behind it can
/// resolve (docs/method.md §10, §11): a margin at or below the resolution is a warning —
/// the certificate cannot be told apart from its failure at that level.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct NumericalCheck {
    /// Short identifier, e.g. `"hinf_level"`.
    pub id: String,
    /// What is compared, in words, with its section.
    pub statement: String,
    /// The certified margin.
    pub margin: f64,
    /// What the numerics resolve of that margin (an error estimate in the same units).
    pub resolution: f64,
    /// The relative residual of the equation behind it (NaN when there is none).
    pub residual: f64,
    /// The condition estimate of that equation (NaN when not estimated).
    pub condition: f64,
}

impl NumericalCheck {
    /// `true` when margin > resolution.
    pub fn resolved(&self) -> bool {
        self.margin > self.resolution
    }
}

impl fmt::Display for NumericalCheck {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let mut detail = format!(
            "margin {:.3e}, resolution {:.3e}",
            self.margin, self.resolution
        );
        // An equation's residual and condition, where there is an equation behind it.
        if self.residual.is_finite() {
            detail += &format!("; residual {:.1e}", self.residual);
        }
        if self.condition.is_finite() {
            detail += &format!(", condition {:.1e}", self.condition);
        }
        if self.resolved() {
            write!(f, "resolved: {} ({detail})", self.statement)
        } else {
            write!(
                f,
                "WARNING: {} fails: the margin is below what the numerics resolve ({detail}); \
                 the certificate cannot be trusted at this level — enlarge the margin (raise \
                 γ or δ) or rescale the model",
                self.statement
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
            fix: None,
        };
        assert!(!c.holds());
        let text = c.to_string();
        assert!(
            text.starts_with("VIOLATED") && text.contains("0.9500"),
            "{text}"
        );
    }

    #[test]
    fn a_margin_below_the_resolution_is_a_warning() {
        let mut c = NumericalCheck {
            id: "hinf_level".into(),
            statement: "γ − ‖T‖∞ > 0".into(),
            margin: 1e-12,
            resolution: 1e-10,
            residual: 3e-15,
            condition: f64::NAN,
        };
        let text = c.to_string();
        assert!(
            text.starts_with("WARNING") && text.contains("residual 3.0e-15"),
            "{text}"
        );
        assert!(!text.contains("condition"), "{text}");
        c.margin = 1e-3;
        assert!(c.to_string().starts_with("resolved"));
    }
}

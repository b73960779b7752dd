//! Errors of the core crate: what went wrong, where, and how to fix it.

use thiserror::Error;

/// A number as a reader wants it in a message: plain where that is short, in exponent
/// form for very small or very large magnitudes (Rust's `{}` prints 1e-300 with 300
/// zeros).
pub fn readable(v: f64) -> String {
    let a = v.abs();
    if v != 0.0 && v.is_finite() && !(1e-4..1e15).contains(&a) {
        format!("{v:e}")
    } else {
        format!("{v}")
    }
}

/// A number with 7 significant digits (trailing zeros dropped), in exponent form when
/// very small or very large: for reports, where [`readable`]'s full precision is noise.
pub fn significant(v: f64) -> String {
    if !v.is_finite() {
        return format!("{v}");
    }
    if v == 0.0 {
        return "0".into();
    }
    let magnitude = v.abs().log10().floor();
    if !(-3.0..6.0).contains(&magnitude) {
        return format!("{v:.6e}");
    }
    let decimals = (6.0 - magnitude).max(0.0) as usize;
    let text = format!("{v:.decimals$}");
    if text.contains('.') {
        text.trim_end_matches('0').trim_end_matches('.').to_string()
    } else {
        text
    }
}

/// Result alias of the core crate.
pub type Result<T, E = Error> = core::result::Result<T, E>;

/// Everything that can go wrong in the core: bad parameters, dimension mismatches and
/// failures during a simulation. Every variant names the offending quantity, and for
/// run-time failures the simulation time, so the message alone says what to change.
#[derive(Debug, Clone, PartialEq, Error)]
#[non_exhaustive]
pub enum Error {
    /// A parameter is non-finite or outside its valid range.
    #[error("parameter `{name}` = {} is invalid: it must be {expected}", readable(*.value))]
    InvalidParameter {
        /// Parameter name as the user wrote it (e.g. `plant.J`).
        name: String,
        /// The rejected value.
        value: f64,
        /// The valid range, in words (e.g. "finite and > 0").
        expected: String,
    },
    /// Two pieces that must agree in size do not.
    #[error("dimension mismatch for {what}: expected {expected}, found {found}")]
    DimensionMismatch {
        /// What was being sized.
        what: String,
        /// The dimension required.
        expected: usize,
        /// The dimension given.
        found: usize,
    },
    /// The adaptive step size fell below what floating point can resolve.
    #[error(
        "step size underflow at t = {t}: h = {step:e} is too small to advance; the problem is \
         stiff or discontinuous here — loosen the tolerances, use a boundary-layer switching \
         law, or a sampled controller"
    )]
    StepSizeUnderflow {
        /// Simulation time of the failure.
        t: f64,
        /// The step size that was too small.
        step: f64,
    },
    /// The integrator used up its step budget.
    #[error(
        "step limit of {limit} steps reached at t = {t} before the end of the run; raise \
         `max_steps` or loosen the tolerances"
    )]
    StepLimit {
        /// Simulation time when the limit was hit.
        t: f64,
        /// The limit.
        limit: u64,
    },
    /// The adaptive integrator's stiffness test (Hairer's `dopri5.f`: h·λ > 3.25 on 15
    /// accepted steps without 6 in a row below it) says the problem has become stiff.
    #[error(
        "the problem seems to have become stiff at t = {t}: h·λ ≈ {h_lambda:.3} exceeds the \
         explicit method's stability bound 3.25 step after step; use an implicit or \
         fixed-step method, a boundary-layer switching law, or a sampled controller"
    )]
    Stiff {
        /// Simulation time of the first step of the stiff stretch.
        t: f64,
        /// The estimate h·‖∂f/∂y‖ of the last step.
        h_lambda: f64,
    },
    /// A state, control or derivative became NaN or infinite.
    #[error(
        "non-finite {what} at t = {t}{detail}: the closed loop diverged or a parameter is \
         extreme; reduce the step size or check the gains"
    )]
    NonFinite {
        /// Which quantity (e.g. "plant state", "control input").
        what: String,
        /// Simulation time.
        t: f64,
        /// Extra context (e.g. the last finite state), starting with `", "` when present.
        detail: String,
    },
    /// A state component left the bound set for the run.
    #[error(
        "state bound exceeded at t = {t}: {what} = {value}, |{what}| > {bound}, state = \
         {state}; the closed loop is leaving its intended region — check the gains, or raise \
         simulation.state_bound"
    )]
    BoundExceeded {
        /// Simulation time.
        t: f64,
        /// The component's name.
        what: String,
        /// Its value.
        value: f64,
        /// The bound.
        bound: f64,
        /// The whole plant state.
        state: String,
    },
    /// The integrator stopped the run; the state where it happened is attached.
    #[error("run stopped at t = {t} with plant state {state}: {cause}")]
    Stopped {
        /// Simulation time.
        t: f64,
        /// The plant state.
        state: String,
        /// The integrator's error.
        cause: Box<Error>,
    },
    /// Switching events accumulated (a Zeno point, docs/method.md §17.6): more than
    /// `count` events of the discontinuity treatment within `span` seconds.
    #[error(
        "{count} switching events within {span:e} s up to t = {t} (last on {function}), \
         state = {state}: the switching accumulates here (a Zeno point); with \
         `discontinuities = \"events\"` this is a sliding motion — use \"filippov\" — \
         otherwise use a boundary-layer switching law or a sampled controller"
    )]
    Zeno {
        /// Simulation time of the last event.
        t: f64,
        /// Number of events in the window.
        count: usize,
        /// Length of the window (s).
        span: f64,
        /// The event function of the last event, e.g. `switching function ψ_1`.
        function: String,
        /// The plant state.
        state: String,
    },
    /// A matrix that must be invertible is (numerically) singular.
    #[error("{what} is singular at t = {t}: {hint}")]
    Singular {
        /// Which matrix (e.g. "DB").
        what: String,
        /// Simulation time (or the time the matrix was evaluated at).
        t: f64,
        /// How to fix it.
        hint: String,
    },
    /// A configuration that is well-formed but cannot be used.
    #[error("invalid configuration: {0}")]
    Config(String),
    /// An H∞ norm could not be computed (docs/method.md §10).
    #[error(transparent)]
    Norm(#[from] crate::hinf::norm::NormError),
    /// A Riccati equation has no (computable) stabilising solution (docs/method.md §11).
    #[error(transparent)]
    Care(#[from] crate::hinf::care::CareError),
    /// An H∞ Riccati design failed for a reason other than its level γ, or no level is
    /// achievable (docs/method.md §11).
    #[error("H∞ Riccati design at γ = {gamma}: {failure}", gamma = .0.gamma(), failure = .0)]
    Riccati(crate::hinf::riccati::RiccatiFailure),
}

impl Error {
    /// Shorthand for [`Error::InvalidParameter`].
    pub fn invalid(name: impl Into<String>, value: f64, expected: impl Into<String>) -> Self {
        Error::InvalidParameter {
            name: name.into(),
            value,
            expected: expected.into(),
        }
    }
}

/// Checks that a parameter is finite and strictly positive.
pub fn require_positive(name: &str, value: f64) -> Result<()> {
    if value.is_finite() && value > 0.0 {
        Ok(())
    } else {
        Err(Error::invalid(name, value, "finite and > 0"))
    }
}

/// Checks that a parameter is finite and non-negative.
pub fn require_non_negative(name: &str, value: f64) -> Result<()> {
    if value.is_finite() && value >= 0.0 {
        Ok(())
    } else {
        Err(Error::invalid(name, value, "finite and >= 0"))
    }
}

/// Checks that a parameter is finite.
pub fn require_finite(name: &str, value: f64) -> Result<()> {
    if value.is_finite() {
        Ok(())
    } else {
        Err(Error::invalid(name, value, "finite"))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn parameter_checks_name_the_parameter_and_range() {
        let e = require_positive("plant.J", -1.0).unwrap_err();
        assert_eq!(
            e.to_string(),
            "parameter `plant.J` = -1 is invalid: it must be finite and > 0"
        );
        assert!(require_positive("a", f64::NAN).is_err());
        assert!(require_non_negative("a", 0.0).is_ok());
        assert!(require_finite("a", f64::INFINITY).is_err());
    }
}

//! Parameters checked once, then built (linfa's `ParamGuard` pattern).
//!
//! Parameters are plain serde data, as a scenario file writes them. [`Validate::check`]
//! turns them into [`Checked`] parameters — the only way to make one — and what is built
//! from checked parameters ([`Build`]) never validates them again. The built object (a
//! controller, a design) is read-only; what belongs to one run is not in it but in the
//! simulator's run (see [`crate::Controller::start`]).
//!
//! ```
//! use ismh::{Build, Checked, Error, Result, Validate};
//!
//! /// A gain that must be positive.
//! struct GainParams { k: f64 }
//! struct Gain(f64);
//!
//! impl Validate for GainParams {
//!     fn validate(&self) -> Result<()> {
//!         ismh::error::require_positive("controller.k", self.k)
//!     }
//! }
//! impl Build<()> for GainParams {
//!     type Output = Gain;
//!     fn build_checked(params: &Checked<Self>, _: ()) -> Result<Gain> {
//!         Ok(Gain(params.k)) // checked already: no validation here
//!     }
//! }
//!
//! let checked = GainParams { k: 2.0 }.check()?;
//! assert_eq!(checked.build(())?.0, 2.0);
//! let err = GainParams { k: -1.0 }.check().err().unwrap();
//! assert!(matches!(err, Error::InvalidParameter { .. }), "{err}");
//! # Ok::<(), ismh::Error>(())
//! ```

use core::ops::Deref;

use serde::Serialize;

use crate::error::Result;

/// Parameters with a check of every field.
pub trait Validate {
    /// Checks every parameter (finite, in range, consistent).
    ///
    /// # Errors
    /// The first invalid parameter: [`crate::Error::InvalidParameter`] with its key path
    /// (e.g. `controller.k_pc`), its value and its valid range, or the error of the
    /// inconsistency found (e.g. [`crate::Error::Singular`] for a surface with DB
    /// singular).
    fn validate(&self) -> Result<()>;

    /// The parameters, checked once: [`Checked::new`].
    ///
    /// # Errors
    /// As [`Validate::validate`].
    fn check(self) -> Result<Checked<Self>>
    where
        Self: Sized,
    {
        Checked::new(self)
    }
}

/// Parameters that passed [`Validate::validate`]: made only by [`Checked::new`] (or
/// [`Validate::check`]), read-only afterwards (through [`Deref`]), so they stay valid.
#[derive(Clone, Debug, PartialEq, Serialize)]
#[serde(transparent)]
pub struct Checked<P>(P);

impl<P: Validate> Checked<P> {
    /// Checks `params`.
    ///
    /// # Errors
    /// As [`Validate::validate`].
    pub fn new(params: P) -> Result<Self> {
        params.validate()?;
        Ok(Checked(params))
    }
}

impl<P> Checked<P> {
    /// The parameters.
    pub fn get(&self) -> &P {
        &self.0
    }

    /// The parameters, as plain (unchecked) data again, e.g. to edit them.
    pub fn into_inner(self) -> P {
        self.0
    }

    /// What the parameters build with `input` (e.g. a controller from its reference):
    /// [`Build::build_checked`].
    ///
    /// # Errors
    /// Those of the construction, never a parameter check.
    pub fn build<I>(&self, input: I) -> Result<P::Output>
    where
        P: Build<I>,
    {
        P::build_checked(self, input)
    }
}

impl<P> Deref for Checked<P> {
    type Target = P;

    fn deref(&self) -> &P {
        &self.0
    }
}

impl<P> AsRef<P> for Checked<P> {
    fn as_ref(&self) -> &P {
        &self.0
    }
}

/// What checked parameters build from an input: a controller from its reference, a
/// design from nothing (`Input = ()`).
pub trait Build<Input>: Validate + Sized {
    /// The built object.
    type Output;

    /// Builds from checked parameters, without validating them again.
    ///
    /// # Errors
    /// Failures of the construction itself (e.g. a Riccati equation without solution).
    fn build_checked(params: &Checked<Self>, input: Input) -> Result<Self::Output>;
}

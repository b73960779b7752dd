//! The scalar type every numeric part of the framework is generic over.

use core::fmt::{Debug, Display};

use nalgebra::RealField;
use num_traits::{FromPrimitive, ToPrimitive};

/// A real floating-point scalar: `f64` in practice, `f32` where memory matters.
///
/// One alias over [`nalgebra::RealField`] (matrix algebra, `sin`, `abs`, …) and the
/// `num-traits` conversions, so generic code names a single bound. All scalar maths in
/// generic code goes through `RealField` methods, which keeps method calls unambiguous.
pub trait Scalar:
    RealField + Copy + FromPrimitive + ToPrimitive + Debug + Display + Send + Sync + 'static
{
}

impl<T> Scalar for T where
    T: RealField + Copy + FromPrimitive + ToPrimitive + Debug + Display + Send + Sync + 'static
{
}

/// Converts an `f64` literal into the scalar type (exact for `f64`, rounded for `f32`).
#[inline(always)]
pub fn lit<T: Scalar>(value: f64) -> T {
    nalgebra::convert(value)
}

/// Converts a scalar to `f64` for reporting (metrics, files); non-representable values map
/// to NaN, which downstream checks treat as non-finite.
#[inline]
pub fn to_f64<T: Scalar>(value: T) -> f64 {
    value.to_f64().unwrap_or(f64::NAN)
}

/// Sign function with `sgn(0) = 0`, as used in the switching laws (docs/method.md §2).
#[inline(always)]
pub fn sgn<T: Scalar>(value: T) -> T {
    if value > T::zero() {
        T::one()
    } else if value < T::zero() {
        -T::one()
    } else {
        T::zero()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sign_is_zero_at_zero_and_unit_elsewhere() {
        assert_eq!(sgn(0.0_f64), 0.0);
        assert_eq!(sgn(-3.0_f64), -1.0);
        assert_eq!(sgn(2.5_f32), 1.0);
        assert_eq!(lit::<f32>(0.5), 0.5_f32);
        assert!(to_f64(f64::NAN).is_nan());
    }
}

//! States that an [`Integrator`](crate::sim::integrator::Integrator) can advance.
//!
//! A closed loop integrates the plant state together with the controller state (the
//! integral of the sliding surface, docs/method.md §2). Const-generic dimensions cannot be added on
//! stable Rust, so instead of one `SVector<T, N + K>` the framework integrates any
//! [`OdeState`]: a fixed-size vector, or an [`Augmented`] pair of two of them. Both live on
//! the stack and are `Copy`, so integration allocates nothing.

use nalgebra::SVector;
use serde::{Deserialize, Serialize};

use crate::scalar::Scalar;

/// A fixed-size real vector space element that integrators can combine linearly.
pub trait OdeState<T: Scalar>: Copy + core::fmt::Debug + PartialEq {
    /// Number of scalar components.
    const DIM: usize;

    /// The zero element.
    fn zero() -> Self;

    /// `self + a·x`.
    fn add_scaled(&self, a: T, x: &Self) -> Self;

    /// Component `i` (`0 ≤ i < DIM`), in a fixed order; out-of-range indices give zero.
    fn component(&self, i: usize) -> T;

    /// `true` when every component is finite.
    fn is_finite(&self) -> bool {
        (0..Self::DIM).all(|i| self.component(i).is_finite())
    }
}

impl<T: Scalar, const D: usize> OdeState<T> for SVector<T, D> {
    const DIM: usize = D;

    #[inline(always)]
    fn zero() -> Self {
        SVector::zeros()
    }

    #[inline(always)]
    fn add_scaled(&self, a: T, x: &Self) -> Self {
        self + x * a
    }

    #[inline(always)]
    fn component(&self, i: usize) -> T {
        if i < D {
            self[i]
        } else {
            T::zero()
        }
    }

    #[inline(always)]
    fn is_finite(&self) -> bool {
        self.iter().all(|v| v.is_finite())
    }
}

/// Two states integrated as one: typically the plant state and the controller state.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Augmented<A, B> {
    /// First part (the plant state in a closed loop).
    pub plant: A,
    /// Second part (the controller state in a closed loop).
    pub controller: B,
}

impl<T: Scalar, A: OdeState<T>, B: OdeState<T>> OdeState<T> for Augmented<A, B> {
    const DIM: usize = A::DIM + B::DIM;

    #[inline(always)]
    fn zero() -> Self {
        Augmented {
            plant: A::zero(),
            controller: B::zero(),
        }
    }

    #[inline(always)]
    fn add_scaled(&self, a: T, x: &Self) -> Self {
        Augmented {
            plant: self.plant.add_scaled(a, &x.plant),
            controller: self.controller.add_scaled(a, &x.controller),
        }
    }

    #[inline(always)]
    fn component(&self, i: usize) -> T {
        if i < A::DIM {
            self.plant.component(i)
        } else {
            self.controller.component(i - A::DIM)
        }
    }

    #[inline(always)]
    fn is_finite(&self) -> bool {
        self.plant.is_finite() && self.controller.is_finite()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::{Vector1, Vector2};

    #[test]
    fn augmented_state_is_the_direct_sum() {
        let a = Augmented {
            plant: Vector2::new(1.0, 2.0),
            controller: Vector1::new(3.0),
        };
        let b = a.add_scaled(2.0, &a);
        assert_eq!(
            <Augmented<Vector2<f64>, Vector1<f64>> as OdeState<f64>>::DIM,
            3
        );
        assert_eq!(
            [b.component(0), b.component(1), b.component(2)],
            [3.0, 6.0, 9.0]
        );
        assert_eq!(b.component(3), 0.0);
        assert!(b.is_finite());
        let z = Augmented::<Vector2<f64>, Vector1<f64>>::zero();
        assert!(!z.add_scaled(f64::NAN, &a).is_finite());
    }

    /// `is_finite` is the trait's definition, every component finite, for a non-finite
    /// value in any one component of either part (and for the empty controller state).
    #[test]
    fn finiteness_is_that_of_every_component() {
        for bad in [f64::NAN, f64::INFINITY, f64::NEG_INFINITY] {
            for i in 0..3 {
                let mut v = [1.0, -2.0, 3.0];
                v[i] = bad;
                let a = Augmented {
                    plant: Vector2::new(v[0], v[1]),
                    controller: Vector1::new(v[2]),
                };
                let by_component = (0..3).all(|k| a.component(k).is_finite());
                assert!(!by_component && !a.is_finite(), "{bad} at {i}");
            }
        }
        let empty = Augmented {
            plant: Vector2::new(1.0, 2.0),
            controller: nalgebra::SVector::<f64, 0>::zeros(),
        };
        assert!(empty.is_finite());
    }
}

//! ODEs with closed-form solutions, shared by the integrator benches and the `peers` and
//! `work_precision` examples.
#![allow(dead_code)] // each user takes a part

use nalgebra::SVector;

/// `ẏ = f(t, y)` on `[t0, t1]` from `y0`, with its exact solution.
#[derive(Clone, Copy)]
pub struct Problem<const D: usize> {
    /// Short name used in bench ids and tables.
    pub name: &'static str,
    /// Start time.
    pub t0: f64,
    /// End time.
    pub t1: f64,
    /// Initial value.
    pub y0: [f64; D],
    /// The right-hand side.
    pub rhs: fn(f64, &SVector<f64, D>) -> SVector<f64, D>,
    /// The exact solution.
    pub exact: fn(f64) -> [f64; D],
}

impl<const D: usize> Problem<D> {
    /// The initial value as a vector.
    pub fn initial(&self) -> SVector<f64, D> {
        SVector::from(self.y0)
    }

    /// max |yᵢ − y_exact,ᵢ(t1)|.
    pub fn error(&self, y: &SVector<f64, D>) -> f64 {
        let exact = (self.exact)(self.t1);
        (0..D).fold(0.0, |m, i| m.max((y[i] - exact[i]).abs()))
    }
}

fn decay_rhs(_t: f64, y: &SVector<f64, 1>) -> SVector<f64, 1> {
    -y
}

/// ẏ = −y, y(0) = 1 on [0, 10]: y = e^(−t).
pub const DECAY: Problem<1> = Problem {
    name: "decay",
    t0: 0.0,
    t1: 10.0,
    y0: [1.0],
    rhs: decay_rhs,
    exact: |t| [(-t).exp()],
};

fn oscillator_rhs(_t: f64, y: &SVector<f64, 2>) -> SVector<f64, 2> {
    SVector::<f64, 2>::new(y[1], -y[0])
}

/// ÿ = −y, (y, ẏ)(0) = (1, 0) on [0, 10]: y = cos t.
pub const OSCILLATOR: Problem<2> = Problem {
    name: "oscillator",
    t0: 0.0,
    t1: 10.0,
    y0: [1.0, 0.0],
    rhs: oscillator_rhs,
    exact: |t| [t.cos(), -t.sin()],
};

fn logistic_rhs(_t: f64, y: &SVector<f64, 1>) -> SVector<f64, 1> {
    SVector::<f64, 1>::new(y[0] * (1.0 - y[0]))
}

/// ẏ = y(1 − y), y(0) = 0.1 on [0, 10]: y = 1/(1 + 9e^(−t)).
pub const LOGISTIC: Problem<1> = Problem {
    name: "logistic",
    t0: 0.0,
    t1: 10.0,
    y0: [0.1],
    rhs: logistic_rhs,
    exact: |t| [1.0 / (1.0 + 9.0 * (-t).exp())],
};

fn gaussian_rhs(t: f64, y: &SVector<f64, 1>) -> SVector<f64, 1> {
    y * (-2.0 * t)
}

/// ẏ = −2t y, y(0) = 1 on [0, 3]: y = e^(−t²) (time-dependent).
pub const GAUSSIAN: Problem<1> = Problem {
    name: "gaussian",
    t0: 0.0,
    t1: 3.0,
    y0: [1.0],
    rhs: gaussian_rhs,
    exact: |t| [(-t * t).exp()],
};

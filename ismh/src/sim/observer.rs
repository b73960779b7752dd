//! Observers: one interface for whatever watches a computation that produces its outputs
//! one after another — a progress bar, a recorder, a sweep's bookkeeping (the observers
//! of argmin's `Executor`).
//!
//! An [`Observer`] is told the extent of the computation once
//! ([`Observer::observe_init`]), then sees every output with its position
//! ([`Observer::observe`]), then is told the end ([`Observer::observe_final`]). For a
//! simulation ([`crate::Simulator::add_observer`]) the outputs are the recorded
//! [`Sample`]s on the output grid, the positions their simulated time t, and the extent
//! [start, end]: an observer is called once per output sample, never per integration
//! stage, so it costs nothing in the hot loop. The recorded trajectory itself is the
//! simulator's built-in observer (`Vec<Sample>` records within its reserved capacity).
//! For a sweep the outputs are the finished runs and the positions the number of runs
//! done.
//!
//! Observers of dimension-free outputs ([`SampleRow`]: the time and the values in column
//! order) watch runs of any dimensions through [`AsRows`], as the scenario layer's do.
//!
//! ```
//! use ismh::{AsRows, Observer, Sample, SampleRow};
//!
//! /// Counts the samples and keeps the last time.
//! #[derive(Default)]
//! struct Count { samples: usize, last: f64, span: (f64, f64) }
//! impl<S: ?Sized> Observer<S> for Count {
//!     fn observe_init(&mut self, start: f64, end: f64) { self.span = (start, end); }
//!     fn observe(&mut self, t: f64, _: &S) { self.samples += 1; self.last = t; }
//! }
//! let mut rows = AsRows(Count::default());
//! let sample = Sample::<f64, 1, 1, 0> {
//!     t: 0.5, state: [1.0].into(), reference: 0.0, error: [-1.0].into(),
//!     sliding: [0.0].into(), nominal: [0.0].into(), switching: [0.0].into(),
//!     input: [0.0].into(), command: [0.0].into(), matched: [0.0].into(),
//!     unmatched: nalgebra::SVector::zeros(), equivalent: None,
//! };
//! Observer::<Sample<f64, 1, 1, 0>>::observe_init(&mut rows, 0.0, 1.0);
//! rows.observe(sample.time(), &sample);
//! assert_eq!((rows.0.samples, rows.0.last, rows.0.span), (1, 0.5, (0.0, 1.0)));
//! ```

use crate::scalar::{to_f64, Scalar};
use crate::sim::simulator::Sample;

/// Watches a computation's outputs, once each (argmin's `Observe`).
///
/// Observers do not fail: one that can (e.g. a file writer) keeps its first error and
/// reports it when asked after the computation.
pub trait Observer<S: ?Sized> {
    /// Called once before the first output, with the extent the positions will cover: a
    /// run's start and end time, a sweep's 0 and number of runs.
    fn observe_init(&mut self, _start: f64, _end: f64) {}

    /// Called once per output, with its position: for a run the simulated time t of the
    /// recorded sample, for a sweep the number of runs done.
    fn observe(&mut self, position: f64, output: &S);

    /// Called once after the last output, also when the computation stopped early.
    fn observe_final(&mut self) {}
}

/// No observer.
impl<S: ?Sized> Observer<S> for () {
    #[inline]
    fn observe(&mut self, _: f64, _: &S) {}
}

impl<S: ?Sized, O: Observer<S> + ?Sized> Observer<S> for &mut O {
    fn observe_init(&mut self, start: f64, end: f64) {
        (**self).observe_init(start, end);
    }
    fn observe(&mut self, position: f64, output: &S) {
        (**self).observe(position, output);
    }
    fn observe_final(&mut self) {
        (**self).observe_final();
    }
}

impl<S: ?Sized, O: Observer<S> + ?Sized> Observer<S> for Box<O> {
    fn observe_init(&mut self, start: f64, end: f64) {
        (**self).observe_init(start, end);
    }
    fn observe(&mut self, position: f64, output: &S) {
        (**self).observe(position, output);
    }
    fn observe_final(&mut self) {
        (**self).observe_final();
    }
}

/// An observer that may be absent (a progress bar off a terminal): `None` watches nothing.
impl<S: ?Sized, O: Observer<S>> Observer<S> for Option<O> {
    fn observe_init(&mut self, start: f64, end: f64) {
        if let Some(o) = self {
            o.observe_init(start, end);
        }
    }
    fn observe(&mut self, position: f64, output: &S) {
        if let Some(o) = self {
            o.observe(position, output);
        }
    }
    fn observe_final(&mut self) {
        if let Some(o) = self {
            o.observe_final();
        }
    }
}

/// Two observers, called in order.
impl<S: ?Sized, A: Observer<S>, B: Observer<S>> Observer<S> for (A, B) {
    fn observe_init(&mut self, start: f64, end: f64) {
        self.0.observe_init(start, end);
        self.1.observe_init(start, end);
    }
    fn observe(&mut self, position: f64, output: &S) {
        self.0.observe(position, output);
        self.1.observe(position, output);
    }
    fn observe_final(&mut self) {
        self.0.observe_final();
        self.1.observe_final();
    }
}

/// The recorded trajectory: keeps every sample while its reserved capacity lasts and never
/// grows (so recording allocates nothing once the capacity is reserved, as
/// [`crate::Simulator::prepare`] does for the whole output grid).
impl<T: Scalar, const N: usize, const M: usize, const P: usize> Observer<Sample<T, N, M, P>>
    for Vec<Sample<T, N, M, P>>
{
    #[inline]
    fn observe(&mut self, _: f64, sample: &Sample<T, N, M, P>) {
        if self.len() < self.capacity() {
            self.push(*sample);
        }
    }
}

/// A recorded sample without its dimensions: its time and its values in the order of
/// [`crate::Run::columns`].
pub trait SampleRow {
    /// The sample's time t.
    fn time(&self) -> f64;

    /// Appends the sample's values in column order.
    fn push_values(&self, row: &mut Vec<f64>);
}

impl<T: Scalar, const N: usize, const M: usize, const P: usize> SampleRow for Sample<T, N, M, P> {
    fn time(&self) -> f64 {
        to_f64(self.t)
    }

    fn push_values(&self, row: &mut Vec<f64>) {
        Sample::push_values(self, row);
    }
}

/// Lets an observer of dimension-free samples ([`SampleRow`]) watch a run of any
/// dimensions.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct AsRows<O>(pub O);

impl<O, T, const N: usize, const M: usize, const P: usize> Observer<Sample<T, N, M, P>>
    for AsRows<O>
where
    O: Observer<dyn SampleRow>,
    T: Scalar,
{
    fn observe_init(&mut self, start: f64, end: f64) {
        self.0.observe_init(start, end);
    }
    fn observe(&mut self, position: f64, sample: &Sample<T, N, M, P>) {
        self.0.observe(position, sample as &dyn SampleRow);
    }
    fn observe_final(&mut self) {
        self.0.observe_final();
    }
}

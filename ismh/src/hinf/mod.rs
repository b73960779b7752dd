//! Nonlinear H∞ state feedback and its certificates (docs/method.md §3, §10–§14):
//! storage functions and the HJI residual, the linear H∞ norm, the state-feedback Riccati
//! design, the HJI verifier, certified regions and periodic storage functions.
//!
//! The items of [`storage`] are also re-exported here, so `ismh::hinf::NonlinearHInf`
//! and `ismh::NonlinearHInf` name the same thing.

pub mod care;
pub mod eigen;
pub mod norm;
pub mod periodic;
pub mod region;
pub mod riccati;
pub mod storage;
pub mod verify;

pub use storage::{
    hji_residual, HInfController, HjiTerms, NonlinearHInf, PerformanceOutput, QuadraticStorage,
    StorageFunction, WeightedStateOutput, ZeroFeedback,
};

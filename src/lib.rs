//! Facade of the ismh workspace.
pub use ismh;

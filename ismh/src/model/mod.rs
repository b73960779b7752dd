//! The system class (docs/method.md §1): control-affine plants, their linear special
//! case, the splitting of a physical disturbance channel into matched and unmatched parts
//! (§12), and linearisation about an operating point (§13).

pub mod channels;
pub mod linearize;
pub mod system;

//! The `ismh` command line.
fn main() {}

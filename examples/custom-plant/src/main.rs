//! The whole `ismh` command line, with this crate's plant registered.
//!
//! `cargo run -p custom-plant -- run examples/custom-plant/friction.toml`

// The plugin lives in this crate's library; naming the crate once links it in, so its
// registration is seen (a plugin crate the binary never references contributes nothing).
use custom_plant as _;

fn main() -> std::process::ExitCode {
    ismh_cli::main()
}

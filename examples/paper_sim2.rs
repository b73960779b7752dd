//! The paper's simulation 2 (both controllers, 10 s).
//!
//! `cargo run --release --example paper_sim2 -- --help` lists the options.
fn main() -> std::process::ExitCode {
    ismh_cli::examples::example_main(ismh_cli::examples::PaperExample::Sim2)
}

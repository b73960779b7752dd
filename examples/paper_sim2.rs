//! The paper's simulation 2 (both controllers, 10 s).
//!
//! `cargo run --release --example paper_sim2 -- --help` lists the options.
fn main() -> std::process::ExitCode {
    ismh_suite::paper::examples::example_main(ismh_suite::paper::examples::PaperExample::Sim2)
}

//! The paper's Figure 7 run (iSMH, H∞ term off for t < 2.5 s, 5 s).
//!
//! `cargo run --release --example paper_fig7 -- --help` lists the options.
fn main() -> std::process::ExitCode {
    ismh_suite::paper::examples::example_main(ismh_suite::paper::examples::PaperExample::Figure7)
}

//! The `ismh` command line: `ismh --help`.
fn main() -> std::process::ExitCode {
    ismh_cli::main()
}

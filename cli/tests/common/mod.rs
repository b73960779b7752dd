//! Helpers shared by the command-line tests: the real `ismh` binary, fresh temporary
//! folders and the repository's scenario files.
#![allow(dead_code)] // each test file uses a part

use std::path::PathBuf;
use std::process::{Command, Output};
use std::sync::atomic::{AtomicUsize, Ordering};

/// The `ismh` binary of this build, ready for arguments.
pub fn ismh() -> Command {
    Command::new(env!("CARGO_BIN_EXE_ismh"))
}

/// Runs `ismh` with `args` and waits for it.
pub fn ismh_output(args: &[&str]) -> Output {
    ismh().args(args).output().unwrap()
}

/// What the command wrote to standard error.
pub fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

/// What the command wrote to standard output.
pub fn stdout(o: &Output) -> String {
    String::from_utf8_lossy(&o.stdout).into_owned()
}

/// A fresh, empty temporary folder named after the test process and `tag`.
pub fn temp(tag: &str) -> PathBuf {
    static N: AtomicUsize = AtomicUsize::new(0);
    let dir = std::env::temp_dir().join(format!(
        "ismh-cli-{}-{tag}-{}",
        std::process::id(),
        N.fetch_add(1, Ordering::SeqCst)
    ));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

/// The repository's scenario file `scenarios/<name>.toml`.
pub fn scenario_file(name: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("..")
        .join("scenarios")
        .join(format!("{name}.toml"))
}

/// The text of the scenario file `name` with its end time of 10 s replaced by `end`.
pub fn scenario_text(name: &str, end: f64) -> String {
    std::fs::read_to_string(scenario_file(name))
        .unwrap()
        .replace("end = 10.0", &format!("end = {end}"))
}

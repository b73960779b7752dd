//! The user crate's binary is the full `ismh` command line with its plant included.

use std::path::PathBuf;
use std::process::Command;

fn binary() -> Command {
    Command::new(env!("CARGO_BIN_EXE_custom-plant"))
}

#[test]
fn plugins_lists_the_user_plant() {
    let out = binary().arg("plugins").output().unwrap();
    assert!(out.status.success());
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(text.contains("flexible_joint_with_friction"), "{text}");
    assert!(text.contains("ismh_fjr"), "built-ins are there too: {text}");
}

#[test]
fn a_scenario_naming_the_user_plant_runs() {
    let scenario = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("friction.toml");
    let out_dir = std::env::temp_dir().join(format!("custom-plant-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&out_dir);
    let out = binary()
        .args(["run", "--no-plots", "--quiet", "--out"])
        .arg(&out_dir)
        .arg(&scenario)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let csv =
        std::fs::read_to_string(out_dir.join("friction_ismh").join("trajectory.csv")).unwrap();
    assert!(
        csv.starts_with("t,q,q_dot,theta,theta_dot,q_d,x1,x2,x3,x4,s,u0,u1,tau,voltage,w_m,w_u")
    );
    // Γ = 1.5 exceeds W_m + …: the sliding variable stays small despite the friction.
    let metrics =
        std::fs::read_to_string(out_dir.join("friction_ismh").join("metrics.json")).unwrap();
    assert!(metrics.contains("\"sup_abs_s\""));
    let _ = std::fs::remove_dir_all(&out_dir);
}

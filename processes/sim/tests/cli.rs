//! The command line (clap): `--help` exits 0 and lists the options; a bad value or an unknown
//! option is a usage error, exit 2, naming the option. Nothing here starts the simulation (no model or bus is loaded).

use std::process::{Command, Output};

fn run(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_artemis-sim"))
        .args(args)
        .output()
        .unwrap()
}

fn usage_error(args: &[&str], option: &str) {
    let o = run(args);
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{args:?}: {err}");
    assert!(err.contains(option), "{args:?}: {err}");
}

#[test]
fn help_exits_0_and_lists_the_options() {
    let o = run(&["--help"]);
    assert_eq!(o.status.code(), Some(0));
    let out = String::from_utf8_lossy(&o.stdout);
    for option in [
        "--config",
        "--model",
        "--scene",
        "--lockstep",
        "--realtime",
        "--wait-ms",
        "--max-ticks",
        "--bus-prefix",
        "--status-every",
        "--no-safety",
        "--fault-error-byte",
        "--rt-priority",
    ] {
        assert!(out.contains(option), "{option} missing from --help: {out}");
    }
}

#[test]
fn bad_arguments_exit_2_naming_the_option() {
    usage_error(
        &["--fault-error-byte", "left_knee_pitch:10"],
        "--fault-error-byte",
    );
    usage_error(&["--fault-error-byte", "3:10:0x1ff"], "--fault-error-byte");
    usage_error(&["--fault-error-byte", "99:10:1"], "--fault-error-byte");
    usage_error(&["--wait-ms", "0"], "--wait-ms");
    usage_error(&["--wait-ms", "nan"], "--wait-ms");
    usage_error(&["--max-ticks", "-1"], "--max-ticks");
    usage_error(&["--status-every", "x"], "--status-every");
    usage_error(&["--rt-priority", "0"], "--rt-priority");
    usage_error(&["--scene"], "--scene");
    usage_error(&["--frobnicate"], "--frobnicate");
}

#[test]
fn a_missing_config_file_is_an_operational_error_exit_1() {
    let o = run(&["--config", "/nonexistent/artemis-sim-test.toml"]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(1), "{err}");
    assert!(err.contains("artemis-sim-test.toml"), "{err}");
}

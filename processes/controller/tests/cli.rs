//! The command line (clap): `--help` exits 0 and lists the options; a bad value or an unknown
//! option is a usage error, exit 2, naming the option. Nothing here starts the controller (no config or bus is opened).

use std::process::{Command, Output};

fn run(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_artemis-controller"))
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
        "--bus-prefix",
        "--lockstep",
        "--no-auto-stand",
        "--auto-stand",
        "--export-qp",
        "--export-qp-every",
        "--export-qp-max",
        "--fault-nan-after-tick",
        "--fault-posture",
        "--fault-velocity-step",
        "--fault-oscillation",
        "config/controller.toml",
    ] {
        assert!(out.contains(option), "{option} missing from --help: {out}");
    }
}

#[test]
fn bad_arguments_exit_2_naming_the_option() {
    usage_error(&["--config"], "--config");
    usage_error(&["--export-qp-every", "2"], "--export-qp");
    usage_error(
        &["--export-qp", "x.jsonl", "--export-qp-every", "0"],
        "--export-qp-every",
    );
    usage_error(
        &["--export-qp", "x.jsonl", "--export-qp-max", "-1"],
        "--export-qp-max",
    );
    usage_error(
        &["--fault-nan-after-tick", "soon"],
        "--fault-nan-after-tick",
    );
    usage_error(&["--fault-posture", "left_knee:10:1"], "--fault-posture");
    usage_error(
        &["--fault-velocity-step", "neck_pan:10"],
        "--fault-velocity-step",
    );
    usage_error(
        &["--fault-oscillation", "neck_pan:10:0.1:inf"],
        "--fault-oscillation",
    );
    usage_error(
        &[
            "--fault-posture",
            "neck_pan:1:1",
            "--fault-oscillation",
            "neck_pan:1:1:1",
        ],
        "--fault-oscillation",
    );
    usage_error(&["--frobnicate"], "--frobnicate");
}

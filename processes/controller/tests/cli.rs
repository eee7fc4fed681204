//! The command line (clap): `--help` exits 0 and lists the options; a bad value or an unknown
//! option is a usage error, exit 2, naming the option. Nothing here starts the controller (no config or bus is opened).

use artemis_cli::check;

const EXE: &str = env!("CARGO_BIN_EXE_artemis-controller");

#[test]
fn help_exits_0_and_lists_the_options() {
    check::help_lists(
        EXE,
        &["--help"],
        &[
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
        ],
    );
}

#[test]
fn bad_arguments_exit_2_naming_the_option() {
    check::usage_error(EXE, &["--config"], "--config");
    check::usage_error(EXE, &["--export-qp-every", "2"], "--export-qp");
    check::usage_error(
        EXE,
        &["--export-qp", "x.jsonl", "--export-qp-every", "0"],
        "--export-qp-every",
    );
    check::usage_error(
        EXE,
        &["--export-qp", "x.jsonl", "--export-qp-max", "-1"],
        "--export-qp-max",
    );
    check::usage_error(
        EXE,
        &["--fault-nan-after-tick", "soon"],
        "--fault-nan-after-tick",
    );
    check::usage_error(
        EXE,
        &["--fault-posture", "left_knee:10:1"],
        "--fault-posture",
    );
    check::usage_error(
        EXE,
        &["--fault-velocity-step", "neck_pan:10"],
        "--fault-velocity-step",
    );
    check::usage_error(
        EXE,
        &["--fault-oscillation", "neck_pan:10:0.1:inf"],
        "--fault-oscillation",
    );
    check::usage_error(
        EXE,
        &[
            "--fault-posture",
            "neck_pan:1:1",
            "--fault-oscillation",
            "neck_pan:1:1:1",
        ],
        "--fault-oscillation",
    );
    check::usage_error(EXE, &["--frobnicate"], "--frobnicate");
}

//! The command line (clap): `--help` exits 0 and lists the options; a bad value or an unknown
//! option is a usage error, exit 2, naming the option. Nothing here starts the simulation (no model or bus is loaded).

use artemis_cli::check;

const EXE: &str = env!("CARGO_BIN_EXE_artemis-sim");

#[test]
fn help_exits_0_and_lists_the_options() {
    check::help_lists(
        EXE,
        &["--help"],
        &[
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
        ],
    );
}

#[test]
fn bad_arguments_exit_2_naming_the_option() {
    check::usage_error(
        EXE,
        &["--fault-error-byte", "left_knee_pitch:10"],
        "--fault-error-byte",
    );
    check::usage_error(
        EXE,
        &["--fault-error-byte", "3:10:0x1ff"],
        "--fault-error-byte",
    );
    check::usage_error(
        EXE,
        &["--fault-error-byte", "99:10:1"],
        "--fault-error-byte",
    );
    check::usage_error(EXE, &["--wait-ms", "0"], "--wait-ms");
    check::usage_error(EXE, &["--wait-ms", "nan"], "--wait-ms");
    check::usage_error(EXE, &["--max-ticks", "-1"], "--max-ticks");
    check::usage_error(EXE, &["--status-every", "x"], "--status-every");
    check::usage_error(EXE, &["--rt-priority", "0"], "--rt-priority");
    check::usage_error(EXE, &["--scene"], "--scene");
    check::usage_error(EXE, &["--frobnicate"], "--frobnicate");
}

#[test]
fn a_missing_config_file_is_an_operational_error_exit_1() {
    let o = check::run(EXE, &["--config", "/nonexistent/artemis-sim-test.toml"]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(1), "{err}");
    assert!(err.contains("artemis-sim-test.toml"), "{err}");
}

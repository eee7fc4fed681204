//! The command line (clap): `--help` exits 0 and lists the options; a bad value or an unknown
//! option is a usage error, exit 2, naming the option. Nothing here starts the simulation.

use artemis_cli::check;

const EXE: &str = env!("CARGO_BIN_EXE_estimation-eval");

#[test]
fn help_exits_0_and_lists_the_options() {
    check::help_lists(
        EXE,
        &["--help"],
        &[
            "--duration",
            "--imu-noise",
            "--policy",
            "--drop",
            "--sway",
            "--push",
            "--push-duration",
            "--csv",
            "residual",
        ],
    );
}

#[test]
fn bad_arguments_exit_2_naming_the_option() {
    check::usage_error(EXE, &["--duration", "long"], "--duration");
    check::usage_error(EXE, &["--policy", "guess"], "--policy");
    check::usage_error(EXE, &["--imu-noise", "-1"], "--imu-noise");
    check::usage_error(EXE, &["--csv"], "--csv");
    check::usage_error(EXE, &["--frobnicate"], "--frobnicate");
}

//! The command line (clap): `--help` exits 0 and lists the options; a bad value is a usage
//! error, exit 2, naming the option. Nothing here starts a process set.

use artemis_cli::check;

const EXE: &str = env!("CARGO_BIN_EXE_artemis-halt-latency");

#[test]
fn help_exits_0_and_lists_the_options() {
    check::help_lists(
        EXE,
        &["--help"],
        &[
            "--kills",
            "--stops",
            "--profile",
            "--no-realtime",
            "--bin-dir",
            "--settle-ms",
            "--within-ms",
        ],
    );
}

#[test]
fn bad_values_exit_2_naming_the_option() {
    check::usage_error(EXE, &["--kills", "many"], "--kills");
    check::usage_error(EXE, &["--stops", "-1"], "--stops");
    check::usage_error(EXE, &["--within-ms", "soon"], "--within-ms");
}

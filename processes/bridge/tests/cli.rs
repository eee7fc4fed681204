//! The command line (clap): `--help` exits 0 and lists the options; a bad value or an unknown
//! option is a usage error, exit 2, naming the option. Nothing here starts the bridge.

use artemis_cli::check;

const EXE: &str = env!("CARGO_BIN_EXE_artemis-bridge");

#[test]
fn help_exits_0_and_lists_the_options() {
    check::help_lists(
        EXE,
        &["--help"],
        &[
            "--host",
            "--port",
            "--allow-commands",
            "--run-dir",
            "--bus-prefix",
            "--urdf",
            "--no-tf",
            "--tf-hz",
            "--backlog",
            "--idle-ms",
            "--duration-s",
            "no authentication",
        ],
    );
}

#[test]
fn bad_arguments_exit_2_naming_the_option() {
    check::usage_error(EXE, &["--host", "localhost:80"], "--host");
    check::usage_error(EXE, &["--port", "65536"], "--port");
    check::usage_error(EXE, &["--tf-hz", "0"], "--tf-hz");
    check::usage_error(EXE, &["--tf-hz", "1001"], "--tf-hz");
    check::usage_error(EXE, &["--backlog", "8"], "--backlog");
    check::usage_error(EXE, &["--idle-ms", "0"], "--idle-ms");
    check::usage_error(EXE, &["--duration-s", "-1"], "--duration-s");
    check::usage_error(EXE, &["--frobnicate"], "--frobnicate");
}

#[test]
fn a_missing_urdf_exits_1_naming_the_file() {
    let o = check::run(EXE, &["--urdf", "/nonexistent/robot.urdf", "--port", "0"]);
    assert_eq!(o.status.code(), Some(1));
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(err.contains("/nonexistent/robot.urdf"), "{err}");
}

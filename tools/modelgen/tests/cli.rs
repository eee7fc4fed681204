//! The command line (clap): `--help` exits 0 and lists the options; a bad value or an unknown
//! option is a usage error, exit 2, naming the option. Nothing here starts the generator (nothing is written).

use artemis_cli::check;

const EXE: &str = env!("CARGO_BIN_EXE_modelgen");

#[test]
fn help_exits_0_and_lists_the_options() {
    let o = check::run(EXE, &["--help"]);
    assert_eq!(o.status.code(), Some(0));
    let out = String::from_utf8_lossy(&o.stdout);
    assert!(
        out.contains("--check"),
        "--check missing from --help: {out}"
    );
}

#[test]
fn bad_arguments_exit_2_naming_the_option() {
    check::usage_error(EXE, &["--frobnicate"], "--frobnicate");
    check::usage_error(EXE, &["--check=yes"], "--check");
}

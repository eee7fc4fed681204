//! `artemis-fault-matrix`'s command line (clap): `--help` exits 0 and lists the options, `--list`
//! names every fault, a bad value or an unknown fault is a usage error (exit 2) naming it.
//! Nothing here runs a fault.

use artemis_cli::check;

const EXE: &str = env!("CARGO_BIN_EXE_artemis-fault-matrix");

#[test]
fn help_exits_0_and_lists_the_options() {
    check::help_lists(
        EXE,
        &["--help"],
        &["--only", "--list", "--cycles", "--max-tau-step"],
    );
}

#[test]
fn list_names_every_fault() {
    let out = check::run(EXE, &["--list"]);
    assert!(out.status.success());
    let text = String::from_utf8_lossy(&out.stdout);
    for f in artemis_integration::faults::all() {
        assert!(
            text.contains(f.name),
            "{} missing from --list:\n{text}",
            f.name
        );
    }
}

#[test]
fn bad_arguments_exit_2_naming_the_option() {
    check::usage_error(EXE, &["--cycles", "0"], "--cycles");
    check::usage_error(EXE, &["--max-tau-step", "-1"], "--max-tau-step");
    check::usage_error(EXE, &["--only", "no-such-fault"], "--only");
    check::usage_error(EXE, &["--frobnicate"], "--frobnicate");
}

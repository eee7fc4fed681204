//! The command line (clap): `--help` exits 0 and lists the options; a bad value or an unknown
//! option is a usage error, exit 2, naming the option. Nothing here starts the analysis (no log is read).

use artemis_cli::check;

const EXE: &str = env!("CARGO_BIN_EXE_artemis-analyze");

#[test]
fn help_exits_0_and_lists_the_options() {
    check::help_lists(
        EXE,
        &["--help"],
        &[
            "LOG.mcap",
            "--out",
            "--from",
            "--to",
            "--signed-power",
            "--cot-window",
            "--v-min",
            "--contact-force",
            "--urdf",
            "recover",
            "render",
            "clearance",
        ],
    );
    check::help_lists(
        EXE,
        &["render", "--help"],
        &[
            "LOG.mcap",
            "--output",
            "--from",
            "--to",
            "--fps",
            "--size",
            "--camera",
            "follow",
            "side",
            "front",
            "fixed",
            "--base",
            "estimate",
            "--sheet",
            "--no-overlays",
            "--mjcf",
        ],
    );
    check::help_lists(
        EXE,
        &["clearance", "--help"],
        &[
            "LOG.mcap", "--from", "--to", "--below", "--top", "--every", "--margin", "--config",
            "--urdf", "--shapes",
        ],
    );
}

#[test]
fn bad_arguments_exit_2_naming_the_option() {
    check::usage_error(EXE, &["x.mcap", "--from", "-1"], "--from");
    check::usage_error(EXE, &["x.mcap", "--to", "soon"], "--to");
    check::usage_error(EXE, &["x.mcap", "--from", "5", "--to", "2"], "--from");
    check::usage_error(EXE, &["x.mcap", "--cot-window", "inf"], "--cot-window");
    check::usage_error(EXE, &[], "LOG.mcap");
    check::usage_error(EXE, &["recover", "in.mcap"], "OUT.mcap");
    check::usage_error(EXE, &["x.mcap", "--frobnicate"], "--frobnicate");
    check::usage_error(EXE, &["render", "x.mcap"], "--output");
    check::usage_error(
        EXE,
        &["render", "x.mcap", "-o", "a.mp4", "--camera", "top"],
        "--camera",
    );
    check::usage_error(
        EXE,
        &["render", "x.mcap", "-o", "a.mp4", "--fps", "0"],
        "--fps",
    );
    check::usage_error(
        EXE,
        &["render", "x.mcap", "-o", "a.mp4", "--size", "64x"],
        "--size",
    );
    check::usage_error(
        EXE,
        &["render", "x.mcap", "-o", "a.mp4", "--sheet", "0"],
        "--sheet",
    );
    check::usage_error(
        EXE,
        &["render", "x.mcap", "-o", "a.mp4", "--base", "gps"],
        "--base",
    );
    check::usage_error(
        EXE,
        &[
            "render", "x.mcap", "-o", "a.mp4", "--from", "3", "--to", "1",
        ],
        "--from",
    );
    check::usage_error(EXE, &["clearance"], "LOG.mcap");
    check::usage_error(
        EXE,
        &["clearance", "x.mcap", "--from", "3", "--to", "1"],
        "--from",
    );
    check::usage_error(EXE, &["clearance", "x.mcap", "--every", "0"], "--every");
    check::usage_error(EXE, &["clearance", "x.mcap", "--top", "0"], "--top");
    check::usage_error(EXE, &["clearance", "x.mcap", "--below", "nan"], "--below");
    check::usage_error(EXE, &["clearance", "x.mcap", "--margin", "-1"], "--margin");
    check::usage_error(EXE, &["clearance", "x.mcap", "--out", "d"], "--out");
}

#[test]
fn a_missing_log_is_an_operational_error_exit_1() {
    let o = check::run(EXE, &["/nonexistent/artemis-analyze-test.mcap"]);
    assert_eq!(o.status.code(), Some(1));
    assert!(String::from_utf8_lossy(&o.stderr).contains("artemis-analyze-test.mcap"));
}

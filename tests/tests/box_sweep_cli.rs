//! `artemis-box-sweep`'s command line (clap): `--help` exits 0 and lists the options, bad
//! values are usage errors (exit 2) naming the option, and a scene it cannot vary is refused by
//! name before any run starts. One short run checks `--logs` (the box-field test itself walks
//! through the same `artemis_integration::crossing`).

use artemis_cli::check;

const EXE: &str = env!("CARGO_BIN_EXE_artemis-box-sweep");

#[test]
fn help_exits_0_and_lists_the_options() {
    check::help_lists(
        EXE,
        &["--help"],
        &[
            "--scene",
            "--seeds",
            "--heights",
            "--runs",
            "--jobs",
            "--vx",
            "--seconds",
            "--logs",
        ],
    );
}

#[test]
fn bad_arguments_exit_2_naming_the_option() {
    check::usage_error(EXE, &["--heights", "0.03,0.02"], "--heights");
    check::usage_error(EXE, &["--heights", "0.02"], "--heights");
    check::usage_error(EXE, &["--seeds", "5-2"], "--seeds");
    check::usage_error(EXE, &["--seeds", "a,b"], "--seeds");
    check::usage_error(EXE, &["--vx", "-0.2"], "--vx");
    check::usage_error(EXE, &["--seconds", "1"], "--seconds");
    check::usage_error(EXE, &["--jobs", "0"], "--jobs");
    check::usage_error(EXE, &["--frobnicate"], "--frobnicate");
}

#[test]
fn a_scene_without_boxes_to_vary_or_missing_is_refused_by_name() {
    let out = check::run(EXE, &["--scene", "flat", "--seeds", "1-2"]);
    assert_eq!(out.status.code(), Some(1));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("--scene flat") && err.contains("random_boxes"),
        "{err}"
    );
    let out = check::run(EXE, &["--scene", "no-such-scene"]);
    assert_eq!(out.status.code(), Some(1));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("no-such-scene") && err.contains("cannot read"),
        "{err}"
    );
}

#[test]
fn logs_writes_each_run_as_an_mcap_that_the_analysis_reads() {
    let _one = artemis_integration::stepping::ONE_STACK
        .lock()
        .unwrap_or_else(|e| e.into_inner());
    let dir = tempfile::tempdir().unwrap();
    let logs = dir.path().join("logs");
    let logs_arg = logs.display().to_string();
    // The shortest run: 2 s of WALK in place, then 3 s at 0.2 m/s (it does not cross).
    let out = check::run(
        EXE,
        &[
            "--heights",
            "0.01,0.02",
            "--seeds",
            "7",
            "--seconds",
            "5",
            "--logs",
            &logs_arg,
        ],
    );
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert_eq!(
        out.status.code(),
        Some(0),
        "{stdout}{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let mcap = logs.join("seed-7-run-1.mcap");
    assert!(stdout.contains(&mcap.display().to_string()), "{stdout}");
    let analysis = std::process::Command::new(artemis_integration::binary("artemis-analyze"))
        .arg(&mcap)
        .output()
        .expect("artemis-analyze");
    let report = String::from_utf8_lossy(&analysis.stdout);
    assert!(
        analysis.status.success(),
        "{report}{}",
        String::from_utf8_lossy(&analysis.stderr)
    );
    // The log spans the run: STAND and BALANCE (about 2.5 s), then 5 s of WALK with steps.
    let ticks: u64 = report
        .split_whitespace()
        .skip_while(|w| *w != "ticks")
        .nth(1)
        .and_then(|n| n.parse().ok())
        .unwrap_or_else(|| panic!("no tick count: {report}"));
    assert!(ticks > 7000, "{ticks} ticks: {report}");
    assert!(report.contains("touch-downs"), "{report}");
}

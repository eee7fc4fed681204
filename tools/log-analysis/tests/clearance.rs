//! `clearance` on synthetic logs written with the logger's own writer: a left hip rolled toward
//! the other leg brings the tibiae together, and the tool must name that pair with the safety
//! check's own distance, at the time of the pose, with the time spent under safety's margin.
#![allow(clippy::field_reassign_with_default)]

use artemis_cli::check;
use artemis_joints::joint_index;
use artemis_log::read::read_file;
use artemis_log::{LogWriter, WriterOptions};
use artemis_log_analysis::clearance::{self, ClearanceError, ClearanceOptions, SafetyCheck};
use artemis_log_analysis::extract;
use artemis_msgs::{ImuSample, JointState, N_JOINTS};
use std::collections::BTreeMap;
use std::path::Path;

const EXE: &str = env!("CARGO_BIN_EXE_artemis-analyze");

/// A scratch file named after `name`, removed when the test ends.
fn tmp(name: &str) -> tempfile::TempPath {
    tempfile::Builder::new()
        .prefix("artemis-clearance-test-")
        .suffix(&format!("-{name}"))
        .tempfile()
        .unwrap()
        .into_temp_path()
}

fn set(q: &mut [f64; N_JOINTS], name: &str, v: f64) {
    q[joint_index(name).unwrap()] = v;
}

/// The posture STAND holds (`config/controller.toml` `[stand] posture`): clear of every pair by
/// > 2 cm.
fn standing() -> [f64; N_JOINTS] {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../config/controller.toml");
    artemis_control::ControllerConfig::from_file(path)
        .unwrap()
        .stand_posture
}

/// Standing with the left hip rolled inward by `roll`: the left shin swings toward the right one
/// (0.20 rad: about 12 mm apart, over the margin; 0.22 rad: about 2.5 mm, under it).
fn hip_roll(roll: f64) -> [f64; N_JOINTS] {
    let mut q = standing();
    set(&mut q, "left_hip_roll", roll);
    q
}

/// The safety suite's check as the tool builds it (repository config, URDF and shapes).
fn safety() -> SafetyCheck {
    clearance::load_check(
        &clearance::default_config(),
        &artemis_model::default_models_dir().join("artemis.urdf"),
        None,
    )
    .unwrap()
}

/// The test run: robot time 0.5 s standing, 1.0 s near (0.20), 1.5 s and 2.0 s nearer (0.22),
/// 2.5 s standing again.
fn poses() -> Vec<(f64, [f64; N_JOINTS])> {
    vec![
        (0.5, standing()),
        (1.0, hip_roll(0.20)),
        (1.5, hip_roll(0.22)),
        (2.0, hip_roll(0.22)),
        (2.5, standing()),
    ]
}

/// Writes joint states at the given robot times (the log time runs 5 s ahead, like a process
/// set started after boot); each message in its own chunk with `chunk_size` 1.
fn write(path: &Path, samples: &[(f64, [f64; N_JOINTS])], chunk_size: u64) {
    let o = WriterOptions {
        chunk_size,
        ..WriterOptions::default()
    };
    let mut w = LogWriter::create(path, &o, None, 0, BTreeMap::new()).unwrap();
    for (k, (t, q)) in samples.iter().enumerate() {
        let mut j = JointState::default();
        j.header.seq = k as u64 + 1;
        j.robot_time_ns = (t * 1e9).round() as u64;
        j.header.stamp_ns = 5_000_000_000 + j.robot_time_ns;
        j.q = *q;
        w.joint_state(&j).unwrap();
    }
    let sum = w.summary();
    w.finish(&sum).unwrap();
}

fn stdout(o: &std::process::Output) -> String {
    String::from_utf8_lossy(&o.stdout).into_owned()
}

fn stderr(o: &std::process::Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

/// The table rows (after the summary and header lines) as whitespace-separated fields.
fn rows(out: &str) -> Vec<Vec<String>> {
    out.lines()
        .skip(2)
        .filter(|l| !l.starts_with('('))
        .map(|l| l.split_whitespace().map(str::to_owned).collect())
        .collect()
}

#[test]
fn the_poses_are_what_the_tests_assume() {
    let mut s = safety();
    assert_eq!(s.margin, 0.01, "collision.margin of config/safety.toml");
    let (d, ..) = s.check.min_distance(&standing());
    assert!(d > 0.02, "standing is clear: {d}");
    for (roll, lo, hi) in [(0.20, s.margin, 0.05), (0.22, 0.0, s.margin)] {
        let q = hip_roll(roll);
        let (d, i, j) = s.check.min_distance(&q);
        let pair = (s.check.link_name(i), s.check.link_name(j));
        assert_eq!(pair, ("left_tibia", "right_tibia"), "roll {roll}: {d}");
        assert!(d > lo && d < hi, "roll {roll}: {d}");
    }
}

#[test]
fn the_closest_pair_is_the_tibiae_at_the_time_of_the_pose() {
    let p = tmp("hip-roll.mcap");
    write(&p, &poses(), 1 << 20);
    let run = extract(&read_file(&p).unwrap()).unwrap();
    let mut s = safety();
    let want = s
        .check
        .distance_between(&hip_roll(0.22), "left_tibia", "right_tibia")
        .unwrap();
    let o = ClearanceOptions {
        margin: s.margin,
        ..ClearanceOptions::default()
    };
    let c = clearance::clearance(&run, &mut s.check, &o).unwrap();
    assert_eq!((c.samples, c.in_window, c.skipped), (5, 5, 0));
    assert_eq!(c.window, (0.5, 2.5));
    assert_eq!(c.pairs.len(), s.check.pair_count());
    let top = &c.pairs[0];
    assert_eq!(
        (top.a.as_str(), top.b.as_str()),
        ("left_tibia", "right_tibia")
    );
    assert!(
        (top.closest - want).abs() < 1e-12,
        "{} vs {want}",
        top.closest
    );
    // The first of the two samples at that distance.
    assert_eq!(top.at, 1.5);
    // Under 1 cm from 1.5 s until the next sample over it, at 2.5 s.
    assert!((top.under_margin - 1.0).abs() < 1e-12, "{top:?}");
    // Closest first; no other pair came under the margin.
    assert!(c.pairs.windows(2).all(|w| w[0].closest <= w[1].closest));
    assert!(
        c.pairs[1..]
            .iter()
            .all(|p| p.closest > s.margin && p.under_margin == 0.0)
    );
}

#[test]
fn the_cli_prints_the_closest_pair_first() {
    let p = tmp("cli.mcap");
    write(&p, &poses(), 1 << 20);
    let want = safety()
        .check
        .distance_between(&hip_roll(0.22), "left_tibia", "right_tibia")
        .unwrap();
    // Options in any order, before and after the log.
    let o = check::run(EXE, &["clearance", "--top", "3", p.to_str().unwrap()]);
    let out = stdout(&o);
    assert_eq!(o.status.code(), Some(0), "{out}{}", stderr(&o));
    let first = out.lines().next().unwrap();
    assert!(
        first.contains("checked 5 of 5 joint states") && first.contains("0.500–2.500 s"),
        "{out}"
    );
    assert!(first.contains("margin 0.0100 m"), "{out}");
    let r = rows(&out);
    assert_eq!(r.len(), 3, "--top 3: {out}");
    assert_eq!(
        r[0],
        [
            "left_tibia".to_string(),
            "right_tibia".into(),
            format!("{want:.4}"),
            "1.500".into(),
            "1.000".into()
        ],
        "{out}"
    );
    // Standing's closest pairs (2.5 cm) follow, none under the margin.
    let d: Vec<f64> = r.iter().map(|x| x[2].parse().unwrap()).collect();
    assert!(d.windows(2).all(|w| w[0] <= w[1]), "{out}");
    assert!(r[1..].iter().all(|x| x[4] == "0.000"), "{out}");
    assert!(out.contains("more pairs closer than 0.0500 m"), "{out}");
}

#[test]
fn window_decimation_below_and_margin_change_what_is_reported() {
    let p = tmp("options.mcap");
    write(&p, &poses(), 1 << 20);
    let log = p.to_str().unwrap();
    let mut s = safety();
    let near = s
        .check
        .distance_between(&hip_roll(0.20), "left_tibia", "right_tibia")
        .unwrap();
    let nearer = s
        .check
        .distance_between(&hip_roll(0.22), "left_tibia", "right_tibia")
        .unwrap();
    let run = |args: &[&str]| {
        let mut a = vec!["clearance", log];
        a.extend_from_slice(args);
        let o = check::run(EXE, &a);
        assert_eq!(o.status.code(), Some(0), "{args:?}: {}", stderr(&o));
        stdout(&o)
    };
    // Up to 1.2 s: only the first near pose, over the margin.
    let out = run(&["--to", "1.2"]);
    assert!(out.starts_with("checked 2 of 2 joint states"), "{out}");
    assert_eq!(
        rows(&out)[0][2..],
        [format!("{near:.4}"), "1.000".into(), "0.000".into()]
    );
    // Every 3rd sample: 0.5 s and 2.0 s; the closest approach is seen at 2.0 s, the last
    // sample, so no time under the margin is counted after it.
    let out = run(&["--every", "3"]);
    assert!(
        out.starts_with("checked 2 of 5 joint states (--every 3)"),
        "{out}"
    );
    assert_eq!(
        rows(&out)[0][2..],
        [format!("{nearer:.4}"), "2.000".into(), "0.000".into()]
    );
    // Only pairs under 2 cm: the tibiae alone.
    let out = run(&["--below", "0.02"]);
    assert_eq!(rows(&out).len(), 1, "{out}");
    // A margin of 2 cm: the tibiae are under it from 1.0 s to 2.5 s.
    let out = run(&["--margin", "0.02", "--top", "1"]);
    assert!(out.contains("margin 0.0200 m"), "{out}");
    assert_eq!(rows(&out)[0][4], "1.500", "{out}");
    // Nothing under 1 mm.
    let out = run(&["--below", "0.001"]);
    assert!(out.contains("no pair came closer than 0.0010 m"), "{out}");
}

#[test]
fn no_joint_states_in_the_window_is_an_error_naming_the_log() {
    let p = tmp("window.mcap");
    write(&p, &poses(), 1 << 20);
    let run = extract(&read_file(&p).unwrap()).unwrap();
    let mut s = safety();
    let o = ClearanceOptions {
        from: 3.0,
        to: 4.0,
        ..ClearanceOptions::default()
    };
    assert_eq!(
        clearance::clearance(&run, &mut s.check, &o),
        Err(ClearanceError::Empty { from: 3.0, to: 4.0 })
    );
    let o = check::run(EXE, &["clearance", p.to_str().unwrap(), "--from", "3"]);
    assert_eq!(o.status.code(), Some(1));
    let e = stderr(&o);
    assert!(
        e.contains("no joint states between 3 s") && e.contains("window.mcap"),
        "{e}"
    );
    assert!(stdout(&o).is_empty());
}

#[test]
fn a_log_without_joint_states_is_an_error_naming_the_log() {
    let p = tmp("imu-only.mcap");
    let mut w = LogWriter::create(&p, &WriterOptions::default(), None, 0, BTreeMap::new()).unwrap();
    let mut m = ImuSample::default();
    m.header.seq = 1;
    m.header.stamp_ns = 1_000_000;
    w.imu(&m).unwrap();
    let sum = w.summary();
    w.finish(&sum).unwrap();
    let o = check::run(EXE, &["clearance", p.to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(1));
    let e = stderr(&o);
    assert!(
        e.contains("imu-only.mcap") && e.contains("/joint_state"),
        "{e}"
    );
}

#[test]
fn missing_or_corrupt_files_are_errors_naming_the_file() {
    let p = tmp("good.mcap");
    write(&p, &poses(), 1 << 20);
    let log = p.to_str().unwrap();
    let junk = tmp("junk.mcap");
    std::fs::write(&junk, b"not an MCAP file at all").unwrap();
    for (args, name) in [
        (vec!["/nonexistent/clearance.mcap"], "clearance.mcap"),
        (vec![junk.to_str().unwrap()], "junk.mcap"),
        (vec![log, "--urdf", "/nonexistent/robot.urdf"], "robot.urdf"),
        (
            vec![log, "--shapes", "/nonexistent/shapes.toml"],
            "shapes.toml",
        ),
        (vec![log, "--config", "/nonexistent/safe.toml"], "safe.toml"),
        // A real file that is not a shape file.
        (vec![log, "--shapes", junk.to_str().unwrap()], "junk.mcap"),
    ] {
        let mut a = vec!["clearance"];
        a.extend(args.iter());
        let o = check::run(EXE, &a);
        let e = stderr(&o);
        assert_eq!(o.status.code(), Some(1), "{a:?}: {e}");
        assert!(e.contains(name) && !e.contains("panicked"), "{a:?}: {e}");
    }
}

#[test]
fn a_truncated_log_is_checked_up_to_its_last_complete_chunk() {
    let p = tmp("full.mcap");
    // One message per chunk, so a cut loses whole samples.
    write(&p, &poses(), 1);
    let bytes = std::fs::read(&p).unwrap();
    let joint_states = |b: &[u8]| {
        artemis_log::read::read_log(b)
            .json(artemis_log::encode::topic::<JointState>())
            .len()
    };
    assert_eq!(joint_states(&bytes), 5);
    // The longest prefix that keeps the first four samples: the last one is lost.
    let cut = (0..bytes.len())
        .rev()
        .find(|&n| joint_states(&bytes[..n]) == 4)
        .unwrap();
    let short = tmp("cut.mcap");
    std::fs::write(&short, &bytes[..cut]).unwrap();
    let o = check::run(EXE, &["clearance", short.to_str().unwrap(), "--top", "1"]);
    let (out, e) = (stdout(&o), stderr(&o));
    assert_eq!(o.status.code(), Some(0), "{e}");
    assert!(
        e.contains("warning") && e.contains("cut.mcap") && e.contains("complete chunks"),
        "{e}"
    );
    assert!(out.starts_with("checked 4 of 4 joint states"), "{out}");
    // Still under the margin at the last sample (2.0 s): 0.5 s counted up to it.
    assert_eq!(
        rows(&out)[0][3..],
        ["1.500".to_string(), "0.500".into()],
        "{out}"
    );
}

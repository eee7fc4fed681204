//! The tool's contract: JSON shapes, and clear errors with a non-zero exit on bad arguments.

use std::process::Command;

fn run(args: &[&str]) -> (i32, String, String) {
    let out = Command::new(env!("CARGO_BIN_EXE_artemis-model"))
        .args(args)
        .output()
        .unwrap();
    (
        out.status.code().unwrap_or(-1),
        String::from_utf8_lossy(&out.stdout).into(),
        String::from_utf8_lossy(&out.stderr).into(),
    )
}

fn stand_q() -> String {
    let mut q = vec![0.0; 27];
    q[2] = 0.884564268587; // the MJCF `stand` keyframe height
    q[6] = 1.0;
    q[7 + 2] = -0.4;
    q[7 + 3] = 0.93;
    q[7 + 4] = -0.53;
    q.iter()
        .map(|x| x.to_string())
        .collect::<Vec<_>>()
        .join(",")
}

#[test]
fn info_lists_joints_mass_armature_and_frames() {
    let (code, out, err) = run(&["info"]);
    assert_eq!(code, 0, "{err}");
    let v: serde_json::Value = serde_json::from_str(&out).unwrap();
    assert_eq!(v["joint_names"].as_array().unwrap().len(), 20);
    assert_eq!(v["joint_names"][0], "left_hip_yaw");
    assert!((v["total_mass"].as_f64().unwrap() - 37.0286).abs() < 1e-3);
    assert_eq!(v["armature"][3].as_f64().unwrap(), 0.0882);
    let frames: Vec<&str> = v["frame_names"]
        .as_array()
        .unwrap()
        .iter()
        .map(|f| f.as_str().unwrap())
        .collect();
    for f in [
        "body",
        "left_toe",
        "right_heel",
        "left_sole",
        "left_hand",
        "head",
    ] {
        assert!(frames.contains(&f), "{f}");
    }
}

#[test]
fn dynamics_prints_consistent_quantities() {
    let (code, out, err) = run(&["dynamics", "--q", &stand_q()]);
    assert_eq!(code, 0, "{err}");
    let v: serde_json::Value = serde_json::from_str(&out).unwrap();
    let m = v["M"].as_array().unwrap();
    assert_eq!(m.len(), 26);
    assert_eq!(m[0].as_array().unwrap().len(), 26);
    // With v = a = 0, tau = h = gravity; the base z force holds the total weight.
    let h = v["h"].as_array().unwrap();
    let tau = v["tau"].as_array().unwrap();
    for (x, y) in h.iter().zip(tau) {
        assert!((x.as_f64().unwrap() - y.as_f64().unwrap()).abs() < 1e-9);
    }
    assert!((h[2].as_f64().unwrap() - 37.0286 * 9.81).abs() < 1e-2);
    let j = &v["jacobians"]["left_toe"];
    assert_eq!(j.as_array().unwrap().len(), 6);
    let toe_z = v["frames"]["left_toe"]["position"][2].as_f64().unwrap();
    assert!(
        toe_z.abs() < 1e-3,
        "toe on the floor at the stand height: {toe_z}"
    );
    assert_eq!(v["frames"]["body"]["quaternion"][3].as_f64().unwrap(), 1.0);
    assert!(v["com"].as_array().unwrap().len() == 3);
}

#[test]
fn bad_arguments_fail_with_a_clear_message() {
    let (code, _, err) = run(&["dynamics", "--q", "1,2,3"]);
    assert_ne!(code, 0);
    assert!(err.contains("--q takes 27"), "{err}");
    let (code, _, err) = run(&[
        "dynamics",
        "--q",
        &stand_q().replacen("0.884564268587", "x", 1),
    ]);
    assert_ne!(code, 0);
    assert!(
        err.contains("entry 2") && err.contains("not a number"),
        "{err}"
    );
    let mut q = stand_q();
    q = q.replacen(",1,", ",2,", 1);
    let (code, _, err) = run(&["dynamics", "--q", &q]);
    assert_ne!(code, 0);
    assert!(err.contains("quaternion"), "{err}");
    let (code, _, err) = run(&["frobnicate"]);
    assert_eq!(code, 2);
    assert!(err.contains("unrecognized subcommand"), "{err}");
    // Options are order-free and the common ones go anywhere; misuse is a usage error, 2.
    let (code, _, err) = run(&["info", "--q", "0"]);
    assert_eq!(code, 2);
    assert!(err.contains("--q"), "{err}");
    let (code, _, err) = run(&["dynamics"]);
    assert_eq!(code, 2);
    assert!(err.contains("--q"), "{err}");
    let (code, _, err) = run(&["--urdf", "/nonexistent.urdf", "info"]);
    assert_eq!(code, 2);
    assert!(err.contains("/nonexistent.urdf"), "{err}");
    let (code, _, err) = run(&["info", "--urdf", "/nonexistent.urdf"]);
    assert_ne!(code, 0);
    assert!(err.contains("/nonexistent.urdf"), "{err}");
    let (code, _, err) = run(&["dynamics", "--q", &stand_q(), "--v", "1"]);
    assert_ne!(code, 0);
    assert!(err.contains("--v takes 26"), "{err}");
}

#[test]
fn help_exits_0_and_lists_the_subcommands_and_options() {
    let (code, out, _) = run(&["--help"]);
    assert_eq!(code, 0);
    for s in ["info", "dynamics", "bench", "--urdf", "--actuators"] {
        assert!(out.contains(s), "{s}: {out}");
    }
    let (code, out, _) = run(&["dynamics", "--help"]);
    assert_eq!(code, 0);
    for s in ["--q", "--v", "--a", "--urdf"] {
        assert!(out.contains(s), "{s}: {out}");
    }
}

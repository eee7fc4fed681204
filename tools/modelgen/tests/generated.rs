//! The committed model files are exactly what the generator produces, and the mirroring that
//! derives the right side is a true reflection.

use artemis_model::spatial::{Mat3, Se3, Vec3, rpy_to_matrix};
use modelgen::{
    Inertial, Tables, describe, generate, mirror_inertial, mirror_sign, sagittal_reflection,
};

fn tables_text() -> String {
    std::fs::read_to_string(artemis_model::default_models_dir().join("source/artemis-tables.toml"))
        .unwrap()
}

#[test]
fn committed_model_files_match_the_generator() {
    let generated = generate(&tables_text()).expect("tables generate");
    for (name, contents) in generated.files() {
        let path = artemis_model::default_models_dir().join(name);
        let on_disk = std::fs::read_to_string(&path).unwrap_or_default();
        assert!(
            on_disk == contents,
            "{} is stale: run `cargo run -p modelgen`",
            path.display()
        );
    }
}

#[test]
fn mirrored_inertial_is_the_reflection_of_the_left_link_in_the_base_frame() {
    let left_zero = Se3::new(rpy_to_matrix([0.3, -0.2, 1.1]), Vec3::new(-0.1, 0.07, -0.2));
    // Any right frame at the mirrored origin works: the result is expressed in it.
    let right_zero = Se3::new(
        rpy_to_matrix([-0.9, 0.4, 2.0]),
        Vec3::new(-0.1, -0.07, -0.2),
    );
    let left = Inertial {
        mass: 2.0,
        com: Vec3::new(0.05, -0.02, 0.1),
        inertia: Mat3::new(
            0.02, 0.001, -0.002, 0.001, 0.03, 0.0005, -0.002, 0.0005, 0.025,
        ),
    };
    let right = mirror_inertial(&left, &left_zero, &right_zero);
    let s = sagittal_reflection();
    // Mass points of the left body, reflected, must give the right body's moments.
    let com_l_b = left_zero.act_point(&left.com);
    let com_r_b = right_zero.act_point(&right.com);
    assert!((s * com_l_b - com_r_b).norm() < 1e-14);
    let il_b = left_zero.r * left.inertia * left_zero.r.transpose();
    let ir_b = right_zero.r * right.inertia * right_zero.r.transpose();
    assert!((s * il_b * s - ir_b).norm() < 1e-14);
    // A reflection keeps the principal moments.
    let mut a: Vec<f64> = left
        .inertia
        .symmetric_eigenvalues()
        .iter()
        .copied()
        .collect();
    let mut b: Vec<f64> = right
        .inertia
        .symmetric_eigenvalues()
        .iter()
        .copied()
        .collect();
    a.sort_by(f64::total_cmp);
    b.sort_by(f64::total_cmp);
    for (x, y) in a.iter().zip(&b) {
        assert!((x - y).abs() < 1e-14);
    }
    assert_eq!(right.mass, left.mass);
}

#[test]
fn mirror_sign_follows_the_pseudovector_rule() {
    // A pitch axis along y: its mirror image turns the same way, angles keep their sign.
    let pitch = Se3::new(
        rpy_to_matrix([std::f64::consts::FRAC_PI_2, 0.0, 0.0]),
        Vec3::zeros(),
    );
    assert_eq!(mirror_sign(&pitch, &pitch), Some(1.0));
    // A roll axis along x kept as is on the right: the mirrored motion is the opposite angle.
    let roll = Se3::new(
        rpy_to_matrix([0.0, std::f64::consts::FRAC_PI_2, 0.0]),
        Vec3::zeros(),
    );
    assert_eq!(mirror_sign(&roll, &roll), Some(-1.0));
    // Axes that are not mirror images are rejected.
    let other = Se3::new(rpy_to_matrix([0.3, 0.0, 0.0]), Vec3::zeros());
    assert_eq!(mirror_sign(&pitch, &other), None);
}

#[test]
fn right_side_is_the_mirror_image_of_the_left_for_every_posture() {
    // Mirror a random left posture with the derived signs and check that every right frame
    // lands on the reflection of its left twin, and that the CoM is reflected.
    let desc = describe(&Tables::parse(&tables_text()).unwrap()).unwrap();
    let model = artemis_model::load_default().unwrap();
    let mut data = artemis_model::Data::new(&model);
    let mut q = model.neutral();
    let left_vals = [0.3, -0.2, -0.7, 1.2, -0.4, 0.5, -0.9, 0.4, -1.1];
    let pairs = [
        (0, 5),
        (1, 6),
        (2, 7),
        (3, 8),
        (4, 9),
        (10, 14),
        (11, 15),
        (12, 16),
        (13, 17),
    ];
    for ((l, r), val) in pairs.iter().zip(left_vals) {
        q[7 + l] = val;
        q[7 + r] = val
            * desc.joints[*r]
                .mirror_sign
                .expect("right joints are mirrored");
    }
    artemis_model::frames_forward_kinematics(&model, &mut data, &q);
    let s = sagittal_reflection();
    for f in &model.frames {
        if let Some(twin) = f.name.strip_prefix("right_") {
            let li = model.frame_index(&format!("left_{twin}")).unwrap();
            let ri = model.frame_index(&f.name).unwrap();
            let (pl, pr) = (data.o_mf[li].t, data.o_mf[ri].t);
            assert!((s * pl - pr).norm() < 1e-12, "{}: {pl} vs {pr}", f.name);
        }
    }
    // Limits: a mirrored right range is the negated, swapped left range where the sign is -1.
    let yaw_l = &desc.joints[0];
    let yaw_r = &desc.joints[5];
    assert_eq!(yaw_r.mirror_sign, Some(-1.0));
    assert_eq!(yaw_r.soft, [-yaw_l.soft[1], -yaw_l.soft[0]]);
    let knee_r = &desc.joints[8];
    assert_eq!(knee_r.mirror_sign, Some(1.0));
    // Knee: printed soft lower 0.28 lies outside the hard 0.375; the tighter bound wins.
    assert_eq!(knee_r.soft, [0.375, 2.3]);
    // CoM: a posture on the left limbs and its mirror on the right limbs give reflected CoMs,
    // up to the constant asymmetry of the body and neck (Appendix B body CoM y = 0.0018).
    let mut q_left = model.neutral();
    let mut q_right = model.neutral();
    for ((l, r), val) in pairs.iter().zip(left_vals) {
        q_left[7 + l] = val;
        q_right[7 + r] = val * desc.joints[*r].mirror_sign.unwrap();
    }
    let c_left = artemis_model::center_of_mass(&model, &mut data, &q_left);
    let c_right = artemis_model::center_of_mass(&model, &mut data, &q_right);
    let c0 = artemis_model::center_of_mass(&model, &mut data, &model.neutral());
    assert!(((c_right - s * c_left) - (c0 - s * c0)).norm() < 1e-12);
    assert!(
        (c_left - c_right).norm() > 1e-3,
        "the test posture must move the CoM"
    );
}

#[test]
fn bad_tables_give_clear_errors() {
    let text = tables_text();
    let err =
        generate(&text.replacen("parent = \"left_hip\"", "parent = \"nowhere\"", 1)).unwrap_err();
    assert!(err.to_string().contains("nowhere"), "{err}");
    let err = generate(&text.replacen("mass = 11.8028", "mass = \"heavy\"", 1)).unwrap_err();
    assert!(err.to_string().contains("mass"), "{err}");
    let err = generate(&text.replacen(
        "joint = \"neck_tilt\"\nsoft",
        "joint = \"neck_twist\"\nsoft",
        1,
    ))
    .unwrap_err();
    assert!(err.to_string().contains("neck_tilt"), "{err}");
    let err = generate(&text.replacen("stop_short = 0.035", "stop_short = 0.5", 1)).unwrap_err();
    assert!(
        err.to_string().contains("left_tibia") && err.to_string().contains("stop_short"),
        "{err}"
    );
}

#[test]
fn the_tibia_capsule_ends_at_the_ankle_axis() {
    // One radius short of the foot frame, so its rounded end reaches the ankle axis and no
    // further: the sole line is 4 cm below that axis, clear of the box edges a foot steps on.
    let out = generate(&tables_text()).unwrap();
    for side in ["left", "right"] {
        let geom = out
            .mjcf
            .lines()
            .find(|l| l.contains(&format!("name=\"{side}_tibia_geom\"")))
            .unwrap_or_else(|| panic!("no {side}_tibia_geom"));
        assert!(
            geom.contains("fromto=\"0 0 0 0.34 0 0\"") && geom.contains("size=\"0.035\""),
            "{geom}"
        );
    }
}

#[test]
fn urdf_loads_in_the_standard_urdfdom_parser() {
    // check_urdf (Debian liburdfdom-tools) is installed by tools/setup-deps.sh.
    let path = artemis_model::default_models_dir().join("artemis.urdf");
    let out = std::process::Command::new("check_urdf")
        .arg(&path)
        .output()
        .expect("check_urdf not found: run tools/setup-deps.sh (installs liburdfdom-tools)");
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success(),
        "check_urdf failed: {text}{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(
        text.contains("Successfully Parsed XML")
            && text.contains("root Link: body has 5 child(ren)"),
        "{text}"
    );
    // 30 links: base, 20 moving, 9 fixed frames (2 × sole/toe/heel, 2 hands, head).
    let children = text
        .lines()
        .filter(|l| l.trim_start().starts_with("child("))
        .count();
    assert_eq!(children, 29, "{text}");
}

//! Generator of the ARTEMIS robot description from the dissertation's tables.
//!
//! Input: `models/source/artemis-tables.toml` (Tables 2.1, 2.3–2.6, 4.5, Appendices B and C).
//! Output, all from one in-memory description so they cannot disagree:
//! - `models/artemis.urdf` (kinematics, inertia, Appendix C limits, collision and visual shapes);
//! - `models/artemis.xml` (MJCF: same kinematics and inertia, armature = reflected inertia,
//!   motors clamped at the soft torque limits, IMU/toe/heel sites and sensors, line feet, floor);
//! - `models/artemis-collision.toml` (convex collision shapes per link, for the safety process);
//! - `models/artemis-actuators.toml` (gear ratio, reflected inertia and limits per joint).
//!
//! The right leg's and arm's inertias are not printed in Appendix B. [`mirror_inertial`]
//! derives them: the left link's CoM and inertia are taken to the base frame at the zero
//! configuration, reflected across the sagittal plane (`S = diag(1, −1, 1)`, `I' = S I S`), and
//! expressed in the right link's own frame. The same reflection decides each right joint's
//! limit signs ([`mirror_sign`]): no sign is typed in per entry.
#![deny(missing_docs)]

mod mjcf;
mod tables;
mod urdf;

use std::collections::HashMap;
use std::fmt::Write as _;

use artemis_joints::JOINT_NAMES;
use artemis_model::spatial::{Mat3, Se3, Vec3, rpy_to_matrix};

pub use tables::{CollisionRow, Tables};

/// Generator errors.
#[derive(Debug, thiserror::Error)]
pub enum GenError {
    /// The tables file is not valid TOML or misses fields.
    #[error("tables: {0}")]
    Parse(String),
    /// The tables are inconsistent (unknown parent, missing joint, ...).
    #[error("tables: {0}")]
    Inconsistent(String),
    /// The generated URDF did not load back.
    #[error("generated URDF does not load: {0}")]
    Reload(String),
}

/// The generated files' contents.
#[derive(Debug, Clone, PartialEq)]
pub struct Generated {
    /// `models/artemis.urdf`.
    pub urdf: String,
    /// `models/artemis.xml`.
    pub mjcf: String,
    /// `models/artemis-collision.toml`.
    pub collision: String,
    /// `models/artemis-actuators.toml`.
    pub actuators: String,
}

impl Generated {
    /// (file name in `models/`, contents) pairs.
    pub fn files(&self) -> [(&'static str, &str); 4] {
        [
            ("artemis.urdf", &self.urdf),
            ("artemis.xml", &self.mjcf),
            ("artemis-collision.toml", &self.collision),
            ("artemis-actuators.toml", &self.actuators),
        ]
    }
}

/// One frame of the description, resolved.
#[derive(Debug, Clone)]
pub struct FrameDef {
    /// Frame (link) name.
    pub name: String,
    /// Parent frame, `None` for the base `body`.
    pub parent: Option<String>,
    /// Pose in the parent frame (rotation snapped to multiples of π/4 where printed rounded).
    pub placement: Se3,
    /// Roll-pitch-yaw of `placement`, snapped.
    pub rpy: [f64; 3],
    /// The actuated joint this frame carries, if any.
    pub joint: Option<String>,
    /// Pose in the base frame at the zero configuration.
    pub zero_pose: Se3,
}

/// Mass properties of a link in its own frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Inertial {
    /// Mass [kg].
    pub mass: f64,
    /// CoM in the link frame [m].
    pub com: Vec3,
    /// Inertia about the CoM in link axes [kg·m²].
    pub inertia: Mat3,
}

/// Actuator and limits of one joint, resolved for its side.
#[derive(Debug, Clone, PartialEq)]
pub struct JointDef {
    /// Joint name.
    pub name: String,
    /// Effective soft limits: Appendix C soft range intersected with the hard range.
    pub soft: [f64; 2],
    /// Printed soft range (before intersection).
    pub printed_soft: [f64; 2],
    /// Hard range, if printed.
    pub hard: Option<[f64; 2]>,
    /// Soft torque limit [N·m].
    pub soft_torque: f64,
    /// Peak torque [N·m].
    pub peak_torque: f64,
    /// Gear ratio.
    pub gear_ratio: f64,
    /// Reflected inertia [kg·m²].
    pub reflected_inertia: f64,
    /// For right-side joints derived by mirroring: the angle sign under the mirror.
    pub mirror_sign: Option<f64>,
}

/// A collision shape in a link frame.
#[derive(Debug, Clone, PartialEq)]
pub enum Shape {
    /// Capsule between two points.
    Capsule {
        /// End point a [m].
        a: Vec3,
        /// End point b [m].
        b: Vec3,
        /// Radius [m].
        radius: f64,
    },
    /// Axis-aligned box (in link axes).
    Box {
        /// Centre [m].
        center: Vec3,
        /// Half extents [m].
        half: Vec3,
    },
    /// Sphere.
    Sphere {
        /// Centre [m].
        center: Vec3,
        /// Radius [m].
        radius: f64,
    },
}

/// The whole resolved description.
#[derive(Debug, Clone)]
pub struct Description {
    /// Frames in table order (parents first).
    pub frames: Vec<FrameDef>,
    /// Inertials by link.
    pub inertials: HashMap<String, Inertial>,
    /// Joints in canonical order.
    pub joints: Vec<JointDef>,
    /// Collision shapes per link, in table order.
    pub shapes: Vec<(String, Shape, bool)>,
    /// Keyframes: name and joint values in canonical order.
    pub keyframes: Vec<(String, [f64; 20])>,
    /// Link pairs never checked for self-collision (Appendix A), in table order.
    pub ignore: Vec<(String, String)>,
}

impl Description {
    /// Frame by name.
    pub fn frame(&self, name: &str) -> Option<&FrameDef> {
        self.frames.iter().find(|f| f.name == name)
    }

    /// Pose of frame `name` in frame `ancestor` at zero configuration (fixed chain).
    pub fn relative_pose(&self, ancestor: &str, name: &str) -> Result<Se3, GenError> {
        let a = self
            .frame(ancestor)
            .ok_or_else(|| GenError::Inconsistent(format!("no frame `{ancestor}`")))?;
        let f = self
            .frame(name)
            .ok_or_else(|| GenError::Inconsistent(format!("no frame `{name}`")))?;
        Ok(a.zero_pose.inverse().compose(&f.zero_pose))
    }

    /// The moving link a frame rides on: itself if it carries a joint (or is the base), else
    /// the nearest such ancestor.
    pub fn moving_parent(&self, name: &str) -> &str {
        let mut cur = self.frame(name).expect("frame exists");
        while cur.joint.is_none() && cur.parent.is_some() {
            cur = self
                .frame(cur.parent.as_deref().unwrap_or("body"))
                .expect("parent exists");
        }
        &cur.name
    }
}

/// The sagittal-plane reflection `S = diag(1, −1, 1)` of the base frame.
pub fn sagittal_reflection() -> Mat3 {
    Mat3::from_diagonal(&Vec3::new(1.0, -1.0, 1.0))
}

/// Snaps an angle printed to 4 decimals to the nearest multiple of π/4 when within 1e-4.
pub fn snap_angle(x: f64) -> f64 {
    let q = std::f64::consts::FRAC_PI_4;
    let k = (x / q).round();
    if (x - k * q).abs() < 1e-4 { k * q } else { x }
}

/// Mirrors a left link's inertial into the right link's frame (see the crate docs).
/// `left_zero` and `right_zero` are the links' poses in the base frame at zero configuration.
pub fn mirror_inertial(left: &Inertial, left_zero: &Se3, right_zero: &Se3) -> Inertial {
    let s = sagittal_reflection();
    let com_b = s * left_zero.act_point(&left.com);
    let i_b = s * (left_zero.r * left.inertia * left_zero.r.transpose()) * s;
    let com_r = right_zero.inverse().act_point(&com_b);
    let i_r = right_zero.r.transpose() * i_b * right_zero.r;
    Inertial {
        mass: left.mass,
        com: com_r,
        inertia: i_r,
    }
}

/// Sign relating a right joint's angle to its left twin's under the sagittal mirror: the left
/// joint's rotation by θ about `z_L` mirrors to a rotation by θ about `−S·z_L` (an axis is a
/// pseudovector). Returns `Some(±1)` when `z_R = ±(−S·z_L)`, `None` when the axes are not
/// mirror images.
pub fn mirror_sign(left_zero: &Se3, right_zero: &Se3) -> Option<f64> {
    let s = sagittal_reflection();
    let mirrored = -(s * left_zero.r.column(2));
    let d = right_zero.r.column(2).dot(&mirrored);
    if (d - 1.0).abs() < 1e-9 {
        Some(1.0)
    } else if (d + 1.0).abs() < 1e-9 {
        Some(-1.0)
    } else {
        None
    }
}

/// Builds the resolved description from the tables.
pub fn describe(tables: &Tables) -> Result<Description, GenError> {
    let inc = GenError::Inconsistent;
    // Frames.
    let mut frames: Vec<FrameDef> = vec![FrameDef {
        name: "body".into(),
        parent: None,
        placement: Se3::identity(),
        rpy: [0.0; 3],
        joint: None,
        zero_pose: Se3::identity(),
    }];
    for row in &tables.frame {
        let parent = frames
            .iter()
            .find(|f| f.name == row.parent)
            .ok_or_else(|| {
                inc(format!(
                    "frame `{}` has unknown or later parent `{}`",
                    row.name, row.parent
                ))
            })?;
        if frames.iter().any(|f| f.name == row.name) {
            return Err(inc(format!("frame `{}` listed twice", row.name)));
        }
        let rpy = row.rpy.map(snap_angle);
        let placement = Se3::new(rpy_to_matrix(rpy), Vec3::from(row.xyz));
        let zero_pose = parent.zero_pose.compose(&placement);
        frames.push(FrameDef {
            name: row.name.clone(),
            parent: Some(row.parent.clone()),
            placement,
            rpy,
            joint: row.joint.clone(),
            zero_pose,
        });
    }
    // Joint order must be canonical when frames are visited depth-first (MJCF nesting order).
    let carried: Vec<&str> = frames.iter().filter_map(|f| f.joint.as_deref()).collect();
    if carried != JOINT_NAMES {
        return Err(inc(format!(
            "joints in table order {carried:?} differ from the canonical order"
        )));
    }
    let zero_of = |name: &str| -> Result<Se3, GenError> {
        frames
            .iter()
            .find(|f| f.name == name)
            .map(|f| f.zero_pose)
            .ok_or_else(|| inc(format!("unknown frame `{name}`")))
    };

    // Inertials, with the right side mirrored.
    let mut inertials = HashMap::new();
    for row in &tables.inertial {
        let t = &row.inertia;
        let inertia = Mat3::new(
            t.ixx, t.ixy, t.ixz, t.ixy, t.iyy, t.iyz, t.ixz, t.iyz, t.izz,
        );
        zero_of(&row.link)?;
        inertials.insert(
            row.link.clone(),
            Inertial {
                mass: row.mass,
                com: Vec3::from(row.com),
                inertia,
            },
        );
    }
    let mut mirrored_joints: HashMap<String, (String, f64)> = HashMap::new();
    for m in &tables.mirror {
        for [l, r] in &m.pairs {
            let (lz, rz) = (zero_of(l)?, zero_of(r)?);
            let s = sagittal_reflection();
            if (s * lz.t - rz.t).norm() > 1e-9 {
                return Err(inc(format!(
                    "`{r}` is not at the mirror image of `{l}` at zero configuration"
                )));
            }
            let left = inertials
                .get(l)
                .ok_or_else(|| inc(format!("no inertial for `{l}` to mirror")))?;
            let right = mirror_inertial(left, &lz, &rz);
            inertials.insert(r.clone(), right);
            let lj = frames
                .iter()
                .find(|f| &f.name == l)
                .and_then(|f| f.joint.clone());
            let rj = frames
                .iter()
                .find(|f| &f.name == r)
                .and_then(|f| f.joint.clone());
            if let (Some(lj), Some(rj)) = (lj, rj) {
                let sign = mirror_sign(&lz, &rz).ok_or_else(|| {
                    inc(format!("axes of `{lj}` and `{rj}` are not mirror images"))
                })?;
                mirrored_joints.insert(rj, (lj, sign));
            }
        }
    }
    for f in &frames {
        if f.joint.is_some() && !inertials.contains_key(&f.name) {
            return Err(inc(format!("moving link `{}` has no inertial", f.name)));
        }
    }

    // Joints and actuators.
    let by_joint: HashMap<&str, &tables::ActuatorRow> = tables
        .actuator
        .iter()
        .map(|a| (a.joint.as_str(), a))
        .collect();
    let mut joints = Vec::with_capacity(20);
    for name in JOINT_NAMES {
        let (row, sign) = match by_joint.get(name) {
            Some(r) => (*r, None),
            None => {
                let (left, sign) = mirrored_joints.get(name).ok_or_else(|| {
                    inc(format!(
                        "joint `{name}` has no actuator row and no mirror twin"
                    ))
                })?;
                (
                    *by_joint
                        .get(left.as_str())
                        .ok_or_else(|| inc(format!("no actuator row for `{left}`")))?,
                    Some(*sign),
                )
            }
        };
        let flip = |r: [f64; 2]| match sign {
            Some(s) if s < 0.0 => [-r[1], -r[0]],
            _ => r,
        };
        let printed_soft = flip(row.soft);
        let hard = row.hard.map(flip);
        let soft = match hard {
            Some(h) => [printed_soft[0].max(h[0]), printed_soft[1].min(h[1])],
            None => printed_soft,
        };
        joints.push(JointDef {
            name: name.to_string(),
            soft,
            printed_soft,
            hard,
            soft_torque: row.soft_torque,
            peak_torque: row.peak_torque,
            gear_ratio: row.gear_ratio,
            reflected_inertia: row.reflected_inertia,
            mirror_sign: sign,
        });
    }

    // Collision shapes.
    let mut shapes = Vec::new();
    for c in &tables.collision {
        let link_zero = zero_of(&c.link)?;
        let in_link = |frame: &str| -> Result<Se3, GenError> {
            Ok(link_zero.inverse().compose(&zero_of(frame)?))
        };
        let (shape, is_foot) = if let Some(cap) = &c.capsule {
            let child = frames
                .iter()
                .find(|f| f.name == cap.to_child && f.parent.as_deref() == Some(&c.link))
                .ok_or_else(|| {
                    inc(format!(
                        "`{}` is not a child frame of `{}`",
                        cap.to_child, c.link
                    ))
                })?;
            let t = child.placement.t;
            let length = t.norm();
            if !(cap.stop_short >= 0.0 && cap.stop_short < length) {
                return Err(inc(format!(
                    "`{}`: stop_short {} m must be >= 0 and below the segment's {length:.4} m",
                    c.link, cap.stop_short
                )));
            }
            (
                Shape::Capsule {
                    a: Vec3::zeros(),
                    b: t * (1.0 - cap.stop_short / length),
                    radius: cap.radius,
                },
                false,
            )
        } else if let Some(foot) = &c.line_foot {
            let heel = in_link(&foot.heel)?;
            let toe = in_link(&foot.toe)?;
            // Lift the segment by the radius along the sole normal, so the capsule's lowest line
            // is the heel-to-toe line itself (Figure 2.7).
            let up = heel.r.column(2) * foot.radius;
            (
                Shape::Capsule {
                    a: heel.t + up,
                    b: toe.t + up,
                    radius: foot.radius,
                },
                true,
            )
        } else if let Some(b) = &c.r#box {
            (
                Shape::Box {
                    center: Vec3::from(b.center),
                    half: Vec3::from(b.half),
                },
                false,
            )
        } else if let Some(s) = &c.sphere {
            (
                Shape::Sphere {
                    center: in_link(&s.center_frame)?.t,
                    radius: s.radius,
                },
                false,
            )
        } else {
            return Err(inc(format!("collision row for `{}` has no shape", c.link)));
        };
        shapes.push((c.link.clone(), shape, is_foot));
    }

    let mut keyframes = Vec::new();
    for k in &tables.keyframe {
        let mut q = [0.0; 20];
        for (name, val) in &k.joints {
            let i = artemis_joints::joint_index(name).ok_or_else(|| {
                inc(format!(
                    "keyframe `{}` names unknown joint `{name}`",
                    k.name
                ))
            })?;
            q[i] = *val;
        }
        keyframes.push((k.name.clone(), q));
    }

    let mut ignore = Vec::new();
    for [a, b] in &tables.self_collision.ignore {
        for n in [a, b] {
            if !shapes.iter().any(|(l, _, _)| l == n) {
                return Err(inc(format!(
                    "[self_collision] ignore pair ({a:?}, {b:?}): link `{n}` has no collision shape"
                )));
            }
        }
        ignore.push((a.clone(), b.clone()));
    }

    Ok(Description {
        frames,
        inertials,
        joints,
        shapes,
        keyframes,
        ignore,
    })
}

/// Formats a float with the shortest round-tripping representation (no `-0`).
pub(crate) fn f(x: f64) -> String {
    if x == 0.0 { "0".into() } else { format!("{x}") }
}

/// Formats a float for TOML: always with a decimal point, so it parses as a float.
pub(crate) fn tf(x: f64) -> String {
    let s = f(x);
    if s.contains('.') || s.contains('e') || s.contains("inf") || s.contains("NaN") {
        s
    } else {
        format!("{s}.0")
    }
}

pub(crate) fn v3(v: &Vec3) -> String {
    format!("{} {} {}", f(v.x), f(v.y), f(v.z))
}

/// Rounds away floating-point noise below 1e-12 so generated files are stable and readable.
pub(crate) fn clean(x: f64) -> f64 {
    let r = (x * 1e12).round() / 1e12;
    if r == 0.0 { 0.0 } else { r }
}

pub(crate) fn clean3(v: &Vec3) -> Vec3 {
    v.map(clean)
}

/// Roll-pitch-yaw (URDF fixed axes) of a rotation matrix.
pub fn matrix_to_rpy(r: &Mat3) -> [f64; 3] {
    let pitch = (-r[(2, 0)]).clamp(-1.0, 1.0).asin();
    if r[(2, 0)].abs() < 1.0 - 1e-12 {
        [
            r[(2, 1)].atan2(r[(2, 2)]),
            pitch,
            r[(1, 0)].atan2(r[(0, 0)]),
        ]
    } else {
        // Gimbal lock: put everything in yaw.
        [0.0, pitch, (-r[(0, 1)]).atan2(r[(1, 1)])]
    }
}

fn collision_toml(desc: &Description) -> String {
    let mut s = String::new();
    s.push_str(
        "# Generated by tools/modelgen from models/source/artemis-tables.toml. Do not edit.\n",
    );
    s.push_str(
        "# Convex collision shapes per link, in the link's URDF frame [m]. They approximate the\n",
    );
    s.push_str(
        "# V-HACD decomposition of Section 3.1.2 (no CAD is public); see models/README.md.\n",
    );
    s.push_str("# `line_foot = true` marks the heel-to-toe capsule that touches the ground.\n");
    s.push_str(
        "# `ignore`: link pairs never checked (Appendix A); models/artemis.xml excludes the same\n",
    );
    s.push_str("# pairs from MuJoCo's self-collision. Adjacent links are skipped anyway.\n");
    s.push_str("ignore = [\n");
    for (a, b) in &desc.ignore {
        let _ = writeln!(s, "  [\"{a}\", \"{b}\"],");
    }
    s.push_str("]\n");
    for (link, shape, foot) in &desc.shapes {
        let _ = writeln!(s, "\n[[shape]]\nlink = \"{link}\"");
        match shape {
            Shape::Capsule { a, b, radius } => {
                let (a, b) = (clean3(a), clean3(b));
                let _ = writeln!(
                    s,
                    "kind = \"capsule\"\na = [{}, {}, {}]\nb = [{}, {}, {}]\nradius = {}",
                    tf(a.x),
                    tf(a.y),
                    tf(a.z),
                    tf(b.x),
                    tf(b.y),
                    tf(b.z),
                    tf(*radius)
                );
            }
            Shape::Box { center, half } => {
                let _ = writeln!(
                    s,
                    "kind = \"box\"\ncenter = [{}, {}, {}]\nhalf = [{}, {}, {}]",
                    tf(center.x),
                    tf(center.y),
                    tf(center.z),
                    tf(half.x),
                    tf(half.y),
                    tf(half.z)
                );
            }
            Shape::Sphere { center, radius } => {
                let c = clean3(center);
                let _ = writeln!(
                    s,
                    "kind = \"sphere\"\ncenter = [{}, {}, {}]\nradius = {}",
                    tf(c.x),
                    tf(c.y),
                    tf(c.z),
                    tf(*radius)
                );
            }
        }
        if *foot {
            s.push_str("line_foot = true\n");
        }
    }
    s
}

fn actuators_toml(desc: &Description) -> String {
    let mut s = String::new();
    s.push_str(
        "# Generated by tools/modelgen from models/source/artemis-tables.toml. Do not edit.\n",
    );
    s.push_str("# Per joint, canonical order: Table 2.1 gear ratio, Table 4.5 reflected inertia [kg m^2],\n");
    s.push_str(
        "# Appendix C limits. soft_position is the effective soft range (printed soft range\n",
    );
    s.push_str("# intersected with the hard range). Right-side rows are mirrored from the left;\n");
    s.push_str("# mirror_sign = -1 means the range was negated and swapped.\n");
    for j in &desc.joints {
        let _ = writeln!(s, "\n[[actuator]]\njoint = \"{}\"", j.name);
        let _ = writeln!(
            s,
            "gear_ratio = {}\nreflected_inertia = {}",
            tf(j.gear_ratio),
            tf(j.reflected_inertia)
        );
        let _ = writeln!(s, "soft_position = [{}, {}]", tf(j.soft[0]), tf(j.soft[1]));
        if let Some(h) = j.hard {
            let _ = writeln!(s, "hard_position = [{}, {}]", tf(h[0]), tf(h[1]));
        }
        let _ = writeln!(
            s,
            "soft_torque = {}\npeak_torque = {}",
            tf(j.soft_torque),
            tf(j.peak_torque)
        );
        if let Some(m) = j.mirror_sign {
            let _ = writeln!(s, "mirror_sign = {}", tf(m));
        }
    }
    s
}

/// Generates every file from the tables text.
pub fn generate(tables_text: &str) -> Result<Generated, GenError> {
    let tables = Tables::parse(tables_text)?;
    let desc = describe(&tables)?;
    let urdf = urdf::write(&desc);
    let model =
        artemis_model::Model::from_urdf_str(&urdf).map_err(|e| GenError::Reload(e.to_string()))?;
    let mjcf = mjcf::write(&desc, &model)?;
    Ok(Generated {
        urdf,
        mjcf,
        collision: collision_toml(&desc),
        actuators: actuators_toml(&desc),
    })
}

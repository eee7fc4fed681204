//! The immutable robot model: a floating-base kinematic tree built from a URDF, plus the
//! actuator table (gear ratios, reflected inertia, limits) that URDF has no element for.
//!
//! Bodies are indexed `0..nbodies`: body 0 is the floating base (the URDF root link), body
//! `i + 1` is the child link of actuated joint `i`, with joints in the canonical order of
//! [`artemis_joints::JOINT_NAMES`] (or any order given to [`Model::from_urdf_str_with_order`]).
//! Links attached by fixed joints are merged into their moving parent: their inertia is added
//! to it and their origin becomes a [`Frame`].

use std::collections::HashMap;
use std::path::Path;

use serde::Deserialize;

use crate::spatial::{Inertia, Mat3, Se3, Vec3, rpy_to_matrix};

/// Errors while loading a model. Each names the file, link or joint at fault.
#[derive(Debug, thiserror::Error)]
pub enum ModelError {
    /// The URDF file could not be read.
    #[error("cannot read URDF {path}: {source}")]
    Io {
        /// The file.
        path: String,
        /// The I/O error.
        source: std::io::Error,
    },
    /// The URDF is not well-formed XML or does not follow the URDF schema.
    #[error("malformed URDF {origin}: {message}")]
    Urdf {
        /// File path or `<string>`.
        origin: String,
        /// Parser message.
        message: String,
    },
    /// A joint of the requested order is not in the URDF.
    #[error("URDF has no joint named `{0}` (required by the joint order)")]
    MissingJoint(String),
    /// A movable URDF joint is not in the requested order.
    #[error("URDF joint `{0}` is movable but not in the joint order")]
    UnexpectedJoint(String),
    /// Only revolute, continuous and fixed joints are supported below the floating base.
    #[error("joint `{joint}` has unsupported type {kind}")]
    UnsupportedJointType {
        /// The joint.
        joint: String,
        /// Its URDF type.
        kind: String,
    },
    /// The joint axis is zero or not finite.
    #[error("joint `{0}` has a zero or non-finite axis")]
    BadAxis(String),
    /// A joint names a link that does not exist.
    #[error("joint `{joint}` refers to unknown link `{link}`")]
    UnknownLink {
        /// The joint.
        joint: String,
        /// The missing link.
        link: String,
    },
    /// The links do not form a single tree.
    #[error("URDF links do not form one tree: {0}")]
    NotATree(String),
    /// A joint appears in the order before the joint that moves its parent link.
    #[error("joint `{joint}` comes before its parent joint `{parent}` in the joint order")]
    ParentAfterChild {
        /// The joint.
        joint: String,
        /// Its parent.
        parent: String,
    },
    /// Mass or inertia is negative, non-finite or violates the triangle inequality.
    #[error("link `{link}` has an invalid inertial: {reason}")]
    BadInertia {
        /// The link.
        link: String,
        /// What is wrong.
        reason: String,
    },
    /// A number in the URDF is NaN or infinite.
    #[error("non-finite number in {0}")]
    NonFinite(String),
    /// The actuator table could not be read or parsed.
    #[error("actuator table {path}: {message}")]
    Actuators {
        /// The file.
        path: String,
        /// What is wrong.
        message: String,
    },
}

/// A named frame rigidly attached to a body (a URDF link, moving or fixed).
#[derive(Debug, Clone, PartialEq)]
pub struct Frame {
    /// URDF link name.
    pub name: String,
    /// Body the frame is attached to.
    pub body: usize,
    /// Pose of the frame in its body's frame.
    pub placement: Se3,
}

/// One row of the actuator table (`models/artemis-actuators.toml`).
#[derive(Debug, Clone, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct ActuatorSpec {
    /// Joint name.
    pub joint: String,
    /// Gear ratio, Table 2.1.
    pub gear_ratio: f64,
    /// Reflected inertia [kg·m²] at the joint side, Table 4.5 (MJCF `armature`).
    pub reflected_inertia: f64,
    /// Effective soft position limits [rad], Appendix C.
    pub soft_position: [f64; 2],
    /// Hardware position limits [rad], Appendix C, where the dissertation gives them.
    #[serde(default)]
    pub hard_position: Option<[f64; 2]>,
    /// Soft torque limit [N·m], Appendix C.
    pub soft_torque: f64,
    /// Peak torque [N·m], Appendix C.
    pub peak_torque: f64,
    /// +1 if the joint's angle keeps its sign under the left/right mirror, −1 if it flips.
    /// Informational: written by the generator for right-side joints.
    #[serde(default)]
    pub mirror_sign: Option<f64>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct ActuatorFile {
    actuator: Vec<ActuatorSpec>,
}

/// A finite `[lower, upper]` with `lower <= upper`.
fn ordered([lo, hi]: [f64; 2]) -> bool {
    lo.is_finite() && hi.is_finite() && lo <= hi
}

/// Parses an actuator table from TOML text. `origin` names the source in errors.
pub fn parse_actuators(text: &str, origin: &str) -> Result<Vec<ActuatorSpec>, ModelError> {
    let file: ActuatorFile = toml::from_str(text).map_err(|e| ModelError::Actuators {
        path: origin.into(),
        message: e.to_string(),
    })?;
    for a in &file.actuator {
        let ok = [
            a.gear_ratio,
            a.reflected_inertia,
            a.soft_torque,
            a.peak_torque,
        ]
        .iter()
        .all(|x| x.is_finite() && *x >= 0.0)
            && ordered(a.soft_position)
            && a.hard_position.is_none_or(ordered)
            && a.mirror_sign.is_none_or(|m| m == 1.0 || m == -1.0);
        if !ok {
            return Err(ModelError::Actuators {
                path: origin.into(),
                message: format!(
                    "actuator `{}` has a negative, non-finite or empty entry, or a mirror_sign \
                     other than +1 or -1",
                    a.joint
                ),
            });
        }
    }
    Ok(file.actuator)
}

/// The floating-base rigid-body model. Immutable once built; algorithms take `&Model`.
#[derive(Debug, Clone)]
pub struct Model {
    /// Robot name from the URDF.
    pub name: String,
    /// Configuration size: 7 (base position, quaternion xyzw) + actuated joints.
    pub nq: usize,
    /// Velocity size: 6 (base linear, angular, body frame) + actuated joints.
    pub nv: usize,
    /// Number of bodies: 1 (base) + actuated joints.
    pub nbodies: usize,
    /// Body names (URDF link names); body 0 is the base.
    pub body_names: Vec<String>,
    /// Parent body of each body (`parents[0]` is 0 and unused).
    pub parents: Vec<usize>,
    /// Pose of body `i`'s joint frame in its parent body at zero joint angle (`parents[i]`).
    /// The joint rotates about this frame's z axis.
    pub joint_placements: Vec<Se3>,
    /// Spatial inertia of each body in its own frame (fixed children merged in).
    pub inertias: Vec<Inertia>,
    /// Actuated joint names, in velocity order (`v[6 + k]` is joint `k`).
    pub joint_names: Vec<String>,
    /// Reflected rotor inertia [kg·m²] per actuated joint, added on the mass matrix diagonal.
    pub armature: Vec<f64>,
    /// Lower position limit [rad] per actuated joint (URDF `limit lower`).
    pub lower_limits: Vec<f64>,
    /// Upper position limit [rad] per actuated joint.
    pub upper_limits: Vec<f64>,
    /// Torque limit [N·m] per actuated joint (URDF `limit effort`).
    pub effort_limits: Vec<f64>,
    /// Velocity limit [rad/s] per actuated joint (URDF `limit velocity`).
    pub velocity_limits: Vec<f64>,
    /// Gear ratio per actuated joint (1 where no actuator table is loaded).
    pub gear_ratios: Vec<f64>,
    /// All named frames: one per URDF link.
    pub frames: Vec<Frame>,
    /// Gravity in the world frame [m/s²].
    pub gravity: Vec3,
    /// For each body, the velocity indices that move it (base 0..6 and the joints from the root
    /// down), in increasing order.
    pub supports: Vec<Vec<usize>>,
    /// For each body, its subtree's bodies (itself included), in increasing order.
    pub subtrees: Vec<Vec<usize>>,
    /// Total mass [kg].
    pub total_mass: f64,
}

fn pose_to_se3(p: &urdf_rs::Pose) -> Se3 {
    Se3::new(rpy_to_matrix(p.rpy.0), Vec3::from(p.xyz.0))
}

fn finite(xs: &[f64]) -> bool {
    xs.iter().all(|x| x.is_finite())
}

fn link_inertia(link: &urdf_rs::Link) -> Result<Inertia, ModelError> {
    let ine = &link.inertial;
    let m = ine.mass.value;
    let t = &ine.inertia;
    let nums = [m, t.ixx, t.ixy, t.ixz, t.iyy, t.iyz, t.izz];
    if !finite(&nums) || !finite(&ine.origin.xyz.0) || !finite(&ine.origin.rpy.0) {
        return Err(ModelError::NonFinite(format!(
            "inertial of link `{}`",
            link.name
        )));
    }
    let bad = |reason: String| ModelError::BadInertia {
        link: link.name.clone(),
        reason,
    };
    if m < 0.0 {
        return Err(bad(format!("mass {m} is negative")));
    }
    if m == 0.0 {
        return Ok(Inertia::zero());
    }
    let i_c = Mat3::new(
        t.ixx, t.ixy, t.ixz, t.ixy, t.iyy, t.iyz, t.ixz, t.iyz, t.izz,
    );
    let eig = i_c.symmetric_eigenvalues();
    let (a, b, c) = (eig[0], eig[1], eig[2]);
    if a <= 0.0 || b <= 0.0 || c <= 0.0 {
        return Err(bad(format!(
            "inertia is not positive definite (eigenvalues {a:.3e}, {b:.3e}, {c:.3e})"
        )));
    }
    let tol = 1e-12 * (a + b + c);
    if a + b < c - tol || a + c < b - tol || b + c < a - tol {
        return Err(bad(
            "principal moments violate the triangle inequality".into()
        ));
    }
    let o = pose_to_se3(&ine.origin);
    let i_link = o.r * i_c * o.r.transpose();
    Ok(Inertia::from_com(m, o.t, i_link))
}

impl Model {
    /// Loads a URDF file, ordering actuated joints as [`artemis_joints::JOINT_NAMES`].
    pub fn from_urdf_file(path: impl AsRef<Path>) -> Result<Model, ModelError> {
        let path = path.as_ref();
        let text = std::fs::read_to_string(path).map_err(|source| ModelError::Io {
            path: path.display().to_string(),
            source,
        })?;
        Self::parse(
            &text,
            &path.display().to_string(),
            &artemis_joints::JOINT_NAMES,
        )
    }

    /// Loads a URDF from a string, ordering actuated joints as [`artemis_joints::JOINT_NAMES`].
    pub fn from_urdf_str(text: &str) -> Result<Model, ModelError> {
        Self::parse(text, "<string>", &artemis_joints::JOINT_NAMES)
    }

    /// Loads a URDF from a string with an explicit actuated-joint order (parents before
    /// children). Every movable joint must be named exactly once.
    pub fn from_urdf_str_with_order(text: &str, order: &[&str]) -> Result<Model, ModelError> {
        Self::parse(text, "<string>", order)
    }

    /// Loads the URDF and the actuator table (`models/artemis-actuators.toml`).
    pub fn load(urdf: impl AsRef<Path>, actuators: impl AsRef<Path>) -> Result<Model, ModelError> {
        let model = Self::from_urdf_file(urdf)?;
        let path = actuators.as_ref();
        let text = std::fs::read_to_string(path).map_err(|e| ModelError::Actuators {
            path: path.display().to_string(),
            message: e.to_string(),
        })?;
        let specs = parse_actuators(&text, &path.display().to_string())?;
        model.with_actuators(&specs, &path.display().to_string())
    }

    /// Applies an actuator table: reflected inertia becomes the joint armature and gear ratios
    /// are recorded. Every actuated joint must have exactly one row.
    pub fn with_actuators(
        mut self,
        specs: &[ActuatorSpec],
        origin: &str,
    ) -> Result<Model, ModelError> {
        let err = |message: String| ModelError::Actuators {
            path: origin.into(),
            message,
        };
        let mut seen = vec![false; self.joint_names.len()];
        for s in specs {
            let k = self
                .joint_index(&s.joint)
                .ok_or_else(|| err(format!("unknown joint `{}`", s.joint)))?;
            if seen[k] {
                return Err(err(format!("joint `{}` listed twice", s.joint)));
            }
            seen[k] = true;
            self.armature[k] = s.reflected_inertia;
            self.gear_ratios[k] = s.gear_ratio;
        }
        if let Some(k) = seen.iter().position(|s| !s) {
            return Err(err(format!("no row for joint `{}`", self.joint_names[k])));
        }
        Ok(self)
    }

    fn parse(text: &str, origin: &str, order: &[&str]) -> Result<Model, ModelError> {
        let robot = urdf_rs::read_from_string(text).map_err(|e| ModelError::Urdf {
            origin: origin.into(),
            message: e.to_string(),
        })?;
        Self::from_robot(&robot, order)
    }

    fn from_robot(robot: &urdf_rs::Robot, order: &[&str]) -> Result<Model, ModelError> {
        let links: HashMap<&str, &urdf_rs::Link> =
            robot.links.iter().map(|l| (l.name.as_str(), l)).collect();
        if links.len() != robot.links.len() {
            return Err(ModelError::NotATree("duplicate link names".into()));
        }
        let mut parent_joint_of: HashMap<&str, &urdf_rs::Joint> = HashMap::new();
        for j in &robot.joints {
            for l in [&j.parent.link, &j.child.link] {
                if !links.contains_key(l.as_str()) {
                    return Err(ModelError::UnknownLink {
                        joint: j.name.clone(),
                        link: l.clone(),
                    });
                }
            }
            if !finite(&j.origin.xyz.0) || !finite(&j.origin.rpy.0) || !finite(&j.axis.xyz.0) {
                return Err(ModelError::NonFinite(format!("joint `{}`", j.name)));
            }
            if parent_joint_of.insert(j.child.link.as_str(), j).is_some() {
                return Err(ModelError::NotATree(format!(
                    "link `{}` has two parent joints",
                    j.child.link
                )));
            }
        }
        let roots: Vec<&str> = robot
            .links
            .iter()
            .map(|l| l.name.as_str())
            .filter(|n| !parent_joint_of.contains_key(n))
            .collect();
        if roots.len() != 1 {
            return Err(ModelError::NotATree(format!(
                "expected one root link, found {roots:?}"
            )));
        }
        let root = roots[0];

        // Movable joints must match the order exactly.
        for j in &robot.joints {
            match j.joint_type {
                urdf_rs::JointType::Fixed => {}
                urdf_rs::JointType::Revolute | urdf_rs::JointType::Continuous => {
                    if !order.contains(&j.name.as_str()) {
                        return Err(ModelError::UnexpectedJoint(j.name.clone()));
                    }
                }
                ref other => {
                    return Err(ModelError::UnsupportedJointType {
                        joint: j.name.clone(),
                        kind: format!("{other:?}").to_lowercase(),
                    });
                }
            }
        }
        let joint_by_name: HashMap<&str, &urdf_rs::Joint> =
            robot.joints.iter().map(|j| (j.name.as_str(), j)).collect();

        // Map each link to (body it is rigidly attached to, placement in that body's frame).
        let mut link_body: HashMap<String, (usize, Se3)> = HashMap::new();
        link_body.insert(root.to_string(), (0, Se3::identity()));
        let mut body_names = vec![root.to_string()];
        let mut parents = vec![0usize];
        let mut joint_placements = vec![Se3::identity()];
        // Rotation from the URDF child link frame to the body frame whose z is the joint axis.
        let mut axis_align = vec![Mat3::identity()];

        // Resolves a link whose chain to a placed link crosses fixed joints only.
        fn resolve_fixed(
            link: &str,
            parent_joint_of: &HashMap<&str, &urdf_rs::Joint>,
            link_body: &HashMap<String, (usize, Se3)>,
        ) -> Option<(usize, Se3)> {
            if let Some(x) = link_body.get(link) {
                return Some(*x);
            }
            let j = parent_joint_of.get(link)?;
            if j.joint_type != urdf_rs::JointType::Fixed {
                return None;
            }
            let (b, m) = resolve_fixed(&j.parent.link, parent_joint_of, link_body)?;
            Some((b, m.compose(&pose_to_se3(&j.origin))))
        }

        for (k, name) in order.iter().enumerate() {
            let j = *joint_by_name
                .get(name)
                .ok_or_else(|| ModelError::MissingJoint(name.to_string()))?;
            let (pbody, m_parent) = resolve_fixed(&j.parent.link, &parent_joint_of, &link_body)
                .ok_or_else(|| {
                    // Find which movable joint the parent hangs from, for the message.
                    let mut l = j.parent.link.as_str();
                    let mut parent = String::from("?");
                    while let Some(pj) = parent_joint_of.get(l) {
                        if pj.joint_type != urdf_rs::JointType::Fixed {
                            parent = pj.name.clone();
                            break;
                        }
                        l = pj.parent.link.as_str();
                    }
                    ModelError::ParentAfterChild {
                        joint: name.to_string(),
                        parent,
                    }
                })?;
            let axis = Vec3::from(j.axis.xyz.0);
            let n = axis.norm();
            if n.is_nan() || n <= 1e-9 {
                return Err(ModelError::BadAxis(j.name.clone()));
            }
            let axis = axis / n;
            // A rotation taking z to the joint axis, so that every joint turns about body z.
            let align = nalgebra::Rotation3::rotation_between(&Vec3::z(), &axis)
                .map(|r| r.into_inner())
                .unwrap_or_else(|| Mat3::from_diagonal(&Vec3::new(1.0, -1.0, -1.0)));
            let body = k + 1;
            let placement = m_parent
                .compose(&pose_to_se3(&j.origin))
                .compose(&Se3::new(align, Vec3::zeros()));
            body_names.push(j.child.link.clone());
            parents.push(pbody);
            joint_placements.push(placement);
            axis_align.push(align);
            // The URDF child link frame, seen from the aligned body frame.
            link_body.insert(
                j.child.link.clone(),
                (body, Se3::new(align.transpose(), Vec3::zeros())),
            );
        }
        let nb = body_names.len();

        // Frames for every link; inertia of fixed links merged into their body.
        let mut frames = Vec::with_capacity(robot.links.len());
        let mut inertias = vec![Inertia::zero(); nb];
        for link in &robot.links {
            let (b, m) =
                resolve_fixed(&link.name, &parent_joint_of, &link_body).ok_or_else(|| {
                    ModelError::NotATree(format!(
                        "link `{}` is not reachable from the root",
                        link.name
                    ))
                })?;
            let ine = link_inertia(link)?;
            inertias[b] = inertias[b].add(&ine.transformed(&m));
            frames.push(Frame {
                name: link.name.clone(),
                body: b,
                placement: m,
            });
        }

        let nj = order.len();
        let mut lower = vec![f64::NEG_INFINITY; nj];
        let mut upper = vec![f64::INFINITY; nj];
        let mut effort = vec![f64::INFINITY; nj];
        let mut velocity = vec![f64::INFINITY; nj];
        for (k, name) in order.iter().enumerate() {
            let j = joint_by_name[name];
            if j.joint_type == urdf_rs::JointType::Revolute {
                lower[k] = j.limit.lower;
                upper[k] = j.limit.upper;
            }
            if j.limit.effort > 0.0 {
                effort[k] = j.limit.effort;
            }
            if j.limit.velocity > 0.0 {
                velocity[k] = j.limit.velocity;
            }
        }

        let mut supports = vec![vec![0, 1, 2, 3, 4, 5]; nb];
        for b in 1..nb {
            let mut s = supports[parents[b]].clone();
            s.push(6 + b - 1);
            supports[b] = s;
        }
        let mut subtrees: Vec<Vec<usize>> = (0..nb).map(|b| vec![b]).collect();
        for b in (1..nb).rev() {
            let sub = subtrees[b].clone();
            subtrees[parents[b]].extend(sub);
        }
        for s in &mut subtrees {
            s.sort_unstable();
        }
        let total_mass = inertias.iter().map(|i| i.mass).sum();

        Ok(Model {
            name: robot.name.clone(),
            nq: 7 + nj,
            nv: 6 + nj,
            nbodies: nb,
            body_names,
            parents,
            joint_placements,
            inertias,
            joint_names: order.iter().map(|s| s.to_string()).collect(),
            armature: vec![0.0; nj],
            lower_limits: lower,
            upper_limits: upper,
            effort_limits: effort,
            velocity_limits: velocity,
            gear_ratios: vec![1.0; nj],
            frames,
            gravity: Vec3::new(0.0, 0.0, -9.81),
            supports,
            subtrees,
            total_mass,
        })
    }

    /// Number of actuated joints.
    pub fn njoints(&self) -> usize {
        self.nv - 6
    }

    /// Index of an actuated joint by name.
    pub fn joint_index(&self, name: &str) -> Option<usize> {
        self.joint_names.iter().position(|n| n == name)
    }

    /// Index of a frame by name.
    pub fn frame_index(&self, name: &str) -> Option<usize> {
        self.frames.iter().position(|f| f.name == name)
    }

    /// Index of a body by name.
    pub fn body_index(&self, name: &str) -> Option<usize> {
        self.body_names.iter().position(|n| n == name)
    }

    /// The neutral configuration: base at the origin with identity orientation, joints at zero.
    pub fn neutral(&self) -> Vec<f64> {
        let mut q = vec![0.0; self.nq];
        q[6] = 1.0;
        q
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const ROW: &str = "[[actuator]]\njoint = \"left_knee_pitch\"\ngear_ratio = 10.0\n\
                       reflected_inertia = 0.05\nsoft_position = [-0.9, 0.4]\n\
                       hard_position = [-2.0, 2.0]\nsoft_torque = 100.0\npeak_torque = 200.0\n";

    #[test]
    fn position_limits_must_be_finite_and_ordered() {
        assert_eq!(parse_actuators(ROW, "a.toml").unwrap().len(), 1);
        // Found by artemis-fuzz (actuators-toml): a NaN hard limit was accepted unchecked.
        for (from, to) in [
            ("hard_position = [-2.0, 2.0]", "hard_position = [-2.0, nan]"),
            ("hard_position = [-2.0, 2.0]", "hard_position = [2.0, -2.0]"),
            ("soft_position = [-0.9, 0.4]", "soft_position = [-inf, 0.4]"),
            // Also artemis-fuzz: mirror_sign = nan (documented as +1 or -1).
            (
                "peak_torque = 200.0",
                "peak_torque = 200.0\nmirror_sign = nan",
            ),
            (
                "peak_torque = 200.0",
                "peak_torque = 200.0\nmirror_sign = 0.5",
            ),
        ] {
            let e = parse_actuators(&ROW.replace(from, to), "a.toml")
                .unwrap_err()
                .to_string();
            assert!(
                e.contains("a.toml") && e.contains("left_knee_pitch"),
                "{to}: {e}"
            );
        }
    }
}

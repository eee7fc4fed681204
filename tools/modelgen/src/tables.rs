//! Serde types of `models/source/artemis-tables.toml`.

use std::collections::BTreeMap;

use serde::Deserialize;

use crate::GenError;

/// The whole tables file.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Tables {
    /// Frame rows (Tables 2.3–2.6).
    pub frame: Vec<FrameRow>,
    /// Inertial rows (Appendix B).
    pub inertial: Vec<InertialRow>,
    /// Mirror pairs.
    #[serde(default)]
    pub mirror: Vec<MirrorRow>,
    /// Actuator rows (Appendix C, Tables 2.1 and 4.5).
    pub actuator: Vec<ActuatorRow>,
    /// Collision shapes.
    #[serde(default)]
    pub collision: Vec<CollisionRow>,
    /// Keyframes.
    #[serde(default)]
    pub keyframe: Vec<KeyframeRow>,
    /// Appendix A: link pairs never checked for self-collision.
    #[serde(default)]
    pub self_collision: SelfCollisionRow,
}

/// `[self_collision]`: the Appendix A ignore list, shared by the safety check and MuJoCo.
#[derive(Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SelfCollisionRow {
    /// Link pairs never checked (adjacent links are skipped anyway).
    #[serde(default)]
    pub ignore: Vec<[String; 2]>,
}

impl Tables {
    /// Parses the TOML text.
    pub fn parse(text: &str) -> Result<Tables, GenError> {
        toml::from_str(text).map_err(|e| GenError::Parse(e.to_string()))
    }
}

/// One frame row.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FrameRow {
    /// Frame name.
    pub name: String,
    /// Parent frame.
    pub parent: String,
    /// Translation in the parent [m].
    pub xyz: [f64; 3],
    /// Roll-pitch-yaw in the parent [rad].
    pub rpy: [f64; 3],
    /// Joint carried by the frame.
    pub joint: Option<String>,
}

/// Inertia tensor entries.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct InertiaRow {
    /// ixx
    pub ixx: f64,
    /// ixy
    pub ixy: f64,
    /// ixz
    pub ixz: f64,
    /// iyy
    pub iyy: f64,
    /// iyz
    pub iyz: f64,
    /// izz
    pub izz: f64,
}

/// One inertial row.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct InertialRow {
    /// Link.
    pub link: String,
    /// Mass [kg].
    pub mass: f64,
    /// CoM in the link frame [m].
    pub com: [f64; 3],
    /// Inertia about the CoM [kg m²].
    pub inertia: InertiaRow,
    /// Why an entry differs from the printed table.
    #[allow(dead_code)]
    pub note: Option<String>,
}

/// Mirror pairs `[left, right]`.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MirrorRow {
    /// Pairs of link names.
    pub pairs: Vec<[String; 2]>,
}

/// One actuator row.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ActuatorRow {
    /// Joint.
    pub joint: String,
    /// Hard position limits [rad].
    pub hard: Option<[f64; 2]>,
    /// Soft position limits [rad].
    pub soft: [f64; 2],
    /// Peak torque [N m].
    pub peak_torque: f64,
    /// Soft torque limit [N m].
    pub soft_torque: f64,
    /// Gear ratio.
    pub gear_ratio: f64,
    /// Reflected inertia [kg m²].
    pub reflected_inertia: f64,
}

/// Capsule from a link origin to a child frame origin.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CapsuleRow {
    /// Child frame.
    pub to_child: String,
    /// Radius [m].
    pub radius: f64,
    /// The segment ends this far short of the child frame [m], so the rounded end can stop at
    /// the child's joint instead of reaching one radius past it.
    #[serde(default)]
    pub stop_short: f64,
}

/// The line foot.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LineFootRow {
    /// Heel frame.
    pub heel: String,
    /// Toe frame.
    pub toe: String,
    /// Radius [m].
    pub radius: f64,
}

/// Box.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BoxRow {
    /// Centre [m].
    pub center: [f64; 3],
    /// Half extents [m].
    pub half: [f64; 3],
}

/// Sphere centred at a frame.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SphereRow {
    /// Frame at the centre.
    pub center_frame: String,
    /// Radius [m].
    pub radius: f64,
}

/// One collision row: exactly one shape.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CollisionRow {
    /// Link.
    pub link: String,
    /// Capsule.
    pub capsule: Option<CapsuleRow>,
    /// Line foot capsule.
    pub line_foot: Option<LineFootRow>,
    /// Box.
    pub r#box: Option<BoxRow>,
    /// Sphere.
    pub sphere: Option<SphereRow>,
}

/// A keyframe.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct KeyframeRow {
    /// Name.
    pub name: String,
    /// Joint values by name; unnamed joints are zero.
    pub joints: BTreeMap<String, f64>,
}

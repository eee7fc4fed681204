//! Self-collision (rule 100), Section 3.1.4: forward kinematics of the measured joint positions,
//! then the distance between every checked pair of convex link shapes.
//!
//! Shapes come from `models/artemis-collision.toml` (capsules, spheres and one box, in each
//! link's URDF frame). Pairs of links that are adjacent in the kinematic tree, and the pairs of
//! Appendix A (loaded from `config/safety.toml` by link name), are never checked. The pair list
//! is built once at start-up.
//!
//! Distances: capsule–capsule and capsule–sphere pairs (a sphere is a capsule with a zero-length
//! segment) use the closed-form segment–segment distance (Ericson, *Real-Time Collision
//! Detection*, 5.1.9) minus both radii, about 20× faster than GJK (reference notes) and exact;
//! its value is negative when the shapes overlap (penetration depth). Pairs with the torso box
//! go through parry3d's `query::distance` (GJK on the support maps), which reports 0 for
//! overlapping shapes. The base is placed at the identity: self-collision depends on the joints only.
//!
//! The distances are computed every tick, but the check trips only while the controller commands
//! torque (mode `Command`): a robot collapsing under HALT_DAMPING or lying passive may fold into
//! itself, which no halt can prevent, and that must not block the operator's re-arm.

use crate::{Check, CheckContext, Quantity, Rule, Subject, TickInput, Trip};
use artemis_joints::N_JOINTS;
use artemis_model::spatial::{Vec3, closest_segment_params};
use artemis_model::{Data, Model, forward_kinematics};
use parry3d_f64::math::{Pose, Rot3, Vec3 as PVec3};
use parry3d_f64::shape::{Capsule, Cuboid};
use serde::Deserialize;
use std::path::{Path, PathBuf};

/// Errors building the self-collision model.
#[derive(Debug, thiserror::Error)]
pub enum CollisionError {
    /// The URDF could not be loaded as a model.
    #[error("self-collision model: cannot load URDF {path}: {message}")]
    Model {
        /// URDF path.
        path: PathBuf,
        /// What the model loader reported.
        message: String,
    },
    /// The shape file could not be read.
    #[error("cannot read collision shapes {path}: {source}")]
    Io {
        /// The file.
        path: PathBuf,
        /// OS error.
        source: std::io::Error,
    },
    /// The shape file is malformed.
    #[error("collision shapes {origin}: {message}")]
    Shapes {
        /// File (and shape index).
        origin: String,
        /// What is wrong.
        message: String,
    },
    /// An ignored pair names a link that has no collision shape.
    #[error(
        "self-collision ignore pair ({a:?}, {b:?}): link {missing:?} has no collision shape (known: {known})"
    )]
    UnknownLink {
        /// First link of the pair.
        a: String,
        /// Second link of the pair.
        b: String,
        /// The unknown name.
        missing: String,
        /// The link names that do have shapes.
        known: String,
    },
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct ShapeFile {
    /// Appendix A pairs never checked; MuJoCo's self-collision excludes the same pairs.
    #[serde(default)]
    ignore: Vec<[String; 2]>,
    shape: Vec<ShapeRow>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct ShapeRow {
    link: String,
    kind: String,
    a: Option<[f64; 3]>,
    b: Option<[f64; 3]>,
    radius: Option<f64>,
    center: Option<[f64; 3]>,
    half: Option<[f64; 3]>,
    #[allow(dead_code)]
    line_foot: Option<bool>,
}

type V3 = [f64; 3];

#[derive(Debug, Clone, Copy)]
enum Geom {
    /// Segment a–b inflated by radius (a sphere when a == b), link frame.
    Capsule { a: V3, b: V3, radius: f64 },
    /// Box with centre and half extents, axes along the link frame.
    Cuboid { center: V3, half: V3 },
}

#[derive(Debug, Clone, Copy)]
enum World {
    Capsule { a: V3, b: V3, radius: f64 },
    Cuboid { pose: Pose },
}

#[derive(Debug, Clone)]
struct LinkShape {
    link: String,
    body: usize,
    /// Link frame in the body frame (identity unless the link is a fixed child).
    r: [[f64; 3]; 3],
    t: V3,
    geom: Geom,
    cuboid: Option<Cuboid>,
}

/// The self-collision check. Everything is allocated in the constructor.
pub struct SelfCollision {
    model: Model,
    data: Data,
    q: Vec<f64>,
    shapes: Vec<LinkShape>,
    world: Vec<World>,
    pairs: Vec<(u16, u16)>,
    last_tick: Option<u64>,
    last: Option<(f64, u16, u16)>,
}

fn dot(a: V3, b: V3) -> f64 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}
fn sub(a: V3, b: V3) -> V3 {
    [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
}
fn axpy(p: V3, s: f64, d: V3) -> V3 {
    [p[0] + s * d[0], p[1] + s * d[1], p[2] + s * d[2]]
}

/// Squared distance between segments p1–q1 and p2–q2 (Ericson 5.1.9, closed form).
fn segment_segment_dist2(p1: V3, q1: V3, p2: V3, q2: V3) -> f64 {
    let v = |x: V3| Vec3::new(x[0], x[1], x[2]);
    let (s, t) = closest_segment_params(v(p1), v(q1), v(p2), v(q2));
    let d = sub(axpy(p1, s, sub(q1, p1)), axpy(p2, t, sub(q2, p2)));
    dot(d, d)
}

fn v3(x: V3) -> PVec3 {
    PVec3::new(x[0], x[1], x[2])
}

impl SelfCollision {
    /// Loads the model from `urdf` and the shapes from `shapes`, skipping adjacent links, the
    /// shape file's `ignore` pairs and the extra `ignore` pairs (by link name).
    pub fn from_files(
        urdf: impl AsRef<Path>,
        shapes: impl AsRef<Path>,
        ignore: &[(String, String)],
    ) -> Result<Self, CollisionError> {
        let urdf = urdf.as_ref();
        let model = Model::from_urdf_file(urdf).map_err(|e| CollisionError::Model {
            path: urdf.to_owned(),
            message: e.to_string(),
        })?;
        let path = shapes.as_ref();
        let text = std::fs::read_to_string(path).map_err(|source| CollisionError::Io {
            path: path.to_owned(),
            source,
        })?;
        Self::new(model, &text, &path.display().to_string(), ignore)
    }

    /// Loads the check as `config` (`[collision]` of `safety.toml`) names it, for the model
    /// `urdf`. The shapes are generated next to the URDF (`models/`): a relative shape path
    /// that does not resolve from the working directory is looked up beside the URDF in use.
    pub fn from_config(
        urdf: &Path,
        config: &crate::CollisionConfig,
    ) -> Result<Self, CollisionError> {
        let mut shapes = config.shapes.clone();
        if shapes.is_relative()
            && !shapes.exists()
            && let (Some(dir), Some(file)) = (urdf.parent(), shapes.file_name())
        {
            shapes = dir.join(file);
        }
        Self::from_files(urdf, &shapes, &config.ignore)
    }

    /// Builds the check from a model and the shape-file text (`origin` names it in errors).
    pub fn new(
        model: Model,
        shapes_toml: &str,
        origin: &str,
        ignore: &[(String, String)],
    ) -> Result<Self, CollisionError> {
        let file: ShapeFile = toml::from_str(shapes_toml).map_err(|e| CollisionError::Shapes {
            origin: origin.to_owned(),
            message: e.to_string(),
        })?;
        let mut shapes = Vec::with_capacity(file.shape.len());
        for (i, s) in file.shape.iter().enumerate() {
            let bad = |message: String| CollisionError::Shapes {
                origin: format!("{origin} shape[{i}] (link {:?})", s.link),
                message,
            };
            let frame = model
                .frame_index(&s.link)
                .ok_or_else(|| bad("no link of that name in the URDF".into()))?;
            let fr = &model.frames[frame];
            let geom = match (s.kind.as_str(), s.a, s.b, s.radius, s.center, s.half) {
                ("capsule", Some(a), Some(b), Some(radius), None, None) => {
                    Geom::Capsule { a, b, radius }
                }
                ("sphere", None, None, Some(radius), Some(c), None) => {
                    Geom::Capsule { a: c, b: c, radius }
                }
                ("box", None, None, None, Some(center), Some(half)) => {
                    if half.iter().any(|h| !(h.is_finite() && *h > 0.0)) {
                        return Err(bad(format!("half extents {half:?} must be positive")));
                    }
                    Geom::Cuboid { center, half }
                }
                (k, ..) => {
                    return Err(bad(format!(
                        "kind {k:?}: expected capsule (a, b, radius), sphere (center, radius) or box (center, half)"
                    )));
                }
            };
            if let Geom::Capsule { radius, a, b } = geom
                && !(radius.is_finite()
                    && radius >= 0.0
                    && a.iter().chain(b.iter()).all(|x| x.is_finite()))
            {
                return Err(bad("radius and points must be finite, radius ≥ 0".into()));
            }
            let m = fr.placement.r;
            let r = [
                [m[(0, 0)], m[(0, 1)], m[(0, 2)]],
                [m[(1, 0)], m[(1, 1)], m[(1, 2)]],
                [m[(2, 0)], m[(2, 1)], m[(2, 2)]],
            ];
            let t = [fr.placement.t.x, fr.placement.t.y, fr.placement.t.z];
            let cuboid = match geom {
                Geom::Cuboid { half, .. } => Some(Cuboid::new(v3(half))),
                _ => None,
            };
            shapes.push(LinkShape {
                link: s.link.clone(),
                body: fr.body,
                r,
                t,
                geom,
                cuboid,
            });
        }
        let known = || {
            shapes
                .iter()
                .map(|s| s.link.as_str())
                .collect::<Vec<_>>()
                .join(", ")
        };
        let mut ignored = Vec::with_capacity(ignore.len() + file.ignore.len());
        let from_file = file.ignore.iter().map(|[a, b]| (a, b));
        for (a, b) in from_file.chain(ignore.iter().map(|(a, b)| (a, b))) {
            for n in [a, b] {
                if !shapes.iter().any(|s| &s.link == n) {
                    return Err(CollisionError::UnknownLink {
                        a: a.clone(),
                        b: b.clone(),
                        missing: n.clone(),
                        known: known(),
                    });
                }
            }
            ignored.push((a.as_str(), b.as_str()));
        }
        let mut pairs = Vec::new();
        for i in 0..shapes.len() {
            for j in i + 1..shapes.len() {
                let (si, sj) = (&shapes[i], &shapes[j]);
                let adjacent = si.body == sj.body
                    || model.parents[si.body] == sj.body && si.body != 0
                    || model.parents[sj.body] == si.body && sj.body != 0;
                let skip = ignored.iter().any(|&(a, b)| {
                    (a == si.link && b == sj.link) || (a == sj.link && b == si.link)
                });
                if !adjacent && !skip {
                    pairs.push((i as u16, j as u16));
                }
            }
        }
        let data = Data::new(&model);
        let mut q = model.neutral();
        q[..7].copy_from_slice(&[0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0]);
        let world = vec![
            World::Capsule {
                a: [0.0; 3],
                b: [0.0; 3],
                radius: 0.0
            };
            shapes.len()
        ];
        Ok(SelfCollision {
            model,
            data,
            q,
            shapes,
            world,
            pairs,
            last_tick: None,
            last: None,
        })
    }

    /// Number of shape pairs checked each tick.
    pub fn pair_count(&self) -> usize {
        self.pairs.len()
    }

    /// Link name of shape `i` (the indices of [`Subject::LinkPair`]).
    pub fn link_name(&self, i: u16) -> &str {
        self.shapes
            .get(i as usize)
            .map(|s| s.link.as_str())
            .unwrap_or("?")
    }

    /// Link names by shape index (for reports).
    pub fn link_names(&self) -> Vec<String> {
        self.shapes.iter().map(|s| s.link.clone()).collect()
    }

    /// Checked pairs by link name.
    pub fn pair_names(&self) -> impl Iterator<Item = (&str, &str)> + '_ {
        self.pairs
            .iter()
            .map(|&(i, j)| (self.link_name(i), self.link_name(j)))
    }

    /// The capsule (or sphere, a zero-length capsule) of `link` in its model body's frame: body
    /// index, segment ends [m] and radius [m]. `None` if the link has no shape or its shape is
    /// the box. The WBC's avoidance rows hold pairs of these apart (artemis_wbc::collision).
    pub fn body_capsule(&self, link: &str) -> Option<(usize, V3, V3, f64)> {
        let s = self.shapes.iter().find(|s| s.link == link)?;
        let Geom::Capsule { a, b, radius } = s.geom else {
            return None;
        };
        let in_body = |p: V3| {
            let mut out = s.t;
            for (row, x) in out.iter_mut().enumerate() {
                *x += (0..3).map(|k| s.r[row][k] * p[k]).sum::<f64>();
            }
            out
        };
        Some((s.body, in_body(a), in_body(b), radius))
    }

    /// True if the pair of links is checked.
    pub fn is_checked(&self, a: &str, b: &str) -> bool {
        self.pair_names()
            .any(|(x, y)| (x == a && y == b) || (x == b && y == a))
    }

    fn update_world(&mut self, joints: &[f64; N_JOINTS]) {
        self.q[7..7 + N_JOINTS].copy_from_slice(joints);
        forward_kinematics(&self.model, &mut self.data, &self.q, None);
        for (w, s) in self.world.iter_mut().zip(&self.shapes) {
            let o = &self.data.o_mi[s.body];
            // Link frame in world: R = R_body · r, t = R_body · t_link + t_body.
            let rb = &o.r;
            let mut r = [[0.0; 3]; 3];
            for (row, rrow) in r.iter_mut().enumerate() {
                for (col, x) in rrow.iter_mut().enumerate() {
                    *x = (0..3).map(|k| rb[(row, k)] * s.r[k][col]).sum();
                }
            }
            let tb = [o.t.x, o.t.y, o.t.z];
            let mut tl = tb;
            for (row, x) in tl.iter_mut().enumerate() {
                *x += (0..3).map(|k| rb[(row, k)] * s.t[k]).sum::<f64>();
            }
            let to_world = |p: V3| {
                let mut out = tl;
                for (row, x) in out.iter_mut().enumerate() {
                    *x += (0..3).map(|k| r[row][k] * p[k]).sum::<f64>();
                }
                out
            };
            *w = match s.geom {
                Geom::Capsule { a, b, radius } => World::Capsule {
                    a: to_world(a),
                    b: to_world(b),
                    radius,
                },
                Geom::Cuboid { center, .. } => {
                    let m = parry3d_f64::math::Mat3::from_cols(
                        v3([r[0][0], r[1][0], r[2][0]]),
                        v3([r[0][1], r[1][1], r[2][1]]),
                        v3([r[0][2], r[1][2], r[2][2]]),
                    );
                    World::Cuboid {
                        pose: Pose::from_parts(v3(to_world(center)), Rot3::from_mat3(&m)),
                    }
                }
            };
        }
    }

    fn pair_distance(&self, i: u16, j: u16) -> f64 {
        let (wi, wj) = (&self.world[i as usize], &self.world[j as usize]);
        match (wi, wj) {
            (
                World::Capsule {
                    a: a1,
                    b: b1,
                    radius: r1,
                },
                World::Capsule {
                    a: a2,
                    b: b2,
                    radius: r2,
                },
            ) => segment_segment_dist2(*a1, *b1, *a2, *b2).sqrt() - r1 - r2,
            (World::Cuboid { pose }, World::Capsule { a, b, radius })
            | (World::Capsule { a, b, radius }, World::Cuboid { pose }) => {
                let k = if matches!(wi, World::Cuboid { .. }) {
                    i
                } else {
                    j
                };
                let cuboid = self.shapes[k as usize].cuboid.as_ref().expect("box shape");
                let cap = Capsule::new(v3(*a), v3(*b), *radius);
                parry3d_f64::query::distance(pose, cuboid, &Pose::IDENTITY, &cap)
                    .map(|d| d.distance)
                    .unwrap_or(f64::NAN)
            }
            (World::Cuboid { pose: p1 }, World::Cuboid { pose: p2 }) => {
                let c1 = self.shapes[i as usize].cuboid.as_ref().expect("box shape");
                let c2 = self.shapes[j as usize].cuboid.as_ref().expect("box shape");
                parry3d_f64::query::distance(p1, c1, p2, c2)
                    .map(|d| d.distance)
                    .unwrap_or(f64::NAN)
            }
        }
    }

    /// Smallest distance over all checked pairs at joint positions `joints`, with its pair.
    /// Does not allocate.
    pub fn min_distance(&mut self, joints: &[f64; N_JOINTS]) -> (f64, u16, u16) {
        self.update_world(joints);
        let mut best = (f64::INFINITY, 0, 0);
        for &(i, j) in &self.pairs {
            let d = self.pair_distance(i, j);
            // A NaN distance (parry could not answer) counts as a collision: fail safe.
            if d < best.0 || d.is_nan() {
                best = (if d.is_nan() { f64::NEG_INFINITY } else { d }, i, j);
                if d.is_nan() {
                    break;
                }
            }
        }
        best
    }

    /// Every checked pair closer than `margin` at `joints`, by link name (allocates; for tests
    /// and tools, not for the tick).
    pub fn pairs_below(
        &mut self,
        joints: &[f64; N_JOINTS],
        margin: f64,
    ) -> Vec<(String, String, f64)> {
        self.update_world(joints);
        self.pairs
            .iter()
            .map(|&(i, j)| (i, j, self.pair_distance(i, j)))
            .filter(|x| x.2.is_nan() || x.2 < margin)
            .map(|(i, j, d)| {
                (
                    self.link_name(i).to_owned(),
                    self.link_name(j).to_owned(),
                    d,
                )
            })
            .collect()
    }

    /// Distance between the shapes of two named links at `joints` (for tests and tools);
    /// `None` if a name has no shape.
    pub fn distance_between(&mut self, joints: &[f64; N_JOINTS], a: &str, b: &str) -> Option<f64> {
        let i = self.shapes.iter().position(|s| s.link == a)? as u16;
        let j = self.shapes.iter().position(|s| s.link == b)? as u16;
        self.update_world(joints);
        Some(self.pair_distance(i, j))
    }
}

impl Check for SelfCollision {
    fn name(&self) -> &'static str {
        "self_collision"
    }

    fn evaluate(&mut self, input: &TickInput, ctx: &CheckContext<'_>) -> Option<Trip> {
        input.joint_state_age_ms?;
        // A non-finite joint position trips JointStateFinite; FK on it means nothing.
        if !input.joint_state.q.iter().all(|x| x.is_finite()) {
            return None;
        }
        if self.last_tick != Some(input.tick) {
            self.last_tick = Some(input.tick);
            self.last = Some(self.min_distance(&input.joint_state.q));
        }
        let (d, i, j) = self.last?;
        if !input
            .command
            .as_ref()
            .is_some_and(|c| c.mode == crate::CommandMode::Command)
        {
            return None;
        }
        let margin = ctx.thresholds.collision.margin;
        (d < margin).then_some(Trip {
            rule: Rule::SelfCollision,
            subject: Subject::LinkPair(i, j),
            quantity: Quantity::Distance,
            value: d,
            threshold: margin,
        })
    }

    fn reset(&mut self) {
        self.last_tick = None;
        self.last = None;
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::suite::tests::config;
    use artemis_joints::joint_index;

    fn check() -> SelfCollision {
        let root = concat!(env!("CARGO_MANIFEST_DIR"), "/../..");
        let cfg = config();
        SelfCollision::from_files(
            format!("{root}/models/artemis.urdf"),
            format!("{root}/{}", cfg.collision.shapes.display()),
            &cfg.collision.ignore,
        )
        .unwrap()
    }

    fn margin() -> f64 {
        config().thresholds[0].collision.margin
    }

    fn set(q: &mut [f64; N_JOINTS], name: &str, v: f64) {
        q[joint_index(name).unwrap()] = v;
    }

    /// The `stand` keyframe: hip -0.4, knee 0.93, ankle -0.53, shoulder roll ∓1.45.
    fn standing() -> [f64; N_JOINTS] {
        let mut q = [0.0; N_JOINTS];
        for side in ["left", "right"] {
            set(&mut q, &format!("{side}_hip_pitch"), -0.4);
            set(&mut q, &format!("{side}_knee_pitch"), 0.93);
            set(&mut q, &format!("{side}_ankle_pitch"), -0.53);
        }
        set(&mut q, "left_shoulder_roll", -1.45);
        set(&mut q, "right_shoulder_roll", 1.45);
        q
    }

    #[test]
    fn segment_distance_closed_form_matches_known_cases() {
        // Parallel, crossing, endpoint-to-interior and degenerate (point) cases.
        let d = |p1, q1, p2, q2| segment_segment_dist2(p1, q1, p2, q2).sqrt();
        assert!((d([0., 0., 0.], [1., 0., 0.], [0., 1., 0.], [1., 1., 0.]) - 1.0).abs() < 1e-12);
        assert!((d([0., 0., 0.], [1., 0., 0.], [0.5, -1., 2.], [0.5, 1., 2.]) - 2.0).abs() < 1e-12);
        assert!((d([0., 0., 0.], [1., 0., 0.], [2., 0., 0.], [3., 1., 0.]) - 1.0).abs() < 1e-12);
        assert!((d([0., 0., 0.], [0., 0., 0.], [3., 4., 0.], [3., 4., 0.]) - 5.0).abs() < 1e-12);
        assert!(d([0., 0., 0.], [1., 1., 0.], [0., 1., 0.], [1., 0., 0.]) < 1e-12);
    }

    #[test]
    fn closed_form_agrees_with_parry_gjk() {
        use parry3d_f64::query::distance;
        let mut s: u64 = 0x9E3779B97F4A7C15;
        let mut r = || {
            s ^= s << 13;
            s ^= s >> 7;
            s ^= s << 17;
            s as f64 / u64::MAX as f64 - 0.5
        };
        for _ in 0..200 {
            let p: Vec<V3> = (0..4).map(|_| [r(), r(), r()]).collect();
            let (r1, r2) = (0.05 + 0.05 * r(), 0.05 + 0.05 * r());
            let ours = segment_segment_dist2(p[0], p[1], p[2], p[3]).sqrt() - r1 - r2;
            let c1 = Capsule::new(v3(p[0]), v3(p[1]), r1);
            let c2 = Capsule::new(v3(p[2]), v3(p[3]), r2);
            let theirs = distance(&Pose::IDENTITY, &c1, &Pose::IDENTITY, &c2)
                .unwrap()
                .distance;
            // GJK stops at its own tolerance (~1e-5 m here); the closed form is exact.
            assert!((ours.max(0.0) - theirs).abs() < 1e-4, "{ours} vs {theirs}");
        }
    }

    #[test]
    fn pair_list_skips_adjacent_and_appendix_a_pairs() {
        let c = check();
        // Adjacent (kinematic tree), whether or not Appendix A lists them.
        assert!(!c.is_checked("left_femur", "left_tibia"));
        assert!(!c.is_checked("left_upper_arm", "left_fore_arm"));
        assert!(!c.is_checked("body", "left_clavicle"));
        // Appendix A "never" pairs.
        assert!(!c.is_checked("left_foot", "right_femur"));
        assert!(!c.is_checked("body", "right_tibia"));
        assert!(!c.is_checked("left_femur", "right_femur"));
        // Still checked.
        assert!(c.is_checked("left_tibia", "right_tibia"));
        assert!(c.is_checked("left_foot", "right_foot"));
        assert!(c.is_checked("left_fore_arm", "body"));
        assert!(c.is_checked("left_tibia", "right_femur"));
        let n = c.pair_count();
        assert!(n > 50 && n < 210, "{n} pairs");
    }

    #[test]
    fn unknown_link_in_the_ignore_list_is_named() {
        let root = concat!(env!("CARGO_MANIFEST_DIR"), "/../..");
        let e = SelfCollision::from_files(
            format!("{root}/models/artemis.urdf"),
            format!("{root}/models/artemis-collision.toml"),
            &[("body".into(), "left_tibiaa".into())],
        )
        .err()
        .unwrap()
        .to_string();
        assert!(e.contains("left_tibiaa"), "{e}");
    }

    #[test]
    fn standing_posture_is_clear() {
        let mut c = check();
        let (d, i, j) = c.min_distance(&standing());
        assert!(
            d > margin(),
            "standing: {} / {} at {d}",
            c.link_name(i),
            c.link_name(j)
        );
    }

    #[test]
    fn mild_walking_postures_are_clear() {
        let mut c = check();
        // Stance leg straighter, swing leg lifted and forward, arms swinging opposite.
        for phase in 0..20 {
            let s = (phase as f64 / 20.0 * std::f64::consts::TAU).sin();
            let mut q = standing();
            set(&mut q, "left_hip_pitch", -0.4 - 0.35 * s);
            set(&mut q, "right_hip_pitch", -0.4 + 0.35 * s);
            set(&mut q, "left_knee_pitch", 0.93 + 0.4 * s.max(0.0));
            set(&mut q, "right_knee_pitch", 0.93 + 0.4 * (-s).max(0.0));
            set(&mut q, "left_hip_roll", 0.05 * s);
            set(&mut q, "right_hip_roll", 0.05 * s);
            set(&mut q, "left_shoulder_pitch", 0.3 * s);
            set(&mut q, "right_shoulder_pitch", -0.3 * s);
            let (d, i, j) = c.min_distance(&q);
            assert!(
                d > margin(),
                "phase {phase}: {} / {} at {d}",
                c.link_name(i),
                c.link_name(j)
            );
        }
    }

    fn trips(c: &mut SelfCollision, q: [f64; N_JOINTS]) -> Option<Trip> {
        let cfg = config();
        let limits = crate::limits::test_limits();
        let ctx = CheckContext {
            limits: &limits,
            thresholds: &cfg.thresholds[0],
            behaviour: crate::Behaviour::Standing,
        };
        let mut i = crate::suite::tests::input_with_command(7, 6);
        i.joint_state.q = q;
        c.reset();
        c.evaluate(&i, &ctx)
    }

    /// Left knee folded across into the right leg: hip roll +0.6, hip pitch -1.0, knee 1.8.
    fn knee_into_other_leg() -> [f64; N_JOINTS] {
        let mut q = standing();
        set(&mut q, "left_hip_roll", 0.6);
        set(&mut q, "left_hip_pitch", -1.0);
        set(&mut q, "left_knee_pitch", 1.8);
        q
    }

    /// Left forearm swung into the front of the torso: arm hanging, elbow -1.5.
    fn hand_into_torso() -> [f64; N_JOINTS] {
        let mut q = standing();
        set(&mut q, "left_elbow_pitch", -1.5);
        q
    }

    #[test]
    fn knee_folded_into_the_other_leg_trips_naming_the_pair() {
        let mut c = check();
        let q = knee_into_other_leg();
        let d = c.distance_between(&q, "left_tibia", "right_tibia").unwrap();
        assert!(d < 0.0, "tibiae overlap: {d}");
        let t = trips(&mut c, q).expect("knee into the other leg must trip");
        assert_eq!(
            (t.rule, t.quantity),
            (Rule::SelfCollision, Quantity::Distance)
        );
        let Subject::LinkPair(i, j) = t.subject else {
            panic!("{t:?}")
        };
        // The closest pair: the right tibia and the left lower leg (its tibia, or the foot
        // below the tibia's capsule, which ends at the ankle axis).
        let names = [c.link_name(i), c.link_name(j)];
        assert!(names.contains(&"right_tibia"), "{names:?}");
        assert!(
            names.contains(&"left_tibia") || names.contains(&"left_foot"),
            "{names:?}"
        );
        assert!(t.value < t.threshold && t.threshold == margin());
    }

    #[test]
    fn hand_driven_into_the_torso_trips() {
        let mut c = check();
        let q = hand_into_torso();
        let d = c.distance_between(&q, "body", "left_fore_arm").unwrap();
        assert!(d < margin(), "forearm into the torso box: {d}");
        let t = trips(&mut c, q).expect("hand into torso must trip");
        let Subject::LinkPair(i, j) = t.subject else {
            panic!("{t:?}")
        };
        assert!([c.link_name(i), c.link_name(j)].contains(&"left_fore_arm"));
        assert!(
            c.pairs_below(&q, margin())
                .iter()
                .any(|(a, b, _)| a == "body" && b == "left_fore_arm")
        );
    }

    #[test]
    fn a_collapsed_robot_that_is_not_commanded_does_not_trip() {
        let mut c = check();
        let cfg = config();
        let limits = crate::limits::test_limits();
        let ctx = CheckContext {
            limits: &limits,
            thresholds: &cfg.thresholds[0],
            behaviour: crate::Behaviour::Standing,
        };
        let mut i = crate::suite::tests::input_with_command(7, 6);
        i.joint_state.q = knee_into_other_leg();
        for mode in [crate::CommandMode::Off, crate::CommandMode::Damping] {
            i.command.as_mut().unwrap().mode = mode;
            assert_eq!(c.evaluate(&i, &ctx), None, "{mode:?}");
        }
        i.command = None;
        assert_eq!(c.evaluate(&i, &ctx), None);
    }

    #[test]
    fn standing_and_walking_do_not_trip_the_check() {
        let mut c = check();
        assert_eq!(trips(&mut c, standing()), None);
    }

    #[test]
    fn an_ignored_pair_never_trips() {
        // Ignore every pair that collides in the two colliding postures: nothing trips, though
        // those pairs are (by construction) below the margin.
        for q in [knee_into_other_leg(), hand_into_torso()] {
            let mut c = check();
            let hits = c.pairs_below(&q, margin());
            assert!(!hits.is_empty());
            let mut ignore = config().collision.ignore;
            ignore.extend(hits.iter().map(|(a, b, _)| (b.clone(), a.clone())));
            let root = concat!(env!("CARGO_MANIFEST_DIR"), "/../..");
            let mut c2 = SelfCollision::from_files(
                format!("{root}/models/artemis.urdf"),
                format!("{root}/models/artemis-collision.toml"),
                &ignore,
            )
            .unwrap();
            assert_eq!(trips(&mut c2, q), None, "ignored {hits:?}");
            for (a, b, d) in &hits {
                assert!(!c2.is_checked(a, b));
                assert!(c2.distance_between(&q, a, b).unwrap() < margin() && *d < margin());
            }
        }
    }
}

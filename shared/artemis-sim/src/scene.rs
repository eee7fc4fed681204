//! Terrain scenes (README, "Terrain"): static geoms added to the robot model at load time.
//!
//! A scene is a small TOML file in `config/scenes/` (chosen per run with `--scene NAME_OR_FILE`).
//! The robot model stays one generated file (`models/artemis.xml`); [`Scene::insert_into`] adds
//! the scene's geoms to its `<worldbody>` as text, and [`crate::MujocoSim::load_with_scene`]
//! compiles the result. Only the sim sees the terrain: the controller stays blind, as on the
//! robot walking over unseen obstacles (Figure 4.8).
//!
//! ```toml
//! description = "what it is"
//! start_clearance = 0.4        # m: no terrain within this x-y distance of the origin (0 = allowed)
//!
//! [[random_boxes]]             # a field of random boxes resting on the floor
//! count = 40
//! x = [0.5, 4.0]               # area of the box centres, m
//! y = [-1.0, 1.0]
//! max_height = 0.04            # m; heights uniform in [min_height, max_height]
//! min_height = 0.02            # optional, default max_height / 2
//! size = [0.15, 0.35]          # optional: side lengths of a box's footprint, uniform, m
//! rotate = true                # optional: random yaw
//! seed = 7                     # the same seed gives the same boxes
//!
//! [[slope]]                    # a ramp rising along +x, then a flat top
//! angle_deg = 5.0
//! start_x = 1.0                # m: where the ramp leaves the floor
//! length = 3.0                 # m along the ramp's surface
//! width = 2.0                  # optional, m
//! y = 0.0                      # optional: centre line, m
//! plateau = 1.0                # optional: flat top after the ramp, m (0 = none)
//!
//! [[box]]                      # one box resting on the floor
//! pos = [1.0, 0.0]             # centre x, y, m
//! size = [0.4, 0.4, 0.05]      # full side lengths x, y, z, m
//! yaw_deg = 0.0                # optional
//! ```
//! Every geom is named `scene_…` and collides with the robot (`contype = conaffinity = 1`, like
//! the floor). Bad input gives a [`SceneError`] naming the file and the key; nothing panics.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use serde::Deserialize;

use crate::imu_noise::Rng;

/// Prefix of every scene geom's name.
pub const GEOM_PREFIX: &str = "scene_";

/// Default x-y radius around the origin kept free of terrain, m. The robot's feet stand within
/// about 0.15 m of the origin (`stand` keyframe); the margin leaves room for the first step.
pub const DEFAULT_START_CLEARANCE: f64 = 0.4;

/// Errors reading or checking a scene file.
#[derive(Debug, thiserror::Error)]
pub enum SceneError {
    /// The file could not be read.
    #[error("cannot read scene {path}: {source}")]
    Read {
        /// File path.
        path: String,
        /// I/O error.
        source: std::io::Error,
    },
    /// Not valid TOML for the scene schema (unknown key, wrong type, …).
    #[error("invalid scene {path}: {message}")]
    Parse {
        /// File path.
        path: String,
        /// Parser message (names the key and line).
        message: String,
    },
    /// A value is out of range, or the scene cannot be built as asked.
    #[error("invalid scene {path}: {key}: {why}")]
    Invalid {
        /// File path.
        path: String,
        /// Offending key, e.g. `random_boxes[0].count`.
        key: String,
        /// What is wrong.
        why: String,
    },
    /// The model text has no `</worldbody>` to add the scene to.
    #[error("cannot add scene {scene} to the model: it has no </worldbody>")]
    NoWorldbody {
        /// Scene name.
        scene: String,
    },
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct SceneFile {
    #[serde(default)]
    description: String,
    #[serde(default = "default_clearance")]
    start_clearance: f64,
    #[serde(default)]
    random_boxes: Vec<RandomBoxes>,
    #[serde(default)]
    slope: Vec<Slope>,
    #[serde(default, rename = "box")]
    boxes: Vec<BoxSpec>,
}

fn default_clearance() -> f64 {
    DEFAULT_START_CLEARANCE
}

/// `[[random_boxes]]`: `count` boxes with centres uniform in the area, each resting on the floor.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RandomBoxes {
    /// Number of boxes.
    pub count: u32,
    /// Range of the centres' x, m.
    pub x: [f64; 2],
    /// Range of the centres' y, m.
    pub y: [f64; 2],
    /// Largest height, m.
    pub max_height: f64,
    /// Smallest height, m (default `max_height / 2`).
    #[serde(default)]
    pub min_height: Option<f64>,
    /// Range of the footprint's side lengths, m.
    #[serde(default = "default_box_size")]
    pub size: [f64; 2],
    /// Random yaw about z (else aligned with the axes).
    #[serde(default = "yes")]
    pub rotate: bool,
    /// Seed of the generator.
    pub seed: u64,
}

fn default_box_size() -> [f64; 2] {
    [0.15, 0.35]
}

fn yes() -> bool {
    true
}

/// `[[slope]]`: a ramp rising along +x from the floor at `start_x`, then a flat top.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Slope {
    /// Inclination, degrees, in (0, 30].
    pub angle_deg: f64,
    /// x where the ramp's surface leaves the floor, m.
    pub start_x: f64,
    /// Length along the ramp's surface, m.
    pub length: f64,
    /// Width across y, m.
    #[serde(default = "default_slope_width")]
    pub width: f64,
    /// y of the centre line, m.
    #[serde(default)]
    pub y: f64,
    /// Length of the flat top after the ramp, m (0 = the ramp ends in a drop).
    #[serde(default = "default_plateau")]
    pub plateau: f64,
}

fn default_slope_width() -> f64 {
    2.0
}

fn default_plateau() -> f64 {
    1.0
}

/// `[[box]]`: one box resting on the floor.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BoxSpec {
    /// Centre x, y, m.
    pub pos: [f64; 2],
    /// Full side lengths x, y, z, m.
    pub size: [f64; 3],
    /// Yaw about z, degrees.
    #[serde(default)]
    pub yaw_deg: f64,
}

/// One static box geom of a scene, in the world frame.
#[derive(Debug, Clone, PartialEq)]
pub struct SceneGeom {
    /// MJCF name (`scene_…`).
    pub name: String,
    /// Centre, m.
    pub pos: [f64; 3],
    /// Half side lengths, m (MJCF `size` of a box).
    pub half_size: [f64; 3],
    /// Orientation `[w, x, y, z]` (MJCF `quat`).
    pub quat: [f64; 4],
    /// Colour.
    pub rgba: [f64; 4],
}

/// A loaded, checked scene: its geoms generated.
#[derive(Debug, Clone, PartialEq)]
pub struct Scene {
    /// Name (file stem, e.g. `boxes`).
    pub name: String,
    /// Where it came from.
    pub origin: String,
    /// Free text.
    pub description: String,
    /// x-y radius around the origin kept free of terrain, m.
    pub start_clearance: f64,
    /// Every static geom, in file order.
    pub geoms: Vec<SceneGeom>,
}

const BOX_RGBA: [f64; 4] = [0.62, 0.48, 0.32, 1.0];
const SLOPE_RGBA: [f64; 4] = [0.45, 0.55, 0.45, 1.0];
/// Thickness of a ramp's slab, m (its underside is never walked on).
const SLOPE_THICKNESS: f64 = 0.1;

impl Scene {
    /// Flat ground: the model's floor only.
    pub fn flat() -> Scene {
        Scene {
            name: "flat".into(),
            origin: "built-in".into(),
            description: "flat ground".into(),
            start_clearance: DEFAULT_START_CLEARANCE,
            geoms: vec![],
        }
    }

    /// `name_or_file`: a path if it contains `/` or ends in `.toml`, else `<scenes_dir>/<name>.toml`.
    pub fn resolve(name_or_file: &str, scenes_dir: &Path) -> PathBuf {
        if name_or_file.contains('/') || name_or_file.ends_with(".toml") {
            PathBuf::from(name_or_file)
        } else {
            scenes_dir.join(format!("{name_or_file}.toml"))
        }
    }

    /// Reads, checks and generates a scene file; its name is the file stem.
    pub fn load(path: &Path) -> Result<Scene, SceneError> {
        let p = path.display().to_string();
        let text = std::fs::read_to_string(path).map_err(|source| SceneError::Read {
            path: p.clone(),
            source,
        })?;
        let name = path
            .file_stem()
            .map(|s| s.to_string_lossy().into_owned())
            .unwrap_or_default();
        Self::parse(&text, &name, &p)
    }

    /// Parses, checks and generates scene text; `origin` names it in errors.
    pub fn parse(text: &str, name: &str, origin: &str) -> Result<Scene, SceneError> {
        let f: SceneFile = toml::from_str(text).map_err(|e| SceneError::Parse {
            path: origin.into(),
            message: e.to_string(),
        })?;
        let bad = |key: String, why: String| SceneError::Invalid {
            path: origin.into(),
            key,
            why,
        };
        if !(f.start_clearance.is_finite() && f.start_clearance >= 0.0) {
            return Err(bad(
                "start_clearance".into(),
                format!("{} must be finite and >= 0 m", f.start_clearance),
            ));
        }
        let clear = f.start_clearance;
        let mut geoms = Vec::new();
        for (g, rb) in f.random_boxes.iter().enumerate() {
            let key = |k: &str| format!("random_boxes[{g}].{k}");
            let from = geoms.len();
            random_boxes(rb, g, clear, &mut geoms).map_err(|(k, why)| bad(key(k), why))?;
            thick_enough(&geoms[from..]).map_err(|why| bad(format!("random_boxes[{g}]"), why))?;
        }
        for (g, s) in f.slope.iter().enumerate() {
            let key = |k: &str| format!("slope[{g}].{k}");
            let from = geoms.len();
            slope(s, g, clear, &mut geoms).map_err(|(k, why)| bad(key(k), why))?;
            thick_enough(&geoms[from..]).map_err(|why| bad(format!("slope[{g}]"), why))?;
        }
        for (g, b) in f.boxes.iter().enumerate() {
            let key = |k: &str| format!("box[{g}].{k}");
            let from = geoms.len();
            one_box(b, g, clear, &mut geoms).map_err(|(k, why)| bad(key(k), why))?;
            thick_enough(&geoms[from..]).map_err(|why| bad(format!("box[{g}]"), why))?;
        }
        Ok(Scene {
            name: name.into(),
            origin: origin.into(),
            description: f.description,
            start_clearance: clear,
            geoms,
        })
    }

    /// The MJCF `<geom>` elements of the scene, one per line.
    pub fn mjcf(&self) -> String {
        let mut out = String::new();
        for g in &self.geoms {
            let [px, py, pz] = g.pos;
            let [sx, sy, sz] = g.half_size;
            let [qw, qx, qy, qz] = g.quat;
            let [r, gr, b, a] = g.rgba;
            let _ = writeln!(
                out,
                "    <geom name=\"{}\" type=\"box\" pos=\"{px:.6} {py:.6} {pz:.6}\" \
                 size=\"{sx:.6} {sy:.6} {sz:.6}\" quat=\"{qw:.9} {qx:.9} {qy:.9} {qz:.9}\" \
                 contype=\"1\" conaffinity=\"1\" rgba=\"{r} {gr} {b} {a}\"/>",
                g.name
            );
        }
        out
    }

    /// The model text with the scene's geoms added at the end of its `<worldbody>`.
    pub fn insert_into(&self, model_xml: &str) -> Result<String, SceneError> {
        let at = model_xml
            .rfind("</worldbody>")
            .ok_or_else(|| SceneError::NoWorldbody {
                scene: self.name.clone(),
            })?;
        let mut out = String::with_capacity(model_xml.len() + 200 * self.geoms.len());
        out.push_str(&model_xml[..at]);
        if !self.geoms.is_empty() {
            let _ = writeln!(out, "    <!-- scene {} ({}) -->", self.name, self.origin);
            out.push_str(&self.mjcf());
            out.push_str("  ");
        }
        out.push_str(&model_xml[at..]);
        Ok(out)
    }
}

type KeyError = (&'static str, String);

fn finite_range(r: [f64; 2], key: &'static str, unit: &str) -> Result<(), KeyError> {
    // The width too: uniform sampling over [-1e308, 1e308] gives inf.
    if r.iter().all(|v| v.is_finite()) && r[0] <= r[1] && (r[1] - r[0]).is_finite() {
        Ok(())
    } else {
        Err((
            key,
            format!(
                "[{}, {}] must be finite with min <= max ({unit})",
                r[0], r[1]
            ),
        ))
    }
}

/// Smallest half side of a generated geom, m. Positive inputs can still make a degenerate box
/// (a 5e-324° slope gives a flat top 0 m high), which MuJoCo refuses far from the scene file.
const MIN_HALF_SIZE: f64 = 0.5e-3;

fn thick_enough(geoms: &[SceneGeom]) -> Result<(), String> {
    if let Some(g) = geoms
        .iter()
        .find(|g| g.pos.iter().chain(&g.quat).any(|x| !x.is_finite()))
    {
        return Err(format!(
            "generates {} at a non-finite pose {:?}, {:?}",
            g.name, g.pos, g.quat
        ));
    }
    match geoms
        .iter()
        .find(|g| g.half_size.iter().any(|&h| h.is_nan() || h < MIN_HALF_SIZE))
    {
        Some(g) => Err(format!(
            "generates {} with half sides {:?} m: every side must be at least {} m",
            g.name,
            g.half_size,
            2.0 * MIN_HALF_SIZE
        )),
        None => Ok(()),
    }
}

fn positive(v: f64, key: &'static str, max: f64) -> Result<(), KeyError> {
    if v.is_finite() && v > 0.0 && v <= max {
        Ok(())
    } else {
        Err((key, format!("{v} must be in (0, {max}] m")))
    }
}

/// Uniform in `[lo, hi]`.
fn uniform(rng: &mut Rng, lo: f64, hi: f64) -> f64 {
    let u = (rng.next_u64() >> 11) as f64 * (1.0 / (1u64 << 53) as f64);
    lo + (hi - lo) * u
}

fn yaw_quat(yaw: f64) -> [f64; 4] {
    [(yaw / 2.0).cos(), 0.0, 0.0, (yaw / 2.0).sin()]
}

/// Distance in x-y from the origin to a rectangle (centre `c`, half sides `h`, yaw `yaw`).
pub fn footprint_distance(c: [f64; 2], h: [f64; 2], yaw: f64) -> f64 {
    // The origin in the rectangle's frame: R(yaw)ᵀ (0 − c).
    let (s, co) = yaw.sin_cos();
    let (dx, dy) = (-c[0], -c[1]);
    let lx = co * dx + s * dy;
    let ly = -s * dx + co * dy;
    let ex = (lx.abs() - h[0]).max(0.0);
    let ey = (ly.abs() - h[1]).max(0.0);
    ex.hypot(ey)
}

fn keeps_clear(c: [f64; 2], h: [f64; 2], yaw: f64, clearance: f64) -> bool {
    clearance <= 0.0 || footprint_distance(c, h, yaw) > clearance
}

fn random_boxes(
    rb: &RandomBoxes,
    g: usize,
    clear: f64,
    out: &mut Vec<SceneGeom>,
) -> Result<(), KeyError> {
    if rb.count == 0 || rb.count > 10_000 {
        return Err(("count", format!("{} must be in 1..=10000", rb.count)));
    }
    finite_range(rb.x, "x", "m")?;
    finite_range(rb.y, "y", "m")?;
    positive(rb.max_height, "max_height", 2.0)?;
    let min_height = rb.min_height.unwrap_or(rb.max_height / 2.0);
    if !(min_height.is_finite() && min_height > 0.0 && min_height <= rb.max_height) {
        return Err((
            "min_height",
            format!(
                "{min_height} must be in (0, max_height = {}] m",
                rb.max_height
            ),
        ));
    }
    finite_range(rb.size, "size", "m")?;
    if rb.size[0] <= 0.0 || rb.size[1] > 10.0 {
        return Err((
            "size",
            format!("[{}, {}] must lie in (0, 10] m", rb.size[0], rb.size[1]),
        ));
    }
    let mut rng = Rng::new(rb.seed);
    let attempts = 1000 * rb.count as u64;
    let mut placed = 0;
    let mut tries = 0;
    while placed < rb.count {
        if tries == attempts {
            return Err((
                "x",
                format!(
                    "only {placed} of {} boxes fit outside start_clearance = {clear} m of the \
                     origin after {attempts} tries: move the area away from the robot",
                    rb.count
                ),
            ));
        }
        tries += 1;
        let h = [
            uniform(&mut rng, rb.size[0], rb.size[1]) / 2.0,
            uniform(&mut rng, rb.size[0], rb.size[1]) / 2.0,
        ];
        let height = uniform(&mut rng, min_height, rb.max_height);
        let yaw = if rb.rotate {
            uniform(&mut rng, 0.0, std::f64::consts::PI)
        } else {
            0.0
        };
        let c = [
            uniform(&mut rng, rb.x[0], rb.x[1]),
            uniform(&mut rng, rb.y[0], rb.y[1]),
        ];
        if !keeps_clear(c, h, yaw, clear) {
            continue;
        }
        out.push(SceneGeom {
            name: format!("{GEOM_PREFIX}boxes{g}_{placed}"),
            pos: [c[0], c[1], height / 2.0],
            half_size: [h[0], h[1], height / 2.0],
            quat: yaw_quat(yaw),
            rgba: BOX_RGBA,
        });
        placed += 1;
    }
    Ok(())
}

fn slope(s: &Slope, g: usize, clear: f64, out: &mut Vec<SceneGeom>) -> Result<(), KeyError> {
    if !(s.angle_deg.is_finite() && s.angle_deg > 0.0 && s.angle_deg <= 30.0) {
        return Err((
            "angle_deg",
            format!("{} must be in (0, 30] degrees", s.angle_deg),
        ));
    }
    if !s.start_x.is_finite() {
        return Err(("start_x", format!("{} must be finite", s.start_x)));
    }
    if !s.y.is_finite() {
        return Err(("y", format!("{} must be finite", s.y)));
    }
    positive(s.length, "length", 100.0)?;
    positive(s.width, "width", 100.0)?;
    if !(s.plateau.is_finite() && (0.0..=100.0).contains(&s.plateau)) {
        return Err(("plateau", format!("{} must be in [0, 100] m", s.plateau)));
    }
    let th = s.angle_deg.to_radians();
    let (sin, cos) = th.sin_cos();
    let run = s.length * cos;
    let rise = s.length * sin;
    let total = run + s.plateau;
    let footprint_c = [s.start_x + total / 2.0, s.y];
    let footprint_h = [total / 2.0, s.width / 2.0];
    if !keeps_clear(footprint_c, footprint_h, 0.0, clear) {
        return Err((
            "start_x",
            format!(
                "the slope comes within start_clearance = {clear} m of the origin, where the \
                 robot starts (set start_clearance = 0 to allow it)"
            ),
        ));
    }
    // A slab whose top face runs from (start_x, 0) up to (start_x + run, rise): its centre is
    // half a length along the surface and half a thickness below it (normal (−sin, 0, cos)).
    let t = SLOPE_THICKNESS;
    let centre = [
        s.start_x + 0.5 * run + 0.5 * t * sin,
        s.y,
        0.5 * rise - 0.5 * t * cos,
    ];
    // Rotation about y by −θ takes the slab's x axis to (cos θ, 0, sin θ): rising along +x.
    let quat = [(th / 2.0).cos(), 0.0, -(th / 2.0).sin(), 0.0];
    out.push(SceneGeom {
        name: format!("{GEOM_PREFIX}slope{g}"),
        pos: centre,
        half_size: [s.length / 2.0, s.width / 2.0, t / 2.0],
        quat,
        rgba: SLOPE_RGBA,
    });
    if s.plateau > 0.0 {
        out.push(SceneGeom {
            name: format!("{GEOM_PREFIX}slope{g}_top"),
            pos: [s.start_x + run + s.plateau / 2.0, s.y, rise / 2.0],
            half_size: [s.plateau / 2.0, s.width / 2.0, rise / 2.0],
            quat: [1.0, 0.0, 0.0, 0.0],
            rgba: SLOPE_RGBA,
        });
    }
    Ok(())
}

fn one_box(b: &BoxSpec, g: usize, clear: f64, out: &mut Vec<SceneGeom>) -> Result<(), KeyError> {
    if !b.pos.iter().all(|v| v.is_finite()) {
        return Err(("pos", format!("{:?} must be finite", b.pos)));
    }
    if !b
        .size
        .iter()
        .all(|v| v.is_finite() && *v > 0.0 && *v <= 100.0)
    {
        return Err((
            "size",
            format!("{:?}: each side must be in (0, 100] m", b.size),
        ));
    }
    if !b.yaw_deg.is_finite() {
        return Err(("yaw_deg", format!("{} must be finite", b.yaw_deg)));
    }
    let yaw = b.yaw_deg.to_radians();
    let h = [b.size[0] / 2.0, b.size[1] / 2.0];
    if !keeps_clear(b.pos, h, yaw, clear) {
        return Err((
            "pos",
            format!(
                "the box comes within start_clearance = {clear} m of the origin, where the \
                 robot starts (set start_clearance = 0 to allow it)"
            ),
        ));
    }
    out.push(SceneGeom {
        name: format!("{GEOM_PREFIX}box{g}"),
        pos: [b.pos[0], b.pos[1], b.size[2] / 2.0],
        half_size: [h[0], h[1], b.size[2] / 2.0],
        quat: yaw_quat(yaw),
        rgba: BOX_RGBA,
    });
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    const BOXES: &str = "count = 40\nx = [0.5, 4.0]\ny = [-1.0, 1.0]\nmax_height = 0.04\n\
                         min_height = 0.02\nseed = 7\n";

    fn boxes(extra: &str) -> Result<Scene, SceneError> {
        Scene::parse(
            &format!("[[random_boxes]]\n{BOXES}{extra}"),
            "boxes",
            "b.toml",
        )
    }

    #[test]
    fn random_boxes_are_deterministic_counted_in_their_area_and_clear_of_the_start() {
        let a = boxes("").unwrap();
        assert_eq!(a, boxes("").unwrap(), "same seed, same scene");
        assert_eq!(a.geoms.len(), 40);
        for g in &a.geoms {
            assert!(
                (0.5..=4.0).contains(&g.pos[0]) && g.pos[1].abs() <= 1.0,
                "{g:?}"
            );
            let height = 2.0 * g.half_size[2];
            assert!((0.02..=0.04).contains(&height), "{g:?}");
            // Resting on the floor.
            assert!((g.pos[2] - g.half_size[2]).abs() < 1e-12, "{g:?}");
            for h in &g.half_size[..2] {
                assert!((0.075..=0.175).contains(h), "{g:?}");
            }
            let yaw = 2.0 * g.quat[3].atan2(g.quat[0]);
            let d = footprint_distance([g.pos[0], g.pos[1]], [g.half_size[0], g.half_size[1]], yaw);
            assert!(d > DEFAULT_START_CLEARANCE, "{g:?} at {d}");
        }
        let names: std::collections::BTreeSet<_> = a.geoms.iter().map(|g| &g.name).collect();
        assert_eq!(names.len(), 40, "unique names");
        let b = Scene::parse(
            &format!(
                "[[random_boxes]]\n{}",
                BOXES.replace("seed = 7", "seed = 8")
            ),
            "boxes",
            "b.toml",
        )
        .unwrap();
        assert_ne!(a.geoms, b.geoms, "another seed, another field");
        let mjcf = a.mjcf();
        assert_eq!(mjcf.lines().count(), 40);
        assert!(mjcf.contains("name=\"scene_boxes0_39\""), "{mjcf}");
    }

    #[test]
    fn boxes_keep_clear_of_the_start_unless_asked() {
        // An area around the origin: every box still keeps clear of the robot.
        let near = "[[random_boxes]]\ncount = 30\nx = [-1.0, 1.0]\ny = [-1.0, 1.0]\n\
                    max_height = 0.03\nseed = 3\n";
        let s = Scene::parse(near, "n", "n.toml").unwrap();
        assert_eq!(s.geoms.len(), 30);
        assert!(s.geoms.iter().all(|g| {
            let yaw = 2.0 * g.quat[3].atan2(g.quat[0]);
            footprint_distance([g.pos[0], g.pos[1]], [g.half_size[0], g.half_size[1]], yaw) > 0.4
        }));
        // With start_clearance = 0 boxes may land on the start.
        let s = Scene::parse(
            &format!(
                "start_clearance = 0\n{}",
                near.replace("count = 30", "count = 200")
            ),
            "n",
            "n.toml",
        )
        .unwrap();
        assert!(s.geoms.iter().any(|g| {
            let yaw = 2.0 * g.quat[3].atan2(g.quat[0]);
            footprint_distance([g.pos[0], g.pos[1]], [g.half_size[0], g.half_size[1]], yaw) < 0.4
        }));
        // An area entirely inside the clearance cannot be filled: a clear error, no hang.
        let e = Scene::parse(
            "[[random_boxes]]\ncount = 5\nx = [-0.1, 0.1]\ny = [-0.1, 0.1]\nmax_height = 0.03\nseed = 1\n",
            "n",
            "n.toml",
        )
        .unwrap_err()
        .to_string();
        assert!(
            e.contains("n.toml") && e.contains("random_boxes[0]") && e.contains("only 0 of 5"),
            "{e}"
        );
    }

    #[test]
    fn degenerate_geoms_are_refused_naming_the_entry() {
        // Found by artemis-fuzz (scene-toml): angle_deg = 5.5e-324 passed "(0, 30]" and made a
        // flat top 0 m high, which MuJoCo would refuse at load, far from this file.
        let slope = "[[slope]]\nangle_deg = 5.5e-324\nstart_x = 1.0\nlength = 3.0\nwidth = 2.0\n\
                     y = 0.0\nplateau = 1.0\n";
        let e = Scene::parse(slope, "s", "s.toml").unwrap_err().to_string();
        assert!(
            e.contains("s.toml") && e.contains("slope[0]") && e.contains("at least 0.001 m"),
            "{e}"
        );
        let e = Scene::parse(
            &slope.replace("length = 3.0", "length = 1e-300"),
            "s",
            "s.toml",
        )
        .unwrap_err()
        .to_string();
        assert!(e.contains("slope[0]"), "{e}");
        // Also artemis-fuzz (seed 1, iteration 7618181): x = [-1e308, 1e308] is finite and
        // ordered, but its width is not: a box at x = inf.
        let boxes = format!(
            "[[random_boxes]]\n{}",
            BOXES.replace("x = [0.5, 4.0]", "x = [-1e308, 1e308]")
        );
        let e = Scene::parse(&boxes, "b", "b.toml").unwrap_err().to_string();
        assert!(
            e.contains("b.toml") && e.contains("random_boxes[0].x"),
            "{e}"
        );
        // A real 5 degree slope still loads.
        let ok = Scene::parse(&slope.replace("5.5e-324", "5.0"), "s", "s.toml").unwrap();
        assert_eq!(ok.geoms.len(), 2);
    }

    #[test]
    fn bad_input_names_the_file_and_the_key() {
        let err = |text: &str| {
            Scene::parse(text, "x", "scenes/x.toml")
                .unwrap_err()
                .to_string()
        };
        let e = err(&format!(
            "[[random_boxes]]\n{}",
            BOXES.replace("count = 40", "count = 0")
        ));
        assert!(
            e.contains("scenes/x.toml") && e.contains("random_boxes[0].count"),
            "{e}"
        );
        let e = err(&format!(
            "[[random_boxes]]\n{}",
            BOXES.replace("max_height = 0.04", "max_height = -1")
        ));
        assert!(e.contains("random_boxes[0].max_height"), "{e}");
        let e = err(&format!(
            "[[random_boxes]]\n{}",
            BOXES.replace("min_height = 0.02", "min_height = 0.05")
        ));
        assert!(e.contains("random_boxes[0].min_height"), "{e}");
        let e = err(&format!(
            "[[random_boxes]]\n{}",
            BOXES.replace("x = [0.5, 4.0]", "x = [4.0, 0.5]")
        ));
        assert!(e.contains("random_boxes[0].x"), "{e}");
        let e = err(&format!(
            "[[random_boxes]]\n{}",
            BOXES.replace("seed = 7", "")
        ));
        assert!(e.contains("scenes/x.toml") && e.contains("seed"), "{e}");
        let e = err(&format!("[[random_boxes]]\n{}colour = 1\n", BOXES));
        assert!(e.contains("colour"), "{e}");
        let e = err("[[slope]]\nangle_deg = 45\nstart_x = 1\nlength = 2\n");
        assert!(e.contains("slope[0].angle_deg"), "{e}");
        let e = err("[[slope]]\nangle_deg = 5\nstart_x = 0.1\nlength = 2\n");
        assert!(
            e.contains("slope[0].start_x") && e.contains("start_clearance"),
            "{e}"
        );
        let e = err("[[box]]\npos = [0.2, 0]\nsize = [0.2, 0.2, 0.1]\n");
        assert!(e.contains("box[0].pos"), "{e}");
        let e = err("[[box]]\npos = [1, 0]\nsize = [0.2, 0, 0.1]\n");
        assert!(e.contains("box[0].size"), "{e}");
        let e = err("start_clearance = nan\n");
        assert!(e.contains("start_clearance"), "{e}");
        let e = err("[[slope]]\nangle_deg = \"steep\"\n");
        assert!(
            e.contains("scenes/x.toml") && e.contains("angle_deg"),
            "{e}"
        );
        let e = Scene::load(Path::new("/nonexistent/scene.toml"))
            .unwrap_err()
            .to_string();
        assert!(e.contains("/nonexistent/scene.toml"), "{e}");
    }

    #[test]
    fn the_slope_surface_starts_on_the_floor_and_rises_at_its_angle() {
        let s = Scene::parse(
            "[[slope]]\nangle_deg = 5\nstart_x = 1\nlength = 3\nplateau = 1\n",
            "slope",
            "s.toml",
        )
        .unwrap();
        assert_eq!(s.geoms.len(), 2);
        let slab = &s.geoms[0];
        let th = 5f64.to_radians();
        // Top face point at local (x, 0, +t/2): world = centre + R·(x, 0, t/2), R about y by −θ.
        let top = |x: f64| {
            let hz = slab.half_size[2];
            [
                slab.pos[0] + x * th.cos() - hz * th.sin(),
                slab.pos[2] + x * th.sin() + hz * th.cos(),
            ]
        };
        let start = top(-slab.half_size[0]);
        let end = top(slab.half_size[0]);
        assert!(
            (start[0] - 1.0).abs() < 1e-9 && start[1].abs() < 1e-9,
            "{start:?}"
        );
        assert!((end[1] - 3.0 * th.sin()).abs() < 1e-9, "{end:?}");
        assert!(((end[1] - start[1]) / (end[0] - start[0]) - th.tan()).abs() < 1e-9);
        // The quaternion is the one used for the top: rotation about y by −θ.
        assert!((slab.quat[2] + (th / 2.0).sin()).abs() < 1e-12);
        // The flat top continues at the ramp's height.
        let top_box = &s.geoms[1];
        assert!((top_box.pos[2] + top_box.half_size[2] - end[1]).abs() < 1e-9);
        assert!((top_box.pos[0] - top_box.half_size[0] - end[0]).abs() < 1e-9);
    }

    #[test]
    fn flat_adds_nothing_and_insertion_needs_a_worldbody() {
        let flat = Scene::parse("description = \"flat\"\n", "flat", "f.toml").unwrap();
        assert!(flat.geoms.is_empty());
        let xml = "<mujoco><worldbody><geom type=\"plane\" size=\"1 1 1\"/></worldbody></mujoco>";
        assert_eq!(flat.insert_into(xml).unwrap(), xml);
        let b = Scene::parse(
            "[[box]]\npos = [1, 0]\nsize = [0.4, 0.4, 0.05]\n",
            "b",
            "b.toml",
        )
        .unwrap();
        let out = b.insert_into(xml).unwrap();
        let at = out.find("scene_box0").unwrap();
        assert!(at < out.find("</worldbody>").unwrap(), "{out}");
        let e = b.insert_into("<mujoco/>").unwrap_err().to_string();
        assert!(e.contains("</worldbody>") && e.contains('b'), "{e}");
        assert_eq!(
            Scene::resolve("boxes", Path::new("config/scenes")),
            PathBuf::from("config/scenes/boxes.toml")
        );
        assert_eq!(
            Scene::resolve("my.toml", Path::new("c")),
            PathBuf::from("my.toml")
        );
        assert_eq!(
            Scene::resolve("./x/y", Path::new("c")),
            PathBuf::from("./x/y")
        );
    }

    #[test]
    fn footprint_distance_of_rotated_rectangles() {
        assert!((footprint_distance([1.0, 0.0], [0.25, 0.25], 0.0) - 0.75).abs() < 1e-12);
        assert_eq!(footprint_distance([0.1, 0.0], [0.25, 0.25], 0.0), 0.0);
        // A 45° square's corner points at the origin.
        let d = footprint_distance([1.0, 0.0], [0.25, 0.25], std::f64::consts::FRAC_PI_4);
        assert!((d - (1.0 - 0.25 * 2f64.sqrt())).abs() < 1e-12, "{d}");
    }
}

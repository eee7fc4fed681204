//! Blind walking across a box field (Figure 4.8), run the same way by the lockstep test
//! `walks_blind_across_the_box_field` and by the sweep `artemis-box-sweep`: WALK in place for
//! 2 s, then the commanded forward speed until `seconds` after WALK began, with the estimate in
//! the loop and no terrain data for the controller.

use artemis_msgs::FsmState;

use crate::Stack;
#[cfg(doc)]
use crate::stepping::ONE_STACK;
use crate::stepping::{Failure, Session};

/// What to walk across, and what counts as crossing.
#[derive(Debug, Clone, PartialEq)]
pub struct Course {
    /// The sim's `--scene` argument: a name in `config/scenes/` or a file.
    pub scene: String,
    /// Commanded forward speed after the 2 s in place, m/s.
    pub vx: f64,
    /// End of the run, s after WALK began.
    pub seconds: f64,
    /// The pelvis must end past this x, m.
    pub cross_x: f64,
    /// The pelvis must stay within this |y|, m (through the field, not around it).
    pub max_abs_y: f64,
}

impl Course {
    /// The lockstep test's course: `scene` at 0.2 m/s for 30 s, across x = 4.3 m within
    /// |y| < 0.8 m. The boxes of the committed scenes end by x = 4.25 m (centres up to 4 m,
    /// half-diagonals up to 0.25 m) and span |y| < 1 m.
    pub fn box_field(scene: &str) -> Course {
        Course {
            scene: scene.into(),
            vx: 0.2,
            seconds: 30.0,
            cross_x: 4.3,
            max_abs_y: 0.8,
        }
    }
}

/// The outcome of one run.
#[derive(Debug, Clone, PartialEq)]
pub struct Crossing {
    /// Pelvis position at the end (or at the failure), world, m.
    pub end: [f64; 3],
    /// Largest pelvis |y| up to the end, m.
    pub widest_y: f64,
    /// The first failure, with its time in s after WALK began.
    pub failure: Option<(f64, Failure)>,
}

impl Crossing {
    /// `Ok` if the run crossed `course`; else why not.
    pub fn verdict(&self, course: &Course) -> Result<(), String> {
        if let Some((t, f)) = &self.failure {
            return Err(format!(
                "at {t:.2} s, pelvis x {:.2} m: {}",
                self.end[0], f.what
            ));
        }
        if self.widest_y >= course.max_abs_y {
            return Err(format!(
                "left the field sideways: |y| up to {:.2} m",
                self.widest_y
            ));
        }
        if self.end[0] <= course.cross_x {
            return Err(format!(
                "did not cross the field: pelvis at {:.2?} after {} s",
                self.end, course.seconds
            ));
        }
        Ok(())
    }
}

/// Sim ticks a stack for `course` is started for: its walk plus 10 s for STAND, BALANCE and
/// the start of WALK (a fixed 200 000 ran out for a `--seconds` above 197).
fn ticks(course: &Course) -> u64 {
    10_000 + (course.seconds * 1000.0) as u64
}

/// A lockstep stack named `tag` on `course`'s scene, asking for WALK (hold
/// [`ONE_STACK`] while it runs).
pub fn start(tag: &str, course: &Course) -> Session {
    Session::from_stack(Stack::start_lockstep(
        tag,
        ticks(course),
        &["--scene", &course.scene],
    ))
}

/// [`start`] with the MCAP logger attached first (as the `sim-logged` profile does), writing
/// to `mcap`; `Stack::stop_logger` on the session's stack closes the file.
pub fn start_logged(tag: &str, course: &Course, mcap: &std::path::Path) -> Result<Session, String> {
    let mut s = Stack::new(tag);
    s.spawn_logger(mcap)?;
    s.spawn_lockstep_with(ticks(course), &[], &["--scene", &course.scene]);
    Ok(Session::from_stack(s))
}

/// Walks `course` on `r` (from [`start`]). Stops at the first failure (checked once per
/// simulated second). The session stays the caller's: a test that fails on the verdict keeps
/// the process logs.
pub fn walk_across(r: &mut Session, course: &Course) -> Crossing {
    r.velocity(0.0, 0.0, 0.0);
    r.run_to(6000);
    let t0 = r.first_tick_in(FsmState::Walk);
    let at = |s: f64| t0 + (s * 1000.0) as u64;
    r.run_to(at(2.0));
    r.velocity(course.vx, 0.0, 0.0);
    let mut t = 2.0;
    let mut failure = None;
    while t < course.seconds && failure.is_none() {
        t = (t + 1.0).min(course.seconds);
        r.run_to(at(t));
        failure = r.first_failure(t0, at(t), &[FsmState::Walk]);
    }
    let until = failure.as_ref().map_or(at(t), |f| f.tick);
    let truth = r.truth(0, until);
    let end = truth.last().map_or([0.0; 3], |g| g.base_position);
    let widest_y = truth
        .iter()
        .filter(|g| g.header.seq >= t0)
        .map(|g| g.base_position[1].abs())
        .fold(0.0, f64::max);
    Crossing {
        end,
        widest_y,
        failure: failure.map(|f| (f.tick.saturating_sub(t0) as f64 * 1e-3, f)),
    }
}

/// Where the sim finds scene `name_or_file`: a path if it contains `/` or ends in `.toml`,
/// else `config/scenes/<name>.toml`. The rule of `artemis_sim::scene::Scene::resolve`, not
/// called here: that crate links MuJoCo, which the harness does not.
pub fn scene_path(name_or_file: &str) -> std::path::PathBuf {
    if name_or_file.contains('/') || name_or_file.ends_with(".toml") {
        name_or_file.into()
    } else {
        crate::repo_root()
            .join("config/scenes")
            .join(format!("{name_or_file}.toml"))
    }
}

/// Scene file `text` (from `origin`) with every `[[random_boxes]]` field's seed set to `seed`
/// and its box heights to `heights` (`[min, max]`, m), where given: the fields a sweep walks.
/// The sim checks the rest when it loads the file.
pub fn scene_variant(
    text: &str,
    origin: &str,
    seed: Option<u64>,
    heights: Option<[f64; 2]>,
) -> Result<String, String> {
    let mut scene: toml::Table = text
        .parse()
        .map_err(|e| format!("{origin}: not a scene file: {e}"))?;
    let fields = scene
        .get_mut("random_boxes")
        .and_then(|v| v.as_array_mut())
        .filter(|a| !a.is_empty())
        .ok_or_else(|| format!("{origin}: no [[random_boxes]] field to vary"))?;
    for (i, f) in fields.iter_mut().enumerate() {
        let f = f
            .as_table_mut()
            .ok_or_else(|| format!("{origin}: random_boxes[{i}] is not a table"))?;
        if let Some(s) = seed {
            let s = i64::try_from(s).map_err(|_| format!("seed {s} is too large"))?;
            f.insert("seed".into(), toml::Value::Integer(s));
        }
        if let Some([lo, hi]) = heights {
            f.insert("min_height".into(), toml::Value::Float(lo));
            f.insert("max_height".into(), toml::Value::Float(hi));
        }
    }
    let what = match (seed, heights) {
        (Some(s), Some([lo, hi])) => format!("seed {s}, boxes {lo}-{hi} m high"),
        (Some(s), None) => format!("seed {s}"),
        (None, Some([lo, hi])) => format!("boxes {lo}-{hi} m high"),
        (None, None) => "unchanged".into(),
    };
    scene.insert(
        "description".into(),
        toml::Value::String(format!("{origin}, swept: {what}")),
    );
    toml::to_string(&scene).map_err(|e| format!("{origin}: {e}"))
}

#[cfg(test)]
mod tests {
    use super::*;

    const BASE: &str = "description = \"d\"\nstart_clearance = 0.4\n\n[[random_boxes]]\n\
        count = 40\nx = [0.5, 4.0]\ny = [-1.0, 1.0]\nmin_height = 0.01\nmax_height = 0.02\nseed = 7\n";

    #[test]
    fn a_variant_changes_the_seed_and_heights_and_nothing_else() {
        let v = scene_variant(BASE, "boxes-low", Some(3), Some([0.02, 0.03])).unwrap();
        let t: toml::Table = v.parse().unwrap();
        let f = t["random_boxes"].as_array().unwrap()[0].as_table().unwrap();
        assert_eq!(f["seed"].as_integer(), Some(3));
        assert_eq!(f["min_height"].as_float(), Some(0.02));
        assert_eq!(f["max_height"].as_float(), Some(0.03));
        assert_eq!(f["count"].as_integer(), Some(40));
        assert_eq!(t["start_clearance"].as_float(), Some(0.4));
        assert!(t["description"].as_str().unwrap().contains("seed 3"));
        // Unchanged when neither is given (but for the description).
        let same = scene_variant(BASE, "boxes-low", None, None).unwrap();
        let t: toml::Table = same.parse().unwrap();
        assert_eq!(
            t["random_boxes"].as_array().unwrap()[0]["seed"].as_integer(),
            Some(7)
        );
    }

    #[test]
    fn a_scene_without_random_boxes_or_not_toml_is_refused_by_name() {
        let e = scene_variant("description = \"flat\"\n", "flat", Some(1), None).unwrap_err();
        assert!(e.contains("flat") && e.contains("random_boxes"), "{e}");
        let e = scene_variant("[[random_boxes]\n", "broken", Some(1), None).unwrap_err();
        assert!(
            e.contains("broken") && e.contains("not a scene file"),
            "{e}"
        );
    }

    #[test]
    fn names_resolve_to_config_scenes_and_paths_stay_paths() {
        assert!(scene_path("boxes-low").ends_with("config/scenes/boxes-low.toml"));
        assert!(scene_path("boxes-low").exists());
        assert_eq!(
            scene_path("/tmp/x.toml"),
            std::path::PathBuf::from("/tmp/x.toml")
        );
    }

    #[test]
    fn the_verdict_names_the_failure_the_drift_or_the_shortfall() {
        let course = Course::box_field("boxes-low");
        let ok = Crossing {
            end: [5.5, 0.0, 0.87],
            widest_y: 0.2,
            failure: None,
        };
        assert_eq!(ok.verdict(&course), Ok(()));
        let fell = Crossing {
            failure: Some((
                9.5,
                Failure {
                    tick: 1,
                    what: "safety tripped: x".into(),
                },
            )),
            ..ok.clone()
        };
        assert!(fell.verdict(&course).unwrap_err().contains("at 9.50 s"));
        let wide = Crossing {
            widest_y: 0.9,
            ..ok.clone()
        };
        assert!(wide.verdict(&course).unwrap_err().contains("sideways"));
        let short = Crossing {
            end: [4.0, 0.0, 0.87],
            ..ok
        };
        assert!(
            short
                .verdict(&course)
                .unwrap_err()
                .contains("did not cross")
        );
    }
}

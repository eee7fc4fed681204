//! Thresholds from `config/safety.toml`, one set per behaviour.
//!
//! The file has a `[defaults]` table with every threshold, and `[behaviour.<name>]` tables that
//! override any subset of it for standing, walking, running and (permissive) jumping. A
//! `[lockstep]` table is merged on top of every set when the stack runs in lockstep mode, where
//! wall-clock figures are looser because the simulator may wait for a silent controller, and a
//! `[realtime]` table when safety runs in real time with SCHED_FIFO granted, where tighter
//! liveness bounds hold ([`Overlay`]). Unknown keys are errors, so a typo cannot silently
//! disable a check, and every combination is validated, so an overlay cannot hide a bad value.

use serde::Deserialize;
use std::path::{Path, PathBuf};

/// Behaviour the thresholds are tuned for (sets switch with the controller's FSM state).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Behaviour {
    /// Standing (STAND, PASSIVE, HALT_DAMPING).
    Standing,
    /// Walking.
    Walking,
    /// Running.
    Running,
    /// Deliberate jumps: the permissive set.
    Jumping,
    /// Balancing on the whole-body controller (BALANCE).
    Balancing,
}

impl Behaviour {
    /// All behaviours, in index order.
    pub const ALL: [Behaviour; Behaviour::COUNT] = [
        Behaviour::Standing,
        Behaviour::Walking,
        Behaviour::Running,
        Behaviour::Jumping,
        Behaviour::Balancing,
    ];
    /// Number of behaviours.
    pub const COUNT: usize = 5;

    /// The name used in the config file.
    pub const fn name(self) -> &'static str {
        match self {
            Behaviour::Standing => "standing",
            Behaviour::Walking => "walking",
            Behaviour::Running => "running",
            Behaviour::Jumping => "jumping",
            Behaviour::Balancing => "balancing",
        }
    }

    /// Index into per-behaviour arrays.
    pub const fn index(self) -> usize {
        self as usize
    }

    /// Behaviour by config name.
    pub fn from_name(name: &str) -> Option<Behaviour> {
        Behaviour::ALL.into_iter().find(|b| b.name() == name)
    }
}

/// Liveness thresholds. Ages in joint-state ticks unless the name says otherwise.
#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LivenessThresholds {
    /// Trip when the latest command was computed from a joint state more than this many ticks
    /// old. 2 means a controller that stops latches HALT_DAMPING on the 3rd tick after the joint
    /// state of its last valid command.
    pub command_max_age_ticks: u64,
    /// Trip when no controller status arrived for more than this many ticks.
    pub controller_heartbeat_max_age_ticks: u64,
    /// Trip when no new joint state arrived for more than this long, ms (wall clock).
    pub joint_state_max_age_ms: f64,
    /// Trip when no IMU sample arrived for more than this many ticks (IMU runs at 500 Hz).
    pub imu_max_age_ticks: u64,
    /// Before the first IMU sample: allowed ticks from the first joint state (iceoryx2 connects
    /// a new subscriber on one of the publisher's later sends). An IMU that never starts still
    /// trips after this.
    #[serde(default = "default_imu_startup_grace_ticks")]
    pub imu_startup_grace_ticks: u64,
}

fn default_imu_startup_grace_ticks() -> u64 {
    500
}

/// Command sanity thresholds (the position and torque limits come from the URDF).
#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CommandThresholds {
    /// Allowed excursion of q_des beyond the position limits, rad (≥ 0).
    pub position_margin: f64,
    /// Allowed excursion of |τ_ff| beyond the torque limit, N·m (≥ 0).
    pub torque_margin: f64,
    /// Maximum proportional gain, N·m/rad.
    pub kp_max: f64,
    /// Maximum derivative gain, N·m·s/rad.
    pub kd_max: f64,
    /// Maximum |q̇_des|, rad/s.
    pub velocity_max: f64,
}

/// Measured joint-state thresholds (rules 101–103, docs/SAFETY.md). Position and torque limits are the
/// URDF's Appendix C soft limits; these are the margins and the velocity bounds.
#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct JointThresholds {
    /// Absolute bound on the measured |q̇|, rad/s.
    pub velocity_max: f64,
    /// In command mode, trip when |q̇| > |q̇_des|·(1 + percent/100) + floor.
    pub velocity_over_desired_percent: f64,
    /// Allowance added to the desired-velocity bound, rad/s, so that holding a posture
    /// (q̇_des = 0) does not trip on ordinary motion and sensor noise.
    pub velocity_over_desired_floor: f64,
    /// Consecutive ticks a velocity must stay over a bound before it trips (≥ 1).
    pub velocity_ticks: u32,
    /// Allowed excursion of the measured q beyond the soft position limits, rad.
    pub position_margin: f64,
    /// Allowed excursion of the measured |τ| beyond the soft torque limit, N·m.
    pub torque_margin: f64,
}

/// IMU thresholds (rules 104–105), per axis of the IMU frame.
#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ImuThresholds {
    /// Bound on |a| per axis, m/s² (the accelerometer includes gravity).
    pub accel_max: f64,
    /// Bound on |ω| per axis, rad/s.
    pub gyro_max: f64,
    /// Consecutive IMU samples (500 Hz) that must exceed a bound before it trips (≥ 2, so a
    /// single noisy sample never trips).
    pub samples: u32,
}

/// Oscillation detector thresholds (rule 106); the method, band and window are in
/// `checks/oscillation.rs`.
#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct OscillationThresholds {
    /// Trip when the RMS of the band-passed joint velocity over the window exceeds this, rad/s.
    pub rms_max: f64,
    /// ... and the band-passed velocity changed sign at least this often in the window.
    pub min_sign_changes: u32,
}

/// Actuator status-byte thresholds (rule 107).
#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ActuatorThresholds {
    /// Consecutive ticks without a valid reply from one actuator that are tolerated (0 = trip on
    /// the first missing reply).
    pub no_reply_max_ticks: u32,
}

/// Self-collision thresholds (rule 100).
#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CollisionThresholds {
    /// Trip when two non-ignored shapes come closer than this, m.
    pub margin: f64,
}

/// One complete threshold set.
#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Thresholds {
    /// Liveness and freshness.
    pub liveness: LivenessThresholds,
    /// Command sanity.
    pub command: CommandThresholds,
    /// Measured joint velocity, position and torque.
    pub joint: JointThresholds,
    /// IMU acceleration and angular rate.
    pub imu: ImuThresholds,
    /// Joint oscillation.
    pub oscillation: OscillationThresholds,
    /// Actuator error bytes.
    pub actuator: ActuatorThresholds,
    /// Self-collision.
    pub collision: CollisionThresholds,
}

/// The self-collision model: where the shapes are and which link pairs are never checked.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct CollisionConfig {
    /// Convex shapes per link (`models/artemis-collision.toml`).
    pub shapes: PathBuf,
    /// Extra link pairs never checked, on top of the shape file's Appendix A list (tests and
    /// tools; `safety.toml` sets none, so safety and MuJoCo skip the same pairs).
    pub ignore: Vec<(String, String)>,
}

/// Errors while loading `safety.toml`.
#[derive(Debug, thiserror::Error)]
pub enum ConfigError {
    /// The file could not be read.
    #[error("cannot read safety config {path}: {source}")]
    Io {
        /// The file.
        path: PathBuf,
        /// The OS error.
        source: std::io::Error,
    },
    /// The text is not valid TOML or a value has the wrong type / an unknown key.
    #[error("safety config {origin}: {message}")]
    Parse {
        /// File or section the problem is in.
        origin: String,
        /// What is wrong.
        message: String,
    },
    /// A threshold is out of its valid range.
    #[error("safety config {origin}: {key} = {value} is invalid ({why})")]
    Invalid {
        /// File and behaviour.
        origin: String,
        /// The key.
        key: &'static str,
        /// Its value.
        value: f64,
        /// The rule it breaks.
        why: &'static str,
    },
}

/// The parsed `safety.toml`.
#[derive(Debug, Clone, PartialEq)]
pub struct SafetyConfig {
    /// URDF to read the Appendix C limits from.
    pub urdf: PathBuf,
    /// Behaviour whose thresholds are active at start-up.
    pub default_behaviour: Behaviour,
    /// One threshold set per behaviour, indexed by [`Behaviour::index`].
    pub thresholds: [Thresholds; Behaviour::COUNT],
    /// Self-collision shapes and ignored pairs (`[collision]`).
    pub collision: CollisionConfig,
}

fn merge(base: &mut toml::Table, over: &toml::Table) {
    for (k, v) in over {
        match (base.get_mut(k), v) {
            (Some(toml::Value::Table(b)), toml::Value::Table(o)) => merge(b, o),
            _ => {
                base.insert(k.clone(), v.clone());
            }
        }
    }
}

fn table<'a>(
    t: &'a toml::Table,
    key: &str,
    origin: &str,
) -> Result<Option<&'a toml::Table>, ConfigError> {
    match t.get(key) {
        None => Ok(None),
        Some(toml::Value::Table(x)) => Ok(Some(x)),
        Some(_) => Err(ConfigError::Parse {
            origin: origin.to_owned(),
            message: format!("`{key}` must be a table"),
        }),
    }
}

/// Which overlay table is merged on top of every threshold set.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Overlay {
    /// Real time on the normal scheduler: `[defaults]` and `[behaviour.*]` as written.
    None,
    /// Lockstep simulation: `[lockstep]`.
    Lockstep,
    /// Real time with safety's SCHED_FIFO granted: `[realtime]`.
    Realtime,
}

impl Overlay {
    fn table(self) -> Option<&'static str> {
        match self {
            Overlay::None => None,
            Overlay::Lockstep => Some("lockstep"),
            Overlay::Realtime => Some("realtime"),
        }
    }
}

impl SafetyConfig {
    /// Reads and validates a config file. `lockstep` merges the `[lockstep]` overrides.
    pub fn from_file(path: impl AsRef<Path>, lockstep: bool) -> Result<Self, ConfigError> {
        Self::from_file_with(path, Self::lockstep_overlay(lockstep))
    }

    /// Reads and validates a config file, merging `overlay`.
    pub fn from_file_with(path: impl AsRef<Path>, overlay: Overlay) -> Result<Self, ConfigError> {
        let path = path.as_ref();
        let text = std::fs::read_to_string(path).map_err(|source| ConfigError::Io {
            path: path.to_owned(),
            source,
        })?;
        Self::from_toml_str_with(&text, &path.display().to_string(), overlay)
    }

    /// Parses config text; `origin` names it in errors.
    pub fn from_toml_str(text: &str, origin: &str, lockstep: bool) -> Result<Self, ConfigError> {
        Self::from_toml_str_with(text, origin, Self::lockstep_overlay(lockstep))
    }

    fn lockstep_overlay(lockstep: bool) -> Overlay {
        if lockstep {
            Overlay::Lockstep
        } else {
            Overlay::None
        }
    }

    /// Parses config text merging `overlay`, after validating the file as written and with
    /// each overlay: one must not hide a bad value it overrides.
    pub fn from_toml_str_with(
        text: &str,
        origin: &str,
        overlay: Overlay,
    ) -> Result<Self, ConfigError> {
        for o in [Overlay::None, Overlay::Lockstep, Overlay::Realtime] {
            if o != overlay {
                Self::build(text, origin, o)?;
            }
        }
        Self::build(text, origin, overlay)
    }

    fn build(text: &str, origin: &str, overlay: Overlay) -> Result<Self, ConfigError> {
        let root: toml::Table = toml::from_str(text).map_err(|e| ConfigError::Parse {
            origin: origin.to_owned(),
            message: e.to_string(),
        })?;
        for key in root.keys() {
            if ![
                "urdf",
                "default_behaviour",
                "defaults",
                "behaviour",
                "lockstep",
                "realtime",
                "collision",
            ]
            .contains(&key.as_str())
            {
                return Err(ConfigError::Parse {
                    origin: origin.to_owned(),
                    message: format!("unknown key `{key}`"),
                });
            }
        }
        let urdf = match root.get("urdf") {
            Some(toml::Value::String(s)) => PathBuf::from(s),
            Some(_) => {
                return Err(ConfigError::Parse {
                    origin: origin.to_owned(),
                    message: "`urdf` must be a string path".into(),
                });
            }
            None => PathBuf::from("models/artemis.urdf"),
        };
        let default_behaviour = match root.get("default_behaviour") {
            None => Behaviour::Standing,
            Some(toml::Value::String(s)) => Behaviour::from_name(s).ok_or_else(|| ConfigError::Parse {
                origin: origin.to_owned(),
                message: format!(
                    "default_behaviour = {s:?} is not one of standing, walking, running, jumping"
                ),
            })?,
            Some(_) => {
                return Err(ConfigError::Parse {
                    origin: origin.to_owned(),
                    message: "`default_behaviour` must be a string".into(),
                });
            }
        };
        let defaults =
            table(&root, "defaults", origin)?
                .cloned()
                .ok_or_else(|| ConfigError::Parse {
                    origin: origin.to_owned(),
                    message: "missing [defaults] table".into(),
                })?;
        let behaviours = table(&root, "behaviour", origin)?;
        if let Some(b) = behaviours {
            for k in b.keys() {
                if Behaviour::from_name(k).is_none() {
                    return Err(ConfigError::Parse {
                        origin: origin.to_owned(),
                        message: format!(
                            "[behaviour.{k}]: unknown behaviour (expected standing, walking, running, jumping, balancing)"
                        ),
                    });
                }
            }
        }
        let overlay_table = match overlay.table() {
            Some(name) => table(&root, name, origin)?,
            None => None,
        };
        let mut sets = Vec::with_capacity(4);
        for b in Behaviour::ALL {
            let where_ = format!("{origin} [behaviour.{}]", b.name());
            let mut t = defaults.clone();
            if let Some(over) = behaviours
                .map(|x| table(x, b.name(), &where_))
                .transpose()?
                .flatten()
            {
                merge(&mut t, over);
            }
            if let Some(over) = overlay_table {
                merge(&mut t, over);
            }
            let th: Thresholds =
                toml::Value::Table(t)
                    .try_into()
                    .map_err(|e: toml::de::Error| ConfigError::Parse {
                        origin: where_.clone(),
                        message: e.to_string(),
                    })?;
            validate(&th, &where_)?;
            sets.push(th);
        }
        let collision = match table(&root, "collision", origin)? {
            None => CollisionConfig {
                shapes: PathBuf::from("models/artemis-collision.toml"),
                ignore: Vec::new(),
            },
            Some(t) => collision_config(t, origin)?,
        };
        Ok(SafetyConfig {
            urdf,
            default_behaviour,
            thresholds: [sets[0], sets[1], sets[2], sets[3], sets[4]],
            collision,
        })
    }

    /// Thresholds for one behaviour.
    pub fn thresholds(&self, b: Behaviour) -> &Thresholds {
        &self.thresholds[b.index()]
    }
}

fn collision_config(t: &toml::Table, origin: &str) -> Result<CollisionConfig, ConfigError> {
    let err = |message: String| ConfigError::Parse {
        origin: format!("{origin} [collision]"),
        message,
    };
    let mut c = CollisionConfig {
        shapes: PathBuf::from("models/artemis-collision.toml"),
        ignore: Vec::new(),
    };
    for (k, v) in t {
        match (k.as_str(), v) {
            ("shapes", toml::Value::String(s)) => c.shapes = PathBuf::from(s),
            // One list for safety and MuJoCo: a second one here could drift from the MJCF.
            ("ignore", _) => {
                return Err(err(
                    "`ignore` moved to [self_collision] in models/source/artemis-tables.toml \
                     (the generator writes it into the shape file and the MJCF)"
                        .into(),
                ));
            }
            ("shapes", _) => {
                return Err(err(format!("`{k}` has the wrong type (a string path)")));
            }
            _ => return Err(err(format!("unknown key `{k}`"))),
        }
    }
    Ok(c)
}

fn validate(t: &Thresholds, origin: &str) -> Result<(), ConfigError> {
    let checks: [(&'static str, f64); 15] = [
        ("joint.velocity_max", t.joint.velocity_max),
        (
            "joint.velocity_over_desired_percent",
            t.joint.velocity_over_desired_percent,
        ),
        (
            "joint.velocity_over_desired_floor",
            t.joint.velocity_over_desired_floor,
        ),
        ("joint.position_margin", t.joint.position_margin),
        ("joint.torque_margin", t.joint.torque_margin),
        ("imu.accel_max", t.imu.accel_max),
        ("imu.gyro_max", t.imu.gyro_max),
        ("oscillation.rms_max", t.oscillation.rms_max),
        ("collision.margin", t.collision.margin),
        (
            "liveness.joint_state_max_age_ms",
            t.liveness.joint_state_max_age_ms,
        ),
        ("command.position_margin", t.command.position_margin),
        ("command.torque_margin", t.command.torque_margin),
        ("command.kp_max", t.command.kp_max),
        ("command.kd_max", t.command.kd_max),
        ("command.velocity_max", t.command.velocity_max),
    ];
    let at_least: [(&'static str, u32, u32); 2] = [
        ("joint.velocity_ticks", t.joint.velocity_ticks, 1),
        ("imu.samples", t.imu.samples, 2),
    ];
    for (key, value, min) in at_least {
        if value < min {
            return Err(ConfigError::Invalid {
                origin: origin.to_owned(),
                key,
                value: value as f64,
                why: if min == 1 {
                    "must be at least 1"
                } else {
                    "must be at least 2 (one noisy sample must not trip)"
                },
            });
        }
    }
    if t.oscillation.min_sign_changes as usize > crate::checks::OSCILLATION_WINDOW {
        return Err(ConfigError::Invalid {
            origin: origin.to_owned(),
            key: "oscillation.min_sign_changes",
            value: t.oscillation.min_sign_changes as f64,
            why: "more sign changes than samples in the window",
        });
    }
    for (key, value) in checks {
        if !value.is_finite() || value < 0.0 {
            return Err(ConfigError::Invalid {
                origin: origin.to_owned(),
                key,
                value,
                why: "must be finite and non-negative",
            });
        }
    }
    if t.liveness.joint_state_max_age_ms == 0.0 {
        return Err(ConfigError::Invalid {
            origin: origin.to_owned(),
            key: "liveness.joint_state_max_age_ms",
            value: 0.0,
            why: "must be positive",
        });
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    pub(crate) const SAMPLE: &str = r#"
urdf = "models/artemis.urdf"
default_behaviour = "standing"
[defaults.liveness]
command_max_age_ticks = 2
controller_heartbeat_max_age_ticks = 20
joint_state_max_age_ms = 5.0
imu_max_age_ticks = 10
[defaults.command]
position_margin = 0.0
torque_margin = 0.0
kp_max = 3000.0
kd_max = 200.0
velocity_max = 20.0
[defaults.joint]
velocity_max = 20.0
velocity_over_desired_percent = 50.0
velocity_over_desired_floor = 2.0
velocity_ticks = 2
position_margin = 0.05
torque_margin = 1.0
[defaults.imu]
accel_max = 50.0
gyro_max = 10.0
samples = 3
[defaults.oscillation]
rms_max = 1.0
min_sign_changes = 6
[defaults.actuator]
no_reply_max_ticks = 0
[defaults.collision]
margin = 0.01
[behaviour.jumping.command]
velocity_max = 40.0
[lockstep.liveness]
joint_state_max_age_ms = 500.0
"#;

    #[test]
    fn behaviour_overrides_merge_over_defaults() {
        let c = SafetyConfig::from_toml_str(SAMPLE, "t", false).unwrap();
        assert_eq!(c.thresholds(Behaviour::Standing).command.velocity_max, 20.0);
        assert_eq!(c.thresholds(Behaviour::Jumping).command.velocity_max, 40.0);
        assert_eq!(c.thresholds(Behaviour::Jumping).command.kp_max, 3000.0);
        assert_eq!(
            c.thresholds(Behaviour::Walking)
                .liveness
                .joint_state_max_age_ms,
            5.0
        );
        let l = SafetyConfig::from_toml_str(SAMPLE, "t", true).unwrap();
        assert_eq!(
            l.thresholds(Behaviour::Walking)
                .liveness
                .joint_state_max_age_ms,
            500.0
        );
        assert_eq!(
            l.thresholds(Behaviour::Walking)
                .liveness
                .command_max_age_ticks,
            2
        );
    }

    #[test]
    fn typo_and_bad_values_are_named() {
        let typo = SAMPLE.replace("kd_max", "kd_mx");
        let e = SafetyConfig::from_toml_str(&typo, "t", false)
            .unwrap_err()
            .to_string();
        assert!(e.contains("kd_mx"), "{e}");
        let neg = SAMPLE.replace("kp_max = 3000.0", "kp_max = -1.0");
        let e = SafetyConfig::from_toml_str(&neg, "t", false)
            .unwrap_err()
            .to_string();
        assert!(e.contains("command.kp_max"), "{e}");
        let bad_b = format!("{SAMPLE}\n[behaviour.dancing.command]\nkp_max = 1.0\n");
        let e = SafetyConfig::from_toml_str(&bad_b, "t", false)
            .unwrap_err()
            .to_string();
        assert!(e.contains("dancing"), "{e}");
    }

    #[test]
    fn a_bad_default_is_named_even_where_the_lockstep_overlay_overrides_it() {
        // SAMPLE's [lockstep.liveness] overrides joint_state_max_age_ms.
        assert!(SAMPLE.contains("[lockstep.liveness]\njoint_state_max_age_ms"));
        let text = SAMPLE.replacen(
            "joint_state_max_age_ms = 5.0",
            "joint_state_max_age_ms = \"two\"",
            1,
        );
        for lockstep in [false, true] {
            let e = SafetyConfig::from_toml_str(&text, "t", lockstep)
                .unwrap_err()
                .to_string();
            assert!(e.contains("two"), "lockstep {lockstep}: {e}");
        }
    }

    #[test]
    fn the_realtime_overlay_applies_only_where_asked_and_is_always_validated() {
        let text = format!("{SAMPLE}\n[realtime.liveness]\ncommand_max_age_ticks = 1\n");
        let age = |o| {
            SafetyConfig::from_toml_str_with(&text, "t", o)
                .unwrap()
                .thresholds(Behaviour::Walking)
                .liveness
                .command_max_age_ticks
        };
        assert_eq!(age(Overlay::None), 2);
        assert_eq!(age(Overlay::Lockstep), 2);
        assert_eq!(age(Overlay::Realtime), 1);
        let bad = text.replace("command_max_age_ticks = 1", "command_max_age_ticks = -1");
        for o in [Overlay::None, Overlay::Lockstep, Overlay::Realtime] {
            assert!(
                SafetyConfig::from_toml_str_with(&bad, "t", o).is_err(),
                "{o:?}"
            );
        }
    }

    #[test]
    fn an_ignore_list_in_the_safety_config_points_to_the_one_source() {
        let two = format!("{SAMPLE}\n[collision]\nignore = [[\"body\", \"left_hip\"]]\n");
        let e = SafetyConfig::from_toml_str(&two, "t", false)
            .unwrap_err()
            .to_string();
        assert!(e.contains("artemis-tables.toml"), "{e}");
    }

    #[test]
    fn repository_config_parses() {
        let path = concat!(env!("CARGO_MANIFEST_DIR"), "/../../config/safety.toml");
        SafetyConfig::from_file(path, false).unwrap();
        SafetyConfig::from_file(path, true).unwrap();
    }
}

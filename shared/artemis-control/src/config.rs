//! Controller configuration (`config/controller.toml`). Joints are named, never indexed.

use std::collections::BTreeMap;
use std::path::Path;

use artemis_joints::{JOINT_NAMES, N_JOINTS, joint_index};
use serde::Deserialize;

/// Errors reading the controller configuration; each names the file and the key.
#[derive(Debug, thiserror::Error)]
pub enum ConfigError {
    /// The file could not be read.
    #[error("cannot read {path}: {message}")]
    Io {
        /// File.
        path: String,
        /// OS message.
        message: String,
    },
    /// The TOML is malformed or has unknown keys.
    #[error("{path}: {message}")]
    Parse {
        /// File.
        path: String,
        /// Parser message (with line and column).
        message: String,
    },
    /// A value is out of range or names an unknown joint.
    #[error("{path}: {key}: {message}")]
    Invalid {
        /// File.
        path: String,
        /// Offending key.
        key: String,
        /// What is wrong.
        message: String,
    },
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct Gains {
    kp: f64,
    kd: f64,
}

fn yes() -> bool {
    true
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct StandFile {
    posture: BTreeMap<String, f64>,
    ramp_speed: f64,
    min_ramp_duration: f64,
    feedforward_blend: f64,
    #[serde(default = "yes")]
    gravity_compensation: bool,
    gains: BTreeMap<String, Gains>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct BalanceFile {
    auto: bool,
    settle_time: f64,
    handover_time: f64,
    wbc: String,
    integrator_leak: f64,
    max_tracking_error: f64,
    com_rate: f64,
    angle_rate: f64,
    foot_settle_time: f64,
    #[serde(default)]
    com_offset: [f64; 2],
    gains: BTreeMap<String, Gains>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct WbcFile {
    solver: artemis_wbc::SolverSettings,
    joint_limits: artemis_wbc::JointLimits,
    #[serde(default)]
    self_collision: Option<SelfCollisionFile>,
    balance: artemis_wbc::WbcParams,
    walk: artemis_wbc::WbcParams,
    run: artemis_wbc::WbcParams,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct SelfCollisionFile {
    activation: f64,
    min_distance: f64,
    kp: f64,
    kd: f64,
    slack_weight: f64,
    shapes: String,
    pairs: Vec<[String; 2]>,
    #[serde(default)]
    run_pairs: Option<Vec<[String; 2]>>,
}

/// The WBC's self-collision avoidance rows (`[self_collision]` in `wbc.toml`, every behaviour):
/// link pairs, by name, whose collision capsules the QP holds apart (artemis_wbc::collision).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct SelfCollisionConfig {
    /// Settings of the rows.
    pub avoidance: Option<artemis_wbc::collision::Avoidance>,
    /// Link pairs by name.
    pub pairs: Vec<(String, String)>,
    /// Which of `pairs` RUN holds (`run_pairs`, a subset; all when the key is absent).
    pub held_running: Vec<bool>,
    /// The `shapes` key as written (relative to `wbc.toml`'s folder).
    pub shapes_file: String,
    /// The shape file's text, read by [`ControllerConfig::from_text`]; empty until then.
    pub shapes_text: String,
    /// Where `shapes_text` came from (for errors).
    pub shapes_origin: String,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RunFile {
    lift_off_percentage: f64,
    lift_off_rate: f64,
    swing_time: f64,
    footstep: artemis_locomotion::footstep::FootstepConfig,
}

/// RUN parameters (`[run]` in `config/controller.toml`, WBC weights in `wbc.toml`'s `[run]`).
/// Everything else RUN uses is WALK's.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RunConfig {
    /// The lift-off percentage RUN uses until the operator sets one (Eq. 3.6).
    pub lift_off_percentage: f64,
    /// Slew rate of the lift-off percentage in force [1/s].
    pub lift_off_rate: f64,
    /// Swing time in RUN [s].
    pub swing_time: f64,
    /// Footstep planner in RUN (longer strides).
    pub footstep: artemis_locomotion::footstep::FootstepConfig,
    /// WBC weights and gains of the Running column (Tables 4.2, 4.3).
    pub wbc: artemis_wbc::WbcParams,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct WalkFile {
    min_balance_time: f64,
    start_shift: f64,
    start_shift_time: f64,
    stop_speed: f64,
    stop_margin: f64,
    settle_steps: u32,
    height_rate: f64,
    stride_velocity_gain: f64,
    max_velocity_correction: f64,
    early_touchdown_com_weight: f64,
    blocked_touchdown_phase: f64,
    blocked_touchdown_height: f64,
    step_time_adaptation: StepTimeAdaptation,
    #[serde(default)]
    posture: BTreeMap<String, f64>,
    commands: artemis_locomotion::commands::CommandConfig,
    gait: artemis_locomotion::gait::GaitConfig,
    footstep: artemis_locomotion::footstep::FootstepConfig,
    swing: artemis_locomotion::swing::SwingConfig,
    gains: BTreeMap<String, Gains>,
}

/// Step-time adaptation while walking (`[walk.step_time_adaptation]`): a swing whose footstep
/// the crossing bound (`min_width`) holds back by more than `inward` [m], past swing phase
/// `min_phase`, ends `remaining` [s] from then, so that the other foot, on the side the CoM
/// falls toward, lifts off sooner to catch it. Not in the dissertation, whose swing time is
/// fixed per gait.
#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct StepTimeAdaptation {
    /// On or off.
    pub enabled: bool,
    /// Inward hold-back of the footstep that ends a swing early [m].
    pub inward: f64,
    /// Earliest swing phase at which a swing is shortened.
    pub min_phase: f64,
    /// Swing time left after shortening [s].
    pub remaining: f64,
}

impl StepTimeAdaptation {
    fn validate(&self) -> Result<(), String> {
        if !(self.inward >= 0.0 && self.inward.is_finite()) {
            return Err(format!("inward {} must be finite and >= 0", self.inward));
        }
        if !(0.0..=1.0).contains(&self.min_phase) {
            return Err(format!("min_phase {} must be in [0, 1]", self.min_phase));
        }
        if !(self.remaining >= 0.05 && self.remaining.is_finite()) {
            return Err(format!(
                "remaining {} must be at least 0.05 s",
                self.remaining
            ));
        }
        Ok(())
    }
}

/// WALK parameters (`[walk]` in `config/controller.toml`, WBC weights in `wbc.toml`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct WalkConfig {
    /// BALANCE runs at least this long before WALK may start [s].
    pub min_balance_time: f64,
    /// Before the first lift-off the CoM moves this fraction of the way from the support
    /// centre toward the first stance foot, so the first step does not start with the CoM
    /// falling from a full half-width away.
    pub start_shift: f64,
    /// Duration of that weight shift [s].
    pub start_shift_time: f64,
    /// Stepping stops (on a BALANCE or STAND request) once the commanded and the estimated
    /// CoM speed are below this [m/s].
    pub stop_speed: f64,
    /// While stopping, each step lands this far beyond the capture point, toward the
    /// outside, and the gait stops at the first touchdown whose capture point lies inside the
    /// double support by half of it [m].
    pub stop_margin: f64,
    /// Steps in place, once slow, before the capture steps that stop the gait.
    pub settle_steps: u32,
    /// Rate limit of the nominal CoM height (height commands, ground changes) [m/s].
    pub height_rate: f64,
    /// Share of the stride-averaged velocity error added, per touchdown, to the velocity the
    /// footstep planner aims for (integral action on velocity).
    pub stride_velocity_gain: f64,
    /// Bound of that correction [m/s].
    pub max_velocity_correction: f64,
    /// Weight of the CoM x-y task in the double support that follows an early touchdown
    /// (walking), where the lateral reference is the pendulum about the foot that is still to
    /// lift off (0: the Walking column's weight, which lets the double support stop the sway).
    pub early_touchdown_com_weight: f64,
    /// Walking, a swing past this phase whose foot is held above its reference by more than
    /// `blocked_touchdown_height` [m] while the residual estimator sees a contact has touched
    /// down (a mid-sole landing on an edge, which neither force sensor feels).
    pub blocked_touchdown_phase: f64,
    /// See `blocked_touchdown_phase` [m].
    pub blocked_touchdown_height: f64,
    /// Walking swings that end early when their footstep is held back from crossing.
    pub step_time_adaptation: StepTimeAdaptation,
    /// Arm and head posture targets in WALK: the standing posture with `[walk] posture`'s
    /// overrides (arms held wider, clear of the swinging thighs).
    pub posture: [f64; N_JOINTS],
    /// Operator-command filter (Pseudocode 4 step 2).
    pub commands: artemis_locomotion::commands::CommandConfig,
    /// Gait (Eq. 3.6).
    pub gait: artemis_locomotion::gait::GaitConfig,
    /// Footstep planner.
    pub footstep: artemis_locomotion::footstep::FootstepConfig,
    /// Swing trajectory.
    pub swing: artemis_locomotion::swing::SwingConfig,
    /// Joint PD gains in WALK, canonical order.
    pub kp: [f64; N_JOINTS],
    /// See `kp`.
    pub kd: [f64; N_JOINTS],
    /// WBC weights and gains of the Walking column (Tables 4.2, 4.3).
    pub wbc: artemis_wbc::WbcParams,
}

/// BALANCE parameters (`[balance]` in `config/controller.toml`, WBC weights in `wbc.toml`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BalanceConfig {
    /// Hand over from STAND to BALANCE on its own once STAND has settled.
    pub auto: bool,
    /// Time STAND holds its posture after the ramp before BALANCE may start [s].
    pub settle_time: f64,
    /// Duration of the STAND → BALANCE blend of torques, gains and references [s].
    pub handover_time: f64,
    /// Rate at which the joint references leak toward the measurement [1/s].
    pub integrator_leak: f64,
    /// Largest distance of a joint reference from the measured joint [rad].
    pub max_tracking_error: f64,
    /// Rate limit of CoM target changes [m/s]: the move over the support on entry and
    /// height commands.
    pub com_rate: f64,
    /// Rate limit of body orientation set-point changes [rad/s].
    pub angle_rate: f64,
    /// For this long after entry the held stance points follow the measured ones [s]: a stop
    /// hands over on the touchdown of its last step, whose foot is still settling.
    pub foot_settle_time: f64,
    /// CoM target offset from the support centre, world x and y [m].
    pub com_offset: [f64; 2],
    /// Joint PD gains in BALANCE, canonical order.
    pub kp: [f64; N_JOINTS],
    /// See `kp`.
    pub kd: [f64; N_JOINTS],
    /// WBC weights and gains of the Balancing column (Tables 4.2, 4.3).
    pub wbc: artemis_wbc::WbcParams,
    /// Solver settings.
    pub solver: artemis_wbc::SolverSettings,
    /// The WBC's joint-limit rows (`[joint_limits]` in `wbc.toml`), every behaviour.
    pub joint_limits: artemis_wbc::JointLimits,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct File {
    urdf: String,
    actuators: String,
    auto_stand: bool,
    passive_mode: String,
    /// State estimation parameters, relative to this file's folder (optional).
    #[serde(default)]
    estimation: Option<String>,
    stand: StandFile,
    balance: BalanceFile,
    walk: WalkFile,
    run: RunFile,
    operator: crate::operator::SetpointLimits,
}

/// What PASSIVE commands.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum PassiveMode {
    /// Zero torque.
    Off,
    /// Joint damping.
    Damping,
}

/// Parsed and validated controller configuration.
#[derive(Debug, Clone, PartialEq)]
pub struct ControllerConfig {
    /// URDF path.
    pub urdf: String,
    /// Actuator table path.
    pub actuators: String,
    /// Request STAND at start-up; honoured once safety reports OK (see [`crate::Fsm`]).
    pub auto_stand: bool,
    /// What PASSIVE commands.
    pub passive_mode: PassiveMode,
    /// Standing posture [rad], canonical joint order.
    pub stand_posture: [f64; N_JOINTS],
    /// Ramp speed of the joint furthest from the posture [rad/s]; sets the ramp duration.
    pub ramp_speed: f64,
    /// Shortest ramp [s].
    pub min_ramp_duration: f64,
    /// Time over which the feed-forward torque blends in on entering STAND [s].
    pub feedforward_blend: f64,
    /// Add the gravity and contact compensation in STAND. Off for a robot whose feet carry no
    /// load (hanging on a bench, or actuator emulators without gravity), where it would only
    /// push the joints away from the posture.
    pub gravity_compensation: bool,
    /// Joint PD gains in STAND [N·m/rad], [N·m·s/rad], canonical order.
    pub kp: [f64; N_JOINTS],
    /// See `kp`.
    pub kd: [f64; N_JOINTS],
    /// State estimator parameters (`estimation = "estimation.toml"`, relative to the
    /// controller file; loaded by [`ControllerConfig::from_file`]). `None`: no estimator.
    pub estimation: Option<artemis_estimation::EstimationConfig>,
    /// The `estimation` key as written.
    pub estimation_file: Option<String>,
    /// BALANCE parameters.
    pub balance: BalanceConfig,
    /// WALK parameters.
    pub walk: WalkConfig,
    /// RUN parameters.
    pub run: RunConfig,
    /// Limits of the operator set-point.
    pub operator: crate::operator::SetpointLimits,
    /// The `balance.wbc` key as written (relative to the controller file).
    pub balance_wbc_file: String,
    /// Self-collision avoidance rows of the WBC (off when `wbc.toml` has no `[self_collision]`).
    pub self_collision: SelfCollisionConfig,
}

impl ControllerConfig {
    /// Reads and validates a configuration file.
    pub fn from_file(path: impl AsRef<Path>) -> Result<Self, ConfigError> {
        let path = path.as_ref();
        let p = path.display().to_string();
        let text = std::fs::read_to_string(path).map_err(|e| ConfigError::Io {
            path: p.clone(),
            message: e.to_string(),
        })?;
        Self::from_text(&text, &p, path.parent().unwrap_or(Path::new(".")))
    }

    /// [`ControllerConfig::from_file`] on text already read (`origin` names it in errors): the
    /// `balance.wbc` and `estimation` files are read from `dir`.
    pub fn from_text(text: &str, origin: &str, dir: &Path) -> Result<Self, ConfigError> {
        let p = origin.to_string();
        let mut c = Self::parse(text, &p)?;
        let wbc_path = dir.join(&c.balance_wbc_file);
        let wp = wbc_path.display().to_string();
        let wtext = std::fs::read_to_string(&wbc_path).map_err(|e| ConfigError::Io {
            path: wp.clone(),
            message: e.to_string(),
        })?;
        c.apply_wbc(&wtext, &wp)?;
        if c.self_collision.avoidance.is_some() {
            let sc = &mut c.self_collision;
            let path = wbc_path
                .parent()
                .unwrap_or(Path::new("."))
                .join(&sc.shapes_file);
            sc.shapes_origin = path.display().to_string();
            sc.shapes_text = std::fs::read_to_string(&path).map_err(|e| ConfigError::Invalid {
                path: wp.clone(),
                key: "self_collision.shapes".into(),
                message: format!("cannot read {}: {e}", path.display()),
            })?;
        }
        if let Some(rel) = &c.estimation_file {
            let est = artemis_estimation::EstimationConfig::load(dir.join(rel)).map_err(|e| {
                ConfigError::Invalid {
                    path: p.clone(),
                    key: "estimation".into(),
                    message: e.to_string(),
                }
            })?;
            c.estimation = Some(est);
        }
        Ok(c)
    }

    /// Parses and validates the whole-body controller file (`balance.wbc`: solver settings and
    /// joint-limit rows and the BALANCE, WALK and RUN weights) into this configuration; `origin` names it in errors.
    pub fn apply_wbc(&mut self, text: &str, origin: &str) -> Result<(), ConfigError> {
        let w: WbcFile = toml::from_str(text).map_err(|e| ConfigError::Parse {
            path: origin.into(),
            message: e.to_string(),
        })?;
        w.balance.validate().map_err(|m| ConfigError::Invalid {
            path: origin.into(),
            key: "balance".into(),
            message: m,
        })?;
        if !(w.solver.max_iter > 0
            && w.solver.time_limit.is_finite()
            && w.solver.time_limit >= 0.0
            && w.solver.tolerance > 0.0)
        {
            return Err(ConfigError::Invalid {
                path: origin.into(),
                key: "solver".into(),
                message: "max_iter > 0, time_limit >= 0 and tolerance > 0 are required".into(),
            });
        }
        w.joint_limits
            .validate()
            .map_err(|m| ConfigError::Invalid {
                path: origin.into(),
                key: "joint_limits".into(),
                message: m,
            })?;
        w.walk.validate().map_err(|m| ConfigError::Invalid {
            path: origin.into(),
            key: "walk".into(),
            message: m,
        })?;
        w.run.validate().map_err(|m| ConfigError::Invalid {
            path: origin.into(),
            key: "run".into(),
            message: m,
        })?;
        self.balance.wbc = w.balance;
        self.walk.wbc = w.walk;
        self.run.wbc = w.run;
        self.balance.solver = w.solver;
        self.balance.joint_limits = w.joint_limits;
        self.self_collision = match w.self_collision {
            None => SelfCollisionConfig::default(),
            Some(f) => {
                let avoidance = artemis_wbc::collision::Avoidance {
                    activation: f.activation,
                    min_distance: f.min_distance,
                    kp: f.kp,
                    kd: f.kd,
                    slack_weight: f.slack_weight,
                };
                let invalid = |message: String| ConfigError::Invalid {
                    path: origin.into(),
                    key: "self_collision".into(),
                    message,
                };
                avoidance.validate().map_err(invalid)?;
                if f.pairs.len() > artemis_wbc::collision::MAX_PAIRS {
                    return Err(invalid(format!(
                        "{} pairs, at most {}",
                        f.pairs.len(),
                        artemis_wbc::collision::MAX_PAIRS
                    )));
                }
                if let Some([a, _]) = f.pairs.iter().find(|[a, b]| a == b) {
                    return Err(invalid(format!("pair ({a:?}, {a:?}) names one link twice")));
                }
                let same = |p: &[String; 2], q: &[String; 2]| {
                    (p[0] == q[0] && p[1] == q[1]) || (p[0] == q[1] && p[1] == q[0])
                };
                let held_running = match &f.run_pairs {
                    None => vec![true; f.pairs.len()],
                    Some(run) => {
                        if let Some([a, b]) =
                            run.iter().find(|r| !f.pairs.iter().any(|p| same(p, r)))
                        {
                            return Err(invalid(format!(
                                "run_pairs ({a:?}, {b:?}) is not one of `pairs`"
                            )));
                        }
                        f.pairs
                            .iter()
                            .map(|p| run.iter().any(|r| same(p, r)))
                            .collect()
                    }
                };
                SelfCollisionConfig {
                    avoidance: Some(avoidance),
                    held_running,
                    pairs: f.pairs.into_iter().map(|[a, b]| (a, b)).collect(),
                    shapes_file: f.shapes,
                    shapes_text: String::new(),
                    shapes_origin: String::new(),
                }
            }
        };
        Ok(())
    }

    /// Parses and validates configuration text; `origin` names it in errors.
    pub fn parse(text: &str, origin: &str) -> Result<Self, ConfigError> {
        let f: File = toml::from_str(text).map_err(|e| ConfigError::Parse {
            path: origin.into(),
            message: e.to_string(),
        })?;
        let invalid = |key: String, message: String| ConfigError::Invalid {
            path: origin.into(),
            key,
            message,
        };
        let passive_mode = match f.passive_mode.as_str() {
            "off" => PassiveMode::Off,
            "damping" => PassiveMode::Damping,
            other => {
                return Err(invalid(
                    "passive_mode".into(),
                    format!("`{other}`: expected \"off\" or \"damping\""),
                ));
            }
        };
        let mut stand_posture = [0.0; N_JOINTS];
        for (name, v) in &f.stand.posture {
            let i = joint_index(name)
                .ok_or_else(|| invalid(format!("stand.posture.{name}"), "unknown joint".into()))?;
            if !v.is_finite() {
                return Err(invalid(
                    format!("stand.posture.{name}"),
                    "not finite".into(),
                ));
            }
            stand_posture[i] = *v;
        }
        let (kp, kd) = parse_gains(&f.stand.gains, "stand.gains", &invalid)?;
        let (bkp, bkd) = parse_gains(&f.balance.gains, "balance.gains", &invalid)?;
        let (wkp, wkd) = parse_gains(&f.walk.gains, "walk.gains", &invalid)?;
        let w = &f.walk;
        let mut walk_posture = stand_posture;
        for (name, v) in &w.posture {
            let i = joint_index(name)
                .ok_or_else(|| invalid(format!("walk.posture.{name}"), "unknown joint".into()))?;
            if !v.is_finite() {
                return Err(invalid(format!("walk.posture.{name}"), "not finite".into()));
            }
            walk_posture[i] = *v;
        }
        for (key, v) in [
            ("walk.min_balance_time", w.min_balance_time),
            ("walk.start_shift_time", w.start_shift_time),
            ("walk.stop_speed", w.stop_speed),
            ("walk.height_rate", w.height_rate),
        ] {
            if !(v > 0.0 && v.is_finite()) {
                return Err(invalid(key.into(), format!("{v} must be > 0")));
            }
        }
        for (key, v) in [
            (
                "walk.early_touchdown_com_weight",
                w.early_touchdown_com_weight,
            ),
            ("walk.blocked_touchdown_height", w.blocked_touchdown_height),
        ] {
            if !(v >= 0.0 && v.is_finite()) {
                return Err(invalid(key.into(), format!("{v} must be finite and >= 0")));
            }
        }
        w.step_time_adaptation
            .validate()
            .map_err(|m| invalid("walk.step_time_adaptation".into(), m))?;
        if !(0.0..=1.0).contains(&w.blocked_touchdown_phase) {
            return Err(invalid(
                "walk.blocked_touchdown_phase".into(),
                format!(
                    "{} must be a swing phase in [0, 1]",
                    w.blocked_touchdown_phase
                ),
            ));
        }
        if !(0.0..=1.0).contains(&w.stride_velocity_gain) {
            return Err(invalid(
                "walk.stride_velocity_gain".into(),
                format!("{} must be in [0, 1]", w.stride_velocity_gain),
            ));
        }
        if !(w.max_velocity_correction.is_finite()
            && (0.0..=1.0).contains(&w.max_velocity_correction))
        {
            return Err(invalid(
                "walk.max_velocity_correction".into(),
                format!("{} must be in [0, 1] m/s", w.max_velocity_correction),
            ));
        }
        if !(0.0..=1.0).contains(&w.start_shift) {
            return Err(invalid(
                "walk.start_shift".into(),
                format!("{} must be in [0, 1]", w.start_shift),
            ));
        }
        if !(w.stop_margin.is_finite() && (0.0..0.2).contains(&w.stop_margin)) {
            return Err(invalid(
                "walk.stop_margin".into(),
                format!("{} must be in [0, 0.2) m", w.stop_margin),
            ));
        }
        w.commands
            .validate()
            .map_err(|m| invalid("walk.commands".into(), m))?;
        w.gait
            .validate()
            .map_err(|m| invalid("walk.gait".into(), m))?;
        w.footstep
            .validate()
            .map_err(|m| invalid("walk.footstep".into(), m))?;
        w.swing
            .validate()
            .map_err(|m| invalid("walk.swing".into(), m))?;
        let r = &f.run;
        let lop = f.operator.lift_off_percentage;
        if !(r.lift_off_percentage >= lop[0] && r.lift_off_percentage <= lop[1]) {
            return Err(invalid(
                "run.lift_off_percentage".into(),
                format!(
                    "{} must lie in the operator range [{}, {}]",
                    r.lift_off_percentage, lop[0], lop[1]
                ),
            ));
        }
        if !(r.lift_off_rate > 0.0 && r.lift_off_rate.is_finite()) {
            return Err(invalid(
                "run.lift_off_rate".into(),
                format!("{} must be > 0", r.lift_off_rate),
            ));
        }
        artemis_locomotion::gait::GaitConfig {
            swing_time: r.swing_time,
            ..w.gait
        }
        .validate()
        .map_err(|m| invalid("run.swing_time".into(), m))?;
        r.footstep
            .validate()
            .map_err(|m| invalid("run.footstep".into(), m))?;
        f.operator
            .validate()
            .map_err(|m| invalid("operator".into(), m))?;
        let b = &f.balance;
        for (key, v) in [
            ("balance.settle_time", b.settle_time),
            ("balance.handover_time", b.handover_time),
            ("balance.integrator_leak", b.integrator_leak),
            ("balance.max_tracking_error", b.max_tracking_error),
            ("balance.com_rate", b.com_rate),
            ("balance.angle_rate", b.angle_rate),
            ("balance.foot_settle_time", b.foot_settle_time),
        ] {
            if !(v > 0.0 && v.is_finite()) {
                return Err(invalid(key.into(), format!("{v} must be > 0")));
            }
        }
        if !b.com_offset.iter().all(|x| x.is_finite() && x.abs() < 0.1) {
            return Err(invalid(
                "balance.com_offset".into(),
                "must be finite and within 0.1 m".into(),
            ));
        }
        for (key, v) in [
            ("stand.ramp_speed", f.stand.ramp_speed),
            ("stand.min_ramp_duration", f.stand.min_ramp_duration),
            ("stand.feedforward_blend", f.stand.feedforward_blend),
        ] {
            if !(v > 0.0 && v.is_finite()) {
                return Err(invalid(key.into(), format!("{v} must be > 0")));
            }
        }
        Ok(ControllerConfig {
            urdf: f.urdf,
            actuators: f.actuators,
            auto_stand: f.auto_stand,
            passive_mode,
            stand_posture,
            ramp_speed: f.stand.ramp_speed,
            min_ramp_duration: f.stand.min_ramp_duration,
            feedforward_blend: f.stand.feedforward_blend,
            gravity_compensation: f.stand.gravity_compensation,
            kp,
            kd,
            estimation: None,
            estimation_file: f.estimation,
            balance_wbc_file: f.balance.wbc.clone(),
            self_collision: SelfCollisionConfig::default(),
            balance: BalanceConfig {
                auto: f.balance.auto,
                settle_time: f.balance.settle_time,
                handover_time: f.balance.handover_time,
                integrator_leak: f.balance.integrator_leak,
                max_tracking_error: f.balance.max_tracking_error,
                com_rate: f.balance.com_rate,
                angle_rate: f.balance.angle_rate,
                foot_settle_time: f.balance.foot_settle_time,
                com_offset: f.balance.com_offset,
                kp: bkp,
                kd: bkd,
                wbc: artemis_wbc::WbcParams::balancing(),
                solver: artemis_wbc::SolverSettings::default(),
                joint_limits: artemis_wbc::JointLimits::default(),
            },
            walk: WalkConfig {
                min_balance_time: w.min_balance_time,
                start_shift: w.start_shift,
                start_shift_time: w.start_shift_time,
                stop_speed: w.stop_speed,
                stop_margin: w.stop_margin,
                settle_steps: w.settle_steps,
                height_rate: w.height_rate,
                stride_velocity_gain: w.stride_velocity_gain,
                max_velocity_correction: w.max_velocity_correction,
                early_touchdown_com_weight: w.early_touchdown_com_weight,
                blocked_touchdown_phase: w.blocked_touchdown_phase,
                blocked_touchdown_height: w.blocked_touchdown_height,
                step_time_adaptation: w.step_time_adaptation,
                posture: walk_posture,
                commands: w.commands,
                gait: w.gait,
                footstep: w.footstep,
                swing: w.swing,
                kp: wkp,
                kd: wkd,
                wbc: artemis_wbc::WbcParams::walking(),
            },
            run: RunConfig {
                lift_off_percentage: r.lift_off_percentage,
                lift_off_rate: r.lift_off_rate,
                swing_time: r.swing_time,
                footstep: r.footstep,
                wbc: artemis_wbc::WbcParams::running(),
            },
            operator: f.operator,
        })
    }
}

type Invalid<'a> = dyn Fn(String, String) -> ConfigError + 'a;

/// Joint PD gains by joint name or by group: a key is a joint name or a suffix shared by
/// joints ("hip_pitch" covers both legs); a joint's own name wins over a group.
fn parse_gains(
    gains: &BTreeMap<String, Gains>,
    section: &str,
    invalid: &Invalid,
) -> Result<([f64; N_JOINTS], [f64; N_JOINTS]), ConfigError> {
    let mut kp = [f64::NAN; N_JOINTS];
    let mut kd = [f64::NAN; N_JOINTS];
    for (key, g) in gains {
        if !(g.kp >= 0.0 && g.kd >= 0.0 && g.kp.is_finite() && g.kd.is_finite()) {
            return Err(invalid(
                format!("{section}.{key}"),
                "kp and kd must be finite and >= 0".into(),
            ));
        }
        let matches: Vec<usize> = (0..N_JOINTS)
            .filter(|&i| JOINT_NAMES[i] == key || JOINT_NAMES[i].ends_with(&format!("_{key}")))
            .collect();
        if matches.is_empty() {
            return Err(invalid(
                format!("{section}.{key}"),
                "matches no joint".into(),
            ));
        }
        for i in matches {
            if JOINT_NAMES[i] == key || kp[i].is_nan() {
                kp[i] = g.kp;
                kd[i] = g.kd;
            }
        }
    }
    if let Some(i) = (0..N_JOINTS).find(|&i| kp[i].is_nan()) {
        return Err(invalid(
            section.into(),
            format!("no gains for joint `{}`", JOINT_NAMES[i]),
        ));
    }
    Ok((kp, kd))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn repo(p: &str) -> std::path::PathBuf {
        Path::new(env!("CARGO_MANIFEST_DIR")).join("../..").join(p)
    }

    #[test]
    fn shipped_config_loads_balance_operator_and_wbc_tables() {
        let c = ControllerConfig::from_file(repo("config/controller.toml")).unwrap();
        // Table 4.2-4.3's Balancing column, but for the CoM x-y weight (wbc.toml says why).
        let mut table = artemis_wbc::WbcParams::balancing();
        table.com.weight = [100.0; 3];
        assert_eq!(c.balance.wbc, table);
        assert!(c.balance.kp.iter().all(|k| *k > 0.0));
        // The Running column, but for the swing foot's x-y gains (wbc.toml says why).
        let mut table = artemis_wbc::WbcParams::running();
        table.swing_foot_position.kp[..2].copy_from_slice(&[1500.0; 2]);
        table.swing_foot_position.kd[..2].copy_from_slice(&[5.0; 2]);
        assert_eq!(c.run.wbc, table);
        assert_eq!((c.run.swing_time, c.run.lift_off_percentage), (0.4, 0.7));
        assert!(c.operator.com_height[0] < c.operator.com_height[1]);
        assert_eq!(c.balance.joint_limits, artemis_wbc::JointLimits::default());
    }

    #[test]
    fn bad_blind_walking_values_name_their_key() {
        let text = std::fs::read_to_string(repo("config/controller.toml")).unwrap();
        for (from, to, key) in [
            (
                "early_touchdown_com_weight = 300.0",
                "early_touchdown_com_weight = -1.0",
                "walk.early_touchdown_com_weight",
            ),
            (
                "blocked_touchdown_phase = 0.85",
                "blocked_touchdown_phase = 1.5",
                "walk.blocked_touchdown_phase",
            ),
            (
                "remaining = 0.12",
                "remaining = 0.01",
                "walk.step_time_adaptation",
            ),
            (
                "min_phase = 0.4",
                "min_phase = nan",
                "walk.step_time_adaptation",
            ),
            (
                "blocked_touchdown_height = 0.003",
                "blocked_touchdown_height = nan",
                "walk.blocked_touchdown_height",
            ),
        ] {
            assert!(
                text.contains(from),
                "config/controller.toml has no {from:?}"
            );
            let e = ControllerConfig::parse(&text.replace(from, to), "c.toml")
                .unwrap_err()
                .to_string();
            assert!(e.contains(key), "{e}");
        }
    }

    #[test]
    fn bad_balance_and_operator_values_name_their_key() {
        let text = std::fs::read_to_string(repo("config/controller.toml")).unwrap();
        let bad = text.replace("com_rate = 0.05", "com_rate = -1.0");
        let e = ControllerConfig::parse(&bad, "c.toml")
            .unwrap_err()
            .to_string();
        assert!(e.contains("balance.com_rate"), "{e}");
        let bad = text.replace("com_height = [0.70, 0.86]", "com_height = [0.9, 0.7]");
        let e = ControllerConfig::parse(&bad, "c.toml")
            .unwrap_err()
            .to_string();
        assert!(e.contains("operator") && e.contains("com_height"), "{e}");
        let bad = text.replace("knee_pitch = { kp = 60.0, kd = 2.0 }", "");
        let e = ControllerConfig::parse(&bad, "c.toml")
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("balance.gains") && e.contains("knee_pitch"),
            "{e}"
        );
        // The WBC file is checked too.
        let dir = std::env::temp_dir().join(format!("artemis-cfg-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let wbc = std::fs::read_to_string(repo("config/wbc.toml")).unwrap();
        std::fs::write(
            dir.join("wbc.toml"),
            wbc.replace("friction = 0.7", "friction = -0.7"),
        )
        .unwrap();
        let est = repo("config/estimation.toml").display().to_string();
        std::fs::write(
            dir.join("controller.toml"),
            text.replace("\"estimation.toml\"", &format!("\"{est}\"")),
        )
        .unwrap();
        let e = ControllerConfig::from_file(dir.join("controller.toml"))
            .unwrap_err()
            .to_string();
        assert!(e.contains("wbc.toml") && e.contains("friction"), "{e}");
        std::fs::write(
            dir.join("wbc.toml"),
            wbc.replace("horizon = 0.05", "horizon = -0.05"),
        )
        .unwrap();
        let e = ControllerConfig::from_file(dir.join("controller.toml"))
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("wbc.toml") && e.contains("joint_limits.horizon"),
            "{e}"
        );
        // Self-collision rows: bad settings and pairs by key, and a shape file that is not there.
        let mut c = ControllerConfig::parse(&text, "c.toml").unwrap();
        for (from, to, want) in [
            (
                "min_distance = ",
                "min_distance = 1.0 #",
                "below activation",
            ),
            ("\nkd = ", "\nkd = -1.0 #", "self_collision.kd"),
            (
                "[\"left_femur\", \"left_fore_arm\"]",
                "[\"left_femur\", \"left_femur\"]",
                "names one link twice",
            ),
            (
                "\npairs = [",
                "\npairs = [[\"a\", \"b\"], [\"a\", \"b\"], [\"a\", \"b\"], [\"a\", \"b\"],",
                "at most 6",
            ),
            (
                "\nrun_pairs = [",
                "\nrun_pairs = [[\"left_tibia\", \"right_tibia\"], ",
                "run_pairs (\"left_tibia\", \"right_tibia\") is not one of `pairs`",
            ),
        ] {
            assert!(wbc.contains(from), "{from}");
            let e = c
                .apply_wbc(&wbc.replace(from, to), "w.toml")
                .unwrap_err()
                .to_string();
            assert!(e.contains("w.toml") && e.contains(want), "{from}: {e}");
        }
        std::fs::write(dir.join("wbc.toml"), &wbc).unwrap();
        let e = ControllerConfig::from_file(dir.join("controller.toml"))
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("self_collision.shapes") && e.contains("artemis-collision.toml"),
            "{e}"
        );
        let _ = std::fs::remove_dir_all(dir);
    }
}

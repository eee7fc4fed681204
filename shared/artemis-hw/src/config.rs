//! `config/hw.toml`: serial ports, chain layout, per-joint actuator mapping, staleness limits
//! and the IMU port. Joints are named, never indexed, and mapped onto the canonical order of
//! `artemis-joints`. Every mistake is reported with the field it is in.

use std::collections::BTreeMap;

use artemis_joints::{JOINT_NAMES, N_JOINTS, joint_index};
use bear::BusConfig;
use bear::impedance::{ActuatorMap, gear_ratio};
use serde::Deserialize;

/// Which chain a joint or sensor sits on.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum ChainId {
    /// Legs and foot contact sensors.
    Lower,
    /// Arms and neck.
    Upper,
}

impl ChainId {
    /// Both chains.
    pub const ALL: [ChainId; 2] = [ChainId::Lower, ChainId::Upper];
    /// Name for messages.
    pub fn name(self) -> &'static str {
        match self {
            ChainId::Lower => "lower",
            ChainId::Upper => "upper",
        }
    }
}

/// One serial chain.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ChainConfig {
    /// Serial device (e.g. `/dev/ttyUSB0`, better a udev `by-id` path).
    pub port: String,
}

/// One joint's actuator.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct JointConfig {
    /// Canonical joint name (`artemis-joints`).
    pub name: String,
    /// Chain it is wired to.
    pub chain: ChainId,
    /// BEAR ID.
    pub id: u8,
    /// +1 or -1.
    #[serde(default = "one")]
    pub direction: f64,
    /// Joint angle when the rotor reads 0, rad.
    #[serde(default)]
    pub zero_offset: f64,
    /// Gear ratio; defaults to Dissertation Table 2.1 for the joint's name.
    pub gear_ratio: Option<f64>,
    /// Torque constant, Nm/A (defaults to `[actuator] torque_constant`).
    pub torque_constant: Option<f64>,
    /// Current limit, A (defaults to `[actuator] max_current`).
    pub max_current: Option<f64>,
}

fn one() -> f64 {
    1.0
}

/// Defaults shared by every actuator.
#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ActuatorDefaults {
    /// Torque constant k_t, Nm/A at the rotor. UNCONFIRMED for ARTEMIS's BEARs: set it from
    /// the actuator data sheet.
    pub torque_constant: f64,
    /// Current limit, A.
    pub max_current: f64,
    /// Joint-side stiffness the mode-3 force gains are configured for at bring-up, Nm/rad.
    /// Commands with other gains get the difference applied on the host.
    pub device_kp: f64,
    /// Joint-side damping configured at bring-up, Nm s/rad.
    pub device_kd: f64,
    /// Raw watchdog_timeout register value written at bring-up (0: leave the actuator's own).
    /// The unit is UNCONFIRMED (the emulator takes ms); with it set, an actuator whose host goes
    /// silent damps on its own.
    pub watchdog_timeout: u32,
}

impl Default for ActuatorDefaults {
    fn default() -> Self {
        ActuatorDefaults {
            torque_constant: 0.1,
            max_current: 30.0,
            device_kp: 0.0,
            device_kd: 0.0,
            watchdog_timeout: 0,
        }
    }
}

/// A foot contact board on the lower chain: toe force in present_position, heel force in
/// present_velocity.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ContactSensorConfig {
    /// `left` or `right`.
    pub foot: String,
    /// BEAR-protocol ID.
    pub id: u8,
    /// Newtons per register unit.
    #[serde(default = "one")]
    pub scale: f64,
}

/// Last line of defence.
#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct DefenceConfig {
    /// A command older than this many ticks (our JointState seq − its source_seq) → damping.
    pub command_stale_ticks: u64,
    /// A safety status older than this many ticks → damping.
    pub safety_stale_ticks: u64,
    /// Require a safety heartbeat at all (true on the robot).
    pub require_safety: bool,
    /// After this many consecutive cycles without a valid reply from an actuator, damp all.
    pub max_missed_cycles: u32,
}

impl Default for DefenceConfig {
    fn default() -> Self {
        DefenceConfig {
            command_stale_ticks: 20,
            safety_stale_ticks: 20,
            require_safety: true,
            max_missed_cycles: 10,
        }
    }
}

impl From<DefenceConfig> for artemis_guard::Thresholds {
    fn from(d: DefenceConfig) -> Self {
        artemis_guard::Thresholds {
            command_stale_ticks: d.command_stale_ticks,
            safety_stale_ticks: d.safety_stale_ticks,
            require_safety: d.require_safety,
        }
    }
}

/// IMU settings.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ImuConfig {
    /// Serial device of the CV7.
    pub port: String,
    /// UART baud (ignored over USB).
    #[serde(default = "default_imu_baud")]
    pub baud: u32,
    /// Filter stream rate, Hz (Section 3.1.1: 500).
    #[serde(default = "default_imu_rate")]
    pub rate_hz: u16,
    /// No sample for this long → stale: stop publishing and say so.
    #[serde(default = "default_imu_stale")]
    pub stale_ms: u64,
}

fn default_imu_baud() -> u32 {
    115_200
}
fn default_imu_rate() -> u16 {
    500
}
fn default_imu_stale() -> u64 {
    20
}

/// The raw file.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawConfig {
    #[serde(default)]
    bus: BusConfig,
    #[serde(default)]
    actuator: ActuatorDefaults,
    #[serde(default)]
    defence: DefenceConfig,
    chains: BTreeMap<ChainId, ChainConfig>,
    joint: Vec<JointConfig>,
    #[serde(default)]
    contact_sensor: Vec<ContactSensorConfig>,
    imu: Option<ImuConfig>,
    #[serde(default)]
    realtime: crate::rt::RealtimeConfig,
}

/// A joint resolved against the canonical order.
#[derive(Debug, Clone, PartialEq)]
pub struct ResolvedJoint {
    /// Canonical index.
    pub index: usize,
    /// Chain.
    pub chain: ChainId,
    /// BEAR ID.
    pub id: u8,
    /// Mapping.
    pub map: ActuatorMap,
}

/// A validated configuration.
#[derive(Debug, Clone, PartialEq)]
pub struct HwConfig {
    /// Bus timing.
    pub bus: BusConfig,
    /// Actuator defaults (device gains).
    pub actuator: ActuatorDefaults,
    /// Defence limits.
    pub defence: DefenceConfig,
    /// Ports per chain.
    pub chains: BTreeMap<ChainId, ChainConfig>,
    /// Joints in canonical order (`joints[i].index == i`).
    pub joints: Vec<ResolvedJoint>,
    /// Contact sensors `(foot index, id, scale)`.
    pub contact_sensors: Vec<(usize, u8, f64)>,
    /// IMU.
    pub imu: Option<ImuConfig>,
    /// Real-time settings.
    pub realtime: crate::rt::RealtimeConfig,
}

/// A configuration error, naming the field.
#[derive(Debug, thiserror::Error)]
pub enum ConfigError {
    /// File unreadable.
    #[error("cannot read hardware config {path}: {source}")]
    Read {
        /// Path.
        path: String,
        /// Cause.
        source: std::io::Error,
    },
    /// TOML or schema error.
    #[error("hardware config {path}: {detail}")]
    Parse {
        /// Path.
        path: String,
        /// toml's message (with line and column).
        detail: String,
    },
    /// A semantic error.
    #[error("hardware config {path}: {field}: {detail}")]
    Invalid {
        /// Path.
        path: String,
        /// Field.
        field: String,
        /// What is wrong.
        detail: String,
    },
}

impl HwConfig {
    /// Read and validate `path`.
    pub fn load(path: &str) -> Result<HwConfig, ConfigError> {
        let text = std::fs::read_to_string(path).map_err(|source| ConfigError::Read {
            path: path.into(),
            source,
        })?;
        Self::parse(&text, path)
    }

    /// Parse and validate `text` (`path` is only used in messages).
    pub fn parse(text: &str, path: &str) -> Result<HwConfig, ConfigError> {
        let raw: RawConfig = toml::from_str(text).map_err(|e| ConfigError::Parse {
            path: path.into(),
            detail: e.to_string(),
        })?;
        let bad = |field: String, detail: String| ConfigError::Invalid {
            path: path.into(),
            field,
            detail,
        };
        if raw.bus.baud == 0 {
            return Err(bad("bus.baud".into(), "must be positive".into()));
        }
        // The device gains are programmed into every actuator at bring-up: NaN or a negative
        // value would be written as is.
        for (key, v) in [
            ("actuator.device_kp", raw.actuator.device_kp),
            ("actuator.device_kd", raw.actuator.device_kd),
        ] {
            if !(v.is_finite() && v >= 0.0) {
                return Err(bad(key.into(), format!("{v} must be finite and >= 0")));
            }
        }
        for (key, v) in [
            ("actuator.torque_constant", raw.actuator.torque_constant),
            ("actuator.max_current", raw.actuator.max_current),
        ] {
            if !(v.is_finite() && v > 0.0) {
                return Err(bad(key.into(), format!("{v} must be finite and > 0")));
            }
        }
        let mut slots: Vec<Option<ResolvedJoint>> = vec![None; N_JOINTS];
        let mut ids: BTreeMap<(ChainId, u8), String> = BTreeMap::new();
        for (k, j) in raw.joint.iter().enumerate() {
            let field = |f: &str| format!("joint[{k}] ({}).{f}", j.name);
            let Some(index) = joint_index(&j.name) else {
                return Err(bad(
                    field("name"),
                    format!("unknown joint; expected one of {}", JOINT_NAMES.join(", ")),
                ));
            };
            if slots[index].is_some() {
                return Err(bad(field("name"), "joint listed twice".into()));
            }
            if !raw.chains.contains_key(&j.chain) {
                return Err(bad(
                    field("chain"),
                    format!(
                        "chain '{}' has no [chains.{}] port",
                        j.chain.name(),
                        j.chain.name()
                    ),
                ));
            }
            if j.id >= 0xFE {
                return Err(bad(
                    field("id"),
                    format!("{} is not a unicast BEAR ID", j.id),
                ));
            }
            if let Some(other) = ids.insert((j.chain, j.id), j.name.clone()) {
                return Err(bad(
                    field("id"),
                    format!(
                        "ID {} already used by {other} on chain {}",
                        j.id,
                        j.chain.name()
                    ),
                ));
            }
            let map = ActuatorMap {
                gear_ratio: j
                    .gear_ratio
                    .or_else(|| gear_ratio::for_joint(&j.name))
                    .unwrap_or(0.0),
                direction: j.direction,
                zero_offset: j.zero_offset,
                torque_constant: j.torque_constant.unwrap_or(raw.actuator.torque_constant),
                max_current: j.max_current.unwrap_or(raw.actuator.max_current),
            };
            map.validate()
                .map_err(|e| bad(field("mapping"), e.to_string()))?;
            slots[index] = Some(ResolvedJoint {
                index,
                chain: j.chain,
                id: j.id,
                map,
            });
        }
        let missing: Vec<&str> = (0..N_JOINTS)
            .filter(|&i| slots[i].is_none())
            .map(|i| JOINT_NAMES[i])
            .collect();
        if !missing.is_empty() {
            return Err(bad(
                "joint".into(),
                format!("missing joints: {}", missing.join(", ")),
            ));
        }
        let mut contact_sensors = Vec::new();
        for (k, s) in raw.contact_sensor.iter().enumerate() {
            let field = |f: &str| format!("contact_sensor[{k}].{f}");
            let foot = match s.foot.as_str() {
                "left" => 0,
                "right" => 1,
                other => {
                    return Err(bad(
                        field("foot"),
                        format!("'{other}' is not left or right"),
                    ));
                }
            };
            if contact_sensors.iter().any(|(f, _, _)| *f == foot) {
                return Err(bad(field("foot"), format!("{} foot listed twice", s.foot)));
            }
            if let Some(other) =
                ids.insert((ChainId::Lower, s.id), format!("{} contact sensor", s.foot))
            {
                return Err(bad(
                    field("id"),
                    format!("ID {} already used by {other}", s.id),
                ));
            }
            if !s.scale.is_finite() {
                return Err(bad(field("scale"), "must be finite".into()));
            }
            contact_sensors.push((foot, s.id, s.scale));
        }
        if !contact_sensors.is_empty() && !raw.chains.contains_key(&ChainId::Lower) {
            return Err(bad(
                "chains.lower".into(),
                "contact sensors need the lower chain".into(),
            ));
        }
        let ports: Vec<&String> = raw.chains.values().map(|c| &c.port).collect();
        if ports.len() == 2 && ports[0] == ports[1] {
            return Err(bad(
                "chains".into(),
                format!("both chains use port {}", ports[0]),
            ));
        }
        if !(0..=99).contains(&raw.realtime.priority) {
            return Err(bad(
                "realtime.priority".into(),
                "must be 0 (off) to 99".into(),
            ));
        }
        if let Some(imu) = &raw.imu
            && (imu.rate_hz == 0 || imu.stale_ms == 0)
        {
            return Err(bad(
                "imu".into(),
                "rate_hz and stale_ms must be positive".into(),
            ));
        }
        Ok(HwConfig {
            bus: raw.bus,
            actuator: raw.actuator,
            defence: raw.defence,
            chains: raw.chains,
            joints: slots.into_iter().flatten().collect(),
            contact_sensors,
            imu: raw.imu,
            realtime: raw.realtime,
        })
    }

    /// Joints on `chain`, in canonical order.
    pub fn chain_joints(&self, chain: ChainId) -> impl Iterator<Item = &ResolvedJoint> {
        self.joints.iter().filter(move |j| j.chain == chain)
    }
}

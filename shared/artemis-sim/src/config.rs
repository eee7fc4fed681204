//! `config/sim.toml`: timing, last-line-of-defence thresholds, damping gain, IMU noise.

use std::path::Path;

use serde::Deserialize;

use crate::imu_noise::Cv7NoiseParams;

/// How the sim paces itself.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum SimMode {
    /// One physics step per millisecond of wall-clock time; applies the latest command.
    RealTime,
    /// Tick by tick with the controller and safety, as fast as they answer (Section 3.1.2).
    Lockstep,
}

/// The sim process configuration. Every field has a default; a TOML file overrides any subset.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SimConfig {
    /// MJCF model, relative to the working directory.
    pub model: String,
    /// Terrain scene: a name (`config/scenes/NAME.toml`, beside this file) or a file path
    /// ([`crate::scene`]). `flat` is the model's floor alone.
    pub scene: String,
    /// Pacing mode.
    pub mode: SimMode,
    /// Stop after this many ticks (0 = run until SIGINT/SIGTERM).
    pub max_ticks: u64,
    /// Start from this MJCF keyframe (e.g. `stand`); empty = use `initial_posture` and
    /// `initial_base_height` instead.
    pub keyframe: String,
    /// Initial joint positions by name (rad); joints not listed start at 0.
    pub initial_posture: Vec<(String, f64)>,
    /// Initial base height (m) of the free joint.
    pub initial_base_height: f64,
    /// Hold the robot in its initial state (a gantry) until the first tick on which a
    /// `Command`-mode command is applied, so it does not collapse before the controller runs.
    pub hold_until_command: bool,
    /// Lockstep handshake.
    pub lockstep: LockstepConfig,
    /// Last line of defence.
    pub defence: DefenceConfig,
    /// IMU noise (3DM-CV7-AHRS).
    pub imu: ImuConfig,
    /// Robot links collide with each other (except adjacent links and the Appendix A pairs
    /// the model excludes); `false` lets limbs pass through each other (benchmarks, tests).
    pub self_collision: bool,
    /// The gantry holding the pelvis.
    pub gantry: crate::gantry::GantryConfig,
}

/// Lockstep handshake settings.
#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct LockstepConfig {
    /// Wall-clock time (ms) the sim waits per tick for the controller's command and safety's
    /// status for that tick before it advances with what it has.
    pub wait_ms: f64,
    /// After this many consecutive missed ticks a peer is no longer waited for, until it
    /// publishes again (so a dead controller does not make every tick cost `wait_ms`).
    pub max_consecutive_misses: u32,
    /// Wall-clock time (ms) a peer that has never published is waited for at start-up, once.
    pub startup_wait_ms: f64,
}

/// Last-line-of-defence settings (DEVELOPERS.md: the sim/hardware process damps on its own).
#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct DefenceConfig {
    /// Damping gain of damping mode and of the fallback, N·m·s/rad (all joints).
    pub damping_kd: f64,
    /// A command older than this many ticks (tick − `source_seq`) is stale → damping.
    pub command_stale_ticks: u64,
    /// A safety status older than this many ticks (tick − its `tick`) is stale → damping.
    pub safety_stale_ticks: u64,
    /// Require a safety status at all. `false` lets the sim run a controller without the safety
    /// process (bring-up only); the default is `true`.
    pub require_safety: bool,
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
#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ImuConfig {
    /// Publish every `decimation` ticks (2 → 500 Hz, Section 3.1.2).
    pub decimation: u64,
    /// Seed of the noise generator (runs are reproducible).
    pub seed: u64,
    /// Turn noise off entirely (ground-truth IMU).
    pub noiseless: bool,
    /// Noise parameters.
    pub noise: Cv7NoiseParams,
}

impl Default for SimConfig {
    fn default() -> Self {
        SimConfig {
            model: "models/artemis.xml".into(),
            scene: "flat".into(),
            mode: SimMode::RealTime,
            max_ticks: 0,
            keyframe: String::new(),
            initial_posture: vec![],
            initial_base_height: 1.05,
            hold_until_command: true,
            lockstep: LockstepConfig::default(),
            defence: DefenceConfig::default(),
            imu: ImuConfig::default(),
            self_collision: true,
            gantry: crate::gantry::GantryConfig::default(),
        }
    }
}

impl Default for LockstepConfig {
    fn default() -> Self {
        LockstepConfig {
            wait_ms: 30.0,
            max_consecutive_misses: 3,
            startup_wait_ms: 60_000.0,
        }
    }
}

impl Default for DefenceConfig {
    fn default() -> Self {
        DefenceConfig {
            damping_kd: 20.0,
            command_stale_ticks: 20,
            safety_stale_ticks: 20,
            require_safety: true,
        }
    }
}

impl Default for ImuConfig {
    fn default() -> Self {
        ImuConfig {
            decimation: 2,
            seed: 1,
            noiseless: false,
            noise: Cv7NoiseParams::default(),
        }
    }
}

/// Errors loading the configuration.
#[derive(Debug, thiserror::Error)]
pub enum ConfigError {
    /// The file could not be read.
    #[error("cannot read sim config {path}: {source}")]
    Read {
        /// File path.
        path: String,
        /// I/O error.
        source: std::io::Error,
    },
    /// The file is not valid TOML for this schema.
    #[error("invalid sim config {path}: {message}")]
    Parse {
        /// File path.
        path: String,
        /// Parser message (names the key and line).
        message: String,
    },
    /// A value is out of range.
    #[error("invalid sim config {path}: {key} = {value}: {why}")]
    Range {
        /// File path.
        path: String,
        /// Offending key.
        key: &'static str,
        /// Offending value.
        value: String,
        /// What is allowed.
        why: &'static str,
    },
}

impl SimConfig {
    /// Loads and validates a TOML file.
    pub fn load(path: &Path) -> Result<SimConfig, ConfigError> {
        let p = path.display().to_string();
        let text = std::fs::read_to_string(path).map_err(|source| ConfigError::Read {
            path: p.clone(),
            source,
        })?;
        Self::parse(&text, &p)
    }

    /// Parses and validates TOML text; `origin` names it in errors.
    pub fn parse(text: &str, origin: &str) -> Result<SimConfig, ConfigError> {
        let c: SimConfig = toml::from_str(text).map_err(|e| ConfigError::Parse {
            path: origin.into(),
            message: e.to_string(),
        })?;
        c.validate(origin)?;
        Ok(c)
    }

    /// Checks ranges.
    pub fn validate(&self, origin: &str) -> Result<(), ConfigError> {
        let bad = |key, value: String, why| {
            Err(ConfigError::Range {
                path: origin.into(),
                key,
                value,
                why,
            })
        };
        let l = &self.lockstep;
        if !(l.wait_ms.is_finite() && l.wait_ms > 0.0 && l.wait_ms <= 10_000.0) {
            return bad(
                "lockstep.wait_ms",
                l.wait_ms.to_string(),
                "must be in (0, 10000] ms",
            );
        }
        if !(l.startup_wait_ms.is_finite() && l.startup_wait_ms >= 0.0) {
            return bad(
                "lockstep.startup_wait_ms",
                l.startup_wait_ms.to_string(),
                "must be finite and >= 0",
            );
        }
        let d = &self.defence;
        if !(d.damping_kd.is_finite() && d.damping_kd >= 0.0) {
            return bad(
                "defence.damping_kd",
                d.damping_kd.to_string(),
                "must be finite and >= 0",
            );
        }
        if d.command_stale_ticks == 0 {
            return bad("defence.command_stale_ticks", "0".into(), "must be >= 1");
        }
        if d.safety_stale_ticks == 0 {
            return bad("defence.safety_stale_ticks", "0".into(), "must be >= 1");
        }
        if self.imu.decimation == 0 {
            return bad("imu.decimation", "0".into(), "must be >= 1");
        }
        if let Err((key, v)) = self.imu.noise.validate() {
            return bad(key, v.to_string(), "must be finite and >= 0");
        }
        if self.scene.trim().is_empty() {
            return bad(
                "scene",
                "\"\"".into(),
                "must name a scene (e.g. \"flat\") or a file",
            );
        }
        for (name, q) in &self.initial_posture {
            if artemis_joints::joint_index(name).is_none() {
                return bad("initial_posture", name.clone(), "unknown joint name");
            }
            if !q.is_finite() {
                return bad("initial_posture", format!("{name} = {q}"), "must be finite");
            }
        }
        if let Err((key, v, why)) = self.gantry.validate() {
            return bad(key, v, why);
        }
        if !self.initial_base_height.is_finite() {
            return bad(
                "initial_base_height",
                self.initial_base_height.to_string(),
                "must be finite",
            );
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn empty_file_gives_defaults() {
        assert_eq!(SimConfig::parse("", "t").unwrap(), SimConfig::default());
    }

    #[test]
    fn overrides_and_errors_name_the_key() {
        let c = SimConfig::parse(
            "mode = \"lockstep\"\n[lockstep]\nwait_ms = 20\n[defence]\ndamping_kd = 5.0\n",
            "t",
        )
        .unwrap();
        assert_eq!(c.mode, SimMode::Lockstep);
        assert_eq!(c.lockstep.wait_ms, 20.0);
        assert_eq!(c.defence.damping_kd, 5.0);

        let e = SimConfig::parse("[lockstep]\nwait_ms = -1\n", "cfg.toml").unwrap_err();
        assert!(e.to_string().contains("lockstep.wait_ms"), "{e}");
        assert!(e.to_string().contains("cfg.toml"), "{e}");
        let e = SimConfig::parse("[defence]\ntypo = 1\n", "cfg.toml").unwrap_err();
        assert!(e.to_string().contains("typo"), "{e}");
        let e = SimConfig::parse("initial_posture = [[\"left_knee\", 1.0]]", "c").unwrap_err();
        assert!(e.to_string().contains("left_knee"), "{e}");
        let e = SimConfig::parse("[gantry]\nrope_length = 0\n", "c").unwrap_err();
        assert!(e.to_string().contains("gantry.rope_length"), "{e}");
    }
}

#[cfg(test)]
mod repo_config {
    #[test]
    fn shipped_config_file_is_valid() {
        let p = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../config/sim.toml");
        let c = super::SimConfig::load(&p).unwrap();
        assert_eq!(c.imu.decimation, 2);
        // The walking set-up runs free: the operator hooks the gantry on when wanted.
        assert!(!c.gantry.engaged && c.self_collision);
        // The shipped noise numbers are the documented defaults (to 4 significant digits).
        let d = crate::imu_noise::Cv7NoiseParams::default();
        assert!((c.imu.noise.gyro_noise_density / d.gyro_noise_density - 1.0).abs() < 1e-3);
        assert!((c.imu.noise.accel_noise_density / d.accel_noise_density - 1.0).abs() < 1e-3);
        assert!((c.imu.noise.tilt_sigma / d.tilt_sigma - 1.0).abs() < 1e-3);
    }
}

//! Joint-side impedance command to actuator registers (mode 3, "direct force").
//!
//! Conventions (output side = joint, rotor side = what the BEAR registers hold):
//! `q = direction * rotor_position / N + zero_offset`, `dq = direction * rotor_velocity / N`,
//! `tau = direction * N * k_t * iq`, with `N` the gear ratio of Dissertation Table 2.1 and `k_t`
//! a configurable torque constant (Nm/A at the rotor).
//!
//! The mode-3 law is UNCONFIRMED (docs/PROTOCOLS.md 1.8); we take it as
//! `iq = goal_iq + p_gain_force * (goal_position - position) + d_gain_force * (goal_velocity - velocity)`
//! in rotor units. Joint gains then map as `p_gain_force = kp / (N^2 k_t)` (A/rad at the rotor),
//! likewise for kd. The force gains are config registers, writable only with torque disabled,
//! so they are set once at bring-up ([`ActuatorMap::device_gains`]); per cycle only goal
//! position, velocity and iq go on the bus. A command whose kp/kd differ from the device gains
//! gets the difference applied on the host from the latest measurement and folded into goal_iq.

use serde::{Deserialize, Serialize};

/// Gear ratios from Dissertation Table 2.1.
pub mod gear_ratio {
    /// Hip yaw.
    pub const HIP_YAW: f64 = 14.46154;
    /// Hip roll.
    pub const HIP_ROLL: f64 = 14.46154;
    /// Hip pitch.
    pub const HIP_PITCH: f64 = 5.93103;
    /// Knee pitch.
    pub const KNEE_PITCH: f64 = 5.93103;
    /// Ankle pitch.
    pub const ANKLE_PITCH: f64 = 50.28099;
    /// Every arm joint.
    pub const ARM: f64 = 19.1916667;
    /// Both neck joints.
    pub const NECK: f64 = 9.0;

    /// Table 2.1 ratio for a canonical joint name (`left_hip_yaw`, ..., `neck_tilt`).
    pub fn for_joint(name: &str) -> Option<f64> {
        let n = name
            .strip_prefix("left_")
            .or_else(|| name.strip_prefix("right_"))
            .unwrap_or(name);
        Some(match n {
            "hip_yaw" => HIP_YAW,
            "hip_roll" => HIP_ROLL,
            "hip_pitch" => HIP_PITCH,
            "knee_pitch" => KNEE_PITCH,
            "ankle_pitch" => ANKLE_PITCH,
            "shoulder_pitch" | "shoulder_roll" | "shoulder_yaw" | "elbow_pitch" => ARM,
            "neck_pan" | "neck_tilt" => NECK,
            _ => return None,
        })
    }
}

/// How one joint maps onto its actuator.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ActuatorMap {
    /// Gear ratio N (rotor turns per joint turn), Table 2.1.
    pub gear_ratio: f64,
    /// +1 or -1: sign between rotor and joint.
    pub direction: f64,
    /// Joint angle (rad) when the rotor reads 0.
    pub zero_offset: f64,
    /// Rotor torque constant k_t, Nm/A (UNCONFIRMED per actuator; configurable).
    pub torque_constant: f64,
    /// Current limit used to clamp goal_iq, A.
    pub max_current: f64,
}

/// Joint-side impedance command (SI, output side).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct JointCommand {
    /// Desired angle, rad.
    pub q_des: f64,
    /// Desired rate, rad/s.
    pub dq_des: f64,
    /// Feed-forward torque, Nm.
    pub tau_ff: f64,
    /// Stiffness, Nm/rad.
    pub kp: f64,
    /// Damping, Nm s/rad.
    pub kd: f64,
}

/// Joint-side measurement.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct JointMeasurement {
    /// Angle, rad.
    pub q: f64,
    /// Rate, rad/s.
    pub dq: f64,
    /// Torque from the q-axis current, Nm.
    pub tau: f64,
}

/// Rotor-side register values for one cycle.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct ActuatorGoal {
    /// goal_position, rad.
    pub goal_position: f32,
    /// goal_velocity, rad/s.
    pub goal_velocity: f32,
    /// goal_iq, A.
    pub goal_iq: f32,
}

/// Device-side mode-3 gains (config registers p_gain_force / d_gain_force).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct DeviceGains {
    /// Stiffness, A/rad at the rotor.
    pub p_gain_force: f32,
    /// Damping, A s/rad at the rotor.
    pub d_gain_force: f32,
}

/// Why a command cannot be mapped.
#[derive(Debug, Clone, Copy, PartialEq, thiserror::Error)]
pub enum ImpedanceError {
    /// A command field is NaN or infinite.
    #[error("joint command field {field} is not finite ({value})")]
    NotFinite {
        /// Field name.
        field: &'static str,
        /// Value.
        value: f64,
    },
    /// Negative gains would destabilise the joint.
    #[error("joint command gain {field} is negative ({value})")]
    NegativeGain {
        /// Field name.
        field: &'static str,
        /// Value.
        value: f64,
    },
    /// The map itself is unusable.
    #[error("actuator map invalid: {0}")]
    BadMap(&'static str),
}

impl ActuatorMap {
    /// Check the map's fields.
    pub fn validate(&self) -> Result<(), ImpedanceError> {
        if !(self.gear_ratio.is_finite() && self.gear_ratio > 0.0) {
            return Err(ImpedanceError::BadMap("gear_ratio must be positive"));
        }
        if self.direction != 1.0 && self.direction != -1.0 {
            return Err(ImpedanceError::BadMap("direction must be +1 or -1"));
        }
        if !(self.torque_constant.is_finite() && self.torque_constant > 0.0) {
            return Err(ImpedanceError::BadMap("torque_constant must be positive"));
        }
        if !(self.max_current.is_finite() && self.max_current > 0.0) {
            return Err(ImpedanceError::BadMap("max_current must be positive"));
        }
        if !self.zero_offset.is_finite() {
            return Err(ImpedanceError::BadMap("zero_offset must be finite"));
        }
        Ok(())
    }

    /// Joint angle to rotor position.
    #[inline]
    pub fn rotor_position(&self, q: f64) -> f64 {
        self.direction * self.gear_ratio * (q - self.zero_offset)
    }

    /// Joint rate to rotor velocity.
    #[inline]
    pub fn rotor_velocity(&self, dq: f64) -> f64 {
        self.direction * self.gear_ratio * dq
    }

    /// Joint torque to q-axis current (unclamped).
    #[inline]
    pub fn current_for_torque(&self, tau: f64) -> f64 {
        self.direction * tau / (self.gear_ratio * self.torque_constant)
    }

    /// Rotor registers to joint measurement.
    #[inline]
    pub fn measurement(&self, rotor_pos: f32, rotor_vel: f32, iq: f32) -> JointMeasurement {
        JointMeasurement {
            q: self.direction * rotor_pos as f64 / self.gear_ratio + self.zero_offset,
            dq: self.direction * rotor_vel as f64 / self.gear_ratio,
            tau: self.direction * self.gear_ratio * self.torque_constant * iq as f64,
        }
    }

    /// Device gains that realise joint gains `kp`, `kd` (for bring-up).
    pub fn device_gains(&self, kp: f64, kd: f64) -> DeviceGains {
        let s = self.gear_ratio * self.gear_ratio * self.torque_constant;
        DeviceGains {
            p_gain_force: (kp / s) as f32,
            d_gain_force: (kd / s) as f32,
        }
    }

    /// Map a joint command to this cycle's registers. `device_kp`/`device_kd` are the joint-side
    /// gains the actuator was configured with; any difference from the command's gains is
    /// applied here from `meas`. goal_iq is clamped to `max_current`.
    pub fn goal(
        &self,
        cmd: &JointCommand,
        device_kp: f64,
        device_kd: f64,
        meas: &JointMeasurement,
    ) -> Result<ActuatorGoal, ImpedanceError> {
        for (field, value) in [
            ("q_des", cmd.q_des),
            ("dq_des", cmd.dq_des),
            ("tau_ff", cmd.tau_ff),
            ("kp", cmd.kp),
            ("kd", cmd.kd),
        ] {
            if !value.is_finite() {
                return Err(ImpedanceError::NotFinite { field, value });
            }
        }
        if cmd.kp < 0.0 {
            return Err(ImpedanceError::NegativeGain {
                field: "kp",
                value: cmd.kp,
            });
        }
        if cmd.kd < 0.0 {
            return Err(ImpedanceError::NegativeGain {
                field: "kd",
                value: cmd.kd,
            });
        }
        let tau_extra = (cmd.kp - device_kp) * (cmd.q_des - meas.q)
            + (cmd.kd - device_kd) * (cmd.dq_des - meas.dq);
        let iq = self.current_for_torque(cmd.tau_ff + tau_extra);
        let iq = if iq.is_finite() {
            iq.clamp(-self.max_current, self.max_current)
        } else {
            0.0
        };
        Ok(ActuatorGoal {
            goal_position: self.rotor_position(cmd.q_des) as f32,
            goal_velocity: self.rotor_velocity(cmd.dq_des) as f32,
            goal_iq: iq as f32,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn knee() -> ActuatorMap {
        ActuatorMap {
            gear_ratio: gear_ratio::KNEE_PITCH,
            direction: -1.0,
            zero_offset: 0.1,
            torque_constant: 0.1,
            max_current: 40.0,
        }
    }

    #[test]
    fn torque_maps_through_gear_ratio_and_direction() {
        let m = knee();
        let g = m
            .goal(
                &JointCommand {
                    q_des: 0.6,
                    dq_des: 1.0,
                    tau_ff: 5.93103,
                    kp: 0.0,
                    kd: 0.0,
                },
                0.0,
                0.0,
                &JointMeasurement::default(),
            )
            .unwrap();
        // 5.93103 Nm / (5.93103 * 0.1 Nm/A) = 10 A, negated by direction.
        assert!((g.goal_iq + 10.0).abs() < 1e-4);
        assert!((g.goal_position as f64 + 0.5 * gear_ratio::KNEE_PITCH).abs() < 1e-4);
        assert!((g.goal_velocity as f64 + gear_ratio::KNEE_PITCH).abs() < 1e-4);
        // Round trip of the position through the measurement map.
        let meas = m.measurement(g.goal_position, g.goal_velocity, g.goal_iq);
        assert!((meas.q - 0.6).abs() < 1e-6 && (meas.dq - 1.0).abs() < 1e-5);
        assert!((meas.tau - 5.93103).abs() < 1e-4);
    }

    #[test]
    fn gain_difference_is_applied_on_host_and_clamped() {
        let m = knee();
        let meas = JointMeasurement {
            q: 0.5,
            dq: 0.0,
            tau: 0.0,
        };
        let cmd = JointCommand {
            q_des: 0.6,
            kp: 100.0,
            ..Default::default()
        };
        let g = m.goal(&cmd, 50.0, 0.0, &meas).unwrap();
        // extra torque 50 * 0.1 = 5 Nm.
        let expect = -5.0 / (gear_ratio::KNEE_PITCH * 0.1);
        assert!((g.goal_iq as f64 - expect).abs() < 1e-4);
        let big = JointCommand {
            tau_ff: 1e6,
            ..Default::default()
        };
        assert_eq!(m.goal(&big, 0.0, 0.0, &meas).unwrap().goal_iq, -40.0);
        let nan = JointCommand {
            q_des: f64::NAN,
            ..Default::default()
        };
        assert!(matches!(
            m.goal(&nan, 0.0, 0.0, &meas),
            Err(ImpedanceError::NotFinite { field: "q_des", .. })
        ));
        let g = m.device_gains(100.0, 2.0);
        let s = gear_ratio::KNEE_PITCH.powi(2) * 0.1;
        assert!((g.p_gain_force as f64 - 100.0 / s).abs() < 1e-3);
    }

    #[test]
    fn table_2_1_ratios_by_name() {
        assert_eq!(gear_ratio::for_joint("left_ankle_pitch"), Some(50.28099));
        assert_eq!(gear_ratio::for_joint("right_elbow_pitch"), Some(19.1916667));
        assert_eq!(gear_ratio::for_joint("neck_pan"), Some(9.0));
        assert_eq!(gear_ratio::for_joint("tail"), None);
    }
}

//! Verdicts: what a check reports when it trips.

use artemis_joints::JOINT_NAMES;
use core::fmt;

/// The rule that fired. Codes are stable: they travel in `SafetyStatus` as a `u16`.
///
/// Codes 1..=99 are the liveness and command rules; 100.. the measured-state checks
/// (self-collision, velocity, IMU, oscillation, actuator error codes).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
#[repr(u16)]
pub enum Rule {
    /// No controller heartbeat (controller status) for too many joint-state ticks.
    ControllerHeartbeat = 1,
    /// The latest joint command was computed from a joint state that is too many ticks old.
    CommandStale = 2,
    /// A command field is NaN or infinite.
    CommandNonFinite = 3,
    /// A desired position lies outside the Appendix C position limits.
    CommandPositionLimit = 4,
    /// A feed-forward torque exceeds the Appendix C torque limit.
    CommandTorqueLimit = 5,
    /// A PD gain is negative or above its configured maximum.
    CommandGainRange = 6,
    /// A desired velocity exceeds the configured maximum.
    CommandVelocityLimit = 7,
    /// No new joint state for too long (wall clock: the joint state *is* the tick).
    JointStateStale = 8,
    /// No new IMU sample for too many joint-state ticks.
    ImuStale = 9,
    /// A measured joint-state value is NaN or infinite.
    JointStateNonFinite = 10,
    /// The command's mode byte is not a known mode.
    CommandInvalidMode = 11,
    /// The safety process (re)started while a controller was already commanding torque: it
    /// cannot vouch for what happened while it was away, so it starts latched.
    StartedWhileCommanding = 12,
    /// Self-collision distance below margin.
    SelfCollision = 100,
    /// Joint velocity above desired-plus-percentage or absolute limit.
    JointVelocity = 101,
    /// Measured joint position beyond the soft limit.
    JointPosition = 102,
    /// Measured joint torque beyond the soft limit.
    JointTorque = 103,
    /// Filtered IMU acceleration above threshold.
    ImuAcceleration = 104,
    /// Filtered IMU angular rate above threshold.
    ImuAngularRate = 105,
    /// Sustained high-frequency joint oscillation.
    JointOscillation = 106,
    /// Actuator error byte set, or an unexpected reply.
    ActuatorError = 107,
}

impl Rule {
    /// Every rule, for code lookup.
    pub const ALL: [Rule; 20] = [
        Rule::ControllerHeartbeat,
        Rule::CommandStale,
        Rule::CommandNonFinite,
        Rule::CommandPositionLimit,
        Rule::CommandTorqueLimit,
        Rule::CommandGainRange,
        Rule::CommandVelocityLimit,
        Rule::JointStateStale,
        Rule::ImuStale,
        Rule::JointStateNonFinite,
        Rule::CommandInvalidMode,
        Rule::StartedWhileCommanding,
        Rule::SelfCollision,
        Rule::JointVelocity,
        Rule::JointPosition,
        Rule::JointTorque,
        Rule::ImuAcceleration,
        Rule::ImuAngularRate,
        Rule::JointOscillation,
        Rule::ActuatorError,
    ];

    /// Stable wire code.
    pub const fn code(self) -> u16 {
        self as u16
    }

    /// Rule for a wire code, `None` for an unknown code.
    pub fn from_code(code: u16) -> Option<Rule> {
        Rule::ALL.into_iter().find(|r| r.code() == code)
    }

    /// Short snake_case name, used in logs, JSON status and config.
    pub const fn name(self) -> &'static str {
        match self {
            Rule::ControllerHeartbeat => "controller_heartbeat",
            Rule::CommandStale => "command_stale",
            Rule::CommandNonFinite => "command_non_finite",
            Rule::CommandPositionLimit => "command_position_limit",
            Rule::CommandTorqueLimit => "command_torque_limit",
            Rule::CommandGainRange => "command_gain_range",
            Rule::CommandVelocityLimit => "command_velocity_limit",
            Rule::JointStateStale => "joint_state_stale",
            Rule::ImuStale => "imu_stale",
            Rule::JointStateNonFinite => "joint_state_non_finite",
            Rule::CommandInvalidMode => "command_invalid_mode",
            Rule::StartedWhileCommanding => "started_while_commanding",
            Rule::SelfCollision => "self_collision",
            Rule::JointVelocity => "joint_velocity",
            Rule::JointPosition => "joint_position",
            Rule::JointTorque => "joint_torque",
            Rule::ImuAcceleration => "imu_acceleration",
            Rule::ImuAngularRate => "imu_angular_rate",
            Rule::JointOscillation => "joint_oscillation",
            Rule::ActuatorError => "actuator_error",
        }
    }
}

/// What was measured. Together with the rule it says which field or signal was out of range.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
#[repr(u8)]
pub enum Quantity {
    /// Age in joint-state ticks.
    AgeTicks = 1,
    /// Age in milliseconds of wall-clock time.
    AgeMillis = 2,
    /// Joint position, rad.
    Position = 3,
    /// Joint velocity, rad/s.
    Velocity = 4,
    /// Joint torque, N·m.
    Torque = 5,
    /// Proportional gain, N·m/rad.
    Kp = 6,
    /// Derivative gain, N·m·s/rad.
    Kd = 7,
    /// Linear acceleration, m/s².
    Acceleration = 8,
    /// Angular rate, rad/s.
    AngularRate = 9,
    /// Distance between two shapes, m.
    Distance = 10,
    /// Raw actuator error byte.
    ErrorCode = 11,
    /// A dimensionless score (e.g. oscillation energy).
    Score = 12,
}

impl Quantity {
    /// Short name, with the unit where there is one.
    pub const fn name(self) -> &'static str {
        match self {
            Quantity::AgeTicks => "age [ticks]",
            Quantity::AgeMillis => "age [ms]",
            Quantity::Position => "position [rad]",
            Quantity::Velocity => "velocity [rad/s]",
            Quantity::Torque => "torque [N m]",
            Quantity::Kp => "kp [N m/rad]",
            Quantity::Kd => "kd [N m s/rad]",
            Quantity::Acceleration => "acceleration [m/s^2]",
            Quantity::AngularRate => "angular rate [rad/s]",
            Quantity::Distance => "distance [m]",
            Quantity::ErrorCode => "error code",
            Quantity::Score => "score",
        }
    }
}

/// What the trip is about.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Subject {
    /// The whole robot or a whole stream (e.g. a stale topic).
    Robot,
    /// One joint, by index in [`JOINT_NAMES`].
    Joint(u8),
    /// A pair of links, by index in the collision model.
    LinkPair(u16, u16),
    /// An IMU axis (0 = x, 1 = y, 2 = z).
    Axis(u8),
}

/// A check's verdict when it fires: which rule, about what, the measured value and the threshold.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Trip {
    /// The rule that fired.
    pub rule: Rule,
    /// Joint, link pair, axis or the whole robot.
    pub subject: Subject,
    /// What `value` and `threshold` measure.
    pub quantity: Quantity,
    /// The measured (offending) value. NaN/inf for non-finite trips.
    pub value: f64,
    /// The threshold it crossed (for two-sided ranges, the bound that was crossed; infinity for
    /// non-finite values, which no finite bound describes).
    pub threshold: f64,
}

impl fmt::Display for Trip {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}", self.rule.name())?;
        match self.subject {
            Subject::Robot => {}
            Subject::Joint(j) => match JOINT_NAMES.get(j as usize) {
                Some(n) => write!(f, " joint {n}")?,
                None => write!(f, " joint #{j}")?,
            },
            Subject::LinkPair(a, b) => write!(f, " links #{a}/#{b}")?,
            Subject::Axis(a) => write!(
                f,
                " axis {}",
                ["x", "y", "z"].get(a as usize).unwrap_or(&"?")
            )?,
        }
        if self.value.is_finite() {
            write!(
                f,
                ": {} = {} (threshold {})",
                self.quantity.name(),
                self.value,
                self.threshold
            )
        } else {
            write!(
                f,
                ": {} = {} (must be finite)",
                self.quantity.name(),
                self.value
            )
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rule_codes_round_trip_and_are_unique() {
        for r in Rule::ALL {
            assert_eq!(Rule::from_code(r.code()), Some(r));
        }
        assert_eq!(Rule::from_code(0), None);
        assert_eq!(Rule::from_code(9999), None);
    }

    #[test]
    fn trip_display_names_joint_value_and_threshold() {
        let t = Trip {
            rule: Rule::CommandTorqueLimit,
            subject: Subject::Joint(3),
            quantity: Quantity::Torque,
            value: 200.0,
            threshold: 167.0,
        };
        let s = t.to_string();
        assert!(s.contains("command_torque_limit"), "{s}");
        assert!(s.contains("left_knee_pitch"), "{s}");
        assert!(s.contains("200") && s.contains("167"), "{s}");
    }
}

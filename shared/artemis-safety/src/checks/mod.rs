//! The checks, one file per check, each implementing [`crate::Check`]: liveness/freshness and
//! command sanity; actuator error codes, measured joint limits and velocity, IMU,
//! oscillation and self-collision (Section 3.1.4, Appendix A; docs/SAFETY.md).

mod actuator_error;
mod command;
mod imu;
mod joint_state;
mod liveness;
mod oscillation;
mod self_collision;

pub use actuator_error::{ActuatorError, FAULT_MASK, NO_REPLY, WARNING_MASK};
pub use command::CommandSanity;
pub use imu::ImuLimits;
pub use joint_state::{ARM_TICKS, JointLimitsMeasured, JointVelocity};
pub use liveness::{
    CommandFreshness, ControllerHeartbeat, ImuFreshness, JointStateFinite, JointStateFreshness,
};
pub use oscillation::{BAND_HIGH_HZ, BAND_LOW_HZ, OSCILLATION_WINDOW, Oscillation};
pub use self_collision::{CollisionError, SelfCollision};

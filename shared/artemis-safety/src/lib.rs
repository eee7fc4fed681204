//! Safety interface logic (Section 3.1.4), free of processes and I/O.
//!
//! The safety *process* turns messages into a [`TickInput`] (via [`InputTracker`]) once per
//! joint-state tick and hands it to a [`SafetySuite`]. The suite runs every registered
//! [`Check`] (a pluggable list built once at start-up; iterating it does not allocate), and the
//! first [`Trip`] latches HALT_DAMPING in the [`HaltLatch`]. Only an explicit operator re-arm
//! clears the latch, and only when no check trips on the current tick ("the cause is gone").
//!
//! Checks are pure: they read the input and the limits and return a verdict naming the rule, the
//! joint (or link pair), the measured value and the threshold. They print nothing and never
//! modify the command (compare Cheetah-Software's `SafetyChecker`, which we deliberately do not copy).
//!
//! Freshness is measured in joint-state ticks wherever possible (the joint command carries the
//! sequence number of the joint state it was computed from), so lockstep runs are deterministic.
#![deny(missing_docs)]

mod check;
pub mod checks;
mod config;
mod input;
mod latch;
mod limits;
mod suite;
mod verdict;

pub use check::{Check, CheckContext};
pub use config::{
    ActuatorThresholds, Behaviour, CollisionConfig, CollisionThresholds, CommandThresholds,
    ConfigError, ImuThresholds, JointThresholds, LivenessThresholds, OscillationThresholds,
    Overlay, SafetyConfig, Thresholds,
};
pub use input::{CommandMode, CommandView, ImuView, InputTracker, JointStateView, TickInput};
pub use latch::{HaltLatch, LatchState, RearmError};
pub use limits::{JointLimits, LimitsError};
pub use suite::SafetySuite;
pub use verdict::{Quantity, Rule, Subject, Trip};

pub use artemis_joints::{JOINT_NAMES, N_JOINTS};

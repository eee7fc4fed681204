//! The supervisor's link to the running system over iceoryx2: safety status in, operator
//! re-arm out, dead-node cleanup and service discovery. Behind a trait so the process
//! management can be tested (and used with `[bus] enabled = false`) without iceoryx2.

use crate::protocol::SafetyInfo;
use artemis_msgs::{ControllerStatus, OperatorCommand, SimCommand, SimGroundTruth};
use std::time::Instant;

/// Why a link without the bus cannot publish.
pub const DISABLED: &str = "the bus link is disabled in this profile ([bus] enabled = false)";

/// What the daemon needs from the bus.
pub trait Link {
    /// Drains incoming samples (called every loop iteration).
    fn poll(&mut self) {}
    /// The latest safety status, if this link sees the bus.
    fn safety(&self) -> Option<SafetyInfo> {
        None
    }
    /// The latest controller / joint-state view, if this link sees the bus.
    fn robot(&self) -> Option<crate::protocol::RobotInfo> {
        None
    }
    /// Whether this link publishes operator commands (false: `[bus] enabled = false`).
    fn enabled(&self) -> bool {
        false
    }
    /// Publishes an operator command (the publisher stamps the header); returns its `seq`.
    fn send_operator(&mut self, _m: &OperatorCommand) -> Result<u64, String> {
        Err(DISABLED.into())
    }
    /// The latest controller status and when it arrived, if any arrived since the link opened.
    fn controller_status(&self) -> Option<(ControllerStatus, Instant)> {
        None
    }
    /// Publishes a sim command (gantry, reset); returns its `seq`.
    fn send_sim(&mut self, _m: &SimCommand) -> Result<u64, String> {
        Err(DISABLED.into())
    }
    /// The latest sim ground truth and when it arrived, if any arrived since the link opened.
    fn sim_truth(&self) -> Option<(SimGroundTruth, Instant)> {
        None
    }
    /// Removes the iceoryx2 resources of dead nodes; returns a short report if anything was done.
    fn cleanup_dead_nodes(&mut self) -> Option<String> {
        None
    }
    /// Whether a new sample arrived on `service` after `since` (readiness of its publisher).
    fn service_ready(&mut self, _service: &str, _since: Instant) -> bool {
        false
    }
}

/// No bus: process management only.
#[derive(Debug, Default)]
pub struct NoLink;

impl Link for NoLink {}

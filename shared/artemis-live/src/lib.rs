//! # artemis-live
//!
//! The live Foxglove view served by `artemis-bridge` (`processes/bridge`), testable without
//! processes:
//! - [`rate`]: the stamp-driven rate gate behind `/tf` and per-client decimation;
//! - [`command`]: what a Foxglove client may publish (operator set-point, confirmed re-arm),
//!   parsed strictly, and the queue that hands it to the supervisor;
//! - [`server`]: the Foxglove WebSocket server (the official `foxglove` SDK) with the logger's
//!   channels and JSON Schemas (`artemis_log::encode`), `/tf`, the robot description, the
//!   per-client rate parameters and the client-publish channels.
//!
//! A slow viewer never slows the robot: the SDK queues frames per client and drops the oldest
//! when a client falls behind; nothing here waits on a client.
#![deny(missing_docs)]

pub mod command;
pub mod rate;
pub mod server;

pub use command::{ClientRequest, CommandQueue};
pub use rate::RateGate;
pub use server::{LiveOptions, LiveServer};

/// Topic of the robot description (the URDF text, latched: every new subscriber gets it).
pub const ROBOT_DESCRIPTION_TOPIC: &str = "/robot_description";
/// Parameter holding the robot description (the URDF layer's `param` source).
pub const ROBOT_DESCRIPTION_PARAM: &str = "/robot_description";
/// Prefix of the per-client rate parameters: `bridge/max_hz` + a topic, e.g.
/// `bridge/max_hz/artemis/joint_state`; value in Hz, 0 = every message.
pub const MAX_HZ_PARAM_PREFIX: &str = "bridge/max_hz";
/// Client-publish topic of the operator set-point (JSON: the fields of `artemis command`).
pub const SETPOINT_TOPIC: &str = "/artemis/operator/setpoint";
/// Client-publish topic of the operator re-arm (JSON `{"confirm": "rearm", "mode": ...}`).
pub const REARM_TOPIC: &str = "/artemis/operator/rearm";
/// Topic on which the bridge reports what became of each client request.
pub const COMMAND_REPORT_TOPIC: &str = "/artemis/bridge/command_report";

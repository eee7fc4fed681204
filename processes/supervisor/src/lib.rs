//! The ARTEMIS supervisor (`artemis`): launch profiles, restart policy, the `up` daemon and
//! its control-socket clients. The binary in `main.rs` only parses arguments and wires these.
#![deny(missing_docs)]

pub mod bus;
pub mod client;
pub mod daemon;
pub mod link;
pub mod policy;
pub mod profile;
pub mod protocol;
pub mod setpoint;

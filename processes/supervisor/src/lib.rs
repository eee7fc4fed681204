//! The ARTEMIS supervisor (`artemis`): launch profiles, restart policy, the `up` daemon and
//! its control-socket clients. The binary in `main.rs` only parses arguments and wires these.
#![deny(missing_docs)]

pub mod bus;
pub mod cli;
pub mod daemon;
pub mod link;
pub mod policy;
pub mod profile;
pub mod simops;

// The control-socket protocol, its client and the operator set-point live in a shared crate
// (the teleop process is a client too); re-exported under their old paths.
pub use artemis_operator::{client, protocol, setpoint};

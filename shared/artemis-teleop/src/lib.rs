//! The teleop (Section 4.3, step 2): a gamepad (gilrs) or the terminal keyboard drives the operator
//! set-point through the supervisor, as `artemis command` does: the supervisor stays the one
//! publisher of `artemis/operator_command`.
//!
//! - [`mapping`]: keys, buttons and sticks → [`mapping::Action`]s (pure; the printed tables).
//! - [`state`]: the set-point held, clamped to the controller's limits, and the updates to send.
//! - [`session`]: the loop: input → set-point → supervisor → what it answered.
//! - [`keyboard`]: raw terminal mode (restored on exit, panic and signals) and key reading.
//! - [`gamepad`]: gilrs events in the mapping's terms.
#![deny(missing_docs)]

pub mod gamepad;
pub mod keyboard;
pub mod mapping;
pub mod session;
pub mod state;

pub use session::{End, Event, Input, SocketSupervisor, Supervisor, run};
pub use state::Teleop;

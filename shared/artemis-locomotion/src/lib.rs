//! # artemis-locomotion
//!
//! The planners between state estimation and whole-body control (Figure 3.4), one module per
//! step of Pseudocode 4 (`update_locomotion_controller`, Section 4.3):
//!
//! | step | module | what |
//! |---|---|---|
//! | 2 | [`commands`] | operator commands: low-pass on yaw rate and orientation, slew-rate limit on velocity |
//! | 3–4 | [`gait`] | desired contact state and per-foot phase bookkeeping (swing time, lift-off percentage, Eq. 3.6) |
//! | 5 | [`footstep`] | where the swing foot lands: Raibert with capture-point gain (Eq. 3.7) or ALIP (Eqs. 3.8–3.32) |
//! | 5 | [`swing`] | how it gets there: quintic x-y QP (Eq. 3.42), ninth-order z QP (Eqs. 3.43–3.44) |
//! | 6 | [`com_height`] | CoM height: ballistic in flight, convex arc in stance, constant at LOP 1 (Eqs. 3.33–3.41) |
//!
//! Step 1 is `artemis-estimation`, step 7 is `artemis-wbc`; `artemis-control` calls them in
//! order. Each planner is a plain struct built once (all allocation there) and stepped with
//! the estimate; none reads simulator ground truth or terrain.
#![deny(missing_docs)]

pub mod com_height;
pub mod commands;
pub mod footstep;
pub mod gait;
pub mod swing;

/// Standard gravity, m/s².
pub const GRAVITY: f64 = 9.81;

/// Feet, in the order every array here uses.
pub const FEET: [&str; 2] = ["left", "right"];

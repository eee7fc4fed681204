//! The simulation interface (Section 3.1.2): MuJoCo stands in for the hardware and IMU processes.
//!
//! It publishes exactly what they will (`JointState` at 1 kHz, `ImuSample` at 500 Hz with
//! 3DM-CV7 noise) plus `SimGroundTruth`, and applies `JointCommand`s the way a BEAR does
//! ([`drive`]). It is also the last line of defence ([`artemis_guard`], shared with the hardware
//! process): stale commands or a stale safety heartbeat make it damp on its own.
//!
//! - [`engine`]: MuJoCo model/data with every index resolved by name.
//! - [`drive`]: the BEAR drive model.
//! - [`imu_noise`]: CV7 noise model (numbers and their source documented there).
//! - [`lockstep`]: whom the lockstep handshake waits for.
//! - [`gantry`]: the elastic rope from an overhead anchor to the pelvis.
//! - [`push`]: external pushes at a named body ([`artemis_msgs::SimPush`]).
//! - [`runner`]: one tick, real-time or lockstep, wired to the bus.
//! - [`config`]: the `config/sim.toml` schema.
//! - [`scene`]: terrain scenes (`config/scenes/*.toml`) added to the model at load time.
#![deny(missing_docs)]

pub mod config;
pub mod drive;
pub mod engine;
pub mod gantry;
pub mod imu_noise;
pub mod lockstep;
pub mod push;
pub mod runner;
pub mod scene;
pub mod testing;

pub use config::{SimConfig, SimMode};
pub use engine::MujocoSim;
pub use runner::{Counters, ErrorByteFault, SimRunner, TickReport};
pub use scene::{Scene, SceneError};

//! The full-stack hardware tests' rig lives in the integration harness (shared with
//! `tools/fault-matrix`).
#![allow(unused_imports)]

pub use artemis_integration::hw_rig::*;

//! BEAR actuator protocol over RS-485 (byte-level notes: `docs/PROTOCOLS.md` §1).
//!
//! - [`packet`]: framing, checksum, status replies, stream resynchronisation.
//! - [`registers`]: typed register tables (f32 vs u32).
//! - [`error_byte`]: the reply error byte, self-clearing warnings vs real faults.
//! - [`bulk`]: the BULK_COMM cycle, one per chain per tick, decoded per device.
//! - [`driver`]: [`Bus`], transactions with deadlines and bounded retries over a [`Transport`].
//! - [`impedance`]: joint command (q_des, dq_des, tau_ff, kp, kd) to mode-3 registers through
//!   the gear ratios of Dissertation Table 2.1.
//! - [`bringup`]: check every actuator of a chain before enabling it.
#![deny(missing_docs)]

pub mod bringup;
pub mod bulk;
pub mod checksum;
pub mod driver;
pub mod error_byte;
pub mod impedance;
pub mod packet;
pub mod registers;
pub mod transport;

pub use bulk::{BulkCycle, DeviceReply, ReplyFault};
pub use driver::{BearError, Bus, BusConfig, BusStats, LastSeen, PingReply};
pub use error_byte::ErrorByte;
pub use registers::{ConfigReg, Mode, RegType, RegValue, StatusReg, TorqueEnable};
pub use transport::{OpenError, SerialTransport, Transport, wire_time};

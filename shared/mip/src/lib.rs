//! MicroStrain MIP protocol for the 3DM-CV7 (byte-level notes: `docs/PROTOCOLS.md` §2).
//!
//! - [`packet`]: framing, Fletcher checksum, fields, big-endian readers.
//! - [`parser`]: a streaming parser that resynchronises on garbage.
//! - [`commands`]: command builders, ACK/NACK, device info, decimation.
//! - [`data`]: filter data set 0x82 samples.
//! - [`driver`]: [`Cv7`], commands with deadlines and bounded retries, stream set-up.
#![deny(missing_docs)]

pub mod commands;
pub mod data;
pub mod driver;
pub mod packet;
pub mod parser;
pub mod transport;

pub use commands::{AckCode, DeviceInfo};
pub use data::FilterSample;
pub use driver::{Cv7, Cv7Config, Cv7Stats, MipError, StreamSetup};
pub use packet::{Packet, PacketBuilder, PacketError, decode_packet, fletcher};
pub use parser::StreamParser;
pub use transport::{SerialTransport, Transport};

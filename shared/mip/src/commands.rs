//! Command builders and reply decoding (docs/PROTOCOLS.md 2.4-2.6).

use crate::packet::{Packet, PacketBuilder, PacketError, be};

/// Descriptor sets.
pub mod set {
    /// Base commands.
    pub const BASE: u8 = 0x01;
    /// 3DM commands.
    pub const THREE_DM: u8 = 0x0C;
    /// Sensor (IMU) data.
    pub const SENSOR: u8 = 0x80;
    /// Filter (estimation) data.
    pub const FILTER: u8 = 0x82;
}

/// Base command descriptors (set 0x01).
pub mod base {
    /// Ping.
    pub const PING: u8 = 0x01;
    /// Set to idle (stop streaming).
    pub const SET_IDLE: u8 = 0x02;
    /// Get device info.
    pub const GET_DEVICE_INFO: u8 = 0x03;
    /// Get device descriptors.
    pub const GET_DEVICE_DESCRIPTORS: u8 = 0x04;
    /// Resume.
    pub const RESUME: u8 = 0x06;
    /// Device info reply field.
    pub const REPLY_DEVICE_INFO: u8 = 0x81;
    /// Device descriptors reply field.
    pub const REPLY_DEVICE_DESCRIPTORS: u8 = 0x82;
}

/// 3DM command descriptors (set 0x0C).
pub mod three_dm {
    /// Get base rate (generic, 7-series).
    pub const GET_BASE_RATE: u8 = 0x0E;
    /// Message format (generic, 7-series).
    pub const MESSAGE_FORMAT: u8 = 0x0F;
    /// Datastream control.
    pub const DATASTREAM_CONTROL: u8 = 0x11;
    /// Base rate reply field.
    pub const REPLY_BASE_RATE: u8 = 0x8E;
    /// Message format reply field.
    pub const REPLY_MESSAGE_FORMAT: u8 = 0x8F;
    /// Datastream control reply field.
    pub const REPLY_DATASTREAM: u8 = 0x85;
}

/// Filter data-set (0x82) field descriptors.
pub mod filter {
    /// Attitude quaternion (w, x, y, z), u16 valid.
    pub const ATTITUDE_QUATERNION: u8 = 0x03;
    /// Compensated angular rate, rad/s, u16 valid.
    pub const COMP_ANGULAR_RATE: u8 = 0x0E;
    /// Filter status.
    pub const FILTER_STATUS: u8 = 0x10;
    /// Compensated acceleration (includes gravity), m/s^2, u16 valid.
    pub const COMP_ACCEL: u8 = 0x1C;
}

/// Shared data fields valid in any data set.
pub mod shared {
    /// Reference timestamp: u64 ns since initialization.
    pub const REFERENCE_TIMESTAMP: u8 = 0xD5;
}

/// Global ACK/NACK field descriptor.
pub const ACK_NACK: u8 = 0xF1;

/// Function selector: write / use new settings.
pub const FN_WRITE: u8 = 0x01;
/// Function selector: read current settings.
pub const FN_READ: u8 = 0x02;

/// ACK/NACK error codes.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum AckCode {
    /// 0x00.
    Ok,
    /// 0x01.
    UnknownCommand,
    /// 0x02.
    InvalidChecksum,
    /// 0x03.
    InvalidParameter,
    /// 0x04.
    CommandFailed,
    /// 0x05.
    DeviceTimeout,
    /// Anything else.
    Other(u8),
}

impl AckCode {
    /// From the wire byte.
    pub fn from_u8(b: u8) -> AckCode {
        match b {
            0x00 => AckCode::Ok,
            0x01 => AckCode::UnknownCommand,
            0x02 => AckCode::InvalidChecksum,
            0x03 => AckCode::InvalidParameter,
            0x04 => AckCode::CommandFailed,
            0x05 => AckCode::DeviceTimeout,
            x => AckCode::Other(x),
        }
    }

    /// Wire byte.
    pub fn to_u8(self) -> u8 {
        match self {
            AckCode::Ok => 0,
            AckCode::UnknownCommand => 1,
            AckCode::InvalidChecksum => 2,
            AckCode::InvalidParameter => 3,
            AckCode::CommandFailed => 4,
            AckCode::DeviceTimeout => 5,
            AckCode::Other(x) => x,
        }
    }
}

impl std::fmt::Display for AckCode {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            AckCode::Ok => f.write_str("ok"),
            AckCode::UnknownCommand => f.write_str("unknown command"),
            AckCode::InvalidChecksum => f.write_str("invalid checksum"),
            AckCode::InvalidParameter => f.write_str("invalid parameter"),
            AckCode::CommandFailed => f.write_str("command failed"),
            AckCode::DeviceTimeout => f.write_str("internal device timeout"),
            AckCode::Other(x) => write!(f, "error code 0x{x:02X}"),
        }
    }
}

/// A single-field command packet.
pub fn command(
    buf: &mut [u8],
    desc_set: u8,
    desc: u8,
    payload: &[u8],
) -> Result<usize, PacketError> {
    let mut b = PacketBuilder::new(buf, desc_set);
    b.field(desc, payload);
    b.finish()
}

/// Generic Message Format (0x0C/0x0F) payload for `data_set` with `(field, decimation)` pairs.
/// Writes into `out` and returns the payload length.
pub fn message_format_payload(
    out: &mut [u8; 253],
    data_set: u8,
    fields: &[(u8, u16)],
) -> Result<usize, PacketError> {
    let n = 3 + 3 * fields.len();
    if n > out.len() {
        return Err(PacketError::TooLong);
    }
    out[0] = FN_WRITE;
    out[1] = data_set;
    out[2] = fields.len() as u8;
    for (i, &(d, dec)) in fields.iter().enumerate() {
        out[3 + 3 * i] = d;
        out[4 + 3 * i..6 + 3 * i].copy_from_slice(&dec.to_be_bytes());
    }
    Ok(n)
}

/// The ACK/NACK for command `cmd` in a reply packet, and the response field following it.
pub fn find_ack<'a>(
    p: &Packet<'a>,
    cmd: u8,
) -> Option<(AckCode, Option<crate::packet::Field<'a>>)> {
    let mut it = p.fields();
    while let Some(Ok(f)) = it.next() {
        if f.desc == ACK_NACK && f.payload.len() >= 2 && f.payload[0] == cmd {
            let code = AckCode::from_u8(f.payload[1]);
            let resp = match it.next() {
                Some(Ok(r)) if r.desc != ACK_NACK => Some(r),
                _ => None,
            };
            return Some((code, resp));
        }
    }
    None
}

/// Device information (base 0x03 reply field 0x81).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct DeviceInfo {
    /// Firmware version (1234 means "1.2.34").
    pub firmware_version: u16,
    /// Model name.
    pub model_name: [u8; 16],
    /// Model number.
    pub model_number: [u8; 16],
    /// Serial number.
    pub serial_number: [u8; 16],
    /// Lot number.
    pub lot_number: [u8; 16],
    /// Device options.
    pub options: [u8; 16],
}

fn text(b: &[u8; 16]) -> &str {
    let s = std::str::from_utf8(b).unwrap_or("?");
    s.trim_matches(|c: char| c == '\0' || c.is_whitespace())
}

impl DeviceInfo {
    /// Decode the 0x81 field payload.
    pub fn decode(payload: &[u8]) -> Option<DeviceInfo> {
        if payload.len() < 2 + 5 * 16 {
            return None;
        }
        let mut d = DeviceInfo {
            firmware_version: be::u16(payload, 0)?,
            ..Default::default()
        };
        for (i, dst) in [
            &mut d.model_name,
            &mut d.model_number,
            &mut d.serial_number,
            &mut d.lot_number,
            &mut d.options,
        ]
        .into_iter()
        .enumerate()
        {
            dst.copy_from_slice(&payload[2 + 16 * i..18 + 16 * i]);
        }
        Some(d)
    }

    /// Encode as the 0x81 field payload.
    pub fn encode(&self) -> [u8; 82] {
        let mut o = [0u8; 82];
        o[0..2].copy_from_slice(&self.firmware_version.to_be_bytes());
        for (i, s) in [
            &self.model_name,
            &self.model_number,
            &self.serial_number,
            &self.lot_number,
            &self.options,
        ]
        .into_iter()
        .enumerate()
        {
            o[2 + 16 * i..18 + 16 * i].copy_from_slice(s);
        }
        o
    }

    /// Model name text.
    pub fn model(&self) -> &str {
        text(&self.model_name)
    }

    /// Serial number text.
    pub fn serial(&self) -> &str {
        text(&self.serial_number)
    }

    /// "major.minor.patch" of the firmware version.
    pub fn firmware(&self) -> String {
        let v = self.firmware_version;
        format!("{}.{}.{:02}", v / 1000, (v / 100) % 10, v % 100)
    }

    /// Fixed 16-byte text field.
    pub fn pad(s: &str) -> [u8; 16] {
        let mut o = [b' '; 16];
        for (d, c) in o.iter_mut().zip(s.bytes()) {
            *d = c;
        }
        o
    }
}

/// Decimation for `target_hz` from `base_hz`: the nearest integer divider, and the rate it
/// actually gives. `None` if either is zero or the target exceeds the base rate.
pub fn decimation(base_hz: u16, target_hz: u16) -> Option<(u16, f64)> {
    if base_hz == 0 || target_hz == 0 || target_hz > base_hz {
        return None;
    }
    let d = ((base_hz as f64 / target_hz as f64).round() as u32).clamp(1, 65535) as u16;
    Some((d, base_hz as f64 / d as f64))
}

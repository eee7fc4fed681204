//! Frame codec (docs/PROTOCOLS.md 1.2-1.4): `FF FF ID LEN INSTR|ERR PARAMS|DATA CHK`.
//!
//! Everything here works on caller-provided buffers, so the per-cycle path allocates nothing.
//! Decoding never panics on any input.

use crate::checksum::checksum;
use crate::error_byte::ErrorByte;
use crate::registers::{RegType, RegValue};

/// The two header bytes.
pub const HEADER: [u8; 2] = [0xFF, 0xFF];
/// Broadcast ID (used by BULK_COMM).
pub const BROADCAST_ID: u8 = 0xFE;
/// Highest ID a reply may carry (CBEAR drops replies above 0xFD).
pub const MAX_REPLY_ID: u8 = 0xFD;
/// Largest LEN accepted (CBEAR drops replies with LEN over 250).
pub const MAX_LEN: u8 = 250;
/// Largest frame: LEN + 4.
pub const MAX_FRAME: usize = MAX_LEN as usize + 4;

/// Instruction codes (docs/PROTOCOLS.md 1.3).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[repr(u8)]
pub enum Instruction {
    /// Ping; replies with 4 data bytes (version info, layout UNCONFIRMED).
    Ping = 0x01,
    /// Read status registers.
    ReadStat = 0x02,
    /// Write status registers (no reply).
    WriteStat = 0x03,
    /// Read config registers.
    ReadCfg = 0x04,
    /// Write config registers (no reply).
    WriteCfg = 0x05,
    /// Store config to flash (no reply).
    SaveCfg = 0x06,
    /// Set absolute position: f32 position, f32 tolerance (no reply).
    SetAbsPos = 0x08,
    /// Bulk read/write to several actuators.
    BulkComm = 0x12,
}

impl Instruction {
    /// Instruction from its code.
    pub fn from_u8(b: u8) -> Option<Instruction> {
        Some(match b {
            0x01 => Instruction::Ping,
            0x02 => Instruction::ReadStat,
            0x03 => Instruction::WriteStat,
            0x04 => Instruction::ReadCfg,
            0x05 => Instruction::WriteCfg,
            0x06 => Instruction::SaveCfg,
            0x08 => Instruction::SetAbsPos,
            0x12 => Instruction::BulkComm,
            _ => return None,
        })
    }
}

/// Errors building a frame.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
pub enum EncodeError {
    /// The output buffer cannot hold the frame.
    #[error("output buffer of {capacity} bytes too small for a BEAR frame")]
    BufferTooSmall {
        /// Buffer size.
        capacity: usize,
    },
    /// More parameters than LEN can describe.
    #[error("frame parameters exceed the maximum LEN of {MAX_LEN}")]
    TooLong,
    /// ID 0xFF cannot be sent (it would look like a header).
    #[error("ID 0x{0:02X} is not addressable")]
    BadId(u8),
    /// A bulk cycle is malformed.
    #[error("bulk cycle: {0}")]
    Bulk(&'static str),
}

/// Builds one frame in place: header, ID, placeholder LEN, instruction (or error byte), then
/// pushed parameters; [`FrameBuilder::finish`] fills LEN and the checksum.
pub struct FrameBuilder<'a> {
    buf: &'a mut [u8],
    pos: usize,
    overflow: bool,
}

impl<'a> FrameBuilder<'a> {
    /// Start a frame to `id` with `code` in byte 4 (an instruction, or an error byte for replies).
    pub fn new(buf: &'a mut [u8], id: u8, code: u8) -> Result<Self, EncodeError> {
        if id == 0xFF {
            return Err(EncodeError::BadId(id));
        }
        if buf.len() < 6 {
            return Err(EncodeError::BufferTooSmall {
                capacity: buf.len(),
            });
        }
        buf[0] = 0xFF;
        buf[1] = 0xFF;
        buf[2] = id;
        buf[3] = 0;
        buf[4] = code;
        Ok(FrameBuilder {
            buf,
            pos: 5,
            overflow: false,
        })
    }

    /// Append one byte.
    #[inline]
    pub fn push(&mut self, b: u8) -> &mut Self {
        // Keep one byte for the checksum.
        if self.pos + 1 < self.buf.len() && self.pos < MAX_FRAME - 1 {
            self.buf[self.pos] = b;
            self.pos += 1;
        } else {
            self.overflow = true;
        }
        self
    }

    /// Append bytes.
    #[inline]
    pub fn extend(&mut self, bs: &[u8]) -> &mut Self {
        for &b in bs {
            self.push(b);
        }
        self
    }

    /// Append a register value (4 bytes LE).
    #[inline]
    pub fn value(&mut self, v: RegValue) -> &mut Self {
        self.extend(&v.to_le_bytes())
    }

    /// Fill LEN and checksum; returns the frame length.
    pub fn finish(self) -> Result<usize, EncodeError> {
        if self.overflow {
            return Err(if self.pos >= MAX_FRAME - 1 {
                EncodeError::TooLong
            } else {
                EncodeError::BufferTooSmall {
                    capacity: self.buf.len(),
                }
            });
        }
        let len = self.pos - 5 + 2;
        if len > MAX_LEN as usize {
            return Err(EncodeError::TooLong);
        }
        self.buf[3] = len as u8;
        self.buf[self.pos] = checksum(&self.buf[2..self.pos]);
        Ok(self.pos + 1)
    }
}

/// `PING` to `id`.
pub fn encode_ping(buf: &mut [u8], id: u8) -> Result<usize, EncodeError> {
    FrameBuilder::new(buf, id, Instruction::Ping as u8)?.finish()
}

/// `READ_STAT` / `READ_CFG` of several registers by address.
pub fn encode_read(
    buf: &mut [u8],
    id: u8,
    instr: Instruction,
    addrs: &[u8],
) -> Result<usize, EncodeError> {
    let mut f = FrameBuilder::new(buf, id, instr as u8)?;
    f.extend(addrs);
    f.finish()
}

/// `WRITE_STAT` / `WRITE_CFG` of several `(address, value)` pairs.
pub fn encode_write(
    buf: &mut [u8],
    id: u8,
    instr: Instruction,
    pairs: &[(u8, RegValue)],
) -> Result<usize, EncodeError> {
    let mut f = FrameBuilder::new(buf, id, instr as u8)?;
    for &(a, v) in pairs {
        f.push(a).value(v);
    }
    f.finish()
}

/// A status reply, as the actuator (or the emulator) sends it.
pub fn encode_status(
    buf: &mut [u8],
    id: u8,
    error: ErrorByte,
    values: &[RegValue],
) -> Result<usize, EncodeError> {
    let mut f = FrameBuilder::new(buf, id, error.0)?;
    for &v in values {
        f.value(v);
    }
    f.finish()
}

/// Why bytes are not a valid frame.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
pub enum DecodeError {
    /// Fewer bytes than the frame needs.
    #[error("frame truncated: have {have} bytes, need {need}")]
    Truncated {
        /// Bytes available.
        have: usize,
        /// Bytes needed.
        need: usize,
    },
    /// Does not start with FF FF.
    #[error("frame does not start with FF FF")]
    BadHeader,
    /// LEN out of range.
    #[error("frame from ID {id} has invalid LEN {len}")]
    BadLength {
        /// ID byte.
        id: u8,
        /// LEN byte.
        len: u8,
    },
    /// Reply ID above 0xFD.
    #[error("reply carries invalid ID 0x{0:02X}")]
    BadId(u8),
    /// Checksum mismatch.
    #[error("checksum mismatch from ID {id}: computed 0x{computed:02X}, received 0x{received:02X}")]
    Checksum {
        /// ID byte (may itself be corrupted).
        id: u8,
        /// Checksum computed over the frame.
        computed: u8,
        /// Checksum byte received.
        received: u8,
    },
    /// Error byte without bit 7.
    #[error("reply from ID {id} has invalid error byte 0x{byte:02X} (bit 7 clear)")]
    InvalidErrorByte {
        /// Replying ID.
        id: u8,
        /// The byte.
        byte: u8,
    },
    /// Data length is not a multiple of 4 or not what was asked for.
    #[error("reply from ID {id} carries {got} data bytes, expected {expected}")]
    DataLength {
        /// Replying ID.
        id: u8,
        /// Bytes received.
        got: usize,
        /// Bytes expected.
        expected: usize,
    },
}

/// A checked frame: ID, byte 4 (instruction or error byte) and the parameter/data bytes.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct RawFrame<'a> {
    /// ID byte.
    pub id: u8,
    /// Instruction (host frames) or error byte (replies).
    pub code: u8,
    /// Parameters or data.
    pub params: &'a [u8],
}

/// Check one frame that starts at `bytes[0]`; returns it and its total length.
pub fn decode_frame(bytes: &[u8]) -> Result<(RawFrame<'_>, usize), DecodeError> {
    if bytes.len() < 4 {
        return Err(DecodeError::Truncated {
            have: bytes.len(),
            need: 6,
        });
    }
    if bytes[0] != 0xFF || bytes[1] != 0xFF {
        return Err(DecodeError::BadHeader);
    }
    let id = bytes[2];
    let len = bytes[3];
    if !(2..=MAX_LEN).contains(&len) {
        return Err(DecodeError::BadLength { id, len });
    }
    let total = len as usize + 4;
    if bytes.len() < total {
        return Err(DecodeError::Truncated {
            have: bytes.len(),
            need: total,
        });
    }
    let computed = checksum(&bytes[2..total - 1]);
    let received = bytes[total - 1];
    if computed != received {
        return Err(DecodeError::Checksum {
            id,
            computed,
            received,
        });
    }
    Ok((
        RawFrame {
            id,
            code: bytes[4],
            params: &bytes[5..total - 1],
        },
        total,
    ))
}

/// A decoded status reply.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct StatusPacket<'a> {
    /// Replying actuator.
    pub id: u8,
    /// Error byte.
    pub error: ErrorByte,
    /// Register data, 4 bytes per register.
    pub data: &'a [u8],
}

impl StatusPacket<'_> {
    /// Number of 4-byte values.
    #[inline]
    pub fn count(&self) -> usize {
        self.data.len() / 4
    }

    /// Value `i` decoded as `ty`, or `None` past the end.
    #[inline]
    pub fn value(&self, i: usize, ty: RegType) -> Option<RegValue> {
        let b = self.data.get(i * 4..i * 4 + 4)?;
        Some(RegValue::from_le_bytes(ty, [b[0], b[1], b[2], b[3]]))
    }
}

/// Check a status reply at `bytes[0]`; returns it and its total length.
pub fn decode_status(bytes: &[u8]) -> Result<(StatusPacket<'_>, usize), DecodeError> {
    let (f, n) = decode_frame(bytes)?;
    if f.id > MAX_REPLY_ID {
        return Err(DecodeError::BadId(f.id));
    }
    let error = ErrorByte(f.code);
    if !error.is_valid() {
        return Err(DecodeError::InvalidErrorByte {
            id: f.id,
            byte: f.code,
        });
    }
    if f.params.len() % 4 != 0 {
        return Err(DecodeError::DataLength {
            id: f.id,
            got: f.params.len(),
            expected: f.params.len() / 4 * 4,
        });
    }
    Ok((
        StatusPacket {
            id: f.id,
            error,
            data: f.params,
        },
        n,
    ))
}

/// Result of scanning a byte stream for the next frame.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Scan {
    /// A complete frame (checksum not yet checked) at `start..start+len`.
    Frame {
        /// Offset of the first 0xFF.
        start: usize,
        /// Total frame length.
        len: usize,
    },
    /// A header was found at `start` but the frame is not complete yet.
    Partial {
        /// Offset of the first 0xFF.
        start: usize,
    },
    /// No header in the buffer; all bytes before `keep_from` are garbage.
    Nothing {
        /// Bytes before this offset can be discarded (a trailing lone 0xFF is kept).
        keep_from: usize,
    },
}

/// Find the next plausible frame in `buf`, skipping garbage before FF FF and headers with an
/// impossible LEN (CBEAR/ww-bear resynchronise the same way).
pub fn scan(buf: &[u8]) -> Scan {
    let mut i = 0;
    while i + 1 < buf.len() {
        if buf[i] == 0xFF && buf[i + 1] == 0xFF {
            // FF FF FF ...: the ID can never be 0xFF, so slide by one.
            if i + 2 < buf.len() && buf[i + 2] == 0xFF {
                i += 1;
                continue;
            }
            if i + 3 >= buf.len() {
                return Scan::Partial { start: i };
            }
            let len = buf[i + 3];
            if !(2..=MAX_LEN).contains(&len) {
                i += 2;
                continue;
            }
            let total = len as usize + 4;
            if i + total <= buf.len() {
                return Scan::Frame {
                    start: i,
                    len: total,
                };
            }
            return Scan::Partial { start: i };
        }
        i += 1;
    }
    let keep_from = if buf.last() == Some(&0xFF) {
        buf.len() - 1
    } else {
        buf.len()
    };
    Scan::Nothing { keep_from }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn scan_skips_garbage_and_bad_len() {
        let mut b = vec![0x00, 0x12, 0xFF, 0xFF, 0x01, 0xFF];
        b.extend_from_slice(&[0xFF, 0xFF, 0x01, 0x02, 0x01, 0xFB]);
        match scan(&b) {
            Scan::Frame { start, len } => {
                assert_eq!(len, 6);
                let (f, _) = decode_frame(&b[start..]).unwrap();
                assert_eq!(f.id, 1);
            }
            other => panic!("{other:?}"),
        }
        assert_eq!(scan(&[1, 2, 0xFF]), Scan::Nothing { keep_from: 2 });
        assert_eq!(scan(&[1, 0xFF, 0xFF, 3]), Scan::Partial { start: 1 });
    }
}

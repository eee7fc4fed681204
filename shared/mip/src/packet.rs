//! MIP framing (docs/PROTOCOLS.md 2.2-2.3): `75 65 SET LEN {FIELD_LEN FIELD_DESC payload}* A B`.
//! Multi-byte values are big-endian. Nothing here allocates or panics on any input.

/// First sync byte ('u').
pub const SYNC1: u8 = 0x75;
/// Second sync byte ('e').
pub const SYNC2: u8 = 0x65;
/// Header bytes before the payload.
pub const HEADER_LEN: usize = 4;
/// Largest packet: 4 header + 255 payload + 2 checksum.
pub const MAX_PACKET: usize = 261;

/// Fletcher-16 variant over `bytes` (from SYNC1 through the last payload byte): returns (A, B).
#[inline]
pub fn fletcher(bytes: &[u8]) -> (u8, u8) {
    let mut a = 0u8;
    let mut b = 0u8;
    for &x in bytes {
        a = a.wrapping_add(x);
        b = b.wrapping_add(a);
    }
    (a, b)
}

/// Errors building or decoding a packet.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
pub enum PacketError {
    /// Output buffer too small or payload over 255 bytes.
    #[error("MIP packet too long for the buffer or the 255-byte payload limit")]
    TooLong,
    /// A field's payload over 253 bytes.
    #[error("MIP field 0x{0:02X} payload too long")]
    FieldTooLong(u8),
    /// Descriptor set 0x00 or field descriptor 0x00.
    #[error("descriptor 0x00 is invalid")]
    InvalidDescriptor,
    /// Not enough bytes.
    #[error("MIP packet truncated: have {have} bytes, need {need}")]
    Truncated {
        /// Bytes available.
        have: usize,
        /// Bytes needed.
        need: usize,
    },
    /// Does not start with 75 65.
    #[error("MIP packet does not start with 75 65")]
    BadSync,
    /// Checksum mismatch.
    #[error(
        "MIP checksum mismatch in set 0x{desc_set:02X}: computed {computed:04X}, received {received:04X}"
    )]
    Checksum {
        /// Descriptor set byte.
        desc_set: u8,
        /// Computed (A<<8|B).
        computed: u16,
        /// Received.
        received: u16,
    },
    /// A field runs past the payload or is shorter than its header.
    #[error("MIP field at payload offset {offset} has invalid length {len}")]
    BadField {
        /// Offset in the payload.
        offset: usize,
        /// FIELD_LEN byte.
        len: u8,
    },
}

/// Builds one packet in place.
pub struct PacketBuilder<'a> {
    buf: &'a mut [u8],
    pos: usize,
    err: Option<PacketError>,
}

impl<'a> PacketBuilder<'a> {
    /// Start a packet in descriptor set `desc_set`.
    pub fn new(buf: &'a mut [u8], desc_set: u8) -> Self {
        let mut err = None;
        if desc_set == 0 {
            err = Some(PacketError::InvalidDescriptor);
        }
        if buf.len() < HEADER_LEN + 2 {
            err = Some(PacketError::TooLong);
            return PacketBuilder { buf, pos: 0, err };
        }
        buf[0] = SYNC1;
        buf[1] = SYNC2;
        buf[2] = desc_set;
        buf[3] = 0;
        PacketBuilder {
            buf,
            pos: HEADER_LEN,
            err,
        }
    }

    /// Append a field with descriptor `desc` and big-endian `payload`.
    pub fn field(&mut self, desc: u8, payload: &[u8]) -> &mut Self {
        if desc == 0 {
            self.err.get_or_insert(PacketError::InvalidDescriptor);
        }
        if payload.len() > 253 {
            self.err.get_or_insert(PacketError::FieldTooLong(desc));
            return self;
        }
        let flen = payload.len() + 2;
        if self.pos + flen + 2 > self.buf.len() || self.pos + flen - HEADER_LEN > 255 {
            self.err.get_or_insert(PacketError::TooLong);
            return self;
        }
        self.buf[self.pos] = flen as u8;
        self.buf[self.pos + 1] = desc;
        self.buf[self.pos + 2..self.pos + flen].copy_from_slice(payload);
        self.pos += flen;
        self
    }

    /// Fill LEN and the checksum; returns the packet length.
    pub fn finish(self) -> Result<usize, PacketError> {
        if let Some(e) = self.err {
            return Err(e);
        }
        self.buf[3] = (self.pos - HEADER_LEN) as u8;
        let (a, b) = fletcher(&self.buf[..self.pos]);
        self.buf[self.pos] = a;
        self.buf[self.pos + 1] = b;
        Ok(self.pos + 2)
    }
}

/// A checked packet.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Packet<'a> {
    /// Descriptor set.
    pub desc_set: u8,
    /// Payload (the fields).
    pub payload: &'a [u8],
}

/// One field.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Field<'a> {
    /// Field descriptor.
    pub desc: u8,
    /// Field payload (big-endian values).
    pub payload: &'a [u8],
}

impl<'a> Packet<'a> {
    /// Iterate the fields; a malformed field ends the walk with an error.
    pub fn fields(&self) -> Fields<'a> {
        Fields {
            payload: self.payload,
            pos: 0,
        }
    }
}

/// Field iterator.
pub struct Fields<'a> {
    payload: &'a [u8],
    pos: usize,
}

impl<'a> Iterator for Fields<'a> {
    type Item = Result<Field<'a>, PacketError>;
    fn next(&mut self) -> Option<Self::Item> {
        if self.pos >= self.payload.len() {
            return None;
        }
        let len = self.payload[self.pos];
        let end = self.pos + len as usize;
        if len < 2 || end > self.payload.len() {
            let offset = self.pos;
            self.pos = self.payload.len();
            return Some(Err(PacketError::BadField { offset, len }));
        }
        let f = Field {
            desc: self.payload[self.pos + 1],
            payload: &self.payload[self.pos + 2..end],
        };
        self.pos = end;
        Some(Ok(f))
    }
}

/// Check one packet at `bytes[0]`; returns it and its total length.
pub fn decode_packet(bytes: &[u8]) -> Result<(Packet<'_>, usize), PacketError> {
    if bytes.len() < HEADER_LEN {
        return Err(PacketError::Truncated {
            have: bytes.len(),
            need: HEADER_LEN + 2,
        });
    }
    if bytes[0] != SYNC1 || bytes[1] != SYNC2 {
        return Err(PacketError::BadSync);
    }
    let total = bytes[3] as usize + HEADER_LEN + 2;
    if bytes.len() < total {
        return Err(PacketError::Truncated {
            have: bytes.len(),
            need: total,
        });
    }
    let (a, b) = fletcher(&bytes[..total - 2]);
    let received = u16::from_be_bytes([bytes[total - 2], bytes[total - 1]]);
    let computed = u16::from_be_bytes([a, b]);
    if computed != received {
        return Err(PacketError::Checksum {
            desc_set: bytes[2],
            computed,
            received,
        });
    }
    if bytes[2] == 0 {
        return Err(PacketError::InvalidDescriptor);
    }
    Ok((
        Packet {
            desc_set: bytes[2],
            payload: &bytes[HEADER_LEN..total - 2],
        },
        total,
    ))
}

/// Big-endian readers that never panic.
pub mod be {
    /// u16 at `o`.
    #[inline]
    pub fn u16(b: &[u8], o: usize) -> Option<u16> {
        Some(u16::from_be_bytes(b.get(o..o + 2)?.try_into().ok()?))
    }
    /// u32 at `o`.
    #[inline]
    pub fn u32(b: &[u8], o: usize) -> Option<u32> {
        Some(u32::from_be_bytes(b.get(o..o + 4)?.try_into().ok()?))
    }
    /// u64 at `o`.
    #[inline]
    pub fn u64(b: &[u8], o: usize) -> Option<u64> {
        Some(u64::from_be_bytes(b.get(o..o + 8)?.try_into().ok()?))
    }
    /// f32 at `o`.
    #[inline]
    pub fn f32(b: &[u8], o: usize) -> Option<f32> {
        Some(f32::from_bits(u32(b, o)?))
    }
}

//! Filter data set 0x82 samples (docs/PROTOCOLS.md 2.8-2.9).

use crate::commands::{filter, set, shared};
use crate::packet::{Packet, PacketBuilder, PacketError, be};

/// One decoded 0x82 packet. Fields absent from the packet keep `valid == false`.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct FilterSample {
    /// Attitude quaternion (w, x, y, z), NED to vehicle.
    pub quaternion_wxyz: [f32; 4],
    /// The quaternion field was present with valid flag 1.
    pub quaternion_valid: bool,
    /// Compensated angular rate, rad/s, vehicle frame.
    pub angular_rate: [f32; 3],
    /// The angular rate field was present with valid flag 1.
    pub angular_rate_valid: bool,
    /// Compensated acceleration including gravity, m/s^2, vehicle frame.
    pub acceleration: [f32; 3],
    /// The acceleration field was present with valid flag 1.
    pub acceleration_valid: bool,
    /// Device reference time, ns since its initialization, if the field was present.
    pub reference_time_ns: Option<u64>,
}

/// Why a data packet is not a filter sample.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
pub enum DataError {
    /// Not descriptor set 0x82.
    #[error("packet is in descriptor set 0x{0:02X}, not filter data 0x82")]
    WrongSet(u8),
    /// A known field has the wrong length.
    #[error("filter field 0x{desc:02X} has {len} payload bytes, expected {expected}")]
    FieldLength {
        /// Field descriptor.
        desc: u8,
        /// Payload length.
        len: usize,
        /// Expected length.
        expected: usize,
    },
    /// Malformed fields.
    #[error("malformed filter packet: {0}")]
    Packet(#[from] PacketError),
}

fn vec3(p: &[u8]) -> [f32; 3] {
    [
        be::f32(p, 0).unwrap_or(f32::NAN),
        be::f32(p, 4).unwrap_or(f32::NAN),
        be::f32(p, 8).unwrap_or(f32::NAN),
    ]
}

impl FilterSample {
    /// Decode a 0x82 packet; unknown fields are skipped.
    pub fn decode(p: &Packet<'_>) -> Result<FilterSample, DataError> {
        if p.desc_set != set::FILTER {
            return Err(DataError::WrongSet(p.desc_set));
        }
        let mut s = FilterSample::default();
        for f in p.fields() {
            let f = f?;
            let need = |expected: usize| {
                if f.payload.len() == expected {
                    Ok(())
                } else {
                    Err(DataError::FieldLength {
                        desc: f.desc,
                        len: f.payload.len(),
                        expected,
                    })
                }
            };
            match f.desc {
                filter::ATTITUDE_QUATERNION => {
                    need(18)?;
                    let v = vec3(&f.payload[4..]);
                    s.quaternion_wxyz =
                        [be::f32(f.payload, 0).unwrap_or(f32::NAN), v[0], v[1], v[2]];
                    s.quaternion_valid = be::u16(f.payload, 16) == Some(1);
                }
                filter::COMP_ANGULAR_RATE => {
                    need(14)?;
                    s.angular_rate = vec3(f.payload);
                    s.angular_rate_valid = be::u16(f.payload, 12) == Some(1);
                }
                filter::COMP_ACCEL => {
                    need(14)?;
                    s.acceleration = vec3(f.payload);
                    s.acceleration_valid = be::u16(f.payload, 12) == Some(1);
                }
                shared::REFERENCE_TIMESTAMP => {
                    need(8)?;
                    s.reference_time_ns = be::u64(f.payload, 0);
                }
                _ => {}
            }
        }
        Ok(s)
    }

    /// Whether orientation, rate and acceleration all arrived valid.
    pub fn complete(&self) -> bool {
        self.quaternion_valid && self.angular_rate_valid && self.acceleration_valid
    }

    /// Encode as a 0x82 packet with the given fields (for emulators and tests).
    pub fn encode(&self, buf: &mut [u8], fields: &[u8]) -> Result<usize, PacketError> {
        let mut b = PacketBuilder::new(buf, set::FILTER);
        for &d in fields {
            match d {
                filter::ATTITUDE_QUATERNION => {
                    let mut o = [0u8; 18];
                    for (i, q) in self.quaternion_wxyz.iter().enumerate() {
                        o[4 * i..4 * i + 4].copy_from_slice(&q.to_be_bytes());
                    }
                    o[16..18].copy_from_slice(&u16::from(self.quaternion_valid).to_be_bytes());
                    b.field(d, &o);
                }
                filter::COMP_ANGULAR_RATE | filter::COMP_ACCEL => {
                    let (v, ok) = if d == filter::COMP_ACCEL {
                        (self.acceleration, self.acceleration_valid)
                    } else {
                        (self.angular_rate, self.angular_rate_valid)
                    };
                    let mut o = [0u8; 14];
                    for (i, x) in v.iter().enumerate() {
                        o[4 * i..4 * i + 4].copy_from_slice(&x.to_be_bytes());
                    }
                    o[12..14].copy_from_slice(&u16::from(ok).to_be_bytes());
                    b.field(d, &o);
                }
                shared::REFERENCE_TIMESTAMP => {
                    b.field(d, &self.reference_time_ns.unwrap_or(0).to_be_bytes());
                }
                _ => {}
            }
        }
        b.finish()
    }
}

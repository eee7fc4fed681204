//! `mip-stream`: the MIP receive path (`shared/mip`): `decode_packet` at every sync, the
//! resynchronising `StreamParser` fed whole and in chunks, field walking, the 0x82 filter
//! sample decoder, device-info and ACK decoding, and the CV7-to-contract conversion
//! (`artemis_hw::imu::to_imu_sample`).
//!
//! Input: `[chunking, stream…]`. Seeds are the 500 Hz filter stream of filter set 0x82 as the
//! CV7 emulator sends it (quaternion, compensated rate and acceleration, timestamp), built by
//! `FilterSample::encode`, plus command replies.
//!
//! Properties: every delivered packet is a checksum-valid packet of the input (Fletcher
//! computed here, not by the codec); chunking does not change what is delivered; the packet
//! counter matches; a finite non-zero quaternion converts to a unit quaternion.

use artemis_msgs::ImuSample;
use mip::commands::{self, ACK_NACK, filter, set, shared};
use mip::packet::{PacketBuilder, SYNC1, SYNC2};
use mip::{DeviceInfo, FilterSample, StreamParser, decode_packet};

use crate::Target;
use crate::mutate::{Dictionary, mutate};
use crate::rng::Rng;

const MAX_INPUT: usize = 4096;
const FIELDS: [u8; 4] = [
    filter::ATTITUDE_QUATERNION,
    filter::COMP_ANGULAR_RATE,
    filter::COMP_ACCEL,
    shared::REFERENCE_TIMESTAMP,
];

/// The MIP stream target.
pub struct MipStream {
    corpus: Vec<Vec<u8>>,
}

impl MipStream {
    /// Builds the seed corpus.
    pub fn new() -> Self {
        let mut rng = Rng::new(0x3165);
        MipStream {
            corpus: (0..32).map(|_| valid_stream(&mut rng)).collect(),
        }
    }
}

impl Default for MipStream {
    fn default() -> Self {
        Self::new()
    }
}

fn sample(rng: &mut Rng) -> FilterSample {
    let h = rng.uniform(-3.1, 3.1) / 2.0;
    FilterSample {
        quaternion_wxyz: [h.cos() as f32, 0.01, -0.02, h.sin() as f32],
        quaternion_valid: !rng.one_in(8),
        angular_rate: [rng.uniform(-1.0, 1.0) as f32, 0.1, -0.2],
        angular_rate_valid: true,
        acceleration: [0.1, -0.2, -9.8 + rng.uniform(-0.5, 0.5) as f32],
        acceleration_valid: true,
        reference_time_ns: Some(rng.next_u64() >> 20),
    }
}

/// `[chunking, packets…]`: filter samples, sometimes an ACK with a device-info reply.
fn valid_stream(rng: &mut Rng) -> Vec<u8> {
    let mut out = vec![rng.byte()];
    let mut buf = [0u8; 512];
    for _ in 0..1 + rng.below(6) {
        let k = if rng.one_in(5) {
            let mut b = PacketBuilder::new(&mut buf, set::BASE);
            b.field(ACK_NACK, &[commands::base::GET_DEVICE_INFO, 0]);
            b.field(
                commands::base::REPLY_DEVICE_INFO,
                &DeviceInfo::default().encode(),
            );
            b.finish()
        } else {
            let n = 1 + rng.below(FIELDS.len());
            sample(rng).encode(&mut buf, &FIELDS[..n])
        };
        let k = k.expect("seed packets fit");
        out.extend_from_slice(&buf[..k]);
    }
    out
}

/// Fletcher-16 as the MIP manual gives it, computed here rather than by the codec.
fn reference_fletcher(bytes: &[u8]) -> [u8; 2] {
    let (mut a, mut b) = (0u8, 0u8);
    for &x in bytes {
        a = a.wrapping_add(x);
        b = b.wrapping_add(a);
    }
    [a, b]
}

/// The bytes of a valid packet with this descriptor set and payload.
fn packet_bytes(desc_set: u8, payload: &[u8]) -> Vec<u8> {
    let mut v = vec![SYNC1, SYNC2, desc_set, payload.len() as u8];
    v.extend_from_slice(payload);
    let c = reference_fletcher(&v);
    v.extend_from_slice(&c);
    v
}

fn contains(hay: &[u8], needle: &[u8]) -> bool {
    hay.windows(needle.len()).any(|w| w == needle)
}

impl Target for MipStream {
    fn name(&self) -> &'static str {
        "mip-stream"
    }

    fn describe(&self) -> &'static str {
        "MIP stream: decode_packet at every sync, StreamParser whole and chunked, fields, filter samples, device info, ACKs, CV7-to-ImuSample; delivered packets must be checksum-valid packets of the input"
    }

    fn generate(&mut self, rng: &mut Rng, out: &mut Vec<u8>) {
        if rng.one_in(16) {
            let n = rng.below(MAX_INPUT);
            out.extend((0..n).map(|_| rng.byte()));
            return;
        }
        let seed = if rng.one_in(2) {
            valid_stream(rng)
        } else {
            rng.pick(&self.corpus).clone()
        };
        out.extend_from_slice(&seed);
        let dict = Dictionary {
            tokens: &[
                &[SYNC1, SYNC2],
                &[SYNC1],
                &[SYNC1, SYNC2, set::FILTER],
                &[SYNC1, SYNC2, 0x00],
                &[0xFF],
                &[18, filter::ATTITUDE_QUATERNION],
                &[14, filter::COMP_ACCEL],
                &[0, 0],
                &[1],
            ],
            text: false,
        };
        mutate(out, &self.corpus, &dict, rng, MAX_INPUT);
    }

    fn run(&mut self, input: &[u8]) -> Result<(), String> {
        let (chunking, stream) = match input {
            [a, rest @ ..] => (*a, rest),
            _ => return Ok(()),
        };
        for i in 0..stream.len() {
            if stream[i] != SYNC1 {
                continue;
            }
            if let Ok((p, n)) = decode_packet(&stream[i..]) {
                let want = packet_bytes(p.desc_set, p.payload);
                if n != want.len() || stream.get(i..i + n) != Some(&want[..]) || p.desc_set == 0 {
                    return Err(format!(
                        "decode_packet at {i} accepted a packet that is not valid there"
                    ));
                }
            }
        }
        // The whole stream at once, then in chunks: the same packets, each valid.
        let mut whole = Vec::new();
        let mut p1 = StreamParser::new();
        p1.feed(stream, |p| whole.push(packet_bytes(p.desc_set, p.payload)));
        let mut chunked = Vec::new();
        let mut p2 = StreamParser::new();
        let mut rng = Rng::new(u64::from(chunking));
        let mut at = 0;
        while at < stream.len() {
            let max = if rng.one_in(4) { 600 } else { 20 };
            let n = (1 + rng.below(max)).min(stream.len() - at);
            p2.feed(&stream[at..at + n], |p| {
                chunked.push(packet_bytes(p.desc_set, p.payload))
            });
            at += n;
        }
        if whole != chunked {
            return Err(format!(
                "chunking changed the packets: {} whole, {} chunked",
                whole.len(),
                chunked.len()
            ));
        }
        if p1.stats().packets != whole.len() as u64 {
            return Err(format!(
                "stats count {} packets, {} were delivered",
                p1.stats().packets,
                whole.len()
            ));
        }
        for w in &whole {
            if !contains(stream, w) {
                return Err(format!(
                    "the parser delivered a packet that is not in the input: {w:02X?}"
                ));
            }
            let (p, _) =
                decode_packet(w).map_err(|e| format!("re-decoding a delivered packet: {e}"))?;
            check_packet(&p)?;
        }
        Ok(())
    }
}

/// Everything the IMU process does with a packet; a finite sample converts to a unit quaternion.
fn check_packet(p: &mip::Packet<'_>) -> Result<(), String> {
    for f in p.fields().flatten() {
        let _ = DeviceInfo::decode(f.payload);
    }
    let _ = commands::find_ack(p, commands::base::GET_DEVICE_INFO);
    if let Ok(s) = FilterSample::decode(p) {
        let _ = s.complete();
        let mut m = ImuSample::default();
        artemis_hw::imu::to_imu_sample(&s, &mut m);
        let q = s.quaternion_wxyz.map(f64::from);
        let n2: f64 = q.iter().map(|x| x * x).sum();
        if n2.is_finite() && n2 > 1e-30 {
            let m2: f64 = m.quat.iter().map(|x| x * x).sum();
            if (m2 - 1.0).abs() > 1e-9 {
                return Err(format!(
                    "quaternion {q:?} converted to {:?}, not unit",
                    m.quat
                ));
            }
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn seeds_are_delivered_and_the_oracle_rejects_a_flipped_checksum() {
        let mut rng = Rng::new(2);
        let s = valid_stream(&mut rng);
        let mut n = 0;
        StreamParser::new().feed(&s[1..], |_| n += 1);
        assert!(n >= 1);
        assert!(MipStream::new().run(&s).is_ok());
        let (p, k) = decode_packet(&s[1..]).unwrap();
        let mut good = packet_bytes(p.desc_set, p.payload);
        assert_eq!(&good[..], &s[1..1 + k]);
        *good.last_mut().unwrap() ^= 1;
        assert!(decode_packet(&good).is_err());
    }
}

//! `bear-stream`: the BEAR reply path (`shared/bear`): `scan`, `decode_frame` and
//! `decode_status` at every header in the stream, then the driver's bulk cycle and a
//! `read_status` transaction on a test transport that delivers the stream in chunks.
//!
//! Input: `[devices, chunking, stream…]`. Seeds are the replies a chain sends to the hardware
//! process's bulk cycle (`shared/artemis-hw/src/chain.rs`: position, velocity, iq), built by
//! the codec's own encoder, with realistic values and error bytes.
//!
//! Properties: a decoded frame lies inside the input, starts with FF FF, has the LEN it claims
//! and a checksum that a separate computation confirms; a bulk or read reply accepted by the
//! driver is a checksum-valid frame of the stream, with the right ID, error byte and data.

use std::io;
use std::time::Instant;

use bear::packet::{self, MAX_LEN, Scan};
use bear::{BulkCycle, Bus, BusConfig, DeviceReply, ErrorByte, RegValue, StatusReg, Transport};

use crate::Target;
use crate::mutate::{Dictionary, mutate};
use crate::rng::Rng;

const READ: [StatusReg; 3] = [
    StatusReg::PresentPosition,
    StatusReg::PresentVelocity,
    StatusReg::PresentIq,
];
const WRITE: [StatusReg; 4] = [
    StatusReg::TorqueEnable,
    StatusReg::GoalPosition,
    StatusReg::GoalVelocity,
    StatusReg::GoalIq,
];
const MAX_INPUT: usize = 2048;

/// The BEAR stream target.
pub struct BearStream {
    corpus: Vec<Vec<u8>>,
}

impl BearStream {
    /// Builds the seed corpus.
    pub fn new() -> Self {
        let mut rng = Rng::new(0xBEA2);
        let corpus = (0..32).map(|_| valid_stream(&mut rng)).collect();
        BearStream { corpus }
    }
}

impl Default for BearStream {
    fn default() -> Self {
        Self::new()
    }
}

/// One chain's replies to a bulk cycle: `[devices, chunking, frames…]`.
fn valid_stream(rng: &mut Rng) -> Vec<u8> {
    let n = 1 + rng.below(10);
    let mut out = vec![n as u8, rng.byte()];
    let mut buf = [0u8; packet::MAX_FRAME];
    for id in 1..=n as u8 {
        let warn = if rng.one_in(4) { rng.byte() & 0x7F } else { 0 };
        let values = [
            RegValue::F32(rng.uniform(-3.0, 3.0) as f32),
            RegValue::F32(rng.uniform(-20.0, 20.0) as f32),
            RegValue::F32(rng.uniform(-40.0, 40.0) as f32),
        ];
        let k = packet::encode_status(&mut buf, id, ErrorByte(0x80 | warn), &values)
            .expect("a three-value status reply fits a frame");
        out.extend_from_slice(&buf[..k]);
    }
    out
}

impl Target for BearStream {
    fn name(&self) -> &'static str {
        "bear-stream"
    }

    fn describe(&self) -> &'static str {
        "BEAR replies: scan/decode_frame/decode_status at every header, the driver's bulk cycle and read_status on a chunked test transport; accepted frames must be checksum-valid frames of the stream"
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
                &[0xFF, 0xFF],
                &[0xFF, 0xFF, 0xFF],
                &[0xFF],
                &[0xFE],
                &[0x80],
                &[MAX_LEN],
                &[MAX_LEN + 1],
                &[0x0E],
            ],
            text: false,
        };
        mutate(out, &self.corpus, &dict, rng, MAX_INPUT);
    }

    fn run(&mut self, input: &[u8]) -> Result<(), String> {
        let (n_dev, chunking, stream) = match input {
            // At most 12 devices: a bulk request for more does not fit LEN with 4 written registers.
            [a, b, rest @ ..] => (1 + (*a as usize % 12), *b, rest),
            _ => return Ok(()),
        };
        check_codec(stream)?;
        let ids: Vec<u8> = (1..=n_dev as u8).collect();
        let cfg = BusConfig {
            // A deadline that has passed once the stream is delivered: no waiting per input.
            baud: u32::MAX,
            margin_us: 0,
            bulk_margin_us: 0,
            retries: 0,
            bulk_retries: 0,
        };
        let mut bus = Bus::new(Chunked::new(stream, chunking), cfg);
        let mut cycle = BulkCycle::new(&ids, &READ, &WRITE).map_err(|e| e.to_string())?;
        let ok = bus.bulk(&mut cycle).map_err(|e| format!("bulk: {e}"))?;
        if ok != cycle.ok_count() {
            return Err(format!(
                "bulk returned {ok}, but {} replies are Ok",
                cycle.ok_count()
            ));
        }
        for (dev, r) in cycle.replies().iter().enumerate() {
            if let DeviceReply::Ok(e) = r {
                let values = cycle.read_values(dev).ok_or("Ok reply without values")?;
                let mut data = Vec::new();
                for v in values {
                    data.extend_from_slice(&v.to_le_bytes());
                }
                if !contains_valid_frame(stream, ids[dev], e.0, &data) {
                    return Err(format!(
                        "bulk accepted a reply from ID {} (error byte 0x{:02X}, data {data:02X?}) that is no checksum-valid frame of the stream",
                        ids[dev], e.0
                    ));
                }
            }
        }
        // A single transaction on the same bytes (bring-up reads one actuator at a time).
        let mut bus = Bus::new(Chunked::new(stream, chunking.rotate_left(3)), cfg);
        let mut out = [RegValue::U32(0); 3];
        if let Ok(e) = bus.read_status(ids[0], &READ, &mut out) {
            let data: Vec<u8> = out.iter().flat_map(|v| v.to_le_bytes()).collect();
            if !contains_valid_frame(stream, ids[0], e.0, &data) {
                return Err(format!(
                    "read_status accepted a reply from ID {} that is no checksum-valid frame of the stream",
                    ids[0]
                ));
            }
        }
        Ok(())
    }
}

/// The BEAR checksum computed here, not by the codec: one's complement of the byte sum.
fn reference_checksum(bytes: &[u8]) -> u8 {
    !bytes.iter().fold(0u8, |a, &b| a.wrapping_add(b))
}

/// Whether `stream` holds `FF FF id LEN code data CHK` with a correct checksum.
fn contains_valid_frame(stream: &[u8], id: u8, code: u8, data: &[u8]) -> bool {
    let total = data.len() + 6;
    stream.windows(total).any(|w| {
        w[0] == 0xFF
            && w[1] == 0xFF
            && w[2] == id
            && w[3] as usize == data.len() + 2
            && w[4] == code
            && &w[5..total - 1] == data
            && reference_checksum(&w[2..total - 1]) == w[total - 1]
    })
}

fn check_codec(stream: &[u8]) -> Result<(), String> {
    for i in 0..stream.len() {
        // Every header (and the byte before it, where a scan starts on garbage).
        if stream[i] != 0xFF && !(i + 1 < stream.len() && stream[i + 1] == 0xFF) && i != 0 {
            continue;
        }
        let s = &stream[i..];
        match packet::scan(s) {
            Scan::Frame { start, len } => {
                if start + len > s.len() || s[start] != 0xFF || s[start + 1] != 0xFF {
                    return Err(format!(
                        "scan at {i}: Frame {{ {start}, {len} }} is not a header inside the input"
                    ));
                }
                let claimed = s[start + 3] as usize + 4;
                if claimed != len || !(6..=MAX_LEN as usize + 4).contains(&len) {
                    return Err(format!(
                        "scan at {i}: frame length {len}, LEN byte says {claimed}"
                    ));
                }
            }
            Scan::Partial { start } if start >= s.len() => {
                return Err(format!("scan at {i}: Partial at {start} past the end"));
            }
            Scan::Nothing { keep_from } if keep_from > s.len() => {
                return Err(format!("scan at {i}: keep_from {keep_from} past the end"));
            }
            _ => {}
        }
        if let Ok((f, n)) = packet::decode_frame(s) {
            if n > s.len() || n < 6 || n != s[3] as usize + 4 {
                return Err(format!(
                    "decode_frame at {i}: length {n} of {} bytes",
                    s.len()
                ));
            }
            if reference_checksum(&s[2..n - 1]) != s[n - 1] {
                return Err(format!(
                    "decode_frame at {i}: accepted a frame whose checksum is wrong"
                ));
            }
            if f.id != s[2] || f.code != s[4] || f.params != &s[5..n - 1] {
                return Err(format!("decode_frame at {i}: fields differ from the bytes"));
            }
        }
        if let Ok((p, _)) = packet::decode_status(s)
            && (p.id > packet::MAX_REPLY_ID || !p.error.is_valid() || p.data.len() % 4 != 0)
        {
            return Err(format!("decode_status at {i}: accepted {p:?}"));
        }
    }
    Ok(())
}

/// A transport that, after each request, delivers the stream in chunks whose sizes follow
/// `chunking`; then nothing.
struct Chunked<'a> {
    stream: &'a [u8],
    at: usize,
    rng: Rng,
    sent: bool,
}

impl<'a> Chunked<'a> {
    fn new(stream: &'a [u8], chunking: u8) -> Self {
        Chunked {
            stream,
            at: 0,
            rng: Rng::new(u64::from(chunking)),
            sent: false,
        }
    }
}

impl Transport for Chunked<'_> {
    fn send(&mut self, _bytes: &[u8]) -> io::Result<()> {
        self.sent = true;
        Ok(())
    }

    fn recv(&mut self, buf: &mut [u8], _deadline: Instant) -> io::Result<usize> {
        if !self.sent || self.at >= self.stream.len() {
            // Nothing more arrives; the driver's deadline (≈ now) ends the wait.
            return Ok(0);
        }
        let max = if self.rng.one_in(4) { 300 } else { 24 };
        let want = 1 + self.rng.below(max);
        let n = want.min(buf.len()).min(self.stream.len() - self.at);
        buf[..n].copy_from_slice(&self.stream[self.at..self.at + n]);
        self.at += n;
        Ok(n)
    }

    fn discard_input(&mut self) -> io::Result<()> {
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_valid_stream_is_accepted_whole_and_a_forged_checksum_is_not() {
        let mut rng = Rng::new(5);
        let s = valid_stream(&mut rng);
        assert!(BearStream::new().run(&s).is_ok());
        // The oracle itself: the seed's first frame is found, a flipped checksum is not.
        let frame = &s[2..2 + 18];
        assert!(contains_valid_frame(
            &s[2..],
            frame[2],
            frame[4],
            &frame[5..17]
        ));
        let mut bad = s.clone();
        bad[2 + 17] ^= 1;
        assert!(!contains_valid_frame(
            &bad[2..2 + 18],
            frame[2],
            frame[4],
            &frame[5..17]
        ));
    }
}

//! The driver over a scripted transport: arbitrary bytes on the line never panic, never hang,
//! and a valid reply hidden among them is still found.

use std::collections::VecDeque;
use std::io;
use std::time::Instant;

use bear::packet::encode_status;
use bear::{BulkCycle, Bus, BusConfig, ErrorByte, RegValue, StatusReg, Transport};
use proptest::prelude::*;

/// Replies to every send with the next scripted chunk list.
#[derive(Default)]
struct Scripted {
    chunks: VecDeque<Vec<u8>>,
    sent: usize,
    /// Reads that found the line empty and waited out their deadline.
    idle: usize,
    reads: usize,
}

/// More reads than any bounded transaction makes: a driver looping without a deadline fails
/// here instead of hanging the test.
const MAX_READS: usize = 100_000;

/// A port whose output buffer never drains.
struct Congested;

impl Transport for Congested {
    fn send(&mut self, _bytes: &[u8]) -> io::Result<()> {
        Err(io::Error::new(io::ErrorKind::TimedOut, "write timed out"))
    }
    fn recv(&mut self, _buf: &mut [u8], _deadline: Instant) -> io::Result<usize> {
        Ok(0)
    }
    fn discard_input(&mut self) -> io::Result<()> {
        Ok(())
    }
}

#[test]
fn congested_output_fails_the_attempt_not_the_bus() {
    let mut bus = Bus::new(Congested, cfg());
    let e = bus.ping(1).unwrap_err();
    assert!(
        matches!(
            e,
            bear::BearError::NoReply {
                id: 1,
                attempts: 2,
                ..
            }
        ),
        "{e}"
    );
    let mut c = BulkCycle::new(&[1, 2], &[StatusReg::PresentPosition], &[]).unwrap();
    assert_eq!(bus.bulk(&mut c).unwrap(), 0);
    assert!(
        c.replies()
            .iter()
            .all(|r| *r == bear::DeviceReply::Failed(bear::ReplyFault::NoReply))
    );
    assert_eq!(bus.stats().send_timeouts, 3);
    assert_eq!(bus.stats().bulk_device_failures, 2);
}

impl Transport for Scripted {
    fn send(&mut self, _bytes: &[u8]) -> io::Result<()> {
        self.sent += 1;
        Ok(())
    }
    fn recv(&mut self, buf: &mut [u8], deadline: Instant) -> io::Result<usize> {
        self.reads += 1;
        assert!(
            self.reads < MAX_READS,
            "the driver keeps reading: no deadline"
        );
        match self.chunks.front_mut() {
            Some(c) => {
                let n = c.len().min(buf.len());
                buf[..n].copy_from_slice(&c[..n]);
                c.drain(..n);
                if c.is_empty() {
                    self.chunks.pop_front();
                }
                Ok(n)
            }
            None => {
                // Nothing more on the line: behave like a real port and wait out the deadline.
                self.idle += 1;
                std::thread::sleep(deadline.saturating_duration_since(Instant::now()));
                Ok(0)
            }
        }
    }
    fn discard_input(&mut self) -> io::Result<()> {
        Ok(())
    }
}

fn cfg() -> BusConfig {
    BusConfig {
        margin_us: 1_000,
        bulk_margin_us: 1_000,
        retries: 1,
        ..BusConfig::default()
    }
}

fn reply(id: u8, v: f32) -> Vec<u8> {
    let mut b = [0u8; 32];
    let n = encode_status(&mut b, id, ErrorByte::OK, &[RegValue::F32(v)]).unwrap();
    b[..n].to_vec()
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(64))]

    #[test]
    fn random_line_noise_is_bounded_and_harmless(noise in prop::collection::vec(prop::collection::vec(any::<u8>(), 0..300), 0..6)) {
        let mut bus = Bus::new(Scripted { chunks: noise.into(), ..Scripted::default() }, cfg());
        let mut out = [RegValue::F32(0.0)];
        let _ = bus.read_status(1, &[StatusReg::PresentPosition], &mut out);
        let mut c = BulkCycle::new(&[1, 2, 3], &[StatusReg::PresentPosition], &[StatusReg::GoalIq]).unwrap();
        let _ = bus.bulk(&mut c);
        // Bounded: the configured attempts (read 1 + retries, bulk 1 + bulk_retries), each
        // ending at its deadline at most once. Wall time is the benches' business.
        let t = bus.transport_mut();
        let attempts = 2 + cfg().retries as usize + cfg().bulk_retries as usize;
        prop_assert!(t.sent <= attempts, "{} sends for {attempts} attempts", t.sent);
        prop_assert!(t.idle <= t.sent, "{} deadline waits for {} sends", t.idle, t.sent);
    }

    #[test]
    fn valid_reply_is_found_among_noise(pre in prop::collection::vec(0u8..0xFF, 0..200), split in 1usize..20, v in -100.0f32..100.0) {
        let mut line = pre.clone();
        line.extend(reply(7, v));
        let chunks: VecDeque<Vec<u8>> = line.chunks(split).map(|c| c.to_vec()).collect();
        let mut bus = Bus::new(Scripted { chunks, ..Scripted::default() }, cfg());
        let mut out = [RegValue::F32(0.0)];
        let e = bus.read_status(7, &[StatusReg::PresentPosition], &mut out).unwrap();
        prop_assert!(e.is_ok());
        prop_assert_eq!(out[0], RegValue::F32(v));
        prop_assert_eq!(bus.stats().garbage_bytes, pre.len() as u64);
    }

    #[test]
    fn bulk_keeps_good_replies_around_a_corrupt_one(bad in 0usize..3, flip in 2usize..9) {
        let mut line = Vec::new();
        for (k, id) in [1u8, 2, 3].into_iter().enumerate() {
            let mut r = reply(id, id as f32);
            if k == bad {
                r[flip] ^= 0x01;
            }
            line.extend(r);
        }
        let mut bus = Bus::new(Scripted { chunks: vec![line].into(), ..Scripted::default() }, cfg());
        let mut c = BulkCycle::new(&[1, 2, 3], &[StatusReg::PresentPosition], &[]).unwrap();
        let ok = bus.bulk(&mut c).unwrap();
        prop_assert!(ok >= 2, "ok = {}", ok);
        for d in 0..3 {
            if d != bad {
                prop_assert_eq!(c.read_value(d, 0), Some(RegValue::F32((d + 1) as f32)));
            }
        }
    }
}

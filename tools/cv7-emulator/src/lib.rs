//! 3DM-CV7 emulator on a pseudo-terminal.
//!
//! It answers the MIP commands of `docs/PROTOCOLS.md` §2 (ping, idle, resume,
//! device info, get base rate, message format, datastream control) with ACK/NACK, and streams
//! filter set 0x82 packets (attitude quaternion, compensated angular rate, compensated
//! acceleration, reference timestamp) at base_rate / decimation while a gentle sway moves the
//! body. Faults: stalled stream, dropped packets, corrupted checksums, garbage bytes, NACKed
//! fields, silent (no command replies).
#![deny(missing_docs)]

/// The pseudo-terminal the emulator serves (shared with the other emulator).
pub use pty_device as pty;

use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex, MutexGuard};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

use mip::commands::{ACK_NACK, AckCode, DeviceInfo, base, set, three_dm};
use mip::packet::{MAX_PACKET, PacketBuilder};
use mip::{FilterSample, StreamParser};

/// Base rate of set 0x82 the emulator reports. The real CV7 value is UNCONFIRMED
/// (docs/PROTOCOLS.md 2.6); 1000 Hz matches what THEMIS requests.
pub const DEFAULT_BASE_RATE_HZ: u16 = 1000;

/// Fault settings (all off by default); can be changed while running.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Faults {
    /// Stop emitting data packets (the device keeps answering commands).
    pub stall: bool,
    /// Chance a data packet is dropped.
    pub drop_probability: f64,
    /// Chance a data packet's checksum is corrupted.
    pub corrupt_probability: f64,
    /// Chance garbage bytes (including a stray 0x75) precede a packet.
    pub garbage_probability: f64,
    /// Field descriptors whose presence in a Message Format command is NACKed (0x03).
    pub nack_fields: Vec<u8>,
    /// Ignore commands entirely.
    pub silent: bool,
}

/// Counters.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct Stats {
    /// Commands received.
    pub commands: u64,
    /// Data packets sent.
    pub samples: u64,
    /// Data packets dropped.
    pub dropped: u64,
    /// Data packets corrupted.
    pub corrupted: u64,
}

/// Device state.
pub struct Cv7Model {
    /// Base rate reported for set 0x82, Hz.
    pub base_rate_hz: u16,
    /// Fields of set 0x82 with decimations, as set by Message Format.
    pub format: Vec<(u8, u16)>,
    /// Stream of set 0x82 enabled (Datastream Control).
    pub stream_enabled: bool,
    /// Idle (Set to Idle) vs running (Resume).
    pub idle: bool,
    /// Fault injection.
    pub faults: Faults,
    /// Counters.
    pub stats: Stats,
    /// Device info returned.
    pub info: DeviceInfo,
    rng: u64,
    t0: Instant,
}

impl Cv7Model {
    /// A device in its power-up state (streaming nothing until configured).
    pub fn new(seed: u64) -> Cv7Model {
        Cv7Model {
            base_rate_hz: DEFAULT_BASE_RATE_HZ,
            format: Vec::new(),
            stream_enabled: true,
            idle: false,
            faults: Faults::default(),
            stats: Stats::default(),
            info: DeviceInfo {
                firmware_version: 1100,
                model_name: DeviceInfo::pad("3DM-CV7-AHRS"),
                model_number: DeviceInfo::pad("6284-4220"),
                serial_number: DeviceInfo::pad("EMULATED-0001"),
                lot_number: DeviceInfo::pad("emulator"),
                options: DeviceInfo::pad("8g,300dps"),
            },
            rng: seed.max(1),
            t0: Instant::now(),
        }
    }

    fn unit(&mut self) -> f64 {
        let mut x = self.rng;
        x ^= x >> 12;
        x ^= x << 25;
        x ^= x >> 27;
        self.rng = x;
        (x.wrapping_mul(0x2545_F491_4F6C_DD1D) >> 11) as f64 / (1u64 << 53) as f64
    }

    /// Output rate of set 0x82, Hz (0 if not streaming).
    pub fn rate_hz(&self) -> f64 {
        match self.format.first() {
            Some(&(_, d)) if d > 0 && self.stream_enabled && !self.idle => {
                self.base_rate_hz as f64 / d as f64
            }
            _ => 0.0,
        }
    }

    /// The simulated body state at time `t` (s): a slow roll/pitch sway.
    pub fn sample_at(&self, t: f64) -> FilterSample {
        use std::f64::consts::TAU;
        let (ar, fr, ap, fp) = (0.05, 0.5, 0.03, 0.3);
        let roll = ar * (TAU * fr * t).sin();
        let pitch = ap * (TAU * fp * t).sin();
        let droll = ar * TAU * fr * (TAU * fr * t).cos();
        let dpitch = ap * TAU * fp * (TAU * fp * t).cos();
        let (cr, sr) = ((roll / 2.0).cos(), (roll / 2.0).sin());
        let (cp, sp) = ((pitch / 2.0).cos(), (pitch / 2.0).sin());
        // Yaw 0: q = qy(0) * qp * qr (ZYX).
        let q = [cr * cp, sr * cp, cr * sp, -sr * sp];
        let g = 9.80665;
        // Specific force of a body at rest in NED (z down), in the vehicle frame.
        let a = [
            g * pitch.sin(),
            -g * roll.sin() * pitch.cos(),
            -g * roll.cos() * pitch.cos(),
        ];
        FilterSample {
            quaternion_wxyz: q.map(|x| x as f32),
            quaternion_valid: true,
            angular_rate: [droll as f32, dpitch as f32, 0.0],
            angular_rate_valid: true,
            acceleration: a.map(|x| x as f32),
            acceleration_valid: true,
            reference_time_ns: Some((t * 1e9) as u64),
        }
    }

    fn reply(
        &self,
        out: &mut Vec<u8>,
        cmd_set: u8,
        cmd: u8,
        code: AckCode,
        resp: Option<(u8, &[u8])>,
    ) {
        let mut b = [0u8; MAX_PACKET];
        let mut pb = PacketBuilder::new(&mut b, cmd_set);
        pb.field(ACK_NACK, &[cmd, code.to_u8()]);
        if let (AckCode::Ok, Some((d, p))) = (code, resp) {
            pb.field(d, p);
        }
        if let Ok(n) = pb.finish() {
            out.extend_from_slice(&b[..n]);
        }
    }

    /// Handle one command field.
    fn command(&mut self, cmd_set: u8, desc: u8, p: &[u8], out: &mut Vec<u8>) {
        self.stats.commands += 1;
        if self.faults.silent {
            return;
        }
        match (cmd_set, desc) {
            (set::BASE, base::PING) => self.reply(out, cmd_set, desc, AckCode::Ok, None),
            (set::BASE, base::SET_IDLE) => {
                self.idle = true;
                self.reply(out, cmd_set, desc, AckCode::Ok, None)
            }
            (set::BASE, base::RESUME) => {
                self.idle = false;
                self.reply(out, cmd_set, desc, AckCode::Ok, None)
            }
            (set::BASE, base::GET_DEVICE_INFO) => {
                let info = self.info.encode();
                self.reply(
                    out,
                    cmd_set,
                    desc,
                    AckCode::Ok,
                    Some((base::REPLY_DEVICE_INFO, &info)),
                )
            }
            (set::THREE_DM, three_dm::GET_BASE_RATE) => match p.first() {
                Some(&s) if s == set::FILTER || s == set::SENSOR => {
                    let r = self.base_rate_hz.to_be_bytes();
                    self.reply(
                        out,
                        cmd_set,
                        desc,
                        AckCode::Ok,
                        Some((three_dm::REPLY_BASE_RATE, &[s, r[0], r[1]])),
                    )
                }
                _ => self.reply(out, cmd_set, desc, AckCode::InvalidParameter, None),
            },
            (set::THREE_DM, three_dm::MESSAGE_FORMAT) => {
                let ok = p.len() >= 3
                    && p[0] == mip::commands::FN_WRITE
                    && p[1] == set::FILTER
                    && p.len() == 3 + 3 * p[2] as usize;
                if !ok {
                    return self.reply(out, cmd_set, desc, AckCode::InvalidParameter, None);
                }
                let fields: Vec<(u8, u16)> = p[3..]
                    .chunks_exact(3)
                    .map(|c| (c[0], u16::from_be_bytes([c[1], c[2]])))
                    .collect();
                let supported = [0x03, 0x05, 0x0D, 0x0E, 0x10, 0x1C, 0xD5];
                let bad = fields.iter().any(|(d, dec)| {
                    *dec == 0 || !supported.contains(d) || self.faults.nack_fields.contains(d)
                });
                // Every field must share one decimation in this emulator.
                let mixed = fields.windows(2).any(|w| w[0].1 != w[1].1);
                if bad || mixed {
                    return self.reply(out, cmd_set, desc, AckCode::InvalidParameter, None);
                }
                self.format = fields;
                self.reply(out, cmd_set, desc, AckCode::Ok, None)
            }
            (set::THREE_DM, three_dm::DATASTREAM_CONTROL) => {
                if p.len() == 3
                    && p[0] == mip::commands::FN_WRITE
                    && (p[1] == set::FILTER || p[1] == 0)
                {
                    self.stream_enabled = p[2] != 0;
                    self.reply(out, cmd_set, desc, AckCode::Ok, None)
                } else {
                    self.reply(out, cmd_set, desc, AckCode::InvalidParameter, None)
                }
            }
            _ => self.reply(out, cmd_set, desc, AckCode::UnknownCommand, None),
        }
    }

    /// Emit one data packet for time `t` into `out` (faults applied).
    fn emit(&mut self, t: f64, out: &mut Vec<u8>) {
        if self.faults.stall {
            return;
        }
        if self.unit() < self.faults.drop_probability {
            self.stats.dropped += 1;
            return;
        }
        if self.unit() < self.faults.garbage_probability {
            out.extend_from_slice(&[0x75, 0x00, 0x13, 0x75, 0x65, 0xFF]);
        }
        let s = self.sample_at(t);
        let fields: Vec<u8> = self.format.iter().map(|f| f.0).collect();
        let mut b = [0u8; MAX_PACKET];
        if let Ok(n) = s.encode(&mut b, &fields) {
            if self.unit() < self.faults.corrupt_probability {
                b[n - 1] ^= 0x3C;
                self.stats.corrupted += 1;
            }
            out.extend_from_slice(&b[..n]);
            self.stats.samples += 1;
        }
    }
}

/// A running emulator.
pub struct Emulator {
    /// Slave path for the driver.
    pub path: String,
    model: Arc<Mutex<Cv7Model>>,
    stop: Arc<AtomicBool>,
    thread: Option<JoinHandle<()>>,
}

impl Emulator {
    /// Lock the model.
    pub fn model(&self) -> MutexGuard<'_, Cv7Model> {
        self.model.lock().unwrap_or_else(|p| p.into_inner())
    }

    /// Replace the faults.
    pub fn set_faults(&self, f: Faults) {
        self.model().faults = f;
    }

    /// Stop and join.
    pub fn stop(&mut self) {
        self.stop.store(true, Ordering::Relaxed);
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
}

impl Drop for Emulator {
    fn drop(&mut self) {
        self.stop();
    }
}

/// Open a pty and run `model` in a background thread.
pub fn spawn(model: Cv7Model) -> nix::Result<Emulator> {
    let pty = pty::Pty::open()?;
    let path = pty.path.to_string_lossy().into_owned();
    let model = Arc::new(Mutex::new(model));
    let stop = Arc::new(AtomicBool::new(false));
    let (m, s) = (model.clone(), stop.clone());
    let thread = std::thread::Builder::new()
        .name("cv7-emulator".into())
        .spawn(move || run(&pty, &m, &s))
        .map_err(|_| nix::errno::Errno::EAGAIN)?;
    Ok(Emulator {
        path,
        model,
        stop,
        thread: Some(thread),
    })
}

/// Serve `model` on `pty` until `stop` is set.
pub fn run(pty: &pty::Pty, model: &Mutex<Cv7Model>, stop: &AtomicBool) {
    let mut parser = StreamParser::new();
    let mut rx = [0u8; 512];
    let mut out = Vec::with_capacity(4096);
    let mut next_sample = Instant::now();
    while !stop.load(Ordering::Relaxed) {
        let wait = next_sample
            .saturating_duration_since(Instant::now())
            .min(Duration::from_millis(5));
        let readable = pty.wait_readable(wait).unwrap_or(false);
        let mut m = model.lock().unwrap_or_else(|p| p.into_inner());
        if readable {
            match pty.read(&mut rx) {
                Ok(n) => {
                    let mut cmds: Vec<(u8, u8, Vec<u8>)> = Vec::new();
                    parser.feed(&rx[..n], |p| {
                        for f in p.fields().flatten() {
                            cmds.push((p.desc_set, f.desc, f.payload.to_vec()));
                        }
                    });
                    for (s, d, p) in cmds {
                        m.command(s, d, &p, &mut out);
                    }
                }
                Err(nix::errno::Errno::EAGAIN) | Err(nix::errno::Errno::EINTR) => {}
                Err(_) => {
                    drop(m);
                    std::thread::sleep(Duration::from_millis(2));
                    continue;
                }
            }
        }
        let rate = m.rate_hz();
        let now = Instant::now();
        if rate > 0.0 {
            let period = Duration::from_secs_f64(1.0 / rate);
            // Catch up at most a few periods after a scheduling hiccup, then drop the backlog.
            let mut k = 0;
            while next_sample <= now && k < 4 {
                let t = (next_sample - m.t0).as_secs_f64();
                m.emit(t, &mut out);
                next_sample += period;
                k += 1;
            }
            if next_sample <= now {
                next_sample = now + period;
            }
        } else {
            next_sample = now + Duration::from_millis(1);
        }
        drop(m);
        if !out.is_empty() {
            let _ = pty.write_all(&out);
            out.clear();
        }
    }
}

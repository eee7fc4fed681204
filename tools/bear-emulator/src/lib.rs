//! BEAR chain emulator on a pseudo-terminal.
//!
//! It speaks the protocol of `docs/PROTOCOLS.md` §1 (PING, READ/WRITE_STAT,
//! READ/WRITE_CFG, SAVE_CFG, BULK_COMM), integrates simple rotor dynamics so joints follow
//! commands, and injects faults on request: dropped replies, corrupted checksums, wrong IDs,
//! delayed replies, error bits, missing actuators and garbage bytes. Tests run it in-process
//! with [`spawn`] and drive it with the real `bear` driver.
#![deny(missing_docs)]

pub mod cli;
pub mod device;
/// The pseudo-terminal the emulator serves (shared with the other emulator).
pub use pty_device as pty;

use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex, MutexGuard};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

use bear::packet::{Instruction, MAX_FRAME, RawFrame, Scan, decode_frame, scan};
use bear::{ErrorByte, RegValue, StatusReg};

pub use device::{Device, Kind, Plant};

/// A fault that hits some replies.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Rule {
    /// Chance per reply, 0..=1.
    pub probability: f64,
    /// IDs it applies to (empty: all).
    pub ids: Vec<u8>,
}

impl Rule {
    /// Always, for `ids` (empty = all).
    pub fn always(ids: &[u8]) -> Rule {
        Rule {
            probability: 1.0,
            ids: ids.to_vec(),
        }
    }

    fn hits(&self, id: u8, rng: &mut Rng) -> bool {
        self.probability > 0.0
            && (self.ids.is_empty() || self.ids.contains(&id))
            && rng.unit() < self.probability
    }
}

/// Fault injection settings (all off by default). Can be changed while running.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Faults {
    /// IDs that never answer (a missing actuator).
    pub missing: Vec<u8>,
    /// Replies not sent.
    pub drop_reply: Rule,
    /// Replies sent with a wrong checksum byte.
    pub corrupt_checksum: Rule,
    /// Replies sent with another ID (`id + 0x40`).
    pub wrong_id: Rule,
    /// Replies sent late by `delay_us`.
    pub delay: Rule,
    /// The delay, µs.
    pub delay_us: u64,
    /// Replies whose bytes stop half-way for `stutter_us` (bytes delayed inside a frame).
    pub stutter: Rule,
    /// The pause inside the frame, µs.
    pub stutter_us: u64,
    /// Random garbage bytes (with a stray 0xFF) before the reply.
    pub garbage: Rule,
    /// Error bits ORed into every reply of an ID: `(id, bits)`.
    pub error_bits: Vec<(u8, u8)>,
}

/// Counters of what the emulator saw and did.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct EmuStats {
    /// Valid host frames received.
    pub frames: u64,
    /// Host frames with a bad checksum (the addressed device sets its communication warning).
    pub bad_frames: u64,
    /// Status replies sent.
    pub replies: u64,
    /// Replies dropped by fault injection (including missing devices).
    pub dropped: u64,
    /// Replies corrupted.
    pub corrupted: u64,
    /// Replies with a wrong ID.
    pub wrong_ids: u64,
    /// Replies delayed.
    pub delayed: u64,
    /// Garbage bursts sent.
    pub garbage: u64,
    /// Bulk cycles served.
    pub bulk_cycles: u64,
}

/// Tiny deterministic PRNG (xorshift64*), so fault runs are reproducible from a seed.
#[derive(Debug, Clone)]
pub struct Rng(u64);

impl Rng {
    /// Seeded generator.
    pub fn new(seed: u64) -> Rng {
        Rng(seed.max(1))
    }
    fn next(&mut self) -> u64 {
        let mut x = self.0;
        x ^= x >> 12;
        x ^= x << 25;
        x ^= x >> 27;
        self.0 = x;
        x.wrapping_mul(0x2545_F491_4F6C_DD1D)
    }
    fn unit(&mut self) -> f64 {
        (self.next() >> 11) as f64 / (1u64 << 53) as f64
    }
}

/// The emulated chain: devices plus fault settings; turns host frames into reply bytes.
pub struct ChainModel {
    /// Devices by position on the bus.
    pub devices: Vec<Device>,
    /// Fault injection.
    pub faults: Faults,
    /// Counters.
    pub stats: EmuStats,
    rng: Rng,
}

/// A reply to write out, possibly after a delay, possibly with a pause inside it.
struct Out {
    delay: Duration,
    bytes: Vec<u8>,
    pause: Option<(usize, Duration)>,
}

impl ChainModel {
    /// A chain of `devices`.
    pub fn new(devices: Vec<Device>, seed: u64) -> ChainModel {
        ChainModel {
            devices,
            faults: Faults::default(),
            stats: EmuStats::default(),
            rng: Rng::new(seed),
        }
    }

    /// Device at `id`.
    pub fn device(&self, id: u8) -> Option<&Device> {
        self.devices.iter().find(|d| d.id == id)
    }

    /// Mutable device at `id`.
    pub fn device_mut(&mut self, id: u8) -> Option<&mut Device> {
        self.devices.iter_mut().find(|d| d.id == id)
    }

    /// Advance every plant.
    pub fn step(&mut self, dt: f64) {
        for d in &mut self.devices {
            d.step(dt);
        }
    }

    fn present(&self, id: u8) -> Option<usize> {
        if self.faults.missing.contains(&id) {
            return None;
        }
        self.devices.iter().position(|d| d.id == id)
    }

    fn read_value(d: &Device, addr: u8, config: bool) -> RegValue {
        if config {
            match bear::ConfigReg::from_addr(addr) {
                Some(r) => d.cfg(r),
                None => RegValue::U32(0),
            }
        } else {
            match StatusReg::from_addr(addr) {
                Some(StatusReg::TorqueEnable) if d.fault_bits != 0 => RegValue::U32(2),
                Some(r) => d.stat(r),
                None => RegValue::U32(0),
            }
        }
    }

    /// Build the status reply of device `di` carrying `values`, with faults applied.
    fn reply(&mut self, di: usize, values: &[RegValue], out: &mut Vec<Out>) {
        let id = self.devices[di].id;
        let f = &self.faults;
        if f.drop_reply.hits(id, &mut self.rng) {
            self.stats.dropped += 1;
            return;
        }
        let extra = f
            .error_bits
            .iter()
            .filter(|(i, _)| *i == id)
            .fold(0u8, |a, (_, b)| a | b);
        let err = ErrorByte(self.devices[di].error_byte().0 | extra);
        // Warnings clear themselves once reported.
        self.devices[di].warning_bits = 0;
        let wrong = f.wrong_id.hits(id, &mut self.rng);
        let reply_id = if wrong {
            id.wrapping_add(0x40) % 0xFD
        } else {
            id
        };
        let mut buf = [0u8; MAX_FRAME];
        let Ok(n) = bear::packet::encode_status(&mut buf, reply_id, err, values) else {
            return;
        };
        let mut bytes = Vec::with_capacity(n + 8);
        if self.faults.garbage.hits(id, &mut self.rng) {
            self.stats.garbage += 1;
            for _ in 0..5 {
                bytes.push((self.rng.next() & 0xFE) as u8);
            }
            bytes.push(0xFF);
        }
        bytes.extend_from_slice(&buf[..n]);
        if self.faults.corrupt_checksum.hits(id, &mut self.rng) {
            self.stats.corrupted += 1;
            if let Some(last) = bytes.last_mut() {
                *last ^= 0x5A;
            }
        }
        let delay = if self.faults.delay.hits(id, &mut self.rng) {
            self.stats.delayed += 1;
            Duration::from_micros(self.faults.delay_us)
        } else {
            Duration::ZERO
        };
        let pause = if self.faults.stutter.hits(id, &mut self.rng) {
            self.stats.delayed += 1;
            Some((
                bytes.len() / 2,
                Duration::from_micros(self.faults.stutter_us),
            ))
        } else {
            None
        };
        if wrong {
            self.stats.wrong_ids += 1;
        }
        self.stats.replies += 1;
        out.push(Out {
            delay,
            bytes,
            pause,
        });
    }

    fn handle(&mut self, f: RawFrame<'_>, out: &mut Vec<Out>) {
        self.stats.frames += 1;
        let Some(instr) = Instruction::from_u8(f.code) else {
            return;
        };
        if instr == Instruction::BulkComm {
            self.handle_bulk(f.params, out);
            return;
        }
        let Some(di) = self.present(f.id) else {
            self.stats.dropped += 1;
            return;
        };
        self.devices[di].last_comm = Instant::now();
        let mut vals = [RegValue::U32(0); 64];
        match instr {
            Instruction::Ping => {
                // Version word (layout UNCONFIRMED): emulator reports 0x00010203.
                self.reply(di, &[RegValue::U32(0x0001_0203)], out);
            }
            Instruction::ReadStat | Instruction::ReadCfg => {
                let cfg = instr == Instruction::ReadCfg;
                let n = f.params.len().min(vals.len());
                for (k, &a) in f.params[..n].iter().enumerate() {
                    vals[k] = Self::read_value(&self.devices[di], a, cfg);
                }
                self.reply(di, &vals[..n], out);
            }
            Instruction::WriteStat | Instruction::WriteCfg => {
                for c in f.params.chunks_exact(5) {
                    let raw = [c[1], c[2], c[3], c[4]];
                    let d = &mut self.devices[di];
                    if instr == Instruction::WriteStat {
                        d.write_status(c[0], raw);
                    } else {
                        d.write_config(c[0], raw);
                    }
                }
            }
            Instruction::SaveCfg | Instruction::SetAbsPos | Instruction::BulkComm => {}
        }
    }

    fn handle_bulk(&mut self, p: &[u8], out: &mut Vec<Out>) {
        if p.len() < 2 {
            return;
        }
        let m = p[0] as usize;
        let r = (p[1] >> 4) as usize;
        let w = (p[1] & 0x0F) as usize;
        if p.len() != 2 + r + w + m * (1 + 4 * w) {
            return;
        }
        self.stats.bulk_cycles += 1;
        let read = &p[2..2 + r];
        let write = &p[2 + r..2 + r + w];
        let mut order = [0u8; 32];
        let mut n_order = 0;
        for k in 0..m {
            let o = 2 + r + w + k * (1 + 4 * w);
            let id = p[o];
            if let Some(di) = self.present(id) {
                self.devices[di].last_comm = Instant::now();
                for (j, &a) in write.iter().enumerate() {
                    let b = &p[o + 1 + 4 * j..o + 5 + 4 * j];
                    self.devices[di].write_status(a, [b[0], b[1], b[2], b[3]]);
                }
            }
            if n_order < order.len() {
                order[n_order] = id;
                n_order += 1;
            }
        }
        if r == 0 {
            return;
        }
        let mut vals = [RegValue::U32(0); 15];
        for &id in &order[..n_order] {
            match self.present(id) {
                Some(di) => {
                    for (k, &a) in read.iter().enumerate() {
                        vals[k] = Self::read_value(&self.devices[di], a, false);
                    }
                    self.reply(di, &vals[..r], out);
                }
                None => self.stats.dropped += 1,
            }
        }
    }

    /// Feed host bytes; complete frames are handled and their replies appended to `out`.
    /// Returns the number of bytes consumed from `buf`.
    fn consume(&mut self, buf: &[u8], out: &mut Vec<Out>) -> usize {
        let mut at = 0;
        loop {
            match scan(&buf[at..]) {
                Scan::Frame { start, len } => {
                    let s = at + start;
                    match decode_frame(&buf[s..s + len]) {
                        Ok((f, _)) => self.handle(f, out),
                        Err(_) => {
                            self.stats.bad_frames += 1;
                            if let Some(d) = self.device_mut(buf[s + 2]) {
                                d.warning_bits |= ErrorByte::COMMUNICATION;
                            }
                            // LEN may be the corrupt byte: resynchronise past the header only.
                            at = s + 2;
                            continue;
                        }
                    }
                    at = s + len;
                }
                Scan::Partial { start } => return at + start,
                Scan::Nothing { keep_from } => return at + keep_from,
            }
        }
    }
}

/// A running emulator.
pub struct Emulator {
    /// Slave path for the driver.
    pub path: String,
    model: Arc<Mutex<ChainModel>>,
    stop: Arc<AtomicBool>,
    thread: Option<JoinHandle<()>>,
}

impl Emulator {
    /// Lock the model (devices, faults, stats) to inspect or change it.
    pub fn model(&self) -> MutexGuard<'_, ChainModel> {
        self.model.lock().unwrap_or_else(|p| p.into_inner())
    }

    /// Change the fault settings.
    pub fn set_faults(&self, f: Faults) {
        self.model().faults = f;
    }

    /// Counters.
    pub fn stats(&self) -> EmuStats {
        self.model().stats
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

/// Open a pty and run `model` on it in a background thread.
pub fn spawn(model: ChainModel) -> nix::Result<Emulator> {
    let pty = pty::Pty::open()?;
    let path = pty.path.to_string_lossy().into_owned();
    let model = Arc::new(Mutex::new(model));
    let stop = Arc::new(AtomicBool::new(false));
    let (m, s) = (model.clone(), stop.clone());
    let thread = std::thread::Builder::new()
        .name("bear-emulator".into())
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
pub fn run(pty: &pty::Pty, model: &Mutex<ChainModel>, stop: &AtomicBool) {
    let mut rx = vec![0u8; 8192];
    let mut fill = 0usize;
    let mut out = Vec::new();
    let mut last = Instant::now();
    while !stop.load(Ordering::Relaxed) {
        let readable = pty.wait_readable(Duration::from_millis(1)).unwrap_or(false);
        let now = Instant::now();
        let dt = (now - last).as_secs_f64();
        last = now;
        let mut m = model.lock().unwrap_or_else(|p| p.into_inner());
        m.step(dt);
        if readable {
            match pty.read(&mut rx[fill..]) {
                Ok(n) => fill += n,
                Err(nix::errno::Errno::EAGAIN) | Err(nix::errno::Errno::EINTR) => {}
                Err(_) => {
                    // EIO: no slave opener right now; back off.
                    drop(m);
                    std::thread::sleep(Duration::from_millis(2));
                    continue;
                }
            }
            let used = m.consume(&rx[..fill], &mut out);
            rx.copy_within(used..fill, 0);
            fill -= used;
            if fill == rx.len() {
                fill = 0;
            }
        }
        drop(m);
        for o in out.drain(..) {
            if !o.delay.is_zero() {
                std::thread::sleep(o.delay);
            }
            match o.pause {
                Some((at, d)) => {
                    let _ = pty.write_all(&o.bytes[..at]);
                    std::thread::sleep(d);
                    let _ = pty.write_all(&o.bytes[at..]);
                }
                None => {
                    let _ = pty.write_all(&o.bytes);
                }
            }
        }
    }
}

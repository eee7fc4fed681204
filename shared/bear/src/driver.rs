//! The bus driver: single-actuator transactions with deadlines and bounded retries, and the
//! per-tick bulk cycle. Buffers are allocated once; no call loops without a deadline.

use std::io;
use std::time::{Duration, Instant};

use crate::bulk::{BulkCycle, DeviceReply, ReplyFault};
use crate::error_byte::ErrorByte;
use crate::packet::{
    DecodeError, EncodeError, Instruction, MAX_FRAME, Scan, decode_status, encode_ping,
    encode_read, encode_write, scan,
};
use crate::registers::{ConfigReg, RegValue, StatusReg};
use crate::transport::{Transport, wire_time};

/// Bus timing and retry settings.
#[derive(Debug, Clone, Copy, PartialEq, serde::Deserialize, serde::Serialize)]
#[serde(deny_unknown_fields, default)]
pub struct BusConfig {
    /// Baud rate (8 Mbit/s is the BEAR default, docs/PROTOCOLS.md 1.1).
    pub baud: u32,
    /// Added to the wire time of request + reply to form a read deadline (USB/FTDI latency,
    /// actuator turnaround; docs/PROTOCOLS.md 1.9).
    pub margin_us: u64,
    /// Deadline margin for the 1 kHz bulk cycle; it must fit inside the tick.
    pub bulk_margin_us: u64,
    /// Extra attempts for ping/read transactions (bounded, docs/PROTOCOLS.md 1.9).
    pub retries: u8,
    /// Extra attempts of a bulk cycle within one tick (0: the next tick is the retry).
    pub bulk_retries: u8,
}

impl Default for BusConfig {
    fn default() -> Self {
        BusConfig {
            baud: 8_000_000,
            margin_us: 2_000,
            bulk_margin_us: 500,
            retries: 2,
            bulk_retries: 0,
        }
    }
}

/// Counters kept by the bus (monotonic since open).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct BusStats {
    /// Requests sent (each attempt counts).
    pub requests: u64,
    /// Attempts that hit their deadline without a valid reply.
    pub timeouts: u64,
    /// Frames with a bad checksum.
    pub checksum_errors: u64,
    /// Valid frames from an ID that was not asked.
    pub wrong_id: u64,
    /// Valid bulk replies from an ID that already answered this cycle: a late reply of an
    /// earlier cycle, or a device answering with another device's ID.
    pub duplicates: u64,
    /// Frames with a bad error byte, bad ID or wrong data length.
    pub invalid_frames: u64,
    /// Garbage bytes dropped while resynchronising.
    pub garbage_bytes: u64,
    /// Retries performed.
    pub retries: u64,
    /// Transactions that failed after all retries.
    pub failures: u64,
    /// Bulk cycles run.
    pub bulk_cycles: u64,
    /// Device replies missing or invalid in bulk cycles.
    pub bulk_device_failures: u64,
    /// Replies that carried fault bits (not warnings).
    pub fault_replies: u64,
    /// Replies that carried only warning bits.
    pub warning_replies: u64,
    /// Sends that could not be completed in time (the adapter's buffer stayed full); the
    /// attempt counts as failed instead of ending the process.
    pub send_timeouts: u64,
}

/// Errors of a bus transaction.
#[derive(Debug, thiserror::Error)]
pub enum BearError {
    /// The transport failed.
    #[error("serial I/O error during {op}: {source}")]
    Io {
        /// Operation.
        op: &'static str,
        /// Cause.
        source: io::Error,
    },
    /// The request could not be built.
    #[error("cannot encode {op}: {source}")]
    Encode {
        /// Operation.
        op: &'static str,
        /// Cause.
        source: EncodeError,
    },
    /// No valid reply after all attempts.
    #[error("actuator {id} did not reply to {op} after {attempts} attempts ({last})")]
    NoReply {
        /// Actuator ID.
        id: u8,
        /// Operation.
        op: &'static str,
        /// Attempts made.
        attempts: u32,
        /// What the last attempt saw.
        last: LastSeen,
    },
    /// Register list too long for one frame.
    #[error("{op}: {n} registers requested, at most {max} fit")]
    TooManyRegisters {
        /// Operation.
        op: &'static str,
        /// Requested.
        n: usize,
        /// Maximum.
        max: usize,
    },
    /// A read-only register was written.
    #[error("{op}: register {reg} is read-only")]
    ReadOnly {
        /// Operation.
        op: &'static str,
        /// Register name.
        reg: &'static str,
    },
}

/// What the last failed attempt observed (for error messages).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum LastSeen {
    /// Nothing at all before the deadline.
    Silence,
    /// Part of a frame (this many bytes) when the deadline passed.
    Incomplete(usize),
    /// A frame that failed to decode.
    Bad(DecodeError),
    /// A valid frame from another ID.
    WrongId(u8),
}

impl std::fmt::Display for LastSeen {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            LastSeen::Silence => f.write_str("no bytes before the deadline"),
            LastSeen::Incomplete(n) => write!(f, "only {n} bytes of a frame before the deadline"),
            LastSeen::Bad(e) => write!(f, "last frame invalid: {e}"),
            LastSeen::WrongId(id) => write!(f, "last frame came from ID {id}"),
        }
    }
}

/// Reply to a ping.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct PingReply {
    /// Error byte.
    pub error: ErrorByte,
    /// The 4 data bytes as one LE u32 (firmware/hardware version; layout UNCONFIRMED).
    pub version: u32,
}

const RX_CAP: usize = 4096;
const MAX_READ_REGS: usize = 32;

/// A BEAR chain on one transport.
pub struct Bus<T: Transport> {
    t: T,
    cfg: BusConfig,
    tx: [u8; MAX_FRAME],
    rx: Box<[u8; RX_CAP]>,
    fill: usize,
    stats: BusStats,
}

impl<T: Transport> Bus<T> {
    /// Wrap a transport.
    pub fn new(t: T, cfg: BusConfig) -> Self {
        Bus {
            t,
            cfg,
            tx: [0; MAX_FRAME],
            rx: Box::new([0; RX_CAP]),
            fill: 0,
            stats: BusStats::default(),
        }
    }

    /// Counters.
    pub fn stats(&self) -> BusStats {
        self.stats
    }

    /// Settings.
    pub fn config(&self) -> BusConfig {
        self.cfg
    }

    /// The transport.
    pub fn transport_mut(&mut self) -> &mut T {
        &mut self.t
    }

    /// Ping `id`.
    pub fn ping(&mut self, id: u8) -> Result<PingReply, BearError> {
        let n = encode_ping(&mut self.tx, id)
            .map_err(|source| BearError::Encode { op: "ping", source })?;
        let mut out = [RegValue::U32(0)];
        let error = self.transact("ping", id, n, &[crate::RegType::U32], &mut out)?;
        Ok(PingReply {
            error,
            version: out[0].as_u32().unwrap_or(0),
        })
    }

    /// Read status registers of `id` into `out` (same length as `regs`).
    pub fn read_status(
        &mut self,
        id: u8,
        regs: &[StatusReg],
        out: &mut [RegValue],
    ) -> Result<ErrorByte, BearError> {
        let (addrs, types, k) = lists(regs.iter().map(|r| (r.addr(), r.ty())), "read_status")?;
        let n = encode_read(&mut self.tx, id, Instruction::ReadStat, &addrs[..k]).map_err(
            |source| BearError::Encode {
                op: "read_status",
                source,
            },
        )?;
        self.transact("read_status", id, n, &types[..k], out)
    }

    /// Read config registers of `id` into `out`.
    pub fn read_config(
        &mut self,
        id: u8,
        regs: &[ConfigReg],
        out: &mut [RegValue],
    ) -> Result<ErrorByte, BearError> {
        let (addrs, types, k) = lists(regs.iter().map(|r| (r.addr(), r.ty())), "read_config")?;
        let n =
            encode_read(&mut self.tx, id, Instruction::ReadCfg, &addrs[..k]).map_err(|source| {
                BearError::Encode {
                    op: "read_config",
                    source,
                }
            })?;
        self.transact("read_config", id, n, &types[..k], out)
    }

    /// Write status registers (no reply is sent by the firmware).
    pub fn write_status(
        &mut self,
        id: u8,
        pairs: &[(StatusReg, RegValue)],
    ) -> Result<(), BearError> {
        let mut p = [(0u8, RegValue::U32(0)); MAX_READ_REGS];
        if pairs.len() > MAX_READ_REGS {
            return Err(BearError::TooManyRegisters {
                op: "write_status",
                n: pairs.len(),
                max: MAX_READ_REGS,
            });
        }
        for (i, (r, v)) in pairs.iter().enumerate() {
            if !r.info().writable {
                return Err(BearError::ReadOnly {
                    op: "write_status",
                    reg: r.name(),
                });
            }
            p[i] = (r.addr(), typed(r.ty(), *v));
        }
        let n = encode_write(&mut self.tx, id, Instruction::WriteStat, &p[..pairs.len()]).map_err(
            |source| BearError::Encode {
                op: "write_status",
                source,
            },
        )?;
        self.send_only("write_status", n)
    }

    /// Write config registers (only accepted by the actuator while torque is disabled).
    pub fn write_config(
        &mut self,
        id: u8,
        pairs: &[(ConfigReg, RegValue)],
    ) -> Result<(), BearError> {
        let mut p = [(0u8, RegValue::U32(0)); MAX_READ_REGS];
        if pairs.len() > MAX_READ_REGS {
            return Err(BearError::TooManyRegisters {
                op: "write_config",
                n: pairs.len(),
                max: MAX_READ_REGS,
            });
        }
        for (i, (r, v)) in pairs.iter().enumerate() {
            p[i] = (r.addr(), typed(r.ty(), *v));
        }
        let n = encode_write(&mut self.tx, id, Instruction::WriteCfg, &p[..pairs.len()]).map_err(
            |source| BearError::Encode {
                op: "write_config",
                source,
            },
        )?;
        self.send_only("write_config", n)
    }

    /// Set torque_enable (3 = damping, the safe fallback).
    pub fn set_torque_enable(
        &mut self,
        id: u8,
        state: crate::TorqueEnable,
    ) -> Result<(), BearError> {
        self.write_status(
            id,
            &[(StatusReg::TorqueEnable, RegValue::U32(state as u32))],
        )
    }

    fn send_only(&mut self, op: &'static str, n: usize) -> Result<(), BearError> {
        self.stats.requests += 1;
        self.t
            .send(&self.tx[..n])
            .map_err(|source| BearError::Io { op, source })
    }

    /// One request/reply with deadline and bounded retries.
    fn transact(
        &mut self,
        op: &'static str,
        id: u8,
        n_tx: usize,
        types: &[crate::RegType],
        out: &mut [RegValue],
    ) -> Result<ErrorByte, BearError> {
        let expect_data = 4 * types.len();
        let reply_len = expect_data + 6;
        let timeout =
            wire_time(n_tx + reply_len, self.cfg.baud) + Duration::from_micros(self.cfg.margin_us);
        let attempts = 1 + self.cfg.retries as u32;
        let mut last = LastSeen::Silence;
        for attempt in 0..attempts {
            if attempt > 0 {
                self.stats.retries += 1;
            }
            self.t
                .discard_input()
                .map_err(|source| BearError::Io { op, source })?;
            self.fill = 0;
            self.stats.requests += 1;
            match self.t.send(&self.tx[..n_tx]) {
                Ok(()) => {}
                Err(e) if transient(&e) => {
                    self.stats.send_timeouts += 1;
                    last = LastSeen::Silence;
                    continue;
                }
                Err(source) => return Err(BearError::Io { op, source }),
            }
            let deadline = Instant::now() + timeout;
            match self.await_reply(id, expect_data, deadline, op)? {
                Ok((err, start)) => {
                    for (i, (&ty, o)) in types.iter().zip(out.iter_mut()).enumerate() {
                        let b = &self.rx[start + 4 * i..start + 4 * i + 4];
                        *o = RegValue::from_le_bytes(ty, [b[0], b[1], b[2], b[3]]);
                    }
                    self.note_error_byte(err);
                    return Ok(err);
                }
                Err(seen) => {
                    if matches!(seen, LastSeen::Silence | LastSeen::Incomplete(_)) {
                        self.stats.timeouts += 1;
                    }
                    last = seen;
                }
            }
        }
        self.stats.failures += 1;
        Err(BearError::NoReply {
            id,
            op,
            attempts,
            last,
        })
    }

    fn note_error_byte(&mut self, e: ErrorByte) {
        if e.has_fault() {
            self.stats.fault_replies += 1;
        } else if e.warnings() != 0 {
            self.stats.warning_replies += 1;
        }
    }

    /// Read until a valid reply from `id` with `expect_data` bytes arrives, a corrupt one does
    /// (no point waiting further), or the deadline passes. On success returns the error byte and
    /// the offset of the data in `rx`.
    fn await_reply(
        &mut self,
        id: u8,
        expect_data: usize,
        deadline: Instant,
        op: &'static str,
    ) -> Result<Result<(ErrorByte, usize), LastSeen>, BearError> {
        let mut seen = LastSeen::Silence;
        let mut consumed = 0usize;
        loop {
            // Parse what we have.
            loop {
                match scan(&self.rx[consumed..self.fill]) {
                    Scan::Frame { start, len } => {
                        self.stats.garbage_bytes += start as u64;
                        let at = consumed + start;
                        consumed = at + len;
                        match decode_status(&self.rx[at..at + len]) {
                            Ok((p, _)) if p.id == id => {
                                if p.data.len() == expect_data {
                                    return Ok(Ok((p.error, at + 5)));
                                }
                                self.stats.invalid_frames += 1;
                                return Ok(Err(LastSeen::Bad(DecodeError::DataLength {
                                    id,
                                    got: p.data.len(),
                                    expected: expect_data,
                                })));
                            }
                            Ok((p, _)) => {
                                self.stats.wrong_id += 1;
                                seen = LastSeen::WrongId(p.id);
                            }
                            Err(e @ DecodeError::Checksum { .. }) => {
                                self.stats.checksum_errors += 1;
                                return Ok(Err(LastSeen::Bad(e)));
                            }
                            Err(e) => {
                                self.stats.invalid_frames += 1;
                                seen = LastSeen::Bad(e);
                            }
                        }
                    }
                    Scan::Partial { start } => {
                        self.stats.garbage_bytes += start as u64;
                        consumed += start;
                        break;
                    }
                    Scan::Nothing { keep_from } => {
                        self.stats.garbage_bytes += keep_from as u64;
                        consumed += keep_from;
                        break;
                    }
                }
            }
            // Compact.
            if consumed > 0 {
                self.rx.copy_within(consumed..self.fill, 0);
                self.fill -= consumed;
                consumed = 0;
            }
            if self.fill == RX_CAP {
                // A flood of bytes that never forms a frame: drop it.
                self.stats.garbage_bytes += RX_CAP as u64;
                self.fill = 0;
            }
            let n = self
                .t
                .recv(&mut self.rx[self.fill..], deadline)
                .map_err(|source| BearError::Io { op, source })?;
            if n == 0 {
                if Instant::now() >= deadline {
                    if seen == LastSeen::Silence && self.fill > 0 {
                        return Ok(Err(LastSeen::Incomplete(self.fill)));
                    }
                    return Ok(Err(seen));
                }
                continue;
            }
            self.fill += n;
        }
    }

    /// Run one bulk cycle: send the request, then collect and check every device's reply on its
    /// own. Per-device outcomes are left in the cycle. Returns the number of valid replies.
    /// Only transport failures are errors; missing or bad replies are per-device results.
    pub fn bulk(&mut self, cycle: &mut BulkCycle) -> Result<usize, BearError> {
        let op = "bulk";
        let n_tx = cycle
            .encode(&mut self.tx)
            .map_err(|source| BearError::Encode { op, source })?;
        cycle.reset_replies();
        self.stats.bulk_cycles += 1;
        let reply_len = cycle.reply_len();
        let timeout = wire_time(n_tx + reply_len, self.cfg.baud)
            + Duration::from_micros(self.cfg.bulk_margin_us);
        let attempts = 1 + self.cfg.bulk_retries as u32;
        for attempt in 0..attempts {
            if attempt > 0 {
                self.stats.retries += 1;
                cycle.retry_failed();
            }
            self.t
                .discard_input()
                .map_err(|source| BearError::Io { op, source })?;
            self.fill = 0;
            self.stats.requests += 1;
            match self.t.send(&self.tx[..n_tx]) {
                Ok(()) => {}
                Err(e) if transient(&e) => {
                    // The line is congested this tick: every device counts as not answering.
                    self.stats.send_timeouts += 1;
                    cycle.fail_pending(ReplyFault::NoReply);
                    continue;
                }
                Err(source) => return Err(BearError::Io { op, source }),
            }
            if reply_len == 0 {
                return Ok(0);
            }
            let deadline = Instant::now() + timeout;
            self.collect_bulk(cycle, deadline)?;
            if cycle.all_ok() {
                break;
            }
        }
        let mut failed = 0u64;
        for r in cycle.replies() {
            match r {
                DeviceReply::Ok(e) => {
                    if e.has_fault() {
                        self.stats.fault_replies += 1;
                    } else if e.warnings() != 0 {
                        self.stats.warning_replies += 1;
                    }
                }
                _ => failed += 1,
            }
        }
        self.stats.bulk_device_failures += failed;
        Ok(cycle.ok_count())
    }

    fn collect_bulk(&mut self, cycle: &mut BulkCycle, deadline: Instant) -> Result<(), BearError> {
        let mut consumed = 0usize;
        loop {
            loop {
                match scan(&self.rx[consumed..self.fill]) {
                    Scan::Frame { start, len } => {
                        self.stats.garbage_bytes += start as u64;
                        let at = consumed + start;
                        consumed = at + len;
                        let decoded = decode_status(&self.rx[at..at + len]);
                        if decoded.is_err() {
                            // The LEN byte itself may be what is corrupt: resynchronise just past
                            // this header rather than trusting the claimed length, so the next
                            // device's reply is not swallowed.
                            consumed = at + 2;
                        }
                        match decoded {
                            Ok((p, _)) => match cycle.index_of(p.id) {
                                Some(dev) => {
                                    if !cycle.accept(dev, p.error, p.data) {
                                        self.stats.duplicates += 1;
                                    } else if !matches!(cycle.replies()[dev], DeviceReply::Ok(_)) {
                                        self.stats.invalid_frames += 1;
                                    }
                                }
                                None => self.stats.wrong_id += 1,
                            },
                            Err(DecodeError::Checksum { id, .. }) => {
                                self.stats.checksum_errors += 1;
                                if let Some(dev) = cycle.index_of(id) {
                                    cycle.reject(dev, ReplyFault::Checksum);
                                }
                            }
                            Err(DecodeError::InvalidErrorByte { id, byte }) => {
                                self.stats.invalid_frames += 1;
                                if let Some(dev) = cycle.index_of(id) {
                                    cycle.reject(dev, ReplyFault::InvalidErrorByte(byte));
                                }
                            }
                            Err(DecodeError::DataLength { id, .. }) => {
                                self.stats.invalid_frames += 1;
                                if let Some(dev) = cycle.index_of(id) {
                                    cycle.reject(dev, ReplyFault::DataLength);
                                }
                            }
                            Err(_) => self.stats.invalid_frames += 1,
                        }
                    }
                    Scan::Partial { start } => {
                        self.stats.garbage_bytes += start as u64;
                        consumed += start;
                        break;
                    }
                    Scan::Nothing { keep_from } => {
                        self.stats.garbage_bytes += keep_from as u64;
                        consumed += keep_from;
                        break;
                    }
                }
            }
            if consumed > 0 {
                self.rx.copy_within(consumed..self.fill, 0);
                self.fill -= consumed;
                consumed = 0;
            }
            if cycle
                .replies()
                .iter()
                .all(|r| !matches!(r, DeviceReply::Pending))
            {
                return Ok(());
            }
            if self.fill == RX_CAP {
                self.stats.garbage_bytes += RX_CAP as u64;
                self.fill = 0;
            }
            let n = self
                .t
                .recv(&mut self.rx[self.fill..], deadline)
                .map_err(|source| BearError::Io { op: "bulk", source })?;
            if n == 0 {
                if Instant::now() >= deadline {
                    let pending = cycle
                        .replies()
                        .iter()
                        .filter(|r| matches!(r, DeviceReply::Pending))
                        .count();
                    if pending > 0 {
                        self.stats.timeouts += 1;
                    }
                    cycle.fail_pending(ReplyFault::NoReply);
                    return Ok(());
                }
                continue;
            }
            self.fill += n;
        }
    }
}

/// A send that timed out or would block: congestion, not a dead port.
fn transient(e: &io::Error) -> bool {
    matches!(
        e.kind(),
        io::ErrorKind::TimedOut | io::ErrorKind::WouldBlock | io::ErrorKind::Interrupted
    )
}

fn typed(ty: crate::RegType, v: RegValue) -> RegValue {
    match (ty, v) {
        (crate::RegType::F32, RegValue::U32(u)) => RegValue::F32(u as f32),
        (crate::RegType::U32, RegValue::F32(x)) => RegValue::U32(x.max(0.0) as u32),
        _ => v,
    }
}

type Lists = ([u8; MAX_READ_REGS], [crate::RegType; MAX_READ_REGS], usize);

fn lists(
    it: impl ExactSizeIterator<Item = (u8, crate::RegType)>,
    op: &'static str,
) -> Result<Lists, BearError> {
    let n = it.len();
    if n == 0 || n > MAX_READ_REGS {
        return Err(BearError::TooManyRegisters {
            op,
            n,
            max: MAX_READ_REGS,
        });
    }
    let mut a = [0u8; MAX_READ_REGS];
    let mut t = [crate::RegType::F32; MAX_READ_REGS];
    for (i, (addr, ty)) in it.enumerate() {
        a[i] = addr;
        t[i] = ty;
    }
    Ok((a, t, n))
}

//! BULK_COMM (0x12), one read/write cycle for a whole chain (docs/PROTOCOLS.md 1.6).
//!
//! Request: `FF FF FE LEN 12 M (R<<4|W) read_addrs write_addrs {id, W x value}xM CHK`.
//! Replies: one ordinary status packet per motor, in request order, only when R > 0.
//! Each reply is checked on its own so one bad motor does not spoil the cycle.

use crate::error_byte::ErrorByte;
use crate::packet::{BROADCAST_ID, EncodeError, FrameBuilder, Instruction, MAX_LEN};
use crate::registers::{RegValue, StatusReg};

/// Most devices in one cycle. With 3 reads and 3 writes LEN allows 18; 16 leaves margin.
pub const MAX_BULK_DEVICES: usize = 16;
/// Most registers read or written per cycle (a nibble each).
pub const MAX_BULK_REGS: usize = 15;

/// What went wrong with one device's part of a cycle.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ReplyFault {
    /// No reply arrived before the deadline.
    NoReply,
    /// A frame arrived but its checksum was wrong.
    Checksum,
    /// A frame arrived with the wrong amount of data.
    DataLength,
    /// The error byte had bit 7 clear.
    InvalidErrorByte(u8),
}

impl std::fmt::Display for ReplyFault {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            ReplyFault::NoReply => f.write_str("no reply before the deadline"),
            ReplyFault::Checksum => f.write_str("reply checksum mismatch"),
            ReplyFault::DataLength => f.write_str("reply has the wrong data length"),
            ReplyFault::InvalidErrorByte(b) => write!(f, "invalid error byte 0x{b:02X}"),
        }
    }
}

/// Outcome for one device in the last cycle.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum DeviceReply {
    /// Not yet run.
    Pending,
    /// Valid reply; values are in [`BulkCycle::read_values`].
    Ok(ErrorByte),
    /// Invalid or missing reply.
    Failed(ReplyFault),
}

/// A preallocated bulk cycle: which registers to read/write, for which IDs, the values to write
/// and, after the bus has run it, the per-device replies.
#[derive(Debug, Clone)]
pub struct BulkCycle {
    ids: [u8; MAX_BULK_DEVICES],
    n_ids: usize,
    read: [StatusReg; MAX_BULK_REGS],
    n_read: usize,
    write: [StatusReg; MAX_BULK_REGS],
    n_write: usize,
    /// Values to write, `[device][write register]`.
    write_values: [[RegValue; MAX_BULK_REGS]; MAX_BULK_DEVICES],
    /// Values read, `[device][read register]` (valid where `replies[device]` is `Ok`).
    read_values: [[RegValue; MAX_BULK_REGS]; MAX_BULK_DEVICES],
    /// Per-device outcome of the last run.
    replies: [DeviceReply; MAX_BULK_DEVICES],
}

impl BulkCycle {
    /// A cycle over `ids`, reading `read` and writing `write` (status registers only).
    pub fn new(ids: &[u8], read: &[StatusReg], write: &[StatusReg]) -> Result<Self, EncodeError> {
        if ids.is_empty() || ids.len() > MAX_BULK_DEVICES {
            return Err(EncodeError::Bulk("between 1 and 16 device IDs required"));
        }
        if read.len() > MAX_BULK_REGS || write.len() > MAX_BULK_REGS {
            return Err(EncodeError::Bulk("at most 15 read and 15 write registers"));
        }
        if write.iter().any(|r| !r.info().writable) {
            return Err(EncodeError::Bulk("a write register is read-only"));
        }
        for (i, &id) in ids.iter().enumerate() {
            if id >= BROADCAST_ID {
                return Err(EncodeError::Bulk("device ID must be below 0xFE"));
            }
            if ids[..i].contains(&id) {
                return Err(EncodeError::Bulk("duplicate device ID"));
            }
        }
        let (m, r, w) = (ids.len(), read.len(), write.len());
        if 3 + r + w + m + 4 * w * m + 1 > MAX_LEN as usize {
            return Err(EncodeError::TooLong);
        }
        let mut c = BulkCycle {
            ids: [0; MAX_BULK_DEVICES],
            n_ids: m,
            read: [StatusReg::TorqueEnable; MAX_BULK_REGS],
            n_read: r,
            write: [StatusReg::TorqueEnable; MAX_BULK_REGS],
            n_write: w,
            write_values: [[RegValue::U32(0); MAX_BULK_REGS]; MAX_BULK_DEVICES],
            read_values: [[RegValue::U32(0); MAX_BULK_REGS]; MAX_BULK_DEVICES],
            replies: [DeviceReply::Pending; MAX_BULK_DEVICES],
        };
        c.ids[..m].copy_from_slice(ids);
        c.read[..r].copy_from_slice(read);
        c.write[..w].copy_from_slice(write);
        for d in 0..m {
            for (k, reg) in write.iter().enumerate() {
                c.write_values[d][k] = RegValue::from_le_bytes(reg.ty(), [0; 4]);
            }
        }
        Ok(c)
    }

    /// Device IDs in request (and reply) order.
    #[inline]
    pub fn ids(&self) -> &[u8] {
        &self.ids[..self.n_ids]
    }

    /// Registers read.
    #[inline]
    pub fn read_regs(&self) -> &[StatusReg] {
        &self.read[..self.n_read]
    }

    /// Registers written.
    #[inline]
    pub fn write_regs(&self) -> &[StatusReg] {
        &self.write[..self.n_write]
    }

    /// Set the value device `dev` (index into [`ids`](Self::ids)) gets for write register `k`.
    /// The value is converted to the register's wire type.
    #[inline]
    pub fn set_write(&mut self, dev: usize, k: usize, v: RegValue) {
        if dev < self.n_ids && k < self.n_write {
            let ty = self.write[k].ty();
            self.write_values[dev][k] = match (ty, v) {
                (crate::RegType::F32, RegValue::U32(u)) => RegValue::F32(u as f32),
                (crate::RegType::U32, RegValue::F32(x)) => RegValue::U32(x.max(0.0) as u32),
                _ => v,
            };
        }
    }

    /// Set all write values of device `dev` as floats (u32 registers are converted).
    #[inline]
    pub fn set_write_f32(&mut self, dev: usize, values: &[f32]) {
        for (k, &v) in values.iter().enumerate() {
            self.set_write(dev, k, RegValue::F32(v));
        }
    }

    /// Value read from device `dev` for read register `k`, if its reply was valid.
    #[inline]
    pub fn read_value(&self, dev: usize, k: usize) -> Option<RegValue> {
        match self.replies.get(dev)? {
            DeviceReply::Ok(_) if k < self.n_read => Some(self.read_values[dev][k]),
            _ => None,
        }
    }

    /// All values read from device `dev`.
    #[inline]
    pub fn read_values(&self, dev: usize) -> Option<&[RegValue]> {
        match self.replies.get(dev)? {
            DeviceReply::Ok(_) => Some(&self.read_values[dev][..self.n_read]),
            _ => None,
        }
    }

    /// Per-device outcome of the last run.
    #[inline]
    pub fn replies(&self) -> &[DeviceReply] {
        &self.replies[..self.n_ids]
    }

    /// Bytes of the request frame.
    pub fn request_len(&self) -> usize {
        let (m, r, w) = (self.n_ids, self.n_read, self.n_write);
        4 + 3 + r + w + m + 4 * w * m + 1
    }

    /// Bytes of all replies (0 when nothing is read: the firmware then sends nothing).
    pub fn reply_len(&self) -> usize {
        if self.n_read == 0 {
            0
        } else {
            self.n_ids * (4 * self.n_read + 6)
        }
    }

    /// Encode the request into `buf`.
    pub fn encode(&self, buf: &mut [u8]) -> Result<usize, EncodeError> {
        let mut f = FrameBuilder::new(buf, BROADCAST_ID, Instruction::BulkComm as u8)?;
        f.push(self.n_ids as u8)
            .push(((self.n_read as u8) << 4) | self.n_write as u8);
        for r in self.read_regs() {
            f.push(r.addr());
        }
        for w in self.write_regs() {
            f.push(w.addr());
        }
        for d in 0..self.n_ids {
            f.push(self.ids[d]);
            for k in 0..self.n_write {
                f.value(self.write_values[d][k]);
            }
        }
        f.finish()
    }

    /// Mark every device pending (start of a run).
    pub(crate) fn reset_replies(&mut self) {
        self.replies = [DeviceReply::Pending; MAX_BULK_DEVICES];
    }

    /// Before a retry: failed devices become pending again, valid replies are kept.
    pub(crate) fn retry_failed(&mut self) {
        for r in &mut self.replies[..self.n_ids] {
            if matches!(r, DeviceReply::Failed(_)) {
                *r = DeviceReply::Pending;
            }
        }
    }

    /// Mark every still-pending device failed with `fault`.
    pub(crate) fn fail_pending(&mut self, fault: ReplyFault) {
        for r in &mut self.replies[..self.n_ids] {
            if matches!(r, DeviceReply::Pending | DeviceReply::Failed(_)) {
                *r = DeviceReply::Failed(fault_merge(*r, fault));
            }
        }
    }

    /// Index of `id` among the cycle's devices.
    #[inline]
    pub fn index_of(&self, id: u8) -> Option<usize> {
        self.ids().iter().position(|&x| x == id)
    }

    /// Record a valid reply. Returns false if it was a duplicate.
    pub(crate) fn accept(&mut self, dev: usize, error: ErrorByte, data: &[u8]) -> bool {
        if matches!(self.replies[dev], DeviceReply::Ok(_)) {
            return false;
        }
        if data.len() != 4 * self.n_read {
            self.replies[dev] = DeviceReply::Failed(ReplyFault::DataLength);
            return true;
        }
        for k in 0..self.n_read {
            let b = [
                data[4 * k],
                data[4 * k + 1],
                data[4 * k + 2],
                data[4 * k + 3],
            ];
            self.read_values[dev][k] = RegValue::from_le_bytes(self.read[k].ty(), b);
        }
        self.replies[dev] = DeviceReply::Ok(error);
        true
    }

    /// Record a fault for a device whose reply could be attributed (e.g. checksum) unless a
    /// valid reply was already recorded.
    pub(crate) fn reject(&mut self, dev: usize, fault: ReplyFault) {
        if !matches!(self.replies[dev], DeviceReply::Ok(_)) {
            self.replies[dev] = DeviceReply::Failed(fault);
        }
    }

    /// Number of devices with a valid reply.
    pub fn ok_count(&self) -> usize {
        self.replies()
            .iter()
            .filter(|r| matches!(r, DeviceReply::Ok(_)))
            .count()
    }

    /// Whether every device replied validly (or nothing was read).
    pub fn all_ok(&self) -> bool {
        self.n_read == 0 || self.ok_count() == self.n_ids
    }
}

fn fault_merge(prev: DeviceReply, new: ReplyFault) -> ReplyFault {
    match prev {
        // A specific earlier fault is more useful than "no reply".
        DeviceReply::Failed(f) => f,
        _ => new,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn bulk_read_vector() {
        // docs/PROTOCOLS.md 1.6 / ww-bear: read present_pos, present_vel from IDs 1,2.
        let c = BulkCycle::new(
            &[1, 2],
            &[StatusReg::PresentPosition, StatusReg::PresentVelocity],
            &[],
        )
        .unwrap();
        let mut b = [0u8; 64];
        let n = c.encode(&mut b).unwrap();
        assert_eq!(
            &b[..n],
            &[
                0xFF, 0xFF, 0xFE, 0x08, 0x12, 0x02, 0x20, 0x09, 0x08, 0x01, 0x02, 0xB1
            ]
        );
        assert_eq!(n, c.request_len());
        assert_eq!(c.reply_len(), 2 * 14);
    }

    #[test]
    fn bulk_read_write_vector() {
        let mut c = BulkCycle::new(
            &[1, 2],
            &[
                StatusReg::PresentPosition,
                StatusReg::PresentVelocity,
                StatusReg::PresentIq,
            ],
            &[StatusReg::GoalIq],
        )
        .unwrap();
        c.set_write(0, 0, RegValue::F32(0.5));
        c.set_write(1, 0, RegValue::F32(-0.5));
        let mut b = [0u8; 64];
        let n = c.encode(&mut b).unwrap();
        let expect = [
            0xFF, 0xFF, 0xFE, 0x12, 0x12, 0x02, 0x31, 0x09, 0x08, 0x07, 0x03, 0x01, 0x00, 0x00,
            0x00, 0x3F, 0x02, 0x00, 0x00, 0x00, 0xBF, 0x8E,
        ];
        assert_eq!(&b[..n], &expect);
    }

    #[test]
    fn rejects_bad_cycles() {
        assert!(BulkCycle::new(&[], &[], &[]).is_err());
        assert!(BulkCycle::new(&[1, 1], &[StatusReg::PresentIq], &[]).is_err());
        assert!(BulkCycle::new(&[1], &[], &[StatusReg::PresentIq]).is_err());
        assert!(BulkCycle::new(&[0xFE], &[StatusReg::PresentIq], &[]).is_err());
    }
}

//! The error byte returned in every status packet (docs/PROTOCOLS.md 1.7).
//!
//! Bit 7 is always set in a valid reply (0x80 = no error). Bits 0 and 1 are warnings that clear
//! on their own (a corrupted packet was received; a temperature is above temp_limit_low). Bits
//! 2..6 are real faults that need intervention.

use std::fmt;

/// Raw error/status byte of a BEAR reply.
#[derive(Clone, Copy, PartialEq, Eq, Hash, Default)]
pub struct ErrorByte(pub u8);

impl ErrorByte {
    /// The "no error" value.
    pub const OK: ErrorByte = ErrorByte(0x80);
    /// Bit 7: set in every valid reply.
    pub const VALID: u8 = 0x80;
    /// Bit 0: the actuator received a corrupted packet (self-clearing warning).
    pub const COMMUNICATION: u8 = 0x01;
    /// Bit 1: a temperature is above temp_limit_low (self-clearing warning).
    pub const OVERHEAT: u8 = 0x02;
    /// Bit 2: absolute position (encoder / multi-turn) error.
    pub const ABSOLUTE_POSITION: u8 = 0x04;
    /// Bit 3: watchdog timeout or E-stop.
    pub const WATCHDOG_ESTOP: u8 = 0x08;
    /// Bit 4: joint limit exceeded.
    pub const JOINT_LIMIT: u8 = 0x10;
    /// Bit 5: hardware fault (input voltage out of range or MOSFET driver).
    pub const HARDWARE: u8 = 0x20;
    /// Bit 6: initialization (corrupted save file, calibration needed).
    pub const INITIALIZATION: u8 = 0x40;
    /// Mask of the self-clearing warning bits.
    pub const WARNING_MASK: u8 = Self::COMMUNICATION | Self::OVERHEAT;
    /// Mask of the fault bits.
    pub const FAULT_MASK: u8 = 0x7C;

    const NAMES: [(u8, &'static str); 7] = [
        (Self::COMMUNICATION, "communication"),
        (Self::OVERHEAT, "overheat"),
        (Self::ABSOLUTE_POSITION, "absolute-position"),
        (Self::WATCHDOG_ESTOP, "watchdog/e-stop"),
        (Self::JOINT_LIMIT, "joint-limit"),
        (Self::HARDWARE, "hardware"),
        (Self::INITIALIZATION, "initialization"),
    ];

    /// Whether bit 7 is set (AOS/BRUCE treat a byte without it as an invalid code).
    #[inline]
    pub fn is_valid(self) -> bool {
        self.0 & Self::VALID != 0
    }

    /// Exactly 0x80.
    #[inline]
    pub fn is_ok(self) -> bool {
        self.0 == Self::OK.0
    }

    /// Set warning bits (bits 0..1).
    #[inline]
    pub fn warnings(self) -> u8 {
        self.0 & Self::WARNING_MASK
    }

    /// Set fault bits (bits 2..6).
    #[inline]
    pub fn faults(self) -> u8 {
        self.0 & Self::FAULT_MASK
    }

    /// A real fault is present (warnings alone do not count).
    #[inline]
    pub fn has_fault(self) -> bool {
        self.faults() != 0
    }

    /// The watchdog/E-stop bit: recovery needs the operator, not a re-enable.
    #[inline]
    pub fn is_estop(self) -> bool {
        self.0 & Self::WATCHDOG_ESTOP != 0
    }
}

impl fmt::Debug for ErrorByte {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "ErrorByte(0x{:02X}: {self})", self.0)
    }
}

impl fmt::Display for ErrorByte {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        if !self.is_valid() {
            return write!(f, "invalid error byte 0x{:02X} (bit 7 clear)", self.0);
        }
        if self.is_ok() {
            return f.write_str("ok");
        }
        let mut first = true;
        for (mask, name) in Self::NAMES {
            if self.0 & mask != 0 {
                if !first {
                    f.write_str(", ")?;
                }
                first = false;
                let class = if mask & Self::WARNING_MASK != 0 {
                    "warning"
                } else {
                    "fault"
                };
                write!(f, "{name} {class}")?;
            }
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn warnings_are_not_faults() {
        let e = ErrorByte(0x80 | 0x01 | 0x02);
        assert!(e.is_valid());
        assert!(!e.is_ok());
        assert!(!e.has_fault());
        assert_eq!(e.warnings(), 0x03);
        assert_eq!(e.to_string(), "communication warning, overheat warning");
        let f = ErrorByte(0x80 | 0x08);
        assert!(f.has_fault() && f.is_estop());
        assert_eq!(f.to_string(), "watchdog/e-stop fault");
        assert!(!ErrorByte(0x00).is_valid());
    }
}

//! Typed register tables (docs/PROTOCOLS.md 1.5).
//!
//! Every BEAR register is 4 bytes little-endian, but some hold an IEEE-754 `f32` and some a
//! `u32`. Decoding everything as `f32` (as PyBEAR's multi-register helpers do) corrupts the
//! integer registers, so each register carries its type here.

use std::fmt;

/// Wire type of a register's 4 bytes.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum RegType {
    /// IEEE-754 single precision, little-endian.
    F32,
    /// Unsigned 32-bit integer, little-endian.
    U32,
}

/// A decoded register value.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum RegValue {
    /// Float register value.
    F32(f32),
    /// Integer register value.
    U32(u32),
}

impl RegValue {
    /// Little-endian wire bytes.
    #[inline]
    pub fn to_le_bytes(self) -> [u8; 4] {
        match self {
            RegValue::F32(v) => v.to_le_bytes(),
            RegValue::U32(v) => v.to_le_bytes(),
        }
    }

    /// Decode 4 little-endian bytes as `ty`.
    #[inline]
    pub fn from_le_bytes(ty: RegType, b: [u8; 4]) -> RegValue {
        match ty {
            RegType::F32 => RegValue::F32(f32::from_le_bytes(b)),
            RegType::U32 => RegValue::U32(u32::from_le_bytes(b)),
        }
    }

    /// The value as `f32` (integers are converted).
    #[inline]
    pub fn as_f32(self) -> f32 {
        match self {
            RegValue::F32(v) => v,
            RegValue::U32(v) => v as f32,
        }
    }

    /// The value as `u32`, or `None` for a float register.
    #[inline]
    pub fn as_u32(self) -> Option<u32> {
        match self {
            RegValue::U32(v) => Some(v),
            RegValue::F32(_) => None,
        }
    }

    /// Wire type of this value.
    #[inline]
    pub fn reg_type(self) -> RegType {
        match self {
            RegValue::F32(_) => RegType::F32,
            RegValue::U32(_) => RegType::U32,
        }
    }
}

/// One row of a register table.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct RegInfo {
    /// Register index on the wire.
    pub addr: u8,
    /// Name as used in the Westwood SDK tables.
    pub name: &'static str,
    /// Wire type.
    pub ty: RegType,
    /// Whether the host may write it.
    pub writable: bool,
}

const fn r(addr: u8, name: &'static str, ty: RegType, writable: bool) -> RegInfo {
    RegInfo {
        addr,
        name,
        ty,
        writable,
    }
}

use RegType::{F32, U32};

/// Status registers (READ_STAT 0x02 / WRITE_STAT 0x03 / BULK_COMM), indexed by address.
pub const STATUS_TABLE: [RegInfo; 16] = [
    r(0x00, "torque_enable", U32, true),
    // ww-bear types this f32; the official AOS table says u32.
    r(0x01, "homing_complete", U32, true),
    r(0x02, "goal_id", F32, true),
    r(0x03, "goal_iq", F32, true),
    r(0x04, "goal_velocity", F32, true),
    r(0x05, "goal_position", F32, true),
    r(0x06, "present_id", F32, false),
    r(0x07, "present_iq", F32, false),
    r(0x08, "present_velocity", F32, false),
    r(0x09, "present_position", F32, false),
    r(0x0A, "input_voltage", F32, false),
    r(0x0B, "winding_temperature", F32, false),
    r(0x0C, "powerstage_temperature", F32, false),
    r(0x0D, "ic_temperature", F32, false),
    // Dropped from SDK manual v1.2.1 as never implemented; do not rely on these two.
    r(0x0E, "error_status", U32, false),
    r(0x0F, "warning_status", U32, false),
];

/// Configuration registers (READ_CFG 0x04 / WRITE_CFG 0x05), indexed by address.
/// Writable only while torque is disabled.
pub const CONFIG_TABLE: [RegInfo; 31] = [
    r(0x00, "id", U32, true),
    r(0x01, "mode", U32, true),
    // Encoding of the baudrate register is UNCONFIRMED (docs/PROTOCOLS.md 1.1).
    r(0x02, "baudrate", U32, true),
    r(0x03, "homing_offset", F32, true),
    r(0x04, "p_gain_id", F32, true),
    r(0x05, "i_gain_id", F32, true),
    r(0x06, "d_gain_id", F32, true),
    r(0x07, "p_gain_iq", F32, true),
    r(0x08, "i_gain_iq", F32, true),
    r(0x09, "d_gain_iq", F32, true),
    r(0x0A, "p_gain_velocity", F32, true),
    r(0x0B, "i_gain_velocity", F32, true),
    r(0x0C, "d_gain_velocity", F32, true),
    r(0x0D, "p_gain_position", F32, true),
    r(0x0E, "i_gain_position", F32, true),
    r(0x0F, "d_gain_position", F32, true),
    r(0x10, "p_gain_force", F32, true),
    r(0x11, "i_gain_force", F32, true),
    r(0x12, "d_gain_force", F32, true),
    r(0x13, "limit_acc_max", F32, true),
    r(0x14, "limit_i_max", F32, true),
    r(0x15, "limit_velocity_max", F32, true),
    r(0x16, "limit_position_min", F32, true),
    r(0x17, "limit_position_max", F32, true),
    r(0x18, "min_voltage", F32, true),
    r(0x19, "max_voltage", F32, true),
    // Units UNCONFIRMED.
    r(0x1A, "watchdog_timeout", U32, true),
    r(0x1B, "temp_limit_low", F32, true),
    r(0x1C, "temp_limit_high", F32, true),
    // 0x1D is not documented anywhere; kept as a typed placeholder so indices equal addresses.
    r(0x1D, "reserved_1d", U32, false),
    // Only in ww-bear, "experimental": UNCONFIRMED.
    r(0x1E, "return_time_delay", U32, true),
];

macro_rules! reg_enum {
    ($(#[$m:meta])* $name:ident, $table:ident, { $($(#[$vm:meta])* $v:ident = $a:expr),* $(,)? }) => {
        $(#[$m])*
        #[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
        #[repr(u8)]
        pub enum $name { $($(#[$vm])* $v = $a),* }

        impl $name {
            /// Every register, in address order.
            pub const ALL: &'static [$name] = &[$($name::$v),*];

            /// Wire address.
            #[inline]
            pub const fn addr(self) -> u8 { self as u8 }

            /// Table row for this register.
            #[inline]
            pub const fn info(self) -> RegInfo { $table[self as usize] }

            /// Wire type.
            #[inline]
            pub const fn ty(self) -> RegType { self.info().ty }

            /// SDK name.
            #[inline]
            pub const fn name(self) -> &'static str { self.info().name }

            /// Register at `addr`, if any.
            pub fn from_addr(addr: u8) -> Option<$name> {
                $name::ALL.iter().copied().find(|r| r.addr() == addr)
            }
        }

        impl fmt::Display for $name {
            fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
                write!(f, "{} (0x{:02X})", self.name(), self.addr())
            }
        }
    };
}

reg_enum!(
    /// Status registers (see [`STATUS_TABLE`]).
    StatusReg, STATUS_TABLE, {
    /// 0 disable, 1 enable, 2 error (read-only state), 3 damping.
    TorqueEnable = 0x00,
    /// Homing complete flag.
    HomingComplete = 0x01,
    /// d-axis current goal, A.
    GoalId = 0x02,
    /// q-axis current goal, A.
    GoalIq = 0x03,
    /// Velocity goal, rad/s (rotor side).
    GoalVelocity = 0x04,
    /// Position goal, rad (rotor side).
    GoalPosition = 0x05,
    /// Measured d-axis current, A.
    PresentId = 0x06,
    /// Measured q-axis current, A.
    PresentIq = 0x07,
    /// Measured velocity, rad/s.
    PresentVelocity = 0x08,
    /// Measured position, rad.
    PresentPosition = 0x09,
    /// Bus voltage, V.
    InputVoltage = 0x0A,
    /// Winding temperature, deg C.
    WindingTemperature = 0x0B,
    /// Power-stage temperature, deg C.
    PowerstageTemperature = 0x0C,
    /// IC temperature, deg C.
    IcTemperature = 0x0D,
    /// Error status word (not implemented in firmware per SDK v1.2.1).
    ErrorStatus = 0x0E,
    /// Warning status word (same caveat).
    WarningStatus = 0x0F,
});

reg_enum!(
    /// Configuration registers (see [`CONFIG_TABLE`]).
    ConfigReg, CONFIG_TABLE, {
    /// Actuator ID.
    Id = 0x00,
    /// Operating mode (see [`Mode`]).
    Mode = 0x01,
    /// Baud rate (encoding UNCONFIRMED).
    Baudrate = 0x02,
    /// Homing offset, rad.
    HomingOffset = 0x03,
    /// d-axis current loop P gain.
    PGainId = 0x04,
    /// d-axis current loop I gain.
    IGainId = 0x05,
    /// d-axis current loop D gain.
    DGainId = 0x06,
    /// q-axis current loop P gain.
    PGainIq = 0x07,
    /// q-axis current loop I gain.
    IGainIq = 0x08,
    /// q-axis current loop D gain.
    DGainIq = 0x09,
    /// Velocity loop P gain.
    PGainVelocity = 0x0A,
    /// Velocity loop I gain.
    IGainVelocity = 0x0B,
    /// Velocity loop D gain.
    DGainVelocity = 0x0C,
    /// Position loop P gain.
    PGainPosition = 0x0D,
    /// Position loop I gain.
    IGainPosition = 0x0E,
    /// Position loop D gain.
    DGainPosition = 0x0F,
    /// Direct-force (mode 3) stiffness gain.
    PGainForce = 0x10,
    /// Direct-force I gain.
    IGainForce = 0x11,
    /// Direct-force (mode 3) damping gain.
    DGainForce = 0x12,
    /// Acceleration limit.
    LimitAccMax = 0x13,
    /// Current limit, A.
    LimitIMax = 0x14,
    /// Velocity limit, rad/s.
    LimitVelocityMax = 0x15,
    /// Lower position limit, rad.
    LimitPositionMin = 0x16,
    /// Upper position limit, rad.
    LimitPositionMax = 0x17,
    /// Minimum bus voltage, V.
    MinVoltage = 0x18,
    /// Maximum bus voltage, V.
    MaxVoltage = 0x19,
    /// Watchdog timeout (units UNCONFIRMED).
    WatchdogTimeout = 0x1A,
    /// Overheat-warning temperature, deg C.
    TempLimitLow = 0x1B,
    /// Shutdown temperature, deg C.
    TempLimitHigh = 0x1C,
    /// Undocumented.
    Reserved1D = 0x1D,
    /// Reply delay (experimental, UNCONFIRMED).
    ReturnTimeDelay = 0x1E,
});

/// Operating modes, config register 0x01 (docs/PROTOCOLS.md 1.8).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[repr(u32)]
pub enum Mode {
    /// Current (torque) mode: goal_iq.
    Torque = 0,
    /// Velocity mode: goal_velocity.
    Velocity = 1,
    /// Position mode: goal_position.
    Position = 2,
    /// Direct force (impedance): goal_position + goal_velocity + goal_iq with the force gains.
    DirectForce = 3,
}

impl Mode {
    /// Mode from its register value.
    pub fn from_u32(v: u32) -> Option<Mode> {
        match v {
            0 => Some(Mode::Torque),
            1 => Some(Mode::Velocity),
            2 => Some(Mode::Position),
            3 => Some(Mode::DirectForce),
            _ => None,
        }
    }
}

/// Values of the torque_enable status register.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[repr(u32)]
pub enum TorqueEnable {
    /// Output off.
    Disabled = 0,
    /// Closed-loop control active.
    Enabled = 1,
    /// Read-only: the actuator is in error.
    Error = 2,
    /// Heavily damped: the safe fallback state.
    Damping = 3,
}

impl TorqueEnable {
    /// State from its register value.
    pub fn from_u32(v: u32) -> Option<TorqueEnable> {
        match v {
            0 => Some(TorqueEnable::Disabled),
            1 => Some(TorqueEnable::Enabled),
            2 => Some(TorqueEnable::Error),
            3 => Some(TorqueEnable::Damping),
            _ => None,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn tables_are_indexed_by_address() {
        for (i, row) in STATUS_TABLE.iter().enumerate() {
            assert_eq!(row.addr as usize, i, "{}", row.name);
        }
        for (i, row) in CONFIG_TABLE.iter().enumerate() {
            assert_eq!(row.addr as usize, i, "{}", row.name);
        }
        assert_eq!(StatusReg::ALL.len(), STATUS_TABLE.len());
        assert_eq!(ConfigReg::ALL.len(), CONFIG_TABLE.len());
    }

    #[test]
    fn integer_registers_are_typed_u32() {
        assert_eq!(StatusReg::TorqueEnable.ty(), RegType::U32);
        assert_eq!(ConfigReg::Mode.ty(), RegType::U32);
        assert_eq!(ConfigReg::Id.ty(), RegType::U32);
        assert_eq!(StatusReg::PresentPosition.ty(), RegType::F32);
        // 3 as u32 is not 3.0 as f32: the table is what keeps them apart.
        let b = RegValue::U32(3).to_le_bytes();
        assert_eq!(b, [3, 0, 0, 0]);
        assert_eq!(RegValue::from_le_bytes(RegType::U32, b), RegValue::U32(3));
    }
}

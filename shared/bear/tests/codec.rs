//! Codec tests against the worked vectors of docs/PROTOCOLS.md §1.4/§1.6, plus property tests.

use bear::packet::{
    Instruction, Scan, decode_frame, decode_status, encode_ping, encode_read, encode_status,
    encode_write, scan,
};
use bear::{BulkCycle, ConfigReg, ErrorByte, RegType, RegValue, StatusReg};
use proptest::prelude::*;

fn enc(f: impl FnOnce(&mut [u8]) -> usize) -> Vec<u8> {
    let mut b = [0u8; 256];
    let n = f(&mut b);
    b[..n].to_vec()
}

#[test]
fn ping_vector() {
    assert_eq!(
        enc(|b| encode_ping(b, 1).unwrap()),
        [0xFF, 0xFF, 0x01, 0x02, 0x01, 0xFB]
    );
}

#[test]
fn write_goal_position_vector() {
    let v = enc(|b| {
        encode_write(
            b,
            2,
            Instruction::WriteStat,
            &[(StatusReg::GoalPosition.addr(), RegValue::F32(11.0))],
        )
        .unwrap()
    });
    assert_eq!(
        v,
        [
            0xFF, 0xFF, 0x02, 0x07, 0x03, 0x05, 0x00, 0x00, 0x30, 0x41, 0x7D
        ]
    );
}

#[test]
fn read_write_vectors() {
    let v = enc(|b| {
        encode_read(
            b,
            1,
            Instruction::ReadStat,
            &[StatusReg::PresentPosition.addr()],
        )
        .unwrap()
    });
    assert_eq!(v, [0xFF, 0xFF, 0x01, 0x03, 0x02, 0x09, 0xF0]);
    let v = enc(|b| {
        encode_write(
            b,
            1,
            Instruction::WriteCfg,
            &[(ConfigReg::Mode.addr(), RegValue::U32(3))],
        )
        .unwrap()
    });
    assert_eq!(
        v,
        [
            0xFF, 0xFF, 0x01, 0x07, 0x05, 0x01, 0x03, 0x00, 0x00, 0x00, 0xEE
        ]
    );
    let v = enc(|b| {
        encode_write(
            b,
            1,
            Instruction::WriteStat,
            &[(StatusReg::TorqueEnable.addr(), RegValue::U32(1))],
        )
        .unwrap()
    });
    assert_eq!(
        v,
        [
            0xFF, 0xFF, 0x01, 0x07, 0x03, 0x00, 0x01, 0x00, 0x00, 0x00, 0xF3
        ]
    );
}

#[test]
fn status_reply_vector() {
    let wire = [
        0xFF, 0xFF, 0x01, 0x0E, 0x80, 0x00, 0x00, 0x80, 0x3F, 0x00, 0x00, 0x00, 0x40, 0x00, 0x00,
        0x80, 0x3E, 0xB3,
    ];
    let v = enc(|b| {
        encode_status(
            b,
            1,
            ErrorByte::OK,
            &[RegValue::F32(1.0), RegValue::F32(2.0), RegValue::F32(0.25)],
        )
        .unwrap()
    });
    assert_eq!(v, wire);
    let (p, n) = decode_status(&wire).unwrap();
    assert_eq!(n, wire.len());
    assert_eq!(p.id, 1);
    assert!(p.error.is_ok());
    assert_eq!(p.value(0, RegType::F32), Some(RegValue::F32(1.0)));
    assert_eq!(p.value(1, RegType::F32), Some(RegValue::F32(2.0)));
    assert_eq!(p.value(2, RegType::F32), Some(RegValue::F32(0.25)));
    assert_eq!(p.value(3, RegType::F32), None);
    // One flipped bit anywhere after the header breaks the checksum (or the length).
    for i in 2..wire.len() {
        let mut w = wire;
        w[i] ^= 0x10;
        assert!(decode_status(&w).is_err(), "flip at {i} accepted");
    }
}

#[test]
fn bulk_vectors() {
    let c = BulkCycle::new(
        &[1, 2],
        &[StatusReg::PresentPosition, StatusReg::PresentVelocity],
        &[],
    )
    .unwrap();
    let v = enc(|b| c.encode(b).unwrap());
    assert_eq!(
        v,
        [
            0xFF, 0xFF, 0xFE, 0x08, 0x12, 0x02, 0x20, 0x09, 0x08, 0x01, 0x02, 0xB1
        ]
    );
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
    c.set_write_f32(0, &[0.5]);
    c.set_write_f32(1, &[-0.5]);
    let v = enc(|b| c.encode(b).unwrap());
    assert_eq!(
        v,
        [
            0xFF, 0xFF, 0xFE, 0x12, 0x12, 0x02, 0x31, 0x09, 0x08, 0x07, 0x03, 0x01, 0x00, 0x00,
            0x00, 0x3F, 0x02, 0x00, 0x00, 0x00, 0xBF, 0x8E
        ]
    );
}

#[test]
fn invalid_error_byte_is_refused() {
    let v = enc(|b| {
        bear::packet::FrameBuilder::new(b, 3, 0x00)
            .unwrap()
            .finish()
            .unwrap()
    });
    assert!(matches!(
        decode_status(&v),
        Err(bear::packet::DecodeError::InvalidErrorByte { id: 3, byte: 0 })
    ));
}

fn any_value() -> impl Strategy<Value = RegValue> {
    prop_oneof![
        any::<u32>().prop_map(RegValue::U32),
        any::<f32>()
            .prop_filter("not NaN", |f| !f.is_nan())
            .prop_map(RegValue::F32)
    ]
}

proptest! {
    #[test]
    fn status_round_trip(id in 0u8..=0xFD, err in 0x80u8..=0xFF, vals in proptest::collection::vec(any_value(), 0..20)) {
        let mut b = [0u8; 256];
        let n = encode_status(&mut b, id, ErrorByte(err), &vals).unwrap();
        let (p, m) = decode_status(&b[..n]).unwrap();
        prop_assert_eq!(m, n);
        prop_assert_eq!(p.id, id);
        prop_assert_eq!(p.error, ErrorByte(err));
        for (i, v) in vals.iter().enumerate() {
            prop_assert_eq!(p.value(i, v.reg_type()), Some(*v));
        }
    }

    #[test]
    fn write_round_trip(id in 0u8..=0xFD, pairs in proptest::collection::vec((0u8..16, any_value()), 1..30)) {
        let mut b = [0u8; 256];
        let n = encode_write(&mut b, id, Instruction::WriteStat, &pairs).unwrap();
        let (f, m) = decode_frame(&b[..n]).unwrap();
        prop_assert_eq!(m, n);
        prop_assert_eq!(f.code, Instruction::WriteStat as u8);
        prop_assert_eq!(f.params.len(), pairs.len() * 5);
        for (i, (a, v)) in pairs.iter().enumerate() {
            prop_assert_eq!(f.params[5 * i], *a);
            prop_assert_eq!(&f.params[5 * i + 1..5 * i + 5], &v.to_le_bytes()[..]);
        }
    }

    #[test]
    fn bulk_round_trip(n in 1usize..=12, seed in any::<u32>()) {
        let ids: Vec<u8> = (0..n as u8).map(|i| i * 3 + 1).collect();
        let mut c = BulkCycle::new(
            &ids,
            &[StatusReg::PresentPosition, StatusReg::PresentVelocity, StatusReg::PresentIq],
            &[StatusReg::GoalPosition, StatusReg::GoalVelocity, StatusReg::GoalIq],
        ).unwrap();
        for d in 0..n {
            c.set_write_f32(d, &[seed as f32 * 1e-6, d as f32, -(d as f32)]);
        }
        let mut b = [0u8; 256];
        let len = c.encode(&mut b).unwrap();
        prop_assert_eq!(len, c.request_len());
        let (f, _) = decode_frame(&b[..len]).unwrap();
        prop_assert_eq!(f.id, 0xFE);
        prop_assert_eq!(f.params[0] as usize, n);
        prop_assert_eq!(f.params[1], 0x33);
        let per = 1 + 12;
        for (d, &id) in ids.iter().enumerate() {
            let o = 2 + 3 + 3 + d * per;
            prop_assert_eq!(f.params[o], id);
            prop_assert_eq!(&f.params[o + 5..o + 9], &(d as f32).to_le_bytes()[..]);
        }
    }

    #[test]
    fn random_bytes_never_panic(bytes in proptest::collection::vec(any::<u8>(), 0..600)) {
        let _ = decode_status(&bytes);
        let _ = decode_frame(&bytes);
        // Walk the whole buffer like the driver does.
        let mut at = 0;
        let mut guard = 0;
        while at < bytes.len() && guard < 10_000 {
            guard += 1;
            match scan(&bytes[at..]) {
                Scan::Frame { start, len } => {
                    let _ = decode_status(&bytes[at + start..at + start + len]);
                    at += start + len;
                }
                Scan::Partial { start } => { at += start + 1; }
                Scan::Nothing { .. } => break,
            }
        }
        prop_assert!(guard < 10_000);
    }

    #[test]
    fn frames_survive_surrounding_garbage(pre in proptest::collection::vec(0u8..0xFF, 0..40), id in 0u8..=0xFD, v in any::<u32>()) {
        let mut b = [0u8; 64];
        let n = encode_status(&mut b, id, ErrorByte::OK, &[RegValue::U32(v)]).unwrap();
        let mut s = pre.clone();
        s.extend_from_slice(&b[..n]);
        s.extend_from_slice(&[0x00, 0xFF]);
        // Garbage without FF FF pairs cannot hide the frame.
        match scan(&s) {
            Scan::Frame { start, len } => {
                let (p, _) = decode_status(&s[start..start + len]).unwrap();
                prop_assert_eq!(p.value(0, RegType::U32), Some(RegValue::U32(v)));
            }
            other => prop_assert!(false, "{:?}", other),
        }
    }
}

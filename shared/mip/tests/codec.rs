//! MIP codec tests against docs/PROTOCOLS.md §2.3/§2.6/§2.9 vectors, plus property tests.

use mip::commands::{self, AckCode, DeviceInfo, base, decimation, filter, find_ack, set, three_dm};
use mip::packet::{PacketBuilder, be, decode_packet};
use mip::{FilterSample, StreamParser};
use proptest::prelude::*;

fn cmd(set: u8, desc: u8, payload: &[u8]) -> Vec<u8> {
    let mut b = [0u8; 261];
    let n = commands::command(&mut b, set, desc, payload).unwrap();
    b[..n].to_vec()
}

fn hex(s: &str) -> Vec<u8> {
    s.split_whitespace()
        .flat_map(|w| {
            (0..w.len())
                .step_by(2)
                .map(move |i| u8::from_str_radix(&w[i..i + 2], 16).unwrap())
        })
        .collect()
}

#[test]
fn base_command_vectors() {
    assert_eq!(
        cmd(set::BASE, base::PING, &[]),
        hex("75 65 01 02 02 01 E0 C6")
    );
    assert_eq!(
        cmd(set::BASE, base::SET_IDLE, &[]),
        hex("75 65 01 02 02 02 E1 C7")
    );
    assert_eq!(
        cmd(set::BASE, base::RESUME, &[]),
        hex("75 65 01 02 02 06 E5 CB")
    );
    assert_eq!(
        cmd(set::BASE, base::GET_DEVICE_INFO, &[]),
        hex("75 65 01 02 02 03 E2 C8")
    );
}

#[test]
fn message_format_vectors() {
    let mut p = [0u8; 253];
    let n = commands::message_format_payload(
        &mut p,
        set::FILTER,
        &[
            (filter::ATTITUDE_QUATERNION, 1),
            (filter::COMP_ANGULAR_RATE, 1),
            (filter::COMP_ACCEL, 1),
        ],
    )
    .unwrap();
    assert_eq!(
        cmd(set::THREE_DM, three_dm::MESSAGE_FORMAT, &p[..n]),
        hex("75 65 0C 0E 0E 0F 01 82 03 03 00 01 0E 00 01 1C 00 01 C7 97")
    );
    let n = commands::message_format_payload(&mut p, set::SENSOR, &[(0x04, 1), (0x05, 1)]).unwrap();
    assert_eq!(
        cmd(set::THREE_DM, three_dm::MESSAGE_FORMAT, &p[..n]),
        hex("75 65 0C 0B 0B 0F 01 80 02 04 00 01 05 00 01 99 D3")
    );
    assert_eq!(
        cmd(set::THREE_DM, three_dm::GET_BASE_RATE, &[0x82]),
        hex("75 65 0C 03 03 0E 82 7C 80")
    );
    assert_eq!(
        cmd(set::THREE_DM, three_dm::DATASTREAM_CONTROL, &[1, 0x82, 1]),
        hex("75 65 0C 05 05 11 01 82 01 85 1C")
    );
}

#[test]
fn ack_nack_vectors() {
    let ack_ping = hex("75 65 01 04 04 F1 01 00 D5 6A");
    let (p, _) = decode_packet(&ack_ping).unwrap();
    assert_eq!(find_ack(&p, base::PING).map(|a| a.0), Some(AckCode::Ok));
    let ack = hex("75 65 0C 04 04 F1 0F 00 EE C8");
    let (p, _) = decode_packet(&ack).unwrap();
    assert_eq!(find_ack(&p, 0x0F).map(|a| a.0), Some(AckCode::Ok));
    assert_eq!(find_ack(&p, 0x0E), None);
    let nack = hex("75 65 0C 04 04 F1 0F 03 F1 CB");
    let (p, _) = decode_packet(&nack).unwrap();
    assert_eq!(
        find_ack(&p, 0x0F).map(|a| a.0),
        Some(AckCode::InvalidParameter)
    );
    let mut bad = nack.clone();
    bad[7] = 0x04;
    assert!(decode_packet(&bad).is_err());
}

#[test]
fn sensor_data_vector() {
    let v =
        hex("75 65 80 1C 0E 04 00000000 00000000 BF800000 0E 05 3DCCCCCD 00000000 00000000 7C BB");
    let (p, n) = decode_packet(&v).unwrap();
    assert_eq!(n, 34);
    let f: Vec<_> = p.fields().map(|f| f.unwrap()).collect();
    assert_eq!(f.len(), 2);
    assert_eq!(f[0].desc, 0x04);
    assert_eq!(be::f32(f[0].payload, 8), Some(-1.0));
    assert_eq!(be::f32(f[1].payload, 0), Some(0.1));
}

#[test]
fn response_field_follows_ack() {
    let mut b = [0u8; 261];
    let mut pb = PacketBuilder::new(&mut b, set::THREE_DM);
    pb.field(0xF1, &[three_dm::GET_BASE_RATE, 0])
        .field(three_dm::REPLY_BASE_RATE, &[0x82, 0x03, 0xE8]);
    let n = pb.finish().unwrap();
    let (p, _) = decode_packet(&b[..n]).unwrap();
    let (code, resp) = find_ack(&p, three_dm::GET_BASE_RATE).unwrap();
    assert_eq!(code, AckCode::Ok);
    assert_eq!(be::u16(resp.unwrap().payload, 1), Some(1000));
}

#[test]
fn decimation_from_base_rate() {
    assert_eq!(decimation(1000, 500), Some((2, 500.0)));
    assert_eq!(decimation(500, 500), Some((1, 500.0)));
    let (d, r) = decimation(1000, 300).unwrap();
    assert_eq!(d, 3);
    assert!((r - 333.333).abs() < 0.01);
    assert_eq!(decimation(100, 500), None);
    assert_eq!(decimation(0, 500), None);
}

#[test]
fn device_info_round_trip() {
    let d = DeviceInfo {
        firmware_version: 1234,
        model_name: DeviceInfo::pad("3DM-CV7-AHRS"),
        serial_number: DeviceInfo::pad("6251.00001"),
        ..Default::default()
    };
    let back = DeviceInfo::decode(&d.encode()).unwrap();
    assert_eq!(back, d);
    assert_eq!(back.model(), "3DM-CV7-AHRS");
    assert_eq!(back.firmware(), "1.2.34");
}

fn sample(q: [f32; 4], w: [f32; 3], a: [f32; 3], t: u64) -> FilterSample {
    FilterSample {
        quaternion_wxyz: q,
        quaternion_valid: true,
        angular_rate: w,
        angular_rate_valid: true,
        acceleration: a,
        acceleration_valid: true,
        reference_time_ns: Some(t),
    }
}

const FIELDS: [u8; 4] = [0x03, 0x0E, 0x1C, 0xD5];

proptest! {
    #[test]
    fn filter_sample_round_trip(q in prop::array::uniform4(-1.0f32..1.0), w in prop::array::uniform3(-10.0f32..10.0),
                                a in prop::array::uniform3(-50.0f32..50.0), t in any::<u64>()) {
        let s = sample(q, w, a, t);
        let mut b = [0u8; 261];
        let n = s.encode(&mut b, &FIELDS).unwrap();
        let (p, m) = decode_packet(&b[..n]).unwrap();
        prop_assert_eq!(m, n);
        prop_assert_eq!(FilterSample::decode(&p).unwrap(), s);
    }

    #[test]
    fn packet_round_trip(set_ in 1u8..=0xEF, fields in prop::collection::vec((1u8..=0xFF, prop::collection::vec(any::<u8>(), 0..20)), 0..8)) {
        let mut b = [0u8; 261];
        let mut pb = PacketBuilder::new(&mut b, set_);
        for (d, p) in &fields { pb.field(*d, p); }
        let n = pb.finish().unwrap();
        let (p, _) = decode_packet(&b[..n]).unwrap();
        prop_assert_eq!(p.desc_set, set_);
        let got: Vec<_> = p.fields().map(|f| f.unwrap()).map(|f| (f.desc, f.payload.to_vec())).collect();
        prop_assert_eq!(got, fields);
    }

    #[test]
    fn random_bytes_never_panic(bytes in prop::collection::vec(any::<u8>(), 0..2000)) {
        let _ = decode_packet(&bytes);
        let mut parser = StreamParser::new();
        parser.feed(&bytes, |p| { let _ = FilterSample::decode(&p); for f in p.fields() { let _ = f; } });
    }

    #[test]
    fn parser_resyncs_through_garbage(chunks in prop::collection::vec(prop::collection::vec(any::<u8>(), 0..50), 1..6),
                                      split in 1usize..40) {
        // Packets separated by garbage, fed in arbitrary chunk sizes: every packet whose
        // bytes are intact is recovered, in order.
        let mut stream = Vec::new();
        let mut sent = 0u64;
        for (i, g) in chunks.iter().enumerate() {
            stream.extend_from_slice(g);
            let s = sample([1.0, 0.0, 0.0, 0.0], [0.0; 3], [0.0, 0.0, -9.8], i as u64);
            let mut b = [0u8; 261];
            let n = s.encode(&mut b, &FIELDS).unwrap();
            stream.extend_from_slice(&b[..n]);
            sent += 1;
        }
        // A false sync in the garbage holds the packets after it until its claimed length (up
        // to 261 bytes) has arrived and failed its checksum; on a live stream the next packets
        // bring those bytes. The filler stands for them (zeros hold no sync).
        stream.extend_from_slice(&[0u8; 261]);
        let mut parser = StreamParser::new();
        let mut got = Vec::new();
        for c in stream.chunks(split) {
            parser.feed(c, |p| if let Ok(s) = FilterSample::decode(&p) { got.push(s.reference_time_ns.unwrap()) });
        }
        // Garbage could, rarely, contain a valid packet by chance; ours must all be there in order.
        let ours: Vec<u64> = got.iter().copied().filter(|t| *t < sent).collect();
        prop_assert_eq!(ours, (0..sent).collect::<Vec<_>>());
    }
}

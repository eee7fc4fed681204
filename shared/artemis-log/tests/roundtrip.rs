//! Writer → file → reader, for clean and truncated files.

use artemis_log::read::{read_file, read_log};
use artemis_log::{LogWriter, TF_TOPIC, TfTree, WriterOptions, recover};
use artemis_msgs::{ImuSample, JointState, SimGroundTruth};
use std::collections::BTreeMap;
use std::path::Path;

/// A scratch file named after `name`, removed when the test ends.
fn tmp(name: &str) -> tempfile::TempPath {
    tempfile::Builder::new()
        .prefix("artemis-log-test-")
        .suffix(&format!("-{name}"))
        .tempfile()
        .unwrap()
        .into_temp_path()
}

fn tree() -> TfTree {
    let dir = artemis_model::default_models_dir();
    let text = std::fs::read_to_string(dir.join("artemis.urdf")).unwrap();
    TfTree::new(artemis_model::load_default().unwrap(), &text).unwrap()
}

/// Writes `n` ticks (JointState + SimGroundTruth every tick, IMU every 2nd).
fn write_log(path: &Path, n: u64, chunk_size: u64, finish: bool) {
    let opts = WriterOptions {
        chunk_size,
        ..WriterOptions::default()
    };
    let mut w = LogWriter::create(path, &opts, Some(tree()), 10_000_000, BTreeMap::new()).unwrap();
    for k in 1..=n {
        let t = 1_000_000_000 + k * 1_000_000;
        let mut gt = SimGroundTruth::default();
        gt.header.seq = k;
        gt.header.stamp_ns = t;
        gt.base_position = [0.001 * k as f64, 0.0, 1.0];
        gt.base_quat = [0.0, 0.0, 0.0, 1.0];
        w.sim_ground_truth(&gt).unwrap();
        let mut js = JointState::default();
        js.header.seq = k;
        js.header.stamp_ns = t;
        js.q[3] = (k as f64 * 0.01).sin();
        w.joint_state(&js).unwrap();
        if k % 2 == 0 {
            let mut imu = ImuSample::default();
            imu.header.seq = k / 2;
            imu.header.stamp_ns = t;
            w.imu(&imu).unwrap();
        }
    }
    if finish {
        let s = w.summary();
        w.finish(&s).unwrap();
    } else {
        // Like a SIGKILL: no finish. Flush what the writer closed, then leak the writer so
        // Drop does not write a summary.
        std::mem::forget(w);
    }
}

#[test]
fn clean_file_reads_back_with_schemas_counts_and_summary() {
    let p = tmp("clean.mcap");
    write_log(&p, 1000, 1 << 20, true);
    let log = read_file(&p).unwrap();
    assert!(log.complete, "{:?}", log.truncated);
    assert!(log.truncated.is_none());
    assert_eq!(log.channels.len(), artemis_log::encode::N_TOPICS + 1);
    for c in log.channels.values() {
        assert_eq!(c.message_encoding, "json");
        assert_eq!(c.schema_encoding, "jsonschema", "{}", c.topic);
        let s: serde_json::Value = serde_json::from_slice(&c.schema).unwrap();
        assert_eq!(s["type"], "object");
        assert_eq!(s["title"], c.schema_name.as_str());
    }
    let js = log.json(artemis_log::encode::topic::<JointState>());
    assert_eq!(js.len(), 1000);
    for (i, (t, v)) in js.iter().enumerate() {
        assert_eq!(v["seq"], i as u64 + 1);
        assert_eq!(*t, v["stamp_ns"].as_u64().unwrap(), "log time is the stamp");
    }
    assert_eq!(
        log.json(artemis_log::encode::topic::<ImuSample>()).len(),
        500
    );
    // 10 ms transform period over 1 s of stamps.
    let tf = log.json(TF_TOPIC);
    assert!((99..=101).contains(&tf.len()), "{}", tf.len());
    let sum = log.metadata(artemis_log::SUMMARY_METADATA).unwrap();
    assert_eq!(sum["/artemis/joint_state.count"], "1000");
    assert_eq!(sum["/artemis/joint_state.gaps"], "0");
    assert_eq!(sum["/artemis/imu.last_seq"], "500");
    // The mcap crate's own indexed reader agrees.
    let bytes = std::fs::read(&p).unwrap();
    let summary = mcap::Summary::read(&bytes).unwrap().unwrap();
    let stats = summary.stats.unwrap();
    assert_eq!(
        stats.channel_count as usize,
        artemis_log::encode::N_TOPICS + 1
    );
    assert_eq!(stats.message_count as usize, log.messages.len());
    assert!(
        summary
            .chunk_indexes
            .iter()
            .all(|c| c.compression == "zstd")
    );
}

#[test]
fn truncated_file_keeps_every_complete_chunk() {
    let p = tmp("killed.mcap");
    // Small chunks: many of them in 3 s of data.
    write_log(&p, 3000, 64 * 1024, false);
    let bytes = std::fs::read(&p).unwrap();
    let log = read_log(&bytes);
    assert!(!log.complete);
    assert!(log.chunks >= 5, "{} chunks", log.chunks);
    let n_full = log.messages.len();
    // Cut at many points: the messages read are always a prefix of the full sequence, and
    // a cut inside chunk k yields exactly the first k − 1 chunks.
    let full = read_log(&bytes);
    let mut last = 0;
    for cut in (bytes.len() / 10..bytes.len()).step_by(bytes.len() / 37) {
        let part = read_log(&bytes[..cut]);
        // A cut is never a complete file; it reads as truncated unless it falls exactly
        // between two records.
        assert!(!part.complete, "cut at {cut} of {}", bytes.len());
        assert!(part.messages.len() <= n_full);
        assert_eq!(part.messages[..], full.messages[..part.messages.len()]);
        assert!(part.messages.len() >= last);
        last = part.messages.len();
        let js = part.json(artemis_log::encode::topic::<JointState>());
        for (i, (_, v)) in js.iter().enumerate() {
            assert_eq!(v["seq"], i as u64 + 1, "consecutive up to the cut");
        }
        assert_eq!(
            part.channels.len(),
            artemis_log::encode::N_TOPICS + 1,
            "schemas and channels precede the chunks"
        );
    }
    // Recovery writes a complete file with the same messages.
    let out = tmp("recovered.mcap");
    let cut = bytes.len() * 2 / 3;
    let cut_path = tmp("cut.mcap");
    std::fs::write(&cut_path, &bytes[..cut]).unwrap();
    let got = recover(&cut_path, &out).unwrap();
    let again = read_file(&out).unwrap();
    assert!(again.complete);
    assert_eq!(again.messages.len(), got.messages.len());
    assert!(!got.messages.is_empty());
}

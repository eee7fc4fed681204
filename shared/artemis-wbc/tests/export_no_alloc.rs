//! The QP export's planner half does not allocate (DEVELOPERS.md: hot loops do not allocate):
//! `QpExport::record` only copies values into a preallocated slot and hands it to the writer
//! thread. In the real-time (dropping) mode it never allocates. In the lockstep (blocking) mode
//! the first time the planner thread has to wait for a free slot, std's channel registers it
//! as a waiter, which allocates twice (its thread context and the waiter list), once per
//! thread; nothing after. The writer thread's own allocations (serialisation) are on another
//! thread and not counted. One test per binary, so the counting allocator sees only this work.

use artemis_model::spatial::Vec3;
use artemis_wbc::export::{ExportOptions, QpExport};
use artemis_wbc::{BLOCKS, Ref3, SolverSettings, Wbc, WbcInput, WbcParams};

#[global_allocator]
static GLOBAL: artemis_alloc_count::Counting = artemis_alloc_count::Counting;

#[test]
fn recording_a_qp_does_not_allocate() {
    let model = artemis_model::load_default().unwrap();
    let mut q = model.neutral();
    q[2] = 0.88;
    let v = vec![0.0; model.nv];
    let mut wbc = Wbc::new(&model, WbcParams::balancing(), SolverSettings::default()).unwrap();
    wbc.update_model(&model, &q, &v);
    let st = *wbc.state();
    let inp = WbcInput {
        q: &q,
        v: &v,
        contact: [true; 4],
        com: Ref3 {
            pos: st.com + Vec3::new(0.01, 0.0, 0.0),
            ..Default::default()
        },
        body_rotation: artemis_model::base_placement(&q).r,
        body_angular: (Vec3::zeros(), Vec3::zeros()),
        stance_points: st.points,
        swing: [None, None],
        arm_posture: [0.0; 8],
        head_posture: [0.0; 2],
    };
    let _ = wbc.solve(&model, &inp);
    let (info, ok) = wbc.take_last_solve().expect("a solve ran");
    for blocking in [true, false] {
        let options = ExportOptions {
            blocking,
            capacity: 4,
            ..ExportOptions::default()
        };
        let (mut export, writer) =
            QpExport::start_with(Box::new(std::io::sink()), wbc.qp(), &BLOCKS, options).unwrap();
        let (queued, n) = artemis_alloc_count::count(|| {
            (0..50)
                .filter(|k| export.record(wbc.qp(), *k as f64 * 0.002, &info, ok))
                .count()
        });
        let limit = if blocking { 2 } else { 0 };
        assert!(
            n <= limit,
            "{n} allocations while recording (blocking {blocking})"
        );
        drop(export);
        let s = writer.finish().unwrap();
        assert_eq!(s.written, queued as u64);
        assert_eq!(s.written + s.dropped, 50);
        if blocking {
            assert_eq!(s.dropped, 0);
        }
    }
}

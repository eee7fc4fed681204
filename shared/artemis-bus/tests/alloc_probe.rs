//! What allocates on the hot path. Our wrappers add nothing; iceoryx2 0.10 itself allocates one
//! small `Arc` per loaned sample (`ChunkMutSharedState::new`), i.e. one per publish.

use std::time::Duration;

use artemis_bus::{Bus, BusConfig};
use artemis_msgs::JointState;

#[global_allocator]
static GLOBAL: artemis_alloc_count::Counting = artemis_alloc_count::Counting;

fn count(f: impl FnOnce()) -> u64 {
    artemis_alloc_count::count(f).1
}

#[test]
fn hot_path_allocations() {
    let cfg = BusConfig::unique_for_test("alloc");
    let bus = Bus::open("alloc", &cfg).unwrap();
    let mut p = bus.publisher::<JointState>().unwrap();
    let mut s = bus.subscriber::<JointState>().unwrap();
    let w = bus.wakeup::<JointState>().unwrap();
    let m = JointState::default();
    for _ in 0..10 {
        p.publish(&m).unwrap();
        s.receive().unwrap();
        w.drain().unwrap();
    }
    assert_eq!(
        count(|| s.receive().map(|_| ()).unwrap()),
        0,
        "receive (empty)"
    );
    p.publish(&m).unwrap();
    assert_eq!(
        count(|| assert!(s.receive().unwrap().is_some())),
        0,
        "receive"
    );
    assert_eq!(count(|| w.drain().map(|_| ()).unwrap()), 0, "drain");
    assert_eq!(
        count(|| w
            .wait_timeout(Duration::from_millis(1))
            .map(|_| ())
            .unwrap()),
        0,
        "timed wait"
    );
    assert_eq!(
        count(|| assert!(!bus.termination_requested())),
        0,
        "termination poll"
    );
    assert_eq!(count(|| p.refresh()), 0, "refresh");
    // Upstream: one allocation per send, from iceoryx2's sample bookkeeping.
    assert_eq!(
        count(|| for _ in 0..100 {
            p.publish(&m).unwrap();
        }),
        100,
        "publish"
    );
}

use std::time::{Duration, Instant};

use artemis_msgs::{CommandMode, JointCommand, JointState, LayoutTag, Message, N_JOINTS};

use super::*;

#[test]
fn pub_sub_round_trip_stamps_header_and_wakes_listener() {
    let cfg = BusConfig::unique_for_test("rt");
    let bus = Bus::open("rt_node", &cfg).unwrap();
    let mut publisher = bus.publisher::<JointCommand>().unwrap();
    let mut subscriber = bus.subscriber::<JointCommand>().unwrap();
    let wakeup = bus.wakeup::<JointCommand>().unwrap();
    wakeup.drain().unwrap();

    let mut cmd = JointCommand {
        source_seq: 41,
        ..Default::default()
    };
    cmd.set_mode(CommandMode::Command);
    cmd.kp = [100.0; N_JOINTS];
    cmd.q_des[3] = 0.8;
    let before = monotonic_ns();
    assert_eq!(publisher.publish(&cmd).unwrap(), 1);
    assert_eq!(publisher.publish(&cmd).unwrap(), 2);

    // The wake-up arrives without polling.
    assert!(wakeup.wait_timeout(Duration::from_secs(1)).unwrap() >= 1);
    let got = subscriber.receive().unwrap().expect("first sample");
    assert_eq!(got.header.seq, 1);
    assert!(got.header.stamp_ns >= before);
    assert_eq!(got.header.layout, JointCommand::LAYOUT.raw());
    assert_eq!(got.source_seq, 41);
    assert_eq!(got.q_des[3], 0.8);
    assert_eq!(got.mode(), Ok(CommandMode::Command));
    assert_eq!(subscriber.latest().unwrap().unwrap().header.seq, 2);
    assert_eq!(subscriber.receive().unwrap(), None);
    assert_eq!(subscriber.rejected(), 0);
}

#[test]
fn late_subscriber_gets_latest_from_history() {
    let cfg = BusConfig::unique_for_test("hist");
    let bus = Bus::open("hist_node", &cfg).unwrap();
    let mut publisher = bus.publisher::<JointState>().unwrap();
    let mut js = JointState::default();
    for k in 1..=5 {
        js.q[0] = k as f64;
        publisher.publish_with_seq(&js, 100 + k).unwrap();
    }
    let mut late = bus.subscriber::<JointState>().unwrap();
    // History is delivered when the publisher next updates its connections (on send).
    js.q[0] = 6.0;
    publisher.publish_with_seq(&js, 106).unwrap();
    let got = late.latest().unwrap().expect("history + new sample");
    assert_eq!(got.header.seq, 106);
    assert_eq!(got.q[0], 6.0);
}

#[test]
fn subscriber_buffer_holds_sixteen_samples() {
    let cfg = BusConfig::unique_for_test("buf");
    let bus = Bus::open("buf_node", &cfg).unwrap();
    let mut publisher = bus.publisher::<JointState>().unwrap();
    let mut sub = bus.subscriber::<JointState>().unwrap();
    let js = JointState::default();
    for _ in 0..16 {
        publisher.publish(&js).unwrap();
    }
    let mut n = 0;
    while sub.receive().unwrap().is_some() {
        n += 1;
    }
    assert_eq!(n, 16);
}

#[test]
fn peer_with_other_layout_hash_is_refused_with_clear_error() {
    let cfg = BusConfig::unique_for_test("lay");
    let ours = Bus::open("ours", &cfg).unwrap();
    let theirs = Bus::open("theirs", &cfg).unwrap();
    let skewed = JointState::LAYOUT.with_hash(JointState::LAYOUT.hash() ^ 0x5a5a);
    // The skewed peer creates the service first.
    let _peer = theirs.publisher_with_layout::<JointState>(skewed).unwrap();

    let err = match ours.subscriber::<JointState>() {
        Err(e) => e,
        Ok(_) => panic!("a peer with another layout must be refused"),
    };
    match &err {
        PortOpenError::LayoutMismatch {
            service,
            ours: o,
            theirs: t,
            ..
        } => {
            assert_eq!(service, "artemis/joint_state");
            assert_eq!(*o, JointState::LAYOUT);
            assert_eq!(LayoutTag::parse(t), Some(skewed));
        }
        other => panic!("wrong error: {other}"),
    }
    let text = err.to_string();
    assert!(text.contains("artemis/joint_state"), "{text}");
    assert!(text.contains(&JointState::LAYOUT.to_string()), "{text}");
    assert!(text.contains(&skewed.to_string()), "{text}");
    // Publishers are refused the same way.
    assert!(matches!(
        ours.publisher::<JointState>(),
        Err(PortOpenError::LayoutMismatch { .. })
    ));
}

#[test]
fn samples_with_foreign_header_tag_are_dropped_and_counted() {
    // A peer that bypasses the attribute check (e.g. an older build that created the service
    // with our tag but writes another one) still cannot inject samples.
    let cfg = BusConfig::unique_for_test("hdr");
    let bus = Bus::open("hdr_node", &cfg).unwrap();
    let mut sub = bus.subscriber::<JointCommand>().unwrap();
    let svc = bus
        .node()
        .service_builder(&"artemis/joint_command".try_into().unwrap())
        .publish_subscribe::<JointCommand>()
        .max_publishers(SERVICE_SETTINGS.max_publishers)
        .max_subscribers(SERVICE_SETTINGS.max_subscribers)
        .max_nodes(SERVICE_SETTINGS.max_nodes)
        .history_size(SERVICE_SETTINGS.history_size)
        .subscriber_max_buffer_size(SERVICE_SETTINGS.subscriber_buffer)
        .open()
        .unwrap();
    let raw = svc.publisher_builder().create().unwrap();
    let mut bad = JointCommand::default();
    bad.header.layout = 0xdead;
    raw.send_copy(bad).unwrap();
    let good = JointCommand::default();
    raw.send_copy(good).unwrap();
    let got = sub.latest().unwrap().expect("the valid sample");
    assert_eq!(got.header.layout, JointCommand::LAYOUT.raw());
    assert_eq!(sub.rejected(), 1);
    assert_eq!(
        sub.last_rejected_layout(),
        Some(LayoutTag::from_raw(0xdead))
    );
}

/// CPU time used by the calling thread so far.
fn thread_cpu_time() -> Duration {
    use nix::sys::resource::{UsageWho, getrusage};
    let u = getrusage(UsageWho::RUSAGE_THREAD).unwrap();
    let us = |t: nix::sys::time::TimeVal| t.tv_sec() as u64 * 1_000_000 + t.tv_usec() as u64;
    Duration::from_micros(us(u.user_time()) + us(u.system_time()))
}

#[test]
fn wakeup_times_out_without_busy_waiting() {
    let cfg = BusConfig::unique_for_test("to");
    let bus = Bus::open("to_node", &cfg).unwrap();
    let w = bus.wakeup::<JointState>().unwrap();
    let cpu0 = thread_cpu_time();
    let t0 = Instant::now();
    assert_eq!(w.wait_timeout(Duration::from_millis(100)).unwrap(), 0);
    let dt = t0.elapsed();
    let cpu = thread_cpu_time() - cpu0;
    assert!(dt >= Duration::from_millis(95), "{dt:?}");
    // A busy wait burns CPU for the whole wait; a blocking one only at its ends. Load on the
    // machine lengthens the wall time, never this thread's CPU time.
    eprintln!("waited {dt:?} using {cpu:?} of CPU");
    assert!(
        cpu.as_secs_f64() < 0.2 * dt.as_secs_f64(),
        "busy wait: {cpu:?} of CPU in {dt:?}"
    );
    // Deadline in the past: returns at once.
    assert_eq!(w.wait_until(Instant::now()).unwrap(), 0);
}

#[test]
fn generic_events_carry_ids() {
    let cfg = BusConfig::unique_for_test("ev");
    let bus = Bus::open("ev_node", &cfg).unwrap();
    let opts = EventOptions {
        deadline: Some(Duration::from_millis(100)),
        notifier_dead_event: Some(7),
    };
    let l = bus.listener("artemis/test_heartbeat", &opts).unwrap();
    let n = bus.notifier("artemis/test_heartbeat", &opts).unwrap();
    assert_eq!(n.notify_id(3).unwrap(), 1);
    let mut ids = vec![];
    l.wait_ids(Duration::from_secs(1), |id| ids.push(id))
        .unwrap();
    assert_eq!(ids, vec![3]);
}

#[test]
fn buses_with_different_prefixes_do_not_see_each_other() {
    let a = Bus::open("a", &BusConfig::unique_for_test("pa")).unwrap();
    let b = Bus::open("b", &BusConfig::unique_for_test("pb")).unwrap();
    let mut pa = a.publisher::<JointState>().unwrap();
    let mut sb = b.subscriber::<JointState>().unwrap();
    pa.publish(&JointState::default()).unwrap();
    assert_eq!(sb.receive().unwrap(), None);
    assert_eq!(a.census().alive, vec!["a".to_string()]);
}

#[test]
fn invalid_prefix_is_a_clear_error() {
    let err = Bus::open("x", &BusConfig::with_prefix("bad/prefix"))
        .err()
        .unwrap();
    assert!(err.to_string().contains("bad/prefix"), "{err}");
}

#[test]
fn a_single_publisher_subscriber_ignores_a_second_publisher_until_the_first_falls_silent() {
    let cfg = BusConfig::unique_for_test("single");
    let bus = Bus::open("single_node", &cfg).unwrap();
    let other = Bus::open("intruder_node", &cfg).unwrap();
    let mut controller = bus.publisher::<JointCommand>().unwrap();
    let mut intruder = other.publisher::<JointCommand>().unwrap();
    let handover = Duration::from_millis(200);
    let mut sub = bus
        .subscriber::<JointCommand>()
        .unwrap()
        .single_publisher(handover);
    let mut plain = bus.subscriber::<JointCommand>().unwrap();
    let cmd = |source_seq| JointCommand {
        source_seq,
        ..Default::default()
    };

    // The first publisher heard is followed; the intruder's samples are dropped and counted.
    controller.publish(&cmd(1)).unwrap();
    intruder.publish(&cmd(666)).unwrap();
    controller.publish(&cmd(2)).unwrap();
    intruder.publish(&cmd(667)).unwrap();
    let mut got = Vec::new();
    while let Some(c) = sub.receive().unwrap() {
        got.push(c.source_seq);
    }
    assert_eq!(got, [1, 2]);
    assert_eq!((sub.foreign(), sub.handovers(), sub.rejected()), (2, 0, 0));
    // Reported once per power of two, so a process warns without flooding its log.
    assert_eq!(sub.foreign_to_report(), Some(2));
    assert_eq!(sub.foreign_to_report(), None);
    // A subscriber without the rule (the logger) sees both.
    assert_eq!(std::iter::from_fn(|| plain.receive().unwrap()).count(), 4);

    // Once the followed publisher has been silent for the handover time, the next one heard
    // (a restarted controller) is followed instead.
    std::thread::sleep(handover + Duration::from_millis(50));
    intruder.publish(&cmd(3)).unwrap();
    assert_eq!(sub.receive().unwrap().map(|c| c.source_seq), Some(3));
    controller.publish(&cmd(668)).unwrap();
    assert_eq!(sub.receive().unwrap(), None);
    assert_eq!((sub.foreign(), sub.handovers()), (3, 1));
}

#[test]
fn every_file_of_a_bus_is_owner_only() {
    let cfg = BusConfig::unique_for_test("perm");
    let bus = Bus::open("perm_node", &cfg).unwrap();
    let mut publisher = bus.publisher::<JointCommand>().unwrap();
    let mut subscriber = bus.subscriber::<JointCommand>().unwrap();
    let _wakeup = bus.wakeup::<JointCommand>().unwrap();
    publisher.publish(&JointCommand::default()).unwrap();
    assert!(subscriber.receive().unwrap().is_some());
    // Shared memory in /dev/shm; node files and event sockets under iceoryx2's root.
    let seen = bus_files(&cfg).unwrap();
    assert!(
        seen.iter()
            .any(|(p, _)| p.to_string_lossy().ends_with(".global_mgmt")),
        "{seen:?}"
    );
    assert!(seen.len() >= 4, "{seen:?}");
    let open: Vec<_> = seen.iter().filter(|(_, mode)| mode & 0o077 != 0).collect();
    assert!(open.is_empty(), "readable or writable by others: {open:?}");
}

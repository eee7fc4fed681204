//! Who may command the robot and who can reach it (docs/ARCHITECTURE.md, "Security"), on the
//! lockstep process set: every file of its bus is owner-only, no process listens on the
//! network, and a second publisher on `joint_command` or `operator_command` is ignored while
//! the controller and the operator stream it follows are running.

use std::collections::HashSet;
use std::time::Duration;

use artemis_integration::{OperatorStream, Record, Stack};
use artemis_msgs::{
    AppliedMode, CommandMode, FsmState, JointCommand, ModeRequest, N_JOINTS, OperatorCommand,
    SafetyState, SetpointField,
};

const TIMEOUT: Duration = Duration::from_secs(300);

/// Socket inodes of process `pid` (`socket:[N]` links in /proc/PID/fd).
fn socket_inodes(pid: u32) -> HashSet<u64> {
    std::fs::read_dir(format!("/proc/{pid}/fd"))
        .into_iter()
        .flatten()
        .flatten()
        .filter_map(|e| std::fs::read_link(e.path()).ok())
        .filter_map(|l| {
            let l = l.to_string_lossy().into_owned();
            l.strip_prefix("socket:[")?.strip_suffix(']')?.parse().ok()
        })
        .collect()
}

/// Inodes of listening TCP sockets and bound UDP sockets, IPv4 and IPv6 (/proc/net).
fn network_listeners() -> HashSet<u64> {
    let mut out = HashSet::new();
    for (file, listening) in [
        ("tcp", Some("0A")),
        ("tcp6", Some("0A")),
        ("udp", None),
        ("udp6", None),
    ] {
        let text = std::fs::read_to_string(format!("/proc/net/{file}")).unwrap_or_default();
        for line in text.lines().skip(1) {
            let f: Vec<&str> = line.split_whitespace().collect();
            // sl local rem st tx:rx tr:when retrnsmt uid timeout inode
            if f.len() > 9 && listening.is_none_or(|st| f[3] == st) {
                out.insert(f[9].parse().unwrap_or(0));
            }
        }
    }
    out
}

#[test]
fn the_detector_sees_a_listening_socket() {
    // The check below would pass vacuously if it could not see a listener at all.
    let l = std::net::TcpListener::bind("127.0.0.1:0").unwrap();
    let mine = socket_inodes(std::process::id());
    assert!(!mine.is_disjoint(&network_listeners()), "{l:?} not seen");
}

#[test]
fn a_second_publisher_cannot_command_the_robot_or_change_its_mode() {
    let mut s = Stack::start_lockstep("intruder", 12_000, &[]);
    let mut rec = Record::default();
    let mut op = OperatorStream::new(&s);
    let mut request = OperatorCommand::default();
    request.set_mode_request(ModeRequest::Balance);
    op.run_to(&mut s, &mut rec, &mut request, 4000, TIMEOUT);
    let balance = rec
        .controller
        .iter()
        .find(|c| c.state() == Ok(FsmState::Balance))
        .map(|c| c.tick)
        .unwrap_or_else(|| panic!("never balanced: {}", s.log("controller")));

    // No process of the set listens on the network, and every bus file is owner-only.
    let listeners = network_listeners();
    for p in &s.procs {
        let open = socket_inodes(p.child.id());
        assert!(open.is_disjoint(&listeners), "{} listens", p.name);
    }
    let files = artemis_bus::bus_files(s.bus.config()).unwrap();
    assert!(files.len() > 10, "{files:?}");
    let open: Vec<_> = files.iter().filter(|(_, m)| m & 0o077 != 0).collect();
    assert!(open.is_empty(), "readable or writable by others: {open:?}");

    // An intruder node: full torque on every joint for the tick it sees, and a walk request at
    // 1 m/s, while the controller and the operator stream run on.
    let intruder = artemis_bus::Bus::open("intruder", s.bus.config()).unwrap();
    let mut cmd_pub = intruder.publisher::<JointCommand>().unwrap();
    let mut op_pub = intruder.publisher::<OperatorCommand>().unwrap();
    let mut evil = JointCommand {
        tau_ff: [40.0; N_JOINTS],
        ..Default::default()
    };
    evil.set_mode(CommandMode::Command);
    let mut walk = OperatorCommand {
        vx: 1.0,
        fields: SetpointField::Vx as u32,
        ..Default::default()
    };
    walk.set_mode_request(ModeRequest::Walk);
    let before = rec.truth.last().unwrap().invalid_commands;
    let from = rec.truth.last().unwrap().header.seq;
    let mut sent = 0u64;
    let mut tick = from;
    while tick < from + 3000 {
        // The operator stream goes on (its 10 Hz stream is the one followed).
        op.run_to(&mut s, &mut rec, &mut request, tick + 5, TIMEOUT);
        tick = rec.truth.last().unwrap().header.seq;
        evil.source_seq = tick;
        cmd_pub.publish(&evil).unwrap();
        sent += 1;
        if sent % 20 == 1 {
            op_pub.publish(&walk).unwrap();
        }
    }
    let end = rec.truth.last().unwrap();
    let ignored = end.invalid_commands - before;
    eprintln!("{sent} intruder commands, {ignored} ignored by the sim");
    assert!(ignored > 0 && ignored <= sent, "{ignored} of {sent}");
    assert!(
        s.log("sim").contains("second publisher"),
        "{}",
        s.log("sim")
    );
    assert!(
        rec.applied_after(from + 1, AppliedMode::Command),
        "the sim applied something else"
    );
    assert!(end.base_position[2] > 0.8, "fell: {:?}", end.base_position);
    let trip = rec
        .safety
        .iter()
        .find(|st| st.tick > balance && st.state() != Ok(SafetyState::Ok));
    assert!(trip.is_none(), "safety tripped: {}", trip.unwrap().reason());
    // The controller stayed in BALANCE: the walk request came from a second operator.
    let other = rec
        .controller
        .iter()
        .find(|c| c.tick > from && c.state() != Ok(FsmState::Balance));
    assert!(
        other.is_none(),
        "the controller left BALANCE: {:?}\n{}",
        other.map(|c| c.state()),
        s.log("controller")
    );
}

//! The server without processes: clients over real sockets, messages published by the test.
//! Per-client decimation, the latched robot description, unsubscribed topics costing nothing,
//! and a client-published set-point reaching the command queue (strictly parsed).

use artemis_live::{ClientRequest, LiveOptions, LiveServer};
use artemis_msgs::{JointState, SafetyStatus};
use serde_json::{Value, json};
use std::collections::HashMap;
use std::net::TcpStream;
use std::time::{Duration, Instant};
use tungstenite::client::IntoClientRequest;
use tungstenite::{Message, WebSocket};

struct C {
    ws: WebSocket<TcpStream>,
    chans: HashMap<String, u64>,
    subs: HashMap<u32, String>,
    statuses: Vec<String>,
}

impl C {
    fn connect(port: u16) -> C {
        let s = TcpStream::connect(("127.0.0.1", port)).unwrap();
        s.set_read_timeout(Some(Duration::from_millis(100)))
            .unwrap();
        let mut r = format!("ws://127.0.0.1:{port}/")
            .into_client_request()
            .unwrap();
        r.headers_mut()
            .insert("sec-websocket-protocol", "foxglove.sdk.v1".parse().unwrap());
        let (ws, _) = tungstenite::client(r, s).unwrap();
        let mut c = C {
            ws,
            chans: HashMap::new(),
            subs: HashMap::new(),
            statuses: vec![],
        };
        let t0 = Instant::now();
        while !c.chans.contains_key("/artemis/joint_state") {
            assert!(t0.elapsed() < Duration::from_secs(10));
            c.poll();
        }
        c
    }
    fn send(&mut self, v: Value) {
        self.ws.send(Message::text(v.to_string())).unwrap();
    }
    fn subscribe(&mut self, id: u32, topic: &str) {
        self.subs.insert(id, topic.into());
        let ch = self.chans[topic];
        self.send(json!({"op": "subscribe", "subscriptions": [{"id": id, "channelId": ch}]}));
    }
    fn poll(&mut self) -> Option<(String, Value)> {
        match self.ws.read() {
            Ok(Message::Text(t)) => {
                let v: Value = serde_json::from_str(&t).unwrap();
                if v["op"] == "advertise" {
                    for ch in v["channels"].as_array().unwrap() {
                        self.chans.insert(
                            ch["topic"].as_str().unwrap().into(),
                            ch["id"].as_u64().unwrap(),
                        );
                    }
                } else if v["op"] == "status" {
                    self.statuses.push(v["message"].as_str().unwrap().into());
                }
                None
            }
            Ok(Message::Binary(b)) => {
                let sub = u32::from_le_bytes(b[1..5].try_into().unwrap());
                Some((
                    self.subs[&sub].clone(),
                    serde_json::from_slice(&b[13..]).unwrap(),
                ))
            }
            Ok(_) => None,
            Err(tungstenite::Error::Io(_)) => None,
            Err(e) => panic!("{e}"),
        }
    }
    fn drain(&mut self, d: Duration) -> Vec<(String, Value)> {
        let t0 = Instant::now();
        let mut out = vec![];
        while t0.elapsed() < d {
            out.extend(self.poll());
        }
        out
    }
}

#[test]
fn clients_get_their_own_rates_the_description_and_may_publish_set_points() {
    let opts = LiveOptions {
        host: "127.0.0.1".into(),
        port: 0,
        allow_commands: true,
        run_dir: std::env::temp_dir(),
        robot_description: Some("<robot name=\"t\"/>".into()),
        backlog: 4096,
        name: "test".into(),
    };
    let mut live = LiveServer::start(&opts, None, 50.0).unwrap();
    let mut full = C::connect(live.port());
    let mut slow = C::connect(live.port());
    slow.send(json!({"op": "setParameters", "id": "x", "parameters": [
        {"name": "bridge/max_hz/artemis/joint_state", "type": "float64", "value": 100.0}]}));
    full.subscribe(1, "/artemis/joint_state");
    full.subscribe(2, "/robot_description");
    slow.subscribe(1, "/artemis/joint_state");
    let mut f = full.drain(Duration::from_millis(300));
    let _ = slow.drain(Duration::from_millis(300));
    assert_eq!(live.client_count(), 2);

    // One second of 1 kHz joint states (stamps 1 ms apart) and safety statuses nobody wants.
    for k in 0..1000u64 {
        let mut js = JointState::default();
        js.header.seq = k + 1;
        js.header.stamp_ns = 5_000_000_000 + k * 1_000_000;
        js.q[3] = k as f64;
        live.publish(&js);
        let mut s = SafetyStatus::default();
        s.header.stamp_ns = js.header.stamp_ns;
        live.publish(&s);
    }
    f.extend(full.drain(Duration::from_millis(1000)));
    let s = slow.drain(Duration::from_millis(500));
    let seqs = |v: &[(String, Value)]| -> Vec<u64> {
        v.iter()
            .filter(|(t, _)| t == "/artemis/joint_state")
            .map(|(_, m)| m["seq"].as_u64().unwrap())
            .collect()
    };
    assert_eq!(seqs(&f), (1..=1000).collect::<Vec<_>>());
    let ss = seqs(&s);
    assert_eq!(ss.len(), 100, "{ss:?}");
    assert!(ss.windows(2).all(|w| w[1] - w[0] == 10), "{ss:?}");
    // The message is the logger's encoding.
    let m = &f
        .iter()
        .find(|(t, _)| t == "/artemis/joint_state")
        .unwrap()
        .1;
    assert_eq!(m["q"][3], 0.0);
    assert_eq!(m["q"].as_array().unwrap().len(), artemis_msgs::N_JOINTS);
    // Latched description, sent once on subscribe.
    let d: Vec<_> = f
        .iter()
        .filter(|(t, _)| t == "/robot_description")
        .collect();
    assert_eq!(d.len(), 1);
    assert_eq!(d[0].1["data"], "<robot name=\"t\"/>");
    // Safety statuses had no subscriber: never encoded.
    let st = live.stats();
    assert_eq!(st.encoded[3], 0);
    assert_eq!(st.encoded[0], 1000);
    assert_eq!(st.frames[0], 1100);

    // A client publishes a set-point: parsed and queued for the supervisor; a bad one refused.
    let q = live.commands().unwrap();
    full.send(json!({"op": "advertise", "channels": [
        {"id": 3, "topic": "/artemis/operator/setpoint", "encoding": "json", "schemaName": "x"}]}));
    let _ = full.drain(Duration::from_millis(200));
    let publish = |c: &mut C, v: Value| {
        let mut b = vec![1u8];
        b.extend_from_slice(&3u32.to_le_bytes());
        b.extend_from_slice(v.to_string().as_bytes());
        c.ws.send(Message::binary(b)).unwrap();
    };
    publish(&mut full, json!({"mode": "walk", "vx": 0.3}));
    let r = q
        .pop(Duration::from_secs(5))
        .expect("the set-point reached the queue");
    let ClientRequest::Setpoint(sp) = r else {
        panic!("{r:?}")
    };
    assert_eq!((sp.mode.as_deref(), sp.vx), (Some("walk"), Some(0.3)));
    publish(&mut full, json!({"speed": 9}));
    let _ = full.drain(Duration::from_millis(500));
    assert!(
        full.statuses.iter().any(|m| m.contains("\"speed\"")),
        "{:?}",
        full.statuses
    );
    assert_eq!(live.refused(), 1);
    assert_eq!(q.pop(Duration::from_millis(100)), None);
    live.stop();
}

//! A small Foxglove WebSocket protocol client for the bridge tests (subprotocol
//! `foxglove.sdk.v1`: JSON control messages, binary frames `opcode, subscription id (u32 LE),
//! log time (u64 LE), payload`), and a check of a JSON message against the flat JSON Schemas
//! the bridge advertises.

use serde_json::{Value, json};
use std::collections::HashMap;
use std::net::TcpStream;
use std::time::{Duration, Instant};
use tungstenite::client::IntoClientRequest;
use tungstenite::{Message, WebSocket};

/// An advertised channel.
#[derive(Debug, Clone)]
pub struct Channel {
    /// Channel id.
    pub id: u64,
    /// Topic.
    pub topic: String,
    /// Schema name.
    pub schema_name: String,
    /// The JSON Schema.
    pub schema: Value,
}

/// A message frame.
#[derive(Debug, Clone)]
pub struct Frame {
    /// Topic of the subscription.
    pub topic: String,
    /// Log time, ns.
    pub log_time: u64,
    /// When the test read it (CLOCK_MONOTONIC, ns).
    pub received_ns: u64,
    /// Decoded payload.
    pub msg: Value,
}

/// One connection.
pub struct Client {
    ws: WebSocket<TcpStream>,
    /// The server's `serverInfo`.
    pub server_info: Value,
    /// Channels by topic.
    pub channels: HashMap<String, Channel>,
    subs: HashMap<u32, String>,
    next_sub: u32,
    /// Status messages received (level, message).
    pub statuses: Vec<(u64, String)>,
    /// Parameter values received (name, value).
    pub parameters: HashMap<String, Value>,
}

impl Client {
    /// Connects and reads `serverInfo` and the advertisements (until `topics_wanted` are known).
    pub fn connect(port: u16, topics_wanted: &[&str]) -> Client {
        let stream = TcpStream::connect(("127.0.0.1", port)).expect("connect to the bridge");
        stream.set_nodelay(true).unwrap();
        let mut req = format!("ws://127.0.0.1:{port}/")
            .into_client_request()
            .unwrap();
        req.headers_mut()
            .insert("sec-websocket-protocol", "foxglove.sdk.v1".parse().unwrap());
        let (ws, resp) = tungstenite::client(req, stream).expect("websocket handshake");
        assert_eq!(
            resp.headers()
                .get("sec-websocket-protocol")
                .and_then(|v| v.to_str().ok()),
            Some("foxglove.sdk.v1")
        );
        let mut c = Client {
            ws,
            server_info: Value::Null,
            channels: HashMap::new(),
            subs: HashMap::new(),
            next_sub: 1,
            statuses: Vec::new(),
            parameters: HashMap::new(),
        };
        c.set_timeout(Duration::from_millis(200));
        let t0 = Instant::now();
        while c.server_info.is_null() || topics_wanted.iter().any(|t| !c.channels.contains_key(*t))
        {
            assert!(
                t0.elapsed() < Duration::from_secs(20),
                "advertisements missing: have {:?}",
                c.channels.keys().collect::<Vec<_>>()
            );
            c.poll();
        }
        c
    }

    fn set_timeout(&mut self, d: Duration) {
        self.ws.get_ref().set_read_timeout(Some(d)).unwrap();
    }

    fn send_json(&mut self, v: Value) {
        self.ws.send(Message::text(v.to_string())).unwrap();
    }

    /// Subscribes to `topics`.
    pub fn subscribe(&mut self, topics: &[&str]) {
        let mut subs = Vec::new();
        for t in topics {
            let ch = &self.channels[*t];
            let id = self.next_sub;
            self.next_sub += 1;
            self.subs.insert(id, t.to_string());
            subs.push(json!({"id": id, "channelId": ch.id}));
        }
        self.send_json(json!({"op": "subscribe", "subscriptions": subs}));
    }

    /// Sets parameters.
    pub fn set_parameters(&mut self, params: Value) {
        self.send_json(json!({"op": "setParameters", "parameters": params, "id": "t"}));
    }

    /// Asks for parameters (the answer lands in `parameters`).
    pub fn get_parameters(&mut self, names: &[&str]) {
        self.send_json(json!({"op": "getParameters", "parameterNames": names, "id": "g"}));
    }

    /// Advertises a client channel (JSON) on `topic` with id `id`.
    pub fn advertise(&mut self, id: u32, topic: &str) {
        self.send_json(json!({"op": "advertise", "channels": [
            {"id": id, "topic": topic, "encoding": "json", "schemaName": topic}
        ]}));
    }

    /// Publishes `msg` on client channel `id`.
    pub fn publish(&mut self, id: u32, msg: &Value) {
        let mut b = vec![1u8];
        b.extend_from_slice(&id.to_le_bytes());
        b.extend_from_slice(msg.to_string().as_bytes());
        self.ws.send(Message::binary(b)).unwrap();
    }

    /// Reads one message (or times out); returns a frame for message data.
    pub fn poll(&mut self) -> Option<Frame> {
        let m = match self.ws.read() {
            Ok(m) => m,
            Err(tungstenite::Error::Io(e))
                if matches!(
                    e.kind(),
                    std::io::ErrorKind::WouldBlock | std::io::ErrorKind::TimedOut
                ) =>
            {
                return None;
            }
            Err(e) => panic!("websocket read: {e}"),
        };
        match m {
            Message::Text(t) => {
                let v: Value = serde_json::from_str(&t).expect("control message is JSON");
                match v["op"].as_str() {
                    Some("serverInfo") => self.server_info = v,
                    Some("advertise") => {
                        for ch in v["channels"].as_array().unwrap() {
                            let schema = ch["schema"].as_str().unwrap_or_default();
                            let c = Channel {
                                id: ch["id"].as_u64().unwrap(),
                                topic: ch["topic"].as_str().unwrap().into(),
                                schema_name: ch["schemaName"].as_str().unwrap_or_default().into(),
                                schema: serde_json::from_str(schema).unwrap_or(Value::Null),
                            };
                            self.channels.insert(c.topic.clone(), c);
                        }
                    }
                    Some("status") => self.statuses.push((
                        v["level"].as_u64().unwrap_or(99),
                        v["message"].as_str().unwrap_or_default().into(),
                    )),
                    Some("parameterValues") => {
                        for p in v["parameters"].as_array().unwrap() {
                            self.parameters
                                .insert(p["name"].as_str().unwrap().into(), p["value"].clone());
                        }
                    }
                    _ => {}
                }
                None
            }
            Message::Binary(b) => {
                assert!(b.len() >= 13, "short frame");
                assert_eq!(b[0], 1, "message data opcode");
                let sub = u32::from_le_bytes(b[1..5].try_into().unwrap());
                let log_time = u64::from_le_bytes(b[5..13].try_into().unwrap());
                let topic = self
                    .subs
                    .get(&sub)
                    .expect("frame of a known subscription")
                    .clone();
                let msg = serde_json::from_slice(&b[13..]).expect("payload is JSON");
                Some(Frame {
                    topic,
                    log_time,
                    received_ns: artemis_bus::monotonic_ns(),
                    msg,
                })
            }
            _ => None,
        }
    }

    /// Every frame read within `d`.
    pub fn read_for(&mut self, d: Duration) -> Vec<Frame> {
        let t0 = Instant::now();
        let mut out = Vec::new();
        while t0.elapsed() < d {
            if let Some(f) = self.poll() {
                out.push(f);
            }
        }
        out
    }

    /// Reads until `f` holds for a frame (returned), or panics after `timeout`.
    pub fn read_until(&mut self, timeout: Duration, mut f: impl FnMut(&Frame) -> bool) -> Frame {
        let t0 = Instant::now();
        loop {
            assert!(
                t0.elapsed() < timeout,
                "timed out; statuses {:?}",
                self.statuses
            );
            if let Some(fr) = self.poll()
                && f(&fr)
            {
                return fr;
            }
        }
    }
}

/// Checks `msg` against the flat JSON Schema `schema` (types, required keys, array lengths, no
/// unknown keys); returns what is wrong. `null` passes for a number (NaN/inf are logged as null).
pub fn check_schema(schema: &Value, msg: &Value, path: &str) -> Result<(), String> {
    let ty = schema["type"].as_str().unwrap_or("");
    let ok = match ty {
        "object" => msg.is_object(),
        "array" => msg.is_array(),
        "integer" => msg.is_u64() || msg.is_i64(),
        "number" => msg.is_number() || msg.is_null(),
        "string" => msg.is_string(),
        "boolean" => msg.is_boolean(),
        "" => true,
        t => return Err(format!("{path}: schema type {t} unknown to the test")),
    };
    if !ok {
        return Err(format!("{path}: expected {ty}, got {msg}"));
    }
    if let (Some(min), Some(x)) = (schema["minimum"].as_f64(), msg.as_f64())
        && x < min
    {
        return Err(format!("{path}: {x} < minimum {min}"));
    }
    if let (Some(max), Some(x)) = (schema["maximum"].as_f64(), msg.as_f64())
        && x > max
    {
        return Err(format!("{path}: {x} > maximum {max}"));
    }
    if let Some(props) = schema["properties"].as_object() {
        let obj = msg.as_object().unwrap();
        for r in schema["required"].as_array().into_iter().flatten() {
            let r = r.as_str().unwrap();
            if !obj.contains_key(r) {
                return Err(format!("{path}: required {r} missing"));
            }
        }
        for (k, v) in obj {
            let s = props
                .get(k)
                .ok_or_else(|| format!("{path}: key {k} not in the schema"))?;
            check_schema(s, v, &format!("{path}.{k}"))?;
        }
    }
    if let Some(items) = msg.as_array() {
        let n = items.len() as u64;
        if schema["minItems"].as_u64().is_some_and(|m| n < m)
            || schema["maxItems"].as_u64().is_some_and(|m| n > m)
        {
            return Err(format!("{path}: {n} items outside the schema's bounds"));
        }
        if schema["items"].is_object() {
            for (i, it) in items.iter().enumerate() {
                check_schema(&schema["items"], it, &format!("{path}[{i}]"))?;
            }
        }
    }
    Ok(())
}

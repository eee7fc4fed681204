//! The Foxglove WebSocket server: the logger's channels, `/tf`, the robot description, per-client
//! rate parameters and (with `allow_commands`) the client-publish channels.
//!
//! Threads: the SDK runs its own tokio runtime (one task per client, each with a bounded frame
//! queue that drops the oldest frames when the client is slow). [`LiveServer::publish`] is called
//! from one publishing thread; it encodes each message once (the logger's encoder) and hands the
//! bytes to every subscribed client whose rate gate lets it through. Nothing here blocks on a
//! client.

use crate::command::{self, CommandQueue, Outcome};
use crate::rate::RateGate;
use crate::{
    COMMAND_REPORT_TOPIC, MAX_HZ_PARAM_PREFIX, REARM_TOPIC, ROBOT_DESCRIPTION_PARAM,
    ROBOT_DESCRIPTION_TOPIC, SETPOINT_TOPIC,
};
use artemis_log::encode::{N_TOPICS, TOPICS, encode_json, json_schema};
use artemis_log::json::Json;
use artemis_log::transforms::frame_transforms_schema;
use artemis_log::{BasePose, LogMessage, MESSAGE_ENCODING, SCHEMA_ENCODING, TF_TOPIC, TfTree};
use artemis_msgs::{
    ControllerStatus, ImuSample, JointCommand, JointState, OperatorCommand, SafetyStatus,
    SimGroundTruth, SimPush,
};
use foxglove::websocket::{
    AnyClient, Capability, ChannelView, Client, ClientChannel, ClientId, GetParametersResponder,
    Parameter, ParameterHandler, ParameterValue, ServerListener, SetParametersResponder, Status,
};
use foxglove::{Context, PartialMetadata, RawChannel, Schema, SinkId, WebSocketServerHandle};
use std::collections::HashMap;
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::{Arc, Mutex};

/// Decimatable channels: the contract topics in `artemis_log::encode` order, then `/tf`.
pub const N_CHANNELS: usize = N_TOPICS + 1;
/// Index of `/tf` among the decimatable channels.
pub const TF_INDEX: usize = N_TOPICS;

/// The topic of decimatable channel `i`.
pub fn channel_topic(i: usize) -> &'static str {
    if i == TF_INDEX { TF_TOPIC } else { TOPICS[i] }
}

/// The rate parameter of channel `i` (`bridge/max_hz/artemis/joint_state`, `bridge/max_hz/tf`).
pub fn max_hz_param(i: usize) -> String {
    format!("{MAX_HZ_PARAM_PREFIX}{}", channel_topic(i))
}

fn channel_index(topic: &str) -> Option<usize> {
    (0..N_CHANNELS).find(|&i| channel_topic(i) == topic)
}

/// Highest rate a client may ask for, Hz (above the fastest service; 0 means every message).
pub const MAX_HZ_LIMIT: f64 = 10_000.0;

/// How the server is started.
#[derive(Debug, Clone)]
pub struct LiveOptions {
    /// Interface to bind (`127.0.0.1` unless the operator asks for another).
    pub host: String,
    /// TCP port (0: any free port; [`LiveServer::port`] tells which).
    pub port: u16,
    /// Advertise client publishing and forward set-points and re-arms to the supervisor.
    pub allow_commands: bool,
    /// The supervisor's run directory (its control socket), for commands.
    pub run_dir: std::path::PathBuf,
    /// The URDF text served as `/robot_description` (topic and parameter), if any.
    pub robot_description: Option<String>,
    /// Frames queued per client before the oldest are dropped.
    pub backlog: usize,
    /// Server name shown by Foxglove.
    pub name: String,
}

/// One client's subscriptions and rate gates.
#[derive(Debug, Clone)]
struct ClientState {
    sink: Option<SinkId>,
    subscribed: [bool; N_CHANNELS],
    max_hz: [f64; N_CHANNELS],
    gates: [RateGate; N_CHANNELS],
}

impl ClientState {
    fn new(sink: Option<SinkId>) -> ClientState {
        ClientState {
            sink,
            subscribed: [false; N_CHANNELS],
            max_hz: [0.0; N_CHANNELS],
            gates: [RateGate::default(); N_CHANNELS],
        }
    }
}

/// State shared between the SDK's callbacks and the publishing thread.
struct Shared {
    clients: Mutex<HashMap<ClientId, ClientState>>,
    robot_description: Option<String>,
    robot_description_channel: Option<Arc<RawChannel>>,
    commands: Option<Arc<CommandQueue>>,
    refused: AtomicU64,
}

impl Shared {
    fn lock(&self) -> std::sync::MutexGuard<'_, HashMap<ClientId, ClientState>> {
        self.clients.lock().unwrap_or_else(|e| e.into_inner())
    }

    fn params_of(&self, id: ClientId, names: &[String]) -> Vec<Parameter> {
        let clients = self.lock();
        let hz = clients
            .get(&id)
            .map(|c| c.max_hz)
            .unwrap_or([0.0; N_CHANNELS]);
        drop(clients);
        let mut out: Vec<Parameter> = (0..N_CHANNELS)
            .map(|i| Parameter::float64(max_hz_param(i), hz[i]))
            .collect();
        if let Some(urdf) = &self.robot_description {
            out.push(Parameter::string(ROBOT_DESCRIPTION_PARAM, urdf.clone()));
        }
        if !names.is_empty() {
            out.retain(|p| names.contains(&p.name));
        }
        out
    }
}

/// The SDK callbacks.
struct Listener(Arc<Shared>);

impl ServerListener for Listener {
    fn on_subscribe(&self, client: Client, channel: ChannelView) {
        if channel.topic() == ROBOT_DESCRIPTION_TOPIC {
            // Latched: every new subscriber gets the description at once.
            if let (Some(ch), Some(urdf)) =
                (&self.0.robot_description_channel, &self.0.robot_description)
            {
                let msg = serde_json::json!({ "data": urdf }).to_string();
                ch.log_to_sink(msg.as_bytes(), client.sink_id());
            }
            return;
        }
        let Some(i) = channel_index(channel.topic()) else {
            return;
        };
        let mut clients = self.0.lock();
        let c = clients
            .entry(client.id())
            .or_insert_with(|| ClientState::new(client.sink_id()));
        c.sink = client.sink_id();
        c.subscribed[i] = true;
        c.gates[i] = RateGate::new(c.max_hz[i]);
    }

    fn on_unsubscribe(&self, client: Client, channel: ChannelView) {
        let Some(i) = channel_index(channel.topic()) else {
            return;
        };
        let mut clients = self.0.lock();
        if let Some(c) = clients.get_mut(&client.id()) {
            c.subscribed[i] = false;
            // Also the way a disconnected client is forgotten (the SDK unsubscribes it).
            if !c.subscribed.iter().any(|&s| s) {
                clients.remove(&client.id());
            }
        }
    }

    fn on_message_data(&self, client: Client, channel: &ClientChannel, payload: &[u8]) {
        let Some(q) = &self.0.commands else {
            // Unreachable without the ClientPublish capability (the SDK refuses the advertise).
            client.send_status(Status::error("artemis-bridge: commands are off"));
            return;
        };
        match command::parse(&channel.topic, payload).and_then(|r| q.push(r)) {
            Ok(()) => {}
            Err(e) => {
                self.0.refused.fetch_add(1, Ordering::Relaxed);
                client.send_status(Status::warning(format!("artemis-bridge: refused: {e}")));
            }
        }
    }

    fn on_client_advertise(&self, client: Client, channel: &ClientChannel) {
        if channel.topic != SETPOINT_TOPIC && channel.topic != REARM_TOPIC {
            client.send_status(Status::warning(format!(
                "artemis-bridge: {} is not a command topic; publish JSON on {SETPOINT_TOPIC} or {REARM_TOPIC}",
                channel.topic
            )));
        } else if channel.encoding != "json" {
            client.send_status(Status::warning(format!(
                "artemis-bridge: {} must be published as json, not {}",
                channel.topic, channel.encoding
            )));
        }
    }
}

/// The rate parameters (per client) and the robot description (read-only).
struct Params(Arc<Shared>);

impl ParameterHandler for Params {
    fn get(
        &self,
        client: AnyClient,
        names: Vec<String>,
        _request_id: Option<String>,
        responder: GetParametersResponder,
    ) {
        responder.respond(self.0.params_of(client.id(), &names));
    }

    fn set(
        &self,
        client: AnyClient,
        parameters: Vec<Parameter>,
        _request_id: Option<String>,
        responder: SetParametersResponder,
    ) {
        let mut names = Vec::with_capacity(parameters.len());
        for p in parameters {
            names.push(p.name.clone());
            let Some(i) = (0..N_CHANNELS).find(|&i| max_hz_param(i) == p.name) else {
                client.send_warning(format!(
                    "artemis-bridge: parameter {} is read-only or unknown (settable: {MAX_HZ_PARAM_PREFIX}/<topic>)",
                    p.name
                ));
                continue;
            };
            let hz = match p.value {
                Some(ParameterValue::Float64(x)) => x,
                Some(ParameterValue::Integer(x)) => x as f64,
                None => 0.0,
                _ => f64::NAN,
            };
            if !(hz.is_finite() && (0.0..=MAX_HZ_LIMIT).contains(&hz)) {
                client.send_warning(format!(
                    "artemis-bridge: {}: expected a number of Hz in [0, {MAX_HZ_LIMIT}] (0 = every message)",
                    p.name
                ));
                continue;
            }
            let sink = client.as_websocket().and_then(|c| c.sink_id());
            let mut clients = self.0.lock();
            let c = clients
                .entry(client.id())
                .or_insert_with(|| ClientState::new(sink));
            c.max_hz[i] = hz;
            c.gates[i].set_hz(hz);
        }
        responder.respond(self.0.params_of(client.id(), &names));
    }
}

/// Counters of the publishing side.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct LiveStats {
    /// Messages encoded per channel (at least one client wanted them).
    pub encoded: [u64; N_CHANNELS],
    /// Frames handed to clients per channel (one per client per message).
    pub frames: [u64; N_CHANNELS],
}

/// The running server and the publishing side's state.
pub struct LiveServer {
    handle: Option<WebSocketServerHandle>,
    _ctx: Arc<Context>,
    channels: Vec<Arc<RawChannel>>,
    report: Arc<RawChannel>,
    shared: Arc<Shared>,
    tf: Option<TfTree>,
    tf_gate: RateGate,
    base: BasePose,
    json: Json,
    /// Scratch: the sinks a message goes to.
    due: Vec<SinkId>,
    /// CLOCK_REALTIME − CLOCK_MONOTONIC at start, ns: Foxglove's live time axis is wall time.
    wall_offset_ns: i128,
    stats: LiveStats,
    port: u16,
}

fn channel(
    ctx: &Arc<Context>,
    topic: &str,
    name: &str,
    schema: &serde_json::Value,
) -> Result<Arc<RawChannel>, String> {
    ctx.channel_builder(topic)
        .message_encoding(MESSAGE_ENCODING)
        .schema(Schema::new(
            name,
            SCHEMA_ENCODING,
            serde_json::to_vec(schema).map_err(|e| e.to_string())?,
        ))
        .build_raw()
        .map_err(|e| format!("channel {topic}: {e}"))
}

fn schemas() -> [(&'static str, serde_json::Value); N_TOPICS] {
    let mut out: [(&'static str, serde_json::Value); N_TOPICS] =
        core::array::from_fn(|_| ("", serde_json::Value::Null));
    fn put<M: LogMessage + Default>(out: &mut [(&'static str, serde_json::Value); N_TOPICS]) {
        out[M::INDEX] = (M::SCHEMA_NAME, json_schema::<M>());
    }
    put::<JointState>(&mut out);
    put::<ImuSample>(&mut out);
    put::<JointCommand>(&mut out);
    put::<SafetyStatus>(&mut out);
    put::<ControllerStatus>(&mut out);
    put::<OperatorCommand>(&mut out);
    put::<SimGroundTruth>(&mut out);
    put::<SimPush>(&mut out);
    out
}

/// Schema of the robot description topic: `std_msgs/String`'s shape, which Foxglove's URDF
/// layer reads from a topic.
fn robot_description_schema() -> serde_json::Value {
    serde_json::json!({
        "title": "std_msgs/String",
        "type": "object",
        "properties": {"data": {"type": "string", "description": "URDF text (models/artemis.urdf)"}}
    })
}

fn command_report_schema() -> serde_json::Value {
    serde_json::json!({
        "title": "artemis.BridgeCommandReport",
        "description": "what became of a set-point or re-arm a Foxglove client published: the supervisor's answer, as `artemis command --json` reports it",
        "type": "object",
        "properties": {
            "request": {"type": "string", "description": "the request sent to the supervisor (JSON)"},
            "ok": {"type": "boolean", "description": "accepted and in force (clamped fields included)"},
            "message": {"type": "string", "description": "the supervisor's message, or why it was not sent"},
            "command": {"type": "object", "description": "outcome, clamped fields (requested vs applied), refused mode, set-point in force"}
        }
    })
}

impl LiveServer {
    /// Registers the channels and starts the server (its own tokio runtime).
    pub fn start(opts: &LiveOptions, tf: Option<TfTree>, tf_hz: f64) -> Result<LiveServer, String> {
        let ctx = Context::new();
        let mut channels = Vec::with_capacity(N_CHANNELS);
        for (i, (name, schema)) in schemas().iter().enumerate() {
            channels.push(channel(&ctx, TOPICS[i], name, schema)?);
        }
        channels.push(channel(
            &ctx,
            TF_TOPIC,
            "foxglove.FrameTransforms",
            &frame_transforms_schema(),
        )?);
        let report = channel(
            &ctx,
            COMMAND_REPORT_TOPIC,
            "artemis.BridgeCommandReport",
            &command_report_schema(),
        )?;
        let robot_description_channel = match &opts.robot_description {
            Some(_) => Some(channel(
                &ctx,
                ROBOT_DESCRIPTION_TOPIC,
                "std_msgs/String",
                &robot_description_schema(),
            )?),
            None => None,
        };
        let shared = Arc::new(Shared {
            clients: Mutex::new(HashMap::new()),
            robot_description: opts.robot_description.clone(),
            robot_description_channel,
            commands: opts
                .allow_commands
                .then(|| Arc::new(CommandQueue::default())),
            refused: AtomicU64::new(0),
        });
        let mut caps = vec![Capability::Parameters];
        let mut server = ctx
            .websocket_server()
            .name(opts.name.clone())
            .bind(opts.host.clone(), opts.port)
            .message_backlog_size(opts.backlog)
            .listener(Arc::new(Listener(shared.clone())))
            .parameter_handler(Arc::new(Params(shared.clone())));
        if opts.allow_commands {
            caps.push(Capability::ClientPublish);
            server = server.supported_encodings(["json"]);
        }
        let handle = server
            .capabilities(caps)
            .start_blocking()
            .map_err(|e| format!("cannot serve on {}:{}: {e}", opts.host, opts.port))?;
        let port = handle.port();
        let now_wall = std::time::SystemTime::now()
            .duration_since(std::time::UNIX_EPOCH)
            .map(|d| d.as_nanos() as i128)
            .unwrap_or(0);
        Ok(LiveServer {
            handle: Some(handle),
            _ctx: ctx,
            channels,
            report,
            shared,
            tf,
            tf_gate: RateGate::new(tf_hz),
            base: BasePose::default(),
            json: Json::with_capacity(64 * 1024),
            due: Vec::with_capacity(16),
            wall_offset_ns: now_wall - artemis_bus::monotonic_ns() as i128,
            stats: LiveStats::default(),
            port,
        })
    }

    /// The bound port.
    pub fn port(&self) -> u16 {
        self.port
    }

    /// Connected clients.
    pub fn client_count(&self) -> usize {
        self.handle.as_ref().map_or(0, |h| h.client_count())
    }

    /// Client messages refused (bad JSON, unknown key, unconfirmed re-arm, queue full).
    pub fn refused(&self) -> u64 {
        self.shared.refused.load(Ordering::Relaxed)
    }

    /// The queue of client requests for the supervisor (None without `allow_commands`).
    pub fn commands(&self) -> Option<Arc<CommandQueue>> {
        self.shared.commands.clone()
    }

    /// Publishing counters.
    pub fn stats(&self) -> LiveStats {
        self.stats
    }

    /// A monotonic stamp on Foxglove's (wall-clock) time axis.
    pub fn wall_ns(&self, monotonic_ns: u64) -> u64 {
        (monotonic_ns as i128 + self.wall_offset_ns).max(0) as u64
    }

    /// Fills `self.due` with the sinks channel `i`'s message stamped `stamp` goes to.
    fn collect_due(&mut self, i: usize, stamp: u64) {
        self.due.clear();
        let mut clients = self.shared.lock();
        for c in clients.values_mut() {
            if c.subscribed[i]
                && let Some(s) = c.sink
                && c.gates[i].pass(stamp)
            {
                self.due.push(s);
            }
        }
    }

    fn send(&mut self, i: usize, stamp: u64) {
        let meta = PartialMetadata {
            log_time: Some(self.wall_ns(stamp)),
        };
        self.stats.encoded[i] += 1;
        for s in &self.due {
            self.channels[i].log_with_meta_to_sink(self.json.as_bytes(), meta, Some(*s));
            self.stats.frames[i] += 1;
        }
    }

    /// Sends `m` to every client subscribed to its topic whose rate lets it through. A
    /// controller status moves the base of `/tf` (the estimate); a joint state may send `/tf`.
    pub fn publish<M: LogMessage + Published>(&mut self, m: &M) {
        m.side_effects(self);
        let i = M::INDEX;
        if !self.channels[i].has_sinks() {
            return;
        }
        let stamp = m.header().stamp_ns;
        self.collect_due(i, stamp);
        if self.due.is_empty() {
            return;
        }
        encode_json(m, &mut self.json);
        self.send(i, stamp);
    }

    fn joint_state_tf(&mut self, m: &JointState) {
        if self.tf.is_none() || !self.channels[TF_INDEX].has_sinks() {
            return;
        }
        let stamp = m.header.stamp_ns;
        if !self.tf_gate.pass(stamp) {
            return;
        }
        self.collect_due(TF_INDEX, stamp);
        if self.due.is_empty() {
            return;
        }
        let wall = self.wall_ns(stamp);
        if let Some(tf) = self.tf.as_mut() {
            tf.update(&self.base, &m.q);
            tf.encode(wall, &mut self.json);
        }
        self.send(TF_INDEX, stamp);
    }

    /// Publishes what became of a client request on the report topic and as a status to every
    /// client.
    pub fn report(&self, o: &Outcome) {
        self.report.log(o.to_json().as_bytes());
        if let Some(h) = &self.handle {
            let text = o.status_text();
            h.publish_status(if o.ok {
                Status::info(text)
            } else {
                Status::warning(text)
            });
        }
    }

    /// Stops the server (closes every client connection).
    pub fn stop(&mut self) {
        if let Some(h) = self.handle.take() {
            let _ = h.stop();
        }
    }
}

impl Drop for LiveServer {
    fn drop(&mut self) {
        self.stop();
    }
}

/// Per-type work besides sending the message itself.
pub trait Published {
    /// Called by [`LiveServer::publish`] before the message is sent.
    fn side_effects(&self, _s: &mut LiveServer) {}
}

impl Published for JointState {
    fn side_effects(&self, s: &mut LiveServer) {
        s.joint_state_tf(self);
    }
}

impl Published for ControllerStatus {
    fn side_effects(&self, s: &mut LiveServer) {
        // /tf places the robot where the controller believes it is (on the robot there is no
        // ground truth); the measured joints do the rest.
        s.base = BasePose {
            position: self.base_position,
            quat: self.base_quat,
        };
    }
}

impl Published for ImuSample {}
impl Published for JointCommand {}
impl Published for SafetyStatus {}
impl Published for OperatorCommand {}
impl Published for SimGroundTruth {}
impl Published for SimPush {}

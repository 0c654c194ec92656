//! Recording a robot agent's run to MCAP, and replaying it.
//!
//! MCAP (<https://mcap.dev>) is the robotics log format Foxglove and other
//! tools open. A recording holds what one agent received and what it answered,
//! in the order it happened, so that [`replay`] can feed the same inputs
//! through the same logic ([`crate::agent::Agent`]) and compare. Every channel is
//! JSON with a JSON Schema stored in the file; chunks are LZ4-compressed. The
//! topics, for team `t` and player `p` (see `docs/recording.md`):
//!
//! | topic | schema | what |
//! |---|---|---|
//! | `/room_awareness/config` | `room_awareness.Config` | team, player, parameters (TOML), intervals; first |
//! | `/spl/team/t/robot/p/camera` | `foxglove.RawImage` | the camera image, `yuyv`, before its input |
//! | `/spl/team/t/robot/p/input` | `room_awareness.FrameInput` | the frame's state: pose, spreads, head, flags, occluders, ball |
//! | `/spl/team/t/robot/p/pose` | `foxglove.PoseInFrame` | the believed pose (frame `field`) |
//! | `/spl/team/t/robot/p/result` | `room_awareness.FrameResult` | confidences, command, trained |
//! | `/spl/team/t/robot/p/team` | `room_awareness.TeamEvent` | a message from the team server or the GameController, as received |
//! | `/spl/team/t/robot/p/model` | `room_awareness.Model` | the background model, every 10 s of frame time and at the end |
//!
//! Log times are the frames' clock (the robot's time at capture), in
//! nanoseconds; a team event carries the time of the latest frame.

use std::collections::BTreeMap;
use std::fs::File;
use std::io::BufWriter;
use std::path::{Path, PathBuf};

use anyhow::{anyhow, bail, Context};
use base64::Engine;
use protocol::{BallObservation, CommandKind, FrameInputMsg, FrameResult, Pose, Rect};
use serde::{Deserialize, Serialize};
use serde_json::json;

use crate::agent::{Agent, AgentConfig, Event};
use crate::params::RoomAwarenessParams;
use crate::pipeline::{FrameOutput, RoomAwareness};

const B64: base64::engine::GeneralPurpose = base64::engine::general_purpose::STANDARD;

/// Frame time between model snapshots in a recording, seconds.
const MODEL_EVERY_S: f64 = 10.0;

/// What came from outside the frames.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum TeamEvent {
    /// A reply to the query for the merged model (envelope bytes).
    ModelReply,
    /// The query gave nothing usable.
    NoModel,
    /// A merged-model delta (envelope bytes).
    MergedDelta,
    /// A verdict (envelope bytes).
    Verdict,
    ServerPresent,
    ServerAbsent,
    /// A GameController control packet (its UDP payload).
    GameController,
}

/// `room_awareness.Config`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ConfigRecord {
    pub team: u8,
    pub player: u8,
    pub params_toml: String,
    pub status_interval_ms: u64,
    pub model_interval_ms: u64,
}

/// `room_awareness.FrameInput`: a frame's input without the image (on the camera
/// channel just before it).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct InputRecord {
    pub time_ms: u64,
    pub tick: u64,
    pub width: u32,
    pub height: u32,
    pub pose: Pose,
    pub spread: f32,
    pub reflection_share: f32,
    pub heading_spread: f32,
    pub head_yaw: f32,
    pub head_pitch: f32,
    pub odometry_rotation: f32,
    pub torso_roll: f32,
    pub torso_pitch: f32,
    pub localization_reset: bool,
    pub fallen: bool,
    pub penalised: bool,
    pub occluders: Vec<Rect>,
    /// Absent (not null) without a ball.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub ball: Option<BallObservation>,
}

impl InputRecord {
    fn new(m: &FrameInputMsg, time_ms: u64) -> Self {
        Self {
            time_ms,
            tick: m.tick,
            width: m.width,
            height: m.height,
            pose: m.pose,
            spread: m.spread,
            reflection_share: m.reflection_share,
            heading_spread: m.heading_spread,
            head_yaw: m.head_yaw,
            head_pitch: m.head_pitch,
            odometry_rotation: m.odometry_rotation,
            torso_roll: m.torso_roll,
            torso_pitch: m.torso_pitch,
            localization_reset: m.localization_reset,
            fallen: m.fallen,
            penalised: m.penalised,
            occluders: m.occluders.clone(),
            ball: m.ball,
        }
    }

    fn message(self, yuyv: Vec<u8>) -> FrameInputMsg {
        FrameInputMsg {
            tick: self.tick,
            width: self.width,
            height: self.height,
            yuyv,
            pose: self.pose,
            spread: self.spread,
            reflection_share: self.reflection_share,
            heading_spread: self.heading_spread,
            head_yaw: self.head_yaw,
            head_pitch: self.head_pitch,
            odometry_rotation: self.odometry_rotation,
            torso_roll: self.torso_roll,
            torso_pitch: self.torso_pitch,
            localization_reset: self.localization_reset,
            fallen: self.fallen,
            penalised: self.penalised,
            occluders: self.occluders,
            ball: self.ball,
        }
    }
}

/// `room_awareness.FrameResult`.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ResultRecord {
    pub time_ms: u64,
    pub tick: u64,
    pub confidence_current: f32,
    pub confidence_mirrored: f32,
    /// Absent (not null) without a command.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub command: Option<CommandKind>,
    pub trained: bool,
    /// Where the view-direction filter puts the camera's view on the cylinder,
    /// degrees.
    pub view_centre_deg: f64,
    /// Tiles perceived in the frame.
    pub percepts: usize,
}

impl ResultRecord {
    fn result(&self) -> FrameResult {
        FrameResult {
            tick: self.tick,
            confidence_current: self.confidence_current,
            confidence_mirrored: self.confidence_mirrored,
            command: self.command,
            trained: self.trained,
        }
    }
}

/// `room_awareness.TeamEvent`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TeamRecord {
    pub time_ms: u64,
    pub event: TeamEvent,
    /// The payload as received, base64.
    pub data: String,
}

/// `room_awareness.Model`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ModelRecord {
    pub time_ms: u64,
    pub known_tiles: usize,
    /// The model file's bytes (`robot_agent::model`, format `RAWM`), base64.
    pub model: String,
}

/// Fields a message may leave out (they are then absent, never null).
const OPTIONAL_FIELDS: [&str; 2] = ["ball", "command"];

/// A channel's schema as Foxglove's JSON-schema parser takes it: one type per
/// field (no `["object", "null"]`), every enum typed, the fields every message
/// has listed as required.
fn object(title: &str, description: &str, properties: serde_json::Value) -> serde_json::Value {
    let required: Vec<&String> = properties
        .as_object()
        .map(|p| {
            p.keys()
                .filter(|k| !OPTIONAL_FIELDS.contains(&k.as_str()))
                .collect()
        })
        .unwrap_or_default();
    json!({
        "$schema": "https://json-schema.org/draft/2020-12/schema",
        "title": title,
        "description": description,
        "type": "object",
        "properties": properties,
        "required": required,
    })
}

fn timestamp() -> serde_json::Value {
    json!({"type": "object", "properties": {"sec": {"type": "integer"}, "nsec": {"type": "integer"}}})
}

/// The JSON Schema of each channel, by schema name.
pub fn schemas() -> Vec<(&'static str, serde_json::Value)> {
    let pose = json!({"type": "object", "properties": {
        "x": {"type": "number", "description": "metres, team frame (own goal at -x)"},
        "y": {"type": "number"},
        "theta": {"type": "number", "description": "radians"}}});
    vec![
        (
            "room_awareness.Config",
            object(
                "room_awareness.Config",
                "The agent's team, player and room-awareness parameters",
                json!({
                    "team": {"type": "integer"}, "player": {"type": "integer"},
                    "params_toml": {"type": "string", "description": "robot_agent print-config format"},
                    "status_interval_ms": {"type": "integer"}, "model_interval_ms": {"type": "integer"}}),
            ),
        ),
        (
            "foxglove.RawImage",
            object(
                "foxglove.RawImage",
                "The top camera's image, YUYV 4:2:2",
                json!({
                    "timestamp": timestamp(), "frame_id": {"type": "string"},
                    "width": {"type": "integer"}, "height": {"type": "integer"},
                    "encoding": {"type": "string"}, "step": {"type": "integer"},
                    "data": {"type": "string", "contentEncoding": "base64"}}),
            ),
        ),
        (
            "room_awareness.FrameInput",
            object(
                "room_awareness.FrameInput",
                "A frame's input without its image (protocol::FrameInputMsg)",
                json!({
                    "time_ms": {"type": "integer", "description": "robot clock at capture"},
                    "tick": {"type": "integer"}, "width": {"type": "integer"}, "height": {"type": "integer"},
                    "pose": pose, "spread": {"type": "number"}, "reflection_share": {"type": "number"},
                    "heading_spread": {"type": "number"}, "head_yaw": {"type": "number"},
                    "head_pitch": {"type": "number"}, "odometry_rotation": {"type": "number"},
                    "torso_roll": {"type": "number"}, "torso_pitch": {"type": "number"},
                    "localization_reset": {"type": "boolean"},
                    "fallen": {"type": "boolean"}, "penalised": {"type": "boolean"},
                    "occluders": {"type": "array", "items": {"type": "object", "properties": {
                        "u0": {"type": "integer"}, "v0": {"type": "integer"},
                        "u1": {"type": "integer"}, "v1": {"type": "integer"}}}},
                    "ball": {"type": "object", "description": "absent when the robot sees no ball", "properties": {
                        "relative": {"type": "array", "items": {"type": "number"}},
                        "field": {"type": "array", "items": {"type": "number"}},
                        "age_ms": {"type": "integer"}, "confidence": {"type": "number"}}}}),
            ),
        ),
        (
            "foxglove.PoseInFrame",
            object(
                "foxglove.PoseInFrame",
                "The believed pose on the field",
                json!({
                    "timestamp": timestamp(), "frame_id": {"type": "string"},
                    "pose": {"type": "object", "properties": {
                        "position": {"type": "object", "properties": {
                            "x": {"type": "number"}, "y": {"type": "number"}, "z": {"type": "number"}}},
                        "orientation": {"type": "object", "properties": {
                            "x": {"type": "number"}, "y": {"type": "number"},
                            "z": {"type": "number"}, "w": {"type": "number"}}}}}}),
            ),
        ),
        (
            "room_awareness.FrameResult",
            object(
                "room_awareness.FrameResult",
                "What the room awareness made of a frame",
                json!({
                    "time_ms": {"type": "integer"}, "tick": {"type": "integer"},
                    "confidence_current": {"type": "number"}, "confidence_mirrored": {"type": "number"},
                    "command": {"type": "string", "enum": ["FlipPose", "PurgeReflection", "ResetOrientation"],
                        "description": "absent when there is none"},
                    "trained": {"type": "boolean"}, "view_centre_deg": {"type": "number"},
                    "percepts": {"type": "integer"}}),
            ),
        ),
        (
            "room_awareness.TeamEvent",
            object(
                "room_awareness.TeamEvent",
                "A message from the team server or the GameController as received",
                json!({
                    "time_ms": {"type": "integer", "description": "the latest frame's time"},
                    "event": {"type": "string", "enum": ["model_reply", "no_model", "merged_delta", "verdict",
                        "server_present", "server_absent", "game_controller"]},
                    "data": {"type": "string", "contentEncoding": "base64",
                        "description": "protocol envelope (bincode) or GameController packet"}}),
            ),
        ),
        (
            "room_awareness.Model",
            object(
                "room_awareness.Model",
                "The background model",
                json!({
                    "time_ms": {"type": "integer"}, "known_tiles": {"type": "integer"},
                    "model": {"type": "string", "contentEncoding": "base64",
                        "description": "robot_agent model file (RAWM)"}}),
            ),
        ),
    ]
}

#[derive(Clone, Copy)]
enum Channel {
    Config,
    Camera,
    Input,
    Pose,
    Result,
    Team,
    Model,
}

/// Writes one agent's recording.
pub struct Recorder {
    writer: mcap::Writer<BufWriter<File>>,
    path: PathBuf,
    channels: BTreeMap<&'static str, u16>,
    sequence: u32,
    time_ms: u64,
    next_model_s: f64,
}

fn ns(time_ms: u64) -> u64 {
    time_ms.saturating_mul(1_000_000)
}

impl Recorder {
    /// Creates the file and writes the configuration.
    pub fn create(path: &Path, config: &AgentConfig) -> anyhow::Result<Self> {
        let file =
            File::create(path).with_context(|| format!("cannot create the recording {}", path.display()))?;
        let mut writer = mcap::WriteOptions::new()
            .compression(Some(mcap::Compression::Lz4))
            .profile("")
            .create(BufWriter::new(file))
            .map_err(|e| anyhow!("{}: {e}", path.display()))?;
        let (t, p) = (config.team, config.player);
        let prefix = format!("/spl/team/{t}/robot/{p}");
        let mut schema_ids = BTreeMap::new();
        for (name, schema) in schemas() {
            let id = writer
                .add_schema(name, "jsonschema", schema.to_string().as_bytes())
                .map_err(|e| anyhow!("{e}"))?;
            schema_ids.insert(name, id);
        }
        let mut channels = BTreeMap::new();
        let topics: [(&'static str, String, &str); 7] = [
            ("config", "/room_awareness/config".into(), "room_awareness.Config"),
            ("camera", format!("{prefix}/camera"), "foxglove.RawImage"),
            ("input", format!("{prefix}/input"), "room_awareness.FrameInput"),
            ("pose", format!("{prefix}/pose"), "foxglove.PoseInFrame"),
            ("result", format!("{prefix}/result"), "room_awareness.FrameResult"),
            ("team", format!("{prefix}/team"), "room_awareness.TeamEvent"),
            ("model", format!("{prefix}/model"), "room_awareness.Model"),
        ];
        for (key, topic, schema) in topics {
            let schema_id = schema_ids.get(schema).copied().unwrap_or(0);
            let id = writer
                .add_channel(schema_id, &topic, "json", &BTreeMap::new())
                .map_err(|e| anyhow!("{e}"))?;
            channels.insert(key, id);
        }
        let mut r = Self {
            writer,
            path: path.to_path_buf(),
            channels,
            sequence: 0,
            time_ms: 0,
            next_model_s: f64::NEG_INFINITY,
        };
        let c = ConfigRecord {
            team: t,
            player: p,
            params_toml: config.params.to_toml(),
            status_interval_ms: config.status_interval.as_millis() as u64,
            model_interval_ms: config.model_interval.as_millis() as u64,
        };
        r.write(Channel::Config, 0, &serde_json::to_vec(&c)?)?;
        Ok(r)
    }

    fn write(&mut self, channel: Channel, time_ms: u64, data: &[u8]) -> anyhow::Result<()> {
        let key = match channel {
            Channel::Config => "config",
            Channel::Camera => "camera",
            Channel::Input => "input",
            Channel::Pose => "pose",
            Channel::Result => "result",
            Channel::Team => "team",
            Channel::Model => "model",
        };
        let channel_id = self
            .channels
            .get(key)
            .copied()
            .ok_or_else(|| anyhow!("no channel {key}"))?;
        self.sequence = self.sequence.wrapping_add(1);
        self.writer
            .write_to_known_channel(
                &mcap::records::MessageHeader {
                    channel_id,
                    sequence: self.sequence,
                    log_time: ns(time_ms),
                    publish_time: ns(time_ms),
                },
                data,
            )
            .map_err(|e| anyhow!("{}: {e}", self.path.display()))
    }

    /// A frame as received: its image on the camera channel, the rest on the
    /// input channel, the believed pose.
    pub fn input(&mut self, msg: &FrameInputMsg, time_ms: u64) -> anyhow::Result<()> {
        self.time_ms = time_ms;
        let stamp = json!({"sec": time_ms / 1000, "nsec": (time_ms % 1000) * 1_000_000});
        let camera = json!({
            "timestamp": stamp, "frame_id": "camera_top", "width": msg.width, "height": msg.height,
            "encoding": "yuyv", "step": msg.width * 2, "data": B64.encode(&msg.yuyv),
        });
        self.write(Channel::Camera, time_ms, &serde_json::to_vec(&camera)?)?;
        self.write(
            Channel::Input,
            time_ms,
            &serde_json::to_vec(&InputRecord::new(msg, time_ms))?,
        )?;
        let half = f64::from(msg.pose.theta) * 0.5;
        let pose = json!({
            "timestamp": stamp, "frame_id": "field",
            "pose": {"position": {"x": msg.pose.x, "y": msg.pose.y, "z": 0.0},
                     "orientation": {"x": 0.0, "y": 0.0, "z": half.sin(), "w": half.cos()}},
        });
        self.write(Channel::Pose, time_ms, &serde_json::to_vec(&pose)?)
    }

    /// A frame's result; the model too when a snapshot is due.
    pub fn result(
        &mut self,
        result: &FrameResult,
        time_ms: u64,
        out: &FrameOutput,
        ra: &RoomAwareness,
    ) -> anyhow::Result<()> {
        let record = ResultRecord {
            time_ms,
            tick: result.tick,
            confidence_current: result.confidence_current,
            confidence_mirrored: result.confidence_mirrored,
            command: result.command,
            trained: result.trained,
            view_centre_deg: out.view_centre.to_degrees(),
            percepts: out.percepts,
        };
        self.write(Channel::Result, time_ms, &serde_json::to_vec(&record)?)?;
        let now = time_ms as f64 * 1e-3;
        if now >= self.next_model_s || now + MODEL_EVERY_S < self.next_model_s {
            self.next_model_s = now + MODEL_EVERY_S;
            self.model(ra)?;
        }
        Ok(())
    }

    fn model(&mut self, ra: &RoomAwareness) -> anyhow::Result<()> {
        let record = ModelRecord {
            time_ms: self.time_ms,
            known_tiles: ra.model().known_tiles(),
            model: B64.encode(ra.model().to_bytes()),
        };
        self.write(Channel::Model, self.time_ms, &serde_json::to_vec(&record)?)
    }

    /// A message from the team server or the GameController, as received.
    pub fn team_message(&mut self, event: TeamEvent, payload: &[u8]) -> anyhow::Result<()> {
        let record = TeamRecord {
            time_ms: self.time_ms,
            event,
            data: B64.encode(payload),
        };
        self.write(Channel::Team, self.time_ms, &serde_json::to_vec(&record)?)
    }

    /// The final model, then the file's index; the path.
    pub fn finish(mut self, ra: &RoomAwareness) -> anyhow::Result<PathBuf> {
        self.model(ra)?;
        self.writer
            .finish()
            .map_err(|e| anyhow!("{}: {e}", self.path.display()))?;
        Ok(self.path)
    }
}

/// What a replay gave, compared with the recording.
#[derive(Clone, Debug, Default, PartialEq, serde::Serialize)]
pub struct ReplayReport {
    pub team: u8,
    pub player: u8,
    /// Frames replayed.
    pub frames: u64,
    /// Results equal to the recorded ones (confidences bit for bit, command,
    /// trained), and different.
    pub identical: u64,
    pub different: u64,
    /// The tick of the first different result.
    pub first_different_tick: Option<u64>,
    /// Commands in the recording and in the replay.
    pub recorded_commands: u64,
    pub replayed_commands: u64,
    pub recorded_flips: u64,
    pub replayed_flips: u64,
    /// Team and GameController messages fed.
    pub team_events: u64,
    /// The replayed results, in order.
    #[serde(skip)]
    pub results: Vec<FrameResult>,
}

fn topic_kind(topic: &str) -> &str {
    topic.rsplit('/').next().unwrap_or("")
}

/// Replays a recording through the agent's logic; with `params`, those
/// parameters instead of the recorded ones.
pub fn replay(path: &Path, params: Option<&RoomAwarenessParams>) -> anyhow::Result<ReplayReport> {
    let bytes = std::fs::read(path).with_context(|| format!("cannot read {}", path.display()))?;
    replay_bytes(&bytes, params).with_context(|| format!("replaying {}", path.display()))
}

/// Longest record (or decompressed chunk) a recording may hold: a camera image
/// of 640x480 in JSON is about 0.8 MiB.
pub const MAX_RECORD_BYTES: usize = 64 << 20;

/// Calls `each(topic, data)` for every message of an MCAP file, in file order.
/// A record or chunk longer than [`MAX_RECORD_BYTES`] (as a hostile file may
/// declare) is an error, not an allocation.
pub fn for_each_message(
    bytes: &[u8],
    mut each: impl FnMut(&str, &[u8]) -> anyhow::Result<()>,
) -> anyhow::Result<()> {
    use mcap::sans_io::{LinearReadEvent, LinearReader, LinearReaderOptions};
    let mut reader = LinearReader::new_with_options(
        LinearReaderOptions::default()
            .with_record_length_limit(MAX_RECORD_BYTES)
            .with_prevalidate_chunk_crcs(true),
    );
    let mut topics: BTreeMap<u16, String> = BTreeMap::new();
    let mut pos = 0usize;
    while let Some(event) = reader.next_event() {
        match event.map_err(|e| anyhow!("not a valid MCAP file: {e}"))? {
            LinearReadEvent::ReadRequest(n) => {
                let n = n.min(bytes.len() - pos);
                if n == 0 {
                    bail!("the MCAP file ends too early (truncated?)");
                }
                reader.insert(n).copy_from_slice(&bytes[pos..pos + n]);
                reader.notify_read(n);
                pos += n;
            }
            LinearReadEvent::Record { data, opcode } => {
                match mcap::parse_record(opcode, data).map_err(|e| anyhow!("a bad MCAP record: {e}"))? {
                    mcap::records::Record::Channel(c) => {
                        topics.insert(c.id, c.topic);
                    }
                    mcap::records::Record::Message { header, data } => {
                        let topic = topics.get(&header.channel_id).ok_or_else(|| {
                            anyhow!("a message on channel {} never declared", header.channel_id)
                        })?;
                        each(topic, &data)?;
                    }
                    _ => {}
                }
            }
        }
    }
    Ok(())
}

/// [`replay`] on the file's bytes.
pub fn replay_bytes(bytes: &[u8], params: Option<&RoomAwarenessParams>) -> anyhow::Result<ReplayReport> {
    let mut agent: Option<Agent> = None;
    let mut camera: Option<Vec<u8>> = None;
    let mut report = ReplayReport::default();
    let mut recorded: Vec<FrameResult> = Vec::new();
    for_each_message(bytes, |topic, data| {
        let kind = topic_kind(topic);
        if kind == "config" {
            let c: ConfigRecord = serde_json::from_slice(data).context("the config record")?;
            let p = match params {
                Some(p) => p.clone(),
                None => RoomAwarenessParams::from_toml(&c.params_toml, "the recording's parameters")?,
            };
            let mut config = AgentConfig::new(c.team, c.player, p);
            config.status_interval = std::time::Duration::from_millis(c.status_interval_ms.max(1));
            config.model_interval = std::time::Duration::from_millis(c.model_interval_ms.max(1));
            report.team = c.team;
            report.player = c.player;
            agent = Some(Agent::new(config));
            return Ok(());
        }
        let Some(agent) = agent.as_mut() else {
            bail!("the recording does not start with its configuration");
        };
        match kind {
            "camera" => {
                let v: serde_json::Value = serde_json::from_slice(data).context("a camera record")?;
                let b64 = v
                    .get("data")
                    .and_then(|d| d.as_str())
                    .ok_or_else(|| anyhow!("a camera record without data"))?;
                camera = Some(B64.decode(b64).context("a camera record's data")?);
            }
            "input" => {
                let input: InputRecord = serde_json::from_slice(data).context("an input record")?;
                let time_ms = input.time_ms;
                let image = camera
                    .take()
                    .ok_or_else(|| anyhow!("an input without its camera image"))?;
                let frames = agent.counters().frames;
                // The same call as in the run: its effects (messages, packets)
                // go nowhere here.
                let _ = agent.handle(Event::Frame {
                    msg: input.message(image),
                    time_ms,
                });
                if let Some(r) = agent
                    .last_result()
                    .copied()
                    .filter(|_| agent.counters().frames > frames)
                {
                    report.frames += 1;
                    if r.command.is_some() {
                        report.replayed_commands += 1;
                    }
                    if r.command == Some(CommandKind::FlipPose) {
                        report.replayed_flips += 1;
                    }
                    report.results.push(r);
                }
            }
            "result" => {
                let r: ResultRecord = serde_json::from_slice(data).context("a result record")?;
                if r.command.is_some() {
                    report.recorded_commands += 1;
                }
                if r.command == Some(CommandKind::FlipPose) {
                    report.recorded_flips += 1;
                }
                recorded.push(r.result());
            }
            "team" => {
                let t: TeamRecord = serde_json::from_slice(data).context("a team record")?;
                let payload = B64.decode(&t.data).context("a team record's data")?;
                report.team_events += 1;
                let event = match t.event {
                    TeamEvent::ModelReply => Event::ModelReply(&payload),
                    TeamEvent::NoModel => Event::NoModel,
                    TeamEvent::MergedDelta => Event::MergedDelta(&payload),
                    TeamEvent::Verdict => Event::Verdict(&payload),
                    TeamEvent::ServerPresent => Event::ServerPresence(true),
                    TeamEvent::ServerAbsent => Event::ServerPresence(false),
                    TeamEvent::GameController => Event::GameController {
                        packet: &payload,
                        from: None,
                    },
                };
                let _ = agent.handle(event);
            }
            _ => {}
        }
        Ok(())
    })?;
    for (i, r) in report.results.iter().enumerate() {
        if recorded.get(i) == Some(r) {
            report.identical += 1;
        } else {
            report.different += 1;
            if report.first_different_tick.is_none() {
                report.first_different_tick = Some(r.tick);
            }
        }
    }
    Ok(report)
}

#[cfg(test)]
mod tests {
    use super::*;
    use protocol::{Body, Envelope, Verdict};

    fn frame(k: u64) -> FrameInputMsg {
        let (w, h) = (64u32, 48u32);
        let yuyv: Vec<u8> = (0..w * h * 2)
            .map(|i| ((i as u64 * 7 + k * 13) % 251) as u8)
            .collect();
        FrameInputMsg {
            tick: k + 1,
            width: w,
            height: h,
            yuyv,
            pose: Pose {
                x: -3.0,
                y: -3.5,
                theta: 1.5,
            },
            spread: 0.1,
            reflection_share: 0.0,
            heading_spread: 0.05,
            head_yaw: (k as f32 * 0.1).sin(),
            head_pitch: 0.1,
            odometry_rotation: 0.0,
            torso_roll: 0.0,
            torso_pitch: 0.0,
            localization_reset: false,
            fallen: false,
            penalised: false,
            occluders: vec![Rect {
                u0: 1,
                v0: 2,
                u1: 10,
                v1: 20,
            }],
            ball: None,
        }
    }

    /// Runs an agent on frames and a verdict as the node does, recording.
    fn record_run(path: &Path, config: &AgentConfig) -> Vec<FrameResult> {
        let mut recorder = Recorder::create(path, config).unwrap();
        let mut agent = Agent::new(config.clone());
        let mut results = Vec::new();
        for k in 0..30u64 {
            let msg = frame(k);
            let time_ms = 1000 + k * 100;
            recorder.input(&msg, time_ms).unwrap();
            if let Some(r) = crate::agent::frame_result(&agent.handle(Event::Frame { msg, time_ms })) {
                recorder
                    .result(&r, time_ms, agent.last_output(), agent.room_awareness())
                    .unwrap();
                results.push(r);
            }
            if k == 10 {
                let verdict = Envelope::new(
                    config.team,
                    0,
                    1,
                    Body::Verdict(Verdict {
                        player: config.player,
                        ball: protocol::BallCheck::Unknown,
                        model_mirrored: false,
                        mirrored_support: 0.7,
                        ball_time_ms: 1500,
                    }),
                );
                let bytes = protocol::encode(&verdict).unwrap();
                recorder.team_message(TeamEvent::Verdict, &bytes).unwrap();
                let _ = agent.handle(Event::Verdict(&bytes));
            }
        }
        recorder.finish(agent.room_awareness()).unwrap();
        results
    }

    #[test]
    fn a_recording_replays_through_the_agent_to_the_same_result_for_every_frame() {
        let path = std::env::temp_dir().join(format!("ra-record-{}.mcap", std::process::id()));
        let config = AgentConfig::new(3, 4, RoomAwarenessParams::default());
        let results = record_run(&path, &config);
        let report = replay(&path, None).unwrap();
        assert_eq!((report.team, report.player), (3, 4));
        assert_eq!(report.frames, 30);
        assert_eq!(report.identical, 30, "{report:?}");
        assert_eq!(report.different, 0);
        assert_eq!(report.team_events, 1);
        assert_eq!(report.results, results);
        // Other parameters give other results, and the replay says where.
        let mut other = RoomAwarenessParams::default();
        other.filter.particles = 40;
        other.filter.seed ^= 0x5eed;
        let tuned = replay(&path, Some(&other)).unwrap();
        assert_eq!(tuned.frames, 30);
        assert!(tuned.different > 0, "{tuned:?}");
        assert!(tuned.first_different_tick.is_some());
        std::fs::remove_file(path).ok();
    }

    #[test]
    fn a_recording_names_a_schema_for_every_channel_and_the_camera_is_a_foxglove_raw_image() {
        let path = std::env::temp_dir().join(format!("ra-record-schemas-{}.mcap", std::process::id()));
        let config = AgentConfig::new(3, 4, RoomAwarenessParams::default());
        record_run(&path, &config);
        let bytes = std::fs::read(&path).unwrap();
        let mut topics = BTreeMap::new();
        for m in mcap::MessageStream::new(&bytes).unwrap() {
            let m = m.unwrap();
            let schema = m.channel.schema.as_ref().expect("a schema");
            assert_eq!(schema.encoding, "jsonschema");
            assert_eq!(m.channel.message_encoding, "json");
            let _: serde_json::Value = serde_json::from_slice(&schema.data).unwrap();
            let v: serde_json::Value = serde_json::from_slice(&m.data).unwrap();
            if m.channel.topic.ends_with("/camera") {
                assert_eq!(schema.name, "foxglove.RawImage");
                assert_eq!(v["encoding"], "yuyv");
                assert_eq!(v["step"], 128);
            }
            *topics.entry(m.channel.topic.clone()).or_insert(0u32) += 1;
        }
        assert_eq!(topics["/room_awareness/config"], 1);
        assert_eq!(topics["/spl/team/3/robot/4/camera"], 30);
        assert_eq!(topics.len(), 7, "{topics:?}");
        assert_eq!(topics["/spl/team/3/robot/4/input"], 30);
        assert_eq!(topics["/spl/team/3/robot/4/pose"], 30);
        assert_eq!(topics["/spl/team/3/robot/4/result"], 30);
        assert_eq!(topics["/spl/team/3/robot/4/team"], 1);
        // At the start and at the end.
        assert_eq!(topics["/spl/team/3/robot/4/model"], 2);
        std::fs::remove_file(path).ok();
    }

    /// What Foxglove Studio's JSON-schema parser refuses, anywhere in `schema`.
    fn unparsable(schema: &serde_json::Value, at: &str, found: &mut Vec<String>) {
        match schema {
            serde_json::Value::Object(map) => {
                if map.get("type").is_some_and(|t| !t.is_string()) {
                    found.push(format!("{at}: a type that is not one string"));
                }
                if let Some(e) = map.get("enum") {
                    if !map.get("type").is_some_and(|t| t.is_string()) {
                        found.push(format!("{at}: an enum without a type"));
                    }
                    if e.as_array().is_some_and(|v| v.iter().any(|x| x.is_null())) {
                        found.push(format!("{at}: null in an enum"));
                    }
                }
                if let Some(props) = map.get("properties").and_then(|p| p.as_object()) {
                    if let Some(req) = map.get("required").and_then(|r| r.as_array()) {
                        for r in req {
                            if !r.as_str().is_some_and(|k| props.contains_key(k)) {
                                found.push(format!("{at}: required {r} is no property"));
                            }
                        }
                    }
                }
                for (k, v) in map {
                    unparsable(v, &format!("{at}/{k}"), found);
                }
            }
            serde_json::Value::Array(items) => {
                for (i, v) in items.iter().enumerate() {
                    unparsable(v, &format!("{at}/{i}"), found);
                }
            }
            _ => {}
        }
    }

    fn has_null(v: &serde_json::Value) -> bool {
        match v {
            serde_json::Value::Null => true,
            serde_json::Value::Object(m) => m.values().any(has_null),
            serde_json::Value::Array(a) => a.iter().any(has_null),
            _ => false,
        }
    }

    #[test]
    fn every_channels_schema_is_one_foxglove_parses_and_every_message_has_its_required_fields_and_no_null() {
        let mut found = Vec::new();
        for (name, schema) in schemas() {
            unparsable(&schema, name, &mut found);
            assert!(
                schema["required"].as_array().is_some_and(|r| !r.is_empty()),
                "{name}"
            );
        }
        assert!(found.is_empty(), "{found:#?}");
        // The messages of a run (with and without a ball and a command).
        let path = std::env::temp_dir().join(format!("ra-record-foxglove-{}.mcap", std::process::id()));
        let config = AgentConfig::new(3, 4, RoomAwarenessParams::default());
        record_run(&path, &config);
        let bytes = std::fs::read(&path).unwrap();
        let mut checked = 0;
        for m in mcap::MessageStream::new(&bytes).unwrap() {
            let m = m.unwrap();
            let schema: serde_json::Value =
                serde_json::from_slice(&m.channel.schema.as_ref().expect("a schema").data).unwrap();
            let v: serde_json::Value = serde_json::from_slice(&m.data).unwrap();
            assert!(!has_null(&v), "{}: a null in {v}", m.channel.topic);
            for r in schema["required"].as_array().unwrap() {
                let r = r.as_str().unwrap();
                assert!(v.get(r).is_some(), "{}: no {r} in {v}", m.channel.topic);
            }
            checked += 1;
        }
        assert!(checked > 100, "{checked} messages");
        std::fs::remove_file(path).ok();
    }
}

//! Writing one agent's recording ([`Recorder`]).

use std::collections::BTreeMap;
use std::fs::File;
use std::io::BufWriter;
use std::path::{Path, PathBuf};

use anyhow::{anyhow, Context};
use base64::Engine;
use protocol::{FrameInputMsg, FrameResult};
use serde_json::json;

use super::records::*;
use super::{schemas, B64};
use crate::agent::AgentConfig;
use crate::pipeline::{FrameOutput, RoomAwareness};

/// Frame time between model snapshots in a recording, seconds.
const MODEL_EVERY_S: f64 = 10.0;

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
    /// The robot's wall clock minus its frames' clock, ms, once known
    /// ([`Recorder::set_wall_clock`]): log times are then dates.
    wall_offset_ms: Option<u64>,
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
            wall_offset_ms: None,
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

    /// The robot's wall clock (`wall_ms`, as its messages carry it) at frame
    /// time `time_ms`: from the first call on, every log time is the frame's
    /// time on the robot's wall clock (a date in Foxglove, not 1970), shifted
    /// by the same offset so that they keep the frames' order and spacing. The
    /// records' own `time_ms` stay on the frames' clock.
    pub fn set_wall_clock(&mut self, time_ms: u64, wall_ms: u64) {
        if self.wall_offset_ms.is_none() && wall_ms >= time_ms {
            self.wall_offset_ms = Some(wall_ms - time_ms);
        }
    }

    /// A frame time as a log time, ns.
    fn log_ns(&self, time_ms: u64) -> u64 {
        ns(time_ms.saturating_add(self.wall_offset_ms.unwrap_or(0)))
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
        let log_time = self.log_ns(time_ms);
        self.writer
            .write_to_known_channel(
                &mcap::records::MessageHeader {
                    channel_id,
                    sequence: self.sequence,
                    log_time,
                    publish_time: log_time,
                },
                data,
            )
            .map_err(|e| anyhow!("{}: {e}", self.path.display()))
    }

    /// A frame as received: its image on the camera channel, the rest on the
    /// input channel, the believed pose.
    pub fn input(&mut self, msg: &FrameInputMsg, time_ms: u64) -> anyhow::Result<()> {
        self.time_ms = time_ms;
        let at = self.log_ns(time_ms);
        let stamp = json!({"sec": at / 1_000_000_000, "nsec": at % 1_000_000_000});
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

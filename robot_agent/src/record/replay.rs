//! A recording through the agent's logic again, compared frame by frame.

use std::path::Path;

use anyhow::{anyhow, bail, Context};
use base64::Engine;
use protocol::{CommandKind, FrameResult};

use super::records::*;
use super::{for_each_message, ImageFormat, B64};
use crate::agent::{Agent, AgentConfig, Event};
use crate::params::RoomAwarenessParams;

/// What a replay gave, compared with the recording.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct ReplayReport {
    pub team: u8,
    pub player: u8,
    /// What the recording kept of the camera (`raw`, `jpeg`, `none`) and of
    /// which frames (every n-th).
    pub images: ImageFormat,
    pub image_every: u32,
    /// Whether the results were recomputed: only with an image for every
    /// frame. On JPEG pixels they are recomputed on lossy images and need not
    /// be identical; without images (or with every n-th) the team's and the
    /// GameController's messages are fed again and the recorded results
    /// reported.
    pub recomputed: bool,
    /// Frames in the recording.
    pub recorded_frames: u64,
    /// Frames replayed through the room awareness.
    pub frames: u64,
    /// Results equal to the recorded ones (confidences bit for bit, command,
    /// trained), and different.
    pub identical: u64,
    pub different: u64,
    /// The tick of the first different result.
    pub first_different_tick: Option<u64>,
    /// Whether the model the replay learned is the recording's last model
    /// snapshot, byte for byte (`None`: not recomputed, or no snapshot).
    pub final_model_identical: Option<bool>,
    /// Commands in the recording and in the replay.
    pub recorded_commands: u64,
    pub replayed_commands: u64,
    pub recorded_flips: u64,
    pub replayed_flips: u64,
    /// Team and GameController messages fed.
    pub team_events: u64,
    /// GameController packets the agent used and ignored in the replay.
    pub gamecontroller_packets: u64,
    pub gamecontroller_ignored: u64,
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

/// [`replay`] on the file's bytes.
pub fn replay_bytes(bytes: &[u8], params: Option<&RoomAwarenessParams>) -> anyhow::Result<ReplayReport> {
    let mut agent: Option<Agent> = None;
    let mut camera: Option<Vec<u8>> = None;
    let mut report = ReplayReport {
        team: 0,
        player: 0,
        images: ImageFormat::Raw,
        image_every: 1,
        recomputed: true,
        recorded_frames: 0,
        frames: 0,
        identical: 0,
        different: 0,
        first_different_tick: None,
        final_model_identical: None,
        recorded_commands: 0,
        replayed_commands: 0,
        recorded_flips: 0,
        replayed_flips: 0,
        team_events: 0,
        gamecontroller_packets: 0,
        gamecontroller_ignored: 0,
        results: Vec::new(),
    };
    let mut recorded: Vec<FrameResult> = Vec::new();
    let mut last_model: Option<String> = None;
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
            report.images = c.images;
            report.image_every = c.image_every.max(1);
            report.recomputed = c.images != ImageFormat::None && c.image_every <= 1;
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
                let bytes = B64.decode(b64).context("a camera record's data")?;
                camera = Some(match v.get("format").and_then(|f| f.as_str()) {
                    None => bytes,
                    Some("jpeg") => {
                        crate::image_files::decode_image(&bytes, "a camera record's JPEG")
                            .context("a camera record")?
                            .data
                    }
                    Some(other) => bail!("a camera record in format {other:?}"),
                });
            }
            "input" => {
                let input: InputRecord = serde_json::from_slice(data).context("an input record")?;
                report.recorded_frames += 1;
                if !report.recomputed {
                    camera = None;
                    return Ok(());
                }
                let time_ms = input.time_ms;
                let wall_ms = if input.wall_ms == 0 {
                    time_ms
                } else {
                    input.wall_ms
                };
                let image = camera
                    .take()
                    .ok_or_else(|| anyhow!("an input without its camera image"))?;
                let frames = agent.counters().frames;
                // The same call as in the run: its effects (messages, packets)
                // go nowhere here.
                let _ = agent.handle(Event::Frame {
                    msg: input.message(image),
                    time_ms,
                    wall_ms,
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
            "model" => {
                let m: ModelRecord = serde_json::from_slice(data).context("a model record")?;
                last_model = Some(m.model);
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
                    TeamEvent::TeamPart => Event::TeamPart(&payload),
                };
                let _ = agent.handle(event);
                report.gamecontroller_packets = agent.counters().gamecontroller_packets;
                report.gamecontroller_ignored = agent.counters().gamecontroller_ignored;
            }
            _ => {}
        }
        Ok(())
    })?;
    if !report.recomputed {
        report.results = recorded;
        return Ok(report);
    }
    if let (Some(agent), Some(model)) = (agent.as_ref(), last_model) {
        report.final_model_identical = Some(B64.encode(agent.room_awareness().model().to_bytes()) == model);
    }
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

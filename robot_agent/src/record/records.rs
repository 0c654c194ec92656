//! What each channel of a recording holds.

use protocol::{BallObservation, CommandKind, FrameInputMsg, FrameResult, Pose, Rect};
use serde::{Deserialize, Serialize};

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
    /// Match mode: a teammate's team-message part.
    TeamPart,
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
    /// What the camera channel holds: `raw`, `jpeg` or `none` (recordings
    /// before this field: `raw`).
    #[serde(default = "raw_images")]
    pub images: super::ImageFormat,
    /// The image of every n-th frame only (1: every frame).
    #[serde(default = "every_frame")]
    pub image_every: u32,
}

fn raw_images() -> super::ImageFormat {
    super::ImageFormat::Raw
}

fn every_frame() -> u32 {
    1
}

/// `room_awareness.FrameInput`: a frame's input without the image (on the camera
/// channel just before it).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct InputRecord {
    pub time_ms: u64,
    /// The robot's wall clock at the frame, ms (recordings before this field:
    /// absent, taken as `time_ms`).
    #[serde(default)]
    pub wall_ms: u64,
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
    pub(super) fn new(m: &FrameInputMsg, time_ms: u64, wall_ms: u64) -> Self {
        Self {
            time_ms,
            wall_ms,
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

    pub(super) fn message(self, yuyv: Vec<u8>) -> FrameInputMsg {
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
    /// The glance asked for (active gaze); absent without one.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub look_at: Option<protocol::LookAtRequest>,
}

impl ResultRecord {
    pub(super) fn result(&self) -> FrameResult {
        FrameResult {
            tick: self.tick,
            confidence_current: self.confidence_current,
            confidence_mirrored: self.confidence_mirrored,
            command: self.command,
            trained: self.trained,
            look_at: self.look_at,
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

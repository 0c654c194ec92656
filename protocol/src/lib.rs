//! Messages and key expressions of the team service, shared by `robot_agent`,
//! `team_server` and `sim_team`.
//!
//! Every message travels in an [`Envelope`]: magic, format version, team number,
//! player number, sequence number, the sender's own time and its wall clock,
//! then one [`Body`]; [`auth`] signs it with the sender's key and checks that it
//! is new. Encoded with
//! bincode 2 (standard configuration); [`decode`] reads under a size limit and
//! validates everything (finite numbers, indices and sizes in range, the expected
//! team), so a hostile or broken packet is a typed [`ProtocolError`], never a panic
//! or an unbounded allocation. Key expressions are in [`keys`].

pub mod auth;
pub mod crosscheck;
pub mod gamecontroller;
pub mod keys;
#[cfg(feature = "net")]
pub mod logging;
pub mod model_wire;
#[cfg(feature = "net")]
pub mod net;
pub mod provenance;
pub mod team_part;
#[cfg(any(test, feature = "testkit"))]
pub mod testkit;

use serde::{Deserialize, Serialize};
use thiserror::Error;

/// The first bytes of every message.
pub const MAGIC: [u8; 2] = *b"RA";
/// The format this build writes and reads.
pub const FORMAT_VERSION: u8 = 5;
/// Largest encoded message accepted (a 640x480 camera frame and some).
pub const MAX_MESSAGE_BYTES: usize = 1 << 20;
/// Largest player number (SPL: five players and substitutes).
pub const MAX_PLAYER: u8 = 20;
/// Histogram bins per tile (the paper's Fig. 3): the room awareness's own.
pub use room_awareness::histogram::BINS;
/// Most tiles a model may have.
pub const MAX_TILES: usize = 4096;
/// Largest image side of a camera frame.
pub const MAX_IMAGE_SIDE: u32 = 1280;
/// The SPL limit for a team message during a match, bytes.
pub const SPL_MESSAGE_LIMIT: usize = 128;

/// A pose in the team's field frame (own goal at −x), metres and radians.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Pose {
    pub x: f32,
    pub y: f32,
    pub theta: f32,
}

/// A robot's state, published at the status rate.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct RobotStatus {
    /// The self-localization's estimate and its position spread, metres.
    pub pose: Pose,
    pub spread: f32,
    /// Room-awareness confidence in the current and in the mirrored pose.
    pub confidence_current: f32,
    pub confidence_mirrored: f32,
    pub fallen: bool,
    pub penalised: bool,
    /// Version of the robot's background model (number of learning steps).
    pub model_version: u32,
    /// The pose is in doubt: since a fall, a penalty, a reset or a flip, until
    /// the robot's room confirms it or the team finds a ball it saw since then
    /// where its teammates see it. Such a robot's ball does not call its
    /// teammates mirrored (see [`crosscheck::CrossCheckParams::witnesses_confirmed`]).
    pub pose_in_doubt: bool,
}

/// A ball seen by a robot.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct BallObservation {
    /// Relative to the robot, metres.
    pub relative: [f32; 2],
    /// In the team's field frame per the robot's pose, metres.
    pub field: [f32; 2],
    /// Time since it was seen, milliseconds.
    pub age_ms: u32,
    /// Detection confidence in [0, 1].
    pub confidence: f32,
}

/// One tile's statistics (the paper's eqs. 1 and 2). In a delta, count 0 says the
/// sender no longer knows the tile (its model was replaced).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct TileUpdate {
    pub index: u16,
    pub count: u32,
    pub mean: [f32; BINS],
    pub variance: [f32; BINS],
}

/// The tile geometry a model is learned on (the `[tiles]` parameters).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Geometry {
    pub radius: f32,
    pub bottom: f32,
    pub top: f32,
    pub rows: u16,
    pub columns: u16,
    /// The hall's walls the facets lie on (half their length and width,
    /// metres); `None`: the cylinder of `radius`.
    pub walls: Option<[f32; 2]>,
}

impl Geometry {
    pub fn tiles(&self) -> usize {
        usize::from(self.rows) * usize::from(self.columns)
    }
}

/// Tiles changed since the last delta.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ModelDelta {
    pub geometry: Geometry,
    /// The sender's model version after these changes.
    pub version: u32,
    /// The carpet colour the model is kept in (photometric reference).
    pub carpet: Option<[f32; 3]>,
    pub tiles: Vec<TileUpdate>,
}

/// A whole model (the merged one, as the server's queryable answers).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ModelSnapshot {
    pub geometry: Geometry,
    pub version: u32,
    pub carpet: Option<[f32; 3]>,
    /// Every tile learned at least once.
    pub tiles: Vec<TileUpdate>,
}

/// The team's fused ball.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct TeamBall {
    pub field: [f32; 2],
    /// Robots that contributed.
    pub supporters: u8,
}

/// What a ball comparison says.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub enum BallCheck {
    /// Too little to say (ball near the centre, too few teammates, no ball).
    Unknown,
    /// The robot's ball agrees with the team ball.
    Agrees,
    /// The robot's ball agrees with the mirrored team ball: the robot is mirrored.
    Mirrored,
    /// Neither.
    Disagrees,
}

/// The server's cross-check of one robot.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Verdict {
    pub player: u8,
    pub ball: BallCheck,
    /// The robot's model contributions match the merged model better when turned
    /// by half a circle: it learned while mirrored. Its contributions are rejected.
    pub model_mirrored: bool,
    /// Support for the robot being mirrored, in [0, 1] (0: none).
    pub mirrored_support: f32,
    /// The robot's own time (its envelope's `time_ms`) of the ball this verdict
    /// judged, 0 without one: a robot whose pose jumped since then ignores the
    /// ball part of the verdict.
    pub ball_time_ms: u64,
}

/// A command a robot's room awareness sent to its self-localization.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub enum CommandKind {
    FlipPose,
    PurgeReflection,
    ResetOrientation,
}

impl From<room_awareness::controller::Command> for CommandKind {
    fn from(c: room_awareness::controller::Command) -> Self {
        use room_awareness::controller::Command;
        match c {
            Command::FlipPose => Self::FlipPose,
            Command::PurgeReflection => Self::PurgeReflection,
            Command::ResetOrientation => Self::ResetOrientation,
        }
    }
}

impl From<CommandKind> for room_awareness::controller::Command {
    fn from(c: CommandKind) -> Self {
        match c {
            CommandKind::FlipPose => Self::FlipPose,
            CommandKind::PurgeReflection => Self::PurgeReflection,
            CommandKind::ResetOrientation => Self::ResetOrientation,
        }
    }
}

#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct CommandRecord {
    pub command: CommandKind,
    pub confidence_current: f32,
    pub confidence_mirrored: f32,
}

/// An image region hidden by something in front of the background, pixels,
/// half-open.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct Rect {
    pub u0: u32,
    pub v0: u32,
    pub u1: u32,
    pub v1: u32,
}

impl From<room_awareness::histogram::PixelRect> for Rect {
    fn from(r: room_awareness::histogram::PixelRect) -> Self {
        Self {
            u0: r.u0,
            v0: r.v0,
            u1: r.u1,
            v1: r.v1,
        }
    }
}

impl From<Rect> for room_awareness::histogram::PixelRect {
    fn from(r: Rect) -> Self {
        Self {
            u0: r.u0,
            v0: r.v0,
            u1: r.u1,
            v1: r.v1,
        }
    }
}

/// One camera frame with what the robot's own software knows at its time: the
/// input of the room awareness. The envelope's `time_ms` is the robot's clock at
/// the frame's capture; the agent runs on that clock (a lock-step simulation's
/// time, or the robot's).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct FrameInputMsg {
    /// Tick of the lock-step simulation (0 outside one).
    pub tick: u64,
    pub width: u32,
    pub height: u32,
    /// YUYV 4:2:2, `width * height * 2` bytes.
    #[serde(with = "serde_bytes_compat")]
    pub yuyv: Vec<u8>,
    pub pose: Pose,
    pub spread: f32,
    pub reflection_share: f32,
    /// Circular standard deviation of the self-localization's headings, radians.
    pub heading_spread: f32,
    pub head_yaw: f32,
    pub head_pitch: f32,
    /// Body rotation since the previous frame from odometry, radians.
    pub odometry_rotation: f32,
    /// The torso's roll and pitch from the inertial unit, radians.
    pub torso_roll: f32,
    pub torso_pitch: f32,
    /// The self-localization was set or reset since the previous frame (not by
    /// a room-awareness command): start, placement, kidnap, return from a penalty.
    pub localization_reset: bool,
    pub fallen: bool,
    pub penalised: bool,
    pub occluders: Vec<Rect>,
    /// The ball, if the robot sees it.
    pub ball: Option<BallObservation>,
}

impl FrameInputMsg {
    /// The frame of a robot standing upright and well localised at `pose`, head
    /// pitched `head_pitch` down, nothing else going on (no ball, no occluders,
    /// not fallen or penalised); set the other fields with struct update syntax.
    pub fn standing(tick: u64, width: u32, height: u32, yuyv: Vec<u8>, pose: Pose, head_pitch: f32) -> Self {
        Self {
            tick,
            width,
            height,
            yuyv,
            pose,
            spread: 0.1,
            reflection_share: 0.0,
            heading_spread: 0.05,
            head_yaw: 0.0,
            head_pitch,
            odometry_rotation: 0.0,
            torso_roll: 0.0,
            torso_pitch: 0.0,
            localization_reset: false,
            fallen: false,
            penalised: false,
            occluders: Vec::new(),
            ball: None,
        }
    }
}

/// What one input frame gave.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct FrameResult {
    pub tick: u64,
    pub confidence_current: f32,
    pub confidence_mirrored: f32,
    pub command: Option<CommandKind>,
    pub trained: bool,
    /// A glance the robot's behaviour is asked for (active gaze), if any.
    pub look_at: Option<LookAtRequest>,
}

/// A glance the room awareness asks the robot's behaviour for, between its
/// looks at the ball: the head to these joint angles (radians; yaw left
/// positive, pitch down positive) for `hold_s` seconds.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct LookAtRequest {
    pub yaw: f32,
    pub pitch: f32,
    pub hold_s: f32,
}

/// The status and ball in the SPL message budget: pose in centimetres and
/// centiradians, confidences in 1/255.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct CompactStatus {
    pub x_cm: i16,
    pub y_cm: i16,
    pub theta_crad: i16,
    pub spread_cm: u16,
    pub confidence_current: u8,
    pub confidence_mirrored: u8,
    /// Bit 0 fallen, bit 1 penalised, bit 2 ball seen, bit 3 pose in doubt.
    pub flags: u8,
    pub ball_x_cm: i16,
    pub ball_y_cm: i16,
    pub ball_age_ds: u8,
}

/// Every kind of message.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub enum Body {
    Status(RobotStatus),
    Ball(BallObservation),
    ModelDelta(ModelDelta),
    ModelSnapshot(ModelSnapshot),
    TeamBall(TeamBall),
    Verdict(Verdict),
    Command(CommandRecord),
    FrameInput(FrameInputMsg),
    FrameResult(FrameResult),
    Compact(CompactStatus),
}

/// A message with its header.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Envelope {
    pub magic: [u8; 2],
    pub version: u8,
    pub team: u8,
    /// 1 to [`MAX_PLAYER`]; 0 for the team server.
    pub player: u8,
    /// Grows with every message of a sender, across its restarts
    /// ([`auth::Sealer`]); a receiver accepts each number once.
    pub sequence: u64,
    /// The sender's own clock, milliseconds (a robot's: the frames' clock).
    pub time_ms: u64,
    /// The sender's wall clock, milliseconds since 1970: a receiver refuses a
    /// message too far from its own ([`auth::Opener`]).
    pub wall_ms: u64,
    pub body: Body,
}

impl Envelope {
    /// A message with sequence number and wall clock 0 ([`auth::Sealer::seal`]
    /// sets both).
    pub fn new(team: u8, player: u8, time_ms: u64, body: Body) -> Self {
        Self {
            magic: MAGIC,
            version: FORMAT_VERSION,
            team,
            player,
            sequence: 0,
            time_ms,
            wall_ms: 0,
            body,
        }
    }
}

/// Why a message was refused.
#[derive(Debug, Error, PartialEq)]
pub enum ProtocolError {
    #[error("message of {0} bytes exceeds the limit of {MAX_MESSAGE_BYTES}")]
    TooLarge(usize),
    #[error("cannot encode: {0}")]
    Encode(String),
    #[error("cannot decode: {0}")]
    Decode(String),
    #[error("{0} trailing bytes after the message")]
    Trailing(usize),
    #[error("bad magic {0:?}")]
    BadMagic([u8; 2]),
    #[error("format version {found} (this build reads {FORMAT_VERSION})")]
    UnsupportedVersion { found: u8 },
    #[error("message of team {found}, expected {expected}")]
    WrongTeam { found: u8, expected: u8 },
    #[error("player number {0} out of range 0..={MAX_PLAYER}")]
    BadPlayer(u8),
    #[error("invalid {0}")]
    Invalid(String),
}

fn config() -> impl bincode::config::Config {
    bincode::config::standard().with_limit::<MAX_MESSAGE_BYTES>()
}

/// Encodes a message; one larger than [`MAX_MESSAGE_BYTES`] is an error.
pub fn encode(envelope: &Envelope) -> Result<Vec<u8>, ProtocolError> {
    let bytes = bincode::serde::encode_to_vec(envelope, config())
        .map_err(|e| ProtocolError::Encode(e.to_string()))?;
    if bytes.len() > MAX_MESSAGE_BYTES {
        return Err(ProtocolError::TooLarge(bytes.len()));
    }
    Ok(bytes)
}

/// Decodes and validates a message of team `team`.
pub fn decode(bytes: &[u8], team: u8) -> Result<Envelope, ProtocolError> {
    if bytes.len() > MAX_MESSAGE_BYTES {
        return Err(ProtocolError::TooLarge(bytes.len()));
    }
    // Check the header before decoding the body, so a message of another format
    // version is reported as such.
    if bytes.len() >= 3 {
        if bytes[..2] != MAGIC {
            return Err(ProtocolError::BadMagic([bytes[0], bytes[1]]));
        }
        if bytes[2] != FORMAT_VERSION {
            return Err(ProtocolError::UnsupportedVersion { found: bytes[2] });
        }
    }
    let (envelope, used): (Envelope, usize) = bincode::serde::decode_from_slice(bytes, config())
        .map_err(|e| ProtocolError::Decode(e.to_string()))?;
    if used != bytes.len() {
        return Err(ProtocolError::Trailing(bytes.len() - used));
    }
    if envelope.team != team {
        return Err(ProtocolError::WrongTeam {
            found: envelope.team,
            expected: team,
        });
    }
    if envelope.player > MAX_PLAYER {
        return Err(ProtocolError::BadPlayer(envelope.player));
    }
    validate(&envelope.body)?;
    Ok(envelope)
}

fn invalid(what: &str) -> ProtocolError {
    ProtocolError::Invalid(what.to_string())
}

fn finite_in(v: f32, lo: f32, hi: f32) -> bool {
    v.is_finite() && (lo..=hi).contains(&v)
}

fn check_pose(p: &Pose) -> Result<(), ProtocolError> {
    let ok = finite_in(p.x, -20.0, 20.0) && finite_in(p.y, -20.0, 20.0) && finite_in(p.theta, -7.0, 7.0);
    ok.then_some(()).ok_or_else(|| invalid("pose"))
}

fn check_unit(v: f32, what: &str) -> Result<(), ProtocolError> {
    finite_in(v, 0.0, 1.0).then_some(()).ok_or_else(|| invalid(what))
}

fn check_ball(b: &BallObservation) -> Result<(), ProtocolError> {
    let ok = b
        .relative
        .iter()
        .chain(&b.field)
        .all(|v| finite_in(*v, -30.0, 30.0));
    ok.then_some(()).ok_or_else(|| invalid("ball position"))?;
    check_unit(b.confidence, "ball confidence")
}

/// Checks a model's geometry, carpet and tiles; `forgotten_ok`: a tile may have
/// count 0 (a delta saying the sender no longer knows it).
fn check_tiles(
    g: &Geometry,
    carpet: &Option<[f32; 3]>,
    tiles: &[TileUpdate],
    forgotten_ok: bool,
) -> Result<(), ProtocolError> {
    let geometry_ok = finite_in(g.radius, 1.0, 100.0)
        && finite_in(g.bottom, -10.0, 100.0)
        && finite_in(g.top, g.bottom, 100.0)
        && g.top > g.bottom
        && g.rows >= 1
        && g.columns >= 2
        && g.columns % 2 == 0
        && g.tiles() <= MAX_TILES
        && g.walls
            .is_none_or(|w| w.iter().all(|v| finite_in(*v, 1.0, 100.0)));
    geometry_ok
        .then_some(())
        .ok_or_else(|| invalid("tile geometry"))?;
    if let Some(c) = carpet {
        if !c.iter().all(|v| finite_in(*v, 0.0, 255.0)) {
            return Err(invalid("carpet colour"));
        }
    }
    if tiles.len() > g.tiles() {
        return Err(invalid("more tiles than the geometry has"));
    }
    for t in tiles {
        if usize::from(t.index) >= g.tiles() {
            return Err(invalid("tile index"));
        }
        if t.count == 0 && !forgotten_ok {
            return Err(invalid("tile count 0"));
        }
        let ok = t.mean.iter().all(|v| finite_in(*v, 0.0, 1.0001))
            && t.variance.iter().all(|v| finite_in(*v, 0.0, 1.0));
        ok.then_some(()).ok_or_else(|| invalid("tile statistics"))?;
    }
    Ok(())
}

/// Checks a message body's numbers, indices and sizes.
pub fn validate(body: &Body) -> Result<(), ProtocolError> {
    match body {
        Body::Status(s) => {
            check_pose(&s.pose)?;
            finite_in(s.spread, 0.0, 100.0)
                .then_some(())
                .ok_or_else(|| invalid("spread"))?;
            check_unit(s.confidence_current, "confidence")?;
            check_unit(s.confidence_mirrored, "confidence")
        }
        Body::Ball(b) => check_ball(b),
        Body::ModelDelta(d) => check_tiles(&d.geometry, &d.carpet, &d.tiles, true),
        Body::ModelSnapshot(s) => check_tiles(&s.geometry, &s.carpet, &s.tiles, false),
        Body::TeamBall(b) => b
            .field
            .iter()
            .all(|v| finite_in(*v, -30.0, 30.0))
            .then_some(())
            .ok_or_else(|| invalid("team ball")),
        Body::Verdict(v) => {
            if v.player == 0 || v.player > MAX_PLAYER {
                return Err(invalid("verdict player"));
            }
            check_unit(v.mirrored_support, "mirrored support")
        }
        Body::Command(c) => {
            check_unit(c.confidence_current, "confidence")?;
            check_unit(c.confidence_mirrored, "confidence")
        }
        Body::FrameInput(f) => {
            let size_ok = f.width >= 2
                && f.height >= 1
                && f.width % 2 == 0
                && f.width <= MAX_IMAGE_SIDE
                && f.height <= MAX_IMAGE_SIDE
                && f.yuyv.len() == f.width as usize * f.height as usize * 2;
            size_ok.then_some(()).ok_or_else(|| invalid("frame size"))?;
            check_pose(&f.pose)?;
            let ok = finite_in(f.spread, 0.0, 100.0)
                && finite_in(f.reflection_share, 0.0, 1.0)
                && finite_in(f.heading_spread, 0.0, 100.0)
                && finite_in(f.head_yaw, -3.2, 3.2)
                && finite_in(f.head_pitch, -1.6, 1.6)
                && finite_in(f.odometry_rotation, -7.0, 7.0)
                && finite_in(f.torso_roll, -1.6, 1.6)
                && finite_in(f.torso_pitch, -1.6, 1.6);
            ok.then_some(()).ok_or_else(|| invalid("frame state"))?;
            if f.occluders.len() > 64
                || f.occluders
                    .iter()
                    .any(|r| r.u0 > r.u1 || r.v0 > r.v1 || r.u1 > f.width || r.v1 > f.height)
            {
                return Err(invalid("occluders"));
            }
            f.ball.as_ref().map_or(Ok(()), check_ball)
        }
        Body::FrameResult(r) => {
            check_unit(r.confidence_current, "confidence")?;
            check_unit(r.confidence_mirrored, "confidence")?;
            match r.look_at {
                Some(l)
                    if !(finite_in(l.yaw, -2.1, 2.1)
                        && finite_in(l.pitch, -0.7, 0.7)
                        && finite_in(l.hold_s, 0.0, 10.0)) =>
                {
                    Err(invalid("look_at"))
                }
                _ => Ok(()),
            }
        }
        Body::Compact(_) => Ok(()),
    }
}

impl CompactStatus {
    /// Quantises a status and an optional ball.
    pub fn new(status: &RobotStatus, ball: Option<&BallObservation>) -> Self {
        let cm = |v: f32| (v * 100.0).round().clamp(-32768.0, 32767.0) as i16;
        let unit = |v: f32| (v.clamp(0.0, 1.0) * 255.0).round() as u8;
        let mut flags = u8::from(status.fallen)
            | (u8::from(status.penalised) << 1)
            | (u8::from(status.pose_in_doubt) << 3);
        let (bx, by, age) = match ball {
            Some(b) => {
                flags |= 4;
                (cm(b.field[0]), cm(b.field[1]), (b.age_ms / 100).min(255) as u8)
            }
            None => (0, 0, 0),
        };
        Self {
            x_cm: cm(status.pose.x),
            y_cm: cm(status.pose.y),
            theta_crad: cm(status.pose.theta),
            spread_cm: (status.spread * 100.0).round().clamp(0.0, 65535.0) as u16,
            confidence_current: unit(status.confidence_current),
            confidence_mirrored: unit(status.confidence_mirrored),
            flags,
            ball_x_cm: bx,
            ball_y_cm: by,
            ball_age_ds: age,
        }
    }
}

/// Serialises camera bytes as one length-prefixed block (bincode writes a
/// `Vec<u8>` element by element otherwise, which is slow for a frame).
mod serde_bytes_compat {
    use serde::{Deserializer, Serializer};

    pub fn serialize<S: Serializer>(v: &[u8], s: S) -> Result<S::Ok, S::Error> {
        s.serialize_bytes(v)
    }

    pub fn deserialize<'de, D: Deserializer<'de>>(d: D) -> Result<Vec<u8>, D::Error> {
        struct Visitor;
        impl<'de> serde::de::Visitor<'de> for Visitor {
            type Value = Vec<u8>;
            fn expecting(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
                f.write_str("bytes")
            }
            fn visit_bytes<E: serde::de::Error>(self, v: &[u8]) -> Result<Vec<u8>, E> {
                Ok(v.to_vec())
            }
            fn visit_byte_buf<E: serde::de::Error>(self, v: Vec<u8>) -> Result<Vec<u8>, E> {
                Ok(v)
            }
            fn visit_borrowed_bytes<E: serde::de::Error>(self, v: &'de [u8]) -> Result<Vec<u8>, E> {
                Ok(v.to_vec())
            }
            fn visit_seq<A: serde::de::SeqAccess<'de>>(self, mut seq: A) -> Result<Vec<u8>, A::Error> {
                let mut out = Vec::with_capacity(seq.size_hint().unwrap_or(0).min(1 << 20));
                while let Some(b) = seq.next_element()? {
                    out.push(b);
                }
                Ok(out)
            }
        }
        d.deserialize_byte_buf(Visitor)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn status() -> RobotStatus {
        RobotStatus {
            pose: Pose {
                x: -3.2,
                y: 1.5,
                theta: 2.9,
            },
            spread: 0.2,
            confidence_current: 0.8,
            confidence_mirrored: 0.1,
            fallen: false,
            penalised: false,
            model_version: 1234,
            pose_in_doubt: true,
        }
    }

    fn ball() -> BallObservation {
        BallObservation {
            relative: [1.0, 0.5],
            field: [-2.0, 2.0],
            age_ms: 300,
            confidence: 0.9,
        }
    }

    /// One valid message of every kind.
    fn every_body() -> Vec<Body> {
        let g = Geometry {
            radius: 7.0,
            bottom: 0.0,
            top: 2.6,
            rows: 2,
            columns: 36,
            walls: None,
        };
        let tile = TileUpdate {
            index: 71,
            count: 12,
            mean: [1.0 / 14.0; BINS],
            variance: [0.001; BINS],
        };
        vec![
            Body::Status(status()),
            Body::Ball(ball()),
            Body::ModelDelta(ModelDelta {
                geometry: g,
                version: 3,
                carpet: Some([88.0, 106.0, 94.0]),
                tiles: vec![tile],
            }),
            Body::ModelSnapshot(ModelSnapshot {
                geometry: g,
                version: 9,
                carpet: None,
                tiles: vec![tile; 2],
            }),
            Body::TeamBall(TeamBall {
                field: [1.0, 2.0],
                supporters: 3,
            }),
            Body::Verdict(Verdict {
                player: 2,
                ball: BallCheck::Mirrored,
                model_mirrored: false,
                mirrored_support: 0.7,
                ball_time_ms: 1200,
            }),
            Body::Command(CommandRecord {
                command: CommandKind::FlipPose,
                confidence_current: 0.1,
                confidence_mirrored: 0.9,
            }),
            Body::FrameInput(FrameInputMsg {
                tick: 5,
                width: 4,
                height: 2,
                yuyv: (0..16).collect(),
                pose: status().pose,
                spread: 0.1,
                reflection_share: 0.0,
                heading_spread: 0.2,
                head_yaw: 0.5,
                head_pitch: 0.1,
                odometry_rotation: 0.0,
                torso_roll: 0.0,
                torso_pitch: 0.0,
                localization_reset: false,
                fallen: false,
                penalised: false,
                occluders: vec![Rect {
                    u0: 0,
                    v0: 0,
                    u1: 2,
                    v1: 2,
                }],
                ball: Some(ball()),
            }),
            Body::FrameResult(FrameResult {
                tick: 5,
                confidence_current: 0.5,
                confidence_mirrored: 0.5,
                command: None,
                trained: true,
                look_at: Some(LookAtRequest {
                    yaw: 1.2,
                    pitch: 0.05,
                    hold_s: 0.6,
                }),
            }),
            Body::Compact(CompactStatus::new(&status(), Some(&ball()))),
        ]
    }

    #[test]
    fn every_message_kind_round_trips() {
        let bodies = every_body();
        for body in bodies {
            let e = Envelope::new(7, 3, 123_456, body);
            let bytes = encode(&e).unwrap();
            assert_eq!(decode(&bytes, 7), Ok(e));
        }
    }

    #[test]
    fn the_compact_status_and_ball_message_fits_the_spl_limit() {
        let mut e = Envelope::new(
            255,
            MAX_PLAYER,
            u64::MAX,
            Body::Compact(CompactStatus::new(&status(), Some(&ball()))),
        );
        e.sequence = u64::MAX;
        e.wall_ms = u64::MAX;
        let n = encode(&e).unwrap().len();
        assert!(n <= SPL_MESSAGE_LIMIT, "{n} bytes");
        // And well within: the header (largest numbers) and body as measured.
        assert!(n <= 64, "{n} bytes");
        // The flags: no ball, the pose in doubt.
        assert_eq!(CompactStatus::new(&status(), None).flags, 8);
    }

    #[test]
    fn a_full_status_message_is_small_too() {
        let mut e = Envelope::new(1, 1, 1, Body::Status(status()));
        e.sequence = 1_765_000_000_000_000;
        e.wall_ms = 1_765_000_000_000;
        assert!(encode(&e).unwrap().len() <= 64, "{}", encode(&e).unwrap().len());
    }

    #[test]
    fn foreign_teams_versions_and_players_are_typed_errors() {
        let bytes = encode(&Envelope::new(7, 3, 1, Body::Status(status()))).unwrap();
        assert_eq!(
            decode(&bytes, 8),
            Err(ProtocolError::WrongTeam {
                found: 7,
                expected: 8
            })
        );
        let mut other = bytes.clone();
        other[2] = FORMAT_VERSION + 1;
        assert_eq!(
            decode(&other, 7),
            Err(ProtocolError::UnsupportedVersion {
                found: FORMAT_VERSION + 1
            })
        );
        let mut magic = bytes.clone();
        magic[0] = b'X';
        assert!(matches!(decode(&magic, 7), Err(ProtocolError::BadMagic(_))));
        let bad_player = encode(&Envelope::new(7, 99, 1, Body::Status(status()))).unwrap();
        assert_eq!(decode(&bad_player, 7), Err(ProtocolError::BadPlayer(99)));
        let mut trailing = bytes;
        trailing.push(0);
        assert_eq!(decode(&trailing, 7), Err(ProtocolError::Trailing(1)));
    }

    #[test]
    fn out_of_range_numbers_are_refused() {
        let mut s = status();
        s.pose.x = f32::NAN;
        let e = encode(&Envelope::new(1, 1, 1, Body::Status(s))).unwrap();
        assert!(matches!(decode(&e, 1), Err(ProtocolError::Invalid(_))));
        let g = Geometry {
            radius: 7.0,
            bottom: 0.0,
            top: 2.6,
            rows: 2,
            columns: 36,
            walls: None,
        };
        let tile = TileUpdate {
            index: 72,
            count: 1,
            mean: [0.0; BINS],
            variance: [0.0; BINS],
        };
        let delta = ModelDelta {
            geometry: g,
            version: 1,
            carpet: None,
            tiles: vec![tile],
        };
        let e = encode(&Envelope::new(1, 1, 1, Body::ModelDelta(delta))).unwrap();
        assert_eq!(decode(&e, 1), Err(ProtocolError::Invalid("tile index".into())));
    }

    #[test]
    fn a_huge_claimed_length_does_not_allocate_or_panic() {
        // Magic, version, then the header's varint fields and a body tag claiming a frame with
        // a vector of 2^60 bytes.
        let mut bytes = vec![b'R', b'A', FORMAT_VERSION, 1, 1, 1, 1, 1, 7];
        bytes.extend_from_slice(&[0, 4, 2]);
        bytes.extend_from_slice(&[253, 0, 0, 0, 0, 0, 0, 0, 16]);
        assert!(decode(&bytes, 1).is_err());
    }

    #[test]
    fn the_message_decoder_returns_a_valid_message_or_a_typed_error_for_any_bytes() {
        for (k, body) in every_body().into_iter().enumerate() {
            let valid = encode(&Envelope::new(7, 3, 123_456, body)).unwrap();
            crate::testkit::fuzz(
                &format!("message kind {k}"),
                crate::testkit::mutations(valid, 1024),
                |bytes| {
                    if let Ok(e) = decode(&bytes, 7) {
                        proptest::prop_assert!(validate(&e.body).is_ok());
                    }
                    Ok(())
                },
            );
        }
    }

    proptest::proptest! {
        #[test]
        fn arbitrary_bytes_decode_to_an_error_or_a_valid_message(bytes in proptest::collection::vec(proptest::num::u8::ANY, 0..512)) {
            if let Ok(e) = decode(&bytes, 1) {
                proptest::prop_assert!(validate(&e.body).is_ok());
            }
        }

        #[test]
        fn corrupting_a_valid_message_never_panics(pos in 0usize..40, value in proptest::num::u8::ANY) {
            let mut bytes = encode(&Envelope::new(1, 2, 4, Body::Status(status()))).unwrap();
            let i = pos % bytes.len();
            bytes[i] = value;
            let _ = decode(&bytes, 1);
        }
    }
}

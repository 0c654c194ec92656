//! The robot agent's logic without I/O: what it does with each frame, each
//! message of the team server and each GameController packet. One call per
//! event, [`Agent::handle`]: a decoded [`Event`] in, the [`Effect`]s out
//! (messages to publish, the GameController's status packet, a query to make).
//! [`crate::node`] only decodes what Zenoh and UDP bring, calls it and carries
//! out the effects; [`crate::record`] replays a recording through the same
//! call, so a recorded run gives the same results again.
//!
//! The agent's clock is the frames' clock: a frame carries its capture time on
//! the robot's clock, and everything else happens at the time of the latest
//! frame (a lock-step simulation faster than real time sees the same agent as a
//! robot does).

use std::time::Duration;

use protocol::keys::RobotTopic;
use protocol::{
    decode, BallCheck, Body, CommandKind, CommandRecord, Envelope, FrameInputMsg, FrameResult, ModelDelta,
    ModelSnapshot, RobotStatus, TileUpdate, Verdict,
};
use tracing::{debug, info, trace, warn};

use crate::camera::{HeadAngles, TorsoTilt};
use crate::controller::RobotState;
use crate::frames::RobotPose;
use crate::histogram::PixelRect;
use crate::match_mode::{MatchMode, Reason};
use crate::params::RoomAwarenessParams;
use crate::pipeline::{FrameInput, FrameOutput, RoomAwareness};
use crate::yuyv::YuyvImage;
use protocol::model_wire::{apply, model_from_snapshot, DeltaTracker};

/// The weight (count) a tile taken from the team's merged deltas starts with.
const FILLED_TILE_COUNT: u32 = 5;

/// A change of the pose between two frames beyond these is a jump (metres,
/// radians): the verdicts on the old pose are dropped.
const POSE_JUMP_M: f32 = 1.0;
const POSE_JUMP_RAD: f64 = 1.0;

/// How long a verdict of the server counts, seconds of frame time.
const VERDICT_TTL_S: f64 = 2.0;

/// Settings of the agent.
#[derive(Clone, Debug)]
pub struct AgentConfig {
    pub team: u8,
    pub player: u8,
    pub params: RoomAwarenessParams,
    /// Frame time between status messages and between model deltas.
    pub status_interval: Duration,
    pub model_interval: Duration,
    /// How long to wait for the merged model.
    pub query_timeout: Duration,
    /// Where to listen for the GameController's control data (UDP, e.g.
    /// `0.0.0.0:3838` on a robot); `None`: none, the robot software's penalised
    /// flag alone.
    pub gamecontroller: Option<std::net::SocketAddr>,
    /// Port of the GameController host the status packet goes to (once a
    /// control packet told where the GameController is).
    pub gamecontroller_return_port: u16,
    /// Frame time between status packets to the GameController, held within
    /// the 0.5 to 2 s it requires.
    pub gamecontroller_return_interval: Duration,
    /// Without a control packet for this long, the agent stops following the
    /// last one and goes by the robot software's own state (and says so).
    pub gamecontroller_timeout: Duration,
    /// Record the run to this MCAP file ([`crate::record`]).
    pub record: Option<std::path::PathBuf>,
    /// What the recording keeps of the camera and how it is compressed.
    pub record_options: crate::record::RecordOptions,
    /// This robot's identity and the team's roster: what it sends is signed,
    /// what it takes must be signed by the server (or, for camera frames, by
    /// this robot's own software). `None`: nothing is signed or checked
    /// (loopback or `--insecure` only).
    pub credentials: Option<protocol::auth::Credentials>,
    /// How far a sender's wall clock may be from this robot's, ms.
    pub max_skew_ms: u64,
    /// Match mode (an official game: no server; team-message parts among
    /// teammates, [`crate::match_mode`]); `None`: the team server.
    pub match_mode: Option<crate::match_mode::MatchParams>,
    /// The venue model to start with (learned at set-up; `--venue-model`).
    pub venue_model: Option<crate::match_mode::VenueModel>,
}

impl AgentConfig {
    pub fn new(team: u8, player: u8, params: RoomAwarenessParams) -> Self {
        Self {
            team,
            player,
            params,
            status_interval: Duration::from_millis(200),
            model_interval: Duration::from_secs(1),
            query_timeout: Duration::from_secs(1),
            gamecontroller: None,
            gamecontroller_return_port: protocol::gamecontroller::RETURN_PORT,
            gamecontroller_return_interval: Duration::from_secs(1),
            gamecontroller_timeout: Duration::from_secs(4),
            record: None,
            record_options: crate::record::RecordOptions::default(),
            credentials: None,
            max_skew_ms: protocol::auth::DEFAULT_MAX_SKEW_MS,
            match_mode: None,
            venue_model: None,
        }
    }
}

/// What the agent counted.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct AgentCounters {
    pub frames: u64,
    pub dropped_invalid: u64,
    pub commands: u64,
    pub merged_models_received: u64,
    pub merged_deltas_applied: u64,
    pub verdicts: u64,
    /// Own models replaced by the team's after a verdict said they were mirrored.
    pub models_replaced: u64,
    /// Frames received again (the sender missed the answer) and answered again.
    pub repeated_frames: u64,
    /// GameController packets used, and ignored (another length, header or
    /// version, or a game without this robot's team).
    pub gamecontroller_packets: u64,
    pub gamecontroller_ignored: u64,
    /// Status packets sent to the GameController.
    pub gamecontroller_returns: u64,
    /// Times the GameController went silent for longer than the timeout.
    pub gamecontroller_timeouts: u64,
    /// What the node's checks of received messages counted (opened, and
    /// refused by reason: forged, stale, replayed, ...).
    pub opened: protocol::auth::OpenerCounters,
    /// Match mode: parts sent, held back, teammates' parts by fate.
    pub match_mode: crate::match_mode::MatchCounters,
}

/// One robot's agent: its room awareness and what it knows of the team.
pub struct Agent {
    config: AgentConfig,
    ra: RoomAwareness,
    deltas: DeltaTracker,
    last_output: FrameOutput,
    last_input: Option<FrameInputMsg>,
    last_result: Option<FrameResult>,
    team_support: f64,
    /// The last verdict found this robot's ball where its teammates see it.
    team_confirms: bool,
    /// Frame time, s, of the latest ball of this robot the team found where
    /// its teammates see it (a verdict "agrees").
    team_agreed_ball_s: f64,
    /// Frame time (ms) of the last jump of the pose: balls sent before it were
    /// seen from another pose.
    jumped_at_ms: u64,
    /// Frame time of the last frame, and when the last verdict came (frame time).
    last_time_s: f64,
    verdict_at_s: f64,
    counters: AgentCounters,
    was_fallen: bool,
    was_penalised: bool,
    needs_model: bool,
    /// The model to come replaces one the team found mirrored.
    model_mirrored: bool,
    /// The last verdict said this robot's model is mirrored.
    flagged: bool,
    /// Frame time (ms) when the verdicts began to say so: the flag is about
    /// what the robot learned before, at the pose it had then.
    flagged_at_ms: u64,
    /// What the GameController says: the game is being played, this robot is
    /// penalised.
    gc_playing: bool,
    gc_penalised: bool,
    /// Where the GameController's packets come from.
    gc_host: Option<std::net::IpAddr>,
    /// Frame time of the last control packet used, and whether the agent
    /// stopped following it for lack of newer ones.
    gc_heard_s: Option<f64>,
    gc_silent: bool,
    next_return_s: f64,
    /// Frame time (seconds) at which the next status and model delta are due.
    next_status_s: f64,
    next_model_s: f64,
    /// Match mode, and when its own cross-check runs next (frame time).
    match_mode: Option<MatchMode>,
    next_check_s: f64,
    /// The robot's wall clock at the latest frame, ms.
    wall_ms: u64,
    /// The last verdict of this robot's own cross-check (match mode).
    last_check: BallCheck,
}

/// Frame time between two runs of a robot's own cross-check in match mode, s.
const MATCH_CHECK_S: f64 = 0.5;

/// Whether something due at `*next` is due at `now`, and if so when next: every
/// `interval` of frame time; a clock that jumped back (a restarted robot program,
/// a new simulation) starts over.
fn due(next: &mut f64, now: f64, interval: Duration) -> bool {
    let interval = interval.as_secs_f64();
    if now >= *next || now + interval < *next {
        *next = now + interval;
        true
    } else {
        false
    }
}

/// `mine` with the team's statistics in the tiles it has not seen, each with
/// little weight ([`FILLED_TILE_COUNT`]), and the team's carpet colour if it has
/// none; and how many tiles were filled.
fn fill_unseen(
    mine: &crate::model::BackgroundModel,
    team: &[TileUpdate],
    carpet: Option<[f32; 3]>,
) -> (crate::model::BackgroundModel, usize) {
    let unseen: Vec<TileUpdate> = team
        .iter()
        .filter(|u| {
            u.count > 0
                && mine
                    .tiles()
                    .get(usize::from(u.index))
                    .is_some_and(|t| t.count == 0)
        })
        .map(|u| TileUpdate {
            count: u.count.min(FILLED_TILE_COUNT),
            ..*u
        })
        .collect();
    let mut model = mine.clone();
    apply(&mut model, &unseen);
    if model.carpet().is_none() {
        model.set_carpet(carpet);
    }
    (model, unseen.len())
}

/// Something that happened to the agent, decoded (and, with credentials,
/// authenticated) by the node.
#[derive(Clone, Debug, PartialEq)]
pub enum Event<'a> {
    /// The agent starts (before anything else).
    Start,
    /// A camera frame with the robot's state from the robot's own software,
    /// captured at `time_ms` on the robot's clock, when its wall clock read
    /// `wall_ms` (what match mode's team-message parts carry).
    Frame {
        msg: FrameInputMsg,
        time_ms: u64,
        wall_ms: u64,
    },
    /// A message on the robot's input that was refused or is not a frame.
    Unusable,
    /// A reply to the query for the team's merged model (the envelope's bytes).
    ModelReply(&'a [u8]),
    /// The query for the merged model ended without a reply that was taken.
    NoModel,
    /// A merged-model delta of the team server (the envelope's bytes).
    MergedDelta(&'a [u8]),
    /// The team server's verdict on a robot of the team (the envelope's bytes).
    Verdict(&'a [u8]),
    /// The team server's liveliness token appeared (`true`) or went.
    ServerPresence(bool),
    /// A GameController control packet, from `from`.
    GameController {
        packet: &'a [u8],
        from: Option<std::net::IpAddr>,
    },
    /// The status packet of an [`Effect::GameControllerReturn`] went out.
    GameControllerReturnSent,
    /// Match mode: a teammate's part of its team message, as the robot's
    /// software took it out of the message.
    TeamPart(&'a [u8]),
}

/// What the agent asks the node to do, in this order.
#[derive(Clone, Debug, PartialEq)]
pub enum Effect {
    /// Publish `body` on this robot's `topic`: [`RobotTopic::Output`] to the
    /// robot's own software, everything else to the team.
    Publish { topic: RobotTopic, body: Body },
    /// Send this status packet to the GameController.
    GameControllerReturn {
        to: std::net::SocketAddr,
        packet: Vec<u8>,
    },
    /// Ask the team server for its merged model, and hand every reply in as an
    /// [`Event::ModelReply`] until one gives [`Effect::ModelTaken`] (then
    /// [`Event::NoModel`] if none did).
    AskModel,
    /// The reply just handed in was taken: the query is done.
    ModelTaken,
    /// Match mode: send a team message with this part now (the robot's
    /// software puts it beside its own content, at most 128 bytes in all).
    TeamPart(Vec<u8>),
}

/// The frame result among `effects` (what goes to the robot's software), if any.
pub fn frame_result(effects: &[Effect]) -> Option<FrameResult> {
    effects.iter().find_map(|e| match e {
        Effect::Publish {
            topic: RobotTopic::Output,
            body: Body::FrameResult(r),
        } => Some(*r),
        _ => None,
    })
}

/// What became of an input frame.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Processed {
    /// Processed: its result.
    New(FrameResult),
    /// The same tick again (a lock-step sender missed the answer): the same
    /// answer, the frame not processed twice.
    Repeated(FrameResult),
    /// Not usable (image of the wrong size).
    Invalid,
}

impl Agent {
    pub fn new(config: AgentConfig) -> Self {
        let mut ra = RoomAwareness::new(&config.params);
        let mut match_params = config.match_mode.clone();
        let venue = config.venue_model.as_ref().and_then(|v| {
            if let Some(p) = &mut match_params {
                p.venue_model = v.identity;
            }
            ra.set_model(v.model.clone())
                .map_err(|e| warn!(error = %e, "the venue model was refused"))
                .ok()
        });
        Self {
            match_mode: match_params.map(|p| MatchMode::new(config.team, config.player, p)),
            next_check_s: f64::NEG_INFINITY,
            wall_ms: 0,
            last_check: BallCheck::Unknown,
            ra,
            deltas: DeltaTracker::new(),
            last_output: FrameOutput::default(),
            last_input: None,
            last_result: None,
            team_support: 0.0,
            team_confirms: false,
            team_agreed_ball_s: f64::NEG_INFINITY,
            jumped_at_ms: 0,
            last_time_s: 0.0,
            verdict_at_s: f64::NEG_INFINITY,
            counters: AgentCounters::default(),
            was_fallen: false,
            was_penalised: false,
            // With a venue model it starts with the room; in match mode there
            // is no server to ask.
            needs_model: venue.is_none() && config.match_mode.is_none(),
            model_mirrored: false,
            flagged: false,
            flagged_at_ms: 0,
            gc_playing: true,
            gc_penalised: false,
            gc_host: None,
            gc_heard_s: None,
            gc_silent: false,
            next_return_s: f64::NEG_INFINITY,
            next_status_s: f64::NEG_INFINITY,
            next_model_s: f64::NEG_INFINITY,
            config,
        }
    }

    pub fn config(&self) -> &AgentConfig {
        &self.config
    }

    pub fn counters(&self) -> &AgentCounters {
        &self.counters
    }

    pub fn room_awareness(&self) -> &RoomAwareness {
        &self.ra
    }

    /// What the room awareness made of the latest frame.
    pub fn last_output(&self) -> &FrameOutput {
        &self.last_output
    }

    /// The latest frame's input.
    pub fn last_input(&self) -> Option<&FrameInputMsg> {
        self.last_input.as_ref()
    }

    /// Where the GameController's packets come from, once one was used.
    pub fn gamecontroller_host(&self) -> Option<std::net::IpAddr> {
        self.gc_host
    }

    /// The result of the latest frame processed.
    pub fn last_result(&self) -> Option<&FrameResult> {
        self.last_result.as_ref()
    }

    /// Switches to match mode at the kick-off of an official game: from now on
    /// no server (no statuses, deltas or model queries), team-message parts
    /// among teammates; `venue_model` is the identity of the model the team
    /// learned at set-up (0: none).
    pub fn enter_match(&mut self, mut params: crate::match_mode::MatchParams, venue_model: u32) {
        params.venue_model = venue_model;
        self.match_mode = Some(MatchMode::new(self.config.team, self.config.player, params));
        self.needs_model = false;
        self.next_check_s = f64::NEG_INFINITY;
    }

    /// Whether the agent is in match mode.
    pub fn in_match(&self) -> bool {
        self.match_mode.is_some()
    }

    /// Handles one event; what the node must do about it.
    pub fn handle(&mut self, event: Event<'_>) -> Vec<Effect> {
        let mut effects = Vec::new();
        match event {
            Event::Start => {}
            Event::Frame {
                msg,
                time_ms,
                wall_ms,
            } => self.on_frame(msg, time_ms, wall_ms, &mut effects),
            Event::Unusable => self.counters.dropped_invalid += 1,
            Event::ModelReply(payload) => {
                if self.model_reply(payload) {
                    effects.push(Effect::ModelTaken);
                }
            }
            Event::NoModel => self.no_model(),
            Event::MergedDelta(payload) => self.merged_delta(payload),
            Event::Verdict(payload) => self.verdict(payload),
            Event::ServerPresence(present) => self.server_presence(present),
            Event::GameController { packet, from } => {
                if self.gamecontroller(packet) {
                    if let Some(host) = from {
                        self.gc_host = Some(host);
                    }
                }
            }
            Event::GameControllerReturnSent => self.counters.gamecontroller_returns += 1,
            Event::TeamPart(bytes) => self.team_part(bytes),
        }
        // Without a model, after a fall or a penalty, or with a model the team
        // found mirrored: the team's model, if any (not in match mode: no server).
        if std::mem::take(&mut self.needs_model) && self.match_mode.is_none() {
            effects.push(Effect::AskModel);
        }
        effects
    }

    /// Match mode: a teammate's part; its ball and state go into this robot's
    /// own cross-check.
    fn team_part(&mut self, bytes: &[u8]) {
        let (now_ms, wall_ms) = (self.time_ms(), self.wall_ms);
        if let Some(m) = &mut self.match_mode {
            if m.receive(bytes, now_ms, wall_ms).is_some() {
                // Judged again at the next frame.
                self.next_check_s = f64::NEG_INFINITY;
            }
            self.counters.match_mode = m.counters();
        }
    }

    /// Match mode at a frame: this robot's state into its own cross-check, the
    /// verdict every [`MATCH_CHECK_S`] (or after a teammate's part), and the part
    /// to send if one is worth it now.
    fn match_frame(&mut self, result: &FrameResult, effects: &mut Vec<Effect>) {
        let Some(input) = self.last_input.as_ref() else {
            return;
        };
        let now_ms = self.time_ms();
        let now_s = self.last_time_s;
        let status = RobotStatus {
            pose: input.pose,
            spread: input.spread,
            confidence_current: result.confidence_current,
            confidence_mirrored: result.confidence_mirrored,
            fallen: input.fallen,
            penalised: input.penalised || self.gc_penalised,
            pose_in_doubt: self.pose_in_doubt(),
            ..RobotStatus::default()
        };
        let ball = input.ball;
        let part = protocol::team_part::RoomPart {
            player: self.config.player,
            fallen: status.fallen,
            penalised: status.penalised,
            flipped: false,
            in_doubt: status.pose_in_doubt,
            pose: input.pose,
            confidence_current: result.confidence_current,
            confidence_mirrored: result.confidence_mirrored,
            ball: ball.map(|b| (b.field, b.age_ms)),
            venue_model: 0,
            sent_ms: self.wall_ms as u32,
        };
        let Some(m) = self.match_mode.as_mut() else {
            return;
        };
        m.own(status, ball, now_ms);
        if result.command == Some(CommandKind::FlipPose) {
            m.news(Reason::Flip);
        }
        let verdict = due(
            &mut self.next_check_s,
            now_s,
            Duration::from_secs_f64(MATCH_CHECK_S),
        )
        .then(|| m.verdict(now_ms));
        if let Some(v) = &verdict {
            let disagrees = matches!(v.ball, BallCheck::Mirrored | BallCheck::Disagrees);
            if disagrees && v.ball != self.last_check {
                m.news(Reason::Disagreement);
            }
            self.last_check = v.ball;
        }
        if let Some((bytes, reason)) = m.due(part, now_s) {
            debug!(player = self.config.player, ?reason, "team-message part");
            effects.push(Effect::TeamPart(bytes.to_vec()));
        }
        self.counters.match_mode = m.counters();
        if let Some(v) = verdict {
            self.judged(&v);
        }
    }

    /// A frame: its result to the robot's software (and its command), then
    /// whatever is due at its time.
    fn on_frame(&mut self, msg: FrameInputMsg, time_ms: u64, wall_ms: u64, effects: &mut Vec<Effect>) {
        let publish = |topic, body| Effect::Publish { topic, body };
        self.wall_ms = wall_ms;
        let result = match self.input(msg, time_ms) {
            Processed::Repeated(last) => {
                effects.push(publish(RobotTopic::Output, Body::FrameResult(last)));
                return;
            }
            Processed::Invalid => return,
            Processed::New(result) => result,
        };
        if let Some(command) = result.command {
            effects.push(publish(
                RobotTopic::Command,
                Body::Command(CommandRecord {
                    command,
                    confidence_current: result.confidence_current,
                    confidence_mirrored: result.confidence_mirrored,
                }),
            ));
        }
        effects.push(publish(RobotTopic::Output, Body::FrameResult(result)));
        if self.match_mode.is_some() {
            self.match_frame(&result, effects);
        }
        if self.status_due() && self.match_mode.is_none() {
            if let Some(status) = self.status() {
                effects.push(publish(RobotTopic::Status, Body::Status(status)));
                if let Some(ball) = self.last_input.as_ref().and_then(|m| m.ball) {
                    effects.push(publish(RobotTopic::Ball, Body::Ball(ball)));
                }
            }
        }
        // The GameController's status packet on its own timer (1 Hz by default).
        if self.config.gamecontroller.is_some() {
            if let Some((host, packet)) = self.gamecontroller_return_due() {
                effects.push(Effect::GameControllerReturn {
                    to: std::net::SocketAddr::new(host, self.config.gamecontroller_return_port),
                    packet: packet.to_bytes().to_vec(),
                });
            }
        }
        if self.match_mode.is_none() {
            if let Some(delta) = self.model_delta_due() {
                effects.push(publish(RobotTopic::Model, Body::ModelDelta(delta)));
            }
        }
    }

    /// A frame captured at `time_ms` on the robot's clock.
    fn input(&mut self, msg: FrameInputMsg, time_ms: u64) -> Processed {
        if let Some(last) = self.last_result.filter(|r| msg.tick != 0 && r.tick == msg.tick) {
            self.counters.repeated_frames += 1;
            return Processed::Repeated(last);
        }
        match self.frame(msg, time_ms as f64 * 1e-3) {
            Some(result) => {
                self.last_result = Some(result);
                if result.command.is_some() {
                    self.counters.commands += 1;
                }
                Processed::New(result)
            }
            None => Processed::Invalid,
        }
    }

    /// Whether a status is due at the latest frame's time.
    fn status_due(&mut self) -> bool {
        due(
            &mut self.next_status_s,
            self.last_time_s,
            self.config.status_interval,
        )
    }

    /// The tiles learned since the last delta, if a delta is due at the latest
    /// frame's time.
    fn model_delta_due(&mut self) -> Option<ModelDelta> {
        if due(
            &mut self.next_model_s,
            self.last_time_s,
            self.config.model_interval,
        ) {
            self.deltas.delta(self.ra.own_model())
        } else {
            None
        }
    }

    /// A reply to the query for the merged model (the envelope's bytes); `true`
    /// if it was used.
    fn model_reply(&mut self, payload: &[u8]) -> bool {
        let team = self.config.team;
        let s = match decode(payload, team) {
            Ok(Envelope {
                body: Body::ModelSnapshot(s),
                ..
            }) => s,
            Ok(_) => {
                self.counters.dropped_invalid += 1;
                return false;
            }
            Err(e) => {
                self.counters.dropped_invalid += 1;
                debug!(error = %e, "invalid reply");
                return false;
            }
        };
        self.snapshot(&s)
    }

    fn snapshot(&mut self, s: &ModelSnapshot) -> bool {
        let model = match model_from_snapshot(s, &self.config.params.tiles) {
            Ok(model) if model.known_tiles() > 0 => model,
            Ok(_) => return false,
            Err(e) => {
                warn!(error = %e, "merged model refused");
                return false;
            }
        };
        let used = if self.model_mirrored {
            self.ra.replace_mirrored_model(model, self.last_time_s)
        } else if self.ra.model().known_tiles() == 0 {
            self.ra.set_model(model)
        } else {
            // After a fall or a penalty its own model is still good: the team's
            // fills only what it has not seen.
            let (own, _) = fill_unseen(self.ra.model(), &s.tiles, model.carpet());
            self.ra.set_model(own)
        };
        if used.is_err() {
            return false;
        }
        self.counters.merged_models_received += 1;
        if self.model_mirrored {
            self.counters.models_replaced += 1;
        }
        self.model_mirrored = false;
        info!(tiles = s.tiles.len(), "merged model received");
        true
    }

    /// The query for the merged model gave nothing usable.
    fn no_model(&mut self) {
        debug!("no merged model; learning alone");
        if self.model_mirrored {
            // The next verdict that says so asks again.
            self.model_mirrored = false;
            self.flagged = false;
        }
    }

    /// A merged-model delta of the team server (the envelope's bytes): for a
    /// robot that knows no tile yet, the team's statistics, with little weight.
    /// A robot with a model of its own takes none: a tile looks different from
    /// every place on the field, and tiles its teammates learned elsewhere made
    /// robots flip right poses when they first looked there (`sim_team
    /// challenge --mode team`, `docs/challenge.md`); the team's whole model
    /// still comes after a fall or a penalty (the merged-model query).
    fn merged_delta(&mut self, payload: &[u8]) {
        if self.ra.model().known_tiles() > 0 {
            return;
        }
        let Ok(Envelope {
            body: Body::ModelDelta(d),
            ..
        }) = decode(payload, self.config.team)
        else {
            return;
        };
        if !protocol::model_wire::same_geometry(&d.geometry, &self.config.params.tiles) {
            return;
        }
        let (model, filled) = fill_unseen(self.ra.model(), &d.tiles, d.carpet);
        if filled == 0 {
            return;
        }
        debug!(
            player = self.config.player,
            filled, "the team's tiles fill unseen ones"
        );
        if self.ra.set_model(model).is_ok() {
            self.counters.merged_deltas_applied += 1;
        }
    }

    /// A verdict of the team server (the envelope's bytes).
    fn verdict(&mut self, payload: &[u8]) {
        let Ok(Envelope {
            body: Body::Verdict(v),
            ..
        }) = decode(payload, self.config.team)
        else {
            return;
        };
        self.judged(&v);
    }

    fn judged(&mut self, v: &Verdict) {
        if v.player != self.config.player {
            return;
        }
        self.counters.verdicts += 1;
        trace!(
            team = self.config.team,
            player = self.config.player,
            time_s = self.last_time_s,
            ball = ?v.ball,
            mirrored_support = v.mirrored_support,
            model_mirrored = v.model_mirrored,
            about_an_old_pose = v.ball_time_ms < self.jumped_at_ms,
            "verdict"
        );
        if v.model_mirrored && !self.flagged {
            // The team says this robot learned the room turned: its own model is
            // no good; the team's replaces it.
            info!("the team server says this robot's model is mirrored; taking the team's");
            self.needs_model = true;
            self.model_mirrored = true;
            self.flagged_at_ms = self.time_ms();
        }
        self.flagged = v.model_mirrored;
        if v.ball_time_ms >= self.jumped_at_ms {
            // The flag says this robot learned while mirrored: the pose it had
            // then, not the one after a jump since (its flip): a flag the
            // server had not yet cleared lent a pose the robot had set right
            // the support to flip it back (`sim_team scenario
            // mirrored-teammate --rate-hz 30`, `docs/challenge.md`). Its ball
            // found mirrored still counts.
            let stale_flag = v.model_mirrored && self.jumped_at_ms > self.flagged_at_ms;
            self.team_support = if stale_flag && v.ball != BallCheck::Mirrored {
                0.0
            } else {
                f64::from(v.mirrored_support)
            };
            self.team_confirms = v.ball == BallCheck::Agrees;
            if self.team_confirms {
                self.team_agreed_ball_s = self.team_agreed_ball_s.max(v.ball_time_ms as f64 / 1000.0);
            }
            self.verdict_at_s = self.last_time_s;
        }
    }

    /// The team server's liveliness token appeared (`true`) or went.
    fn server_presence(&mut self, present: bool) {
        if present {
            // The server is (back) up: it gets the whole model again, and a robot
            // still without a model asks for the team's.
            info!("team server present");
            self.deltas.resend_all();
            self.needs_model = self.ra.model().known_tiles() == 0;
        } else {
            info!("team server absent; working alone");
        }
    }

    /// The time of the latest frame, ms of the frames' clock: what this
    /// agent's messages carry as their `time_ms`, so that the server's
    /// verdicts can name the ball they judged.
    pub fn time_ms(&self) -> u64 {
        (self.last_time_s.max(0.0) * 1000.0).round() as u64
    }

    /// Adds what the node's checks of received messages counted.
    pub fn set_opened(&mut self, opened: protocol::auth::OpenerCounters) {
        self.counters.opened = opened;
    }

    /// One frame, captured at `time_s` on the robot's clock, through the room
    /// awareness.
    fn frame(&mut self, msg: FrameInputMsg, time_s: f64) -> Option<FrameResult> {
        let Ok(image) = YuyvImage::new(msg.width, msg.height, &msg.yuyv) else {
            self.counters.dropped_invalid += 1;
            return None;
        };
        let occluders: Vec<PixelRect> = msg.occluders.iter().map(|&r| r.into()).collect();
        let pose = RobotPose::new(
            f64::from(msg.pose.x),
            f64::from(msg.pose.y),
            f64::from(msg.pose.theta),
        );
        let head = HeadAngles {
            yaw: f64::from(msg.head_yaw),
            pitch: f64::from(msg.head_pitch),
        };
        // A verdict is about the pose the robot had when it sent its ball: after a
        // jump of the pose (a flip, a reset, a robot put down elsewhere) it no
        // longer applies.
        if let Some(last) = &self.last_input {
            let moved = (last.pose.x - msg.pose.x).hypot(last.pose.y - msg.pose.y);
            let turned = crate::frames::normalize_angle(f64::from(last.pose.theta - msg.pose.theta)).abs();
            if moved > POSE_JUMP_M || turned > POSE_JUMP_RAD || msg.localization_reset {
                self.verdict_at_s = f64::NEG_INFINITY;
                self.jumped_at_ms = (time_s.max(0.0) * 1000.0).round() as u64;
            }
        }
        let fresh = (time_s - self.verdict_at_s).abs() <= VERDICT_TTL_S;
        let input = FrameInput {
            odometry_rotation: f64::from(msg.odometry_rotation),
            torso: TorsoTilt {
                roll: f64::from(msg.torso_roll),
                pitch: f64::from(msg.torso_pitch),
            },
            occluders: &occluders,
            state: RobotState {
                fallen: msg.fallen,
                penalised: msg.penalised,
                localization_spread: f64::from(msg.spread),
                reflection_share: f64::from(msg.reflection_share),
                heading_spread: f64::from(msg.heading_spread),
                // A verdict holds for a while; a silent server says nothing.
                team_mirrored_support: if fresh { self.team_support } else { 0.0 },
                team_confirms_pose: fresh && self.team_confirms,
                localization_reset: msg.localization_reset,
            },
            ..FrameInput::new(time_s, image, pose, head)
        };
        // A control packet heard before the first frame counts as heard at the
        // first frame (the agent's clock starts with the frames): a restarted
        // agent must not take the GameController for silent since time 0.
        if self.counters.frames == 0 && self.gc_heard_s.is_some() {
            self.gc_heard_s = Some(time_s);
        }
        self.last_time_s = time_s;
        self.check_gamecontroller_silence();
        // No learning while penalised or while the game is not being played.
        self.ra
            .set_training_enabled(!msg.penalised && !self.gc_penalised && self.gc_playing);
        let out = self.ra.update(&input);
        self.counters.frames += 1;
        tracing::trace!(
            team = self.config.team,
            player = self.config.player,
            time_s,
            current = out.confidences.current,
            mirrored = out.confidences.mirrored,
            frame_margin = ?out.frame_margin,
            mirror_contrast = ?out.mirror_contrast,
            x = msg.pose.x,
            y = msg.pose.y,
            theta = msg.pose.theta,
            head_yaw = msg.head_yaw,
            ball = ?msg.ball.map(|b| b.field),
            known = self.ra.model().known_tiles(),
            team_mirrored_support = input.state.team_mirrored_support,
            team_confirms_pose = input.state.team_confirms_pose,
            heading_spread = msg.heading_spread,
            in_doubt = self.ra.in_doubt(),
            "frame"
        );
        if let Some(command) = out.command {
            debug!(
                team = self.config.team,
                player = self.config.player,
                time_s,
                ?command,
                flip_reason = ?out.flip_evidence.map(|e| e.reason),
                flip_held_s = out.flip_evidence.map(|e| e.held_s),
                flip_frames = out.flip_evidence.map(|e| e.frames),
                flip_contradiction = out.flip_evidence.map(|e| e.contradiction),
                flip_lasting_frames = out.flip_evidence.map(|e| e.lasting_frames),
                flip_lasting_contradiction = out.flip_evidence.map(|e| e.lasting_contradiction),
                flip_pose_confirmed = out.flip_evidence.map(|e| e.confirmed),
                flip_confirmed_s = out.flip_evidence.map(|e| e.confirmed_s),
                current = out.confidences.current,
                mirrored = out.confidences.mirrored,
                frame_margin = ?out.frame_margin,
                mirror_contrast = ?out.mirror_contrast,
                team_mirrored_support = input.state.team_mirrored_support,
                team_confirms_pose = input.state.team_confirms_pose,
                heading_spread = msg.heading_spread,
                "command"
            );
        }
        // Getting up, coming back from a penalty: ask the team.
        if (self.was_fallen && !msg.fallen) || (self.was_penalised && !msg.penalised) {
            self.needs_model = true;
        }
        if let Some(m) = &mut self.match_mode {
            // Up again, with a heading it must check: teammates hear it is unsure.
            if self.was_fallen && !msg.fallen {
                m.news(Reason::Fall);
            }
            if self.was_penalised && !msg.penalised {
                m.news(Reason::Penalty);
            }
        }
        self.was_fallen = msg.fallen;
        self.was_penalised = msg.penalised;
        self.last_output = out;
        let result = FrameResult {
            tick: msg.tick,
            confidence_current: out.confidences.current.clamp(0.0, 1.0) as f32,
            confidence_mirrored: out.confidences.mirrored.clamp(0.0, 1.0) as f32,
            command: out.command.map(CommandKind::from),
            trained: out.trained,
            look_at: out.look_at.map(|l| protocol::LookAtRequest {
                yaw: l.yaw as f32,
                pitch: l.pitch as f32,
                hold_s: l.hold_s as f32,
            }),
        };
        self.last_input = Some(msg);
        Some(result)
    }

    /// A GameController control packet.
    /// A GameController control packet; `true` if it was used.
    fn gamecontroller(&mut self, bytes: &[u8]) -> bool {
        let data = match protocol::gamecontroller::ControlData::parse(bytes) {
            Ok(d) => d,
            Err(e) => {
                self.counters.gamecontroller_ignored += 1;
                debug!(error = %e, "GameController packet ignored");
                return false;
            }
        };
        let Some(penalty) = data.penalty(self.config.team, self.config.player) else {
            // Another game's packet.
            self.counters.gamecontroller_ignored += 1;
            return false;
        };
        self.counters.gamecontroller_packets += 1;
        if let Some(m) = &mut self.match_mode {
            m.control(&data, self.config.team);
        }
        self.gc_heard_s = Some(self.last_time_s);
        if self.gc_silent {
            self.gc_silent = false;
            info!("GameController heard again: following its game state and penalties");
        }
        self.gc_playing = data.state == protocol::gamecontroller::GameState::Playing;
        let penalised = penalty != 0;
        if self.gc_penalised && !penalised {
            // Back from a penalty: the team's model.
            self.needs_model = true;
        }
        self.gc_penalised = penalised;
        true
    }

    /// After the GameController's timeout without a control packet (frame
    /// time), the last one no longer holds: learning and penalties go by the
    /// robot software's own state again.
    fn check_gamecontroller_silence(&mut self) {
        let Some(heard) = self.gc_heard_s else {
            return;
        };
        let silent = self.last_time_s - heard > self.config.gamecontroller_timeout.as_secs_f64();
        if silent && !self.gc_silent {
            self.gc_silent = true;
            self.gc_playing = true;
            self.gc_penalised = false;
            self.counters.gamecontroller_timeouts += 1;
            warn!(
                silent_s = self.last_time_s - heard,
                "no GameController packet: following the robot software's own state"
            );
        }
    }

    /// Whether the GameController is being followed (heard within its timeout).
    pub fn follows_gamecontroller(&self) -> bool {
        self.gc_heard_s.is_some() && !self.gc_silent
    }

    /// The status packet for the GameController, when one is due at the latest
    /// frame's time (every `gamecontroller_return_interval`, within 0.5 to
    /// 2 s) and the GameController's address is known.
    fn gamecontroller_return_due(
        &mut self,
    ) -> Option<(std::net::IpAddr, protocol::gamecontroller::ReturnData)> {
        let host = self.gc_host?;
        let [lo, hi] = protocol::gamecontroller::RETURN_INTERVAL_BOUNDS_S;
        let interval = Duration::from_secs_f64(
            self.config
                .gamecontroller_return_interval
                .as_secs_f64()
                .clamp(lo, hi),
        );
        let msg = self.last_input.as_ref()?;
        let packet = return_data(&self.config, msg);
        due(&mut self.next_return_s, self.last_time_s, interval).then_some((host, packet))
    }

    /// Whether this robot's pose is in doubt for its teammates: its room has
    /// not confirmed it since the last fall, penalty, reset or flip, nor has
    /// the team found a ball it saw since then where its teammates see it.
    fn pose_in_doubt(&self) -> bool {
        self.ra.in_doubt() && self.team_agreed_ball_s <= self.ra.doubt_since()
    }

    /// The status from the latest frame.
    pub fn status(&self) -> Option<RobotStatus> {
        let msg = self.last_input.as_ref()?;
        Some(RobotStatus {
            pose: msg.pose,
            spread: msg.spread,
            confidence_current: self.last_output.confidences.current.clamp(0.0, 1.0) as f32,
            confidence_mirrored: self.last_output.confidences.mirrored.clamp(0.0, 1.0) as f32,
            fallen: msg.fallen,
            penalised: msg.penalised,
            pose_in_doubt: self.pose_in_doubt(),
            model_version: self
                .ra
                .model()
                .tiles()
                .iter()
                .map(|t| t.count)
                .fold(0u32, u32::saturating_add),
        })
    }
}

/// The status packet for the GameController from the latest frame's state.
pub fn return_data(config: &AgentConfig, msg: &FrameInputMsg) -> protocol::gamecontroller::ReturnData {
    let (ball_age, ball) = match msg.ball {
        Some(b) => (
            b.age_ms as f32 / 1000.0,
            [b.relative[0] * 1000.0, b.relative[1] * 1000.0],
        ),
        None => (-1.0, [0.0, 0.0]),
    };
    protocol::gamecontroller::ReturnData {
        player: config.player,
        team: config.team,
        fallen: msg.fallen,
        pose: [msg.pose.x * 1000.0, msg.pose.y * 1000.0, msg.pose.theta],
        ball_age,
        ball,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use protocol::gamecontroller::ControlData;
    use protocol::Pose;

    const TEAM: u8 = 4;
    const PLAYER: u8 = 2;

    fn frame(tick: u64) -> FrameInputMsg {
        let (w, h) = (64u32, 48u32);
        let yuyv = (0..w * h * 2)
            .map(|i| ((i as u64 * 7 + tick * 13) % 251) as u8)
            .collect();
        FrameInputMsg::standing(
            tick,
            w,
            h,
            yuyv,
            Pose {
                x: -1.0,
                y: 0.5,
                theta: 0.3,
            },
            0.3,
        )
    }

    /// Frames at 30 Hz from tick 1 for `seconds`; every effect, with its frame's time.
    fn play(agent: &mut Agent, from_tick: u64, seconds: f64) -> Vec<(u64, Effect)> {
        let mut out = Vec::new();
        let frames = (seconds * 30.0).round() as u64;
        for tick in from_tick..from_tick + frames {
            let time_ms = tick * 1000 / 30;
            for e in agent.handle(Event::Frame {
                msg: frame(tick),
                time_ms,
                wall_ms: time_ms,
            }) {
                out.push((time_ms, e));
            }
        }
        out
    }

    fn published(effects: &[(u64, Effect)], topic: RobotTopic) -> usize {
        effects
            .iter()
            .filter(|(_, e)| matches!(e, Effect::Publish { topic: t, .. } if *t == topic))
            .count()
    }

    #[test]
    fn an_agent_without_a_model_asks_the_team_for_one_at_start_and_only_once() {
        let mut agent = Agent::new(AgentConfig::new(TEAM, PLAYER, RoomAwarenessParams::default()));
        assert_eq!(agent.handle(Event::Start), vec![Effect::AskModel]);
        assert_eq!(agent.handle(Event::NoModel), vec![]);
        assert!(!play(&mut agent, 1, 1.0)
            .iter()
            .any(|(_, e)| *e == Effect::AskModel));
    }

    #[test]
    fn every_frame_is_answered_to_the_robots_software_and_the_status_goes_to_the_team_every_interval() {
        let mut agent = Agent::new(AgentConfig::new(TEAM, PLAYER, RoomAwarenessParams::default()));
        let _ = agent.handle(Event::Start);
        let effects = play(&mut agent, 1, 2.0);
        assert_eq!(published(&effects, RobotTopic::Output), 60);
        // Every 200 ms of frame time: 10 in 2 s (the first at the first frame).
        assert_eq!(published(&effects, RobotTopic::Status), 10, "{effects:?}");
        // No ball in these frames, so no ball message.
        assert_eq!(published(&effects, RobotTopic::Ball), 0);
        // No GameController configured: no status packet.
        assert!(!effects
            .iter()
            .any(|(_, e)| matches!(e, Effect::GameControllerReturn { .. })));
        assert_eq!(agent.counters().frames, 60);
    }

    #[test]
    fn the_status_tells_the_team_a_pose_is_in_doubt_from_a_fall_until_the_team_finds_a_ball_it_saw_since_where_its_teammates_do(
    ) {
        let mut agent = Agent::new(AgentConfig::new(TEAM, PLAYER, RoomAwarenessParams::default()));
        let _ = agent.handle(Event::Start);
        let _ = play(&mut agent, 1, 1.0);
        assert!(!agent.status().expect("a status after frames").pose_in_doubt);
        let mut fallen = frame(31);
        fallen.fallen = true;
        let _ = agent.handle(Event::Frame {
            msg: fallen,
            time_ms: 1033,
            wall_ms: 1033,
        });
        let _ = play(&mut agent, 32, 1.0);
        let status = agent.status().expect("a status after frames");
        assert!(status.pose_in_doubt && !status.fallen, "{status:?}");
        // The team found a ball it saw before the fall where its teammates
        // see it: still in doubt. One it saw since: no longer.
        let agrees = |ball_time_ms| Verdict {
            player: PLAYER,
            ball: BallCheck::Agrees,
            model_mirrored: false,
            mirrored_support: 0.0,
            ball_time_ms,
        };
        agent.judged(&agrees(900));
        assert!(agent.status().is_some_and(|s| s.pose_in_doubt));
        agent.judged(&agrees(1500));
        assert!(agent.status().is_some_and(|s| !s.pose_in_doubt));
    }

    #[test]
    fn a_frame_sent_again_is_answered_again_and_not_processed_twice() {
        let mut agent = Agent::new(AgentConfig::new(TEAM, PLAYER, RoomAwarenessParams::default()));
        let first = agent.handle(Event::Frame {
            msg: frame(7),
            time_ms: 233,
            wall_ms: 233,
        });
        let again = agent.handle(Event::Frame {
            msg: frame(7),
            time_ms: 233,
            wall_ms: 233,
        });
        assert_eq!(frame_result(&again), frame_result(&first));
        assert!(frame_result(&again).is_some());
        // Only the answer, nothing that is due by time.
        assert_eq!(again.len(), 1, "{again:?}");
        assert_eq!(agent.counters().frames, 1);
        assert_eq!(agent.counters().repeated_frames, 1);
    }

    #[test]
    fn the_gamecontroller_gets_the_status_packet_once_a_second_where_its_control_data_came_from() {
        let mut config = AgentConfig::new(TEAM, PLAYER, RoomAwarenessParams::default());
        config.gamecontroller = Some(std::net::SocketAddr::from(([127, 0, 0, 1], 3838)));
        let mut agent = Agent::new(config);
        let control = ControlData::playing([TEAM, 9]);
        let host = std::net::IpAddr::from([10, 0, 4, 1]);
        let _ = agent.handle(Event::GameController {
            packet: &control.to_bytes(),
            from: Some(host),
        });
        assert_eq!(agent.counters().gamecontroller_packets, 1);
        let effects = play(&mut agent, 1, 3.0);
        let returns: Vec<&Effect> = effects
            .iter()
            .map(|(_, e)| e)
            .filter(|e| matches!(e, Effect::GameControllerReturn { .. }))
            .collect();
        assert_eq!(returns.len(), 3, "{returns:?}");
        for r in &returns {
            let Effect::GameControllerReturn { to, packet } = r else {
                unreachable!()
            };
            assert_eq!(
                *to,
                std::net::SocketAddr::new(host, protocol::gamecontroller::RETURN_PORT)
            );
            let data = protocol::gamecontroller::ReturnData::parse(packet).unwrap();
            assert_eq!((data.team, data.player), (TEAM, PLAYER));
        }
        // Heard before the first frame, then at every frame's time: never silent.
        assert_eq!(agent.counters().gamecontroller_timeouts, 0);
        // Sent: counted by the event the node hands back.
        let _ = agent.handle(Event::GameControllerReturnSent);
        assert_eq!(agent.counters().gamecontroller_returns, 1);
    }

    #[test]
    fn a_verdict_that_its_model_is_mirrored_makes_the_agent_ask_for_the_teams_model() {
        let mut agent = Agent::new(AgentConfig::new(TEAM, PLAYER, RoomAwarenessParams::default()));
        let _ = agent.handle(Event::Start);
        let _ = agent.handle(Event::NoModel);
        let _ = play(&mut agent, 1, 0.5);
        let verdict = |player| {
            protocol::encode(&Envelope::new(
                TEAM,
                protocol::auth::SERVER,
                500,
                Body::Verdict(Verdict {
                    player,
                    ball: BallCheck::Unknown,
                    model_mirrored: true,
                    mirrored_support: 0.9,
                    ball_time_ms: 400,
                }),
            ))
            .unwrap()
        };
        // A verdict on a teammate is not about this robot.
        assert_eq!(agent.handle(Event::Verdict(&verdict(PLAYER + 1))), vec![]);
        assert_eq!(
            agent.handle(Event::Verdict(&verdict(PLAYER))),
            vec![Effect::AskModel]
        );
        assert_eq!(agent.counters().verdicts, 1);
    }

    #[test]
    fn the_flag_on_its_model_supports_a_mirrored_pose_until_the_pose_jumps_and_a_mirrored_ball_after_it() {
        let mut agent = Agent::new(AgentConfig::new(TEAM, PLAYER, RoomAwarenessParams::default()));
        let _ = agent.handle(Event::Start);
        let _ = agent.handle(Event::NoModel);
        let _ = play(&mut agent, 1, 0.5);
        let verdict = |ball, support, ball_time_ms| {
            protocol::encode(&Envelope::new(
                TEAM,
                protocol::auth::SERVER,
                ball_time_ms,
                Body::Verdict(Verdict {
                    player: PLAYER,
                    ball,
                    model_mirrored: true,
                    mirrored_support: support,
                    ball_time_ms,
                }),
            ))
            .unwrap()
        };
        let _ = agent.handle(Event::Verdict(&verdict(BallCheck::Unknown, 0.5, 400)));
        assert_eq!(agent.team_support, 0.5, "learned mirrored at the pose it has");
        // The robot flips: its pose turns by half a circle.
        let mut flipped = frame(16);
        flipped.pose.theta -= std::f32::consts::PI;
        let _ = agent.handle(Event::Frame {
            msg: flipped,
            time_ms: 533,
            wall_ms: 533,
        });
        let _ = agent.handle(Event::Verdict(&verdict(BallCheck::Unknown, 0.5, 533)));
        assert_eq!(
            agent.team_support, 0.0,
            "the flag the server still holds is about the pose before the flip"
        );
        let _ = agent.handle(Event::Verdict(&verdict(BallCheck::Mirrored, 0.95, 533)));
        assert_eq!(
            agent.team_support,
            f64::from(0.95f32),
            "its ball seen mirrored since still counts"
        );
    }

    #[test]
    fn a_message_that_is_not_a_frame_is_counted_and_changes_nothing() {
        let mut agent = Agent::new(AgentConfig::new(TEAM, PLAYER, RoomAwarenessParams::default()));
        let _ = agent.handle(Event::Start);
        assert_eq!(agent.handle(Event::Unusable), vec![]);
        assert_eq!(agent.handle(Event::MergedDelta(b"not an envelope")), vec![]);
        assert_eq!(agent.counters().dropped_invalid, 1);
        assert_eq!(agent.counters().frames, 0);
    }

    #[test]
    fn the_teams_tiles_fill_a_robot_that_knows_none_and_not_one_with_a_model_of_its_own() {
        let params = RoomAwarenessParams::default();
        let delta = |index: u16| {
            protocol::encode(&Envelope::new(
                TEAM,
                protocol::auth::SERVER,
                500,
                Body::ModelDelta(protocol::ModelDelta {
                    geometry: protocol::model_wire::geometry_msg(&params.tiles),
                    version: 1,
                    carpet: None,
                    tiles: vec![protocol::TileUpdate {
                        index,
                        count: 5,
                        mean: [1.0 / protocol::BINS as f32; protocol::BINS],
                        variance: [0.01; protocol::BINS],
                    }],
                }),
            ))
            .unwrap()
        };
        let mut agent = Agent::new(AgentConfig::new(TEAM, PLAYER, params.clone()));
        let _ = agent.handle(Event::Start);
        let _ = agent.handle(Event::NoModel);
        let _ = agent.handle(Event::MergedDelta(&delta(0)));
        assert_eq!(
            agent.counters().merged_deltas_applied,
            1,
            "an empty model takes the team's tiles"
        );
        // Now it knows a tile: tiles its teammates learned elsewhere stay out.
        let _ = agent.handle(Event::MergedDelta(&delta(1)));
        assert_eq!(agent.counters().merged_deltas_applied, 1);
    }

    fn match_control(budget: u16) -> Vec<u8> {
        let mut data = ControlData::playing([TEAM, 9]);
        data.teams[0].message_budget = budget;
        data.to_bytes().to_vec()
    }

    /// A match-mode agent whose ball is where teammates 3 and 4 (their parts
    /// every half second, in doubt or not) see it turned: the agent, its flips
    /// (at most one: it stops at the first) and the parts it sent.
    fn match_game_with_teammates(teammates_in_doubt: bool) -> (Agent, usize, usize) {
        use crate::match_mode::MatchParams;
        use protocol::team_part::{PartSealer, RoomPart};
        let key = [3u8; 32];
        let config = AgentConfig {
            match_mode: Some(MatchParams::new(key)),
            ..AgentConfig::new(TEAM, PLAYER, RoomAwarenessParams::default())
        };
        let mut agent = Agent::new(config);
        // No server to ask in a match.
        assert_eq!(agent.handle(Event::Start), vec![]);
        let _ = agent.handle(Event::GameController {
            packet: &match_control(1200),
            from: None,
        });
        let teammates = PartSealer::new(TEAM, key);
        let mut flips = 0;
        let mut parts_out = 0;
        for tick in 1..=150u64 {
            let time_ms = tick * 1000 / 30;
            let mut msg = frame(tick);
            // This robot sees the ball where its teammates see it mirrored.
            msg.ball = Some(protocol::BallObservation {
                relative: [1.0, 0.0],
                field: [-2.5, -1.0],
                age_ms: 0,
                confidence: 0.9,
            });
            let effects = agent.handle(Event::Frame {
                msg,
                time_ms,
                wall_ms: 1_000_000 + time_ms,
            });
            assert!(
                !effects.iter().any(|e| matches!(
                    e,
                    Effect::Publish {
                        topic: RobotTopic::Status | RobotTopic::Ball | RobotTopic::Model,
                        ..
                    }
                )),
                "nothing for a server in a match"
            );
            parts_out += effects
                .iter()
                .filter(|e| matches!(e, Effect::TeamPart(p) if p.len() == 32))
                .count();
            if frame_result(&effects).is_some_and(|r| r.command == Some(CommandKind::FlipPose)) {
                flips += 1;
                break;
            }
            if tick % 15 == 0 {
                for p in [3u8, 4] {
                    let part = teammates.seal(&RoomPart {
                        player: p,
                        fallen: false,
                        penalised: false,
                        flipped: false,
                        in_doubt: teammates_in_doubt,
                        pose: Pose {
                            x: 1.0,
                            y: f32::from(p) - 3.0,
                            theta: 0.0,
                        },
                        confidence_current: 0.95,
                        confidence_mirrored: 0.02,
                        ball: Some(([2.5 + f32::from(p) * 0.1, 1.0], 100)),
                        venue_model: 0,
                        sent_ms: (1_000_000 + time_ms) as u32 + u32::from(p),
                    });
                    let _ = agent.handle(Event::TeamPart(&part));
                }
            }
        }
        (agent, flips, parts_out)
    }

    #[test]
    fn in_match_mode_teammates_whose_pose_is_in_doubt_do_not_flip_a_robot() {
        let (agent, flips, _) = match_game_with_teammates(true);
        assert_eq!(flips, 0, "{:?}", agent.counters());
        assert!(agent.counters().match_mode.parts.opened >= 2);
    }

    #[test]
    fn in_match_mode_a_robot_whose_ball_is_its_teammates_ball_mirrored_flips_without_a_server() {
        use protocol::team_part::{PartSealer, RoomPart};
        let (mut agent, flips, parts_out) = match_game_with_teammates(false);
        assert_eq!(flips, 1, "{:?}", agent.counters());
        let c = agent.counters().match_mode;
        assert!(c.parts.opened >= 2 && c.verdicts > 0, "{c:?}");
        assert!(parts_out >= 1, "its own part went out");
        // A forged part counts as forged and changes nothing.
        let forged = PartSealer::new(TEAM, [4u8; 32]).seal(&RoomPart {
            player: 5,
            fallen: false,
            penalised: false,
            flipped: false,
            in_doubt: false,
            pose: Pose::default(),
            confidence_current: 1.0,
            confidence_mirrored: 0.0,
            ball: None,
            venue_model: 0,
            sent_ms: 1_010_000,
        });
        let _ = agent.handle(Event::TeamPart(&forged));
        assert_eq!(agent.counters().match_mode.parts.forged, 1);
    }
}

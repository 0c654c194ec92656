//! The robot agent's Zenoh node: takes camera frames with the robot's state from
//! the robot's own software (`robot/{player}/input`), runs the room awareness on
//! them, and talks to the team server. It only wires data; the algorithm is
//! [`RoomAwareness`].
//!
//! * every frame: a [`FrameResult`] on `robot/{player}/output`, and the command, if
//!   any, on `robot/{player}/command`;
//! * every `status_interval` of frame time: the status (and the ball, if seen) on
//!   `robot/{player}/status|ball`;
//! * every `model_interval` of frame time: the tiles it learned itself since the
//!   last delta on `robot/{player}/model` (never the team's tiles it took: the
//!   server hears each robot's own view);
//!
//! The agent runs on the frames' clock (the input envelope's `time_ms`, the
//! robot's time at capture), not on its own wall clock: what it does follows the
//! frames, so a lock-step simulation faster than real time sees the same agent as
//! a robot does.
//! * at start without a model, on getting up and on return from a penalty: a query
//!   for the merged model (with a timeout), used at once: as the model when it has
//!   none, else to fill the tiles it has not seen;
//! * merged-model deltas fill the tiles this robot has not seen, with little weight;
//! * the server's verdict on this robot feeds the behaviour controller; a verdict
//!   that its model is mirrored (it learned while mirrored) replaces its model with
//!   the team's;
//! * with a GameController address, its control data: no learning while the
//!   robot is penalised or the game is not being played, the team's model on
//!   return from a penalty; packets of another length, header or version, or of
//!   a game without the robot's team, are ignored and counted; with each status,
//!   the status packet (pose, fallen, ball) back to the GameController's host;
//! * a liveliness token `alive/{player}` while running. With the server
//!   unreachable it keeps working alone; when the server's token appears again it
//!   sends its whole model once more.

use std::time::Duration;

use protocol::keys::{self, RobotTopic};
use protocol::{
    decode, encode, Body, CommandKind, CommandRecord, Envelope, FrameInputMsg, FrameResult, RobotStatus,
};
use tracing::{debug, info, warn};

use crate::camera::HeadAngles;
use crate::controller::{Command, RobotState};
use crate::frames::RobotPose;
use crate::histogram::PixelRect;
use crate::image::YuyvImage;
use crate::params::RoomAwarenessParams;
use crate::pipeline::{FrameInput, FrameOutput, RoomAwareness};
use crate::team::{apply, model_from_snapshot, DeltaTracker};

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
    /// Port of the GameController host the status packet goes to (with each
    /// status, once a control packet told where the GameController is).
    pub gamecontroller_return_port: u16,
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
}

fn kind(c: Command) -> CommandKind {
    match c {
        Command::FlipPose => CommandKind::FlipPose,
        Command::PurgeReflection => CommandKind::PurgeReflection,
        Command::ResetOrientation => CommandKind::ResetOrientation,
    }
}

struct Agent {
    config: AgentConfig,
    ra: RoomAwareness,
    deltas: DeltaTracker,
    last_output: FrameOutput,
    last_input: Option<FrameInputMsg>,
    last_result: Option<FrameResult>,
    team_support: f64,
    /// The last verdict found this robot's ball where its teammates see it.
    team_confirms: bool,
    /// Frame time (ms) of the last jump of the pose: balls sent before it were
    /// seen from another pose.
    jumped_at_ms: u64,
    /// Frame time of the last frame, and when the last verdict came (frame time).
    last_time_s: f64,
    verdict_at_s: f64,
    sequence: u32,
    counters: AgentCounters,
    was_fallen: bool,
    was_penalised: bool,
    needs_model: bool,
    /// The model to come replaces one the team found mirrored.
    model_mirrored: bool,
    /// The last verdict said this robot's model is mirrored.
    flagged: bool,
    /// What the GameController says: the game is being played, this robot is
    /// penalised.
    gc_playing: bool,
    gc_penalised: bool,
    /// Where the GameController's packets come from.
    gc_host: Option<std::net::IpAddr>,
    /// Frame time (seconds) at which the next status and model delta are due.
    next_status_s: f64,
    next_model_s: f64,
}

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

impl Agent {
    fn envelope(&mut self, body: Body) -> Envelope {
        self.sequence = self.sequence.wrapping_add(1);
        // The frames' clock (the robot's), so that the server's verdicts can
        // name the ball they judged.
        Envelope::new(
            self.config.team,
            self.config.player,
            self.sequence,
            (self.last_time_s.max(0.0) * 1000.0).round() as u64,
            body,
        )
    }

    /// One frame, captured at `time_s` on the robot's clock, through the room
    /// awareness.
    fn frame(&mut self, msg: FrameInputMsg, time_s: f64) -> Option<FrameResult> {
        let Ok(image) = YuyvImage::new(msg.width, msg.height, &msg.yuyv) else {
            self.counters.dropped_invalid += 1;
            return None;
        };
        let occluders: Vec<PixelRect> = msg
            .occluders
            .iter()
            .map(|r| PixelRect {
                u0: r.u0,
                v0: r.v0,
                u1: r.u1,
                v1: r.v1,
            })
            .collect();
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
            if moved > POSE_JUMP_M || turned > POSE_JUMP_RAD {
                self.verdict_at_s = f64::NEG_INFINITY;
                self.jumped_at_ms = (time_s.max(0.0) * 1000.0).round() as u64;
            }
        }
        let fresh = (time_s - self.verdict_at_s).abs() <= VERDICT_TTL_S;
        let input = FrameInput {
            odometry_rotation: f64::from(msg.odometry_rotation),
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
            },
            ..FrameInput::new(time_s, image, pose, head)
        };
        self.last_time_s = time_s;
        // No learning while penalised or while the game is not being played.
        self.ra
            .set_training_enabled(!msg.penalised && !self.gc_penalised && self.gc_playing);
        let out = self.ra.update(&input);
        self.counters.frames += 1;
        // Getting up, coming back from a penalty: ask the team.
        if (self.was_fallen && !msg.fallen) || (self.was_penalised && !msg.penalised) {
            self.needs_model = true;
        }
        self.was_fallen = msg.fallen;
        self.was_penalised = msg.penalised;
        self.last_output = out;
        let result = FrameResult {
            tick: msg.tick,
            confidence_current: out.confidences.current.clamp(0.0, 1.0) as f32,
            confidence_mirrored: out.confidences.mirrored.clamp(0.0, 1.0) as f32,
            command: out.command.map(kind),
            trained: out.trained,
        };
        self.last_input = Some(msg);
        Some(result)
    }

    /// A GameController control packet.
    fn gamecontroller(&mut self, bytes: &[u8]) {
        let data = match protocol::gamecontroller::ControlData::parse(bytes) {
            Ok(d) => d,
            Err(e) => {
                self.counters.gamecontroller_ignored += 1;
                debug!(error = %e, "GameController packet ignored");
                return;
            }
        };
        let Some(penalty) = data.penalty(self.config.team, self.config.player) else {
            // Another game's packet.
            self.counters.gamecontroller_ignored += 1;
            return;
        };
        self.counters.gamecontroller_packets += 1;
        self.gc_playing = data.state == protocol::gamecontroller::GameState::Playing;
        let penalised = penalty != 0;
        if self.gc_penalised && !penalised {
            // Back from a penalty: the team's model.
            self.needs_model = true;
        }
        self.gc_penalised = penalised;
    }

    fn status(&self) -> Option<RobotStatus> {
        let msg = self.last_input.as_ref()?;
        Some(RobotStatus {
            pose: msg.pose,
            spread: msg.spread,
            confidence_current: self.last_output.confidences.current.clamp(0.0, 1.0) as f32,
            confidence_mirrored: self.last_output.confidences.mirrored.clamp(0.0, 1.0) as f32,
            fallen: msg.fallen,
            penalised: msg.penalised,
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

async fn publish(session: &zenoh::Session, agent: &mut Agent, topic: RobotTopic, body: Body) {
    let key = keys::robot(agent.config.team, agent.config.player, topic);
    let envelope = agent.envelope(body);
    // A frame's result must arrive (a lock-step simulator waits for it); status
    // and the rest may be dropped under congestion, the next one follows.
    let congestion = if topic == RobotTopic::Output {
        zenoh::qos::CongestionControl::Block
    } else {
        zenoh::qos::CongestionControl::Drop
    };
    match encode(&envelope) {
        Ok(bytes) => {
            if let Err(e) = session.put(&key, bytes).congestion_control(congestion).await {
                debug!(key, error = %e, "cannot publish");
            }
        }
        Err(e) => warn!(key, error = %e, "cannot encode"),
    }
}

/// The status packet for the GameController from the latest frame's state.
fn return_data(config: &AgentConfig, msg: &FrameInputMsg) -> protocol::gamecontroller::ReturnData {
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

/// Asks the team server for the merged model; `true` if one came and was used.
async fn fetch_model(session: &zenoh::Session, agent: &mut Agent) -> bool {
    let team = agent.config.team;
    let Ok(replies) = session
        .get(keys::server_model(team))
        .timeout(agent.config.query_timeout)
        .await
    else {
        return false;
    };
    let deadline = agent.config.query_timeout + Duration::from_millis(200);
    while let Ok(Ok(reply)) = tokio::time::timeout(deadline, replies.recv_async()).await {
        let Ok(sample) = reply.result() else { continue };
        match decode(&sample.payload().to_bytes(), team) {
            Ok(Envelope {
                body: Body::ModelSnapshot(s),
                ..
            }) => match model_from_snapshot(&s, &agent.config.params.tiles) {
                Ok(model) if model.known_tiles() > 0 => {
                    let used = if agent.model_mirrored {
                        agent.ra.replace_mirrored_model(model, agent.last_time_s)
                    } else if agent.ra.model().known_tiles() == 0 {
                        agent.ra.set_model(model)
                    } else {
                        // After a fall or a penalty its own model is still good:
                        // the team's fills only what it has not seen.
                        let mut own = agent.ra.model().clone();
                        let unseen: Vec<protocol::TileUpdate> = s
                            .tiles
                            .iter()
                            .filter(|u| {
                                own.tiles()
                                    .get(usize::from(u.index))
                                    .is_some_and(|t| t.count == 0)
                            })
                            .map(|u| protocol::TileUpdate {
                                count: u.count.min(FILLED_TILE_COUNT),
                                ..*u
                            })
                            .collect();
                        apply(&mut own, &unseen);
                        if own.carpet().is_none() {
                            own.set_carpet(model.carpet());
                        }
                        agent.ra.set_model(own)
                    };
                    if used.is_ok() {
                        agent.counters.merged_models_received += 1;
                        if agent.model_mirrored {
                            agent.counters.models_replaced += 1;
                        }
                        agent.model_mirrored = false;
                        info!(tiles = s.tiles.len(), "merged model received");
                        return true;
                    }
                }
                Ok(_) => {}
                Err(e) => warn!(error = %e, "merged model refused"),
            },
            Ok(_) => agent.counters.dropped_invalid += 1,
            Err(e) => {
                agent.counters.dropped_invalid += 1;
                debug!(error = %e, "invalid reply");
            }
        }
    }
    false
}

/// Runs the agent on an open session until `shutdown` completes.
pub async fn run(
    session: zenoh::Session,
    config: AgentConfig,
    shutdown: impl std::future::Future<Output = ()>,
) -> anyhow::Result<AgentCounters> {
    let (team, player) = (config.team, config.player);
    let z = |e: zenoh::Error| anyhow::anyhow!("zenoh: {e}");
    let inputs = session
        .declare_subscriber(keys::robot(team, player, RobotTopic::Input))
        .await
        .map_err(z)?;
    let merged = session
        .declare_subscriber(keys::server_model(team))
        .await
        .map_err(z)?;
    let verdicts = session
        .declare_subscriber(keys::crosscheck(team, player))
        .await
        .map_err(z)?;
    let _token = session
        .liveliness()
        .declare_token(keys::alive(team, player))
        .await
        .map_err(z)?;
    let server_alive = session
        .liveliness()
        .declare_subscriber(keys::alive_server(team))
        .history(true)
        .await
        .map_err(z)?;
    let mut agent = Agent {
        ra: RoomAwareness::new(&config.params),
        deltas: DeltaTracker::new(),
        last_output: FrameOutput::default(),
        last_input: None,
        last_result: None,
        team_support: 0.0,
        team_confirms: false,
        jumped_at_ms: 0,
        last_time_s: 0.0,
        verdict_at_s: f64::NEG_INFINITY,
        sequence: 0,
        counters: AgentCounters::default(),
        was_fallen: false,
        was_penalised: false,
        needs_model: true,
        model_mirrored: false,
        flagged: false,
        gc_playing: true,
        gc_penalised: false,
        gc_host: None,
        next_status_s: f64::NEG_INFINITY,
        next_model_s: f64::NEG_INFINITY,
        config: config.clone(),
    };
    let gc_socket = match config.gamecontroller {
        Some(addr) => Some(
            tokio::net::UdpSocket::bind(addr)
                .await
                .map_err(|e| anyhow::anyhow!("cannot listen for the GameController on {addr}: {e}"))?,
        ),
        None => None,
    };
    let mut gc_buf = [0u8; 512];
    tokio::pin!(shutdown);
    info!(team, player, "robot agent running");
    loop {
        if agent.needs_model {
            // Without a model, after a fall or a penalty, or with a model the team
            // found mirrored: the team's model, if any.
            agent.needs_model = false;
            if !fetch_model(&session, &mut agent).await {
                debug!("no merged model; learning alone");
                if agent.model_mirrored {
                    // The next verdict that says so asks again.
                    agent.model_mirrored = false;
                    agent.flagged = false;
                }
            }
        }
        tokio::select! {
            _ = &mut shutdown => break,
            received = async {
                match &gc_socket {
                    Some(socket) => socket.recv_from(&mut gc_buf).await,
                    None => std::future::pending().await,
                }
            } => {
                match received {
                    Ok((n, from)) => {
                        let used = agent.counters.gamecontroller_packets;
                        agent.gamecontroller(&gc_buf[..n]);
                        if agent.counters.gamecontroller_packets > used {
                            agent.gc_host = Some(from.ip());
                        }
                    }
                    Err(e) => debug!(error = %e, "GameController socket"),
                }
            }
            sample = inputs.recv_async() => {
                let Ok(sample) = sample else { break };
                match decode(&sample.payload().to_bytes(), team) {
                    Ok(Envelope { body: Body::FrameInput(msg), player: p, time_ms, .. }) if p == player => {
                        let now = time_ms as f64 * 1e-3;
                        // A lock-step sender repeats a frame whose answer it missed:
                        // the same answer again, the frame not processed twice.
                        if let Some(last) = agent.last_result.filter(|r| msg.tick != 0 && r.tick == msg.tick) {
                            agent.counters.repeated_frames += 1;
                            publish(&session, &mut agent, RobotTopic::Output, Body::FrameResult(last)).await;
                            continue;
                        }
                        if let Some(result) = agent.frame(msg, now) {
                            agent.last_result = Some(result);
                            if let Some(c) = result.command {
                                agent.counters.commands += 1;
                                let record = CommandRecord {
                                    command: c,
                                    confidence_current: result.confidence_current,
                                    confidence_mirrored: result.confidence_mirrored,
                                };
                                publish(&session, &mut agent, RobotTopic::Command, Body::Command(record)).await;
                            }
                            publish(&session, &mut agent, RobotTopic::Output, Body::FrameResult(result)).await;
                            if due(&mut agent.next_status_s, now, config.status_interval) {
                                if let Some(s) = agent.status() {
                                    publish(&session, &mut agent, RobotTopic::Status, Body::Status(s)).await;
                                    if let Some(ball) = agent.last_input.as_ref().and_then(|m| m.ball) {
                                        publish(&session, &mut agent, RobotTopic::Ball, Body::Ball(ball)).await;
                                    }
                                    if let (Some(socket), Some(host), Some(msg)) = (&gc_socket, agent.gc_host, agent.last_input.as_ref()) {
                                        let ret = return_data(&config, msg);
                                        let to = std::net::SocketAddr::new(host, config.gamecontroller_return_port);
                                        match socket.send_to(&ret.to_bytes(), to).await {
                                            Ok(_) => agent.counters.gamecontroller_returns += 1,
                                            Err(e) => debug!(error = %e, "cannot send the GameController status"),
                                        }
                                    }
                                }
                            }
                            if due(&mut agent.next_model_s, now, config.model_interval) {
                                if let Some(delta) = agent.deltas.delta(agent.ra.own_model()) {
                                    publish(&session, &mut agent, RobotTopic::Model, Body::ModelDelta(delta)).await;
                                }
                            }
                        }
                    }
                    _ => agent.counters.dropped_invalid += 1,
                }
            }
            sample = merged.recv_async() => {
                let Ok(sample) = sample else { break };
                if let Ok(Envelope { body: Body::ModelDelta(d), .. }) = decode(&sample.payload().to_bytes(), team) {
                    if crate::team::same_geometry(&d.geometry, &config.params.tiles) {
                        // Take the team's statistics where this robot knows nothing,
                        // with little weight: a tile looks a little different from
                        // every place on the field, and once the robot sees it, its
                        // own view should win quickly.
                        let mine = agent.ra.model();
                        let better: Vec<_> = d
                            .tiles
                            .iter()
                            .filter(|u| u.count > 0 && mine.tiles().get(usize::from(u.index)).is_some_and(|t| t.count == 0))
                            .map(|u| protocol::TileUpdate { count: u.count.min(FILLED_TILE_COUNT), ..*u })
                            .collect();
                        if !better.is_empty() {
                            let mut model = mine.clone();
                            apply(&mut model, &better);
                            if model.carpet().is_none() {
                                model.set_carpet(d.carpet);
                            }
                            if agent.ra.set_model(model).is_ok() {
                                agent.counters.merged_deltas_applied += 1;
                            }
                        }
                    }
                }
            }
            token = server_alive.recv_async() => {
                let Ok(token) = token else { break };
                if token.kind() == zenoh::sample::SampleKind::Put {
                    // The server is (back) up: it gets the whole model again, and a
                    // robot still without a model asks for the team's.
                    info!("team server present");
                    agent.deltas.resend_all();
                    agent.needs_model = agent.ra.model().known_tiles() == 0;
                } else {
                    info!("team server absent; working alone");
                }
            }
            sample = verdicts.recv_async() => {
                let Ok(sample) = sample else { break };
                if let Ok(Envelope { body: Body::Verdict(v), .. }) = decode(&sample.payload().to_bytes(), team) {
                    if v.player == player {
                        agent.counters.verdicts += 1;
                        if v.model_mirrored && !agent.flagged {
                            // The team says this robot learned the room turned: its
                            // own model is no good; the team's replaces it.
                            info!("the team server says this robot's model is mirrored; taking the team's");
                            agent.needs_model = true;
                            agent.model_mirrored = true;
                        }
                        agent.flagged = v.model_mirrored;
                        if v.ball_time_ms >= agent.jumped_at_ms {
                            agent.team_support = f64::from(v.mirrored_support);
                            agent.team_confirms = v.ball == protocol::BallCheck::Agrees;
                            agent.verdict_at_s = agent.last_time_s;
                        }
                    }
                }
            }
        }
    }
    info!(counters = ?agent.counters, "robot agent stopped");
    Ok(agent.counters)
}

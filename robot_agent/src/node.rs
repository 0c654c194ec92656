//! The robot agent's Zenoh node: takes camera frames with the robot's state from
//! the robot's own software (`robot/{player}/input`), runs the room awareness on
//! them, and talks to the team server. It only decodes, calls and publishes:
//! each frame and message is one [`Agent::handle`] call (no I/O) whose effects
//! it carries out, the algorithm
//! [`crate::pipeline::RoomAwareness`]; with `record`, everything it hands the
//! agent goes to an MCAP file too ([`crate::record`]).
//!
//! * every frame: a [`protocol::FrameResult`] on `robot/{player}/output`, and the command, if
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
//!
//! With credentials, everything it sends is sealed with the robot's identity,
//! and it takes only what passes its [`Opener`]: merged models, replies and
//! verdicts signed by the team's server, camera frames signed with the robot's
//! own key (its own software), each fresh and new. A forged reply to the model
//! query (another process may answer on the same key) is dropped and the next
//! reply is taken.

use std::time::Duration;

use protocol::auth::{wall_ms, Opener, Sealer, SERVER};
use protocol::keys::{self, RobotTopic};
use protocol::{Body, Envelope};
use tracing::{debug, info, warn};

use crate::agent::{Agent, Effect, Event};
pub use crate::agent::{AgentConfig, AgentCounters};
use crate::record::Recorder;

/// What the node keeps besides the agent: its sessions and its seal.
struct Link {
    /// The team's session (server, teammates).
    session: zenoh::Session,
    /// The session of the robot's own software: frames in, results out.
    robot: zenoh::Session,
    sealer: Sealer,
    opener: Opener,
}

async fn publish(link: &mut Link, agent: &Agent, topic: RobotTopic, body: Body) {
    let config = agent.config();
    let key = keys::robot(config.team, config.player, topic);
    // A frame's result must arrive (a lock-step simulator waits for it); status
    // and the rest may be dropped under congestion, the next one follows.
    let congestion = if topic == RobotTopic::Output {
        zenoh::qos::CongestionControl::Block
    } else {
        zenoh::qos::CongestionControl::Drop
    };
    // Results go to the robot's own software; the rest is for the team.
    let session = if topic == RobotTopic::Output {
        &link.robot
    } else {
        &link.session
    };
    match link.sealer.seal(&key, agent.time_ms(), wall_ms(), body) {
        Ok(bytes) => {
            if let Err(e) = session.put(&key, bytes).congestion_control(congestion).await {
                debug!(key, error = %e, "cannot publish");
            }
        }
        Err(e) => warn!(key, error = %e, "cannot encode"),
    }
}

/// Asks the team server for the merged model and hands the replies that are
/// the server's to the agent until one is taken (each recorded, if recording).
/// Every queryable on the key is asked and every reply kept apart (no
/// consolidation), so a forged one cannot displace the server's.
async fn fetch_model(
    link: &mut Link,
    agent: &mut Agent,
    recorder: &mut Option<Recorder>,
    ask_again: &mut bool,
) {
    let team = agent.config().team;
    let timeout = agent.config().query_timeout;
    let key = keys::server_model(team);
    let asked = link
        .session
        .get(&key)
        .target(zenoh::query::QueryTarget::All)
        .consolidation(zenoh::query::ConsolidationMode::None)
        .timeout(timeout)
        .await;
    if let Ok(replies) = asked {
        let deadline = timeout + Duration::from_millis(200);
        while let Ok(Ok(reply)) = tokio::time::timeout(deadline, replies.recv_async()).await {
            let Ok(sample) = reply.result() else { continue };
            let payload = sample.payload().to_bytes();
            let inner = match link.opener.open(&key, SERVER, &payload, wall_ms()) {
                Ok(opened) => opened.inner,
                Err(e) => {
                    warn!(error = %e, "a reply to the model query refused");
                    continue;
                }
            };
            record(recorder, |r| {
                r.team_message(crate::record::TeamEvent::ModelReply, inner)
            });
            let effects = agent.handle(Event::ModelReply(inner));
            *ask_again |= effects.contains(&Effect::AskModel);
            if effects.contains(&Effect::ModelTaken) {
                return;
            }
        }
    }
    record(recorder, |r| {
        r.team_message(crate::record::TeamEvent::NoModel, &[])
    });
    let effects = agent.handle(Event::NoModel);
    *ask_again |= effects.contains(&Effect::AskModel);
}

/// Carries out what the agent asked for; a query for the model is noted in
/// `ask_model` (made at the top of the loop).
async fn carry_out(
    link: &mut Link,
    agent: &mut Agent,
    gc_socket: &Option<tokio::net::UdpSocket>,
    effects: Vec<Effect>,
    ask_model: &mut bool,
) {
    for effect in effects {
        match effect {
            Effect::Publish { topic, body } => publish(link, agent, topic, body).await,
            Effect::GameControllerReturn { to, packet } => {
                let Some(socket) = gc_socket else { continue };
                match socket.send_to(&packet, to).await {
                    Ok(_) => {
                        let _ = agent.handle(Event::GameControllerReturnSent);
                    }
                    Err(e) => debug!(error = %e, "cannot send the GameController status"),
                }
            }
            Effect::AskModel => *ask_model = true,
            Effect::ModelTaken => {}
            Effect::TeamPart(part) => {
                let config = agent.config();
                let key = keys::team_part_out(config.team, config.player);
                if let Err(e) = link.robot.put(&key, part).await {
                    debug!(error = %e, "cannot hand the team-message part to the robot's software");
                }
            }
        }
    }
}

/// Writes to the recording, if any; a recording that fails is closed with a
/// warning (the agent goes on).
fn record(recorder: &mut Option<Recorder>, write: impl FnOnce(&mut Recorder) -> anyhow::Result<()>) {
    if let Some(r) = recorder {
        if let Err(e) = write(r) {
            warn!(error = %e, "recording stopped");
            *recorder = None;
        }
    }
}

/// Runs the agent on an open session (the team's and the robot software's at
/// once) until `shutdown` completes.
pub async fn run(
    session: zenoh::Session,
    config: AgentConfig,
    shutdown: impl std::future::Future<Output = ()>,
) -> anyhow::Result<AgentCounters> {
    run_with_robot_link(session.clone(), session, config, shutdown).await
}

/// Runs the agent with the team on `session` and the robot's own software on
/// `robot` (a session on the robot's loopback): camera frames come in and
/// results go out only there, so they never cross the team's link.
pub async fn run_with_robot_link(
    session: zenoh::Session,
    robot: zenoh::Session,
    config: AgentConfig,
    shutdown: impl std::future::Future<Output = ()>,
) -> anyhow::Result<AgentCounters> {
    let (team, player) = (config.team, config.player);
    if let Some(c) = &config.credentials {
        c.check_speaker(team, player).map_err(anyhow::Error::msg)?;
    }
    let mut link = Link {
        session: session.clone(),
        robot: robot.clone(),
        sealer: Sealer::new(team, player, config.credentials.as_ref()),
        opener: Opener::new(team, config.credentials.as_ref(), config.max_skew_ms),
    };
    let z = |e: zenoh::Error| anyhow::anyhow!("zenoh: {e}");
    let mut recorder = match &config.record {
        Some(path) => Some(Recorder::create(path, &config)?),
        None => None,
    };
    let inputs = robot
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
    // Match mode: teammates' parts as the robot's software received them.
    let parts = robot
        .declare_subscriber(keys::team_part_in(team, player))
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
    let gc_socket = match config.gamecontroller {
        Some(addr) => Some(
            tokio::net::UdpSocket::bind(addr)
                .await
                .map_err(|e| anyhow::anyhow!("cannot listen for the GameController on {addr}: {e}"))?,
        ),
        None => None,
    };
    let mut agent = Agent::new(config.clone());
    let mut gc_buf = [0u8; 512];
    tokio::pin!(shutdown);
    info!(team, player, "robot agent running");
    let mut ask_model = false;
    let start = agent.handle(Event::Start);
    carry_out(&mut link, &mut agent, &gc_socket, start, &mut ask_model).await;
    loop {
        if std::mem::take(&mut ask_model) {
            fetch_model(&mut link, &mut agent, &mut recorder, &mut ask_model).await;
        }
        let effects = tokio::select! {
            _ = &mut shutdown => break,
            received = async {
                match &gc_socket {
                    Some(socket) => socket.recv_from(&mut gc_buf).await,
                    None => std::future::pending().await,
                }
            } => {
                match received {
                    Ok((n, from)) => {
                        record(&mut recorder, |r| r.team_message(crate::record::TeamEvent::GameController, &gc_buf[..n]));
                        agent.handle(Event::GameController { packet: &gc_buf[..n], from: Some(from.ip()) })
                    }
                    Err(e) => {
                        debug!(error = %e, "GameController socket");
                        continue;
                    }
                }
            }
            sample = inputs.recv_async() => {
                let Ok(sample) = sample else { break };
                let payload = sample.payload().to_bytes();
                let opened = link.opener.open(sample.key_expr().as_str(), player, &payload, wall_ms());
                match opened {
                    Ok(protocol::auth::Opened { envelope: Envelope { body: Body::FrameInput(msg), time_ms, wall_ms, .. }, .. }) => {
                        record(&mut recorder, |r| {
                            r.set_wall_clock(time_ms, wall_ms);
                            r.input(&msg, time_ms)
                        });
                        let frames = agent.counters().frames;
                        let effects = agent.handle(Event::Frame { msg, time_ms, wall_ms });
                        if agent.counters().frames > frames {
                            if let Some(result) = agent.last_result().copied() {
                                record(&mut recorder, |r| r.result(&result, time_ms, agent.last_output(), agent.room_awareness()));
                            }
                        }
                        effects
                    }
                    other => {
                        if let Err(e) = other {
                            debug!(error = %e, "camera frame refused");
                        }
                        agent.handle(Event::Unusable)
                    }
                }
            }
            sample = merged.recv_async() => {
                let Ok(sample) = sample else { break };
                let payload = sample.payload().to_bytes();
                match link.opener.open(sample.key_expr().as_str(), SERVER, &payload, wall_ms()) {
                    Ok(opened) => {
                        record(&mut recorder, |r| r.team_message(crate::record::TeamEvent::MergedDelta, opened.inner));
                        agent.handle(Event::MergedDelta(opened.inner))
                    }
                    Err(e) => {
                        debug!(error = %e, "merged delta refused");
                        continue;
                    }
                }
            }
            token = server_alive.recv_async() => {
                let Ok(token) = token else { break };
                let present = token.kind() == zenoh::sample::SampleKind::Put;
                let event = if present { crate::record::TeamEvent::ServerPresent } else { crate::record::TeamEvent::ServerAbsent };
                record(&mut recorder, |r| r.team_message(event, &[]));
                agent.handle(Event::ServerPresence(present))
            }
            sample = verdicts.recv_async() => {
                let Ok(sample) = sample else { break };
                let payload = sample.payload().to_bytes();
                match link.opener.open(sample.key_expr().as_str(), SERVER, &payload, wall_ms()) {
                    Ok(opened) => {
                        record(&mut recorder, |r| r.team_message(crate::record::TeamEvent::Verdict, opened.inner));
                        agent.handle(Event::Verdict(opened.inner))
                    }
                    Err(e) => {
                        warn!(error = %e, "verdict refused");
                        continue;
                    }
                }
            }
            sample = parts.recv_async() => {
                let Ok(sample) = sample else { break };
                let payload = sample.payload().to_bytes();
                record(&mut recorder, |r| r.team_message(crate::record::TeamEvent::TeamPart, &payload));
                agent.handle(Event::TeamPart(&payload))
            }
        };
        carry_out(&mut link, &mut agent, &gc_socket, effects, &mut ask_model).await;
    }
    if let Some(r) = recorder.take() {
        match r.finish(agent.room_awareness()) {
            Ok(path) => info!(path = %path.display(), "recording written"),
            Err(e) => warn!(error = %e, "the recording could not be finished"),
        }
    }
    agent.set_opened(link.opener.counters().clone());
    let counters = agent.counters().clone();
    info!(counters = ?counters, "robot agent stopped");
    Ok(counters)
}

//! The team server's Zenoh node: wires messages into the [`Merger`] and the
//! [`CrossCheck`] and publishes what they say. One `select!` loop, as Zenoh's
//! `z_storage` example: a subscriber for each robot key it uses (status, ball,
//! model, command; never the camera frames), a queryable answering the full
//! merged model, a liveliness subscriber for presence, and timers for
//! publishing and for writing the model file.
//!
//! Every message it takes passes its [`Opener`] (with credentials: signed by
//! that player's key on the roster; always: fresh and not seen before), and
//! comes from a robot that is present (its liveliness token is up): one
//! identity, one vote. Everything it sends is sealed with its own identity.

use std::collections::{BTreeMap, BTreeSet};
use std::path::PathBuf;
use std::time::{Duration, Instant};

use protocol::auth::{wall_ms, Credentials, Opener, Refused, Sealer, DEFAULT_MAX_SKEW_MS, SERVER};
use protocol::keys::{self, RobotTopic};
use protocol::model_wire::{snapshot, DeltaTracker};
use protocol::{Body, ProtocolError};
use room_awareness::tiles::TileParams;
use tracing::{debug, info, warn};
use zenoh::sample::SampleKind;

use crate::crosscheck::{CrossCheck, CrossCheckParams};
use crate::merge::{MergeParams, Merger, Outcome};
use crate::store::{Loaded, ModelStore, Provenance};

/// Settings of the server.
#[derive(Clone, Debug)]
pub struct ServerConfig {
    pub team: u8,
    /// Where the merged model is kept; `None`: memory only.
    pub model_path: Option<PathBuf>,
    /// How often merged-model deltas, the team ball and verdicts go out.
    pub publish_interval: Duration,
    /// How often the merged model is written (when it changed).
    pub snapshot_interval: Duration,
    /// How often the counters go to the log (`info`).
    pub status_interval: Duration,
    pub tiles: TileParams,
    pub merge: MergeParams,
    pub crosscheck: CrossCheckParams,
    /// The server's identity and the team's roster; `None`: messages are
    /// neither signed nor checked (loopback or `--insecure` only).
    pub credentials: Option<Credentials>,
    /// How far a sender's wall clock may be from the server's, ms.
    pub max_skew_ms: u64,
    /// Where to listen for the GameController's control data (UDP, e.g.
    /// `0.0.0.0:3838`): while it is heard, only the robots it lists as playing
    /// (not substitutes) vote ([`crate::playing`]).
    pub gamecontroller: Option<std::net::SocketAddr>,
}

impl Default for ServerConfig {
    fn default() -> Self {
        Self {
            team: 1,
            model_path: None,
            publish_interval: Duration::from_millis(200),
            snapshot_interval: Duration::from_secs(10),
            status_interval: Duration::from_secs(10),
            tiles: TileParams::default(),
            merge: MergeParams::default(),
            crosscheck: CrossCheckParams::default(),
            credentials: None,
            max_skew_ms: DEFAULT_MAX_SKEW_MS,
            gamecontroller: None,
        }
    }
}

/// What the server counted.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct Counters {
    pub received: u64,
    /// Dropped because they could not be decoded or validated.
    pub dropped_invalid: u64,
    /// Dropped because of another format version.
    pub dropped_version: u64,
    /// Dropped because of another team, or a key that is not a robot's.
    pub dropped_foreign: u64,
    /// Dropped because no valid signature of a player on the roster was on
    /// them, or the key's player is not the envelope's.
    pub dropped_unauthenticated: u64,
    /// Dropped because the sender's clock was too far from the server's.
    pub dropped_stale: u64,
    /// Dropped because their sequence number was seen before (replays).
    pub dropped_replayed: u64,
    /// Dropped because their robot is not present (no liveliness token).
    pub dropped_absent: u64,
    /// Dropped because the GameController lists their robot as a substitute.
    pub dropped_not_playing: u64,
    /// GameController packets used (of this team's game) and ignored.
    pub gamecontroller_packets: u64,
    pub gamecontroller_ignored: u64,
    /// Dropped unread because the queue of received messages was full (a
    /// flood): [`QUEUE`] messages wait at most.
    pub dropped_queue_full: u64,
    pub contributions_accepted: u64,
    pub contributions_rejected_mirrored: u64,
    pub queries_answered: u64,
    pub snapshots_written: u64,
    pub snapshot_failures: u64,
    /// Robots seen arriving and leaving (liveliness tokens).
    pub robots_present: u64,
    pub robots_absent: u64,
}

/// How many received messages wait for the loop at most.
pub const QUEUE: usize = 4096;

/// The server's state between messages.
struct State {
    config: ServerConfig,
    merger: Merger,
    crosscheck: CrossCheck,
    deltas: DeltaTracker,
    present: BTreeSet<u8>,
    playing: crate::playing::Playing,
    opener: Opener,
    sealer: Sealer,
    started: Instant,
    counters: Counters,
    store: Option<ModelStore>,
    saved_version: u32,
}

impl State {
    fn now_ms(&self) -> u64 {
        self.started.elapsed().as_millis() as u64
    }

    /// The wire bytes of a message on `key`.
    fn seal(&mut self, key: &str, body: Body) -> Result<Vec<u8>, ProtocolError> {
        let now = self.now_ms();
        self.sealer.seal(key, now, wall_ms(), body)
    }

    fn handle(&mut self, key: &str, bytes: &[u8], now_wall_ms: u64) {
        self.counters.received += 1;
        let Some((team, player, topic)) = keys::parse_robot(key) else {
            self.counters.dropped_foreign += 1;
            return;
        };
        if team != self.config.team {
            self.counters.dropped_foreign += 1;
            return;
        }
        let envelope = match self.opener.open(key, player, bytes, now_wall_ms) {
            Ok(o) => o.envelope,
            Err(Refused::Invalid(ProtocolError::UnsupportedVersion { found })) => {
                self.counters.dropped_version += 1;
                debug!(key, found, "message of another format version dropped");
                return;
            }
            Err(Refused::Invalid(ProtocolError::WrongTeam { .. })) => {
                self.counters.dropped_foreign += 1;
                return;
            }
            Err(Refused::Invalid(e)) => {
                self.counters.dropped_invalid += 1;
                debug!(key, error = %e, "invalid message dropped");
                return;
            }
            Err(e @ (Refused::NotOnRoster(_) | Refused::BadSignature(_) | Refused::WrongSpeaker { .. })) => {
                self.counters.dropped_unauthenticated += 1;
                debug!(key, error = %e, "unauthenticated message dropped");
                return;
            }
            Err(e @ Refused::Stale { .. }) => {
                self.counters.dropped_stale += 1;
                debug!(key, error = %e, "stale message dropped");
                return;
            }
            Err(e @ Refused::Replayed(_)) => {
                self.counters.dropped_replayed += 1;
                debug!(key, error = %e, "replayed message dropped");
                return;
            }
        };
        if !self.present.contains(&player) {
            // One identity, one vote: only robots that are here.
            self.counters.dropped_absent += 1;
            debug!(
                key,
                player, "message of a robot without a liveliness token dropped"
            );
            return;
        }
        let now = self.now_ms();
        if !self.playing.allows(player, now) {
            self.counters.dropped_not_playing += 1;
            debug!(
                key,
                player, "message of a robot the GameController lists as a substitute dropped"
            );
            return;
        }
        match (topic, envelope.body) {
            (RobotTopic::Status, Body::Status(s)) => self.crosscheck.status(player, s),
            (RobotTopic::Ball, Body::Ball(b)) => self.crosscheck.ball(player, b, now, envelope.time_ms),
            (RobotTopic::Model, Body::ModelDelta(d)) => {
                let status = self.crosscheck.latest_status(player).copied();
                match self.merger.contribute(player, &d, status.as_ref()) {
                    Outcome::Accepted(_) => self.counters.contributions_accepted += 1,
                    Outcome::Mirrored => {
                        self.counters.contributions_rejected_mirrored += 1;
                        warn!(
                            player,
                            "model contribution matches its teammates' turned by half a circle: rejected, robot flagged"
                        );
                    }
                    Outcome::NotConfident => {}
                    Outcome::Undecided => {
                        debug!(
                            player,
                            "model contribution disagrees with the one other robot: held back"
                        )
                    }
                    Outcome::WrongGeometry => {
                        self.counters.dropped_invalid += 1;
                        warn!(player, "model contribution on another tile geometry dropped");
                    }
                }
            }
            (RobotTopic::Command, Body::Command(c)) => info!(player, command = ?c.command, "robot command"),
            (RobotTopic::Input | RobotTopic::Output, _) => {}
            _ => self.counters.dropped_invalid += 1,
        }
    }

    fn save(&mut self) {
        let Some(store) = &self.store else { return };
        if self.merger.version() == self.saved_version {
            return;
        }
        let provenance = Provenance::of(
            self.config.team,
            &self.merger.contributors(),
            self.merger.flagged(),
            self.opener.roster(),
        );
        match store.save(self.merger.merged(), &provenance) {
            Ok(()) => {
                self.saved_version = self.merger.version();
                self.counters.snapshots_written += 1;
            }
            Err(e) => {
                self.counters.snapshot_failures += 1;
                warn!(error = %e, "cannot write the merged model; serving it from memory");
            }
        }
    }
}

/// Runs the server on an open session until `shutdown` completes; then writes the
/// model and returns the counters.
pub async fn run(
    session: zenoh::Session,
    config: ServerConfig,
    shutdown: impl std::future::Future<Output = ()>,
) -> anyhow::Result<Counters> {
    let team = config.team;
    let store = config.model_path.as_deref().map(ModelStore::new);
    let mut merger = Merger::new(&config.merge, &config.tiles);
    let roster = config.credentials.as_ref().map(|c| c.roster.clone());
    if let Some(c) = &config.credentials {
        c.check_speaker(team, SERVER).map_err(anyhow::Error::msg)?;
    }
    if let Some(store) = &store {
        let trusted = |provenance: &Option<Provenance>| match provenance {
            Some(p) => p.trust(team, roster.as_ref()).map(|()| p.players()),
            None => Err("no provenance file beside it".to_string()),
        };
        match store.load(&config.tiles) {
            Ok(Loaded::Model(m, provenance)) => match trusted(&provenance) {
                Ok(contributors) => {
                    info!(path = %store.path().display(), tiles = m.known_tiles(), ?contributors, "merged model loaded");
                    merger = merger.with_stored(m, contributors);
                }
                Err(why) => {
                    warn!(path = %store.path().display(), why, "stored model not trusted (moved aside as .untrusted); starting empty");
                    store.set_aside();
                }
            },
            Ok(Loaded::FromBackup {
                model,
                provenance,
                error,
            }) => match trusted(&provenance) {
                Ok(contributors) => {
                    warn!(%error, tiles = model.known_tiles(), "merged model refused (moved aside as .corrupt); using the previous good file (.bak)");
                    merger = merger.with_stored(model, contributors);
                }
                Err(why) => {
                    warn!(%error, why, "merged model refused (moved aside as .corrupt), and the previous file is not trusted; starting empty");
                }
            },
            Ok(Loaded::Missing) => {
                info!(path = %store.path().display(), "no merged model yet; starting empty")
            }
            Err(e) => {
                warn!(error = %e, "merged model refused (moved aside as .corrupt) and no good previous file; starting empty")
            }
        }
    }
    let saved_version = merger.version();
    let mut state = State {
        crosscheck: CrossCheck::new(&config.crosscheck),
        merger,
        deltas: DeltaTracker::new(),
        present: BTreeSet::new(),
        playing: Default::default(),
        opener: Opener::new(team, config.credentials.as_ref(), config.max_skew_ms),
        sealer: Sealer::new(team, SERVER, config.credentials.as_ref()),
        started: Instant::now(),
        counters: Counters::default(),
        store,
        saved_version,
        config: config.clone(),
    };
    let z = |e: zenoh::Error| anyhow::anyhow!("zenoh: {e}");
    // What it uses, never the camera frames (`input`) or their results.
    let (tx, mut robots) = tokio::sync::mpsc::channel::<(String, Vec<u8>)>(QUEUE);
    let overflow = std::sync::Arc::new(std::sync::atomic::AtomicU64::new(0));
    let mut subscribers = Vec::new();
    for topic in [
        RobotTopic::Status,
        RobotTopic::Ball,
        RobotTopic::Model,
        RobotTopic::Command,
    ] {
        let tx = tx.clone();
        let overflow = overflow.clone();
        let subscriber = session
            .declare_subscriber(keys::all_robots(team, topic))
            .callback(move |sample| {
                let message = (
                    sample.key_expr().as_str().to_string(),
                    sample.payload().to_bytes().into_owned(),
                );
                // A full queue (a flood) drops the newest, counted.
                if tx.try_send(message).is_err() {
                    overflow.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
                }
            })
            .await
            .map_err(z)?;
        subscribers.push(subscriber);
    }
    drop(tx);
    let queryable = session
        .declare_queryable(keys::server_model(team))
        .await
        .map_err(z)?;
    let alive = session
        .liveliness()
        .declare_subscriber(keys::alive_all(team))
        .history(true)
        .await
        .map_err(z)?;
    let _token = session
        .liveliness()
        .declare_token(keys::alive_server(team))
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
    let mut gc_buf = [0u8; 512];
    let mut publish = tokio::time::interval(config.publish_interval);
    let mut snapshot_timer = tokio::time::interval(config.snapshot_interval);
    let mut status_timer = tokio::time::interval(config.status_interval);
    status_timer.tick().await;
    tokio::pin!(shutdown);
    info!(team, "team server running");
    loop {
        tokio::select! {
            _ = &mut shutdown => break,
            received = async {
                match &gc_socket {
                    Some(socket) => socket.recv_from(&mut gc_buf).await,
                    None => std::future::pending().await,
                }
            } => {
                if let Ok((n, _)) = received {
                    let now = state.now_ms();
                    let used = protocol::gamecontroller::ControlData::parse(&gc_buf[..n])
                        .is_ok_and(|d| state.playing.control(team, &d, now));
                    if used {
                        state.counters.gamecontroller_packets += 1;
                    } else {
                        state.counters.gamecontroller_ignored += 1;
                    }
                }
            }
            message = robots.recv() => {
                let Some((key, bytes)) = message else { break };
                state.handle(&key, &bytes, wall_ms());
            }
            query = queryable.recv_async() => {
                let Ok(query) = query else { break };
                let snap = snapshot(state.merger.merged(), state.merger.version());
                match state.seal(&keys::server_model(team), Body::ModelSnapshot(snap)) {
                    Ok(bytes) => {
                        if let Err(e) = query.reply(keys::server_model(team), bytes).await {
                            warn!(error = %e, "cannot answer a model query");
                        } else {
                            state.counters.queries_answered += 1;
                        }
                    }
                    Err(e) => warn!(error = %e, "cannot encode the merged model"),
                }
                // Dropping the query sends its final reply.
                drop(query);
            }
            token = alive.recv_async() => {
                let Ok(token) = token else { break };
                if let Some((t, player)) = keys::parse_alive(token.key_expr().as_str()) {
                    if t == team {
                        match token.kind() {
                            SampleKind::Put => {
                                if state.present.insert(player) {
                                    state.counters.robots_present += 1;
                                    info!(player, "robot present");
                                }
                            }
                            SampleKind::Delete => {
                                if state.present.remove(&player) {
                                    state.counters.robots_absent += 1;
                                }
                                state.crosscheck.remove(player);
                                info!(player, "robot absent");
                            }
                        }
                    }
                }
            }
            _ = publish.tick() => {
                publish_all(&session, &mut state).await;
            }
            _ = snapshot_timer.tick() => state.save(),
            _ = status_timer.tick() => {
                state.counters.dropped_queue_full = overflow.load(std::sync::atomic::Ordering::Relaxed);
                let c = &state.counters;
                info!(
                    present = ?state.present,
                    flagged = ?state.merger.flagged(),
                    merged_tiles = state.merger.merged().known_tiles(),
                    received = c.received,
                    dropped_invalid = c.dropped_invalid,
                    dropped_version = c.dropped_version,
                    dropped_foreign = c.dropped_foreign,
                    dropped_unauthenticated = c.dropped_unauthenticated,
                    dropped_stale = c.dropped_stale,
                    dropped_replayed = c.dropped_replayed,
                    dropped_absent = c.dropped_absent,
                    dropped_not_playing = c.dropped_not_playing,
                    dropped_queue_full = c.dropped_queue_full,
                    accepted = c.contributions_accepted,
                    rejected_mirrored = c.contributions_rejected_mirrored,
                    snapshot_failures = c.snapshot_failures,
                    "status"
                );
            }
        }
    }
    state.save();
    state.counters.dropped_queue_full = overflow.load(std::sync::atomic::Ordering::Relaxed);
    info!(counters = ?state.counters, "team server stopped");
    Ok(state.counters)
}

async fn publish_all(session: &zenoh::Session, state: &mut State) {
    let team = state.config.team;
    let mut out: Vec<(String, Body)> = Vec::new();
    if let Some(mut delta) = state.deltas.delta(state.merger.merged()) {
        delta.version = state.merger.version();
        out.push((keys::server_model(team), Body::ModelDelta(delta)));
    }
    let now = state.now_ms();
    if let Some(ball) = state.crosscheck.team_ball(now, None) {
        out.push((keys::server_ball(team), Body::TeamBall(ball)));
    }
    let flagged = state.merger.flagged().clone();
    let players: BTreeMap<u8, ()> = state.present.iter().map(|p| (*p, ())).collect();
    for &player in players.keys() {
        let v = state.crosscheck.verdict(player, now, flagged.contains(&player));
        out.push((keys::crosscheck(team, player), Body::Verdict(v)));
    }
    for (key, body) in out {
        match state.seal(&key, body) {
            Ok(bytes) => {
                if let Err(e) = session.put(&key, bytes).await {
                    warn!(key, error = %e, "cannot publish");
                }
            }
            Err(e) => warn!(key, error = %e, "cannot encode"),
        }
    }
}

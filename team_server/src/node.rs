//! The team server's Zenoh node. One `select!` loop, as Zenoh's
//! `z_storage` example: a subscriber for each robot key it uses (status, ball,
//! model, command; never the camera frames), a queryable answering the full
//! merged model, a liveliness subscriber for presence, and timers for
//! publishing and for writing the model file.
//!
//! What it does with each of them is [`TeamService`] (no I/O): this node only
//! receives, calls it with its clock, and publishes what it returns.

use std::path::PathBuf;
use std::time::{Duration, Instant};

use protocol::auth::{wall_ms, Credentials, DEFAULT_MAX_SKEW_MS, SERVER};
use protocol::keys::{self, RobotTopic};
use room_awareness::tiles::TileParams;
use tracing::{info, warn};
use zenoh::sample::SampleKind;

use crate::crosscheck::CrossCheckParams;
use crate::merge::{MergeParams, Merger};
use crate::service::TeamService;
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
    let mut state = TeamService::new(config.clone(), merger, store);
    let started = Instant::now();
    let now_ms = move || started.elapsed().as_millis() as u64;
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
                    state.gamecontroller(now_ms(), &gc_buf[..n]);
                }
            }
            message = robots.recv() => {
                let Some((key, bytes)) = message else { break };
                state.handle(now_ms(), &key, &bytes, wall_ms());
            }
            query = queryable.recv_async() => {
                let Ok(query) = query else { break };
                match state.answer_query(now_ms(), wall_ms()) {
                    Ok(bytes) => {
                        if let Err(e) = query.reply(keys::server_model(team), bytes).await {
                            warn!(error = %e, "cannot answer a model query");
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
                        state.presence(player, token.kind() == SampleKind::Put);
                    }
                }
            }
            _ = publish.tick() => {
                for (key, bytes) in state.tick(now_ms(), wall_ms()) {
                    if let Err(e) = session.put(&key, bytes).await {
                        warn!(key, error = %e, "cannot publish");
                    }
                }
            }
            _ = snapshot_timer.tick() => state.save(),
            _ = status_timer.tick() => {
                state.set_dropped_queue_full(overflow.load(std::sync::atomic::Ordering::Relaxed));
                let c = state.counters();
                info!(
                    present = ?state.present(),
                    flagged = ?state.merger().flagged(),
                    merged_tiles = state.merger().merged().known_tiles(),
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
    state.set_dropped_queue_full(overflow.load(std::sync::atomic::Ordering::Relaxed));
    let counters = state.counters().clone();
    info!(counters = ?counters, "team server stopped");
    Ok(counters)
}

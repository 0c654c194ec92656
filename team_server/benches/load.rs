//! Server throughput and latency on loopback: 20 teams of 5 robots (each
//! present with its liveliness token), each robot sending its status at a rate
//! to its team's server, while a querier asks team 1's server for the merged
//! model (every tile known) every 20 ms. Each rate runs twice, side by side in
//! one process: *insecure* (nothing authenticated, TCP) and *secure* (every
//! status with its robot's MAC, checked by the server; every reply signed by
//! the server and checked by the querier; TLS with the team authority's
//! certificates both ways and the Zenoh passwords). The offered rate doubles from
//! 30 Hz per robot (3000 messages/s) until the server no longer holds it.
//!
//! Per run: messages offered, handled per second, lost (offered but not
//! handled), query p50/p99, and whether the rate was held (nothing lost, query
//! p99 ≤ 10 ms). Then the highest rate held per mode and their ratio, and the
//! process's peak resident memory.
//!
//! Last, the same 30 Hz run without and then with camera frames: team 1's
//! robots also publish a 640×480 frame and its result on their `input` and
//! `output` keys every tick; the servers must receive the statuses and nothing
//! else (they subscribe only to what they use).
//!
//! `cargo bench -p team_server --bench load` (targets: with everything on, at
//! least 3000 messages/s with none lost and query p99 ≤ 10 ms; the secure
//! server's highest rate at least half the insecure one's). `-- --seconds N`
//! sets each run's time (default 5), `-- --max-hz H` the highest rate tried
//! (default 960).

use std::collections::BTreeMap;
use std::time::{Duration, Instant};

use protocol::auth::{wall_ms, Credentials, MacKeys, Opener, Sealer, TeamKeys, DEFAULT_MAX_SKEW_MS, SERVER};
use protocol::keys::{self, RobotTopic};
use protocol::net::{free_loopback_port, Login, Mode, NetworkArgs};
use protocol::{Body, FrameInputMsg, FrameResult, Pose, RobotStatus};
use team_server::node::{run, ServerConfig};
use team_server::store::{ModelStore, Provenance};

const TEAMS: u8 = 20;
const ROBOTS: u8 = 5;

fn percentile(v: &mut [f64], q: f64) -> f64 {
    if v.is_empty() {
        return f64::NAN;
    }
    v.sort_by(f64::total_cmp);
    v[((q * v.len() as f64).ceil() as usize).clamp(1, v.len()) - 1]
}

/// `VmHWM` of this process (Linux), KiB.
fn peak_rss_kib() -> Option<u64> {
    let status = std::fs::read_to_string("/proc/self/status").ok()?;
    let line = status.lines().find(|l| l.starts_with("VmHWM:"))?;
    line.split_whitespace().nth(1)?.parse().ok()
}

fn arg(args: &[String], name: &str) -> Option<f64> {
    args.iter()
        .position(|a| a == name)
        .and_then(|i| args.get(i + 1))
        .and_then(|s| s.parse().ok())
}

fn main() -> anyhow::Result<()> {
    let args: Vec<String> = std::env::args().collect();
    let bench = args.iter().any(|a| a == "--bench");
    let seconds = arg(&args, "--seconds").unwrap_or(if bench { 5.0 } else { 1.0 });
    let max_hz = arg(&args, "--max-hz").unwrap_or(if bench { 960.0 } else { 30.0 });
    let runtime = tokio::runtime::Builder::new_multi_thread().enable_all().build()?;
    runtime.block_on(async {
        let dir = std::env::temp_dir().join(format!("team_server_load_{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        // TLS certificates of a team authority, for the secure runs.
        team_server::init::init_team(
            &team_server::init::InitTeam {
                team: 1,
                players: vec![1],
                server_names: vec!["localhost".into()],
            },
            &dir.join("tls"),
        )?;
        println!(
            "{:<9} {:>7} {:>9} {:>10} {:>6} {:>9} {:>9}  held",
            "mode", "Hz", "offered", "handled/s", "lost", "query p50", "query p99"
        );
        let mut highest: BTreeMap<&str, f64> = BTreeMap::new();
        let mut hz = 30.0;
        while hz <= max_hz {
            let mut any = false;
            for secure in [false, true] {
                let mode = if secure { "secure" } else { "insecure" };
                let r = load(&dir, secure, hz, seconds, false).await?;
                println!(
                    "{mode:<9} {hz:>7.0} {:>9} {:>10.0} {:>6} {:>7.2}ms {:>7.2}ms  {}",
                    r.offered,
                    r.handled as f64 / r.seconds,
                    r.offered.saturating_sub(r.handled),
                    r.p50,
                    r.p99,
                    if r.held() { "yes" } else { "no" }
                );
                if r.held() {
                    highest.insert(mode, r.offered as f64 / r.seconds);
                    any = true;
                }
            }
            if !any {
                break;
            }
            hz *= 2.0;
        }
        // Frames flowing beside the team's messages must not reach the server:
        // the same run at 30 Hz without and with team 1's five robots also
        // publishing a 640×480 camera frame and its result every tick (as a
        // robot's software and its agent do on the robot's keys).
        for frames in [false, true] {
            let r = load(&dir, false, 30.0, seconds, frames).await?;
            println!(
                "frames {:<5}: statuses offered {}, frames offered {}, the servers received {} messages ({})",
                if frames { "on" } else { "off" },
                r.offered,
                r.frames,
                r.received,
                if r.received == r.offered {
                    "the statuses, nothing else"
                } else {
                    "NOT the statuses alone"
                }
            );
        }
        let rate = |m: &str| highest.get(m).copied().unwrap_or(0.0);
        println!(
            "highest rate held: insecure {:.0} messages/s, secure {:.0} messages/s (secure/insecure {:.2})",
            rate("insecure"),
            rate("secure"),
            rate("secure") / rate("insecure").max(1.0)
        );
        match peak_rss_kib() {
            Some(kib) => println!(
                "peak resident memory of the whole process: {:.1} MiB",
                kib as f64 / 1024.0
            ),
            None => println!("peak resident memory: not available on this system"),
        }
        std::fs::remove_dir_all(&dir).ok();
        anyhow::Ok(())
    })
}

struct Run {
    offered: u64,
    /// Camera frames (and as many results) team 1's robots published.
    frames: u64,
    handled: u64,
    /// Every message the servers' loops saw, refused or not.
    received: u64,
    seconds: f64,
    p50: f64,
    p99: f64,
}

impl Run {
    fn held(&self) -> bool {
        self.handled >= self.offered && self.p99 <= 10.0
    }
}

async fn open(config: zenoh::Config) -> anyhow::Result<zenoh::Session> {
    protocol::net::open(config).await
}

/// One run: router, 20 servers, the robots' and the querier's sessions; with
/// `frames`, team 1's robots also publish a camera frame and a result every tick.
async fn load(
    dir: &std::path::Path,
    secure: bool,
    hz: f64,
    seconds: f64,
    frames: bool,
) -> anyhow::Result<Run> {
    let port = free_loopback_port()?;
    let tls = dir.join("tls");
    let login = |folder: &str| -> anyhow::Result<Option<Login>> {
        Ok(Login::of(&Credentials::load(&tls.join(folder))?))
    };
    let (router_config, client_config) =
        if secure {
            // TLS and passwords as `team_server --identity` has them, without the
            // per-robot access rules: one session here speaks for all 100 robots.
            let mut router = NetworkArgs::loopback(Mode::Router, Some(format!("tls/127.0.0.1:{port}")), None)
                .config_with(Mode::Router, login("server")?.as_ref(), None)?;
            let users = tls.join("server").join(protocol::net::USERS_FILE);
            router
                .insert_json5(
                    "transport/auth/usrpwd/dictionary_file",
                    &format!("{:?}", users.display().to_string()),
                )
                .map_err(|e| anyhow::anyhow!("{e}"))?;
            (
                router,
                NetworkArgs::loopback(Mode::Client, None, Some(format!("tls/localhost:{port}")))
                    .config_with(Mode::Client, login("robot1")?.as_ref(), None)?,
            )
        } else {
            let endpoint = format!("tcp/127.0.0.1:{port}");
            (
                NetworkArgs::loopback(Mode::Router, Some(endpoint.clone()), None).config(Mode::Router)?,
                NetworkArgs::loopback(Mode::Client, None, Some(endpoint)).config(Mode::Client)?,
            )
        };
    let router = open(router_config).await?;
    let mut teams = BTreeMap::new();
    for team in 1..=TEAMS {
        teams.insert(team, TeamKeys::generate(team, 1..=ROBOTS)?);
    }
    // Team 1's server starts from a full merged model, so its queries answer
    // with every tile (as at a competition after the set-up day).
    let model_file = dir.join(format!("team1_{}.rawm", u8::from(secure)));
    let tiles = room_awareness::tiles::TileParams::default();
    let mut full = room_awareness::model::BackgroundModel::new(&tiles);
    for id in 0..tiles.count() as u16 {
        full.set_tile(
            id,
            room_awareness::model::TileStats {
                count: 50,
                mean: [1.0 / 14.0; 14],
                variance: [0.001; 14],
            },
        );
    }
    let roster1 = secure.then(|| teams[&1].roster.clone());
    ModelStore::new(&model_file).save(
        &full,
        &Provenance::of(1, &Default::default(), &Default::default(), roster1.as_ref()),
    )?;
    // One server per team, all on the router's session (as on one sideline machine).
    let mut stops = Vec::new();
    let mut tasks = Vec::new();
    for team in 1..=TEAMS {
        let (stop, rx) = tokio::sync::oneshot::channel::<()>();
        stops.push(stop);
        let config = ServerConfig {
            team,
            model_path: (team == 1).then(|| model_file.clone()),
            credentials: secure.then(|| teams[&team].credentials(SERVER)).flatten(),
            ..ServerConfig::default()
        };
        tasks.push(tokio::spawn(run(router.clone(), config, async {
            let _ = rx.await;
        })));
    }
    let robots = open(client_config.clone()).await?;
    let querier = open(client_config).await?;
    let mut tokens = Vec::new();
    for team in 1..=TEAMS {
        for player in 1..=ROBOTS {
            tokens.push(
                robots
                    .liveliness()
                    .declare_token(keys::alive(team, player))
                    .await
                    .map_err(|e| anyhow::anyhow!("{e}"))?,
            );
        }
    }
    tokio::time::sleep(Duration::from_millis(500)).await;

    let started = Instant::now();
    let deadline = started + Duration::from_secs_f64(seconds);
    // Robots: every tick, every robot of every team sends its status.
    let mut sealers: BTreeMap<(u8, u8), Sealer> = BTreeMap::new();
    for (team, keys) in &teams {
        for (player, identity) in &keys.players {
            let sealer = if secure {
                Sealer::signed(identity.clone())
            } else {
                Sealer::insecure(*team, *player)
            };
            sealers.insert((*team, *player), sealer);
        }
    }
    let sender = {
        let robots = robots.clone();
        tokio::spawn(async move {
            let mut tick = tokio::time::interval(Duration::from_secs_f64(1.0 / hz));
            tick.set_missed_tick_behavior(tokio::time::MissedTickBehavior::Burst);
            let mut offered = 0u64;
            let mut frames_offered = 0u64;
            let mut tick_no = 0u64;
            while Instant::now() < deadline {
                tick.tick().await;
                tick_no += 1;
                for ((team, player), sealer) in &mut sealers {
                    if frames && *team == 1 {
                        let frame = FrameInputMsg::standing(
                            tick_no,
                            640,
                            480,
                            vec![128; 640 * 480 * 2],
                            Pose {
                                x: -2.0,
                                y: 1.0,
                                theta: 0.5,
                            },
                            0.3,
                        );
                        let result = FrameResult {
                            tick: tick_no,
                            confidence_current: 0.9,
                            confidence_mirrored: 0.05,
                            command: None,
                            trained: true,
                            look_at: None,
                        };
                        for (topic, body) in [
                            (RobotTopic::Input, Body::FrameInput(frame)),
                            (RobotTopic::Output, Body::FrameResult(result)),
                        ] {
                            let key = keys::robot(*team, *player, topic);
                            if let Ok(bytes) = sealer.seal(&key, 0, wall_ms(), body) {
                                if robots.put(key, bytes).await.is_ok() && topic == RobotTopic::Input {
                                    frames_offered += 1;
                                }
                            }
                        }
                    }
                    let status = RobotStatus {
                        pose: Pose {
                            x: -2.0,
                            y: 1.0,
                            theta: 0.5,
                        },
                        spread: 0.1,
                        confidence_current: 0.9,
                        confidence_mirrored: 0.05,
                        ..RobotStatus::default()
                    };
                    let key = keys::robot(*team, *player, RobotTopic::Status);
                    if let Ok(bytes) = sealer.seal(&key, 0, wall_ms(), Body::Status(status)) {
                        if robots.put(key, bytes).await.is_ok() {
                            offered += 1;
                        }
                    }
                }
            }
            (offered, frames_offered)
        })
    };
    // The querier: the merged model of team 1 every 20 ms, checked as an agent does.
    let mut opener = match &roster1 {
        Some(r) => Opener::signed(r.clone(), MacKeys::default(), DEFAULT_MAX_SKEW_MS),
        None => Opener::insecure(1, DEFAULT_MAX_SKEW_MS),
    };
    let mut query_ms = Vec::new();
    let key = keys::server_model(1);
    while Instant::now() < deadline {
        let t0 = Instant::now();
        let replies = querier
            .get(&key)
            .timeout(Duration::from_secs(1))
            .await
            .map_err(|e| anyhow::anyhow!("{e}"))?;
        let mut got = false;
        while let Ok(reply) = replies.recv_async().await {
            if let Ok(sample) = reply.result() {
                let bytes = sample.payload().to_bytes();
                if let Ok(o) = opener.open(&key, SERVER, &bytes, wall_ms()) {
                    got = matches!(o.envelope.body, Body::ModelSnapshot(_));
                }
            }
        }
        if got {
            query_ms.push(t0.elapsed().as_secs_f64() * 1e3);
        }
        tokio::time::sleep(Duration::from_millis(20)).await;
    }
    let (offered, frames) = sender.await?;
    let elapsed = started.elapsed().as_secs_f64();
    tokio::time::sleep(Duration::from_millis(500)).await;
    for stop in stops {
        let _ = stop.send(());
    }
    let mut handled = 0u64;
    let mut received = 0u64;
    for t in tasks {
        let c = t.await??;
        received += c.received;
        handled +=
            c.received - c.dropped_invalid - c.dropped_unauthenticated - c.dropped_stale - c.dropped_replayed;
    }
    drop(tokens);
    let _ = robots.close().await;
    let _ = querier.close().await;
    let _ = router.close().await;
    Ok(Run {
        offered,
        frames,
        handled,
        received,
        seconds: elapsed,
        p50: percentile(&mut query_ms.clone(), 0.5),
        p99: percentile(&mut query_ms, 0.99),
    })
}

//! Server throughput and latency on loopback: 20 teams of 5 robots, each robot
//! sending its status at 30 Hz (3000 messages/s) to its team's server, while a
//! querier asks one team's server for the merged model every 20 ms. Prints the
//! messages handled per second, the query latency p50/p99, and the raw Zenoh
//! put-to-receive latency measured in the same run as the baseline.
//!
//! `cargo bench -p team_server --bench load` (targets: ≥ 3000 messages/s, query
//! p99 ≤ 10 ms). `-- --seconds N` sets the measured time (default 10; the
//! reliability run: `cargo bench -p team_server --bench load -- --seconds 60`).
//! Also prints the process's peak resident memory. The probe is a put through the
//! same router to a subscriber, as a robot's status travels to its server.

use std::time::{Duration, Instant};

use protocol::keys::{self, RobotTopic};
use protocol::net::{free_loopback_port, Mode, NetworkArgs};
use protocol::{Body, Envelope, Pose, RobotStatus};
use team_server::node::{run, ServerConfig};

const TEAMS: u8 = 20;
const ROBOTS: u8 = 5;
const RATE_HZ: f64 = 30.0;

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

async fn open(net: NetworkArgs, mode: Mode) -> anyhow::Result<zenoh::Session> {
    protocol::net::open(net.config(mode)?).await
}

fn main() -> anyhow::Result<()> {
    let args: Vec<String> = std::env::args().collect();
    let seconds: f64 = args
        .iter()
        .position(|a| a == "--seconds")
        .and_then(|i| args.get(i + 1))
        .and_then(|s| s.parse().ok())
        .unwrap_or(if args.iter().any(|a| a == "--bench") {
            10.0
        } else {
            1.0
        });
    let runtime = tokio::runtime::Builder::new_multi_thread().enable_all().build()?;
    runtime.block_on(bench(seconds))
}

async fn bench(seconds: f64) -> anyhow::Result<()> {
    let endpoint = format!("tcp/127.0.0.1:{}", free_loopback_port()?);
    let router = open(
        NetworkArgs::loopback(Mode::Router, Some(endpoint.clone()), None),
        Mode::Router,
    )
    .await?;
    // Team 1's server starts from a full merged model, so its queries answer with
    // every tile (as at a competition after the set-up day).
    let dir = std::env::temp_dir().join(format!("team_server_load_{}", std::process::id()));
    std::fs::create_dir_all(&dir)?;
    let model_file = dir.join("team1.rawm");
    let tiles = robot_agent::tiles::TileParams::default();
    let mut full = robot_agent::model::BackgroundModel::new(&tiles);
    for id in 0..tiles.count() as u16 {
        full.set_tile(
            id,
            robot_agent::model::TileStats {
                count: 50,
                mean: [1.0 / 14.0; 14],
                variance: [0.001; 14],
            },
        );
    }
    full.save(&model_file)?;
    // One server per team, all on the router's session (as on one sideline machine).
    let mut stops = Vec::new();
    let mut tasks = Vec::new();
    for team in 1..=TEAMS {
        let (stop, rx) = tokio::sync::oneshot::channel::<()>();
        stops.push(stop);
        let session = router.clone();
        let model_file = model_file.clone();
        tasks.push(tokio::spawn(async move {
            run(
                session,
                ServerConfig {
                    team,
                    model_path: (team == 1).then(|| model_file.clone()),
                    ..ServerConfig::default()
                },
                async {
                    let _ = rx.await;
                },
            )
            .await
        }));
    }
    let client = || NetworkArgs::loopback(Mode::Client, None, Some(endpoint.clone()));
    let robots = open(client(), Mode::Client).await?;
    let querier = open(client(), Mode::Client).await?;
    // Raw baseline: timestamps through the same router.
    let probe_key = "bench/probe";
    let probe_sub = querier
        .declare_subscriber(probe_key)
        .await
        .map_err(|e| anyhow::anyhow!("{e}"))?;
    tokio::time::sleep(Duration::from_millis(500)).await;

    let started = Instant::now();
    let deadline = started + Duration::from_secs_f64(seconds);
    // Robots: every tick, every robot of every team sends its status.
    let sender = {
        let robots = robots.clone();
        tokio::spawn(async move {
            let mut tick = tokio::time::interval(Duration::from_secs_f64(1.0 / RATE_HZ));
            let mut sent = 0u64;
            let mut sealers: std::collections::BTreeMap<(u8, u8), protocol::auth::Sealer> =
                Default::default();
            while Instant::now() < deadline {
                tick.tick().await;
                for team in 1..=TEAMS {
                    for player in 1..=ROBOTS {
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
                        let key = keys::robot(team, player, RobotTopic::Status);
                        let sealer = sealers
                            .entry((team, player))
                            .or_insert_with(|| protocol::auth::Sealer::insecure(team, player));
                        if let Ok(bytes) =
                            sealer.seal(&key, 0, protocol::auth::wall_ms(), Body::Status(status))
                        {
                            if robots.put(key, bytes).await.is_ok() {
                                sent += 1;
                            }
                        }
                    }
                }
            }
            sent
        })
    };
    // The querier: the merged model of team 1 every 20 ms, and a probe put.
    let mut query_ms = Vec::new();
    let mut answered_tiles = 0;
    let mut probe_ms = Vec::new();
    while Instant::now() < deadline {
        let t0 = Instant::now();
        let replies = querier
            .get(keys::server_model(1))
            .timeout(Duration::from_secs(1))
            .await
            .map_err(|e| anyhow::anyhow!("{e}"))?;
        let mut got = false;
        while let Ok(reply) = replies.recv_async().await {
            if let Ok(sample) = reply.result() {
                if let Ok(Envelope {
                    body: Body::ModelSnapshot(snap),
                    ..
                }) = protocol::decode(&sample.payload().to_bytes(), 1)
                {
                    answered_tiles = snap.tiles.len();
                    got = true;
                }
            }
        }
        if got {
            query_ms.push(t0.elapsed().as_secs_f64() * 1e3);
        }
        let t1 = Instant::now();
        // From the robots' session to the querier's: through the router.
        robots
            .put(probe_key, vec![0u8; 32])
            .await
            .map_err(|e| anyhow::anyhow!("{e}"))?;
        if let Ok(Ok(_)) = tokio::time::timeout(Duration::from_secs(1), probe_sub.recv_async()).await {
            probe_ms.push(t1.elapsed().as_secs_f64() * 1e3);
        }
        tokio::time::sleep(Duration::from_millis(20)).await;
    }
    let sent = sender.await?;
    let elapsed = started.elapsed().as_secs_f64();
    tokio::time::sleep(Duration::from_millis(300)).await;
    for stop in stops {
        let _ = stop.send(());
    }
    let mut received = 0u64;
    let mut dropped = 0u64;
    for t in tasks {
        let c = t.await??;
        received += c.received;
        dropped += c.dropped_invalid + c.dropped_foreign + c.dropped_version;
    }
    println!(
        "{TEAMS} teams x {ROBOTS} robots at {RATE_HZ} Hz for {elapsed:.1} s: sent {sent}, handled {received} \
         ({:.0} messages/s, {dropped} dropped as invalid)",
        received as f64 / elapsed
    );
    println!(
        "merged-model query ({answered_tiles} tiles in the answer) under that load: p50 {:.2} ms, p99 {:.2} ms \
         over {} queries",
        percentile(&mut query_ms.clone(), 0.5),
        percentile(&mut query_ms, 0.99),
        query_ms.len()
    );
    println!(
        "raw Zenoh put-to-receive through the same router: p50 {:.2} ms, p99 {:.2} ms over {} probes",
        percentile(&mut probe_ms.clone(), 0.5),
        percentile(&mut probe_ms, 0.99),
        probe_ms.len()
    );
    // Everything (router, 20 servers, 100 robots' sessions, the querier) is this
    // process: its peak resident memory bounds the server's.
    match peak_rss_kib() {
        Some(kib) => println!(
            "peak resident memory of the whole process: {:.1} MiB",
            kib as f64 / 1024.0
        ),
        None => println!("peak resident memory: not available on this system"),
    }
    let _ = robots.close().await;
    let _ = querier.close().await;
    let _ = router.close().await;
    std::fs::remove_dir_all(dir).ok();
    Ok(())
}

//! The team server over real Zenoh sessions on loopback.

use std::time::Duration;

use protocol::keys::{self, RobotTopic};
use protocol::net::{free_loopback_port, Mode, NetworkArgs};
use protocol::{decode, encode, Body, Envelope, ModelDelta, Pose, RobotStatus, TileUpdate, BINS};

mod trust;
use protocol::model_wire::geometry_msg;
use room_awareness::tiles::TileParams;
use team_server::node::{run, Counters, ServerConfig};
use tokio::time::timeout;

const TEAM: u8 = 5;
const T: Duration = Duration::from_secs(10);

fn sure() -> RobotStatus {
    RobotStatus {
        pose: Pose::default(),
        spread: 0.1,
        confidence_current: 0.9,
        confidence_mirrored: 0.05,
        ..RobotStatus::default()
    }
}

/// Column `c` of the room shows a histogram of its own.
fn delta(columns: std::ops::Range<u16>, mirrored: bool) -> ModelDelta {
    let g = TileParams::default();
    let tiles = columns
        .map(|c| {
            let seen = if mirrored { (c + 18) % 36 } else { c };
            let mut mean = [0.02f32; BINS];
            mean[usize::from(seen) % BINS] += 1.0 - 0.02 * BINS as f32;
            TileUpdate {
                index: c,
                count: 20,
                mean,
                variance: [0.001; BINS],
            }
        })
        .collect();
    ModelDelta {
        geometry: geometry_msg(&g),
        version: 1,
        carpet: None,
        tiles,
    }
}

/// Publishes as `player` without credentials (these tests run on loopback),
/// numbered by one seal per player for the process.
async fn put(session: &zenoh::Session, player: u8, topic: RobotTopic, body: Body) {
    static SEALERS: std::sync::Mutex<std::collections::BTreeMap<u8, protocol::auth::Sealer>> =
        std::sync::Mutex::new(std::collections::BTreeMap::new());
    let key = keys::robot(TEAM, player, topic);
    let bytes = SEALERS
        .lock()
        .expect("not poisoned")
        .entry(player)
        .or_insert_with(|| protocol::auth::Sealer::insecure(TEAM, player))
        .seal(&key, 0, protocol::auth::wall_ms(), body)
        .expect("encodes");
    timeout(T, session.put(key, bytes))
        .await
        .expect("put in time")
        .expect("put");
}

struct Server {
    stop: tokio::sync::oneshot::Sender<()>,
    task: tokio::task::JoinHandle<anyhow::Result<Counters>>,
    session: zenoh::Session,
}

async fn start_server(port: u16, model: Option<std::path::PathBuf>) -> Server {
    let net = NetworkArgs::loopback(Mode::Router, Some(format!("tcp/127.0.0.1:{port}")), None);
    let session = timeout(T, zenoh::open(net.config(Mode::Router).expect("config")))
        .await
        .expect("open in time")
        .expect("server session");
    let config = ServerConfig {
        team: TEAM,
        model_path: model,
        publish_interval: Duration::from_millis(50),
        ..ServerConfig::default()
    };
    spawn_server(session, config)
}

/// Runs the server on `session` until [`Server::stop`].
fn spawn_server(session: zenoh::Session, config: ServerConfig) -> Server {
    let (stop, rx) = tokio::sync::oneshot::channel::<()>();
    let s = session.clone();
    let task = tokio::spawn(async move {
        run(s, config, async {
            let _ = rx.await;
        })
        .await
    });
    Server { stop, task, session }
}

impl Server {
    async fn stop(self) -> Counters {
        let _ = self.stop.send(());
        let counters = timeout(T, self.task)
            .await
            .expect("stops in time")
            .expect("joins")
            .expect("runs");
        let _ = timeout(T, self.session.close()).await;
        counters
    }
}

async fn client(port: u16) -> zenoh::Session {
    let net = NetworkArgs::loopback(Mode::Client, None, Some(format!("tcp/127.0.0.1:{port}")));
    timeout(T, zenoh::open(net.config(Mode::Client).expect("config")))
        .await
        .expect("open in time")
        .expect("client session")
}

/// Liveliness tokens of these players (present robots), on one session.
async fn tokens(
    session: &zenoh::Session,
    players: impl IntoIterator<Item = u8>,
) -> Vec<zenoh::liveliness::LivelinessToken> {
    let mut v = Vec::new();
    for p in players {
        v.push(
            timeout(T, session.liveliness().declare_token(keys::alive(TEAM, p)))
                .await
                .expect("in time")
                .expect("token"),
        );
    }
    v
}

async fn query_model(session: &zenoh::Session) -> protocol::ModelSnapshot {
    for _ in 0..50 {
        let replies = timeout(
            T,
            session
                .get(keys::server_model(TEAM))
                .timeout(Duration::from_secs(2)),
        )
        .await
        .expect("get in time")
        .expect("get");
        while let Ok(Ok(reply)) = timeout(T, replies.recv_async()).await {
            if let Ok(sample) = reply.result() {
                let e = decode(&sample.payload().to_bytes(), TEAM).expect("a valid snapshot");
                if let Body::ModelSnapshot(s) = e.body {
                    return s;
                }
            }
        }
        tokio::time::sleep(Duration::from_millis(100)).await;
    }
    panic!("no answer to the model query");
}

/// Waits until the merged model knows `tiles` tiles.
async fn wait_for_tiles(session: &zenoh::Session, tiles: usize) -> protocol::ModelSnapshot {
    for _ in 0..100 {
        let s = query_model(session).await;
        if s.tiles.len() >= tiles {
            return s;
        }
        tokio::time::sleep(Duration::from_millis(100)).await;
    }
    panic!("the merged model never reached {tiles} tiles");
}

#[tokio::test(flavor = "multi_thread")]
async fn robots_models_are_merged_a_mirrored_one_is_rejected_and_the_model_survives_a_restart() {
    let port = free_loopback_port().unwrap();
    let dir = std::env::temp_dir().join(format!("team_server_it_{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let file = dir.join("venue.rawm");
    let server = start_server(port, Some(file.clone())).await;
    let robot = client(port).await;
    let verdicts = timeout(T, robot.declare_subscriber(keys::crosscheck(TEAM, 3)))
        .await
        .unwrap()
        .unwrap();
    let _tokens = tokens(&robot, 1..=3).await;
    // Give the subscriptions a moment to propagate, then talk.
    tokio::time::sleep(Duration::from_millis(300)).await;
    for p in 1..=3 {
        put(&robot, p, RobotTopic::Status, Body::Status(sure())).await;
    }
    tokio::time::sleep(Duration::from_millis(200)).await;
    // Two robots that looked all around agree: a tile two know is merged.
    for p in [1, 2] {
        for columns in [0..10, 18..28] {
            put(
                &robot,
                p,
                RobotTopic::Model,
                Body::ModelDelta(delta(columns, false)),
            )
            .await;
        }
    }
    let merged = wait_for_tiles(&robot, 20).await;
    assert_eq!(merged.tiles.len(), 20);
    // Player 3 learned while mirrored.
    put(&robot, 3, RobotTopic::Model, Body::ModelDelta(delta(0..10, true))).await;
    let mut flagged = false;
    for _ in 0..100 {
        let Ok(Ok(sample)) = timeout(T, verdicts.recv_async()).await else {
            break;
        };
        if let Body::Verdict(v) = decode(&sample.payload().to_bytes(), TEAM).unwrap().body {
            if v.model_mirrored {
                flagged = true;
                break;
            }
        }
    }
    assert!(flagged, "player 3 was not flagged");
    let after = query_model(&robot).await;
    assert_eq!(
        after.tiles, merged.tiles,
        "the mirrored contribution changed the merged model"
    );
    // A message of another team and one of another format version are dropped.
    let foreign = encode(&Envelope::new(6, 1, 0, Body::Status(sure()))).unwrap();
    robot
        .put(keys::robot(TEAM, 1, RobotTopic::Status), foreign.clone())
        .await
        .unwrap();
    let mut future = foreign;
    future[2] = protocol::FORMAT_VERSION + 1;
    robot
        .put(keys::robot(TEAM, 1, RobotTopic::Status), future)
        .await
        .unwrap();
    tokio::time::sleep(Duration::from_millis(300)).await;
    let counters = server.stop().await;
    assert_eq!(counters.contributions_rejected_mirrored, 1, "{counters:?}");
    assert!(counters.contributions_accepted >= 4, "{counters:?}");
    assert_eq!(counters.dropped_foreign, 1, "{counters:?}");
    assert_eq!(counters.dropped_version, 1, "{counters:?}");
    assert!(file.exists(), "the merged model was not written");

    // Restarted, the server answers with the model from its file.
    let server = start_server(port, Some(file.clone())).await;
    let back = wait_for_tiles(&robot, 20).await;
    assert_eq!(back.tiles, merged.tiles);
    server.stop().await;
    let _ = timeout(T, robot.close()).await;
    std::fs::remove_dir_all(dir).ok();
}

#[tokio::test(flavor = "multi_thread")]
async fn a_server_that_cannot_write_its_model_file_keeps_serving_from_memory_and_counts_the_failures() {
    let port = free_loopback_port().expect("a free port");
    let dir = std::env::temp_dir().join(format!("team_server_nodisk_{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("temp dir");
    // A path under a regular file cannot be written, even by root.
    let blocker = dir.join("not-a-directory");
    std::fs::write(&blocker, b"x").expect("file");
    let server = start_server(port, Some(blocker.join("venue.rawm"))).await;
    let robot = client(port).await;
    let _tokens = tokens(&robot, [1, 2]).await;
    tokio::time::sleep(Duration::from_millis(300)).await;
    for p in [1, 2] {
        put(&robot, p, RobotTopic::Status, Body::Status(sure())).await;
    }
    tokio::time::sleep(Duration::from_millis(200)).await;
    for p in [1, 2] {
        put(
            &robot,
            p,
            RobotTopic::Model,
            Body::ModelDelta(delta(0..10, false)),
        )
        .await;
    }
    let merged = wait_for_tiles(&robot, 10).await;
    assert_eq!(merged.tiles.len(), 10);
    let counters = server.stop().await;
    assert!(counters.snapshot_failures >= 1, "{counters:?}");
    assert_eq!(counters.snapshots_written, 0, "{counters:?}");
    let _ = timeout(T, robot.close()).await;
    std::fs::remove_dir_all(dir).ok();
}

#[tokio::test(flavor = "multi_thread")]
async fn while_the_gamecontroller_lists_a_robot_as_a_substitute_its_messages_do_not_count() {
    use protocol::gamecontroller::{ControlData, PENALTY_SUBSTITUTE};
    let port = free_loopback_port().expect("a free port");
    let gc_port = protocol::net::free_loopback_udp_port().expect("a free UDP port");
    let net = NetworkArgs::loopback(Mode::Router, Some(format!("tcp/127.0.0.1:{port}")), None);
    let session = timeout(T, zenoh::open(net.config(Mode::Router).expect("config")))
        .await
        .expect("open in time")
        .expect("server session");
    let server = spawn_server(
        session,
        ServerConfig {
            team: TEAM,
            publish_interval: Duration::from_millis(50),
            gamecontroller: Some(std::net::SocketAddr::from(([127, 0, 0, 1], gc_port))),
            ..ServerConfig::default()
        },
    );
    let robot = client(port).await;
    let _tokens = tokens(&robot, [1, 3]).await;
    // The GameController: team 5 with player 3 a substitute.
    let mut data = ControlData::playing([TEAM, 6]);
    data.teams[0].players[2].penalty = PENALTY_SUBSTITUTE;
    let gc = std::net::UdpSocket::bind("127.0.0.1:0").expect("socket");
    gc.send_to(&data.to_bytes(), ("127.0.0.1", gc_port))
        .expect("send");
    gc.send_to(b"not a control packet", ("127.0.0.1", gc_port))
        .expect("send");
    tokio::time::sleep(Duration::from_millis(300)).await;
    for p in [1, 3] {
        put(&robot, p, RobotTopic::Status, Body::Status(sure())).await;
    }
    tokio::time::sleep(Duration::from_millis(300)).await;
    let counters = server.stop().await;
    assert_eq!(counters.gamecontroller_packets, 1, "{counters:?}");
    assert_eq!(counters.gamecontroller_ignored, 1, "{counters:?}");
    assert_eq!(counters.dropped_not_playing, 1, "{counters:?}");
    assert_eq!(counters.received, 2, "{counters:?}");
    let _ = timeout(T, robot.close()).await;
}

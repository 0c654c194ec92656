//! Trust on a shared network, as an attacker tries it: forged, misattributed,
//! rewritten and replayed messages, forged server answers, an oversized
//! message, connections without the team's credentials. Real Zenoh sessions
//! on loopback; credentials issued by `team_server init-team`'s code.

use std::path::{Path, PathBuf};
use std::time::Duration;

use protocol::auth::{wall_ms, Credentials, Opener, Sealer, DEFAULT_MAX_SKEW_MS, SERVER};
use protocol::keys::{self, RobotTopic};
use protocol::net::{free_loopback_port, Mode, NetworkArgs};
use protocol::{BallCheck, Body, ModelSnapshot, Verdict};
use robot_agent::node::AgentConfig;
use robot_agent::RoomAwarenessParams;
use team_server::init::{init_team, InitTeam};
use team_server::node::ServerConfig;
use tokio::time::{sleep, timeout};

use super::{delta, spawn_server, sure, Server, T, TEAM};

/// A team's credentials in a fresh folder, removed at the end.
struct Creds(PathBuf);

impl Creds {
    fn issue(tag: &str) -> Self {
        let dir = std::env::temp_dir().join(format!("trust_{tag}_{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        init_team(
            &InitTeam {
                team: TEAM,
                players: (1..=5).collect(),
                server_names: vec!["localhost".into(), "127.0.0.1".into()],
            },
            &dir,
        )
        .expect("credentials");
        Self(dir)
    }

    fn server(&self) -> PathBuf {
        self.0.join("server")
    }

    fn robot(&self, p: u8) -> PathBuf {
        self.0.join(format!("robot{p}"))
    }

    fn credentials(&self, dir: &Path) -> Credentials {
        Credentials::load(dir).expect("credentials load")
    }

    fn sealer(&self, p: u8) -> Sealer {
        Sealer::signed(self.credentials(&self.robot(p)).identity)
    }
}

impl Drop for Creds {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.0);
    }
}

/// The team server with its credentials on `endpoint`; with `access`, its
/// router admits only the team's users, each under its own keys (as
/// `team_server --identity` runs it); without, the router admits anyone (a
/// router the team does not control) and only the messages' signatures count.
async fn server(creds: &Creds, endpoint: &str, access: bool, model: Option<PathBuf>) -> Server {
    let args = NetworkArgs::loopback(Mode::Router, Some(endpoint.to_string()), None);
    let config = if access {
        args.with_identity(&creds.server()).config(Mode::Router)
    } else {
        args.config(Mode::Router)
    }
    .expect("config");
    let session = timeout(T, zenoh::open(config))
        .await
        .expect("open in time")
        .expect("router");
    let config = ServerConfig {
        team: TEAM,
        model_path: model,
        publish_interval: Duration::from_millis(50),
        credentials: Some(creds.credentials(&creds.server())),
        ..ServerConfig::default()
    };
    spawn_server(session, config)
}

/// A session logged in as robot `p` (with `Some`), or as nobody.
async fn session(endpoint: &str, identity: Option<&Path>) -> zenoh::Result<zenoh::Session> {
    let mut args = NetworkArgs::loopback(Mode::Client, None, Some(endpoint.to_string()));
    if let Some(dir) = identity {
        args = args.with_identity(dir);
    }
    let mut config = args.config(Mode::Client).expect("config");
    // Refused at once rather than retried.
    config
        .insert_json5("connect/exit_on_failure", "true")
        .expect("config");
    timeout(T, zenoh::open(config)).await.expect("open in time")
}

async fn token(s: &zenoh::Session, p: u8) -> zenoh::liveliness::LivelinessToken {
    timeout(T, s.liveliness().declare_token(keys::alive(TEAM, p)))
        .await
        .expect("in time")
        .expect("token")
}

async fn send(s: &zenoh::Session, key: String, bytes: Vec<u8>) {
    timeout(T, s.put(key, bytes))
        .await
        .expect("put in time")
        .expect("put");
}

/// Publishes `body` as `sealer`'s speaker on `player`'s `topic` key.
async fn put_as(
    s: &zenoh::Session,
    sealer: &mut Sealer,
    player: u8,
    topic: RobotTopic,
    body: Body,
) -> Vec<u8> {
    let key = keys::robot(TEAM, player, topic);
    let bytes = sealer.seal(&key, 0, wall_ms(), body).expect("seals");
    send(s, key, bytes.clone()).await;
    bytes
}

/// The merged model, as a robot asks for it: only replies the server signed.
async fn merged(s: &zenoh::Session, creds: &Creds) -> ModelSnapshot {
    let key = keys::server_model(TEAM);
    let mut opener = Opener::new(
        TEAM,
        Some(&creds.credentials(&creds.server())),
        DEFAULT_MAX_SKEW_MS,
    );
    let replies = timeout(
        T,
        s.get(&key)
            .target(zenoh::query::QueryTarget::All)
            .consolidation(zenoh::query::ConsolidationMode::None)
            .timeout(Duration::from_secs(2)),
    )
    .await
    .expect("in time")
    .expect("get");
    let mut best = None;
    while let Ok(Ok(reply)) = timeout(T, replies.recv_async()).await {
        if let Ok(sample) = reply.result() {
            if let Ok(o) = opener.open(&key, SERVER, &sample.payload().to_bytes(), wall_ms()) {
                if let Body::ModelSnapshot(m) = o.envelope.body {
                    best = Some(m);
                }
            }
        }
    }
    best.expect("the server answers")
}

/// Two honest robots (1 and 2, present, signed) teach the server the room.
async fn teach(robots: &zenoh::Session, creds: &Creds) {
    let mut s1 = creds.sealer(1);
    let mut s2 = creds.sealer(2);
    for (p, sealer) in [(1, &mut s1), (2, &mut s2)] {
        put_as(robots, sealer, p, RobotTopic::Status, Body::Status(sure())).await;
    }
    sleep(Duration::from_millis(200)).await;
    for (p, sealer) in [(1, &mut s1), (2, &mut s2)] {
        for columns in [0..10, 18..28] {
            put_as(
                robots,
                sealer,
                p,
                RobotTopic::Model,
                Body::ModelDelta(delta(columns, false)),
            )
            .await;
        }
    }
}

async fn wait_for_tiles(s: &zenoh::Session, creds: &Creds, n: usize) -> ModelSnapshot {
    for _ in 0..100 {
        let m = merged(s, creds).await;
        if m.tiles.len() >= n {
            return m;
        }
        sleep(Duration::from_millis(100)).await;
    }
    panic!("the merged model never reached {n} tiles");
}

#[tokio::test(flavor = "multi_thread")]
async fn forged_misattributed_and_rewritten_messages_change_nothing_the_team_believes() {
    let creds = Creds::issue("forged");
    let endpoint = format!("tcp/127.0.0.1:{}", free_loopback_port().expect("port"));
    let model = creds.0.join("venue.rawm");
    // A router that admits anyone: only the signatures protect the team.
    let server = server(&creds, &endpoint, false, Some(model.clone())).await;
    let robots = session(&endpoint, None).await.expect("robots");
    let _tokens = (token(&robots, 1).await, token(&robots, 2).await);
    sleep(Duration::from_millis(300)).await;
    teach(&robots, &creds).await;
    let before = wait_for_tiles(&robots, &creds, 20).await;

    // The attacker: no credentials, no liveliness token.
    let attacker = session(&endpoint, None).await.expect("attacker");
    let mut forged = 0;
    for p in 1..=12 {
        let mut unsigned = Sealer::insecure(TEAM, p);
        put_as(
            &attacker,
            &mut unsigned,
            p,
            RobotTopic::Status,
            Body::Status(sure()),
        )
        .await;
        put_as(
            &attacker,
            &mut unsigned,
            p,
            RobotTopic::Model,
            Body::ModelDelta(delta(0..36, true)),
        )
        .await;
        forged += 2;
    }
    // One teammate posing as others: player 3's real key, on player 4's keys
    // (on the roster) and player 11's (not on it).
    let mut three = creds.sealer(3);
    for p in [4, 11, 12] {
        put_as(&attacker, &mut three, p, RobotTopic::Status, Body::Status(sure())).await;
        put_as(
            &attacker,
            &mut three,
            p,
            RobotTopic::Model,
            Body::ModelDelta(delta(0..36, true)),
        )
        .await;
        forged += 2;
    }
    // An honest message rewritten on the way: the turned room in robot 1's words.
    let mut one = creds.sealer(1);
    let key = keys::robot(TEAM, 1, RobotTopic::Model);
    let honest = one
        .seal(&key, 0, wall_ms(), Body::ModelDelta(delta(0..10, false)))
        .expect("seals");
    let mut rewritten = honest.clone();
    let at = rewritten.len() - 64 - 40;
    rewritten[at] ^= 0x01;
    send(&attacker, key, rewritten).await;
    forged += 1;
    sleep(Duration::from_millis(500)).await;

    let after = merged(&robots, &creds).await;
    assert_eq!(after.tiles, before.tiles, "a forgery changed the merged model");
    let counters = server.stop().await;
    assert_eq!(counters.dropped_unauthenticated, forged, "{counters:?}");
    assert_eq!(
        counters.contributions_rejected_mirrored, 0,
        "an honest robot was flagged: {counters:?}"
    );
    // The model file names its two contributors only.
    let provenance =
        std::fs::read_to_string(team_server::store::provenance_path(&model)).expect("provenance");
    let players: Vec<&str> = provenance.lines().filter(|l| l.starts_with("player")).collect();
    assert_eq!(players, ["player = 1", "player = 2"], "{provenance}");
    let _ = timeout(T, robots.close()).await;
    let _ = timeout(T, attacker.close()).await;
}

#[tokio::test(flavor = "multi_thread")]
async fn captured_messages_sent_again_are_dropped_as_replays_and_counted() {
    let creds = Creds::issue("replay");
    let endpoint = format!("tcp/127.0.0.1:{}", free_loopback_port().expect("port"));
    let server = server(&creds, &endpoint, false, None).await;
    let robots = session(&endpoint, None).await.expect("robots");
    let _tokens = (token(&robots, 1).await, token(&robots, 2).await);
    // The attacker listens to everything the robots say.
    let attacker = session(&endpoint, None).await.expect("attacker");
    let captured = timeout(
        T,
        attacker.declare_subscriber(format!("spl/team/{TEAM}/robot/**")),
    )
    .await
    .expect("in time")
    .expect("subscriber");
    sleep(Duration::from_millis(300)).await;
    teach(&robots, &creds).await;
    let before = wait_for_tiles(&robots, &creds, 20).await;
    let mut replays = Vec::new();
    while let Ok(Ok(sample)) = timeout(Duration::from_millis(500), captured.recv_async()).await {
        replays.push((
            sample.key_expr().as_str().to_string(),
            sample.payload().to_bytes().into_owned(),
        ));
    }
    // Of two statuses and eight deltas (under congestion a put may skip a
    // slow subscriber).
    assert!(replays.len() >= 4, "{} captured", replays.len());
    for _ in 0..2 {
        for (key, bytes) in &replays {
            send(&attacker, key.clone(), bytes.clone()).await;
        }
    }
    sleep(Duration::from_millis(500)).await;
    let after = merged(&robots, &creds).await;
    assert_eq!(after.version, before.version, "a replay changed the merged model");
    let counters = server.stop().await;
    assert_eq!(
        counters.dropped_replayed,
        2 * replays.len() as u64,
        "{counters:?}"
    );
    let _ = timeout(T, robots.close()).await;
    let _ = timeout(T, attacker.close()).await;
}

fn agent_config(creds: &Creds, player: u8) -> AgentConfig {
    AgentConfig {
        credentials: Some(creds.credentials(&creds.robot(player))),
        query_timeout: Duration::from_millis(800),
        ..AgentConfig::new(TEAM, player, RoomAwarenessParams::default())
    }
}

/// Runs an agent for `for_` and returns its counters.
async fn run_agent(endpoint: &str, config: AgentConfig, for_: Duration) -> robot_agent::node::AgentCounters {
    let s = session(endpoint, None).await.expect("agent session");
    let counters = timeout(
        T,
        robot_agent::node::run(s.clone(), config, async move { sleep(for_).await }),
    )
    .await
    .expect("the agent stops in time")
    .expect("the agent runs");
    let _ = timeout(T, s.close()).await;
    counters
}

#[tokio::test(flavor = "multi_thread")]
async fn a_forged_model_reply_and_a_forged_verdict_do_not_reach_the_agent() {
    let creds = Creds::issue("answers");
    let endpoint = format!("tcp/127.0.0.1:{}", free_loopback_port().expect("port"));
    // First only the forger: a second queryable on the server's key answering
    // a turned 17-tile model, and a verdict telling robot 3 its model is
    // mirrored, one unsigned and one signed with a robot's key.
    let router = timeout(
        T,
        zenoh::open(
            NetworkArgs::loopback(Mode::Router, Some(endpoint.clone()), None)
                .config(Mode::Router)
                .expect("config"),
        ),
    )
    .await
    .expect("in time")
    .expect("router");
    let forger = session(&endpoint, None).await.expect("forger");
    let forged_model = ModelSnapshot {
        geometry: delta(0..1, false).geometry,
        version: 99,
        carpet: None,
        tiles: delta(0..17, true).tiles,
    };
    let key = keys::server_model(TEAM);
    let queryable = timeout(T, forger.declare_queryable(&key))
        .await
        .expect("in time")
        .expect("queryable");
    let answers = {
        let key = key.clone();
        let body = Body::ModelSnapshot(forged_model);
        tokio::spawn(async move {
            let mut as_server = Sealer::insecure(TEAM, SERVER);
            while let Ok(query) = queryable.recv_async().await {
                let bytes = as_server.seal(&key, 0, wall_ms(), body.clone()).expect("seals");
                let _ = query.reply(&key, bytes).await;
            }
        })
    };
    let verdicts = {
        let forger = forger.clone();
        let mut signed_by_robot = creds.sealer(4);
        tokio::spawn(async move {
            let key = keys::crosscheck(TEAM, 3);
            let verdict = Body::Verdict(Verdict {
                player: 3,
                ball: BallCheck::Mirrored,
                model_mirrored: true,
                mirrored_support: 1.0,
                ball_time_ms: 0,
            });
            for _ in 0..20 {
                let mut unsigned = Sealer::insecure(TEAM, SERVER);
                for sealer in [&mut unsigned, &mut signed_by_robot] {
                    let bytes = sealer.seal(&key, 0, wall_ms(), verdict.clone()).expect("seals");
                    let _ = forger.put(&key, bytes).await;
                }
                sleep(Duration::from_millis(50)).await;
            }
        })
    };
    sleep(Duration::from_millis(300)).await;
    let alone = run_agent(&endpoint, agent_config(&creds, 3), Duration::from_millis(1500)).await;
    assert_eq!(
        alone.merged_models_received, 0,
        "the forged model was taken: {alone:?}"
    );
    assert_eq!(alone.verdicts, 0, "a forged verdict was taken: {alone:?}");
    assert!(alone.opened.bad_signature >= 3, "{alone:?}");
    verdicts.await.expect("forger");
    let _ = timeout(T, router.close()).await;

    // Now the server too, with its model: the agent takes the server's reply,
    // whichever comes first.
    let server = server(&creds, &endpoint, false, None).await;
    let robots = session(&endpoint, None).await.expect("robots");
    let _tokens = (token(&robots, 1).await, token(&robots, 2).await);
    sleep(Duration::from_millis(300)).await;
    teach(&robots, &creds).await;
    wait_for_tiles(&robots, &creds, 20).await;
    let with_server = run_agent(&endpoint, agent_config(&creds, 3), Duration::from_millis(1500)).await;
    assert_eq!(with_server.merged_models_received, 1, "{with_server:?}");
    assert_eq!(with_server.models_replaced, 0, "{with_server:?}");
    answers.abort();
    server.stop().await;
    let _ = timeout(T, robots.close()).await;
    let _ = timeout(T, forger.close()).await;
}

#[tokio::test(flavor = "multi_thread")]
async fn the_router_admits_only_the_teams_identities_and_each_robot_only_under_its_own_keys() {
    let creds = Creds::issue("router");
    let endpoint = format!("tcp/127.0.0.1:{}", free_loopback_port().expect("port"));
    let server = server(&creds, &endpoint, true, None).await;
    // Nobody without the team's credentials gets in, nor with a wrong password.
    assert!(
        session(&endpoint, None).await.is_err(),
        "a session without a user was admitted"
    );
    let wrong = creds.0.join("wrong");
    std::fs::create_dir(&wrong).expect("dir");
    for f in [protocol::auth::ROSTER_FILE, protocol::auth::IDENTITY_FILE] {
        let text = std::fs::read_to_string(creds.robot(4).join(f)).expect("read");
        let text = text
            .lines()
            .map(|l| {
                if l.starts_with("zenoh_password") {
                    "zenoh_password = \"guess\""
                } else {
                    l
                }
            })
            .collect::<Vec<_>>()
            .join("\n");
        std::fs::write(wrong.join(f), text).expect("write");
    }
    assert!(
        session(&endpoint, Some(&wrong)).await.is_err(),
        "a wrong password was admitted"
    );

    // Robot 3 logged in as itself: heard under its own keys only.
    let three = session(&endpoint, Some(&creds.robot(3))).await.expect("robot 3");
    let four = session(&endpoint, Some(&creds.robot(4))).await.expect("robot 4");
    let _t3 = token(&three, 3).await;
    let _t4 = token(&four, 4).await;
    // Robot 4 tries to be the server: a queryable on its model key and
    // verdicts on robot 3's key; and to speak for robot 3.
    let fake = timeout(T, four.declare_queryable(keys::server_model(TEAM)))
        .await
        .expect("in time")
        .expect("a declaration the router then ignores");
    let verdicts = timeout(T, three.declare_subscriber(keys::crosscheck(TEAM, 3)))
        .await
        .expect("in time")
        .expect("subscriber");
    sleep(Duration::from_millis(300)).await;
    let mut s3 = creds.sealer(3);
    let mut s4 = creds.sealer(4);
    put_as(&three, &mut s3, 3, RobotTopic::Status, Body::Status(sure())).await;
    put_as(&four, &mut s4, 4, RobotTopic::Status, Body::Status(sure())).await;
    // Denied by the router: never reach the server.
    put_as(&three, &mut s3, 4, RobotTopic::Status, Body::Status(sure())).await;
    put_as(
        &three,
        &mut s3,
        11,
        RobotTopic::Model,
        Body::ModelDelta(delta(0..36, true)),
    )
    .await;
    let key = keys::crosscheck(TEAM, 3);
    let bytes = s4.seal(&key, 0, wall_ms(), Body::Status(sure())).expect("seals");
    let _ = four.put(&key, bytes).await;
    // Robot 3's query reaches the server only.
    let replies = timeout(
        T,
        three
            .get(keys::server_model(TEAM))
            .target(zenoh::query::QueryTarget::All)
            .consolidation(zenoh::query::ConsolidationMode::None)
            .timeout(Duration::from_secs(1)),
    )
    .await
    .expect("in time")
    .expect("get");
    let mut opener = Opener::new(
        TEAM,
        Some(&creds.credentials(&creds.server())),
        DEFAULT_MAX_SKEW_MS,
    );
    let mut answers = 0;
    while let Ok(Ok(reply)) = timeout(T, replies.recv_async()).await {
        let sample = reply.result().expect("a reply");
        opener
            .open(
                &keys::server_model(TEAM),
                SERVER,
                &sample.payload().to_bytes(),
                wall_ms(),
            )
            .expect("only the server answers");
        answers += 1;
    }
    assert_eq!(answers, 1);
    assert!(
        timeout(Duration::from_millis(300), fake.recv_async())
            .await
            .is_err(),
        "robot 4's queryable was asked"
    );
    // Robot 3 hears only the server's verdicts on its key.
    for _ in 0..5 {
        let sample = timeout(T, verdicts.recv_async())
            .await
            .expect("a verdict")
            .expect("sample");
        let bytes = sample.payload().to_bytes();
        let o = opener
            .open(&key, SERVER, &bytes, wall_ms())
            .expect("a verdict of the server");
        assert!(matches!(o.envelope.body, Body::Verdict(_)));
    }
    let counters = server.stop().await;
    assert_eq!(
        counters.received, 2,
        "only robots 3's and 4's own statuses arrive: {counters:?}"
    );
    assert_eq!(counters.dropped_unauthenticated, 0, "{counters:?}");
    let _ = timeout(T, three.close()).await;
    let _ = timeout(T, four.close()).await;
}

#[tokio::test(flavor = "multi_thread")]
async fn over_tls_only_machines_with_the_teams_certificates_connect_and_the_traffic_is_unreadable() {
    let creds = Creds::issue("tls");
    let router_port = free_loopback_port().expect("port");
    let server = server(&creds, &format!("tls/127.0.0.1:{router_port}"), true, None).await;
    // A TCP proxy on the way records what goes over the wire.
    let (proxy_port, wire) = recording_proxy(router_port).await;
    let via_proxy = format!("tls/localhost:{proxy_port}");
    let robot = session(&via_proxy, Some(&creds.robot(1)))
        .await
        .expect("robot 1 over TLS");
    let _t = token(&robot, 1).await;
    sleep(Duration::from_millis(300)).await;
    let mut s1 = creds.sealer(1);
    for _ in 0..5 {
        put_as(&robot, &mut s1, 1, RobotTopic::Status, Body::Status(sure())).await;
    }
    sleep(Duration::from_millis(300)).await;
    // A machine with another authority's certificate (another team's, or
    // last year's): the TLS handshake fails.
    let other = Creds::issue("tls-other");
    assert!(
        session(&format!("tls/localhost:{router_port}"), Some(&other.robot(1)))
            .await
            .is_err(),
        "a machine with another authority's certificate connected over TLS"
    );
    let counters = server.stop().await;
    assert_eq!(counters.received, 5, "{counters:?}");
    let captured = wire.lock().expect("lock").clone();
    assert!(captured.len() > 1000, "the proxy saw {} bytes", captured.len());
    let contains = |needle: &[u8]| captured.windows(needle.len()).any(|w| w == needle);
    assert!(
        !contains(b"t5-robot1"),
        "the user name went over the wire readable"
    );
    assert!(
        !contains(b"spl/team/5"),
        "a key expression went over the wire readable"
    );
    let _ = timeout(T, robot.close()).await;
}

/// Copies bytes from one side of the proxy to the other, keeping a copy.
async fn relay(
    mut from: tokio::net::tcp::OwnedReadHalf,
    mut to: tokio::net::tcp::OwnedWriteHalf,
    wire: std::sync::Arc<std::sync::Mutex<Vec<u8>>>,
) {
    use tokio::io::{AsyncReadExt, AsyncWriteExt};
    let mut buf = vec![0u8; 65536];
    while let Ok(n) = from.read(&mut buf).await {
        if n == 0 || to.write_all(&buf[..n]).await.is_err() {
            break;
        }
        if let Ok(mut w) = wire.lock() {
            w.extend_from_slice(&buf[..n]);
        }
    }
}

/// The peak resident memory of a process so far (`VmHWM`), KiB (Linux).
fn peak_resident_kib(pid: u32) -> Option<u64> {
    let status = std::fs::read_to_string(format!("/proc/{pid}/status")).ok()?;
    let line = status.lines().find(|l| l.starts_with("VmHWM:"))?;
    line.split_whitespace().nth(1)?.parse().ok()
}

/// Kills the child at the end of the test, passed or not.
struct Child(std::process::Child);

impl Drop for Child {
    fn drop(&mut self) {
        let _ = self.0.kill();
        let _ = self.0.wait();
    }
}

#[tokio::test(flavor = "multi_thread")]
async fn messages_of_hundreds_of_megabytes_are_dropped_before_they_take_the_servers_memory() {
    let port = free_loopback_port().expect("port");
    let endpoint = format!("tcp/127.0.0.1:{port}");
    let server = Child(
        std::process::Command::new(system_tests::binary("team_server"))
            .args(["--team", "5", "--listen", &endpoint])
            .stdout(std::process::Stdio::null())
            .stderr(std::process::Stdio::null())
            .spawn()
            .expect("team_server starts"),
    );
    let pid = server.0.id();
    // The server answers (no credentials: loopback).
    let answers = |s: zenoh::Session| async move {
        let key = keys::server_model(TEAM);
        let replies = timeout(T, s.get(&key).timeout(Duration::from_secs(2)))
            .await
            .ok()?
            .ok()?;
        let mut opener = Opener::insecure(TEAM, DEFAULT_MAX_SKEW_MS);
        while let Ok(Ok(reply)) = timeout(T, replies.recv_async()).await {
            if let Ok(sample) = reply.result() {
                if opener
                    .open(&key, SERVER, &sample.payload().to_bytes(), wall_ms())
                    .is_ok()
                {
                    return Some(());
                }
            }
        }
        None
    };
    let mut client = None;
    for _ in 0..100 {
        if let Ok(s) = session(&endpoint, None).await {
            if answers(s.clone()).await.is_some() {
                client = Some(s);
                break;
            }
        }
        sleep(Duration::from_millis(100)).await;
    }
    let client = client.expect("the server answers");
    sleep(Duration::from_secs(1)).await;
    let idle = peak_resident_kib(pid).expect("resident memory");
    // Beyond Zenoh's default limit (1 GiB), and within it.
    for mib in [1100usize, 900] {
        let huge = vec![7u8; mib << 20];
        let sent = timeout(
            Duration::from_secs(120),
            client
                .put(keys::robot(TEAM, 1, RobotTopic::Status), huge)
                .congestion_control(zenoh::qos::CongestionControl::Block),
        )
        .await;
        assert!(sent.is_ok(), "the put of {mib} MiB did not return");
        sleep(Duration::from_secs(2)).await;
    }
    let after = peak_resident_kib(pid).expect("resident memory");
    assert!(
        after < idle + 64 * 1024,
        "the server's peak resident memory grew from {idle} KiB to {after} KiB"
    );
    // It still answers, to a new session if the link was closed.
    let again = session(&endpoint, None).await.expect("a new session");
    assert!(
        answers(again.clone()).await.is_some(),
        "the server no longer answers"
    );
    eprintln!(
        "team_server peak resident memory: idle {idle} KiB, after 1100 and 900 MiB messages {after} KiB"
    );
    let _ = timeout(T, client.close()).await;
    let _ = timeout(T, again.close()).await;
}

/// A TCP proxy to `port` on loopback that keeps a copy of every byte; its port
/// and the bytes.
async fn recording_proxy(port: u16) -> (u16, std::sync::Arc<std::sync::Mutex<Vec<u8>>>) {
    let proxy = tokio::net::TcpListener::bind("127.0.0.1:0").await.expect("proxy");
    let proxy_port = proxy.local_addr().expect("addr").port();
    let wire = std::sync::Arc::new(std::sync::Mutex::new(Vec::<u8>::new()));
    let copy = wire.clone();
    tokio::spawn(async move {
        while let Ok((inbound, _)) = proxy.accept().await {
            let Ok(outbound) = tokio::net::TcpStream::connect(("127.0.0.1", port)).await else {
                continue;
            };
            let (ri, wi) = inbound.into_split();
            let (ro, wo) = outbound.into_split();
            tokio::spawn(relay(ri, wo, copy.clone()));
            tokio::spawn(relay(ro, wi, copy.clone()));
        }
    });
    (proxy_port, wire)
}

/// Publishes `n` 320×240 frames of robot `player` from `software` (ticks from
/// `first`) and waits for the agent's answer to each; how many were answered.
async fn frames_answered(software: &zenoh::Session, creds: &Creds, player: u8, first: u64, n: u64) -> u64 {
    let mut sealer = creds.sealer(player);
    let robot = creds.credentials(&creds.robot(player));
    let mut opener = Opener::new(TEAM, Some(&robot), DEFAULT_MAX_SKEW_MS);
    let outputs = timeout(
        T,
        software.declare_subscriber(keys::robot(TEAM, player, RobotTopic::Output)),
    )
    .await
    .expect("in time")
    .expect("subscriber");
    let key = keys::robot(TEAM, player, RobotTopic::Input);
    let mut answered = 0;
    for tick in first..first + n {
        let msg = protocol::FrameInputMsg {
            localization_reset: tick == 0,
            ..protocol::FrameInputMsg::standing(
                tick,
                320,
                240,
                [90u8, 128].repeat(320 * 240),
                protocol::Pose {
                    x: -1.0,
                    y: 0.5,
                    theta: 0.3,
                },
                0.1,
            )
        };
        let bytes = sealer
            .seal(&key, tick * 100, wall_ms(), Body::FrameInput(msg))
            .expect("a frame");
        // As a lock-step simulator sends them: not dropped under congestion.
        let put = software
            .put(&key, bytes)
            .congestion_control(zenoh::qos::CongestionControl::Block);
        timeout(T, put).await.expect("in time").expect("put");
        let deadline = tokio::time::Instant::now() + Duration::from_secs(5);
        while let Ok(Ok(sample)) = tokio::time::timeout_at(deadline, outputs.recv_async()).await {
            let opened = opener
                .open(
                    sample.key_expr().as_str(),
                    player,
                    &sample.payload().to_bytes(),
                    wall_ms(),
                )
                .map(|o| o.envelope);
            if matches!(opened, Ok(protocol::Envelope { body: Body::FrameResult(r), .. }) if r.tick == tick) {
                answered += 1;
                break;
            }
        }
    }
    answered
}

#[tokio::test(flavor = "multi_thread")]
async fn a_robots_frames_reach_its_agent_on_the_robot_and_do_not_cross_the_link_to_the_sideline() {
    let creds = Creds::issue("onboard");
    let router_port = free_loopback_port().expect("port");
    let server = server(&creds, &format!("tls/127.0.0.1:{router_port}"), true, None).await;
    // The robot's link to the sideline, through a proxy that counts the bytes.
    let (proxy_port, wire) = recording_proxy(router_port).await;
    let sideline = format!("tls/localhost:{proxy_port}");
    // The agent on the robot, as the README sets it up (`robot_agent run
    // --connect … --robot-listen tcp/127.0.0.1:…`): the team's session connects
    // to the sideline, a session of its own listens on loopback for the robot's
    // software.
    let onboard = format!("tcp/127.0.0.1:{}", free_loopback_port().expect("port"));
    let open_as_robot = |args: NetworkArgs| {
        let config = args
            .with_identity(&creds.robot(2))
            .config(Mode::Peer)
            .expect("config");
        async move {
            timeout(T, zenoh::open(config))
                .await
                .expect("in time")
                .expect("a session")
        }
    };
    let open_as_robot3 = |args: NetworkArgs| {
        let config = args
            .with_identity(&creds.robot(3))
            .config(Mode::Peer)
            .expect("config");
        async move {
            timeout(T, zenoh::open(config))
                .await
                .expect("in time")
                .expect("a session")
        }
    };
    let team_session = open_as_robot(NetworkArgs::loopback(Mode::Peer, None, Some(sideline.clone()))).await;
    let robot_session = open_as_robot(NetworkArgs::loopback(Mode::Peer, Some(onboard.clone()), None)).await;
    let config = AgentConfig {
        credentials: Some(creds.credentials(&creds.robot(2))),
        ..AgentConfig::new(TEAM, 2, RoomAwarenessParams::default())
    };
    let (stop, stopped) = tokio::sync::oneshot::channel::<()>();
    let agent = tokio::spawn(robot_agent::node::run_with_robot_link(
        team_session.clone(),
        robot_session.clone(),
        config,
        async move {
            let _ = stopped.await;
        },
    ));
    // The robot's software connects to its agent only, as a peer on loopback.
    let software = {
        let args =
            NetworkArgs::loopback(Mode::Client, None, Some(onboard.clone())).with_identity(&creds.robot(2));
        timeout(T, zenoh::open(args.config(Mode::Client).expect("config")))
            .await
            .expect("in time")
            .expect("the robot's software connects to its agent")
    };
    sleep(Duration::from_millis(500)).await;
    let frame_bytes = 320 * 240 * 2;
    let before = wire.lock().expect("lock").len();
    let answered = frames_answered(&software, &creds, 2, 0, 20).await;
    let crossed = wire.lock().expect("lock").len() - before;
    if answered != 20 {
        let _ = stop.send(());
        let counters = timeout(T, agent).await;
        panic!("the agent answered {answered} of 20 frames: {counters:?}");
    }
    assert!(
        crossed < 2 * frame_bytes,
        "{crossed} bytes went to the sideline for 20 frames of {frame_bytes} bytes"
    );
    // Against it, robot 3 as before: its agent and its software each on one
    // session to the sideline's router. Its frames cross the link there and
    // back.
    let agent3_session =
        open_as_robot3(NetworkArgs::loopback(Mode::Peer, None, Some(sideline.clone()))).await;
    let (stop3, stopped3) = tokio::sync::oneshot::channel::<()>();
    let agent3 = tokio::spawn(robot_agent::node::run(
        agent3_session.clone(),
        AgentConfig {
            credentials: Some(creds.credentials(&creds.robot(3))),
            ..AgentConfig::new(TEAM, 3, RoomAwarenessParams::default())
        },
        async move {
            let _ = stopped3.await;
        },
    ));
    let remote = session(&sideline, Some(&creds.robot(3)))
        .await
        .expect("robot 3's software connects to the sideline");
    sleep(Duration::from_millis(500)).await;
    // A first frame until the way through the router is set up (not counted).
    let _ = frames_answered(&remote, &creds, 3, 0, 1).await;
    let before = wire.lock().expect("lock").len();
    let answered = frames_answered(&remote, &creds, 3, 1, 5).await;
    let crossed_remote = wire.lock().expect("lock").len() - before;
    assert_eq!(answered, 5, "robot 3's agent answered {answered} of 5 frames");
    assert!(
        crossed_remote > 2 * 5 * frame_bytes,
        "only {crossed_remote} bytes crossed for 5 frames through the sideline"
    );
    let _ = stop3.send(());
    let _ = timeout(T, agent3).await;
    let _ = timeout(T, agent3_session.close()).await;
    eprintln!(
        "to the sideline: {crossed} bytes for 20 frames kept on the robot, {crossed_remote} bytes for 5 frames through the router"
    );
    let _ = stop.send(());
    let _ = timeout(T, agent).await;
    let _ = timeout(T, software.close()).await;
    let _ = timeout(T, remote.close()).await;
    let _ = timeout(T, team_session.close()).await;
    let _ = timeout(T, robot_session.close()).await;
    let _ = server.stop().await;
}

/// A GameController packet of team `TEAM`'s game with `budget` messages left.
fn control_packet(budget: u16) -> Vec<u8> {
    let mut data = protocol::gamecontroller::ControlData::playing([TEAM, TEAM + 1]);
    data.teams[0].message_budget = budget;
    data.first_half = 1;
    data.to_bytes().to_vec()
}

#[tokio::test(flavor = "multi_thread")]
async fn in_a_match_the_agent_talks_only_to_its_robots_software_in_authenticated_team_message_parts() {
    use protocol::team_part::{PartOpener, PartSealer, RoomPart, PART_BYTES};
    let creds = Creds::issue("match");
    let key = protocol::auth::load_team_message_key(&creds.robot(2), TEAM).expect("the team-message key");
    // No server, no router: the team's session reaches nobody; the robot's
    // software connects to its agent on loopback.
    let onboard = format!("tcp/127.0.0.1:{}", free_loopback_port().expect("port"));
    let open = |args: NetworkArgs| {
        let config = args
            .with_identity(&creds.robot(2))
            .config(Mode::Peer)
            .expect("config");
        async move {
            timeout(T, zenoh::open(config))
                .await
                .expect("in time")
                .expect("a session")
        }
    };
    let team_session = open(NetworkArgs::loopback(Mode::Peer, None, None)).await;
    let robot_session = open(NetworkArgs::loopback(Mode::Peer, Some(onboard.clone()), None)).await;
    let gc_port = protocol::net::free_loopback_udp_port().expect("a UDP port");
    let config = AgentConfig {
        credentials: Some(creds.credentials(&creds.robot(2))),
        gamecontroller: Some(std::net::SocketAddr::from(([127, 0, 0, 1], gc_port))),
        match_mode: Some(robot_agent::match_mode::MatchParams::new(key)),
        ..AgentConfig::new(TEAM, 2, RoomAwarenessParams::default())
    };
    let (stop, stopped) = tokio::sync::oneshot::channel::<()>();
    let agent = tokio::spawn(robot_agent::node::run_with_robot_link(
        team_session.clone(),
        robot_session.clone(),
        config,
        async move {
            let _ = stopped.await;
        },
    ));
    let software = {
        let args =
            NetworkArgs::loopback(Mode::Client, None, Some(onboard.clone())).with_identity(&creds.robot(2));
        timeout(T, zenoh::open(args.config(Mode::Client).expect("config")))
            .await
            .expect("in time")
            .expect("the robot's software connects to its agent")
    };
    let parts_out = timeout(T, software.declare_subscriber(keys::team_part_out(TEAM, 2)))
        .await
        .expect("in time")
        .expect("subscriber");
    sleep(Duration::from_millis(500)).await;
    // The GameController announces the budget.
    let gc = std::net::UdpSocket::bind("127.0.0.1:0").expect("a socket");
    gc.send_to(&control_packet(1200), ("127.0.0.1", gc_port))
        .expect("sent");
    sleep(Duration::from_millis(200)).await;
    assert_eq!(frames_answered(&software, &creds, 2, 0, 10).await, 10);
    // Its first part, sealed with the team's key, came to the robot's software.
    let sample = timeout(T, parts_out.recv_async())
        .await
        .expect("a part in time")
        .expect("a part");
    let bytes = sample.payload().to_bytes();
    assert_eq!(bytes.len(), PART_BYTES);
    let part = PartOpener::new(TEAM, 4, key, 10_000)
        .open(&bytes, wall_ms() as u32)
        .expect("a teammate opens it");
    assert_eq!(part.player, 2);
    // A teammate's part and a forged one, as the robot's software hands them in.
    let teammate = PartSealer::new(TEAM, key).seal(&RoomPart {
        player: 3,
        fallen: false,
        penalised: false,
        flipped: false,
        in_doubt: false,
        pose: protocol::Pose::default(),
        confidence_current: 0.9,
        confidence_mirrored: 0.1,
        ball: Some(([2.0, 1.0], 0)),
        venue_model: 0,
        sent_ms: wall_ms() as u32,
    });
    let mut forged = teammate;
    forged[5] ^= 1;
    for p in [teammate.to_vec(), forged.to_vec()] {
        timeout(T, software.put(keys::team_part_in(TEAM, 2), p))
            .await
            .expect("in time")
            .expect("put");
    }
    // Frames after them (sent on the same session, so they reach the agent after
    // the parts): an answer shows the agent went on. The first may go out before
    // the new answer subscriber reached the agent, so one of three suffices.
    assert!(frames_answered(&software, &creds, 2, 10, 3).await >= 1);
    let _ = stop.send(());
    let counters = timeout(T, agent)
        .await
        .expect("stops")
        .expect("joins")
        .expect("runs");
    let m = counters.match_mode;
    assert_eq!((m.parts.opened, m.parts.forged), (1, 1), "{m:?}");
    assert!(m.sent >= 1);
    // Nothing of a server's: no query, no status published (nobody to hear).
    assert_eq!(counters.merged_models_received, 0);
    assert_eq!(counters.gamecontroller_packets, 1);
}

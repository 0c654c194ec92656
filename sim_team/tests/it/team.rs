//! The team over real Zenoh sessions on loopback, in one process: the team server,
//! robot agents, and the simulator publishing each robot's camera frames and
//! waiting for every agent's result before the next tick (lock-step).

use std::time::Duration;

use protocol::auth::{wall_ms, Sealer};
use protocol::keys::{self, RobotTopic};
use protocol::net::{free_loopback_port, Mode, NetworkArgs};
use protocol::{decode, Body, Envelope, FrameInputMsg, Pose};
use robot_agent::camera::{camera_pose, CameraParams, Intrinsics, TorsoTilt};
use robot_agent::frames::RobotPose;
use robot_agent::node::{run as run_agent, AgentConfig, AgentCounters};
use robot_agent::yuyv::YuyvBuffer;
use robot_agent::RoomAwarenessParams;
use sim_team::render::{Effects, Renderer};
use sim_team::venue::Venue;
use sim_team::world::head_scan;
use team_server::node::{run as run_server, ServerConfig};
use tokio::time::timeout;

const TEAM: u8 = 9;
const T: Duration = Duration::from_secs(20);

async fn open(net: NetworkArgs, mode: Mode) -> zenoh::Session {
    timeout(T, zenoh::open(net.config(mode).expect("config")))
        .await
        .expect("open in time")
        .expect("session")
}

type Stop = tokio::sync::oneshot::Sender<()>;

fn agent(
    session: zenoh::Session,
    player: u8,
) -> (Stop, tokio::task::JoinHandle<anyhow::Result<AgentCounters>>) {
    let (stop, rx) = tokio::sync::oneshot::channel::<()>();
    let config = AgentConfig {
        model_interval: Duration::from_millis(200),
        status_interval: Duration::from_millis(100),
        ..AgentConfig::new(TEAM, player, RoomAwarenessParams::default())
    };
    let task = tokio::spawn(async move {
        run_agent(session, config, async {
            let _ = rx.await;
        })
        .await
    });
    (stop, task)
}

/// One robot's frame at time `t`, standing at `pose`.
fn frame(renderer: &mut Renderer, venue: &Venue, pose: RobotPose, t: f64, tick: u64) -> FrameInputMsg {
    let params = CameraParams::default();
    let head = head_scan(t);
    let cam = camera_pose(&pose, head, TorsoTilt::default(), &params);
    let mut img = YuyvBuffer {
        width: 0,
        height: 0,
        data: Vec::new(),
    };
    renderer.render(venue, &cam, &[], &Effects::default(), &mut img);
    FrameInputMsg {
        tick,
        width: img.width,
        height: img.height,
        yuyv: img.data,
        pose: Pose {
            x: pose.x() as f32,
            y: pose.y() as f32,
            theta: pose.theta() as f32,
        },
        spread: 0.05,
        reflection_share: 0.0,
        heading_spread: 0.05,
        head_yaw: head.yaw as f32,
        head_pitch: head.pitch as f32,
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

/// A running team server: stop it to get its counters.
struct Server {
    stop: Stop,
    task: tokio::task::JoinHandle<anyhow::Result<team_server::node::Counters>>,
    session: zenoh::Session,
}

impl Server {
    async fn start(endpoint: &str) -> Self {
        let session = open(
            NetworkArgs::loopback(Mode::Router, Some(endpoint.to_string()), None),
            Mode::Router,
        )
        .await;
        let (stop, rx) = tokio::sync::oneshot::channel::<()>();
        let task = tokio::spawn(run_server(
            session.clone(),
            ServerConfig {
                team: TEAM,
                publish_interval: Duration::from_millis(100),
                ..ServerConfig::default()
            },
            async {
                let _ = rx.await;
            },
        ));
        Self { stop, task, session }
    }

    async fn stop(self) -> team_server::node::Counters {
        let _ = self.stop.send(());
        let counters = timeout(T, self.task)
            .await
            .expect("in time")
            .expect("joins")
            .expect("runs");
        let _ = timeout(T, self.session.close()).await;
        counters
    }
}

/// The bytes of a frame from `player`'s own software (no credentials: these
/// tests run on loopback), numbered by one seal per player for the process.
fn frame_bytes(player: u8, time_ms: u64, msg: FrameInputMsg) -> Vec<u8> {
    static SEALERS: std::sync::Mutex<std::collections::BTreeMap<u8, Sealer>> =
        std::sync::Mutex::new(std::collections::BTreeMap::new());
    let mut sealers = SEALERS.lock().expect("not poisoned");
    let sealer = sealers
        .entry(player)
        .or_insert_with(|| Sealer::insecure(TEAM, player));
    sealer
        .seal(
            &keys::robot(TEAM, player, RobotTopic::Input),
            time_ms,
            wall_ms(),
            Body::FrameInput(msg),
        )
        .expect("encodes")
}

/// Publishes one tick's frame of `player` and waits for that agent's result.
async fn lock_step(
    sim: &zenoh::Session,
    outputs: &zenoh::pubsub::Subscriber<zenoh::handlers::FifoChannelHandler<zenoh::sample::Sample>>,
    frames: Vec<(u8, FrameInputMsg)>,
) {
    let tick = frames.first().map_or(0, |(_, f)| f.tick);
    let n = frames.len();
    for (player, msg) in frames {
        let bytes = frame_bytes(player, tick * 100, msg);
        let put = sim
            .put(keys::robot(TEAM, player, RobotTopic::Input), bytes)
            .congestion_control(zenoh::qos::CongestionControl::Block);
        timeout(T, put).await.expect("put in time").expect("put");
    }
    let mut done = 0;
    while done < n {
        let sample = timeout(T, outputs.recv_async())
            .await
            .expect("every agent answers every tick")
            .expect("sample");
        if let Ok(Envelope {
            body: Body::FrameResult(r),
            ..
        }) = decode(&sample.payload().to_bytes(), TEAM)
        {
            if r.tick == tick {
                done += 1;
            }
        }
    }
}

#[tokio::test(flavor = "multi_thread")]
async fn two_robots_teach_the_server_and_a_substitute_starts_with_their_model() {
    let port = free_loopback_port().expect("a free port");
    let endpoint = format!("tcp/127.0.0.1:{port}");
    let server = Server::start(&endpoint).await;
    let client = || NetworkArgs::loopback(Mode::Client, None, Some(endpoint.clone()));
    let sim = open(client(), Mode::Client).await;
    let outputs = timeout(
        T,
        sim.declare_subscriber(keys::all_robots(TEAM, RobotTopic::Output)),
    )
    .await
    .expect("in time")
    .expect("subscriber");
    let mut agents = Vec::new();
    for player in [1u8, 2] {
        let s = open(client(), Mode::Client).await;
        agents.push((agent(s.clone(), player), s));
    }
    tokio::time::sleep(Duration::from_millis(500)).await;

    // Lock-step: 15 simulated seconds at 10 Hz, each tick's two frames, then both
    // results, before the next tick.
    let venue = Venue::procedural(1);
    let mut renderer = Renderer::new(Intrinsics::from_params(&CameraParams::default()).scaled_to(320, 240));
    let poses = [RobotPose::new(-3.2, -3.5, 1.57), RobotPose::new(3.2, 3.5, -1.57)];
    for tick in 0..150u64 {
        let t = tick as f64 * 0.1;
        let frames = (1u8..)
            .zip(poses)
            .map(|(player, pose)| (player, frame(&mut renderer, &venue, pose, t, tick)))
            .collect();
        lock_step(&sim, &outputs, frames).await;
    }
    // The deltas of the last second reach the server.
    tokio::time::sleep(Duration::from_millis(800)).await;

    // A substitute joins with no model: it asks the server and starts with the
    // team's model.
    let s = open(client(), Mode::Client).await;
    let (sub_stop, sub_task) = agent(s.clone(), 3);
    tokio::time::sleep(Duration::from_millis(1500)).await;
    let _ = sub_stop.send(());
    let substitute = timeout(T, sub_task)
        .await
        .expect("in time")
        .expect("joins")
        .expect("runs");
    assert_eq!(substitute.merged_models_received, 1, "{substitute:?}");

    for ((stop, task), session) in agents {
        let _ = stop.send(());
        let c = timeout(T, task)
            .await
            .expect("in time")
            .expect("joins")
            .expect("runs");
        assert_eq!(c.frames, 150, "{c:?}");
        assert_eq!(
            c.commands, 0,
            "a correctly localised robot was told to change: {c:?}"
        );
        let _ = timeout(T, session.close()).await;
    }
    let counters = server.stop().await;
    assert!(counters.contributions_accepted >= 2, "{counters:?}");
    assert_eq!(counters.contributions_rejected_mirrored, 0, "{counters:?}");
    let _ = timeout(T, s.close()).await;
    let _ = timeout(T, sim.close()).await;
}

#[tokio::test(flavor = "multi_thread")]
async fn an_agent_works_alone_while_the_server_is_down_and_catches_up_when_it_comes() {
    let sim_port = free_loopback_port().expect("a free port");
    let server_port = free_loopback_port().expect("a free port");
    let sim_endpoint = format!("tcp/127.0.0.1:{sim_port}");
    let server_endpoint = format!("tcp/127.0.0.1:{server_port}");
    // The robot's own software (here the simulator) and the agent talk peer to peer;
    // the agent also connects to a server that is not there yet.
    let sim = open(
        NetworkArgs::loopback(Mode::Peer, Some(sim_endpoint.clone()), None),
        Mode::Peer,
    )
    .await;
    let outputs = timeout(
        T,
        sim.declare_subscriber(keys::all_robots(TEAM, RobotTopic::Output)),
    )
    .await
    .expect("in time")
    .expect("subscriber");
    let mut net = NetworkArgs::loopback(Mode::Peer, None, Some(sim_endpoint));
    net.connect.push(server_endpoint.clone());
    let agent_session = open(net, Mode::Peer).await;
    let (stop, task) = agent(agent_session.clone(), 1);
    tokio::time::sleep(Duration::from_millis(500)).await;

    let venue = Venue::procedural(2);
    let mut renderer = Renderer::new(Intrinsics::from_params(&CameraParams::default()).scaled_to(320, 240));
    let pose = RobotPose::new(-3.2, -3.5, 1.57);
    let mut server = None;
    for tick in 0..120u64 {
        if tick == 60 {
            // The sideline machine comes up.
            server = Some(Server::start(&server_endpoint).await);
        }
        // The agent answers every tick, with or without a server.
        lock_step(
            &sim,
            &outputs,
            vec![(1, frame(&mut renderer, &venue, pose, tick as f64 * 0.1, tick))],
        )
        .await;
        if tick >= 60 {
            // Give the reconnection and the deltas real time.
            tokio::time::sleep(Duration::from_millis(30)).await;
        }
    }
    tokio::time::sleep(Duration::from_millis(1500)).await;
    let _ = stop.send(());
    let c = timeout(T, task)
        .await
        .expect("in time")
        .expect("joins")
        .expect("runs");
    assert_eq!(c.frames, 120, "{c:?}");
    let counters = server.expect("the server started").stop().await;
    assert!(
        counters.contributions_accepted >= 1,
        "the agent's model never reached the server: {counters:?}"
    );
    let _ = timeout(T, agent_session.close()).await;
    let _ = timeout(T, sim.close()).await;
}

/// The world's team over embedded Zenoh, as `sim_team paper --mode team` and
/// `sim_team scenario` run it (shortened).
mod in_the_world {
    use sim_team::experiment::{run_team_trial, Protocol, Test};
    use sim_team::scenario::{self, Scenario, ScenarioSettings};
    use sim_team::team::{Network, TeamOptions};
    use sim_team::venue::Venue;
    use sim_team::world::{Disturbances, WorldParams};

    fn world(seed: u64) -> WorldParams {
        WorldParams {
            disturbances: Disturbances::COMPETITION,
            seed,
            ..WorldParams::default()
        }
    }

    fn short(seed: u64) -> ScenarioSettings {
        ScenarioSettings {
            warm_up_s: 10.0,
            limit_s: 15.0,
            world: world(seed),
            ..ScenarioSettings::default()
        }
    }

    #[test]
    fn in_team_mode_a_mirrored_robot_beside_the_field_is_flipped_and_no_teammate_is() {
        let protocol = Protocol {
            learn_s: 10.0,
            limit_s: 30.0,
            settle_s: 3.0,
            world: world(5),
            ..Protocol::default()
        };
        let o = run_team_trial(
            Test::HeadOnly,
            &protocol,
            &Venue::procedural(5),
            &TeamOptions::default(),
            0,
            2,
        )
        .expect("the team runs");
        assert!(o.correct_s.is_some_and(|t| t <= 10.0), "{o:?}");
        assert_eq!(o.wrong_signals, 0, "{o:?}");
    }

    /// Team 0's players 1, 2, … standing at these poses (x, y, heading), each
    /// with an agent.
    fn standing_players(poses: &[[f64; 3]]) -> Vec<sim_team::world::RobotSetup> {
        use robot_agent::frames::RobotPose;
        use sim_team::world::{Awareness, Plan, RobotSetup};
        poses
            .iter()
            .enumerate()
            .map(|(k, p)| {
                let pose = RobotPose::new(p[0], p[1], p[2]);
                RobotSetup {
                    team: 0,
                    player: k as u8 + 1,
                    start: pose,
                    believed_start: pose,
                    plan: Plan::Stand,
                    awareness: Awareness::Remote,
                    accidents: false,
                }
            })
            .collect()
    }

    #[test]
    fn a_team_whose_robots_learn_on_the_halls_walls_has_its_models_merged_on_the_same_walls() {
        use sim_team::team::TeamLink;
        use sim_team::world::World;
        let setups = standing_players(&[[-2.0, 1.0, 0.3], [-2.0, -1.0, 0.3]]);
        let hall = Venue::procedural(4);
        let mut params = robot_agent::RoomAwarenessParams::default();
        params.tiles.walls = hall.measured_walls();
        assert!(params.tiles.walls.is_some());
        let mut world = World::new(&world(4), hall, &setups);
        for network in [Network::InMemory, Network::Embedded] {
            let options = TeamOptions {
                params: params.clone(),
                network: network.clone(),
                ..TeamOptions::default()
            };
            let mut link = TeamLink::start(options, &[0], &[(0, 1), (0, 2)]).expect("starts");
            for _ in 0..40 {
                link.step(&mut world).expect("a tick");
            }
            let report = link.stop().expect("stops");
            let server = &report.servers[&1];
            // The server takes the robots' tiles: nothing refused as another geometry.
            assert_eq!(server.dropped_invalid, 0, "{network:?}: {server:?}");
            assert!(server.contributions_accepted > 0, "{network:?}: {server:?}");
        }
    }

    #[test]
    fn a_restarted_agent_gets_the_teams_model_back_and_is_confident_again_without_relearning() {
        use robot_agent::frames::RobotPose;
        use sim_team::game::HOMES;
        use sim_team::team::TeamLink;
        use sim_team::world::{Awareness, Plan, RobotSetup, World};
        let setups: Vec<RobotSetup> = (0..5u8)
            .map(|k| {
                let home = HOMES[usize::from(k)];
                let pose = RobotPose::new(home[0], home[1], 0.0);
                RobotSetup {
                    team: 0,
                    player: k + 1,
                    start: pose,
                    believed_start: pose,
                    plan: Plan::Stand,
                    awareness: Awareness::Remote,
                    accidents: false,
                }
            })
            .collect();
        let mut world = World::new(&world(8), Venue::procedural(8), &setups);
        let robots: Vec<(u8, u8)> = setups.iter().map(|s| (s.team, s.player)).collect();
        let mut link = TeamLink::start(TeamOptions::default(), &[0], &robots).expect("the team starts");
        for _ in 0..150 {
            link.step(&mut world).expect("a tick");
        }
        // Player 3's agent is restarted: a new process would start the same way.
        let before = link.stop_agent(0, 3).expect("stops").expect("it ran");
        assert_eq!(before.frames, 150);
        link.start_agent(0, 3).expect("starts again");
        let mut confident_after = None;
        for k in 0..50 {
            link.step(&mut world).expect("a tick");
            let c = world.robots()[2].confidences.expect("answered");
            if confident_after.is_none() && c[0] >= 0.6 && c[0] > c[1] {
                confident_after = Some(k);
            }
        }
        let report = link.stop().expect("stops");
        let again = &report.agents[&(1, 3)];
        assert_eq!(again.merged_models_received, 1, "{again:?}");
        assert_eq!(again.frames, 50);
        assert!(
            confident_after.is_some_and(|k| k <= 20),
            "not confident within 2 s of the restart: {confident_after:?}"
        );
        assert!(world.robots().iter().all(|r| r.stats.flips == 0));
    }

    #[test]
    fn the_world_as_gamecontroller_tells_every_agent_the_game_state_and_hears_their_status_packets() {
        use sim_team::team::TeamLink;
        use sim_team::world::World;
        let setups = standing_players(&[[-2.0, 1.0, 0.3], [-2.0, -1.0, 0.3]]);
        let mut world = World::new(&world(3), Venue::procedural(3), &setups);
        // Over Zenoh: the control data and status packets go over loopback UDP.
        let options = TeamOptions {
            network: Network::Embedded,
            ..TeamOptions::default()
        };
        let mut link = TeamLink::start(options, &[0], &[(0, 1), (0, 2)]).expect("starts");
        for k in 0..60 {
            if k == 20 {
                world.bench(1, world.time() + 2.0);
            }
            link.step(&mut world).expect("a tick");
        }
        let estimate = world.robots()[0].estimate();
        let report = link.stop().expect("stops");
        let gc = report
            .gamecontroller
            .expect("the world acted as the GameController");
        for player in 1..=2 {
            let agent = &report.agents[&(1, player)];
            assert!(agent.gamecontroller_packets >= 10, "{agent:?}");
            assert_eq!(agent.gamecontroller_ignored, 0, "{agent:?}");
            // Once a second of frame time (6 s of frames), within the 0.5 to 2 s
            // the GameController requires.
            assert!((4..=8).contains(&agent.gamecontroller_returns), "{agent:?}");
            assert!((4..=8).contains(&gc.returns_of(1, player)), "{gc:?}");
        }
        assert_eq!(gc.returns_refused, 0);
        // The last status packet carries the pose the robot believed (mm).
        let last = gc.last[&(1, 1)];
        assert!(
            (f64::from(last.pose[0]) - estimate.x() * 1000.0).abs() < 200.0,
            "{last:?}"
        );
        assert!(
            (f64::from(last.pose[1]) - estimate.y() * 1000.0).abs() < 200.0,
            "{last:?}"
        );
        assert!(!last.fallen);
    }

    #[test]
    fn every_agent_records_its_run_and_the_recording_replays_to_the_same_result_for_every_frame() {
        use sim_team::team::TeamLink;
        use sim_team::world::World;
        let dir = std::env::temp_dir().join(format!("sim-team-record-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let setups = standing_players(&[[-3.0, 1.0, 0.3], [-2.0, -1.0, 2.0]]);
        let mut world = World::new(&world(11), Venue::procedural(11), &setups);
        // The agents' Zenoh nodes record.
        let options = TeamOptions {
            network: Network::Embedded,
            record: Some(dir.clone()),
            ..TeamOptions::default()
        };
        let mut link = TeamLink::start(options, &[0], &[(0, 1), (0, 2)]).expect("starts");
        for k in 0..80 {
            if k == 40 {
                // Player 2 is mirrored: its agent flips it, and the replay must too.
                world.robot_mut(1).expect("robot").mislocalize();
            }
            link.step(&mut world).expect("a tick");
        }
        let report = link.stop().expect("stops");
        for player in 1..=2u8 {
            let path = dir.join(format!("team1_player{player}.mcap"));
            let replayed = robot_agent::record::replay(&path, None).expect("replays");
            let agent = &report.agents[&(1, player)];
            assert_eq!(replayed.frames, agent.frames, "{replayed:?}");
            assert_eq!(replayed.identical, 80, "{replayed:?}");
            assert_eq!(replayed.different, 0);
            assert_eq!(replayed.replayed_commands, agent.commands);
            assert!(
                replayed.team_events > 0,
                "team messages were recorded: {replayed:?}"
            );
        }
        assert!(
            world.robots()[1].stats.flips >= 1,
            "the mirrored robot was flipped"
        );
        std::fs::remove_dir_all(dir).ok();
    }

    #[test]
    fn a_team_game_in_memory_is_the_same_bit_for_bit_run_after_run_and_in_its_replay() {
        use sim_team::game::{play_team, GameSettings};
        let settings = GameSettings {
            warm_up_s: 4.0,
            duration_s: 8.0,
            robots_per_team: 3,
            world: WorldParams {
                falls_per_minute: 6.0,
                penalties_per_minute: 3.0,
                penalty_s: 3.0,
                ..world(6)
            },
            ..GameSettings::default()
        };
        let root = std::env::temp_dir().join(format!("sim-team-determinism-{}", std::process::id()));
        let run = |name: &str| {
            let dir = root.join(name);
            std::fs::create_dir_all(&dir).unwrap();
            let options = TeamOptions {
                record: Some(dir.clone()),
                game_length_s: 12.0,
                ..TeamOptions::default()
            };
            let (game, team) = play_team(&settings, Venue::procedural(6), &options, None, &mut |_| {})
                .expect("the game runs");
            (serde_json::to_string(&game).unwrap(), team, dir)
        };
        let (game_a, team_a, dir_a) = run("a");
        let (game_b, team_b, dir_b) = run("b");
        assert_eq!(game_a, game_b, "the world");
        assert_eq!(
            team_a, team_b,
            "what the servers, agents and GameController counted"
        );
        assert!(team_a.agents.values().all(|a| a.frames == 120), "{team_a:?}");
        assert!(
            team_a.servers.values().all(|s| s.contributions_accepted > 0),
            "{team_a:?}"
        );
        for (team, player) in team_a.agents.keys() {
            let file = format!("team{team}_player{player}.mcap");
            let a = robot_agent::record::replay(&dir_a.join(&file), None).expect("replays");
            let b = robot_agent::record::replay(&dir_b.join(&file), None).expect("replays");
            assert_eq!((a.identical, a.different), (a.frames, 0), "{file}: {a:?}");
            assert_eq!(a.results, b.results, "{file}");
            assert!(a.team_events > 0, "{file}: {a:?}");
        }
        std::fs::remove_dir_all(root).ok();
    }

    #[test]
    fn a_match_runs_without_a_server_over_udp_within_the_budget_and_the_same_run_after_run() {
        use sim_team::game::{play_team, GameSettings};
        let settings = GameSettings {
            warm_up_s: 4.0,
            duration_s: 20.0,
            robots_per_team: 3,
            world: WorldParams {
                falls_per_minute: 6.0,
                penalties_per_minute: 3.0,
                penalty_s: 3.0,
                ..world(7)
            },
            ..GameSettings::default()
        };
        let options = TeamOptions {
            match_from_s: Some(4.0),
            game_length_s: 24.0,
            ..TeamOptions::default()
        };
        let run = || {
            play_team(&settings, Venue::procedural(7), &options, None, &mut |_| {}).expect("the match runs")
        };
        let (game_a, team_a) = run();
        let (game_b, team_b) = run();
        assert_eq!(
            serde_json::to_string(&game_a).unwrap(),
            serde_json::to_string(&game_b).unwrap()
        );
        assert_eq!(team_a, team_b);
        // The servers learned during set-up only; from kick-off the agents sent
        // parts, which their teammates opened, all within the budget (20 for the
        // team: one a second of the match).
        let sent = game_a.messages_sent.clone().expect("a match report");
        assert!(sent.values().all(|&n| (1..=20).contains(&n)), "{sent:?}");
        assert_eq!(game_a.messages_over_budget, Some(0));
        let opened: u64 = team_a.agents.values().map(|a| a.match_mode.parts.opened).sum();
        assert!(opened > 0, "{team_a:?}");
        assert!(team_a.agents.values().all(|a| a.match_mode.parts.forged == 0));
        assert!(
            team_a.servers.values().all(|s| s.contributions_accepted > 0),
            "set-up with the server"
        );
    }

    #[test]
    fn the_shipped_foxglove_layout_shows_topics_and_fields_a_game_recording_has() {
        use robot_agent::frames::RobotPose;
        use sim_team::team::TeamLink;
        use sim_team::world::{Awareness, Plan, RobotSetup, World};
        let root = std::path::PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("..");
        let layout: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(root.join("deploy/foxglove-layout.json")).unwrap())
                .expect("the layout is JSON");
        // Team 1's player 2, as `sim_team game --record DIR` names it.
        let dir = std::env::temp_dir().join(format!("sim-team-layout-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let setups: Vec<RobotSetup> = (1..=2u8)
            .map(|player| {
                let pose = RobotPose::new(-2.0, f64::from(player) - 1.5, 0.3);
                RobotSetup {
                    team: 0,
                    player,
                    start: pose,
                    believed_start: pose,
                    plan: Plan::Stand,
                    awareness: Awareness::Remote,
                    accidents: false,
                }
            })
            .collect();
        let mut world = World::new(&world(12), Venue::procedural(12), &setups);
        let options = TeamOptions {
            record: Some(dir.clone()),
            ..TeamOptions::default()
        };
        let mut link = TeamLink::start(options, &[0], &[(0, 1), (0, 2)]).expect("starts");
        for _ in 0..20 {
            link.step(&mut world).expect("a tick");
        }
        link.stop().expect("stops");
        let bytes = std::fs::read(dir.join("team1_player2.mcap")).expect("the recording");
        let mut messages: std::collections::BTreeMap<String, serde_json::Value> = Default::default();
        // The tiles drawn on the camera image: as many green outlines as the
        // frames had percepts.
        let (mut green, mut percepts) = (0u64, 0u64);
        robot_agent::record::for_each_message(&bytes, |topic, data| {
            if let Ok(v) = serde_json::from_slice::<serde_json::Value>(data) {
                if topic.ends_with("/result") {
                    percepts += v["percepts"].as_u64().unwrap_or(0);
                }
                if topic.ends_with("/tiles") {
                    green += v["points"]
                        .as_array()
                        .into_iter()
                        .flatten()
                        .filter(|p| p["outline_color"]["g"] == 0.9)
                        .count() as u64;
                }
                messages.entry(topic.to_string()).or_insert(v);
            }
            Ok(())
        })
        .expect("reads");
        assert!(percepts > 0, "the robots saw no tiles");
        assert_eq!(green, percepts);
        // Every topic the layout names, and every field it plots, is in the recording.
        let panels = layout["configById"].as_object().expect("panels");
        let mut topics = Vec::new();
        let mut fields = Vec::new();
        for (id, config) in panels {
            assert!(
                layout["layout"].to_string().contains(id.as_str()),
                "{id} is not placed"
            );
            for key in ["imageTopic", "topicPath"] {
                if let Some(t) = config[key].as_str() {
                    topics.push(t.to_string());
                }
            }
            if let Some(map) = config["topics"].as_object() {
                topics.extend(map.keys().cloned());
            }
            if let Some(mode) = config["imageMode"].as_object() {
                topics.extend(mode.get("imageTopic").and_then(|t| t.as_str()).map(String::from));
                topics.extend(
                    mode.get("annotations")
                        .and_then(|a| a.as_object())
                        .into_iter()
                        .flat_map(|a| a.keys().cloned()),
                );
            }
            for t in config["enabledMarkerTopics"].as_array().into_iter().flatten() {
                topics.push(t.as_str().expect("a topic").to_string());
            }
            for path in config["paths"].as_array().into_iter().flatten() {
                let value = path["value"].as_str().expect("a path");
                let (topic, field) = value.split_once('.').expect("topic.field");
                topics.push(topic.to_string());
                fields.push((topic.to_string(), field.to_string()));
            }
        }
        assert!(topics.len() >= 4, "{topics:?}");
        for t in &topics {
            assert!(
                messages.contains_key(t),
                "{t} not in the recording: {:?}",
                messages.keys()
            );
        }
        for (t, f) in &fields {
            assert!(
                messages[t].get(f).is_some_and(|v| v.is_number()),
                "{t}.{f}: {}",
                messages[t]
            );
        }
        std::fs::remove_dir_all(dir).ok();
    }

    #[test]
    fn a_mirrored_teammate_is_outvoted_takes_the_teams_model_and_nobody_is_flipped_wrongly() {
        let o = scenario::run(
            Scenario::MirroredTeammate,
            &short(4),
            &Venue::procedural(4),
            &TeamOptions::default(),
            0,
        )
        .expect("the team runs");
        assert!(o.rejected_contributions >= 1, "{o:?}");
        assert!(o.models_replaced >= 1, "{o:?}");
        assert_eq!(o.wrong_flips, 0, "{o:?}");
        assert!(o.time_s.is_some(), "it ended mirrored: {o:?}");
    }

    #[test]
    fn a_knocked_down_robot_finds_its_heading_and_a_substitute_without_a_model_is_fixed() {
        let venue = Venue::procedural(6);
        let fallen = scenario::run(Scenario::Fallen, &short(6), &venue, &TeamOptions::default(), 1)
            .expect("the team runs");
        assert!(fallen.time_s.is_some_and(|t| t <= 5.0), "{fallen:?}");
        let substitute = scenario::run(Scenario::ColdStart, &short(6), &venue, &TeamOptions::default(), 0)
            .expect("the team runs");
        assert!(substitute.time_s.is_some(), "{substitute:?}");
        assert_eq!(fallen.wrong_flips + substitute.wrong_flips, 0);
    }
}

/// A TCP proxy on loopback whose link can be cut: while cut, it closes every
/// connection it carries and every new one at once (the traffic is dropped).
struct Proxy {
    cut: std::sync::Arc<std::sync::atomic::AtomicBool>,
    links: std::sync::Arc<std::sync::Mutex<Vec<tokio::task::JoinHandle<()>>>>,
    task: tokio::task::JoinHandle<()>,
}

impl Proxy {
    async fn start(listen: u16, target: u16) -> Self {
        let listener = tokio::net::TcpListener::bind(("127.0.0.1", listen))
            .await
            .expect("proxy port");
        let cut = std::sync::Arc::new(std::sync::atomic::AtomicBool::new(false));
        let links = std::sync::Arc::new(std::sync::Mutex::new(Vec::new()));
        let (c, l) = (cut.clone(), links.clone());
        let task = tokio::spawn(async move {
            while let Ok((mut inbound, _)) = listener.accept().await {
                if c.load(std::sync::atomic::Ordering::SeqCst) {
                    continue; // dropped: closed at once
                }
                let link = tokio::spawn(async move {
                    if let Ok(mut outbound) = tokio::net::TcpStream::connect(("127.0.0.1", target)).await {
                        let _ = tokio::io::copy_bidirectional(&mut inbound, &mut outbound).await;
                    }
                });
                l.lock().expect("links").push(link);
            }
        });
        Self { cut, links, task }
    }

    fn set_cut(&self, cut: bool) {
        self.cut.store(cut, std::sync::atomic::Ordering::SeqCst);
        if cut {
            for link in self.links.lock().expect("links").drain(..) {
                link.abort();
            }
        }
    }
}

#[tokio::test(flavor = "multi_thread")]
async fn a_robot_whose_link_to_the_server_is_cut_for_ten_seconds_keeps_working_and_is_absent_and_back() {
    let (sim_port, server_port, proxy_port) = (
        free_loopback_port().expect("port"),
        free_loopback_port().expect("port"),
        free_loopback_port().expect("port"),
    );
    let sim_endpoint = format!("tcp/127.0.0.1:{sim_port}");
    let server = Server::start(&format!("tcp/127.0.0.1:{server_port}")).await;
    let proxy = Proxy::start(proxy_port, server_port).await;
    // The robot's own software (the simulator) talks to the agent directly; the
    // agent reaches the sideline server through the proxy (the Wi-Fi).
    let sim = open(
        NetworkArgs::loopback(Mode::Peer, Some(sim_endpoint.clone()), None),
        Mode::Peer,
    )
    .await;
    let outputs = timeout(
        T,
        sim.declare_subscriber(keys::all_robots(TEAM, RobotTopic::Output)),
    )
    .await
    .expect("in time")
    .expect("subscriber");
    let mut net = NetworkArgs::loopback(Mode::Peer, None, Some(sim_endpoint));
    net.connect.push(format!("tcp/127.0.0.1:{proxy_port}"));
    let agent_session = open(net, Mode::Peer).await;
    let (stop, task) = agent(agent_session.clone(), 1);
    tokio::time::sleep(Duration::from_millis(800)).await;

    let venue = Venue::procedural(3);
    let mut renderer = Renderer::new(Intrinsics::from_params(&CameraParams::default()).scaled_to(320, 240));
    let pose = RobotPose::new(-3.2, -3.5, 1.57);
    // Before, during and after the cut the agent answers every frame.
    let (mut tick, mut answered) = (0u64, 0u64);
    for (secs, cut) in [(3u64, false), (10, true), (4, false)] {
        proxy.set_cut(cut);
        let until = std::time::Instant::now() + Duration::from_secs(secs);
        while std::time::Instant::now() < until {
            let f = frame(&mut renderer, &venue, pose, tick as f64 * 0.1, tick);
            lock_step(&sim, &outputs, vec![(1, f)]).await;
            tick += 1;
            answered += 1;
            tokio::time::sleep(Duration::from_millis(20)).await;
        }
    }
    let _ = stop.send(());
    let c = timeout(T, task)
        .await
        .expect("in time")
        .expect("joins")
        .expect("runs");
    assert_eq!(c.frames, answered, "{c:?}");
    let counters = server.stop().await;
    assert!(
        counters.robots_absent >= 1,
        "the server never marked it absent: {counters:?}"
    );
    assert!(
        counters.robots_present >= 2,
        "the server never saw it back: {counters:?}"
    );
    assert!(counters.contributions_accepted >= 1, "{counters:?}");
    proxy.task.abort();
    let _ = timeout(T, agent_session.close()).await;
    let _ = timeout(T, sim.close()).await;
}

#[tokio::test(flavor = "multi_thread")]
async fn the_agent_follows_the_gamecontroller_no_learning_unless_playing_and_not_penalised_and_reports_back()
{
    use protocol::gamecontroller::{ControlData, GameState, PENALTY_SPL_PLAYER_PUSHING};
    let port = free_loopback_port().expect("a free port");
    let endpoint = format!("tcp/127.0.0.1:{port}");
    let sim = open(
        NetworkArgs::loopback(Mode::Peer, Some(endpoint.clone()), None),
        Mode::Peer,
    )
    .await;
    let outputs = timeout(
        T,
        sim.declare_subscriber(keys::all_robots(TEAM, RobotTopic::Output)),
    )
    .await
    .expect("in time")
    .expect("subscriber");
    let gc_addr = std::net::SocketAddr::from((
        [127, 0, 0, 1],
        protocol::net::free_loopback_udp_port().expect("a free UDP port"),
    ));
    let session = open(
        NetworkArgs::loopback(Mode::Peer, None, Some(endpoint)),
        Mode::Peer,
    )
    .await;
    let (stop, rx) = tokio::sync::oneshot::channel::<()>();
    let gc = std::net::UdpSocket::bind("127.0.0.1:0").expect("udp");
    let config = AgentConfig {
        gamecontroller: Some(gc_addr),
        gamecontroller_return_port: gc.local_addr().expect("addr").port(),
        status_interval: Duration::from_millis(100),
        ..AgentConfig::new(TEAM, 2, RoomAwarenessParams::default())
    };
    let task = tokio::spawn(run_agent(session.clone(), config, async {
        let _ = rx.await;
    }));
    tokio::time::sleep(Duration::from_millis(500)).await;
    let send = |state: GameState, penalty: u8| {
        let mut data = ControlData::playing([TEAM, TEAM + 1]);
        data.state = state;
        data.teams[0].players[1].penalty = penalty;
        gc.send_to(&data.to_bytes(), gc_addr).expect("sent");
    };
    let venue = Venue::procedural(4);
    let mut renderer = Renderer::new(Intrinsics::from_params(&CameraParams::default()).scaled_to(320, 240));
    let pose = RobotPose::new(-3.2, -3.5, 1.57);
    let mut tick = 0u64;
    // Frames until the agent has seen the packet; how many it learned.
    let mut learned_in = |n: usize, renderer: &mut Renderer| {
        let mut frames = Vec::new();
        for _ in 0..n {
            frames.push(frame(renderer, &venue, pose, tick as f64 * 0.1, tick));
            tick += 1;
        }
        frames
    };
    let mut count_trained = Vec::new();
    // The last phase has no packet: after the GameController's timeout (4 s of
    // frame time) the agent goes by the robot software's state (not penalised).
    for (packet, frames) in [
        (Some((GameState::Ready, 0u8)), 10),
        (Some((GameState::Playing, 0)), 10),
        (Some((GameState::Playing, PENALTY_SPL_PLAYER_PUSHING)), 10),
        (None, 60),
    ] {
        if let Some((state, penalty)) = packet {
            send(state, penalty);
            tokio::time::sleep(Duration::from_millis(200)).await;
        }
        let mut trained = 0;
        for f in learned_in(frames, &mut renderer) {
            let t = f.tick;
            let bytes = frame_bytes(2, t * 100, f);
            let put = sim
                .put(keys::robot(TEAM, 2, RobotTopic::Input), bytes)
                .congestion_control(zenoh::qos::CongestionControl::Block);
            timeout(T, put).await.expect("in time").expect("put");
            loop {
                let sample = timeout(T, outputs.recv_async())
                    .await
                    .expect("answer")
                    .expect("sample");
                if let Ok(Envelope {
                    body: Body::FrameResult(r),
                    ..
                }) = decode(&sample.payload().to_bytes(), TEAM)
                {
                    if r.tick == t {
                        trained += usize::from(r.trained);
                        break;
                    }
                }
            }
        }
        count_trained.push(trained);
    }
    // A packet of another version is ignored and counted.
    let mut old = [0u8; 118];
    old[..4].copy_from_slice(b"RGme");
    old[4] = 17;
    gc.send_to(&old, gc_addr).expect("sent");
    tokio::time::sleep(Duration::from_millis(200)).await;
    let _ = stop.send(());
    let c = timeout(T, task)
        .await
        .expect("in time")
        .expect("joins")
        .expect("runs");
    assert_eq!(
        count_trained[0], 0,
        "learned while not playing: {count_trained:?}"
    );
    assert!(
        count_trained[1] > 0,
        "never learned while playing: {count_trained:?}"
    );
    assert_eq!(count_trained[2], 0, "learned while penalised: {count_trained:?}");
    assert!(
        count_trained[3] > 0,
        "the silent GameController's last penalty held for good: {count_trained:?}"
    );
    assert_eq!(c.gamecontroller_timeouts, 1, "{c:?}");
    assert_eq!(c.gamecontroller_packets, 3, "{c:?}");
    assert_eq!(c.gamecontroller_ignored, 1, "{c:?}");
    // It told the GameController where it is, once a second of frame time (9 s
    // of frames from the first packet), not with every status (every 0.1 s).
    assert!(
        (8..=10).contains(&c.gamecontroller_returns),
        "{} status packets: {c:?}",
        c.gamecontroller_returns
    );
    gc.set_read_timeout(Some(Duration::from_secs(2)))
        .expect("timeout");
    let mut buf = [0u8; 64];
    let (n, _) = gc.recv_from(&mut buf).expect("a status packet");
    let ret = protocol::gamecontroller::ReturnData::parse(&buf[..n]).expect("valid for the GameController");
    assert_eq!((ret.player, ret.team, ret.fallen), (2, TEAM, false));
    assert!(
        (ret.pose[0] + 3200.0).abs() < 1.0 && (ret.pose[1] + 3500.0).abs() < 1.0,
        "{ret:?}"
    );
    let _ = timeout(T, session.close()).await;
    let _ = timeout(T, sim.close()).await;
}

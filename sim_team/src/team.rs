//! The simulated robots' team over real Zenoh: each robot's room awareness runs
//! in a [`robot_agent`] node, the team service in a [`team_server`] node, and the
//! world publishes every robot's frame as the robot's own software would.
//!
//! The world advances in lock-step: [`TeamLink::step`] publishes one tick's frames
//! (on `robot/{player}/input`) and waits for every agent's result (on
//! `robot/{player}/output`) before the world goes on, so team runs are faster than
//! real time and every agent sees every frame. The agents and the server run on
//! the frames' clock for what they publish; what the server publishes goes out on
//! its own timer, so a team run is repeatable in its figures but not bit for bit.
//!
//! Embedded, the world also acts as the GameController on loopback
//! ([`crate::gamecontroller`]): each agent gets the control data on its own
//! port and sends its status packets back.
//!
//! Two set-ups:
//! * [`Network::Embedded`]: one process: a Zenoh router on a free loopback port,
//!   a team server per team and an agent per robot, each agent with its own
//!   session (the demo, the experiments, the tests). Secure unless
//!   [`TeamOptions::insecure`]: the run issues throwaway credentials for each
//!   team with `team_server init-team`'s code, the router admits only their
//!   users with the per-robot access rules, the server and every agent sign and
//!   check every message, and the world signs each robot's frames with that
//!   robot's key as the robot's own software would;
//! * [`Network::External`]: the world only; the router, servers and agents are
//!   other processes (`team_server`, `robot_agent run`) reached with the given
//!   network options.

use std::collections::BTreeMap;
use std::time::{Duration, Instant};

use anyhow::{anyhow, bail, Context};
use protocol::auth::{wall_ms, Credentials, Opener, Sealer, DEFAULT_MAX_SKEW_MS};
use protocol::keys::{self, RobotTopic};
use protocol::net::{free_loopback_port, Login, Mode, NetworkArgs, RouterAccess};
use protocol::{BallObservation, Body, Envelope, FrameInputMsg, Pose, Rect};
use robot_agent::node::{run as run_agent, AgentConfig, AgentCounters};
use robot_agent::RoomAwarenessParams;
use team_server::node::{run as run_server, Counters, ServerConfig};
use tokio::sync::oneshot;
use tokio::task::JoinHandle;
use tokio::time::timeout;
use tracing::{debug, info};
use zenoh::pubsub::Subscriber;

use crate::bus::InMemoryTeam;
use crate::gamecontroller::{GameControllerReport, SimGameController};
use crate::world::{RemoteAnswer, SensorFrame, World};
use protocol::gamecontroller::GameState;

/// How the world reaches the team.
#[derive(Clone, Debug)]
pub enum Network {
    /// Servers and agents in this process on an in-memory bus, on the
    /// simulated clock ([`crate::bus`]): the same code as on robots without
    /// its Zenoh nodes; runs repeat bit for bit.
    InMemory,
    /// Router, servers and agents in this process over Zenoh on loopback (the
    /// nodes as on robots: sessions, signatures, the GameController over UDP).
    Embedded,
    /// Router, servers and agents elsewhere; the world's session uses these
    /// options (client mode unless they say otherwise).
    External(NetworkArgs),
}

/// Settings of a team link.
#[derive(Clone, Debug)]
pub struct TeamOptions {
    pub network: Network,
    /// SPL team number of the world's team 0 and team 1.
    pub team_numbers: [u8; 2],
    /// Room-awareness parameters of the embedded agents.
    pub params: RoomAwarenessParams,
    /// Embedded: a team server for each team (`false`: every agent alone, as
    /// a robot without a sideline computer).
    pub servers: bool,
    /// Frame time between an agent's status messages, and between model deltas.
    pub status_interval: Duration,
    pub model_interval: Duration,
    /// Wall time between the embedded servers' publications.
    pub publish_interval: Duration,
    /// Longest wait for anything: a session, an agent's answer, an agent to appear.
    pub patience: Duration,
    /// Embedded: the world acts as the GameController on loopback (control data
    /// to every agent, their status packets back).
    pub gamecontroller: bool,
    /// The game's length the GameController counts down from, seconds.
    pub game_length_s: f64,
    /// External: the world acts as the GameController for the external agents
    /// too: control data to `127.0.0.1:(base + player)` of each robot of the
    /// simulated team, status packets taken on `127.0.0.1:base` (start each
    /// agent with `--gamecontroller 127.0.0.1:<base + player>
    /// --gamecontroller-return-port <base>`).
    pub external_gamecontroller_base_port: Option<u16>,
    /// Embedded: every agent records its run to an MCAP file in this folder
    /// (`team{t}_player{p}.mcap`; `_2`, `_3`, ... for a restarted agent).
    pub record: Option<std::path::PathBuf>,
    /// What those recordings keep of the camera, how they are compressed.
    pub record_options: robot_agent::record::RecordOptions,
    /// Match mode from this simulated time on (kick-off): until then the team
    /// learns the venue with its server (set-up); from then the server is gone
    /// and the agents talk in team-message parts over UDP on loopback, the
    /// simulated GameController announcing the budget and counting the
    /// messages. In memory only.
    pub match_from_s: Option<f64>,
    /// Embedded: no credentials; nothing signed or checked, every Zenoh user
    /// admitted (the set-up of a lab on loopback, to compare with).
    pub insecure: bool,
    /// External: the team's credentials folder (`team_server init-team`
    /// output). The world, every robot's own software, logs in as each robot
    /// (`robot<P>/`) on a session of its own and seals that robot's frames with
    /// its key, as on the robots; without it the world talks unauthenticated.
    pub credentials: Option<std::path::PathBuf>,
}

impl Default for TeamOptions {
    fn default() -> Self {
        Self {
            network: Network::InMemory,
            team_numbers: [1, 2],
            params: RoomAwarenessParams::default(),
            servers: true,
            status_interval: Duration::from_millis(200),
            model_interval: Duration::from_millis(500),
            publish_interval: Duration::from_millis(100),
            patience: Duration::from_secs(30),
            gamecontroller: true,
            game_length_s: 600.0,
            external_gamecontroller_base_port: None,
            record: None,
            record_options: robot_agent::record::RecordOptions::default(),
            match_from_s: None,
            insecure: false,
            credentials: None,
        }
    }
}

/// The throwaway credentials of an embedded run, in a folder removed at the end.
struct RunKeys {
    dir: std::path::PathBuf,
    world: Login,
    /// Per team number: the server's credentials (the roster, every robot's MAC key).
    servers: BTreeMap<u8, Credentials>,
}

impl Drop for RunKeys {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.dir);
    }
}

/// The Zenoh user of the simulated world (every robot's own software).
const WORLD_USER: &str = "sim-world";

impl RunKeys {
    /// Credentials for players 1 to 20 of each team, and the world's login.
    fn issue(teams: &[u8]) -> anyhow::Result<Self> {
        static RUNS: std::sync::atomic::AtomicU64 = std::sync::atomic::AtomicU64::new(0);
        let run = RUNS.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
        let dir = std::env::temp_dir().join(format!("sim_team_keys_{}_{run}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        let world = Login {
            user: WORLD_USER.to_string(),
            password: hex_password()?,
            tls_dir: None,
        };
        let mut keys = Self {
            dir,
            world,
            servers: BTreeMap::new(),
        };
        let mut users = format!("{}:{}\n", keys.world.user, keys.world.password);
        for &team in teams {
            let options = team_server::init::InitTeam {
                team,
                players: (1..=protocol::MAX_PLAYER).collect(),
                server_names: vec!["localhost".into(), "127.0.0.1".into()],
            };
            team_server::init::init_team(&options, &keys.team_dir(team))?;
            users += &std::fs::read_to_string(keys.server_dir(team).join(protocol::net::USERS_FILE))?;
            let server = Credentials::load(&keys.server_dir(team))?;
            keys.servers.insert(team, server);
        }
        let users_file = keys.dir.join("router_users.txt");
        std::fs::write(&users_file, users).context("writing the router's users")?;
        Ok(keys)
    }

    fn team_dir(&self, team: u8) -> std::path::PathBuf {
        self.dir.join(format!("team{team}"))
    }

    fn server_dir(&self, team: u8) -> std::path::PathBuf {
        self.team_dir(team).join("server")
    }

    fn robot_dir(&self, team: u8, player: u8) -> std::path::PathBuf {
        self.team_dir(team).join(format!("robot{player}"))
    }

    fn access(&self) -> RouterAccess {
        RouterAccess {
            users_file: self.dir.join("router_users.txt"),
            rosters: self.servers.values().map(|c| c.roster.clone()).collect(),
            world_user: Some(self.world.user.clone()),
        }
    }
}

fn hex_password() -> anyhow::Result<String> {
    let bytes = protocol::auth::random_bytes()?;
    Ok(bytes.iter().map(|b| format!("{b:02x}")).collect())
}

type Stop = oneshot::Sender<()>;

struct AgentTask {
    stop: Stop,
    task: JoinHandle<anyhow::Result<AgentCounters>>,
    session: zenoh::Session,
}

struct ServerTask {
    team: u8,
    stop: Stop,
    task: JoinHandle<anyhow::Result<Counters>>,
}

/// What the team counted in a run.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct TeamReport {
    /// Per SPL team number: the embedded server's counters.
    pub servers: BTreeMap<u8, Counters>,
    /// Per (team number, player): the embedded agent's counters.
    pub agents: BTreeMap<(u8, u8), AgentCounters>,
    /// What the simulated GameController counted, if it ran.
    pub gamecontroller: Option<GameControllerReport>,
}

/// The world's link to the team: in memory, or over Zenoh.
#[allow(clippy::large_enum_variant)]
pub enum TeamLink {
    InMemory(InMemoryTeam),
    Zenoh(ZenohTeam),
}

impl TeamLink {
    /// Starts the team the options' [`Network`] says: a service for each world
    /// team in `teams` and an agent for each robot in `robots` (world team 0 or
    /// 1, player), or with [`Network::External`] waits until the agents of
    /// `robots` are alive.
    pub fn start(options: TeamOptions, teams: &[u8], robots: &[(u8, u8)]) -> anyhow::Result<Self> {
        let teams = if options.servers { teams } else { &[] };
        Ok(match options.network {
            Network::InMemory => Self::InMemory(InMemoryTeam::start(options, teams, robots)?),
            _ => Self::Zenoh(ZenohTeam::start(options, teams, robots)?),
        })
    }

    /// Starts the agent of one robot; until then the robot's frames are not sent.
    pub fn start_agent(&mut self, world_team: u8, player: u8) -> anyhow::Result<()> {
        match self {
            Self::InMemory(t) => t.start_agent(world_team, player),
            Self::Zenoh(t) => t.start_agent(world_team, player),
        }
    }

    /// Stops the agent of one robot; what it counted.
    pub fn stop_agent(&mut self, world_team: u8, player: u8) -> anyhow::Result<Option<AgentCounters>> {
        match self {
            Self::InMemory(t) => t.stop_agent(world_team, player),
            Self::Zenoh(t) => t.stop_agent(world_team, player),
        }
    }

    /// One tick in lock-step.
    pub fn step(&mut self, world: &mut World) -> anyhow::Result<()> {
        match self {
            Self::InMemory(t) => t.step(world),
            Self::Zenoh(t) => t.step(world),
        }
    }

    /// Stops everything; what the servers and agents counted.
    pub fn stop(self) -> anyhow::Result<TeamReport> {
        match self {
            Self::InMemory(t) => t.stop(),
            Self::Zenoh(t) => t.stop(),
        }
    }
}

/// The world's link to the team over Zenoh: sessions, tasks and the runtime
/// they run on.
pub struct ZenohTeam {
    runtime: tokio::runtime::Runtime,
    options: TeamOptions,
    /// Where embedded agents connect.
    endpoint: Option<String>,
    router: Option<zenoh::Session>,
    /// The world's own session (none when it logs in as each robot).
    sim: Option<zenoh::Session>,
    /// External with credentials: each robot's own session.
    robot_sessions: BTreeMap<(u8, u8), zenoh::Session>,
    /// Every agent's results, from whichever session heard them.
    outputs: tokio::sync::mpsc::UnboundedReceiver<(String, Vec<u8>)>,
    output_tx: tokio::sync::mpsc::UnboundedSender<(String, Vec<u8>)>,
    output_subscribers: Vec<Subscriber<()>>,
    servers: Vec<ServerTask>,
    agents: BTreeMap<(u8, u8), AgentTask>,
    /// Robots whose agent is known to run (external: seen alive).
    running: std::collections::BTreeSet<(u8, u8)>,
    gamecontroller: Option<SimGameController>,
    /// Agents started so far, per robot (names the recordings).
    starts: BTreeMap<(u8, u8), u32>,
    /// Embedded and secure: the run's credentials.
    keys: Option<RunKeys>,
    /// Per robot: the seal of its own software (its frames).
    sealers: BTreeMap<(u8, u8), Sealer>,
    /// Per team number: the check of its agents' results.
    openers: BTreeMap<u8, Opener>,
}

/// Holds a lock-step team run to at most `pace` simulated seconds per wall
/// second (1: the wall clock, as on robots). Without a pace, or with one that is
/// not a positive finite factor, it never waits and the run goes as fast as the
/// agents answer.
#[derive(Debug, Clone, Copy)]
pub struct Pacer {
    pace: Option<f64>,
    /// The wall clock at simulated time 0.
    started: Instant,
}

impl Pacer {
    /// Simulated time 0 is now.
    pub fn start(pace: Option<f64>) -> Self {
        Self::started_at(pace, Instant::now())
    }

    fn started_at(pace: Option<f64>, started: Instant) -> Self {
        let pace = pace.filter(|p| p.is_finite() && *p > 0.0);
        Self { pace, started }
    }

    /// When the wall clock reaches simulated time `time_s` (s; before 0 counts
    /// as 0); `None` without a pace.
    pub fn due(&self, time_s: f64) -> Option<Instant> {
        let wall = Duration::try_from_secs_f64(time_s.max(0.0) / self.pace?).ok()?;
        self.started.checked_add(wall)
    }

    /// Sleeps until the wall clock has reached simulated time `time_s`.
    pub fn wait_for(&self, time_s: f64) {
        if let Some(due) = self.due(time_s) {
            std::thread::sleep(due.saturating_duration_since(Instant::now()));
        }
    }
}

/// How long the world waits for an answer before it sends the frame again.
const RESEND_AFTER: Duration = Duration::from_secs(1);

fn z(e: zenoh::Error) -> anyhow::Error {
    anyhow!("zenoh: {e}")
}

/// The message the robot's own software sends for a frame.
pub fn frame_message(f: &SensorFrame) -> FrameInputMsg {
    FrameInputMsg {
        tick: f.tick,
        width: f.image.width,
        height: f.image.height,
        yuyv: f.image.data.clone(),
        pose: Pose {
            x: f.estimate.x() as f32,
            y: f.estimate.y() as f32,
            theta: f.estimate.theta() as f32,
        },
        spread: f.spread.clamp(0.0, 100.0) as f32,
        reflection_share: f.reflection_share.clamp(0.0, 1.0) as f32,
        heading_spread: f.heading_spread.clamp(0.0, 100.0) as f32,
        head_yaw: f.head.yaw as f32,
        head_pitch: f.head.pitch as f32,
        odometry_rotation: f.odometry_rotation as f32,
        torso_roll: f.torso.roll as f32,
        torso_pitch: f.torso.pitch as f32,
        localization_reset: f.localization_reset,
        fallen: f.fallen,
        penalised: f.penalised,
        occluders: f.occluders.iter().take(64).map(|&r| Rect::from(r)).collect(),
        ball: f.ball.map(|b| BallObservation {
            relative: [b.relative[0] as f32, b.relative[1] as f32],
            field: [b.field[0] as f32, b.field[1] as f32],
            age_ms: 0,
            confidence: 0.9,
        }),
    }
}

impl ZenohTeam {
    /// Starts the team: with [`Network::Embedded`] a router, a server for each
    /// team number in `teams` and an agent for each robot in `robots` (world team
    /// 0 or 1, player); with [`Network::External`] waits until the agents of
    /// `robots` are alive.
    pub fn start(options: TeamOptions, teams: &[u8], robots: &[(u8, u8)]) -> anyhow::Result<Self> {
        let runtime = tokio::runtime::Builder::new_multi_thread()
            .enable_all()
            .build()
            .context("cannot start the runtime")?;
        let patience = options.patience;
        let embedded = matches!(options.network, Network::Embedded);
        let keys = if embedded && !options.insecure {
            let mut numbers = options.team_numbers.to_vec();
            numbers.dedup();
            Some(RunKeys::issue(&numbers).context("issuing the run's credentials")?)
        } else {
            None
        };
        let (router, endpoint, sim, outputs) = runtime.block_on(async {
            let (router, endpoint, sim_config) =
                match &options.network {
                    Network::Embedded | Network::InMemory => {
                        let port = free_loopback_port().context("no free loopback port")?;
                        let endpoint = format!("tcp/127.0.0.1:{port}");
                        let access = keys.as_ref().map(RunKeys::access);
                        let router_config = NetworkArgs::loopback(Mode::Router, Some(endpoint.clone()), None)
                            .config_with(Mode::Router, None, access.as_ref())?;
                        let router = open_config(router_config, patience).await?;
                        let sim = NetworkArgs::loopback(Mode::Client, None, Some(endpoint.clone()))
                            .config_with(Mode::Client, keys.as_ref().map(|k| &k.world), None)?;
                        (Some(router), Some(endpoint), sim)
                    }
                    Network::External(args) => (None, None, args.config(Mode::Client)?),
                };
            let (tx, outputs) = tokio::sync::mpsc::unbounded_channel();
            let (sim, subscriber) = if options.credentials.is_some() && !embedded {
                (None, None)
            } else {
                let sim = open_config(sim_config, patience).await?;
                let subscriber =
                    output_subscriber(&sim, keys::every_team(RobotTopic::Output), tx.clone(), patience)
                        .await?;
                (Some(sim), Some(subscriber))
            };
            anyhow::Ok((router, endpoint, sim, (tx, outputs, subscriber)))
        })?;
        let (output_tx, outputs, subscriber) = outputs;
        let mut link = ZenohTeam {
            runtime,
            options: options.clone(),
            endpoint,
            router,
            sim,
            robot_sessions: BTreeMap::new(),
            outputs,
            output_tx,
            output_subscribers: subscriber.into_iter().collect(),
            servers: Vec::new(),
            agents: BTreeMap::new(),
            running: Default::default(),
            gamecontroller: None,
            starts: BTreeMap::new(),
            keys,
            sealers: BTreeMap::new(),
            openers: BTreeMap::new(),
        };
        if link.router.is_some() && options.gamecontroller {
            link.gamecontroller = Some(SimGameController::new(
                options.team_numbers,
                options.game_length_s,
            )?);
        } else if let Some(base) = options.external_gamecontroller_base_port {
            link.gamecontroller = Some(SimGameController::on_port(
                options.team_numbers,
                options.game_length_s,
                base,
            )?);
        }
        if let Some(router) = link.router.clone() {
            for &t in teams {
                let team = link.number(t);
                let (stop, rx) = oneshot::channel::<()>();
                let credentials = match &link.keys {
                    Some(k) => Some(Credentials::load(&k.server_dir(team))?),
                    None => None,
                };
                let config = ServerConfig {
                    team,
                    publish_interval: options.publish_interval,
                    credentials,
                    // The robots' tiles: a server on others refuses their models.
                    tiles: options.params.tiles.clone(),
                    ..ServerConfig::default()
                };
                let task = link.runtime.spawn(run_server(router.clone(), config, async {
                    let _ = rx.await;
                }));
                link.servers.push(ServerTask { team, stop, task });
            }
        }
        for &(t, player) in robots {
            link.start_agent(t, player)?;
        }
        Ok(link)
    }

    fn number(&self, world_team: u8) -> u8 {
        self.options.team_numbers[usize::from(world_team.min(1))]
    }

    /// Starts (embedded) or waits for (external) the agent of one robot; until
    /// then the robot's frames are not sent.
    pub fn start_agent(&mut self, world_team: u8, player: u8) -> anyhow::Result<()> {
        let team = self.number(world_team);
        let patience = self.options.patience;
        if let Some(endpoint) = &self.endpoint {
            let endpoint = endpoint.clone();
            let mut config = AgentConfig {
                status_interval: self.options.status_interval,
                model_interval: self.options.model_interval,
                record_options: self.options.record_options,
                ..AgentConfig::new(team, player, self.options.params.clone())
            };
            let starts = self.starts.entry((team, player)).or_default();
            *starts += 1;
            if let Some(dir) = &self.options.record {
                let suffix = if *starts > 1 {
                    format!("_{starts}")
                } else {
                    String::new()
                };
                config.record = Some(dir.join(format!("team{team}_player{player}{suffix}.mcap")));
            }
            if let Some(gc) = &mut self.gamecontroller {
                config.gamecontroller = Some(gc.add_robot(team, player)?);
                config.gamecontroller_return_port = gc.return_port()?;
            }
            let mut args = NetworkArgs::loopback(Mode::Client, None, Some(endpoint));
            if let Some(k) = &self.keys {
                let dir = k.robot_dir(team, player);
                let credentials = Credentials::load(&dir)?;
                // The robot's own software signs its frames (one seal per
                // robot for the whole run, so a restarted agent sees new
                // sequence numbers).
                self.sealers
                    .entry((team, player))
                    .or_insert_with(|| Sealer::signed(credentials.identity.clone()));
                config.credentials = Some(credentials);
                args = args.with_identity(&dir);
            }
            let agent = self.runtime.block_on(async {
                let session = open(args, Mode::Client, patience).await?;
                let (stop, rx) = oneshot::channel::<()>();
                let task = tokio::spawn(run_agent(session.clone(), config, async {
                    let _ = rx.await;
                }));
                anyhow::Ok(AgentTask { stop, task, session })
            })?;
            self.agents.insert((team, player), agent);
        }
        if let (None, Some(root), Network::External(args)) =
            (&self.endpoint, &self.options.credentials, &self.options.network)
        {
            if !self.robot_sessions.contains_key(&(team, player)) {
                let dir = root.join(format!("robot{player}"));
                let credentials = Credentials::load(&dir)?;
                credentials
                    .check_speaker(team, player)
                    .map_err(anyhow::Error::msg)?;
                let args = args.clone().with_identity(&dir);
                let tx = self.output_tx.clone();
                let (session, subscriber) = self.runtime.block_on(async {
                    let session = open(args, Mode::Client, patience).await?;
                    let subscriber = output_subscriber(
                        &session,
                        keys::robot(team, player, RobotTopic::Output),
                        tx,
                        patience,
                    )
                    .await?;
                    anyhow::Ok((session, subscriber))
                })?;
                self.output_subscribers.push(subscriber);
                self.robot_sessions.insert((team, player), session);
                self.sealers
                    .insert((team, player), Sealer::signed(credentials.identity.clone()));
                // The world checks each robot's results with that robot's key.
                let opener = self.openers.entry(team).or_insert_with(|| {
                    Opener::signed(
                        credentials.roster.clone(),
                        Default::default(),
                        DEFAULT_MAX_SKEW_MS,
                    )
                });
                opener.add_mac_keys(&credentials.mac_keys);
            }
        }
        // Its input subscriber is declared before its token.
        let session = self
            .robot_sessions
            .get(&(team, player))
            .or(self.sim.as_ref())
            .ok_or_else(|| anyhow!("no session for team {team} player {player}"))?;
        self.runtime
            .block_on(wait_alive(session, team, player, patience))?;
        self.running.insert((team, player));
        if let (Some(gc), Some(base)) = (
            &mut self.gamecontroller,
            self.options.external_gamecontroller_base_port,
        ) {
            let port = base.checked_add(u16::from(player)).ok_or_else(|| {
                anyhow!("--gamecontroller-base-port {base} + player {player} is beyond 65535")
            })?;
            gc.add_robot_at(team, player, std::net::SocketAddr::from(([127, 0, 0, 1], port)));
        }
        Ok(())
    }

    /// Stops the embedded agent of one robot (a robot switched off); its frames
    /// are no longer sent.
    pub fn stop_agent(&mut self, world_team: u8, player: u8) -> anyhow::Result<Option<AgentCounters>> {
        let team = self.number(world_team);
        self.running.remove(&(team, player));
        if let Some(gc) = &mut self.gamecontroller {
            gc.remove_robot(team, player);
        }
        let Some(agent) = self.agents.remove(&(team, player)) else {
            return Ok(None);
        };
        let patience = self.options.patience;
        self.runtime.block_on(stop_agent(agent, patience)).map(Some)
    }

    /// One tick in lock-step: the GameController sends what is due, the world
    /// senses, every running agent answers its robot's frame, the world acts.
    pub fn step(&mut self, world: &mut World) -> anyhow::Result<()> {
        if let Some(gc) = &mut self.gamecontroller {
            gc.tick(world, GameState::Playing)?;
        }
        let frames = world.sense();
        let answers = self.exchange(&frames)?;
        world.act(&answers);
        Ok(())
    }

    /// Sends the frames of robots with a running agent and waits for every answer.
    pub fn exchange(&mut self, frames: &[SensorFrame]) -> anyhow::Result<Vec<RemoteAnswer>> {
        let mut waiting: BTreeMap<(u8, u8), (usize, u64)> = BTreeMap::new();
        let patience = self.options.patience;
        // Each frame to send: key, sender, capture time (ms) and message.
        let mut sent: Vec<(String, (u8, u8), u64, FrameInputMsg)> = Vec::with_capacity(frames.len());
        for f in frames {
            let team = self.number(f.team);
            if !self.running.contains(&(team, f.player)) {
                continue;
            }
            waiting.insert((team, f.player), (f.robot, f.tick));
            let key = keys::robot(team, f.player, RobotTopic::Input);
            self.sealers
                .entry((team, f.player))
                .or_insert_with(|| Sealer::insecure(team, f.player));
            sent.push((
                key,
                (team, f.player),
                (f.time * 1000.0).round() as u64,
                frame_message(f),
            ));
        }
        // Sealed anew every time it goes out: a receiver refuses the same sealed
        // bytes twice (a replay), so a frame sent again needs a new sequence.
        let sealers = &mut self.sealers;
        let mut seal = |key: &str, sender: (u8, u8), time_ms: u64, msg: &FrameInputMsg| {
            sealers
                .get_mut(&sender)
                .ok_or_else(|| anyhow!("no sealer for {key}"))?
                .seal(key, time_ms, wall_ms(), Body::FrameInput(msg.clone()))
                .context("encoding a frame")
        };
        for &t in &self.options.team_numbers {
            let server = self.keys.as_ref().and_then(|k| k.servers.get(&t));
            self.openers
                .entry(t)
                .or_insert_with(|| Opener::new(t, server, DEFAULT_MAX_SKEW_MS));
        }
        let sim = self.sim.as_ref();
        let robot_sessions = &self.robot_sessions;
        let outputs = &mut self.outputs;
        let openers = &mut self.openers;
        self.runtime.block_on(async {
            let publish = |key: String, bytes: Vec<u8>| async move {
                let session = keys::parse_robot(&key)
                    .and_then(|(t, p, _)| robot_sessions.get(&(t, p)))
                    .or(sim)
                    .ok_or_else(|| anyhow!("no session to publish {key}"))?;
                let put = session
                    .put(&key, bytes)
                    .congestion_control(zenoh::qos::CongestionControl::Block);
                timeout(patience, put)
                    .await
                    .with_context(|| format!("publishing on {key} timed out"))?
                    .map_err(z)
            };
            for (key, sender, time_ms, msg) in &sent {
                publish(key.clone(), seal(key, *sender, *time_ms, msg)?).await?;
            }
            let mut answers = Vec::with_capacity(waiting.len());
            let deadline = tokio::time::Instant::now() + patience;
            while !waiting.is_empty() {
                let Ok(sample) = timeout(RESEND_AFTER, outputs.recv()).await else {
                    if tokio::time::Instant::now() >= deadline {
                        let missing: Vec<String> = waiting
                            .keys()
                            .map(|(t, p)| format!("team {t} player {p}"))
                            .collect();
                        bail!(
                            "no answer within {patience:?} from the agents of {}",
                            missing.join(", ")
                        );
                    }
                    // An agent restarted or a link dropped the frame or its answer:
                    // the frame again (an agent answers a repeated tick without
                    // processing it twice).
                    for (key, sender, time_ms, msg) in &sent {
                        if waiting.contains_key(sender) {
                            publish(key.clone(), seal(key, *sender, *time_ms, msg)?).await?;
                        }
                    }
                    continue;
                };
                let (key, payload) = sample.ok_or_else(|| anyhow!("output subscribers closed"))?;
                let Some((team, player, _)) = keys::parse_robot(&key) else {
                    continue;
                };
                let Some(&(robot, tick)) = waiting.get(&(team, player)) else {
                    continue;
                };
                let Some(opener) = openers.get_mut(&team) else {
                    continue;
                };
                match opener.open(&key, player, &payload, wall_ms()).map(|o| o.envelope) {
                    Ok(Envelope {
                        body: Body::FrameResult(r),
                        ..
                    }) if r.tick == tick => {
                        waiting.remove(&(team, player));
                        answers.push(RemoteAnswer::from_result(robot, &r));
                    }
                    Ok(_) => {}
                    Err(e) => debug!(error = %e, "invalid output"),
                }
            }
            anyhow::Ok(answers)
        })
    }

    /// Stops everything embedded; what the servers and agents counted.
    pub fn stop(mut self) -> anyhow::Result<TeamReport> {
        let patience = self.options.patience;
        let agents = std::mem::take(&mut self.agents);
        let servers = std::mem::take(&mut self.servers);
        let (sim, router) = (self.sim.clone(), self.router.clone());
        let robot_sessions = std::mem::take(&mut self.robot_sessions);
        let subscribers = std::mem::take(&mut self.output_subscribers);
        let gamecontroller = self.gamecontroller.take().map(|mut gc| {
            gc.receive();
            gc.report().clone()
        });
        self.runtime.block_on(async move {
            let mut report = TeamReport {
                gamecontroller,
                ..TeamReport::default()
            };
            for (key, agent) in agents {
                report.agents.insert(key, stop_agent(agent, patience).await?);
            }
            for s in servers {
                let _ = s.stop.send(());
                let counters = timeout(patience, s.task)
                    .await
                    .context("the team server did not stop in time")?
                    .context("the team server task failed")??;
                info!(team = s.team, ?counters, "team server stopped");
                report.servers.insert(s.team, counters);
            }
            drop(subscribers);
            for session in robot_sessions.into_values().chain(sim) {
                let _ = timeout(patience, session.close()).await;
            }
            if let Some(router) = router {
                let _ = timeout(patience, router.close()).await;
            }
            anyhow::Ok(report)
        })
    }
}

async fn open(args: NetworkArgs, mode: Mode, patience: Duration) -> anyhow::Result<zenoh::Session> {
    open_config(args.config(mode)?, patience).await
}

async fn open_config(config: zenoh::Config, patience: Duration) -> anyhow::Result<zenoh::Session> {
    timeout(patience, protocol::net::open(config))
        .await
        .context("opening a Zenoh session timed out")?
}

async fn stop_agent(agent: AgentTask, patience: Duration) -> anyhow::Result<AgentCounters> {
    let _ = agent.stop.send(());
    let counters = timeout(patience, agent.task)
        .await
        .context("a robot agent did not stop in time")?
        .context("a robot agent task failed")??;
    let _ = timeout(patience, agent.session.close()).await;
    Ok(counters)
}

/// A subscriber on `key` that hands every sample to `tx`.
async fn output_subscriber(
    session: &zenoh::Session,
    key: String,
    tx: tokio::sync::mpsc::UnboundedSender<(String, Vec<u8>)>,
    patience: Duration,
) -> anyhow::Result<Subscriber<()>> {
    let declared = session.declare_subscriber(key).callback(move |sample| {
        let _ = tx.send((
            sample.key_expr().as_str().to_string(),
            sample.payload().to_bytes().into_owned(),
        ));
    });
    timeout(patience, declared)
        .await
        .context("declaring the output subscriber timed out")?
        .map_err(z)
}

/// Waits until the liveliness token of (team, player) is seen.
async fn wait_alive(sim: &zenoh::Session, team: u8, player: u8, patience: Duration) -> anyhow::Result<()> {
    let key = keys::alive(team, player);
    let deadline = tokio::time::Instant::now() + patience;
    loop {
        let replies = sim.liveliness().get(&key).await.map_err(z)?;
        while let Ok(Ok(reply)) = timeout(Duration::from_secs(2), replies.recv_async()).await {
            if reply.result().is_ok() {
                return Ok(());
            }
        }
        if tokio::time::Instant::now() >= deadline {
            bail!("the robot agent of team {team} player {player} did not appear within {patience:?} (is `robot_agent run --team {team} --player {player}` running and connected?)");
        }
        tokio::time::sleep(Duration::from_millis(100)).await;
    }
}

#[cfg(test)]
mod pacer_tests {
    use super::*;

    #[test]
    fn a_pacer_at_twice_real_time_lets_three_simulated_seconds_pass_in_one_and_a_half_wall_seconds() {
        let t0 = Instant::now();
        let pacer = Pacer::started_at(Some(2.0), t0);
        assert_eq!(pacer.due(3.0), Some(t0 + Duration::from_millis(1500)));
        assert_eq!(pacer.due(0.0), Some(t0));
        assert_eq!(pacer.due(-1.0), Some(t0), "a time before 0 is due at once");
    }

    #[test]
    fn a_pacer_without_a_positive_finite_pace_never_holds_the_run() {
        let t0 = Instant::now();
        for pace in [None, Some(0.0), Some(-1.0), Some(f64::NAN), Some(f64::INFINITY)] {
            assert_eq!(Pacer::started_at(pace, t0).due(10.0), None, "pace {pace:?}");
        }
        assert_eq!(
            Pacer::started_at(Some(1e-300), t0).due(1e300),
            None,
            "beyond any clock"
        );
    }
}

//! The team in this process on the simulated clock: every robot's
//! [`Agent`] and every team's [`TeamService`] (the code a robot and the
//! sideline run, without their Zenoh nodes), connected by an in-memory bus.
//!
//! Each tick, in this order: the simulated GameController hands its control
//! data to every agent and service when it is due (every 0.5 s, at once when a
//! penalty changes); every running agent handles its robot's frame, and what it
//! publishes goes to its team's service (status, ball, model, command) or back
//! to the world (the frame's result); every `publish_interval` of simulated
//! time each service ticks and its merged-model delta and verdicts go to the
//! agents; a query for the merged model is answered at once. Messages are
//! sealed and opened as on the network (without credentials: there is no
//! network to forge on), with a wall clock that is the simulated one from a
//! fixed epoch. With `record`, each agent's events go to an MCAP file as its
//! node records them, so `robot_agent replay` runs them through the same call.
//!
//! **Determinism contract.** Nothing here reads a clock, a thread or a random
//! source of its own: the same world (seed, venue, settings) gives the same run
//! bit for bit, every time and on every machine with the same build
//! (`sim_team` test `a_team_game_in_memory_is_the_same_bit_for_bit_run_after_run_and_in_its_replay`).
//! Over Zenoh ([`crate::team::ZenohTeam`]) the servers' publications follow
//! the wall clock, so team runs there vary with timing.

use std::collections::BTreeMap;
use std::time::Duration;

use anyhow::{anyhow, Context};
use protocol::auth::{Opener, Sealer, DEFAULT_MAX_SKEW_MS, SERVER};
use protocol::gamecontroller::GameState;
use protocol::keys::{self, RobotTopic};
use protocol::Body;
use robot_agent::agent::{Agent, AgentConfig, AgentCounters, Effect, Event};
use robot_agent::record::{Recorder, TeamEvent};
use team_server::merge::Merger;
use team_server::node::ServerConfig;
use team_server::service::TeamService;

use crate::gamecontroller::SimGameController;
use crate::team::{frame_message, TeamOptions, TeamReport};
use crate::world::{RemoteAnswer, World};

/// The wall clock the bus's messages carry: the simulated time from this epoch
/// (2027-01-15), so that sequence numbers and freshness checks are the same in
/// every run.
const EPOCH_MS: u64 = 1_800_000_000_000;

/// Where the simulated GameController appears to send from.
const GAMECONTROLLER_HOST: std::net::IpAddr = std::net::IpAddr::V4(std::net::Ipv4Addr::LOCALHOST);

/// One robot's agent and the seals of its links.
struct Member {
    agent: Agent,
    /// Seals what the agent publishes to the team.
    sealer: Sealer,
    /// Opens what the team's service sends it.
    opener: Opener,
    recorder: Option<Recorder>,
}

impl Member {
    /// Writes to the recording, if any; a recording that fails stops the run.
    fn record(&mut self, write: impl FnOnce(&mut Recorder) -> anyhow::Result<()>) -> anyhow::Result<()> {
        match &mut self.recorder {
            Some(r) => write(r),
            None => Ok(()),
        }
    }

    /// Hands the agent a team event, recorded first.
    fn team_event(
        &mut self,
        kind: TeamEvent,
        payload: &[u8],
        event: Event<'_>,
    ) -> anyhow::Result<Vec<Effect>> {
        self.record(|r| r.team_message(kind, payload))?;
        Ok(self.agent.handle(event))
    }

    /// Finishes its recording, if any.
    fn finish(&mut self) -> anyhow::Result<()> {
        if let Some(r) = self.recorder.take() {
            r.finish(self.agent.room_awareness())?;
        }
        Ok(())
    }
}

/// Match mode's team messages over UDP on loopback: one socket sends, one per
/// team receives (the team's port, as 10000 + team on a real field; here a
/// free one, so that runs side by side do not meet).
struct TeamMessages {
    sender: std::net::UdpSocket,
    ports: BTreeMap<u8, std::net::UdpSocket>,
    /// Parts handed out this tick: (team, player, part).
    outbox: Vec<(u8, u8, Vec<u8>)>,
    /// The venue model each team's server learned at set-up.
    venues: BTreeMap<u8, robot_agent::match_mode::VenueModel>,
}

/// The team's key for team-message parts in a simulated match (fixed: there is
/// no one on a simulated network to forge; the parts are sealed and checked as
/// on a real one).
fn match_key(team: u8) -> [u8; 32] {
    let mut key = [0x5a; 32];
    key[0] = team;
    key
}

/// How long to wait for a datagram sent on loopback.
const UDP_WAIT: Duration = Duration::from_secs(2);

/// The team in memory (see the module's documentation).
pub struct InMemoryTeam {
    options: TeamOptions,
    /// Match mode, once the kick-off passed.
    messages: Option<TeamMessages>,
    services: BTreeMap<u8, TeamService>,
    members: BTreeMap<(u8, u8), Member>,
    /// Counters of agents already stopped (the last run of each robot).
    stopped: BTreeMap<(u8, u8), AgentCounters>,
    /// Agents started so far, per robot (names the recordings).
    starts: BTreeMap<(u8, u8), u32>,
    gamecontroller: Option<SimGameController>,
    /// Simulated ms at which the services tick next.
    next_publish_ms: u64,
    now_ms: u64,
}

impl InMemoryTeam {
    /// A service for each world team in `teams` and an agent for each robot in
    /// `robots` (world team 0 or 1, player).
    pub fn start(options: TeamOptions, teams: &[u8], robots: &[(u8, u8)]) -> anyhow::Result<Self> {
        let mut services = BTreeMap::new();
        for &t in teams {
            let team = options.team_numbers[usize::from(t.min(1))];
            let config = ServerConfig {
                team,
                publish_interval: options.publish_interval,
                // The robots' tiles: a server on others refuses their models.
                tiles: options.params.tiles.clone(),
                ..ServerConfig::default()
            };
            let merger = Merger::new(&config.merge, &config.tiles);
            services.insert(team, TeamService::new(config, merger, None));
        }
        let gamecontroller = options
            .gamecontroller
            .then(|| SimGameController::in_memory(options.team_numbers, options.game_length_s));
        let mut team = Self {
            options,
            services,
            members: BTreeMap::new(),
            stopped: BTreeMap::new(),
            starts: BTreeMap::new(),
            gamecontroller,
            next_publish_ms: 0,
            now_ms: 0,
            messages: None,
        };
        for &(t, player) in robots {
            team.start_agent(t, player)?;
        }
        Ok(team)
    }

    fn number(&self, world_team: u8) -> u8 {
        self.options.team_numbers[usize::from(world_team.min(1))]
    }

    fn wall_ms(&self) -> u64 {
        EPOCH_MS + self.now_ms
    }

    /// Starts the agent of one robot (a new one if it ran before: a restarted
    /// robot program); until then the robot's frames go nowhere.
    pub fn start_agent(&mut self, world_team: u8, player: u8) -> anyhow::Result<()> {
        let team = self.number(world_team);
        let mut config = AgentConfig {
            status_interval: self.options.status_interval,
            model_interval: self.options.model_interval,
            record_options: self.options.record_options,
            ..AgentConfig::new(team, player, self.options.params.clone())
        };
        if let Some(m) = &self.messages {
            // A robot joining during the game: the venue model from set-up, and
            // match mode from the start.
            config.match_mode = Some(self.match_params(team));
            config.venue_model = m.venues.get(&team).cloned();
        }
        if let Some(gc) = &mut self.gamecontroller {
            // The agent listens for the GameController; the bus hands it over.
            let at = std::net::SocketAddr::new(GAMECONTROLLER_HOST, 0);
            gc.add_robot_at(team, player, at);
            config.gamecontroller = Some(at);
        }
        let starts = self.starts.entry((team, player)).or_default();
        *starts += 1;
        let recorder = match &self.options.record {
            Some(dir) => {
                let suffix = if *starts > 1 {
                    format!("_{starts}")
                } else {
                    String::new()
                };
                let path = dir.join(format!("team{team}_player{player}{suffix}.mcap"));
                Some(Recorder::create(&path, &config)?)
            }
            None => None,
        };
        let mut member = Member {
            agent: Agent::new(config),
            sealer: Sealer::insecure(team, player),
            opener: Opener::insecure(team, DEFAULT_MAX_SKEW_MS),
            recorder,
        };
        let effects = member.agent.handle(Event::Start);
        self.members.insert((team, player), member);
        // Its query for the team's model first, then its liveliness token and
        // the server's as the agent sees it (as a node starts).
        self.carry_out(team, player, effects, usize::MAX, &mut Vec::new())?;
        if let Some(service) = self.services.get_mut(&team) {
            service.presence(player, true);
            let effects = self.member(team, player)?.team_event(
                TeamEvent::ServerPresent,
                &[],
                Event::ServerPresence(true),
            )?;
            self.carry_out(team, player, effects, usize::MAX, &mut Vec::new())?;
        }
        Ok(())
    }

    /// Stops the agent of one robot (a robot switched off); what it counted.
    pub fn stop_agent(&mut self, world_team: u8, player: u8) -> anyhow::Result<Option<AgentCounters>> {
        let team = self.number(world_team);
        if let Some(gc) = &mut self.gamecontroller {
            gc.remove_robot(team, player);
        }
        if let Some(service) = self.services.get_mut(&team) {
            service.presence(player, false);
        }
        let Some(mut member) = self.members.remove(&(team, player)) else {
            return Ok(None);
        };
        member.finish()?;
        let counters = member.agent.counters().clone();
        self.stopped.insert((team, player), counters.clone());
        Ok(Some(counters))
    }

    /// Match mode's settings for team `team`'s agents.
    fn match_params(&self, team: u8) -> robot_agent::match_mode::MatchParams {
        let mut p = robot_agent::match_mode::MatchParams::new(match_key(team));
        if let Some(gc) = &self.gamecontroller {
            p.half_s = gc.half_s();
        }
        p
    }

    /// The kick-off of a match: each server's merged model becomes the venue
    /// model, the servers go, every agent switches to match mode.
    fn kick_off_match(&mut self, from_s: f64) -> anyhow::Result<()> {
        let sender =
            std::net::UdpSocket::bind("127.0.0.1:0").context("cannot bind a UDP socket on loopback")?;
        let mut ports = BTreeMap::new();
        for &team in &self.options.team_numbers {
            let socket =
                std::net::UdpSocket::bind("127.0.0.1:0").context("cannot bind a team port on loopback")?;
            socket.set_read_timeout(Some(UDP_WAIT))?;
            ports.insert(team, socket);
        }
        let mut venues = BTreeMap::new();
        for (&team, service) in &self.services {
            let model = service.merger().merged().clone();
            if model.known_tiles() > 0 {
                let identity = protocol::team_part::model_identity(&model.to_bytes());
                venues.insert(team, robot_agent::match_mode::VenueModel { model, identity });
            }
        }
        self.services.clear();
        // A match lasts from kick-off; its budget is the game's, or its share
        // for a part of a game (one message a second for the team).
        if let Some(gc) = &mut self.gamecontroller {
            let left = (self.options.game_length_s - from_s).max(1.0);
            gc.set_budget(
                left.min(f64::from(protocol::gamecontroller::MESSAGE_BUDGET))
                    .round() as u16,
            );
        }
        let robots: Vec<(u8, u8)> = self.members.keys().copied().collect();
        for (team, player) in robots {
            let params = self.match_params(team);
            let identity = venues.get(&team).map_or(0, |v| v.identity);
            self.member(team, player)?.agent.enter_match(params, identity);
        }
        self.messages = Some(TeamMessages {
            sender,
            ports,
            outbox: Vec::new(),
            venues,
        });
        Ok(())
    }

    /// The parts handed out this tick as team messages over UDP: each to its
    /// team's port, counted by the GameController, and to every teammate.
    fn deliver_team_messages(&mut self) -> anyhow::Result<()> {
        let Some(m) = &mut self.messages else {
            return Ok(());
        };
        let outbox = std::mem::take(&mut m.outbox);
        let mut received = Vec::with_capacity(outbox.len());
        for (team, player, part) in &outbox {
            let port = m
                .ports
                .get(team)
                .ok_or_else(|| anyhow!("no port of team {team}"))?;
            // The team's own message: its player number, then the part (a team
            // puts its own content beside it, at most 128 bytes in all).
            let mut message = vec![*player];
            message.extend_from_slice(part);
            m.sender.send_to(&message, port.local_addr()?)?;
        }
        for (team, _, _) in &outbox {
            let port = m
                .ports
                .get(team)
                .ok_or_else(|| anyhow!("no port of team {team}"))?;
            let mut buf = [0u8; 1500];
            let (n, _) = port
                .recv_from(&mut buf)
                .context("a team message sent on loopback did not arrive")?;
            received.push((*team, buf[..n].to_vec()));
        }
        for (team, message) in received {
            if let Some(gc) = &mut self.gamecontroller {
                gc.count_message(team, message.len());
            }
            let Some((&sender, part)) = message.split_first() else {
                continue;
            };
            let mates: Vec<u8> = self
                .members
                .keys()
                .filter(|(t, p)| *t == team && *p != sender)
                .map(|(_, p)| *p)
                .collect();
            for player in mates {
                let effects = self.member(team, player)?.team_event(
                    TeamEvent::TeamPart,
                    part,
                    Event::TeamPart(part),
                )?;
                self.carry_out(team, player, effects, usize::MAX, &mut Vec::new())?;
            }
        }
        Ok(())
    }

    /// One tick in lock-step: the GameController, every running agent on its
    /// robot's frame, the services when they are due; then the world acts.
    pub fn step(&mut self, world: &mut World) -> anyhow::Result<()> {
        self.now_ms = (world.time() * 1000.0).round() as u64;
        if let Some(from_s) = self.options.match_from_s {
            if self.messages.is_none() && world.time() >= from_s - 1e-9 {
                self.kick_off_match(from_s)?;
            }
        }
        if let Some(packet) = self
            .gamecontroller
            .as_mut()
            .and_then(|gc| gc.due(world, GameState::Playing))
        {
            let now = self.now_ms;
            for service in self.services.values_mut() {
                service.gamecontroller(now, &packet);
            }
            let robots: Vec<(u8, u8)> = self.members.keys().copied().collect();
            for (team, player) in robots {
                let effects = self.member(team, player)?.team_event(
                    TeamEvent::GameController,
                    &packet,
                    Event::GameController {
                        packet: &packet,
                        from: Some(GAMECONTROLLER_HOST),
                    },
                )?;
                self.carry_out(team, player, effects, usize::MAX, &mut Vec::new())?;
            }
        }
        let frames = world.sense();
        let mut answers = Vec::with_capacity(frames.len());
        for f in &frames {
            let team = self.number(f.team);
            if !self.members.contains_key(&(team, f.player)) {
                continue;
            }
            let time_ms = (f.time * 1000.0).round() as u64;
            let member = self.member(team, f.player)?;
            let msg = frame_message(f);
            let wall = EPOCH_MS + time_ms;
            member.record(|r| {
                r.set_wall_clock(time_ms, wall);
                r.input(&msg, time_ms)
            })?;
            let frames = member.agent.counters().frames;
            let effects = member.agent.handle(Event::Frame {
                msg,
                time_ms,
                wall_ms: wall,
            });
            if member.agent.counters().frames > frames {
                if let Some(result) = member.agent.last_result().copied() {
                    let agent = &member.agent;
                    if let Some(r) = &mut member.recorder {
                        r.result(&result, time_ms, agent.last_output(), agent.room_awareness())?;
                    }
                }
            }
            self.carry_out(team, f.player, effects, f.robot, &mut answers)?;
        }
        if self.now_ms >= self.next_publish_ms {
            self.publish()?;
            let interval = duration_ms(self.options.publish_interval).max(1);
            self.next_publish_ms = self.now_ms + interval;
        }
        self.deliver_team_messages()?;
        world.act(&answers);
        Ok(())
    }

    fn member(&mut self, team: u8, player: u8) -> anyhow::Result<&mut Member> {
        self.members
            .get_mut(&(team, player))
            .ok_or_else(|| anyhow!("no agent for team {team} player {player}"))
    }

    /// What every service publishes now, to its agents.
    fn publish(&mut self) -> anyhow::Result<()> {
        let (now, wall) = (self.now_ms, self.wall_ms());
        let mut out = Vec::new();
        for (&team, service) in &mut self.services {
            for (key, bytes) in service.tick(now, wall) {
                out.push((team, key, bytes));
            }
        }
        for (team, key, bytes) in out {
            let merged = key == keys::server_model(team);
            let robots: Vec<u8> = self
                .members
                .keys()
                .filter(|(t, p)| *t == team && (merged || key == keys::crosscheck(team, *p)))
                .map(|(_, p)| *p)
                .collect();
            for player in robots {
                let member = self.member(team, player)?;
                let Ok(opened) = member.opener.open(&key, SERVER, &bytes, wall) else {
                    continue;
                };
                let inner = opened.inner.to_vec();
                let effects = if merged {
                    member.team_event(TeamEvent::MergedDelta, &inner, Event::MergedDelta(&inner))?
                } else {
                    member.team_event(TeamEvent::Verdict, &inner, Event::Verdict(&inner))?
                };
                self.carry_out(team, player, effects, usize::MAX, &mut Vec::new())?;
            }
        }
        Ok(())
    }

    /// Carries out an agent's effects: results to `answers` (for world robot
    /// `robot`), the rest to its team's service, queries answered at once.
    fn carry_out(
        &mut self,
        team: u8,
        player: u8,
        effects: Vec<Effect>,
        robot: usize,
        answers: &mut Vec<RemoteAnswer>,
    ) -> anyhow::Result<()> {
        let (now, wall) = (self.now_ms, self.wall_ms());
        let mut pending = effects;
        while !pending.is_empty() {
            let mut next = Vec::new();
            for effect in pending {
                match effect {
                    Effect::Publish {
                        topic: RobotTopic::Output,
                        body: Body::FrameResult(r),
                    } => answers.push(RemoteAnswer::from_result(robot, &r)),
                    Effect::Publish { topic, body } => {
                        let key = keys::robot(team, player, topic);
                        let member = self.member(team, player)?;
                        let time_ms = member.agent.time_ms();
                        let bytes = member.sealer.seal(&key, time_ms, wall, body)?;
                        if let Some(service) = self.services.get_mut(&team) {
                            service.handle(now, &key, &bytes, wall);
                        }
                    }
                    Effect::GameControllerReturn { packet, .. } => {
                        if let Some(gc) = &mut self.gamecontroller {
                            gc.returned(&packet);
                        }
                        next.extend(
                            self.member(team, player)?
                                .agent
                                .handle(Event::GameControllerReturnSent),
                        );
                    }
                    Effect::AskModel => {
                        let reply = match self.services.get_mut(&team) {
                            Some(service) => Some(service.answer_query(now, wall)?),
                            None => None,
                        };
                        let key = keys::server_model(team);
                        let member = self.member(team, player)?;
                        let mut taken = false;
                        if let Some(bytes) = reply {
                            if let Ok(opened) = member.opener.open(&key, SERVER, &bytes, wall) {
                                let inner = opened.inner.to_vec();
                                let effects = member.team_event(
                                    TeamEvent::ModelReply,
                                    &inner,
                                    Event::ModelReply(&inner),
                                )?;
                                taken = effects.contains(&Effect::ModelTaken);
                                next.extend(effects);
                            }
                        }
                        if !taken {
                            next.extend(member.team_event(TeamEvent::NoModel, &[], Event::NoModel)?);
                        }
                    }
                    Effect::ModelTaken => {}
                    Effect::TeamPart(part) => {
                        if let Some(m) = &mut self.messages {
                            m.outbox.push((team, player, part));
                        }
                    }
                }
            }
            pending = next;
        }
        Ok(())
    }

    /// Stops every agent; what the services and agents counted.
    pub fn stop(mut self) -> anyhow::Result<TeamReport> {
        let robots: Vec<(u8, u8)> = self.members.keys().copied().collect();
        for (team, player) in robots {
            if let Some(mut member) = self.members.remove(&(team, player)) {
                member.finish()?;
                self.stopped
                    .insert((team, player), member.agent.counters().clone());
            }
        }
        Ok(TeamReport {
            servers: self
                .services
                .iter()
                .map(|(&t, s)| (t, s.counters().clone()))
                .collect(),
            agents: self.stopped,
            gamecontroller: self.gamecontroller.map(|gc| gc.report().clone()),
        })
    }
}

fn duration_ms(d: Duration) -> u64 {
    u64::try_from(d.as_millis()).unwrap_or(u64::MAX)
}

//! The simulator as the SPL GameController, on loopback: it sends
//! `RoboCupGameControlData` (the same bytes as the real GameController, see
//! [`protocol::gamecontroller`]) with the world's game state and every robot's
//! penalty to each robot agent's control port, and takes the agents' status
//! packets (`RoboCupGameControlReturnData`) on its return port.
//!
//! A real GameController broadcasts to port 3838 of the whole subnet; on one
//! machine every agent listens on its own loopback port, so the packet goes to
//! each of them (unicast, byte for byte the broadcast's).

use std::collections::BTreeMap;
use std::net::{SocketAddr, UdpSocket};

use anyhow::Context;
use protocol::gamecontroller::{
    ControlData, GameState, ReturnData, RobotInfo, TeamInfo, CONTROL_BYTES, MAX_NUM_PLAYERS,
};
use serde::Serialize;

use crate::world::{Activity, World};

/// Seconds of simulated time between control packets (the real one sends two a
/// second), and the penalty code the simulator's penalties carry
/// (`PENALTY_SPL_PLAYER_PUSHING`).
const SEND_INTERVAL_S: f64 = 0.5;
const PENALTY_PUSHING: u8 = protocol::gamecontroller::PENALTY_SPL_PLAYER_PUSHING;

/// What the simulated GameController counted.
#[derive(Clone, Debug, Default, PartialEq, Serialize)]
pub struct GameControllerReport {
    /// Control packets sent (one per robot and interval).
    pub packets_sent: u64,
    /// Status packets received, per (team number, player).
    pub returns: BTreeMap<String, u64>,
    /// Status packets refused (length, header, version, fallen flag, NaN), or of
    /// a robot not in the game.
    pub returns_refused: u64,
    /// The last status packet of each robot.
    #[serde(skip)]
    pub last: BTreeMap<(u8, u8), ReturnData>,
    /// Team messages counted, per team number (match mode), as the
    /// GameController counts them on port 10000 + team.
    pub messages: BTreeMap<u8, u64>,
    /// Of those: longer than 128 bytes, or beyond the team's budget (either
    /// would cost a real team its score).
    pub messages_oversized: BTreeMap<u8, u64>,
    pub messages_over_budget: BTreeMap<u8, u64>,
}

impl GameControllerReport {
    /// Status packets received from (team number, player).
    pub fn returns_of(&self, team: u8, player: u8) -> u64 {
        self.returns.get(&robot_key(team, player)).copied().unwrap_or(0)
    }
}

fn robot_key(team: u8, player: u8) -> String {
    format!("{team}/{player}")
}

/// The simulated GameController.
pub struct SimGameController {
    /// `None`: in memory ([`SimGameController::in_memory`]): the packets are
    /// handed over by the caller.
    socket: Option<UdpSocket>,
    team_numbers: [u8; 2],
    /// Each robot's control port, by (team number, player).
    targets: BTreeMap<(u8, u8), SocketAddr>,
    packet_number: u8,
    next_send_s: f64,
    last_penalties: Vec<(u8, u8, u8)>,
    game_length_s: f64,
    /// Team messages each team may send in the game.
    budget: u16,
    report: GameControllerReport,
}

/// A half, as the rules have it, seconds; a game longer than one has two halves.
pub const HALF_S: f64 = 600.0;

impl SimGameController {
    /// Binds the return port on loopback (a free one).
    pub fn new(team_numbers: [u8; 2], game_length_s: f64) -> anyhow::Result<Self> {
        Self::on_port(team_numbers, game_length_s, 0)
    }

    /// As [`SimGameController::new`], taking the status packets on
    /// `127.0.0.1:port` (0: any free port).
    pub fn on_port(team_numbers: [u8; 2], game_length_s: f64, port: u16) -> anyhow::Result<Self> {
        let socket = UdpSocket::bind(("127.0.0.1", port))
            .with_context(|| format!("cannot bind the GameController's return port 127.0.0.1:{port}"))?;
        socket
            .set_nonblocking(true)
            .context("cannot make the GameController's socket non-blocking")?;
        Ok(Self {
            socket: Some(socket),
            ..Self::in_memory(team_numbers, game_length_s)
        })
    }

    /// Without sockets: [`SimGameController::due`] gives the packet to hand to
    /// every robot, [`SimGameController::returned`] takes their status packets.
    pub fn in_memory(team_numbers: [u8; 2], game_length_s: f64) -> Self {
        Self {
            socket: None,
            team_numbers,
            targets: BTreeMap::new(),
            packet_number: 0,
            next_send_s: f64::NEG_INFINITY,
            last_penalties: Vec::new(),
            game_length_s,
            budget: protocol::gamecontroller::MESSAGE_BUDGET,
            report: GameControllerReport::default(),
        }
    }

    /// The team-message budget of each team for the whole game (1200 in a
    /// game; less for a part of one).
    pub fn set_budget(&mut self, budget: u16) {
        self.budget = budget;
    }

    /// The length of a half the packets count down (the whole game when it is
    /// no longer than one).
    pub fn half_s(&self) -> f64 {
        if self.game_length_s > HALF_S {
            self.game_length_s / 2.0
        } else {
            self.game_length_s
        }
    }

    /// A team message of `team` (number) of `bytes` bytes, counted as the
    /// GameController does.
    pub fn count_message(&mut self, team: u8, bytes: usize) {
        let n = self.report.messages.entry(team).or_default();
        *n += 1;
        let over = *n > u64::from(self.budget);
        if bytes > protocol::SPL_MESSAGE_LIMIT {
            *self.report.messages_oversized.entry(team).or_default() += 1;
        }
        if over {
            *self.report.messages_over_budget.entry(team).or_default() += 1;
        }
    }

    /// The port the agents send their status packets to.
    pub fn return_port(&self) -> anyhow::Result<u16> {
        Ok(self
            .socket
            .as_ref()
            .context("an in-memory GameController has no port")?
            .local_addr()
            .context("the GameController's socket")?
            .port())
    }

    /// A free loopback port for the control data of (team number, player); the
    /// robot's agent listens there.
    pub fn add_robot(&mut self, team: u8, player: u8) -> anyhow::Result<SocketAddr> {
        let port = protocol::net::free_loopback_udp_port().context("no free loopback UDP port")?;
        let addr = SocketAddr::from(([127, 0, 0, 1], port));
        self.targets.insert((team, player), addr);
        Ok(addr)
    }

    /// Sends to a robot's agent that listens at `addr` (an external agent).
    pub fn add_robot_at(&mut self, team: u8, player: u8, addr: SocketAddr) {
        self.targets.insert((team, player), addr);
    }

    /// Stops sending to a robot (its agent stopped).
    pub fn remove_robot(&mut self, team: u8, player: u8) {
        self.targets.remove(&(team, player));
    }

    /// The control data for the world as it is now.
    pub fn control_data(&self, world: &World, state: GameState) -> ControlData {
        let t = world.time();
        let mut teams = [TeamInfo::default(); 2];
        for (k, team) in teams.iter_mut().enumerate() {
            team.team_number = self.team_numbers[k];
            // Blue and red field players, yellow and black goalkeepers.
            team.field_player_colour = if k == 0 { 0 } else { 1 };
            team.goalkeeper_colour = if k == 0 { 2 } else { 3 };
            team.goalkeeper = 1;
            team.score = world.score[k].min(255) as u8;
            let used = self.report.messages.get(&team.team_number).copied().unwrap_or(0);
            team.message_budget = u64::from(self.budget).saturating_sub(used) as u16;
        }
        for r in world.robots() {
            let Some(team) = teams.get_mut(usize::from(r.team.min(1))) else {
                continue;
            };
            let Some(slot) = usize::from(r.player)
                .checked_sub(1)
                .filter(|&i| i < MAX_NUM_PLAYERS)
            else {
                continue;
            };
            if let Activity::Penalised { back_at } = r.activity {
                team.players[slot] = RobotInfo {
                    penalty: PENALTY_PUSHING,
                    secs_till_unpenalised: (back_at - t).clamp(0.0, 255.0).ceil() as u8,
                };
            }
        }
        let per_team = world.robots().iter().filter(|r| r.team == 0).count();
        ControlData {
            packet_number: self.packet_number,
            players_per_team: per_team.clamp(1, MAX_NUM_PLAYERS) as u8,
            competition_phase: 0,
            competition_type: 0,
            game_phase: 0,
            state,
            set_play: 0,
            first_half: u8::from(self.game_length_s > HALF_S && t < self.half_s()),
            kicking_team: self.team_numbers[0],
            secs_remaining: {
                let half_end = if self.game_length_s > HALF_S && t < self.half_s() {
                    self.half_s()
                } else {
                    self.game_length_s
                };
                (half_end - t).clamp(f64::from(i16::MIN), f64::from(i16::MAX)) as i16
            },
            secondary_time: 0,
            teams,
        }
    }

    fn penalties(world: &World) -> Vec<(u8, u8, u8)> {
        world
            .robots()
            .iter()
            .filter(|r| matches!(r.activity, Activity::Penalised { .. }))
            .map(|r| (r.team, r.player, PENALTY_PUSHING))
            .collect()
    }

    /// Before a tick: the control data to every robot if due (twice a second of
    /// simulated time, and at once when a penalty begins or ends); then the
    /// status packets that came in.
    pub fn tick(&mut self, world: &World, state: GameState) -> anyhow::Result<()> {
        if let Some(bytes) = self.due(world, state) {
            self.send(&bytes)?;
        }
        self.receive();
        Ok(())
    }

    /// The control data if a packet is due now (every half second, and at once
    /// when a penalty changes), counted as sent to every robot.
    pub fn due(&mut self, world: &World, state: GameState) -> Option<[u8; CONTROL_BYTES]> {
        let penalties = Self::penalties(world);
        let t = world.time();
        // (With a little slack: the simulated clock adds up tenths.)
        if t + 1e-6 >= self.next_send_s
            || t + SEND_INTERVAL_S < self.next_send_s
            || penalties != self.last_penalties
        {
            let bytes = self.control_data(world, state).to_bytes();
            self.next_send_s = t + SEND_INTERVAL_S;
            self.last_penalties = penalties;
            self.packet_number = self.packet_number.wrapping_add(1);
            self.report.packets_sent += self.targets.len() as u64;
            Some(bytes)
        } else {
            None
        }
    }

    /// Sends control data to every robot's port.
    fn send(&mut self, bytes: &[u8]) -> anyhow::Result<()> {
        let Some(socket) = &self.socket else {
            return Ok(());
        };
        for addr in self.targets.values() {
            socket
                .send_to(bytes, addr)
                .with_context(|| format!("cannot send the control data to {addr}"))?;
        }
        Ok(())
    }

    /// Takes the status packets waiting on the return port.
    pub fn receive(&mut self) {
        let mut buf = [0u8; 256];
        while let Some(Ok((n, _))) = self.socket.as_ref().map(|s| s.recv_from(&mut buf)) {
            self.returned(&buf[..n]);
        }
    }

    /// A robot's status packet.
    pub fn returned(&mut self, bytes: &[u8]) {
        match ReturnData::parse(bytes) {
            Ok(r) if self.targets.contains_key(&(r.team, r.player)) => {
                *self
                    .report
                    .returns
                    .entry(robot_key(r.team, r.player))
                    .or_default() += 1;
                self.report.last.insert((r.team, r.player), r);
            }
            _ => self.report.returns_refused += 1,
        }
    }

    pub fn report(&self) -> &GameControllerReport {
        &self.report
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::game::{setups, GameSettings};
    use crate::venue::Venue;

    fn world() -> World {
        let settings = GameSettings {
            robots_per_team: 3,
            awareness: crate::world::Awareness::None,
            ..GameSettings::default()
        };
        World::new(&settings.world, Venue::procedural(1), &setups(&settings))
    }

    #[test]
    fn a_benched_robot_is_penalised_in_the_control_data_at_the_offsets_of_the_layout() {
        let mut world = world();
        // Team 1's player 3 is index 5.
        world.bench(5, 12.5);
        let gc = SimGameController::new([7, 8], 600.0).expect("binds");
        let bytes = gc.control_data(&world, GameState::Playing).to_bytes();
        assert_eq!(&bytes[..5], b"RGme\x12");
        assert_eq!(bytes[10], 3, "state PLAYING");
        assert_eq!(bytes[6], 3, "players per team");
        let team_bytes = (CONTROL_BYTES - 18) / 2;
        assert_eq!(bytes[18], 7);
        assert_eq!(bytes[18 + team_bytes], 8);
        // RobotInfo of team 8 player 3: penalty, seconds till unpenalised.
        let at = 18 + team_bytes + 10 + 2 * 2;
        assert_eq!(bytes[at], PENALTY_PUSHING);
        assert_eq!(bytes[at + 1], 13);
        let parsed = ControlData::parse(&bytes).expect("a valid packet");
        for player in 1..=3 {
            assert_eq!(parsed.penalty(7, player), Some(0));
        }
        assert_eq!(parsed.penalty(8, 3), Some(PENALTY_PUSHING));
        assert_eq!(parsed.penalty(8, 2), Some(0));
    }

    #[test]
    fn control_data_goes_to_every_robot_twice_a_second_and_at_once_when_a_penalty_begins() {
        let mut world = world();
        let mut gc = SimGameController::new([7, 8], 600.0).expect("binds");
        let listener = UdpSocket::bind("127.0.0.1:0").expect("binds");
        listener.set_nonblocking(true).expect("non-blocking");
        let port = listener.local_addr().expect("addr").port();
        gc.targets
            .insert((7, 1), SocketAddr::from(([127, 0, 0, 1], port)));
        let mut sent = Vec::new();
        for k in 0..20 {
            if k == 7 {
                world.bench(0, world.time() + 5.0);
            }
            let before = gc.report().packets_sent;
            gc.tick(&world, GameState::Playing).expect("sends");
            sent.push(gc.report().packets_sent - before);
            world.step();
        }
        // 10 Hz world: at 0.0 s and 0.5 s, at once on the penalty (tick 7), then
        // 0.5 s after it.
        let at: Vec<usize> = sent
            .iter()
            .enumerate()
            .filter(|(_, &n)| n > 0)
            .map(|(k, _)| k)
            .collect();
        assert_eq!(at, vec![0, 5, 7, 12, 17]);
        let mut buf = [0u8; 256];
        let mut received = 0;
        for _ in 0..100 {
            match listener.recv_from(&mut buf) {
                Ok((n, _)) => {
                    assert!(ControlData::parse(&buf[..n]).is_ok());
                    received += 1;
                }
                Err(_) if received == at.len() => break,
                Err(_) => std::thread::sleep(std::time::Duration::from_millis(10)),
            }
        }
        assert_eq!(received, at.len());
    }
}

//! The team server's logic without I/O ([`TeamService`]): what it does with
//! each robot message, each liveliness change, each GameController packet and
//! each query, and what it publishes on each tick. [`crate::node`] only
//! receives from Zenoh and UDP, calls it with its clock and publishes what it
//! returns; tests call it directly.
//!
//! Every message it takes passes its [`Opener`] (with credentials: signed by
//! that player's key on the roster; always: fresh and not seen before), and
//! comes from a robot that is present (its liveliness token is up): one
//! identity, one vote. Everything it sends is sealed with its own identity.

use std::collections::BTreeSet;

use protocol::auth::{Opener, Refused, Sealer, SERVER};
use protocol::keys::{self, RobotTopic};
use protocol::model_wire::{snapshot, DeltaTracker};
use protocol::{Body, ProtocolError};
use tracing::{debug, info, trace, warn};

use crate::crosscheck::CrossCheck;
use crate::merge::{Merger, Outcome};
use crate::node::{Counters, ServerConfig};
use crate::store::{ModelStore, Provenance};

/// The team server's logic between messages, without I/O: every call is
/// handed the server's time (`now_ms`, ms on its own monotonic clock) and, for
/// the freshness checks, the wall clock.
pub struct TeamService {
    config: ServerConfig,
    merger: Merger,
    crosscheck: CrossCheck,
    deltas: DeltaTracker,
    present: BTreeSet<u8>,
    playing: crate::playing::Playing,
    opener: Opener,
    sealer: Sealer,
    counters: Counters,
    store: Option<ModelStore>,
    saved_version: u32,
}

impl TeamService {
    /// The service of `config.team` with the merger it starts from (empty, or
    /// the stored model), writing the merged model to `store` if any.
    pub fn new(config: ServerConfig, merger: Merger, store: Option<ModelStore>) -> Self {
        let team = config.team;
        Self {
            crosscheck: CrossCheck::new(&config.crosscheck),
            saved_version: merger.version(),
            merger,
            deltas: DeltaTracker::new(),
            present: BTreeSet::new(),
            playing: Default::default(),
            opener: Opener::new(team, config.credentials.as_ref(), config.max_skew_ms),
            sealer: Sealer::new(team, SERVER, config.credentials.as_ref()),
            counters: Counters::default(),
            store,
            config,
        }
    }

    pub fn config(&self) -> &ServerConfig {
        &self.config
    }

    pub fn counters(&self) -> &Counters {
        &self.counters
    }

    /// Counts the messages the node had to drop before they reached the service.
    pub fn set_dropped_queue_full(&mut self, n: u64) {
        self.counters.dropped_queue_full = n;
    }

    /// The robots present (their liveliness tokens up).
    pub fn present(&self) -> &BTreeSet<u8> {
        &self.present
    }

    pub fn merger(&self) -> &Merger {
        &self.merger
    }

    /// The wire bytes of a message on `key`.
    fn seal(&mut self, key: &str, body: Body, now_ms: u64, wall_ms: u64) -> Result<Vec<u8>, ProtocolError> {
        self.sealer.seal(key, now_ms, wall_ms, body)
    }

    /// A robot's liveliness token appeared (`true`) or went.
    pub fn presence(&mut self, player: u8, present: bool) {
        if present {
            if self.present.insert(player) {
                self.counters.robots_present += 1;
                info!(player, "robot present");
            }
        } else {
            if self.present.remove(&player) {
                self.counters.robots_absent += 1;
            }
            self.crosscheck.remove(player);
            info!(player, "robot absent");
        }
    }

    /// A GameController control packet; whether it was used.
    pub fn gamecontroller(&mut self, now_ms: u64, packet: &[u8]) -> bool {
        let team = self.config.team;
        let used = protocol::gamecontroller::ControlData::parse(packet)
            .is_ok_and(|d| self.playing.control(team, &d, now_ms));
        if used {
            self.counters.gamecontroller_packets += 1;
        } else {
            self.counters.gamecontroller_ignored += 1;
        }
        used
    }

    /// The answer to a query for the merged model: its sealed bytes.
    pub fn answer_query(&mut self, now_ms: u64, wall_ms: u64) -> Result<Vec<u8>, ProtocolError> {
        let snap = snapshot(self.merger.merged(), self.merger.version());
        let bytes = self.seal(
            &keys::server_model(self.config.team),
            Body::ModelSnapshot(snap),
            now_ms,
            wall_ms,
        )?;
        self.counters.queries_answered += 1;
        Ok(bytes)
    }

    /// A message a robot published on `key`, received at `now_ms`.
    pub fn handle(&mut self, now_ms: u64, key: &str, bytes: &[u8], now_wall_ms: u64) {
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
        let now = now_ms;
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
                        let t = &self.config.tiles;
                        warn!(
                            player,
                            "model contribution dropped: learned on tiles of radius {} m, {} to {} m high, {} rows x {} columns, walls {:?}; \
                             this server's [tiles] are radius {} m, {} to {} m, {} x {}, walls {:?} (give team_server --config the robots' [tiles])",
                            d.geometry.radius, d.geometry.bottom, d.geometry.top, d.geometry.rows, d.geometry.columns, d.geometry.walls,
                            t.radius, t.bottom, t.top, t.rows, t.columns, t.walls
                        );
                    }
                }
            }
            (RobotTopic::Command, Body::Command(c)) => info!(player, command = ?c.command, "robot command"),
            (RobotTopic::Input | RobotTopic::Output, _) => {}
            _ => self.counters.dropped_invalid += 1,
        }
    }

    /// Writes the merged model to the store, if it changed since the last write.
    pub fn save(&mut self) {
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

    /// What is due every publishing interval: the merged model's delta, the
    /// team ball, a verdict on every robot present; each sealed, with its key.
    pub fn tick(&mut self, now_ms: u64, wall_ms: u64) -> Vec<(String, Vec<u8>)> {
        let team = self.config.team;
        let mut out: Vec<(String, Body)> = Vec::new();
        if let Some(mut delta) = self.deltas.delta(self.merger.merged()) {
            delta.version = self.merger.version();
            out.push((keys::server_model(team), Body::ModelDelta(delta)));
        }
        if let Some(ball) = self.crosscheck.team_ball(now_ms, None) {
            out.push((keys::server_ball(team), Body::TeamBall(ball)));
        }
        let flagged = self.merger.flagged().clone();
        let players: Vec<u8> = self.present.iter().copied().collect();
        for player in players {
            let v = self.crosscheck.verdict(player, now_ms, flagged.contains(&player));
            trace!(
                player,
                ball = ?v.ball,
                mirrored_support = v.mirrored_support,
                ball_time_ms = v.ball_time_ms,
                latest_ball = ?self.crosscheck.fresh_ball(player, now_ms),
                team_ball_of_latest = ?self.crosscheck.team_ball_judged(player, now_ms).map(|b| b.field),
                "verdict"
            );
            out.push((keys::crosscheck(team, player), Body::Verdict(v)));
        }
        let mut sealed = Vec::with_capacity(out.len());
        for (key, body) in out {
            match self.seal(&key, body, now_ms, wall_ms) {
                Ok(bytes) => sealed.push((key, bytes)),
                Err(e) => warn!(key, error = %e, "cannot encode"),
            }
        }
        sealed
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use protocol::auth::{Opener, TeamKeys, DEFAULT_MAX_SKEW_MS};
    use protocol::{Envelope, Pose, RobotStatus};

    const TEAM: u8 = 3;
    const WALL: u64 = 1_800_000_000_000;

    fn service(config: ServerConfig) -> TeamService {
        let merger = Merger::new(&config.merge, &config.tiles);
        TeamService::new(config, merger, None)
    }

    fn insecure() -> TeamService {
        service(ServerConfig {
            team: TEAM,
            ..ServerConfig::default()
        })
    }

    fn status() -> Body {
        Body::Status(RobotStatus {
            pose: Pose {
                x: -1.0,
                y: 0.5,
                theta: 0.2,
            },
            confidence_current: 0.9,
            confidence_mirrored: 0.05,
            ..RobotStatus::default()
        })
    }

    fn verdict_players(published: &[(String, Vec<u8>)]) -> Vec<u8> {
        published
            .iter()
            .filter_map(|(key, bytes)| match protocol::decode(bytes, TEAM) {
                Ok(Envelope {
                    body: Body::Verdict(v),
                    ..
                }) if key.contains("crosscheck") => Some(v.player),
                _ => None,
            })
            .collect()
    }

    #[test]
    fn a_robot_without_its_liveliness_token_has_no_vote_and_one_with_it_has() {
        let mut s = insecure();
        let mut robot = Sealer::insecure(TEAM, 2);
        let key = keys::robot(TEAM, 2, RobotTopic::Status);
        let bytes = robot.seal(&key, 100, WALL, status()).unwrap();
        s.handle(100, &key, &bytes, WALL);
        assert_eq!(s.counters().dropped_absent, 1);
        s.presence(2, true);
        let bytes = robot.seal(&key, 200, WALL + 100, status()).unwrap();
        s.handle(200, &key, &bytes, WALL + 100);
        assert_eq!(s.counters().received, 2);
        assert_eq!(s.counters().dropped_absent, 1);
        assert_eq!(s.counters().dropped_invalid, 0);
    }

    #[test]
    fn the_same_message_twice_is_a_replay_and_a_message_of_another_team_is_foreign() {
        let mut s = insecure();
        s.presence(2, true);
        let key = keys::robot(TEAM, 2, RobotTopic::Status);
        let bytes = Sealer::insecure(TEAM, 2).seal(&key, 100, WALL, status()).unwrap();
        s.handle(100, &key, &bytes, WALL);
        s.handle(110, &key, &bytes, WALL + 10);
        assert_eq!(s.counters().dropped_replayed, 1);
        let other = keys::robot(TEAM + 1, 2, RobotTopic::Status);
        let bytes = Sealer::insecure(TEAM + 1, 2)
            .seal(&other, 100, WALL, status())
            .unwrap();
        s.handle(120, &other, &bytes, WALL + 20);
        assert_eq!(s.counters().dropped_foreign, 1);
    }

    #[test]
    fn every_tick_gives_a_verdict_on_each_robot_present_and_none_on_one_that_left() {
        let mut s = insecure();
        s.presence(1, true);
        s.presence(4, true);
        assert_eq!(verdict_players(&s.tick(200, WALL)), vec![1, 4]);
        s.presence(4, false);
        assert_eq!(verdict_players(&s.tick(400, WALL + 200)), vec![1]);
        assert_eq!((s.counters().robots_present, s.counters().robots_absent), (2, 1));
    }

    #[test]
    fn with_credentials_a_robots_forged_status_is_refused_and_the_answer_to_a_query_is_the_servers() {
        let keys = TeamKeys::generate(TEAM, 1..=3).unwrap();
        let mut s = service(ServerConfig {
            team: TEAM,
            credentials: keys.credentials(SERVER),
            ..ServerConfig::default()
        });
        s.presence(2, true);
        let key = keys::robot(TEAM, 2, RobotTopic::Status);
        // Unsigned, and signed by robot 3 as if it were robot 2.
        let unsigned = Sealer::insecure(TEAM, 2).seal(&key, 100, WALL, status()).unwrap();
        s.handle(100, &key, &unsigned, WALL);
        let three = keys.credentials(3).unwrap();
        let forged = Sealer::signed(three.identity.clone())
            .seal(&key, 100, WALL, status())
            .unwrap();
        s.handle(110, &key, &forged, WALL);
        assert_eq!(s.counters().dropped_unauthenticated, 2, "{:?}", s.counters());
        let two = keys.credentials(2).unwrap();
        let honest = Sealer::signed(two.identity.clone())
            .seal(&key, 120, WALL, status())
            .unwrap();
        s.handle(120, &key, &honest, WALL);
        assert_eq!(s.counters().dropped_unauthenticated, 2);
        // The answer to a query opens as the server's for a robot of the team.
        let answer = s.answer_query(130, WALL).unwrap();
        let mut opener = Opener::new(TEAM, Some(&two), DEFAULT_MAX_SKEW_MS);
        let opened = opener
            .open(&keys::server_model(TEAM), SERVER, &answer, WALL)
            .unwrap();
        assert!(matches!(opened.envelope.body, Body::ModelSnapshot(_)));
        assert_eq!(s.counters().queries_answered, 1);
    }
}

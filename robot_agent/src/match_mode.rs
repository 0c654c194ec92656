//! Match mode: the team's room awareness in an official SPL game, where no
//! sideline computer may talk to the robots. The agent puts its part
//! ([`protocol::team_part`]) into the robot's team messages and reads its
//! teammates' parts; it runs the server's cross-check itself
//! ([`protocol::crosscheck`]) on them; and it decides when a message is worth
//! its cost ([`MatchMode::due`]) within its share of the budget the
//! GameController announces. No I/O: the agent hands the part to the robot's
//! software, which sends it in its own message.

use protocol::crosscheck::{CrossCheck, CrossCheckParams};
use protocol::gamecontroller::ControlData;
use protocol::team_part::{PartCounters, PartOpener, PartSealer, RoomPart};
use protocol::{BallObservation, RobotStatus, Verdict};

/// A venue model for a game: the model, and its identity in team-message parts.
#[derive(Clone, Debug)]
pub struct VenueModel {
    pub model: crate::model::BackgroundModel,
    pub identity: u32,
}

/// Loads `path`, the model the team server wrote during set-up, for team `team`:
/// refused unless its provenance file (`<path>.contributors.toml`) says it was
/// learned by this team, from robots whose keys the roster has (with
/// credentials) and none of them later found mirrored, and its geometry is this
/// robot's.
pub fn load_venue_model(
    path: &std::path::Path,
    team: u8,
    roster: Option<&protocol::auth::Roster>,
    geometry: &crate::tiles::TileParams,
) -> anyhow::Result<VenueModel> {
    use anyhow::Context;
    let bytes =
        std::fs::read(path).with_context(|| format!("cannot read the venue model {}", path.display()))?;
    let model = crate::model::BackgroundModel::from_bytes(&bytes)
        .with_context(|| format!("the venue model {}", path.display()))?;
    model
        .check_geometry(geometry)
        .with_context(|| format!("the venue model {}", path.display()))?;
    let provenance = protocol::provenance::load(path)
        .map_err(|e| anyhow::anyhow!("the venue model {} has no usable provenance: {e}", path.display()))?;
    if provenance.contributor.is_empty() {
        anyhow::bail!(
            "the venue model {}: its provenance names no contributor",
            path.display()
        );
    }
    provenance
        .trust(team, roster)
        .map_err(|why| anyhow::anyhow!("the venue model {} is not trusted: {why}", path.display()))?;
    if model.known_tiles() == 0 {
        anyhow::bail!("the venue model {} knows no tile", path.display());
    }
    Ok(VenueModel {
        identity: protocol::team_part::model_identity(&bytes),
        model,
    })
}

/// Match-mode settings.
#[derive(Clone, Debug, PartialEq)]
pub struct MatchParams {
    /// The team's key for team-message parts (`team_message_key` in the
    /// robot's identity folder).
    pub key: [u8; 32],
    /// How far a teammate's clock may be from this robot's, ms.
    pub max_skew_ms: u32,
    /// Frame time between two parts of this robot at least, seconds.
    pub min_interval_s: f64,
    /// A ball this far from the one last sent is news, metres.
    pub ball_moved_m: f32,
    /// With nothing new, a part at most this often, seconds (teammates'
    /// balls age out of the cross-check without).
    pub heartbeat_s: f64,
    /// The share of this robot's part of the remaining budget it may use.
    pub budget_margin: f64,
    /// Length of a half, seconds (the GameController tells the time left in
    /// the current half only).
    pub half_s: f64,
    /// The venue model's identity this robot started with (0: none).
    pub venue_model: u32,
    /// The cross-check on teammates' parts; balls may be older than the
    /// server's, as parts are rarer than statuses.
    pub crosscheck: CrossCheckParams,
}

impl MatchParams {
    pub fn new(key: [u8; 32]) -> Self {
        Self {
            key,
            max_skew_ms: 5_000,
            min_interval_s: 1.0,
            ball_moved_m: 1.5,
            heartbeat_s: 10.0,
            budget_margin: 0.9,
            half_s: 600.0,
            venue_model: 0,
            crosscheck: CrossCheckParams {
                max_ball_age_ms: 4_000,
                ..CrossCheckParams::default()
            },
        }
    }
}

/// Why a part went out.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Reason {
    First,
    /// Got up after a fall: unsure of its heading.
    Fall,
    Flip,
    Penalty,
    Disagreement,
    /// A teammate is unsure (it just got up, flipped, or its confidence is
    /// low): this robot, sure of its pose and seeing the ball, answers with
    /// its ball.
    Help,
    BallMoved,
    Heartbeat,
}

/// What match mode counted.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct MatchCounters {
    /// Parts this robot handed out to send.
    pub sent: u64,
    /// Parts wanted but held back by the budget.
    pub held_back: u64,
    /// Teammates' parts: opened, and refused by reason.
    pub parts: PartCounters,
    /// Verdicts of this robot's own cross-check.
    pub verdicts: u64,
}

/// The budget as the GameController last announced it.
#[derive(Clone, Copy, Debug)]
struct Budget {
    /// Messages the team may still send.
    remaining: u16,
    /// Seconds of play left in the game (this half and, in the first, the second).
    time_left_s: f64,
    /// Robots of the team that share it.
    players: u8,
}

/// One robot's match mode.
#[derive(Debug)]
pub struct MatchMode {
    params: MatchParams,
    player: u8,
    sealer: PartSealer,
    opener: PartOpener,
    crosscheck: CrossCheck,
    budget: Option<Budget>,
    /// Messages this robot may send now (a token bucket refilled at its share
    /// of the remaining budget over the remaining time).
    tokens: f64,
    refilled_s: Option<f64>,
    last_sent_s: f64,
    last_ball: Option<[f32; 2]>,
    /// Something happened since the last part that teammates should hear.
    news: Option<Reason>,
    flipped: bool,
    /// A teammate is unsure and would use this robot's ball.
    help_asked: bool,
    counters: MatchCounters,
}

/// At most this many messages saved up.
const BURST: f64 = 3.0;

impl MatchMode {
    pub fn new(team: u8, player: u8, params: MatchParams) -> Self {
        Self {
            sealer: PartSealer::new(team, params.key),
            opener: PartOpener::new(team, player, params.key, params.max_skew_ms),
            crosscheck: CrossCheck::new(&params.crosscheck),
            player,
            budget: None,
            tokens: 1.0,
            refilled_s: None,
            last_sent_s: f64::NEG_INFINITY,
            last_ball: None,
            news: Some(Reason::First),
            flipped: false,
            help_asked: false,
            counters: MatchCounters::default(),
            params,
        }
    }

    pub fn counters(&self) -> MatchCounters {
        let mut c = self.counters;
        c.parts = self.opener.counters();
        c
    }

    /// The GameController's control data: the team's remaining budget and the
    /// time left.
    pub fn control(&mut self, data: &ControlData, team: u8) {
        let Some(info) = data.team(team) else {
            return;
        };
        let half_left = f64::from(data.secs_remaining.max(0));
        let time_left_s = if data.first_half != 0 {
            half_left + self.params.half_s
        } else {
            half_left
        };
        self.budget = Some(Budget {
            remaining: info.message_budget,
            time_left_s,
            players: data.players_per_team.max(1),
        });
    }

    /// Something teammates should hear about.
    pub fn news(&mut self, reason: Reason) {
        if reason == Reason::Flip {
            self.flipped = true;
        }
        // The first reason stands until a part goes out.
        self.news.get_or_insert(reason);
    }

    /// This robot's own state at a frame (frame time `now_s`, ms `now_ms`): its
    /// status and ball go into its own cross-check.
    pub fn own(&mut self, status: RobotStatus, ball: Option<BallObservation>, now_ms: u64) {
        self.crosscheck.status(self.player, status);
        match ball {
            Some(b) => self.crosscheck.ball(self.player, b, now_ms, now_ms),
            None => self.crosscheck.remove_ball(self.player),
        }
    }

    /// A teammate's part, received at frame time `now_ms` with the robot's
    /// wall clock at `wall_ms`; the part if it was taken.
    pub fn receive(&mut self, bytes: &[u8], now_ms: u64, wall_ms: u64) -> Option<RoomPart> {
        let part = self.opener.open(bytes, wall_ms as u32).ok()?;
        let status = RobotStatus {
            pose: part.pose,
            confidence_current: part.confidence_current,
            confidence_mirrored: part.confidence_mirrored,
            fallen: part.fallen,
            penalised: part.penalised,
            pose_in_doubt: part.in_doubt,
            ..RobotStatus::default()
        };
        self.crosscheck.status(part.player, status);
        let unsure = part.flipped || part.confidence_current < self.params.crosscheck.min_confidence;
        if unsure && !part.fallen && !part.penalised {
            self.help_asked = true;
        }
        match part.ball_observation() {
            // A teammate that just flipped saw its ball from the other pose.
            Some(b) if !part.flipped => self.crosscheck.ball(part.player, b, now_ms, now_ms),
            _ => self.crosscheck.remove_ball(part.player),
        }
        Some(part)
    }

    /// This robot's verdict from its teammates' parts.
    pub fn verdict(&mut self, now_ms: u64) -> Verdict {
        self.counters.verdicts += 1;
        self.crosscheck.verdict(self.player, now_ms, false)
    }

    /// This robot's share of the team's remaining budget per second of the
    /// time left; `None` before the GameController announced a budget (then
    /// nothing is sent).
    fn rate(&self) -> Option<f64> {
        let b = self.budget?;
        let share = f64::from(b.remaining) / f64::from(b.players);
        Some(self.params.budget_margin * share / b.time_left_s.max(1.0))
    }

    /// The part to send now, if one is worth it and the budget allows:
    /// something new (a fall, a flip, a penalty, a disagreement, the ball far
    /// from the last sent) or a heartbeat; never two within `min_interval_s`,
    /// never beyond this robot's share of what is left.
    pub fn due(
        &mut self,
        part: RoomPart,
        now_s: f64,
    ) -> Option<([u8; protocol::team_part::PART_BYTES], Reason)> {
        let rate = self.rate();
        if let (Some(rate), Some(t)) = (rate, self.refilled_s) {
            self.tokens = (self.tokens + rate * (now_s - t).max(0.0)).min(BURST);
        }
        self.refilled_s = Some(now_s);
        let rate = rate?;
        if self.budget.is_some_and(|b| b.remaining == 0) || rate <= 0.0 {
            return None;
        }
        let ball_moved = match (part.ball, self.last_ball) {
            (Some((b, _)), Some(l)) => (b[0] - l[0]).hypot(b[1] - l[1]) >= self.params.ball_moved_m,
            (Some(_), None) => true,
            _ => false,
        };
        // Only a robot sure of its pose, seeing the ball, can help.
        let can_help = part.ball.is_some()
            && !part.fallen
            && part.confidence_current >= self.params.crosscheck.min_confidence
            && part.confidence_current > part.confidence_mirrored;
        if self.help_asked && !can_help {
            self.help_asked = false;
        }
        let reason = self.news.or(if self.help_asked {
            Some(Reason::Help)
        } else if ball_moved {
            Some(Reason::BallMoved)
        } else if now_s - self.last_sent_s >= self.params.heartbeat_s {
            Some(Reason::Heartbeat)
        } else {
            None
        })?;
        if now_s - self.last_sent_s < self.params.min_interval_s {
            return None;
        }
        if self.tokens < 1.0 {
            self.counters.held_back += 1;
            return None;
        }
        self.tokens -= 1.0;
        self.last_sent_s = now_s;
        self.last_ball = part.ball.map(|(b, _)| b);
        self.news = None;
        self.help_asked = false;
        let part = RoomPart {
            player: self.player,
            flipped: std::mem::take(&mut self.flipped),
            venue_model: self.params.venue_model,
            ..part
        };
        self.counters.sent += 1;
        Some((self.sealer.seal(&part), reason))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use protocol::Pose;

    const KEY: [u8; 32] = [9; 32];

    fn control(budget: u16, secs_remaining: i16, first_half: u8) -> ControlData {
        let mut data = ControlData::playing([5, 6]);
        data.teams[0].message_budget = budget;
        data.secs_remaining = secs_remaining;
        data.first_half = first_half;
        data
    }

    fn part(ball: Option<[f32; 2]>, wall_ms: u32) -> RoomPart {
        RoomPart {
            player: 2,
            fallen: false,
            penalised: false,
            flipped: false,
            in_doubt: false,
            pose: Pose {
                x: 1.0,
                y: 0.0,
                theta: 0.0,
            },
            confidence_current: 0.9,
            confidence_mirrored: 0.05,
            ball: ball.map(|b| (b, 0)),
            venue_model: 0,
            sent_ms: wall_ms,
        }
    }

    #[test]
    fn nothing_is_sent_before_the_gamecontroller_announces_a_budget() {
        let mut m = MatchMode::new(5, 2, MatchParams::new(KEY));
        assert_eq!(m.due(part(Some([2.0, 1.0]), 0), 0.0), None);
        m.control(&control(1200, 600, 1), 5);
        assert!(m.due(part(Some([2.0, 1.0]), 100), 0.1).is_some());
    }

    #[test]
    fn a_robot_spends_no_more_than_its_share_of_the_budget_over_a_game_however_busy() {
        let mut m = MatchMode::new(5, 2, MatchParams::new(KEY));
        // A ball jumping 3 m every frame at 30 Hz for a whole game: news all the time.
        let mut sent = 0u32;
        let mut budget = 1200u16;
        for frame in 0..(1200 * 30) {
            let t = f64::from(frame) / 30.0;
            if frame % 15 == 0 {
                let (half_left, first) = if t < 600.0 {
                    (600.0 - t, 1)
                } else {
                    (1200.0 - t, 0)
                };
                m.control(&control(budget, half_left as i16, first), 5);
            }
            let ball = if frame % 2 == 0 { [3.0, 1.0] } else { [-3.0, -1.0] };
            if m.due(part(Some(ball), frame), t).is_some() {
                sent += 1;
                // The four teammates spend as much.
                budget = budget.saturating_sub(5);
            }
        }
        assert!(sent <= 1200 / 5, "{sent} messages");
        assert!(sent >= 150, "{sent} messages: the budget should be used");
        assert!(m.counters().held_back > 0);
    }

    #[test]
    fn a_teammates_part_feeds_the_cross_check_and_a_forged_one_does_not() {
        let mut me = MatchMode::new(5, 1, MatchParams::new(KEY));
        let sealer = PartSealer::new(5, KEY);
        let forger = PartSealer::new(5, [1; 32]);
        // This robot sees the ball at (-2.5, -1): its teammates see it at (2.5, 1).
        me.own(
            RobotStatus {
                confidence_current: 0.7,
                confidence_mirrored: 0.3,
                ..RobotStatus::default()
            },
            Some(BallObservation {
                relative: [1.0, 0.0],
                field: [-2.5, -1.0],
                age_ms: 0,
                confidence: 1.0,
            }),
            10_000,
        );
        let forged = forger.seal(&RoomPart {
            player: 3,
            ..part(Some([2.5, 1.0]), 1_000)
        });
        assert!(me.receive(&forged, 10_000, 1_000).is_none());
        for (p, wall) in [(2, 1_000), (3, 1_010)] {
            let bytes = sealer.seal(&RoomPart {
                player: p,
                ..part(Some([2.5 + f32::from(p) * 0.1, 1.0]), wall)
            });
            assert!(me.receive(&bytes, 10_000, 1_020).is_some());
        }
        let v = me.verdict(10_500);
        assert_eq!(v.ball, protocol::BallCheck::Mirrored);
        assert!(v.mirrored_support >= 0.8);
        let c = me.counters();
        assert_eq!((c.parts.opened, c.parts.forged), (2, 1));
        // Teammates' balls age out.
        assert_eq!(me.verdict(20_000).ball, protocol::BallCheck::Unknown);
    }

    #[test]
    fn a_venue_model_is_taken_only_with_a_provenance_of_this_team_and_no_mirrored_contributor() {
        use crate::model::{BackgroundModel, TileStats};
        use protocol::provenance::{provenance_path, Provenance};
        use std::collections::BTreeSet;
        let dir = std::env::temp_dir().join(format!("ra-venue-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let geometry = crate::tiles::TileParams::default();
        let mut model = BackgroundModel::new(&geometry);
        model.set_tile(
            3,
            TileStats {
                count: 10,
                ..TileStats::default()
            },
        );
        let path = dir.join("venue.rawm");
        model.save(&path).unwrap();
        let write =
            |p: &Provenance| std::fs::write(provenance_path(&path), toml::to_string(p).unwrap()).unwrap();
        let err = |team| {
            load_venue_model(&path, team, None, &geometry)
                .unwrap_err()
                .to_string()
        };
        assert!(err(5).contains("no usable provenance"), "{}", err(5));
        write(&Provenance::of(
            5,
            &BTreeSet::from([1, 2]),
            &BTreeSet::new(),
            None,
        ));
        let venue = load_venue_model(&path, 5, None, &geometry).unwrap();
        assert_eq!(venue.model.known_tiles(), 1);
        assert_eq!(
            venue.identity,
            protocol::team_part::model_identity(&std::fs::read(&path).unwrap())
        );
        assert!(err(6).contains("not trusted"), "{}", err(6));
        write(&Provenance::of(
            5,
            &BTreeSet::from([1, 2]),
            &BTreeSet::from([2]),
            None,
        ));
        assert!(err(5).contains("found mirrored"), "{}", err(5));
        write(&Provenance::of(5, &BTreeSet::new(), &BTreeSet::new(), None));
        assert!(err(5).contains("no contributor"), "{}", err(5));
        // The agent starts with it and does not ask for a model.
        write(&Provenance::of(5, &BTreeSet::from([1]), &BTreeSet::new(), None));
        let config = crate::agent::AgentConfig {
            venue_model: Some(load_venue_model(&path, 5, None, &geometry).unwrap()),
            ..crate::agent::AgentConfig::new(5, 2, crate::params::RoomAwarenessParams::default())
        };
        let mut agent = crate::agent::Agent::new(config);
        assert_eq!(agent.room_awareness().model().known_tiles(), 1);
        assert_eq!(agent.handle(crate::agent::Event::Start), vec![]);
        std::fs::remove_dir_all(dir).ok();
    }

    #[test]
    fn a_sure_robot_answers_an_unsure_teammate_with_its_ball_and_an_unsure_one_does_not() {
        let sealer = PartSealer::new(5, KEY);
        let unsure = sealer.seal(&RoomPart {
            player: 3,
            confidence_current: 0.2,
            confidence_mirrored: 0.3,
            ..part(None, 1_000)
        });
        for (confidence, answers) in [(0.9, true), (0.3, false)] {
            let mut m = MatchMode::new(5, 2, MatchParams::new(KEY));
            m.control(&control(1200, 600, 0), 5);
            let mine = |c: f32| RoomPart {
                confidence_current: c,
                ..part(Some([2.0, 1.0]), 1_000)
            };
            // Its first part; then nothing new for a while.
            assert_eq!(m.due(mine(confidence), 0.0).map(|(_, r)| r), Some(Reason::First));
            assert_eq!(m.due(mine(confidence), 2.0), None);
            assert!(m.receive(&unsure, 2_000, 1_000).is_some());
            // Its share of the budget allows one more after 2.8 s.
            let reason = m.due(mine(confidence), 4.0).map(|(_, r)| r);
            assert_eq!(reason == Some(Reason::Help), answers, "{confidence}: {reason:?}");
        }
    }
}

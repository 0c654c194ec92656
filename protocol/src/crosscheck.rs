//! The team ball and each robot's cross-check, in the spirit of what SPL teams use
//! (see `../shared/reference/`): a robot's ball is compared with the ball of its
//! teammates that are confident in their pose, and with that ball mirrored through
//! the centre spot. About 1 m agreement, balls near the centre ignored (they look
//! the same from both sides), at least two teammates. A plain struct without I/O:
//! the team server runs it on its robots' statuses, and in match mode every robot
//! agent runs it on its teammates' team-message parts.

use std::collections::{BTreeMap, VecDeque};

use crate::{BallCheck, BallObservation, RobotStatus, TeamBall, Verdict};
use serde::{Deserialize, Serialize};

/// Cross-check parameters.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct CrossCheckParams {
    /// Balls within this distance agree, metres.
    pub agreement_m: f32,
    /// A team ball nearer the centre spot than this says nothing, metres: a
    /// ball and its mirror image lie twice this apart, and the agreement
    /// circles around them must not touch (B-Human's 2014 side confidence
    /// ignores balls within 1.2 m of the centre, rUNSWift within 1.3 m).
    pub min_centre_distance_m: f32,
    /// Teammates needed for a team ball.
    pub min_supporters: usize,
    /// Balls older than this are not used, milliseconds.
    pub max_ball_age_ms: u64,
    /// A robot's ball counts for the team ball only while its confidence in its
    /// pose is at least this.
    pub min_confidence: f32,
    /// A verdict says a robot is mirrored only on the balls of teammates whose
    /// own pose is not in doubt ([`RobotStatus::pose_in_doubt`]): a substitute
    /// put down mirrored, or a robot that just flipped on its own, may be the
    /// mirror image however sure its room is, and two of them would outvote
    /// the rest. Their balls still confirm a robot that sees the ball where
    /// they do, and the team ball shared for play takes every reliable robot.
    pub witnesses_confirmed: bool,
}

impl Default for CrossCheckParams {
    fn default() -> Self {
        Self {
            agreement_m: 1.0,
            min_centre_distance_m: 1.2,
            min_supporters: 2,
            max_ball_age_ms: 2000,
            min_confidence: 0.6,
            witnesses_confirmed: true,
        }
    }
}

impl CrossCheckParams {
    /// Checks the parameters: positive finite distances, a ball and its
    /// mirror image told apart beyond [`Self::min_centre_distance_m`] (it must
    /// exceed [`Self::agreement_m`], or a ball near the centre would agree
    /// with both), a confidence in [0, 1], at least one supporter.
    pub fn validate(&self) -> Result<(), room_awareness::ParamError> {
        let bad = |msg: String| Err(room_awareness::ParamError::Invalid(format!("crosscheck: {msg}")));
        if !(self.agreement_m.is_finite() && self.agreement_m > 0.0) {
            return bad(format!("agreement_m {} must be positive", self.agreement_m));
        }
        if !(self.min_centre_distance_m.is_finite() && self.min_centre_distance_m > self.agreement_m) {
            return bad(format!(
                "min_centre_distance_m {} must exceed agreement_m {}: nearer the centre a ball would agree with its own mirror image",
                self.min_centre_distance_m, self.agreement_m
            ));
        }
        if self.min_supporters == 0 {
            return bad("min_supporters must be at least 1".to_string());
        }
        if !(0.0..=1.0).contains(&self.min_confidence) {
            return bad(format!(
                "min_confidence {} must lie in [0, 1]",
                self.min_confidence
            ));
        }
        Ok(())
    }
}

#[derive(Clone, Copy, Debug)]
struct Seen {
    ball: BallObservation,
    /// Server time when received, milliseconds.
    at_ms: u64,
    /// The robot's time when it sent it.
    sent_ms: u64,
}

impl Seen {
    /// Server time when the robot saw it: received, less its age.
    fn seen_ms(&self) -> u64 {
        self.at_ms.saturating_sub(u64::from(self.ball.age_ms))
    }
}

/// Most balls kept per robot: what it sent within [`CrossCheckParams::max_ball_age_ms`],
/// at most this many however often it sends.
const MAX_BALLS_KEPT: usize = 16;

/// Latest statuses of a team's robots and their balls of the last
/// [`CrossCheckParams::max_ball_age_ms`].
#[derive(Clone, Debug, Default)]
pub struct CrossCheck {
    params: CrossCheckParams,
    statuses: BTreeMap<u8, RobotStatus>,
    /// Each robot's balls, oldest first, the latest last: a robot is judged
    /// on its latest ball against its teammates' balls seen nearest the same
    /// time (a ball moves; see [`CrossCheck::verdict`]).
    balls: BTreeMap<u8, VecDeque<Seen>>,
}

/// A robot's ball on the field: player, position in metres.
type PlayerBall = (u8, [f32; 2]);

fn dist(a: [f32; 2], b: [f32; 2]) -> f32 {
    (a[0] - b[0]).hypot(a[1] - b[1])
}

impl CrossCheck {
    pub fn new(params: &CrossCheckParams) -> Self {
        Self {
            params: params.clone(),
            ..Self::default()
        }
    }

    /// A robot's status. A robot whose pose comes into doubt (a fall, a
    /// penalty, a reset, a flip) keeps only its latest ball: those it saw
    /// before may lie in the frame of a pose it left.
    pub fn status(&mut self, player: u8, status: RobotStatus) {
        let was_in_doubt = self.statuses.get(&player).is_some_and(|s| s.pose_in_doubt);
        if status.pose_in_doubt && !was_in_doubt {
            if let Some(kept) = self.balls.get_mut(&player) {
                let keep = kept.len().saturating_sub(1);
                kept.drain(..keep);
            }
        }
        self.statuses.insert(player, status);
    }

    pub fn latest_status(&self, player: u8) -> Option<&RobotStatus> {
        self.statuses.get(&player)
    }

    /// A robot's ball, received at `now_ms` (server time), sent at `sent_ms` (the
    /// robot's time).
    pub fn ball(&mut self, player: u8, ball: BallObservation, now_ms: u64, sent_ms: u64) {
        let max_age = self.params.max_ball_age_ms;
        let kept = self.balls.entry(player).or_default();
        kept.retain(|s| now_ms.saturating_sub(s.seen_ms()) <= max_age);
        while kept.len() >= MAX_BALLS_KEPT {
            kept.pop_front();
        }
        kept.push_back(Seen {
            ball,
            at_ms: now_ms,
            sent_ms,
        });
    }

    /// Forgets a robot's ball (it sees none, or saw it from a pose it left).
    pub fn remove_ball(&mut self, player: u8) {
        self.balls.remove(&player);
    }

    /// Forgets a robot that left.
    pub fn remove(&mut self, player: u8) {
        self.statuses.remove(&player);
        self.balls.remove(&player);
    }

    fn reliable(&self, player: u8) -> bool {
        self.statuses.get(&player).is_some_and(|s| {
            s.confidence_current >= self.params.min_confidence
                && s.confidence_current > s.confidence_mirrored
                && !s.fallen
                && !s.penalised
        })
    }

    /// The robot's pose is not in doubt (see [`CrossCheckParams::witnesses_confirmed`]).
    fn confirmed(&self, player: u8) -> bool {
        self.statuses.get(&player).is_some_and(|s| !s.pose_in_doubt)
    }

    fn is_fresh(&self, s: &Seen, now_ms: u64) -> bool {
        now_ms.saturating_sub(s.seen_ms()) <= self.params.max_ball_age_ms
    }

    /// Each robot's latest ball, if it is fresh at `now_ms`.
    fn fresh(&self, now_ms: u64) -> impl Iterator<Item = PlayerBall> + '_ {
        self.balls.iter().filter_map(move |(&p, kept)| {
            let s = kept.back()?;
            self.is_fresh(s, now_ms).then_some((p, s.ball.field))
        })
    }

    /// Each robot's fresh ball at `now_ms` seen nearest `seen_ms` (server time).
    fn fresh_near(&self, now_ms: u64, seen_ms: u64) -> impl Iterator<Item = PlayerBall> + '_ {
        self.balls.iter().filter_map(move |(&p, kept)| {
            kept.iter()
                .filter(|s| self.is_fresh(s, now_ms))
                .min_by_key(|s| s.seen_ms().abs_diff(seen_ms))
                .map(|s| (p, s.ball.field))
        })
    }

    /// The team ball from the reliable robots other than `except`: the mean of the
    /// largest group of balls within `agreement_m` of one another's median.
    pub fn team_ball(&self, now_ms: u64, except: Option<u8>) -> Option<TeamBall> {
        let balls: Vec<_> = self.fresh(now_ms).collect();
        self.team_ball_of(&balls, except, false)
    }

    /// [`Self::team_ball`] of the robots' `balls`, with `confirmed_only`
    /// from the robots whose pose is not in doubt.
    fn team_ball_of(
        &self,
        balls: &[PlayerBall],
        except: Option<u8>,
        confirmed_only: bool,
    ) -> Option<TeamBall> {
        let balls: Vec<[f32; 2]> = balls
            .iter()
            .copied()
            .filter(|(p, _)| Some(*p) != except && self.reliable(*p))
            .filter(|(p, _)| !confirmed_only || self.confirmed(*p))
            .map(|(_, b)| b)
            .collect();
        if balls.len() < self.params.min_supporters {
            return None;
        }
        // The ball with the most others near it, then the mean of that group.
        let (centre, _) = balls
            .iter()
            .map(|b| {
                (
                    *b,
                    balls
                        .iter()
                        .filter(|o| dist(**o, *b) <= self.params.agreement_m)
                        .count(),
                )
            })
            .max_by_key(|(_, n)| *n)?;
        let group: Vec<[f32; 2]> = balls
            .iter()
            .copied()
            .filter(|o| dist(*o, centre) <= self.params.agreement_m)
            .collect();
        if group.len() < self.params.min_supporters {
            return None;
        }
        let n = group.len() as f32;
        let field = [
            group.iter().map(|b| b[0]).sum::<f32>() / n,
            group.iter().map(|b| b[1]).sum::<f32>() / n,
        ];
        Some(TeamBall {
            field,
            supporters: group.len().min(255) as u8,
        })
    }

    /// Robot `player`'s ball, if it is fresh at `now_ms`.
    pub fn fresh_ball(&self, player: u8, now_ms: u64) -> Option<[f32; 2]> {
        self.fresh(now_ms).find(|(p, _)| *p == player).map(|(_, b)| b)
    }

    /// The team ball robot `player`'s latest ball is judged against: its
    /// reliable teammates' balls seen nearest the time it saw its own. A robot
    /// that has not seen the ball for a while is judged on where its teammates
    /// saw it then, not where a kick has taken it since (a ball seen at the
    /// centre spot 1.3 s before its teammates' balls 1.24 m out was once
    /// called their ball mirrored, `docs/challenge.md`, thirty-first session).
    /// `None` without a fresh ball of `player` or enough supporters.
    pub fn team_ball_judged(&self, player: u8, now_ms: u64) -> Option<TeamBall> {
        let (_, balls) = self.judged_balls(player, now_ms)?;
        self.team_ball_of(&balls, Some(player), false)
    }

    /// Robot `player`'s latest ball, if fresh, and every robot's fresh ball
    /// seen nearest the time it saw it.
    fn judged_balls(&self, player: u8, now_ms: u64) -> Option<([f32; 2], Vec<PlayerBall>)> {
        let own = self
            .balls
            .get(&player)?
            .back()
            .filter(|s| self.is_fresh(s, now_ms))?;
        Some((own.ball.field, self.fresh_near(now_ms, own.seen_ms()).collect()))
    }

    /// The verdict on one robot: its ball against its teammates' ball seen
    /// nearest the time it saw it ([`Self::team_ball_judged`] for the latest),
    /// on the robot's latest ball that tells (agrees, is mirrored or
    /// disagrees) of those of the last `max_ball_age_ms`, from the latest
    /// back: a ball now near the centre spot says nothing, one seen a second
    /// before farther out may. [`Verdict::ball_time_ms`] names the ball
    /// judged. A ball that agrees with the reliable teammates' confirms the robot's
    /// pose; one that is their ball mirrored says "mirrored" only if the
    /// teammates whose poses are not in doubt say so too
    /// ([`CrossCheckParams::witnesses_confirmed`]).
    pub fn verdict(&self, player: u8, now_ms: u64, model_mirrored: bool) -> Verdict {
        let check = |own: [f32; 2], balls: &[PlayerBall], confirmed_only: bool| match self.team_ball_of(
            balls,
            Some(player),
            confirmed_only,
        ) {
            Some(team) if dist(team.field, [0.0, 0.0]) >= self.params.min_centre_distance_m => {
                let mirrored = [-team.field[0], -team.field[1]];
                if dist(own, team.field) <= self.params.agreement_m {
                    BallCheck::Agrees
                } else if dist(own, mirrored) <= self.params.agreement_m {
                    BallCheck::Mirrored
                } else {
                    BallCheck::Disagrees
                }
            }
            _ => BallCheck::Unknown,
        };
        let kept = self.balls.get(&player);
        let latest_ms = kept.and_then(VecDeque::back).map_or(0, |s| s.sent_ms);
        let mut judged = (BallCheck::Unknown, latest_ms);
        for s in kept
            .into_iter()
            .flatten()
            .rev()
            .filter(|s| self.is_fresh(s, now_ms))
        {
            let balls: Vec<_> = self.fresh_near(now_ms, s.seen_ms()).collect();
            let b = match check(s.ball.field, &balls, false) {
                BallCheck::Mirrored if self.params.witnesses_confirmed => check(s.ball.field, &balls, true),
                b => b,
            };
            if b != BallCheck::Unknown {
                judged = (b, s.sent_ms);
                break;
            }
        }
        let (ball, ball_time_ms) = judged;
        let mirrored_support = match (ball, model_mirrored) {
            (BallCheck::Mirrored, true) => 0.95,
            (BallCheck::Mirrored, false) => 0.8,
            (_, true) => 0.5,
            _ => 0.0,
        };
        Verdict {
            player,
            ball,
            model_mirrored,
            mirrored_support,
            ball_time_ms,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sure() -> RobotStatus {
        RobotStatus {
            confidence_current: 0.9,
            confidence_mirrored: 0.05,
            spread: 0.1,
            ..RobotStatus::default()
        }
    }

    fn ball(x: f32, y: f32) -> BallObservation {
        BallObservation {
            relative: [1.0, 0.0],
            field: [x, y],
            age_ms: 0,
            confidence: 0.9,
        }
    }

    fn team(balls: &[(u8, [f32; 2])]) -> CrossCheck {
        let mut c = CrossCheck::new(&CrossCheckParams::default());
        for &(p, [x, y]) in balls {
            c.status(p, sure());
            c.ball(p, ball(x, y), 1000, 1000);
        }
        c
    }

    #[test]
    fn a_robot_whose_ball_is_the_mirrored_team_ball_is_mirrored() {
        let c = team(&[(1, [2.5, 1.0]), (2, [2.7, 1.1]), (3, [-2.6, -1.0])]);
        assert_eq!(c.verdict(3, 1500, false).ball, BallCheck::Mirrored);
        assert!(c.verdict(3, 1500, false).mirrored_support > 0.5);
        assert_eq!(
            c.verdict(1, 1500, false).ball,
            BallCheck::Unknown,
            "one reliable teammate left is too few"
        );
        let c = team(&[
            (1, [2.5, 1.0]),
            (2, [2.7, 1.1]),
            (4, [2.4, 0.8]),
            (3, [-2.6, -1.0]),
        ]);
        assert_eq!(c.verdict(1, 1500, false).ball, BallCheck::Agrees);
    }

    #[test]
    fn a_ball_near_the_centre_or_an_old_ball_says_nothing() {
        let c = team(&[(1, [0.5, 0.2]), (2, [0.6, 0.1]), (3, [-0.5, -0.2])]);
        assert_eq!(c.verdict(3, 1500, false).ball, BallCheck::Unknown);
        let c = team(&[(1, [2.5, 1.0]), (2, [2.7, 1.1]), (3, [-2.6, -1.0])]);
        assert_eq!(c.verdict(3, 10_000, false).ball, BallCheck::Unknown);
    }

    #[test]
    fn a_ball_beyond_one_and_a_fifth_metres_from_the_centre_tells_the_mirror_and_one_nearer_does_not() {
        // 1.3 m out: the ball and its mirror image lie 2.6 m apart, so the
        // 1 m agreement around each leaves 0.6 m between them.
        let c = team(&[(1, [1.25, 0.35]), (2, [1.2, 0.45]), (3, [-1.3, -0.3])]);
        assert_eq!(c.verdict(3, 1500, false).ball, BallCheck::Mirrored);
        assert_eq!(
            c.verdict(1, 1500, false).ball,
            BallCheck::Unknown,
            "the two teammates left disagree"
        );
        // 1.1 m out: 2.2 m apart, too near to tell.
        let c = team(&[(1, [1.05, 0.3]), (2, [1.0, 0.4]), (3, [-1.1, -0.3])]);
        assert_eq!(c.verdict(3, 1500, false).ball, BallCheck::Unknown);
    }

    #[test]
    fn a_robot_is_judged_against_where_its_teammates_saw_the_ball_when_it_last_saw_it() {
        // Robot 3 last saw the ball near the centre spot at 1 s; robots 1 and
        // 2 saw it there too, then 1.3 s later out where a kick took it.
        let mut c = team(&[(1, [0.2, 0.0]), (2, [0.25, 0.05]), (3, [-0.4, -0.1])]);
        c.ball(1, ball(1.3, 0.2), 2300, 2300);
        c.ball(2, ball(1.35, 0.25), 2300, 2300);
        // Against their latest balls robot 3's would be their ball mirrored.
        let latest = c.team_ball(2500, Some(3)).unwrap();
        assert!(dist(latest.field, [1.325, 0.225]) < 1e-5);
        assert!(dist([-0.4, -0.1], [-latest.field[0], -latest.field[1]]) <= 1.0);
        let judged = c.team_ball_judged(3, 2500).unwrap();
        assert!(dist(judged.field, [0.225, 0.025]) < 1e-5, "{judged:?}");
        assert_eq!(
            c.verdict(3, 2500, false).ball,
            BallCheck::Unknown,
            "at the time it saw it the ball was at the centre spot"
        );
        // A ball that stays put is still judged, however old the robot's sighting.
        let mut c = CrossCheck::new(&CrossCheckParams::default());
        for p in [1, 2, 3] {
            c.status(p, sure());
        }
        c.ball(3, ball(-2.5, -1.0), 1000, 1000);
        for at in [1000, 1500, 2000] {
            c.ball(1, ball(2.5, 1.0), at, at);
        }
        c.ball(2, ball(2.6, 1.1), 2300, 2300);
        assert_eq!(c.verdict(3, 2500, false).ball, BallCheck::Mirrored);
        // A fresh sighting is judged against the latest balls.
        c.ball(3, ball(2.4, 0.9), 2400, 2400);
        assert_eq!(c.verdict(3, 2500, false).ball, BallCheck::Agrees);
        // A teammate whose pose comes into doubt keeps only its latest ball.
        c.status(
            1,
            RobotStatus {
                pose_in_doubt: true,
                ..sure()
            },
        );
        assert_eq!(c.balls[&1].len(), 1);
        assert_eq!(c.fresh_ball(1, 2500), Some([2.5, 1.0]));
    }

    #[test]
    fn a_robot_whose_latest_ball_cannot_tell_is_judged_on_an_earlier_one_that_can() {
        // Robot 3 saw the ball 1.5 m out at 1 s, mirrored, and then near the
        // centre spot at 2 s, where its teammates saw it too.
        let mut c = team(&[(1, [1.5, 0.3]), (2, [1.6, 0.2]), (3, [-1.5, -0.3])]);
        c.ball(1, ball(0.3, 0.1), 2000, 2000);
        c.ball(2, ball(0.2, 0.0), 2000, 2000);
        c.ball(3, ball(-0.25, -0.05), 2000, 2000);
        let v = c.verdict(3, 2100, false);
        assert_eq!(v.ball, BallCheck::Mirrored);
        assert_eq!(v.ball_time_ms, 1000, "the verdict names the ball it judged");
        // Its latest ball decides when it can tell.
        c.ball(1, ball(1.4, 0.3), 2200, 2200);
        c.ball(2, ball(1.5, 0.2), 2200, 2200);
        c.ball(3, ball(1.45, 0.25), 2200, 2200);
        let v = c.verdict(3, 2300, false);
        assert_eq!((v.ball, v.ball_time_ms), (BallCheck::Agrees, 2200));
    }

    #[test]
    fn a_robot_sending_balls_without_pause_is_kept_to_a_bounded_few() {
        let mut c = CrossCheck::new(&CrossCheckParams::default());
        c.status(1, sure());
        for i in 0..1000u64 {
            c.ball(1, ball(2.5, 1.0), 1000 + i, 1000 + i);
        }
        assert_eq!(c.balls[&1].len(), MAX_BALLS_KEPT);
        // Balls older than the age limit are let go as new ones come.
        c.ball(1, ball(2.5, 1.0), 10_000, 10_000);
        assert_eq!(c.balls[&1].len(), 1);
        assert_eq!(c.fresh_ball(1, 10_500), Some([2.5, 1.0]));
    }

    #[test]
    fn parameters_that_would_let_a_ball_agree_with_its_own_mirror_image_are_refused() {
        assert!(CrossCheckParams::default().validate().is_ok());
        let near = CrossCheckParams {
            agreement_m: 1.5,
            ..CrossCheckParams::default()
        };
        let e = near.validate().unwrap_err().to_string();
        assert!(
            e.contains("min_centre_distance_m") && e.contains("agreement_m"),
            "{e}"
        );
        for bad in [
            CrossCheckParams {
                agreement_m: f32::NAN,
                ..CrossCheckParams::default()
            },
            CrossCheckParams {
                min_supporters: 0,
                ..CrossCheckParams::default()
            },
            CrossCheckParams {
                min_confidence: 1.5,
                ..CrossCheckParams::default()
            },
        ] {
            assert!(bad.validate().is_err(), "{bad:?}");
        }
    }

    #[test]
    fn the_team_ball_ignores_an_outlier_and_unsure_robots() {
        let mut c = team(&[(1, [2.5, 1.0]), (2, [2.7, 1.1]), (3, [-2.6, -1.0])]);
        let b = c.team_ball(1000, None).unwrap();
        assert_eq!(b.supporters, 2);
        assert!((b.field[0] - 2.6).abs() < 1e-5);
        c.status(
            2,
            RobotStatus {
                confidence_current: 0.2,
                ..sure()
            },
        );
        assert_eq!(c.team_ball(1000, None), None);
    }

    #[test]
    fn two_teammates_in_doubt_do_not_call_a_third_mirrored_but_still_confirm_it_and_share_their_ball() {
        // A substitute put down mirrored and a robot that just flipped wrongly,
        // both sure of their rooms, see the ball where robot 1 sees it turned.
        let mut c = team(&[(1, [2.5, 1.0]), (2, [-2.6, -1.1]), (3, [-2.4, -0.9])]);
        assert_eq!(
            c.verdict(1, 1500, false).ball,
            BallCheck::Mirrored,
            "while their poses are not in doubt they outvote it"
        );
        for p in [2, 3] {
            c.status(
                p,
                RobotStatus {
                    pose_in_doubt: true,
                    ..sure()
                },
            );
        }
        let v = c.verdict(1, 1500, false);
        assert_eq!(v.ball, BallCheck::Unknown);
        assert_eq!(v.mirrored_support, 0.0);
        assert_eq!(
            c.team_ball(1000, None).map(|b| b.supporters),
            Some(2),
            "the ball shared for play still takes them"
        );
        // Their ball still confirms a robot that sees it where they do.
        c.ball(1, ball(-2.5, -1.0), 1000, 1000);
        assert_eq!(c.verdict(1, 1500, false).ball, BallCheck::Agrees);
        // Robots (player, ball x, pose in doubt); the ball at (x, x / 2.5).
        let robots = |witnesses_confirmed, robots: &[(u8, f32, bool)]| {
            let mut c = CrossCheck::new(&CrossCheckParams {
                witnesses_confirmed,
                ..CrossCheckParams::default()
            });
            for &(p, x, doubt) in robots {
                c.status(
                    p,
                    RobotStatus {
                        pose_in_doubt: doubt,
                        ..sure()
                    },
                );
                c.ball(p, ball(x, x / 2.5), 1000, 1000);
            }
            c
        };
        let off = robots(false, &[(1, 2.5, false), (2, -2.6, true), (3, -2.4, true)]);
        assert_eq!(
            off.verdict(1, 1500, false).ball,
            BallCheck::Mirrored,
            "the option off"
        );
        let one_sure = robots(true, &[(1, -2.5, true), (2, 2.6, false), (3, 2.4, false)]);
        assert_eq!(
            one_sure.verdict(1, 1500, false).ball,
            BallCheck::Mirrored,
            "a robot in doubt is still judged by teammates sure of their poses"
        );
    }
}

//! `sim_team challenge`: conditions like a real game, where a better method
//! scores better. Every trial is a five-against-five game in a hall: team 0's
//! robots run the method under test, team 1's play without room awareness.
//! The robots learn (standing at their kick-off positions for the warm-up,
//! their heads scanning, as in the set-up; or in play), then play with their
//! heads on the ball ([`crate::world::HeadMode::OnBall`]), falls and penalties
//! happening to everybody but the robot under test; at a random time that
//! robot meets a mirrored event ([`EventKind`]). Measured: the time from the
//! event until its pose is correct for good, every wrong flip of team 0's
//! robots over the whole trial, and the robot time simulated.
//!
//! The room awareness gets what a robot's software would give it and nothing
//! else (the frames of [`crate::world::SensorFrame`]): not the event, not the
//! lighting, not its camera's response.
//!
//! Conditions ([`Condition`]):
//! 1. heads on the ball (the base of all others);
//! 2. learned in play: no set-up; the model is learned in the first minutes of
//!    play, and the robot under test is then put down mirrored in the other
//!    half, on the other side, from its own position;
//! 3. another day: after the learning the hall's lighting changes
//!    ([`ChallengeSettings::other_day`]);
//! 4. another robot's camera: every robot's camera responds differently, and
//!    at the event the robot under test's camera is another's (a model learned
//!    by one camera used with another);
//! 5. a crowded hall: people along the border, referees on the touchlines,
//!    neighbouring fields with their robots and goals;
//! 6. near-symmetric halls ([`crate::venue::Venue::near_symmetric`]) by a
//!    likeness from 0 to 1.
//!
//! A run is split by trial index: [`Shard`] `I/N` runs the trials whose index
//! modulo N is I − 1, every trial seeded by its index alone, so the shards'
//! outcomes together are the single run's, and [`merge`] makes the same rows.
//! Two runs of the same trials (two builds, two configurations) are compared
//! trial against trial by [`compare::compare`].

pub mod compare;
pub mod intervals;
mod trial;

use std::collections::BTreeMap;

use serde::{Deserialize, Serialize};

use crate::experiment::{percentile, Method};
use crate::world::{CameraResponse, WorldParams};

pub use trial::run_trial;

/// The conditions.
#[derive(
    Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize, Deserialize, clap::ValueEnum,
)]
#[serde(rename_all = "kebab-case")]
pub enum Condition {
    /// Heads on the ball, a mirrored event at a random time in play.
    HeadsOnBall,
    /// The model learned in the first minutes of play; the event far from there.
    LearnedInPlay,
    /// Learned under one lighting, used under another.
    AnotherDay,
    /// Cameras that respond differently; the robot under test with another's.
    AnotherCamera,
    /// People along the border, referees, neighbouring fields.
    Crowded,
    /// Halls whose two ends are alike by a likeness from 0 to 1.
    NearSymmetric,
}

impl Condition {
    pub const ALL: [Condition; 6] = [
        Condition::HeadsOnBall,
        Condition::LearnedInPlay,
        Condition::AnotherDay,
        Condition::AnotherCamera,
        Condition::Crowded,
        Condition::NearSymmetric,
    ];

    pub fn name(self) -> &'static str {
        match self {
            Condition::HeadsOnBall => "heads-on-ball",
            Condition::LearnedInPlay => "learned-in-play",
            Condition::AnotherDay => "another-day",
            Condition::AnotherCamera => "another-camera",
            Condition::Crowded => "crowded",
            Condition::NearSymmetric => "near-symmetric",
        }
    }
}

/// What happens to the robot under test.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum EventKind {
    /// It falls and gets up turned round (by 2.4 to π rad): its
    /// self-localization keeps the old heading.
    Fall,
    /// Its self-localization jumps to the mirrored pose (its software knows
    /// it was reset, not where to).
    LostPose,
    /// It leaves the field for 5 s and comes back at a touchline of its own
    /// half put down mirrored (a substitute's bad start).
    Substitute,
    /// It is put down mirrored in the other half on the other side from its
    /// position (condition 2).
    PlacedFar,
}

impl EventKind {
    /// The name the JSON gives it.
    pub fn name(self) -> &'static str {
        match self {
            Self::Fall => "fall",
            Self::LostPose => "lost-pose",
            Self::Substitute => "substitute",
            Self::PlacedFar => "placed-far",
        }
    }
}

/// Settings of a challenge run.
#[derive(Clone, Debug)]
pub struct ChallengeSettings {
    /// Standing at the kick-off positions before play, heads scanning, seconds.
    pub warm_up_s: f64,
    /// Condition 2: play before the event, learning, seconds.
    pub learn_in_play_s: f64,
    /// The event comes this long into play (uniform), seconds.
    pub event_after_s: [f64; 2],
    /// Longest time measured after the event, seconds.
    pub limit_s: f64,
    /// How long the pose must stay correct to count, seconds.
    pub settle_s: f64,
    /// After the pose has counted as correct, the trial goes on this long,
    /// its wrong signals counted as any others, seconds (0: it ends there).
    /// A game does not stop when a robot is set right: a room that flips the
    /// right pose 0.1 s after the settle ended went uncounted (another
    /// camera's trial 14, `docs/challenge.md`, thirty-second session).
    pub watch_after_s: f64,
    /// A pose within these is correct.
    pub correct_m: f64,
    pub correct_rad: f64,
    /// Seed of the halls: trial `i` plays in hall `seed + i % halls`.
    pub hall_seed: u64,
    pub halls: u64,
    /// Condition 3: the lighting of the test against the learning's: daylight
    /// through windows against lamps, with the camera's settings fixed as
    /// SPL teams fix them (brighter, bluer).
    pub other_day: CameraResponse,
    /// Condition 4: standard deviations of the cameras' gains and white
    /// balances.
    pub camera_spread: CameraResponse,
    /// Condition 5: people per metre of the field's outline.
    pub crowd_per_metre: f64,
    /// Falls per minute of the robots other than the one under test.
    pub falls_per_minute: f64,
    /// Active gaze: the robots' behaviour honours the glances their room
    /// awareness asks for, between its looks at the ball (without it, the room
    /// awareness's requests go unanswered, as on a robot whose behaviour
    /// ignores them).
    pub active_gaze: bool,
    /// Every trial's event; `None`: falls, lost poses and substitutes in turn
    /// (each with every robot under test), condition 2 its own.
    pub event: Option<EventKind>,
    /// `solo` and `team`: the room awareness's tiles lie on the hall's walls
    /// as a team measures them at set-up ([`crate::venue::Venue::measured_walls`],
    /// `[tiles] walls`), under the configuration layers; false: on the
    /// cylinder (`paper` always).
    pub measured_walls: bool,
    /// Room-awareness configuration layers (TOML text, origin) over the
    /// mode's own parameters.
    pub layers: Vec<(String, String)>,
    pub world: WorldParams,
}

impl Default for ChallengeSettings {
    fn default() -> Self {
        Self {
            warm_up_s: 20.0,
            learn_in_play_s: 120.0,
            event_after_s: [5.0, 40.0],
            limit_s: 60.0,
            settle_s: 3.0,
            watch_after_s: 0.0,
            correct_m: 0.5,
            correct_rad: 30f64.to_radians(),
            hall_seed: 1,
            halls: 10,
            other_day: CameraResponse {
                gain: 1.2,
                white_balance: [10.0, -8.0],
            },
            camera_spread: CameraResponse {
                gain: 0.08,
                white_balance: [5.0, 5.0],
            },
            crowd_per_metre: 2.5,
            falls_per_minute: 0.5,
            active_gaze: false,
            event: None,
            measured_walls: false,
            layers: Vec::new(),
            world: WorldParams {
                disturbances: crate::world::Disturbances::COMPETITION,
                ..WorldParams::default()
            },
        }
    }
}

/// What one trial gave.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ChallengeOutcome {
    /// The trial's index in its row.
    pub index: usize,
    pub event: EventKind,
    /// From the event (getting up, after a fall) until the pose is correct for
    /// good; `None`: not within the limit.
    pub time_s: Option<f64>,
    /// Flips of team 0's robots while their pose was right, the whole trial.
    pub wrong_signals: u32,
    /// Team 0's robot time on the field, seconds.
    pub robot_s: f64,
    /// Team 0's head time on the ball and of it away (look-arounds, glances),
    /// and in the active gaze's glances, seconds.
    pub head_on_ball_s: f64,
    pub head_away_s: f64,
    #[serde(default)]
    pub head_glance_s: f64,
    pub simulated_s: f64,
    /// The robot time on the field of team 0's robots other than the one
    /// under test, and of it the time with a mirrored pose, seconds: what
    /// the wrong flips cost and the team's corrections saved (a robot left
    /// mirrored makes no further wrong flip).
    #[serde(default)]
    pub others_robot_s: f64,
    #[serde(default)]
    pub others_mirrored_s: f64,
    /// How long the trial was to go on after the pose counted as correct
    /// ([`ChallengeSettings::watch_after_s`]; 0: not at all).
    #[serde(default, skip_serializing_if = "is_default")]
    pub watch_after_s: f64,
    /// Of the wrong signals, those after the pose counted as correct.
    #[serde(default, skip_serializing_if = "is_default")]
    pub wrong_after_correct: u32,
    /// The pose counted as correct but was wrong when the trial ended.
    #[serde(default, skip_serializing_if = "std::ops::Not::not")]
    pub wrong_at_end: bool,
}

/// A field at its default is left out of the JSON (rows of runs without
/// `--watch-after-s` read as before).
fn is_default<T: Default + PartialEq>(x: &T) -> bool {
    *x == T::default()
}

/// One row of the table: a condition (and likeness) and a method.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ChallengeRow {
    pub condition: Condition,
    /// Condition 6: how alike the hall's ends are.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub likeness: Option<f64>,
    pub mode: Method,
    /// Whether the behaviour honoured the active gaze's glances.
    #[serde(default, skip_serializing_if = "std::ops::Not::not")]
    pub active_gaze: bool,
    pub trials: usize,
    pub correct: usize,
    pub median_s: Option<f64>,
    pub p95_s: Option<f64>,
    /// 95 % confidence intervals ([`intervals`]): of the share correct, and
    /// of the median and the p95 (a bound `None`: not bounded by these
    /// trials; 50 trials never bound a p95 from above).
    #[serde(default)]
    pub correct_ci: [f64; 2],
    #[serde(default)]
    pub median_ci_s: [Option<f64>; 2],
    #[serde(default)]
    pub p95_ci_s: [Option<f64>; 2],
    pub wrong_signals: u32,
    pub robot_hours: f64,
    /// Wrong signals per robot-hour.
    pub wrong_per_robot_hour: f64,
    /// Its 95 % confidence interval (Garwood's; `None` without robot time).
    #[serde(default)]
    pub wrong_per_robot_hour_ci: Option<[f64; 2]>,
    /// Share of head time (with the head on the ball as the mode) spent away
    /// from the ball.
    pub head_away_share: f64,
    /// Of it, the share in the active gaze's glances.
    pub glance_share: f64,
    /// The share of the field time of the robots other than the one under
    /// test that they spent mirrored.
    #[serde(default)]
    pub others_mirrored_share: f64,
    /// How long each trial went on after the pose counted as correct
    /// (`--watch-after-s`; 0: not at all).
    #[serde(default, skip_serializing_if = "is_default")]
    pub watch_after_s: f64,
    /// Of the wrong signals, those after the pose counted as correct.
    #[serde(default, skip_serializing_if = "is_default")]
    pub wrong_after_correct: u32,
    /// Trials whose pose counted as correct but was wrong at their end.
    #[serde(default, skip_serializing_if = "is_default")]
    pub wrong_at_end: usize,
    /// Trials the run meant this row to have (a merge of too few shards falls short).
    pub planned_trials: usize,
    /// Every trial, in index order: what a merge of shards combines.
    pub outcomes: Vec<ChallengeOutcome>,
}

/// A row's identity: its condition, likeness, method and gaze.
pub type RowKey = (Condition, Option<u64>, usize, bool);

impl ChallengeRow {
    /// The row of these outcomes (in any order).
    pub fn new(
        condition: Condition,
        likeness: Option<f64>,
        (mode, active_gaze): (Method, bool),
        planned_trials: usize,
        mut outcomes: Vec<ChallengeOutcome>,
    ) -> Self {
        outcomes.sort_by_key(|o| o.index);
        let times: Vec<Option<f64>> = outcomes.iter().map(|o| o.time_s).collect();
        let correct = times.iter().filter(|t| t.is_some()).count();
        let robot_s: f64 = outcomes.iter().map(|o| o.robot_s).sum();
        let hours = robot_s / 3600.0;
        let wrong_signals = outcomes.iter().map(|o| o.wrong_signals).sum();
        let on_ball: f64 = outcomes.iter().map(|o| o.head_on_ball_s).sum();
        let away: f64 = outcomes.iter().map(|o| o.head_away_s).sum();
        let glances: f64 = outcomes.iter().map(|o| o.head_glance_s).sum();
        let others_s: f64 = outcomes.iter().map(|o| o.others_robot_s).sum();
        let others_mirrored_s: f64 = outcomes.iter().map(|o| o.others_mirrored_s).sum();
        let watch_after_s = outcomes.iter().map(|o| o.watch_after_s).fold(0.0, f64::max);
        Self {
            condition,
            likeness,
            mode,
            active_gaze,
            trials: outcomes.len(),
            correct,
            median_s: percentile(&times, 0.5),
            p95_s: percentile(&times, 0.95),
            correct_ci: intervals::wilson(correct, times.len()),
            median_ci_s: intervals::quantile_interval(&times, 0.5),
            p95_ci_s: intervals::quantile_interval(&times, 0.95),
            wrong_signals,
            robot_hours: hours,
            wrong_per_robot_hour_ci: (hours > 0.0).then(|| intervals::poisson_rate(wrong_signals, hours)),
            wrong_per_robot_hour: if hours > 0.0 {
                f64::from(wrong_signals) / hours
            } else {
                0.0
            },
            head_away_share: if on_ball > 0.0 { away / on_ball } else { 0.0 },
            glance_share: if on_ball > 0.0 { glances / on_ball } else { 0.0 },
            others_mirrored_share: if others_s > 0.0 {
                others_mirrored_s / others_s
            } else {
                0.0
            },
            watch_after_s,
            wrong_after_correct: outcomes.iter().map(|o| o.wrong_after_correct).sum(),
            wrong_at_end: outcomes.iter().filter(|o| o.wrong_at_end).count(),
            planned_trials,
            outcomes,
        }
    }

    /// Where the row stands in the table.
    pub fn key(&self) -> RowKey {
        (
            self.condition,
            self.likeness.map(f64::to_bits),
            Method::ALL
                .iter()
                .position(|m| *m == self.mode)
                .unwrap_or(usize::MAX),
            self.active_gaze,
        )
    }
}

/// The `I/N` of `--shard`: the part `index` (0-based) of `count`.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Shard {
    pub index: usize,
    pub count: usize,
}

impl Shard {
    /// The whole run.
    pub const ALL: Self = Self { index: 0, count: 1 };

    /// Whether trial `i` is in this part.
    pub fn has(self, i: usize) -> bool {
        i % self.count == self.index
    }

    /// The trials of `0..trials` in this part.
    pub fn trials(self, trials: usize) -> Vec<usize> {
        (0..trials).filter(|&i| self.has(i)).collect()
    }
}

impl std::str::FromStr for Shard {
    type Err = String;

    /// `I/N` with 1 ≤ I ≤ N.
    fn from_str(s: &str) -> Result<Self, String> {
        let bad = || format!("--shard {s:?}: expected I/N with 1 <= I <= N, e.g. 2/8");
        let (i, n) = s.split_once('/').ok_or_else(bad)?;
        let (i, n): (usize, usize) = (
            i.trim().parse().map_err(|_| bad())?,
            n.trim().parse().map_err(|_| bad())?,
        );
        if n == 0 || i == 0 || i > n {
            return Err(bad());
        }
        Ok(Self {
            index: i - 1,
            count: n,
        })
    }
}

/// Why rows do not merge.
#[derive(Debug, thiserror::Error, PartialEq)]
pub enum MergeError {
    #[error("{row}: trial {index} is in more than one file with different outcomes")]
    Conflict { row: String, index: usize },
    #[error("{row}: planned with {a} trials in one file and {b} in another")]
    Planned { row: String, a: usize, b: usize },
    #[error("{row}: trials watched {a} s after their correction in one file and {b} s in another (--watch-after-s)")]
    Watched { row: String, a: f64, b: f64 },
    #[error("{row}: {have} of {planned} trials; missing {missing:?} (a shard left out?)")]
    Missing {
        row: String,
        have: usize,
        planned: usize,
        missing: Vec<usize>,
    },
}

fn row_name(r: &ChallengeRow) -> String {
    let gaze = if r.active_gaze { " with active gaze" } else { "" };
    match r.likeness {
        Some(l) => format!("{} {l} {}{gaze}", r.condition.name(), r.mode.name()),
        None => format!("{} {}{gaze}", r.condition.name(), r.mode.name()),
    }
}

/// The rows of all `parts` (each a shard's or a whole run's table) as a single
/// run gives them: the outcomes of each row combined, in table order. A trial
/// in two parts must have the same outcome; every planned trial must be there.
pub fn merge(parts: &[Vec<ChallengeRow>]) -> Result<Vec<ChallengeRow>, MergeError> {
    let mut rows: BTreeMap<RowKey, (ChallengeRow, BTreeMap<usize, ChallengeOutcome>)> = BTreeMap::new();
    for row in parts.iter().flatten() {
        let entry = rows
            .entry(row.key())
            .or_insert_with(|| (row.clone(), BTreeMap::new()));
        if entry.0.planned_trials != row.planned_trials {
            return Err(MergeError::Planned {
                row: row_name(row),
                a: entry.0.planned_trials,
                b: row.planned_trials,
            });
        }
        if entry.0.watch_after_s != row.watch_after_s {
            return Err(MergeError::Watched {
                row: row_name(row),
                a: entry.0.watch_after_s,
                b: row.watch_after_s,
            });
        }
        for o in &row.outcomes {
            match entry.1.get(&o.index) {
                Some(seen) if seen != o => {
                    return Err(MergeError::Conflict {
                        row: row_name(row),
                        index: o.index,
                    })
                }
                Some(_) => {}
                None => {
                    entry.1.insert(o.index, o.clone());
                }
            }
        }
    }
    rows.into_values()
        .map(|(row, outcomes)| {
            let missing: Vec<usize> = (0..row.planned_trials)
                .filter(|i| !outcomes.contains_key(i))
                .collect();
            if !missing.is_empty() {
                return Err(MergeError::Missing {
                    row: row_name(&row),
                    have: outcomes.len(),
                    planned: row.planned_trials,
                    missing,
                });
            }
            Ok(ChallengeRow::new(
                row.condition,
                row.likeness,
                (row.mode, row.active_gaze),
                row.planned_trials,
                outcomes.into_values().collect(),
            ))
        })
        .collect()
}

/// The table for people: one line per row.
pub fn table(rows: &[ChallengeRow]) -> String {
    let mut s = format!(
        "{:<20} {:>8} {:<8} {:>4} {:>6} {:>8} {:>13} {:>8} {:>6} {:>11} {:>6} {:>9} {:>9} {:>11} {:>9} {:>7} {:>15}\n",
        "condition",
        "likeness",
        "mode",
        "gaze",
        "trials",
        "correct",
        "95% CI",
        "median s",
        "p95 s",
        "p95 95% CI",
        "wrong",
        "robot-h",
        "wrong/r-h",
        "95% CI",
        "head away",
        "glances",
        "others mirrored"
    );
    let secs = |v: Option<f64>| v.map_or_else(|| "never".to_string(), |x| format!("{x:.1}"));
    // An interval's bound that the trials do not give: `?`.
    let bound = |v: Option<f64>| v.map_or_else(|| "?".to_string(), |x| format!("{x:.1}"));
    for r in rows {
        s.push_str(&format!(
            "{:<20} {:>8} {:<8} {:>4} {:>6} {:>7.1}% {:>13} {:>8} {:>6} {:>11} {:>6} {:>9.2} {:>9.2} {:>11} {:>8.1}% {:>6.1}% {:>14.2}%\n",
            r.condition.name(),
            r.likeness.map_or_else(|| "-".to_string(), |l| format!("{l:.2}")),
            r.mode.name(),
            if r.active_gaze { "on" } else { "off" },
            r.trials,
            100.0 * r.correct as f64 / r.trials.max(1) as f64,
            format!("{:.1}..{:.1}%", 100.0 * r.correct_ci[0], 100.0 * r.correct_ci[1]),
            secs(r.median_s),
            secs(r.p95_s),
            format!("{}..{}", bound(r.p95_ci_s[0]), bound(r.p95_ci_s[1])),
            r.wrong_signals,
            r.robot_hours,
            r.wrong_per_robot_hour,
            r.wrong_per_robot_hour_ci
                .map_or_else(|| "?".to_string(), |[lo, hi]| format!("{lo:.2}..{hi:.2}")),
            100.0 * r.head_away_share,
            100.0 * r.glance_share,
            100.0 * r.others_mirrored_share
        ));
    }
    for r in rows.iter().filter(|r| r.watch_after_s > 0.0) {
        s.push_str(&format!(
            "{}: watched {} s after each correction: {} of the {} wrong signals after it; {} of the {} trials corrected ended wrong\n",
            row_name(r),
            r.watch_after_s,
            r.wrong_after_correct,
            r.wrong_signals,
            r.wrong_at_end,
            r.correct
        ));
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    fn outcome(index: usize, time_s: Option<f64>) -> ChallengeOutcome {
        ChallengeOutcome {
            index,
            event: EventKind::LostPose,
            time_s,
            wrong_signals: u32::from(index == 3),
            robot_s: 300.0,
            head_on_ball_s: 200.0,
            head_away_s: 20.0,
            head_glance_s: 5.0,
            simulated_s: 60.0,
            others_robot_s: 240.0,
            others_mirrored_s: if index == 3 { 12.0 } else { 0.0 },
            watch_after_s: 0.0,
            wrong_after_correct: 0,
            wrong_at_end: false,
        }
    }

    #[test]
    fn an_events_name_is_the_one_its_json_gives() {
        for e in [
            EventKind::Fall,
            EventKind::LostPose,
            EventKind::Substitute,
            EventKind::PlacedFar,
        ] {
            assert_eq!(
                serde_json::to_value(e).ok(),
                Some(serde_json::Value::from(e.name()))
            );
        }
    }

    #[test]
    fn a_shard_takes_every_nth_trial_and_the_shards_together_take_each_once() {
        let shards: Vec<Shard> = ["1/3", "2/3", "3/3"]
            .iter()
            .map(|s| s.parse().expect("shard"))
            .collect();
        let mut all: Vec<usize> = shards.iter().flat_map(|s| s.trials(10)).collect();
        all.sort_unstable();
        assert_eq!(all, (0..10).collect::<Vec<_>>());
        assert_eq!(shards[1].trials(10), vec![1, 4, 7]);
        for bad in ["0/3", "4/3", "1/0", "3", "a/b", ""] {
            assert!(bad.parse::<Shard>().is_err(), "{bad:?}");
        }
    }

    #[test]
    fn merging_shards_gives_the_rows_of_the_whole_run_and_refuses_a_missing_or_conflicting_trial() {
        let whole = vec![ChallengeRow::new(
            Condition::HeadsOnBall,
            None,
            (Method::Solo, false),
            4,
            (0..4).map(|i| outcome(i, (i != 2).then_some(i as f64))).collect(),
        )];
        let part = |s: Shard| {
            vec![ChallengeRow::new(
                Condition::HeadsOnBall,
                None,
                (Method::Solo, false),
                4,
                whole[0]
                    .outcomes
                    .iter()
                    .filter(|o| s.has(o.index))
                    .cloned()
                    .collect(),
            )]
        };
        let (a, b) = (
            part("1/2".parse().expect("1/2")),
            part("2/2".parse().expect("2/2")),
        );
        assert_ne!(a, whole);
        assert_eq!(merge(&[b.clone(), a.clone()]), Ok(whole.clone()));
        assert_eq!(whole[0].wrong_signals, 1);
        assert!((whole[0].robot_hours - 1200.0 / 3600.0).abs() < 1e-12);
        // 12 s mirrored in the others' 960 s.
        assert!((whole[0].others_mirrored_share - 12.0 / 960.0).abs() < 1e-12);
        // The intervals of the row's own trials: 3 of 4 correct, 1 wrong
        // signal in a third of a robot-hour, a p95 of at least the third
        // time (0, 1, 3 s and never) and not bounded above.
        assert_eq!(whole[0].correct_ci, intervals::wilson(3, 4));
        assert_eq!(
            whole[0].wrong_per_robot_hour_ci,
            Some(intervals::poisson_rate(1, 1200.0 / 3600.0))
        );
        assert_eq!(whole[0].p95_ci_s, [Some(3.0), None]);
        assert!(
            matches!(merge(std::slice::from_ref(&a)), Err(MergeError::Missing { missing, .. }) if missing == vec![1, 3])
        );
        let mut changed = b.clone();
        changed[0].outcomes[0].time_s = Some(9.0);
        assert!(matches!(
            merge(&[a.clone(), b.clone(), changed]),
            Err(MergeError::Conflict { index: 1, .. })
        ));
        // A shard whose trials went on after their correction is another run.
        let watched = vec![ChallengeRow::new(
            Condition::HeadsOnBall,
            None,
            (Method::Solo, false),
            4,
            b[0].outcomes
                .iter()
                .map(|o| ChallengeOutcome {
                    watch_after_s: 20.0,
                    ..o.clone()
                })
                .collect(),
        )];
        assert!(matches!(
            merge(&[a, watched]),
            Err(MergeError::Watched { a, b, .. }) if a == 0.0 && b == 20.0
        ));
    }

    #[test]
    fn a_row_counts_the_wrong_signals_after_the_corrections_and_the_trials_that_ended_wrong() {
        let outcomes = (0..4)
            .map(|i| ChallengeOutcome {
                watch_after_s: 20.0,
                wrong_signals: 2,
                wrong_after_correct: u32::from(i % 2 == 0),
                wrong_at_end: i == 0,
                ..outcome(i, Some(1.0))
            })
            .collect();
        let row = ChallengeRow::new(Condition::HeadsOnBall, None, (Method::Team, false), 4, outcomes);
        assert_eq!(
            (
                row.watch_after_s,
                row.wrong_signals,
                row.wrong_after_correct,
                row.wrong_at_end
            ),
            (20.0, 8, 2, 1)
        );
        assert!(
            table(std::slice::from_ref(&row))
                .contains("watched 20 s after each correction: 2 of the 8 wrong signals after it; 1 of the 4 trials corrected ended wrong"),
            "{}",
            table(std::slice::from_ref(&row))
        );
        // A row of trials not watched reads as before.
        let plain = ChallengeRow::new(
            Condition::HeadsOnBall,
            None,
            (Method::Team, false),
            1,
            vec![outcome(0, Some(1.0))],
        );
        let json = serde_json::to_string(&plain).expect("json");
        assert!(
            !json.contains("watch_after_s") && !json.contains("wrong_at_end"),
            "{json}"
        );
    }
}

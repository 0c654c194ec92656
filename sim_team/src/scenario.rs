//! Team scenarios: five robots of team 0 with their room awareness in robot
//! agents and a team server, in lock-step (in memory or over Zenoh) ([`TeamLink`]), against five
//! opponents (bodies that play, without room awareness). Every scenario starts
//! with a warm-up in which the robots stand at their kick-off positions and learn
//! the hall, then they play.
//!
//! * [`Scenario::Fallen`]: a field player is knocked down and gets up with an
//!   unknown heading; measured: the time from getting up until its heading is
//!   within `heading_rad` of the truth (and stays so for `settle_s`).
//! * [`Scenario::ColdStart`]: a substitute with no model joins mid-game at a
//!   touchline of its own half, its self-localization put down mirrored (a bad
//!   start that only a model can reveal, and it has none of its own); measured:
//!   the time from joining until its pose is correct for good.
//! * [`Scenario::MirroredTeammate`]: one robot is mirrored from the start and
//!   learns the room turned; measured: the time until its pose is correct for
//!   good, the team server's rejections of its contributions, and wrong flips
//!   of anybody.

use robot_agent::frames::RobotPose;
use robot_agent::Command;
use serde::Serialize;
use tracing::{debug, trace};

use crate::experiment::{percentile, trial_world};
use crate::game::HOMES;
use crate::team::{Pacer, TeamLink, TeamOptions};
use crate::venue::Venue;
use crate::world::{Awareness, Event, EventKind, Plan, RobotSetup, World, WorldParams};

/// The scenarios.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, clap::ValueEnum)]
#[serde(rename_all = "kebab-case")]
pub enum Scenario {
    /// A robot falls and gets up with an unknown heading.
    Fallen,
    /// A substitute with no model (and a mirrored start) joins mid-game.
    ColdStart,
    /// One robot starts mirrored and keeps learning.
    MirroredTeammate,
}

impl Scenario {
    pub const ALL: [Scenario; 3] = [Scenario::Fallen, Scenario::ColdStart, Scenario::MirroredTeammate];

    pub fn name(self) -> &'static str {
        match self {
            Scenario::Fallen => "fallen",
            Scenario::ColdStart => "cold-start",
            Scenario::MirroredTeammate => "mirrored-teammate",
        }
    }
}

/// Settings of the scenarios.
#[derive(Clone, Debug)]
pub struct ScenarioSettings {
    /// Learning at the kick-off positions before play, seconds.
    pub warm_up_s: f64,
    /// Longest time measured after the event (getting up, joining, kick-off),
    /// seconds.
    pub limit_s: f64,
    /// How long the heading or pose must stay right to count, seconds.
    pub settle_s: f64,
    /// A heading within this of the truth is recovered (fallen), radians.
    pub heading_rad: f64,
    /// A pose within these is correct (cold-start, mirrored-teammate).
    pub correct_m: f64,
    pub correct_rad: f64,
    /// At most this many simulated seconds per wall second (1: real time, as
    /// on a robot); `None`: as fast as the agents answer.
    pub pace: Option<f64>,
    pub world: WorldParams,
}

impl Default for ScenarioSettings {
    fn default() -> Self {
        Self {
            warm_up_s: 20.0,
            limit_s: 60.0,
            settle_s: 5.0,
            heading_rad: 15f64.to_radians(),
            correct_m: 0.5,
            correct_rad: 30f64.to_radians(),
            pace: None,
            world: WorldParams::default(),
        }
    }
}

/// What one trial gave.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct ScenarioOutcome {
    /// Time from the event until the heading (fallen) or the pose is right for
    /// good; `None`: not within the limit.
    pub time_s: Option<f64>,
    /// Flips of team-0 robots sent while their pose was right.
    pub wrong_flips: u32,
    /// The team server's rejections of contributions as mirrored.
    pub rejected_contributions: u64,
    /// Own models the agents replaced by the team's after a mirrored verdict.
    pub models_replaced: u64,
    pub simulated_s: f64,
    /// Match mode: team messages of team 0 the GameController counted, and
    /// of those beyond the budget or longer than 128 bytes.
    pub messages_sent: u64,
    pub messages_over_budget: u64,
}

/// The summary of one scenario.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct ScenarioSummary {
    pub scenario: Scenario,
    pub trials: usize,
    pub correct: usize,
    pub median_s: Option<f64>,
    pub p95_s: Option<f64>,
    pub wrong_flips: u32,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub rejected_contributions: Option<u64>,
    pub models_replaced: u64,
    pub simulated_s: f64,
    /// Match mode: team messages per trial (mean; maximum) and messages that
    /// broke the rules (beyond the budget or longer than 128 bytes), in all
    /// trials.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub messages_sent: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub messages_sent_max: Option<u64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub messages_over_budget: Option<u64>,
}

pub fn summarize(scenario: Scenario, outcomes: &[ScenarioOutcome]) -> ScenarioSummary {
    let matched = outcomes.iter().any(|o| o.messages_sent > 0);
    let times: Vec<Option<f64>> = outcomes.iter().map(|o| o.time_s).collect();
    ScenarioSummary {
        scenario,
        trials: outcomes.len(),
        correct: times.iter().filter(|t| t.is_some()).count(),
        median_s: percentile(&times, 0.5),
        p95_s: percentile(&times, 0.95),
        wrong_flips: outcomes.iter().map(|o| o.wrong_flips).sum(),
        rejected_contributions: (scenario == Scenario::MirroredTeammate)
            .then(|| outcomes.iter().map(|o| o.rejected_contributions).sum()),
        models_replaced: outcomes.iter().map(|o| o.models_replaced).sum(),
        simulated_s: outcomes.iter().map(|o| o.simulated_s).sum(),
        messages_sent: matched.then(|| {
            outcomes.iter().map(|o| o.messages_sent as f64).sum::<f64>() / outcomes.len().max(1) as f64
        }),
        messages_sent_max: matched.then(|| outcomes.iter().map(|o| o.messages_sent).max().unwrap_or(0)),
        messages_over_budget: matched.then(|| outcomes.iter().map(|o| o.messages_over_budget).sum()),
    }
}

/// The robot a trial is about: team 0's field players 2 to 5 in turn, or the
/// substitute (player 5) for a cold start.
pub fn subject(scenario: Scenario, index: usize) -> usize {
    match scenario {
        Scenario::Fallen => 1 + index % 4,
        Scenario::ColdStart => 4,
        Scenario::MirroredTeammate => 1 + (index + 1) % 4,
    }
}

fn setups(scenario: Scenario, index: usize) -> Vec<RobotSetup> {
    let mut v = Vec::new();
    for team in 0..2u8 {
        for (k, home) in HOMES.iter().enumerate() {
            let start = RobotPose::new(home[0], home[1], 0.0);
            let believed_start =
                if team == 0 && scenario == Scenario::MirroredTeammate && k == subject(scenario, index) {
                    start.mirrored()
                } else {
                    start
                };
            v.push(RobotSetup {
                team,
                player: k as u8 + 1,
                start,
                believed_start,
                plan: Plan::Stand,
                awareness: if team == 0 {
                    Awareness::Remote
                } else {
                    Awareness::None
                },
                accidents: false,
            });
        }
    }
    v
}

/// Tracks how long a condition has held.
#[derive(Default)]
struct Streak {
    since: Option<f64>,
}

impl Streak {
    fn update(&mut self, right: bool, t: f64) {
        self.since = match (right, self.since) {
            (true, None) => Some(t),
            (true, s) => s,
            (false, _) => None,
        };
    }

    fn held(&self, t: f64, for_s: f64) -> bool {
        self.since.is_some_and(|s| t - s >= for_s)
    }
}

/// One trial's world, team and what is watched.
struct Trial<'a> {
    scenario: Scenario,
    settings: &'a ScenarioSettings,
    world: World,
    link: TeamLink,
    subject: usize,
    wrong_flips: u32,
    /// Since when the subject's heading (fallen) or pose is right.
    streak: Streak,
    /// Holds the world to `settings.pace`.
    pacer: Pacer,
}

impl Trial<'_> {
    fn right(&self) -> bool {
        self.world.robots().get(self.subject).is_some_and(|r| {
            let (pos, heading) = r.pose_error();
            match self.scenario {
                Scenario::Fallen => heading <= self.settings.heading_rad,
                _ => pos < self.settings.correct_m && heading < self.settings.correct_rad,
            }
        })
    }

    /// One tick; the events it gave.
    fn step(&mut self) -> anyhow::Result<Vec<Event>> {
        self.pacer.wait_for(self.world.time());
        self.link.step(&mut self.world)?;
        let mut events = Vec::new();
        for e in self.world.drain_events() {
            let ours = self.world.robots().get(e.robot).is_some_and(|r| r.team == 0);
            if let (
                EventKind::Command {
                    command,
                    pose_was_right,
                },
                true,
            ) = (e.kind, ours)
            {
                debug!(
                    time = e.time,
                    robot = e.robot,
                    ?command,
                    pose_was_right,
                    "command"
                );
                if command == Command::FlipPose && pose_was_right {
                    self.wrong_flips += 1;
                }
            }
            events.push(e);
        }
        let right = self.right();
        self.streak.update(right, self.world.time());
        if let Some(r) = self.world.robots().get(self.subject) {
            let (pos, heading) = r.pose_error();
            trace!(time = self.world.time(), pos, heading, confidences = ?r.confidences, "subject");
        }
        Ok(events)
    }

    /// Steps for `seconds`.
    fn run_for(&mut self, seconds: f64) -> anyhow::Result<()> {
        let end = self.world.time() + seconds - 1e-9;
        while self.world.time() < end {
            self.step()?;
        }
        Ok(())
    }

    /// Steps until an event matches (its time) or `limit_s` passed (`None`).
    fn wait_for(&mut self, limit_s: f64, want: impl Fn(&Event) -> bool) -> anyhow::Result<Option<f64>> {
        let end = self.world.time() + limit_s;
        while self.world.time() < end {
            if let Some(e) = self.step()?.into_iter().find(|e| want(e)) {
                return Ok(Some(e.time));
            }
        }
        Ok(None)
    }
}

/// Runs trial `index` of `scenario`.
pub fn run(
    scenario: Scenario,
    settings: &ScenarioSettings,
    venue: &Venue,
    options: &TeamOptions,
    index: usize,
) -> anyhow::Result<ScenarioOutcome> {
    let params = trial_world(&settings.world, index);
    let setups = setups(scenario, index);
    let mut world = World::new(&params, venue.clone(), &setups);
    let subject = subject(scenario, index);
    let join_after_s = 10.0;
    if scenario == Scenario::ColdStart {
        world.bench(subject, settings.warm_up_s + join_after_s);
    }
    let agents: Vec<(u8, u8)> = setups
        .iter()
        .enumerate()
        .filter(|(i, s)| s.team == 0 && !(scenario == Scenario::ColdStart && *i == subject))
        .map(|(_, s)| (s.team, s.player))
        .collect();
    let link = TeamLink::start(options.clone(), &[0], &agents)?;
    let mut trial = Trial {
        scenario,
        settings,
        world,
        link,
        subject,
        wrong_flips: 0,
        streak: Streak::default(),
        pacer: Pacer::start(settings.pace),
    };
    trial.streak.update(trial.right(), 0.0);

    // Warm-up, then kick-off.
    trial.run_for(settings.warm_up_s)?;
    for (i, s) in setups.iter().enumerate() {
        if let Some(r) = trial.world.robot_mut(i) {
            r.plan = Plan::Play {
                home: HOMES[i % HOMES.len()],
                goalkeeper: s.player == 1,
            };
        }
    }
    // The event the measurement starts from.
    let started = match scenario {
        Scenario::MirroredTeammate => Some(0.0),
        Scenario::Fallen => {
            trial.run_for(5.0)?;
            trial.world.knock_down(subject);
            trial.wait_for(15.0, |e| e.robot == subject && e.kind == EventKind::GotUp)?
        }
        Scenario::ColdStart => {
            let joined = trial.wait_for(join_after_s + 5.0, |e| {
                e.robot == subject && e.kind == EventKind::Unpenalised
            })?;
            trial.link.start_agent(0, setups[subject].player)?;
            if let Some(r) = trial.world.robot_mut(subject) {
                r.mislocalize();
            }
            trial.streak.update(false, trial.world.time());
            joined
        }
    };
    let Some(t0) = started else {
        anyhow::bail!("{}: the event did not happen", scenario.name());
    };
    let (end, settle) = match scenario {
        // It plays the whole time: its teammates' wrong flips are measured too.
        Scenario::MirroredTeammate => (settings.warm_up_s + settings.limit_s, f64::INFINITY),
        Scenario::Fallen => (t0 + settings.limit_s, settings.settle_s.min(2.0)),
        Scenario::ColdStart => (t0 + settings.limit_s, settings.settle_s),
    };
    while trial.world.time() < end - 1e-9 && !trial.streak.held(trial.world.time(), settle) {
        trial.step()?;
    }
    let now = trial.world.time();
    let good = if settle.is_finite() {
        trial.streak.held(now, settle)
    } else {
        trial.streak.since.is_some()
    };
    let time_s = trial.streak.since.filter(|_| good).map(|s| (s - t0).max(0.0));
    let wrong_flips = trial.wrong_flips;
    let report = trial.link.stop()?;
    let team0 = options.team_numbers[0];
    let gc = report.gamecontroller.clone().unwrap_or_default();
    Ok(ScenarioOutcome {
        messages_sent: gc.messages.get(&team0).copied().unwrap_or(0),
        messages_over_budget: gc.messages_over_budget.get(&team0).copied().unwrap_or(0)
            + gc.messages_oversized.get(&team0).copied().unwrap_or(0),
        time_s,
        wrong_flips,
        rejected_contributions: report
            .servers
            .values()
            .map(|c| c.contributions_rejected_mirrored)
            .sum(),
        models_replaced: report.agents.values().map(|c| c.models_replaced).sum(),
        simulated_s: now,
    })
}

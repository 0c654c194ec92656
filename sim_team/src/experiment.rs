//! The paper's experiments (its Table 1) on the simulated world, as the paper ran
//! them: a robot with "a previously learned visual background model" is put on
//! the default start position beside the field with its self-localization
//! initialised with the opposite ("incorrect") pose; sides switched after half
//! the trials; the background trained online throughout; 200 s limit.
//!
//! The model is learned earlier and elsewhere: the robot first walks a loop
//! through the middle of the field, correctly localised, for
//! [`Protocol::learn_s`]; then it is picked up and put down at the start
//! position. Its room awareness is told only what the robot's software knows:
//! that the self-localization was set, so its view-direction filter starts
//! from the (wrong) belief, never from the truth.
//!
//! * test 1, [`Test::HeadOnly`]: the robot beside the field moves only its head;
//! * test 2, [`Test::Walking`]: it walks from one penalty position to the other and
//!   back on its own localization.
//!
//! Methods run side by side (the CLI's `--mode`): [`Method::SlOnly`] (no room
//! awareness), [`Method::Paper`] (the room awareness as published) and
//! [`Method::Solo`] (this project's room awareness on one robot), each robot's
//! room awareness in its agent, and [`Method::Team`].

use std::f64::consts::FRAC_PI_2;

use robot_agent::frames::RobotPose;
use robot_agent::{Command, ParamError, RoomAwarenessParams};
use serde::{Deserialize, Serialize};

use crate::field::dims;
use crate::game::HOMES;
use crate::team::{TeamLink, TeamOptions};
use crate::venue::Venue;
use crate::world::{Awareness, EventKind, Plan, RobotSetup, World, WorldParams};

/// What runs on the robot (the CLI's `--mode`; not a Zenoh mode).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize, clap::ValueEnum)]
#[serde(rename_all = "kebab-case")]
pub enum Method {
    /// Self-localization only, no room awareness.
    SlOnly,
    /// Room awareness as published (`room_awareness/config/paper.toml`).
    Paper,
    /// This project's room awareness on one robot (the default configuration).
    Solo,
    /// This project's room awareness in a five-robot team: robot agents and a
    /// team server (shared model, shared ball, cross-checks).
    Team,
}

impl Method {
    pub const ALL: [Method; 4] = [Method::SlOnly, Method::Paper, Method::Solo, Method::Team];

    pub fn name(self) -> &'static str {
        match self {
            Method::SlOnly => "sl-only",
            Method::Paper => "paper",
            Method::Solo => "solo",
            Method::Team => "team",
        }
    }

    /// The room-awareness parameters of the mode (of its agents, for
    /// [`Method::Team`]); `None` for self-localization only.
    pub fn awareness(self) -> Result<Option<RoomAwarenessParams>, ParamError> {
        Ok(match self {
            Method::SlOnly => None,
            Method::Paper => Some(RoomAwarenessParams::paper()?),
            Method::Solo | Method::Team => Some(RoomAwarenessParams::default()),
        })
    }

    /// Where the mode's room awareness runs in the world.
    pub fn world_awareness(self) -> Result<Awareness, ParamError> {
        Ok(match self {
            Method::Team => Awareness::Remote,
            m => m.awareness()?.into(),
        })
    }
}

/// Which of the paper's tests.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, clap::ValueEnum)]
#[serde(rename_all = "kebab-case")]
pub enum Test {
    /// Test 1: the robot moves only its head.
    HeadOnly,
    /// Test 2: the robot walks from one penalty position to the other and back.
    Walking,
}

impl Test {
    pub fn name(self) -> &'static str {
        match self {
            Test::HeadOnly => "head-only",
            Test::Walking => "walking",
        }
    }
}

/// Settings of the protocol.
#[derive(Clone, Debug)]
pub struct Protocol {
    /// Learning time elsewhere (walking [`LEARNING_LOOP`], correctly
    /// localised), seconds.
    pub learn_s: f64,
    /// Time limit after the mirroring, seconds.
    pub limit_s: f64,
    /// A trial ends early once the pose has been right this long (and, walking,
    /// the route is done): enough to see a wrong signal after the fix.
    pub settle_s: f64,
    /// Position and heading error within which the pose counts as correct.
    pub correct_m: f64,
    pub correct_rad: f64,
    pub world: WorldParams,
}

impl Default for Protocol {
    fn default() -> Self {
        Self {
            learn_s: 60.0,
            limit_s: 200.0,
            settle_s: 20.0,
            correct_m: 0.5,
            correct_rad: 30f64.to_radians(),
            world: WorldParams::default(),
        }
    }
}

/// What one trial gave.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct TrialOutcome {
    /// The command after which the pose became and stayed correct, if any.
    pub resolved_by: Option<Command>,
    /// Time from the mirroring to that command, seconds.
    pub signal_s: Option<f64>,
    /// Time from the mirroring after which the pose stayed correct to the end, if
    /// it was correct at the end.
    pub correct_s: Option<f64>,
    /// Flips sent while the pose was right (during learning or after the fix).
    pub wrong_signals: u32,
    /// Position error at the end of the trial, metres.
    pub final_error_m: f64,
    /// Every command with its time since the mirroring (negative: before it).
    pub commands: Vec<(f64, Command)>,
    /// Simulated time of the trial, seconds (learning included).
    pub simulated_s: f64,
}

/// The start pose of trial `index` of `trials` (team frame): beside the field at
/// the touchline, looking in; the other side of the field for the second half.
pub fn start_pose(index: usize, trials: usize) -> RobotPose {
    let switched = index >= trials.div_ceil(2);
    let p = RobotPose::new(-dims::PENALTY_MARK_X, -3.5, FRAC_PI_2);
    if switched {
        p.mirrored()
    } else {
        p
    }
}

/// Where the robot learns the model before the test (team frame): it starts at
/// the first point, facing +x, and walks to the others in turn, through the
/// middle of the field, away from the start positions of the test.
pub const LEARNING_LOOP: [[f64; 2]; 5] = [[-1.5, -1.0], [1.5, -1.0], [1.5, 1.0], [-1.5, 1.0], [-1.5, -1.0]];

/// The learning run's start pose.
pub fn learning_start() -> RobotPose {
    RobotPose::new(LEARNING_LOOP[0][0], LEARNING_LOOP[0][1], 0.0)
}

/// The learning run's plan.
pub fn learning_plan() -> Plan {
    Plan::Route(LEARNING_LOOP[1..].to_vec())
}

/// The world of trial `index` of a run on `world`: its own seed.
pub fn trial_world(world: &WorldParams, index: usize) -> WorldParams {
    WorldParams {
        seed: world.seed.wrapping_mul(1_000_003).wrapping_add(index as u64),
        ..world.clone()
    }
}

/// The world of trial `index` of `trials` with its one robot at the start of
/// its learning loop, its room awareness as given, and the test's start pose
/// beside the field.
pub fn single_robot_world(
    world: &WorldParams,
    venue: &Venue,
    index: usize,
    trials: usize,
    awareness: Awareness,
) -> (World, RobotPose) {
    let start = start_pose(index, trials);
    let world = World::new(
        &trial_world(world, index),
        venue.clone(),
        &[RobotSetup {
            team: 0,
            player: 1,
            start: learning_start(),
            believed_start: learning_start(),
            plan: learning_plan(),
            awareness,
            accidents: false,
        }],
    );
    (world, start)
}

/// The protocol's start of the test for robot 0: put down at `start` with its
/// self-localization initialised with the mirrored pose; in the walking test it
/// then walks, in the frame of its belief, from the penalty position of the half
/// it believes it is in to the other and back.
pub fn mirror_robot(world: &mut World, test: Test, start: RobotPose) {
    let believed = start.mirrored();
    let near = [believed.x().signum() * dims::PENALTY_MARK_X, 0.0];
    let far = [-near[0], 0.0];
    let plan = match test {
        Test::HeadOnly => Plan::Stand,
        Test::Walking => Plan::Route(vec![near, far, near]),
    };
    world.place(0, start, believed, plan);
}

/// Runs trial `index` of `trials` with the room awareness (if any) in the world.
pub fn run_trial(
    test: Test,
    awareness: Option<&RoomAwarenessParams>,
    protocol: &Protocol,
    venue: &Venue,
    index: usize,
    trials: usize,
) -> TrialOutcome {
    let (mut world, start) =
        single_robot_world(&protocol.world, venue, index, trials, awareness.cloned().into());
    match score_trial::<std::convert::Infallible>(test, protocol, &mut world, start, &mut |w| {
        w.step();
        Ok(())
    }) {
        Ok(outcome) => outcome,
        Err(never) => match never {},
    }
}

/// Runs trial `index` of `trials` with the room awareness in a robot agent
/// alone (no team server), as `options` set it up ([`Method::Paper`] and
/// [`Method::Solo`]): the code a robot runs, on the simulated clock.
pub fn run_agent_trial(
    test: Test,
    protocol: &Protocol,
    venue: &Venue,
    options: &TeamOptions,
    index: usize,
    trials: usize,
) -> anyhow::Result<TrialOutcome> {
    let (mut world, start) = single_robot_world(&protocol.world, venue, index, trials, Awareness::Remote);
    let options = TeamOptions {
        servers: false,
        ..options.clone()
    };
    let mut link = TeamLink::start(options, &[0], &[(0, 1)])?;
    let outcome = score_trial(test, protocol, &mut world, start, &mut |w| link.step(w))?;
    link.stop()?;
    Ok(outcome)
}

/// Runs trial `index` of `trials` of [`Method::Team`]: the robot under test (player
/// 2, learning on its loop first) and four teammates standing at their kick-off
/// positions, all learning, each with its room awareness in a robot agent, a
/// team server, in lock-step over `options.network`. The ball lies in the half of the robot
/// under test, away from the centre, where most teammates see it. Only the robot
/// under test is put down mislocalised.
pub fn run_team_trial(
    test: Test,
    protocol: &Protocol,
    venue: &Venue,
    options: &TeamOptions,
    index: usize,
    trials: usize,
) -> anyhow::Result<TrialOutcome> {
    let start = start_pose(index, trials);
    let mut setups = vec![RobotSetup {
        team: 0,
        player: 2,
        start: learning_start(),
        believed_start: learning_start(),
        plan: learning_plan(),
        awareness: Awareness::Remote,
        accidents: false,
    }];
    for (player, home) in [(1u8, HOMES[0]), (3, HOMES[2]), (4, HOMES[3]), (5, HOMES[4])] {
        let pose = RobotPose::new(home[0], home[1], 0.0);
        setups.push(RobotSetup {
            team: 0,
            player,
            start: pose,
            believed_start: pose,
            plan: Plan::Stand,
            awareness: Awareness::Remote,
            accidents: false,
        });
    }
    let mut world = World::new(&trial_world(&protocol.world, index), venue.clone(), &setups);
    world.set_ball([0.7 * start.x(), 0.3 * start.y()]);
    let robots: Vec<(u8, u8)> = setups.iter().map(|s| (s.team, s.player)).collect();
    let mut link = TeamLink::start(options.clone(), &[0], &robots)?;
    let outcome = score_trial(test, protocol, &mut world, start, &mut |w| link.step(w))?;
    link.stop()?;
    Ok(outcome)
}

/// The protocol on a world whose robot 0 is the robot under test, at the start
/// of its learning loop: learning, then put down at `start` mislocalised, then
/// until the pose has been right for `settle_s` or the limit; `step` advances
/// the world by a tick.
fn score_trial<E>(
    test: Test,
    protocol: &Protocol,
    world: &mut World,
    start: RobotPose,
    step: &mut dyn FnMut(&mut World) -> Result<(), E>,
) -> Result<TrialOutcome, E> {
    let rate_hz = world.params().rate_hz;
    let learn_steps = (protocol.learn_s * rate_hz).round() as u64;
    for _ in 0..learn_steps {
        step(world)?;
    }
    let t0 = world.time();
    mirror_robot(world, test, start);
    let mut commands = Vec::new();
    let mut wrong_signals = 0;
    let mut last_signal: Option<(f64, Command)> = None;
    let mut streak: Option<(f64, Option<(f64, Command)>)> = None;
    let limit_steps = (protocol.limit_s * rate_hz).round() as u64;
    // Wrong signals of every robot count; the resolving signal is the tested robot's.
    let collect = |world: &mut World, commands: &mut Vec<(f64, Command)>, wrong: &mut u32| {
        let mut latest = None;
        for e in world.drain_events() {
            if let EventKind::Command {
                command,
                pose_was_right,
            } = e.kind
            {
                tracing::debug!(
                    time = e.time - t0,
                    robot = e.robot,
                    ?command,
                    pose_was_right,
                    "command"
                );
                if command == Command::FlipPose && pose_was_right {
                    *wrong += 1;
                }
                if e.robot != 0 {
                    continue;
                }
                commands.push((e.time - t0, command));
                if matches!(command, Command::FlipPose | Command::PurgeReflection) {
                    latest = Some((e.time - t0, command));
                }
            }
        }
        latest
    };
    // Commands of the learning phase.
    let _ = collect(world, &mut commands, &mut wrong_signals);
    for _ in 0..limit_steps {
        step(world)?;
        if let Some(s) = collect(world, &mut commands, &mut wrong_signals) {
            last_signal = Some(s);
        }
        let since = world.time() - t0;
        let Some(r) = world.robots().first() else {
            break;
        };
        let (pos, heading) = r.pose_error();
        let right = pos < protocol.correct_m && heading < protocol.correct_rad;
        match (right, streak) {
            (true, None) => {
                // A signal in the last few seconds is what made the pose right.
                let cause = last_signal.filter(|(t, _)| since - t <= 5.0);
                streak = Some((since, cause));
            }
            (false, Some(_)) => streak = None,
            _ => {}
        }
        let route_done = test == Test::HeadOnly || world.route_done(0);
        if let Some((from, _)) = streak {
            if route_done && since - from >= protocol.settle_s {
                break;
            }
        }
    }
    let final_error_m = world.robots().first().map_or(f64::NAN, |r| r.pose_error().0);
    let (correct_s, cause) = match streak {
        Some((from, cause)) => (Some(from), cause),
        None => (None, None),
    };
    Ok(TrialOutcome {
        resolved_by: cause.map(|(_, c)| c),
        signal_s: cause.map(|(t, _)| t),
        correct_s,
        wrong_signals,
        final_error_m,
        commands,
        simulated_s: world.time(),
    })
}

/// The summary of one mode and test, as in the paper's Table 1 and beyond.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Summary {
    pub mode: Method,
    pub test: Test,
    pub trials: usize,
    /// Trials that ended with the correct pose.
    pub correct: usize,
    /// Trials resolved by a flip, by a purge, and not resolved.
    pub flip: usize,
    pub purge: usize,
    pub failed: usize,
    pub wrong_signals: u32,
    /// Median and 95th percentile of the time until the pose is correct (failed
    /// trials count as never); `None` where that percentile is a failed trial.
    pub median_s: Option<f64>,
    pub p95_s: Option<f64>,
    /// Mean time from the mirroring to the resolving signal.
    pub mean_signal_s: Option<f64>,
    /// Mean position error at the end of the correct trials, metres.
    pub mean_error_m: Option<f64>,
    /// Simulated seconds in all trials.
    pub simulated_s: f64,
}

/// Nearest-rank percentile of `values` with `None` as infinity.
pub fn percentile(values: &[Option<f64>], q: f64) -> Option<f64> {
    if values.is_empty() {
        return None;
    }
    let mut v: Vec<f64> = values.iter().map(|x| x.unwrap_or(f64::INFINITY)).collect();
    v.sort_by(f64::total_cmp);
    let rank = ((q * v.len() as f64).ceil() as usize).clamp(1, v.len());
    let x = v[rank - 1];
    x.is_finite().then_some(x)
}

pub fn summarize(mode: Method, test: Test, outcomes: &[TrialOutcome]) -> Summary {
    let correct_times: Vec<Option<f64>> = outcomes.iter().map(|o| o.correct_s).collect();
    let mean = |v: Vec<f64>| (!v.is_empty()).then(|| v.iter().sum::<f64>() / v.len() as f64);
    let flip = outcomes
        .iter()
        .filter(|o| o.resolved_by == Some(Command::FlipPose))
        .count();
    let purge = outcomes
        .iter()
        .filter(|o| o.resolved_by == Some(Command::PurgeReflection))
        .count();
    let correct = outcomes.iter().filter(|o| o.correct_s.is_some()).count();
    Summary {
        mode,
        test,
        trials: outcomes.len(),
        correct,
        flip,
        purge,
        failed: outcomes.len() - correct,
        wrong_signals: outcomes.iter().map(|o| o.wrong_signals).sum(),
        median_s: percentile(&correct_times, 0.5),
        p95_s: percentile(&correct_times, 0.95),
        mean_signal_s: mean(outcomes.iter().filter_map(|o| o.signal_s).collect()),
        mean_error_m: mean(
            outcomes
                .iter()
                .filter(|o| o.correct_s.is_some())
                .map(|o| o.final_error_m)
                .collect(),
        ),
        simulated_s: outcomes.iter().map(|o| o.simulated_s).sum(),
    }
}

/// Runs `trials` trials (`trial(i)` runs trial `i`) on up to `jobs` threads; the
/// outcomes come back in trial order, so the result does not depend on `jobs`.
/// The first error stops the run.
pub fn run_trials<T: Send, E: Send>(
    trials: usize,
    jobs: usize,
    trial: &(dyn Fn(usize) -> Result<T, E> + Sync),
    on_done: &(dyn Fn(usize) + Sync),
) -> Result<Vec<T>, E> {
    let jobs = jobs.clamp(1, trials.max(1));
    let next = std::sync::atomic::AtomicUsize::new(0);
    let failed = std::sync::atomic::AtomicBool::new(false);
    let results = std::sync::Mutex::new((0..trials).map(|_| None).collect::<Vec<_>>());
    std::thread::scope(|scope| {
        for _ in 0..jobs {
            scope.spawn(|| loop {
                let i = next.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
                if i >= trials || failed.load(std::sync::atomic::Ordering::Relaxed) {
                    break;
                }
                let outcome = trial(i);
                if outcome.is_err() {
                    failed.store(true, std::sync::atomic::Ordering::Relaxed);
                }
                if let Ok(mut r) = results.lock() {
                    r[i] = Some(outcome);
                }
                on_done(i);
            });
        }
    });
    results
        .into_inner()
        .unwrap_or_default()
        .into_iter()
        .flatten()
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn percentiles_count_failed_trials_as_never() {
        let v = [Some(1.0), Some(3.0), None, Some(2.0)];
        assert_eq!(percentile(&v, 0.5), Some(2.0));
        assert_eq!(percentile(&v, 0.95), None);
        assert_eq!(percentile(&[], 0.5), None);
    }

    #[test]
    fn the_second_half_of_the_trials_starts_on_the_other_side() {
        assert!(start_pose(0, 20).y() < 0.0);
        assert!(start_pose(9, 20).y() < 0.0);
        assert!(start_pose(10, 20).y() > 0.0);
        assert!(start_pose(2, 5).y() < 0.0 && start_pose(3, 5).y() > 0.0);
    }
}

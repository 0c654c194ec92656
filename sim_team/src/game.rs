//! A five-against-five game: a warm-up in which every robot stands at its
//! kick-off position, correctly localised, and learns the hall; then kick-off,
//! with some robots put down mirrored (a bad start), and play with falls and
//! penalties. Reports per robot the time spent mirrored and the commands sent.

use robot_agent::frames::RobotPose;
use serde::Serialize;

use crate::team::{Pacer, TeamLink, TeamOptions, TeamReport};
use crate::venue::Venue;
use crate::world::{Awareness, EventKind, Plan, RobotSetup, RobotStats, World, WorldParams};

/// Settings of a game.
#[derive(Clone, Debug)]
pub struct GameSettings {
    /// Warm-up (learning at the correct pose) before kick-off, seconds.
    pub warm_up_s: f64,
    /// Playing time after kick-off, seconds.
    pub duration_s: f64,
    /// Where every robot's room awareness runs ([`Awareness::Remote`]: in robot
    /// agents over Zenoh, see [`play_team`]).
    pub awareness: Awareness,
    /// Field players of each team put down mirrored at kick-off.
    pub mirrored_starts: usize,
    /// Robots per team (1 to 5).
    pub robots_per_team: usize,
    /// The world; falls and penalties default to a busy game.
    pub world: WorldParams,
}

impl Default for GameSettings {
    fn default() -> Self {
        Self {
            warm_up_s: 20.0,
            duration_s: 120.0,
            awareness: Awareness::Local(Box::default()),
            mirrored_starts: 1,
            robots_per_team: 5,
            world: WorldParams {
                falls_per_minute: 0.5,
                penalties_per_minute: 0.25,
                penalty_s: 30.0,
                ..WorldParams::default()
            },
        }
    }
}

/// Kick-off positions (own half, team frame) of players 1 to 5; player 1 keeps goal.
pub const HOMES: [[f64; 2]; 5] = [[-4.2, 0.0], [-2.8, 1.2], [-2.8, -1.2], [-1.5, 0.5], [-0.9, -0.6]];

/// The robots of both teams.
pub fn setups(settings: &GameSettings) -> Vec<RobotSetup> {
    let n = settings.robots_per_team.clamp(1, HOMES.len());
    let mut v = Vec::new();
    for team in 0..2u8 {
        for (k, home) in HOMES.iter().take(n).enumerate() {
            // Facing the opponent goal.
            let start = RobotPose::new(home[0], home[1], 0.0);
            v.push(RobotSetup {
                team,
                player: k as u8 + 1,
                start,
                believed_start: start,
                plan: Plan::Stand,
                awareness: settings.awareness.clone(),
                accidents: false,
            });
        }
    }
    v
}

/// One robot's line of the report.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct RobotLine {
    pub team: u8,
    pub player: u8,
    pub started_mirrored: bool,
    #[serde(flatten)]
    pub stats: RobotStats,
    /// Position error at the end, metres.
    pub final_error_m: f64,
}

/// What a game gave.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct GameReport {
    pub robots: Vec<RobotLine>,
    pub score: [u32; 2],
    pub simulated_s: f64,
    /// Goals: time after kick-off and the team that scored.
    pub goals: Vec<(f64, u8)>,
    /// Match mode: team messages per team number the GameController counted,
    /// and of those beyond the budget or longer than 128 bytes.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub messages_sent: Option<std::collections::BTreeMap<u8, u64>>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub messages_over_budget: Option<u64>,
}

/// Plays a game with the room awareness in the world (or none); `on_second` is
/// called with the simulated time after kick-off once per simulated second.
pub fn play(settings: &GameSettings, venue: Venue, on_second: &mut dyn FnMut(f64)) -> GameReport {
    let mut world = World::new(&settings.world, venue, &setups(settings));
    let step = &mut |w: &mut World| {
        w.step();
        Ok::<(), std::convert::Infallible>(())
    };
    match run_game(settings, &mut world, step, on_second) {
        Ok(report) => report,
        Err(never) => match never {},
    }
}

/// Plays a game with every robot's room awareness in a robot agent and a team
/// server per team, in lock-step over `options.network` (`settings.awareness` is taken as
/// [`Awareness::Remote`]). With `pace` the ticks are paced to at most that many
/// simulated seconds per wall second (1: the wall clock, as on robots);
/// otherwise the game runs as fast as the agents answer.
pub fn play_team(
    settings: &GameSettings,
    venue: Venue,
    options: &TeamOptions,
    pace: Option<f64>,
    on_second: &mut dyn FnMut(f64),
) -> anyhow::Result<(GameReport, TeamReport)> {
    let settings = GameSettings {
        awareness: Awareness::Remote,
        ..settings.clone()
    };
    let setups = setups(&settings);
    let mut world = World::new(&settings.world, venue, &setups);
    let robots: Vec<(u8, u8)> = setups.iter().map(|s| (s.team, s.player)).collect();
    let mut link = TeamLink::start(options.clone(), &[0, 1], &robots)?;
    let pacer = Pacer::start(pace);
    let report = run_game(
        &settings,
        &mut world,
        &mut |w| {
            pacer.wait_for(w.time());
            link.step(w)
        },
        on_second,
    )?;
    let team = link.stop()?;
    let mut report = report;
    if options.match_from_s.is_some() {
        let gc = team.gamecontroller.clone().unwrap_or_default();
        report.messages_sent = Some(
            options
                .team_numbers
                .iter()
                .map(|&t| (t, gc.messages.get(&t).copied().unwrap_or(0)))
                .collect(),
        );
        report.messages_over_budget =
            Some(gc.messages_over_budget.values().sum::<u64>() + gc.messages_oversized.values().sum::<u64>());
    }
    Ok((report, team))
}

/// Warm-up, kick-off with the mirrored starts, play; `step` advances the world.
fn run_game<E>(
    settings: &GameSettings,
    world: &mut World,
    step: &mut dyn FnMut(&mut World) -> Result<(), E>,
    on_second: &mut dyn FnMut(f64),
) -> Result<GameReport, E> {
    let rate = settings.world.rate_hz;
    for _ in 0..(settings.warm_up_s * rate).round() as u64 {
        step(world)?;
    }
    let kick_off = world.time();
    let n = world.robots().len();
    let per_team = n / 2;
    let mut mirrored = vec![false; n];
    for i in 0..n {
        let field_player_rank = i % per_team.max(1);
        let Some(r) = world.robot_mut(i) else { continue };
        r.plan = Plan::Play {
            home: HOMES[field_player_rank],
            goalkeeper: r.player == 1,
        };
        r.set_accidents(true);
        r.stats = RobotStats::default();
        // Field players 2, 3, ... of each team start mirrored.
        if field_player_rank >= 1 && field_player_rank <= settings.mirrored_starts {
            r.mislocalize();
            mirrored[i] = true;
        }
    }
    let _ = world.drain_events();
    let mut goals = Vec::new();
    let steps = (settings.duration_s * rate).round() as u64;
    for k in 0..steps {
        step(world)?;
        for e in world.drain_events() {
            if let EventKind::Goal { team } = e.kind {
                goals.push((e.time - kick_off, team));
            }
        }
        if (k + 1) % (rate.round() as u64).max(1) == 0 {
            on_second(world.time() - kick_off);
        }
    }
    let robots = world
        .robots()
        .iter()
        .zip(&mirrored)
        .map(|(r, &m)| RobotLine {
            team: r.team,
            player: r.player,
            started_mirrored: m,
            stats: r.stats,
            final_error_m: r.pose_error().0,
        })
        .collect();
    Ok(GameReport {
        robots,
        score: world.score,
        simulated_s: world.time() - kick_off,
        goals,
        messages_sent: None,
        messages_over_budget: None,
    })
}

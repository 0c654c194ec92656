//! One challenge trial: the game, the learning, the event, the measurement.

use std::f64::consts::PI;

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};
use robot_agent::frames::RobotPose;
use robot_agent::Command;

use super::{ChallengeOutcome, ChallengeSettings, Condition, EventKind};
use crate::experiment::{trial_world, Method};
use crate::game::HOMES;
use crate::team::{TeamLink, TeamOptions};
use crate::venue::Venue;
use crate::world::{
    Awareness, CameraResponse, Crowd, Event, EventKind as WorldEvent, HeadMode, Plan, RobotSetup, World,
};

/// The robot under test of trial `index`: team 0's field players 2 to 5 in turn.
fn subject(index: usize) -> usize {
    1 + index % 4
}

/// The event of trial `index` in `condition`: the settings', or falls, lost
/// poses and substitutes in turn (each with every subject), or condition 2's.
fn event_of(condition: Condition, settings: &ChallengeSettings, index: usize) -> EventKind {
    if let Some(e) = settings.event {
        return e;
    }
    if condition == Condition::LearnedInPlay {
        return EventKind::PlacedFar;
    }
    match (index / 4) % 3 {
        0 => EventKind::Fall,
        1 => EventKind::LostPose,
        _ => EventKind::Substitute,
    }
}

/// The hall of trial `index`.
fn hall(
    condition: Condition,
    likeness: Option<f64>,
    settings: &ChallengeSettings,
    venue: Option<&Venue>,
    index: usize,
) -> Venue {
    let seed = settings
        .hall_seed
        .wrapping_add(index as u64 % settings.halls.max(1));
    match (condition, venue) {
        (Condition::NearSymmetric, _) => Venue::near_symmetric(seed, likeness.unwrap_or(0.0)),
        (Condition::Crowded, None) => Venue::with_neighbours(seed),
        (_, Some(v)) => v.clone(),
        (_, None) => Venue::procedural(seed),
    }
}

/// The room-awareness parameters of `mode`'s robots in `hall` (`None`: no room
/// awareness): the mode's own, the walls measured at set-up where the settings
/// ask for them (`solo` and `team`), then the settings' layers.
fn awareness_of(
    mode: Method,
    settings: &ChallengeSettings,
    hall: &Venue,
) -> anyhow::Result<Option<robot_agent::RoomAwarenessParams>> {
    let Some(mut p) = mode.awareness()? else {
        return Ok(None);
    };
    if settings.measured_walls && matches!(mode, Method::Solo | Method::Team) {
        p.tiles.walls = Some(
            hall.measured_walls()
                .ok_or_else(|| anyhow::anyhow!("the hall has no walls to measure along the field's axes"))?,
        );
        // Set here, not read from a layer: checked as a layer's would be.
        p.validate()?;
    }
    if settings.layers.is_empty() {
        return Ok(Some(p));
    }
    let layers: Vec<(&str, &str)> = settings
        .layers
        .iter()
        .map(|(t, o)| (t.as_str(), o.as_str()))
        .collect();
    Ok(Some(robot_agent::RoomAwarenessParams::layered(&p, &layers)?))
}

/// A camera's response drawn around the nominal with `spread`'s deviations.
fn draw_camera(rng: &mut ChaCha8Rng, spread: CameraResponse) -> CameraResponse {
    let mut n = |sigma: f64| {
        Normal::new(0.0, sigma.max(1e-12))
            .map(|d| d.sample(rng))
            .unwrap_or(0.0)
    };
    CameraResponse {
        gain: (1.0 + n(spread.gain)).clamp(0.6, 1.4),
        white_balance: [n(spread.white_balance[0]), n(spread.white_balance[1])],
    }
}

/// What the trial watches while the world runs.
struct Watch {
    wrong_signals: u32,
    robot_s: f64,
    /// Of it, the time of the robots other than the one under test.
    others_robot_s: f64,
    streak_since: Option<f64>,
}

/// Runs trial `index` of `condition` (at `likeness` for condition 6) with
/// `mode`; `venue` replaces the procedural halls (not condition 6's; in
/// condition 5 the crowd comes without neighbouring fields). `options` are
/// the team's (in memory: the run repeats bit for bit); their parameters are
/// replaced by the mode's.
pub fn run_trial(
    condition: Condition,
    likeness: Option<f64>,
    mode: Method,
    settings: &ChallengeSettings,
    venue: Option<&Venue>,
    options: &TeamOptions,
    index: usize,
) -> anyhow::Result<ChallengeOutcome> {
    let mut params = trial_world(&settings.world, index);
    params.falls_per_minute = settings.falls_per_minute;
    let mut rng = ChaCha8Rng::seed_from_u64(params.seed ^ 0x0C4A_11E6);
    let hall = hall(condition, likeness, settings, venue, index);
    let subject = subject(index);
    let event = event_of(condition, settings, index);
    tracing::debug!(
        ?condition,
        ?likeness,
        ?mode,
        index,
        subject,
        ?event,
        "challenge: a trial starts"
    );
    let awareness = awareness_of(mode, settings, &hall)
        .map_err(|e| anyhow::anyhow!("{}: trial {index}: {e}", condition.name()))?;
    let mut setups = Vec::new();
    for team in 0..2u8 {
        for (k, home) in HOMES.iter().enumerate() {
            let start = RobotPose::new(home[0], home[1], 0.0);
            setups.push(RobotSetup {
                team,
                player: k as u8 + 1,
                start,
                believed_start: start,
                plan: Plan::Stand,
                awareness: if team == 0 && awareness.is_some() {
                    Awareness::Remote
                } else {
                    Awareness::None
                },
                accidents: !(team == 0 && k == subject),
            });
        }
    }
    let neighbours = hall.neighbour_fields.clone();
    let mut world = World::new(&params, hall, &setups);
    if condition == Condition::Crowded {
        world.set_crowd(Crowd::hall(params.seed, settings.crowd_per_metre, &neighbours));
    }
    if condition == Condition::AnotherCamera {
        for i in 0..HOMES.len() {
            let camera = draw_camera(&mut rng, settings.camera_spread);
            if let Some(r) = world.robot_mut(i) {
                r.camera_response = camera;
            }
        }
    }
    let mut link = match &awareness {
        Some(p) => {
            let robots: Vec<(u8, u8)> = (1..=HOMES.len() as u8).map(|p| (0, p)).collect();
            let options = TeamOptions {
                params: p.clone(),
                servers: mode == Method::Team,
                ..options.clone()
            };
            Some(TeamLink::start(options, &[0], &robots)?)
        }
        None => None,
    };
    let mut watch = Watch {
        wrong_signals: 0,
        robot_s: 0.0,
        others_robot_s: 0.0,
        streak_since: None,
    };
    let dt = 1.0 / params.rate_hz;
    let correct = |w: &World| {
        w.robots().get(subject).is_some_and(|r| {
            let (pos, heading) = r.pose_error();
            pos < settings.correct_m && heading < settings.correct_rad
        })
    };
    let mut step = |world: &mut World, watch: &mut Watch| -> anyhow::Result<Vec<Event>> {
        match link.as_mut() {
            Some(l) => l.step(world)?,
            None => world.step(),
        }
        let events = world.drain_events();
        for e in &events {
            let ours = world.robots().get(e.robot).is_some_and(|r| r.team == 0);
            if let (
                WorldEvent::Command {
                    command: Command::FlipPose,
                    pose_was_right: true,
                },
                true,
            ) = (e.kind, ours)
            {
                tracing::debug!(time = e.time, robot = e.robot, "challenge: a wrong flip");
                watch.wrong_signals += 1;
            }
        }
        let on_field = |others: bool| {
            world
                .robots()
                .iter()
                .enumerate()
                .filter(|(i, r)| r.team == 0 && r.on_field() && (!others || *i != subject))
                .count() as f64
        };
        watch.robot_s += dt * on_field(false);
        watch.others_robot_s += dt * on_field(true);
        let t = world.time();
        watch.streak_since = match (correct(world), watch.streak_since) {
            (true, None) => Some(t),
            (true, s) => s,
            (false, _) => None,
        };
        Ok(events)
    };
    let play = |world: &mut World| {
        for i in 0..world.robots().len() {
            if let Some(r) = world.robot_mut(i) {
                let home = HOMES[usize::from(r.player.saturating_sub(1)) % HOMES.len()];
                r.plan = Plan::Play {
                    home,
                    goalkeeper: r.player == 1,
                };
                if r.team == 0 {
                    r.head_mode = HeadMode::OnBall;
                    r.honours_glances = settings.active_gaze;
                }
            }
        }
    };
    let run_for = |world: &mut World,
                   watch: &mut Watch,
                   seconds: f64,
                   step: &mut dyn FnMut(&mut World, &mut Watch) -> anyhow::Result<Vec<Event>>|
     -> anyhow::Result<()> {
        let end = world.time() + seconds - 1e-9;
        while world.time() < end {
            step(world, watch)?;
        }
        Ok(())
    };

    // Learning.
    if condition == Condition::LearnedInPlay {
        play(&mut world);
        run_for(&mut world, &mut watch, settings.learn_in_play_s, &mut step)?;
    } else {
        run_for(&mut world, &mut watch, settings.warm_up_s, &mut step)?;
        play(&mut world);
    }
    if condition == Condition::AnotherDay {
        world.set_lighting(settings.other_day);
    }
    let delay = rng
        .random_range(settings.event_after_s[0]..=settings.event_after_s[1].max(settings.event_after_s[0]));
    run_for(&mut world, &mut watch, delay, &mut step)?;

    // The event.
    if condition == Condition::AnotherCamera {
        let camera = draw_camera(&mut rng, settings.camera_spread);
        if let Some(r) = world.robot_mut(subject) {
            r.camera_response = camera;
        }
    }
    let t0 = match event {
        EventKind::Fall => {
            let turn = rng.random_range(2.4..PI) * if rng.random_bool(0.5) { 1.0 } else { -1.0 };
            world.knock_down_turning(subject, Some(turn));
            wait_for(&mut world, &mut watch, 15.0, &mut step, |e| {
                e.robot == subject && e.kind == WorldEvent::GotUp
            })?
        }
        EventKind::LostPose => {
            if let Some(r) = world.robot_mut(subject) {
                r.mislocalize();
            }
            Some(world.time())
        }
        EventKind::Substitute => {
            world.bench(subject, world.time() + 5.0);
            let back = wait_for(&mut world, &mut watch, 10.0, &mut step, |e| {
                e.robot == subject && e.kind == WorldEvent::Unpenalised
            })?;
            if let Some(r) = world.robot_mut(subject) {
                r.mislocalize();
            }
            back
        }
        EventKind::PlacedFar => {
            let now = world.robots().get(subject).map(|r| (r.truth, r.plan.clone()));
            if let Some((p, plan)) = now {
                let heading = rng.random_range(-PI..PI);
                let truth = RobotPose::new(-p.x(), -p.y(), heading);
                world.place(subject, truth, truth.mirrored(), plan);
            }
            Some(world.time())
        }
    };
    let Some(t0) = t0 else {
        anyhow::bail!("{}: trial {index}: the event did not happen", condition.name());
    };
    // A pose right at the event counts from the event.
    watch.streak_since = correct(&world).then_some(t0);
    let end = t0 + settings.limit_s;
    let held = |w: &Watch, t: f64| w.streak_since.is_some_and(|s| t - s >= settings.settle_s);
    while world.time() < end - 1e-9 && !held(&watch, world.time()) {
        step(&mut world, &mut watch)?;
    }
    let now = world.time();
    let time_s = watch
        .streak_since
        .filter(|_| held(&watch, now))
        .map(|s| (s - t0).max(0.0));
    // The game goes on after the pose counted as correct: what the robots do
    // then counts too.
    let wrong_before = watch.wrong_signals;
    let mut wrong_at_end = false;
    if time_s.is_some() && settings.watch_after_s > 0.0 {
        let end = now + settings.watch_after_s;
        while world.time() < end - 1e-9 {
            step(&mut world, &mut watch)?;
        }
        wrong_at_end = !correct(&world);
    }
    let now = world.time();
    let (mut on_ball, mut away, mut glances) = (0.0, 0.0, 0.0);
    for r in world.robots().iter().filter(|r| r.team == 0) {
        on_ball += r.gaze.on_ball_mode_s;
        away += r.gaze.away_s;
        glances += r.gaze.glance_s;
    }
    let others_mirrored_s: f64 = world
        .robots()
        .iter()
        .enumerate()
        .filter(|(i, r)| r.team == 0 && *i != subject)
        .map(|(_, r)| r.stats.mirrored_s)
        .sum();
    if let Some(l) = link {
        l.stop()?;
    }
    Ok(ChallengeOutcome {
        index,
        event,
        time_s,
        wrong_signals: watch.wrong_signals,
        robot_s: watch.robot_s,
        head_on_ball_s: on_ball,
        head_away_s: away,
        head_glance_s: glances,
        simulated_s: now,
        others_robot_s: watch.others_robot_s,
        others_mirrored_s,
        watch_after_s: settings.watch_after_s,
        wrong_after_correct: watch.wrong_signals - wrong_before,
        wrong_at_end,
    })
}

/// Steps until an event matches (its time) or `limit_s` passed (`None`).
fn wait_for(
    world: &mut World,
    watch: &mut Watch,
    limit_s: f64,
    step: &mut dyn FnMut(&mut World, &mut Watch) -> anyhow::Result<Vec<Event>>,
    want: impl Fn(&Event) -> bool,
) -> anyhow::Result<Option<f64>> {
    let end = world.time() + limit_s;
    while world.time() < end {
        if let Some(e) = step(world, watch)?.into_iter().find(|e| want(e)) {
            return Ok(Some(e.time));
        }
    }
    Ok(None)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn measured_walls_go_to_solo_and_team_under_the_layers_and_never_to_the_published_method() {
        let hall = Venue::with_neighbours(2);
        let walls = |mode: Method, settings: &ChallengeSettings| {
            awareness_of(mode, settings, &hall)
                .expect("parameters")
                .map(|p| p.tiles.walls)
        };
        let off = ChallengeSettings::default();
        let on = ChallengeSettings {
            measured_walls: true,
            ..ChallengeSettings::default()
        };
        assert_eq!(
            walls(Method::Solo, &off),
            Some(None),
            "off by default: the cylinder"
        );
        assert_eq!(walls(Method::Solo, &on), Some(Some([9.0, 13.0])));
        assert_eq!(walls(Method::Team, &on), Some(Some([9.0, 13.0])));
        assert_eq!(walls(Method::Paper, &on), Some(None), "the paper's cylinder");
        assert_eq!(walls(Method::SlOnly, &on), None);
        // A layer's own measurement wins.
        let layered = ChallengeSettings {
            layers: vec![("[tiles]\nwalls = [8.5, 12.0]\n".into(), "w.toml".into())],
            ..on.clone()
        };
        assert_eq!(walls(Method::Solo, &layered), Some(Some([8.5, 12.0])));
        // A hall without walls along an axis cannot be measured: said, not guessed.
        let mut open = Venue::procedural(2);
        open.walls.remove(1);
        let e = awareness_of(Method::Solo, &on, &open)
            .expect_err("no walls")
            .to_string();
        assert!(e.contains("no walls"), "{e}");
        // Walls beyond what the room awareness takes are refused, as in a file.
        let mut vast = Venue::procedural(2);
        for w in &mut vast.walls {
            for p in [&mut w.from, &mut w.to] {
                p[0] *= 20.0;
                p[1] *= 20.0;
            }
        }
        let e = awareness_of(Method::Solo, &on, &vast)
            .expect_err("too far")
            .to_string();
        assert!(e.contains("walls"), "{e}");
    }
}

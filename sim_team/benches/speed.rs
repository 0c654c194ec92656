//! How much faster than real time the simulator runs a five-robot team with
//! rendering and room awareness (each robot's agent and the team's server on
//! the in-memory bus, as `sim_team game` runs them), on one thread. Prints the ratio of simulated to
//! wall-clock time at the experiments' settings (320x240, 10 Hz) and at the NAO's
//! full 640x480 at 30 Hz, and the cost of one rendered frame.
//!
//! `cargo bench -p sim_team --bench speed` (target: at least 10x at 320x240, 10 Hz);
//! `-- --seconds S` sets the simulated seconds of each team run, `-- --team-only`
//! runs only the one at 320x240.

use std::time::Instant;

use robot_agent::camera::{camera_pose, CameraParams, HeadAngles, Intrinsics, TorsoTilt};
use robot_agent::frames::RobotPose;
use robot_agent::yuyv::YuyvBuffer;
use sim_team::game::{setups, GameSettings, HOMES};
use sim_team::render::{Effects, Renderer};
use sim_team::team::{TeamLink, TeamOptions};
use sim_team::venue::Venue;
use sim_team::world::{Awareness, Disturbances, Plan, World, WorldParams};

fn team_ratio(width: u32, height: u32, rate_hz: f64, seconds: f64) -> (Vec<f64>, Vec<f64>) {
    let settings = GameSettings {
        robots_per_team: 5,
        awareness: Awareness::Remote,
        world: WorldParams {
            width,
            height,
            rate_hz,
            disturbances: Disturbances::COMPETITION,
            falls_per_minute: 0.5,
            penalties_per_minute: 0.25,
            ..WorldParams::default()
        },
        ..GameSettings::default()
    };
    // One team of five on the field (the opponents' robots are not simulated here).
    let team: Vec<_> = setups(&settings).into_iter().filter(|s| s.team == 0).collect();
    let mut world = World::new(&settings.world, Venue::procedural(1), &team);
    let robots: Vec<(u8, u8)> = team.iter().map(|s| (s.team, s.player)).collect();
    let mut link = TeamLink::start(TeamOptions::default(), &[0], &robots).expect("the team starts");
    for (i, home) in HOMES.iter().enumerate() {
        if let Some(r) = world.robot_mut(i) {
            r.plan = Plan::Play {
                home: *home,
                goalkeeper: i == 0,
            };
            r.set_accidents(true);
        }
    }
    // Warm up caches and the model.
    for _ in 0..(2.0 * rate_hz) as usize {
        link.step(&mut world).expect("a tick");
    }
    // The run in chunks, each timed on its own: this machine's speed varies from
    // minute to minute (it is shared), and the spread of the chunks shows by how
    // much while the run lasts.
    let steps = ((seconds / CHUNKS as f64) * rate_hz).max(1.0) as usize;
    let mut ratios = Vec::with_capacity(CHUNKS);
    let mut per_frame = Vec::with_capacity(CHUNKS);
    for _ in 0..CHUNKS {
        let start = Instant::now();
        for _ in 0..steps {
            link.step(&mut world).expect("a tick");
        }
        let wall = start.elapsed().as_secs_f64();
        ratios.push(steps as f64 / rate_hz / wall);
        per_frame.push(wall / (steps as f64 * team.len() as f64));
    }
    (ratios, per_frame)
}

/// Chunks of each team run.
const CHUNKS: usize = 6;

fn median(values: &[f64]) -> f64 {
    let mut v = values.to_vec();
    v.sort_by(f64::total_cmp);
    let n = v.len();
    if n % 2 == 1 {
        v[n / 2]
    } else {
        (v[n / 2 - 1] + v[n / 2]) / 2.0
    }
}

fn render_ms(width: u32, height: u32) -> f64 {
    let params = CameraParams::default();
    let mut renderer = Renderer::new(Intrinsics::from_params(&params).scaled_to(width, height));
    let venue = Venue::procedural(1);
    let mut img = YuyvBuffer {
        width: 0,
        height: 0,
        data: Vec::new(),
    };
    let n = 200;
    let start = Instant::now();
    for k in 0..n {
        let pose = RobotPose::new(-3.2, -3.5, 1.57);
        let head = HeadAngles {
            yaw: -1.5 + 3.0 * f64::from(k) / f64::from(n),
            pitch: 0.15,
        };
        let cam = camera_pose(&pose, head, TorsoTilt::default(), &params);
        renderer.render(&venue, &cam, &[], &Effects::default(), &mut img);
    }
    start.elapsed().as_secs_f64() * 1e3 / f64::from(n)
}

fn main() {
    // `cargo test --benches` runs this with `--bench`-less arguments; keep it short then.
    let args: Vec<String> = std::env::args().collect();
    let quick = !args.iter().any(|a| a == "--bench");
    // `--seconds S`: simulated seconds of each team run; `--team-only`: only the
    // team run at 320x240 (for instruction counts under valgrind, say).
    let seconds = args
        .iter()
        .position(|a| a == "--seconds")
        .and_then(|i| args.get(i + 1))
        .and_then(|s| s.parse::<f64>().ok())
        .unwrap_or(if quick { 2.0 } else { 30.0 });
    if args.iter().any(|a| a == "--team-only") {
        let (ratios, _) = team_ratio(320, 240, 10.0, seconds);
        println!(
            "five robots, 320x240 at 10 Hz: {:.1}x real time (median of {CHUNKS} chunks)",
            median(&ratios)
        );
        return;
    }
    println!(
        "render only, empty field: {:.2} ms per 320x240 frame, {:.2} ms per 640x480 frame",
        render_ms(320, 240),
        render_ms(640, 480)
    );
    for (w, h, hz) in [(320, 240, 10.0), (640, 480, 30.0)] {
        let (ratios, per_frame) = team_ratio(w, h, hz, seconds);
        let lo = ratios.iter().copied().fold(f64::INFINITY, f64::min);
        let hi = ratios.iter().copied().fold(f64::NEG_INFINITY, f64::max);
        println!(
            "five robots, {w}x{h} at {hz} Hz, rendering + percepts + localization + room awareness: \
             {:.1}x real time on one thread (median of {CHUNKS} chunks of {:.0} s; {lo:.1}x to {hi:.1}x; \
             {:.2} ms per robot frame)",
            median(&ratios),
            seconds / CHUNKS as f64,
            median(&per_frame) * 1e3
        );
    }
}

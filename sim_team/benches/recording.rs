//! What a robot's recording costs, per setting: megabytes per robot in a
//! 10-minute half and the recorder's CPU time per frame, at the NAO's 640x480
//! and 30 Hz. One simulated field player plays (walking, head scanning, falls
//! and penalties as in `sim_team game`); its agent's every frame goes to one
//! recorder per setting, side by side in the same run, each timed on its own.
//!
//! `cargo bench -p sim_team --bench recording` (60 simulated seconds, sizes
//! scaled to 600 s); `-- --seconds 600` records a whole half.

use std::path::PathBuf;
use std::time::{Duration, Instant};

use robot_agent::agent::{Agent, AgentConfig, Event};
use robot_agent::record::{ChunkCompression, ImageFormat, RecordOptions, Recorder};
use sim_team::game::{setups, GameSettings, HOMES};
use sim_team::team::frame_message;
use sim_team::venue::Venue;
use sim_team::world::{Awareness, Disturbances, Plan, RemoteAnswer, World, WorldParams};

/// A half, seconds.
const HALF_S: f64 = 600.0;

/// The settings compared, by name.
fn settings() -> Vec<(&'static str, RecordOptions)> {
    let base = RecordOptions::default();
    let jpeg = |quality, every| RecordOptions {
        images: ImageFormat::Jpeg,
        jpeg_quality: quality,
        image_every: every,
        ..base
    };
    vec![
        ("raw, zstd (default)", base),
        (
            "raw, lz4",
            RecordOptions {
                compression: ChunkCompression::Lz4,
                ..base
            },
        ),
        ("jpeg 80, every frame", jpeg(80, 1)),
        ("jpeg 50, every frame", jpeg(50, 1)),
        ("jpeg 80, every 10th frame", jpeg(80, 10)),
        (
            "no images",
            RecordOptions {
                images: ImageFormat::None,
                ..base
            },
        ),
    ]
}

struct Candidate {
    name: &'static str,
    path: PathBuf,
    recorder: Option<Recorder>,
    time: Duration,
}

fn main() -> anyhow::Result<()> {
    // `cargo test --benches` runs this without `--bench`; keep it short then.
    let args: Vec<String> = std::env::args().collect();
    let quick = !args.iter().any(|a| a == "--bench");
    let seconds = args
        .iter()
        .position(|a| a == "--seconds")
        .and_then(|i| args.get(i + 1))
        .and_then(|s| s.parse::<f64>().ok())
        .unwrap_or(if quick { 1.0 } else { 60.0 });
    let (width, height, rate_hz) = if quick { (64, 48, 30.0) } else { (640, 480, 30.0) };
    let game = GameSettings {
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
    // One field player of team 1 (player 2).
    let one: Vec<_> = setups(&game)
        .into_iter()
        .filter(|s| s.team == 0 && s.player == 2)
        .collect();
    anyhow::ensure!(one.len() == 1, "no player 2 in the game's set-up");
    let mut world = World::new(&game.world, Venue::procedural(1), &one);
    if let Some(r) = world.robot_mut(0) {
        r.plan = Plan::Play {
            home: HOMES[1],
            goalkeeper: false,
        };
        r.set_accidents(true);
    }
    let dir = std::env::temp_dir().join(format!("ra-bench-recording-{}", std::process::id()));
    std::fs::create_dir_all(&dir)?;
    let mut candidates = Vec::new();
    for (k, (name, options)) in settings().into_iter().enumerate() {
        let config = AgentConfig {
            record_options: options,
            ..AgentConfig::new(1, 2, robot_agent::params::RoomAwarenessParams::default())
        };
        let path = dir.join(format!("setting{k}.mcap"));
        let recorder = Some(Recorder::create(&path, &config)?);
        candidates.push(Candidate {
            name,
            path,
            recorder,
            time: Duration::ZERO,
        });
    }
    let mut agent = Agent::new(AgentConfig::new(
        1,
        2,
        robot_agent::params::RoomAwarenessParams::default(),
    ));
    let mut agent_time = Duration::ZERO;
    let mut frames = 0u64;
    let steps = (seconds * rate_hz).round() as u64;
    for _ in 0..steps {
        let mut answers = Vec::new();
        for f in world.sense() {
            let time_ms = (f.time * 1000.0).round() as u64;
            let msg = frame_message(&f);
            // The order of the settings changes every frame, so that none
            // always runs on a cache another one warmed.
            let n = candidates.len();
            for i in 0..n {
                let c = &mut candidates[(i + frames as usize) % n];
                if let Some(r) = &mut c.recorder {
                    let start = Instant::now();
                    r.input(&msg, time_ms)?;
                    c.time += start.elapsed();
                }
            }
            let start = Instant::now();
            let effects = agent.handle(Event::Frame {
                msg,
                time_ms,
                wall_ms: time_ms,
            });
            agent_time += start.elapsed();
            if let Some(result) = robot_agent::agent::frame_result(&effects) {
                for i in 0..n {
                    let c = &mut candidates[(i + frames as usize) % n];
                    if let Some(r) = &mut c.recorder {
                        let start = Instant::now();
                        r.result(&result, time_ms, agent.last_output(), agent.room_awareness())?;
                        c.time += start.elapsed();
                    }
                }
                answers.push(RemoteAnswer::from_result(f.robot, &result));
            }
            frames += 1;
        }
        world.act(&answers);
    }
    anyhow::ensure!(frames > 0, "no frames");
    let scale = HALF_S / seconds;
    println!(
        "one field player at {width}x{height}, {rate_hz} Hz, {seconds} simulated s ({frames} frames); \
         MB per robot per 10-minute half{}; the agent's own logic {:.2} ms per frame",
        if (scale - 1.0).abs() > 1e-9 {
            format!(" (the run's size times {scale:.1})")
        } else {
            String::new()
        },
        agent_time.as_secs_f64() * 1e3 / frames as f64
    );
    println!(
        "{:<28} {:>12} {:>14} {:>18}",
        "setting", "MB per half", "ms per frame", "x the agent's own"
    );
    for c in &mut candidates {
        let started = Instant::now();
        if let Some(r) = c.recorder.take() {
            r.finish(agent.room_awareness())?;
        }
        c.time += started.elapsed();
        let bytes = std::fs::metadata(&c.path)?.len() as f64;
        let per_frame = c.time.as_secs_f64() / frames as f64;
        println!(
            "{:<28} {:>12.0} {:>14.3} {:>18.2}",
            c.name,
            bytes * scale / 1e6,
            per_frame * 1e3,
            c.time.as_secs_f64() / agent_time.as_secs_f64().max(1e-12)
        );
    }
    std::fs::remove_dir_all(&dir).ok();
    Ok(())
}

//! What authenticating a message costs: sealing (encode, then a robot's keyed
//! BLAKE3 MAC or the server's Ed25519ph signature) and opening (check, decode,
//! freshness) a status and a 320x240 camera frame, each beside the same message
//! unauthenticated.
//!
//! `cargo bench -p protocol --bench seal`

use criterion::{criterion_group, criterion_main, Criterion};
use protocol::auth::{Opener, Sealer, TeamKeys, DEFAULT_MAX_SKEW_MS, SERVER};
use protocol::{Body, FrameInputMsg, Pose, RobotStatus};

fn status() -> Body {
    Body::Status(RobotStatus {
        pose: Pose {
            x: 1.0,
            y: -2.0,
            theta: 0.3,
        },
        spread: 0.1,
        confidence_current: 0.9,
        confidence_mirrored: 0.05,
        ..RobotStatus::default()
    })
}

fn frame() -> Body {
    Body::FrameInput(FrameInputMsg {
        tick: 1,
        width: 320,
        height: 240,
        yuyv: vec![128; 320 * 240 * 2],
        pose: Pose::default(),
        spread: 0.1,
        reflection_share: 0.0,
        heading_spread: 0.1,
        head_yaw: 0.0,
        head_pitch: 0.3,
        odometry_rotation: 0.0,
        torso_roll: 0.0,
        torso_pitch: 0.0,
        localization_reset: false,
        fallen: false,
        penalised: false,
        occluders: Vec::new(),
        ball: None,
    })
}

fn bench(c: &mut Criterion) {
    let keys = TeamKeys::generate(5, 1..=2).unwrap_or_else(|e| panic!("{e}"));
    let now = protocol::auth::wall_ms();
    for (name, body) in [("status", status()), ("frame 320x240", frame())] {
        // A robot's message (MAC), the server's (signature), none.
        for (how, speaker, key) in [
            ("robot MAC", 1, "spl/team/5/robot/1/status"),
            ("server signature", SERVER, "spl/team/5/server/ball"),
            ("unauthenticated", 1, "spl/team/5/robot/1/status"),
        ] {
            let label = format!("{name}, {how}");
            let mut sealer = match how {
                "robot MAC" => Sealer::signed(keys.players[&1].clone()),
                "server signature" => Sealer::signed(keys.server.clone()),
                _ => Sealer::insecure(5, 1),
            };
            c.bench_function(&format!("seal {label}"), |b| {
                b.iter(|| sealer.seal(key, 0, now, body.clone()))
            });
            let mut opener = if how == "unauthenticated" {
                Opener::insecure(5, DEFAULT_MAX_SKEW_MS)
            } else {
                Opener::signed(keys.roster.clone(), keys.mac_keys(), DEFAULT_MAX_SKEW_MS)
            };
            // Fresh messages, so the replay window accepts each once.
            let messages: Vec<Vec<u8>> = (0..4096)
                .map(|_| sealer.seal(key, 0, now, body.clone()).unwrap_or_default())
                .collect();
            let mut i = 0;
            c.bench_function(&format!("open {label}"), |b| {
                b.iter(|| {
                    i = (i + 1) % messages.len();
                    // After the first pass they are replays: refused after
                    // every check, which costs the same.
                    let _ = opener.open(key, speaker, &messages[i], now);
                })
            });
        }
    }
}

criterion_group!(benches, bench);
criterion_main!(benches);

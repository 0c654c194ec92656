//! One trial of the paper's first test: a robot beside the field learns the hall at
//! its correct pose while moving only its head, then its self-localization is set
//! to the mirrored pose; the room awareness must bring it back.

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use robot_agent::camera::{camera_pose, HeadAngles, Intrinsics, TorsoTilt};
use robot_agent::frames::RobotPose;
use robot_agent::image::YuyvBuffer;
use robot_agent::{Command, FrameInput, RobotState, RoomAwareness, RoomAwarenessParams, SelfLocalization};
use sim_team::localization::{LocalizationParams, MonteCarloLocalization};
use sim_team::perception::{perceive, PerceptionParams};
use sim_team::render::{Effects, Renderer};
use sim_team::venue::Venue;

fn head_at(t: f64) -> HeadAngles {
    let phase = (t / 6.0).fract();
    let tri = if phase < 0.5 {
        4.0 * phase - 1.0
    } else {
        3.0 - 4.0 * phase
    };
    HeadAngles {
        yaw: 1.5 * tri,
        pitch: 0.15,
    }
}

#[test]
fn the_room_awareness_flips_a_mirrored_self_localization_beside_the_field() {
    let params = RoomAwarenessParams::default();
    let venue = Venue::procedural(1);
    let renderer = Renderer::new(Intrinsics::from_params(&params.camera).scaled_to(320, 240));
    let mut ra = RoomAwareness::new(&params);
    let truth = RobotPose::new(-3.2, -3.5, std::f64::consts::FRAC_PI_2);
    let mut mcl = MonteCarloLocalization::new(&LocalizationParams::default(), truth);
    let mut rng = ChaCha8Rng::seed_from_u64(3);
    let mut percepts = Vec::new();
    let mut img = YuyvBuffer::filled(2, 2, [0, 128, 128]).unwrap();
    let perception = PerceptionParams::default();
    let dt: f64 = 0.1;
    let mut t: f64 = 0.0;
    let mut first_flip = None;
    let mut wrong_signals = 0;
    let mirrored_at = 20.0;
    while t < 50.0 {
        if (t - mirrored_at).abs() < dt / 2.0 {
            mcl.reset_to(truth.mirrored(), 0.05, 0.05);
        }
        let head = head_at(t);
        let cam = camera_pose(&truth, head, TorsoTilt::default(), &params.camera);
        renderer.render(&venue, &cam, &[], &Effects::default(), &mut img);
        perceive(&perception, &truth, head.yaw, &mut rng, &mut percepts);
        mcl.predict(0.0, 0.0, 0.0);
        mcl.correct(&percepts);
        let estimate = mcl.estimate();
        let out = ra.update(&FrameInput {
            time: t,
            image: img.view(),
            pose: estimate,
            head,
            torso: TorsoTilt::default(),
            camera_height: None,
            odometry_rotation: 0.0,
            occluders: &[],
            state: RobotState {
                localization_spread: mcl.spread(),
                reflection_share: mcl.reflection_share(),
                ..RobotState::default()
            },
        });
        if let Some(c) = out.command {
            let was_right = (estimate.x() - truth.x()).hypot(estimate.y() - truth.y()) < 1.0;
            if c == Command::FlipPose {
                if was_right {
                    wrong_signals += 1;
                } else if first_flip.is_none() {
                    first_flip = Some(t - mirrored_at);
                }
            }
            mcl.apply(c);
        }
        t += dt;
    }
    let e = mcl.estimate();
    let err = (e.x() - truth.x()).hypot(e.y() - truth.y());
    assert_eq!(wrong_signals, 0, "a flip while the pose was right");
    let flip = first_flip.expect("the mirrored pose was flipped");
    eprintln!("flip {flip:.1} s after the mirrored start, final error {err:.2} m");
    assert!(flip < 15.0, "flip after {flip:.1} s");
    assert!(err < 0.5, "final error {err:.2} m");
}

//! The paper's protocol on the simulated world, with the competition disturbances.

use std::path::Path;

use robot_agent::{Command, RoomAwarenessParams};
use sim_team::experiment::{mirror_robot, run_trial, single_robot_world, Protocol, Test};
use sim_team::venue::Venue;
use sim_team::world::{Disturbances, WorldParams};

fn protocol() -> Protocol {
    Protocol {
        world: WorldParams {
            width: 320,
            height: 240,
            disturbances: Disturbances::COMPETITION,
            ..WorldParams::default()
        },
        ..Protocol::default()
    }
}

#[test]
fn the_room_awareness_flips_a_mirrored_self_localization_beside_the_field() {
    let params = RoomAwarenessParams::default();
    let o = run_trial(
        Test::HeadOnly,
        Some(&params),
        &protocol(),
        &Venue::procedural(1),
        0,
        2,
    );
    assert_eq!(
        o.wrong_signals, 0,
        "a flip while the pose was right: {:?}",
        o.commands
    );
    assert_eq!(o.resolved_by, Some(Command::FlipPose), "{:?}", o.commands);
    let t = o.correct_s.expect("the pose ends correct");
    assert!(t < 6.0, "correct after {t:.1} s");
    assert!(o.final_error_m < 0.5, "final error {:.2} m", o.final_error_m);
}

#[test]
fn a_robot_walking_on_a_mirrored_pose_is_flipped_back_and_walks_its_route() {
    let params = RoomAwarenessParams::default();
    // The second side of the field.
    let o = run_trial(
        Test::Walking,
        Some(&params),
        &protocol(),
        &Venue::procedural(1),
        1,
        2,
    );
    assert_eq!(o.wrong_signals, 0, "{:?}", o.commands);
    let t = o.correct_s.expect("the pose ends correct");
    assert!(t < 6.0, "correct after {t:.1} s: {:?}", o.commands);
    // Walking the route (6.4 m there and back) takes the better part of a minute.
    assert!(
        o.simulated_s > 60.0,
        "the trial ended after {:.0} s",
        o.simulated_s
    );
}

#[test]
fn without_room_awareness_a_mirrored_pose_stays_mirrored() {
    let p = Protocol {
        limit_s: 40.0,
        ..protocol()
    };
    let o = run_trial(Test::Walking, None, &p, &Venue::procedural(1), 0, 2);
    assert_eq!(o.correct_s, None);
    assert!(o.commands.is_empty());
    assert!(o.final_error_m > 3.0, "final error {:.2} m", o.final_error_m);
}

#[test]
fn a_hall_walled_with_real_photographs_is_learned_and_a_mirrored_pose_flipped() {
    let file = Path::new(env!("CARGO_MANIFEST_DIR")).join("venues/physar.toml");
    let data = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../shared/data/physar");
    if !data.is_dir() {
        eprintln!("skipped: {} is missing", data.display());
        return;
    }
    let venue = sim_team::venue_file::load(&file).expect("the photo venue loads");
    let params = RoomAwarenessParams::default();
    let o = run_trial(Test::HeadOnly, Some(&params), &protocol(), &venue, 0, 2);
    assert_eq!(o.wrong_signals, 0, "{:?}", o.commands);
    let t = o.correct_s.expect("the pose ends correct");
    assert!(t < 6.0, "correct after {t:.1} s: {:?}", o.commands);
}

/// The robot of the paper's protocol after its learning loop, put down at the
/// test's start with its self-localization set to the mirrored pose; the
/// confidences of its first `frames` frames after that.
fn confidences_after_the_mirroring(frames: usize) -> Vec<[f64; 2]> {
    let p = protocol();
    let params = RoomAwarenessParams::default();
    let (mut world, start) = single_robot_world(&p.world, &Venue::procedural(1), 0, 2, Some(params).into());
    for _ in 0..(p.learn_s * p.world.rate_hz) as usize {
        world.step();
    }
    mirror_robot(&mut world, Test::HeadOnly, start);
    (0..frames)
        .map(|_| {
            world.step();
            world.robots()[0].confidences.expect("the room awareness runs")
        })
        .collect()
}

#[test]
fn a_robot_put_down_mirrored_starts_from_its_wrong_belief_not_from_the_truth() {
    let c = confidences_after_the_mirroring(12);
    // The first frame: the view direction is what the wrong pose predicts, so
    // the current pose leads and the mirrored one has nothing yet.
    assert!(c[0][0] > c[0][1] + 0.1, "first frame {:?}", c[0]);
    assert!(c[0][1] < 0.05, "first frame {:?}", c[0]);
    // Then the images move the particles to where the room really is.
    assert!(
        c.iter().any(|x| x[1] > x[0] + 0.3),
        "the mirrored pose never led: {c:?}"
    );
}

#[test]
fn a_walking_robots_frames_carry_its_odometry_turn_and_what_its_sensors_read() {
    let p = protocol();
    let (mut world, _) = single_robot_world(
        &p.world,
        &Venue::procedural(1),
        0,
        2,
        sim_team::world::Awareness::Remote,
    );
    let max_turn = p.world.turn_speed / p.world.rate_hz;
    let (mut turned, mut swayed, mut head_off) = (0.0f64, 0.0f64, 0.0f64);
    for _ in 0..200 {
        let frames = world.sense();
        let f = &frames[0];
        let msg = sim_team::team::frame_message(f);
        assert_eq!(msg.odometry_rotation, f.odometry_rotation as f32);
        assert!(f.odometry_rotation.abs() <= max_turn + 1e-9);
        turned += f.odometry_rotation.abs();
        swayed = swayed.max(f.torso.roll.abs());
        head_off = head_off.max((f.head.yaw - world.robots()[0].head.yaw).abs());
        world.act(&[]);
    }
    // The loop's first corner is a quarter turn.
    assert!(turned > 1.0, "odometry turned {turned:.2} rad in 20 s");
    assert!(
        swayed > 0.01,
        "torso roll read at most {swayed:.4} rad while walking"
    );
    // The joint angles are read late and with noise.
    assert!(
        head_off > 0.005 && head_off < 0.1,
        "head yaw read off by {head_off:.4} rad"
    );
}

#[test]
fn the_room_awareness_behaves_the_same_in_time_at_10_30_and_60_frames_a_second() {
    let params = RoomAwarenessParams::default();
    let mut signals = Vec::new();
    for rate_hz in [10.0, 30.0, 60.0] {
        let p = Protocol {
            settle_s: 5.0,
            world: WorldParams {
                rate_hz,
                ..protocol().world
            },
            ..protocol()
        };
        for test in [Test::HeadOnly, Test::Walking] {
            let o = run_trial(test, Some(&params), &p, &Venue::procedural(1), 0, 2);
            assert_eq!(o.wrong_signals, 0, "{rate_hz} Hz, {test:?}: {:?}", o.commands);
            assert_eq!(
                o.resolved_by,
                Some(Command::FlipPose),
                "{rate_hz} Hz: {:?}",
                o.commands
            );
            signals.push((rate_hz, test, o.signal_s.expect("a flip")));
        }
    }
    eprintln!("flip after (Hz, test, s): {signals:?}");
    for test in [Test::HeadOnly, Test::Walking] {
        let times: Vec<f64> = signals.iter().filter(|s| s.1 == test).map(|s| s.2).collect();
        let spread =
            times.iter().cloned().fold(f64::MIN, f64::max) - times.iter().cloned().fold(f64::MAX, f64::min);
        // Within two frames at 10 Hz.
        assert!(
            spread <= 0.2 + 1e-9,
            "{test:?}: flips after {times:?} s at 10, 30, 60 Hz"
        );
    }
}

#[test]
fn a_second_cluster_on_the_mirrored_pose_is_purged_when_the_room_confirms_the_first() {
    let p = protocol();
    let params = RoomAwarenessParams::default();
    let (mut world, start) = single_robot_world(&p.world, &Venue::procedural(1), 0, 2, Some(params).into());
    for _ in 0..(p.learn_s * p.world.rate_hz) as usize {
        world.step();
    }
    // Put down at the start, the self-localization holding the right pose and,
    // with a quarter of its hypotheses, the mirrored one.
    world.place(0, start, start, sim_team::world::Plan::Stand);
    let _ = world.drain_events();
    let r = world.robot_mut(0).expect("the robot");
    r.localization
        .reset_to_any(&[start, start, start, start.mirrored()], 0.05, 0.05);
    let share_before = r.localization.summary().reflection_share;
    assert!(share_before > 0.15, "{share_before}");
    let mut commands = Vec::new();
    for _ in 0..(10.0 * p.world.rate_hz) as usize {
        world.step();
        for e in world.drain_events() {
            if let sim_team::world::EventKind::Command { command, .. } = e.kind {
                commands.push(command);
            }
        }
    }
    assert!(commands.contains(&Command::PurgeReflection), "{commands:?}");
    assert!(!commands.contains(&Command::FlipPose), "{commands:?}");
    let r = &world.robots()[0];
    assert!(r.localization.summary().reflection_share < 0.05);
    assert!(r.pose_error().0 < 0.5, "{:?}", r.pose_error());
}

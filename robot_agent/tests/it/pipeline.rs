//! The whole per-frame pipeline on synthetic images.

use robot_agent::camera::HeadAngles;
use robot_agent::frames::RobotPose;
use robot_agent::{Command, FrameInput, RoomAwareness, RoomAwarenessParams, SelfLocalization};

use crate::alloc_counter::allocations;
use crate::synthetic::Room;

/// A self-localization that only holds one pose and obeys the commands.
struct PoseOnly {
    pose: RobotPose,
    flips: usize,
}

impl SelfLocalization for PoseOnly {
    fn flip_pose(&mut self) {
        self.pose = self.pose.mirrored();
        self.flips += 1;
    }
    fn purge_reflection(&mut self) {}
    fn reset_orientation(&mut self) {}
}

fn head_at(t: f64) -> HeadAngles {
    // A head scan: ±1.2 rad in 4 s.
    let phase = (t / 4.0).fract();
    let tri = if phase < 0.5 {
        4.0 * phase - 1.0
    } else {
        3.0 - 4.0 * phase
    };
    HeadAngles {
        yaw: 1.2 * tri,
        pitch: 0.1,
    }
}

fn step(
    ra: &mut RoomAwareness,
    room: &Room,
    truth: &RobotPose,
    estimate: &RobotPose,
    t: f64,
) -> robot_agent::FrameOutput {
    let head = head_at(t);
    let img = room.render(&ra.params().camera, truth, head, 320, 240);
    ra.update(&FrameInput::new(t, img.view(), *estimate, head))
}

#[test]
fn a_robot_that_learned_its_room_flips_a_mirrored_pose_back_and_then_stays() {
    let params = RoomAwarenessParams::default();
    let room = Room::asymmetric(11);
    let mut ra = RoomAwareness::new(&params);
    let truth = RobotPose::new(-2.0, 1.0, 0.4);
    let mut t = 0.0;
    // Learning phase at the correct pose: no command may be sent.
    while t < 12.0 {
        let out = step(&mut ra, &room, &truth, &truth, t);
        assert_eq!(out.command, None, "command at {t:.1} s while the pose was right");
        t += 0.1;
    }
    assert!(ra.model().known_tiles() > 20);
    let out = step(&mut ra, &room, &truth, &truth, t);
    assert!(
        out.confidences.current > 0.5 && out.confidences.mirrored < 0.2,
        "{:?}",
        out.confidences
    );

    // The self-localization is now mirrored.
    let mut sl = PoseOnly {
        pose: truth.mirrored(),
        flips: 0,
    };
    let start = t;
    let mut fixed_at = None;
    while t < start + 20.0 {
        let out = step(&mut ra, &room, &truth, &sl.pose, t);
        if let Some(c) = out.command {
            sl.apply(c);
            if c == Command::FlipPose && fixed_at.is_none() {
                fixed_at = Some(t - start);
            }
        }
        t += 0.1;
    }
    let fixed_at = fixed_at.expect("the mirrored pose was flipped back");
    assert!(fixed_at < 5.0, "flip after {fixed_at:.1} s");
    assert_eq!(sl.flips, 1, "exactly one flip");
    assert!((sl.pose.x() - truth.x()).abs() < 1e-9);
}

#[test]
fn per_frame_work_allocates_nothing_after_warm_up() {
    let params = RoomAwarenessParams::default();
    let room = Room::asymmetric(5);
    let mut ra = RoomAwareness::new(&params);
    let truth = RobotPose::new(1.0, -1.0, 2.0);
    let frames: Vec<_> = (0..20)
        .map(|i| {
            let head = head_at(f64::from(i) * 0.2);
            (head, room.render(&params.camera, &truth, head, 320, 240))
        })
        .collect();
    let run = |ra: &mut RoomAwareness, k: usize| {
        let (head, img) = &frames[k % frames.len()];
        ra.update(&FrameInput::new(k as f64 * 0.1, img.view(), truth, *head))
    };
    for k in 0..40 {
        run(&mut ra, k);
    }
    let before = allocations();
    for k in 40..100 {
        run(&mut ra, k);
    }
    assert_eq!(allocations() - before, 0);
}

#[test]
fn training_can_be_stopped_and_resumed() {
    let params = RoomAwarenessParams::default();
    let room = Room::asymmetric(2);
    let mut ra = RoomAwareness::new(&params);
    let truth = RobotPose::new(0.5, 0.5, 1.0);
    ra.set_training_enabled(false);
    for k in 0..5 {
        let out = step(&mut ra, &room, &truth, &truth, f64::from(k) * 0.1);
        assert!(!out.trained);
    }
    assert_eq!(ra.model().known_tiles(), 0);
    ra.set_training_enabled(true);
    let out = step(&mut ra, &room, &truth, &truth, 0.5);
    assert!(out.trained && out.percepts > 0);
    assert_eq!(ra.model().known_tiles(), out.percepts);
}

#[test]
fn what_a_robot_learns_after_a_fall_stays_out_of_what_it_teaches_until_the_room_confirms_its_pose() {
    let params = RoomAwarenessParams::default();
    let room = Room::asymmetric(7);
    let mut ra = RoomAwareness::new(&params);
    let before_fall = RobotPose::new(-1.0, 0.5, 0.3);
    let mut t = 0.0;
    while t < 12.0 {
        step(&mut ra, &room, &before_fall, &before_fall, t);
        t += 0.1;
    }
    assert!(!ra.in_doubt(), "nothing happened yet");
    let taught = ra.own_model().known_tiles();
    assert_eq!(
        taught,
        ra.model().known_tiles(),
        "alone, all it knows it learned itself"
    );

    // A fall; it gets up facing the other way, where it has seen nothing.
    let after_fall = RobotPose::new(-1.0, 0.5, 0.3 + std::f64::consts::PI);
    let fallen = |ra: &mut RoomAwareness, t: f64| {
        let head = head_at(t);
        let img = room.render(&ra.params().camera, &after_fall, head, 320, 240);
        let mut input = FrameInput::new(t, img.view(), after_fall, head);
        input.state.fallen = true;
        ra.update(&input);
    };
    while t < 13.0 {
        fallen(&mut ra, t);
        t += 0.1;
    }
    assert!(ra.in_doubt());
    let mut learned_in_doubt = false;
    while t < 45.0 && ra.in_doubt() {
        let out = step(&mut ra, &room, &after_fall, &after_fall, t);
        learned_in_doubt |= out.trained;
        if ra.in_doubt() {
            assert_eq!(
                ra.own_model().known_tiles(),
                taught,
                "learned in doubt went into what it teaches at {t:.1} s"
            );
        }
        t += 0.1;
    }
    assert!(learned_in_doubt, "it went on learning for itself");
    assert!(ra.model().known_tiles() > taught, "its working model grew");
}

/// A robot that learned its room at `truth` has its self-localization set to
/// the mirror image there (`after_penalty`: while penalised, so moved by a
/// referee), reported as a reset; returns the first flip's time after the
/// reset and its rule.
fn reset_to_the_mirror(
    params: &RoomAwarenessParams,
    after_penalty: bool,
) -> Option<(f64, robot_agent::controller::FlipReason)> {
    let room = Room::asymmetric(11);
    let mut ra = RoomAwareness::new(params);
    let truth = RobotPose::new(-2.0, 1.0, 0.4);
    let mut t = 0.0;
    while t < 12.0 {
        step(&mut ra, &room, &truth, &truth, t);
        t += 0.1;
    }
    if after_penalty {
        while t < 13.0 {
            let head = head_at(t);
            let img = room.render(&ra.params().camera, &truth, head, 320, 240);
            let mut input = FrameInput::new(t, img.view(), truth, head);
            input.state.penalised = true;
            ra.update(&input);
            t += 0.1;
        }
    }
    let start = t;
    let mirrored = truth.mirrored();
    while t < start + 10.0 {
        let head = head_at(t);
        let img = room.render(&ra.params().camera, &truth, head, 320, 240);
        let mut input = FrameInput::new(t, img.view(), mirrored, head);
        input.state.localization_reset = t == start;
        let out = ra.update(&input);
        if out.command == Some(Command::FlipPose) {
            return Some((t - start, out.flip_evidence?.reason));
        }
        t += 0.1;
    }
    None
}

#[test]
fn a_reset_to_the_mirror_image_of_a_pose_the_room_confirmed_is_flipped_back_after_the_hold() {
    use robot_agent::controller::FlipReason;
    let params = RoomAwarenessParams::default();
    let (after, reason) = reset_to_the_mirror(&params, false).expect("flipped back");
    assert_eq!(reason, FlipReason::ResetToMirror);
    assert!(after < 0.75, "{after:.1} s");
    // The paper's way, the view direction starts afresh at the reset: the
    // frames flip it later, on their own evidence.
    let mut paper_way = params.clone();
    paper_way.controller.flip_reset_to_mirror_of_confirmed = false;
    let (after_afresh, reason) = reset_to_the_mirror(&paper_way, false).expect("flipped back");
    assert_ne!(reason, FlipReason::ResetToMirror);
    assert!(after_afresh > after, "{after_afresh:.1} s against {after:.1} s");
}

#[test]
fn a_reset_after_a_penalty_starts_the_view_direction_afresh() {
    use robot_agent::controller::FlipReason;
    // A referee moved the robot: what the room confirmed before says nothing.
    let flip = reset_to_the_mirror(&RoomAwarenessParams::default(), true);
    assert!(
        flip.is_none_or(|(_, reason)| reason != FlipReason::ResetToMirror),
        "{flip:?}"
    );
}

/// A robot that learned its room facing one way is set to its mirrored pose
/// (a substitute put down wrong) facing ground it never saw, and turns back.
/// Returns its flips and the frames it learned until its first flip (or
/// 30 s).
fn set_mirrored(params: &RoomAwarenessParams) -> (usize, usize) {
    let room = Room::asymmetric(11);
    let mut ra = RoomAwareness::new(params);
    let at = |heading: f64| RobotPose::new(-2.0, 1.0, heading);
    let mut t = 0.0;
    while t < 12.0 {
        step(&mut ra, &room, &at(0.4), &at(0.4), t);
        t += 0.1;
    }
    let reset_at = t;
    // Put down turned by 2.6 rad from the way it learned, facing ground it
    // never saw, for 5 s; then it turns back within 2 s.
    let heading = |t: f64| 0.4 + 2.6 * ((reset_at + 7.0 - t) / 2.0).clamp(0.0, 1.0);
    let mut sl = PoseOnly {
        pose: at(heading(t)).mirrored(),
        flips: 0,
    };
    let head = head_at(t);
    let img = room.render(&ra.params().camera, &at(heading(t)), head, 320, 240);
    let mut input = FrameInput::new(t, img.view(), sl.pose, head);
    input.state.localization_reset = true;
    let out = ra.update(&input);
    assert!(ra.in_doubt());
    let mut learned = usize::from(out.trained);
    t += 0.1;
    while t < reset_at + 30.0 && sl.flips == 0 {
        let truth = at(heading(t));
        // Its self-localization follows the turn, mirrored.
        sl.pose = truth.mirrored();
        let out = step(&mut ra, &room, &truth, &sl.pose, t);
        learned += usize::from(out.trained);
        if let Some(c) = out.command {
            sl.apply(c);
        }
        t += 0.1;
    }
    (sl.flips, learned)
}

#[test]
fn a_robot_set_to_its_mirrored_pose_learns_nothing_of_the_mirror_image_before_its_flip() {
    let params = RoomAwarenessParams::default();
    assert_eq!(set_mirrored(&params), (1, 0), "(flips, frames learned mirrored)");
    // Without the rule it learns the mirror image.
    let mut without = params.clone();
    without.controller.train_in_doubt_distance_ratio = 0.0;
    let (_, learned) = set_mirrored(&without);
    assert!(learned > 0, "{learned} frames learned without the rule");
}

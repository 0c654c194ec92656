//! The paper's protocol on the simulated world, with the competition disturbances.

use std::path::Path;

use robot_agent::{Command, RoomAwarenessParams};
use sim_team::experiment::{run_trial, Protocol, Test};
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

//! Trials of the paper's first test: a robot beside the field learns the hall at its
//! correct pose while moving only its head, then its self-localization is set to the
//! mirrored pose; the room awareness must bring it back.

use robot_agent::RoomAwarenessParams;
use sim_team::experiment::{run_head_only, HeadOnlyTrial};

#[test]
fn the_room_awareness_flips_a_mirrored_self_localization_beside_the_field() {
    let record = run_head_only(&HeadOnlyTrial::default(), &RoomAwarenessParams::default());
    assert_eq!(
        record.wrong_signals, 0,
        "a flip while the pose was right: {:?}",
        record.commands
    );
    let fix = record.first_fix_s.expect("the mirrored pose was flipped");
    eprintln!(
        "flip {fix:.1} s after the mirrored start, final error {:.2} m",
        record.final_error_m
    );
    assert!(fix < 15.0, "flip after {fix:.1} s");
    assert!(
        record.final_error_m < 0.5,
        "final error {:.2} m",
        record.final_error_m
    );
}

#[test]
fn the_same_seed_gives_the_same_record() {
    let trial = HeadOnlyTrial {
        learn_s: 8.0,
        test_s: 6.0,
        width: 160,
        height: 120,
        seed: 5,
        ..HeadOnlyTrial::default()
    };
    let params = RoomAwarenessParams::default();
    let a = run_head_only(&trial, &params);
    let b = run_head_only(&trial, &params);
    assert_eq!(a, b);
    let other = run_head_only(
        &HeadOnlyTrial {
            seed: 6,
            ..trial.clone()
        },
        &params,
    );
    // Another seed changes the noise, so the final estimate differs.
    assert_ne!(a.final_error_m, other.final_error_m);
}

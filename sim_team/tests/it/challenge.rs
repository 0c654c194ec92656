//! The challenge: conditions like a real game tell the room awareness from the
//! self-localization alone.

use sim_team::challenge::{run_trial, ChallengeSettings, Condition, EventKind};
use sim_team::experiment::Method;
use sim_team::team::TeamOptions;

fn settings(event: EventKind) -> ChallengeSettings {
    ChallengeSettings {
        warm_up_s: 10.0,
        event_after_s: [2.0, 4.0],
        limit_s: 20.0,
        event: Some(event),
        ..ChallengeSettings::default()
    }
}

#[test]
fn with_heads_on_the_ball_the_room_awareness_corrects_a_lost_pose_that_the_self_localization_keeps() {
    let s = settings(EventKind::LostPose);
    let options = TeamOptions::default();
    for index in 0..2 {
        let alone = run_trial(
            Condition::HeadsOnBall,
            None,
            Method::SlOnly,
            &s,
            None,
            &options,
            index,
        )
        .expect("sl-only trial");
        assert_eq!(
            alone.time_s, None,
            "trial {index}: the self-localization alone: {alone:?}"
        );
        assert_eq!(alone.event, EventKind::LostPose);
        // The four teammates' field time, without the robot under test's.
        assert!(
            alone.others_robot_s > 0.5 * alone.robot_s
                && alone.others_robot_s < alone.robot_s
                && (0.0..=alone.others_robot_s).contains(&alone.others_mirrored_s),
            "trial {index}: {alone:?}"
        );
        let solo = run_trial(
            Condition::HeadsOnBall,
            None,
            Method::Solo,
            &s,
            None,
            &options,
            index,
        )
        .expect("solo trial");
        assert!(
            solo.time_s.is_some(),
            "trial {index}: with the room awareness, correct within the limit: {solo:?}"
        );
        assert_eq!(solo.wrong_signals, 0, "trial {index}: {solo:?}");
        // Heads on the ball: most of the head time on it.
        assert!(
            solo.head_on_ball_s > 0.0 && solo.head_away_s / solo.head_on_ball_s < 0.3,
            "{solo:?}"
        );
        // The same trial again: the same outcome.
        let again = run_trial(
            Condition::HeadsOnBall,
            None,
            Method::Solo,
            &s,
            None,
            &options,
            index,
        )
        .expect("solo trial");
        assert_eq!(again, solo, "trial {index} repeats");
    }
}

#[test]
fn a_trial_watched_after_its_correction_keeps_its_time_and_counts_what_came_after() {
    let plain = settings(EventKind::LostPose);
    let watched = ChallengeSettings {
        watch_after_s: 5.0,
        ..settings(EventKind::LostPose)
    };
    let options = TeamOptions::default();
    let run = |s: &ChallengeSettings| {
        run_trial(Condition::HeadsOnBall, None, Method::Solo, s, None, &options, 0).expect("solo trial")
    };
    let (a, b) = (run(&plain), run(&watched));
    assert!(a.time_s.is_some(), "{a:?}");
    assert_eq!(b.time_s, a.time_s, "the same trial up to its correction");
    assert!(b.simulated_s >= a.simulated_s + 5.0 - 1e-6, "{a:?} {b:?}");
    assert!(
        b.robot_s > a.robot_s,
        "the robots' time after it counts: {a:?} {b:?}"
    );
    assert_eq!(b.watch_after_s, 5.0);
    assert_eq!(
        b.wrong_signals - b.wrong_after_correct,
        a.wrong_signals,
        "the signals before the correction are the unwatched trial's: {a:?} {b:?}"
    );
    assert_eq!(
        (a.watch_after_s, a.wrong_after_correct, a.wrong_at_end),
        (0.0, 0, false)
    );
}

//! Games: determinism, accidents.

use sim_team::game::{play, GameSettings};
use sim_team::venue::Venue;
use sim_team::world::{Disturbances, WorldParams};

fn settings(seed: u64) -> GameSettings {
    GameSettings {
        warm_up_s: 12.0,
        duration_s: 30.0,
        robots_per_team: 2,
        world: WorldParams {
            width: 320,
            height: 240,
            falls_per_minute: 6.0,
            penalties_per_minute: 3.0,
            penalty_s: 5.0,
            disturbances: Disturbances::COMPETITION,
            seed,
            ..WorldParams::default()
        },
        ..GameSettings::default()
    }
}

#[test]
fn the_same_seed_gives_the_same_game_and_another_seed_another() {
    let a = play(&settings(3), Venue::procedural(3), &mut |_| {});
    let b = play(&settings(3), Venue::procedural(3), &mut |_| {});
    assert_eq!(a, b);
    let c = play(&settings(4), Venue::procedural(3), &mut |_| {});
    assert_ne!(a, c);
}

#[test]
fn robots_fall_get_penalised_and_come_back_during_a_game() {
    let report = play(&settings(5), Venue::procedural(5), &mut |_| {});
    let falls: u32 = report.robots.iter().map(|r| r.stats.falls).sum();
    let penalties: u32 = report.robots.iter().map(|r| r.stats.penalties).sum();
    assert!(falls > 0 && penalties > 0, "{report:?}");
    // Getting up is followed by an orientation reset.
    let resets: u32 = report.robots.iter().map(|r| r.stats.resets).sum();
    assert!(resets > 0, "{report:?}");
    // One field player per team started mirrored, and was flipped back.
    assert_eq!(report.robots.iter().filter(|r| r.started_mirrored).count(), 2);
    for r in &report.robots {
        assert_eq!(r.stats.wrong_signals, 0, "{r:?}");
        if r.started_mirrored {
            assert!(r.stats.flips >= 1 && r.final_error_m < 0.5, "{r:?}");
        }
    }
}

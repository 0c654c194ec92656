//! `sim_team compare-results`: two runs of the same trials, trial against
//! trial. Every trial is seeded by its index, so two builds (or two
//! configurations) run on the same trials meet the same halls, games and
//! events until their robots first decide differently; a change is then
//! judged by the trials it moved, not by two tables side by side. Per row:
//! the trials corrected sooner or later, corrected only by one run, with
//! fewer or more wrong signals, and for each pair of counts the exact
//! two-sided sign test, the chance of a split at least that uneven if the
//! change moved trials either way alike (a p of 0.5 from two trials gained
//! and none lost says: not shown).

use std::collections::BTreeMap;

use serde::{Deserialize, Serialize};

use super::{row_name, ChallengeOutcome, ChallengeRow, RowKey};

/// Two times closer than this are the same (they are whole frames apart).
const SAME_TIME_S: f64 = 1e-6;

/// One trial that the second run changed.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ChangedTrial {
    pub index: usize,
    pub event: super::EventKind,
    /// Time to a correct pose in the first and the second run (`None`:
    /// never within the limit).
    pub before_s: Option<f64>,
    pub after_s: Option<f64>,
    pub before_wrong: u32,
    pub after_wrong: u32,
}

/// One row of both runs, trial against trial.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct RowComparison {
    /// The row as the challenge's table names it.
    pub row: String,
    /// Trials compared, and the trials the row was planned with (the `N` of
    /// a trial's `--shard`).
    pub trials: usize,
    pub planned_trials: usize,
    pub correct_before: usize,
    pub correct_after: usize,
    /// Corrected by the second run only, or by the first only.
    pub gained: usize,
    pub lost: usize,
    /// Corrected by both, sooner or later in the second.
    pub sooner: usize,
    pub later: usize,
    /// The sign test of (gained + sooner) against (lost + later).
    pub time_p: f64,
    pub wrong_before: u32,
    pub wrong_after: u32,
    /// Trials with fewer and with more wrong signals in the second run.
    pub fewer_wrong: usize,
    pub more_wrong: usize,
    /// The sign test of `fewer_wrong` against `more_wrong`.
    pub wrong_p: f64,
    /// Every trial that differs, in index order.
    pub changed: Vec<ChangedTrial>,
}

/// Both runs, row against row.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Comparison {
    pub rows: Vec<RowComparison>,
    /// Rows only one run has (by name), so that nothing is silently left out.
    pub only_before: Vec<String>,
    pub only_after: Vec<String>,
}

/// Why two runs cannot be compared.
#[derive(Debug, thiserror::Error, PartialEq)]
pub enum CompareError {
    #[error("{row}: planned with {a} trials in the first run and {b} in the second")]
    Planned { row: String, a: usize, b: usize },
    #[error(
        "{row}: trial {index} is missing from the {which} run (a shard left out? merge the shards first)"
    )]
    Missing {
        row: String,
        index: usize,
        which: &'static str,
    },
    #[error(
        "{row}: trial {index} meets {a} in the first run and {b} in the second: not the same trials (another --seed?)"
    )]
    OtherTrials {
        row: String,
        index: usize,
        a: String,
        b: String,
    },
}

/// The exact two-sided sign test: the chance of a split of `a` against `b`
/// or more uneven among `a + b` trials each moved either way with chance ½.
pub fn sign_test(a: usize, b: usize) -> f64 {
    let n = a + b;
    let k = a.min(b);
    // Sum of C(n, i) / 2^n for i <= k, each term from its logarithm, so that
    // none underflows while it still counts (2^-n does beyond 1074 trials).
    let mut ln_term = n as f64 * 0.5f64.ln();
    let mut tail = 0.0;
    for i in 0..=k {
        tail += ln_term.exp();
        ln_term += ((n - i) as f64 / (i + 1) as f64).ln();
    }
    (2.0 * tail).min(1.0)
}

/// Which rows of the two runs are compared.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum Pairing {
    /// Each row with the same row of the other run.
    #[default]
    SameRows,
    /// The first run's rows without active gaze with the second run's rows
    /// with it (the same file twice: `sim_team challenge --gaze both`), the
    /// rest left out.
    GazeOffAgainstOn,
}

/// Compares `after` with `before`, row by row (rows matched as the
/// challenge's table orders them, or as `pairing` says), trial by trial.
pub fn compare(
    before: &[ChallengeRow],
    after: &[ChallengeRow],
    pairing: Pairing,
) -> Result<Comparison, CompareError> {
    type Rows<'a> = BTreeMap<RowKey, &'a ChallengeRow>;
    /// The rows by key; with `gaze`, only those with that gaze, keyed
    /// without it.
    fn index(rows: &[ChallengeRow], gaze: Option<bool>) -> Rows<'_> {
        rows.iter()
            .filter(|r| gaze.is_none_or(|g| r.active_gaze == g))
            .map(|r| {
                let (c, l, m, g) = r.key();
                ((c, l, m, g && gaze.is_none()), r)
            })
            .collect()
    }
    let (a, b) = match pairing {
        Pairing::SameRows => (index(before, None), index(after, None)),
        Pairing::GazeOffAgainstOn => (index(before, Some(false)), index(after, Some(true))),
    };
    let mut rows = Vec::new();
    for (key, ra) in &a {
        let Some(rb) = b.get(key) else { continue };
        let mut c = compare_row(ra, rb)?;
        if pairing == Pairing::GazeOffAgainstOn {
            c.row = format!("{}: gaze off → on", c.row);
        }
        rows.push(c);
    }
    let only = |x: &Rows<'_>, y: &Rows<'_>| {
        x.iter()
            .filter(|(k, _)| !y.contains_key(k))
            .map(|(_, r)| row_name(r))
            .collect()
    };
    Ok(Comparison {
        rows,
        only_before: only(&a, &b),
        only_after: only(&b, &a),
    })
}

fn compare_row(a: &ChallengeRow, b: &ChallengeRow) -> Result<RowComparison, CompareError> {
    let row = row_name(a);
    if a.planned_trials != b.planned_trials {
        return Err(CompareError::Planned {
            row,
            a: a.planned_trials,
            b: b.planned_trials,
        });
    }
    fn by_index(r: &ChallengeRow) -> BTreeMap<usize, &ChallengeOutcome> {
        r.outcomes.iter().map(|o| (o.index, o)).collect()
    }
    let (oa, ob) = (by_index(a), by_index(b));
    for (have, other, which) in [(&oa, &ob, "second"), (&ob, &oa, "first")] {
        if let Some(index) = have.keys().find(|i| !other.contains_key(i)) {
            return Err(CompareError::Missing {
                row,
                index: *index,
                which,
            });
        }
    }
    let mut c = RowComparison {
        row: row.clone(),
        trials: oa.len(),
        planned_trials: a.planned_trials,
        correct_before: a.correct,
        correct_after: b.correct,
        gained: 0,
        lost: 0,
        sooner: 0,
        later: 0,
        time_p: 1.0,
        wrong_before: a.wrong_signals,
        wrong_after: b.wrong_signals,
        fewer_wrong: 0,
        more_wrong: 0,
        wrong_p: 1.0,
        changed: Vec::new(),
    };
    for (index, x) in &oa {
        let y = ob[index];
        if x.event != y.event {
            return Err(CompareError::OtherTrials {
                row,
                index: *index,
                a: x.event.name().to_string(),
                b: y.event.name().to_string(),
            });
        }
        let time_changed = match (x.time_s, y.time_s) {
            (None, Some(_)) => {
                c.gained += 1;
                true
            }
            (Some(_), None) => {
                c.lost += 1;
                true
            }
            (Some(s), Some(t)) if t < s - SAME_TIME_S => {
                c.sooner += 1;
                true
            }
            (Some(s), Some(t)) if t > s + SAME_TIME_S => {
                c.later += 1;
                true
            }
            _ => false,
        };
        match y.wrong_signals.cmp(&x.wrong_signals) {
            std::cmp::Ordering::Less => c.fewer_wrong += 1,
            std::cmp::Ordering::Greater => c.more_wrong += 1,
            std::cmp::Ordering::Equal => {}
        }
        if time_changed || x.wrong_signals != y.wrong_signals {
            c.changed.push(ChangedTrial {
                index: *index,
                event: x.event,
                before_s: x.time_s,
                after_s: y.time_s,
                before_wrong: x.wrong_signals,
                after_wrong: y.wrong_signals,
            });
        }
    }
    c.time_p = sign_test(c.gained + c.sooner, c.lost + c.later);
    c.wrong_p = sign_test(c.fewer_wrong, c.more_wrong);
    Ok(c)
}

/// The comparison for people: a line per row, and under it each changed
/// trial with the `--shard` that runs it alone (to trace it).
pub fn comparison_table(c: &Comparison) -> String {
    let mut s = format!(
        "{:<34} {:>6} {:>9} {:>6} {:>6} {:>6} {:>6} {:>7} {:>9} {:>6} {:>6} {:>7}\n",
        "row", "trials", "correct", "gained", "lost", "sooner", "later", "p", "wrong", "fewer", "more", "p"
    );
    let secs = |v: Option<f64>| v.map_or_else(|| "never".to_string(), |x| format!("{x:.1} s"));
    for r in &c.rows {
        s.push_str(&format!(
            "{:<34} {:>6} {:>4}→{:<4} {:>6} {:>6} {:>6} {:>6} {:>7.3} {:>4}→{:<4} {:>6} {:>6} {:>7.3}\n",
            r.row,
            r.trials,
            r.correct_before,
            r.correct_after,
            r.gained,
            r.lost,
            r.sooner,
            r.later,
            r.time_p,
            r.wrong_before,
            r.wrong_after,
            r.fewer_wrong,
            r.more_wrong,
            r.wrong_p
        ));
        for t in &r.changed {
            s.push_str(&format!(
                "    trial {:>3} ({}, --shard {}/{}): {}, {} wrong → {}, {} wrong\n",
                t.index,
                t.event.name(),
                t.index + 1,
                r.planned_trials,
                secs(t.before_s),
                t.before_wrong,
                secs(t.after_s),
                t.after_wrong
            ));
        }
    }
    for (which, rows) in [("first", &c.only_before), ("second", &c.only_after)] {
        for row in rows.iter() {
            s.push_str(&format!("{row}: only in the {which} run, not compared\n"));
        }
    }
    s
}

#[cfg(test)]
mod tests {
    use super::super::{Condition, EventKind, Method};
    use super::*;

    fn outcome(index: usize, time_s: Option<f64>, wrong: u32) -> ChallengeOutcome {
        ChallengeOutcome {
            index,
            event: EventKind::Fall,
            time_s,
            wrong_signals: wrong,
            robot_s: 300.0,
            head_on_ball_s: 200.0,
            head_away_s: 20.0,
            head_glance_s: 0.0,
            simulated_s: 60.0,
            others_robot_s: 240.0,
            others_mirrored_s: 0.0,
            watch_after_s: 0.0,
            wrong_after_correct: 0,
            wrong_at_end: false,
        }
    }

    fn row(condition: Condition, outcomes: Vec<ChallengeOutcome>) -> ChallengeRow {
        let n = outcomes.len();
        ChallengeRow::new(condition, None, (Method::Team, false), n, outcomes)
    }

    #[test]
    fn the_sign_test_gives_the_chance_of_a_split_at_least_as_uneven() {
        assert_eq!(sign_test(0, 0), 1.0);
        assert_eq!(sign_test(1, 1), 1.0);
        // 2 against 0: 2 · ¼.
        assert!((sign_test(2, 0) - 0.5).abs() < 1e-12);
        // 5 against 0: 2 / 32.
        assert!((sign_test(0, 5) - 0.0625).abs() < 1e-12);
        // 8 against 1: 2 · (1 + 9) / 512.
        assert!((sign_test(8, 1) - 20.0 / 512.0).abs() < 1e-12);
        // Large splits stay finite and in [0, 1], beyond where 2^-n underflows.
        let p = sign_test(300, 200);
        assert!(p > 0.0 && p < 1e-4, "{p}");
        assert!(sign_test(1500, 1500) > 0.95, "a balanced split of 3000");
        assert!(sign_test(1600, 1400) < 0.001);
    }

    #[test]
    fn trials_are_counted_as_gained_lost_sooner_or_later_and_by_their_wrong_signals() {
        let before = vec![row(
            Condition::AnotherDay,
            vec![
                outcome(0, None, 0),
                outcome(1, Some(5.0), 1),
                outcome(2, Some(2.0), 0),
                outcome(3, Some(3.0), 0),
                outcome(4, Some(1.0), 2),
            ],
        )];
        let after = vec![row(
            Condition::AnotherDay,
            vec![
                outcome(0, Some(4.0), 0),
                outcome(1, Some(2.5), 0),
                outcome(2, Some(2.0 + 1e-9), 0),
                outcome(3, None, 1),
                outcome(4, Some(1.0), 2),
            ],
        )];
        let c = compare(&before, &after, Pairing::SameRows).expect("the same trials");
        assert_eq!(c.rows.len(), 1);
        let r = &c.rows[0];
        assert_eq!(
            (r.gained, r.lost, r.sooner, r.later),
            (1, 1, 1, 0),
            "trial 2's time is the same to within rounding"
        );
        assert_eq!((r.correct_before, r.correct_after), (4, 4));
        assert_eq!((r.fewer_wrong, r.more_wrong), (1, 1));
        assert_eq!((r.wrong_before, r.wrong_after), (3, 3));
        assert!((r.time_p - sign_test(2, 1)).abs() < 1e-12);
        assert_eq!(r.wrong_p, 1.0);
        assert_eq!(
            r.changed.iter().map(|t| t.index).collect::<Vec<_>>(),
            vec![0, 1, 3]
        );
        let text = comparison_table(&c);
        assert!(
            text.contains("trial   3 (fall, --shard 4/5): 3.0 s, 0 wrong → never, 1 wrong"),
            "{text}"
        );
    }

    #[test]
    fn a_run_with_the_gaze_both_ways_compares_its_rows_without_it_against_those_with_it() {
        let off = row(
            Condition::HeadsOnBall,
            vec![outcome(0, Some(3.0), 0), outcome(1, None, 0)],
        );
        let on = ChallengeRow {
            active_gaze: true,
            ..row(
                Condition::HeadsOnBall,
                vec![outcome(0, Some(1.0), 0), outcome(1, Some(2.0), 0)],
            )
        };
        let run = vec![off, on];
        let c = compare(&run, &run, Pairing::GazeOffAgainstOn).expect("the same trials");
        assert_eq!(c.rows.len(), 1);
        let r = &c.rows[0];
        assert_eq!(r.row, "heads-on-ball team: gaze off → on");
        assert_eq!((r.gained, r.sooner, r.lost, r.later), (1, 1, 0, 0));
        assert!(c.only_before.is_empty() && c.only_after.is_empty());
        // Row by row, each row meets itself: nothing moved.
        let same = compare(&run, &run, Pairing::SameRows).expect("the same run");
        assert_eq!(same.rows.len(), 2);
        assert!(same.rows.iter().all(|r| r.changed.is_empty()));
    }

    #[test]
    fn rows_of_one_run_only_are_named_and_other_trials_or_a_missing_one_are_refused() {
        let before = vec![
            row(Condition::AnotherDay, vec![outcome(0, Some(1.0), 0)]),
            row(Condition::Crowded, vec![outcome(0, Some(1.0), 0)]),
        ];
        let after = vec![row(Condition::AnotherDay, vec![outcome(0, Some(1.0), 0)])];
        let c = compare(&before, &after, Pairing::SameRows).expect("comparable");
        assert_eq!(c.only_before, vec!["crowded team".to_string()]);
        assert!(c.only_after.is_empty());
        assert!(comparison_table(&c).contains("crowded team: only in the first run, not compared"));
        // Another seed meets other events.
        let mut other = after.clone();
        other[0].outcomes[0].event = EventKind::Substitute;
        assert!(matches!(
            compare(&before, &other, Pairing::SameRows),
            Err(CompareError::OtherTrials { index: 0, .. })
        ));
        // A shard against the whole run.
        let two = vec![row(
            Condition::AnotherDay,
            vec![outcome(0, Some(1.0), 0), outcome(1, Some(1.0), 0)],
        )];
        let mut shard = two.clone();
        shard[0].outcomes.truncate(1);
        assert!(matches!(
            compare(&two, &shard, Pairing::SameRows),
            Err(CompareError::Missing {
                index: 1,
                which: "second",
                ..
            })
        ));
        assert!(matches!(
            compare(&two, &after, Pairing::SameRows),
            Err(CompareError::Planned { a: 2, b: 1, .. })
        ));
    }
}

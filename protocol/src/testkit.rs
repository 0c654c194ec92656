//! Helpers for fuzzing decoders with proptest, shared by the workspace's tests
//! (feature `testkit`): a runner whose number of inputs comes from `FUZZ_CASES`
//! (default 2000, what CI runs; `scripts/fuzz-long` runs a million) and that
//! prints how many it tried, and a strategy of random bytes and mutations of a
//! valid input.

use proptest::collection::vec;
use proptest::prelude::*;
use proptest::test_runner::{Config, TestCaseError, TestRunner};

/// Runs `check` on `FUZZ_CASES` (default 2000) inputs and prints how many.
pub fn fuzz<S: Strategy>(name: &str, strategy: S, check: impl Fn(S::Value) -> Result<(), TestCaseError>) {
    let cases = std::env::var("FUZZ_CASES")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(2000);
    let mut runner = TestRunner::new(Config {
        cases,
        failure_persistence: None,
        ..Config::default()
    });
    let result = runner.run(&strategy, check);
    println!(
        "fuzz {name}: {cases} inputs, {} failures",
        usize::from(result.is_err())
    );
    if let Err(e) = result {
        panic!("fuzz {name}: {e}");
    }
}

/// Random bytes, or `valid` with a few bytes changed, inserted or cut off.
pub fn mutations(valid: Vec<u8>, max_len: usize) -> impl Strategy<Value = Vec<u8>> {
    let n = valid.len().max(1);
    prop_oneof![
        vec(any::<u8>(), 0..max_len),
        (
            vec((0..n, any::<u8>()), 1..8),
            vec((0..n, any::<u8>()), 0..3),
            0..=n
        )
            .prop_map(move |(flips, inserts, cut)| {
                let mut v = valid.clone();
                for (i, b) in flips {
                    if let Some(x) = v.get_mut(i) {
                        *x ^= b | 1;
                    }
                }
                for (i, b) in inserts {
                    v.insert(i.min(v.len()), b);
                }
                v.truncate(cut.max(1).min(v.len()));
                v
            }),
    ]
}

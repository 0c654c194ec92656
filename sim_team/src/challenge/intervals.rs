//! How far a row's figures may be from what more trials would give: 95 %
//! confidence intervals that assume nothing of the distribution of the times.
//!
//! - The share of trials correct: Wilson's score interval.
//! - A percentile of the time to correct (a trial never corrected counting
//!   as later than any): the order statistics `X(l)` and `X(u)` whose ranks
//!   the binomial distribution of the number of trials below the percentile
//!   gives (each tail at most 2.5 %). When no rank within the trials bounds
//!   it above (50 trials cannot bound a p95: all 50 fall below it with
//!   chance 0.95^50 = 7.7 %) or the bound is a trial never corrected, the
//!   bound is `None`: not bounded by these trials.
//! - A rate of events (wrong signals per robot-hour): Garwood's exact
//!   interval of a Poisson count over the exposure. No wrong signal in 3.4
//!   robot-hours bounds the rate at 1.1 per robot-hour; to bound it at 0.1
//!   takes 37 robot-hours without one.

/// The normal quantile of 97.5 %.
const Z_95: f64 = 1.959_963_984_540_054;

/// Each tail's share of a 95 % interval.
const TAIL: f64 = 0.025;

/// Wilson's 95 % score interval of the share `k / n` (`[0, 1]` when `n` is 0).
pub fn wilson(k: usize, n: usize) -> [f64; 2] {
    if n == 0 {
        return [0.0, 1.0];
    }
    let (k, n) = (k as f64, n as f64);
    let p = k / n;
    let z2 = Z_95 * Z_95;
    let d = 1.0 + z2 / n;
    let centre = p + z2 / (2.0 * n);
    let half = Z_95 * (p * (1.0 - p) / n + z2 / (4.0 * n * n)).sqrt();
    [
        ((centre - half) / d).clamp(0.0, 1.0),
        ((centre + half) / d).clamp(0.0, 1.0),
    ]
}

/// `P(B <= j)` for every `j` in `0..=n`, `B` binomial of `n` trials with
/// chance `p` (0 < p < 1), summed in logarithms so that no term underflows
/// before it is too small to matter.
fn binomial_cdf(n: usize, p: f64) -> Vec<f64> {
    let (lp, lq) = (p.ln(), (1.0 - p).ln());
    let mut ln_pmf = n as f64 * lq;
    let mut cdf = Vec::with_capacity(n + 1);
    let mut sum = 0.0;
    for k in 0..=n {
        sum += ln_pmf.exp();
        cdf.push(sum.min(1.0));
        if k < n {
            ln_pmf += ((n - k) as f64 / (k + 1) as f64).ln() + lp - lq;
        }
    }
    cdf
}

/// The 1-based ranks `(l, u)` of the order statistics that bound the
/// `q`-quantile of `n` trials with 95 % confidence; `u` is `None` when no
/// rank within the trials bounds it above.
pub fn quantile_ranks(n: usize, q: f64) -> Option<(usize, Option<usize>)> {
    if n == 0 || q.is_nan() || q <= 0.0 || q >= 1.0 {
        return None;
    }
    let cdf = binomial_cdf(n, q);
    // P(B <= l - 1) <= 2.5 %: the largest such l (at least 1).
    let below = |j: usize| if j == 0 { 0.0 } else { cdf[j - 1] };
    let l = (1..=n).rev().find(|&l| below(l) <= TAIL).unwrap_or(1);
    // P(B >= u) <= 2.5 %: the smallest such u within the trials.
    let u = (1..=n).find(|&u| 1.0 - below(u) <= TAIL);
    Some((l, u))
}

/// The 95 % interval of the `q`-quantile of `times` (`None`: never
/// corrected), each bound `None` when these trials do not bound it (see the
/// module's text).
pub fn quantile_interval(times: &[Option<f64>], q: f64) -> [Option<f64>; 2] {
    let Some((l, u)) = quantile_ranks(times.len(), q) else {
        return [None, None];
    };
    let mut v: Vec<f64> = times.iter().map(|t| t.unwrap_or(f64::INFINITY)).collect();
    v.sort_by(f64::total_cmp);
    let finite = |x: f64| x.is_finite().then_some(x);
    [finite(v[l - 1]), u.and_then(|u| finite(v[u - 1]))]
}

/// `P(X <= k)` for `X` Poisson with mean `lambda` (> 0).
fn poisson_cdf(k: u32, lambda: f64) -> f64 {
    let mut ln_pmf = -lambda;
    let mut sum = 0.0;
    for i in 0..=k {
        sum += ln_pmf.exp();
        ln_pmf += lambda.ln() - f64::from(i + 1).ln();
    }
    sum.min(1.0)
}

/// The `lambda` at which `f` (falling in `lambda`) crosses `target`, by
/// bisection within `[0, hi]`.
fn solve_falling(f: impl Fn(f64) -> f64, target: f64, hi: f64) -> f64 {
    let (mut a, mut b) = (0.0f64, hi);
    for _ in 0..200 {
        let m = 0.5 * (a + b);
        if f(m) > target {
            a = m;
        } else {
            b = m;
        }
    }
    0.5 * (a + b)
}

/// Garwood's 95 % interval of the rate of `k` events in `exposure` (hours,
/// say): `[0, ∞)` written as `[0, f64::INFINITY]` when there is no exposure.
pub fn poisson_rate(k: u32, exposure: f64) -> [f64; 2] {
    if exposure.is_nan() || exposure <= 0.0 {
        return [0.0, f64::INFINITY];
    }
    let hi = 10.0 * f64::from(k) + 50.0;
    // The mean at which k or fewer events are 2.5 % likely.
    let upper = solve_falling(|l| poisson_cdf(k, l), TAIL, hi);
    // The mean at which k or more events are 2.5 % likely (0 for k = 0).
    let lower = if k == 0 {
        0.0
    } else {
        solve_falling(|l| poisson_cdf(k - 1, l), 1.0 - TAIL, hi)
    };
    [lower / exposure, upper / exposure]
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn wilsons_interval_of_every_trial_correct_in_fifty_reaches_down_to_93_percent() {
        let [lo, hi] = wilson(50, 50);
        assert!(
            (lo - 0.928_652).abs() < 1e-6 && (hi - 1.0).abs() < 1e-12,
            "{lo} {hi}"
        );
        let [lo, hi] = wilson(25, 50);
        assert!((lo - 0.366_445).abs() < 1e-6 && (hi - 0.633_555).abs() < 1e-6);
        // 99 % is shown only from about 380 trials all correct.
        assert!(wilson(370, 370)[0] < 0.99 && wilson(390, 390)[0] > 0.99);
        assert_eq!(wilson(0, 0), [0.0, 1.0]);
    }

    #[test]
    fn garwoods_interval_of_no_event_reaches_3_7_and_of_two_events_0_24_to_7_2() {
        // The chi-square quantiles halved: 3.689 for none; 0.242 and 7.225 for two.
        let [lo, hi] = poisson_rate(0, 1.0);
        assert!(lo == 0.0 && (hi - 3.688_879).abs() < 1e-5, "{lo} {hi}");
        let [lo, hi] = poisson_rate(2, 1.0);
        assert!(
            (lo - 0.242_209).abs() < 1e-5 && (hi - 7.224_688).abs() < 1e-5,
            "{lo} {hi}"
        );
        // Per robot-hour over 3.4 robot-hours; 0.1 needs about 37 of them.
        assert!((poisson_rate(0, 3.4)[1] - 3.688_879 / 3.4).abs() < 1e-5);
        assert!(poisson_rate(0, 36.0)[1] > 0.1 && poisson_rate(0, 37.0)[1] < 0.1);
        assert_eq!(poisson_rate(1, 0.0), [0.0, f64::INFINITY]);
    }

    #[test]
    fn fifty_trials_bound_a_median_both_ways_and_a_p95_from_below_only() {
        // Ranks from the exact binomial sums.
        assert_eq!(quantile_ranks(50, 0.5), Some((18, Some(33))));
        assert_eq!(quantile_ranks(50, 0.95), Some((44, None)));
        assert_eq!(quantile_ranks(72, 0.95), Some((64, Some(72))));
        assert_eq!(quantile_ranks(200, 0.95), Some((184, Some(197))));
        assert_eq!(quantile_ranks(0, 0.95), None);
        let times: Vec<Option<f64>> = (1..=50).map(|i| Some(f64::from(i))).collect();
        assert_eq!(quantile_interval(&times, 0.5), [Some(18.0), Some(33.0)]);
        assert_eq!(quantile_interval(&times, 0.95), [Some(44.0), None]);
        // A trial never corrected at the lower bound's rank: no bound.
        let mut never = times.clone();
        for t in never.iter_mut().skip(40) {
            *t = None;
        }
        assert_eq!(quantile_interval(&never, 0.95), [None, None]);
        let many: Vec<Option<f64>> = (1..=200).map(|i| Some(f64::from(i))).collect();
        assert_eq!(quantile_interval(&many, 0.95), [Some(184.0), Some(197.0)]);
    }
}

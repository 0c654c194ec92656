//! Property tests.

use proptest::prelude::*;
use robot_agent::filter::{FilterParams, ViewDirectionFilter};
use robot_agent::histogram::BINS;
use robot_agent::model::TileStats;

fn histogram() -> impl Strategy<Value = [f32; BINS]> {
    prop::array::uniform14(0.0f32..1.0).prop_map(|mut h| {
        let s: f32 = h.iter().sum::<f32>().max(1e-6);
        h.iter_mut().for_each(|v| *v /= s);
        h
    })
}

proptest! {
    #[test]
    fn the_moving_average_reproduces_the_batch_mean_and_variance_when_n_grows_with_the_count(
        xs in prop::collection::vec(histogram(), 1..40)
    ) {
        let mut t = TileStats::default();
        for x in &xs {
            t.update(x, f32::MAX, true);
        }
        let n = xs.len() as f64;
        for b in 0..BINS {
            let mean = xs.iter().map(|x| f64::from(x[b])).sum::<f64>() / n;
            let var = xs.iter().map(|x| (f64::from(x[b]) - mean).powi(2)).sum::<f64>() / n;
            prop_assert!((f64::from(t.mean[b]) - mean).abs() < 1e-4, "mean {} vs {}", t.mean[b], mean);
            prop_assert!((f64::from(t.variance[b]) - var).abs() < 1e-4, "var {} vs {}", t.variance[b], var);
        }
    }

    #[test]
    fn particle_weights_stay_normalised_and_azimuths_stay_in_range(
        seed in any::<u64>(),
        steps in prop::collection::vec(
            (-10.0f64..10.0, prop::collection::vec(prop::option::of(0.0f32..50.0), 36), -7.0f64..7.0),
            1..12,
        )
    ) {
        let mut f = ViewDirectionFilter::new(&FilterParams { seed, particles: 200, ..FilterParams::default() });
        for (motion, distances, predicted) in &steps {
            f.predict(*motion, 1.0 / 30.0);
            f.correct(*predicted, distances, 10, 1.0 / 30.0);
            let sum: f64 = f.weights().iter().sum();
            prop_assert!((sum - 1.0).abs() < 1e-9, "weights sum to {}", sum);
            prop_assert!(f.weights().iter().all(|w| w.is_finite() && *w >= 0.0));
            prop_assert!(f.azimuths().iter().all(|a| (0.0..std::f64::consts::TAU).contains(a)));
        }
    }
}

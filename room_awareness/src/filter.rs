//! The background evaluation: a particle filter over the view direction.
//!
//! Each particle is a hypothesis of the view centre, the azimuth on the tile
//! cylinder that the camera's optical axis really points at. The self-localization
//! predicts a view centre `α̂`; a particle at `α` says the perceived tiles are really
//! the model tiles `(α − α̂) / column width` columns further on. Its weight is
//! `exp(−λ (D(s)/D_min − 1))` with `D(s)` the shift distance of
//! [`crate::matching`] interpolated between whole columns, so the weighting does
//! not depend on the distance's scale: a hypothesis 10 % worse than the best one
//! gets `exp(−λ/10)` of its weight.
//!
//! Per frame: motion (the view-centre change caused by the head and body rotation
//! since the last frame, linearised at the current view centre, plus white noise),
//! weighting, low-variance resampling, and injection of a share of new particles
//! at the best-matching shift found by trying every column shift.

use std::f64::consts::TAU;

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};
use serde::{Deserialize, Serialize};

use crate::frames::wrap_two_pi;
use crate::params::ParamError;

/// View-direction filter parameters.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct FilterParams {
    /// Number of particles.
    pub particles: usize,
    /// The white motion noise as a random walk, degrees per square root of a
    /// second: a frame `dt` after the last adds `motion_noise_deg_per_sqrt_s ·
    /// √dt` (4.74: 1.5° per frame at 10 Hz).
    pub motion_noise_deg_per_sqrt_s: f64,
    /// Rate at which particles are replaced by injected ones, per second: a
    /// weighted frame `dt` after the last replaces the share `1 − exp(−rate · dt)`
    /// (0.513: 5 % per frame at 10 Hz).
    pub injection_per_s: f64,
    /// Spread of injected particles around the best shift, in columns.
    pub injection_spread_columns: f64,
    /// `λ` per second of frames, the sharpness of the relative likelihood with
    /// full evidence: a frame `dt` after the last weighs with `λ · dt`, so that
    /// the evidence of a second is the same at any frame rate (frames of one
    /// view are not independent; 80: 8 per frame at 10 Hz).
    pub likelihood_sharpness_per_s: f64,
    /// A frame with fewer perceived tiles than this is no evidence: it is not
    /// weighted at all.
    pub min_tiles: usize,
    /// With fewer perceived tiles than this, `λ` is scaled down in proportion: one
    /// or two tiles (the rest hidden by robots, or out of view) must not outvote a
    /// history of full frames.
    pub full_evidence_tiles: usize,
    /// Seed of the filter's random numbers.
    pub seed: u64,
}

impl Default for FilterParams {
    fn default() -> Self {
        Self {
            particles: 300,
            motion_noise_deg_per_sqrt_s: 4.74,
            injection_per_s: 0.513,
            injection_spread_columns: 0.3,
            likelihood_sharpness_per_s: 80.0,
            min_tiles: 2,
            full_evidence_tiles: 6,
            seed: 7,
        }
    }
}

impl FilterParams {
    pub fn validate(&self) -> Result<(), ParamError> {
        let bad = |m: String| Err(ParamError::Invalid(format!("filter: {m}")));
        if self.particles == 0 || self.particles > 100_000 {
            return bad(format!("particles {} must lie in 1..=100000", self.particles));
        }
        for (n, v) in [
            ("motion_noise_deg_per_sqrt_s", self.motion_noise_deg_per_sqrt_s),
            ("injection_per_s", self.injection_per_s),
            ("injection_spread_columns", self.injection_spread_columns),
            ("likelihood_sharpness_per_s", self.likelihood_sharpness_per_s),
        ] {
            if !(v.is_finite() && v >= 0.0) {
                return bad(format!("{n} {v} must be finite and not negative"));
            }
        }
        Ok(())
    }
}

/// The view-direction particle filter. Holds its buffers, so updates do not
/// allocate.
#[derive(Clone, Debug)]
pub struct ViewDirectionFilter {
    params: FilterParams,
    rng: ChaCha8Rng,
    azimuths: Vec<f64>,
    weights: Vec<f64>,
    scratch: Vec<f64>,
}

impl ViewDirectionFilter {
    pub fn new(params: &FilterParams) -> Self {
        let mut f = Self {
            params: params.clone(),
            rng: ChaCha8Rng::seed_from_u64(params.seed),
            azimuths: Vec::with_capacity(params.particles),
            weights: Vec::with_capacity(params.particles),
            scratch: Vec::with_capacity(params.particles),
        };
        f.reset();
        f
    }

    /// Spreads the particles uniformly around the cylinder (nothing known).
    pub fn reset(&mut self) {
        let n = self.params.particles;
        self.azimuths.clear();
        for _ in 0..n {
            let a = self.rng.random::<f64>() * TAU;
            self.azimuths.push(a);
        }
        self.weights.clear();
        self.weights.resize(n, 1.0 / n as f64);
    }

    /// Puts every particle around `centre` with a normal spread of `sigma` radians:
    /// the view direction the self-localization's belief predicts, when that belief
    /// has just been set (and may be wrong).
    pub fn set_around(&mut self, centre: f64, sigma: f64) {
        let n = self.params.particles;
        let normal = Normal::new(0.0, sigma.max(1e-6)).ok();
        self.azimuths.clear();
        for _ in 0..n {
            let d = normal.as_ref().map_or(0.0, |d| d.sample(&mut self.rng));
            self.azimuths.push(wrap_two_pi(centre + d));
        }
        self.weights.clear();
        self.weights.resize(n, 1.0 / n as f64);
    }

    /// The particles' azimuths in `[0, 2π)`.
    pub fn azimuths(&self) -> &[f64] {
        &self.azimuths
    }

    /// The particles' normalised weights.
    pub fn weights(&self) -> &[f64] {
        &self.weights
    }

    /// Moves every particle by `view_motion` radians plus the white noise of
    /// `dt` seconds.
    pub fn predict(&mut self, view_motion: f64, dt: f64) {
        let sigma = self.params.motion_noise_deg_per_sqrt_s.to_radians() * dt.max(0.0).sqrt();
        let noise = Normal::new(0.0, sigma.max(1e-12)).ok();
        for a in &mut self.azimuths {
            let n = match &noise {
                Some(d) if sigma > 0.0 => d.sample(&mut self.rng),
                _ => 0.0,
            };
            *a = wrap_two_pi(*a + view_motion + n);
        }
    }

    /// Weights the particles by the shift distances `distances[s]` (see
    /// [`crate::matching::shift_distances`]) of `tiles` perceived tiles relative to
    /// the predicted view centre `predicted` of a frame `dt` seconds after the
    /// last, resamples and injects. Returns the best shift, or `None` when no
    /// shift could be scored or the tiles are too few (then nothing changes).
    pub fn correct(
        &mut self,
        predicted: f64,
        distances: &[Option<f32>],
        tiles: usize,
        dt: f64,
    ) -> Option<i32> {
        let columns = distances.len();
        if columns == 0 || tiles < self.params.min_tiles.max(1) {
            return None;
        }
        let mut best: Option<(usize, f32)> = None;
        let mut sum = 0.0f64;
        let mut count = 0usize;
        for (s, d) in distances.iter().enumerate() {
            if let Some(d) = *d {
                sum += f64::from(d);
                count += 1;
                if best.is_none_or(|(_, b)| d < b) {
                    best = Some((s, d));
                }
            }
        }
        let (best_shift, best_d) = best?;
        let unknown = sum / count as f64;
        let d_min = f64::from(best_d).max(1e-6);
        let width = TAU / columns as f64;
        let evidence = (tiles as f64 / self.params.full_evidence_tiles.max(1) as f64).min(1.0);
        let dt = dt.max(0.0);
        let lambda = self.params.likelihood_sharpness_per_s * dt * evidence;
        let d_at = |i: usize| distances[i % columns].map_or(unknown, f64::from);
        let mut total = 0.0;
        for (a, w) in self.azimuths.iter().zip(self.weights.iter_mut()) {
            let x = wrap_two_pi(*a - predicted) / width;
            let i = x.floor() as usize % columns;
            let t = x - x.floor();
            let d = (1.0 - t) * d_at(i) + t * d_at(i + 1);
            *w *= (-lambda * (d / d_min - 1.0)).exp();
            total += *w;
        }
        if !(total.is_finite() && total > 0.0) {
            self.weights.fill(1.0 / self.azimuths.len() as f64);
        } else {
            self.weights.iter_mut().for_each(|w| *w /= total);
        }
        self.resample();
        self.inject(predicted + best_shift as f64 * width, width, dt);
        Some(if best_shift > columns / 2 {
            best_shift as i32 - columns as i32
        } else {
            best_shift as i32
        })
    }

    /// Low-variance (systematic) resampling.
    fn resample(&mut self) {
        let n = self.azimuths.len();
        let step = 1.0 / n as f64;
        let mut u = self.rng.random::<f64>() * step;
        let mut c = self.weights[0];
        let mut i = 0;
        self.scratch.clear();
        for _ in 0..n {
            while u > c && i + 1 < n {
                i += 1;
                c += self.weights[i];
            }
            self.scratch.push(self.azimuths[i]);
            u += step;
        }
        std::mem::swap(&mut self.azimuths, &mut self.scratch);
        self.weights.fill(step);
    }

    fn inject(&mut self, centre: f64, width: f64, dt: f64) {
        let n = self.azimuths.len();
        let share = 1.0 - (-self.params.injection_per_s * dt).exp();
        let k = (share * n as f64).round() as usize;
        let spread = (self.params.injection_spread_columns * width).max(1e-12);
        let Ok(normal) = Normal::new(0.0, spread) else {
            return;
        };
        for _ in 0..k {
            let i = self.rng.random_range(0..n);
            self.azimuths[i] = wrap_two_pi(centre + normal.sample(&mut self.rng));
        }
    }

    /// Share of particles within `half_width` of `azimuth`.
    pub fn share_near(&self, azimuth: f64, half_width: f64) -> f64 {
        let near = self
            .azimuths
            .iter()
            .zip(&self.weights)
            .filter(|(a, _)| crate::frames::angle_distance(**a, azimuth) <= half_width)
            .map(|(_, w)| *w)
            .sum::<f64>();
        near.min(1.0)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_relative_eq;
    use std::f64::consts::PI;

    #[test]
    fn a_new_filter_spreads_its_particles_around_the_whole_cylinder() {
        let f = ViewDirectionFilter::new(&FilterParams::default());
        let front = f.share_near(0.0, PI / 2.0);
        assert!((front - 0.5).abs() < 0.1, "{front}");
        assert_relative_eq!(f.weights().iter().sum::<f64>(), 1.0, epsilon = 1e-9);
    }

    #[test]
    fn repeated_evidence_for_one_shift_gathers_the_particles_there() {
        let mut f = ViewDirectionFilter::new(&FilterParams::default());
        let columns = 36;
        let width = TAU / columns as f64;
        // The best match is 18 columns (half a turn) from the predicted view centre.
        let distances: Vec<Option<f32>> = (0..columns)
            .map(|s| {
                let off = (s - 18i32).abs() as f32;
                Some(1.0 + 0.2 * off)
            })
            .collect();
        for _ in 0..30 {
            f.predict(0.0, 0.1);
            assert_eq!(f.correct(0.3, &distances, 10, 0.1), Some(18));
        }
        let at_mirror = f.share_near(0.3 + 18.0 * width, 0.5);
        assert!(at_mirror > 0.8, "{at_mirror}");
        assert!(f.share_near(0.3, 0.5) < 0.05);
    }

    #[test]
    fn one_or_two_tiles_do_not_outvote_a_history_of_full_frames() {
        let columns = 36i32;
        let favouring = |centre: i32| -> Vec<Option<f32>> {
            (0..columns)
                .map(|s| {
                    let off = ((s - centre).rem_euclid(columns)).min((centre - s).rem_euclid(columns));
                    Some(1.0 + 0.02 * off as f32)
                })
                .collect()
        };
        let converged = || {
            let mut f = ViewDirectionFilter::new(&FilterParams::default());
            for _ in 0..30 {
                f.predict(0.0, 0.1);
                f.correct(0.0, &favouring(0), 10, 0.1);
            }
            f
        };
        // A frame below `min_tiles` is no evidence.
        let mut f = ViewDirectionFilter::new(&FilterParams {
            min_tiles: 3,
            ..FilterParams::default()
        });
        let before = f.azimuths().to_vec();
        assert_eq!(f.correct(0.0, &favouring(18), 2, 0.1), None);
        assert_eq!(f.azimuths(), &before[..]);
        // Two tiles move the particles less than ten would.
        let mut two = converged();
        let mut ten = converged();
        for _ in 0..5 {
            two.predict(0.0, 0.1);
            ten.predict(0.0, 0.1);
            two.correct(0.0, &favouring(18), 2, 0.1);
            ten.correct(0.0, &favouring(18), 10, 0.1);
        }
        let (a, b) = (two.share_near(0.0, 0.5), ten.share_near(0.0, 0.5));
        assert!(a > b + 0.1, "two tiles {a}, ten tiles {b}");
    }

    #[test]
    fn with_no_scored_shift_the_filter_is_left_as_it_was() {
        let mut f = ViewDirectionFilter::new(&FilterParams::default());
        let before = f.azimuths().to_vec();
        assert_eq!(f.correct(0.0, &[None; 36], 10, 0.1), None);
        assert_eq!(f.azimuths(), &before[..]);
    }

    #[test]
    fn a_filter_set_around_a_view_centre_holds_all_its_particles_near_it() {
        let mut f = ViewDirectionFilter::new(&FilterParams::default());
        f.set_around(6.2, 0.05);
        assert!(f.share_near(6.2, 0.2) > 0.99);
        assert!(f.share_near(6.2 - PI, PI / 2.0) < 0.01);
        assert_relative_eq!(f.weights().iter().sum::<f64>(), 1.0, epsilon = 1e-9);
    }

    #[test]
    fn motion_moves_every_particle_by_the_view_change() {
        let mut f = ViewDirectionFilter::new(&FilterParams {
            motion_noise_deg_per_sqrt_s: 0.0,
            ..FilterParams::default()
        });
        let before = f.azimuths().to_vec();
        f.predict(0.5, 0.1);
        for (a, b) in before.iter().zip(f.azimuths()) {
            assert_relative_eq!(crate::frames::normalize_angle(b - a), 0.5, epsilon = 1e-9);
        }
    }
}

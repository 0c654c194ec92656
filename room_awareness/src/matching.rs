//! Comparing perceived histograms with the background model.
//!
//! The likelihood must hold up with very few observations per tile: with one to
//! three perceptions the model's variances are zero or nearly so, and a plain
//! variance-normalised distance then calls a tiny, meaningless difference huge.
//! The default distance therefore shrinks each bin's variance towards a prior that
//! is proportional to the bin's mass (the variance a multinomial count would have):
//!
//! ```text
//! s²_b = (n·σ²_b + n0·κ·(h_b + μ_b)) / (n + n0) + ε
//! d(h, m) = Σ_b (h_b − μ_b)² / s²_b
//! ```
//!
//! with `n = min(count, N)` the tile's effective number of perceptions. With few
//! perceptions this is the chi-square distance `Σ (h − μ)² / (h + μ)` scaled by
//! `1/κ`, robust because it needs no variance at all; as perceptions accumulate the
//! learned variance takes over and unstable bins (a door that opens, spectators)
//! count less. Plain chi-square and the Bhattacharyya (Hellinger) distance can be
//! chosen instead for comparison.
//!
//! A shift `s` compares every perceived tile with the model tile `s` columns further
//! counter-clockwise; `D(s)` is the mean tile distance over the perceived tiles the
//! model knows at that shift.

use serde::{Deserialize, Serialize};

use crate::histogram::{Histogram, Percept, BINS};
use crate::model::{BackgroundModel, TileStats};
use crate::params::ParamError;

/// Which histogram distance to use.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum DistanceKind {
    /// Chi-square with the variance shrunk towards a multinomial prior (default).
    ShrunkChiSquare,
    /// Plain chi-square `Σ (h − μ)² / (h + μ)`.
    ChiSquare,
    /// Hellinger form of the Bhattacharyya distance `sqrt(1 − Σ sqrt(h μ))`.
    Bhattacharyya,
}

/// Matching parameters.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct MatchParams {
    pub distance: DistanceKind,
    /// Weight `n0` of the prior variance, in perceptions.
    pub prior_strength: f32,
    /// Prior variance per unit of bin mass, `κ`.
    pub prior_scale: f32,
    /// Variance floor `ε`.
    pub variance_floor: f32,
    /// A shift is scored only when the model knows at least this share of the
    /// perceived tiles there.
    pub min_known_share: f32,
}

impl Default for MatchParams {
    fn default() -> Self {
        Self {
            distance: DistanceKind::ShrunkChiSquare,
            prior_strength: 4.0,
            prior_scale: 0.05,
            variance_floor: 1e-4,
            min_known_share: 0.5,
        }
    }
}

impl MatchParams {
    pub fn validate(&self) -> Result<(), ParamError> {
        let positive = [
            ("prior_strength", self.prior_strength),
            ("prior_scale", self.prior_scale),
            ("variance_floor", self.variance_floor),
        ];
        for (name, v) in positive {
            if !(v.is_finite() && v > 0.0) {
                return Err(ParamError::Invalid(format!(
                    "matching: {name} {v} must be positive"
                )));
            }
        }
        if !(0.0..=1.0).contains(&self.min_known_share) {
            return Err(ParamError::Invalid(format!(
                "matching: min_known_share {} must lie in [0, 1]",
                self.min_known_share
            )));
        }
        Ok(())
    }
}

/// Distance between a perceived histogram and a model tile (0 for identical).
/// `n_cap` is the model's N, which caps the tile's effective number of perceptions.
pub fn tile_distance(params: &MatchParams, n_cap: f32, h: &Histogram, m: &TileStats) -> f32 {
    match params.distance {
        DistanceKind::ShrunkChiSquare => {
            let n = (m.count as f32).min(n_cap);
            let n0 = params.prior_strength;
            let mut d = 0.0;
            for b in 0..BINS {
                let diff = h[b] - m.mean[b];
                let prior = params.prior_scale * (h[b] + m.mean[b]);
                let s2 = (n * m.variance[b] + n0 * prior) / (n + n0) + params.variance_floor;
                d += diff * diff / s2;
            }
            d
        }
        DistanceKind::ChiSquare => {
            let mut d = 0.0;
            for b in 0..BINS {
                let s = h[b] + m.mean[b];
                if s > 1e-9 {
                    let diff = h[b] - m.mean[b];
                    d += diff * diff / s;
                }
            }
            d
        }
        DistanceKind::Bhattacharyya => {
            let bc: f32 = (0..BINS).map(|b| (h[b] * m.mean[b]).max(0.0).sqrt()).sum();
            (1.0 - bc).max(0.0).sqrt()
        }
    }
}

/// `D(s)` for every column shift `s` in `0..columns`; `None` where the model knows
/// too few of the perceived tiles. `out` is resized to the number of columns.
pub fn shift_distances(
    params: &MatchParams,
    n_cap: f32,
    model: &BackgroundModel,
    percepts: &[Percept],
    out: &mut Vec<Option<f32>>,
) {
    let geometry = model.geometry();
    let columns = i32::from(geometry.columns);
    out.clear();
    out.resize(columns as usize, None);
    if percepts.is_empty() {
        return;
    }
    let need = (params.min_known_share * percepts.len() as f32).max(1.0);
    for (s, slot) in out.iter_mut().enumerate() {
        let mut sum = 0.0;
        let mut known = 0usize;
        for p in percepts {
            let m = model.tile(geometry.shifted(p.tile, s as i32));
            if m.count > 0 {
                sum += tile_distance(params, n_cap, &p.histogram, m);
                known += 1;
            }
        }
        if known as f32 >= need {
            *slot = Some(sum / known as f32);
        }
    }
}

/// The model's own distance between the tiles of `percepts` and their mirror
/// images `half_turn` columns away: the mean, over the percepts whose both
/// tiles the model knows, of the distance from one tile's mean histogram to
/// the other tile; `None` when fewer than `min_known_share` of the percepts
/// have both. Near a frame's own distance to its tiles in a hall whose two
/// ends look alike, far above it where they differ.
pub fn mirror_distance(
    params: &MatchParams,
    n_cap: f32,
    model: &BackgroundModel,
    percepts: &[Percept],
    half_turn: i32,
) -> Option<f32> {
    let geometry = model.geometry();
    let need = (params.min_known_share * percepts.len() as f32).max(1.0);
    let mut sum = 0.0;
    let mut known = 0usize;
    for p in percepts {
        let here = model.tile(p.tile);
        let there = model.tile(geometry.shifted(p.tile, half_turn));
        if here.count > 0 && there.count > 0 {
            sum += tile_distance(params, n_cap, &here.mean, there);
            known += 1;
        }
    }
    (known as f32 >= need).then(|| sum / known as f32)
}

/// How many tiles the model knows together with their mirror images
/// `half_turn` columns away (each pair counted from both of its tiles).
pub fn mirror_pairs(model: &BackgroundModel, half_turn: i32) -> usize {
    let geometry = model.geometry();
    (0..geometry.count() as u16)
        .filter(|&id| model.tile(id).count > 0 && model.tile(geometry.shifted(id, half_turn)).count > 0)
        .count()
}

/// Tiles known together with their mirror images from which a model is taken
/// to know both ends of the hall.
pub const MIN_MIRROR_PAIRS: usize = 6;

/// The smallest `D(s)` for shifts within `window` columns of `centre`.
pub fn best_in_window(distances: &[Option<f32>], centre: i32, window: i32) -> Option<(i32, f32)> {
    let c = distances.len() as i32;
    if c == 0 {
        return None;
    }
    let mut best: Option<(i32, f32)> = None;
    for s in centre - window..=centre + window {
        let i = s.rem_euclid(c);
        if let Some(d) = distances[i as usize] {
            if best.is_none_or(|(_, b)| d < b) {
                best = Some((s - centre, d));
            }
        }
    }
    best
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::ModelParams;
    use crate::tiles::TileParams;

    fn one_hot(b: usize) -> Histogram {
        let mut h = [0.0; BINS];
        h[b] = 1.0;
        h
    }

    #[test]
    fn every_distance_is_zero_for_identical_histograms_and_grows_with_difference() {
        let mut m = TileStats::default();
        m.update(
            &[
                0.5, 0.5, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0,
            ],
            50.0,
            true,
        );
        for kind in [
            DistanceKind::ShrunkChiSquare,
            DistanceKind::ChiSquare,
            DistanceKind::Bhattacharyya,
        ] {
            let p = MatchParams {
                distance: kind,
                ..MatchParams::default()
            };
            let same = tile_distance(&p, 50.0, &m.mean, &m);
            let near = tile_distance(
                &p,
                50.0,
                &[
                    0.6, 0.4, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0,
                ],
                &m,
            );
            let far = tile_distance(&p, 50.0, &one_hot(7), &m);
            assert!(same.abs() < 1e-3, "{kind:?}: {same}");
            assert!(same < near && near < far, "{kind:?}: {same} {near} {far}");
        }
    }

    #[test]
    fn a_well_learned_unstable_bin_counts_less_than_a_stable_one() {
        let p = MatchParams::default();
        let mut stable = TileStats::default();
        let mut unstable = TileStats::default();
        for i in 0..50 {
            stable.update(
                &[
                    0.5, 0.5, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0,
                ],
                50.0,
                true,
            );
            let a = if i % 2 == 0 { 0.3 } else { 0.7 };
            unstable.update(
                &[
                    a,
                    1.0 - a,
                    0.0,
                    0.0,
                    0.0,
                    0.0,
                    0.0,
                    0.0,
                    0.0,
                    0.0,
                    0.0,
                    0.0,
                    0.0,
                    0.0,
                ],
                50.0,
                true,
            );
        }
        let x = [
            0.65, 0.35, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0,
        ];
        assert!(tile_distance(&p, 50.0, &x, &unstable) < tile_distance(&p, 50.0, &x, &stable));
    }

    #[test]
    fn the_shift_that_maps_perceived_tiles_onto_their_model_tiles_has_the_smallest_distance() {
        let g = TileParams::default();
        let mut model = BackgroundModel::new(&g);
        let all: Vec<Percept> = (0..g.count() as u16)
            .map(|t| Percept {
                tile: t,
                histogram: {
                    // A distinct histogram for every tile.
                    let mut h = one_hot(usize::from(g.row_of(t)) + 2);
                    let a = f32::from(g.column_of(t)) / f32::from(g.columns);
                    h[0] = a * 0.5;
                    h[1] = (1.0 - a) * 0.5;
                    h[usize::from(g.row_of(t)) + 2] = 0.5;
                    h
                },
                pixels: 500,
                view_angle: 0.0,
            })
            .collect();
        model.update(&all, &ModelParams::default());
        // The robot believes it sees tiles 0..3, but really sees those 5 columns on.
        let perceived: Vec<Percept> = (0..3)
            .map(|c| Percept {
                tile: c,
                histogram: model.tile(g.shifted(c, 5)).mean,
                pixels: 500,
                view_angle: 0.0,
            })
            .collect();
        let mut d = Vec::new();
        shift_distances(&MatchParams::default(), 50.0, &model, &perceived, &mut d);
        let (s, best) = best_in_window(&d, 0, 18).unwrap();
        assert_eq!(s, 5);
        assert!(best < 1e-3);
        assert_eq!(best_in_window(&d, 0, 1).map(|(s, _)| s.abs() <= 1), Some(true));
    }

    #[test]
    fn the_mirror_distance_is_zero_in_a_hall_whose_ends_are_alike_and_large_where_they_differ() {
        let g = TileParams::default();
        let half = i32::from(g.columns / 2);
        let tile = |column: u16, bin: usize| Percept {
            tile: column,
            histogram: one_hot(bin),
            pixels: 500,
            view_angle: 0.0,
        };
        let in_view: Vec<Percept> = (0..3).map(|c| tile(c, 1)).collect();
        let mirror = |bin: usize| -> Vec<Percept> { (0..3).map(|c| tile(g.shifted(c, half), bin)).collect() };
        let p = MatchParams::default();
        let mut alike = BackgroundModel::new(&g);
        alike.update(&in_view, &ModelParams::default());
        assert_eq!(
            mirror_distance(&p, 50.0, &alike, &in_view, half),
            None,
            "the mirror images unknown"
        );
        alike.update(&mirror(1), &ModelParams::default());
        let mut unlike = BackgroundModel::new(&g);
        unlike.update(&in_view, &ModelParams::default());
        unlike.update(&mirror(7), &ModelParams::default());
        let same = mirror_distance(&p, 50.0, &alike, &in_view, half).unwrap();
        let other = mirror_distance(&p, 50.0, &unlike, &in_view, half).unwrap();
        assert!(same < 1e-6, "{same}");
        assert!(other > 1.0, "{other}");
    }
}

//! Merging the background models the robots learn into the team's (the venue's)
//! model. A plain struct without I/O: the node feeds it deltas and statuses.
//!
//! Each robot's latest statistics per tile are kept; the merged tile pools them,
//! weighting each robot by its count (capped at `n_cap`, so no robot outweighs the
//! rest by having played longer):
//!
//! ```text
//! n = Σ n_r,   μ = Σ n_r μ_r / n,   σ² = Σ n_r (σ²_r + (μ_r − μ)²) / n
//! ```
//!
//! A model loaded from disk (an earlier session's merge) takes part as one more
//! contributor, trusted like two robots. Only robots confident in their pose
//! contribute.
//!
//! The mirror check is a vote, so the first robot to speak does not decide: every
//! robot's statistics are kept, and after each contribution every robot is
//! compared with each other one, pair by pair (a pool of the others would let a
//! mirrored robot speak for tiles only it knows). A robot that matches the ones
//! it shares enough tiles with better turned by half a circle (it learned while
//! mirrored) is *mirrored* when at least two of them (or the stored model) see it
//! turned and they outweigh those that see it as they do: its statistics leave
//! the merge and it is flagged. Seen turned by a single other robot it is
//! *undecided*: not merged until a third one says which is right. A merged tile is
//! published only when at least `min_support` accepted contributors know it, so
//! no single robot's view reaches its teammates unconfirmed. A robot counts as
//! seen turned only while the team's model tells the hall's two ends apart
//! ([`MergeParams::mirror_min_hall_contrast`]): in a hall whose ends look
//! alike, which end a robot's tiles match better says where it stood, not
//! whether it is mirrored.

use std::collections::{BTreeMap, BTreeSet};

use protocol::model_wire::same_geometry;
use protocol::{ModelDelta, RobotStatus};
use room_awareness::histogram::BINS;
use room_awareness::matching::{tile_distance, MatchParams};
use room_awareness::model::{BackgroundModel, TileStats};
use room_awareness::tiles::{TileId, TileParams};
use serde::{Deserialize, Serialize};

/// Merge parameters.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct MergeParams {
    /// Count at which a robot's weight in a tile stops growing.
    pub n_cap: f32,
    /// A robot contributes only while its confidence in its pose is at least this
    /// and its localization spread at most `max_spread_m`.
    pub min_confidence: f32,
    pub max_spread_m: f32,
    /// A contribution is checked against the consensus once they share this many
    /// tiles; below, it is accepted unchecked.
    pub min_shared_tiles: usize,
    /// Rejected as mirrored when the mean distance turned by half a circle times
    /// this is below the mean distance as it is.
    pub mirror_margin: f32,
    /// Accepted contributors (the stored model counts as this many) a merged tile
    /// needs before it is part of the merged model.
    pub min_support: usize,
    /// A contributor that matches another turned by half a circle counts as
    /// seen turned only while the others' models tell the hall's ends apart:
    /// pooled (every contributor but the one judged), the mean distance
    /// between a pooled tile and the pooled tile half a circle round at least
    /// this many times the mean distance between each of them's tiles and the
    /// pool's (over at least `min_shared_tiles` tiles each); otherwise the
    /// pair is unclear. A tile is seen differently from every place (the
    /// model is a cylinder; the hall is not), so in a hall whose two ends look
    /// alike two right robots on opposite sides of the field can match each
    /// other better turned; a robot flagged then takes the team's model in
    /// place of its own and flips a right pose (`sim_team challenge
    /// --condition near-symmetric --mode team`, `docs/challenge.md`). Judges
    /// standing on one side only see such differences as the ends' and cannot
    /// tell. 0 turns it off.
    pub mirror_min_hall_contrast: f32,
}

impl Default for MergeParams {
    fn default() -> Self {
        Self {
            n_cap: 50.0,
            min_confidence: 0.6,
            max_spread_m: 0.6,
            min_shared_tiles: 4,
            mirror_margin: 1.2,
            min_support: 2,
            mirror_min_hall_contrast: 8.0,
        }
    }
}

/// What became of a delta.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum Outcome {
    /// Merged; these merged tiles changed.
    Accepted(Vec<TileId>),
    /// Not confident in its pose (or no status yet): ignored, not held against it.
    NotConfident,
    /// It learned while mirrored: rejected, the robot is flagged.
    Mirrored,
    /// It disagrees with the one other robot there is: kept, not merged, until
    /// another robot decides.
    Undecided,
    /// Learned on another tile geometry.
    WrongGeometry,
}

/// The merged model and every robot's contribution.
#[derive(Clone, Debug)]
pub struct Merger {
    params: MergeParams,
    geometry: TileParams,
    match_params: MatchParams,
    /// Every contributor's latest statistics; contributor 0 is the model loaded
    /// from disk; players are 1..=20.
    contributions: BTreeMap<u8, Vec<TileStats>>,
    /// Contributors whose statistics are merged.
    accepted: BTreeSet<u8>,
    merged: BackgroundModel,
    version: u32,
    flagged: BTreeSet<u8>,
    rejected: u64,
    /// The players the stored model was learned from (its provenance).
    stored_contributors: BTreeSet<u8>,
}

/// How two contributors' statistics compare.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Relation {
    /// The same room.
    Same,
    /// The room turned by half a circle.
    Turned,
    /// Enough tiles in common, but neither clearly.
    Unclear,
}

/// How a contributor compares with the others.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Standing {
    Accepted,
    Mirrored,
    Undecided,
}

/// The contributor key of the model loaded from disk.
pub const STORED: u8 = 0;

impl Merger {
    pub fn new(params: &MergeParams, geometry: &TileParams) -> Self {
        Self {
            params: params.clone(),
            geometry: geometry.clone(),
            match_params: MatchParams::default(),
            contributions: BTreeMap::new(),
            accepted: BTreeSet::new(),
            merged: BackgroundModel::new(geometry),
            version: 0,
            flagged: BTreeSet::new(),
            rejected: 0,
            stored_contributors: BTreeSet::new(),
        }
    }

    /// Starts from a stored model (the venue's model from an earlier session),
    /// learned from `contributors`.
    pub fn with_stored(mut self, stored: BackgroundModel, contributors: BTreeSet<u8>) -> Self {
        if stored.check_geometry(&self.geometry).is_ok() {
            self.merged.set_carpet(stored.carpet());
            self.contributions.insert(STORED, stored.tiles().to_vec());
            self.accepted.insert(STORED);
            self.stored_contributors = contributors;
            self.remerge_all();
        }
        self
    }

    /// Whether the stored model takes part in the merge.
    pub fn has_stored(&self) -> bool {
        self.accepted.contains(&STORED)
    }

    /// The players the merged model is learned from: the accepted robots, and
    /// the stored model's contributors while it takes part.
    pub fn contributors(&self) -> BTreeSet<u8> {
        let mut c: BTreeSet<u8> = self.accepted.iter().copied().filter(|p| *p != STORED).collect();
        if self.has_stored() {
            c.extend(&self.stored_contributors);
        }
        c
    }

    /// A robot the stored model was learned from is flagged as mirrored now:
    /// the stored model leaves the merge (it may hold that robot's turned room).
    fn distrust_stored_if_flagged(&mut self) -> bool {
        if self.has_stored() && self.flagged.iter().any(|p| self.stored_contributors.contains(p)) {
            self.contributions.remove(&STORED);
            self.accepted.remove(&STORED);
            self.remerge_all();
            return true;
        }
        false
    }

    pub fn merged(&self) -> &BackgroundModel {
        &self.merged
    }

    /// Incremented whenever a merged tile changes.
    pub fn version(&self) -> u32 {
        self.version
    }

    /// Robots whose contributions were rejected as mirrored (until they send one
    /// that is not).
    pub fn flagged(&self) -> &BTreeSet<u8> {
        &self.flagged
    }

    /// Number of rejected contributions.
    pub fn rejected(&self) -> u64 {
        self.rejected
    }

    /// Takes a robot's delta with its latest status.
    pub fn contribute(&mut self, player: u8, delta: &ModelDelta, status: Option<&RobotStatus>) -> Outcome {
        if !same_geometry(&delta.geometry, &self.geometry) {
            return Outcome::WrongGeometry;
        }
        let confident = status.is_some_and(|s| {
            s.confidence_current >= self.params.min_confidence
                && s.confidence_current > s.confidence_mirrored
                && s.spread <= self.params.max_spread_m
                && !s.fallen
                && !s.penalised
        });
        if !confident {
            return Outcome::NotConfident;
        }
        let count = self.geometry.count();
        let tiles = self
            .contributions
            .entry(player)
            .or_insert_with(|| vec![TileStats::default(); count]);
        for u in &delta.tiles {
            if let Some(t) = tiles.get_mut(usize::from(u.index)) {
                *t = TileStats {
                    count: u.count,
                    mean: u.mean,
                    variance: u.variance,
                };
            }
        }
        if self.merged.carpet().is_none() {
            self.merged.set_carpet(delta.carpet);
        }
        // Everybody again: this contribution changes the others' pool too.
        let standings: BTreeMap<u8, Standing> = self
            .contributions
            .keys()
            .map(|&p| (p, self.standing(p)))
            .collect();
        let accepted: BTreeSet<u8> = standings
            .iter()
            .filter(|(_, s)| **s == Standing::Accepted)
            .map(|(p, _)| *p)
            .collect();
        self.flagged = standings
            .iter()
            .filter(|(_, s)| **s == Standing::Mirrored)
            .map(|(p, _)| *p)
            .collect();
        let changed: Vec<TileId> = delta
            .tiles
            .iter()
            .map(|u| u.index)
            .filter(|&i| usize::from(i) < count)
            .collect();
        if accepted != self.accepted {
            self.accepted = accepted;
            self.remerge_all();
        } else if self.accepted.contains(&player) {
            self.remerge(&changed);
        }
        if self.distrust_stored_if_flagged() {
            tracing::warn!(
                flagged = ?self.flagged,
                "a robot the stored model was learned from is flagged as mirrored: the stored model leaves the merge"
            );
        }
        match standings.get(&player) {
            Some(Standing::Accepted) => Outcome::Accepted(changed),
            Some(Standing::Mirrored) => {
                self.rejected += 1;
                Outcome::Mirrored
            }
            _ => Outcome::Undecided,
        }
    }

    /// How much a contributor's word weighs in the vote.
    fn weight(&self, contributor: u8) -> usize {
        if contributor == STORED {
            self.params.min_support.max(2)
        } else {
            1
        }
    }

    /// How `a`'s statistics compare with `b`'s: the same room (`Some(false)`),
    /// the room turned by half a circle (`Some(true)`), or too little in common to
    /// say. Each tile `a` knows is compared with `b`'s same tile and with `b`'s
    /// tile half a circle round, where `b` knows them; both comparisons need
    /// `min_shared_tiles` tiles, and one mean distance must beat the other by
    /// `mirror_margin`.
    fn relation(&self, a: &[TileStats], b: &[TileStats]) -> Option<Relation> {
        let n = self.params.n_cap;
        let (mut direct, mut nd, mut turned, mut nt) = (0.0f64, 0usize, 0.0f64, 0usize);
        for (i, t) in a.iter().enumerate() {
            if t.count == 0 {
                continue;
            }
            let here = &b[i];
            if here.count > 0 {
                direct += f64::from(tile_distance(&self.match_params, n, &t.mean, here));
                nd += 1;
            }
            let there = &b[usize::from(self.geometry.mirrored(i as TileId))];
            if there.count > 0 {
                turned += f64::from(tile_distance(&self.match_params, n, &t.mean, there));
                nt += 1;
            }
        }
        let k = self.params.min_shared_tiles;
        if nd < k || nt < k {
            return None;
        }
        let (direct, turned) = (direct / nd as f64, turned / nt as f64);
        let margin = f64::from(self.params.mirror_margin);
        tracing::trace!(nd, nt, direct, turned, "pair");
        Some(if turned * margin < direct {
            Relation::Turned
        } else if direct * margin < turned {
            Relation::Same
        } else {
            Relation::Unclear
        })
    }

    /// A contributor against each of the others, by vote: mirrored when those
    /// that see it turned weigh at least two and outweigh those that see it as
    /// they do; undecided when only one says so, or when it shares enough tiles
    /// with others but none of them sees the room as it does (a broken camera, or
    /// garbage within valid ranges); accepted when one confirms it, or when it
    /// shares too little with anybody to be judged (its tiles then wait for a
    /// second supporter before they are published).
    fn standing(&self, player: u8) -> Standing {
        if player == STORED {
            return Standing::Accepted;
        }
        let Some(tiles) = self.contributions.get(&player) else {
            return Standing::Undecided;
        };
        let relations: Vec<(u8, Option<Relation>)> = self
            .contributions
            .iter()
            .filter(|(other, _)| **other != player)
            .map(|(&other, theirs)| (other, self.relation(tiles, theirs)))
            .collect();
        // The hall's contrast matters only to a robot somebody sees turned.
        let ends_apart =
            relations.iter().any(|(_, r)| *r == Some(Relation::Turned)) && self.hall_ends_apart(player);
        let (mut same, mut turned, mut unclear) = (0usize, 0usize, 0usize);
        for (other, relation) in relations {
            match relation {
                Some(Relation::Turned) if ends_apart => turned += self.weight(other),
                Some(Relation::Turned) => unclear += self.weight(other),
                Some(Relation::Same) => same += self.weight(other),
                Some(Relation::Unclear) => unclear += self.weight(other),
                None => {}
            }
        }
        tracing::trace!(player, same, turned, unclear, "mirror vote");
        if turned > same {
            if turned >= 2 {
                Standing::Mirrored
            } else {
                Standing::Undecided
            }
        } else if same > 0 || unclear == 0 {
            Standing::Accepted
        } else {
            Standing::Undecided
        }
    }

    /// Whether the others' models tell the hall's two ends apart when `player`
    /// is judged, see [`MergeParams::mirror_min_hall_contrast`]: the pool of
    /// every contributor but `player`, false while it knows too few tiles at
    /// both ends to say. A flagged robot stays in the pool: its turned tiles
    /// can only blur the ends, which makes the vote on the others more
    /// careful, never less.
    fn hall_ends_apart(&self, player: u8) -> bool {
        let k = f64::from(self.params.mirror_min_hall_contrast);
        if k <= 0.0 {
            return true;
        }
        let n = self.params.n_cap;
        let others: Vec<&Vec<TileStats>> = self
            .contributions
            .iter()
            .filter(|(p, _)| **p != player)
            .map(|(_, t)| t)
            .collect();
        let pooled: Vec<Option<TileStats>> = (0..self.geometry.count())
            .map(|i| pool(others.iter().map(|t| t.get(i).copied().unwrap_or_default()), n))
            .collect();
        let (mut contrast, mut nc) = (0.0f64, 0usize);
        for (i, t) in pooled.iter().enumerate() {
            let there = pooled.get(usize::from(self.geometry.mirrored(i as TileId)));
            if let (Some(t), Some(Some(there))) = (t, there) {
                contrast += f64::from(tile_distance(&self.match_params, n, &t.mean, there));
                nc += 1;
            }
        }
        let (mut agreement, mut na) = (0.0f64, 0usize);
        for own in &others {
            for (t, pooled) in own.iter().zip(&pooled) {
                if let (true, Some(pooled)) = (t.count > 0, pooled) {
                    agreement += f64::from(tile_distance(&self.match_params, n, &t.mean, pooled));
                    na += 1;
                }
            }
        }
        let least = self.params.min_shared_tiles.max(1);
        if nc < least || na < least {
            return false;
        }
        let (contrast, agreement) = (contrast / nc as f64, agreement / na as f64);
        tracing::trace!(player, contrast, agreement, "hall contrast");
        contrast >= k * agreement
    }

    fn remerge_all(&mut self) {
        let all: Vec<TileId> = (0..self.geometry.count() as TileId).collect();
        self.remerge(&all);
    }

    /// The merged tiles `ids` from the accepted contributors; a tile fewer than
    /// `min_support` of them know stays empty.
    fn remerge(&mut self, ids: &[TileId]) {
        let mut changed = false;
        for &id in ids {
            let known = || {
                self.accepted
                    .iter()
                    .filter_map(|p| self.contributions.get(p).map(|t| (*p, t[usize::from(id)])))
                    .filter(|(_, t)| t.count > 0)
            };
            let support: usize = known().map(|(p, _)| self.weight(p)).sum();
            let pooled = if support >= self.params.min_support {
                pool(known().map(|(_, t)| t), self.params.n_cap).unwrap_or_default()
            } else {
                TileStats::default()
            };
            if *self.merged.tile(id) != pooled {
                self.merged.set_tile(id, pooled);
                changed = true;
            }
        }
        if changed {
            self.version = self.version.wrapping_add(1);
        }
    }
}

/// Count-weighted pooling of tile statistics; `None` if no contributor knows it.
pub fn pool(tiles: impl Iterator<Item = TileStats> + Clone, n_cap: f32) -> Option<TileStats> {
    let weight = |t: &TileStats| (t.count as f32).min(n_cap);
    let total: f32 = tiles.clone().filter(|t| t.count > 0).map(|t| weight(&t)).sum();
    if total <= 0.0 {
        return None;
    }
    let mut mean = [0f32; BINS];
    let mut count = 0u32;
    for t in tiles.clone().filter(|t| t.count > 0) {
        let w = weight(&t) / total;
        for b in 0..BINS {
            mean[b] += w * t.mean[b];
        }
        count = count.saturating_add(t.count);
    }
    let mut variance = [0f32; BINS];
    for t in tiles.filter(|t| t.count > 0) {
        let w = weight(&t) / total;
        for b in 0..BINS {
            let d = t.mean[b] - mean[b];
            variance[b] += w * (t.variance[b] + d * d);
        }
    }
    for v in &mut variance {
        *v = v.clamp(0.0, 1.0);
    }
    Some(TileStats {
        count,
        mean,
        variance,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_relative_eq;
    use protocol::model_wire::geometry_msg;
    use protocol::{Pose, TileUpdate};

    fn confident() -> RobotStatus {
        RobotStatus {
            pose: Pose::default(),
            spread: 0.1,
            confidence_current: 0.9,
            confidence_mirrored: 0.05,
            ..RobotStatus::default()
        }
    }

    /// A room: each column's histogram puts its mass in a bin of its own.
    fn room_tile(column: u16) -> [f32; BINS] {
        let mut h = [0.02f32; BINS];
        h[usize::from(column) % BINS] += 1.0 - 0.02 * BINS as f32;
        h
    }

    /// A delta of these tiles (column, mean), each seen `count` times.
    fn tiles_delta(
        g: &TileParams,
        tiles: impl Iterator<Item = (u16, [f32; BINS])>,
        count: u32,
    ) -> ModelDelta {
        ModelDelta {
            geometry: geometry_msg(g),
            version: 1,
            carpet: None,
            tiles: tiles
                .map(|(index, mean)| TileUpdate {
                    index,
                    count,
                    mean,
                    variance: [0.001; BINS],
                })
                .collect(),
        }
    }

    fn delta(g: &TileParams, columns: impl Iterator<Item = u16>, mirrored: bool, count: u32) -> ModelDelta {
        let seen = |c: u16| {
            if mirrored {
                (c + g.columns / 2) % g.columns
            } else {
                c
            }
        };
        tiles_delta(g, columns.map(|c| (c, room_tile(seen(c)))), count)
    }

    #[test]
    fn pooling_weights_by_count_and_adds_the_spread_of_the_means() {
        let mut one_hot = [[0.0; BINS]; 2];
        one_hot[0][0] = 1.0;
        one_hot[1][1] = 1.0;
        let a = TileStats {
            count: 10,
            mean: one_hot[0],
            ..TileStats::default()
        };
        let b = TileStats {
            count: 30,
            mean: one_hot[1],
            ..TileStats::default()
        };
        let p = pool([a, b].into_iter(), 50.0).unwrap();
        assert_relative_eq!(p.mean[0], 0.25);
        assert_relative_eq!(p.mean[1], 0.75);
        // 0.25 · 0.75² + 0.75 · 0.25²
        assert_relative_eq!(p.variance[0], 0.1875, epsilon = 1e-6);
        assert_eq!(p.count, 40);
        assert_eq!(pool(std::iter::empty(), 50.0), None);
    }

    /// Both halves of the columns, as a robot that looked all around learns them.
    fn around(g: &TileParams, mirrored: bool, count: u32) -> ModelDelta {
        delta(g, (0..10).chain(18..28), mirrored, count)
    }

    #[test]
    fn robots_that_agree_are_merged_and_a_mirrored_one_is_rejected_and_flagged() {
        let g = TileParams::default();
        let mut m = Merger::new(&MergeParams::default(), &g);
        for p in [1, 2] {
            assert!(matches!(
                m.contribute(p, &around(&g, false, 20), Some(&confident())),
                Outcome::Accepted(_)
            ));
        }
        let v = m.version();
        assert_eq!(m.merged().tile(3).mean, room_tile(3));
        // A robot that learned while mirrored: its column c holds what c + 18 shows.
        assert_eq!(
            m.contribute(3, &delta(&g, 0..10, true, 20), Some(&confident())),
            Outcome::Mirrored
        );
        assert!(m.flagged().contains(&3));
        assert_eq!(m.version(), v, "a rejected contribution changes nothing");
        assert_eq!(m.merged().tile(3).mean, room_tile(3));
        assert_eq!(m.rejected(), 1);
        // When it sends right ones for every tile it had, it is accepted and no
        // longer flagged.
        assert!(matches!(
            m.contribute(3, &delta(&g, 0..10, false, 20), Some(&confident())),
            Outcome::Accepted(_)
        ));
        assert!(!m.flagged().contains(&3));
    }

    /// A hall whose two ends look alike (column c as c + 18), seen by a robot
    /// on one side of the field (`left`) or the other: the near end of it
    /// through one tint, the far end through another, as a cylinder of tiles
    /// sees a hall from different places.
    fn alike_ends(g: &TileParams, left: bool) -> ModelDelta {
        let half = g.columns / 2;
        let seen = |c: u16| {
            let mut mean = room_tile(c % half);
            for b in &mut mean {
                *b *= 0.7;
            }
            let near = (c < half) == left;
            mean[if near { BINS - 2 } else { BINS - 1 }] += 0.3;
            (c, mean)
        };
        tiles_delta(g, (0..10).chain(18..28).map(seen), 20)
    }

    #[test]
    fn robots_on_both_sides_of_a_hall_whose_ends_look_alike_flag_none_of_them() {
        let g = TileParams::default();
        let vote = |params: &MergeParams| {
            let mut m = Merger::new(params, &g);
            for (player, left) in [(1, true), (2, true), (3, false)] {
                m.contribute(player, &alike_ends(&g, left), Some(&confident()));
            }
            // Robots 1 and 2 alone judge robot 3, from one side: its far end is
            // their near one. What they see is what a mirrored robot shows.
            assert_eq!(m.flagged().iter().copied().collect::<Vec<_>>(), vec![3]);
            m.contribute(4, &alike_ends(&g, false), Some(&confident()));
            m.flagged().clone()
        };
        assert_eq!(
            vote(&MergeParams::default()),
            BTreeSet::new(),
            "with the team on both sides its model shows the ends alike"
        );
        let blind = MergeParams {
            mirror_min_hall_contrast: 0.0,
            ..MergeParams::default()
        };
        assert_eq!(
            vote(&blind),
            BTreeSet::from([1, 2, 3, 4]),
            "the vote without the hall's contrast: everybody"
        );
    }

    #[test]
    fn a_teammate_that_sends_garbage_within_valid_ranges_is_held_back() {
        let g = TileParams::default();
        let mut m = Merger::new(&MergeParams::default(), &g);
        for p in [1, 2] {
            m.contribute(p, &around(&g, false, 20), Some(&confident()));
        }
        let before = m.merged().clone();
        // Valid histograms (non-negative, summing to one) of no room at all.
        let mut seed = 12345u64;
        let mut next = || {
            seed ^= seed << 13;
            seed ^= seed >> 7;
            seed ^= seed << 17;
            (seed >> 11) as f32 / (1u64 << 53) as f32
        };
        let mut garbage = around(&g, false, 50);
        for t in &mut garbage.tiles {
            let raw: Vec<f32> = (0..BINS).map(|_| next()).collect();
            let sum: f32 = raw.iter().sum();
            for b in 0..BINS {
                t.mean[b] = raw[b] / sum;
                t.variance[b] = 0.001;
            }
        }
        protocol::validate(&protocol::Body::ModelDelta(garbage.clone())).expect("valid ranges");
        assert_eq!(m.contribute(5, &garbage, Some(&confident())), Outcome::Undecided);
        assert_eq!(
            m.merged().tiles(),
            before.tiles(),
            "the garbage reached the merged model"
        );
    }

    #[test]
    fn a_tile_only_one_robot_knows_is_not_published_until_another_confirms_it() {
        let g = TileParams::default();
        let mut m = Merger::new(&MergeParams::default(), &g);
        m.contribute(1, &delta(&g, 0..10, false, 20), Some(&confident()));
        assert_eq!(m.merged().known_tiles(), 0);
        m.contribute(2, &delta(&g, 5..15, false, 20), Some(&confident()));
        let known: Vec<usize> = (0..20)
            .filter(|&i| m.merged().tile(i as TileId).count > 0)
            .collect();
        assert_eq!(known, (5..10).collect::<Vec<_>>());
    }

    #[test]
    fn the_first_robot_to_speak_does_not_decide_and_a_third_settles_a_disagreement() {
        let g = TileParams::default();
        let mut m = Merger::new(&MergeParams::default(), &g);
        // The mirrored robot speaks first and alone: nobody to contradict it.
        assert!(matches!(
            m.contribute(4, &around(&g, true, 20), Some(&confident())),
            Outcome::Accepted(_)
        ));
        // A right one disagrees with it: one against one, neither is merged.
        assert_eq!(
            m.contribute(1, &around(&g, false, 20), Some(&confident())),
            Outcome::Undecided
        );
        assert_eq!(m.merged().known_tiles(), 0);
        assert!(m.flagged().is_empty(), "one robot's word flags nobody");
        // A third right one: the mirrored robot is outvoted, the right ones merged.
        assert!(matches!(
            m.contribute(2, &around(&g, false, 20), Some(&confident())),
            Outcome::Accepted(_)
        ));
        assert_eq!(m.flagged().iter().copied().collect::<Vec<_>>(), vec![4]);
        assert_eq!(m.merged().tile(3).mean, room_tile(3));
        assert_eq!(m.merged().tile(20).mean, room_tile(20));
    }

    #[test]
    fn a_robot_caught_mirrored_takes_what_it_gave_before_out_of_the_merge() {
        let g = TileParams::default();
        let mut m = Merger::new(&MergeParams::default(), &g);
        // Robot 3 came first, with too few tiles to be checked: accepted unchecked.
        assert!(matches!(
            m.contribute(3, &delta(&g, 0..3, true, 20), Some(&confident())),
            Outcome::Accepted(_)
        ));
        assert_ne!(m.merged().tile(1).mean, room_tile(1));
        for p in [1, 2] {
            m.contribute(p, &delta(&g, 0..36, false, 20), Some(&confident()));
        }
        // Its next delta shows it learned the room turned: all of it goes.
        assert_eq!(
            m.contribute(3, &delta(&g, 3..10, true, 20), Some(&confident())),
            Outcome::Mirrored
        );
        for i in 0..10 {
            assert_eq!(m.merged().tile(i).mean, room_tile(i), "tile {i}");
        }
    }

    #[test]
    fn a_robot_unsure_of_its_pose_does_not_contribute() {
        let g = TileParams::default();
        let mut m = Merger::new(&MergeParams::default(), &g);
        let unsure = RobotStatus {
            confidence_current: 0.3,
            ..confident()
        };
        assert_eq!(
            m.contribute(1, &delta(&g, 0..5, false, 5), Some(&unsure)),
            Outcome::NotConfident
        );
        assert_eq!(
            m.contribute(1, &delta(&g, 0..5, false, 5), None),
            Outcome::NotConfident
        );
        assert_eq!(m.merged().known_tiles(), 0);
        let other = TileParams {
            columns: 24,
            ..g.clone()
        };
        assert_eq!(
            m.contribute(1, &delta(&other, 0..5, false, 5), Some(&confident())),
            Outcome::WrongGeometry
        );
    }

    #[test]
    fn a_stored_model_takes_part_like_a_robot() {
        let g = TileParams::default();
        let mut first = Merger::new(&MergeParams::default(), &g);
        for p in [1, 2] {
            first.contribute(p, &delta(&g, 0..36, false, 50), Some(&confident()));
        }
        let stored = first.merged().clone();
        assert_eq!(stored.known_tiles(), 36);
        let mut m =
            Merger::new(&MergeParams::default(), &g).with_stored(stored.clone(), BTreeSet::from([1, 2]));
        assert_eq!(m.merged().tiles(), stored.tiles());
        assert_eq!(m.contributors(), BTreeSet::from([1, 2]));
        // A mirrored newcomer is caught against the stored model alone.
        assert_eq!(
            m.contribute(4, &delta(&g, 0..10, true, 20), Some(&confident())),
            Outcome::Mirrored
        );
        assert!(m.has_stored(), "robot 4 did not contribute to the stored model");
    }

    #[test]
    fn a_stored_model_leaves_the_merge_when_a_robot_it_was_learned_from_is_found_mirrored() {
        let g = TileParams::default();
        let mut first = Merger::new(&MergeParams::default(), &g);
        for p in [1, 2] {
            first.contribute(p, &delta(&g, 0..36, false, 50), Some(&confident()));
        }
        // Learned from players 2 and 4 (as its provenance says).
        let mut m = Merger::new(&MergeParams::default(), &g)
            .with_stored(first.merged().clone(), BTreeSet::from([2, 4]));
        for p in [1, 2] {
            m.contribute(p, &delta(&g, 0..36, false, 50), Some(&confident()));
        }
        assert_eq!(
            m.contribute(4, &delta(&g, 0..36, true, 20), Some(&confident())),
            Outcome::Mirrored
        );
        assert!(
            !m.has_stored(),
            "the stored model learned from a mirrored robot stayed"
        );
        assert_eq!(m.contributors(), BTreeSet::from([1, 2]));
        assert_eq!(m.merged().tile(5).mean, room_tile(5));
    }
}

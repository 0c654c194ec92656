//! The spectators along the walls: where each stands and how it looks.

use super::*;

/// A spectator where one frame sees it: wall, span along it, heights, colour.
#[derive(Clone, Copy, Debug)]
pub(super) struct FigureAt {
    pub(super) wall: usize,
    pub(super) s0: f64,
    pub(super) s1: f64,
    pub(super) bottom: f64,
    pub(super) top: f64,
    pub(super) colour: [u8; 3],
}

/// The spectators of one frame, grouped by wall, with an index along each wall:
/// bit `k` of a bin is set when the wall's `k`-th figure overlaps the bin, so a
/// ray that meets a wall tests only the figures near where it hits.
#[derive(Clone, Debug, Default)]
pub(super) struct Spectators {
    pub(super) figures: Vec<FigureAt>,
    /// `figures[a..b]` stand in front of wall `i` for `ranges[i] = (a, b)`.
    pub(super) ranges: Vec<(usize, usize)>,
    /// [`Self::BINS`] bins per wall; empty when a wall has more than 64 figures
    /// (then every figure of the wall is tested).
    pub(super) bins: Vec<u64>,
}

impl Spectators {
    const BINS: usize = 64;

    /// Where the venue's walking spectators are in this frame.
    pub(super) fn place(&mut self, venue: &Venue, fx: &Effects, index: bool) {
        self.figures.clear();
        let present = (fx.spectators.clamp(0.0, 1.0) * venue.figures.len() as f64).round() as usize;
        for f in venue.figures.iter().take(present) {
            let (s0, s1) = f.span_at(fx.time);
            self.figures.push(FigureAt {
                wall: f.wall,
                s0,
                s1,
                bottom: f.bottom,
                top: f.top,
                colour: f.colour,
            });
        }
        // A stable sort: each wall's figures keep the venue's order (the first
        // one listed is in front).
        self.figures.sort_by_key(|f| f.wall);
        self.ranges.clear();
        let mut start = 0;
        for w in 0..venue.walls.len() {
            let end = start + self.figures[start..].iter().take_while(|f| f.wall == w).count();
            self.ranges.push((start, end));
            start = end;
        }
        self.bins.clear();
        if index && self.ranges.iter().all(|(a, b)| b - a <= 64) {
            self.bins.resize(venue.walls.len() * Self::BINS, 0);
            let n = Self::BINS as f64;
            for (w, &(a, b)) in self.ranges.iter().enumerate() {
                for (k, f) in self.figures[a..b].iter().enumerate() {
                    // Bins that overlap [s0, s1), widened by one for rounding.
                    let lo = ((f.s0 * n).floor() - 1.0).clamp(0.0, n - 1.0) as usize;
                    let hi = ((f.s1 * n).floor() + 1.0).clamp(0.0, n - 1.0) as usize;
                    for bin in &mut self.bins[w * Self::BINS..][lo..=hi] {
                        *bin |= 1 << k;
                    }
                }
            }
        }
    }

    /// The figure in front of wall `wall` at `s` along it and height `z`.
    #[inline(always)]
    pub(super) fn at(&self, wall: usize, s: f64, z: f64) -> Option<&FigureAt> {
        let (a, b) = self.ranges.get(wall).copied().unwrap_or((0, 0));
        let figures = &self.figures[a..b];
        let hit = |f: &&FigureAt| (f.s0..f.s1).contains(&s) && (f.bottom..f.top).contains(&z);
        if self.bins.is_empty() {
            return figures.iter().find(hit);
        }
        let bin = ((s * Self::BINS as f64) as u32 as usize).min(Self::BINS - 1);
        let mut mask = self.bins[wall * Self::BINS + bin];
        while mask != 0 {
            let f = &figures[mask.trailing_zeros() as usize];
            if hit(&f) {
                return Some(f);
            }
            mask &= mask - 1;
        }
        None
    }
}

//! Perceived colour histograms of the tiles in a camera image (the paper's Fig. 3).
//!
//! Our reading of the figure: YCbCr space is cut into three slices of Y at
//! `c1 < c2` (dark `Y < c1`, middle, bright `Y > c2`). In each slice four bins take
//! the signs of `Cb − 128` and `Cr − 128`. Pixels of the dark and of the bright slice
//! whose chroma lies within `c3` of the centre (both `|Cb − 128|` and `|Cr − 128|`
//! at most `c3`) go to two achromatic bins instead: 0 dark, 1 bright. Bin numbers:
//! `2 + slice + 3·q` with `q` 0 for (Cb+, Cr+), 1 for (Cb−, Cr+), 2 for (Cb+, Cr−),
//! 3 for (Cb−, Cr−), which is the figure's numbering.
//!
//! Hard thresholds make a histogram jump: a uniform wall one level inside a
//! threshold moves wholly to the next bin when the lighting, or the photometric
//! correction, moves by a level. Under a hall's slow drift of lighting that made
//! robots' own tiles of the far end fail against the frames right after a fall,
//! and the robots flipped right poses (`sim_team challenge --condition
//! heads-on-ball --mode team --trials 550`, `docs/challenge.md`, twenty-seventh
//! session). So by default the thresholds are *dithered*: each sampled pixel pair
//! takes one of [`DITHER_PHASES`] offsets of the Y thresholds (within
//! ±`dither_y`) and of the grey point (within ±`dither_chroma`), neighbours
//! taking different ones. A uniform colour near a threshold is then counted on
//! both sides in proportion to its distance from it, and the histogram ramps
//! over the dither's width instead of stepping; colours far from every
//! threshold are counted as before. `dither_y = dither_chroma = 0` is the
//! paper's hard cut.
//!
//! The inner loop reads one YUYV pixel pair at a time and counts it in one of 144
//! joint classes (slice of Y0 × slice of Y1 × four chroma flags) through four
//! 256-entry tables, one set per dither phase; the classes are folded into the
//! 14 bins once per tile. The dithering costs a table set's choice per pair.

use serde::{Deserialize, Serialize};

use crate::camera::Intrinsics;
use crate::frames::CameraToField;
use crate::params::ParamError;
use crate::photometric::Correction;
use crate::tiles::{for_each_row_span, project_tiles, TileId, TileParams, TileView};
use crate::yuyv::YuyvImage;

/// Number of histogram bins.
pub const BINS: usize = 14;

/// A normalised colour histogram (sums to 1).
pub type Histogram = [f32; BINS];

const CLASSES: usize = 144;

/// Histogram extraction parameters.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct HistogramParams {
    /// Upper bound of the dark Y slice.
    pub c1: u8,
    /// Lower bound of the bright Y slice (exclusive).
    pub c2: u8,
    /// Chroma radius of the achromatic bins.
    pub c3: u8,
    /// Every `stride`-th row and every `stride`-th pixel pair is read.
    pub stride: u32,
    /// A tile with less of its area inside the image is skipped.
    pub min_in_image_share: f64,
    /// A tile seen at a steeper angle to its normal is skipped, degrees.
    pub max_view_angle_deg: f64,
    /// A tile whose sampled pixels are covered by occluders beyond this share is
    /// skipped.
    pub max_occluded_share: f64,
    /// A tile with fewer sampled pixels is skipped (at any resolution: what makes
    /// a histogram noisy is the number of pixels it counts).
    pub min_pixels: u32,
    /// Half-width, in Y levels, over which the slice thresholds `c1` and `c2`
    /// are dithered (0: the paper's hard cut). See [`DITHER_PHASES`].
    pub dither_y: f64,
    /// Half-width, in chroma levels, over which the grey point and the
    /// achromatic radius `c3` are dithered (0: the paper's hard cut).
    pub dither_chroma: f64,
}

impl Default for HistogramParams {
    fn default() -> Self {
        Self {
            c1: 80,
            c2: 170,
            c3: 12,
            stride: 2,
            min_in_image_share: 0.3,
            max_view_angle_deg: 70.0,
            max_occluded_share: 0.4,
            min_pixels: 200,
            dither_y: 4.0,
            dither_chroma: 3.0,
        }
    }
}

impl HistogramParams {
    pub fn validate(&self) -> Result<(), ParamError> {
        let bad = |m: String| Err(ParamError::Invalid(format!("histogram: {m}")));
        if self.c1 >= self.c2 {
            return bad(format!("c1 {} must be below c2 {}", self.c1, self.c2));
        }
        if self.c3 >= 128 {
            return bad(format!("c3 {} must be below 128", self.c3));
        }
        if self.stride == 0 || self.stride > 64 {
            return bad(format!("stride {} must lie in 1..=64", self.stride));
        }
        for (name, v) in [
            ("min_in_image_share", self.min_in_image_share),
            ("max_occluded_share", self.max_occluded_share),
        ] {
            if !(0.0..=1.0).contains(&v) {
                return bad(format!("{name} {v} must lie in [0, 1]"));
            }
        }
        for (name, v) in [("dither_y", self.dither_y), ("dither_chroma", self.dither_chroma)] {
            if !(v.is_finite() && (0.0..=32.0).contains(&v)) {
                return bad(format!(
                    "{name} {v} must lie in [0, 32] levels (0: hard thresholds)"
                ));
            }
        }
        if !(0.0..=90.0).contains(&self.max_view_angle_deg) {
            return bad(format!(
                "max_view_angle_deg {} must lie in [0, 90]",
                self.max_view_angle_deg
            ));
        }
        Ok(())
    }
}

/// A rectangle of the image hidden by something in front of the background (a
/// robot, a referee), pixels, half-open: `[u0, u1) x [v0, v1)`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct PixelRect {
    pub u0: u32,
    pub v0: u32,
    pub u1: u32,
    pub v1: u32,
}

/// The histogram of one tile in one image.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Percept {
    pub tile: TileId,
    pub histogram: Histogram,
    /// Number of pixels counted.
    pub pixels: u32,
    /// Angle between the viewing ray and the facet's normal, radians.
    pub view_angle: f32,
}

/// The bin of a pixel from its Y, Cb, Cr with the hard thresholds, no
/// dithering (reference implementation of the layout).
pub fn bin_of(params: &HistogramParams, y: u8, cb: u8, cr: u8) -> usize {
    let slice = slice_of(params, y);
    let near = |c: u8| (i16::from(c) - 128).unsigned_abs() <= u16::from(params.c3);
    if slice != 1 && near(cb) && near(cr) {
        return if slice == 0 { 0 } else { 1 };
    }
    let q = usize::from(cb < 128) + 2 * usize::from(cr < 128);
    2 + slice + 3 * q
}

/// Number of threshold offsets the dithering cycles through. The pixel pair
/// sampled `m`-th in its row, in the `r`-th sampled row (both counted in
/// sampling steps), takes phase `(m + 2r) mod 4`: neighbours along and across
/// rows take different ones, so a tile of some tens of pixels meets all four.
pub const DITHER_PHASES: usize = 4;

/// The phase of the pair sampled `m`-th in the `r`-th sampled row.
pub fn dither_phase(m: u32, r: u32) -> usize {
    (m.wrapping_add(r.wrapping_mul(2)) as usize) % DITHER_PHASES
}

/// The threshold offset of `phase`, as a share of the dither's full width, in
/// (−½, ½): −3/8, −1/8, 1/8, 3/8. A uniform colour `x` levels from a
/// threshold dithered over ±`b` then falls on the other side in about
/// `(b − x) / 2b` of its pixels: the histogram ramps instead of stepping.
pub fn dither_share(phase: usize) -> f64 {
    (2 * (phase % DITHER_PHASES) + 1) as f64 / (2 * DITHER_PHASES) as f64 - 0.5
}

/// The bin of a pixel under `correction` (see [`crate::photometric`]) at
/// dither `phase` (reference implementation of the extractor's tables): the
/// thresholds move by the correction and by the phase's offsets of
/// `dither_y` and `dither_chroma`. With both 0 and no correction,
/// [`bin_of`].
pub fn dithered_bin_of(
    params: &HistogramParams,
    correction: Correction,
    phase: usize,
    y: u8,
    cb: u8,
    cr: u8,
) -> usize {
    let share = dither_share(phase);
    let (oy, oc) = (2.0 * params.dither_y * share, 2.0 * params.dither_chroma * share);
    let scale = correction.y_scale.max(1e-3);
    let y = (f64::from(y) / scale + oy).round().clamp(0.0, 255.0) as u8;
    let slice = slice_of(params, y);
    let cb = (f64::from(cb) - 128.0 - correction.cb_shift - oc).round();
    let cr = (f64::from(cr) - 128.0 - correction.cr_shift - oc).round();
    let c3 = f64::from(params.c3);
    if slice != 1 && cb.abs() <= c3 && cr.abs() <= c3 {
        return if slice == 0 { 0 } else { 1 };
    }
    let q = usize::from(cb < 0.0) + 2 * usize::from(cr < 0.0);
    2 + slice + 3 * q
}

fn slice_of(params: &HistogramParams, y: u8) -> usize {
    if y < params.c1 {
        0
    } else if y > params.c2 {
        2
    } else {
        1
    }
}

/// Computes the perceived histograms of all usable tiles in an image. Holds its
/// buffers, so repeated calls do not allocate.
#[derive(Clone, Debug)]
pub struct HistogramExtractor {
    params: HistogramParams,
    tiles: TileParams,
    /// Per dither phase: the class parts of Y0, Y1, U and V.
    y0_table: [[u8; 256]; DITHER_PHASES],
    y1_table: [[u8; 256]; DITHER_PHASES],
    u_table: [[u8; 256]; DITHER_PHASES],
    v_table: [[u8; 256]; DITHER_PHASES],
    fold: [[u8; 2]; CLASSES],
    views: Vec<TileView>,
    percepts: Vec<Percept>,
    spans: Vec<(u32, u32, u32)>,
    correction: Correction,
}

impl HistogramExtractor {
    pub fn new(params: &HistogramParams, tiles: &TileParams) -> Self {
        let mut fold = [[0u8; 2]; CLASSES];
        for (class, f) in fold.iter_mut().enumerate() {
            let s0 = class / 48;
            let s1 = (class / 16) % 3;
            let flags = class % 16;
            let cb_neg = flags & 1 != 0;
            let cb_near = flags & 2 != 0;
            let cr_neg = flags & 4 != 0;
            let cr_near = flags & 8 != 0;
            let bin = |s: usize| -> u8 {
                if s != 1 && cb_near && cr_near {
                    return if s == 0 { 0 } else { 1 };
                }
                let q = usize::from(cb_neg) + 2 * usize::from(cr_neg);
                (2 + s + 3 * q) as u8
            };
            *f = [bin(s0), bin(s1)];
        }
        let mut e = Self {
            params: params.clone(),
            tiles: tiles.clone(),
            y0_table: [[0; 256]; DITHER_PHASES],
            y1_table: [[0; 256]; DITHER_PHASES],
            u_table: [[0; 256]; DITHER_PHASES],
            v_table: [[0; 256]; DITHER_PHASES],
            fold,
            views: Vec::with_capacity(tiles.count()),
            percepts: Vec::with_capacity(tiles.count()),
            spans: Vec::with_capacity(1024),
            correction: Correction::IDENTITY,
        };
        e.build_tables();
        e
    }

    /// Counts the following frames as if their colours were mapped back by
    /// `correction` (see [`crate::photometric`]): the thresholds move, not the pixels.
    pub fn set_correction(&mut self, correction: Correction) {
        if correction != self.correction {
            self.correction = correction;
            self.build_tables();
        }
    }

    fn build_tables(&mut self) {
        let p = &self.params;
        let k = self.correction;
        let scale = k.y_scale.max(1e-3);
        let (cb0, cr0) = (128.0 + k.cb_shift, 128.0 + k.cr_shift);
        let c3 = f64::from(p.c3);
        // The phases' offsets of the Y thresholds and of the grey point.
        let offsets: [(f64, f64); DITHER_PHASES] = std::array::from_fn(|j| {
            let share = dither_share(j);
            (2.0 * p.dither_y * share, 2.0 * p.dither_chroma * share)
        });
        for i in 0..256 {
            // The Y this pixel would have under the model's lighting.
            let y_model = i as f64 / scale;
            let c = i as f64;
            for (j, &(oy, oc)) in offsets.iter().enumerate() {
                let y = (y_model + oy).round().clamp(0.0, 255.0) as u8;
                let s = slice_of(p, y) as u8;
                self.y0_table[j][i] = s * 48;
                self.y1_table[j][i] = s * 16;
                let (cb, cr) = ((c - cb0 - oc).round(), (c - cr0 - oc).round());
                self.u_table[j][i] = u8::from(cb < 0.0) | (u8::from(cb.abs() <= c3) << 1);
                self.v_table[j][i] = (u8::from(cr < 0.0) << 2) | (u8::from(cr.abs() <= c3) << 3);
            }
        }
    }

    pub fn params(&self) -> &HistogramParams {
        &self.params
    }

    /// The tiles in view of the last call, usable or not.
    pub fn views(&self) -> &[TileView] {
        &self.views
    }

    /// Extracts the histograms of every usable tile. `intrinsics` are those of the
    /// configured camera; an image of another resolution scales them.
    pub fn extract(
        &mut self,
        image: &YuyvImage<'_>,
        intrinsics: &Intrinsics,
        camera: &CameraToField,
        occluders: &[PixelRect],
    ) -> &[Percept] {
        let intrinsics = if intrinsics.width != image.width() || intrinsics.height != image.height() {
            intrinsics.scaled_to(image.width(), image.height())
        } else {
            *intrinsics
        };
        project_tiles(&self.tiles, &intrinsics, camera, &mut self.views);
        self.percepts.clear();
        let max_angle = self.params.max_view_angle_deg.to_radians();
        let stride = self.params.stride;
        for vi in 0..self.views.len() {
            let view = self.views[vi];
            if view.in_image_share < self.params.min_in_image_share || view.view_angle > max_angle {
                continue;
            }
            // Collect the spans, cut out occluders, count before reading pixels.
            self.spans.clear();
            let mut total = 0u64;
            let mut kept = 0u64;
            let spans = &mut self.spans;
            for_each_row_span(
                &view.polygon,
                image.width(),
                image.height(),
                stride,
                |v, k0, k1| {
                    let n = u64::from(k1 - k0).div_ceil(u64::from(stride));
                    total += n;
                    push_unoccluded(spans, occluders, v, k0, k1, &mut kept, stride);
                },
            );
            if total == 0 {
                continue;
            }
            let occluded = 1.0 - kept as f64 / total as f64;
            if occluded > self.params.max_occluded_share || kept * 2 < u64::from(self.params.min_pixels) {
                continue;
            }
            let (histogram, pixels) = self.count(image);
            if pixels < self.params.min_pixels {
                continue;
            }
            self.percepts.push(Percept {
                tile: view.id,
                histogram,
                pixels,
                view_angle: view.view_angle as f32,
            });
        }
        &self.percepts
    }

    /// The histograms of the last call.
    pub fn percepts(&self) -> &[Percept] {
        &self.percepts
    }

    fn count(&self, image: &YuyvImage<'_>) -> (Histogram, u32) {
        // Four counter banks, indexed by a byte so no bounds check is needed, break
        // the store-to-load dependency when neighbouring pairs share a class.
        let mut banks = [[0u32; 256]; 4];
        let stride = self.params.stride as usize;
        let data = image.data();
        let row_bytes = image.width() as usize * 2;
        let (t0, t1, tu, tv) = (&self.y0_table, &self.y1_table, &self.u_table, &self.v_table);
        let class = |p: &[u8], j: usize| -> u8 {
            t0[j][usize::from(p[0])]
                + t1[j][usize::from(p[2])]
                + tu[j][usize::from(p[1])]
                + tv[j][usize::from(p[3])]
        };
        for &(v, k0, k1) in &self.spans {
            let start = v as usize * row_bytes + k0 as usize * 4;
            let end = v as usize * row_bytes + k1 as usize * 4;
            let row = &data[start..end];
            // Spans start on the sampling grid (`push_unoccluded`).
            let first = dither_phase(k0 / stride as u32, v / stride as u32);
            if stride == 1 {
                // The pairs before the first of phase 0 one by one; then quads
                // whose pairs take phases 0, 1, 2, 3 in turn, so that each pair's
                // tables are at fixed places, not chosen per span (measured
                // faster: `docs/results.md`, twenty-ninth session).
                let lead = ((DITHER_PHASES - first) % DITHER_PHASES).min(row.len() / 4);
                let (head, rest) = row.split_at(lead * 4);
                for (i, p) in head.chunks_exact(4).enumerate() {
                    banks[0][usize::from(class(p, first + i))] += 1;
                }
                let mut quads = rest.chunks_exact(16);
                for q in &mut quads {
                    let [a, b, c, d] = [
                        class(&q[0..4], 0),
                        class(&q[4..8], 1),
                        class(&q[8..12], 2),
                        class(&q[12..16], 3),
                    ];
                    banks[0][usize::from(a)] += 1;
                    banks[1][usize::from(b)] += 1;
                    banks[2][usize::from(c)] += 1;
                    banks[3][usize::from(d)] += 1;
                }
                for (i, p) in quads.remainder().chunks_exact(4).enumerate() {
                    banks[0][usize::from(class(p, i))] += 1;
                }
            } else {
                // As above: the pairs before phase 0, then phases 0 to 3 in turn.
                let mut pairs = row.chunks_exact(4).step_by(stride);
                let lead = (DITHER_PHASES - first) % DITHER_PHASES;
                for (i, p) in pairs.by_ref().take(lead).enumerate() {
                    banks[0][usize::from(class(p, first + i))] += 1;
                }
                while let Some(a) = pairs.next() {
                    banks[0][usize::from(class(a, 0))] += 1;
                    let Some(b) = pairs.next() else { break };
                    banks[1][usize::from(class(b, 1))] += 1;
                    let Some(c) = pairs.next() else { break };
                    banks[2][usize::from(class(c, 2))] += 1;
                    let Some(d) = pairs.next() else { break };
                    banks[3][usize::from(class(d, 3))] += 1;
                }
            }
        }
        let mut bins = [0u32; BINS];
        for class in 0..CLASSES {
            let n = banks[0][class] + banks[1][class] + banks[2][class] + banks[3][class];
            if n > 0 {
                let [a, b] = self.fold[class];
                bins[usize::from(a)] += n;
                bins[usize::from(b)] += n;
            }
        }
        let total: u32 = bins.iter().sum();
        let mut h = [0f32; BINS];
        if total > 0 {
            let inv = 1.0 / total as f32;
            for (o, &b) in h.iter_mut().zip(&bins) {
                *o = b as f32 * inv;
            }
        }
        (h, total)
    }
}

/// Appends the parts of the span `[k0, k1)` of row `v` not covered by occluders.
fn push_unoccluded(
    spans: &mut Vec<(u32, u32, u32)>,
    occluders: &[PixelRect],
    v: u32,
    k0: u32,
    k1: u32,
    kept: &mut u64,
    stride: u32,
) {
    // Pair k covers pixels 2k and 2k + 1; it is occluded when either is.
    let mut pieces: [(u32, u32); 9] = [(0, 0); 9];
    let mut n = 1;
    pieces[0] = (k0, k1);
    for r in occluders {
        if v < r.v0 || v >= r.v1 || r.u1 <= r.u0 {
            continue;
        }
        let c0 = r.u0 / 2;
        let c1 = r.u1.div_ceil(2);
        let mut next: [(u32, u32); 9] = [(0, 0); 9];
        let mut m = 0;
        for &(a, b) in &pieces[..n] {
            if c1 <= a || c0 >= b {
                if m < 9 {
                    next[m] = (a, b);
                    m += 1;
                }
                continue;
            }
            if a < c0 && m < 9 {
                next[m] = (a, c0);
                m += 1;
            }
            if c1 < b && m < 9 {
                next[m] = (c1, b);
                m += 1;
            }
        }
        pieces = next;
        n = m;
    }
    for &(a, b) in &pieces[..n] {
        if b > a {
            // Align to the stride grid so strided sampling is the same with and
            // without occluders.
            let a = a.div_ceil(stride) * stride;
            if b > a {
                *kept += u64::from(b - a).div_ceil(u64::from(stride));
                spans.push((v, a, b));
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::camera::{camera_pose_at_height, CameraParams, HeadAngles, TorsoTilt};
    use crate::frames::RobotPose;
    use crate::yuyv::YuyvBuffer;
    use approx::assert_relative_eq;

    #[test]
    fn the_bins_follow_the_papers_numbering() {
        let p = HistogramParams::default();
        assert_eq!(bin_of(&p, 10, 128, 128), 0, "dark grey is achromatic dark");
        assert_eq!(bin_of(&p, 250, 130, 126), 1, "white is achromatic bright");
        assert_eq!(bin_of(&p, 10, 200, 200), 2, "dark, Cb+ Cr+");
        assert_eq!(bin_of(&p, 10, 20, 200), 5, "dark, Cb- Cr+");
        assert_eq!(bin_of(&p, 10, 200, 20), 8, "dark, Cb+ Cr-");
        assert_eq!(bin_of(&p, 10, 20, 20), 11, "dark, Cb- Cr-");
        assert_eq!(bin_of(&p, 120, 128, 128), 3, "middle grey has no achromatic bin");
        assert_eq!(bin_of(&p, 120, 20, 20), 12);
        assert_eq!(bin_of(&p, 250, 20, 200), 7);
        assert_eq!(bin_of(&p, 250, 200, 20), 10);
        assert_eq!(bin_of(&p, 250, 20, 20), 13);
    }

    #[test]
    fn the_table_driven_extractor_agrees_with_the_reference_bins() {
        let correction = Correction {
            y_scale: 1.07,
            cb_shift: -2.4,
            cr_shift: 3.2,
        };
        for (stride, dither, correction) in [
            (1, true, Correction::IDENTITY),
            (1, false, Correction::IDENTITY),
            (2, true, correction),
            (3, true, correction),
        ] {
            agrees_with_the_reference(stride, dither, correction);
        }
    }

    fn agrees_with_the_reference(stride: u32, dither: bool, correction: Correction) {
        let base = HistogramParams::default();
        let params = HistogramParams {
            stride,
            min_pixels: 1,
            min_in_image_share: 0.0,
            dither_y: if dither { base.dither_y } else { 0.0 },
            dither_chroma: if dither { base.dither_chroma } else { 0.0 },
            ..base
        };
        let tiles = TileParams::default();
        let mut ex = HistogramExtractor::new(&params, &tiles);
        ex.set_correction(correction);
        // A pseudo-random image.
        let mut img = YuyvBuffer::filled(64, 48, [0, 0, 0]).unwrap();
        let mut s = 12345u32;
        for b in img.data.iter_mut() {
            s = s.wrapping_mul(1_103_515_245).wrapping_add(12345);
            *b = (s >> 16) as u8;
        }
        let intr = Intrinsics::from_params(&CameraParams::default()).scaled_to(64, 48);
        let cam = camera_pose_at_height(
            &RobotPose::new(0.0, 0.0, 0.0),
            HeadAngles {
                yaw: 0.0,
                pitch: -0.3,
            },
            TorsoTilt::default(),
            0.5,
            0.0,
        );
        let view = img.view();
        let percepts = ex.extract(&view, &intr, &cam, &[]).to_vec();
        assert!(!percepts.is_empty());
        let mut total = 0;
        for p in &percepts {
            let tv = ex.views().iter().find(|t| t.id == p.tile).unwrap();
            let mut bins = [0u32; BINS];
            for_each_row_span(&tv.polygon, 64, 48, stride, |v, k0, k1| {
                for k in (k0.div_ceil(stride) * stride..k1).step_by(stride as usize) {
                    let phase = dither_phase(k / stride, v / stride);
                    for u in [2 * k, 2 * k + 1] {
                        let [y, cb, cr] = view.pixel(u, v);
                        let bin = dithered_bin_of(&params, correction, phase, y, cb, cr);
                        if !dither && correction == Correction::IDENTITY {
                            assert_eq!(bin, bin_of(&params, y, cb, cr));
                        }
                        bins[bin] += 1;
                    }
                }
            });
            let n: u32 = bins.iter().sum();
            assert_eq!(n, p.pixels);
            for b in 0..BINS {
                assert_relative_eq!(p.histogram[b], bins[b] as f32 / n as f32, epsilon = 1e-6);
            }
            total += n;
        }
        assert!(total > 0);
    }

    /// A camera 0.5 m above the centre spot, looking level along +x.
    fn centre_camera() -> CameraToField {
        camera_pose_at_height(
            &RobotPose::new(0.0, 0.0, 0.0),
            HeadAngles::default(),
            TorsoTilt::default(),
            0.5,
            0.0,
        )
    }

    /// The share of bright achromatic pixels (bin 1) in the tiles a camera sees
    /// of a uniform wall of colour `pixel`, under a chroma shift of `cb_shift`.
    fn bright_grey_share(params: &HistogramParams, pixel: [u8; 3], cb_shift: f64) -> f32 {
        let tiles = TileParams::default();
        let mut ex = HistogramExtractor::new(params, &tiles);
        ex.set_correction(Correction {
            cb_shift,
            ..Correction::IDENTITY
        });
        let img = YuyvBuffer::filled(320, 240, pixel).unwrap();
        let intr = Intrinsics::from_params(&CameraParams::default()).scaled_to(320, 240);
        let cam = centre_camera();
        let percepts = ex.extract(&img.view(), &intr, &cam, &[]);
        assert!(!percepts.is_empty());
        percepts.iter().map(|p| p.histogram[1]).sum::<f32>() / percepts.len() as f32
    }

    #[test]
    fn a_wall_at_the_grey_threshold_moves_a_share_of_its_pixels_per_level_of_correction_not_all_of_them() {
        // A bright wall 12 levels below grey in Cb: on the edge of the
        // achromatic radius c3 = 12, still inside it.
        let wall = [220, 128 - 12, 128];
        let hard = HistogramParams {
            dither_y: 0.0,
            dither_chroma: 0.0,
            ..HistogramParams::default()
        };
        let dithered = HistogramParams::default();
        assert!(dithered.dither_chroma >= 2.0);
        // Hard thresholds: one level of correction moves the whole wall out of
        // the achromatic bin.
        assert_relative_eq!(bright_grey_share(&hard, wall, 0.0), 1.0);
        assert_relative_eq!(bright_grey_share(&hard, wall, 1.0), 0.0);
        // Dithered: a level moves at most a quarter of it (one phase), and the
        // share falls step by step over the dither's width as the shift grows.
        let shifts: Vec<f64> = (-4..=6).map(f64::from).collect();
        let shares: Vec<f32> = shifts
            .iter()
            .map(|&k| bright_grey_share(&dithered, wall, k))
            .collect();
        for w in shares.windows(2) {
            assert!(
                w[1] <= w[0] + 1e-6 && w[0] - w[1] <= 0.26,
                "a level of shift moved more than a phase: {shares:?}"
            );
        }
        let steps = shares.windows(2).filter(|w| w[0] - w[1] > 0.1).count();
        assert!(steps >= 3, "the wall left the bin in {steps} steps: {shares:?}");
        let (first, last) = (shares[0], shares[shares.len() - 1]);
        assert_relative_eq!(first, 1.0);
        assert_relative_eq!(last, 0.0);
    }

    #[test]
    fn an_occluder_over_a_tile_removes_it_and_a_small_one_only_removes_its_pixels() {
        let params = HistogramParams {
            stride: 1,
            min_pixels: 50,
            ..HistogramParams::default()
        };
        let tiles = TileParams::default();
        let mut ex = HistogramExtractor::new(&params, &tiles);
        let img = YuyvBuffer::filled(640, 480, [200, 128, 128]).unwrap();
        let intr = Intrinsics::from_params(&CameraParams::default());
        let cam = centre_camera();
        let free: Vec<Percept> = ex.extract(&img.view(), &intr, &cam, &[]).to_vec();
        let everything = PixelRect {
            u0: 0,
            v0: 0,
            u1: 640,
            v1: 480,
        };
        assert!(ex.extract(&img.view(), &intr, &cam, &[everything]).is_empty());
        let small = PixelRect {
            u0: 300,
            v0: 100,
            u1: 310,
            v1: 110,
        };
        let with_small = ex.extract(&img.view(), &intr, &cam, &[small]).to_vec();
        assert_eq!(with_small.len(), free.len());
        let lost: u32 =
            free.iter().map(|p| p.pixels).sum::<u32>() - with_small.iter().map(|p| p.pixels).sum::<u32>();
        assert_eq!(lost, 100);
        for p in &with_small {
            assert_relative_eq!(p.histogram[1], 1.0);
        }
    }

    #[test]
    fn stride_two_reads_about_a_quarter_of_the_pixels_of_stride_one() {
        let tiles = TileParams::default();
        let img = YuyvBuffer::filled(640, 480, [100, 140, 100]).unwrap();
        let intr = Intrinsics::from_params(&CameraParams::default());
        let cam = centre_camera();
        let count = |stride| {
            let mut ex = HistogramExtractor::new(
                &HistogramParams {
                    stride,
                    ..HistogramParams::default()
                },
                &tiles,
            );
            ex.extract(&img.view(), &intr, &cam, &[])
                .iter()
                .map(|p| p.pixels)
                .sum::<u32>()
        };
        let full = f64::from(count(1));
        let half = f64::from(count(2));
        assert!((half / full - 0.25).abs() < 0.02, "ratio {}", half / full);
    }
}

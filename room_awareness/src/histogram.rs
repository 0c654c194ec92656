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
//! The inner loop reads one YUYV pixel pair at a time and counts it in one of 144
//! joint classes (slice of Y0 × slice of Y1 × four chroma flags) through four
//! 256-entry tables; the classes are folded into the 14 bins once per tile.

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

/// The bin of a pixel from its Y, Cb, Cr (reference implementation of the layout).
pub fn bin_of(params: &HistogramParams, y: u8, cb: u8, cr: u8) -> usize {
    let slice = slice_of(params, y);
    let near = |c: u8| (i16::from(c) - 128).unsigned_abs() <= u16::from(params.c3);
    if slice != 1 && near(cb) && near(cr) {
        return if slice == 0 { 0 } else { 1 };
    }
    let q = usize::from(cb < 128) + 2 * usize::from(cr < 128);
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
    y0_table: [u8; 256],
    y1_table: [u8; 256],
    u_table: [u8; 256],
    v_table: [u8; 256],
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
            y0_table: [0; 256],
            y1_table: [0; 256],
            u_table: [0; 256],
            v_table: [0; 256],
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
        for i in 0..256 {
            // The Y this pixel would have under the model's lighting.
            let y = (i as f64 / scale).round().clamp(0.0, 255.0) as u8;
            let s = slice_of(p, y) as u8;
            self.y0_table[i] = s * 48;
            self.y1_table[i] = s * 16;
            let c = i as f64;
            let (cb, cr) = ((c - cb0).round(), (c - cr0).round());
            self.u_table[i] = u8::from(cb < 0.0) | (u8::from(cb.abs() <= c3) << 1);
            self.v_table[i] = (u8::from(cr < 0.0) << 2) | (u8::from(cr.abs() <= c3) << 3);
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
        let class = |p: &[u8]| -> u8 {
            t0[usize::from(p[0])] + t1[usize::from(p[2])] + tu[usize::from(p[1])] + tv[usize::from(p[3])]
        };
        for &(v, k0, k1) in &self.spans {
            let start = v as usize * row_bytes + k0 as usize * 4;
            let end = v as usize * row_bytes + k1 as usize * 4;
            let row = &data[start..end];
            if stride == 1 {
                let mut quads = row.chunks_exact(16);
                for q in &mut quads {
                    let [a, b, c, d] = [
                        class(&q[0..4]),
                        class(&q[4..8]),
                        class(&q[8..12]),
                        class(&q[12..16]),
                    ];
                    banks[0][usize::from(a)] += 1;
                    banks[1][usize::from(b)] += 1;
                    banks[2][usize::from(c)] += 1;
                    banks[3][usize::from(d)] += 1;
                }
                for p in quads.remainder().chunks_exact(4) {
                    banks[0][usize::from(class(p))] += 1;
                }
            } else {
                for p in row.chunks_exact(4).step_by(stride) {
                    banks[0][usize::from(class(p))] += 1;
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
        let params = HistogramParams {
            stride: 1,
            min_pixels: 1,
            min_in_image_share: 0.0,
            ..HistogramParams::default()
        };
        let tiles = TileParams::default();
        let mut ex = HistogramExtractor::new(&params, &tiles);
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
            for_each_row_span(&tv.polygon, 64, 48, 1, |v, k0, k1| {
                for k in k0..k1 {
                    for u in [2 * k, 2 * k + 1] {
                        let [y, cb, cr] = view.pixel(u, v);
                        bins[bin_of(&params, y, cb, cr)] += 1;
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
        let cam = camera_pose_at_height(
            &RobotPose::new(0.0, 0.0, 0.0),
            HeadAngles::default(),
            TorsoTilt::default(),
            0.5,
            0.0,
        );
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
        let cam = camera_pose_at_height(
            &RobotPose::new(0.0, 0.0, 0.0),
            HeadAngles::default(),
            TorsoTilt::default(),
            0.5,
            0.0,
        );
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

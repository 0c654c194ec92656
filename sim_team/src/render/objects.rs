//! What stands on the field (robots, ball, posts) as shapes on the screen.

use super::*;

/// An arc of directions in the horizontal plane: from azimuth `start`
/// counter-clockwise through `width` (below π).
#[derive(Clone, Copy, Debug, PartialEq)]
pub(super) struct Arc {
    pub(super) start: f64,
    pub(super) width: f64,
}

impl Arc {
    /// Slack for rounding, radians: far more than the error of any azimuth here,
    /// far less than a pixel.
    const MARGIN: f64 = 1e-6;

    /// The directions from the origin to the points of the segment `a`–`b`;
    /// `None` when the segment passes (almost) through the origin, so that it
    /// can lie in any direction.
    pub(super) fn of_segment(a: [f64; 2], b: [f64; 2]) -> Option<Self> {
        let (dx, dy) = (b[0] - a[0], b[1] - a[1]);
        let len2 = dx * dx + dy * dy;
        let scale = (a[0] * a[0] + a[1] * a[1]).max(b[0] * b[0] + b[1] * b[1]).sqrt();
        // The segment's point nearest the origin.
        let k = if len2 > 0.0 {
            (-(a[0] * dx + a[1] * dy) / len2).clamp(0.0, 1.0)
        } else {
            0.0
        };
        let (nx, ny) = (a[0] + k * dx, a[1] + k * dy);
        if !scale.is_finite() || (nx * nx + ny * ny).sqrt() <= 1e-3 * scale {
            return None;
        }
        let (za, zb) = (a[1].atan2(a[0]), b[1].atan2(b[0]));
        let (start, end) = if a[0] * b[1] - a[1] * b[0] >= 0.0 {
            (za, zb)
        } else {
            (zb, za)
        };
        Some(Self {
            start,
            width: wrap(end - start),
        })
    }

    /// Whether the two arcs share a direction (or nearly).
    pub(super) fn overlaps(self, other: Self) -> bool {
        use std::f64::consts::TAU;
        let within = |a: Self, b: Self| {
            let d = wrap(b.start - a.start);
            d <= a.width + Self::MARGIN || d >= TAU - Self::MARGIN
        };
        within(self, other) || within(other, self)
    }
}

/// The difference of two azimuths (each in `[−π, π]`, from `atan2`) as an angle
/// counter-clockwise in `[0, 2π]`: one addition, where `rem_euclid` calls `fmod`.
pub(super) fn wrap(d: f64) -> f64 {
    if d < 0.0 {
        d + std::f64::consts::TAU
    } else {
        d
    }
}

/// What an object on the field is, for the ray caster.
#[derive(Clone, Copy, Debug)]
pub(super) enum Shape {
    /// An upright cylinder on the floor; white, or a robot with a jersey band.
    Cylinder {
        x: f64,
        y: f64,
        radius: f64,
        height: f64,
        jersey: Option<[u8; 3]>,
    },
    /// A person beside the field.
    Person {
        x: f64,
        y: f64,
        shirt: [u8; 3],
        trousers: [u8; 3],
    },
    /// A goal's crossbar at `x`.
    Crossbar {
        x: f64,
    },
    Ball {
        x: f64,
        y: f64,
    },
}

/// An object with the image rectangle that holds it (columns `u0..u1`, rows
/// `v0..v1`), so most rays skip it without a test.
#[derive(Clone, Copy, Debug)]
pub(super) struct Object {
    pub(super) shape: Shape,
    pub(super) u0: u32,
    pub(super) u1: u32,
    pub(super) v0: u32,
    pub(super) v1: u32,
}

/// The image rectangle of an axis-aligned box `[lo, hi]`, conservatively: the
/// bounding box of the projection of its part that a pixel's ray can meet, `None`
/// when no pixel's ray can meet it, the whole image when the camera is in it.
///
/// A ray meets the box no nearer than the box's distance `d` from the camera, so
/// at a depth (camera x) of at least `d / k`, where `k` is the length of the
/// longest pixel ray `(1, a, b)`: the box is clipped to that depth, and the rays of
/// pixels outside the rectangle cannot meet what is left of it.
pub(super) fn screen_rect(
    intrinsics: &Intrinsics,
    camera: &CameraToField,
    lo: [f64; 3],
    hi: [f64; 3],
) -> Option<[u32; 4]> {
    let (w, h) = (f64::from(intrinsics.width), f64::from(intrinsics.height));
    let whole = [0, intrinsics.width, 0, intrinsics.height];
    let o = camera.translation();
    let gap = |p: f64, lo: f64, hi: f64| (lo - p).max(p - hi).max(0.0);
    let distance =
        (gap(o.x, lo[0], hi[0]).powi(2) + gap(o.y, lo[1], hi[1]).powi(2) + gap(o.z, lo[2], hi[2]).powi(2))
            .sqrt();
    let (corner_a, corner_b) = (intrinsics.ray(0.0, 0.0), intrinsics.ray(w, h));
    let k = (1.0
        + corner_a[1].abs().max(corner_b[1].abs()).powi(2)
        + corner_a[2].abs().max(corner_b[2].abs()).powi(2))
    .sqrt();
    let near = distance / k * (1.0 - 1e-9);
    if near <= 1e-6 {
        return Some(whole);
    }
    let inverse = camera.inverse();
    let corners: [[f64; 3]; 8] = std::array::from_fn(|i| {
        let c = inverse.transform(Point3::<Field>::new(
            if i & 1 == 0 { lo[0] } else { hi[0] },
            if i & 2 == 0 { lo[1] } else { hi[1] },
            if i & 4 == 0 { lo[2] } else { hi[2] },
        ));
        [c.x, c.y, c.z]
    });
    let mut min = [f64::INFINITY; 2];
    let mut max = [f64::NEG_INFINITY; 2];
    let mut include = |c: [f64; 3]| {
        if let Some(uv) = intrinsics.project(c) {
            for k in 0..2 {
                min[k] = min[k].min(uv[k]);
                max[k] = max[k].max(uv[k]);
            }
        }
    };
    for (i, &c) in corners.iter().enumerate() {
        if c[0] >= near {
            include(c);
        }
        // Where the box's edges from this corner cross the clipping depth.
        for bit in [1, 2, 4] {
            let j = i | bit;
            let e = corners[j];
            if j != i && (c[0] >= near) != (e[0] >= near) {
                let f = (near - c[0]) / (e[0] - c[0]);
                include([near, c[1] + f * (e[1] - c[1]), c[2] + f * (e[2] - c[2])]);
            }
        }
    }
    if min[0] > max[0] {
        return None;
    }
    let clip = |v: f64, m: f64| v.clamp(0.0, m) as u32;
    let r = [
        clip(min[0].floor() - 1.0, w),
        clip(max[0].ceil() + 2.0, w),
        clip(min[1].floor() - 1.0, h),
        clip(max[1].ceil() + 2.0, h),
    ];
    (r[1] > r[0] && r[3] > r[2]).then_some(r)
}

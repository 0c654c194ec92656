//! The hall: the open floor, the walls and their colours.

use super::*;

/// The largest rectangle around the centre spot (shrunk in steps of 2 %) that no
/// wall crosses and that lies inside the panorama, if it holds the camera: the
/// segment from the camera to a floor point in it then meets no wall.
pub(super) fn open_floor(venue: &Venue, camera: [f64; 3]) -> Option<[f64; 4]> {
    let mut half = [0.0f64, 0.0];
    for w in &venue.walls {
        for p in [w.from, w.to] {
            half = [half[0].max(p[0].abs()), half[1].max(p[1].abs())];
        }
    }
    if let Some(p) = &venue.panorama {
        // The inscribed square of the panorama's circle.
        let r = p.radius * std::f64::consts::FRAC_1_SQRT_2;
        half = if venue.walls.is_empty() {
            [r, r]
        } else {
            [half[0].min(r), half[1].min(r)]
        };
    }
    for _ in 0..100 {
        let rect = [-half[0], -half[1], half[0], half[1]];
        if venue
            .walls
            .iter()
            .all(|w| !segment_meets_rect(w.from, w.to, rect))
        {
            let inside =
                camera[0] > rect[0] && camera[0] < rect[2] && camera[1] > rect[1] && camera[1] < rect[3];
            return inside.then_some(rect);
        }
        half = [half[0] * 0.98, half[1] * 0.98];
    }
    None
}

/// Whether a segment meets a closed rectangle `[x0, y0, x1, y1]` (Liang–Barsky).
pub(super) fn segment_meets_rect(a: [f64; 2], b: [f64; 2], r: [f64; 4]) -> bool {
    let (dx, dy) = (b[0] - a[0], b[1] - a[1]);
    let (mut t0, mut t1) = (0.0f64, 1.0f64);
    for (p, q) in [
        (-dx, a[0] - r[0]),
        (dx, r[2] - a[0]),
        (-dy, a[1] - r[1]),
        (dy, r[3] - a[1]),
    ] {
        if p.abs() < 1e-15 {
            if q < 0.0 {
                return false;
            }
        } else {
            let t = q / p;
            if p < 0.0 {
                t0 = t0.max(t);
            } else {
                t1 = t1.min(t);
            }
            if t0 > t1 {
                return false;
            }
        }
    }
    true
}

/// A wall's plane seen from one camera position: `t = num / (n · d)` along a ray
/// `d` (`num ≥ 0`), and the position along the wall `s = s_origin + t (d · e) / |e|²`.
#[derive(Clone, Copy, Debug)]
pub(super) struct WallPlane {
    /// Index in [`Venue::walls`].
    pub(super) index: usize,
    /// The directions (azimuths) in which the camera sees the wall; `None`: any.
    pub(super) arc: Option<Arc>,
    pub(super) nx: f64,
    pub(super) ny: f64,
    pub(super) num: f64,
    pub(super) ex: f64,
    pub(super) ey: f64,
    pub(super) inv_len2: f64,
    pub(super) s_origin: f64,
    pub(super) bottom: f64,
    pub(super) top: f64,
}

impl WallPlane {
    /// Where a ray meets the wall nearer than `best` (and beyond 1e-6): the
    /// distance, the position along the wall and the height.
    #[inline(always)]
    pub(super) fn hit(&self, o: [f64; 3], d: [f64; 3], best: f64) -> Option<(f64, f64, f64)> {
        let denom = self.nx * d[0] + self.ny * d[1];
        // t = num / denom must lie in (1e-6, best): decided without dividing,
        // since most rays (those that meet the floor first) miss every wall.
        let num = self.num;
        if denom < 1e-12 || num <= 1e-6 * denom || num >= best * denom {
            return None;
        }
        let t = num / denom;
        let z = o[2] + t * d[2];
        let s = self.s_origin + t * (d[0] * self.ex + d[1] * self.ey) * self.inv_len2;
        if !(0.0..=1.0).contains(&s) || z < self.bottom || z > self.top {
            return None;
        }
        Some((t, s, z))
    }
}

/// The nearest of `planes` that a ray meets before `best`: the distance (`best`
/// when none) and the wall's index, position along it and height.
#[inline(always)]
pub(super) fn nearest_wall(
    planes: &[WallPlane],
    o: [f64; 3],
    d: [f64; 3],
    mut best: f64,
) -> (f64, Option<(usize, f64, f64)>) {
    let mut hit = None;
    for p in planes {
        if let Some((t, s, z)) = p.hit(o, d, best) {
            best = t;
            hit = Some((p.index, s, z));
        }
    }
    (best, hit)
}

/// The colour of wall `index` at `s` along it and height `z`: a spectator in
/// front of it or its texture.
#[inline(always)]
pub(super) fn wall_colour(venue: &Venue, spectators: &Spectators, index: usize, s: f64, z: f64) -> [u8; 3] {
    let wall = &venue.walls[index];
    spectators.at(index, s, z).map_or_else(
        || wall.texture.sample(s, (wall.top - z) / (wall.top - wall.bottom)),
        |f| {
            // A head above the clothes.
            if z > f.top - 0.25 {
                [150, 110, 150]
            } else {
                f.colour
            }
        },
    )
}

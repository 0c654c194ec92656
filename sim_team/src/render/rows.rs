//! Image rows: their rays, the rows that see only walls or only carpet, pixel iteration and noise.

use super::*;

/// The rays of an image row: `base + a · step` for a column's parameter `a`,
/// from `origin`.
pub(super) struct RowRays {
    pub(super) origin: [f64; 3],
    pub(super) base: [f64; 3],
    pub(super) step: [f64; 3],
}

impl RowRays {
    #[inline(always)]
    pub(super) fn ray(&self, a: f64) -> [f64; 3] {
        [
            self.base[0] + a * self.step[0],
            self.base[1] + a * self.step[1],
            self.base[2] + a * self.step[2],
        ]
    }
}

/// A row whose rays all go up, in a hall without panorama or ceiling image: the
/// ceiling or a wall.
#[inline(never)]
pub(super) fn up_row<'a>(
    venue: &Venue,
    spectators: &Spectators,
    planes: &[WallPlane],
    rays: &RowRays,
    pixels: impl Iterator<Item = Pixel<'a>>,
    noise: &mut Noise,
) {
    let mut gen = *noise;
    let origin = rays.origin;
    let above = venue.ceiling_height - origin[2];
    for (((&a, colour), dist), n) in pixels {
        *n = gen.next();
        let d = rays.ray(a);
        let (best, hit) = nearest_wall(planes, origin, d, above / d[2]);
        *colour = match hit {
            Some((index, s, z)) => wall_colour(venue, spectators, index, s, z),
            None => venue.ceiling,
        };
        *dist = best;
    }
    *noise = gen;
}

/// A row whose rays all meet the carpet inside [`FloorMap::INNER`] and the open
/// floor: line or carpet (`colours`), the distance and each pixel's noise.
/// Spans of [`CARPET_SPAN`] pixels whose ground has no line take neither the
/// floor map nor the ground point of each pixel.
#[inline(never)]
#[allow(clippy::too_many_arguments)]
pub(super) fn carpet_row(
    rays: &RowRays,
    floor_map: &FloorMap,
    [line, carpet]: [[u8; 3]; 2],
    columns: &[f64],
    colours: &mut [[u8; 3]],
    dists: &mut [f64],
    row_noise: &mut [i64],
    noise: &mut Noise,
) {
    let mut gen = *noise;
    let o = rays.origin;
    let ground = |a: f64| {
        let d = rays.ray(a);
        let t = -o[2] / d[2];
        (t, o[0] + t * d[0], o[1] + t * d[1])
    };
    let spans = columns
        .chunks(CARPET_SPAN)
        .zip(colours.chunks_mut(CARPET_SPAN))
        .zip(dists.chunks_mut(CARPET_SPAN))
        .zip(row_noise.chunks_mut(CARPET_SPAN));
    for (((columns, colours), dists), row_noise) in spans {
        let pixels = pixels(columns, colours, dists, row_noise);
        // The ground points of a span lie on the segment between those of its
        // ends, up to rounding far below the margin.
        let (_, xa, ya) = ground(columns[0]);
        let (_, xb, yb) = ground(columns[columns.len() - 1]);
        let m = 1e-6;
        if floor_map.is_carpet_only([xa.min(xb) - m, ya.min(yb) - m, xa.max(xb) + m, ya.max(yb) + m]) {
            for (((&a, colour), dist), n) in pixels {
                *n = gen.next();
                let d = rays.ray(a);
                *colour = carpet;
                *dist = -o[2] / d[2];
            }
        } else {
            for (((&a, colour), dist), n) in pixels {
                *n = gen.next();
                let (t, x, y) = ground(a);
                *colour = if floor_map.is_line_inside(x, y) {
                    line
                } else {
                    carpet
                };
                *dist = t;
            }
        }
    }
    *noise = gen;
}

/// Pixels per span of [`carpet_row`].
pub(super) const CARPET_SPAN: usize = 32;

/// A pixel of a row: its ray's column parameter, colour, distance and noise.
pub(super) type Pixel<'a> = (((&'a f64, &'a mut [u8; 3]), &'a mut f64), &'a mut i64);

/// Each pixel of a row.
#[inline(always)]
pub(super) fn pixels<'a>(
    columns: &'a [f64],
    colours: &'a mut [[u8; 3]],
    dists: &'a mut [f64],
    noise: &'a mut [i64],
) -> impl Iterator<Item = Pixel<'a>> {
    columns
        .iter()
        .zip(colours.iter_mut())
        .zip(dists.iter_mut())
        .zip(noise.iter_mut())
}

/// Per-pixel camera noise: xorshift, cheap, seeded and reproducible; uniform in
/// `±half` (1/256 levels), a standard deviation of `half / √3` (0: every draw 0).
/// Copied into each row loop and back, so that its state stays in a register.
#[derive(Clone, Copy)]
pub(super) struct Noise {
    pub(super) state: u64,
    pub(super) half: i64,
}

impl Noise {
    pub(super) fn new(seed: u64, half: i64) -> Self {
        Self {
            state: seed.wrapping_mul(0x9E37_79B9_7F4A_7C15) | 1,
            half,
        }
    }

    #[inline(always)]
    pub(super) fn next(&mut self) -> i64 {
        let half = self.half;
        let n = &mut self.state;
        *n ^= *n << 13;
        *n ^= *n >> 7;
        *n ^= *n << 17;
        let q = (*n >> 40) as i64 - (1 << 23);
        (q * half) >> 23
    }
}

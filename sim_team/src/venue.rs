//! The venue around the field: textured walls, floor and ceiling. The default is a
//! procedural hall from a seed: walls with posters, windows, doors, banners, tables
//! and spectator blocks in realistic, partly shared colours, so the two ends of the
//! hall differ without being trivially different.

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use robot_agent::yuyv::rgb_to_ycbcr_u8;

/// Texel size of procedural textures, metres.
pub const TEXEL: f64 = 0.05;

/// A raster of YCbCr texels; row 0 is the top.
#[derive(Clone, Debug, PartialEq)]
pub struct Texture {
    width: usize,
    height: usize,
    /// `width` and `height` as `f64`, for [`Self::sample`].
    size: [f64; 2],
    texels: Vec<[u8; 3]>,
}

impl Texture {
    pub fn filled(width: usize, height: usize, ycbcr: [u8; 3]) -> Self {
        let (width, height) = (width.max(1), height.max(1));
        Self {
            width,
            height,
            size: [width as f64, height as f64],
            texels: vec![ycbcr; width * height],
        }
    }

    /// A texture of `width` x `height` texels, row by row from the top; `None`
    /// unless there are that many texels, at least one, and fewer than 2³² per
    /// side.
    pub fn from_texels(width: usize, height: usize, texels: Vec<[u8; 3]>) -> Option<Self> {
        let side = 1..=u32::MAX as usize;
        (side.contains(&width) && side.contains(&height) && width.checked_mul(height) == Some(texels.len()))
            .then_some(Self {
                width,
                height,
                size: [width as f64, height as f64],
                texels,
            })
    }

    pub fn width(&self) -> usize {
        self.width
    }

    pub fn height(&self) -> usize {
        self.height
    }

    /// The texel at relative coordinates `u, v` in `[0, 1]` (v = 0 at the top).
    #[inline]
    pub fn sample(&self, u: f64, v: f64) -> [u8; 3] {
        // Through u32, which saturates (negative and NaN to 0) like a cast to
        // usize in fewer instructions: the same texel.
        let texel = |r: f64, size: f64, n: usize| ((r * size) as u32 as usize).min(n - 1);
        self.texels[texel(v, self.size[1], self.height) * self.width + texel(u, self.size[0], self.width)]
    }
    /// Paints a rectangle given in texels (clipped).
    fn rect(&mut self, x0: i64, y0: i64, x1: i64, y1: i64, c: [u8; 3]) {
        let (w, h) = (self.width as i64, self.height as i64);
        for y in y0.max(0)..y1.min(h) {
            for x in x0.max(0)..x1.min(w) {
                self.texels[(y * w + x) as usize] = c;
            }
        }
    }
}

/// A vertical textured quad; its texture's left edge is at `from`, seen from inside.
#[derive(Clone, Debug, PartialEq)]
pub struct Wall {
    pub from: [f64; 2],
    pub to: [f64; 2],
    pub bottom: f64,
    pub top: f64,
    pub texture: Texture,
}

/// A person in front of a wall who walks to and fro: the part of the venue that
/// changes during a run (drawn when the spectator disturbance is on).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Figure {
    /// Index of the wall in [`Venue::walls`].
    pub wall: usize,
    /// Centre of the walk along the wall, share of its length in `[0, 1]`.
    pub centre: f64,
    /// Half the walk, share of the wall's length.
    pub amplitude: f64,
    /// Width as a share of the wall's length; bottom and top heights, metres.
    pub width: f64,
    pub bottom: f64,
    pub top: f64,
    /// Period of the walk, seconds, and its phase, radians.
    pub period: f64,
    pub phase: f64,
    pub colour: [u8; 3],
}

impl Figure {
    /// Left and right edge along the wall at time `t`, shares of its length.
    pub fn span_at(&self, t: f64) -> (f64, f64) {
        let c = self.centre + self.amplitude * (std::f64::consts::TAU * t / self.period + self.phase).sin();
        (c - self.width / 2.0, c + self.width / 2.0)
    }
}

/// A cylindrical panorama around the centre spot, seen from inside: its texture's
/// left edge at azimuth 0 (+x), azimuth growing counter-clockwise across the
/// texture (or clockwise).
#[derive(Clone, Debug, PartialEq)]
pub struct Panorama {
    pub radius: f64,
    pub bottom: f64,
    pub top: f64,
    pub clockwise: bool,
    pub texture: Texture,
}

/// A ceiling image stretched over a rectangle `[x0, y0, x1, y1]` (texture row 0
/// at y1, column 0 at x0).
#[derive(Clone, Debug, PartialEq)]
pub struct Ceiling {
    pub bounds: [f64; 4],
    pub texture: Texture,
}

/// The room around the field.
#[derive(Clone, Debug, PartialEq)]
pub struct Venue {
    pub walls: Vec<Wall>,
    /// People who move in front of the walls.
    pub figures: Vec<Figure>,
    pub panorama: Option<Panorama>,
    /// A ceiling image; `None`: the plain colour `ceiling`.
    pub ceiling_texture: Option<Ceiling>,
    /// Height and colour of the ceiling; rays that meet no wall end there.
    pub ceiling_height: f64,
    pub ceiling: [u8; 3],
    /// Colour of the floor beyond the carpet.
    pub floor: [u8; 3],
    /// Centres of neighbouring fields' carpets (same size and markings, same
    /// orientation), world frame: other SPL fields in the hall.
    pub neighbour_fields: Vec<[f64; 2]>,
}

/// Shared palette (RGB): what halls are made of.
const PALETTE: [[u8; 3]; 14] = [
    [200, 40, 40],   // red
    [30, 70, 160],   // blue
    [240, 200, 40],  // yellow
    [40, 140, 70],   // green
    [240, 240, 235], // white
    [30, 30, 35],    // black
    [230, 120, 30],  // orange
    [120, 60, 150],  // purple
    [90, 160, 210],  // sky
    [150, 100, 60],  // wood
    [128, 128, 128], // grey
    [210, 190, 160], // beige
    [180, 30, 110],  // magenta
    [20, 110, 120],  // teal
];

fn palette(rng: &mut ChaCha8Rng) -> [u8; 3] {
    let c = PALETTE[rng.random_range(0..PALETTE.len())];
    let j = |v: u8, rng: &mut ChaCha8Rng| (i32::from(v) + rng.random_range(-15..=15)).clamp(0, 255) as u8;
    rgb_to_ycbcr_u8([j(c[0], rng), j(c[1], rng), j(c[2], rng)])
}

impl Venue {
    /// A procedural hall from a seed: 18 m by 14 m around the centre spot, 4.5 m high.
    pub fn procedural(seed: u64) -> Self {
        Self::procedural_hall(seed, [9.0, 7.0])
    }

    /// A procedural hall of `half_size` (half its length and width, metres)
    /// around the centre spot, 4.5 m high.
    pub fn procedural_hall(seed: u64, half_size: [f64; 2]) -> Self {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let ([hx, hy], height): ([f64; 2], f64) = (half_size, 4.5);
        // Walls seen from inside, counter-clockwise: +x end, +y side, -x end, -y side.
        let corners = [[hx, -hy], [hx, hy], [-hx, hy], [-hx, -hy]];
        let bases = [
            [215u8, 205, 185],
            [200, 200, 200],
            [225, 220, 205],
            [190, 195, 200],
        ];
        let mut walls = Vec::new();
        for i in 0..4 {
            let from = corners[i];
            let to = corners[(i + 1) % 4];
            let len = ((to[0] - from[0]).powi(2) + (to[1] - from[1]).powi(2)).sqrt();
            let (w, h) = ((len / TEXEL) as usize, (height / TEXEL) as usize);
            let mut base = bases[i];
            for c in &mut base {
                *c = (i32::from(*c) + rng.random_range(-10..=10)).clamp(0, 255) as u8;
            }
            let mut t = Texture::filled(w, h, rgb_to_ycbcr_u8(base));
            paint_wall(&mut t, &mut rng, i);
            walls.push(Wall {
                from,
                to,
                bottom: 0.0,
                top: height,
                texture: t,
            });
        }
        let figures = spectators(&mut rng, &walls, 24);
        Self {
            walls,
            figures,
            panorama: None,
            ceiling_texture: None,
            ceiling_height: height,
            ceiling: rgb_to_ycbcr_u8([235, 235, 230]),
            floor: rgb_to_ycbcr_u8([120, 118, 112]),
            neighbour_fields: Vec::new(),
        }
    }

    /// A RoboCup hall with a neighbouring field on each side: 18 m by 26 m, the
    /// other fields' carpets 1.2 m beyond ours (their people and robots are a
    /// [`crate::world::Crowd`]).
    pub fn with_neighbours(seed: u64) -> Self {
        let mut v = Self::procedural_hall(seed, [9.0, 13.0]);
        let y = 2.0 * crate::field::dims::CARPET_HALF_WIDTH + NEIGHBOUR_GAP_M;
        v.neighbour_fields = vec![[0.0, y], [0.0, -y]];
        v
    }

    /// A procedural hall whose two ends are alike by `likeness` in `[0, 1]`:
    /// each metre-wide strip of the −x end and the −y side is, with that
    /// probability, the strip of the +x end and +y side that the point mirror
    /// maps onto it; 0 is [`Self::procedural`], 1 a point-symmetric hall (the
    /// walking spectators are left out: they would break it).
    pub fn near_symmetric(seed: u64, likeness: f64) -> Self {
        let mut v = Self::procedural(seed);
        let mut rng = ChaCha8Rng::seed_from_u64(seed ^ 0x5E_77E7);
        let strip = (1.0 / TEXEL).round() as usize;
        for (from, to) in [(0usize, 2usize), (1, 3)] {
            let source = v.walls[from].texture.clone();
            let target = &mut v.walls[to].texture;
            if (source.width, source.height) != (target.width, target.height) {
                continue;
            }
            for x0 in (0..source.width).step_by(strip) {
                if rng.random::<f64>() < likeness {
                    for y in 0..source.height {
                        for x in x0..(x0 + strip).min(source.width) {
                            target.texels[y * target.width + x] = source.texels[y * source.width + x];
                        }
                    }
                }
            }
        }
        v.figures.clear();
        v
    }

    /// The hall's walls as a team measures them at set-up, for the room
    /// awareness's `[tiles] walls`: from the centre spot along the field's x
    /// and y axes to the nearest wall each way (a laser distance meter's
    /// four readings), each axis's two averaged, metres. `None` where a
    /// reading finds no wall (a panorama venue) or one lies on the carpet.
    pub fn measured_walls(&self) -> Option<[f64; 2]> {
        let reading = |dx: f64, dy: f64| -> Option<f64> {
            self.walls
                .iter()
                .filter_map(|w| ray_meets_segment([dx, dy], w.from, w.to))
                .min_by(f64::total_cmp)
        };
        let along_x = (reading(1.0, 0.0)? + reading(-1.0, 0.0)?) / 2.0;
        let along_y = (reading(0.0, 1.0)? + reading(0.0, -1.0)?) / 2.0;
        let carpet = [
            crate::field::dims::CARPET_HALF_LENGTH,
            crate::field::dims::CARPET_HALF_WIDTH,
        ];
        (along_x > carpet[0] && along_y > carpet[1]).then_some([along_x, along_y])
    }
}

/// How far from the centre spot the ray in direction `d` (a unit vector) meets
/// the segment from `a` to `b`, metres; `None` where it does not.
fn ray_meets_segment(d: [f64; 2], a: [f64; 2], b: [f64; 2]) -> Option<f64> {
    let e = [b[0] - a[0], b[1] - a[1]];
    // origin + t d = a + s e: solve for t and s (Cramer's rule).
    let det = d[0] * (-e[1]) - d[1] * (-e[0]);
    if det.abs() < 1e-12 {
        return None;
    }
    let t = (a[0] * (-e[1]) - a[1] * (-e[0])) / det;
    let s = (d[0] * a[1] - d[1] * a[0]) / det;
    (t > 0.0 && (-1e-9..=1.0 + 1e-9).contains(&s)).then_some(t)
}

/// Gap between our carpet and a neighbouring field's, metres.
pub const NEIGHBOUR_GAP_M: f64 = 1.2;

/// `n` walking spectators in front of the walls, in clothes from the palette.
pub fn spectators(rng: &mut ChaCha8Rng, walls: &[Wall], n: usize) -> Vec<Figure> {
    if walls.is_empty() {
        return Vec::new();
    }
    (0..n)
        .map(|i| {
            let wall = i % walls.len();
            let w = &walls[wall];
            let len = (w.to[0] - w.from[0]).hypot(w.to[1] - w.from[1]).max(0.5);
            let bottom = w.bottom + rng.random_range(0.0..0.4);
            Figure {
                wall,
                centre: rng.random_range(0.1..0.9),
                amplitude: rng.random_range(0.5..3.0) / len,
                width: 0.45 / len,
                bottom,
                top: bottom + rng.random_range(1.5..1.85),
                period: rng.random_range(20.0..60.0),
                phase: rng.random_range(0.0..std::f64::consts::TAU),
                colour: palette(rng),
            }
        })
        .collect()
}

/// Metres to texels.
fn m(v: f64) -> i64 {
    (v / TEXEL).round() as i64
}

fn paint_wall(t: &mut Texture, rng: &mut ChaCha8Rng, index: usize) {
    let w = t.width as f64 * TEXEL;
    let h = t.height as f64 * TEXEL;
    let row = |z: f64| m(h - z);
    // A skirting strip and, on two walls, a band of windows high up.
    let skirting = palette(rng);
    t.rect(0, row(0.3), m(w), row(0.0), skirting);
    if index % 2 == 1 || rng.random_bool(0.3) {
        let frame = rgb_to_ycbcr_u8([60, 60, 65]);
        let glass = rgb_to_ycbcr_u8([225, 235, 245]);
        let mut x = rng.random_range(0.5..2.0);
        let (lo, hi) = (rng.random_range(2.0..2.6), rng.random_range(3.6..4.3));
        while x + 1.5 < w {
            let ww = rng.random_range(1.2..2.5);
            t.rect(m(x), row(hi), m(x + ww), row(lo), frame);
            t.rect(
                m(x + 0.08),
                row(hi - 0.08),
                m(x + ww - 0.08),
                row(lo + 0.08),
                glass,
            );
            x += ww + rng.random_range(0.3..1.5);
        }
    }
    // Doors.
    for _ in 0..rng.random_range(1..3) {
        let x = rng.random_range(0.5..w - 1.5);
        let c = palette(rng);
        t.rect(m(x), row(2.1), m(x + 1.0), row(0.0), c);
    }
    // Posters and banners.
    for _ in 0..rng.random_range(4..9) {
        let pw = rng.random_range(0.6..2.0);
        let ph = rng.random_range(0.6..1.4);
        let x = rng.random_range(0.0..(w - pw).max(0.1));
        let z = rng.random_range(0.9..2.4);
        let (a, b) = (palette(rng), palette(rng));
        t.rect(m(x), row(z + ph), m(x + pw), row(z), a);
        t.rect(
            m(x + pw * 0.15),
            row(z + ph * 0.6),
            m(x + pw * 0.85),
            row(z + ph * 0.3),
            b,
        );
    }
    if rng.random_bool(0.6) {
        let x = rng.random_range(0.0..w / 2.0);
        let bw = rng.random_range(3.0..w / 2.0);
        let (a, b) = (palette(rng), palette(rng));
        let z = rng.random_range(2.6..3.4);
        t.rect(m(x), row(z + 0.6), m(x + bw), row(z), a);
        let mut s = x;
        while s < x + bw {
            t.rect(m(s), row(z + 0.4), m(s + 0.3), row(z + 0.2), b);
            s += 0.8;
        }
    }
    // Tables with team laptops.
    for _ in 0..rng.random_range(0..3) {
        let x = rng.random_range(0.0..w - 2.0);
        let top = palette(rng);
        t.rect(m(x), row(0.75), m(x + 1.8), row(0.7), top);
        t.rect(m(x + 0.05), row(0.7), m(x + 0.1), row(0.0), top);
        t.rect(m(x + 1.7), row(0.7), m(x + 1.75), row(0.0), top);
        t.rect(
            m(x + 0.4),
            row(1.0),
            m(x + 0.8),
            row(0.75),
            rgb_to_ycbcr_u8([40, 40, 45]),
        );
    }
    // A block of spectators: many small figures in varied clothes.
    if rng.random_bool(0.5) {
        let x0 = rng.random_range(0.0..w / 2.0);
        let bw = rng.random_range(2.0..5.0);
        let mut x = x0;
        while x < x0 + bw {
            let c = palette(rng);
            let z = rng.random_range(0.8..1.2);
            t.rect(m(x), row(z + 0.6), m(x + 0.35), row(z), c);
            t.rect(
                m(x + 0.1),
                row(z + 0.85),
                m(x + 0.25),
                row(z + 0.6),
                rgb_to_ycbcr_u8([200, 160, 130]),
            );
            x += rng.random_range(0.35..0.6);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_hall_measured_at_set_up_gives_the_distances_to_its_walls_and_a_panorama_none() {
        let close = |a: Option<[f64; 2]>, b: [f64; 2]| {
            a.is_some_and(|a| (a[0] - b[0]).abs() < 1e-9 && (a[1] - b[1]).abs() < 1e-9)
        };
        assert!(close(Venue::procedural(3).measured_walls(), [9.0, 7.0]));
        assert!(close(Venue::with_neighbours(3).measured_walls(), [9.0, 13.0]));
        assert!(close(Venue::near_symmetric(3, 1.0).measured_walls(), [9.0, 7.0]));
        // A hall off centre: each axis's two readings averaged.
        let mut v = Venue::procedural(3);
        for w in &mut v.walls {
            w.from[0] += 1.0;
            w.to[0] += 1.0;
        }
        assert!(close(v.measured_walls(), [9.0, 7.0]));
        // No wall along an axis, or one on the carpet: nothing to measure.
        let mut open = Venue::procedural(3);
        open.walls.remove(0);
        assert_eq!(open.measured_walls(), None);
        let mut tight = Venue::procedural(3);
        for w in &mut tight.walls {
            for p in [&mut w.from, &mut w.to] {
                p[1] = p[1].clamp(-3.0, 3.0);
            }
        }
        assert_eq!(tight.measured_walls(), None);
    }

    #[test]
    fn a_texture_needs_as_many_texels_as_its_size_and_samples_its_corners() {
        assert!(Texture::from_texels(2, 2, vec![[0; 3]; 3]).is_none());
        assert!(Texture::from_texels(0, 0, Vec::new()).is_none());
        let t = Texture::from_texels(2, 2, vec![[1; 3], [2; 3], [3; 3], [4; 3]]).expect("2 x 2");
        assert_eq!((t.width(), t.height()), (2, 2));
        assert_eq!(t.sample(0.0, 0.0), [1; 3]);
        assert_eq!(t.sample(1.0, 0.0), [2; 3], "the right edge is the last column");
        assert_eq!(t.sample(0.0, 1.0), [3; 3]);
        assert_eq!(t.sample(0.99, 0.99), [4; 3]);
        assert_eq!(
            t.sample(-1.0, f64::NAN),
            [1; 3],
            "below the range and NaN: the first texel"
        );
    }

    #[test]
    fn a_fully_alike_hall_is_point_symmetric_and_an_unlike_one_is_the_procedural_hall() {
        let same = Venue::near_symmetric(3, 1.0);
        assert_eq!(same.walls[0].texture, same.walls[2].texture);
        assert_eq!(same.walls[1].texture, same.walls[3].texture);
        let unlike = Venue::near_symmetric(3, 0.0);
        assert_eq!(unlike.walls, Venue::procedural(3).walls);
        let half = Venue::near_symmetric(3, 0.5);
        let shared = |a: &Texture, b: &Texture| {
            a.texels.iter().zip(&b.texels).filter(|(x, y)| x == y).count() as f64 / a.texels.len() as f64
        };
        let s = shared(&half.walls[0].texture, &half.walls[2].texture);
        let s0 = shared(&unlike.walls[0].texture, &unlike.walls[2].texture);
        assert!(
            s > s0 + 0.2 && s < 0.95,
            "half alike: {s:.2} of texels shared (unlike {s0:.2})"
        );
    }

    #[test]
    fn the_same_seed_gives_the_same_hall_and_another_seed_another() {
        assert_eq!(Venue::procedural(4), Venue::procedural(4));
        assert_ne!(Venue::procedural(4), Venue::procedural(5));
    }

    #[test]
    fn the_two_ends_of_the_hall_differ_but_are_alike_in_brightness() {
        let v = Venue::procedural(1);
        let a = &v.walls[0].texture;
        let b = &v.walls[2].texture;
        assert_eq!((a.width, a.height), (b.width, b.height));
        let differing = a.texels.iter().zip(&b.texels).filter(|(x, y)| x != y).count();
        assert!(differing > a.texels.len() / 10, "ends too alike: {differing}");
        // Not trivially different: their mean brightness is alike.
        let mean =
            |t: &Texture| t.texels.iter().map(|c| f64::from(c[0])).sum::<f64>() / t.texels.len() as f64;
        assert!((mean(a) - mean(b)).abs() < 40.0, "{} vs {}", mean(a), mean(b));
    }
}

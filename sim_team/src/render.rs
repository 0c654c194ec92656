//! A ray caster that renders a robot's top-camera image in YUYV, with the same
//! camera model as `robot_agent`.

use robot_agent::camera::Intrinsics;
use robot_agent::frames::{CameraToField, Field, Point3};
use robot_agent::yuyv::{rgb_to_ycbcr_u8, YuyvBuffer};

use crate::field::{dims, Floor, FloorMap, GOAL_POSTS};
use crate::venue::Venue;

/// Something standing on the field: a robot (an upright cylinder, or a low one
/// lying down) or the ball.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum SceneObject {
    Robot {
        x: f64,
        y: f64,
        /// Jersey colour (YCbCr).
        colour: [u8; 3],
        fallen: bool,
    },
    Ball {
        x: f64,
        y: f64,
    },
}

/// Image disturbances.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Effects {
    /// Brightness gain (1: none).
    pub gain: f64,
    /// White-balance shift of Cb and Cr.
    pub white_balance: [f64; 2],
    /// Standard deviation of per-pixel noise in Y (0: none).
    pub noise: f64,
    /// Seed of this frame's noise.
    pub noise_seed: u64,
    /// Share of the venue's walking spectators that are present (0: none, 1: all).
    pub spectators: f64,
    /// Time of the frame, seconds (where the spectators are).
    pub time: f64,
    /// Horizontal motion blur, pixels (the distance the image moves while the
    /// shutter is open; below 1: none).
    pub blur_px: f64,
}

impl Default for Effects {
    fn default() -> Self {
        Self {
            gain: 1.0,
            white_balance: [0.0, 0.0],
            noise: 0.0,
            noise_seed: 0,
            spectators: 0.0,
            time: 0.0,
            blur_px: 0.0,
        }
    }
}

/// Size of the bodies: a NAO as an upright cylinder, the ball.
pub const NAO_RADIUS: f64 = 0.14;
pub const NAO_HEIGHT: f64 = 0.57;
pub const BALL_RADIUS: f64 = 0.05;

/// A spectator where one frame sees it: wall, span along it, heights, colour.
#[derive(Clone, Copy, Debug)]
struct FigureAt {
    wall: usize,
    s0: f64,
    s1: f64,
    bottom: f64,
    top: f64,
    colour: [u8; 3],
}

/// The spectators of one frame, grouped by wall, with an index along each wall:
/// bit `k` of a bin is set when the wall's `k`-th figure overlaps the bin, so a
/// ray that meets a wall tests only the figures near where it hits.
#[derive(Clone, Debug, Default)]
struct Spectators {
    figures: Vec<FigureAt>,
    /// `figures[a..b]` stand in front of wall `i` for `ranges[i] = (a, b)`.
    ranges: Vec<(usize, usize)>,
    /// [`Self::BINS`] bins per wall; empty when a wall has more than 64 figures
    /// (then every figure of the wall is tested).
    bins: Vec<u64>,
}

impl Spectators {
    const BINS: usize = 64;

    /// Where the venue's walking spectators are in this frame.
    fn place(&mut self, venue: &Venue, fx: &Effects, index: bool) {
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
    fn at(&self, wall: usize, s: f64, z: f64) -> Option<&FigureAt> {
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

/// Renders images at one resolution.
#[derive(Clone, Debug)]
pub struct Renderer {
    intrinsics: Intrinsics,
    floor_map: &'static FloorMap,
    /// Scratch: the spectators, the objects and those of the current row.
    spectators: Spectators,
    objects: Vec<Object>,
    active: Vec<Object>,
    planes: Vec<WallPlane>,
    row_planes: Vec<WallPlane>,
    /// The colour of each pixel of the current row and the distance to what it
    /// shows.
    row_colours: Vec<[u8; 3]>,
    row_dists: Vec<f64>,
    /// The camera noise of each pixel of the row, drawn while the row is cast.
    row_noise: Vec<i64>,
    /// A floor rectangle around the camera that no wall or panorama overhangs,
    /// for the current frame.
    open_floor: Option<[f64; 4]>,
    /// Turns every shortcut off (for the tests that they change no pixel): no
    /// open floor, every wall and spectator tested for every ray, every object
    /// for every pixel.
    exhaustive: bool,
    /// Camera-frame ray components: `(cx − u) / fx` per column, `(cy − v) / fy`
    /// per row (the ray through a pixel is `[1, column, row]`).
    columns: Vec<f64>,
    rows: Vec<f64>,
    carpet: [u8; 3],
    line: [u8; 3],
    white: [u8; 3],
    grey: [u8; 3],
}

impl Renderer {
    pub fn new(intrinsics: Intrinsics) -> Self {
        let columns = (0..intrinsics.width)
            .map(|u| intrinsics.ray(f64::from(u) + 0.5, 0.0)[1])
            .collect();
        let rows = (0..intrinsics.height)
            .map(|v| intrinsics.ray(0.0, f64::from(v) + 0.5)[2])
            .collect();
        Self {
            intrinsics,
            floor_map: FloorMap::shared(),
            spectators: Spectators::default(),
            objects: Vec::new(),
            active: Vec::new(),
            planes: Vec::new(),
            row_planes: Vec::new(),
            row_colours: Vec::new(),
            row_dists: Vec::new(),
            row_noise: Vec::new(),
            open_floor: None,
            exhaustive: false,
            columns,
            rows,
            carpet: rgb_to_ycbcr_u8([40, 120, 50]),
            line: rgb_to_ycbcr_u8([235, 240, 235]),
            white: rgb_to_ycbcr_u8([245, 245, 245]),
            grey: rgb_to_ycbcr_u8([90, 90, 95]),
        }
    }

    pub fn intrinsics(&self) -> &Intrinsics {
        &self.intrinsics
    }

    /// Renders into `out` (resized to the renderer's resolution).
    pub fn render(
        &mut self,
        venue: &Venue,
        camera: &CameraToField,
        bodies: &[SceneObject],
        fx: &Effects,
        out: &mut YuyvBuffer,
    ) {
        let (w, h) = (self.intrinsics.width, self.intrinsics.height);
        out.width = w;
        out.height = h;
        out.data.resize(w as usize * h as usize * 2, 0);
        let o = camera.translation();
        let origin = [o.x, o.y, o.z];
        let r = [
            camera.rotate([1.0, 0.0, 0.0]),
            camera.rotate([0.0, 1.0, 0.0]),
            camera.rotate([0.0, 0.0, 1.0]),
        ];
        let mut spectators = std::mem::take(&mut self.spectators);
        spectators.place(venue, fx, !self.exhaustive);
        // The objects on the field with their screen rectangles.
        let mut objects = std::mem::take(&mut self.objects);
        objects.clear();
        let intr = &self.intrinsics;
        let exhaustive = self.exhaustive;
        let mut add = |shape: Shape, lo: [f64; 3], hi: [f64; 3]| {
            let rect = if exhaustive {
                Some([0, intr.width, 0, intr.height])
            } else {
                screen_rect(intr, camera, lo, hi)
            };
            if let Some([u0, u1, v0, v1]) = rect {
                objects.push(Object {
                    shape,
                    u0,
                    u1,
                    v0,
                    v1,
                });
            }
        };
        let r_post = dims::GOAL_POST_RADIUS;
        for (gx, gy) in GOAL_POSTS {
            add(
                Shape::Cylinder {
                    x: gx,
                    y: gy,
                    radius: r_post,
                    height: dims::GOAL_HEIGHT,
                    jersey: None,
                },
                [gx - r_post, gy - r_post, 0.0],
                [gx + r_post, gy + r_post, dims::GOAL_HEIGHT],
            );
        }
        for sign in [1.0f64, -1.0] {
            let x = sign * dims::GOAL_POST_X;
            add(
                Shape::Crossbar { x },
                [x - r_post, -dims::GOAL_POST_Y, dims::GOAL_HEIGHT - r_post],
                [x + r_post, dims::GOAL_POST_Y, dims::GOAL_HEIGHT + r_post],
            );
        }
        for b in bodies {
            match *b {
                SceneObject::Robot { x, y, colour, fallen } => {
                    let (radius, height) = if fallen {
                        (0.25, 0.2)
                    } else {
                        (NAO_RADIUS, NAO_HEIGHT)
                    };
                    add(
                        Shape::Cylinder {
                            x,
                            y,
                            radius,
                            height,
                            jersey: Some(if fallen { self.white } else { colour }),
                        },
                        [x - radius, y - radius, 0.0],
                        [x + radius, y + radius, height],
                    );
                }
                SceneObject::Ball { x, y } => add(
                    Shape::Ball { x, y },
                    [x - BALL_RADIUS, y - BALL_RADIUS, 0.0],
                    [x + BALL_RADIUS, y + BALL_RADIUS, 2.0 * BALL_RADIUS],
                ),
            }
        }
        self.open_floor = if self.exhaustive {
            None
        } else {
            open_floor(venue, origin)
        };
        let mut active = std::mem::take(&mut self.active);
        let mut colours = std::mem::take(&mut self.row_colours);
        colours.resize(w as usize, [0; 3]);
        let mut dists = std::mem::take(&mut self.row_dists);
        dists.resize(w as usize, 0.0);
        let mut row_noise = std::mem::take(&mut self.row_noise);
        row_noise.resize(w as usize, 0);
        let mut planes = std::mem::take(&mut self.planes);
        planes.clear();
        for (index, wall) in venue.walls.iter().enumerate() {
            let (ex, ey) = (wall.to[0] - wall.from[0], wall.to[1] - wall.from[1]);
            let inv_len2 = 1.0 / (ex * ex + ey * ey).max(1e-12);
            let (fx0, fy0) = (wall.from[0] - origin[0], wall.from[1] - origin[1]);
            let (tx0, ty0) = (wall.to[0] - origin[0], wall.to[1] - origin[1]);
            let num = -ey * fx0 + ex * fy0;
            // The normal towards the camera's side negated, so that a ray meets the
            // plane ahead exactly when `n · d > 0` (negation is exact).
            let sign = if num < 0.0 { -1.0 } else { 1.0 };
            planes.push(WallPlane {
                index,
                nx: sign * -ey,
                ny: sign * ex,
                num: sign * num,
                ex,
                ey,
                inv_len2,
                s_origin: (-fx0 * ex - fy0 * ey) * inv_len2,
                bottom: wall.bottom,
                top: wall.top,
                arc: Arc::of_segment([fx0, fy0], [tx0, ty0]),
            });
        }
        let mut row_planes = std::mem::take(&mut self.row_planes);
        let tone = Tone::new(fx);
        let mut noise = Noise::new(fx.noise_seed, tone.noise_q);
        let row_bytes = w as usize * 2;
        for (v, row) in out.data.chunks_exact_mut(row_bytes).enumerate() {
            active.clear();
            active.extend(
                objects
                    .iter()
                    .filter(|ob| (ob.v0..ob.v1).contains(&(v as u32)))
                    .copied(),
            );
            // The ray through (u, v) in the field frame: r0 + column(u)·r1 + row(v)·r2.
            let b = self.rows[v];
            let base = [
                r[0][0] + b * r[2][0],
                r[0][1] + b * r[2][1],
                r[0][2] + b * r[2][2],
            ];
            let rays = RowRays {
                origin,
                base,
                step: r[1],
            };
            // The walls that a ray of this row can meet: those whose directions
            // from the camera overlap the row's (both arcs of azimuth).
            row_planes.clear();
            let (first, last) = (rays.ray(self.columns[0]), rays.ray(self.columns[w as usize - 1]));
            let row_arc = Arc::of_segment([first[0], first[1]], [last[0], last[1]]);
            row_planes.extend(
                planes
                    .iter()
                    .filter(|p| match (row_arc, p.arc) {
                        (Some(a), Some(b)) => exhaustive || a.overlaps(b),
                        _ => true,
                    })
                    .copied(),
            );
            // What each ray meets behind the objects, and how far away: most end
            // on the open floor around the camera, where no wall can come first.
            // When both ends of the row meet the carpet well inside it and inside
            // the open floor, every ray between does (the points lie on a line
            // segment between them): a tight loop without those checks.
            let on_carpet = match self.open_floor {
                Some(open) if !self.exhaustive => {
                    let inner = [
                        open[0].max(FloorMap::INNER[0]),
                        open[1].max(FloorMap::INNER[1]),
                        open[2].min(FloorMap::INNER[2]),
                        open[3].min(FloorMap::INNER[3]),
                    ];
                    [first, last].iter().all(|d| {
                        let t = -origin[2] / d[2];
                        let (x, y) = (origin[0] + t * d[0], origin[1] + t * d[1]);
                        d[2] < -2e-9 && x > inner[0] && x < inner[2] && y > inner[1] && y < inner[3]
                    })
                }
                _ => false,
            };
            // A row whose rays all go up, in a hall without panorama or ceiling
            // image: the ceiling or a wall.
            let up = !self.exhaustive
                && venue.panorama.is_none()
                && venue.ceiling_texture.is_none()
                && first[2] > 2e-9
                && last[2] > 2e-9;
            // Each kind of row in a function of its own, so that its few values
            // stay in registers; each pixel's noise is drawn there, in pixel
            // order, its chain of shifts beside the casting.
            if up {
                let pixels = pixels(&self.columns, &mut colours, &mut dists, &mut row_noise);
                up_row(venue, &spectators, &row_planes, &rays, pixels, &mut noise);
            } else if on_carpet {
                carpet_row(
                    &rays,
                    self.floor_map,
                    [self.line, self.carpet],
                    &self.columns,
                    &mut colours,
                    &mut dists,
                    &mut row_noise,
                    &mut noise,
                );
            } else {
                let pixels = pixels(&self.columns, &mut colours, &mut dists, &mut row_noise);
                self.general_row(venue, &spectators, &row_planes, &rays, pixels, &mut noise);
            }
            // Then the objects, each over the columns of its screen rectangle.
            for ob in &active {
                for u in ob.u0 as usize..ob.u1 as usize {
                    if let Some((t, c)) =
                        self.object_hit(ob.shape, origin, rays.ray(self.columns[u]), dists[u])
                    {
                        dists[u] = t;
                        colours[u] = c;
                    }
                }
            }
            tone.write_row(&colours, &row_noise, row);
        }
        self.objects = objects;
        self.active = active;
        self.row_colours = colours;
        self.row_dists = dists;
        self.row_noise = row_noise;
        self.planes = planes;
        self.row_planes = row_planes;
        self.spectators = spectators;
        if fx.blur_px >= 1.0 {
            motion_blur(out, fx.blur_px);
        }
    }

    /// Any row: the open floor or what [`Self::background`] finds.
    #[inline(never)]
    #[allow(clippy::too_many_arguments)]
    fn general_row<'a>(
        &self,
        venue: &Venue,
        spectators: &Spectators,
        planes: &[WallPlane],
        rays: &RowRays,
        pixels: impl Iterator<Item = Pixel<'a>>,
        noise: &mut Noise,
    ) {
        let mut gen = *noise;
        let origin = rays.origin;
        for (((&a, colour), dist), n) in pixels {
            *n = gen.next();
            let d = rays.ray(a);
            let open = match self.open_floor {
                Some(rect) => self.open_floor_hit(venue, rect, origin, d),
                None => None,
            };
            (*colour, *dist) = open.unwrap_or_else(|| self.background(venue, spectators, planes, origin, d));
        }
        *noise = gen;
    }

    /// The floor's colour and distance along a ray that ends on the open floor.
    #[inline(always)]
    fn open_floor_hit(
        &self,
        venue: &Venue,
        [x0, y0, x1, y1]: [f64; 4],
        o: [f64; 3],
        d: [f64; 3],
    ) -> Option<([u8; 3], f64)> {
        if d[2] >= -1e-9 {
            return None;
        }
        let t = -o[2] / d[2];
        let (x, y) = (o[0] + t * d[0], o[1] + t * d[1]);
        (x > x0 && x < x1 && y > y0 && y < y1).then(|| (self.floor_colour(venue, x, y), t))
    }

    #[inline(always)]
    fn floor_colour(&self, venue: &Venue, x: f64, y: f64) -> [u8; 3] {
        match self.floor_map.get(x, y) {
            Floor::Line => self.line,
            Floor::Carpet => self.carpet,
            Floor::Beyond => venue.floor,
        }
    }

    /// The colour and distance of what a ray meets first of the floor, ceiling,
    /// panorama, walls and spectators (the objects on the field aside); the
    /// distance is infinite for a ray that meets nothing.
    #[allow(clippy::too_many_arguments)]
    fn background(
        &self,
        venue: &Venue,
        spectators: &Spectators,
        planes: &[WallPlane],
        o: [f64; 3],
        d: [f64; 3],
    ) -> ([u8; 3], f64) {
        let mut best = f64::INFINITY;
        let mut colour = venue.ceiling;
        // Ceiling and floor.
        if d[2] > 1e-9 {
            best = (venue.ceiling_height - o[2]) / d[2];
            if let Some(c) = &venue.ceiling_texture {
                let [x0, y0, x1, y1] = c.bounds;
                let x = o[0] + best * d[0];
                let y = o[1] + best * d[1];
                colour = c.texture.sample(
                    ((x - x0) / (x1 - x0)).clamp(0.0, 1.0),
                    ((y1 - y) / (y1 - y0)).clamp(0.0, 1.0),
                );
            }
        } else if d[2] < -1e-9 {
            best = -o[2] / d[2];
            let x = o[0] + best * d[0];
            let y = o[1] + best * d[1];
            colour = self.floor_colour(venue, x, y);
        }
        // The panorama, seen from inside: the far root of the ray and the cylinder.
        if let Some(p) = &venue.panorama {
            let a = d[0] * d[0] + d[1] * d[1];
            if a > 1e-12 {
                let b = o[0] * d[0] + o[1] * d[1];
                let c = o[0] * o[0] + o[1] * o[1] - p.radius * p.radius;
                let disc = b * b - a * c;
                if disc >= 0.0 {
                    let t = (-b + disc.sqrt()) / a;
                    let z = o[2] + t * d[2];
                    if t > 1e-6 && t < best && (p.bottom..=p.top).contains(&z) {
                        let az = (o[1] + t * d[1])
                            .atan2(o[0] + t * d[0])
                            .rem_euclid(std::f64::consts::TAU)
                            / std::f64::consts::TAU;
                        let u = if p.clockwise { 1.0 - az } else { az };
                        best = t;
                        colour = p.texture.sample(u, (p.top - z) / (p.top - p.bottom));
                    }
                }
            }
        }
        // Walls: the nearest hit, its colour looked up once.
        let (nearest, hit) = nearest_wall(planes, o, d, best);
        best = nearest;
        if let Some((index, s, z)) = hit {
            colour = wall_colour(venue, spectators, index, s, z);
        }
        (colour, best)
    }

    /// Where a ray meets an object nearer than `best`, and the colour there.
    #[inline(always)]
    fn object_hit(&self, shape: Shape, o: [f64; 3], d: [f64; 3], best: f64) -> Option<(f64, [u8; 3])> {
        match shape {
            Shape::Cylinder {
                x,
                y,
                radius,
                height,
                jersey,
            } => {
                let t = cylinder_hit(o, d, x, y, radius, height).filter(|&t| t < best)?;
                let z = o[2] + t * d[2];
                let colour = match jersey {
                    None => self.white,
                    Some(c) if (0.25..0.45).contains(&z) => c,
                    Some(_) if z < 0.08 => self.grey,
                    Some(_) => self.white,
                };
                Some((t, colour))
            }
            Shape::Crossbar { x } => {
                if d[0].abs() <= 1e-9 {
                    return None;
                }
                let t = (x - o[0]) / d[0];
                if !(t > 0.0 && t < best) {
                    return None;
                }
                let y = o[1] + t * d[1];
                let z = o[2] + t * d[2];
                (y.abs() <= dims::GOAL_POST_Y && (z - dims::GOAL_HEIGHT).abs() <= dims::GOAL_POST_RADIUS)
                    .then_some((t, self.white))
            }
            Shape::Ball { x, y } => {
                let t = sphere_hit(o, d, [x, y, BALL_RADIUS], BALL_RADIUS).filter(|&t| t < best)?;
                let z = o[2] + t * d[2];
                let colour = if (z * 40.0).sin() > 0.6 {
                    self.grey
                } else {
                    self.white
                };
                Some((t, colour))
            }
        }
    }
}

/// The image disturbances of one frame as lookup tables: gain on Y, and gain and
/// white balance on a pixel pair's summed Cb or Cr (fixed point, 8 fractional
/// bits); noise added to Y before rounding.
struct Tone {
    /// `Y · gain + ½`, in 1/256 levels.
    y: [i64; 256],
    /// The pair's chroma from the sum of its two pixels' Cb (or Cr).
    cb: [u8; 511],
    cr: [u8; 511],
    /// Half the width of the uniform noise, in 1/256 levels: √3 σ.
    noise_q: i64,
}

impl Tone {
    fn new(fx: &Effects) -> Self {
        let q8 = |v: f64| (v * 256.0).round() as i64;
        let gain_q = q8(fx.gain);
        let chroma_q = q8(fx.gain.sqrt());
        let chroma = |sum: i64, shift: i64| {
            (((sum - 256) * chroma_q / 2 + shift + (128 << 8) + 128) >> 8).clamp(0, 255) as u8
        };
        let (wb_cb, wb_cr) = (q8(fx.white_balance[0]), q8(fx.white_balance[1]));
        Self {
            y: std::array::from_fn(|c| c as i64 * gain_q + 128),
            cb: std::array::from_fn(|sum| chroma(sum as i64, wb_cb)),
            cr: std::array::from_fn(|sum| chroma(sum as i64, wb_cr)),
            noise_q: q8(fx.noise.max(0.0) * 3.0f64.sqrt()),
        }
    }

    /// One image row in YUYV from its pixels' colours.
    #[inline(always)]
    fn write_row(&self, colours: &[[u8; 3]], noise: &[i64], row: &mut [u8]) {
        for ((pair, n), out) in colours
            .chunks_exact(2)
            .zip(noise.chunks_exact(2))
            .zip(row.chunks_exact_mut(4))
        {
            let (a, b) = (pair[0], pair[1]);
            let ya = self.y[usize::from(a[0])] + n[0];
            let yb = self.y[usize::from(b[0])] + n[1];
            out[0] = (ya >> 8).clamp(0, 255) as u8;
            out[1] = self.cb[usize::from(a[1]) + usize::from(b[1])];
            out[2] = (yb >> 8).clamp(0, 255) as u8;
            out[3] = self.cr[usize::from(a[2]) + usize::from(b[2])];
        }
    }
}

/// The rays of an image row: `base + a · step` for a column's parameter `a`,
/// from `origin`.
struct RowRays {
    origin: [f64; 3],
    base: [f64; 3],
    step: [f64; 3],
}

impl RowRays {
    #[inline(always)]
    fn ray(&self, a: f64) -> [f64; 3] {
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
fn up_row<'a>(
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
fn carpet_row(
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
const CARPET_SPAN: usize = 32;

/// A pixel of a row: its ray's column parameter, colour, distance and noise.
type Pixel<'a> = (((&'a f64, &'a mut [u8; 3]), &'a mut f64), &'a mut i64);

/// Each pixel of a row.
#[inline(always)]
fn pixels<'a>(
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
struct Noise {
    state: u64,
    half: i64,
}

impl Noise {
    fn new(seed: u64, half: i64) -> Self {
        Self {
            state: seed.wrapping_mul(0x9E37_79B9_7F4A_7C15) | 1,
            half,
        }
    }

    #[inline(always)]
    fn next(&mut self) -> i64 {
        let half = self.half;
        let n = &mut self.state;
        *n ^= *n << 13;
        *n ^= *n >> 7;
        *n ^= *n << 17;
        let q = (*n >> 40) as i64 - (1 << 23);
        (q * half) >> 23
    }
}

/// The largest rectangle around the centre spot (shrunk in steps of 2 %) that no
/// wall crosses and that lies inside the panorama, if it holds the camera: the
/// segment from the camera to a floor point in it then meets no wall.
fn open_floor(venue: &Venue, camera: [f64; 3]) -> Option<[f64; 4]> {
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
fn segment_meets_rect(a: [f64; 2], b: [f64; 2], r: [f64; 4]) -> bool {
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
struct WallPlane {
    /// Index in [`Venue::walls`].
    index: usize,
    /// The directions (azimuths) in which the camera sees the wall; `None`: any.
    arc: Option<Arc>,
    nx: f64,
    ny: f64,
    num: f64,
    ex: f64,
    ey: f64,
    inv_len2: f64,
    s_origin: f64,
    bottom: f64,
    top: f64,
}

impl WallPlane {
    /// Where a ray meets the wall nearer than `best` (and beyond 1e-6): the
    /// distance, the position along the wall and the height.
    #[inline(always)]
    fn hit(&self, o: [f64; 3], d: [f64; 3], best: f64) -> Option<(f64, f64, f64)> {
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
fn nearest_wall(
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
fn wall_colour(venue: &Venue, spectators: &Spectators, index: usize, s: f64, z: f64) -> [u8; 3] {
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

/// An arc of directions in the horizontal plane: from azimuth `start`
/// counter-clockwise through `width` (below π).
#[derive(Clone, Copy, Debug, PartialEq)]
struct Arc {
    start: f64,
    width: f64,
}

impl Arc {
    /// Slack for rounding, radians: far more than the error of any azimuth here,
    /// far less than a pixel.
    const MARGIN: f64 = 1e-6;

    /// The directions from the origin to the points of the segment `a`–`b`;
    /// `None` when the segment passes (almost) through the origin, so that it
    /// can lie in any direction.
    fn of_segment(a: [f64; 2], b: [f64; 2]) -> Option<Self> {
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
    fn overlaps(self, other: Self) -> bool {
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
fn wrap(d: f64) -> f64 {
    if d < 0.0 {
        d + std::f64::consts::TAU
    } else {
        d
    }
}

/// What an object on the field is, for the ray caster.
#[derive(Clone, Copy, Debug)]
enum Shape {
    /// An upright cylinder on the floor; white, or a robot with a jersey band.
    Cylinder {
        x: f64,
        y: f64,
        radius: f64,
        height: f64,
        jersey: Option<[u8; 3]>,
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
struct Object {
    shape: Shape,
    u0: u32,
    u1: u32,
    v0: u32,
    v1: u32,
}

/// The image rectangle of an axis-aligned box `[lo, hi]`, conservatively: the
/// bounding box of the projection of its part that a pixel's ray can meet, `None`
/// when no pixel's ray can meet it, the whole image when the camera is in it.
///
/// A ray meets the box no nearer than the box's distance `d` from the camera, so
/// at a depth (camera x) of at least `d / k`, where `k` is the length of the
/// longest pixel ray `(1, a, b)`: the box is clipped to that depth, and the rays of
/// pixels outside the rectangle cannot meet what is left of it.
fn screen_rect(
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

/// Blurs every row horizontally with a box of `length` pixels (a camera panning
/// while its shutter is open): each pixel's Y becomes the mean over the box
/// `[x − k/2, x − k/2 + k)` clipped to the row, and, from four pixels on, Cb and Cr
/// over `k/2` pixel pairs likewise. Prefix sums: linear in the image size.
pub fn motion_blur(img: &mut YuyvBuffer, length: f64) {
    let k = (length.round() as usize).max(1);
    if k < 2 {
        return;
    }
    let w = img.width as usize;
    if k == 2 {
        // The common case (a head turning at 1 rad/s, 8 ms exposure at 320x240):
        // the mean of each pixel's Y and its left neighbour's.
        for line in img.data.chunks_exact_mut(w * 2) {
            let mut prev = line[0];
            for px in line.chunks_exact_mut(2) {
                let y = px[0];
                px[0] = ((u16::from(prev) + u16::from(y)) / 2) as u8;
                prev = y;
            }
        }
        return;
    }
    let inv: Vec<u32> = (0..=k)
        .map(|n| if n == 0 { 0 } else { (1 << 16) / n as u32 + 1 })
        .collect();
    let mut values = vec![0u32; w];
    let mut prefix = vec![0u32; w + 1];
    let mut box_mean = |values: &[u32], out: &mut [u32], k: usize| {
        let n = values.len();
        let mut acc = 0;
        prefix[0] = 0;
        for (p, v) in prefix[1..=n].iter_mut().zip(values) {
            acc += v;
            *p = acc;
        }
        let half = k / 2;
        for (x, o) in out.iter_mut().enumerate() {
            let (a, b) = (x.saturating_sub(half), (x + k - half).min(n));
            *o = ((prefix[b] - prefix[a]) * inv[b - a]) >> 16;
        }
    };
    let mut means = vec![0u32; w];
    let kp = k / 2;
    for line in img.data.chunks_exact_mut(w * 2) {
        for (v, px) in values.iter_mut().zip(line.chunks_exact(2)) {
            *v = u32::from(px[0]);
        }
        box_mean(&values, &mut means, k);
        for (px, m) in line.chunks_exact_mut(2).zip(&means) {
            px[0] = *m as u8;
        }
        if kp >= 2 {
            for off in [1, 3] {
                for (v, quad) in values.iter_mut().zip(line.chunks_exact(4)) {
                    *v = u32::from(quad[off]);
                }
                box_mean(&values[..w / 2], &mut means[..w / 2], kp);
                for (quad, m) in line.chunks_exact_mut(4).zip(&means[..w / 2]) {
                    quad[off] = *m as u8;
                }
            }
        }
    }
}

/// Nearest hit of a ray with an upright cylinder standing on the floor.
fn cylinder_hit(o: [f64; 3], d: [f64; 3], cx: f64, cy: f64, radius: f64, height: f64) -> Option<f64> {
    let (ox, oy) = (o[0] - cx, o[1] - cy);
    let a = d[0] * d[0] + d[1] * d[1];
    if a < 1e-12 {
        return None;
    }
    let b = ox * d[0] + oy * d[1];
    let c = ox * ox + oy * oy - radius * radius;
    let disc = b * b - a * c;
    if disc < 0.0 {
        return None;
    }
    let t = (-b - disc.sqrt()) / a;
    if t <= 1e-6 {
        return None;
    }
    let z = o[2] + t * d[2];
    (0.0..=height).contains(&z).then_some(t)
}

fn sphere_hit(o: [f64; 3], d: [f64; 3], c: [f64; 3], r: f64) -> Option<f64> {
    let oc = [o[0] - c[0], o[1] - c[1], o[2] - c[2]];
    let a = d[0] * d[0] + d[1] * d[1] + d[2] * d[2];
    let b = oc[0] * d[0] + oc[1] * d[1] + oc[2] * d[2];
    let cc = oc[0] * oc[0] + oc[1] * oc[1] + oc[2] * oc[2] - r * r;
    let disc = b * b - a * cc;
    if disc < 0.0 {
        return None;
    }
    let t = (-b - disc.sqrt()) / a;
    (t > 1e-6).then_some(t)
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;
    use robot_agent::camera::{camera_pose, CameraParams, HeadAngles, TorsoTilt};
    use robot_agent::frames::RobotPose;

    fn render(pose: RobotPose, head: HeadAngles, bodies: &[SceneObject]) -> YuyvBuffer {
        let params = CameraParams::default();
        let mut r = Renderer::new(Intrinsics::from_params(&params).scaled_to(160, 120));
        let cam = camera_pose(&pose, head, TorsoTilt::default(), &params);
        let mut out = YuyvBuffer::filled(2, 2, [0, 0, 0]).unwrap();
        r.render(&Venue::procedural(1), &cam, bodies, &Effects::default(), &mut out);
        out
    }

    #[test]
    fn looking_down_at_the_centre_spot_shows_carpet_and_the_centre_circle() {
        let img = render(
            RobotPose::new(-1.5, 0.0, 0.0),
            HeadAngles { yaw: 0.0, pitch: 0.5 },
            &[],
        );
        let carpet = rgb_to_ycbcr_u8([40, 120, 50]);
        let line = rgb_to_ycbcr_u8([235, 240, 235]);
        let v = img.view();
        let mut n_carpet = 0;
        let mut n_line = 0;
        for y in 0..120 {
            for x in 0..160 {
                let p = v.pixel(x, y);
                n_carpet += usize::from(p[0] == carpet[0]);
                n_line += usize::from(p[0] == line[0]);
            }
        }
        assert!(n_carpet > 160 * 120 / 2, "{n_carpet}");
        assert!(n_line > 50, "{n_line}");
    }

    #[test]
    fn camera_noise_has_its_standard_deviation_and_no_correlation_between_neighbours() {
        let params = CameraParams::default();
        let mut r = Renderer::new(Intrinsics::from_params(&params).scaled_to(160, 120));
        let pose = RobotPose::new(-3.0, -2.0, 0.5);
        let cam = camera_pose(
            &pose,
            HeadAngles { yaw: 0.0, pitch: 0.1 },
            TorsoTilt::default(),
            &params,
        );
        let venue = Venue::procedural(1);
        let mut image = |noise: f64, noise_seed: u64| {
            let mut out = YuyvBuffer::filled(2, 2, [0, 0, 0]).expect("an image");
            let fx = Effects {
                noise,
                noise_seed,
                ..Effects::default()
            };
            r.render(&venue, &cam, &[], &fx, &mut out);
            out
        };
        let clean = image(0.0, 7);
        let noisy = image(3.0, 7);
        // Differences in Y where the clean image is far from the ends of the range.
        let (w, h) = (160usize, 120usize);
        let diff = |x: usize, y: usize| -> Option<f64> {
            let c = clean.view().pixel(x as u32, y as u32)[0];
            (12..=243)
                .contains(&c)
                .then(|| f64::from(noisy.view().pixel(x as u32, y as u32)[0]) - f64::from(c))
        };
        let all: Vec<f64> = (0..h)
            .flat_map(|y| (0..w).map(move |x| (x, y)))
            .filter_map(|(x, y)| diff(x, y))
            .collect();
        assert!(all.len() > w * h / 2, "{} pixels", all.len());
        let n = all.len() as f64;
        let mean = all.iter().sum::<f64>() / n;
        let var = all.iter().map(|d| (d - mean).powi(2)).sum::<f64>() / n;
        assert!(mean.abs() < 0.6, "mean {mean}");
        assert!(
            (var.sqrt() - 3.0).abs() < 0.3,
            "standard deviation {}",
            var.sqrt()
        );
        // Neighbours along a row (the two pixels of a YUYV pair too) and down a
        // column are independent.
        let correlation = |dx: usize, dy: usize| {
            let pairs: Vec<(f64, f64)> = (0..h - dy)
                .flat_map(|y| (0..w - dx).map(move |x| (x, y)))
                .filter_map(|(x, y)| Some((diff(x, y)? - mean, diff(x + dx, y + dy)? - mean)))
                .collect();
            pairs.iter().map(|(a, b)| a * b).sum::<f64>() / (pairs.len() as f64 * var)
        };
        for (dx, dy) in [(1, 0), (2, 0), (0, 1)] {
            let c = correlation(dx, dy);
            assert!(c.abs() < 0.05, "correlation {c} at ({dx}, {dy})");
        }
        // Another seed, other noise.
        let other = image(3.0, 8);
        assert_ne!(other.data, noisy.data);
    }

    #[test]
    fn a_robot_in_front_of_the_camera_hides_the_background() {
        let pose = RobotPose::new(0.0, 0.0, 0.0);
        let head = HeadAngles { yaw: 0.0, pitch: 0.0 };
        let free = render(pose, head, &[]);
        let red = rgb_to_ycbcr_u8([200, 30, 30]);
        let blocked = render(
            pose,
            head,
            &[SceneObject::Robot {
                x: 1.0,
                y: 0.0,
                colour: red,
                fallen: false,
            }],
        );
        // The jersey is at 0.25..0.45 m, below the camera at 0.5 m: below the centre.
        let p = blocked.view().pixel(80, 70);
        assert_eq!(p, red);
        assert_ne!(free.view().pixel(80, 70), red);
    }

    #[test]
    fn walking_spectators_change_the_view_of_a_wall_over_time() {
        let params = CameraParams::default();
        let mut r = Renderer::new(Intrinsics::from_params(&params).scaled_to(160, 120));
        let venue = Venue::procedural(1);
        let cam = camera_pose(
            &RobotPose::new(0.0, 0.0, 0.0),
            HeadAngles {
                yaw: 0.0,
                pitch: -0.2,
            },
            TorsoTilt::default(),
            &params,
        );
        let mut shot = |spectators: f64, time: f64| {
            let mut out = YuyvBuffer::filled(2, 2, [0, 0, 0]).unwrap();
            let fx = Effects {
                spectators,
                time,
                ..Effects::default()
            };
            r.render(&venue, &cam, &[], &fx, &mut out);
            out
        };
        assert_eq!(shot(0.0, 0.0), shot(0.0, 17.0), "no spectators: a still hall");
        let mut changed = false;
        for t in [5.0, 10.0, 15.0, 20.0, 25.0] {
            changed |= shot(1.0, 0.0) != shot(1.0, t);
        }
        assert!(changed, "the spectators never moved in view");
    }

    #[test]
    fn the_open_floor_lies_inside_the_hall_and_no_wall_crosses_it() {
        let venue = Venue::procedural(1);
        let r = open_floor(&venue, [0.0, 0.0, 0.5]).expect("the centre is open");
        assert!(r[2] > 8.0 && r[2] < 9.0 && r[3] > 6.0 && r[3] < 7.0, "{r:?}");
        for w in &venue.walls {
            assert!(!segment_meets_rect(w.from, w.to, r));
        }
        assert!(segment_meets_rect([-10.0, 0.0], [10.0, 0.0], r));
        assert!(!segment_meets_rect([-10.0, 8.0], [10.0, 8.0], r));
        // A camera outside every wall gets no shortcut.
        assert_eq!(open_floor(&venue, [20.0, 0.0, 0.5]), None);
    }

    /// A scene for the shortcut tests: a camera anywhere in the hall (also off
    /// the field, low, looking up or down), robots standing or lying near it
    /// (also overlapping it), the ball, spectators, lighting, noise and motion
    /// blur.
    fn scene() -> impl Strategy<Value = (RobotPose, HeadAngles, Vec<SceneObject>, Effects)> {
        let body = (-1.5f64..1.5, -1.5f64..1.5, any::<bool>(), 0u8..3)
            .prop_map(|(dx, dy, fallen, kind)| (dx, dy, fallen, kind));
        (
            (-8.5f64..8.5, -6.5f64..6.5, -3.2f64..3.2),
            (-2.0f64..2.0, -0.6f64..0.7),
            proptest::collection::vec(body, 0..6),
            (
                0.7f64..1.3,
                -10.0f64..10.0,
                0.0f64..3.0,
                any::<u64>(),
                0.0f64..1.0,
                0.0f64..60.0,
            ),
            prop_oneof![Just(0.0), 1.0f64..4.0],
        )
            .prop_map(
                |(
                    (x, y, theta),
                    (yaw, pitch),
                    bodies,
                    (gain, wb, noise, seed, spectators, time),
                    blur_px,
                )| {
                    let bodies = bodies
                        .into_iter()
                        .map(|(dx, dy, fallen, kind)| match kind {
                            0 => SceneObject::Ball { x: x + dx, y: y + dy },
                            _ => SceneObject::Robot {
                                x: x + dx,
                                y: y + dy,
                                colour: rgb_to_ycbcr_u8([200, 30, 30]),
                                fallen,
                            },
                        })
                        .collect();
                    let fx = Effects {
                        gain,
                        white_balance: [wb, -wb],
                        noise,
                        noise_seed: seed,
                        spectators,
                        time,
                        blur_px,
                    };
                    (RobotPose::new(x, y, theta), HeadAngles { yaw, pitch }, bodies, fx)
                },
            )
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(64))]

        /// The open floor, the walls culled by direction, the spectators' index
        /// and the objects' screen rectangles only save work: every pixel is the
        /// same as when every ray tests everything.
        #[test]
        fn the_shortcuts_change_no_pixel((pose, head, bodies, fx) in scene(), seed in 1u64..4) {
            let params = CameraParams::default();
            let venue = Venue::procedural(seed);
            let mut r = Renderer::new(Intrinsics::from_params(&params).scaled_to(64, 48));
            let cam = camera_pose(&pose, head, TorsoTilt::default(), &params);
            let mut fast = YuyvBuffer::filled(2, 2, [0, 0, 0]).unwrap();
            r.render(&venue, &cam, &bodies, &fx, &mut fast);
            let mut slow = fast.clone();
            r.exhaustive = true;
            r.render(&venue, &cam, &bodies, &fx, &mut slow);
            prop_assert!(fast == slow, "{pose:?} {head:?} {bodies:?}");
        }
    }

    #[test]
    fn the_shortcuts_change_no_pixel_of_a_game_like_view() {
        // A robot beside a goal, the crossbar reaching behind the camera, the
        // other goal far away, a robot close in front: the cases the screen
        // rectangles once gave up on (the whole image).
        let params = CameraParams::default();
        let venue = Venue::procedural(1);
        let mut r = Renderer::new(Intrinsics::from_params(&params).scaled_to(160, 120));
        let bodies = [
            SceneObject::Robot {
                x: 4.0,
                y: 0.4,
                colour: rgb_to_ycbcr_u8([30, 30, 200]),
                fallen: false,
            },
            SceneObject::Ball { x: 3.7, y: -0.2 },
        ];
        for yaw in [-1.6, -0.8, 0.0, 0.8, 1.6] {
            let cam = camera_pose(
                &RobotPose::new(4.4, 0.0, 1.2),
                HeadAngles { yaw, pitch: 0.1 },
                TorsoTilt::default(),
                &params,
            );
            let mut fast = YuyvBuffer::filled(2, 2, [0, 0, 0]).unwrap();
            r.render(&venue, &cam, &bodies, &Effects::default(), &mut fast);
            let mut slow = fast.clone();
            r.exhaustive = true;
            r.render(&venue, &cam, &bodies, &Effects::default(), &mut slow);
            r.exhaustive = false;
            assert_eq!(fast, slow, "yaw {yaw}");
        }
    }

    #[test]
    fn a_box_behind_the_camera_has_no_screen_rectangle_and_one_around_it_the_whole_image() {
        let params = CameraParams::default();
        let intr = Intrinsics::from_params(&params).scaled_to(64, 48);
        let cam = camera_pose(
            &RobotPose::new(0.0, 0.0, 0.0),
            HeadAngles { yaw: 0.0, pitch: 0.0 },
            TorsoTilt::default(),
            &params,
        );
        assert_eq!(
            screen_rect(&intr, &cam, [-2.0, -0.1, 0.0], [-1.0, 0.1, 0.5]),
            None
        );
        assert_eq!(
            screen_rect(&intr, &cam, [-1.0, -1.0, 0.0], [1.0, 1.0, 1.0]),
            Some([0, 64, 0, 48])
        );
        // A post beside the camera, reaching behind it: a part of the image.
        let [u0, u1, v0, v1] = screen_rect(&intr, &cam, [-0.5, 0.3, 0.0], [1.0, 0.4, 0.9]).expect("in view");
        assert!(u1 - u0 < 64 && v1 > v0, "{:?}", [u0, u1, v0, v1]);
    }

    #[test]
    fn motion_blur_over_two_pixels_averages_each_pixel_with_its_left_neighbour() {
        let mut img = YuyvBuffer::filled(8, 1, [100, 128, 128]).unwrap();
        img.set_pixel(4, 0, [200, 128, 128]);
        motion_blur(&mut img, 2.0);
        let y: Vec<u8> = (0..8).map(|u| img.view().pixel(u, 0)[0]).collect();
        assert_eq!(y, [100, 100, 100, 100, 150, 150, 100, 100]);
    }

    #[test]
    fn motion_blur_keeps_flat_regions_and_smears_edges() {
        let mut img = YuyvBuffer::filled(16, 2, [100, 128, 128]).unwrap();
        for x in 8..16 {
            img.set_pixel(x, 0, [200, 128, 128]);
            img.set_pixel(x, 1, [200, 128, 128]);
        }
        motion_blur(&mut img, 4.0);
        let v = img.view();
        assert_eq!(v.pixel(1, 0)[0], 100);
        assert_eq!(v.pixel(14, 1)[0], 200);
        let edge = v.pixel(8, 0)[0];
        assert!(edge > 100 && edge < 200, "{edge}");
    }

    #[test]
    fn the_mirrored_pose_sees_the_same_field_but_another_room() {
        let pose = RobotPose::new(2.0, 1.0, 2.8);
        let head = HeadAngles {
            yaw: 0.0,
            pitch: 0.35,
        };
        let a = render(pose, head, &[]);
        let b = render(pose.mirrored(), head, &[]);
        // Rows that see only the floor are identical; the upper rows differ.
        let row = |img: &YuyvBuffer, v: u32| img.view().row(v).to_vec();
        assert_eq!(row(&a, 119), row(&b, 119));
        assert!((0..20).any(|v| row(&a, v) != row(&b, v)));
    }
}

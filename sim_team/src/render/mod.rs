//! A ray caster that renders a robot's top-camera image in YUYV, with the same
//! camera model as `robot_agent`.

use robot_agent::camera::Intrinsics;
use robot_agent::frames::{CameraToField, Field, Point3};
use robot_agent::yuyv::{rgb_to_ycbcr_u8, YuyvBuffer};

use crate::field::{dims, Floor, FloorMap, GOAL_POSTS};
use crate::venue::Venue;

mod blur;
mod hits;
mod objects;
mod rows;
mod spectators;
mod tone;
mod walls;

pub use blur::motion_blur;
use hits::*;
use objects::*;
use rows::*;
use spectators::*;
use tone::*;
use walls::*;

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
    /// A person beside the field (a cylinder 1.75 m high in shirt, trousers
    /// and skin), in YCbCr.
    Person {
        x: f64,
        y: f64,
        shirt: [u8; 3],
        trousers: [u8; 3],
    },
    /// A goal post of another field.
    Post {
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
/// Size of a person beside the field.
pub const PERSON_RADIUS: f64 = 0.22;
pub const PERSON_HEIGHT: f64 = 1.75;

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
    skin: [u8; 3],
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
            skin: rgb_to_ycbcr_u8([200, 160, 130]),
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
                SceneObject::Person {
                    x,
                    y,
                    shirt,
                    trousers,
                } => add(
                    Shape::Person {
                        x,
                        y,
                        shirt,
                        trousers,
                    },
                    [x - PERSON_RADIUS, y - PERSON_RADIUS, 0.0],
                    [x + PERSON_RADIUS, y + PERSON_RADIUS, PERSON_HEIGHT],
                ),
                SceneObject::Post { x, y } => add(
                    Shape::Cylinder {
                        x,
                        y,
                        radius: r_post,
                        height: dims::GOAL_HEIGHT,
                        jersey: None,
                    },
                    [x - r_post, y - r_post, 0.0],
                    [x + r_post, y + r_post, dims::GOAL_HEIGHT],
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
        let floor = match self.floor_map.get(x, y) {
            Floor::Beyond => venue
                .neighbour_fields
                .iter()
                .map(|c| self.floor_map.get(x - c[0], y - c[1]))
                .find(|f| *f != Floor::Beyond)
                .unwrap_or(Floor::Beyond),
            f => f,
        };
        match floor {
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
            Shape::Person {
                x,
                y,
                shirt,
                trousers,
            } => {
                let t = cylinder_hit(o, d, x, y, PERSON_RADIUS, PERSON_HEIGHT).filter(|&t| t < best)?;
                let z = o[2] + t * d[2];
                let colour = if z < 0.85 {
                    trousers
                } else if z < 1.5 {
                    shirt
                } else {
                    self.skin
                };
                Some((t, colour))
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

#[cfg(test)]
mod tests;

//! A ray caster that renders a robot's top-camera image in YUYV, with the same
//! camera model as `robot_agent`.

use robot_agent::camera::Intrinsics;
use robot_agent::frames::CameraToField;
use robot_agent::image::{rgb_to_ycbcr_u8, YuyvBuffer};

use crate::field::{dims, floor_at, Floor, GOAL_POSTS};
use crate::venue::Venue;

/// Something standing on the field: a robot (an upright cylinder, or a low one
/// lying down) or the ball.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Body {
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

const NAO_RADIUS: f64 = 0.14;
const NAO_HEIGHT: f64 = 0.57;
const BALL_RADIUS: f64 = 0.05;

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

/// Renders images; holds the camera rays of one resolution.
#[derive(Clone, Debug)]
pub struct Renderer {
    intrinsics: Intrinsics,
    /// Scratch: the spectators of the frame being rendered.
    figures: Vec<FigureAt>,
    rays: Vec<[f64; 3]>,
    carpet: [u8; 3],
    line: [u8; 3],
    white: [u8; 3],
    grey: [u8; 3],
}

impl Renderer {
    pub fn new(intrinsics: Intrinsics) -> Self {
        let mut rays = Vec::with_capacity(intrinsics.width as usize * intrinsics.height as usize);
        for v in 0..intrinsics.height {
            for u in 0..intrinsics.width {
                rays.push(intrinsics.ray(f64::from(u) + 0.5, f64::from(v) + 0.5));
            }
        }
        Self {
            intrinsics,
            figures: Vec::new(),
            rays,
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
        bodies: &[Body],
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
        let mut figures = std::mem::take(&mut self.figures);
        figures.clear();
        let present = (fx.spectators.clamp(0.0, 1.0) * venue.figures.len() as f64).round() as usize;
        for f in venue.figures.iter().take(present) {
            let (s0, s1) = f.span_at(fx.time);
            figures.push(FigureAt {
                wall: f.wall,
                s0,
                s1,
                bottom: f.bottom,
                top: f.top,
                colour: f.colour,
            });
        }
        let mut noise = fx.noise_seed.wrapping_mul(0x9E37_79B9_7F4A_7C15) | 1;
        for (pair, chunk) in out.data.chunks_exact_mut(4).enumerate() {
            let mut ys = [0u8; 2];
            let mut cb = 0.0;
            let mut cr = 0.0;
            for k in 0..2 {
                let ray = self.rays[pair * 2 + k];
                let d = [
                    r[0][0] * ray[0] + r[1][0] * ray[1] + r[2][0] * ray[2],
                    r[0][1] * ray[0] + r[1][1] * ray[1] + r[2][1] * ray[2],
                    r[0][2] * ray[0] + r[1][2] * ray[1] + r[2][2] * ray[2],
                ];
                let c = self.trace(venue, &figures, origin, d, bodies);
                let mut y = f64::from(c[0]) * fx.gain;
                if fx.noise > 0.0 {
                    // xorshift: cheap, seeded, reproducible.
                    noise ^= noise << 13;
                    noise ^= noise >> 7;
                    noise ^= noise << 17;
                    let u = (noise >> 11) as f64 / (1u64 << 53) as f64;
                    y += fx.noise * 3.4641 * (u - 0.5);
                }
                ys[k] = y.round().clamp(0.0, 255.0) as u8;
                cb += f64::from(c[1]);
                cr += f64::from(c[2]);
            }
            let cb = (cb / 2.0 - 128.0) * fx.gain.sqrt() + 128.0 + fx.white_balance[0];
            let cr = (cr / 2.0 - 128.0) * fx.gain.sqrt() + 128.0 + fx.white_balance[1];
            chunk[0] = ys[0];
            chunk[1] = cb.round().clamp(0.0, 255.0) as u8;
            chunk[2] = ys[1];
            chunk[3] = cr.round().clamp(0.0, 255.0) as u8;
        }
        self.figures = figures;
        if fx.blur_px >= 1.0 {
            motion_blur(out, fx.blur_px);
        }
    }

    /// The colour seen along one ray.
    fn trace(
        &self,
        venue: &Venue,
        figures: &[FigureAt],
        o: [f64; 3],
        d: [f64; 3],
        bodies: &[Body],
    ) -> [u8; 3] {
        let mut best = f64::INFINITY;
        let mut colour = venue.ceiling;
        // Ceiling and floor.
        if d[2] > 1e-9 {
            best = (venue.ceiling_height - o[2]) / d[2];
        } else if d[2] < -1e-9 {
            best = -o[2] / d[2];
            let x = o[0] + best * d[0];
            let y = o[1] + best * d[1];
            colour = match floor_at(x, y) {
                Floor::Line => self.line,
                Floor::Carpet => self.carpet,
                Floor::Beyond => venue.floor,
            };
        }
        // Walls.
        for (index, wall) in venue.walls.iter().enumerate() {
            let ex = wall.to[0] - wall.from[0];
            let ey = wall.to[1] - wall.from[1];
            // Normal of the wall's vertical plane.
            let (nx, ny) = (-ey, ex);
            let denom = nx * d[0] + ny * d[1];
            if denom.abs() < 1e-12 {
                continue;
            }
            let t = (nx * (wall.from[0] - o[0]) + ny * (wall.from[1] - o[1])) / denom;
            if t <= 1e-6 || t >= best {
                continue;
            }
            let px = o[0] + t * d[0];
            let py = o[1] + t * d[1];
            let z = o[2] + t * d[2];
            let len2 = ex * ex + ey * ey;
            let s = ((px - wall.from[0]) * ex + (py - wall.from[1]) * ey) / len2;
            if !(0.0..=1.0).contains(&s) || z < wall.bottom || z > wall.top {
                continue;
            }
            best = t;
            colour = figures
                .iter()
                .find(|f| f.wall == index && (f.s0..f.s1).contains(&s) && (f.bottom..f.top).contains(&z))
                .map_or_else(
                    || wall.texture.sample(s, (wall.top - z) / (wall.top - wall.bottom)),
                    |f| {
                        // A head above the clothes.
                        if z > f.top - 0.25 {
                            [150, 110, 150]
                        } else {
                            f.colour
                        }
                    },
                );
        }
        // Goal posts and crossbars.
        for (gx, gy) in GOAL_POSTS {
            if let Some(t) = cylinder_hit(o, d, gx, gy, dims::GOAL_POST_RADIUS, dims::GOAL_HEIGHT) {
                if t < best {
                    best = t;
                    colour = self.white;
                }
            }
        }
        for sign in [1.0f64, -1.0] {
            // The crossbar as a thin box along y at the goal's height.
            let x = sign * dims::GOAL_POST_X;
            if d[0].abs() > 1e-9 {
                let t = (x - o[0]) / d[0];
                if t > 0.0 && t < best {
                    let y = o[1] + t * d[1];
                    let z = o[2] + t * d[2];
                    if y.abs() <= dims::GOAL_POST_Y && (z - dims::GOAL_HEIGHT).abs() <= dims::GOAL_POST_RADIUS
                    {
                        best = t;
                        colour = self.white;
                    }
                }
            }
        }
        for b in bodies {
            match *b {
                Body::Robot {
                    x,
                    y,
                    colour: c,
                    fallen,
                } => {
                    let height = if fallen { 0.2 } else { NAO_HEIGHT };
                    let radius = if fallen { 0.25 } else { NAO_RADIUS };
                    if let Some(t) = cylinder_hit(o, d, x, y, radius, height) {
                        if t < best {
                            best = t;
                            let z = o[2] + t * d[2];
                            colour = if !fallen && (0.25..0.45).contains(&z) {
                                c
                            } else if z < 0.08 {
                                self.grey
                            } else {
                                self.white
                            };
                        }
                    }
                }
                Body::Ball { x, y } => {
                    if let Some(t) = sphere_hit(o, d, [x, y, BALL_RADIUS], BALL_RADIUS) {
                        if t < best {
                            best = t;
                            let z = o[2] + t * d[2];
                            colour = if (z * 40.0).sin() > 0.6 {
                                self.grey
                            } else {
                                self.white
                            };
                        }
                    }
                }
            }
        }
        colour
    }
}

/// Blurs every row horizontally with a box of `length` pixels (a camera panning
/// while its shutter is open).
pub fn motion_blur(img: &mut YuyvBuffer, length: f64) {
    let k = (length.round() as usize).max(1);
    if k < 2 {
        return;
    }
    let w = img.width as usize;
    let mut row = vec![0u8; w * 2];
    for line in img.data.chunks_exact_mut(w * 2) {
        row.copy_from_slice(line);
        // Y of each pixel: a box of k pixels centred on it.
        let half = k / 2;
        for x in 0..w {
            let (a, b) = (x.saturating_sub(half), (x + k - half).min(w));
            let sum: u32 = (a..b).map(|i| u32::from(row[2 * i])).sum();
            line[2 * x] = (sum / (b - a) as u32) as u8;
        }
        // Cb and Cr of each pixel pair: a box of k / 2 pairs.
        let pairs = w / 2;
        let kp = (k / 2).max(1);
        let halfp = kp / 2;
        for p in 0..pairs {
            let (a, b) = (p.saturating_sub(halfp), (p + kp - halfp).min(pairs));
            for off in [1, 3] {
                let sum: u32 = (a..b).map(|i| u32::from(row[4 * i + off])).sum();
                line[4 * p + off] = (sum / (b - a) as u32) as u8;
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
    use robot_agent::camera::{camera_pose, CameraParams, HeadAngles, TorsoTilt};
    use robot_agent::frames::RobotPose;

    fn render(pose: RobotPose, head: HeadAngles, bodies: &[Body]) -> YuyvBuffer {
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
    fn a_robot_in_front_of_the_camera_hides_the_background() {
        let pose = RobotPose::new(0.0, 0.0, 0.0);
        let head = HeadAngles { yaw: 0.0, pitch: 0.0 };
        let free = render(pose, head, &[]);
        let red = rgb_to_ycbcr_u8([200, 30, 30]);
        let blocked = render(
            pose,
            head,
            &[Body::Robot {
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

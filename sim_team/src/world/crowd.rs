//! People and things around the field that are not part of the game: spectators
//! and team members along the border, referees on the touchlines, the robots and
//! goals of neighbouring fields. The robots' obstacle detection does not report
//! them (it sees robots on its own field), so they reach the room awareness as
//! pixels only.

use super::*;

/// Somebody standing or walking beside the field.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Bystander {
    /// Centre of the place, world frame, metres.
    pub at: [f64; 2],
    /// Direction and half-length of the walk (zero: stands, swaying a little),
    /// period seconds and phase radians.
    pub walk: [f64; 2],
    pub period: f64,
    pub phase: f64,
    pub shirt: [u8; 3],
    pub trousers: [u8; 3],
}

impl Bystander {
    fn position(&self, t: f64) -> [f64; 2] {
        let s = (TAU * t / self.period + self.phase).sin();
        [self.at[0] + self.walk[0] * s, self.at[1] + self.walk[1] * s]
    }
}

/// A robot of a neighbouring field, walking a loop.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Walker {
    /// Centre of the loop (world frame) and its radius, metres.
    pub centre: [f64; 2],
    pub radius: f64,
    /// Period of the loop, seconds, and its phase, radians.
    pub period: f64,
    pub phase: f64,
    /// Jersey colour (YCbCr).
    pub jersey: [u8; 3],
}

/// Everything of a crowded hall beyond the game.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Crowd {
    pub people: Vec<Bystander>,
    /// Robots of neighbouring fields.
    pub robots: Vec<Walker>,
    /// Goal posts of neighbouring fields (world frame).
    pub posts: Vec<[f64; 2]>,
}

/// Clothes people wear (RGB).
const CLOTHES: [[u8; 3]; 10] = [
    [30, 30, 35],
    [40, 60, 120],
    [200, 40, 40],
    [240, 240, 235],
    [120, 120, 125],
    [40, 120, 60],
    [230, 190, 50],
    [90, 50, 30],
    [150, 60, 140],
    [60, 150, 200],
];

impl Crowd {
    /// A RoboCup hall's crowd: people along the border of the field
    /// (`per_metre` of them per metre of its outline, 1.2 m beyond the carpet),
    /// two referees walking the touchlines, and a neighbouring field at each
    /// centre of `neighbours` (world frame) with its four goal posts and six
    /// robots walking about; people stand along the gap to each.
    pub fn hall(seed: u64, per_metre: f64, neighbours: &[[f64; 2]]) -> Self {
        let mut rng = ChaCha8Rng::seed_from_u64(seed ^ 0xC20D);
        let colour = |rng: &mut ChaCha8Rng| {
            robot_agent::yuyv::rgb_to_ycbcr_u8(CLOTHES[rng.random_range(0..CLOTHES.len())])
        };
        let mut people = Vec::new();
        let (hx, hy) = (dims::CARPET_HALF_LENGTH + 0.6, dims::CARPET_HALF_WIDTH + 0.6);
        // The outline, side by side: the two ends, then the two sides.
        let sides: [([f64; 2], [f64; 2]); 4] = [
            ([hx, -hy], [hx, hy]),
            ([-hx, -hy], [-hx, hy]),
            ([-hx, hy], [hx, hy]),
            ([-hx, -hy], [hx, -hy]),
        ];
        for (a, b) in sides {
            let len = (b[0] - a[0]).hypot(b[1] - a[1]);
            let n = (len * per_metre.max(0.0)).round() as usize;
            for k in 0..n {
                let s = (k as f64 + rng.random_range(0.2..0.8)) / n as f64;
                let (dx, dy) = ((b[0] - a[0]) / len, (b[1] - a[1]) / len);
                // Away from the field by up to a metre (some in a second row).
                let out = rng.random_range(0.0..1.0);
                let (ox, oy) = if a[0] == b[0] {
                    (a[0].signum() * out, 0.0)
                } else {
                    (0.0, a[1].signum() * out)
                };
                let sway = rng.random_range(0.0..0.3);
                people.push(Bystander {
                    at: [a[0] + s * (b[0] - a[0]) + ox, a[1] + s * (b[1] - a[1]) + oy],
                    walk: [dx * sway, dy * sway],
                    period: rng.random_range(8.0..30.0),
                    phase: rng.random_range(0.0..TAU),
                    shirt: colour(&mut rng),
                    trousers: colour(&mut rng),
                });
            }
        }
        // Referees: one on each touchline, walking with the play.
        for side in [-1.0, 1.0] {
            people.push(Bystander {
                at: [0.0, side * (dims::HALF_WIDTH + 0.3)],
                walk: [3.5, 0.0],
                period: rng.random_range(40.0..60.0),
                phase: rng.random_range(0.0..TAU),
                shirt: robot_agent::yuyv::rgb_to_ycbcr_u8([20, 20, 20]),
                trousers: robot_agent::yuyv::rgb_to_ycbcr_u8([20, 20, 20]),
            });
        }
        let mut robots = Vec::new();
        let mut posts = Vec::new();
        for c in neighbours {
            for (gx, gy) in crate::field::GOAL_POSTS {
                posts.push([c[0] + gx, c[1] + gy]);
            }
            for k in 0..6 {
                let jersey = if k < 3 { [76, 85, 255] } else { [150, 200, 60] };
                robots.push(Walker {
                    centre: [
                        c[0] + rng.random_range(-3.5..3.5),
                        c[1] + rng.random_range(-2.0..2.0),
                    ],
                    radius: rng.random_range(0.3..1.5),
                    period: rng.random_range(20.0..60.0),
                    phase: rng.random_range(0.0..TAU),
                    jersey,
                });
            }
        }
        Self {
            people,
            robots,
            posts,
        }
    }

    /// Where everybody and everything is at `t`, appended to `out`.
    pub fn objects_at(&self, t: f64, out: &mut Vec<SceneObject>) {
        for p in &self.people {
            let [x, y] = p.position(t);
            out.push(SceneObject::Person {
                x,
                y,
                shirt: p.shirt,
                trousers: p.trousers,
            });
        }
        for w in &self.robots {
            let a = TAU * t / w.period + w.phase;
            out.push(SceneObject::Robot {
                x: w.centre[0] + w.radius * a.cos(),
                y: w.centre[1] + w.radius * a.sin(),
                colour: w.jersey,
                fallen: false,
            });
        }
        for &[x, y] in &self.posts {
            out.push(SceneObject::Post { x, y });
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_crowded_hall_has_as_many_people_per_metre_of_border_as_asked_and_two_referees() {
        let c = Crowd::hall(1, 2.5, &[]);
        let outline = 2.0 * (2.0 * (dims::CARPET_HALF_LENGTH + 0.6) + 2.0 * (dims::CARPET_HALF_WIDTH + 0.6));
        let expected = (outline * 2.5).round();
        assert!(
            ((c.people.len() - 2) as f64 - expected).abs() <= 4.0,
            "{} people along {outline:.1} m",
            c.people.len() - 2
        );
        assert!(c.robots.is_empty() && c.posts.is_empty());
        let n = Crowd::hall(1, 2.5, &[[0.0, 8.6]]);
        assert_eq!((n.robots.len(), n.posts.len()), (6, 4));
        let mut objects = Vec::new();
        n.objects_at(3.0, &mut objects);
        assert_eq!(objects.len(), n.people.len() + 10);
    }
}

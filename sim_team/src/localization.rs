//! A Monte Carlo self-localization over (x, y, θ) from symmetric field percepts and
//! odometry, as SPL teams run it, fooled by the field's symmetry exactly as a real
//! one is: nothing it sees tells the two halves apart. It obeys the room
//! awareness's commands through [`SelfLocalization`].

use std::f64::consts::{PI, TAU};

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};
use robot_agent::frames::{normalize_angle, Point2, Robot, RobotPose};
use robot_agent::SelfLocalization;

use crate::field::{dims, line_segments, GOAL_POSTS};

/// Kinds of point features.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Feature {
    /// A point somewhere on a line (or the centre circle).
    LinePoint,
    /// A line crossing or corner (L, T or X).
    Intersection,
    PenaltyMark,
    GoalPost,
    /// The centre of the centre circle (seen as the circle).
    CentreCircle,
}

/// One percept relative to the robot.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Percept {
    pub kind: Feature,
    pub position: Point2<Robot>,
}

/// Known positions of the point features, by kind.
pub fn feature_positions(kind: Feature) -> Vec<[f64; 2]> {
    use dims::*;
    match kind {
        Feature::LinePoint => Vec::new(),
        Feature::GoalPost => GOAL_POSTS.iter().map(|&(x, y)| [x, y]).collect(),
        Feature::PenaltyMark => vec![[PENALTY_MARK_X, 0.0], [-PENALTY_MARK_X, 0.0]],
        Feature::CentreCircle => vec![[0.0, 0.0]],
        Feature::Intersection => {
            let mut v = vec![
                [0.0, HALF_WIDTH],
                [0.0, -HALF_WIDTH],
                [0.0, CENTRE_CIRCLE_RADIUS],
                [0.0, -CENTRE_CIRCLE_RADIUS],
            ];
            for s in [1.0, -1.0] {
                for p in [
                    [HALF_LENGTH, HALF_WIDTH],
                    [HALF_LENGTH, -HALF_WIDTH],
                    [HALF_LENGTH, PENALTY_AREA_HALF_WIDTH],
                    [HALF_LENGTH, -PENALTY_AREA_HALF_WIDTH],
                    [PENALTY_AREA_X, PENALTY_AREA_HALF_WIDTH],
                    [PENALTY_AREA_X, -PENALTY_AREA_HALF_WIDTH],
                    [HALF_LENGTH, GOAL_AREA_HALF_WIDTH],
                    [HALF_LENGTH, -GOAL_AREA_HALF_WIDTH],
                    [GOAL_AREA_X, GOAL_AREA_HALF_WIDTH],
                    [GOAL_AREA_X, -GOAL_AREA_HALF_WIDTH],
                ] {
                    v.push([s * p[0], s * p[1]]);
                }
            }
            v
        }
    }
}

/// Distance from a field point to the nearest line (segments and centre circle).
pub fn distance_to_lines(segments: &[[f64; 4]], x: f64, y: f64) -> f64 {
    let mut best = ((x * x + y * y).sqrt() - dims::CENTRE_CIRCLE_RADIUS).abs();
    for s in segments {
        let (dx, dy) = (s[2] - s[0], s[3] - s[1]);
        let len2 = dx * dx + dy * dy;
        let t = (((x - s[0]) * dx + (y - s[1]) * dy) / len2).clamp(0.0, 1.0);
        let d = (x - s[0] - t * dx).hypot(y - s[1] - t * dy);
        best = best.min(d);
    }
    best
}

/// The distance from `(x, y)` to the nearest of `points`, exactly as the least
/// `hypot` over all of them, with `hypot` computed only for the points whose
/// squared distance is within rounding of the least.
fn nearest(points: &[[f64; 2]], x: f64, y: f64) -> f64 {
    let square = |f: &[f64; 2]| (f[0] - x) * (f[0] - x) + (f[1] - y) * (f[1] - y);
    let least = points.iter().map(square).fold(f64::INFINITY, f64::min);
    // `hypot` and the square root of the rounded square differ by a few units in
    // the last place; a relative slack of 1e-9 keeps every point that `hypot`
    // could rank first.
    points
        .iter()
        .filter(|f| square(f) <= least * (1.0 + 1e-9))
        .map(|f| (f[0] - x).hypot(f[1] - y))
        .fold(f64::INFINITY, f64::min)
}

/// Distances to the nearest line on a grid, for the particle weights (the exact
/// distance costs a pass over every segment; this is a lookup). Built once.
struct LineDistanceMap {
    values: Vec<f32>,
}

impl std::fmt::Debug for LineDistanceMap {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "LineDistanceMap({}x{} cells)", Self::COLUMNS, Self::ROWS)
    }
}

impl LineDistanceMap {
    const CELL: f64 = 0.025;
    const HALF_X: f64 = 6.0;
    const HALF_Y: f64 = 4.5;
    const COLUMNS: usize = (2.0 * Self::HALF_X / Self::CELL) as usize;
    const ROWS: usize = (2.0 * Self::HALF_Y / Self::CELL) as usize;

    fn shared() -> &'static Self {
        static MAP: std::sync::OnceLock<LineDistanceMap> = std::sync::OnceLock::new();
        MAP.get_or_init(|| {
            let segments = line_segments();
            let mut values = Vec::with_capacity(Self::COLUMNS * Self::ROWS);
            for r in 0..Self::ROWS {
                let y = -Self::HALF_Y + (r as f64 + 0.5) * Self::CELL;
                for c in 0..Self::COLUMNS {
                    let x = -Self::HALF_X + (c as f64 + 0.5) * Self::CELL;
                    values.push(distance_to_lines(&segments, x, y) as f32);
                }
            }
            Self { values }
        })
    }

    /// The distance at a field point; `None` off the grid.
    fn get(&self, x: f64, y: f64) -> Option<f64> {
        let c = (x + Self::HALF_X) / Self::CELL;
        let r = (y + Self::HALF_Y) / Self::CELL;
        if c < 0.0 || r < 0.0 || c >= Self::COLUMNS as f64 || r >= Self::ROWS as f64 {
            return None;
        }
        Some(f64::from(self.values[r as usize * Self::COLUMNS + c as usize]))
    }
}

/// Self-localization parameters.
#[derive(Clone, Debug, PartialEq)]
pub struct LocalizationParams {
    pub particles: usize,
    /// Odometry noise: share of the distance walked, and radians per radian turned.
    pub odometry_noise: [f64; 2],
    /// Noise added as a random walk, metres and radians per square root of a
    /// second (an update `dt` after the last adds `diffusion · √dt`).
    pub diffusion: [f64; 2],
    /// Measurement standard deviation of a percept, metres.
    pub sigma: f64,
    /// Share of particles replaced at random when the percepts fit badly.
    pub sensor_reset_share: f64,
    /// Share of particles a reset (start, placement) spreads over the whole
    /// field instead of around the poses it is given, as particle-filter
    /// localizations keep some for what the reset did not name. Those that happen
    /// to lie near the true pose of a robot set to the wrong one can grow into the
    /// second cluster a room awareness's *purge reflection* removes.
    pub reset_uniform_share: f64,
    pub seed: u64,
}

impl Default for LocalizationParams {
    fn default() -> Self {
        Self {
            particles: 200,
            odometry_noise: [0.1, 0.1],
            diffusion: [0.0316, 0.0316],
            sigma: 0.25,
            sensor_reset_share: 0.02,
            reset_uniform_share: 0.1,
            seed: 1,
        }
    }
}

#[derive(Clone, Copy, Debug, PartialEq)]
struct Particle {
    x: f64,
    y: f64,
    theta: f64,
    w: f64,
}

/// What the localization believes, as the room awareness needs it.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Summary {
    pub estimate: RobotPose,
    /// Position spread around the estimate, metres.
    pub spread: f64,
    /// Share of particles nearer the mirrored estimate than the estimate.
    pub reflection_share: f64,
    /// Circular standard deviation of the headings of the particles nearer the
    /// estimate than its mirror, radians.
    pub heading_spread: f64,
}

/// The Monte Carlo localization.
#[derive(Clone, Debug)]
pub struct MonteCarloLocalization {
    params: LocalizationParams,
    rng: ChaCha8Rng,
    particles: Vec<Particle>,
    scratch: Vec<Particle>,
    segments: Vec<[f64; 4]>,
    line_map: &'static LineDistanceMap,
    features: Vec<(Feature, Vec<[f64; 2]>)>,
    fit: f64,
    /// Resets so far (the start is one): what the robot's software tells the
    /// room awareness, which cannot tell a reset from a motion otherwise.
    resets: u64,
    /// The estimate of the current particles, once computed.
    cached: std::cell::Cell<Option<RobotPose>>,
}

impl MonteCarloLocalization {
    /// Starts with every particle around `pose`.
    pub fn new(params: &LocalizationParams, pose: RobotPose) -> Self {
        let mut s = Self {
            params: params.clone(),
            rng: ChaCha8Rng::seed_from_u64(params.seed),
            particles: Vec::with_capacity(params.particles),
            scratch: Vec::with_capacity(params.particles),
            segments: line_segments(),
            line_map: LineDistanceMap::shared(),
            features: [
                Feature::Intersection,
                Feature::PenaltyMark,
                Feature::GoalPost,
                Feature::CentreCircle,
            ]
            .into_iter()
            .map(|k| (k, feature_positions(k)))
            .collect(),
            fit: 1.0,
            resets: 0,
            cached: std::cell::Cell::new(None),
        };
        s.reset_to(pose, 0.05, 0.05);
        s
    }

    /// Puts every particle around `pose` with the given spreads.
    pub fn reset_to(&mut self, pose: RobotPose, spread_m: f64, spread_rad: f64) {
        self.reset_to_any(&[pose], spread_m, spread_rad);
    }

    /// Spreads the particles evenly over several hypotheses (e.g. both touchline
    /// positions a penalised robot may be put back at).
    pub fn reset_to_any(&mut self, poses: &[RobotPose], spread_m: f64, spread_rad: f64) {
        self.cached.set(None);
        let n = self.params.particles;
        if poses.is_empty() {
            return;
        }
        self.resets += 1;
        let pos = Normal::new(0.0, spread_m.max(1e-9)).ok();
        let rot = Normal::new(0.0, spread_rad.max(1e-9)).ok();
        self.particles.clear();
        let uniform = (self.params.reset_uniform_share.clamp(0.0, 1.0) * n as f64).round() as usize;
        for _ in 0..uniform.min(n) {
            let p = self.random_particle(n);
            self.particles.push(p);
        }
        for i in 0..n - uniform.min(n) {
            let pose = poses[i % poses.len()];
            let (dx, dy, dt) = match (&pos, &rot) {
                (Some(p), Some(r)) => (
                    p.sample(&mut self.rng),
                    p.sample(&mut self.rng),
                    r.sample(&mut self.rng),
                ),
                _ => (0.0, 0.0, 0.0),
            };
            self.particles.push(Particle {
                x: pose.x() + dx,
                y: pose.y() + dy,
                theta: normalize_angle(pose.theta() + dt),
                w: 1.0 / n as f64,
            });
        }
    }

    /// Moves every particle by the odometry `(forward, left, turn)` in the robot
    /// frame, `dt` seconds after the last update.
    pub fn predict(&mut self, forward: f64, left: f64, turn: f64, dt: f64) {
        self.cached.set(None);
        let [kd, kt] = self.params.odometry_noise;
        let root = dt.max(0.0).sqrt();
        let [dm, dr] = self.params.diffusion.map(|d| d * root);
        let dist = forward.hypot(left);
        let pos = Normal::new(0.0, (kd * dist + dm).max(1e-9)).ok();
        let rot = Normal::new(0.0, (kt * turn.abs() + dr).max(1e-9)).ok();
        for p in &mut self.particles {
            let (nf, nl, nt) = match (&pos, &rot) {
                (Some(a), Some(b)) => (
                    a.sample(&mut self.rng),
                    a.sample(&mut self.rng),
                    b.sample(&mut self.rng),
                ),
                _ => (0.0, 0.0, 0.0),
            };
            let (s, c) = p.theta.sin_cos();
            let (f, l) = (forward + nf, left + nl);
            p.x += c * f - s * l;
            p.y += s * f + c * l;
            p.theta = normalize_angle(p.theta + turn + nt);
        }
    }

    /// Weights the particles by the percepts, resamples, and resets a few particles
    /// at random when the percepts fit badly.
    pub fn correct(&mut self, percepts: &[Percept]) {
        self.cached.set(None);
        if percepts.is_empty() {
            return;
        }
        let inv = 1.0 / (2.0 * self.params.sigma * self.params.sigma);
        let mut total = 0.0;
        let mut mean_fit = 0.0;
        for p in &mut self.particles {
            let (s, c) = p.theta.sin_cos();
            let mut log_w = 0.0;
            let mut fit = 0.0;
            for q in percepts {
                let fx = p.x + c * q.position.x - s * q.position.y;
                let fy = p.y + s * q.position.x + c * q.position.y;
                let d = match q.kind {
                    Feature::LinePoint => self
                        .line_map
                        .get(fx, fy)
                        .unwrap_or_else(|| distance_to_lines(&self.segments, fx, fy)),
                    kind => self
                        .features
                        .iter()
                        .find(|(k, _)| *k == kind)
                        .map_or(f64::INFINITY, |(_, pts)| nearest(pts, fx, fy)),
                };
                // Robust: a Gaussian plus a floor for false positives.
                let l = (-d * d * inv).exp();
                fit += l;
                log_w += (0.05 + l).ln();
            }
            p.w *= log_w.exp();
            total += p.w;
            mean_fit += fit / percepts.len() as f64;
        }
        self.fit = 0.8 * self.fit + 0.2 * mean_fit / self.particles.len() as f64;
        let n = self.particles.len();
        if !(total.is_finite() && total > 0.0) {
            self.particles.iter_mut().for_each(|p| p.w = 1.0 / n as f64);
        } else {
            self.particles.iter_mut().for_each(|p| p.w /= total);
        }
        self.resample();
        if self.fit < 0.3 {
            let k = (self.params.sensor_reset_share * n as f64).ceil() as usize;
            for _ in 0..k {
                let i = self.rng.random_range(0..n);
                self.particles[i] = self.random_particle(n);
            }
        }
    }

    /// A particle anywhere on the field (and a little beside it), any heading.
    fn random_particle(&mut self, n: usize) -> Particle {
        Particle {
            x: self.rng.random_range(-dims::HALF_LENGTH..dims::HALF_LENGTH),
            y: self
                .rng
                .random_range(-dims::HALF_WIDTH - 0.5..dims::HALF_WIDTH + 0.5),
            theta: self.rng.random_range(-PI..PI),
            w: 1.0 / n as f64,
        }
    }

    /// How often the localization was set or reset (the start counts).
    pub fn resets(&self) -> u64 {
        self.resets
    }

    fn resample(&mut self) {
        let n = self.particles.len();
        let step = 1.0 / n as f64;
        let mut u = self.rng.random::<f64>() * step;
        let mut c = self.particles[0].w;
        let mut i = 0;
        self.scratch.clear();
        for _ in 0..n {
            while u > c && i + 1 < n {
                i += 1;
                c += self.particles[i].w;
            }
            let mut p = self.particles[i];
            p.w = step;
            self.scratch.push(p);
            u += step;
        }
        std::mem::swap(&mut self.particles, &mut self.scratch);
    }

    /// The estimate: the mean of the particles near the best-supported particle
    /// (computed once per change of the particles).
    pub fn estimate(&self) -> RobotPose {
        if let Some(e) = self.cached.get() {
            return e;
        }
        let e = self.compute_estimate();
        self.cached.set(Some(e));
        e
    }

    fn compute_estimate(&self) -> RobotPose {
        // Each particle's heading as (sin, cos), once.
        let trig: Vec<(f64, f64)> = self
            .particles
            .iter()
            .map(|p| (p.theta.sin(), p.theta.cos()))
            .collect();
        let best = self.densest(&trig);
        let (mut sx, mut sy, mut ss, mut sc, mut n) = (0.0, 0.0, 0.0, 0.0, 0.0);
        for (p, &(ps, pc)) in self.particles.iter().zip(&trig) {
            let (dx, dy) = (p.x - best.x, p.y - best.y);
            if dx * dx + dy * dy < 0.49 && normalize_angle(p.theta - best.theta).abs() < 0.7 {
                sx += p.x;
                sy += p.y;
                ss += ps;
                sc += pc;
                n += 1.0;
            }
        }
        if n == 0.0 {
            return RobotPose::new(best.x, best.y, best.theta);
        }
        RobotPose::new(sx / n, sy / n, ss.atan2(sc))
    }

    /// `trig`: each particle's heading as (sin, cos).
    fn densest(&self, trig: &[(f64, f64)]) -> Particle {
        // The particle with the most neighbours among a few candidates.
        let mut best = self.particles[0];
        let mut best_n = 0;
        for cand in self.particles.iter().step_by((self.particles.len() / 20).max(1)) {
            let (cs, cc) = cand.theta.sin_cos();
            let n = self
                .particles
                .iter()
                .zip(trig)
                .filter(|(p, &(ps, pc))| {
                    let (dx, dy) = (p.x - cand.x, p.y - cand.y);
                    // |θ − θc| < 0.5 as cos(θ − θc) > cos 0.5, without wrapping.
                    dx * dx + dy * dy < 0.25 && pc * cc + ps * cs > 0.877_582_56
                })
                .count();
            if n > best_n {
                best_n = n;
                best = *cand;
            }
        }
        best
    }

    /// The particles as (x, y, theta), team frame.
    pub fn particles(&self) -> impl Iterator<Item = (f64, f64, f64)> + '_ {
        self.particles.iter().map(|p| (p.x, p.y, p.theta))
    }

    /// The estimate with its position spread (standard deviation around it, metres)
    /// and the share of particles nearer the mirrored estimate than the estimate.
    pub fn summary(&self) -> Summary {
        let estimate = self.estimate();
        let m = estimate.mirrored();
        let mut var = 0.0;
        let mut near_mirror = 0usize;
        let (mut ss, mut sc) = (0.0, 0.0);
        for p in &self.particles {
            let d = (p.x - estimate.x()).hypot(p.y - estimate.y());
            var += d * d;
            let mirrored = (p.x - m.x()).hypot(p.y - m.y()) < d;
            near_mirror += usize::from(mirrored);
            // The heading spread is the estimate's own: a second cluster at the
            // mirror (heading turned by π) is the reflection share's to tell.
            if !mirrored {
                ss += p.theta.sin();
                sc += p.theta.cos();
            }
        }
        let n = self.particles.len() as f64;
        let own = (n - near_mirror as f64).max(1.0);
        Summary {
            estimate,
            spread: (var / n).sqrt(),
            reflection_share: near_mirror as f64 / n,
            // sqrt(−2 ln R) with R the mean resultant length.
            heading_spread: (-2.0 * (ss.hypot(sc) / own).clamp(1e-12, 1.0).ln()).sqrt(),
        }
    }
}

impl SelfLocalization for MonteCarloLocalization {
    fn flip_pose(&mut self) {
        self.cached.set(None);
        for p in &mut self.particles {
            p.x = -p.x;
            p.y = -p.y;
            p.theta = normalize_angle(p.theta + PI);
        }
    }

    fn purge_reflection(&mut self) {
        self.cached.set(None);
        let e = self.estimate();
        let m = e.mirrored();
        let keep: Vec<Particle> = self
            .particles
            .iter()
            .copied()
            .filter(|p| (p.x - m.x()).hypot(p.y - m.y()) >= (p.x - e.x()).hypot(p.y - e.y()))
            .collect();
        if keep.is_empty() {
            return;
        }
        let n = self.particles.len();
        for i in 0..n {
            self.particles[i] = keep[i % keep.len()];
            self.particles[i].w = 1.0 / n as f64;
        }
        self.cached.set(None);
    }

    fn reset_orientation(&mut self) {
        self.cached.set(None);
        for p in &mut self.particles {
            p.theta = self.rng.random_range(0.0..TAU) - PI;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    proptest! {
        /// Field features (crossings, posts, marks) and points near them, some
        /// at the same distance from the point as others (mirrored about it).
        #[test]
        fn the_nearest_feature_is_as_far_as_the_least_hypot_over_all(
            points in proptest::collection::vec((-5.0f64..5.0, -3.5f64..3.5), 0..12),
            (x, y) in (-5.0f64..5.0, -3.5f64..3.5),
            mirror in any::<bool>(),
        ) {
            let mut pts: Vec<[f64; 2]> = points.iter().map(|&(a, b)| [a, b]).collect();
            if mirror {
                // Ties: each point's reflection through (x, y).
                let more: Vec<[f64; 2]> = pts.iter().map(|f| [2.0 * x - f[0], 2.0 * y - f[1]]).collect();
                pts.extend(more);
            }
            let all = pts.iter().map(|f| (f[0] - x).hypot(f[1] - y)).fold(f64::INFINITY, f64::min);
            prop_assert_eq!(nearest(&pts, x, y).to_bits(), all.to_bits());
        }
    }

    #[test]
    fn the_line_distance_map_agrees_with_the_exact_distance_within_half_a_cell() {
        let map = LineDistanceMap::shared();
        let segments = line_segments();
        let tolerance = LineDistanceMap::CELL * std::f64::consts::FRAC_1_SQRT_2 + 1e-6;
        for i in -55..55 {
            for j in -40..40 {
                let (x, y) = (f64::from(i) * 0.1037, f64::from(j) * 0.1049);
                let exact = distance_to_lines(&segments, x, y);
                let looked_up = map.get(x, y).expect("on the grid");
                assert!(
                    (exact - looked_up).abs() <= tolerance,
                    "at {x}, {y}: {exact} vs {looked_up}"
                );
            }
        }
        assert_eq!(map.get(7.0, 0.0), None);
    }

    #[test]
    fn a_reset_to_two_hypotheses_splits_the_particles_between_them() {
        let a = RobotPose::new(-3.2, 3.5, -PI / 2.0);
        let b = RobotPose::new(-3.2, -3.5, PI / 2.0);
        let params = LocalizationParams {
            reset_uniform_share: 0.0,
            ..LocalizationParams::default()
        };
        let mut mcl = MonteCarloLocalization::new(&params, a);
        mcl.reset_to_any(&[a, b], 0.01, 0.01);
        let near_a = mcl.particles.iter().filter(|p| p.y > 0.0).count();
        assert_eq!(near_a, mcl.particles.len() / 2);
        assert_eq!(mcl.resets(), 2);
    }

    #[test]
    fn a_reset_spreads_its_uniform_share_over_the_whole_field() {
        let a = RobotPose::new(-3.2, 3.5, -PI / 2.0);
        let mcl = MonteCarloLocalization::new(&LocalizationParams::default(), a);
        let far = mcl
            .particles
            .iter()
            .filter(|p| (p.x - a.x()).hypot(p.y - a.y()) > 1.0)
            .count();
        // 10 % spread over the field; a few of those land near the pose.
        assert!((14..=20).contains(&far), "{far} of {}", mcl.particles.len());
        assert_eq!(mcl.resets(), 1);
    }
}

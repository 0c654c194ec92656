//! Field percepts for the self-localization, derived from the true pose with
//! realistic noise, misses, false positives, limited range and field of view. All of
//! them are symmetric: they never tell the two halves apart.

use rand::Rng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};
use robot_agent::frames::{normalize_angle, Field, Point2, RobotPose};

use crate::field::line_segments;
use crate::localization::{feature_positions, Feature, Percept};

/// Percept generation parameters.
#[derive(Clone, Debug, PartialEq)]
pub struct PerceptionParams {
    pub max_range: f64,
    /// Horizontal field of view of the camera, radians.
    pub fov: f64,
    pub detection_probability: f64,
    /// Noise: a constant plus a share of the distance, metres.
    pub noise: [f64; 2],
    /// Probability of one false positive per frame.
    pub false_positive_rate: f64,
    /// Spacing of sampled line points, metres.
    pub line_spacing: f64,
    pub max_line_points: usize,
}

impl Default for PerceptionParams {
    fn default() -> Self {
        Self {
            max_range: 5.0,
            fov: 56.3f64.to_radians(),
            detection_probability: 0.8,
            noise: [0.03, 0.05],
            false_positive_rate: 0.05,
            line_spacing: 0.3,
            max_line_points: 12,
        }
    }
}

/// Radius around another robot's axis within which it hides what lies behind it.
pub const OCCLUSION_RADIUS: f64 = 0.15;

/// Produces the percepts of one frame. `obstacles` are the positions of other
/// robots (same frame as `truth`); they hide the features behind them.
pub fn perceive(
    params: &PerceptionParams,
    truth: &RobotPose,
    head_yaw: f64,
    obstacles: &[Point2<Field>],
    rng: &mut ChaCha8Rng,
    out: &mut Vec<Percept>,
) {
    out.clear();
    let inverse = truth.inverse();
    let hidden = |fx: f64, fy: f64, d: f64| {
        obstacles.iter().any(|o| {
            let (ox, oy) = (o.x - truth.x(), o.y - truth.y());
            let (dx, dy) = ((fx - truth.x()) / d, (fy - truth.y()) / d);
            let along = ox * dx + oy * dy;
            along > 0.0 && along < d && (ox * dy - oy * dx).abs() < OCCLUSION_RADIUS
        })
    };
    let push = |kind: Feature, fx: f64, fy: f64, rng: &mut ChaCha8Rng, out: &mut Vec<Percept>| {
        let rel = inverse.transform(Point2::new(fx, fy));
        let d = rel.norm();
        if d > params.max_range || d < 0.2 {
            return false;
        }
        if normalize_angle(rel.angle() - head_yaw).abs() > params.fov / 2.0 {
            return false;
        }
        if hidden(fx, fy, d) {
            return false;
        }
        if rng.random::<f64>() > params.detection_probability {
            return false;
        }
        let sigma = params.noise[0] + params.noise[1] * d;
        let n = Normal::new(0.0, sigma).ok();
        let (nx, ny) = n.map_or((0.0, 0.0), |n| (n.sample(rng), n.sample(rng)));
        out.push(Percept {
            kind,
            position: Point2::new(rel.x + nx, rel.y + ny),
        });
        true
    };
    for kind in [
        Feature::Intersection,
        Feature::PenaltyMark,
        Feature::GoalPost,
        Feature::CentreCircle,
    ] {
        for f in feature_positions(kind) {
            push(kind, f[0], f[1], rng, out);
        }
    }
    let mut lines = 0;
    'segments: for s in line_segments() {
        let len = (s[2] - s[0]).hypot(s[3] - s[1]);
        let n = (len / params.line_spacing) as usize;
        let offset = rng.random::<f64>();
        for i in 0..n {
            if lines >= params.max_line_points {
                break 'segments;
            }
            let t = (i as f64 + offset) / n as f64;
            if rng.random::<f64>() < 0.5
                && push(
                    Feature::LinePoint,
                    s[0] + t * (s[2] - s[0]),
                    s[1] + t * (s[3] - s[1]),
                    rng,
                    out,
                )
            {
                lines += 1;
            }
        }
    }
    if rng.random::<f64>() < params.false_positive_rate {
        let a = head_yaw + rng.random_range(-0.4..0.4);
        let d = rng.random_range(0.5..params.max_range);
        out.push(Percept {
            kind: Feature::Intersection,
            position: Point2::new(d * a.cos(), d * a.sin()),
        });
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::localization::{LocalizationParams, MonteCarloLocalization};
    use rand::SeedableRng;
    use robot_agent::SelfLocalization;

    /// Walks between the penalty marks while scanning the head; returns the final
    /// error of the estimate to the truth and to the mirrored truth.
    fn walk(start_estimate: RobotPose, flip_at: Option<usize>) -> (f64, f64) {
        let mut rng = ChaCha8Rng::seed_from_u64(9);
        let mut truth = RobotPose::new(-3.0, 0.0, 0.0);
        let mut mcl = MonteCarloLocalization::new(&LocalizationParams::default(), start_estimate);
        let params = PerceptionParams::default();
        let mut percepts = Vec::new();
        let mut target = 0.0f64;
        for k in 0..1200 {
            // 10 Hz, 120 s: walk 0.2 m/s, turn on the spot at either penalty mark.
            if truth.x() > 2.8 && target == 0.0 {
                target = std::f64::consts::PI;
            } else if truth.x() < -3.2 && target != 0.0 {
                target = 0.0;
            }
            let off = normalize_angle(target - truth.theta());
            let (fwd, turn) = if off.abs() > 0.1 {
                (0.0, off.clamp(-0.3, 0.3))
            } else {
                (0.02, off)
            };
            let (s, c) = truth.theta().sin_cos();
            truth = RobotPose::new(
                truth.x() + c * fwd,
                truth.y() + s * fwd,
                normalize_angle(truth.theta() + turn),
            );
            mcl.predict(fwd * 1.05, 0.0, turn * 0.95, 0.1);
            let yaw = 1.0 * (k as f64 * 0.05).sin();
            perceive(&params, &truth, yaw, &[], &mut rng, &mut percepts);
            mcl.correct(&percepts);
            if flip_at == Some(k) {
                mcl.flip_pose();
            }
        }
        let e = mcl.estimate();
        let m = truth.mirrored();
        (
            (e.x() - truth.x()).hypot(e.y() - truth.y()),
            (e.x() - m.x()).hypot(e.y() - m.y()),
        )
    }

    #[test]
    fn a_localized_robot_stays_localized_while_walking() {
        let (err, _) = walk(RobotPose::new(-3.0, 0.0, 0.0), None);
        assert!(err < 0.4, "error {err}");
    }

    #[test]
    fn without_room_awareness_a_mirrored_initial_pose_stays_mirrored() {
        let (err, mirrored_err) = walk(RobotPose::new(3.0, 0.0, std::f64::consts::PI), None);
        assert!(
            mirrored_err < 0.4 && err > 3.0,
            "truth {err}, mirrored {mirrored_err}"
        );
    }

    #[test]
    fn a_robot_in_the_line_of_sight_hides_the_features_behind_it() {
        let params = PerceptionParams {
            detection_probability: 1.0,
            false_positive_rate: 0.0,
            ..PerceptionParams::default()
        };
        // In front of the own goal looking at it: both posts in view.
        let truth = RobotPose::new(-2.0, 0.0, std::f64::consts::PI);
        let posts = |obstacles: &[Point2<Field>]| {
            let mut rng = ChaCha8Rng::seed_from_u64(1);
            let mut out = Vec::new();
            perceive(&params, &truth, 0.0, obstacles, &mut rng, &mut out);
            out.iter().filter(|p| p.kind == Feature::GoalPost).count()
        };
        assert_eq!(posts(&[]), 2);
        // A robot half-way to one post hides that one only.
        assert_eq!(posts(&[Point2::new(-3.2625, 0.4)]), 1);
        // A robot behind the camera hides nothing.
        assert_eq!(posts(&[Point2::new(-1.5, 0.3)]), 2);
    }

    #[test]
    fn a_flip_fixes_a_mirrored_pose() {
        let (err, _) = walk(RobotPose::new(3.0, 0.0, std::f64::consts::PI), Some(300));
        assert!(err < 0.4, "error {err}");
    }
}

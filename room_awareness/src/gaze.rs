//! Active gaze, the paper's open issue: when the confidences leave the mirror
//! undecided, or no frame has told the mirror apart for a while, ask the robot's
//! behaviour for a short glance towards the tiles that tell the pose from its
//! mirror image best and were seen least recently, within a budget of head time
//! away from the ball.

use serde::{Deserialize, Serialize};

use crate::frames::{normalize_angle, RobotPose};
use crate::histogram::Percept;
use crate::matching::{tile_distance, MatchParams};
use crate::model::BackgroundModel;
use crate::params::ParamError;

/// Active-gaze parameters.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct GazeParams {
    /// Whether the room awareness asks for glances at all.
    pub enabled: bool,
    /// Share of time the glances may take (their `hold_s` summed), 0 to 1.
    pub max_share: f64,
    /// How long a glance holds the head, seconds.
    pub hold_s: f64,
    /// Shortest time between two requests, seconds.
    pub min_interval_s: f64,
    /// Ask when no frame has told the mirror apart for this long, seconds.
    pub stale_s: f64,
    /// Farthest head yaw a glance asks for, radians.
    pub max_yaw_rad: f64,
    /// Head pitch of a glance (down positive), radians: the room above the border.
    pub pitch_rad: f64,
}

impl Default for GazeParams {
    fn default() -> Self {
        Self {
            enabled: true,
            max_share: 0.08,
            hold_s: 0.6,
            min_interval_s: 2.0,
            stale_s: 3.0,
            max_yaw_rad: 1.6,
            pitch_rad: 0.05,
        }
    }
}

impl GazeParams {
    pub fn validate(&self) -> Result<(), ParamError> {
        if !(0.0..=1.0).contains(&self.max_share) {
            return Err(ParamError::Invalid(format!(
                "gaze: max_share {} must lie in [0, 1]",
                self.max_share
            )));
        }
        for (n, v, max) in [
            ("hold_s", self.hold_s, 10.0),
            ("min_interval_s", self.min_interval_s, 600.0),
            ("stale_s", self.stale_s, 600.0),
            ("max_yaw_rad", self.max_yaw_rad, 2.1),
            ("pitch_rad", self.pitch_rad.abs(), 0.7),
        ] {
            if !(v.is_finite() && (0.0..=max).contains(&v)) {
                return Err(ParamError::Invalid(format!(
                    "gaze: {n} {v} must lie in [0, {max}]"
                )));
            }
        }
        if self.hold_s <= 0.0 {
            return Err(ParamError::Invalid("gaze: hold_s must be above 0".into()));
        }
        Ok(())
    }
}

/// A glance the room awareness asks the robot's behaviour for: the head to
/// these joint angles (yaw left positive, pitch down positive), held for
/// `hold_s`, between its looks at the ball.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct LookAt {
    pub yaw: f64,
    pub pitch: f64,
    pub hold_s: f64,
}

/// Plans the glances: when each column of tiles was last seen, the budget.
#[derive(Clone, Debug)]
pub struct GazePlanner {
    params: GazeParams,
    /// Per column: when a percept of it last arrived, seconds.
    last_seen: Vec<f64>,
    /// Head time the budget holds, seconds.
    tokens: f64,
    last_request: f64,
    /// When a frame last told the mirror apart, seconds.
    last_decisive: f64,
    last_time: Option<f64>,
}

/// Staleness is counted up to this, seconds.
const MAX_STALENESS_S: f64 = 30.0;

impl GazePlanner {
    pub fn new(params: &GazeParams, columns: u16) -> Self {
        Self {
            params: params.clone(),
            last_seen: vec![f64::NEG_INFINITY; usize::from(columns)],
            tokens: 0.0,
            last_request: f64::NEG_INFINITY,
            last_decisive: f64::NEG_INFINITY,
            last_time: None,
        }
    }

    /// One frame at `now`: what it saw, whether it told the mirror apart,
    /// whether the confidences decide the pose (the room confirms it),
    /// whether the robot can look (not fallen, not penalised); a glance to ask
    /// for, if one is due and the budget allows it.
    #[allow(clippy::too_many_arguments)]
    pub fn update(
        &mut self,
        now: f64,
        percepts: &[Percept],
        decisive: bool,
        decided: bool,
        can_look: bool,
        pose: &RobotPose,
        model: &BackgroundModel,
        matching: &MatchParams,
        n_cap: f32,
    ) -> Option<LookAt> {
        let dt = self.last_time.map_or(0.0, |t| (now - t).clamp(0.0, 1.0));
        self.last_time = Some(now);
        let p = &self.params;
        // The budget fills at `max_share` up to two glances.
        self.tokens = (self.tokens + dt * p.max_share).min(2.0 * p.hold_s);
        let geometry = model.geometry();
        for q in percepts {
            if let Some(t) = self.last_seen.get_mut(usize::from(geometry.column_of(q.tile))) {
                *t = now;
            }
        }
        if decisive {
            self.last_decisive = now;
        }
        let undecided = !decided;
        let stale = now - self.last_decisive >= p.stale_s;
        if !p.enabled
            || !can_look
            || !(undecided || stale)
            || now - self.last_request < p.min_interval_s
            || self.tokens < p.hold_s
        {
            return None;
        }
        // The column that tells the mirror apart best, weighted by how long ago
        // it was seen, within the head's reach.
        let half = i32::from(geometry.columns / 2);
        let mut best: Option<(f64, f64)> = None;
        for column in 0..geometry.columns {
            let yaw = yaw_towards(pose, geometry.surface_point(geometry.column_centre(column)));
            if yaw.abs() > p.max_yaw_rad {
                continue;
            }
            let mut distinct = 0.0;
            let mut known = 0u32;
            for row in 0..geometry.rows {
                let id = geometry.id(row, column);
                let (here, there) = (model.tile(id), model.tile(geometry.shifted(id, half)));
                if here.count > 0 && there.count > 0 {
                    distinct += f64::from(tile_distance(matching, n_cap, &here.mean, there));
                    known += 1;
                }
            }
            if known == 0 {
                continue;
            }
            let staleness = (now - self.last_seen[usize::from(column)]).min(MAX_STALENESS_S);
            let score = distinct / f64::from(known) * staleness;
            if score > 0.0 && best.is_none_or(|(s, _)| score > s) {
                best = Some((score, yaw));
            }
        }
        let (_, yaw) = best?;
        self.tokens -= p.hold_s;
        self.last_request = now;
        Some(LookAt {
            yaw,
            pitch: p.pitch_rad,
            hold_s: p.hold_s,
        })
    }
}

/// The head yaw that looks at the ground point `[x, y]` (e.g. a column's
/// [`crate::tiles::TileParams::surface_point`]) from `pose`.
pub fn yaw_towards(pose: &RobotPose, [x, y]: [f64; 2]) -> f64 {
    normalize_angle((y - pose.y()).atan2(x - pose.x()) - pose.theta())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::histogram::BINS;
    use crate::model::ModelParams;
    use crate::tiles::TileParams;

    fn percept(tile: u16, bin: usize) -> Percept {
        let mut histogram = [0.0; BINS];
        histogram[bin] = 1.0;
        Percept {
            tile,
            histogram,
            pixels: 500,
            view_angle: 0.0,
        }
    }

    #[test]
    fn an_undecided_robot_glances_towards_the_distinctive_tiles_it_saw_least_recently_within_the_budget() {
        let g = TileParams::default();
        let mut model = BackgroundModel::new(&g);
        // Every column known; its mirror image alike (same bin) except for
        // column 3 (towards +y of the centre, ahead-left of a robot facing +x).
        let half = i32::from(g.columns / 2);
        let mut all = Vec::new();
        for c in 0..g.columns {
            for r in 0..g.rows {
                let id = g.id(r, c);
                if i32::from(c) < half {
                    let mirror = g.shifted(id, half);
                    all.push(percept(id, 1));
                    all.push(percept(mirror, if c == 3 { 9 } else { 1 }));
                }
            }
        }
        model.update(&all, &ModelParams::default());
        let params = GazeParams::default();
        let mut planner = GazePlanner::new(&params, g.columns);
        let pose = RobotPose::new(-2.0, 0.0, 0.0);
        let matching = MatchParams::default();
        let mut asked = Vec::new();
        let mut t = 0.0;
        while t < 60.0 {
            if let Some(look) = planner.update(t, &[], false, false, true, &pose, &model, &matching, 50.0) {
                asked.push((t, look));
            }
            t += 0.1;
        }
        assert!(!asked.is_empty(), "an undecided robot asks");
        let spent: f64 = asked.iter().map(|(_, l)| l.hold_s).sum();
        assert!(
            spent <= 60.0 * params.max_share + 2.0 * params.hold_s,
            "{spent} s of 60"
        );
        assert!(asked
            .windows(2)
            .all(|w| w[1].0 - w[0].0 >= params.min_interval_s - 1e-9));
        let towards = yaw_towards(&pose, g.surface_point(g.column_centre(3)));
        assert!(
            (asked[0].1.yaw - towards).abs() < 1e-9,
            "{:?} vs {towards}",
            asked[0].1
        );
        assert!(asked.iter().all(|(_, l)| l.yaw.abs() <= params.max_yaw_rad));

        // A robot sure of its pose that keeps seeing decisive frames asks nothing.
        let mut planner = GazePlanner::new(&params, g.columns);
        let mut t = 0.0;
        while t < 60.0 {
            assert_eq!(
                planner.update(t, &[], true, true, true, &pose, &model, &matching, 50.0),
                None
            );
            t += 0.1;
        }
    }
}

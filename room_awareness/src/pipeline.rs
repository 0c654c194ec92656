//! One robot's room awareness per camera frame: histograms, view-direction filter,
//! confidences, behaviour controller and learning, wired together. No I/O: the
//! robot's node or the simulator feeds frames in and applies the commands.

use serde::{Deserialize, Serialize};

use crate::camera::{camera_pose_at_height, optical_axis_heading, HeadAngles, Intrinsics, TorsoTilt};
use crate::confidence::{share_per_frame, ConfidenceTracker, Confidences};
use crate::controller::{BehaviourController, Command, FlipEvidence, RobotState, MIN_FRAME_MARGIN};
use crate::filter::ViewDirectionFilter;
use crate::frames::{normalize_angle, RobotPose};
use crate::gaze::{GazePlanner, LookAt};
use crate::histogram::{HistogramExtractor, PixelRect};
use crate::matching::{best_in_window, mirror_distance, mirror_pairs, shift_distances, MIN_MIRROR_PAIRS};
use crate::model::BackgroundModel;
use crate::params::RoomAwarenessParams;
use crate::photometric::{CarpetTracker, Correction};
use crate::yuyv::YuyvImage;

/// The frame interval assumed for the first frame, seconds (a NAO's camera rate).
const FIRST_FRAME_DT_S: f64 = 1.0 / 30.0;
/// Frame intervals are taken within these bounds, seconds: a clock that jumps
/// back or a long gap must not turn a frame into no evidence or all of it.
const FRAME_DT_BOUNDS_S: [f64; 2] = [1e-3, 0.5];

/// A pose that moves farther than this between two frames has jumped (no robot
/// walks that fast), metres.
const POSE_JUMP_M: f64 = 1.0;
/// A jump that lands within this of the last pose's mirror image is the
/// self-localization flipping by itself, metres.
const MIRROR_JUMP_M: f64 = 0.5;

/// A pose set within this of another pose's mirror image in heading (besides
/// [`MIRROR_JUMP_M`] in position) is that mirror image, radians.
const MIRROR_JUMP_RAD: f64 = 0.5;

/// Whether `pose` stands at `other`'s mirror image through the centre spot,
/// within [`MIRROR_JUMP_M`].
fn at_mirror_position(pose: &RobotPose, other: &RobotPose) -> bool {
    let m = other.mirrored();
    (pose.x() - m.x()).hypot(pose.y() - m.y()) < MIRROR_JUMP_M
}

/// Whether `pose` is `other`'s mirror image: at its mirror position, and
/// within [`MIRROR_JUMP_RAD`] of its mirror heading.
fn is_mirror_image(pose: &RobotPose, other: &RobotPose) -> bool {
    at_mirror_position(pose, other)
        && normalize_angle(pose.theta() - other.mirrored().theta()).abs() < MIRROR_JUMP_RAD
}

/// A flip this module sent shows as a jump to the mirror within this time, s.
const FLIP_APPLIED_WITHIN_S: f64 = 1.0;

/// Least spread of the view-direction particles set from a new belief, radians.
const RESET_MIN_SPREAD_RAD: f64 = 0.1;

/// Time constant of the usual frame distance, seconds.
const USUAL_DISTANCE_TIME_S: f64 = 10.0;

/// What one frame brings.
#[derive(Clone, Copy, Debug)]
pub struct FrameInput<'a> {
    /// Time of the frame, seconds.
    pub time: f64,
    pub image: YuyvImage<'a>,
    /// The self-localization's current estimate.
    pub pose: RobotPose,
    pub head: HeadAngles,
    pub torso: TorsoTilt,
    /// Camera height for this frame; `None` uses the configured height.
    pub camera_height: Option<f64>,
    /// Body rotation since the previous frame from odometry (not from the
    /// self-localization), radians.
    pub odometry_rotation: f64,
    /// Image regions hidden by robots or people.
    pub occluders: &'a [PixelRect],
    pub state: RobotState,
}

impl<'a> FrameInput<'a> {
    /// A frame of a robot standing upright: no torso tilt, the configured camera
    /// height, no odometry rotation, no occluders, not fallen or penalised. Set the
    /// other fields with struct update syntax.
    pub fn new(time: f64, image: YuyvImage<'a>, pose: RobotPose, head: HeadAngles) -> Self {
        Self {
            time,
            image,
            pose,
            head,
            torso: TorsoTilt::default(),
            camera_height: None,
            odometry_rotation: 0.0,
            occluders: &[],
            state: RobotState::default(),
        }
    }
}

/// What one frame yields.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct FrameOutput {
    pub confidences: Confidences,
    pub command: Option<Command>,
    /// For a flip, the controller's rule that sent it and what its lead held.
    #[serde(default)]
    pub flip_evidence: Option<FlipEvidence>,
    /// Whether this frame was learned.
    pub trained: bool,
    /// The view centre the pose predicts, radians.
    pub view_centre: f64,
    /// Number of tiles whose histograms were used.
    pub percepts: usize,
    /// Best column shift against the model, if any could be scored.
    pub best_shift: Option<i32>,
    /// This frame's distance ratio mirrored / current (see
    /// [`crate::controller::FrameMargin`]).
    pub frame_margin: Option<f64>,
    /// How differently the model sees the tiles in view and their mirror
    /// images, against a frame's usual distance to its own tiles while the
    /// room confirms the pose (`None`: not known); a few in a hall whose ends
    /// look alike, tens where they differ.
    pub mirror_contrast: Option<f64>,
    /// The photometric correction applied to this frame.
    pub correction: Correction,
    /// A glance the robot's behaviour is asked for (active gaze), if any.
    pub look_at: Option<LookAt>,
}

/// The room-awareness module of one robot.
#[derive(Clone, Debug)]
pub struct RoomAwareness {
    params: RoomAwarenessParams,
    intrinsics: Intrinsics,
    extractor: HistogramExtractor,
    carpet: CarpetTracker,
    model: BackgroundModel,
    /// What this robot learned itself, without what it was given.
    own: BackgroundModel,
    filter: ViewDirectionFilter,
    confidence: ConfidenceTracker,
    controller: BehaviourController,
    gaze: GazePlanner,
    distances: Vec<Option<f32>>,
    last_head_yaw: Option<f64>,
    /// Time of the last frame, seconds.
    last_time: Option<f64>,
    /// The pose of the last frame, and whether the last command was a flip
    /// (whose jump to the mirrored pose is then expected).
    last_pose: Option<RobotPose>,
    flip_sent_at: Option<f64>,
    /// A frame's usual distance to its own tiles while the room confirms the
    /// pose (a moving average): the matching's noise, against which the
    /// model's two ends are told apart.
    usual_distance: Option<f64>,
    was_fallen: bool,
    training_enabled: bool,
    /// Since a fall, a penalty, a reset or jump of the self-localization or a
    /// flip, until the room confirms the pose: what the robot learns then may be
    /// the mirror image, so it learns only frames that support its pose
    /// (`controller.train_in_doubt_distance_ratio`), and those go into its
    /// working model only, not into what it teaches the team
    /// ([`Self::own_model`]).
    in_doubt: bool,
    /// The time of the last event that put the pose in doubt.
    doubt_since: f64,
    /// The room has confirmed a pose at some time: until then what is learned
    /// in doubt is not judged (nothing to judge it by; a robot whose software
    /// reports a reset on its first frame learns its room as any other).
    ever_confirmed: bool,
}

impl RoomAwareness {
    /// A module with an empty model. `params` must be validated.
    pub fn new(params: &RoomAwarenessParams) -> Self {
        Self {
            params: params.clone(),
            intrinsics: Intrinsics::from_params(&params.camera),
            extractor: HistogramExtractor::new(&params.histogram, &params.tiles),
            carpet: CarpetTracker::new(&params.photometric),
            model: BackgroundModel::new(&params.tiles),
            own: BackgroundModel::new(&params.tiles),
            filter: ViewDirectionFilter::new(&params.filter),
            confidence: ConfidenceTracker::new(&params.confidence),
            controller: BehaviourController::new(&params.controller),
            gaze: GazePlanner::new(&params.gaze, params.tiles.columns),
            distances: Vec::with_capacity(usize::from(params.tiles.columns)),
            last_head_yaw: None,
            last_time: None,
            last_pose: None,
            flip_sent_at: None,
            usual_distance: None,
            was_fallen: false,
            training_enabled: true,
            in_doubt: false,
            doubt_since: f64::NEG_INFINITY,
            ever_confirmed: false,
        }
    }

    pub fn params(&self) -> &RoomAwarenessParams {
        &self.params
    }

    pub fn model(&self) -> &BackgroundModel {
        &self.model
    }

    /// What this robot learned itself (since it started, or since its model was
    /// found mirrored), without the tiles it was given and without the frames
    /// learned while its pose was in doubt ([`Self::in_doubt`]): what it
    /// contributes to a team, so that the team hears each robot's own view, not
    /// its own echo nor a mirror image.
    pub fn own_model(&self) -> &BackgroundModel {
        &self.own
    }

    /// Whether the pose is in doubt: since a fall, a penalty, a reset or jump of
    /// the self-localization or a flip, until the room confirms the pose. Frames
    /// learned meanwhile stay out of [`Self::own_model`].
    pub fn in_doubt(&self) -> bool {
        self.in_doubt
    }

    /// The frame time of the latest event that put the pose in doubt (a fall,
    /// a penalty, a reset or jump of the self-localization, a flip); minus
    /// infinity before any.
    pub fn doubt_since(&self) -> f64 {
        self.doubt_since
    }

    /// An event that can mirror a robot at `now`: the pose is in doubt.
    fn doubt(&mut self, now: f64) {
        self.in_doubt = true;
        self.doubt_since = now;
    }

    /// Replaces the model (a venue's saved model, or the team's merged one).
    pub fn set_model(&mut self, model: BackgroundModel) -> Result<(), crate::model::ModelError> {
        model.check_geometry(&self.params.tiles)?;
        self.model = model;
        Ok(())
    }

    /// Replaces a model that was learned at the mirrored pose by `model` (the
    /// team's) at time `now`: the view direction and the confidences start afresh,
    /// and learning waits until the new model confirms the pose (see
    /// [`BehaviourController::suspend_training`]).
    pub fn replace_mirrored_model(
        &mut self,
        model: BackgroundModel,
        now: f64,
    ) -> Result<(), crate::model::ModelError> {
        self.set_model(model)?;
        self.own = BackgroundModel::new(&self.params.tiles);
        self.filter.reset();
        self.confidence.reset();
        self.controller.suspend_training(now);
        Ok(())
    }

    pub fn filter(&self) -> &ViewDirectionFilter {
        &self.filter
    }

    /// `D(s)` of the last frame for every column shift.
    pub fn distances(&self) -> &[Option<f32>] {
        &self.distances
    }

    pub fn extractor(&self) -> &HistogramExtractor {
        &self.extractor
    }

    /// Stops or resumes learning regardless of the controller (e.g. the game is not
    /// being played).
    pub fn set_training_enabled(&mut self, enabled: bool) {
        self.training_enabled = enabled;
    }

    /// Processes one frame. Every rate-dependent step (motion noise, the
    /// weight of the evidence, injection, smoothing) scales with the time since
    /// the last frame, so the behaviour in time is the same at any frame rate.
    pub fn update(&mut self, input: &FrameInput<'_>) -> FrameOutput {
        let gap_s = self.last_time.map(|t| input.time - t);
        let dt = gap_s
            .unwrap_or(FIRST_FRAME_DT_S)
            .clamp(FRAME_DT_BOUNDS_S[0], FRAME_DT_BOUNDS_S[1]);
        self.last_time = Some(input.time);
        let height = input.camera_height.unwrap_or(self.params.camera.height_m);
        let camera = camera_pose_at_height(
            &input.pose,
            input.head,
            input.torso,
            height,
            self.params.camera.mount_pitch_deg.to_radians(),
        );
        let position = input.pose.position();
        let heading = optical_axis_heading(&camera);
        let view_centre = self.params.tiles.azimuth_of_ray(position, heading);

        // A fall loses the view direction: start the filter afresh.
        if input.state.fallen && !self.was_fallen {
            self.filter.reset();
            self.confidence.reset();
        }
        self.was_fallen = input.state.fallen;
        if input.state.fallen || input.state.penalised || input.state.localization_reset {
            self.doubt(input.time);
        }
        // A jump of the pose that no command asked for: the self-localization
        // moved its estimate to another cluster. To its mirror image, what was
        // the mirrored pose is now the current one (as after a flip); elsewhere
        // the confidences start afresh. Either way a lead held so far was about
        // the old pose.
        if let (Some(last), false) = (self.last_pose, input.state.localization_reset) {
            let p = input.pose;
            if (p.x() - last.x()).hypot(p.y() - last.y()) > POSE_JUMP_M {
                let to_mirror = at_mirror_position(&p, &last);
                // A robot's software applies a command within a few frames.
                let expected = self
                    .flip_sent_at
                    .is_some_and(|t| (0.0..=FLIP_APPLIED_WITHIN_S).contains(&(input.time - t)));
                self.doubt(input.time);
                match (to_mirror, expected) {
                    // The flip this module asked for: already accounted for.
                    (true, true) => {}
                    (true, false) => {
                        self.confidence.swap();
                        self.controller.pose_jumped();
                    }
                    (false, _) => {
                        self.confidence.reset();
                        self.controller.pose_jumped();
                    }
                }
                self.flip_sent_at = None;
            }
        }
        // A self-localization set anew: the robot knows its view direction only
        // through that belief, right or wrong; unless it was set to the mirror
        // image of a pose the room had confirmed while nobody moved the robot:
        // the room's view direction, which a reset does not move, then says the
        // new pose is the mirror image (as after a jump there).
        if input.state.localization_reset {
            // A fall or a penalty in an earlier frame already ended the
            // confirmation; this frame's the controller has not seen yet.
            let seen_through = self.controller.carries_a_reset()
                && !input.state.fallen
                && !input.state.penalised
                && gap_s.is_some_and(|g| g <= FRAME_DT_BOUNDS_S[1])
                && self
                    .last_pose
                    .is_some_and(|last| is_mirror_image(&input.pose, &last));
            if seen_through {
                self.controller.reset_to_mirror_image(input.time);
                self.confidence.swap();
            } else {
                let sigma = input.state.heading_spread.max(RESET_MIN_SPREAD_RAD);
                self.filter.set_around(view_centre, sigma);
                self.confidence.reset();
            }
        }
        self.last_pose = Some(input.pose);

        // Motion: head and body rotation since the last frame, linearised at the
        // current view centre.
        let yaw_change = self.last_head_yaw.map_or(0.0, |y| input.head.yaw - y);
        self.last_head_yaw = Some(input.head.yaw);
        let rotation = input.odometry_rotation + yaw_change;
        let view_motion =
            normalize_angle(view_centre - self.params.tiles.azimuth_of_ray(position, heading - rotation));
        self.filter.predict(view_motion, dt);

        let mut out = FrameOutput {
            view_centre,
            ..FrameOutput::default()
        };
        if input.state.fallen {
            out.confidences = self.confidence.get();
            let _ = self
                .controller
                .update(input.time, out.confidences, None, &input.state);
            return out;
        }

        // Photometric normalisation against the model's carpet colour.
        let intrinsics = self
            .intrinsics
            .scaled_to(input.image.width(), input.image.height());
        let measured = if self.params.photometric.enabled {
            self.carpet
                .measure(&input.image, &intrinsics, &camera, input.occluders)
        } else {
            None
        };
        out.correction = self.carpet.update(self.model.carpet(), measured, dt);
        self.extractor.set_correction(out.correction);
        let percepts = self
            .extractor
            .extract(&input.image, &intrinsics, &camera, input.occluders);
        out.percepts = percepts.len();
        shift_distances(
            &self.params.matching,
            self.params.model.n,
            &self.model,
            percepts,
            &mut self.distances,
        );
        out.best_shift = self
            .filter
            .correct(view_centre, &self.distances, out.percepts, dt);
        out.confidences = self.confidence.update(&self.filter, view_centre, dt);
        let half_turn = i32::from(self.params.tiles.columns / 2);
        let frame_margin = match (
            best_in_window(&self.distances, 0, 1),
            best_in_window(&self.distances, half_turn, 1),
        ) {
            (Some((_, here)), Some((_, there))) => Some(f64::from(there) / f64::from(here).max(1e-9)),
            // The model cannot score the current pose (new ground) but the best of
            // all shifts is the half turn: the frame contradicts the pose. Where
            // it matches the mirrored pose's tiles as closely as a frame usually
            // matches its own, the usual distance stands in for the one at the
            // current pose (a margin of at most 1, scoring both poses); a looser
            // match is only new ground (0), which carries no flip alone
            // (`controller.flip_min_frames_scoring_both`).
            (None, Some((_, there))) if out.best_shift.is_some_and(|s| (s.abs() - half_turn).abs() <= 1) => {
                Some(new_ground_margin(f64::from(there), self.usual_distance))
            }
            _ => None,
        };
        out.frame_margin = frame_margin;
        let (matching, n_cap) = (&self.params.matching, self.params.model.n);
        let contrast = frame_mirror_contrast(
            self.distances.first().copied().flatten().is_some(),
            self.distances
                .get(usize::from(self.params.tiles.columns / 2))
                .copied()
                .flatten()
                .is_some(),
            || mirror_distance(matching, n_cap, &self.model, percepts, half_turn),
            || mirror_pairs(&self.model, half_turn),
            self.usual_distance,
            input.state.team_mirrored_support >= self.params.controller.team_new_ground_support,
        );
        out.mirror_contrast = contrast;
        let c = &self.params.controller;
        let confirmed = out.confidences.current >= c.purge_confidence
            && out.confidences.current - out.confidences.mirrored >= c.min_lead;
        if let (true, Some(here)) = (confirmed, self.distances.first().copied().flatten()) {
            let a = share_per_frame(dt, USUAL_DISTANCE_TIME_S);
            let here = f64::from(here);
            self.usual_distance = Some(self.usual_distance.map_or(here, |u| u + a * (here - u)));
        }

        let decision = self.controller.update_with_contrast(
            input.time,
            out.confidences,
            frame_margin,
            contrast,
            &input.state,
        );
        out.command = decision.command;
        out.flip_evidence = decision.flip_evidence;
        let decided = confirmed;
        let decisive = frame_margin.is_some_and(|m| m > 0.0)
            && self.controller.frame_tells_apart(frame_margin, contrast);
        out.look_at = self.gaze.update(
            input.time,
            percepts,
            decisive,
            decided,
            !input.state.penalised,
            &input.pose,
            &self.model,
            &self.params.matching,
            self.params.model.n,
        );
        if decision.command == Some(Command::FlipPose) {
            self.confidence.swap();
            self.flip_sent_at = Some(input.time);
            self.in_doubt = true;
            self.doubt_since = input.time;
        } else if self.controller.pose_confirmed() {
            self.in_doubt = false;
            self.ever_confirmed = true;
        }
        let strict =
            self.in_doubt && self.ever_confirmed && input.time - self.doubt_since < c.post_fall_pause_s;
        let learnable = !strict
            || learnable_in_doubt(
                best_in_window(&self.distances, 0, 1).map(|(_, d)| f64::from(d)),
                best_in_window(&self.distances, half_turn, 1).map(|(_, d)| f64::from(d)),
                self.usual_distance,
                c.train_min_frame_margin,
                c.train_in_doubt_distance_ratio,
            );
        if decision.train && self.training_enabled && learnable {
            if self.model.carpet().is_none() && self.params.photometric.enabled {
                // The first frame learned sets the lighting the model is kept in.
                self.model.set_carpet(measured);
            }
            self.model.update(self.extractor.percepts(), &self.params.model);
            if !self.in_doubt {
                self.own.set_carpet(self.model.carpet());
                self.own.update(self.extractor.percepts(), &self.params.model);
            }
            out.trained = true;
        }
        out
    }
}

/// A frame's mirror contrast (see [`FrameOutput::mirror_contrast`]) from
/// whether the model scored it at the current pose (`here`) and at the
/// mirrored one (`there`), the model's own distance between the tiles in view
/// and their mirror images (`in_view`; `None`: too few of them known with
/// theirs), how many tiles the model knows with their mirror images (`pairs`)
/// and a frame's usual distance to its own tiles (`usual`), and whether the
/// team's support for a mirror stands in for the frames' own evidence
/// (`team_backs_mirror`, see `controller.team_new_ground_support`).
fn frame_mirror_contrast(
    here: bool,
    there: bool,
    in_view: impl FnOnce() -> Option<f32>,
    pairs: impl FnOnce() -> usize,
    usual: Option<f64>,
    team_backs_mirror: bool,
) -> Option<f64> {
    match (here, there) {
        // The tiles in view against their mirror images, over a frame's usual
        // distance to its own tiles (not known before the room first
        // confirmed the pose: the frame goes by its margin).
        (true, _) => match in_view() {
            Some(mirror) => usual.map(|u| f64::from(mirror) / u.max(1e-9)),
            // Too few of the tiles in view known with their mirror images:
            // the frame's margin compares different tiles at the two poses.
            // Once the model knows both ends that says nothing of the mirror
            // (0); a model of one end goes by the frame, and so does a robot
            // whose team backs a mirror (a robot that learned mirrored, given
            // the team's model of ends it saw little of).
            None => (pairs() >= MIN_MIRROR_PAIRS && !team_backs_mirror).then_some(0.0),
        },
        // New ground at the current pose matches the end it resembles: once
        // the model knows both ends of the hall it says nothing of the mirror
        // (a contrast of 0); a model of one end cannot tell how alike they are
        // and goes by the frame (the paper's way).
        (false, true) => (pairs() >= MIN_MIRROR_PAIRS).then_some(0.0),
        (false, false) => None,
    }
}

/// Whether a frame may be learned while the pose is in doubt (see
/// [`crate::controller::ControllerParams::train_in_doubt_distance_ratio`]),
/// from its distances to the model's tiles at the current pose (`here`) and
/// at the mirrored one (`there`), `None` where the model does not know them,
/// and a frame's usual distance to its own tiles (`usual`; `None`: the room
/// never confirmed a pose, nothing to judge by).
fn learnable_in_doubt(
    here: Option<f64>,
    there: Option<f64>,
    usual: Option<f64>,
    min_margin: f64,
    ratio: f64,
) -> bool {
    let Some(u) = usual.filter(|_| ratio > 0.0) else {
        return true;
    };
    match (here, there) {
        (Some(h), Some(t)) => t >= min_margin * h,
        (Some(h), None) => h <= ratio * u,
        (None, _) => false,
    }
}

/// Tile distances below this are rounding: the histograms are the same.
const SAME_HISTOGRAMS_DISTANCE: f64 = 1e-6;

/// The margin of a frame on new ground whose best match is the mirrored pose
/// at distance `there`: `there` over the frame's usual distance to its own
/// tiles where that is at most 1 (at least [`MIN_FRAME_MARGIN`]), else
/// 0 (see [`crate::controller::FrameMargin`]).
fn new_ground_margin(there: f64, usual: Option<f64>) -> f64 {
    match usual.map(|u| u.max(SAME_HISTOGRAMS_DISTANCE)) {
        Some(u) if there <= u => (there / u).clamp(MIN_FRAME_MARGIN, 1.0),
        _ => 0.0,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn in_doubt_a_frame_is_learned_only_where_it_supports_the_current_pose() {
        let learn = |here, there, usual| learnable_in_doubt(here, there, usual, 1.05, 3.0);
        // Scored at both poses: it must match the current one better.
        assert!(learn(Some(1.0), Some(1.1), Some(1.0)));
        assert!(!learn(Some(1.0), Some(1.0), Some(1.0)));
        // Known at the current pose only: the tiles it believes it sees.
        assert!(learn(Some(3.0), None, Some(1.0)));
        assert!(!learn(Some(3.1), None, Some(1.0)));
        // Ground the model does not know at the current pose: not learned,
        // however unlike the mirror image it is.
        assert!(!learn(None, Some(0.5), Some(1.0)));
        assert!(!learn(None, Some(30.0), Some(1.0)));
        assert!(!learn(None, None, Some(1.0)));
        // The room never confirmed a pose: nothing to judge by.
        assert!(learn(None, Some(0.1), None));
        assert!(learn(Some(2.0), Some(1.0), None));
        // Off: everything.
        assert!(learnable_in_doubt(Some(2.0), Some(1.0), Some(1.0), 1.05, 0.0));
    }

    #[test]
    fn new_ground_scores_both_poses_only_where_it_matches_the_mirror_as_closely_as_frames_match_their_own_tiles(
    ) {
        // As close as usual or closer: a margin of at most 1 that the
        // controller counts as scoring both poses.
        assert!((new_ground_margin(2.0, Some(4.0)) - 0.5).abs() < 1e-12);
        assert_eq!(new_ground_margin(4.0, Some(4.0)), 1.0);
        // Looser than usual, or no usual distance yet: only new ground.
        assert_eq!(new_ground_margin(4.1, Some(4.0)), 0.0);
        assert_eq!(new_ground_margin(0.1, None), 0.0);
        // The same histograms (distances of rounding): the strongest margin
        // the controller takes, not 0.
        assert_eq!(new_ground_margin(1e-11, Some(5e-13)), 1e-3);
    }

    #[test]
    fn a_frame_whose_tiles_the_model_knows_too_little_with_their_mirror_images_tells_nothing_of_the_mirror_once_the_model_knows_both_ends(
    ) {
        let both_ends = || MIN_MIRROR_PAIRS;
        let one_end = || MIN_MIRROR_PAIRS - 1;
        // Known with their mirror images: their distance over the usual one.
        assert_eq!(
            frame_mirror_contrast(true, true, || Some(6.0), both_ends, Some(2.0), false),
            Some(3.0)
        );
        // No usual distance yet: not known, the frame goes by its margin.
        assert_eq!(
            frame_mirror_contrast(true, true, || Some(6.0), both_ends, None, false),
            None
        );
        // Scored at both poses over different tiles: nothing of the mirror
        // once the model knows both ends, its margin alone for a model of one.
        assert_eq!(
            frame_mirror_contrast(true, true, || None, both_ends, Some(2.0), false),
            Some(0.0)
        );
        assert_eq!(
            frame_mirror_contrast(true, true, || None, one_end, Some(2.0), false),
            None
        );
        // Unless the team backs a mirror: the frame goes by its margin.
        assert_eq!(
            frame_mirror_contrast(true, true, || None, both_ends, Some(2.0), true),
            None
        );
        // New ground at the current pose likewise.
        assert_eq!(
            frame_mirror_contrast(false, true, || Some(6.0), both_ends, Some(2.0), false),
            Some(0.0)
        );
        assert_eq!(
            frame_mirror_contrast(false, true, || Some(6.0), one_end, Some(2.0), false),
            None
        );
        assert_eq!(
            frame_mirror_contrast(false, false, || Some(6.0), both_ends, Some(2.0), false),
            None
        );
    }
}

//! The behaviour controller: turns the confidences and the robot's state into the
//! paper's three commands for the self-localization, and decides when the
//! background may be learned.
//!
//! * *flip pose* when the mirrored pose has held a clear lead for `hold_s` (or the
//!   team says the robot is mirrored: its ball is its teammates' turned by half
//!   a circle, `team_flip_support`; however sure the room is,
//!   `team_flip_after_room_tells`), unless the team confirms its pose; for
//!   `confirmed_hold_s` instead when the room has confirmed the current pose
//!   since the last event that can mirror a robot (a fall, a penalty, a reset
//!   or jump of the self-localization, a flip, a model replaced): a
//!   self-localization that has been tracking a confirmed pose all
//!   along does not turn by half a circle, so a short contrary view (a wall seen
//!   from close by, unlike where it was learned) is not taken for a mirror; the
//!   frames of the lead must contradict the pose where the model tells its ends
//!   apart (`flip_min_contradiction`, `flip_min_mirror_contrast`; in doubt
//!   `flip_min_contradiction_in_doubt`, on a confirmed pose
//!   `flip_min_contradiction_confirmed`; their strength from the frames that
//!   score both poses, `flip_strength_from_frames_scoring_both`), or, in
//!   doubt, favour the mirror
//!   clearly for `flip_lasting_s` (sooner, from `flip_lasting_min_s`, on frames
//!   that favour it more), or follow a reset of the self-localization to the
//!   mirror image of a pose the room had confirmed, the robot not moved
//!   (`flip_reset_to_mirror_of_confirmed`); once the room has
//!   confirmed the pose for `flip_confirmed_lock_s` in all since such an
//!   event, or the team's word set it and the robot has not fallen, been
//!   penalised or had its self-localization reset since, only the team's word
//!   flips it;
//! * *purge reflection* when the current pose has held a clear lead and the
//!   self-localization still keeps particles in the reflection;
//! * *reset orientation* when the robot gets up after a fall.
//!
//! At most one command per cycle (flip and purge never together), and none within
//! `cooldown_s` of the last flip or purge.

use serde::{Deserialize, Serialize};

use crate::confidence::Confidences;
use crate::params::ParamError;

/// A command for the self-localization.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub enum Command {
    /// Mirror every pose hypothesis: (x, y, θ) → (−x, −y, θ+π).
    FlipPose,
    /// Drop the hypotheses in the mirrored cluster.
    PurgeReflection,
    /// Keep the position beliefs, forget the orientation.
    ResetOrientation,
}

/// Why a flip was sent: which of the controller's rules found the mirrored
/// pose's lead enough (logged with the command, so a team can tell a flip on
/// clear frames from one on seconds of weak ones or on the team's word).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub enum FlipReason {
    /// The frames of the hold contradicted the pose where the model tells its
    /// ends apart ([`ControllerParams::flip_min_contradiction`]), or that gate is
    /// off.
    Contradicted,
    /// A lasting lead in doubt whose frames favoured the mirror clearly
    /// ([`ControllerParams::flip_lasting_s`]).
    Lasting,
    /// The team said the robot is mirrored
    /// ([`ControllerParams::team_flip_support`]).
    Team,
    /// The self-localization was set to the mirror image of a pose the room
    /// had confirmed, the robot not moved since
    /// ([`ControllerParams::flip_reset_to_mirror_of_confirmed`]).
    ResetToMirror,
}

/// Why a flip was sent: the rule, and what the mirrored pose's lead held
/// then: how long, and how strongly its frames favoured the mirrored pose
/// (geometric mean of the frame margins, inverted: 4 means the frames matched
/// the mirrored pose 4 times better).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct FlipEvidence {
    /// The rule that sent the flip.
    pub reason: FlipReason,
    /// Since when the mirrored pose led, seconds before the flip.
    pub held_s: f64,
    /// Frames that counted towards [`ControllerParams::flip_min_contradiction`].
    pub frames: u32,
    /// Their geometric-mean contradiction, over those that weigh in it (see
    /// [`ControllerParams::flip_strength_from_frames_scoring_both`]; 1 when
    /// there were none).
    pub contradiction: f64,
    /// Frames that counted towards [`ControllerParams::flip_lasting_s`].
    pub lasting_frames: u32,
    /// Their geometric-mean contradiction (1 when there were none).
    pub lasting_contradiction: f64,
    /// Whether the room had confirmed the pose since the last event that can
    /// mirror a robot.
    pub confirmed: bool,
    /// How long in all the room had confirmed the current pose since that
    /// event, seconds.
    pub confirmed_s: f64,
}

/// What the room awareness can tell a self-localization to do.
pub trait SelfLocalization {
    fn flip_pose(&mut self);
    fn purge_reflection(&mut self);
    fn reset_orientation(&mut self);
    /// Dispatches a command.
    fn apply(&mut self, command: Command) {
        match command {
            Command::FlipPose => self.flip_pose(),
            Command::PurgeReflection => self.purge_reflection(),
            Command::ResetOrientation => self.reset_orientation(),
        }
    }
}

/// The robot's state as the controller needs it.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct RobotState {
    pub fallen: bool,
    pub penalised: bool,
    /// Position spread of the self-localization (standard deviation), metres.
    pub localization_spread: f64,
    /// Share of the self-localization's hypotheses nearer the mirrored pose than the
    /// estimate.
    pub reflection_share: f64,
    /// Circular standard deviation of the self-localization's headings, radians.
    pub heading_spread: f64,
    /// The team server's support for this robot being mirrored, in [0, 1] (its
    /// ball is the teammates' ball mirrored, its model the team's turned).
    pub team_mirrored_support: f64,
    /// The team server finds this robot's ball where its teammates see the ball
    /// (away from the centre): its pose is not mirrored, and no flip is sent.
    pub team_confirms_pose: bool,
    /// The self-localization was set or reset since the last frame (started,
    /// placed, kidnapped, put back from a penalty), not by a command of the room
    /// awareness: the view direction is then what the new belief predicts, and
    /// nothing tracked before carries over.
    #[serde(default)]
    pub localization_reset: bool,
}

/// What the current frame alone says: the ratio of the model distance at the
/// mirrored pose to the one at the current pose (above 1: the frame supports the
/// current pose); for a frame on ground the model does not know at the current
/// pose that matches the mirrored pose best (new ground), its distance there
/// over a frame's usual distance to its own tiles where it matches as closely
/// as that, else 0; `None` where the model cannot score both.
pub type FrameMargin = Option<f64>;

/// The strongest contradiction one frame can bring: margins below this count
/// as this (and above its inverse as its inverse), so that no single frame
/// outweighs a hold.
pub const MIN_FRAME_MARGIN: f64 = 1e-3;

/// See [`BehaviourController::frame_tells_apart`]: a mirrored robot's frame
/// matches its tiles about as much worse as the model's two ends differ
/// (margin about 1 / contrast).
pub const IN_DOUBT_MAX_MARGIN_CONTRAST: f64 = 1.0;

/// Controller parameters.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ControllerParams {
    /// The mirrored pose's confidence needed for a flip.
    pub flip_confidence: f64,
    /// The current pose's confidence needed for a purge.
    pub purge_confidence: f64,
    /// Lead of the winning confidence over the other one.
    pub min_lead: f64,
    /// How long a lead must hold before a command, seconds.
    pub hold_s: f64,
    /// No flip or purge within this time of the last one, seconds.
    pub cooldown_s: f64,
    /// A purge needs at least this share of hypotheses in the reflection.
    pub purge_min_reflection_share: f64,
    /// No learning while the self-localization's spread exceeds this, metres.
    pub max_train_spread_m: f64,
    /// Learn only while the current pose is not contradicted: the mirrored pose
    /// leads by less than `min_lead` and the frame itself matches the model at the
    /// current pose at least `train_min_frame_margin` times better than at the
    /// mirrored one (or cannot be scored at both). The paper learns whenever the
    /// robot stands and plays, which lets a mirrored robot learn a mirrored room.
    pub train_only_when_consistent: bool,
    /// See `train_only_when_consistent`.
    pub train_min_frame_margin: f64,
    /// While the pose is in doubt (since a fall, a penalty, a reset or jump of
    /// the self-localization or a flip, until the room confirms the pose; for
    /// at most `post_fall_pause_s`), a frame is learned only where it supports
    /// the current pose: scored at both poses, it must match the current one
    /// at least `train_min_frame_margin` times better; on ground known at the
    /// current pose only, its distance there must be at most this many times a
    /// frame's usual distance to its own tiles; ground the model does not know
    /// at the current pose is not learned. A mirrored robot sees, where it
    /// believes it looks, the other end (or, from a place the model was not
    /// learned from, something like nothing it knows): learning that writes
    /// the room's mirror image into the model, which then confirms the wrong
    /// pose and makes the two ends alike. Before the room first confirmed a
    /// pose (held it for `hold_s`) there is nothing to judge by, and every
    /// frame goes by the usual rules. 0 turns it off (the paper has no such rule).
    pub train_in_doubt_distance_ratio: f64,
    /// After getting up, no learning until the current pose's confidence reaches
    /// this (or `post_fall_pause_s` passed).
    pub post_fall_confidence: f64,
    /// Longest learning pause after getting up, seconds.
    pub post_fall_pause_s: f64,
    /// No flip or purge while the self-localization's heading spread exceeds
    /// this, radians: with the heading unsettled (after a fall or an orientation
    /// reset) a mismatch of the view says nothing about the mirror.
    pub max_command_heading_spread_rad: f64,
    /// The team's support for a mirror that stands for a lead of the mirrored pose
    /// while the robot's own confidence in its pose is below `flip_confidence`
    /// (or, with `team_flip_until_room_tells`, while the room has not told the
    /// pose from its mirror since the last event that can mirror a robot).
    pub team_flip_support: f64,
    /// The team's word (`team_flip_support`) flips the pose however confident
    /// the room is in it, until a frame since the last event that can mirror
    /// a robot (a fall, a penalty, a reset or jump of the self-localization, a
    /// flip, a replaced model, or the start) told the pose from its mirror: it
    /// matched the current pose at least `flip_min_contradiction` times
    /// better where the model tells its two ends apart, or where their
    /// contrast is not known (see [`BehaviourController::frame_tells_apart`]).
    /// A robot that lost its pose by the opponent goal, its head on the ball,
    /// sees ground the model knows at one of the two poses only, or nothing
    /// that tells the ends apart: its room's confidence in the wrong pose
    /// rises on frames that cannot tell and used to hold the team's word off
    /// for tens of seconds (`docs/challenge.md`, fourteenth session). false:
    /// the room's confidence always holds it off (the paper has no team).
    pub team_flip_until_room_tells: bool,
    /// The team's word (`team_flip_support`: the robot's ball where its
    /// teammates see the ball turned by half a circle) flips the pose however
    /// confident the room is in it and whatever the room's frames told since
    /// the last event; a pose it set is then flipped by the team's word only
    /// (not by the room's own lead) until the robot falls, is penalised or its
    /// self-localization is reset. A
    /// substitute put down at a touchline, or a robot put down far from where
    /// it learned, sees the hall from where its model knows little, and its
    /// frames can favour the wrong pose clearly: the room then told the pose
    /// apart, wrongly, held the team's word off for tens of seconds, and
    /// flipped back a pose the team's word had set (`docs/challenge.md`,
    /// twenty-fourth session). false: `team_flip_until_room_tells` decides,
    /// and the room's lead may flip any pose it has not locked.
    pub team_flip_after_room_tells: bool,
    /// After an event that can mirror a robot (a fall, a penalty, a reset or
    /// jump of the self-localization, a flip, a replaced model; not the
    /// start, where the robot stands where the rules put it), the room
    /// confirms the current pose (see `confirmed_hold_s`) only once a frame
    /// since the event told the pose from its mirror (as for
    /// `team_flip_until_room_tells`): a confidence lead alone does not
    /// confirm it. A robot that lost its pose can see, for tens of seconds,
    /// frames that score the believed pose only (`docs/challenge.md`,
    /// seventeenth session); the view-direction filter then settles there
    /// and the room's confidence rises on frames that cannot tell (a
    /// confirmation that used to end the in-doubt rules: `flip_lasting_s`,
    /// `flip_min_mirror_contrast_in_doubt`). false: the confidences alone
    /// confirm (the paper has no such rule).
    pub confirm_only_when_told_apart: bool,
    /// How long the mirrored pose's own lead must hold for a flip once the room
    /// has confirmed the current pose (its confidence at `purge_confidence` with
    /// a lead of `min_lead` for `hold_s`) and nothing happened since that can
    /// mirror a robot, seconds; at most `hold_s` turns it off (the paper has no
    /// such rule).
    pub confirmed_hold_s: f64,
    /// A flip on the room's own lead needs the frames of its hold to contradict
    /// the pose: the geometric mean of their frame margins (how much better a
    /// frame matches the model at the current pose than at the mirrored one)
    /// at most `1 / flip_min_contradiction`, over at least
    /// `flip_min_scored_frames` scored frames. A
    /// hall whose two ends look alike leads the view-direction filter one way
    /// or the other by chance; its frames match both poses alike, and then
    /// the robot does nothing. 0 turns it off (the paper has no such rule).
    pub flip_min_contradiction: f64,
    /// [`Self::flip_min_contradiction`] while the pose is in doubt (not
    /// confirmed since the last event that can mirror a robot), where a flip
    /// waits `hold_s` only: at least this, or `flip_min_contradiction` where
    /// that is more. A few frames over half a second that favour the mirror
    /// by a quarter are what a right robot sees by chance in a hall whose two
    /// ends look alike, about as often as a mirrored one sees them; twice, as
    /// a lasting lead's frames must (`flip_lasting_min_contradiction`), is
    /// rarer by chance (`docs/challenge.md`, eighteenth session). 0: as
    /// `flip_min_contradiction`.
    pub flip_min_contradiction_in_doubt: f64,
    /// [`Self::flip_min_contradiction`] once the room has confirmed the
    /// current pose since the last event that can mirror a robot, where a
    /// flip waits `confirmed_hold_s`: at least this, or
    /// `flip_min_contradiction` where that is more. A pose the room
    /// confirmed is less likely mirrored than one in doubt, and a hall whose
    /// two ends look alike can lead a right robot's frames towards the
    /// mirror for seconds: such leads, at 1.75 to 8.4 times (median 2.8),
    /// sent 18 of the 39 wrong flips in the near-symmetric halls
    /// (`docs/challenge.md`, nineteenth session). 0: as
    /// `flip_min_contradiction`.
    pub flip_min_contradiction_confirmed: f64,
    /// Once the room has confirmed the current pose this long in all since the
    /// last event that can mirror a robot, seconds, its own lead no longer
    /// flips the pose (the team's word still does): a self-localization that
    /// tracked a pose the room kept confirming does not turn by half a circle
    /// unseen, so a lead against it is likelier the room's error. A robot that
    /// an event left mirrored and whose room confirmed the mirror image by
    /// mistake mostly does so for seconds; one whose room confirmed it this
    /// long stays mirrored until the team says so (what that costs is in
    /// `docs/challenge.md`). 0 turns it off.
    pub flip_confirmed_lock_s: f64,
    /// See `flip_min_contradiction`.
    pub flip_min_scored_frames: u32,
    /// Of the frames counted towards `flip_min_contradiction`, at least this
    /// many must score both poses (a margin above 0): frames on new ground
    /// alone carry no flip. New ground that matches the mirrored pose best is
    /// what a mirrored robot sees, and also what a right one sees turning to
    /// a part of the hall it never learned that resembles the part opposite;
    /// a frame of tiles known at both poses tells them apart, and so does new
    /// ground that matches the mirrored pose's tiles as closely as a frame
    /// usually matches its own (see [`FrameMargin`]). 0 turns it off.
    pub flip_min_frames_scoring_both: u32,
    /// The strength of a flip's frames (their geometric-mean contradiction
    /// against `flip_min_contradiction` and the in-doubt and confirmed gates)
    /// comes from the frames that score both poses only; a frame on new
    /// ground that matches the mirror image loosely (margin 0) counts
    /// towards `flip_min_scored_frames` but weighs nothing. Such a frame is
    /// what a right robot sees turning to ground it never learned whose
    /// mirror image it did, and it used to count as the strongest
    /// contradiction a frame can bring (`MIN_FRAME_MARGIN`): 38 of them with
    /// one frame favouring the mirror 8.4 times made a contradiction of 885
    /// and flipped a right robot (`docs/challenge.md`, twentieth session).
    /// Where the team's support reaches `team_new_ground_support`, or with
    /// `flip_min_frames_scoring_both` at 0, new ground weighs as before.
    /// false: they count so (the paper has no frame gate).
    pub flip_strength_from_frames_scoring_both: bool,
    /// The team's support for this robot being mirrored at or above this
    /// stands in for the frames scoring both poses of
    /// `flip_min_frames_scoring_both`: new ground that matches the mirrored
    /// pose is then what the team's own evidence says it is (a robot that
    /// learned the room turned, whose team knows little of the end it
    /// believes it faces).
    pub team_new_ground_support: f64,
    /// A frame's margin counts towards `flip_min_contradiction` only where the
    /// model tells the mirror apart: its own distance between the tiles in view
    /// and their mirror images at least this many times the frame's distance to
    /// its tiles at the current pose (for a frame on ground the model does not
    /// know at the current pose: between all tiles it knows at both, against
    /// the frame's distance at the mirrored pose). In a hall whose ends look
    /// alike a frame matches the better-learned end better, whichever it is,
    /// and new ground matches the end it resembles. 0: every scored frame
    /// counts.
    pub flip_min_mirror_contrast: f64,
    /// [`Self::flip_min_mirror_contrast`] while the room has not confirmed the
    /// current pose since the last event that can mirror a robot (a fall, a
    /// penalty, a reset or jump of the self-localization, a flip, a replaced
    /// model, or the start), for a frame that matches the mirrored pose
    /// better by at least as much as the model's ends differ (see
    /// [`BehaviourController::frame_tells_apart`]): after such an event a
    /// mirror is likelier than in a pose the room confirmed.
    pub flip_min_mirror_contrast_in_doubt: f64,
    /// A mirrored lead that has held this long, seconds, while the pose is in
    /// doubt (not confirmed since the last event that can mirror a robot),
    /// flips the pose even where too few of its frames passed the mirror
    /// contrast gates: when its frames that score both poses (where the model
    /// tells its ends apart at least `flip_lasting_min_mirror_contrast` times
    /// a frame's usual distance; 0: every such frame) match the mirrored pose
    /// at least `flip_lasting_min_contradiction` times better (geometric
    /// mean), over at least `flip_lasting_min_frames` of them. A mirrored
    /// robot whose head stays on a part of the hall its model tells apart
    /// only a little sees frame after frame favour the mirror; one frame of
    /// that says little, seconds of it say more. 0 turns it off (the paper
    /// has no such rule).
    pub flip_lasting_s: f64,
    /// See `flip_lasting_s`.
    pub flip_lasting_min_contradiction: f64,
    /// See `flip_lasting_s`.
    pub flip_lasting_min_mirror_contrast: f64,
    /// See `flip_lasting_s`.
    pub flip_lasting_min_frames: u32,
    /// A lasting lead whose frames favour the mirror more strongly than
    /// `flip_lasting_min_contradiction` flips sooner than `flip_lasting_s`,
    /// but not before it has held this long, seconds: once the evidence of
    /// its frames (the logarithm of their geometric-mean contradiction times
    /// the seconds held) reaches what `flip_lasting_s` of frames at
    /// `flip_lasting_min_contradiction` brings: frames at 4 times bring in
    /// 2.5 s what frames at 2 times bring in 5 s. Not sooner where the frames
    /// that tell the poses apart (those the contradiction gate counts)
    /// favour the current pose. Equal to `flip_lasting_s` (or more): a
    /// lasting lead always holds `flip_lasting_s`.
    pub flip_lasting_min_s: f64,
    /// A self-localization set anew (a reset its software reports) to the
    /// mirror image of a pose the room had confirmed since the last event
    /// that can mirror a robot, between two frames of a robot neither fallen
    /// nor penalised (nobody moved it): the room's view direction, which no
    /// reset moves, still holds, and says the new pose is the mirror image.
    /// The room awareness then keeps its view direction and confidences (as
    /// after a jump to the mirror image) and a mirrored lead begun within
    /// [`RESET_LEAD_WITHIN_S`] of the reset flips after the usual hold
    /// without frames that tell the pose from its mirror: the room's
    /// confirmation before the reset is that evidence. Not once a frame
    /// since the reset told the new pose apart in its favour as strongly as
    /// a frame against it must in doubt (`flip_min_contradiction_in_doubt`;
    /// the lead then starts again, judged by the other rules), nor while
    /// the team's ball agrees with it. false: a reset starts the view direction
    /// afresh around the new pose, right or wrong (the paper's way).
    pub flip_reset_to_mirror_of_confirmed: bool,
}

/// A mirrored lead that begins within this of a reset to the mirror image of a
/// confirmed pose flips on that confirmation (see
/// [`ControllerParams::flip_reset_to_mirror_of_confirmed`]), seconds.
pub const RESET_LEAD_WITHIN_S: f64 = 2.0;

impl Default for ControllerParams {
    fn default() -> Self {
        Self {
            flip_confidence: 0.5,
            purge_confidence: 0.5,
            min_lead: 0.3,
            hold_s: 0.5,
            cooldown_s: 3.0,
            purge_min_reflection_share: 0.05,
            max_train_spread_m: 0.6,
            train_only_when_consistent: true,
            train_min_frame_margin: 1.05,
            train_in_doubt_distance_ratio: 3.0,
            post_fall_confidence: 0.5,
            post_fall_pause_s: 20.0,
            max_command_heading_spread_rad: 0.35,
            team_flip_support: 0.8,
            team_flip_until_room_tells: true,
            team_flip_after_room_tells: true,
            confirm_only_when_told_apart: true,
            confirmed_hold_s: 3.0,
            flip_min_contradiction: 1.25,
            flip_min_contradiction_in_doubt: 2.0,
            flip_min_contradiction_confirmed: 2.5,
            flip_confirmed_lock_s: 25.0,
            flip_min_scored_frames: 3,
            flip_min_frames_scoring_both: 1,
            flip_strength_from_frames_scoring_both: true,
            team_new_ground_support: 0.5,
            flip_min_mirror_contrast: 5.0,
            flip_min_mirror_contrast_in_doubt: 3.0,
            flip_lasting_s: 5.0,
            flip_lasting_min_contradiction: 2.0,
            flip_lasting_min_mirror_contrast: 0.0,
            flip_lasting_min_frames: 20,
            flip_lasting_min_s: 2.0,
            flip_reset_to_mirror_of_confirmed: true,
        }
    }
}

impl ControllerParams {
    pub fn validate(&self) -> Result<(), ParamError> {
        for (n, v) in [
            ("flip_confidence", self.flip_confidence),
            ("purge_confidence", self.purge_confidence),
            ("min_lead", self.min_lead),
            ("purge_min_reflection_share", self.purge_min_reflection_share),
            ("post_fall_confidence", self.post_fall_confidence),
            ("team_flip_support", self.team_flip_support),
            ("team_new_ground_support", self.team_new_ground_support),
        ] {
            if !(0.0..=1.0).contains(&v) {
                return Err(ParamError::Invalid(format!(
                    "controller: {n} {v} must lie in [0, 1]"
                )));
            }
        }
        for (n, v) in [
            ("hold_s", self.hold_s),
            ("confirmed_hold_s", self.confirmed_hold_s),
            ("cooldown_s", self.cooldown_s),
            ("max_train_spread_m", self.max_train_spread_m),
            ("post_fall_pause_s", self.post_fall_pause_s),
            ("train_min_frame_margin", self.train_min_frame_margin),
            (
                "train_in_doubt_distance_ratio",
                self.train_in_doubt_distance_ratio,
            ),
            ("flip_min_contradiction", self.flip_min_contradiction),
            (
                "flip_min_contradiction_in_doubt",
                self.flip_min_contradiction_in_doubt,
            ),
            (
                "flip_min_contradiction_confirmed",
                self.flip_min_contradiction_confirmed,
            ),
            ("flip_confirmed_lock_s", self.flip_confirmed_lock_s),
            ("flip_min_mirror_contrast", self.flip_min_mirror_contrast),
            (
                "flip_min_mirror_contrast_in_doubt",
                self.flip_min_mirror_contrast_in_doubt,
            ),
            ("flip_lasting_s", self.flip_lasting_s),
            ("flip_lasting_min_s", self.flip_lasting_min_s),
            (
                "flip_lasting_min_contradiction",
                self.flip_lasting_min_contradiction,
            ),
            (
                "flip_lasting_min_mirror_contrast",
                self.flip_lasting_min_mirror_contrast,
            ),
            (
                "max_command_heading_spread_rad",
                self.max_command_heading_spread_rad,
            ),
        ] {
            if !(v.is_finite() && v >= 0.0) {
                return Err(ParamError::Invalid(format!(
                    "controller: {n} {v} must be finite and not negative"
                )));
            }
        }
        Ok(())
    }
}

/// The controller's decision for one cycle.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Decision {
    pub command: Option<Command>,
    /// For a flip, the rule that sent it and what its lead held.
    pub flip_evidence: Option<FlipEvidence>,
    /// Whether this frame may be learned.
    pub train: bool,
}

/// The behaviour controller.
#[derive(Clone, Debug)]
pub struct BehaviourController {
    params: ControllerParams,
    flip_since: Option<f64>,
    purge_since: Option<f64>,
    cooldown_until: f64,
    was_fallen: bool,
    got_up_at: Option<f64>,
    /// Learning suspended at this time until the pose is confirmed again.
    suspended_at: Option<f64>,
    /// Since when the room has confirmed the current pose (without a break).
    confirm_since: Option<f64>,
    /// The room confirmed the current pose since the last event that can mirror
    /// a robot (see [`ControllerParams::confirmed_hold_s`]).
    confirmed: bool,
    /// How long in all the room confirmed the current pose since that event,
    /// seconds, and the time of the last cycle.
    confirmed_s: f64,
    /// A frame told the current pose from its mirror since that event (see
    /// [`ControllerParams::team_flip_until_room_tells`]).
    told_apart: bool,
    /// An event that can mirror a robot happened since the start.
    evented: bool,
    last_now: Option<f64>,
    /// The frames of the mirrored pose's lead so far that count towards
    /// [`ControllerParams::flip_min_contradiction`].
    contradiction: LeadFrames,
    /// Over the frames of the lead so far that count towards
    /// [`ControllerParams::flip_lasting_s`]: the sum of the logarithms of
    /// their frame margins, and how many.
    lasting: (f64, u32),
    /// The time of a reset of the self-localization to the mirror image of a
    /// pose the room had confirmed (see
    /// [`ControllerParams::flip_reset_to_mirror_of_confirmed`]), while it
    /// still counts.
    reset_to_mirror_at: Option<f64>,
    /// The team's word set the current pose (see
    /// [`ControllerParams::team_flip_after_room_tells`]) and the robot has not
    /// fallen, been penalised or had its self-localization reset since.
    set_by_team: bool,
}

/// The frames of a mirrored lead that count towards a flip's contradiction.
#[derive(Clone, Copy, Debug, Default)]
struct LeadFrames {
    /// How many, and how many of them scored both poses (a margin above 0).
    frames: u32,
    scoring_both: u32,
    /// The sums of the logarithms of their margins: of those scoring both
    /// poses, and of those on new ground (margin 0, counted as
    /// [`MIN_FRAME_MARGIN`]).
    scoring_both_ln: f64,
    new_ground_ln: f64,
}

impl LeadFrames {
    fn add(&mut self, margin: f64, ln_margin: f64) {
        self.frames += 1;
        if margin > 0.0 {
            self.scoring_both += 1;
            self.scoring_both_ln += ln_margin;
        } else {
            self.new_ground_ln += ln_margin;
        }
    }

    /// The mean logarithm of their margins (the logarithm of the inverse of
    /// their geometric-mean contradiction): over every frame where new ground
    /// weighs, else over the frames scoring both poses; `None` when there are
    /// none.
    fn mean_ln_margin(&self, new_ground_weighs: bool) -> Option<f64> {
        let (sum, n) = if new_ground_weighs {
            (self.scoring_both_ln + self.new_ground_ln, self.frames)
        } else {
            (self.scoring_both_ln, self.scoring_both)
        };
        (n > 0).then(|| sum / f64::from(n))
    }
}

impl BehaviourController {
    pub fn new(params: &ControllerParams) -> Self {
        Self {
            params: params.clone(),
            flip_since: None,
            purge_since: None,
            cooldown_until: f64::NEG_INFINITY,
            was_fallen: false,
            got_up_at: None,
            suspended_at: None,
            confirm_since: None,
            confirmed: false,
            confirmed_s: 0.0,
            told_apart: false,
            evented: false,
            last_now: None,
            contradiction: LeadFrames::default(),
            lasting: (0.0, 0),
            reset_to_mirror_at: None,
            set_by_team: false,
        }
    }

    pub fn params(&self) -> &ControllerParams {
        &self.params
    }

    /// Stops learning at `now` until the model confirms the current pose again:
    /// not before `cooldown_s`, then once the current pose's confidence reaches
    /// `post_fall_confidence` with a lead of `min_lead` (or `post_fall_pause_s`
    /// passed). For a model that was replaced because it was learned mirrored:
    /// what the robot sees before its pose is fixed must not go into the new one.
    /// The pose jumped without a command (the self-localization moved its
    /// estimate to another cluster): a lead held so far was about the old pose,
    /// so its hold starts again.
    pub fn pose_jumped(&mut self) {
        self.flip_since = None;
        self.purge_since = None;
        self.event_happened();
    }

    /// Whether a frame of this margin and mirror contrast counts towards a
    /// flip's contradiction now: without a contrast (not known yet) it goes by
    /// its margin; at [`ControllerParams::flip_min_mirror_contrast`] or more
    /// it counts; while the pose is in doubt (not confirmed since the last
    /// event that can mirror a robot) a contrast of
    /// [`ControllerParams::flip_min_mirror_contrast_in_doubt`] will do for a
    /// frame that matches the mirrored pose better by at least as much as the
    /// model's two ends differ there (margin × contrast at most
    /// [`IN_DOUBT_MAX_MARGIN_CONTRAST`]): what a mirrored robot sees, where a
    /// right one's frames favour the mirror by chance only a little.
    pub fn frame_tells_apart(&self, margin: FrameMargin, contrast: Option<f64>) -> bool {
        let p = &self.params;
        let Some(c) = contrast else {
            return true;
        };
        c >= p.flip_min_mirror_contrast
            || (!self.confirmed
                && c >= p.flip_min_mirror_contrast_in_doubt
                && margin.is_some_and(|m| m > 0.0 && m * c <= IN_DOUBT_MAX_MARGIN_CONTRAST))
    }

    /// Whether the room has confirmed the current pose since the last event
    /// that can mirror a robot.
    pub fn pose_confirmed(&self) -> bool {
        self.confirmed
    }

    /// Whether a reset to the mirror image now would be flipped back on the
    /// room's confirmation: the rule is on
    /// ([`ControllerParams::flip_reset_to_mirror_of_confirmed`]) and the room
    /// confirmed the pose since the last event that can mirror a robot.
    pub fn carries_a_reset(&self) -> bool {
        self.params.flip_reset_to_mirror_of_confirmed && self.confirmed
    }

    /// The self-localization was set at `now` to the mirror image of the
    /// pose, the robot not moved (the caller checks the poses): as after a
    /// jump ([`Self::pose_jumped`]), and, where the room had confirmed the
    /// pose and [`ControllerParams::flip_reset_to_mirror_of_confirmed`] is
    /// on, a mirrored lead begun soon after may flip on that confirmation.
    pub fn reset_to_mirror_image(&mut self, now: f64) {
        if self.carries_a_reset() {
            self.reset_to_mirror_at = Some(now);
        }
        self.pose_jumped();
    }

    /// Something happened that can leave the robot mirrored: a confirmation
    /// given before no longer counts.
    fn forget_confirmation(&mut self) {
        self.confirm_since = None;
        self.confirmed_s = 0.0;
        self.confirmed = false;
        self.told_apart = false;
    }

    /// An event that can mirror a robot happened: see
    /// [`Self::forget_confirmation`] and
    /// [`ControllerParams::confirm_only_when_told_apart`].
    fn event_happened(&mut self) {
        self.forget_confirmation();
        self.evented = true;
    }

    /// Whether a frame told the current pose from its mirror since the last
    /// event that can mirror a robot (see
    /// [`ControllerParams::team_flip_until_room_tells`]).
    pub fn pose_told_apart(&self) -> bool {
        self.told_apart
    }

    pub fn suspend_training(&mut self, now: f64) {
        self.suspended_at = Some(now);
        // The model it was confirmed with is gone.
        self.event_happened();
    }

    /// One cycle at time `now` (seconds), every scored frame's margin telling
    /// the mirror apart.
    pub fn update(
        &mut self,
        now: f64,
        conf: Confidences,
        frame: FrameMargin,
        state: &RobotState,
    ) -> Decision {
        self.update_with_contrast(now, conf, frame, None, state)
    }

    /// [`Self::update`] with the frame's mirror contrast: the model's own
    /// distance between the tiles in view and their mirror images over the
    /// frame's distance to its tiles at the current pose (`None`: not known,
    /// the margin counts).
    pub fn update_with_contrast(
        &mut self,
        now: f64,
        conf: Confidences,
        frame: FrameMargin,
        contrast: Option<f64>,
        state: &RobotState,
    ) -> Decision {
        // Cycles at most a second apart count for their time.
        let dt = self.last_now.map_or(0.0, |t| (now - t).clamp(0.0, 1.0));
        let first_cycle = self.last_now.is_none();
        self.last_now = Some(now);
        // A fall, a penalty or a reset of the self-localization (not the
        // team's own flip, which is no reset) ends what the team's word set.
        if state.fallen || state.penalised || state.localization_reset {
            self.set_by_team = false;
        }
        // A self-localization set at the start has the robot where the rules
        // put it: not an event that can mirror it.
        if state.fallen || state.penalised || (state.localization_reset && !first_cycle) {
            self.event_happened();
        } else if state.localization_reset {
            self.forget_confirmation();
        }
        let p = &self.params;
        if state.fallen {
            self.was_fallen = true;
            self.flip_since = None;
            self.purge_since = None;
            return Decision::default();
        }
        if self.was_fallen {
            self.was_fallen = false;
            self.got_up_at = Some(now);
            return Decision {
                command: Some(Command::ResetOrientation),
                flip_evidence: None,
                train: false,
            };
        }
        if state.penalised {
            self.flip_since = None;
            self.purge_since = None;
            return Decision::default();
        }
        let settled = state.heading_spread <= p.max_command_heading_spread_rad;
        if frame.is_some_and(|m| m >= p.flip_min_contradiction.max(1.0))
            && self.frame_tells_apart(frame, contrast)
        {
            self.told_apart = true;
        }
        // A frame that tells the pose apart in its favour as strongly as one
        // against it must to count in doubt: a reset to the mirror image no
        // longer counts, and a lead held so far starts again from the next
        // frame, judged by the other rules.
        if self.reset_to_mirror_at.is_some()
            && frame.is_some_and(|m| {
                m >= p
                    .flip_min_contradiction
                    .max(p.flip_min_contradiction_in_doubt)
                    .max(1.0)
            })
            && self.frame_tells_apart(frame, contrast)
        {
            self.reset_to_mirror_at = None;
            self.flip_since = None;
        }
        let team_says_mirrored = state.team_mirrored_support >= p.team_flip_support
            && (conf.current < p.flip_confidence
                || p.team_flip_after_room_tells
                || (p.team_flip_until_room_tells && !self.told_apart));
        let mirrored_leads = settled
            && !state.team_confirms_pose
            && ((conf.mirrored >= p.flip_confidence && conf.mirrored - conf.current >= p.min_lead)
                || team_says_mirrored);
        let current_confirmed =
            settled && conf.current >= p.purge_confidence && conf.current - conf.mirrored >= p.min_lead;
        let current_leads = current_confirmed && state.reflection_share >= p.purge_min_reflection_share;
        self.confirm_since = if current_confirmed {
            self.confirm_since.or(Some(now))
        } else {
            None
        };
        let confirmation_counts = !p.confirm_only_when_told_apart || !self.evented || self.told_apart;
        if confirmation_counts && self.confirm_since.is_some_and(|t| now - t >= p.hold_s) {
            self.confirmed = true;
        }
        if current_confirmed && confirmation_counts {
            self.confirmed_s += dt;
        }
        // A pose the room kept confirming: its own lead does not flip it.
        // A pose the team's word set: the room's own lead does not flip it.
        let locked =
            (p.flip_confirmed_lock_s > 0.0 && self.confirmed && self.confirmed_s >= p.flip_confirmed_lock_s)
                || self.set_by_team;
        // The team's word needs no more than the usual hold; the room's own lead
        // against a pose it confirmed needs a longer one.
        let flip_hold_s = if self.confirmed && !team_says_mirrored {
            p.confirmed_hold_s.max(p.hold_s)
        } else {
            p.hold_s
        };
        self.flip_since = if mirrored_leads {
            self.flip_since.or(Some(now))
        } else {
            None
        };
        if self.flip_since == Some(now) {
            self.contradiction = LeadFrames::default();
            self.lasting = (0.0, 0);
        }
        // A reset to the mirror image of a confirmed pose counts for a lead
        // begun within `RESET_LEAD_WITHIN_S` of it, while that lead holds.
        if let Some(r) = self.reset_to_mirror_at {
            let lead_since_reset = self
                .flip_since
                .is_some_and(|f| f >= r && f - r <= RESET_LEAD_WITHIN_S);
            let may_yet_begin = self.flip_since.is_none() && now - r <= RESET_LEAD_WITHIN_S;
            if !lead_since_reset && !may_yet_begin {
                self.reset_to_mirror_at = None;
            }
        }
        let reset_to_mirror = self.reset_to_mirror_at.is_some() && self.flip_since.is_some();
        let tells_apart = self.frame_tells_apart(frame, contrast);
        if let (Some(_), Some(m)) = (self.flip_since, frame) {
            let ln_m = m.clamp(MIN_FRAME_MARGIN, 1.0 / MIN_FRAME_MARGIN).ln();
            if tells_apart {
                self.contradiction.add(m, ln_m);
            }
            if m > 0.0 && contrast.is_none_or(|c| c >= p.flip_lasting_min_mirror_contrast) {
                self.lasting.0 += ln_m;
                self.lasting.1 += 1;
            }
        }
        // The frames of the hold contradict the pose (or the gate is off).
        let min_contradiction = if self.confirmed {
            p.flip_min_contradiction.max(p.flip_min_contradiction_confirmed)
        } else {
            p.flip_min_contradiction.max(p.flip_min_contradiction_in_doubt)
        };
        // New ground weighs nothing unless the team's support says what it is
        // (`team_new_ground_support`) or new ground may carry a flip alone
        // (`flip_min_frames_scoring_both` 0); then it counts as it always did.
        let team_names_new_ground = state.team_mirrored_support >= p.team_new_ground_support;
        let new_ground_weighs = !p.flip_strength_from_frames_scoring_both
            || team_names_new_ground
            || p.flip_min_frames_scoring_both == 0;
        let mean_ln = self.contradiction.mean_ln_margin(new_ground_weighs);
        // A lasting lead in doubt whose frames favour the mirror clearly.
        let lasting = p.flip_lasting_s > 0.0 && !self.confirmed && {
            let (sum, n) = self.lasting;
            let least = p.flip_lasting_min_contradiction.max(1.0).ln();
            // Sooner only while the frames that tell the poses apart (those
            // the contradiction gate counts) do not favour the pose.
            let shortest = if mean_ln.is_some_and(|l| l > 0.0) {
                p.flip_lasting_s
            } else {
                p.flip_lasting_min_s.min(p.flip_lasting_s)
            };
            self.flip_since.is_some_and(|t| {
                let held = now - t;
                // The evidence of `flip_lasting_s` at the least contradiction,
                // gathered sooner by frames that contradict the pose more.
                let needed = if held >= p.flip_lasting_s {
                    least
                } else {
                    least * p.flip_lasting_s / held
                };
                held >= shortest && n >= p.flip_lasting_min_frames.max(1) && sum / f64::from(n) <= -needed
            })
        };
        let contradicted = p.flip_min_contradiction <= 0.0 || {
            let f = &self.contradiction;
            f.frames >= p.flip_min_scored_frames.max(1)
                && (f.scoring_both >= p.flip_min_frames_scoring_both || team_names_new_ground)
                && mean_ln.is_some_and(|l| l <= -min_contradiction.max(1e-9).ln())
        };
        self.purge_since = if current_leads {
            self.purge_since.or(Some(now))
        } else {
            None
        };
        let mut command = None;
        let mut flip_evidence = None;
        if now >= self.cooldown_until {
            if self.flip_since.is_some_and(|t| now - t >= flip_hold_s)
                && (((contradicted || lasting) && !locked) || team_says_mirrored || reset_to_mirror)
            {
                command = Some(Command::FlipPose);
                let reason = if contradicted && !locked {
                    FlipReason::Contradicted
                } else if team_says_mirrored {
                    FlipReason::Team
                } else if lasting && !locked {
                    FlipReason::Lasting
                } else {
                    FlipReason::ResetToMirror
                };
                self.set_by_team = team_says_mirrored && p.team_flip_after_room_tells;
                let mean = |sum: f64, n: u32| if n == 0 { 1.0 } else { (-sum / f64::from(n)).exp() };
                flip_evidence = Some(FlipEvidence {
                    reason,
                    held_s: self.flip_since.map_or(0.0, |t| now - t),
                    frames: self.contradiction.frames,
                    contradiction: mean_ln.map_or(1.0, |l| (-l).exp()),
                    lasting_frames: self.lasting.1,
                    lasting_contradiction: mean(self.lasting.0, self.lasting.1),
                    confirmed: self.confirmed,
                    confirmed_s: self.confirmed_s,
                });
            } else if self.purge_since.is_some_and(|t| now - t >= p.hold_s) {
                command = Some(Command::PurgeReflection);
            }
        }
        if command.is_some() {
            self.cooldown_until = now + p.cooldown_s;
            self.flip_since = None;
            self.purge_since = None;
            self.reset_to_mirror_at = None;
        }
        if let Some(t) = self.got_up_at {
            let confirmed = conf.current >= p.post_fall_confidence && conf.current > conf.mirrored;
            if confirmed || now - t >= p.post_fall_pause_s {
                self.got_up_at = None;
            }
        }
        if let Some(t) = self.suspended_at {
            let confirmed = now - t >= p.cooldown_s
                && conf.current >= p.post_fall_confidence
                && conf.current - conf.mirrored >= p.min_lead;
            if confirmed || now - t >= p.post_fall_pause_s || now < t {
                self.suspended_at = None;
            }
        }
        let consistent = !p.train_only_when_consistent
            || (conf.mirrored - conf.current < p.min_lead
                && frame.is_none_or(|m| m >= p.train_min_frame_margin));
        let train = command.is_none()
            && self.got_up_at.is_none()
            && self.suspended_at.is_none()
            && state.localization_spread <= p.max_train_spread_m
            && consistent;
        if command == Some(Command::FlipPose) {
            self.event_happened();
        }
        Decision {
            command,
            flip_evidence,
            train,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn run(
        c: &mut BehaviourController,
        from: f64,
        to: f64,
        conf: Confidences,
        state: RobotState,
    ) -> Vec<(f64, Command)> {
        let mut out = Vec::new();
        let mut t = from;
        // Frames that say what the confidences say (the mirror 2.5 times
        // better, past the in-doubt contradiction of 2).
        let frame = Some(if conf.mirrored > conf.current { 0.4 } else { 2.0 });
        while t < to {
            if let Some(cmd) = c.update(t, conf, frame, &state).command {
                out.push((t, cmd));
            }
            t += 0.1;
        }
        out
    }

    const MIRRORED: Confidences = Confidences {
        current: 0.1,
        mirrored: 0.8,
    };
    const CORRECT: Confidences = Confidences {
        current: 0.8,
        mirrored: 0.1,
    };

    #[test]
    fn a_pose_that_jumps_by_itself_starts_the_hold_of_a_lead_again() {
        let mut c = BehaviourController::new(&ControllerParams::default());
        let state = RobotState::default();
        assert!(run(&mut c, 0.0, 0.35, MIRRORED, state).is_empty());
        c.pose_jumped();
        // Without the jump the flip would come at 0.5 s.
        assert!(run(&mut c, 0.35, 0.75, MIRRORED, state).is_empty());
        let later = run(&mut c, 0.75, 1.5, MIRRORED, state);
        assert_eq!(
            later.first().map(|(_, c)| *c),
            Some(Command::FlipPose),
            "{later:?}"
        );
    }

    /// The flips (time, rule) of frames from `from` to `to`, 10 a second, whose
    /// confidences say mirrored but which cannot tell the pose from its mirror
    /// (new ground where the model's ends are alike), the first of them
    /// reporting a reset of the self-localization; `tell_at`: one frame at
    /// that time that favours the new pose this many times where the model
    /// tells its ends apart.
    fn after_a_reset(
        c: &mut BehaviourController,
        from: f64,
        to: f64,
        state: RobotState,
        tell_at: Option<(f64, f64)>,
    ) -> Vec<(f64, Option<FlipReason>)> {
        let mut out = Vec::new();
        let mut t = from;
        while t < to {
            let first = RobotState {
                localization_reset: t == from,
                ..state
            };
            let (margin, contrast) = if let Some((_, m)) = tell_at.filter(|(w, _)| (t - w).abs() < 0.05) {
                (Some(m), Some(20.0))
            } else {
                (Some(0.0), Some(0.0))
            };
            let d = c.update_with_contrast(t, MIRRORED, margin, contrast, &first);
            if d.command == Some(Command::FlipPose) {
                out.push((t, d.flip_evidence.map(|e| e.reason)));
            }
            t += 0.1;
        }
        out
    }

    /// A controller whose room confirmed the pose for 5 s.
    fn confirmed_for_5_s() -> BehaviourController {
        let mut c = BehaviourController::new(&ControllerParams::default());
        assert!(run(&mut c, 0.0, 5.0, CORRECT, RobotState::default()).is_empty());
        assert!(c.pose_confirmed());
        c
    }

    #[test]
    fn a_reset_to_the_mirror_image_of_a_confirmed_pose_flips_after_the_hold_on_frames_that_cannot_tell() {
        let mut c = confirmed_for_5_s();
        c.reset_to_mirror_image(5.0);
        let flips = after_a_reset(&mut c, 5.0, 9.0, RobotState::default(), None);
        assert_eq!(flips.len(), 1, "{flips:?}");
        // After the usual hold (0.5 s), within a frame.
        assert!((5.45..5.65).contains(&flips[0].0), "{flips:?}");
        assert_eq!(flips[0].1, Some(FlipReason::ResetToMirror));
        // A reset elsewhere (not reported as the mirror image): the same frames
        // cannot tell, and nothing flips.
        let mut c = confirmed_for_5_s();
        c.pose_jumped();
        assert!(after_a_reset(&mut c, 5.0, 9.0, RobotState::default(), None).is_empty());
    }

    #[test]
    fn a_reset_to_the_mirror_image_is_not_flipped_once_a_frame_tells_the_new_pose_apart_in_its_favour_twice()
    {
        let mut c = confirmed_for_5_s();
        c.reset_to_mirror_image(5.0);
        let flips = after_a_reset(&mut c, 5.0, 9.0, RobotState::default(), Some((5.2, 3.0)));
        assert!(flips.is_empty(), "{flips:?}");
        // One frame favouring it 1.5 times, less than a frame against a pose
        // in doubt must (twice), leaves the room's confirmation standing.
        let mut c = confirmed_for_5_s();
        c.reset_to_mirror_image(5.0);
        let flips = after_a_reset(&mut c, 5.0, 9.0, RobotState::default(), Some((5.2, 1.5)));
        assert_eq!(flips.len(), 1, "{flips:?}");
        assert_eq!(flips[0].1, Some(FlipReason::ResetToMirror));
    }

    #[test]
    fn a_reset_to_the_mirror_image_is_not_flipped_while_the_teams_ball_agrees_with_the_new_pose() {
        let mut c = confirmed_for_5_s();
        c.reset_to_mirror_image(5.0);
        let agrees = RobotState {
            team_confirms_pose: true,
            ..RobotState::default()
        };
        assert!(after_a_reset(&mut c, 5.0, 9.0, agrees, None).is_empty());
    }

    #[test]
    fn a_reset_to_the_mirror_image_of_a_pose_the_room_had_not_confirmed_waits_for_frames_that_tell() {
        let mut c = BehaviourController::new(&ControllerParams::default());
        c.reset_to_mirror_image(0.0);
        assert!(after_a_reset(&mut c, 0.0, 4.0, RobotState::default(), None).is_empty());
        // The rule turned off (the paper's way): likewise after a confirmed pose.
        let mut c = BehaviourController::new(&ControllerParams {
            flip_reset_to_mirror_of_confirmed: false,
            ..ControllerParams::default()
        });
        assert!(run(&mut c, 0.0, 5.0, CORRECT, RobotState::default()).is_empty());
        c.reset_to_mirror_image(5.0);
        assert!(after_a_reset(&mut c, 5.0, 9.0, RobotState::default(), None).is_empty());
    }

    #[test]
    fn a_mirrored_lead_that_begins_more_than_two_seconds_after_the_reset_waits_for_frames_that_tell() {
        let mut c = confirmed_for_5_s();
        c.reset_to_mirror_image(5.0);
        let mut t = 5.0;
        let reset = RobotState {
            localization_reset: true,
            ..RobotState::default()
        };
        // No lead either way for 2.5 s.
        let even = Confidences {
            current: 0.4,
            mirrored: 0.4,
        };
        while t < 7.5 {
            let state = if t == 5.0 { reset } else { RobotState::default() };
            assert!(c
                .update_with_contrast(t, even, Some(0.0), Some(0.0), &state)
                .command
                .is_none());
            t += 0.1;
        }
        assert!(after_a_reset(&mut c, 7.5, 11.0, RobotState::default(), None).is_empty());
    }

    #[test]
    fn a_pose_the_room_kept_confirming_is_flipped_by_the_teams_word_only() {
        let state = RobotState::default();
        let clear = |c: &mut BehaviourController, from: f64, to: f64, state: &RobotState| {
            let mut flips = Vec::new();
            let mut t = from;
            while t < to {
                if let Some(cmd) = c
                    .update_with_contrast(t, MIRRORED, Some(0.1), Some(20.0), state)
                    .command
                {
                    flips.push((t, cmd));
                }
                t += 0.1;
            }
            flips
        };
        let lock = ControllerParams::default().flip_confirmed_lock_s;
        assert!(lock > 0.0);
        // Confirmed for longer than the lock: frames ten times for the mirror do nothing.
        let mut c = BehaviourController::new(&ControllerParams::default());
        assert!(run(&mut c, 0.0, lock + 1.0, CORRECT, state).is_empty());
        assert!(clear(&mut c, lock + 1.0, lock + 20.0, &state).is_empty());
        // The team saying mirrored still flips it.
        let team = RobotState {
            team_mirrored_support: 1.0,
            ..RobotState::default()
        };
        let got = clear(&mut c, lock + 20.0, lock + 21.0, &team);
        assert_eq!(got.len(), 1, "{got:?}");
        // Confirmed for less: the same frames flip it after the confirmed hold.
        let mut c = BehaviourController::new(&ControllerParams::default());
        assert!(run(&mut c, 0.0, lock - 5.0, CORRECT, state).is_empty());
        let got = clear(&mut c, lock - 5.0, lock, &state);
        assert_eq!(got.len(), 1, "{got:?}");
        // A fall starts the count again: after it, the room's lead flips again.
        let mut c = BehaviourController::new(&ControllerParams::default());
        assert!(run(&mut c, 0.0, lock + 1.0, CORRECT, state).is_empty());
        let fallen = RobotState {
            fallen: true,
            ..RobotState::default()
        };
        c.update(lock + 1.0, CORRECT, None, &fallen);
        c.update(lock + 1.1, CORRECT, None, &state);
        let got = clear(&mut c, lock + 1.2, lock + 3.0, &state);
        assert_eq!(got.len(), 1, "{got:?}");
        // Off, it flips after the confirmed hold.
        let off = ControllerParams {
            flip_confirmed_lock_s: 0.0,
            ..ControllerParams::default()
        };
        let mut c = BehaviourController::new(&off);
        assert!(run(&mut c, 0.0, lock + 1.0, CORRECT, state).is_empty());
        assert_eq!(clear(&mut c, lock + 1.0, lock + 5.0, &state).len(), 1);
    }

    #[test]
    fn a_short_contrary_view_does_not_flip_a_pose_the_room_confirmed_but_a_lasting_one_does() {
        let mut c = BehaviourController::new(&ControllerParams::default());
        let state = RobotState::default();
        assert!(run(&mut c, 0.0, 1.0, CORRECT, state).is_empty());
        assert!(c.pose_confirmed());
        // 2 s of a mirrored lead: more than the usual hold, less than the confirmed one.
        assert!(run(&mut c, 1.0, 3.0, MIRRORED, state).is_empty());
        assert!(run(&mut c, 3.0, 4.0, CORRECT, state).is_empty());
        let lasting = run(&mut c, 4.0, 8.0, MIRRORED, state);
        assert_eq!(lasting.len(), 1, "{lasting:?}");
        assert!(lasting[0].0 >= 7.0 - 1e-9, "{lasting:?}");
        // After its flip nothing is confirmed: the next lead needs the usual hold.
        assert!(!c.pose_confirmed());
    }

    #[test]
    fn after_a_fall_a_penalty_or_a_reset_a_confirmed_pose_flips_after_the_usual_hold() {
        for event in [
            RobotState {
                fallen: true,
                ..RobotState::default()
            },
            RobotState {
                penalised: true,
                ..RobotState::default()
            },
            RobotState {
                localization_reset: true,
                ..RobotState::default()
            },
        ] {
            let mut c = BehaviourController::new(&ControllerParams::default());
            assert!(run(&mut c, 0.0, 1.0, CORRECT, RobotState::default()).is_empty());
            assert!(c.pose_confirmed());
            let _ = c.update(1.0, CORRECT, None, &event);
            assert!(!c.pose_confirmed(), "{event:?}");
            let cmds: Vec<Command> = run(&mut c, 1.1, 2.0, MIRRORED, RobotState::default())
                .into_iter()
                .map(|(_, c)| c)
                .filter(|c| *c == Command::FlipPose)
                .collect();
            assert_eq!(cmds, vec![Command::FlipPose], "{event:?}");
        }
        let mut c = BehaviourController::new(&ControllerParams::default());
        assert!(run(&mut c, 0.0, 1.0, CORRECT, RobotState::default()).is_empty());
        c.suspend_training(1.0);
        assert!(!c.pose_confirmed(), "a replaced model");
    }

    #[test]
    fn a_lasting_lead_of_the_mirrored_pose_flips_once_per_cooldown() {
        let mut c = BehaviourController::new(&ControllerParams::default());
        let cmds = run(&mut c, 0.0, 5.0, MIRRORED, RobotState::default());
        assert_eq!(cmds.len(), 2);
        assert!(cmds.iter().all(|(_, c)| *c == Command::FlipPose));
        assert!(cmds[0].0 >= 0.5 - 1e-9);
        assert!(cmds[1].0 - cmds[0].0 >= 3.0 - 1e-9);
    }

    #[test]
    fn suspended_learning_resumes_only_once_the_pose_is_confirmed_after_the_cooldown() {
        let mut c = BehaviourController::new(&ControllerParams::default());
        let state = RobotState::default();
        assert!(c.update(0.0, CORRECT, None, &state).train);
        c.suspend_training(1.0);
        // Confident at once, but too soon: the confidence still speaks of the old model.
        assert!(!c.update(1.1, CORRECT, None, &state).train);
        assert!(!c.update(3.0, MIRRORED, None, &state).train);
        // After the cooldown, a confirmed pose resumes learning.
        assert!(!c.update(4.5, MIRRORED, None, &state).train);
        assert!(c.update(4.6, CORRECT, None, &state).train);
    }

    #[test]
    fn the_team_vetoes_a_flip_when_it_confirms_the_pose_and_forces_one_when_it_says_mirrored() {
        let mut c = BehaviourController::new(&ControllerParams::default());
        let confirmed = RobotState {
            team_confirms_pose: true,
            ..RobotState::default()
        };
        assert!(run(&mut c, 0.0, 3.0, MIRRORED, confirmed).is_empty());
        let unsure = Confidences {
            current: 0.3,
            mirrored: 0.4,
        };
        let team_says_mirrored = RobotState {
            team_mirrored_support: 0.95,
            ..RobotState::default()
        };
        let cmds = run(&mut c, 3.0, 4.0, unsure, team_says_mirrored);
        assert_eq!(cmds.first().map(|c| c.1), Some(Command::FlipPose));
    }

    #[test]
    fn no_flip_while_the_heading_is_unsettled() {
        let mut c = BehaviourController::new(&ControllerParams::default());
        let unsettled = RobotState {
            heading_spread: 1.0,
            ..RobotState::default()
        };
        assert!(run(&mut c, 0.0, 3.0, MIRRORED, unsettled).is_empty());
        // Once it settles the lead counts from then on.
        let cmds = run(&mut c, 3.0, 4.0, MIRRORED, RobotState::default());
        assert_eq!(cmds.len(), 1);
        assert!(cmds[0].0 >= 3.5 - 1e-9);
    }

    #[test]
    fn the_team_saying_mirrored_flips_a_robot_unsure_of_itself_and_a_sure_one_only_where_the_team_outranks_the_room(
    ) {
        let team = RobotState {
            team_mirrored_support: 0.9,
            ..RobotState::default()
        };
        let room_first = ControllerParams {
            team_flip_until_room_tells: false,
            team_flip_after_room_tells: false,
            ..ControllerParams::default()
        };
        let unsure = Confidences {
            current: 0.3,
            mirrored: 0.3,
        };
        for params in [ControllerParams::default(), room_first.clone()] {
            let mut c = BehaviourController::new(&params);
            assert_eq!(run(&mut c, 0.0, 1.0, unsure, team).len(), 1);
        }
        let mut c = BehaviourController::new(&room_first);
        assert!(run(&mut c, 0.0, 3.0, CORRECT, team).is_empty());
        let mut c = BehaviourController::new(&ControllerParams::default());
        assert_eq!(run(&mut c, 0.0, 3.0, CORRECT, team).len(), 1);
    }

    #[test]
    fn the_teams_word_flips_a_sure_robot_until_a_frame_since_the_last_event_told_its_pose_from_the_mirror() {
        let team = RobotState {
            team_mirrored_support: 0.9,
            ..RobotState::default()
        };
        // Sure of its pose on frames that cannot score the mirrored one.
        let blind = |c: &mut BehaviourController, from: f64, to: f64| {
            let mut out = Vec::new();
            let mut t = from;
            while t < to {
                out.extend(c.update_with_contrast(t, CORRECT, None, None, &team).command);
                t += 0.1;
            }
            out
        };
        // Without the team's word after the room told (see the next test).
        let until = ControllerParams {
            team_flip_after_room_tells: false,
            ..ControllerParams::default()
        };
        let mut c = BehaviourController::new(&until);
        assert_eq!(blind(&mut c, 0.0, 1.0), vec![Command::FlipPose]);
        assert!(!c.pose_told_apart());

        let mut c = BehaviourController::new(&until);
        // One frame that matches the pose 2 times better where the model's
        // ends differ 10 times a frame's distance.
        let told = c.update_with_contrast(0.0, CORRECT, Some(2.0), Some(10.0), &RobotState::default());
        assert_eq!(told.command, None);
        assert!(c.pose_told_apart());
        assert!(blind(&mut c, 0.1, 3.0).is_empty(), "the room told its pose apart");
        // A frame that favours it where the ends look alike tells nothing.
        c.pose_jumped();
        c.update_with_contrast(3.0, CORRECT, Some(2.0), Some(1.0), &RobotState::default());
        assert!(!c.pose_told_apart());
        assert_eq!(blind(&mut c, 3.1, 4.0), vec![Command::FlipPose]);

        let off = ControllerParams {
            team_flip_until_room_tells: false,
            ..until.clone()
        };
        let mut c = BehaviourController::new(&off);
        assert!(blind(&mut c, 0.0, 3.0).is_empty());
    }

    #[test]
    fn the_teams_word_flips_a_pose_the_room_told_from_its_mirror_and_the_rooms_lead_does_not_flip_it_back_until_a_fall_or_a_reset(
    ) {
        let team = RobotState {
            team_mirrored_support: 0.8,
            ..RobotState::default()
        };
        let quiet = RobotState::default();
        let on = ControllerParams {
            team_flip_after_room_tells: true,
            ..ControllerParams::default()
        };
        // Cycles 0.1 s apart from `from` to `to` with these confidences and
        // frames (margin, contrast), the commands sent.
        let cycles = |c: &mut BehaviourController,
                      (from, to): (f64, f64),
                      conf: Confidences,
                      frame: (f64, f64),
                      state: &RobotState| {
            let mut out = Vec::new();
            let mut t = from;
            while t < to - 1e-9 {
                out.extend(
                    c.update_with_contrast(t, conf, Some(frame.0), Some(frame.1), state)
                        .command,
                );
                t += 0.1;
            }
            out
        };
        // Frames that match the pose twice as well as its mirror where the
        // model's ends differ 10 times a frame's distance: the room tells
        // the pose apart and is sure of it.
        let told = (2.0, 10.0);
        let off = ControllerParams {
            team_flip_after_room_tells: false,
            ..ControllerParams::default()
        };
        for (params, flips) in [(off, false), (on.clone(), true)] {
            let mut c = BehaviourController::new(&params);
            assert!(cycles(&mut c, (0.0, 3.0), CORRECT, told, &quiet).is_empty());
            assert!(c.pose_told_apart());
            let out = cycles(&mut c, (3.0, 5.0), CORRECT, told, &team);
            let want = if flips {
                vec![Command::FlipPose]
            } else {
                Vec::new()
            };
            assert_eq!(out, want, "team_flip_after_room_tells {flips}");
        }
        // The pose the team's word set: frames that favour its mirror ten
        // times do not flip it back, whatever the room's confidence says.
        let mut c = BehaviourController::new(&on);
        cycles(&mut c, (0.0, 3.0), CORRECT, told, &quiet);
        assert_eq!(
            cycles(&mut c, (3.0, 5.0), CORRECT, told, &team),
            vec![Command::FlipPose]
        );
        c.pose_jumped();
        assert!(cycles(&mut c, (5.0, 20.0), MIRRORED, (0.1, 10.0), &quiet).is_empty());
        // After a fall the room's own rules are back.
        let fallen = RobotState {
            fallen: true,
            ..RobotState::default()
        };
        cycles(&mut c, (20.0, 21.0), MIRRORED, (0.1, 10.0), &fallen);
        let after = cycles(&mut c, (21.0, 40.0), MIRRORED, (0.1, 10.0), &quiet);
        assert!(after.contains(&Command::FlipPose), "{after:?}");
        // So after a reset of the self-localization.
        let mut c = BehaviourController::new(&on);
        cycles(&mut c, (0.0, 3.0), CORRECT, told, &quiet);
        assert_eq!(
            cycles(&mut c, (3.0, 5.0), CORRECT, told, &team),
            vec![Command::FlipPose]
        );
        let reset = RobotState {
            localization_reset: true,
            ..RobotState::default()
        };
        c.pose_jumped();
        cycles(&mut c, (5.0, 5.1), MIRRORED, (0.1, 10.0), &reset);
        let after = cycles(&mut c, (5.1, 25.0), MIRRORED, (0.1, 10.0), &quiet);
        assert!(after.contains(&Command::FlipPose), "{after:?}");
    }

    #[test]
    fn a_short_lead_sends_nothing() {
        let mut c = BehaviourController::new(&ControllerParams::default());
        assert!(run(&mut c, 0.0, 0.3, MIRRORED, RobotState::default()).is_empty());
        assert!(run(&mut c, 0.3, 2.0, Confidences::default(), RobotState::default()).is_empty());
    }

    #[test]
    fn a_purge_needs_a_reflection_to_purge() {
        let mut c = BehaviourController::new(&ControllerParams::default());
        assert!(run(&mut c, 0.0, 2.0, CORRECT, RobotState::default()).is_empty());
        let state = RobotState {
            reflection_share: 0.3,
            ..RobotState::default()
        };
        let cmds = run(&mut c, 2.0, 3.0, CORRECT, state);
        assert_eq!(
            cmds.iter().map(|c| c.1).collect::<Vec<_>>(),
            vec![Command::PurgeReflection]
        );
    }

    #[test]
    fn getting_up_after_a_fall_resets_the_orientation_and_pauses_learning() {
        let mut c = BehaviourController::new(&ControllerParams::default());
        let fallen = RobotState {
            fallen: true,
            ..RobotState::default()
        };
        let d = c.update(0.0, MIRRORED, None, &fallen);
        assert_eq!(d, Decision::default());
        let d = c.update(0.1, Confidences::default(), None, &RobotState::default());
        assert_eq!(d.command, Some(Command::ResetOrientation));
        assert!(
            !c.update(0.2, Confidences::default(), None, &RobotState::default())
                .train
        );
        assert!(c.update(0.3, CORRECT, None, &RobotState::default()).train);
    }

    #[test]
    fn nothing_is_learned_while_penalised_contradicted_or_lost() {
        let mut c = BehaviourController::new(&ControllerParams::default());
        let pen = RobotState {
            penalised: true,
            ..RobotState::default()
        };
        assert!(!c.update(0.0, CORRECT, None, &pen).train);
        let lost = RobotState {
            localization_spread: 2.0,
            ..RobotState::default()
        };
        assert!(!c.update(0.1, CORRECT, None, &lost).train);
        assert!(!c.update(0.2, MIRRORED, None, &RobotState::default()).train);
        assert!(c.update(0.3, CORRECT, None, &RobotState::default()).train);
        assert!(
            !c.update(0.4, CORRECT, Some(0.9), &RobotState::default()).train,
            "the frame contradicts the pose"
        );
        assert!(c.update(0.5, CORRECT, Some(1.5), &RobotState::default()).train);
    }

    #[test]
    fn when_flip_and_purge_are_both_due_the_flip_is_sent_alone() {
        let params = ControllerParams {
            min_lead: 0.0,
            flip_confidence: 0.0,
            purge_confidence: 0.0,
            purge_min_reflection_share: 0.0,
            hold_s: 0.0,
            confirmed_hold_s: 0.0,
            cooldown_s: 0.0,
            flip_min_contradiction: 0.0,
            ..ControllerParams::default()
        };
        let mut c = BehaviourController::new(&params);
        let even = Confidences {
            current: 0.5,
            mirrored: 0.5,
        };
        let state = RobotState {
            reflection_share: 1.0,
            ..RobotState::default()
        };
        let d = c.update(0.0, even, None, &state);
        assert_eq!(d.command, Some(Command::FlipPose));
        assert!(!d.train, "no learning in the cycle of a command");
    }

    /// Feeds a lead of the mirrored pose for `seconds` with these frames (margin,
    /// mirror contrast); the commands.
    fn lead_with(
        c: &mut BehaviourController,
        from: f64,
        frames: &[(FrameMargin, Option<f64>)],
    ) -> Vec<Command> {
        let state = RobotState::default();
        frames
            .iter()
            .enumerate()
            .filter_map(|(k, (m, contrast))| {
                c.update_with_contrast(from + 0.1 * k as f64, MIRRORED, *m, *contrast, &state)
                    .command
            })
            .collect()
    }

    #[test]
    fn a_lead_of_the_mirrored_pose_flips_only_once_enough_frames_match_the_mirrored_pose_better() {
        // A filter leaning to the mirror with no frame to back it (the head on
        // the ball, looking at the carpet): nothing.
        let mut c = BehaviourController::new(&ControllerParams::default());
        assert!(lead_with(&mut c, 0.0, &[(None, None); 30]).is_empty());
        // New ground at the current pose (margin 0) in a hall the model found
        // alike at both ends does not count either.
        assert!(lead_with(&mut c, 3.0, &[(Some(0.0), Some(1.0)); 30]).is_empty());
        // Two frames backing it are not enough, the third is.
        let mut c = BehaviourController::new(&ControllerParams::default());
        let mut frames = vec![(None, None); 10];
        frames.extend([(Some(0.5), Some(10.0)); 2]);
        assert!(lead_with(&mut c, 0.0, &frames).is_empty());
        assert_eq!(
            lead_with(&mut c, 1.2, &[(Some(0.5), Some(10.0))]),
            vec![Command::FlipPose]
        );
        // Frames that match both poses alike do not back it.
        let mut c = BehaviourController::new(&ControllerParams::default());
        assert!(lead_with(&mut c, 0.0, &[(Some(0.95), Some(10.0)); 30]).is_empty());
    }

    #[test]
    fn in_doubt_frames_favouring_the_mirror_by_a_little_do_not_flip_however_long_they_hold() {
        let params = ControllerParams::default();
        assert_eq!(params.flip_min_contradiction_in_doubt, 2.0);
        // Not confirmed since the start: frames favouring the mirror 1.7
        // times (past flip_min_contradiction, short of the in-doubt 2) do not
        // flip, however long the lead holds; 2.5 times do.
        let mut c = BehaviourController::new(&params);
        assert!(lead_with(&mut c, 0.0, &[(Some(0.6), Some(10.0)); 60]).is_empty());
        let mut c = BehaviourController::new(&params);
        assert_eq!(
            lead_with(&mut c, 0.0, &[(Some(0.4), Some(10.0)); 10]),
            vec![Command::FlipPose]
        );
        // At 0 flip_min_contradiction (1.25) decides: 1.7 times flip.
        let mut c = BehaviourController::new(&ControllerParams {
            flip_min_contradiction_in_doubt: 0.0,
            ..ControllerParams::default()
        });
        assert_eq!(
            lead_with(&mut c, 0.0, &[(Some(0.6), Some(10.0)); 10]),
            vec![Command::FlipPose]
        );
    }

    #[test]
    fn a_confirmed_pose_is_flipped_by_its_own_lead_only_on_frames_favouring_the_mirror_as_much_as_the_confirmed_gate_asks(
    ) {
        let confirmed = |params: &ControllerParams| {
            let mut c = BehaviourController::new(params);
            let state = RobotState::default();
            for k in 0..10 {
                let d = c.update_with_contrast(0.1 * f64::from(k), CORRECT, Some(2.0), Some(10.0), &state);
                assert_eq!(d.command, None);
            }
            assert!(c.pose_confirmed());
            c
        };
        let params = ControllerParams::default();
        assert_eq!(params.flip_min_contradiction_confirmed, 2.5);
        // Frames favouring the mirror twice, held long: past the in-doubt
        // gate (2), short of the confirmed one (2.5): nothing.
        let mut c = confirmed(&params);
        assert!(lead_with(&mut c, 1.0, &[(Some(0.5), Some(10.0)); 60]).is_empty());
        // Three times: the flip, once the confirmed hold (3 s) is over.
        let mut c = confirmed(&params);
        let third = (Some(1.0 / 3.0), Some(10.0));
        assert!(lead_with(&mut c, 1.0, &[third; 25]).is_empty(), "held 2.4 s");
        assert_eq!(lead_with(&mut c, 3.5, &[third; 15]), vec![Command::FlipPose]);
        // At 0 flip_min_contradiction (1.25) decides: twice flips, and so
        // do 1.7 times, where a pose in doubt needs twice.
        let off = ControllerParams {
            flip_min_contradiction_confirmed: 0.0,
            ..ControllerParams::default()
        };
        for margin in [0.5, 0.6] {
            let mut c = confirmed(&off);
            let commands = lead_with(&mut c, 1.0, &[(Some(margin), Some(10.0)); 40]);
            assert_eq!(commands, vec![Command::FlipPose], "margin {margin}");
        }
    }

    #[test]
    fn frames_on_new_ground_alone_do_not_flip_a_pose_but_back_a_frame_that_scores_both_poses() {
        // Every frame of the lead on ground the model does not know at the
        // current pose, matching the mirrored pose best, in a model that
        // cannot yet tell how alike the ends are (no contrast): nothing.
        let mut c = BehaviourController::new(&ControllerParams::default());
        assert!(lead_with(&mut c, 0.0, &[(Some(0.0), None); 30]).is_empty());
        // One frame of tiles known at both poses that favours the mirror as
        // much as the in-doubt gate asks: with the new ground's frames (which
        // count towards the three, weighing nothing) the lead flips.
        let mut frames = vec![(Some(0.0), None); 5];
        frames.push((Some(0.45), Some(10.0)));
        assert_eq!(lead_with(&mut c, 5.0, &frames), vec![Command::FlipPose]);
        // Off, new ground alone flips as before.
        let mut c = BehaviourController::new(&ControllerParams {
            flip_min_frames_scoring_both: 0,
            ..ControllerParams::default()
        });
        assert_eq!(
            lead_with(&mut c, 0.0, &[(Some(0.0), None); 10]),
            vec![Command::FlipPose]
        );
    }

    #[test]
    fn frames_on_new_ground_count_towards_a_flip_but_weigh_nothing_unless_the_team_names_them() {
        let params = ControllerParams::default();
        assert!(params.flip_strength_from_frames_scoring_both);
        // Five frames on new ground and one of tiles known at both poses that
        // favours the mirror by 2 %: the strength is that frame's, 1.02, short
        // of the in-doubt gate (2), however long the lead holds.
        let mut frames = vec![(Some(0.0), Some(10.0)); 5];
        frames.push((Some(0.98), Some(10.0)));
        frames.extend([(None, None); 40]);
        let mut c = BehaviourController::new(&params);
        assert!(lead_with(&mut c, 0.0, &frames).is_empty());
        // Without the parameter they count as the strongest contradiction a
        // frame can bring, and the lead flips.
        let mut c = BehaviourController::new(&ControllerParams {
            flip_strength_from_frames_scoring_both: false,
            ..params.clone()
        });
        assert_eq!(lead_with(&mut c, 0.0, &frames), vec![Command::FlipPose]);
        // New ground with two frames favouring the mirror 2.5 times: they carry
        // the flip (three frames counted, two scoring both).
        let mut frames = vec![(Some(0.0), Some(10.0)); 5];
        frames.extend([(Some(0.4), Some(10.0)); 2]);
        let mut c = BehaviourController::new(&params);
        assert_eq!(lead_with(&mut c, 0.0, &frames), vec![Command::FlipPose]);
        // Where the team's support names new ground for what it is
        // (`team_new_ground_support`, short of its own flip), it weighs as
        // before: the first set of frames flips.
        let state = RobotState {
            team_mirrored_support: params.team_new_ground_support,
            ..RobotState::default()
        };
        assert!(state.team_mirrored_support < params.team_flip_support);
        let mut frames = vec![(Some(0.0), Some(10.0)); 5];
        frames.push((Some(0.98), Some(10.0)));
        let mut c = BehaviourController::new(&params);
        let commands: Vec<Command> = frames
            .iter()
            .enumerate()
            .filter_map(|(k, (m, contrast))| {
                c.update_with_contrast(0.1 * k as f64, MIRRORED, *m, *contrast, &state)
                    .command
            })
            .collect();
        assert_eq!(commands, vec![Command::FlipPose]);
    }

    #[test]
    fn the_teams_support_for_a_mirror_lets_frames_on_new_ground_flip_a_pose() {
        let lead = |support: f64| {
            let mut c = BehaviourController::new(&ControllerParams::default());
            let state = RobotState {
                team_mirrored_support: support,
                ..RobotState::default()
            };
            (0..30)
                .filter_map(|k| {
                    c.update_with_contrast(0.1 * f64::from(k), MIRRORED, Some(0.0), None, &state)
                        .command
                })
                .collect::<Vec<_>>()
        };
        // Below the team's word (0.8), above the stand-in (0.5): the new
        // ground's frames carry the flip.
        assert_eq!(lead(0.6), vec![Command::FlipPose]);
        // Too little support: new ground alone does not.
        assert!(lead(0.3).is_empty());
    }

    #[test]
    fn in_a_hall_whose_ends_look_alike_frames_that_favour_the_mirror_do_not_flip() {
        // The model's two ends differ less than a frame from its own tiles:
        // whichever end is better learned wins a frame, and no frame passes
        // the gates (seconds of them are a lasting lead's: 2.9 s at these
        // margins, `a_lasting_lead_on_stronger_frames_flips_sooner_...`).
        let mut c = BehaviourController::new(&ControllerParams::default());
        assert!(lead_with(&mut c, 0.0, &[(Some(0.3), Some(1.2)); 20]).is_empty());
        // Where the model tells the ends apart the same frames flip.
        assert_eq!(
            lead_with(&mut c, 3.0, &[(Some(0.3), Some(8.0)); 30]),
            vec![Command::FlipPose]
        );
        // The team's word does not need the frames.
        let mut c = BehaviourController::new(&ControllerParams::default());
        let state = RobotState {
            team_mirrored_support: 1.0,
            ..RobotState::default()
        };
        let flipped = (0..10)
            .filter_map(|k| {
                c.update_with_contrast(0.1 * f64::from(k), MIRRORED, None, Some(1.0), &state)
                    .command
            })
            .collect::<Vec<_>>();
        assert_eq!(flipped, vec![Command::FlipPose]);
    }

    #[test]
    fn a_flip_names_the_rule_that_sent_it() {
        let reason = |c: &mut BehaviourController, frame: (FrameMargin, Option<f64>), state: RobotState| {
            (0..80)
                .find_map(|k| {
                    let d = c.update_with_contrast(0.1 * f64::from(k), MIRRORED, frame.0, frame.1, &state);
                    d.command.map(|cmd| (cmd, d.flip_evidence.map(|e| e.reason)))
                })
                .expect("a flip")
        };
        let alone = RobotState::default();
        // Frames that tell the mirror apart clearly.
        let mut c = BehaviourController::new(&ControllerParams::default());
        assert_eq!(
            reason(&mut c, (Some(0.2), Some(8.0)), alone),
            (Command::FlipPose, Some(FlipReason::Contradicted))
        );
        // Seconds of frames below the contrast gates.
        let mut c = BehaviourController::new(&ControllerParams::default());
        assert_eq!(
            reason(&mut c, (Some(0.1), Some(2.5)), alone),
            (Command::FlipPose, Some(FlipReason::Lasting))
        );
        // What the lasting lead held: frames ten times for the mirror, its
        // shortest hold (2 s) of them.
        let mut c = BehaviourController::new(&ControllerParams::default());
        let e = (0..80)
            .find_map(|k| {
                c.update_with_contrast(0.1 * f64::from(k), MIRRORED, Some(0.1), Some(2.5), &alone)
                    .flip_evidence
            })
            .expect("a flip");
        assert!((e.held_s - 2.0).abs() < 1e-9, "{e:?}");
        assert_eq!((e.frames, e.lasting_frames, e.confirmed), (0, 21, false), "{e:?}");
        assert!((e.contradiction - 1.0).abs() < 1e-12, "{e:?}");
        assert!((e.lasting_contradiction - 10.0).abs() < 1e-9, "{e:?}");
        // The team's word, with frames that tell nothing.
        let team = RobotState {
            team_mirrored_support: 1.0,
            ..RobotState::default()
        };
        let mut c = BehaviourController::new(&ControllerParams::default());
        assert_eq!(
            reason(&mut c, (Some(1.0), Some(1.0)), team),
            (Command::FlipPose, Some(FlipReason::Team))
        );
        // Other commands name none.
        let mut c = BehaviourController::new(&ControllerParams::default());
        let fallen = RobotState {
            fallen: true,
            ..RobotState::default()
        };
        c.update(0.0, CORRECT, None, &fallen);
        let up = c.update(0.1, CORRECT, None, &alone);
        assert_eq!(
            (up.command, up.flip_evidence),
            (Some(Command::ResetOrientation), None)
        );
    }

    #[test]
    fn seconds_of_frames_that_favour_the_mirror_clearly_flip_a_pose_in_doubt_below_the_contrast_gates() {
        // A substitute whose head stays on a part of the hall the model tells
        // apart only 2.5 times a frame's usual distance: every frame favours
        // the mirror ten times, none passes the gates (3 in doubt, 5).
        let clear = [(Some(0.1), Some(2.5)); 80];
        // Every lasting lead held its whole 5 s (frames that favour the
        // mirror more flip sooner by default: the next test).
        let whole = ControllerParams {
            flip_lasting_min_s: 5.0,
            ..ControllerParams::default()
        };
        let mut c = BehaviourController::new(&whole);
        assert!(!c.frame_tells_apart(Some(0.1), Some(2.5)));
        let flips = |c: &mut BehaviourController, frames: &[(FrameMargin, Option<f64>)]| {
            let state = RobotState::default();
            frames
                .iter()
                .enumerate()
                .filter_map(|(k, (m, contrast))| {
                    let t = 0.1 * k as f64;
                    c.update_with_contrast(t, MIRRORED, *m, *contrast, &state)
                        .command
                        .map(|cmd| (cmd, t))
                })
                .collect::<Vec<_>>()
        };
        // Five seconds of it flip, not before.
        let got = flips(&mut c, &clear);
        assert_eq!(got.len(), 1, "{got:?}");
        assert_eq!(got[0].0, Command::FlipPose);
        assert!((got[0].1 - 5.0).abs() < 1e-9, "{got:?}");
        // Frames favouring it a little over twice do too; frames favouring
        // it 1.7 times do not, nor new ground (margin 0).
        let mut c = BehaviourController::new(&whole);
        let got = flips(&mut c, &[(Some(0.45), Some(2.5)); 80]);
        assert_eq!(got.len(), 1, "{got:?}");
        assert!((got[0].1 - 5.0).abs() < 1e-9, "{got:?}");
        for weak in [(Some(0.6), Some(2.5)), (Some(0.0), Some(2.5))] {
            let mut c = BehaviourController::new(&ControllerParams::default());
            assert!(flips(&mut c, &[weak; 80]).is_empty(), "{weak:?}");
        }
        // With a floor on the model's contrast, frames below it do not count.
        let floor = ControllerParams {
            flip_lasting_min_mirror_contrast: 3.0,
            ..ControllerParams::default()
        };
        let mut c = BehaviourController::new(&floor);
        assert!(flips(&mut c, &clear).is_empty());
        // A pose the room confirmed, with nothing since that can mirror a
        // robot, is not flipped by them.
        let mut c = BehaviourController::new(&ControllerParams::default());
        assert!(run(&mut c, 0.0, 1.0, CORRECT, RobotState::default()).is_empty());
        assert!(c.pose_confirmed());
        assert!(lead_with(&mut c, 1.0, &clear).is_empty());
        // Off, nothing.
        let mut c = BehaviourController::new(&ControllerParams {
            flip_lasting_s: 0.0,
            ..ControllerParams::default()
        });
        assert!(flips(&mut c, &clear).is_empty());
    }

    #[test]
    fn a_lasting_lead_on_stronger_frames_flips_sooner_but_not_before_its_shortest_hold() {
        // Frames at `frame` (margin, the model's contrast) after `told` frames
        // that tell the poses apart (contrast 6) and favour the current pose
        // 4 times; the first flip's time.
        let first_flip_after = |params: &ControllerParams, told: u32, frame: (f64, f64)| {
            let mut c = BehaviourController::new(params);
            let state = RobotState::default();
            (0..100).find_map(|k| {
                let t = 0.1 * f64::from(k);
                let (m, contrast) = if k < told { (4.0, 6.0) } else { frame };
                c.update_with_contrast(t, MIRRORED, Some(m), Some(contrast), &state)
                    .command
                    .map(|cmd| {
                        assert_eq!(cmd, Command::FlipPose);
                        t
                    })
            })
        };
        let first_flip = |params: &ControllerParams, frame: (f64, f64)| first_flip_after(params, 0, frame);
        let at = |t: Option<f64>, want: f64| t.is_some_and(|t| (t - want).abs() < 1e-9);
        let default = ControllerParams::default();
        // 5 s of frames at twice is the evidence a lasting lead needs: frames
        // 3.3 times for the mirror bring it in 2.9 s, 2.2 times in 4.4 s,
        // whether the model's ends differ there 4 times, 2.5 or 1.2 times.
        for (frame, want) in [((0.3, 4.0), 2.9), ((0.45, 2.5), 4.4), ((0.3, 1.2), 2.9)] {
            let t = first_flip(&default, frame);
            assert!(at(t, want), "{frame:?}: {t:?}");
        }
        // Frames 1.7 times for the mirror never flip it.
        assert_eq!(first_flip(&default, (0.6, 2.5)), None);
        // Never before the shortest hold (2 s): frames ten times for the
        // mirror bring the evidence within 1.5 s.
        assert!(at(first_flip(&default, (0.1, 2.5)), 2.0));
        // Where the frames that tell the poses apart favour the pose, the
        // lead holds its whole 5 s.
        assert!(at(first_flip_after(&default, 2, (0.3, 4.0)), 5.0));
        // A shortest hold of the lasting one (or beyond): every lasting lead
        // holds 5 s.
        for whole in [5.0, 8.0] {
            let longer = ControllerParams {
                flip_lasting_min_s: whole,
                ..ControllerParams::default()
            };
            assert!(at(first_flip(&longer, (0.3, 4.0)), 5.0));
        }
    }

    #[test]
    fn a_confidence_lead_on_frames_that_cannot_tell_the_pose_from_its_mirror_does_not_confirm_it() {
        // A robot whose pose was reset: its frames score the believed pose
        // only (no margin, the model's contrast 0), and the room's
        // confidence in that pose rises.
        let blind = |c: &mut BehaviourController, from: f64, to: f64| {
            // A cycle before: the reset below is not the start's.
            let _ = c.update_with_contrast(from - 0.1, CORRECT, None, Some(0.0), &RobotState::default());
            let mut k = 0;
            while from + 0.1 * f64::from(k) < to {
                let state = RobotState {
                    localization_reset: k == 0,
                    ..RobotState::default()
                };
                let t = from + 0.1 * f64::from(k);
                assert_eq!(
                    c.update_with_contrast(t, CORRECT, None, Some(0.0), &state)
                        .command,
                    None
                );
                k += 1;
            }
        };
        let clear = [(Some(0.1), Some(2.5)); 80];
        let mut c = BehaviourController::new(&ControllerParams::default());
        blind(&mut c, 0.0, 3.0);
        assert!(!c.pose_confirmed(), "a lead alone confirms nothing after a reset");
        // So the pose is still in doubt: seconds of frames favouring the
        // mirror clearly flip it after the in-doubt hold.
        let got = lead_with(&mut c, 3.0, &clear[..40]);
        assert_eq!(got, vec![Command::FlipPose]);

        // One frame that tells the pose apart, and the lead confirms it: the
        // same frames then do not flip it.
        let mut c = BehaviourController::new(&ControllerParams::default());
        blind(&mut c, 0.0, 3.0);
        let state = RobotState::default();
        let _ = c.update_with_contrast(3.0, CORRECT, Some(2.0), Some(6.0), &state);
        let mut t = 3.1;
        while t < 4.0 {
            let _ = c.update_with_contrast(t, CORRECT, None, Some(0.0), &state);
            t += 0.1;
        }
        assert!(c.pose_confirmed());
        assert!(lead_with(&mut c, 4.0, &clear).is_empty());

        // At the start, where the rules put the robot (its
        // self-localization set with the first frame), the lead confirms.
        let mut c = BehaviourController::new(&ControllerParams::default());
        for k in 0..30 {
            let state = RobotState {
                localization_reset: k == 0,
                ..RobotState::default()
            };
            let _ = c.update_with_contrast(0.1 * f64::from(k), CORRECT, None, Some(0.0), &state);
        }
        assert!(c.pose_confirmed());

        // Off, the confidences alone confirm (the paper's way).
        let mut c = BehaviourController::new(&ControllerParams {
            confirm_only_when_told_apart: false,
            ..ControllerParams::default()
        });
        blind(&mut c, 0.0, 3.0);
        assert!(c.pose_confirmed());
        assert!(lead_with(&mut c, 3.0, &clear).is_empty());
    }

    #[test]
    fn frames_of_middling_contrast_flip_a_pose_in_doubt_only_where_they_favour_the_mirror_strongly() {
        // Frames favouring the mirror 5 times where the model tells its ends
        // apart 4 times a frame's usual distance: between the two gates (3 and
        // 5), and decisive (0.2 × 4 ≤ 1).
        let strong = [(Some(0.2), Some(4.0)); 60];
        // Never confirmed (the start): the pose is in doubt, they flip it.
        let mut c = BehaviourController::new(&ControllerParams::default());
        assert!(c.frame_tells_apart(Some(0.2), Some(4.0)));
        assert_eq!(lead_with(&mut c, 0.0, &strong[..10]), vec![Command::FlipPose]);
        // Frames favouring it twice only, as a right robot's do by chance in
        // a hall whose ends look alike: they do not pass the gate, and do
        // not flip before the lasting lead's hold (`flip_lasting_s`).
        let mut c = BehaviourController::new(&ControllerParams::default());
        assert!(!c.frame_tells_apart(Some(0.5), Some(4.0)));
        assert!(lead_with(&mut c, 0.0, &[(Some(0.5), Some(4.0)); 49]).is_empty());
        // Confirmed, with nothing since that can mirror a robot: the strong
        // frames do not either.
        let mut c = BehaviourController::new(&ControllerParams::default());
        assert!(run(&mut c, 0.0, 1.0, CORRECT, RobotState::default()).is_empty());
        assert!(c.pose_confirmed());
        assert!(!c.frame_tells_apart(Some(0.2), Some(4.0)));
        assert!(lead_with(&mut c, 1.0, &strong).is_empty());
        // After a penalty the same pose is in doubt again, and they do.
        let penalised = RobotState {
            penalised: true,
            ..RobotState::default()
        };
        c.update(7.0, MIRRORED, None, &penalised);
        assert!(!c.pose_confirmed());
        assert_eq!(lead_with(&mut c, 7.1, &strong[..10]), vec![Command::FlipPose]);
        // Below the gate in doubt, or on new ground (margin 0), nothing.
        let c = BehaviourController::new(&ControllerParams::default());
        assert!(!c.frame_tells_apart(Some(0.2), Some(2.9)));
        assert!(!c.frame_tells_apart(Some(0.0), Some(4.0)));
        assert!(c.frame_tells_apart(Some(0.9), Some(5.0)));
    }
}

//! A simulated robot: its plan, set-up, activity, statistics, events, and the robot itself.

use super::*;

/// What a robot is doing.
#[derive(Clone, Debug, PartialEq)]
pub enum Plan {
    /// Stands and scans with its head.
    Stand,
    /// Walks to these points (team frame) one after the other on its own
    /// localization, then stands.
    Route(Vec<[f64; 2]>),
    /// Plays: a field player goes to the ball when it is its team's nearest, else
    /// to its home position; a goalkeeper keeps to its home position.
    Play { home: [f64; 2], goalkeeper: bool },
}

/// Where a robot's room awareness runs.
#[derive(Clone, Debug, Default)]
pub enum Awareness {
    /// Nowhere: self-localization only.
    #[default]
    None,
    /// In the world, with these parameters.
    Local(Box<RoomAwarenessParams>),
    /// Outside the world, in a robot agent: [`World::sense`] hands out the robot's
    /// frames, [`World::act`] takes the agent's answers.
    Remote,
}

impl From<Option<RoomAwarenessParams>> for Awareness {
    fn from(p: Option<RoomAwarenessParams>) -> Self {
        p.map_or(Awareness::None, |p| Awareness::Local(Box::new(p)))
    }
}

/// How a robot starts.
#[derive(Clone, Debug)]
pub struct RobotSetup {
    /// 0 or 1.
    pub team: u8,
    /// 1 to 5 (or more in tests).
    pub player: u8,
    /// True start pose, team frame.
    pub start: RobotPose,
    /// Where its self-localization believes it starts (usually `start`; its
    /// mirror for a bad start).
    pub believed_start: RobotPose,
    pub plan: Plan,
    pub awareness: Awareness,
    /// Whether falls and penalties happen to this robot.
    pub accidents: bool,
}

/// What a robot is busy with.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Activity {
    Playing,
    Fallen { get_up_at: f64, heading_change: f64 },
    Penalised { back_at: f64 },
}

/// Counts of one robot over a run.
#[derive(Clone, Copy, Debug, Default, PartialEq, serde::Serialize)]
pub struct RobotStats {
    /// Time on the field with the estimate nearer the mirrored truth, seconds.
    pub mirrored_s: f64,
    pub flips: u32,
    pub purges: u32,
    pub resets: u32,
    /// Flips sent while the pose was right.
    pub wrong_signals: u32,
    pub falls: u32,
    pub penalties: u32,
}

/// Something that happened.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Event {
    pub time: f64,
    /// Index of the robot in [`World::robots`].
    pub robot: usize,
    pub kind: EventKind,
}

#[derive(Clone, Copy, Debug, PartialEq)]
pub enum EventKind {
    /// A room-awareness command; whether the pose was right before it (for a
    /// flip: whether the flip made the pose worse, position and heading
    /// together, [`super::sensing::flip_makes_it_worse`]: a wrong signal).
    Command {
        command: Command,
        pose_was_right: bool,
    },
    Fell,
    GotUp,
    Penalised,
    Unpenalised,
    /// A goal for this team (0 or 1).
    Goal {
        team: u8,
    },
}

/// One simulated robot.
#[derive(Debug)]
pub struct SimRobot {
    pub team: u8,
    pub player: u8,
    /// True pose, team frame.
    pub truth: RobotPose,
    pub head: HeadAngles,
    pub activity: Activity,
    pub plan: Plan,
    pub localization: MonteCarloLocalization,
    /// The room awareness when it runs in the world.
    pub awareness: Option<RoomAwareness>,
    /// Whether the room awareness runs in an agent outside the world.
    pub remote: bool,
    /// The room awareness's output of the last frame (in the world).
    pub last_output: Option<FrameOutput>,
    /// The last confidences in the current and the mirrored pose, wherever the
    /// room awareness runs.
    pub confidences: Option<[f64; 2]>,
    pub stats: RobotStats,
    /// The head joint angles and the torso tilt as the robot's own sensors read
    /// them (what its room awareness gets).
    pub measured_head: HeadAngles,
    pub measured_torso: TorsoTilt,
    /// The true torso tilt (swaying while walking).
    pub(super) torso: TorsoTilt,
    /// This robot's camera mounting error: yaw, pitch, roll offsets, radians.
    pub(super) camera_offset: [f64; 3],
    /// The body rotation odometry reported in the last tick, radians.
    pub(super) odometry_turn: f64,
    /// Localization resets already told to the room awareness.
    pub(super) resets_told: u64,
    pub(super) accidents: bool,
    pub(super) route_next: usize,
    pub(super) head_phase: f64,
    pub(super) last_yaw: f64,
    /// How the head moves, and the state of a ball-tracking head.
    pub head_mode: HeadMode,
    pub gaze: GazeState,
    /// The head's angles in the tick before (the joint sensors lag behind).
    pub(super) prev_head: HeadAngles,
    /// How this robot's camera responds, against the nominal.
    pub camera_response: CameraResponse,
    /// Whether its behaviour honours the glances its room awareness asks for
    /// (between its looks at the ball).
    pub honours_glances: bool,
    pub(super) kick_ready_at: f64,
    pub(super) rng: ChaCha8Rng,
}

/// Position error above which a pose counts as wrong, metres.
pub const POSE_RIGHT_M: f64 = 1.0;

impl SimRobot {
    /// The self-localization's estimate (team frame).
    pub fn estimate(&self) -> RobotPose {
        self.localization.estimate()
    }

    /// Position and heading error of the estimate against the truth.
    pub fn pose_error(&self) -> (f64, f64) {
        let e = self.estimate();
        (
            (e.x() - self.truth.x()).hypot(e.y() - self.truth.y()),
            normalize_angle(e.theta() - self.truth.theta()).abs(),
        )
    }

    /// Whether the estimate is nearer the mirrored truth than the truth (and not
    /// simply right, which near the centre spot is both).
    pub fn is_mirrored(&self) -> bool {
        let e = self.estimate();
        let m = self.truth.mirrored();
        let to_truth = (e.x() - self.truth.x()).hypot(e.y() - self.truth.y());
        let to_mirror = (e.x() - m.x()).hypot(e.y() - m.y());
        to_truth > POSE_RIGHT_M && to_mirror < to_truth
    }

    /// True pose in the world frame.
    pub fn world_pose(&self) -> RobotPose {
        to_world(self.team, self.truth)
    }

    pub fn on_field(&self) -> bool {
        !matches!(self.activity, Activity::Penalised { .. })
    }

    /// Lets falls and penalties happen to this robot, or not.
    pub fn set_accidents(&mut self, on: bool) {
        self.accidents = on;
    }

    /// Falls at `t`: lies for a while, then gets up with its heading changed by
    /// an unknown amount and its position jittered.
    pub(super) fn fall(&mut self, t: f64, p: &WorldParams) {
        self.fall_turning(t, p, None);
    }

    /// [`Self::fall`] with the heading changed by `turn` (radians) when given.
    pub(super) fn fall_turning(&mut self, t: f64, p: &WorldParams, turn: Option<f64>) {
        let lying = self
            .rng
            .random_range(p.lying_s[0]..=p.lying_s[1].max(p.lying_s[0]));
        let drawn = self.rng.random_range(-PI..PI);
        let heading_change = turn.unwrap_or(drawn);
        let n = Normal::new(0.0, 0.05).ok();
        let (dx, dy) = n.map_or((0.0, 0.0), |n| (n.sample(&mut self.rng), n.sample(&mut self.rng)));
        self.truth = RobotPose::new(self.truth.x() + dx, self.truth.y() + dy, self.truth.theta());
        self.activity = Activity::Fallen {
            get_up_at: t + lying,
            heading_change,
        };
        self.stats.falls += 1;
    }

    /// Sets the self-localization to the mirrored pose (the paper's "incorrect"
    /// initial pose). Its software knows it was set, not that it is wrong.
    pub fn mislocalize(&mut self) {
        self.localization.reset_to(self.truth.mirrored(), 0.05, 0.05);
    }

    /// Whether the self-localization was set or reset since the last frame: what
    /// the robot's software tells its room awareness.
    pub(super) fn take_reset(&mut self) -> bool {
        let resets = self.localization.resets();
        let reset = resets != self.resets_told;
        self.resets_told = resets;
        reset
    }

    /// Robot `i`'s frame for its room awareness, built from its sensors and its
    /// self-localization's belief only: `image` and `occluders` as its camera and
    /// obstacle detection give them, `ball` as it sees it.
    #[allow(clippy::too_many_arguments)]
    pub(super) fn frame(
        &mut self,
        i: usize,
        t: f64,
        tick: u64,
        image: YuyvBuffer,
        occluders: Vec<PixelRect>,
        ball: Option<BallSeen>,
        fallen: bool,
        penalised: bool,
    ) -> SensorFrame {
        let belief = self.localization.summary();
        SensorFrame {
            robot: i,
            team: self.team,
            player: self.player,
            time: t,
            tick,
            image,
            estimate: belief.estimate,
            spread: belief.spread,
            reflection_share: belief.reflection_share,
            heading_spread: belief.heading_spread,
            head: self.measured_head,
            torso: self.measured_torso,
            odometry_rotation: self.odometry_turn,
            localization_reset: self.take_reset(),
            fallen,
            penalised,
            occluders,
            ball,
        }
    }
}

pub(super) fn to_world(team: u8, pose: RobotPose) -> RobotPose {
    if team == 0 {
        pose
    } else {
        pose.mirrored()
    }
}

pub(super) fn point_to_team(team: u8, p: [f64; 2]) -> [f64; 2] {
    if team == 0 {
        p
    } else {
        [-p[0], -p[1]]
    }
}

/// A scanning head: ±1.5 rad in 6 s, slightly down.
pub fn head_scan(t: f64) -> HeadAngles {
    let phase = (t / 6.0).rem_euclid(1.0);
    let tri = if phase < 0.5 {
        4.0 * phase - 1.0
    } else {
        3.0 - 4.0 * phase
    };
    HeadAngles {
        yaw: 1.5 * tri,
        pitch: 0.15,
    }
}

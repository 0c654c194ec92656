//! The simulated world: robots of two teams on the field in a venue, their motion
//! (walking on their own localization, head scans, falls, penalties), their
//! self-localization and, where enabled, their room awareness, all advanced by one
//! simulated clock with seeded randomness. The same seed gives the same run.
//!
//! Frames: every robot's pose, plan and belief are in its *team's* field frame
//! (own goal at −x, as in SPL code). Team 0's frame is the world frame; team 1's is
//! the world frame turned by half a circle, which is exactly the point mirror, so
//! [`RobotPose::mirrored`] converts between them. The renderer and the ball work in
//! the world frame.

use std::f64::consts::{PI, TAU};

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};
use robot_agent::camera::{
    camera_pose, project_field_point, CameraParams, HeadAngles, Intrinsics, TorsoTilt,
};
use robot_agent::frames::{normalize_angle, CameraToField, Field, Point2, Point3, RobotPose};
use robot_agent::histogram::PixelRect;
use robot_agent::yuyv::YuyvBuffer;
use robot_agent::{
    Command, FrameInput, FrameOutput, RobotState, RoomAwareness, RoomAwarenessParams, SelfLocalization,
};

use crate::field::dims;
use crate::localization::{LocalizationParams, MonteCarloLocalization, Percept};
use crate::perception::{perceive, PerceptionParams};
use crate::render::{Effects, Renderer, SceneObject, BALL_RADIUS, NAO_HEIGHT, NAO_RADIUS};
use crate::venue::Venue;

/// Disturbances of the images, each with a strength (0: off).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Disturbances {
    /// Lighting drift: 1 swings the gain by ±20 % and the white balance by ±8
    /// levels over a minute or two.
    pub lighting: f64,
    /// Share of the venue's walking spectators present.
    pub spectators: f64,
    /// Camera noise, standard deviation in Y levels.
    pub noise: f64,
    /// Exposure time, milliseconds: the motion blur of a turning head.
    pub exposure_ms: f64,
}

impl Disturbances {
    pub const NONE: Self = Self {
        lighting: 0.0,
        spectators: 0.0,
        noise: 0.0,
        exposure_ms: 0.0,
    };
    /// What a competition hall does to the images.
    pub const COMPETITION: Self = Self {
        lighting: 0.5,
        spectators: 0.5,
        noise: 3.0,
        exposure_ms: 8.0,
    };
}

/// What a real robot's own sensors get wrong, none of it known to the room
/// awareness: joint angles read with noise and a delay against the image,
/// the torso swaying while walking (read by the inertial unit with noise), and
/// each robot's camera mounted a little off its nominal pose.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SensorErrors {
    /// Standard deviation of the head joint angles as read, radians.
    pub head_noise_rad: f64,
    /// How much older the joint angles are than the image, seconds.
    pub head_latency_s: f64,
    /// Standard deviation of each robot's fixed camera offsets (yaw, pitch and
    /// roll), radians: its calibration error.
    pub calibration_rad: f64,
    /// Torso roll and pitch amplitudes while walking, radians, at `sway_hz`.
    pub sway_rad: [f64; 2],
    pub sway_hz: f64,
    /// Standard deviation of the torso tilt as the inertial unit reads it, radians.
    pub imu_noise_rad: f64,
}

impl SensorErrors {
    /// Sensors that read the truth (for tests of the room awareness itself).
    pub const NONE: Self = Self {
        head_noise_rad: 0.0,
        head_latency_s: 0.0,
        calibration_rad: 0.0,
        sway_rad: [0.0, 0.0],
        sway_hz: 2.0,
        imu_noise_rad: 0.0,
    };
    /// A NAO's: joint angles to 0.3°, 30 ms older than the image; cameras off
    /// by 1° per axis; 2.5° of roll and 1° of pitch at 2 Hz while walking, read
    /// to 0.5°.
    pub const NAO: Self = Self {
        head_noise_rad: 0.3 * std::f64::consts::PI / 180.0,
        head_latency_s: 0.03,
        calibration_rad: 1.0 * std::f64::consts::PI / 180.0,
        sway_rad: [
            2.5 * std::f64::consts::PI / 180.0,
            1.0 * std::f64::consts::PI / 180.0,
        ],
        sway_hz: 2.0,
        imu_noise_rad: 0.5 * std::f64::consts::PI / 180.0,
    };
}

/// Settings of the world.
#[derive(Clone, Debug, PartialEq)]
pub struct WorldParams {
    /// Image size rendered for each robot.
    pub width: u32,
    pub height: u32,
    /// Camera model used for rendering.
    pub camera: CameraParams,
    /// Ticks per second: camera frames, percepts, localization and room awareness.
    pub rate_hz: f64,
    /// Walking speed, m/s, and turning speed, rad/s.
    pub walk_speed: f64,
    pub turn_speed: f64,
    /// How far the true motion strays from the commanded one (what odometry
    /// reports): share of the distance, and radians per radian turned.
    pub motion_noise: [f64; 2],
    /// Falls per minute of a walking robot; time lying, seconds (range).
    pub falls_per_minute: f64,
    pub lying_s: [f64; 2],
    /// Penalties per minute of a field player; time off the field, seconds.
    pub penalties_per_minute: f64,
    pub penalty_s: f64,
    pub disturbances: Disturbances,
    /// What the robots' own sensors get wrong.
    pub sensors: SensorErrors,
    /// Simulated time at the start, seconds (the lighting drifts with it).
    pub start_time_s: f64,
    pub localization: LocalizationParams,
    pub perception: PerceptionParams,
    pub seed: u64,
}

impl Default for WorldParams {
    fn default() -> Self {
        Self {
            width: 320,
            height: 240,
            camera: CameraParams::default(),
            rate_hz: 10.0,
            walk_speed: 0.25,
            turn_speed: 0.8,
            motion_noise: [0.05, 0.05],
            falls_per_minute: 0.0,
            lying_s: [3.0, 6.0],
            penalties_per_minute: 0.0,
            penalty_s: 45.0,
            disturbances: Disturbances::NONE,
            sensors: SensorErrors::NAO,
            start_time_s: 0.0,
            localization: LocalizationParams::default(),
            perception: PerceptionParams::default(),
            seed: 1,
        }
    }
}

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
    /// A room-awareness command; whether the pose was right before it.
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
    torso: TorsoTilt,
    /// This robot's camera mounting error: yaw, pitch, roll offsets, radians.
    camera_offset: [f64; 3],
    /// The body rotation odometry reported in the last tick, radians.
    odometry_turn: f64,
    /// Localization resets already told to the room awareness.
    resets_told: u64,
    accidents: bool,
    route_next: usize,
    head_phase: f64,
    last_yaw: f64,
    kick_ready_at: f64,
    rng: ChaCha8Rng,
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
    fn fall(&mut self, t: f64, p: &WorldParams) {
        let lying = self
            .rng
            .random_range(p.lying_s[0]..=p.lying_s[1].max(p.lying_s[0]));
        let heading_change = self.rng.random_range(-PI..PI);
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
    fn take_reset(&mut self) -> bool {
        let resets = self.localization.resets();
        let reset = resets != self.resets_told;
        self.resets_told = resets;
        reset
    }

    /// Robot `i`'s frame for its room awareness, built from its sensors and its
    /// self-localization's belief only: `image` and `occluders` as its camera and
    /// obstacle detection give them, `ball` as it sees it.
    #[allow(clippy::too_many_arguments)]
    fn frame(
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

fn to_world(team: u8, pose: RobotPose) -> RobotPose {
    if team == 0 {
        pose
    } else {
        pose.mirrored()
    }
}

fn point_to_team(team: u8, p: [f64; 2]) -> [f64; 2] {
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

/// Team 0's and team 1's jersey colours (YCbCr).
const JERSEYS: [[u8; 3]; 2] = [[76, 85, 255], [29, 255, 107]];

/// The world.
#[derive(Debug)]
pub struct World {
    params: WorldParams,
    venue: Venue,
    renderer: Renderer,
    robots: Vec<SimRobot>,
    /// Ball position and velocity, world frame.
    ball: [f64; 2],
    ball_velocity: [f64; 2],
    pub score: [u32; 2],
    time: f64,
    tick: u64,
    events: Vec<Event>,
    image: YuyvBuffer,
    percepts: Vec<Percept>,
    bodies: Vec<(usize, SceneObject)>,
    visible: Vec<SceneObject>,
    occluders: Vec<PixelRect>,
    obstacles: Vec<Point2<Field>>,
}

impl World {
    pub fn new(params: &WorldParams, venue: Venue, setups: &[RobotSetup]) -> Self {
        let intrinsics = Intrinsics::from_params(&params.camera).scaled_to(params.width, params.height);
        let robots = setups
            .iter()
            .enumerate()
            .map(|(i, s)| {
                let seed = params
                    .seed
                    .wrapping_mul(0x9E37_79B9_7F4A_7C15)
                    .wrapping_add(i as u64 * 7919 + 1);
                let mut rng = ChaCha8Rng::seed_from_u64(seed);
                let localization = MonteCarloLocalization::new(
                    &LocalizationParams {
                        seed: rng.random(),
                        ..params.localization.clone()
                    },
                    s.believed_start,
                );
                let e = &params.sensors;
                let offset = Normal::new(0.0, e.calibration_rad.max(1e-12)).ok();
                let mut off = || {
                    offset
                        .as_ref()
                        .filter(|_| e.calibration_rad > 0.0)
                        .map_or(0.0, |n| n.sample(&mut rng))
                };
                let camera_offset = [off(), off(), off()];
                let awareness = match &s.awareness {
                    Awareness::Local(p) => {
                        let mut p = p.as_ref().clone();
                        p.filter.seed = p.filter.seed.wrapping_add(seed);
                        Some(RoomAwareness::new(&p))
                    }
                    Awareness::None | Awareness::Remote => None,
                };
                SimRobot {
                    team: s.team,
                    player: s.player,
                    truth: s.start,
                    head: head_scan(0.0),
                    activity: Activity::Playing,
                    plan: s.plan.clone(),
                    localization,
                    awareness,
                    remote: matches!(s.awareness, Awareness::Remote),
                    last_output: None,
                    confidences: None,
                    stats: RobotStats::default(),
                    measured_head: head_scan(0.0),
                    measured_torso: TorsoTilt::default(),
                    torso: TorsoTilt::default(),
                    camera_offset,
                    odometry_turn: 0.0,
                    resets_told: 0,
                    accidents: s.accidents,
                    route_next: 0,
                    head_phase: rng.random_range(0.0..6.0),
                    last_yaw: 0.0,
                    kick_ready_at: 0.0,
                    rng,
                }
            })
            .collect();
        Self {
            params: params.clone(),
            venue,
            renderer: Renderer::new(intrinsics),
            robots,
            ball: [0.0, 0.0],
            ball_velocity: [0.0, 0.0],
            score: [0, 0],
            time: params.start_time_s,
            tick: 0,
            events: Vec::new(),
            image: YuyvBuffer {
                width: 0,
                height: 0,
                data: Vec::new(),
            },
            percepts: Vec::new(),
            bodies: Vec::new(),
            visible: Vec::new(),
            occluders: Vec::new(),
            obstacles: Vec::new(),
        }
    }

    pub fn time(&self) -> f64 {
        self.time
    }

    pub fn params(&self) -> &WorldParams {
        &self.params
    }

    pub fn robots(&self) -> &[SimRobot] {
        &self.robots
    }

    pub fn robot_mut(&mut self, index: usize) -> Option<&mut SimRobot> {
        self.robots.get_mut(index)
    }

    /// The camera image rendered last (of the last robot that rendered one in
    /// the last tick): in a world of one robot, that robot's last frame.
    pub fn last_image(&self) -> &YuyvBuffer {
        &self.image
    }

    pub fn ball(&self) -> [f64; 2] {
        self.ball
    }

    /// Makes robot `i` fall now, as a fall in play would (the scenarios' push).
    pub fn knock_down(&mut self, i: usize) {
        let (t, p) = (self.time, &self.params);
        if let Some(r) = self.robots.get_mut(i) {
            if r.activity == Activity::Playing {
                r.fall(t, p);
                self.events.push(Event {
                    time: t,
                    robot: i,
                    kind: EventKind::Fell,
                });
            }
        }
    }

    /// Takes robot `i` off the field until `back_at` (simulated time); it comes
    /// back as from a penalty, at a touchline of its own half (a substitute's way
    /// in).
    pub fn bench(&mut self, i: usize, back_at: f64) {
        if let Some(r) = self.robots.get_mut(i) {
            r.activity = Activity::Penalised { back_at };
        }
    }

    /// Picks robot `i` up and puts it down at `truth` (team frame), playing, its
    /// self-localization set to `believed` (its software is told where it was
    /// put, rightly or not), its plan `plan`.
    pub fn place(&mut self, i: usize, truth: RobotPose, believed: RobotPose, plan: Plan) {
        if let Some(r) = self.robots.get_mut(i) {
            r.truth = truth;
            r.localization.reset_to(believed, 0.05, 0.05);
            r.activity = Activity::Playing;
            r.plan = plan;
            r.route_next = 0;
        }
    }

    /// Puts the ball down, still, at `p` (world frame).
    pub fn set_ball(&mut self, p: [f64; 2]) {
        self.ball = p;
        self.ball_velocity = [0.0, 0.0];
    }

    /// Takes the events since the last call.
    pub fn drain_events(&mut self) -> Vec<Event> {
        std::mem::take(&mut self.events)
    }

    /// Whether a route plan has been walked to its end.
    pub fn route_done(&self, index: usize) -> bool {
        self.robots
            .get(index)
            .is_some_and(|r| matches!(&r.plan, Plan::Route(points) if r.route_next >= points.len()))
    }

    /// Advances the world by one tick. Robots with a [`Awareness::Remote`] room
    /// awareness send no command in it (use [`World::sense`] and [`World::act`]).
    pub fn step(&mut self) {
        let _ = self.sense();
        self.act(&[]);
    }

    /// The first half of a tick: every robot moves, perceives and localises, and
    /// one with its room awareness in the world runs it; the frames of the robots
    /// whose room awareness runs outside come back, for [`World::act`].
    pub fn sense(&mut self) -> Vec<SensorFrame> {
        let dt = 1.0 / self.params.rate_hz;
        let t = self.time;
        // Where everybody is at the start of the tick (world frame).
        self.bodies.clear();
        for (i, r) in self.robots.iter().enumerate() {
            if r.on_field() {
                let p = r.world_pose();
                self.bodies.push((
                    i,
                    SceneObject::Robot {
                        x: p.x(),
                        y: p.y(),
                        colour: JERSEYS[usize::from(r.team.min(1))],
                        fallen: matches!(r.activity, Activity::Fallen { .. }),
                    },
                ));
            }
        }
        let strikers = self.strikers();
        let mut frames = Vec::new();
        for i in 0..self.robots.len() {
            if let Some(frame) = self.step_robot(i, t, dt, strikers) {
                frames.push(frame);
            }
        }
        frames
    }

    /// The second half of a tick: the outside room awarenesses' answers to this
    /// tick's frames (a robot without an answer sent no command), then the ball
    /// and the clock.
    pub fn act(&mut self, answers: &[RemoteAnswer]) {
        let dt = 1.0 / self.params.rate_hz;
        let t = self.time;
        for a in answers {
            let Some(r) = self.robots.get_mut(a.robot) else {
                continue;
            };
            if !r.remote {
                continue;
            }
            r.confidences = Some(a.confidences);
            if let (Some(command), true) = (a.command, r.on_field()) {
                let event = command_taken(r, command, t, a.robot);
                self.events.push(event);
            }
        }
        for r in self.robots.iter_mut().filter(|r| r.remote) {
            if r.on_field() && r.is_mirrored() {
                r.stats.mirrored_s += dt;
            }
        }
        self.step_ball(dt);
        self.time += dt;
        self.tick += 1;
    }

    /// Each team's field player truly nearest the ball (the team's ball model).
    fn strikers(&self) -> [Option<usize>; 2] {
        let mut best = [(f64::INFINITY, None), (f64::INFINITY, None)];
        for (i, r) in self.robots.iter().enumerate() {
            if let Plan::Play {
                goalkeeper: false, ..
            } = r.plan
            {
                if r.activity == Activity::Playing {
                    let p = r.world_pose();
                    let d = (p.x() - self.ball[0]).hypot(p.y() - self.ball[1]);
                    let team = usize::from(r.team.min(1));
                    if d < best[team].0 {
                        best[team] = (d, Some(i));
                    }
                }
            }
        }
        [best[0].1, best[1].1]
    }

    fn step_robot(&mut self, i: usize, t: f64, dt: f64, strikers: [Option<usize>; 2]) -> Option<SensorFrame> {
        let p = self.params.clone();
        let ball_world = self.ball;
        let r = &mut self.robots[i];
        // Accidents and their ends.
        match r.activity {
            Activity::Penalised { back_at } if t >= back_at => {
                // Back at the touchline of the own half, on the side away from the ball.
                let ball = point_to_team(r.team, ball_world);
                let side = if ball[1] > 0.0 { -1.0 } else { 1.0 };
                r.truth = RobotPose::new(-dims::PENALTY_MARK_X, side * 3.5, -side * PI / 2.0);
                // The robot knows its half but not the touchline.
                r.localization.reset_to_any(
                    &[
                        RobotPose::new(-dims::PENALTY_MARK_X, 3.5, -PI / 2.0),
                        RobotPose::new(-dims::PENALTY_MARK_X, -3.5, PI / 2.0),
                    ],
                    0.1,
                    0.1,
                );
                r.activity = Activity::Playing;
                self.events.push(Event {
                    time: t,
                    robot: i,
                    kind: EventKind::Unpenalised,
                });
            }
            Activity::Penalised { .. } => {
                // The room awareness learns of the penalty from its frames.
                r.odometry_turn = 0.0;
                let frame = blank_frame(r, i, t, self.tick, &p, false, true);
                return self.awareness_step(i, frame);
            }
            Activity::Fallen {
                get_up_at,
                heading_change,
            } if t >= get_up_at => {
                r.truth = RobotPose::new(
                    r.truth.x(),
                    r.truth.y(),
                    normalize_angle(r.truth.theta() + heading_change),
                );
                // The self-localization is not told how the heading changed: it
                // keeps its old one until its percepts or the room awareness's
                // *reset orientation* say otherwise.
                r.activity = Activity::Playing;
                self.events.push(Event {
                    time: t,
                    robot: i,
                    kind: EventKind::GotUp,
                });
            }
            Activity::Playing if r.accidents => {
                let field_player = matches!(
                    r.plan,
                    Plan::Play {
                        goalkeeper: false,
                        ..
                    }
                );
                if field_player && r.rng.random::<f64>() < p.penalties_per_minute / 60.0 * dt {
                    r.activity = Activity::Penalised {
                        back_at: t + p.penalty_s,
                    };
                    r.stats.penalties += 1;
                    self.events.push(Event {
                        time: t,
                        robot: i,
                        kind: EventKind::Penalised,
                    });
                    r.odometry_turn = 0.0;
                    let frame = blank_frame(r, i, t, self.tick, &p, false, true);
                    return self.awareness_step(i, frame);
                }
                if r.rng.random::<f64>() < p.falls_per_minute / 60.0 * dt {
                    r.fall(t, &p);
                    self.events.push(Event {
                        time: t,
                        robot: i,
                        kind: EventKind::Fell,
                    });
                }
            }
            _ => {}
        }
        let fallen = matches!(r.activity, Activity::Fallen { .. });

        // Walking on the robot's own localization.
        let estimate = r.localization.estimate();
        let ball_rel = r.truth.inverse().transform(Point2::new(
            point_to_team(r.team, ball_world)[0],
            point_to_team(r.team, ball_world)[1],
        ));
        let is_striker = strikers[usize::from(r.team.min(1))] == Some(i);
        let goal = match &r.plan {
            Plan::Stand => None,
            Plan::Route(points) => {
                if let Some(target) = points.get(r.route_next) {
                    let rel = estimate.inverse().transform(Point2::new(target[0], target[1]));
                    if rel.norm() < 0.15 {
                        r.route_next += 1;
                    }
                    Some(rel)
                } else {
                    None
                }
            }
            Plan::Play { home, .. } => {
                if is_striker {
                    Some(ball_rel)
                } else {
                    Some(estimate.inverse().transform(Point2::new(home[0], home[1])))
                }
            }
        };
        let (mut forward, mut turn) = (0.0, 0.0);
        if let (Some(rel), false) = (goal, fallen) {
            let d = rel.norm();
            if d > 0.1 {
                let a = rel.angle();
                turn = a.clamp(-p.turn_speed * dt, p.turn_speed * dt);
                if a.abs() < 0.5 {
                    forward = p.walk_speed * dt * d.clamp(0.3, 1.0);
                }
            }
        }
        // The truth strays from the command; odometry reports the command.
        if forward != 0.0 || turn != 0.0 {
            let nd = Normal::new(1.0, p.motion_noise[0]).ok();
            let nt = Normal::new(0.0, p.motion_noise[1] * turn.abs() + 1e-4).ok();
            let f = forward * nd.map_or(1.0, |n| n.sample(&mut r.rng));
            let dtheta = turn + nt.map_or(0.0, |n| n.sample(&mut r.rng));
            let (s, c) = r.truth.theta().sin_cos();
            let x = (r.truth.x() + c * f).clamp(-dims::CARPET_HALF_LENGTH, dims::CARPET_HALF_LENGTH);
            let y = (r.truth.y() + s * f).clamp(-dims::CARPET_HALF_WIDTH, dims::CARPET_HALF_WIDTH);
            r.truth = RobotPose::new(x, y, normalize_angle(r.truth.theta() + dtheta));
        }
        r.localization.predict(forward, 0.0, turn, dt);
        r.odometry_turn = turn;

        // Kicking: towards the opponent goal as the robot believes it to be.
        if is_striker && !fallen && ball_rel.norm() < 0.25 && t >= r.kick_ready_at {
            let goal_rel = estimate.inverse().transform(Point2::new(dims::HALF_LENGTH, 0.0));
            let direction = r.truth.theta() + goal_rel.angle();
            let speed = 1.5;
            let mut v = [speed * direction.cos(), speed * direction.sin()];
            if r.team != 0 {
                v = [-v[0], -v[1]];
            }
            self.ball_velocity = v;
            r.kick_ready_at = t + 1.0;
        }

        // Head and camera: the truth, and what the joint sensors and the inertial
        // unit read.
        r.head = head_scan(t + r.head_phase);
        let yaw_rate = ((r.head.yaw - r.last_yaw) / dt).abs() + (turn / dt).abs();
        r.last_yaw = r.head.yaw;
        let e = p.sensors;
        let walking = forward != 0.0 || turn != 0.0;
        let w = TAU * e.sway_hz * t;
        r.torso = if walking && !fallen {
            TorsoTilt {
                roll: e.sway_rad[0] * w.sin(),
                pitch: e.sway_rad[1] * (2.0 * w).sin(),
            }
        } else {
            TorsoTilt::default()
        };
        let mut noise = |sigma: f64| {
            Normal::new(0.0, sigma)
                .ok()
                .filter(|_| sigma > 0.0)
                .map_or(0.0, |n| n.sample(&mut r.rng))
        };
        let read = head_scan(t + r.head_phase - e.head_latency_s);
        let (hy, hp) = (noise(e.head_noise_rad), noise(e.head_noise_rad));
        let (tr, tp) = (noise(e.imu_noise_rad), noise(e.imu_noise_rad));
        r.measured_head = HeadAngles {
            yaw: read.yaw + hy,
            pitch: read.pitch + hp,
        };
        r.measured_torso = TorsoTilt {
            roll: r.torso.roll + tr,
            pitch: r.torso.pitch + tp,
        };

        // Percepts and self-localization.
        if !fallen {
            self.obstacles.clear();
            for (j, b) in &self.bodies {
                if let (true, SceneObject::Robot { x, y, .. }) = (*j != i, b) {
                    let q = point_to_team(r.team, [*x, *y]);
                    self.obstacles.push(Point2::new(q[0], q[1]));
                }
            }
            perceive(
                &p.perception,
                &r.truth,
                r.head.yaw,
                &self.obstacles,
                &mut r.rng,
                &mut self.percepts,
            );
            r.localization.correct(&self.percepts);
        }

        // Room awareness.
        if r.awareness.is_none() && !r.remote {
            if r.on_field() && r.is_mirrored() {
                r.stats.mirrored_s += dt;
            }
            return None;
        }
        if fallen {
            let frame = blank_frame(r, i, t, self.tick, &p, true, false);
            return self.awareness_step(i, frame);
        }
        // The camera where it truly is: the robot's pose, its true head angles,
        // its swaying torso and its mounting error.
        let world_pose = to_world(r.team, r.truth);
        let o = r.camera_offset;
        let camera = camera_pose(
            &world_pose,
            HeadAngles {
                yaw: r.head.yaw + o[0],
                pitch: r.head.pitch + o[1],
            },
            TorsoTilt {
                roll: r.torso.roll + o[2],
                pitch: r.torso.pitch,
            },
            &p.camera,
        );
        self.occluders.clear();
        let view = View {
            renderer: &mut self.renderer,
            venue: &self.venue,
            bodies: &self.bodies,
            visible: &mut self.visible,
            occluders: &mut self.occluders,
        };
        view.render(
            &p.disturbances,
            &camera,
            i,
            ball_world,
            t,
            self.tick,
            yaw_rate,
            &mut self.image,
        );
        let hfov = self.renderer.intrinsics().horizontal_fov();
        let believed = r.localization.estimate();
        let ball = see_ball(r, point_to_team(r.team, ball_world), hfov, &believed);
        // An outside room awareness gets a copy (the world keeps its last image);
        // the one in the world borrows the buffer and gives it back.
        let image = if r.remote {
            self.image.clone()
        } else {
            std::mem::take(&mut self.image)
        };
        let occluders = std::mem::take(&mut self.occluders);
        let frame = r.frame(i, t, self.tick, image, occluders, ball, false, false);
        self.awareness_step(i, frame)
    }

    /// Hands robot `i`'s frame to its room awareness: back to the caller for one
    /// outside the world, through the one in the world otherwise. Both see the
    /// same [`SensorFrame`] and nothing else.
    fn awareness_step(&mut self, i: usize, frame: SensorFrame) -> Option<SensorFrame> {
        let dt = 1.0 / self.params.rate_hz;
        let t = self.time;
        let r = &mut self.robots[i];
        if r.remote {
            return Some(frame);
        }
        let ra = r.awareness.as_mut()?;
        let out = ra.update(&frame.input());
        r.last_output = Some(out);
        r.confidences = Some([out.confidences.current, out.confidences.mirrored]);
        if let (Some(command), true) = (out.command, r.on_field()) {
            let event = command_taken(r, command, t, i);
            self.events.push(event);
        }
        if r.on_field() && r.is_mirrored() {
            r.stats.mirrored_s += dt;
        }
        if !frame.fallen && !frame.penalised {
            self.image = frame.image;
        }
        self.occluders = frame.occluders;
        None
    }

    fn step_ball(&mut self, dt: f64) {
        let [vx, vy] = self.ball_velocity;
        if vx == 0.0 && vy == 0.0 {
            return;
        }
        self.ball[0] += vx * dt;
        self.ball[1] += vy * dt;
        let decay = (-dt / 1.5).exp();
        self.ball_velocity = [vx * decay, vy * decay];
        if vx.hypot(vy) < 0.05 {
            self.ball_velocity = [0.0, 0.0];
        }
        let [x, y] = self.ball;
        if x.abs() > dims::HALF_LENGTH {
            if y.abs() < dims::GOAL_POST_Y {
                // Team 0 attacks +x in the world frame, team 1 attacks −x.
                let team = u8::from(x < 0.0);
                self.score[usize::from(team)] += 1;
                self.events.push(Event {
                    time: self.time,
                    robot: usize::MAX,
                    kind: EventKind::Goal { team },
                });
                self.ball = [0.0, 0.0];
            } else {
                // Out over the goal line: back in at the corner of the penalty area.
                self.ball = [x.signum() * dims::PENALTY_AREA_X, y.signum() * 1.5];
            }
            self.ball_velocity = [0.0, 0.0];
        } else if y.abs() > dims::HALF_WIDTH {
            self.ball = [x, y.signum() * (dims::HALF_WIDTH - 0.4)];
            self.ball_velocity = [0.0, 0.0];
        }
    }
}

/// A robot's frame for a room awareness outside the world (a robot agent): what
/// its own software would send.
#[derive(Clone, Debug)]
pub struct SensorFrame {
    /// Index of the robot in [`World::robots`].
    pub robot: usize,
    pub team: u8,
    pub player: u8,
    /// Simulated time at capture, seconds, and the tick.
    pub time: f64,
    pub tick: u64,
    /// The top camera's image (black while the robot lies or is off the field).
    pub image: YuyvBuffer,
    /// The self-localization's belief (team frame).
    pub estimate: RobotPose,
    pub spread: f64,
    pub reflection_share: f64,
    pub heading_spread: f64,
    /// The head joint angles as read (with noise, older than the image).
    pub head: HeadAngles,
    /// The torso tilt as the inertial unit reads it.
    pub torso: TorsoTilt,
    /// Body rotation since the previous frame as odometry reports it, radians.
    pub odometry_rotation: f64,
    /// The self-localization was set or reset since the previous frame.
    pub localization_reset: bool,
    pub fallen: bool,
    pub penalised: bool,
    /// Image regions hidden by robots and the ball.
    pub occluders: Vec<PixelRect>,
    pub ball: Option<BallSeen>,
}

impl SensorFrame {
    /// The room awareness's input: this frame and nothing else.
    pub fn input(&self) -> FrameInput<'_> {
        FrameInput {
            torso: self.torso,
            odometry_rotation: self.odometry_rotation,
            occluders: &self.occluders,
            state: RobotState {
                fallen: self.fallen,
                penalised: self.penalised,
                localization_spread: self.spread,
                reflection_share: self.reflection_share,
                heading_spread: self.heading_spread,
                localization_reset: self.localization_reset,
                ..RobotState::default()
            },
            ..FrameInput::new(self.time, self.image.view(), self.estimate, self.head)
        }
    }
}

/// A ball the robot sees.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct BallSeen {
    /// Relative to the robot (measured, with noise), metres.
    pub relative: [f64; 2],
    /// In the team frame per the robot's belief, metres.
    pub field: [f64; 2],
}

/// An outside room awareness's answer to a [`SensorFrame`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RemoteAnswer {
    pub robot: usize,
    pub command: Option<Command>,
    /// Confidence in the current and in the mirrored pose.
    pub confidences: [f64; 2],
}

/// A robot's self-localization takes a room-awareness command; the event.
fn command_taken(r: &mut SimRobot, command: Command, t: f64, i: usize) -> Event {
    let estimate = r.localization.estimate();
    let pose_was_right = (estimate.x() - r.truth.x()).hypot(estimate.y() - r.truth.y()) < POSE_RIGHT_M;
    match command {
        Command::FlipPose => {
            r.stats.flips += 1;
            if pose_was_right {
                r.stats.wrong_signals += 1;
            }
        }
        Command::PurgeReflection => r.stats.purges += 1,
        Command::ResetOrientation => r.stats.resets += 1,
    }
    r.localization.apply(command);
    Event {
        time: t,
        robot: i,
        kind: EventKind::Command {
            command,
            pose_was_right,
        },
    }
}

/// The frame of a robot that lies or is off the field: a black image.
fn blank_frame(
    r: &mut SimRobot,
    i: usize,
    t: f64,
    tick: u64,
    p: &WorldParams,
    fallen: bool,
    penalised: bool,
) -> SensorFrame {
    let image = YuyvBuffer {
        width: p.width,
        height: p.height,
        data: [16u8, 128].repeat(p.width as usize * p.height as usize),
    };
    r.frame(i, t, tick, image, Vec::new(), None, fallen, penalised)
}

/// Farthest a robot sees the ball, metres.
const BALL_RANGE_M: f64 = 5.0;

/// The ball as robot `r` sees it (`ball` in its team frame): in the camera's
/// field of view and range, with a distance error growing with the distance,
/// missed now and then; placed on the field by the robot's belief.
fn see_ball(r: &mut SimRobot, ball: [f64; 2], hfov: f64, belief: &RobotPose) -> Option<BallSeen> {
    let rel = r.truth.inverse().transform(Point2::new(ball[0], ball[1]));
    let d = rel.norm();
    let bearing = rel.angle();
    if !(0.2..=BALL_RANGE_M).contains(&d) || normalize_angle(bearing - r.head.yaw).abs() > 0.5 * hfov {
        return None;
    }
    if r.rng.random::<f64>() < 0.1 {
        return None;
    }
    let dn = Normal::new(0.0, 0.03 + 0.05 * d).ok()?.sample(&mut r.rng);
    let bn = Normal::new(0.0, 0.02).ok()?.sample(&mut r.rng);
    let (d, a) = ((d + dn).max(0.1), bearing + bn);
    let relative = [d * a.cos(), d * a.sin()];
    let field = belief.transform(Point2::new(relative[0], relative[1]));
    Some(BallSeen {
        relative,
        field: [field.x, field.y],
    })
}

/// What a robot's camera sees: the renderer and what is in front of the venue.
struct View<'a> {
    renderer: &'a mut Renderer,
    venue: &'a Venue,
    bodies: &'a [(usize, SceneObject)],
    visible: &'a mut Vec<SceneObject>,
    occluders: &'a mut Vec<PixelRect>,
}

impl View<'_> {
    /// Renders robot `i`'s camera image and notes the occluders.
    #[allow(clippy::too_many_arguments)]
    fn render(
        self,
        dist: &Disturbances,
        camera: &CameraToField,
        i: usize,
        ball_world: [f64; 2],
        t: f64,
        tick: u64,
        yaw_rate: f64,
        image: &mut YuyvBuffer,
    ) {
        self.visible.clear();
        self.visible
            .extend(self.bodies.iter().filter(|(j, _)| *j != i).map(|(_, b)| *b));
        self.visible.push(SceneObject::Ball {
            x: ball_world[0],
            y: ball_world[1],
        });
        let fx = Effects {
            gain: 1.0 + 0.2 * dist.lighting * (TAU * t / 90.0).sin(),
            white_balance: [
                8.0 * dist.lighting * (TAU * t / 70.0).sin(),
                8.0 * dist.lighting * (TAU * t / 110.0).cos(),
            ],
            noise: dist.noise,
            noise_seed: tick.wrapping_mul(131).wrapping_add(i as u64),
            spectators: dist.spectators,
            time: t,
            blur_px: yaw_rate * dist.exposure_ms * 1e-3 * self.renderer.intrinsics().fx,
        };
        self.renderer.render(self.venue, camera, self.visible, &fx, image);
        for b in self.visible.iter() {
            if let Some(rect) = occluder(self.renderer.intrinsics(), camera, b) {
                self.occluders.push(rect);
            }
        }
    }
}

/// The image rectangle a body covers, if in view.
fn occluder(intrinsics: &Intrinsics, camera: &CameraToField, body: &SceneObject) -> Option<PixelRect> {
    let (x, y, radius, height) = match *body {
        SceneObject::Robot { x, y, fallen, .. } => {
            if fallen {
                (x, y, 0.25, 0.2)
            } else {
                (x, y, NAO_RADIUS, NAO_HEIGHT)
            }
        }
        SceneObject::Ball { x, y } => (x, y, BALL_RADIUS, 2.0 * BALL_RADIUS),
    };
    let o = camera.translation();
    let (dx, dy) = (x - o.x, y - o.y);
    let d = dx.hypot(dy).max(1e-6);
    let (px, py) = (-dy / d * radius, dx / d * radius);
    let mut lo = [f64::INFINITY; 2];
    let mut hi = [f64::NEG_INFINITY; 2];
    let mut any = false;
    for (sx, sy) in [(px, py), (-px, -py)] {
        for z in [0.0, height] {
            if let Some(uv) = project_field_point(intrinsics, camera, Point3::new(x + sx, y + sy, z)) {
                any = true;
                for k in 0..2 {
                    lo[k] = lo[k].min(uv[k]);
                    hi[k] = hi[k].max(uv[k]);
                }
            }
        }
    }
    if !any {
        return None;
    }
    let (w, h) = (f64::from(intrinsics.width), f64::from(intrinsics.height));
    let clip = |v: f64, max: f64| v.clamp(0.0, max) as u32;
    let rect = PixelRect {
        u0: clip(lo[0].floor() - 1.0, w),
        v0: clip(lo[1].floor() - 1.0, h),
        u1: clip(hi[0].ceil() + 1.0, w),
        v1: clip(hi[1].ceil() + 1.0, h),
    };
    (rect.u1 > rect.u0 && rect.v1 > rect.v0).then_some(rect)
}

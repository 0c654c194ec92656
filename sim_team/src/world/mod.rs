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
use crate::render::{
    Effects, Renderer, SceneObject, BALL_RADIUS, NAO_HEIGHT, NAO_RADIUS, PERSON_HEIGHT, PERSON_RADIUS,
};
use crate::venue::Venue;

mod crowd;
mod head;
mod params;
mod robot;
mod sensing;

pub use crowd::*;
pub use head::*;
pub use params::*;
pub use robot::*;
pub use sensing::*;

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
    /// The hall's lighting against the nominal (the day's: lamps, daylight).
    lighting: CameraResponse,
    /// People and things beyond the game (a crowded hall).
    crowd: Crowd,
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
                    head_mode: HeadMode::Scan,
                    gaze: GazeState::default(),
                    prev_head: head_scan(0.0),
                    camera_response: CameraResponse::NEUTRAL,
                    honours_glances: false,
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
            lighting: CameraResponse::NEUTRAL,
            crowd: Crowd::default(),
        }
    }

    /// The hall's lighting from now on (another day's, another time of day).
    pub fn set_lighting(&mut self, lighting: CameraResponse) {
        self.lighting = lighting;
    }

    /// The people and things beyond the game from now on.
    pub fn set_crowd(&mut self, crowd: Crowd) {
        self.crowd = crowd;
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
        self.knock_down_turning(i, None);
    }

    /// [`Self::knock_down`], the robot getting up turned by `turn` radians when
    /// given (a fall that loses the heading).
    pub fn knock_down_turning(&mut self, i: usize, turn: Option<f64>) {
        let (t, p) = (self.time, &self.params);
        if let Some(r) = self.robots.get_mut(i) {
            if r.activity == Activity::Playing {
                r.fall_turning(t, p, turn);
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
            if let (Some(look), true) = (a.look_at, r.honours_glances) {
                r.ask_glance(Glance {
                    yaw: look.yaw,
                    pitch: look.pitch,
                    until: t + look.hold_s,
                });
            }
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
        r.prev_head = r.head;
        r.head = r.move_head(t, dt, ball_rel, is_striker);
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
        let read = if r.head_mode == HeadMode::Scan {
            head_scan(t + r.head_phase - e.head_latency_s)
        } else {
            // The joint angles of `head_latency_s` ago, between the last two ticks.
            let k = (e.head_latency_s / dt).clamp(0.0, 1.0);
            HeadAngles {
                yaw: r.head.yaw + k * (r.prev_head.yaw - r.head.yaw),
                pitch: r.head.pitch + k * (r.prev_head.pitch - r.head.pitch),
            }
        };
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
            crowd: &self.crowd,
            response: self.lighting.and(r.camera_response),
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
        // For the analysis of a run only (never given to the room awareness):
        // where the robot truly looks and where its self-localization thinks.
        tracing::trace!(
            team = r.team,
            player = r.player,
            t,
            truth_x = r.truth.x(),
            truth_y = r.truth.y(),
            truth_theta = r.truth.theta(),
            believed_theta = r.localization.estimate().theta(),
            mirrored = r.is_mirrored(),
            ball_x = self.ball[0],
            ball_y = self.ball[1],
            sees_ball = frame.ball.is_some(),
            "truth"
        );
        if r.remote {
            return Some(frame);
        }
        let ra = r.awareness.as_mut()?;
        let out = ra.update(&frame.input());
        r.last_output = Some(out);
        r.confidences = Some([out.confidences.current, out.confidences.mirrored]);
        if let (Some(look), true) = (out.look_at, r.honours_glances) {
            r.ask_glance(Glance {
                yaw: look.yaw,
                pitch: look.pitch,
                until: t + look.hold_s,
            });
        }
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

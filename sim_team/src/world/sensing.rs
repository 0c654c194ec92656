//! What a robot senses: its frame for the room awareness, the ball, occluders; the answers that come back.

use super::*;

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
    /// A glance the room awareness asks for (active gaze).
    pub look_at: Option<robot_agent::gaze::LookAt>,
}

impl RemoteAnswer {
    /// Robot `robot`'s answer as its agent sent it.
    pub fn from_result(robot: usize, r: &protocol::FrameResult) -> Self {
        Self {
            robot,
            command: r.command.map(Command::from),
            confidences: [f64::from(r.confidence_current), f64::from(r.confidence_mirrored)],
            look_at: r.look_at.map(|l| robot_agent::gaze::LookAt {
                yaw: f64::from(l.yaw),
                pitch: f64::from(l.pitch),
                hold_s: f64::from(l.hold_s),
            }),
        }
    }
}

/// Metres that a radian of heading error weighs against position error when a
/// flip is judged.
const HEADING_WEIGHT_M_PER_RAD: f64 = 1.0;

/// How far `estimate` is from `truth`: position error plus weighted heading error.
fn pose_cost(estimate: &RobotPose, truth: &RobotPose) -> f64 {
    (estimate.x() - truth.x()).hypot(estimate.y() - truth.y())
        + HEADING_WEIGHT_M_PER_RAD * normalize_angle(estimate.theta() - truth.theta()).abs()
}

/// Whether a flip of `estimate` makes it worse: the estimate is nearer the
/// truth, position and heading together, than its mirror image. Near the centre
/// spot a pose and its mirror image stand on the same place and differ by the
/// heading, so a flip that turns a heading off by π round is right there, though
/// the position was right before it.
pub(crate) fn flip_makes_it_worse(estimate: &RobotPose, truth: &RobotPose) -> bool {
    pose_cost(estimate, truth) < pose_cost(&estimate.mirrored(), truth)
}

/// A robot's self-localization takes a room-awareness command; the event.
pub(super) fn command_taken(r: &mut SimRobot, command: Command, t: f64, i: usize) -> Event {
    let estimate = r.localization.estimate();
    let pose_was_right = match command {
        Command::FlipPose => flip_makes_it_worse(&estimate, &r.truth),
        _ => (estimate.x() - r.truth.x()).hypot(estimate.y() - r.truth.y()) < POSE_RIGHT_M,
    };
    match command {
        Command::FlipPose => {
            r.stats.flips += 1;
            if pose_was_right {
                r.stats.wrong_signals += 1;
                tracing::debug!(
                    team = r.team,
                    player = r.player,
                    t,
                    truth_x = r.truth.x(),
                    truth_y = r.truth.y(),
                    truth_theta = r.truth.theta(),
                    believed_theta = estimate.theta(),
                    "a wrong flip: the pose was right"
                );
            } else {
                tracing::debug!(
                    team = r.team,
                    player = r.player,
                    t,
                    "a flip: the pose was mirrored"
                );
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
pub(super) fn blank_frame(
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
pub(super) const BALL_RANGE_M: f64 = 5.0;

/// The ball as robot `r` sees it (`ball` in its team frame): in the camera's
/// field of view and range, with a distance error growing with the distance,
/// missed now and then; placed on the field by the robot's belief.
pub(super) fn see_ball(r: &mut SimRobot, ball: [f64; 2], hfov: f64, belief: &RobotPose) -> Option<BallSeen> {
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
pub(super) struct View<'a> {
    pub(super) renderer: &'a mut Renderer,
    pub(super) venue: &'a Venue,
    pub(super) bodies: &'a [(usize, SceneObject)],
    /// Beyond the game: drawn, never reported as occluders.
    pub(super) crowd: &'a Crowd,
    /// The hall's lighting and this robot's camera together.
    pub(super) response: CameraResponse,
    pub(super) visible: &'a mut Vec<SceneObject>,
    pub(super) occluders: &'a mut Vec<PixelRect>,
}

impl View<'_> {
    /// Renders robot `i`'s camera image and notes the occluders.
    #[allow(clippy::too_many_arguments)]
    pub(super) fn render(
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
        // What the robot's obstacle detection reports ends here.
        let reported = self.visible.len();
        self.crowd.objects_at(t, self.visible);
        let response = self.response;
        let fx = Effects {
            gain: (1.0 + 0.2 * dist.lighting * (TAU * t / 90.0).sin()) * response.gain,
            white_balance: [
                8.0 * dist.lighting * (TAU * t / 70.0).sin() + response.white_balance[0],
                8.0 * dist.lighting * (TAU * t / 110.0).cos() + response.white_balance[1],
            ],
            noise: dist.noise,
            noise_seed: tick.wrapping_mul(131).wrapping_add(i as u64),
            spectators: dist.spectators,
            time: t,
            blur_px: yaw_rate * dist.exposure_ms * 1e-3 * self.renderer.intrinsics().fx,
        };
        self.renderer.render(self.venue, camera, self.visible, &fx, image);
        for b in self.visible.iter().take(reported) {
            if let Some(rect) = occluder(self.renderer.intrinsics(), camera, b) {
                self.occluders.push(rect);
            }
        }
    }
}

/// The image rectangle a body covers, if in view.
pub(super) fn occluder(
    intrinsics: &Intrinsics,
    camera: &CameraToField,
    body: &SceneObject,
) -> Option<PixelRect> {
    let (x, y, radius, height) = match *body {
        SceneObject::Robot { x, y, fallen, .. } => {
            if fallen {
                (x, y, 0.25, 0.2)
            } else {
                (x, y, NAO_RADIUS, NAO_HEIGHT)
            }
        }
        SceneObject::Ball { x, y } => (x, y, BALL_RADIUS, 2.0 * BALL_RADIUS),
        SceneObject::Person { x, y, .. } => (x, y, PERSON_RADIUS, PERSON_HEIGHT),
        SceneObject::Post { x, y } => (x, y, dims::GOAL_POST_RADIUS, dims::GOAL_HEIGHT),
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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_flip_is_wrong_when_the_pose_was_right_and_right_when_it_turns_a_heading_off_by_pi_at_the_centre() {
        let truth = RobotPose::new(-2.9, 1.2, -2.96);
        // Right pose away from the centre: a flip sends it to the other half.
        assert!(flip_makes_it_worse(&RobotPose::new(-2.85, 1.25, -3.04), &truth));
        // The mirrored pose: the flip puts it right.
        assert!(!flip_makes_it_worse(&truth.mirrored(), &truth));
        // On the centre spot with the heading turned round: the position is
        // right either way, the flip fixes the heading.
        let centre = RobotPose::new(0.01, 0.08, 0.18);
        assert!(!flip_makes_it_worse(
            &RobotPose::new(0.0, 0.05, 0.18 - std::f64::consts::PI),
            &centre
        ));
        // On the centre spot with the heading right: a flip turns it round.
        assert!(flip_makes_it_worse(&RobotPose::new(0.0, 0.05, 0.2), &centre));
    }
}

//! Where a robot looks: the set-up's scan, or the ball as an SPL behaviour keeps
//! it in play, with short look-arounds and the glances its room awareness asks for.

use super::*;

/// NAO head yaw limit, radians (±119.5°).
pub const HEAD_YAW_LIMIT: f64 = 2.08;

/// The fastest a NAO's head joints turn, rad/s: yaw and pitch at their motors'
/// no-load speed through their gears (Aldebaran's motor tables: 11 900 rpm
/// through 150.27 and 173.22, 474°/s and 412°/s). A ball-tracking head cannot
/// jump to a new bearing; it turns there at most this fast. A head under load
/// and a team's head-motion engine are slower still.
pub const HEAD_MAX_SPEED_RAD_S: [f64; 2] = [8.27, 7.19];

/// The head `dt` seconds after `from`, turned towards `target` no faster than
/// [`HEAD_MAX_SPEED_RAD_S`].
pub fn turn_head(from: HeadAngles, target: HeadAngles, dt: f64) -> HeadAngles {
    let step = |a: f64, b: f64, max: f64| a + (b - a).clamp(-max * dt, max * dt);
    HeadAngles {
        yaw: step(from.yaw, target.yaw, HEAD_MAX_SPEED_RAD_S[0]),
        pitch: step(from.pitch, target.pitch, HEAD_MAX_SPEED_RAD_S[1]),
    }
}

/// How a robot moves its head.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub enum HeadMode {
    /// ±1.5 rad every 6 s, slightly down ([`head_scan`]): the look-around of a
    /// robot in the set-up, and of the paper's tests.
    #[default]
    Scan,
    /// On the ball, as SPL behaviours keep it in play: yawed to the ball's
    /// bearing, pitched down to it; now and then a short look-around, as often
    /// as the robot's role lets it ([`BallGaze::for_role`]).
    OnBall,
    /// On the ball with these look-arounds whatever the role.
    OnBallWith(BallGaze),
}

/// The look-arounds of a ball-tracking head.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct BallGaze {
    /// Mean time between look-arounds, seconds (each drawn ±25 % around it);
    /// infinite: never.
    pub every_s: f64,
    /// Length of a look-around, seconds: the head sweeps `sweep_rad` to one side
    /// of the ball and back.
    pub look_s: f64,
    pub sweep_rad: f64,
}

impl BallGaze {
    /// A role's gaze: the robot nearest the ball looks around least (every 12 s),
    /// the goalkeeper every 8 s, the other field players every 6 s; each look
    /// 1.5 s long, 1.2 rad to a side.
    pub fn for_role(striker: bool, goalkeeper: bool) -> Self {
        Self {
            every_s: if striker {
                12.0
            } else if goalkeeper {
                8.0
            } else {
                6.0
            },
            look_s: 1.5,
            sweep_rad: 1.2,
        }
    }
}

/// A glance the robot's behaviour makes for its room awareness: the head to
/// these angles until `until` (simulated time).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Glance {
    pub yaw: f64,
    pub pitch: f64,
    pub until: f64,
}

/// The state of a ball-tracking head.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct GazeState {
    /// When the next look-around starts, seconds; `None`: not drawn yet.
    pub(super) next_look: Option<f64>,
    /// The look-around under way: its start and side (±1).
    pub(super) looking: Option<(f64, f64)>,
    /// A glance under way.
    pub(super) glance: Option<Glance>,
    /// Simulated seconds the head spent away from the ball (look-arounds and
    /// glances), and of those in glances.
    pub away_s: f64,
    pub glance_s: f64,
    /// Simulated seconds with the head on the ball (not [`HeadMode::Scan`]).
    pub on_ball_mode_s: f64,
}

/// The head pitch that looks at a ball `d` metres away (down is positive).
pub fn pitch_to(d: f64) -> f64 {
    0.45f64.atan2(d.max(0.1)).clamp(0.05, 0.5)
}

impl SimRobot {
    /// Moves the head for the tick at `t` (`dt` long): where it points now; the
    /// ball relative to the robot (truth: its ball model is good enough for
    /// the head). A head on the ball turns towards where the behaviour wants
    /// it no faster than a NAO's ([`turn_head`]); the scan (1 rad/s at most)
    /// is followed as it is. Scan mode draws no random number.
    pub(super) fn move_head(
        &mut self,
        t: f64,
        dt: f64,
        ball_rel: Point2<robot_agent::frames::Robot>,
        striker: bool,
    ) -> HeadAngles {
        let wanted = self.wanted_head(t, dt, ball_rel, striker);
        if self.head_mode == HeadMode::Scan {
            wanted
        } else {
            turn_head(self.head, wanted, dt)
        }
    }

    /// Where the behaviour wants the head at `t`.
    fn wanted_head(
        &mut self,
        t: f64,
        dt: f64,
        ball_rel: Point2<robot_agent::frames::Robot>,
        striker: bool,
    ) -> HeadAngles {
        let BallGaze {
            every_s,
            look_s,
            sweep_rad,
        } = match self.head_mode {
            HeadMode::Scan => return head_scan(t + self.head_phase),
            HeadMode::OnBall => {
                BallGaze::for_role(striker, matches!(self.plan, Plan::Play { goalkeeper: true, .. }))
            }
            HeadMode::OnBallWith(gaze) => gaze,
        };
        self.gaze.on_ball_mode_s += dt;
        let draw = |rng: &mut ChaCha8Rng| {
            if every_s.is_finite() {
                Some(t + every_s * rng.random_range(0.75..1.25))
            } else {
                None
            }
        };
        if self.gaze.next_look.is_none() && every_s.is_finite() {
            self.gaze.next_look = draw(&mut self.rng);
        }
        let bearing = ball_rel
            .y
            .atan2(ball_rel.x)
            .clamp(-HEAD_YAW_LIMIT, HEAD_YAW_LIMIT);
        let on_ball = HeadAngles {
            yaw: bearing,
            pitch: pitch_to(ball_rel.norm()),
        };
        if let Some(g) = self.gaze.glance {
            if t < g.until {
                self.gaze.away_s += dt;
                self.gaze.glance_s += dt;
                return HeadAngles {
                    yaw: g.yaw.clamp(-HEAD_YAW_LIMIT, HEAD_YAW_LIMIT),
                    pitch: g.pitch,
                };
            }
            self.gaze.glance = None;
        }
        if self.gaze.looking.is_none() && self.gaze.next_look.is_some_and(|n| t >= n) {
            let side = if bearing > 0.0 { -1.0 } else { 1.0 };
            self.gaze.looking = Some((t, side));
        }
        if let Some((from, side)) = self.gaze.looking {
            let phase = (t - from) / look_s;
            if phase < 1.0 {
                self.gaze.away_s += dt;
                let tri = 1.0 - (2.0 * phase - 1.0).abs();
                return HeadAngles {
                    yaw: (bearing + side * sweep_rad * tri).clamp(-HEAD_YAW_LIMIT, HEAD_YAW_LIMIT),
                    pitch: on_ball.pitch + (0.12 - on_ball.pitch) * tri,
                };
            }
            self.gaze.looking = None;
            self.gaze.next_look = draw(&mut self.rng);
        }
        on_ball
    }

    /// Asks the behaviour for a glance: honoured between ball looks (not during
    /// a look-around, not while another glance lasts).
    pub fn ask_glance(&mut self, glance: Glance) -> bool {
        if self.head_mode == HeadMode::Scan || self.gaze.looking.is_some() || self.gaze.glance.is_some() {
            return false;
        }
        self.gaze.glance = Some(glance);
        true
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_head_pitches_further_down_the_nearer_the_ball_within_the_naos_range() {
        assert!(pitch_to(0.8) > pitch_to(2.0));
        assert!(pitch_to(2.0) > pitch_to(6.0));
        assert_eq!(pitch_to(0.0), 0.5);
        assert_eq!(pitch_to(100.0), 0.05);
    }

    fn one_robot() -> World {
        let start = RobotPose::new(-2.0, 0.0, 0.0);
        let mut w = World::new(
            &WorldParams::default(),
            crate::venue::Venue::procedural(1),
            &[RobotSetup {
                team: 0,
                player: 2,
                start,
                believed_start: start,
                plan: Plan::Stand,
                awareness: Awareness::None,
                accidents: false,
            }],
        );
        w.set_ball([0.0, 2.0]);
        w
    }

    #[test]
    fn a_head_on_the_ball_looks_at_it_looks_around_now_and_then_and_takes_a_glance_between() {
        let mut w = one_robot();
        if let Some(r) = w.robot_mut(0) {
            r.head_mode = HeadMode::OnBall;
        }
        // From the scan's start (yaw -1.5) to the ball's bearing in 3 ticks.
        for _ in 0..3 {
            w.step();
        }
        let r = &w.robots()[0];
        let bearing = 2.0f64.atan2(2.0);
        assert!((r.head.yaw - bearing).abs() < 1e-9, "{:?}", r.head);
        assert!((r.head.pitch - pitch_to(8f64.sqrt())).abs() < 1e-9);
        // Over a minute a supporter looks around every 6 s or so, 1.5 s each.
        for _ in 0..600 {
            w.step();
        }
        let g = w.robots()[0].gaze;
        let share = g.away_s / g.on_ball_mode_s;
        assert!((0.15..0.35).contains(&share), "away {share:.2} of the time");
        assert_eq!(g.glance_s, 0.0);
        // A glance between ball looks is taken and held.
        let t = w.time();
        let asked = (0..100).any(|_| {
            let taken = w.robot_mut(0).is_some_and(|r| {
                r.ask_glance(Glance {
                    yaw: -1.0,
                    pitch: 0.05,
                    until: t + 100.0,
                })
            });
            w.step();
            taken
        });
        assert!(asked, "a glance is taken once no look-around lasts");
        // The head turns there at a NAO's speed, in a few ticks, and holds.
        for _ in 0..5 {
            w.step();
        }
        let r = &w.robots()[0];
        assert_eq!((r.head.yaw, r.head.pitch), (-1.0, 0.05));
        assert!(r.gaze.glance_s > 0.0);
    }

    #[test]
    fn a_head_on_the_ball_turns_no_faster_than_a_naos_even_when_the_ball_passes_behind() {
        let mut w = one_robot();
        if let Some(r) = w.robot_mut(0) {
            r.head_mode = HeadMode::OnBallWith(BallGaze {
                every_s: f64::INFINITY,
                look_s: 1.5,
                sweep_rad: 1.2,
            });
        }
        let dt = 1.0 / w.params().rate_hz;
        // Behind the robot, left: the head goes to its left limit.
        w.set_ball([-3.0, 0.05]);
        for _ in 0..10 {
            w.step();
        }
        assert!((w.robots()[0].head.yaw - HEAD_YAW_LIMIT).abs() < 1e-9);
        // The ball crosses to behind the right: the bearing jumps by 4.2 rad,
        // the head turns in ticks of at most 0.83 rad and gets there.
        w.set_ball([-3.0, -0.05]);
        let mut yaws = vec![w.robots()[0].head.yaw];
        for _ in 0..10 {
            w.step();
            yaws.push(w.robots()[0].head.yaw);
        }
        for pair in yaws.windows(2) {
            let speed = (pair[1] - pair[0]).abs() / dt;
            assert!(
                speed <= HEAD_MAX_SPEED_RAD_S[0] + 1e-9,
                "{speed:.2} rad/s in {yaws:?}"
            );
        }
        assert!(
            (yaws[1] - yaws[0]).abs() > 0.8,
            "it turns at full speed: {yaws:?}"
        );
        assert!(
            (yaws[10] + HEAD_YAW_LIMIT).abs() < 1e-9,
            "and gets there: {yaws:?}"
        );
    }

    #[test]
    fn turning_the_head_stops_at_the_target_and_limits_yaw_and_pitch_apart() {
        let from = HeadAngles { yaw: 0.0, pitch: 0.0 };
        let near = HeadAngles {
            yaw: 0.3,
            pitch: -0.2,
        };
        assert_eq!(turn_head(from, near, 0.1), near);
        let far = HeadAngles {
            yaw: -2.0,
            pitch: 0.5,
        };
        let got = turn_head(from, far, 0.1);
        assert!(
            (got.yaw + 0.827).abs() < 1e-12 && (got.pitch - 0.5).abs() < 1e-12,
            "{got:?}"
        );
    }

    #[test]
    fn a_scanning_head_takes_no_glance() {
        let mut w = one_robot();
        let taken = w.robot_mut(0).is_some_and(|r| {
            r.ask_glance(Glance {
                yaw: 1.0,
                pitch: 0.0,
                until: 10.0,
            })
        });
        assert!(!taken);
    }
}

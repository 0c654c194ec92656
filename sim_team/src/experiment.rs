//! Trials of the paper's experiments. So far: the head-only test (the robot beside
//! the field moves only its head).

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use robot_agent::camera::{camera_pose, HeadAngles, Intrinsics, TorsoTilt};
use robot_agent::frames::RobotPose;
use robot_agent::image::YuyvBuffer;
use robot_agent::{Command, FrameInput, RobotState, RoomAwareness, RoomAwarenessParams, SelfLocalization};

use crate::localization::{LocalizationParams, MonteCarloLocalization};
use crate::perception::{perceive, PerceptionParams};
use crate::render::{Effects, Renderer};
use crate::venue::Venue;

/// Settings of one head-only trial.
#[derive(Clone, Debug)]
pub struct HeadOnlyTrial {
    pub seed: u64,
    pub venue_seed: u64,
    /// The robot's true pose (beside the field).
    pub pose: RobotPose,
    /// Learning time at the correct pose before the self-localization is mirrored, s.
    pub learn_s: f64,
    /// Time after the mirroring, s.
    pub test_s: f64,
    /// Image size.
    pub width: u32,
    pub height: u32,
    /// Room-awareness rate, Hz.
    pub rate_hz: f64,
}

impl Default for HeadOnlyTrial {
    fn default() -> Self {
        Self {
            seed: 1,
            venue_seed: 1,
            pose: RobotPose::new(-3.2, -3.5, std::f64::consts::FRAC_PI_2),
            learn_s: 20.0,
            test_s: 30.0,
            width: 320,
            height: 240,
            rate_hz: 10.0,
        }
    }
}

/// What a trial recorded.
#[derive(Clone, Debug, PartialEq)]
pub struct TrialRecord {
    /// Every command with its time since the mirroring (negative: before it).
    pub commands: Vec<(f64, Command)>,
    /// Time from the mirroring to the first flip that made the pose right, s.
    pub first_fix_s: Option<f64>,
    /// Flips sent while the pose was right.
    pub wrong_signals: usize,
    /// Distance of the final estimate from the truth, metres.
    pub final_error_m: f64,
}

/// A scanning head: ±1.5 rad in 6 s.
pub fn head_scan(t: f64) -> HeadAngles {
    let phase = (t / 6.0).fract();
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

/// Runs one head-only trial with the given room-awareness parameters.
pub fn run_head_only(trial: &HeadOnlyTrial, params: &RoomAwarenessParams) -> TrialRecord {
    let venue = Venue::procedural(trial.venue_seed);
    let mut renderer =
        Renderer::new(Intrinsics::from_params(&params.camera).scaled_to(trial.width, trial.height));
    let mut ra = RoomAwareness::new(params);
    let truth = trial.pose;
    let mut mcl = MonteCarloLocalization::new(
        &LocalizationParams {
            seed: trial.seed,
            ..LocalizationParams::default()
        },
        truth,
    );
    let mut rng = ChaCha8Rng::seed_from_u64(trial.seed);
    let mut percepts = Vec::new();
    let mut img = YuyvBuffer {
        width: 0,
        height: 0,
        data: Vec::new(),
    };
    let perception = PerceptionParams::default();
    let dt = 1.0 / trial.rate_hz;
    let steps_learn = (trial.learn_s * trial.rate_hz).round() as u64;
    let steps = steps_learn + (trial.test_s * trial.rate_hz).round() as u64;
    let mut record = TrialRecord {
        commands: Vec::new(),
        first_fix_s: None,
        wrong_signals: 0,
        final_error_m: f64::NAN,
    };
    for k in 0..steps {
        let t = k as f64 * dt;
        if k == steps_learn {
            mcl.reset_to(truth.mirrored(), 0.05, 0.05);
        }
        let head = head_scan(t);
        let cam = camera_pose(&truth, head, TorsoTilt::default(), &params.camera);
        renderer.render(&venue, &cam, &[], &Effects::default(), &mut img);
        perceive(&perception, &truth, head.yaw, &[], &mut rng, &mut percepts);
        mcl.predict(0.0, 0.0, 0.0);
        mcl.correct(&percepts);
        let belief = mcl.summary();
        let estimate = belief.estimate;
        let out = ra.update(&FrameInput {
            state: RobotState {
                localization_spread: belief.spread,
                reflection_share: belief.reflection_share,
                ..RobotState::default()
            },
            ..FrameInput::new(t, img.view(), estimate, head)
        });
        if let Some(c) = out.command {
            let since = t - steps_learn as f64 * dt;
            let was_right = (estimate.x() - truth.x()).hypot(estimate.y() - truth.y()) < 1.0;
            if c == Command::FlipPose {
                if was_right {
                    record.wrong_signals += 1;
                } else if record.first_fix_s.is_none() && since >= 0.0 {
                    record.first_fix_s = Some(since);
                }
            }
            record.commands.push((since, c));
            mcl.apply(c);
        }
    }
    let e = mcl.estimate();
    record.final_error_m = (e.x() - truth.x()).hypot(e.y() - truth.y());
    record
}

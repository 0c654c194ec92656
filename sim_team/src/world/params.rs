//! The world's parameters: disturbances, sensor errors, the rest.

use super::*;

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

/// How a camera turns the light of the hall into pixel values, against the
/// nominal: a gain on brightness and shifts of Cb and Cr. The hall's lighting
/// (lamps, daylight through windows) and each robot's camera (real NAO cameras
/// differ) each have one; the room awareness is told neither.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CameraResponse {
    pub gain: f64,
    pub white_balance: [f64; 2],
}

impl CameraResponse {
    /// The nominal response.
    pub const NEUTRAL: Self = Self {
        gain: 1.0,
        white_balance: [0.0, 0.0],
    };

    /// This response and `other` together (gains multiply, shifts add).
    pub fn and(self, other: Self) -> Self {
        Self {
            gain: self.gain * other.gain,
            white_balance: [
                self.white_balance[0] + other.white_balance[0],
                self.white_balance[1] + other.white_balance[1],
            ],
        }
    }
}

impl Default for CameraResponse {
    fn default() -> Self {
        Self::NEUTRAL
    }
}

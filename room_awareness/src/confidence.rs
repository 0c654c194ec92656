//! Confidence in the current and in the mirrored pose: the share of view-direction
//! particles inside a virtual field of view around the current view centre and
//! around the opposite one, each smoothed by an exponential moving average.

use std::f64::consts::PI;

use serde::{Deserialize, Serialize};

use crate::filter::ViewDirectionFilter;
use crate::params::ParamError;

/// Confidence parameters.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ConfidenceParams {
    /// Width of the virtual field of view around each view centre, degrees.
    pub virtual_fov_deg: f64,
    /// Time constant of the moving average, seconds: a frame `dt` after the last
    /// one takes the share `1 − exp(−dt / time_constant_s)` of the new value, so
    /// the smoothing is the same in time at any frame rate (0.45 s: a fifth per
    /// frame at 10 Hz).
    pub time_constant_s: f64,
}

impl Default for ConfidenceParams {
    fn default() -> Self {
        Self {
            virtual_fov_deg: 50.0,
            time_constant_s: 0.45,
        }
    }
}

impl ConfidenceParams {
    pub fn validate(&self) -> Result<(), ParamError> {
        if !(self.virtual_fov_deg > 0.0 && self.virtual_fov_deg < 180.0) {
            return Err(ParamError::Invalid(format!(
                "confidence: virtual_fov_deg {} must lie in (0, 180)",
                self.virtual_fov_deg
            )));
        }
        if !(self.time_constant_s.is_finite() && (0.0..=60.0).contains(&self.time_constant_s)) {
            return Err(ParamError::Invalid(format!(
                "confidence: time_constant_s {} must lie in [0, 60] (0: no smoothing)",
                self.time_constant_s
            )));
        }
        Ok(())
    }
}

/// Confidence in the current pose and in its point-mirrored twin, in `[0, 1]`.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Confidences {
    pub current: f64,
    pub mirrored: f64,
}

/// Computes and smooths the confidences.
#[derive(Clone, Debug)]
pub struct ConfidenceTracker {
    params: ConfidenceParams,
    smoothed: Confidences,
}

impl ConfidenceTracker {
    pub fn new(params: &ConfidenceParams) -> Self {
        Self {
            params: params.clone(),
            smoothed: Confidences::default(),
        }
    }

    /// The raw shares for a view centre.
    pub fn raw(&self, filter: &ViewDirectionFilter, view_centre: f64) -> Confidences {
        let half = self.params.virtual_fov_deg.to_radians() / 2.0;
        Confidences {
            current: filter.share_near(view_centre, half),
            mirrored: filter.share_near(view_centre + PI, half),
        }
    }

    /// Updates the moving averages with a frame `dt` seconds after the last one
    /// and returns them.
    pub fn update(&mut self, filter: &ViewDirectionFilter, view_centre: f64, dt: f64) -> Confidences {
        let raw = self.raw(filter, view_centre);
        let a = share_per_frame(dt, self.params.time_constant_s);
        self.smoothed.current += a * (raw.current - self.smoothed.current);
        self.smoothed.mirrored += a * (raw.mirrored - self.smoothed.mirrored);
        self.smoothed
    }

    pub fn get(&self) -> Confidences {
        self.smoothed
    }

    /// After the pose was flipped, what was the mirrored pose is now the current one.
    pub fn swap(&mut self) {
        std::mem::swap(&mut self.smoothed.current, &mut self.smoothed.mirrored);
    }

    pub fn reset(&mut self) {
        self.smoothed = Confidences::default();
    }
}

/// The share of a new value an exponential moving average with time constant
/// `tau` seconds takes from a sample `dt` seconds after the last (1 without
/// smoothing).
pub fn share_per_frame(dt: f64, tau: f64) -> f64 {
    if tau <= 0.0 {
        1.0
    } else {
        1.0 - (-dt.max(0.0) / tau).exp()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn three_frames_at_30_hz_smooth_as_much_as_one_at_10_hz() {
        let ten = share_per_frame(0.1, 0.45);
        let thirty = share_per_frame(1.0 / 30.0, 0.45);
        assert!((ten - 0.2).abs() < 0.002, "{ten}");
        let left_after_three = (1.0 - thirty).powi(3);
        assert!((left_after_three - (1.0 - ten)).abs() < 1e-12);
        assert_eq!(share_per_frame(0.1, 0.0), 1.0);
    }
}

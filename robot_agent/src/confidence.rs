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
    /// Weight of a new value in the moving average (1: no smoothing).
    pub smoothing: f64,
}

impl Default for ConfidenceParams {
    fn default() -> Self {
        Self {
            virtual_fov_deg: 50.0,
            smoothing: 0.2,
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
        if !(self.smoothing > 0.0 && self.smoothing <= 1.0) {
            return Err(ParamError::Invalid(format!(
                "confidence: smoothing {} must lie in (0, 1]",
                self.smoothing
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

    /// Updates the moving averages and returns them.
    pub fn update(&mut self, filter: &ViewDirectionFilter, view_centre: f64) -> Confidences {
        let raw = self.raw(filter, view_centre);
        let a = self.params.smoothing;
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

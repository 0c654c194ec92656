//! Photometric normalisation against the carpet.
//!
//! The histograms cut Y at fixed levels and chroma at the grey point, so a hall
//! that gets 5 % brighter, or a camera whose white balance drifts by a few levels,
//! moves whole walls from one bin to the next: near-grey walls cross the
//! achromatic band, and the model then matches the mirrored pose better than the
//! true one. The paper's method has no defence against this.
//!
//! The field is a calibration target that is always in view: every frame samples
//! the carpet on the floor in front of the camera (points the camera pose puts on
//! the floor, kept when green), and compares its median colour with the carpet
//! colour stored in the model when it was first learned. The ratio of Y and the
//! offsets of Cb and Cr move the histogram's thresholds (not the pixels), so the
//! model sees every frame as if under the lighting it was learned in. A model
//! shared between robots carries its carpet colour, which calibrates their cameras
//! against each other too.

use serde::{Deserialize, Serialize};

use crate::camera::{project_field_point, Intrinsics};
use crate::frames::{CameraToField, Point3};
use crate::histogram::PixelRect;
use crate::params::ParamError;
use crate::yuyv::YuyvImage;

/// Normalisation parameters.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct PhotometricParams {
    pub enabled: bool,
    /// Fewer green samples than this leave the correction as it was.
    pub min_samples: u32,
    /// Time constant of the exponential smoothing of the measurements, seconds
    /// (0: none); the same in time at any frame rate (0.28 s: 0.3 per frame at
    /// 10 Hz).
    pub time_constant_s: f64,
    /// Largest brightness ratio corrected, as a deviation from 1.
    pub max_gain_change: f64,
    /// Largest chroma offset corrected, levels.
    pub max_chroma_shift: f64,
}

impl Default for PhotometricParams {
    fn default() -> Self {
        Self {
            enabled: true,
            min_samples: 12,
            time_constant_s: 0.28,
            max_gain_change: 0.4,
            max_chroma_shift: 24.0,
        }
    }
}

impl PhotometricParams {
    pub fn validate(&self) -> Result<(), ParamError> {
        let bad = |m: String| Err(ParamError::Invalid(format!("photometric: {m}")));
        if !(self.time_constant_s.is_finite() && (0.0..=60.0).contains(&self.time_constant_s)) {
            return bad(format!(
                "time_constant_s {} must lie in [0, 60] (0: no smoothing)",
                self.time_constant_s
            ));
        }
        if !(0.0..0.9).contains(&self.max_gain_change) {
            return bad(format!(
                "max_gain_change {} must lie in [0, 0.9)",
                self.max_gain_change
            ));
        }
        if !(0.0..=64.0).contains(&self.max_chroma_shift) {
            return bad(format!(
                "max_chroma_shift {} must lie in [0, 64]",
                self.max_chroma_shift
            ));
        }
        Ok(())
    }
}

/// How the current frame's colours relate to the model's: Y is `y_scale` times
/// brighter, Cb and Cr are shifted by `cb_shift` and `cr_shift` levels.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Correction {
    pub y_scale: f64,
    pub cb_shift: f64,
    pub cr_shift: f64,
}

impl Correction {
    pub const IDENTITY: Self = Self {
        y_scale: 1.0,
        cb_shift: 0.0,
        cr_shift: 0.0,
    };
}

impl Default for Correction {
    fn default() -> Self {
        Self::IDENTITY
    }
}

/// Floor distances and bearings (share of half the field of view) of the samples.
const DISTANCES: [f64; 6] = [0.8, 1.1, 1.5, 2.0, 2.7, 3.5];
const BEARINGS: [f64; 9] = [-0.8, -0.6, -0.4, -0.2, 0.0, 0.2, 0.4, 0.6, 0.8];

/// Whether a pixel looks like carpet: green and neither black nor blown out.
fn is_carpet(p: [u8; 3]) -> bool {
    (20..=235).contains(&p[0]) && p[1] < 124 && p[2] < 124
}

/// Measures the carpet and keeps the smoothed correction. Holds its buffers.
#[derive(Clone, Debug)]
pub struct CarpetTracker {
    params: PhotometricParams,
    samples: Vec<[u8; 3]>,
    channel: Vec<u8>,
    measured: Option<[f32; 3]>,
    correction: Correction,
}

impl CarpetTracker {
    pub fn new(params: &PhotometricParams) -> Self {
        Self {
            params: params.clone(),
            samples: Vec::with_capacity(DISTANCES.len() * BEARINGS.len()),
            channel: Vec::with_capacity(DISTANCES.len() * BEARINGS.len()),
            measured: None,
            correction: Correction::IDENTITY,
        }
    }

    /// The median carpet colour (Y, Cb, Cr) of the last frame that showed enough
    /// carpet.
    pub fn measured(&self) -> Option<[f32; 3]> {
        self.measured
    }

    pub fn correction(&self) -> Correction {
        self.correction
    }

    /// Samples the carpet in one frame; `None` when too little of it is in view.
    pub fn measure(
        &mut self,
        image: &YuyvImage<'_>,
        intrinsics: &Intrinsics,
        camera: &CameraToField,
        occluders: &[PixelRect],
    ) -> Option<[f32; 3]> {
        self.samples.clear();
        let o = camera.translation();
        let axis = camera.rotate([1.0, 0.0, 0.0]);
        let heading = axis[1].atan2(axis[0]);
        let half_fov = intrinsics.horizontal_fov() / 2.0;
        let (w, h) = (image.width(), image.height());
        for d in DISTANCES {
            for b in BEARINGS {
                let a = heading + b * half_fov;
                let p = Point3::new(o.x + d * a.cos(), o.y + d * a.sin(), 0.0);
                let Some([u, v]) = project_field_point(intrinsics, camera, p) else {
                    continue;
                };
                if !(u >= 0.0 && v >= 0.0 && u < f64::from(w) && v < f64::from(h)) {
                    continue;
                }
                let (u, v) = (u as u32, v as u32);
                if occluders
                    .iter()
                    .any(|r| u >= r.u0 && u < r.u1 && v >= r.v0 && v < r.v1)
                {
                    continue;
                }
                let px = image.pixel(u, v);
                if is_carpet(px) {
                    self.samples.push(px);
                }
            }
        }
        if (self.samples.len() as u32) < self.params.min_samples.max(1) {
            return None;
        }
        let mut m = [0f32; 3];
        for (k, out) in m.iter_mut().enumerate() {
            self.channel.clear();
            self.channel.extend(self.samples.iter().map(|s| s[k]));
            self.channel.sort_unstable();
            *out = f32::from(self.channel[self.channel.len() / 2]);
        }
        self.measured = Some(m);
        Some(m)
    }

    /// Moves the correction towards what `measured` (of a frame `dt` seconds
    /// after the last) says against `reference`. Without either, the correction
    /// stays.
    pub fn update(&mut self, reference: Option<[f32; 3]>, measured: Option<[f32; 3]>, dt: f64) -> Correction {
        if !self.params.enabled {
            self.correction = Correction::IDENTITY;
            return self.correction;
        }
        let (Some(r), Some(m)) = (reference, measured) else {
            if reference.is_none() {
                self.correction = Correction::IDENTITY;
            }
            return self.correction;
        };
        let g = self.params.max_gain_change;
        let c = self.params.max_chroma_shift;
        let target = Correction {
            y_scale: (f64::from(m[0]) / f64::from(r[0]).max(1.0)).clamp(1.0 - g, 1.0 + g),
            cb_shift: f64::from(m[1] - r[1]).clamp(-c, c),
            cr_shift: f64::from(m[2] - r[2]).clamp(-c, c),
        };
        let a = crate::confidence::share_per_frame(dt, self.params.time_constant_s);
        let k = &mut self.correction;
        k.y_scale += a * (target.y_scale - k.y_scale);
        k.cb_shift += a * (target.cb_shift - k.cb_shift);
        k.cr_shift += a * (target.cr_shift - k.cr_shift);
        self.correction
    }

    /// Forgets the correction (not the reference, which lives in the model).
    pub fn reset(&mut self) {
        self.correction = Correction::IDENTITY;
        self.measured = None;
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::camera::{camera_pose, CameraParams, HeadAngles, TorsoTilt};
    use crate::frames::RobotPose;
    use crate::yuyv::{rgb_to_ycbcr_u8, YuyvBuffer};

    /// A frame whose lower half is carpet of the given colour.
    fn frame(carpet: [u8; 3]) -> (YuyvBuffer, Intrinsics, CameraToField) {
        let params = CameraParams::default();
        let intr = Intrinsics::from_params(&params).scaled_to(160, 120);
        let cam = camera_pose(
            &RobotPose::new(0.0, 0.0, 0.0),
            HeadAngles { yaw: 0.0, pitch: 0.3 },
            TorsoTilt::default(),
            &params,
        );
        let mut img = YuyvBuffer::filled(160, 120, [200, 128, 128]).unwrap();
        for v in 60..120 {
            for u in 0..160 {
                img.set_pixel(u, v, carpet);
            }
        }
        (img, intr, cam)
    }

    #[test]
    fn the_carpet_colour_is_measured_from_the_floor_in_view() {
        let carpet = rgb_to_ycbcr_u8([40, 120, 50]);
        let (img, intr, cam) = frame(carpet);
        let mut t = CarpetTracker::new(&PhotometricParams::default());
        let m = t.measure(&img.view(), &intr, &cam, &[]).expect("carpet in view");
        assert_eq!(
            m,
            [f32::from(carpet[0]), f32::from(carpet[1]), f32::from(carpet[2])]
        );
        // Covered by an occluder: nothing to measure.
        let all = PixelRect {
            u0: 0,
            v0: 0,
            u1: 160,
            v1: 120,
        };
        assert_eq!(t.measure(&img.view(), &intr, &cam, &[all]), None);
    }

    #[test]
    fn a_brighter_and_bluer_carpet_gives_a_correction_that_converges_to_the_change() {
        let mut t = CarpetTracker::new(&PhotometricParams::default());
        let reference = Some([88.0, 106.0, 94.0]);
        let brighter = Some([96.8, 110.0, 93.0]);
        for _ in 0..40 {
            t.update(reference, brighter, 0.1);
        }
        let c = t.correction();
        assert!((c.y_scale - 1.1).abs() < 1e-3, "{c:?}");
        assert!(
            (c.cb_shift - 4.0).abs() < 1e-3 && (c.cr_shift + 1.0).abs() < 1e-3,
            "{c:?}"
        );
        // No reference: no correction.
        assert_eq!(t.update(None, brighter, 0.1), Correction::IDENTITY);
    }

    #[test]
    fn corrections_are_bounded() {
        let mut t = CarpetTracker::new(&PhotometricParams {
            time_constant_s: 0.0,
            ..PhotometricParams::default()
        });
        let c = t.update(Some([88.0, 106.0, 94.0]), Some([250.0, 20.0, 120.0]), 0.1);
        assert_eq!(c.y_scale, 1.4);
        assert_eq!((c.cb_shift, c.cr_shift), (-24.0, 24.0));
    }
}

//! Leave-one-out evaluation on real images at known poses: for each image, learn a
//! model from all the others at their poses, then decide for the held-out image
//! between its true pose and the mirrored one.

use std::path::{Path, PathBuf};

use serde::Deserialize;

use crate::camera::{camera_pose_at_height, HeadAngles, Intrinsics, TorsoTilt};
use crate::frames::RobotPose;
use crate::histogram::{HistogramExtractor, Percept};
use crate::matching::{best_in_window, shift_distances};
use crate::model::BackgroundModel;
use crate::params::RoomAwarenessParams;
use crate::yuyv::YuyvBuffer;

/// The shipped poses of the physar data set.
pub const PHYSAR_POSES_TOML: &str = include_str!("../config/physar_poses.toml");

/// One image's pose as written in a poses file.
#[derive(Clone, Debug, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ImagePose {
    /// Folder of the image relative to the data directory.
    pub name: String,
    #[serde(default)]
    pub optitrack_frame: Option<u32>,
    pub x: f64,
    pub y: f64,
    pub heading_deg: f64,
    pub camera_height: f64,
    pub head_yaw: f64,
    pub head_pitch: f64,
    #[serde(default)]
    pub torso_roll: f64,
    #[serde(default)]
    pub torso_pitch: f64,
}

impl ImagePose {
    pub fn robot_pose(&self) -> RobotPose {
        RobotPose::new(self.x, self.y, self.heading_deg.to_radians())
    }
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct PosesFile {
    image: Vec<ImagePose>,
}

/// Parses a poses file.
pub fn parse_poses(text: &str, origin: &str) -> anyhow::Result<Vec<ImagePose>> {
    let f: PosesFile = toml::from_str(text).map_err(|e| anyhow::anyhow!("{origin}: {e}"))?;
    for p in &f.image {
        let vals = [
            p.x,
            p.y,
            p.heading_deg,
            p.camera_height,
            p.head_yaw,
            p.head_pitch,
            p.torso_roll,
            p.torso_pitch,
        ];
        if vals.iter().any(|v| !v.is_finite()) {
            anyhow::bail!(
                "{origin}: image {} has a value that is not a finite number",
                p.name
            );
        }
    }
    Ok(f.image)
}

/// One image and its pose.
pub struct PosedImage {
    pub pose: ImagePose,
    pub image: YuyvBuffer,
    pub path: PathBuf,
}

/// Loads `imagetop.jpg` for every pose from `dir/<name>/`.
pub fn load_posed_images(dir: &Path, poses: &[ImagePose]) -> anyhow::Result<Vec<PosedImage>> {
    poses
        .iter()
        .map(|p| {
            let path = dir.join(&p.name).join("imagetop.jpg");
            let image = crate::image_files::load_image_file(&path)?;
            Ok(PosedImage {
                pose: p.clone(),
                image,
                path,
            })
        })
        .collect()
}

/// The result for one held-out image.
#[derive(Clone, Debug, PartialEq)]
pub struct ImageVerdict {
    pub name: String,
    /// Distance to the model at the true pose (smaller is better).
    pub true_score: f64,
    /// Distance to the model at the mirrored pose.
    pub mirrored_score: f64,
    /// `mirrored_score / true_score`: above 1 the true pose wins.
    pub margin: f64,
    /// Column shift of the best match at the true pose.
    pub shift: i32,
    pub tiles: usize,
}

impl ImageVerdict {
    pub fn correct(&self) -> bool {
        self.margin > 1.0
    }
}

/// Options of the evaluation.
#[derive(Clone, Debug)]
pub struct EvaluateOptions {
    /// How far a heading may be off, degrees; shifts within it are searched.
    pub heading_tolerance_deg: f64,
}

impl Default for EvaluateOptions {
    fn default() -> Self {
        Self {
            heading_tolerance_deg: 10.0,
        }
    }
}

/// Histograms of one image seen from a pose.
pub fn percepts_at(
    params: &RoomAwarenessParams,
    extractor: &mut HistogramExtractor,
    img: &PosedImage,
    pose: &RobotPose,
) -> Vec<Percept> {
    let intr = Intrinsics::from_params(&params.camera);
    let head = HeadAngles {
        yaw: img.pose.head_yaw,
        pitch: img.pose.head_pitch,
    };
    let torso = TorsoTilt {
        roll: img.pose.torso_roll,
        pitch: img.pose.torso_pitch,
    };
    let cam = camera_pose_at_height(
        pose,
        head,
        torso,
        img.pose.camera_height,
        params.camera.mount_pitch_deg.to_radians(),
    );
    extractor.extract(&img.image.view(), &intr, &cam, &[]).to_vec()
}

/// Runs the leave-one-out evaluation.
pub fn evaluate(
    params: &RoomAwarenessParams,
    images: &[PosedImage],
    options: &EvaluateOptions,
) -> Vec<ImageVerdict> {
    let mut extractor = HistogramExtractor::new(&params.histogram, &params.tiles);
    let truth: Vec<Vec<Percept>> = images
        .iter()
        .map(|img| percepts_at(params, &mut extractor, img, &img.pose.robot_pose()))
        .collect();
    let window = (options.heading_tolerance_deg.to_radians() / params.tiles.column_width()).round() as i32;
    let mut verdicts = Vec::new();
    let mut d = Vec::new();
    for (i, img) in images.iter().enumerate() {
        let mut model = BackgroundModel::new(&params.tiles);
        for (j, p) in truth.iter().enumerate() {
            if j != i {
                model.update(p, &params.model);
            }
        }
        let mirrored_pose = img.pose.robot_pose().mirrored();
        let mirrored = percepts_at(params, &mut extractor, img, &mirrored_pose);
        shift_distances(&params.matching, params.model.n, &model, &truth[i], &mut d);
        let t = best_in_window(&d, 0, window);
        shift_distances(&params.matching, params.model.n, &model, &mirrored, &mut d);
        let m = best_in_window(&d, 0, window);
        let (shift, true_score) = t.map_or((0, f64::INFINITY), |(s, v)| (s, f64::from(v)));
        let mirrored_score = m.map_or(f64::INFINITY, |(_, v)| f64::from(v));
        let margin = if true_score.is_finite() && mirrored_score.is_finite() {
            mirrored_score / true_score.max(1e-12)
        } else {
            f64::NAN
        };
        verdicts.push(ImageVerdict {
            name: img.pose.name.clone(),
            true_score,
            mirrored_score,
            margin,
            shift,
            tiles: truth[i].len(),
        });
    }
    verdicts
}

/// Writes, for each image, `<dir>/<name>.png`: the image with the tiles
/// projected at its true pose, each tile's perceived histogram, and as black
/// ticks the mean of the model learned from the other images (the paper's Fig.
/// 4 b); the caption gives the verdict. The paths written.
pub fn write_pictures(
    params: &RoomAwarenessParams,
    images: &[PosedImage],
    verdicts: &[ImageVerdict],
    dir: &Path,
) -> anyhow::Result<Vec<PathBuf>> {
    std::fs::create_dir_all(dir).map_err(|e| anyhow::anyhow!("cannot create {}: {e}", dir.display()))?;
    let mut extractor = HistogramExtractor::new(&params.histogram, &params.tiles);
    let truth: Vec<Vec<Percept>> = images
        .iter()
        .map(|img| percepts_at(params, &mut extractor, img, &img.pose.robot_pose()))
        .collect();
    let mut written = Vec::new();
    for (i, img) in images.iter().enumerate() {
        let mut model = BackgroundModel::new(&params.tiles);
        for (j, p) in truth.iter().enumerate() {
            if j != i {
                model.update(p, &params.model);
            }
        }
        // The views of this image (the extractor keeps the last image's).
        let percepts = percepts_at(params, &mut extractor, img, &img.pose.robot_pose());
        let verdict = verdicts
            .iter()
            .find(|v| v.name == img.pose.name)
            .map_or(String::new(), |v| {
                format!(
                    ": mirrored/true distance {:.2}, {}",
                    v.margin,
                    if v.correct() { "true pose" } else { "MIRRORED" }
                )
            });
        let overlay = crate::pictures::CameraOverlay {
            rgb: &img.image.to_rgb(),
            width: img.image.width,
            height: img.image.height,
            views: extractor.views(),
            percepts: &percepts,
            histogram: &params.histogram,
            model: Some(&model),
            caption: format!("{}, {} tiles{verdict}", img.pose.name, percepts.len()),
        };
        let safe: String = img
            .pose
            .name
            .chars()
            .map(|c| {
                if c.is_ascii_alphanumeric() || c == '-' || c == '_' {
                    c
                } else {
                    '_'
                }
            })
            .collect();
        let path = dir.join(format!("{safe}.png"));
        overlay.save_png(&path)?;
        written.push(path);
    }
    Ok(written)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_shipped_poses_file_holds_the_ten_images_on_the_field() {
        let poses = parse_poses(PHYSAR_POSES_TOML, "shipped").unwrap();
        assert_eq!(poses.len(), 10);
        for p in &poses {
            assert!(p.x.abs() < 4.5 && p.y.abs() < 3.0, "{} is off the field", p.name);
            assert!((0.3..0.7).contains(&p.camera_height));
        }
    }

    #[test]
    fn a_poses_file_with_a_typo_is_refused() {
        let text = "[[image]]\nname = \"a\"\nx = 0.0\ny = 0.0\nheading = 0.0\ncamera_height = 0.5\nhead_yaw = 0.0\nhead_pitch = 0.0\n";
        assert!(parse_poses(text, "typo.toml")
            .unwrap_err()
            .to_string()
            .contains("typo.toml"));
    }
}

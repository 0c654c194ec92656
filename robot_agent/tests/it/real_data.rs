//! Tests on the real NAO data in `../shared/data` (skipped with a message when the
//! folder is absent, as in a fresh clone).

use std::path::PathBuf;

use robot_agent::camera::{camera_pose, CameraParams, HeadAngles, Intrinsics, TorsoTilt};
use robot_agent::evaluate::{self, EvaluateOptions};
use robot_agent::frames::RobotPose;
use robot_agent::histogram::HistogramExtractor;
use robot_agent::RoomAwarenessParams;

fn shared_data() -> Option<PathBuf> {
    let dir = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../shared/data");
    if dir.is_dir() {
        Some(dir)
    } else {
        eprintln!(
            "skipped: {} is absent (the real NAO data lives beside the project)",
            dir.display()
        );
        None
    }
}

#[test]
fn leave_one_out_on_the_real_images_decides_every_image_for_its_true_pose() {
    let Some(data) = shared_data() else { return };
    let params = RoomAwarenessParams::shipped_default().unwrap();
    let poses = evaluate::parse_poses(evaluate::PHYSAR_POSES_TOML, "shipped").unwrap();
    assert_eq!(poses.len(), 10);
    let images = evaluate::load_posed_images(&data.join("physar"), &poses).unwrap();
    let verdicts = evaluate::evaluate(&params, &images, &EvaluateOptions::default());
    let correct = verdicts.iter().filter(|v| v.correct()).count();
    let smallest = verdicts.iter().map(|v| v.margin).fold(f64::INFINITY, f64::min);
    for v in &verdicts {
        eprintln!("{} margin {:.3}", v.name, v.margin);
    }
    assert_eq!(correct, 10);
    // Floor of the figure reached with the shipped defaults (measured 1.203).
    assert!(smallest >= 1.20, "smallest margin {smallest:.3}");
}

#[test]
fn evaluate_images_draws_each_real_image_with_its_tiles_and_the_tiles_it_used_in_yellow() {
    let Some(data) = shared_data() else { return };
    let params = RoomAwarenessParams::shipped_default().unwrap();
    let poses = evaluate::parse_poses(evaluate::PHYSAR_POSES_TOML, "shipped").unwrap();
    let images = evaluate::load_posed_images(&data.join("physar"), &poses).unwrap();
    let verdicts = evaluate::evaluate(&params, &images, &EvaluateOptions::default());
    let dir = std::env::temp_dir().join(format!("ra-physar-pictures-{}", std::process::id()));
    let written = evaluate::write_pictures(&params, &images[..2], &verdicts, &dir).unwrap();
    assert_eq!(written.len(), 2);
    for (path, img) in written.iter().zip(&images) {
        let png = image::open(path).unwrap().to_rgb8();
        assert_eq!(png.dimensions(), (img.image.width, img.image.height));
        // The outlines of the tiles used are drawn in yellow over the image.
        let yellow = png.pixels().filter(|p| p.0 == [255, 255, 0]).count();
        assert!(yellow > 500, "{}: {yellow} yellow pixels", path.display());
    }
    std::fs::remove_dir_all(dir).ok();
}

#[test]
fn the_raw_competition_frame_yields_normalised_histograms_of_the_hall() {
    let Some(data) = shared_data() else { return };
    let img = robot_agent::image_files::load_yuyv_file(&data.join("htwk/image.yuv422"), 640, 480).unwrap();
    let params = RoomAwarenessParams::default();
    let mut ex = HistogramExtractor::new(&params.histogram, &params.tiles);
    let cam = camera_pose(
        &RobotPose::new(-3.0, -2.0, 0.6),
        HeadAngles {
            yaw: 0.0,
            pitch: 0.05,
        },
        TorsoTilt::default(),
        &CameraParams::default(),
    );
    let percepts = ex.extract(&img.view(), &Intrinsics::from_params(&params.camera), &cam, &[]);
    assert!(percepts.len() >= 4, "{} tiles", percepts.len());
    for p in percepts {
        let s: f32 = p.histogram.iter().sum();
        assert!((s - 1.0).abs() < 1e-4);
        assert!(p.pixels >= params.histogram.min_pixels);
    }
    // A raw file of the wrong size is refused.
    assert!(robot_agent::image_files::load_yuyv_file(&data.join("htwk/image.yuv422"), 640, 479).is_err());
}

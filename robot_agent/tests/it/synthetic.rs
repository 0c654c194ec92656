//! A tiny ray-cast room for tests: a round hall around an SPL carpet, with wall
//! panels whose colours come from a seed, so the two ends differ.

use robot_agent::camera::{camera_pose, CameraParams, HeadAngles, Intrinsics, TorsoTilt};
use robot_agent::frames::RobotPose;
use robot_agent::yuyv::{rgb_to_ycbcr_u8, YuyvBuffer};

pub struct Room {
    pub radius: f64,
    pub panels: Vec<[u8; 3]>,
    pub columns: usize,
    pub bands: usize,
    pub height: f64,
}

impl Room {
    /// An asymmetric hall: panel colours from a linear congruential sequence.
    pub fn asymmetric(seed: u32) -> Self {
        let columns = 24;
        let bands = 3;
        let mut s = seed.wrapping_mul(2_654_435_761).wrapping_add(1);
        let panels = (0..columns * bands)
            .map(|_| {
                let mut c = [0u8; 3];
                for ch in &mut c {
                    s = s.wrapping_mul(1_103_515_245).wrapping_add(12_345);
                    *ch = 40 + ((s >> 16) % 190) as u8;
                }
                rgb_to_ycbcr_u8(c)
            })
            .collect();
        Self {
            radius: 8.0,
            panels,
            columns,
            bands,
            height: 4.0,
        }
    }

    fn colour(&self, origin: [f64; 3], d: [f64; 3]) -> [u8; 3] {
        let ground = if d[2] < -1e-9 {
            -origin[2] / d[2]
        } else {
            f64::INFINITY
        };
        let a = d[0] * d[0] + d[1] * d[1];
        let b = origin[0] * d[0] + origin[1] * d[1];
        let c = origin[0] * origin[0] + origin[1] * origin[1] - self.radius * self.radius;
        let wall = if a > 1e-12 {
            (-b + (b * b - a * c).max(0.0).sqrt()) / a
        } else {
            f64::INFINITY
        };
        if ground < wall {
            let x = origin[0] + ground * d[0];
            let y = origin[1] + ground * d[1];
            return if x.abs() <= 5.2 && y.abs() <= 3.7 {
                [95, 110, 100]
            } else {
                [120, 128, 128]
            };
        }
        let z = origin[2] + wall * d[2];
        if z > self.height {
            return [200, 128, 128];
        }
        let az = (origin[1] + wall * d[1])
            .atan2(origin[0] + wall * d[0])
            .rem_euclid(std::f64::consts::TAU);
        let col = ((az / std::f64::consts::TAU) * self.columns as f64) as usize % self.columns;
        let band = ((z.max(0.0) / self.height) * self.bands as f64) as usize;
        self.panels[band.min(self.bands - 1) * self.columns + col]
    }

    /// The camera image of a robot at `pose` (true pose), `width x height`.
    pub fn render(
        &self,
        params: &CameraParams,
        pose: &RobotPose,
        head: HeadAngles,
        width: u32,
        height: u32,
    ) -> YuyvBuffer {
        let intr = Intrinsics::from_params(params).scaled_to(width, height);
        let cam = camera_pose(pose, head, TorsoTilt::default(), params);
        let o = cam.translation();
        let origin = [o.x, o.y, o.z];
        let mut img = YuyvBuffer::filled(width, height, [0, 128, 128]).expect("valid size");
        for v in 0..height {
            for u in 0..width {
                let ray = intr.ray(f64::from(u) + 0.5, f64::from(v) + 0.5);
                let d = cam.rotate(ray);
                img.set_pixel(u, v, self.colour(origin, d));
            }
        }
        img
    }
}

mod tests {
    use super::*;
    use robot_agent::histogram::HistogramExtractor;
    use robot_agent::matching::{best_in_window, shift_distances};
    use robot_agent::model::BackgroundModel;
    use robot_agent::RoomAwarenessParams;

    #[test]
    fn a_model_learned_at_a_pose_prefers_the_true_pose_over_the_mirrored_one() {
        let params = RoomAwarenessParams::default();
        let room = Room::asymmetric(3);
        let mut extractor = HistogramExtractor::new(&params.histogram, &params.tiles);
        let intr = Intrinsics::from_params(&params.camera);
        let mut model = BackgroundModel::new(&params.tiles);
        // Learn while scanning the head from a few poses.
        let learn_poses = [
            RobotPose::new(-1.0, 0.5, 0.3),
            RobotPose::new(2.0, -1.0, 2.5),
            RobotPose::new(0.0, 2.0, -1.6),
        ];
        for pose in &learn_poses {
            for k in 0..9 {
                let head = HeadAngles {
                    yaw: -1.6 + 0.4 * f64::from(k),
                    pitch: 0.1,
                };
                let img = room.render(&params.camera, pose, head, 320, 240);
                let cam = camera_pose(pose, head, TorsoTilt::default(), &params.camera);
                let p = extractor.extract(&img.view(), &intr, &cam, &[]).to_vec();
                model.update(&p, &params.model);
            }
        }
        assert!(model.known_tiles() >= params.tiles.count() * 3 / 4);
        // Test from new poses and head angles.
        let mut decided = 0;
        for (i, pose) in [
            RobotPose::new(1.5, 1.0, -2.0),
            RobotPose::new(-2.5, -1.5, 0.8),
            RobotPose::new(3.0, 0.0, 3.1),
        ]
        .iter()
        .enumerate()
        {
            let head = HeadAngles {
                yaw: 0.3 * i as f64 - 0.3,
                pitch: 0.05,
            };
            let img = room.render(&params.camera, pose, head, 320, 240);
            let mut d = Vec::new();
            let truth = extractor
                .extract(
                    &img.view(),
                    &intr,
                    &camera_pose(pose, head, TorsoTilt::default(), &params.camera),
                    &[],
                )
                .to_vec();
            shift_distances(&params.matching, params.model.n, &model, &truth, &mut d);
            let t = best_in_window(&d, 0, 1).expect("true pose scored").1;
            let mirrored = extractor
                .extract(
                    &img.view(),
                    &intr,
                    &camera_pose(&pose.mirrored(), head, TorsoTilt::default(), &params.camera),
                    &[],
                )
                .to_vec();
            shift_distances(&params.matching, params.model.n, &model, &mirrored, &mut d);
            let m = best_in_window(&d, 0, 1).expect("mirrored pose scored").1;
            assert!(m > 2.0 * t, "pose {i}: true {t}, mirrored {m}");
            decided += 1;
        }
        assert_eq!(decided, 3);
    }
}

//! The NAO camera: pinhole intrinsics and the camera's pose from the robot's pose.

use nalgebra as na;
use serde::{Deserialize, Serialize};

use crate::frames::{normalize_angle, Camera, CameraToField, Field, Point2, Point3, RobotPose};

/// Camera parameters. Defaults: NAO v6 top camera.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct CameraParams {
    /// Image width in pixels (even: YUYV packs two pixels).
    pub width: u32,
    /// Image height in pixels.
    pub height: u32,
    /// Horizontal field of view in degrees.
    pub horizontal_fov_deg: f64,
    /// Vertical field of view in degrees.
    pub vertical_fov_deg: f64,
    /// Principal point in pixels; `None` is the image centre.
    pub principal_point: Option<[f64; 2]>,
    /// Height of the optical centre above the ground when standing, metres.
    pub height_m: f64,
    /// Downward tilt of the camera in the head, degrees (NAO v6 top camera: 1.2°).
    pub mount_pitch_deg: f64,
}

impl Default for CameraParams {
    fn default() -> Self {
        Self {
            width: 640,
            height: 480,
            horizontal_fov_deg: 56.3,
            vertical_fov_deg: 43.7,
            principal_point: None,
            height_m: 0.5,
            mount_pitch_deg: 1.2,
        }
    }
}

/// Pinhole intrinsics derived from [`CameraParams`], possibly scaled to another
/// resolution.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Intrinsics {
    pub width: u32,
    pub height: u32,
    pub fx: f64,
    pub fy: f64,
    pub cx: f64,
    pub cy: f64,
}

impl Intrinsics {
    /// Intrinsics for the configured resolution.
    pub fn from_params(params: &CameraParams) -> Self {
        let fx = f64::from(params.width) / 2.0 / (params.horizontal_fov_deg.to_radians() / 2.0).tan();
        let fy = f64::from(params.height) / 2.0 / (params.vertical_fov_deg.to_radians() / 2.0).tan();
        let [cx, cy] = params
            .principal_point
            .unwrap_or([f64::from(params.width) / 2.0, f64::from(params.height) / 2.0]);
        Self {
            width: params.width,
            height: params.height,
            fx,
            fy,
            cx,
            cy,
        }
    }

    /// The same camera at another resolution (same field of view).
    pub fn scaled_to(&self, width: u32, height: u32) -> Self {
        let sx = f64::from(width) / f64::from(self.width);
        let sy = f64::from(height) / f64::from(self.height);
        Self {
            width,
            height,
            fx: self.fx * sx,
            fy: self.fy * sy,
            cx: self.cx * sx,
            cy: self.cy * sy,
        }
    }

    /// Horizontal field of view in radians.
    pub fn horizontal_fov(&self) -> f64 {
        2.0 * (f64::from(self.width) / 2.0 / self.fx).atan()
    }

    /// Projects a camera-frame point to pixel coordinates; `None` behind the camera.
    pub fn project(&self, p: [f64; 3]) -> Option<[f64; 2]> {
        if p[0] <= 1e-9 {
            return None;
        }
        Some([self.cx - self.fx * p[1] / p[0], self.cy - self.fy * p[2] / p[0]])
    }

    /// The camera-frame ray (not normalised, x = 1) through a pixel position.
    pub fn ray(&self, u: f64, v: f64) -> [f64; 3] {
        [1.0, (self.cx - u) / self.fx, (self.cy - v) / self.fy]
    }
}

/// Joint angles of the head (NAO convention: pitch > 0 looks down, yaw > 0 left).
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct HeadAngles {
    pub yaw: f64,
    pub pitch: f64,
}

/// Tilt of the torso measured by the inertial unit (roll > 0 leans left, pitch > 0
/// leans forward), radians.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct TorsoTilt {
    pub roll: f64,
    pub pitch: f64,
}

/// The camera's pose in the field, from the robot's pose, head angles, torso tilt
/// and the camera's height.
pub fn camera_pose(
    robot: &RobotPose,
    head: HeadAngles,
    torso: TorsoTilt,
    params: &CameraParams,
) -> CameraToField {
    camera_pose_at_height(
        robot,
        head,
        torso,
        params.height_m,
        params.mount_pitch_deg.to_radians(),
    )
}

/// As [`camera_pose`] with an explicit height and mount pitch (radians).
pub fn camera_pose_at_height(
    robot: &RobotPose,
    head: HeadAngles,
    torso: TorsoTilt,
    height: f64,
    mount_pitch: f64,
) -> CameraToField {
    let z = na::Vector3::z_axis();
    let y = na::Vector3::y_axis();
    let x = na::Vector3::x_axis();
    let rotation = na::UnitQuaternion::from_axis_angle(&z, robot.theta())
        * na::UnitQuaternion::from_axis_angle(&x, torso.roll)
        * na::UnitQuaternion::from_axis_angle(&y, torso.pitch)
        * na::UnitQuaternion::from_axis_angle(&z, head.yaw)
        * na::UnitQuaternion::from_axis_angle(&y, head.pitch + mount_pitch);
    CameraToField::from_parts(na::Vector3::new(robot.x(), robot.y(), height), rotation)
}

/// The azimuth (angle about the field centre, counter-clockwise from +x) at which a
/// horizontal ray from `origin` with heading `heading` meets the cylinder of radius
/// `radius` around the centre spot. For an origin outside the cylinder the far
/// intersection is taken; a ray that misses it returns the heading.
pub fn cylinder_azimuth(origin: Point2<Field>, heading: f64, radius: f64) -> f64 {
    let (dx, dy) = (heading.cos(), heading.sin());
    let b = origin.x * dx + origin.y * dy;
    let c = origin.x * origin.x + origin.y * origin.y - radius * radius;
    let disc = b * b - c;
    if disc < 0.0 {
        return normalize_angle(heading);
    }
    let t = -b + disc.sqrt();
    if t <= 0.0 {
        return normalize_angle(heading);
    }
    (origin.y + t * dy).atan2(origin.x + t * dx)
}

/// The heading (in the field) of the camera's optical axis projected on the ground.
pub fn optical_axis_heading(camera: &CameraToField) -> f64 {
    let d = camera.rotate([1.0, 0.0, 0.0]);
    if d[0].hypot(d[1]) < 1e-9 {
        let up = camera.rotate([0.0, 0.0, 1.0]);
        return (-up[1]).atan2(-up[0]);
    }
    d[1].atan2(d[0])
}

/// The view centre: the azimuth on the cylinder that the optical axis points at.
pub fn view_centre_azimuth(camera: &CameraToField, radius: f64) -> f64 {
    let t = camera.translation();
    cylinder_azimuth(Point2::new(t.x, t.y), optical_axis_heading(camera), radius)
}

/// Projects a field point into the image of a camera at `camera`.
pub fn project_field_point(
    intrinsics: &Intrinsics,
    camera: &CameraToField,
    p: Point3<Field>,
) -> Option<[f64; 2]> {
    let c: Point3<Camera> = camera.inverse().transform(p);
    intrinsics.project([c.x, c.y, c.z])
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_relative_eq;
    use std::f64::consts::PI;

    #[test]
    fn the_default_intrinsics_reproduce_the_nao_field_of_view() {
        let i = Intrinsics::from_params(&CameraParams::default());
        assert_relative_eq!(i.horizontal_fov().to_degrees(), 56.3, epsilon = 1e-9);
        assert_relative_eq!(i.cx, 320.0);
        let half = i.scaled_to(320, 240);
        assert_relative_eq!(half.horizontal_fov(), i.horizontal_fov(), epsilon = 1e-12);
    }

    #[test]
    fn a_point_straight_ahead_projects_to_the_principal_point() {
        let params = CameraParams::default();
        let i = Intrinsics::from_params(&params);
        let pose = RobotPose::new(1.0, 1.0, PI / 2.0);
        let cam = camera_pose_at_height(&pose, HeadAngles::default(), TorsoTilt::default(), 0.5, 0.0);
        let px = project_field_point(&i, &cam, Point3::new(1.0, 4.0, 0.5)).unwrap();
        assert_relative_eq!(px[0], 320.0, epsilon = 1e-9);
        assert_relative_eq!(px[1], 240.0, epsilon = 1e-9);
    }

    #[test]
    fn head_yaw_to_the_left_moves_a_point_ahead_to_the_right_of_the_image() {
        let i = Intrinsics::from_params(&CameraParams::default());
        let pose = RobotPose::new(0.0, 0.0, 0.0);
        let head = HeadAngles { yaw: 0.2, pitch: 0.0 };
        let cam = camera_pose_at_height(&pose, head, TorsoTilt::default(), 0.5, 0.0);
        let px = project_field_point(&i, &cam, Point3::new(3.0, 0.0, 0.5)).unwrap();
        assert!(px[0] > 320.0);
    }

    #[test]
    fn positive_head_pitch_looks_down_so_the_horizon_moves_up_in_the_image() {
        let i = Intrinsics::from_params(&CameraParams::default());
        let pose = RobotPose::new(0.0, 0.0, 0.0);
        let head = HeadAngles { yaw: 0.0, pitch: 0.2 };
        let cam = camera_pose_at_height(&pose, head, TorsoTilt::default(), 0.5, 0.0);
        let far = project_field_point(&i, &cam, Point3::new(100.0, 0.0, 0.5)).unwrap();
        assert!(far[1] < 240.0);
        let behind = project_field_point(&i, &cam, Point3::new(-1.0, 0.0, 0.5));
        assert!(behind.is_none());
    }

    #[test]
    fn from_the_centre_the_view_centre_is_the_heading_and_the_mirrored_pose_sees_the_antipode() {
        let pose = RobotPose::new(1.5, -1.0, 0.8);
        let cam = camera_pose(
            &pose,
            HeadAngles { yaw: 0.3, pitch: 0.1 },
            TorsoTilt::default(),
            &CameraParams::default(),
        );
        let mirrored = camera_pose(
            &pose.mirrored(),
            HeadAngles { yaw: 0.3, pitch: 0.1 },
            TorsoTilt::default(),
            &CameraParams::default(),
        );
        let a = view_centre_azimuth(&cam, 7.0);
        let b = view_centre_azimuth(&mirrored, 7.0);
        assert_relative_eq!(crate::frames::angle_distance(a, b), PI, epsilon = 1e-9);
        let centre = RobotPose::new(0.0, 0.0, 0.4);
        let cam = camera_pose(
            &centre,
            HeadAngles::default(),
            TorsoTilt::default(),
            &CameraParams::default(),
        );
        assert_relative_eq!(view_centre_azimuth(&cam, 7.0), 0.4, epsilon = 1e-9);
    }
}

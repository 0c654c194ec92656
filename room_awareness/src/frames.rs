//! Coordinate frames as types.
//!
//! A point or pose carries the frame it is expressed in, so a point in the robot
//! frame cannot be mixed up with one in the field frame: the compiler refuses it.
//!
//! * [`Field`]: SPL convention. Origin at the centre spot, +x towards the opponent
//!   goal, +y to the left, +z up; metres and radians, angles counter-clockwise.
//! * [`Robot`]: origin on the ground between the feet, +x forward, +y left, +z up.
//! * [`Camera`]: origin at the optical centre, +x along the optical axis, +y left,
//!   +z up in the image (a pixel above the centre has z > 0).

use std::f64::consts::{PI, TAU};
use std::fmt;
use std::marker::PhantomData;

use nalgebra as na;
use serde::{Deserialize, Serialize};

/// The field frame (SPL convention, see the module documentation).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct Field;
/// The robot frame (on the ground below the robot, x forward).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct Robot;
/// The camera frame (optical centre, x along the optical axis).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct Camera;

/// Wraps an angle into `(-π, π]`.
pub fn normalize_angle(angle: f64) -> f64 {
    let a = angle.rem_euclid(TAU);
    if a > PI {
        a - TAU
    } else {
        a
    }
}

/// Wraps an angle into `[0, 2π)`.
pub fn wrap_two_pi(angle: f64) -> f64 {
    let a = angle.rem_euclid(TAU);
    if a >= TAU {
        0.0
    } else {
        a
    }
}

/// The absolute angular distance between two angles, in `[0, π]`.
pub fn angle_distance(a: f64, b: f64) -> f64 {
    normalize_angle(a - b).abs()
}

/// A 2-D point in frame `F`.
#[derive(Serialize, Deserialize)]
#[serde(bound = "")]
pub struct Point2<F> {
    pub x: f64,
    pub y: f64,
    #[serde(skip)]
    frame: PhantomData<F>,
}

/// A 3-D point in frame `F`.
#[derive(Serialize, Deserialize)]
#[serde(bound = "")]
pub struct Point3<F> {
    pub x: f64,
    pub y: f64,
    pub z: f64,
    #[serde(skip)]
    frame: PhantomData<F>,
}

macro_rules! impl_common {
    ($name:ident) => {
        impl<F> Clone for $name<F> {
            fn clone(&self) -> Self {
                *self
            }
        }
        impl<F> Copy for $name<F> {}
        impl<F> PartialEq for $name<F> {
            fn eq(&self, other: &Self) -> bool {
                self.inner() == other.inner()
            }
        }
        impl<F> fmt::Debug for $name<F> {
            fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
                write!(
                    f,
                    "{}<{}>{:?}",
                    stringify!($name),
                    std::any::type_name::<F>()
                        .rsplit("::")
                        .next()
                        .unwrap_or("?"),
                    self.inner()
                )
            }
        }
    };
}
impl_common!(Point2);
impl_common!(Point3);

impl<F> Point2<F> {
    pub const fn new(x: f64, y: f64) -> Self {
        Self {
            x,
            y,
            frame: PhantomData,
        }
    }
    fn inner(&self) -> na::Point2<f64> {
        na::Point2::new(self.x, self.y)
    }
    fn from_inner(p: na::Point2<f64>) -> Self {
        Self::new(p.x, p.y)
    }
    /// Distance from the frame's origin.
    pub fn norm(&self) -> f64 {
        self.x.hypot(self.y)
    }
    /// Distance to another point of the same frame.
    pub fn distance(&self, other: &Self) -> f64 {
        (self.x - other.x).hypot(self.y - other.y)
    }
    /// The direction of the point seen from the origin.
    pub fn angle(&self) -> f64 {
        self.y.atan2(self.x)
    }
}

impl<F> Point3<F> {
    pub const fn new(x: f64, y: f64, z: f64) -> Self {
        Self {
            x,
            y,
            z,
            frame: PhantomData,
        }
    }
    fn inner(&self) -> na::Point3<f64> {
        na::Point3::new(self.x, self.y, self.z)
    }
    fn from_inner(p: na::Point3<f64>) -> Self {
        Self::new(p.x, p.y, p.z)
    }
}

/// A rigid 2-D transform that maps points of frame `From` into frame `To`.
///
/// `Isometry2<Robot, Field>` is a robot's pose on the field: it maps a point seen by
/// the robot into field coordinates.
#[derive(Serialize, Deserialize)]
#[serde(bound = "")]
pub struct Isometry2<From, To> {
    inner: na::Isometry2<f64>,
    #[serde(skip)]
    frames: PhantomData<(From, To)>,
}

/// A rigid 3-D transform that maps points of frame `From` into frame `To`.
#[derive(Serialize, Deserialize)]
#[serde(bound = "")]
pub struct Isometry3<From, To> {
    inner: na::Isometry3<f64>,
    #[serde(skip)]
    frames: PhantomData<(From, To)>,
}

macro_rules! impl_iso_common {
    ($name:ident) => {
        impl<A, B> Clone for $name<A, B> {
            fn clone(&self) -> Self {
                *self
            }
        }
        impl<A, B> Copy for $name<A, B> {}
        impl<A, B> PartialEq for $name<A, B> {
            fn eq(&self, other: &Self) -> bool {
                self.inner == other.inner
            }
        }
        impl<A, B> fmt::Debug for $name<A, B> {
            fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
                write!(f, "{}({:?})", stringify!($name), self.inner)
            }
        }
        impl<A, B> $name<A, B> {
            /// The transform that maps `To` back into `From`.
            pub fn inverse(&self) -> $name<B, A> {
                $name {
                    inner: self.inner.inverse(),
                    frames: PhantomData,
                }
            }
        }
        impl<A, B, C> std::ops::Mul<$name<A, B>> for $name<B, C> {
            type Output = $name<A, C>;
            fn mul(self, rhs: $name<A, B>) -> $name<A, C> {
                $name {
                    inner: self.inner * rhs.inner,
                    frames: PhantomData,
                }
            }
        }
    };
}
impl_iso_common!(Isometry2);
impl_iso_common!(Isometry3);

impl<A, B> Isometry2<A, B> {
    /// A transform from a translation `(x, y)` and a rotation `theta`.
    pub fn new(x: f64, y: f64, theta: f64) -> Self {
        Self {
            inner: na::Isometry2::new(na::Vector2::new(x, y), theta),
            frames: PhantomData,
        }
    }
    pub fn x(&self) -> f64 {
        self.inner.translation.x
    }
    pub fn y(&self) -> f64 {
        self.inner.translation.y
    }
    /// The rotation in `(-π, π]`.
    pub fn theta(&self) -> f64 {
        self.inner.rotation.angle()
    }
    /// The origin of `A` expressed in `B`.
    pub fn position(&self) -> Point2<B> {
        Point2::new(self.x(), self.y())
    }
    /// Maps a point of `A` into `B`.
    pub fn transform(&self, p: Point2<A>) -> Point2<B> {
        Point2::from_inner(self.inner.transform_point(&p.inner()))
    }
}

impl Isometry2<Robot, Field> {
    /// The pose the field's point symmetry cannot tell apart: (−x, −y, θ+π).
    pub fn mirrored(&self) -> Self {
        Self::new(-self.x(), -self.y(), normalize_angle(self.theta() + PI))
    }
}

impl<A, B> Isometry3<A, B> {
    /// A transform from a translation and a rotation matrix given as nalgebra types.
    pub fn from_parts(translation: na::Vector3<f64>, rotation: na::UnitQuaternion<f64>) -> Self {
        Self {
            inner: na::Isometry3::from_parts(translation.into(), rotation),
            frames: PhantomData,
        }
    }
    /// Maps a point of `A` into `B`.
    pub fn transform(&self, p: Point3<A>) -> Point3<B> {
        Point3::from_inner(self.inner.transform_point(&p.inner()))
    }
    /// Rotates a direction of `A` into `B` (no translation).
    pub fn rotate(&self, v: [f64; 3]) -> [f64; 3] {
        let r = self.inner.rotation * na::Vector3::new(v[0], v[1], v[2]);
        [r.x, r.y, r.z]
    }
    /// The origin of `A` expressed in `B`.
    pub fn translation(&self) -> Point3<B> {
        let t = self.inner.translation.vector;
        Point3::new(t.x, t.y, t.z)
    }
}

/// A robot's pose on the field.
pub type RobotPose = Isometry2<Robot, Field>;
/// A camera's pose in the field.
pub type CameraToField = Isometry3<Camera, Field>;

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_relative_eq;

    #[test]
    fn a_robot_point_maps_into_the_field_by_the_pose() {
        let pose = RobotPose::new(1.0, 2.0, PI / 2.0);
        let p = pose.transform(Point2::<Robot>::new(1.0, 0.0));
        assert_relative_eq!(p.x, 1.0, epsilon = 1e-12);
        assert_relative_eq!(p.y, 3.0, epsilon = 1e-12);
    }

    #[test]
    fn the_inverse_pose_maps_field_points_back_into_the_robot_frame() {
        let pose = RobotPose::new(-0.5, 1.5, 0.7);
        let field = pose.transform(Point2::new(0.3, -0.2));
        let back = pose.inverse().transform(field);
        assert_relative_eq!(back.x, 0.3, epsilon = 1e-12);
        assert_relative_eq!(back.y, -0.2, epsilon = 1e-12);
    }

    #[test]
    fn the_mirrored_pose_sees_the_mirrored_point_at_the_same_place() {
        let pose = RobotPose::new(1.2, -0.4, 0.3);
        let mirrored = pose.mirrored();
        let seen = Point2::<Robot>::new(2.0, 0.5);
        let a = pose.transform(seen);
        let b = mirrored.transform(seen);
        assert_relative_eq!(a.x, -b.x, epsilon = 1e-12);
        assert_relative_eq!(a.y, -b.y, epsilon = 1e-12);
        assert_relative_eq!(mirrored.mirrored().theta(), pose.theta(), epsilon = 1e-12);
    }

    #[test]
    fn angles_wrap_into_their_ranges() {
        assert_relative_eq!(normalize_angle(3.0 * PI), PI, epsilon = 1e-12);
        assert_relative_eq!(normalize_angle(-PI / 2.0 - TAU), -PI / 2.0, epsilon = 1e-12);
        assert!(wrap_two_pi(-1e-18) < TAU);
        assert_relative_eq!(wrap_two_pi(-PI / 2.0), 1.5 * PI, epsilon = 1e-12);
        assert_relative_eq!(angle_distance(0.1, TAU - 0.1), 0.2, epsilon = 1e-12);
    }
}

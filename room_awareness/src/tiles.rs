//! The cylinder of background tiles around the field and their projection into the
//! camera image.
//!
//! The paper's cylinder is built here as a regular prism: `columns` flat facets
//! around the centre spot, `rows` bands between `bottom` and `top`. A flat facet
//! projects to an exact convex polygon, so the image region of a tile is found by
//! clipping and scan conversion instead of per-pixel ray casting. With the default
//! 36 columns the facets deviate from the true cylinder by less than 0.4 % of the
//! radius. `columns` must be even: then the prism is point-symmetric, and the tile
//! a mirrored pose sees in a pixel is exactly the tile half a turn away.

use std::f64::consts::TAU;

use serde::{Deserialize, Serialize};

use crate::camera::Intrinsics;
use crate::frames::{wrap_two_pi, CameraToField, Field, Point3};
use crate::params::ParamError;

/// Index of a tile: `row * columns + column`; column 0 starts at azimuth 0 (+x).
pub type TileId = u16;

/// Geometry of the tile cylinder.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct TileParams {
    /// Distance of the facets from the centre spot, metres (beyond the carpet's
    /// corners at 6.4 m).
    pub radius: f64,
    /// Height of the lowest tile edge, metres.
    pub bottom: f64,
    /// Height of the highest tile edge, metres.
    pub top: f64,
    /// Number of bands of tiles.
    pub rows: u16,
    /// Number of tiles around the field (even).
    pub columns: u16,
    /// The hall's walls as measured at set-up: half their length along the
    /// field's x axis and half their width along y, metres from the centre
    /// spot (e.g. `[9.0, 7.0]` for an 18 m by 14 m hall). Set, the facets lie on
    /// that rectangle instead of the cylinder of `radius`, so a tile shows the
    /// same stretch of wall from anywhere on the field; unset, the cylinder.
    pub walls: Option<[f64; 2]>,
}

/// Half the carpet's length and width, metres: the hall's walls lie beyond.
const CARPET_HALF: [f64; 2] = [5.2, 3.7];

impl Default for TileParams {
    fn default() -> Self {
        Self {
            radius: 7.0,
            bottom: 0.0,
            top: 2.6,
            rows: 2,
            columns: 36,
            walls: None,
        }
    }
}

impl TileParams {
    /// Checks the parameters; every other function may assume they hold.
    pub fn validate(&self) -> Result<(), ParamError> {
        let bad = |msg: String| Err(ParamError::Invalid(format!("tiles: {msg}")));
        if !(self.radius.is_finite() && self.radius > 0.5 && self.radius < 100.0) {
            return bad(format!("radius {} must lie in (0.5, 100) m", self.radius));
        }
        if !(self.bottom.is_finite() && self.top.is_finite() && self.top > self.bottom) {
            return bad(format!("top {} must lie above bottom {}", self.top, self.bottom));
        }
        if self.rows == 0 || self.rows > 16 {
            return bad(format!("rows {} must lie in 1..=16", self.rows));
        }
        if self.columns < 4 || self.columns > 256 || self.columns % 2 != 0 {
            return bad(format!("columns {} must be even and in 4..=256", self.columns));
        }
        if let Some([hx, hy]) = self.walls {
            if !(hx.is_finite()
                && hy.is_finite()
                && hx > CARPET_HALF[0]
                && hy > CARPET_HALF[1]
                && hx < 100.0
                && hy < 100.0)
            {
                return bad(format!(
                    "walls [{hx}, {hy}] must lie beyond the carpet ([{}, {}] m) and within 100 m",
                    CARPET_HALF[0], CARPET_HALF[1]
                ));
            }
        }
        Ok(())
    }

    /// Distance from the centre spot to the facets' surface at `azimuth`: the
    /// cylinder's radius, or the walls' rectangle.
    pub fn distance_at(&self, azimuth: f64) -> f64 {
        match self.walls {
            None => self.radius,
            Some([hx, hy]) => {
                let (c, s) = (azimuth.cos().abs(), azimuth.sin().abs());
                let along_x = if c > 1e-12 { hx / c } else { f64::INFINITY };
                let along_y = if s > 1e-12 { hy / s } else { f64::INFINITY };
                along_x.min(along_y)
            }
        }
    }

    /// The point of the facets' surface at `azimuth`, on the ground plane.
    pub fn surface_point(&self, azimuth: f64) -> [f64; 2] {
        let r = self.distance_at(azimuth);
        [r * azimuth.cos(), r * azimuth.sin()]
    }

    /// The azimuth (seen from the centre spot) at which the horizontal ray from
    /// `origin` with `heading` meets the facets' surface: the cylinder's
    /// (`crate::camera::cylinder_azimuth`) or the walls'. An origin outside the
    /// surface (or a ray that misses it) gives the heading itself.
    pub fn azimuth_of_ray(&self, origin: crate::frames::Point2<Field>, heading: f64) -> f64 {
        let Some([hx, hy]) = self.walls else {
            return crate::camera::cylinder_azimuth(origin, heading, self.radius);
        };
        if origin.x.abs() >= hx || origin.y.abs() >= hy {
            return crate::frames::normalize_angle(heading);
        }
        let (dx, dy) = (heading.cos(), heading.sin());
        // Inside the rectangle the ray leaves it through the nearer of the
        // wall it heads for along x and the one along y.
        let tx = if dx.abs() > 1e-12 {
            (hx.copysign(dx) - origin.x) / dx
        } else {
            f64::INFINITY
        };
        let ty = if dy.abs() > 1e-12 {
            (hy.copysign(dy) - origin.y) / dy
        } else {
            f64::INFINITY
        };
        let t = tx.min(ty);
        (origin.y + t * dy).atan2(origin.x + t * dx)
    }

    /// Number of tiles.
    pub fn count(&self) -> usize {
        usize::from(self.rows) * usize::from(self.columns)
    }

    /// Angular width of a column, radians.
    pub fn column_width(&self) -> f64 {
        TAU / f64::from(self.columns)
    }

    pub fn id(&self, row: u16, column: u16) -> TileId {
        row * self.columns + column
    }

    pub fn row_of(&self, id: TileId) -> u16 {
        id / self.columns
    }

    pub fn column_of(&self, id: TileId) -> u16 {
        id % self.columns
    }

    /// The tile `shift` columns further counter-clockwise, same row.
    pub fn shifted(&self, id: TileId, shift: i32) -> TileId {
        let c = i32::from(self.columns);
        let col = (i32::from(self.column_of(id)) + shift).rem_euclid(c);
        self.id(self.row_of(id), col as u16)
    }

    /// The tile the point-mirrored pose sees where this pose sees `id`.
    pub fn mirrored(&self, id: TileId) -> TileId {
        self.shifted(id, i32::from(self.columns / 2))
    }

    /// The column whose span contains the azimuth.
    pub fn column_at(&self, azimuth: f64) -> u16 {
        let c = (wrap_two_pi(azimuth) / self.column_width()) as u16;
        c.min(self.columns - 1)
    }

    /// Azimuth of the middle of a column.
    pub fn column_centre(&self, column: u16) -> f64 {
        (f64::from(column) + 0.5) * self.column_width()
    }

    /// Height of the lower edge of a row.
    pub fn row_bottom(&self, row: u16) -> f64 {
        self.bottom + (self.top - self.bottom) * f64::from(row) / f64::from(self.rows)
    }

    /// Corners of a facet: lower edge from the column's start to its end, then the
    /// upper edge back.
    pub fn corners(&self, id: TileId) -> [Point3<Field>; 4] {
        let col = self.column_of(id);
        let row = self.row_of(id);
        let a0 = f64::from(col) * self.column_width();
        let a1 = a0 + self.column_width();
        let h0 = self.row_bottom(row);
        let h1 = self.row_bottom(row + 1);
        let (p0, p1) = (self.surface_point(a0), self.surface_point(a1));
        [
            Point3::new(p0[0], p0[1], h0),
            Point3::new(p1[0], p1[1], h0),
            Point3::new(p1[0], p1[1], h1),
            Point3::new(p0[0], p0[1], h1),
        ]
    }
}

/// Capacity of a clipped polygon (a quad clipped by five planes has at most nine
/// vertices).
const POLY_CAP: usize = 12;

/// A small convex polygon in pixel coordinates, stored inline.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Polygon {
    points: [[f64; 2]; POLY_CAP],
    len: usize,
}

impl Default for Polygon {
    fn default() -> Self {
        Self {
            points: [[0.0; 2]; POLY_CAP],
            len: 0,
        }
    }
}

impl Polygon {
    pub fn from_points(points: &[[f64; 2]]) -> Self {
        let mut p = Self::default();
        for &q in points.iter().take(POLY_CAP) {
            p.push(q);
        }
        p
    }
    fn push(&mut self, p: [f64; 2]) {
        if self.len < POLY_CAP {
            self.points[self.len] = p;
            self.len += 1;
        }
    }
    pub fn points(&self) -> &[[f64; 2]] {
        &self.points[..self.len]
    }
    pub fn is_empty(&self) -> bool {
        self.len < 3
    }
    /// Area by the shoelace formula.
    pub fn area(&self) -> f64 {
        let p = self.points();
        let n = p.len();
        if n < 3 {
            return 0.0;
        }
        let mut a = 0.0;
        for i in 0..n {
            let j = (i + 1) % n;
            a += p[i][0] * p[j][1] - p[j][0] * p[i][1];
        }
        (a / 2.0).abs()
    }
    /// Clips against the half plane `axis-coordinate >= bound` (`keep_above`) or
    /// `<= bound`.
    fn clip(&self, axis: usize, bound: f64, keep_above: bool) -> Self {
        let mut out = Self::default();
        let p = self.points();
        let inside = |q: &[f64; 2]| {
            if keep_above {
                q[axis] >= bound
            } else {
                q[axis] <= bound
            }
        };
        for i in 0..p.len() {
            let a = p[i];
            let b = p[(i + 1) % p.len()];
            let (ia, ib) = (inside(&a), inside(&b));
            if ia {
                out.push(a);
            }
            if ia != ib {
                let t = (bound - a[axis]) / (b[axis] - a[axis]);
                out.push([a[0] + t * (b[0] - a[0]), a[1] + t * (b[1] - a[1])]);
            }
        }
        out
    }
    /// The part inside `[0, width] x [0, height]`.
    pub fn clip_to_rect(&self, x0: f64, y0: f64, x1: f64, y1: f64) -> Self {
        self.clip(0, x0, true)
            .clip(0, x1, false)
            .clip(1, y0, true)
            .clip(1, y1, false)
    }
    /// The horizontal extent `[x_min, x_max]` of the polygon at height `y`.
    pub fn span_at(&self, y: f64) -> Option<(f64, f64)> {
        let p = self.points();
        let n = p.len();
        let mut lo = f64::INFINITY;
        let mut hi = f64::NEG_INFINITY;
        for i in 0..n {
            let a = p[i];
            let b = p[(i + 1) % n];
            let (ymin, ymax) = if a[1] < b[1] { (a[1], b[1]) } else { (b[1], a[1]) };
            if y < ymin || y > ymax || ymax - ymin < 1e-12 {
                continue;
            }
            let x = a[0] + (y - a[1]) * (b[0] - a[0]) / (b[1] - a[1]);
            lo = lo.min(x);
            hi = hi.max(x);
        }
        (lo <= hi).then_some((lo, hi))
    }
    /// Vertical extent.
    pub fn y_range(&self) -> (f64, f64) {
        self.points()
            .iter()
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), p| {
                (lo.min(p[1]), hi.max(p[1]))
            })
    }
}

/// A tile as one camera image sees it.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TileView {
    pub id: TileId,
    /// The tile's region in the image (clipped to the image), pixel coordinates
    /// with (0, 0) the top-left corner of the top-left pixel.
    pub polygon: Polygon,
    /// Share of the tile's projected area that lies inside the image.
    pub in_image_share: f64,
    /// Angle between the viewing ray to the tile's centre and the facet's normal,
    /// radians (0: seen head-on).
    pub view_angle: f64,
}

/// Nearest distance in front of the camera that is kept when clipping, metres.
const NEAR: f64 = 0.05;

/// Projects every tile that the camera sees, appending to `out` (cleared first).
pub fn project_tiles(
    tiles: &TileParams,
    intrinsics: &Intrinsics,
    camera: &CameraToField,
    out: &mut Vec<TileView>,
) {
    out.clear();
    let to_camera = camera.inverse();
    let origin = camera.translation();
    let w = f64::from(intrinsics.width);
    let h = f64::from(intrinsics.height);
    for id in 0..tiles.count() as TileId {
        let corners = tiles.corners(id);
        let cam: [[f64; 3]; 4] = corners.map(|c| {
            let p = to_camera.transform(c);
            [p.x, p.y, p.z]
        });
        if cam.iter().all(|p| p[0] < NEAR) {
            continue;
        }
        // Clip the quad against the near plane in 3-D, then project.
        let mut projected = Polygon::default();
        for i in 0..4 {
            let a = cam[i];
            let b = cam[(i + 1) % 4];
            let (ia, ib) = (a[0] >= NEAR, b[0] >= NEAR);
            if ia {
                if let Some(px) = intrinsics.project(a) {
                    projected.push(px);
                }
            }
            if ia != ib {
                let t = (NEAR - a[0]) / (b[0] - a[0]);
                let q = [NEAR, a[1] + t * (b[1] - a[1]), a[2] + t * (b[2] - a[2])];
                if let Some(px) = intrinsics.project(q) {
                    projected.push(px);
                }
            }
        }
        let full_area = projected.area();
        if full_area < 1e-9 {
            continue;
        }
        let clipped = projected.clip_to_rect(0.0, 0.0, w, h);
        let in_area = clipped.area();
        if clipped.is_empty() || in_area < 1e-9 {
            continue;
        }
        // The facet's inward normal: its lower edge turned a quarter to the left
        // (the corners run counter-clockwise seen from above).
        let (ex, ey) = (corners[1].x - corners[0].x, corners[1].y - corners[0].y);
        let edge = ex.hypot(ey).max(1e-12);
        let normal = [-ey / edge, ex / edge, 0.0];
        let mid_h = (corners[0].z + corners[2].z) / 2.0;
        let [cx, cy] = tiles.surface_point(tiles.column_centre(tiles.column_of(id)));
        let centre = [cx - origin.x, cy - origin.y, mid_h - origin.z];
        let len = (centre[0].powi(2) + centre[1].powi(2) + centre[2].powi(2)).sqrt();
        let cos = -(centre[0] * normal[0] + centre[1] * normal[1]) / len.max(1e-12);
        out.push(TileView {
            id,
            polygon: clipped,
            in_image_share: (in_area / full_area).min(1.0),
            view_angle: cos.clamp(-1.0, 1.0).acos(),
        });
    }
}

/// Calls `f(v, first_pair, end_pair)` for every sampled image row `v` that crosses
/// the polygon, with the half-open range of YUYV pixel pairs whose centre lies
/// inside. Rows are sampled on the global grid `v % stride == 0`, so tiles never
/// share a sample.
pub fn for_each_row_span(
    polygon: &Polygon,
    width: u32,
    height: u32,
    stride: u32,
    mut f: impl FnMut(u32, u32, u32),
) {
    if polygon.is_empty() {
        return;
    }
    let stride = stride.max(1);
    let pairs = width / 2;
    let (y0, y1) = polygon.y_range();
    let first = ((y0 - 0.5).ceil().max(0.0)) as u32;
    let first = first.div_ceil(stride) * stride;
    let last = ((y1 - 0.5).floor().min(f64::from(height) - 1.0)).max(-1.0);
    if last < 0.0 {
        return;
    }
    let last = last as u32;
    let mut v = first;
    while v <= last {
        if let Some((lo, hi)) = polygon.span_at(f64::from(v) + 0.5) {
            // A pair k has its centre at x = 2k + 1.
            let k0 = ((lo - 1.0) / 2.0).ceil().max(0.0) as u32;
            let k1 = (((hi - 1.0) / 2.0).ceil().max(0.0) as u32).min(pairs);
            if k1 > k0 {
                f(v, k0, k1);
            }
        }
        v += stride;
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::camera::{camera_pose_at_height, CameraParams, HeadAngles, TorsoTilt};
    use crate::frames::RobotPose;
    use approx::assert_relative_eq;

    fn views(pose: RobotPose) -> Vec<TileView> {
        views_in(&TileParams::default(), pose)
    }

    fn views_in(tiles: &TileParams, pose: RobotPose) -> Vec<TileView> {
        let intr = Intrinsics::from_params(&CameraParams::default());
        let cam = camera_pose_at_height(&pose, HeadAngles::default(), TorsoTilt::default(), 0.5, 0.0);
        let mut out = Vec::new();
        project_tiles(tiles, &intr, &cam, &mut out);
        out
    }

    #[test]
    fn the_default_tile_parameters_are_valid_and_odd_columns_are_refused() {
        assert!(TileParams::default().validate().is_ok());
        let odd = TileParams {
            columns: 35,
            ..TileParams::default()
        };
        assert!(odd.validate().is_err());
    }

    #[test]
    fn mirroring_a_tile_twice_gives_the_tile_back() {
        let t = TileParams::default();
        for id in 0..t.count() as TileId {
            assert_eq!(t.mirrored(t.mirrored(id)), id);
            assert_ne!(t.mirrored(id), id);
            assert_eq!(t.row_of(t.mirrored(id)), t.row_of(id));
        }
    }

    #[test]
    fn a_camera_at_the_centre_looking_along_x_sees_the_tiles_around_azimuth_zero() {
        let v = views(RobotPose::new(0.0, 0.0, 0.0));
        let t = TileParams::default();
        assert!(!v.is_empty());
        for tv in &v {
            let c = t.column_of(tv.id);
            assert!(c <= 3 || c >= t.columns - 3, "column {c} is not in view");
            assert!(tv.view_angle < 0.6);
        }
        let sum: f64 = v.iter().map(|t| t.polygon.area()).sum();
        // The rows cover the image band from the bottom edge of the lower row up.
        assert!(sum > 0.3 * 640.0 * 480.0 && sum <= 640.0 * 480.0 + 1.0);
    }

    #[test]
    fn the_mirrored_pose_sees_the_mirrored_tiles_in_the_same_image_regions() {
        for t in [TileParams::default(), hall()] {
            for pose in [RobotPose::new(1.3, 1.2, -2.3), RobotPose::new(-3.9, 2.8, 0.7)] {
                let a = views_in(&t, pose);
                let b = views_in(&t, pose.mirrored());
                assert!(!a.is_empty());
                assert_eq!(a.len(), b.len());
                for va in &a {
                    let vb = b
                        .iter()
                        .find(|v| v.id == t.mirrored(va.id))
                        .expect("mirrored tile is seen");
                    assert_relative_eq!(va.polygon.area(), vb.polygon.area(), epsilon = 1e-6);
                    assert_relative_eq!(va.view_angle, vb.view_angle, epsilon = 1e-9);
                }
            }
        }
    }

    fn hall() -> TileParams {
        TileParams {
            walls: Some([9.0, 7.0]),
            ..TileParams::default()
        }
    }

    #[test]
    fn walls_are_refused_inside_the_carpet_and_accepted_beyond_it() {
        assert!(hall().validate().is_ok());
        for walls in [[5.0, 7.0], [9.0, 3.5], [f64::NAN, 7.0], [9.0, 200.0]] {
            let t = TileParams {
                walls: Some(walls),
                ..TileParams::default()
            };
            let e = t.validate().expect_err("refused").to_string();
            assert!(e.contains("walls"), "{e}");
        }
    }

    #[test]
    fn a_facet_on_the_walls_lies_on_the_rectangle_the_hall_was_measured_as() {
        let t = hall();
        for id in 0..t.count() as TileId {
            for c in t.corners(id) {
                let on_end = (c.x.abs() - 9.0).abs() < 1e-9 && c.y.abs() <= 7.0 + 1e-9;
                let on_side = (c.y.abs() - 7.0).abs() < 1e-9 && c.x.abs() <= 9.0 + 1e-9;
                assert!(on_end || on_side, "tile {id}: corner {c:?} off the walls");
            }
        }
        // Without walls, the cylinder.
        let c = TileParams::default().corners(0)[0];
        assert_relative_eq!(c.x.hypot(c.y), 7.0, epsilon = 1e-9);
    }

    proptest::proptest! {
        #[test]
        fn a_ray_from_the_carpet_meets_the_walls_ahead_of_it_and_its_mirror_half_a_turn_away(
            x in -5.2f64..5.2, y in -3.7f64..3.7, heading in -3.2f64..3.2,
        ) {
            let t = hall();
            let origin = crate::frames::Point2::new(x, y);
            let az = t.azimuth_of_ray(origin, heading);
            let [px, py] = t.surface_point(az);
            // The point on the walls at that azimuth lies on the ray, ahead.
            let (dx, dy) = (px - x, py - y);
            let along = dx * heading.cos() + dy * heading.sin();
            let across = -dx * heading.sin() + dy * heading.cos();
            proptest::prop_assert!(along > 0.0, "behind: {along}");
            proptest::prop_assert!(across.abs() < 1e-6, "off the ray by {across} m");
            let mirrored = t.azimuth_of_ray(crate::frames::Point2::new(-x, -y), heading + std::f64::consts::PI);
            proptest::prop_assert!(
                crate::frames::normalize_angle(mirrored - az - std::f64::consts::PI).abs() < 1e-9
            );
        }
    }

    #[test]
    fn row_spans_cover_each_pixel_pair_of_a_rectangle_once() {
        let poly = Polygon::from_points(&[[10.0, 5.0], [30.0, 5.0], [30.0, 15.0], [10.0, 15.0]]);
        let mut pairs = 0;
        let mut rows = Vec::new();
        for_each_row_span(&poly, 64, 32, 1, |v, k0, k1| {
            rows.push(v);
            assert_eq!((k0, k1), (5, 15));
            pairs += k1 - k0;
        });
        assert_eq!(rows, (5..15).collect::<Vec<_>>());
        assert_eq!(pairs, 100);
        let mut strided = 0;
        for_each_row_span(&poly, 64, 32, 4, |v, _, _| {
            assert_eq!(v % 4, 0);
            strided += 1;
        });
        assert_eq!(strided, 2);
    }

    #[test]
    fn polygon_clipping_keeps_the_part_inside_the_rectangle() {
        let poly = Polygon::from_points(&[[-10.0, -10.0], [10.0, -10.0], [10.0, 10.0], [-10.0, 10.0]]);
        let c = poly.clip_to_rect(0.0, 0.0, 100.0, 100.0);
        assert_relative_eq!(c.area(), 100.0, epsilon = 1e-9);
        assert_relative_eq!(poly.area(), 400.0, epsilon = 1e-9);
    }
}

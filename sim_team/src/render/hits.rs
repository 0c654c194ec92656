//! Ray hits of cylinders and spheres.

/// Nearest hit of a ray with an upright cylinder standing on the floor.
pub(super) fn cylinder_hit(
    o: [f64; 3],
    d: [f64; 3],
    cx: f64,
    cy: f64,
    radius: f64,
    height: f64,
) -> Option<f64> {
    let (ox, oy) = (o[0] - cx, o[1] - cy);
    let a = d[0] * d[0] + d[1] * d[1];
    if a < 1e-12 {
        return None;
    }
    let b = ox * d[0] + oy * d[1];
    let c = ox * ox + oy * oy - radius * radius;
    let disc = b * b - a * c;
    if disc < 0.0 {
        return None;
    }
    let t = (-b - disc.sqrt()) / a;
    if t <= 1e-6 {
        return None;
    }
    let z = o[2] + t * d[2];
    (0.0..=height).contains(&z).then_some(t)
}

pub(super) fn sphere_hit(o: [f64; 3], d: [f64; 3], c: [f64; 3], r: f64) -> Option<f64> {
    let oc = [o[0] - c[0], o[1] - c[1], o[2] - c[2]];
    let a = d[0] * d[0] + d[1] * d[1] + d[2] * d[2];
    let b = oc[0] * d[0] + oc[1] * d[1] + oc[2] * d[2];
    let cc = oc[0] * oc[0] + oc[1] * oc[1] + oc[2] * oc[2] - r * r;
    let disc = b * b - a * cc;
    if disc < 0.0 {
        return None;
    }
    let t = (-b - disc.sqrt()) / a;
    (t > 1e-6).then_some(t)
}

//! Small geometry for behaviours, the same formulas in the same order as the Python SDK's
//! `shoal.agents.navigation` (so both give the same doubles): body/world frames, depth from
//! pressure, range from a received level.
//!
//! The body frame is x forward, y left, z up; `world = Rz(heading) · Ry(-pitch) · body` with
//! heading (yaw) CCW from east and pitch nose-up positive; the compass reads degrees clockwise
//! from north, so `heading = radians(90 - bearing)`.

pub type Vec3 = [f64; 3];

/// Sea pressure per metre of depth near the surface (TEOS-10: 100.58 dbar at 100 m, lat 0).
pub const DBAR_PER_METRE: f64 = 1.0058;

/// Python's `math.radians` (`x * (pi / 180)`).
pub fn radians(deg: f64) -> f64 {
    deg * (std::f64::consts::PI / 180.0)
}

/// Yaw in radians, CCW from east, from a compass bearing (degrees clockwise from north).
pub fn heading_from_compass(bearing_deg: f64) -> f64 {
    radians(90.0 - bearing_deg)
}

/// Depth below the surface in metres from sea pressure in dbar.
pub fn depth_from_pressure(pressure_dbar: f64) -> f64 {
    pressure_dbar / DBAR_PER_METRE
}

/// Rotate a body-frame vector into the world frame.
pub fn body_to_world(v: Vec3, heading: f64, pitch: f64) -> Vec3 {
    let [x, y, z] = v;
    let (cp, sp) = (pitch.cos(), pitch.sin());
    let (x1, z1) = (cp * x - sp * z, sp * x + cp * z);
    let (ch, sh) = (heading.cos(), heading.sin());
    [ch * x1 - sh * y, sh * x1 + ch * y, z1]
}

/// Rotate a world-frame vector into the body frame (the inverse of [`body_to_world`]).
pub fn world_to_body(v: Vec3, heading: f64, pitch: f64) -> Vec3 {
    let [x, y, z] = v;
    let (ch, sh) = (heading.cos(), heading.sin());
    let (x1, y1) = (ch * x + sh * y, -sh * x + ch * y);
    let (cp, sp) = (pitch.cos(), pitch.sin());
    [cp * x1 + sp * z, y1, -sp * x1 + cp * z]
}

pub fn norm(v: Vec3) -> f64 {
    (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt()
}

/// `v` scaled to length 1 (the zero vector stays zero).
pub fn unit(v: Vec3) -> Vec3 {
    let n = norm(v);
    if n == 0.0 {
        return [0.0; 3];
    }
    [v[0] / n, v[1] / n, v[2] / n]
}

pub fn scale(v: Vec3, k: f64) -> Vec3 {
    [v[0] * k, v[1] * k, v[2] * k]
}

pub fn dot(a: Vec3, b: Vec3) -> f64 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}

pub fn cross(a: Vec3, b: Vec3) -> Vec3 {
    [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]]
}

/// The part of `v` orthogonal to the unit vector `d`.
pub fn reject(v: Vec3, d: Vec3) -> Vec3 {
    let k = dot(v, d);
    [v[0] - k * d[0], v[1] - k * d[1], v[2] - k * d[2]]
}

/// Python's float `%`: the result takes the divisor's sign.
pub fn py_mod(a: f64, b: f64) -> f64 {
    let m = a % b;
    if m != 0.0 && ((b < 0.0) != (m < 0.0)) {
        m + b
    } else {
        m
    }
}

/// Distance in metres at which an emitter of `source_level` is received at `level_db`.
///
/// Inverts `L = SL - spreading·log10(d) - absorption·d/1000` (docs/sensors.md) by fixed-point
/// iteration, as the Python SDK does; levels at or above the source level read as 1 m.
pub fn range_from_level(level_db: f64, source_level: f64, spreading: f64, absorption: f64) -> f64 {
    let loss = source_level - level_db;
    if loss <= 0.0 {
        return 1.0;
    }
    let mut d = 10f64.powf(loss / spreading);
    for _ in 0..30 {
        let previous = d;
        d = 10f64.powf((loss - absorption * d / 1000.0) / spreading);
        if (d - previous).abs() <= 1e-9 * d {
            break;
        }
    }
    d.max(1.0)
}

//! The paper's Supporter (DISCOVERY §3): keep a specified range from the Explorer.
//!
//! The same rules, parameters and arithmetic as the Python Supporter
//! (`agents/python/supporter.py`), so that both give the same actions for the same readings:
//!
//! - (i) farther than `range + tolerance`: thrust along the sensed direction of the Explorer;
//! - (ii) closer than `range - tolerance`: thrust away from it;
//! - within: hold, or with `variant = "sphere"` (rule iii, "sphere tracing") move along a
//!   tangent that wanders at random (numpy-identical stream seeded by `seed` and the agent id);
//! - signal lost: follow the last sensed direction (kept in the world frame), with
//!   `extra_thrust_level` instead of `thrust` when `extra_thrust = true`; nothing sensed yet: hold.
//!
//! It keeps `min_altitude` off the seabed (beam `sonar_down`) and stays below `min_depth`.
//! The distance comes from the signal strength (`source_level`, `spreading`, `absorption`),
//! smoothed by an exponential moving average of weight `smoothing`.
//!
//! Parameters (defaults): `range` [10.0], `tolerance` [1.0], `variant` ["basic" | "sphere"],
//! `extra_thrust` [false], `thrust` [0.6], `extra_thrust_level` [1.0], `target` [-1: the
//! strongest emitter, else an id], `source_level` [170.0], `spreading` [20.0], `absorption`
//! [1.0], `smoothing` [0.3], `wander` [0.05 rad per tick], `min_altitude` [1.5], `min_depth`
//! [0.5], `sonar_down` [2], `seed` [0].

use crate::behaviour::{Action, AgentInfo, Behaviour, EvalValues, Params, Reading};
use crate::frames::*;
use crate::rng::{Generator, Key};

pub const VARIANTS: &[&str] = &["basic", "sphere"];

#[derive(Debug, Clone)]
pub struct Supporter {
    range: f64,
    tolerance: f64,
    sphere: bool,
    extra_thrust: bool,
    thrust: f64,
    extra_level: f64,
    target: i64,
    source_level: f64,
    spreading: f64,
    absorption: f64,
    smoothing: f64,
    wander: f64,
    min_altitude: f64,
    min_depth: f64,
    sonar_down: i64,
    rng: Generator,
    heading: f64,
    pitch: f64,
    last_dir_world: Option<Vec3>,
    estimate: Option<f64>,
    tangent_world: Vec3,
    state: &'static str,
}

impl Default for Supporter {
    fn default() -> Self {
        Supporter {
            range: 10.0, tolerance: 1.0, sphere: false, extra_thrust: false, thrust: 0.6,
            extra_level: 1.0, target: -1, source_level: 170.0, spreading: 20.0, absorption: 1.0,
            smoothing: 0.3, wander: 0.05, min_altitude: 1.5, min_depth: 0.5, sonar_down: 2,
            rng: Generator::stream(0, &[]), heading: 0.0, pitch: 0.0, last_dir_world: None,
            estimate: None, tangent_world: [0.0; 3], state: "searching",
        }
    }
}

impl Behaviour for Supporter {
    fn setup(&mut self, info: &AgentInfo) -> Result<(), String> {
        let p = &info.params;
        self.range = p.f64_or("range", 10.0)?;
        self.tolerance = p.f64_or("tolerance", 1.0)?;
        let variant = p.str_or("variant", "basic")?;
        if !VARIANTS.contains(&variant.as_str()) {
            return Err(format!(
                "params.variant: expected one of {}, got {variant:?}",
                VARIANTS.join(", ")
            ));
        }
        self.sphere = variant == "sphere";
        self.extra_thrust = p.bool_or("extra_thrust", false)?;
        self.thrust = p.f64_or("thrust", 0.6)?;
        self.extra_level = p.f64_or("extra_thrust_level", 1.0)?;
        self.target = p.i64_or("target", -1)?;
        self.source_level = p.f64_or("source_level", 170.0)?;
        self.spreading = p.f64_or("spreading", 20.0)?;
        self.absorption = p.f64_or("absorption", 1.0)?;
        self.smoothing = p.f64_or("smoothing", 0.3)?;
        self.wander = p.f64_or("wander", 0.05)?;
        self.min_altitude = p.f64_or("min_altitude", 1.5)?;
        self.min_depth = p.f64_or("min_depth", 0.5)?;
        self.sonar_down = p.i64_or("sonar_down", 2)?;
        for (name, value) in [("range", self.range), ("thrust", self.thrust),
                              ("extra_level", self.extra_level), ("smoothing", self.smoothing),
                              ("spreading", self.spreading)] {
            if !(value > 0.0) {
                return Err(format!("params.{name}: expected a positive number"));
            }
        }
        let seed = p.i64_or("seed", 0)?;
        if seed < 0 {
            return Err(format!("params.seed: expected a non-negative integer, got {seed}"));
        }
        self.rng = Generator::stream(seed as u64, &[Key::Name("supporter"), Key::Int(info.id as u64)]);
        self.heading = info.heading;
        self.pitch = 0.0;
        self.last_dir_world = None;
        self.estimate = None;
        self.tangent_world = unit(self.rng.normal3(0.0, 1.0));
        self.state = "searching";
        Ok(())
    }

    fn act(&mut self, reading: &Reading) -> Action {
        let s = &reading.sensors;
        if let Some(bearing) = s.compass.flatten() {
            self.heading = heading_from_compass(bearing);
        }
        self.pitch = radians(s.compass_pitch.flatten().unwrap_or(0.0));
        let thrust = if let Some((direction, level)) = self.sense_explorer(reading) {
            let direction = unit(direction);
            self.last_dir_world = Some(body_to_world(direction, self.heading, self.pitch));
            let distance = self.estimate_range(level);
            self.rule(direction, distance)
        } else if let Some(last) = self.last_dir_world {
            self.state = "lost";
            let direction = world_to_body(last, self.heading, self.pitch);
            scale(direction, if self.extra_thrust { self.extra_level } else { self.thrust })
        } else {
            self.state = "searching";
            [0.0; 3]
        };
        Action::thrust(self.keep_clear(reading, thrust))
    }

    fn evaluate(&mut self) -> Option<EvalValues> {
        let mut values =
            EvalValues::from_iter([("state", self.state.into()), ("range", self.range.into())]);
        values.insert_some("range_estimate", self.estimate);
        Some(values)
    }
}

impl Supporter {
    /// The Explorer's body-frame direction and its level in dB, or None if not sensed.
    fn sense_explorer(&self, reading: &Reading) -> Option<(Vec3, f64)> {
        let s = &reading.sensors;
        let ids = s.signal_id.as_deref().filter(|ids| !ids.is_empty())?;
        let strengths = s.signal_strength.as_deref()?;
        let k = if self.target >= 0 {
            ids.iter().position(|&i| i == self.target)?
        } else {
            // the first of the strongest, as Python's max(range(n), key=...)
            let mut best = 0;
            for k in 1..ids.len() {
                if strengths[k] > strengths[best] {
                    best = k;
                }
            }
            best
        };
        Some((s.signal_dir.as_deref()?[k], strengths[k]))
    }

    fn estimate_range(&mut self, level_db: f64) -> f64 {
        let d = range_from_level(level_db, self.source_level, self.spreading, self.absorption);
        let estimate = match self.estimate {
            None => d,
            Some(e) => e + self.smoothing * (d - e),
        };
        self.estimate = Some(estimate);
        estimate
    }

    /// Rules (i)-(iii) for a unit body-frame `direction` at an estimated `distance`.
    fn rule(&mut self, direction: Vec3, distance: f64) -> Vec3 {
        let error = distance - self.range;
        if error > self.tolerance {
            self.state = "approach";
            return scale(direction, self.thrust);
        }
        if error < -self.tolerance {
            self.state = "retreat";
            return scale(direction, -self.thrust);
        }
        if self.sphere {
            self.state = "orbit";
            return scale(self.orbit_direction(direction), self.thrust);
        }
        self.state = "hold";
        [0.0; 3]
    }

    /// A unit body-frame vector orthogonal to `direction` (the wandering tangent).
    fn orbit_direction(&mut self, direction: Vec3) -> Vec3 {
        let jitter = self.rng.normal3(0.0, self.wander);
        let t = self.tangent_world;
        self.tangent_world = unit([t[0] + jitter[0], t[1] + jitter[1], t[2] + jitter[2]]);
        let small = |v: Vec3| v.iter().fold(0.0f64, |m, x| m.max(x.abs())) < 1e-9;
        let mut tangent = reject(world_to_body(self.tangent_world, self.heading, self.pitch), direction);
        if small(tangent) {
            tangent = cross(direction, [0.0, 0.0, 1.0]);
            if small(tangent) {
                tangent = cross(direction, [0.0, 1.0, 0.0]);
            }
        }
        unit(tangent)
    }

    /// Add upward thrust near the seabed and downward thrust at the surface.
    fn keep_clear(&self, reading: &Reading, thrust: Vec3) -> Vec3 {
        let [tx, ty, mut tz] = thrust;
        let sonar = reading.sonar();
        let down = self.sonar_down;
        if down >= 0 && (down as usize) < sonar.len() && sonar[down as usize] < self.min_altitude {
            tz = tz.max(self.thrust);
        }
        if let Some(pressure) = reading.sensors.pressure.flatten() {
            if depth_from_pressure(pressure) < self.min_depth {
                tz = tz.min(-self.thrust);
            }
        }
        [tx, ty, tz]
    }
}

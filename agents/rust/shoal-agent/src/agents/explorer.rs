//! The paper's Explorer (DISCOVERY §3): seek the shallowest point of the local terrain, emitting.
//!
//! The same states, parameters and arithmetic as the Python Explorer
//! (`agents/python/explorer.py`): depth from pressure, heading and pitch from the compass, and
//! two sonar beams in the vertical plane of the heading (`sonar_down`, `sonar_ahead_down`) give
//! two seabed points; their slope along the heading (smoothed, weight `smoothing`) drives:
//!
//! - **climb**: the seabed rises ahead (slope > `slope_threshold`): cruise forward (`thrust`);
//! - **turn**: otherwise turn with the fins (`turn`) at `turn_thrust` until it rises again;
//! - **summit**: a full turn found no rising direction: hold for `rest` s, then scan again.
//!
//! Vertically it holds `altitude` above the seabed (PD control on depth, `kp`, `kd`), never
//! shallower than `min_depth`; with no echo below it sinks slowly. `sonar_ahead` closer than
//! `obstacle` forces a turn. It keeps its emitter on (`emit`).
//!
//! Parameters (defaults): `altitude` [3.0], `thrust` [0.7], `turn_thrust` [0.3], `turn` [0.8],
//! `slope_threshold` [0.02], `smoothing` [0.3], `rest` [5.0], `min_depth` [1.0], `kp` [0.5],
//! `kd` [2.0], `obstacle` [3.0], `sonar_max_range` [50.0], `sonar_down` [2],
//! `sonar_ahead_down` [1], `sonar_ahead` [0], `beam_elevations` [[0, -45, -90, 0, 0] degrees],
//! `emit` [true].

use rmpv::Value;

use crate::behaviour::{Action, AgentInfo, Behaviour, EvalValues, Params, Reading};
use crate::frames::{depth_from_pressure, py_mod, radians};

pub const DEFAULT_ELEVATIONS: [f64; 5] = [0.0, -45.0, -90.0, 0.0, 0.0];

#[derive(Debug, Clone, Default)]
pub struct Explorer {
    altitude: f64,
    thrust: f64,
    turn_thrust: f64,
    turn: f64,
    slope_threshold: f64,
    smoothing: f64,
    rest: f64,
    min_depth: f64,
    kp: f64,
    kd: f64,
    obstacle: f64,
    max_range: f64,
    beam_down: i64,
    beam_ahead_down: i64,
    beam_ahead: i64,
    elevations: Vec<f64>,
    emit: bool,
    dt: f64,
    state: &'static str,
    slope: Option<f64>,
    depth: Option<f64>,
    seabed_z: Option<f64>,
    turned: f64,
    last_bearing: Option<f64>,
    rest_until: f64,
}

fn elevations(value: Option<&Value>) -> Result<Vec<f64>, String> {
    let Some(value) = value else {
        return Ok(DEFAULT_ELEVATIONS.iter().map(|d| radians(*d)).collect());
    };
    let bad = || "params.beam_elevations: expected a list of degrees per beam".to_string();
    let list = value.as_array().ok_or_else(bad)?;
    list.iter().map(|x| x.as_f64().map(radians).ok_or_else(bad)).collect()
}

fn beam(sonar: &[f64], index: i64) -> Option<f64> {
    usize::try_from(index).ok().and_then(|i| sonar.get(i).copied())
}

impl Behaviour for Explorer {
    fn setup(&mut self, info: &AgentInfo) -> Result<(), String> {
        let p = &info.params;
        self.altitude = p.f64_or("altitude", 3.0)?;
        self.thrust = p.f64_or("thrust", 0.7)?;
        self.turn_thrust = p.f64_or("turn_thrust", 0.3)?;
        self.turn = p.f64_or("turn", 0.8)?;
        self.slope_threshold = p.f64_or("slope_threshold", 0.02)?;
        self.smoothing = p.f64_or("smoothing", 0.3)?;
        self.rest = p.f64_or("rest", 5.0)?;
        self.min_depth = p.f64_or("min_depth", 1.0)?;
        self.kp = p.f64_or("kp", 0.5)?;
        self.kd = p.f64_or("kd", 2.0)?;
        self.obstacle = p.f64_or("obstacle", 3.0)?;
        self.max_range = p.f64_or("sonar_max_range", 50.0)?;
        self.beam_down = p.i64_or("sonar_down", 2)?;
        self.beam_ahead_down = p.i64_or("sonar_ahead_down", 1)?;
        self.beam_ahead = p.i64_or("sonar_ahead", 0)?;
        self.elevations = elevations(p.get("beam_elevations"))?;
        self.emit = p.bool_or("emit", true)?;
        self.dt = info.dt;
        self.state = "climb";
        self.slope = None;
        self.depth = None;
        self.seabed_z = None;
        self.turned = 0.0;
        self.last_bearing = None;
        self.rest_until = f64::NEG_INFINITY;
        Ok(())
    }

    fn act(&mut self, reading: &Reading) -> Action {
        let (rate, slope) = self.observe(reading);
        let bearing = reading.sensors.compass.flatten();
        let blocked = beam(reading.sonar(), self.beam_ahead).is_some_and(|r| r < self.obstacle);
        let (forward, yaw) = self.horizontal(reading.time, bearing, slope, blocked);
        Action {
            thrust: [forward, 0.0, self.vertical(rate)],
            fins: [yaw, 0.0],
            emit: Some(self.emit),
            ..Action::default()
        }
    }

    fn evaluate(&mut self) -> Option<EvalValues> {
        let mut values = EvalValues::from_iter([("state", self.state.into())]);
        values.insert_some("depth", self.depth);
        values.insert_some("seabed_z", self.seabed_z);
        values.insert_some("slope", self.slope);
        Some(values)
    }
}

impl Explorer {
    /// `(ahead, z)` of the seabed echo on `beam`: metres ahead, height; None: no echo.
    fn seabed_point(&self, sonar: &[f64], index: i64, pitch: f64, depth: f64) -> Option<(f64, f64)> {
        let e = usize::try_from(index).ok().and_then(|i| self.elevations.get(i))? + pitch;
        let r = beam(sonar, index)?;
        if r >= self.max_range * 0.999 {
            return None;
        }
        Some((r * e.cos(), -depth + r * e.sin()))
    }

    /// Update depth, seabed height below and the smoothed slope; (ddepth/dt, slope).
    fn observe(&mut self, reading: &Reading) -> (Option<f64>, Option<f64>) {
        let mut rate = None;
        if let Some(pressure) = reading.sensors.pressure.flatten() {
            let depth = depth_from_pressure(pressure);
            if let Some(old) = self.depth {
                rate = Some((depth - old) / self.dt);
            }
            self.depth = Some(depth);
        }
        let Some(depth) = self.depth else {
            return (rate, None);
        };
        let sonar = reading.sonar();
        let pitch = radians(reading.sensors.compass_pitch.flatten().unwrap_or(0.0));
        let below = self.seabed_point(sonar, self.beam_down, pitch, depth);
        let ahead = self.seabed_point(sonar, self.beam_ahead_down, pitch, depth);
        self.seabed_z = below.map(|b| b.1);
        let (Some(below), Some(ahead)) = (below, ahead) else {
            return (rate, None);
        };
        if ahead.0 - below.0 < 0.1 {
            return (rate, None);
        }
        let slope = (ahead.1 - below.1) / (ahead.0 - below.0);
        self.slope = Some(match self.slope {
            None => slope,
            Some(s) => s + self.smoothing * (slope - s),
        });
        (rate, self.slope)
    }

    /// Forward thrust and yaw fin for the climb / turn / summit states.
    fn horizontal(&mut self, time: f64, bearing: Option<f64>, slope: Option<f64>, blocked: bool) -> (f64, f64) {
        if self.state == "summit" {
            if time < self.rest_until {
                return (0.0, 0.0);
            }
            self.state = "turn";
            self.turned = 0.0;
        }
        if !blocked && slope.is_some_and(|s| s > self.slope_threshold) {
            self.state = "climb";
            self.turned = 0.0;
            self.last_bearing = bearing;
            return (self.thrust, 0.0);
        }
        if self.state != "turn" {
            self.state = "turn";
            self.turned = 0.0;
        } else if let (Some(b), Some(last)) = (bearing, self.last_bearing) {
            self.turned += (py_mod(b - last + 180.0, 360.0) - 180.0).abs();
        }
        self.last_bearing = bearing;
        if self.turned >= 360.0 && !blocked {
            self.state = "summit";
            self.rest_until = time + self.rest;
            return (0.0, 0.0);
        }
        (self.turn_thrust, self.turn)
    }

    /// Up thrust holding `altitude` above the seabed (never above `min_depth`).
    fn vertical(&self, rate: Option<f64>) -> f64 {
        let Some(depth) = self.depth else {
            return 0.0;
        };
        let target = match self.seabed_z {
            None => depth + 1.0,
            Some(z) => self.min_depth.max(-z - self.altitude),
        };
        let error = depth - target;
        let up = self.kp * error + self.kd * rate.unwrap_or(0.0);
        (-1.0f64).max(1.0f64.min(up))
    }
}

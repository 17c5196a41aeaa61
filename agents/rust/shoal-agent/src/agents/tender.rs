//! A tender: a vehicle that visits beacon nodes in turn and docks with each to recharge it.
//!
//! As the Python Tender (`agents/python/tender.py`): it homes on the beacons' signals, estimates
//! each one's distance from its strength (smoothed), keeps a tour of the beacon ids it has
//! sensed (ascending) starting at `id mod len(tour)`, and for each target:
//!
//! - **approach**: thrust along its direction (`thrust`) until within `dock_distance`;
//! - **dock**: send `dock = <target>` every tick for `dock_time` s while holding station
//!   (proportional thrust towards `hold_distance`), then move on to the next beacon;
//! - target not sensed: follow its last sensed direction; nothing sensed yet: hold.
//!
//! It stops giving energy below `reserve` (battery fraction) and keeps `min_altitude` off the
//! seabed. Parameters (defaults): `thrust` [0.6], `dock_distance` [1.5], `hold_distance` [1.0],
//! `dock_time` [10.0], `reserve` [0.2], `source_level` [170.0], `spreading` [20.0],
//! `absorption` [1.0], `smoothing` [0.3], `min_altitude` [1.0], `sonar_down` [2].

use std::collections::HashMap;

use crate::behaviour::{Action, AgentInfo, Behaviour, EvalValues, Params, Reading};
use crate::frames::*;

#[derive(Debug, Clone, Default)]
pub struct Tender {
    id: i64,
    thrust: f64,
    dock_distance: f64,
    hold_distance: f64,
    dock_time: f64,
    reserve: f64,
    source_level: f64,
    spreading: f64,
    absorption: f64,
    smoothing: f64,
    min_altitude: f64,
    sonar_down: i64,
    heading: f64,
    tour: Vec<i64>,
    target: Option<i64>,
    estimates: HashMap<i64, f64>,
    last_dir_world: Option<Vec3>,
    dock_until: Option<f64>,
    docks: i64,
    state: &'static str,
}

impl Behaviour for Tender {
    fn setup(&mut self, info: &AgentInfo) -> Result<(), String> {
        let p = &info.params;
        *self = Tender {
            id: info.id,
            thrust: p.f64_or("thrust", 0.6)?,
            dock_distance: p.f64_or("dock_distance", 1.5)?,
            hold_distance: p.f64_or("hold_distance", 1.0)?,
            dock_time: p.f64_or("dock_time", 10.0)?,
            reserve: p.f64_or("reserve", 0.2)?,
            source_level: p.f64_or("source_level", 170.0)?,
            spreading: p.f64_or("spreading", 20.0)?,
            absorption: p.f64_or("absorption", 1.0)?,
            smoothing: p.f64_or("smoothing", 0.3)?,
            min_altitude: p.f64_or("min_altitude", 1.0)?,
            sonar_down: p.i64_or("sonar_down", 2)?,
            heading: info.heading,
            state: "searching",
            ..Tender::default()
        };
        if !(self.spreading > 0.0) {
            return Err("params.spreading: expected a positive number".into());
        }
        Ok(())
    }

    fn act(&mut self, reading: &Reading) -> Action {
        if let Some(bearing) = reading.sensors.compass.flatten() {
            self.heading = heading_from_compass(bearing);
        }
        let pitch = radians(reading.sensors.compass_pitch.flatten().unwrap_or(0.0));
        let seen = self.observe(reading);
        if self.target.is_none() {
            self.next_target();
        }
        let mut dock = -1;
        let sensed = self.target.and_then(|t| seen.iter().find(|(b, ..)| *b == t).copied());
        let thrust = if let Some((_, direction, distance)) = sensed {
            self.last_dir_world = Some(body_to_world(direction, self.heading, pitch));
            let (thrust, d) = self.work(reading, direction, distance);
            dock = d;
            thrust
        } else if let Some(last) = self.last_dir_world {
            self.state = "lost";
            scale(world_to_body(last, self.heading, pitch), self.thrust)
        } else {
            self.state = "searching";
            [0.0; 3]
        };
        Action { thrust: self.keep_clear(reading, thrust), dock: Some(dock), ..Action::default() }
    }

    fn evaluate(&mut self) -> Option<EvalValues> {
        let mut values =
            EvalValues::from_iter([("state", self.state.into()), ("docks", self.docks.into())]);
        values.insert_some("target", self.target);
        let distance = self.target.and_then(|t| self.estimates.get(&t).copied());
        values.insert_some("target_distance", distance);
        Some(values)
    }
}

impl Tender {
    /// Sensed beacons: (id, unit body-frame direction, smoothed distance estimate).
    fn observe(&mut self, reading: &Reading) -> Vec<(i64, Vec3, f64)> {
        let mut seen: Vec<(i64, Vec3, f64)> = Vec::new();
        for (beacon, dir, level) in reading.signals() {
            let d = range_from_level(level, self.source_level, self.spreading, self.absorption);
            let d = match self.estimates.get(&beacon) {
                None => d,
                Some(old) => old + self.smoothing * (d - old),
            };
            self.estimates.insert(beacon, d);
            match seen.iter_mut().find(|(b, ..)| *b == beacon) {
                Some(entry) => *entry = (beacon, unit(dir), d),
                None => seen.push((beacon, unit(dir), d)),
            }
            if !self.tour.contains(&beacon) {
                self.tour.push(beacon);
                self.tour.sort_unstable();
            }
        }
        seen
    }

    fn next_target(&mut self) {
        if self.tour.is_empty() {
            self.target = None;
            return;
        }
        self.target = Some(match self.target {
            None => self.tour[self.id.rem_euclid(self.tour.len() as i64) as usize],
            Some(t) => self.tour.iter().copied().find(|b| *b > t).unwrap_or(self.tour[0]),
        });
    }

    /// Approach or dock with the current target; (thrust, dock id or -1).
    fn work(&mut self, reading: &Reading, direction: Vec3, distance: f64) -> (Vec3, i64) {
        if self.dock_until.is_none() && distance > self.dock_distance {
            self.state = "approach";
            return (scale(direction, self.thrust), -1);
        }
        let until = *self.dock_until.get_or_insert_with(|| {
            self.docks += 1;
            reading.time + self.dock_time
        });
        let hold = (-0.3f64).max(0.3f64.min(0.5 * (distance - self.hold_distance)));
        let giving = reading.sensors.battery.flatten().is_none_or(|b| b > self.reserve);
        if reading.time >= until {
            self.dock_until = None;
            self.next_target();
            self.state = "approach";
            return (scale(direction, hold), -1);
        }
        self.state = if giving { "docking" } else { "reserve" };
        (scale(direction, hold), if giving { self.target.unwrap_or(-1) } else { -1 })
    }

    fn keep_clear(&self, reading: &Reading, thrust: Vec3) -> Vec3 {
        let sonar = reading.sonar();
        match usize::try_from(self.sonar_down).ok().and_then(|i| sonar.get(i)) {
            Some(r) if *r < self.min_altitude => [thrust[0], thrust[1], thrust[2].max(self.thrust)],
            _ => thrust,
        }
    }
}

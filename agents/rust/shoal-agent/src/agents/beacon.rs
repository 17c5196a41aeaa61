//! A beacon: an anchored sensor node that keeps its emitter on and reports its battery.
//!
//! As the Python Beacon (`agents/python/beacon.py`): anchored kinds ignore thrust, so it only
//! switches its signal on (`emit`, default true) and, in evaluation mode, reports its state of
//! charge (`battery`) and its temperature, pressure and conductance when it carries them.

use crate::behaviour::{Action, AgentInfo, Behaviour, EvalValues, Params, Reading};

#[derive(Debug, Clone, Default)]
pub struct Beacon {
    emit: bool,
    last: EvalValues,
}

impl Behaviour for Beacon {
    fn setup(&mut self, info: &AgentInfo) -> Result<(), String> {
        self.emit = info.params.bool_or("emit", true)?;
        self.last = EvalValues::new();
        Ok(())
    }

    fn act(&mut self, reading: &Reading) -> Action {
        let s = &reading.sensors;
        let reported = [("battery", s.battery), ("temperature", s.temperature),
                        ("pressure", s.pressure), ("conductance", s.conductance)];
        for (name, value) in reported {
            self.last.insert_some(name, value.flatten());
        }
        Action { emit: Some(self.emit), ..Action::default() }
    }

    fn evaluate(&mut self) -> Option<EvalValues> {
        let mut values = EvalValues::new();
        values.insert("state", (if self.emit { "emitting" } else { "silent" }).into());
        for (k, v) in self.last.iter() {
            values.insert(k, v.clone());
        }
        Some(values)
    }
}

//! A controller that answers every measurement at once with a zero input: the same IPC as the
//! formation controller without its computation, so benchmarks show the runtime's own cost.

use crate::Controller;
use swarm_types::messages::{Command, Measurement, MESSAGE_FORMAT_VERSION};

pub struct NullController {
    id: u32,
}

impl NullController {
    pub fn new(id: u32) -> NullController {
        NullController { id }
    }
}

impl Controller for NullController {
    fn step(&mut self, m: &Measurement, out: &mut Command) {
        *out = Command {
            format_version: MESSAGE_FORMAT_VERSION,
            agent_id: self.id,
            tick: m.tick,
            ..Command::default()
        };
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn answers_the_measured_tick_with_zero_input_under_its_own_id() {
        let mut c = NullController::new(5);
        let m = Measurement {
            tick: 42,
            agent_id: 5,
            ..Measurement::default()
        };
        let mut out = Command {
            input: [1.0, 2.0, 3.0],
            ..Command::default()
        };
        c.step(&m, &mut out);
        assert_eq!((out.tick, out.agent_id, out.input), (42, 5, [0.0; 3]));
        assert_eq!(out.format_version, MESSAGE_FORMAT_VERSION);
    }
}

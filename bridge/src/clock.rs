//! The remote host's clock against physics's, estimated from each round trip the way NTP does:
//! a measurement leaves the gateway at `t1` (physics's clock), the remote controller starts at
//! `r2` and sends at `r3` (its own clock), the command reaches the gateway at `t4`. Then the
//! remote clock reads `offset = ((r2 - t1) + (r3 - t4)) / 2` ahead, give or take
//! `((t4 - t1) - (r3 - r2)) / 2`, whatever the two one-way delays are. The estimate kept is the
//! round trip with the least uncertainty among the recent ones: its delays were the most
//! nearly equal.
//!
//! Only figures that need the remote clock use it (a remote agent's wake-up and compute stamps
//! placed on physics's time line); control-loop latency is physics's own clock, publish to
//! receive, and needs none.

use serde::{Deserialize, Serialize};

/// Round trips the estimate is taken from: about a second at 1 kHz, so a drifting remote clock
/// is followed.
const WINDOW: usize = 1024;

/// One round trip's reading of the offset.
#[derive(Clone, Copy, Debug, PartialEq)]
struct Reading {
    offset_ns: i64,
    half_width_ns: u64,
}

/// The estimate a run reports.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct ClockEstimate {
    /// Remote clock minus physics's clock (ns).
    pub offset_ns: i64,
    /// The true offset lies within `offset_ns` +- this (ns).
    pub uncertainty_ns: u64,
    /// Round trips read so far.
    pub samples: u64,
}

/// Fixed-capacity estimator: no allocation after construction.
pub struct ClockOffset {
    ring: Vec<Reading>,
    next: usize,
    samples: u64,
    best: Option<Reading>,
}

impl Default for ClockOffset {
    fn default() -> Self {
        ClockOffset {
            ring: Vec::with_capacity(WINDOW),
            next: 0,
            samples: 0,
            best: None,
        }
    }
}

impl ClockOffset {
    /// Reads one round trip. Inconsistent stamps (the remote took longer than the round trip,
    /// or time ran backwards) are ignored.
    pub fn observe(&mut self, t1: u64, r2: u64, r3: u64, t4: u64) {
        let (Some(round_trip), Some(remote)) = (t4.checked_sub(t1), r3.checked_sub(r2)) else {
            return;
        };
        let Some(network) = round_trip.checked_sub(remote) else {
            return;
        };
        let offset = ((r2 as i128 - t1 as i128) + (r3 as i128 - t4 as i128)) / 2;
        let reading = Reading {
            offset_ns: offset as i64,
            half_width_ns: network.div_ceil(2),
        };
        let evicted = if self.ring.len() < WINDOW {
            self.ring.push(reading);
            None
        } else {
            Some(std::mem::replace(&mut self.ring[self.next], reading))
        };
        self.next = (self.next + 1) % WINDOW;
        self.samples += 1;
        if self
            .best
            .is_none_or(|b| reading.half_width_ns <= b.half_width_ns)
        {
            self.best = Some(reading);
        } else if evicted.is_some() && evicted == self.best {
            // The best reading just left the window.
            self.rescan();
        }
    }

    fn rescan(&mut self) {
        self.best = self.ring.iter().copied().min_by_key(|r| r.half_width_ns);
    }

    /// The current estimate, once a round trip has been read.
    pub fn estimate(&self) -> Option<ClockEstimate> {
        self.best.map(|b| ClockEstimate {
            offset_ns: b.offset_ns,
            uncertainty_ns: b.half_width_ns,
            samples: self.samples,
        })
    }

    /// A remote stamp on physics's clock, by the current estimate.
    pub fn to_local(&self, remote_ns: u64) -> u64 {
        let offset = self.best.map_or(0, |b| b.offset_ns);
        (remote_ns as i128 - offset as i128).max(0) as u64
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_remote_clock_ahead_is_found_within_the_stated_uncertainty() {
        let offset = 5_000_000_000i64; // remote 5 s ahead
        let mut clock = ClockOffset::default();
        // Uneven delays: out 300 us, back 100 us, then a round trip with 40 us each way.
        for (t1, out, compute, back) in [
            (1_000_000u64, 300_000u64, 50_000u64, 100_000u64),
            (2_000_000, 40_000, 50_000, 40_000),
            (3_000_000, 900_000, 10_000, 20_000),
        ] {
            let r2 = (t1 + out) as i64 + offset;
            let r3 = r2 + compute as i64;
            let t4 = t1 + out + compute + back;
            clock.observe(t1, r2 as u64, r3 as u64, t4);
        }
        let e = clock.estimate().unwrap();
        assert_eq!(e.samples, 3);
        assert_eq!(e.uncertainty_ns, 40_000, "the most even round trip wins");
        assert!((e.offset_ns - offset).unsigned_abs() <= e.uncertainty_ns);
        assert_eq!(e.offset_ns, offset, "equal delays give the offset exactly");
        assert_eq!(clock.to_local((3_000_000 + offset) as u64), 3_000_000);
    }

    #[test]
    fn inconsistent_round_trips_are_ignored() {
        let mut clock = ClockOffset::default();
        clock.observe(10, 0, 1_000, 20); // the remote took longer than the round trip
        clock.observe(20, 0, 1, 10); // time ran backwards
        assert_eq!(clock.estimate(), None);
        assert_eq!(clock.to_local(7), 7);
    }

    #[test]
    fn the_estimate_follows_a_clock_that_moved_once_the_old_readings_left_the_window() {
        let mut clock = ClockOffset::default();
        clock.observe(0, 1_000, 1_000, 2_000); // offset 0 +- 1 us, the best there will be
        for k in 1..=(2 * WINDOW as u64) {
            let t1 = k * 1_000_000;
            clock.observe(t1, t1 + 7_000 + 2_000, t1 + 7_000 + 2_000, t1 + 4_000);
        }
        let e = clock.estimate().unwrap();
        assert_eq!(e.offset_ns, 7_000);
        assert_eq!(e.uncertainty_ns, 2_000);
    }
}

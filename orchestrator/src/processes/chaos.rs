//! Fault injection for soak runs: `--chaos kill-every=10s[,hang-every=60s][,seed=S]` SIGKILLs a
//! randomly chosen agent process at the kill period and SIGSTOPs one at the hang period. The
//! choice is seeded, so a run can be repeated fault for fault.

pub use crate::contract::restart::Injection;
pub use crate::contract::soak::ChaosSpec;
use crate::generate::SplitMix;
use crate::units::{parse_duration_flag, UnitError};
use std::time::Duration;

impl ChaosSpec {
    /// Parses `kill-every=10s[,hang-every=60s][,seed=S]`.
    pub fn parse(text: &str) -> Result<ChaosSpec, ChaosError> {
        let mut kill = None;
        let mut hang = None;
        let mut seed = 1;
        for part in text.split(',') {
            let (key, value) = part
                .split_once('=')
                .ok_or_else(|| ChaosError::NotKeyValue {
                    text: text.to_string(),
                    part: part.to_string(),
                })?;
            match key {
                "kill-every" => kill = Some(parse_duration_flag("--chaos kill-every", value)?),
                "hang-every" => hang = Some(parse_duration_flag("--chaos hang-every", value)?),
                "seed" => {
                    seed = value.parse().map_err(|_| ChaosError::Seed {
                        value: value.to_string(),
                    })?
                }
                _ => {
                    return Err(ChaosError::UnknownKey {
                        text: text.to_string(),
                        key: key.to_string(),
                    })
                }
            }
        }
        let kill: Duration = kill.ok_or_else(|| ChaosError::NoKill {
            text: text.to_string(),
        })?;
        Ok(ChaosSpec {
            kill_every_s: kill.as_secs_f64(),
            hang_every_s: hang.map(|h| h.as_secs_f64()),
            seed,
        })
    }
}

/// A `--chaos` schedule that does not read.
#[derive(Debug, thiserror::Error)]
pub enum ChaosError {
    #[error("--chaos {text:?}: {part:?} is not key=value; expected kill-every=10s[,hang-every=60s][,seed=S]")]
    NotKeyValue { text: String, part: String },
    #[error("--chaos seed={value:?}: the seed is a whole number")]
    Seed { value: String },
    #[error("--chaos {text:?}: unknown key {key:?}; the keys are kill-every, hang-every and seed")]
    UnknownKey { text: String, key: String },
    #[error("--chaos {text:?}: kill-every is required (e.g. kill-every=10s)")]
    NoKill { text: String },
    #[error(transparent)]
    Duration(#[from] UnitError),
}

/// The schedule while a run goes.
pub struct Chaos {
    rng: SplitMix,
    kill_every_ns: u64,
    hang_every_ns: Option<u64>,
    next_kill_ns: u64,
    next_hang_ns: u64,
    /// Processes stopped and not yet found hung: `(agent process, when (ns), tick)`.
    stopped: Vec<(usize, u64, u64)>,
}

impl Chaos {
    pub fn new(spec: &ChaosSpec) -> Chaos {
        let kill_every_ns = (spec.kill_every_s * 1e9) as u64;
        let hang_every_ns = spec.hang_every_s.map(|h| (h * 1e9) as u64);
        Chaos {
            rng: SplitMix(spec.seed),
            kill_every_ns,
            hang_every_ns,
            next_kill_ns: kill_every_ns,
            next_hang_ns: hang_every_ns.unwrap_or(u64::MAX),
            stopped: Vec::new(),
        }
    }

    /// The fault due `running_for_ns` after the run started, if any (one per call).
    pub fn due(&mut self, running_for_ns: u64) -> Option<Injection> {
        if running_for_ns >= self.next_hang_ns {
            self.next_hang_ns += self.hang_every_ns.unwrap_or(u64::MAX);
            return Some(Injection::Stop);
        }
        if running_for_ns >= self.next_kill_ns {
            self.next_kill_ns += self.kill_every_ns;
            return Some(Injection::Kill);
        }
        None
    }

    /// A seeded choice in `0..n`.
    pub fn pick(&mut self, n: usize) -> usize {
        self.rng.below(n as u64) as usize
    }

    pub fn note_stopped(&mut self, process: usize, at_ns: u64, tick: u64) {
        self.stopped.push((process, at_ns, tick));
    }

    pub fn is_stopped(&self, process: usize) -> bool {
        self.stopped.iter().any(|&(h, _, _)| h == process)
    }

    /// When (ns, tick) `process` was stopped, if it was: the hang it caused is then found.
    pub fn take_stopped(&mut self, process: usize) -> Option<(u64, u64)> {
        let k = self.stopped.iter().position(|&(h, _, _)| h == process)?;
        let (_, ns, tick) = self.stopped.swap_remove(k);
        Some((ns, tick))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_spec_reads_as_written_and_bad_keys_are_named() {
        let s = ChaosSpec::parse("kill-every=10s,hang-every=1m,seed=7").unwrap();
        assert_eq!(s.kill_every_s, 10.0);
        assert_eq!(s.hang_every_s, Some(60.0));
        assert_eq!(s.seed, 7);
        assert_eq!(ChaosSpec::parse("kill-every=2").unwrap().hang_every_s, None);
        let e = ChaosSpec::parse("kill-every=2s,often=3")
            .unwrap_err()
            .to_string();
        assert!(e.contains("unknown key \"often\""), "{e}");
        let e = ChaosSpec::parse("hang-every=2s").unwrap_err().to_string();
        assert!(e.contains("kill-every is required"), "{e}");
        let e = ChaosSpec::parse("kill-every=1e300")
            .unwrap_err()
            .to_string();
        assert!(e.contains("at most"), "{e}");
    }

    #[test]
    fn faults_come_at_their_periods_and_the_same_seed_picks_the_same_victims() {
        let spec = ChaosSpec::parse("kill-every=1s,hang-every=3s,seed=5").unwrap();
        let mut c = Chaos::new(&spec);
        let mut faults = Vec::new();
        for ms in 0..=4000u64 {
            if let Some(f) = c.due(ms * 1_000_000) {
                faults.push((ms, f));
            }
        }
        assert_eq!(
            faults,
            vec![
                (1000, Injection::Kill),
                (2000, Injection::Kill),
                (3000, Injection::Stop),
                (3001, Injection::Kill),
                (4000, Injection::Kill),
            ]
        );
        let picks = |seed| {
            let mut c = Chaos::new(&ChaosSpec { seed, ..spec });
            (0..20).map(|_| c.pick(8)).collect::<Vec<_>>()
        };
        assert_eq!(picks(5), picks(5));
        assert_ne!(picks(5), picks(6));
    }
}

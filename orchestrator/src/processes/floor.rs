//! The platform's own timer floor, measured in the same run: one thread per core the run uses,
//! four times a tick period, above physics's priority, doing nothing but sleep to absolute
//! deadlines (`clock_nanosleep(TIMER_ABSTIME)`, cyclictest's method) and record how late each
//! wake-up is.
//! A run's latency means something only beside what the machine gives a loop that does
//! nothing; on this VM that is tens of microseconds at the median and milliseconds in its stalls.
//!
//! The probe records while physics's loop runs: from physics's start-up marker to its result
//! file, both checked between wake-ups.
//!
//! It runs at SCHED_FIFO one above the run's priority (1 when the run has none): a probe the
//! run's own processes can delay would count their load as the platform's, and the misses it
//! explains ([`crate::analysis::misses`]) would be charged to the wrong side. Waking once a period for a
//! few microseconds, it costs the run next to nothing. A wake-up later than [`STALL_MIN_NS`] marks its core stalled from the deadline to the
//! wake-up.

pub use crate::contract::floor::{CoreFloor, Stall, SAMPLES_PER_PERIOD, STALL_MIN_NS};

use physics::latency::empty_histogram;
use std::path::PathBuf;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::thread::JoinHandle;
use swarm_runtime::clock::{now_ns, sleep_until_ns};
use swarm_runtime::realtime::{self, RealtimeRequest};

/// Wake-ups between two looks at the marker files: 64 ms at 1 kHz.
const CHECK_EVERY: u64 = 64 * SAMPLES_PER_PERIOD;
/// Stalls kept per core (16 MB); later ones are counted only.
const MAX_STALLS: usize = 1 << 20;
/// The probe's SCHED_FIFO priority: one above the run's (the agents share physics's), 1 when the
/// run has none, so nothing of the run can delay it.
fn probe_priority(run: Option<i32>) -> i32 {
    run.map_or(1, |p| (p + 1).min(99))
}

/// Stalls as they happen, for a live account of the misses (best effort: a full channel
/// drops them; the final account uses [`CoreFloor::stalls`]).
pub type LiveStalls = crossbeam::channel::Receiver<(usize, Stall)>;

/// When the probe records.
#[derive(Clone, Debug)]
pub struct ProbeWindow {
    /// Recording starts once this file exists (physics's loop has started)...
    pub from: PathBuf,
    /// ...and stops once this one does (physics has written its result).
    pub until: PathBuf,
}

/// The running probe threads.
pub struct FloorProbe {
    stop: Arc<AtomicBool>,
    threads: Vec<JoinHandle<CoreFloor>>,
    live: LiveStalls,
}

impl FloorProbe {
    /// One thread per core of `cores`, waking [`SAMPLES_PER_PERIOD`] times every `period_ns`,
    /// at SCHED_FIFO one above
    /// `fifo_priority` (physics's; 1 without), with a 1 ns timer slack (as physics has). A core
    /// whose thread cannot start is left out.
    pub fn start(
        cores: &[usize],
        period_ns: u64,
        fifo_priority: Option<i32>,
        window: ProbeWindow,
    ) -> FloorProbe {
        let stop = Arc::new(AtomicBool::new(false));
        let (tx, live) = crossbeam::channel::bounded(65_536);
        let priority = Some(probe_priority(fifo_priority));
        let threads = cores
            .iter()
            .filter_map(|&core| {
                let (stop, window, tx) = (stop.clone(), window.clone(), tx.clone());
                std::thread::Builder::new()
                    .name(format!("floor-{core}"))
                    .spawn(move || {
                        let every = (period_ns / SAMPLES_PER_PERIOD).max(1);
                        probe(core, every, priority, &window, &stop, &tx)
                    })
                    .ok()
            })
            .collect();
        FloorProbe {
            stop,
            threads,
            live,
        }
    }

    /// The stalls as they happen.
    pub fn live(&self) -> &LiveStalls {
        &self.live
    }

    /// Whether every thread has ended on its own (its window closed).
    #[cfg(test)]
    fn ended(&self) -> bool {
        self.threads.iter().all(|t| t.is_finished())
    }

    /// Stops the threads; what each core measured.
    pub fn finish(self) -> Vec<CoreFloor> {
        self.stop.store(true, Ordering::Relaxed);
        self.threads
            .into_iter()
            .filter_map(|t| t.join().ok())
            .collect()
    }
}

fn probe(
    core: usize,
    every_ns: u64,
    fifo_priority: Option<i32>,
    window: &ProbeWindow,
    stop: &AtomicBool,
    live: &crossbeam::channel::Sender<(usize, Stall)>,
) -> CoreFloor {
    let settings = realtime::apply(
        &format!("floor probe on core {core}"),
        &RealtimeRequest {
            core: Some(core),
            fifo_priority,
            lock_memory: false,
            tight_timer_slack: true,
        },
    );
    let mut lateness = empty_histogram();
    let mut stalls = Vec::with_capacity(65_536);
    let mut stalls_not_kept = 0;
    let mut recording = false;
    let mut next = now_ns() + every_ns;
    let mut wakeups = 0u64;
    while !stop.load(Ordering::Relaxed) {
        sleep_until_ns(next);
        let now = now_ns();
        if recording {
            let late = now.saturating_sub(next);
            lateness.saturating_record(late);
            if late >= STALL_MIN_NS {
                let stall = Stall {
                    start_ns: next,
                    end_ns: now,
                };
                let _ = live.try_send((core, stall));
                if stalls.len() < MAX_STALLS {
                    stalls.push(stall);
                } else {
                    stalls_not_kept += 1;
                }
            }
        }
        wakeups += 1;
        if wakeups.is_multiple_of(CHECK_EVERY) {
            if window.until.exists() {
                break;
            }
            recording = window.from.exists();
        }
        // A stall longer than a period is one late wake-up, not a burst of catching up: the
        // next deadline is the first one still ahead, as physics's next release is.
        next += every_ns;
        if next <= now {
            next += (now - next) / every_ns * every_ns + every_ns;
        }
    }
    CoreFloor {
        core,
        lateness,
        settings,
        stalls,
        stalls_not_kept,
    }
}

/// The cores a run uses: physics's and every agent process's, each once, in order; every core
/// of the machine when nothing is pinned.
pub fn run_cores(physics: Option<usize>, agents: &[Option<usize>]) -> Vec<usize> {
    let mut cores: Vec<usize> = physics
        .into_iter()
        .chain(agents.iter().flatten().copied())
        .collect();
    if cores.is_empty() || physics.is_none() {
        cores = core_affinity::get_core_ids()
            .unwrap_or_default()
            .into_iter()
            .map(|c| c.id)
            .collect();
    }
    cores.sort_unstable();
    cores.dedup();
    cores
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_probe_runs_above_the_run() {
        assert_eq!(probe_priority(None), 1);
        assert_eq!(probe_priority(Some(50)), 51);
        assert_eq!(probe_priority(Some(99)), 99);
    }

    #[test]
    fn the_run_cores_are_physics_and_the_agents_once_each() {
        assert_eq!(run_cores(Some(0), &[Some(1), Some(0), Some(1)]), vec![0, 1]);
        assert_eq!(run_cores(Some(1), &[Some(1)]), vec![1]);
        assert!(
            !run_cores(None, &[None, None]).is_empty(),
            "unpinned: every core"
        );
    }

    #[test]
    fn the_probe_records_once_its_window_opens_and_ends_when_it_closes() {
        let dir = std::env::temp_dir().join(format!("floor-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let window = ProbeWindow {
            from: dir.join("started"),
            until: dir.join("done"),
        };
        let core = run_cores(None, &[])[0];
        let probe = FloorProbe::start(&[core], 100_000, None, window.clone());
        std::fs::write(&window.from, b"").unwrap();
        std::thread::sleep(std::time::Duration::from_millis(50));
        std::fs::write(&window.until, b"").unwrap();
        // Each thread looks at the markers every 64 wake-ups (6.4 ms here) and ends by itself.
        let mut waited = 0;
        while !probe.ended() && waited < 5000 {
            std::thread::sleep(std::time::Duration::from_millis(1));
            waited += 1;
        }
        assert!(probe.ended(), "the closed window ends the probe");
        let floors = probe.finish();
        assert_eq!(floors.len(), 1);
        assert_eq!(floors[0].core, core);
        assert!(
            !floors[0].lateness.is_empty(),
            "wake-ups recorded inside the window"
        );
        std::fs::remove_dir_all(&dir).unwrap();
    }
}

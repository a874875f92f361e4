//! The histograms kept off the tick. Recording a value into one of a thousand agents'
//! histograms is a cache miss at that size (it was a fifth of physics's tick at 256 agents), so
//! the tick only pushes each command's and each tick's timestamps into a bounded lock-free queue
//! (no allocation, no lock, never a wait), and a thread of its own, at normal priority, bins
//! them into the [`LatencyRecorder`]. A queue that is full (the binning thread starved for
//! longer than the queue's slack) drops the stamp and counts it: the histograms then hold every
//! value but those, and the run says how many.

use super::{CommandLatencies, LatencyRecorder};
use crossbeam::queue::ArrayQueue;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::thread::JoinHandle;
use std::time::Duration;
use swarm_model::messages::Command;

/// What the tick hands the binning thread: one command's latencies or one tick's.
#[derive(Clone, Copy, Debug, PartialEq)]
enum Stamp {
    Command {
        agent: u32,
        latencies: CommandLatencies,
    },
    Tick {
        release_ns: u64,
        started_ns: u64,
        complete_ns: u64,
    },
}

/// Room for this many ticks of a swarm's stamps, within the bounds below: at 1 kHz a quarter of
/// a second of the binning thread not running before a stamp is lost.
const TICKS_OF_SLACK: usize = 256;
const MIN_CAPACITY: usize = 1 << 16;
/// 20 MB of queue: two seconds of a 10 000-agent swarm at 100 Hz.
const MAX_CAPACITY: usize = 1 << 19;
/// How long the binning thread sleeps when the queue is empty.
const IDLE: Duration = Duration::from_millis(1);

/// The tick's end: stamps in, histograms out when the run is over.
pub struct LatencyStamps {
    queue: Arc<ArrayQueue<Stamp>>,
    stop: Arc<AtomicBool>,
    binner: JoinHandle<LatencyRecorder>,
    ids: Vec<u32>,
    /// Stamps the full queue could not take.
    pub dropped: u64,
}

impl LatencyStamps {
    /// Starts the binning thread for the agents `ids` (by index), at the caller's priority.
    pub fn start(ids: &[u32]) -> std::io::Result<LatencyStamps> {
        let capacity = (ids.len() * TICKS_OF_SLACK).clamp(MIN_CAPACITY, MAX_CAPACITY);
        let queue = Arc::new(ArrayQueue::new(capacity));
        let stop = Arc::new(AtomicBool::new(false));
        let (q, s, agents) = (queue.clone(), stop.clone(), ids.to_vec());
        let binner = std::thread::Builder::new()
            .name("latency".into())
            .spawn(move || {
                // Built here, not before the spawn: three histograms per agent are 460 MB to
                // zero at 10 000 agents, most of physics's start-up when it did it in line. The
                // queue holds the first ticks' stamps meanwhile.
                let mut recorder = LatencyRecorder::new(&agents);
                loop {
                    // Read before the queue is emptied: a stamp pushed before the stop was
                    // asked for is binned in this round or the last.
                    let stopping = s.load(Ordering::Acquire);
                    while let Some(stamp) = q.pop() {
                        recorder.bin(stamp);
                    }
                    if stopping {
                        return recorder;
                    }
                    std::thread::sleep(IDLE);
                }
            })?;
        Ok(LatencyStamps {
            queue,
            stop,
            binner,
            ids: ids.to_vec(),
            dropped: 0,
        })
    }

    /// Stamps a command received at `received_ns`; returns its control-loop latency.
    pub fn record_command(&mut self, agent: usize, command: &Command, received_ns: u64) -> u64 {
        let latencies = CommandLatencies::of(command, received_ns);
        self.push(Stamp::Command {
            agent: agent as u32,
            latencies,
        });
        latencies.control_loop
    }

    pub fn record_tick(&mut self, release_ns: u64, started_ns: u64, complete_ns: u64) {
        self.push(Stamp::Tick {
            release_ns,
            started_ns,
            complete_ns,
        });
    }

    fn push(&mut self, stamp: Stamp) {
        if self.queue.push(stamp).is_err() {
            self.dropped += 1;
        }
    }

    /// Every stamp binned: the run's histograms. A binning thread that panicked (a defect: it
    /// only bins numbers) is said on stderr and leaves empty histograms; the run's other
    /// outputs stand.
    pub fn finish(self) -> LatencyRecorder {
        self.stop.store(true, Ordering::Release);
        self.binner.join().unwrap_or_else(|_| {
            eprintln!("physics: the latency binning thread panicked; the histograms are empty");
            LatencyRecorder::new(&self.ids)
        })
    }
}

impl LatencyRecorder {
    fn bin(&mut self, stamp: Stamp) {
        match stamp {
            Stamp::Command { agent, latencies } => self.record_latencies(agent as usize, latencies),
            Stamp::Tick {
                release_ns,
                started_ns,
                complete_ns,
            } => self.record_tick(release_ns, started_ns, complete_ns),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_stamp_is_binned_as_the_recorder_would_record_it() {
        let ids = [3, 5, 8];
        let mut direct = LatencyRecorder::new(&ids);
        let mut stamps = LatencyStamps::start(&ids).unwrap();
        for k in 0..200_000u64 {
            let command = Command {
                measurement_published_ns: 1_000 + k,
                woke_ns: 9_000 + 3 * k,
                sent_ns: 20_000 + 7 * k,
                ..Command::default()
            };
            // The binning thread is let catch up: a starved one drops (the next test), and
            // this one is about what is binned.
            if stamps.queue.len() > stamps.queue.capacity() / 2 {
                while !stamps.queue.is_empty() {
                    std::thread::sleep(Duration::from_millis(1));
                }
            }
            let agent = (k % 3) as usize;
            let received = 40_000 + 11 * k;
            assert_eq!(
                stamps.record_command(agent, &command, received),
                direct.record_command(agent, &command, received)
            );
            if k % 3 == 2 {
                stamps.record_tick(k, k + 50, k + 400_000);
                direct.record_tick(k, k + 50, k + 400_000);
            }
        }
        assert_eq!(stamps.dropped, 0);
        assert_eq!(stamps.finish().export(), direct.export());
    }

    #[test]
    fn a_full_queue_drops_and_counts_instead_of_waiting() {
        let queue = Arc::new(ArrayQueue::new(2));
        let stop = Arc::new(AtomicBool::new(true));
        // A binner that has already finished: nobody empties the queue.
        let binner = std::thread::spawn(|| LatencyRecorder::new(&[1]));
        let mut stamps = LatencyStamps {
            queue,
            stop,
            binner,
            ids: vec![1],
            dropped: 0,
        };
        for k in 0..5 {
            stamps.record_tick(0, k, k);
        }
        assert_eq!(stamps.dropped, 3);
    }
}

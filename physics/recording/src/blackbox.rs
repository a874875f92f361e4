//! The black box: the last N seconds of encoded ticks in a ring sized once, written out around
//! each fault. A tick's messages are encoded into a [`Block`] whether or not they are kept, so
//! a full recording and a black box write the same bytes for the ticks they both hold.

use std::collections::VecDeque;

/// One message of a block: its channel, its times and where its bytes are.
#[derive(Clone, Copy, Debug)]
pub struct Entry {
    pub channel: u16,
    pub log_time: u64,
    pub publish_time: u64,
    pub start: usize,
    pub end: usize,
}

/// The encoded messages of one tick, in the order they are written.
#[derive(Debug, Default)]
pub struct Block {
    pub tick: u64,
    pub bytes: Vec<u8>,
    pub entries: Vec<Entry>,
}

impl Block {
    pub fn clear(&mut self, tick: u64) {
        self.tick = tick;
        self.bytes.clear();
        self.entries.clear();
    }

    /// Closes the message whose bytes were appended since `start`.
    pub fn close(&mut self, channel: u16, log_time: u64, publish_time: u64, start: usize) {
        self.entries.push(Entry {
            channel,
            log_time,
            publish_time,
            start,
            end: self.bytes.len(),
        });
    }

    pub fn message(&self, e: &Entry) -> &[u8] {
        &self.bytes[e.start..e.end]
    }
}

/// What the recorder does with a tick's block.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Keep {
    /// Write it now.
    Write,
    /// Hold it in the ring; it is written only if a fault follows within the window.
    Ring,
}

/// The ring of the last `capacity` ticks and the window after the last fault.
pub struct Blackbox {
    ring: VecDeque<Block>,
    spare: Vec<Block>,
    capacity: usize,
    /// Ticks after a fault that are still written straight out.
    after_left: u64,
    window_ticks: u64,
    /// Windows written so far (a fault inside an open window extends it).
    pub windows: u64,
}

impl Blackbox {
    /// Holds `window_ticks` ticks before a fault and writes as many after it.
    pub fn new(window_ticks: u64) -> Blackbox {
        let capacity = window_ticks.max(1) as usize;
        Blackbox {
            ring: VecDeque::with_capacity(capacity),
            spare: Vec::with_capacity(capacity),
            capacity,
            after_left: 0,
            window_ticks,
            windows: 0,
        }
    }

    /// A block to encode the next tick into (reused once the ring is full).
    pub fn take_block(&mut self) -> Block {
        self.spare.pop().unwrap_or_default()
    }

    /// Decides a tick's fate: `fault` opens (or extends) a window, whose ring is then returned
    /// to be written first, oldest first.
    pub fn after_tick(&mut self, fault: bool) -> (Keep, impl Iterator<Item = Block> + '_) {
        let mut flush = false;
        if fault {
            if self.after_left == 0 {
                self.windows += 1;
                flush = true;
            }
            self.after_left = self.window_ticks.max(1);
        }
        let keep = if self.after_left > 0 {
            self.after_left -= 1;
            Keep::Write
        } else {
            Keep::Ring
        };
        let n = if flush { self.ring.len() } else { 0 };
        (keep, self.ring.drain(..n))
    }

    /// Keeps a block of a tick outside any window; the oldest goes once the ring is full.
    pub fn hold(&mut self, block: Block) {
        if self.ring.len() == self.capacity {
            if let Some(old) = self.ring.pop_front() {
                self.spare.push(old);
            }
        }
        self.ring.push_back(block);
    }

    /// Gives a written block back for reuse.
    pub fn recycle(&mut self, block: Block) {
        if self.spare.len() < self.capacity {
            self.spare.push(block);
        }
    }

    /// Everything still held, oldest first: the end of a run is written like a fault.
    pub fn drain_all(&mut self) -> impl Iterator<Item = Block> + '_ {
        self.ring.drain(..)
    }

    /// Whether the ticks now are written (inside a window after a fault).
    pub fn in_window(&self) -> bool {
        self.after_left > 0
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Runs `ticks` ticks with faults at `faults`; returns the ticks written, in order.
    fn written(window: u64, ticks: u64, faults: &[u64]) -> Vec<u64> {
        let mut bb = Blackbox::new(window);
        let mut out = Vec::new();
        for tick in 0..ticks {
            let mut block = bb.take_block();
            block.clear(tick);
            let (keep, flushed) = bb.after_tick(faults.contains(&tick));
            let flushed: Vec<Block> = flushed.collect();
            for b in flushed {
                out.push(b.tick);
                bb.recycle(b);
            }
            match keep {
                Keep::Write => {
                    out.push(block.tick);
                    bb.recycle(block);
                }
                Keep::Ring => bb.hold(block),
            }
        }
        out
    }

    #[test]
    fn a_fault_writes_the_window_before_and_after_it_and_nothing_else() {
        let w = written(10, 100, &[50]);
        assert_eq!(w, (40..60).collect::<Vec<_>>());
    }

    #[test]
    fn a_fault_inside_a_window_extends_it_without_writing_a_tick_twice() {
        let w = written(10, 100, &[20, 25]);
        assert_eq!(w, (10..35).collect::<Vec<_>>());
        let w = written(10, 100, &[3]);
        assert_eq!(
            w,
            (0..13).collect::<Vec<_>>(),
            "the ring holds what there is"
        );
    }

    #[test]
    fn the_ring_reuses_its_blocks() {
        let mut bb = Blackbox::new(4);
        for tick in 0..100 {
            let mut b = bb.take_block();
            b.clear(tick);
            b.bytes.extend_from_slice(&[0u8; 64]);
            let (keep, flushed) = bb.after_tick(false);
            assert_eq!(flushed.count(), 0);
            assert_eq!(keep, Keep::Ring);
            bb.hold(b);
        }
        assert_eq!(bb.ring.len(), 4);
        assert!(bb.spare.len() <= 1);
        assert_eq!(
            bb.drain_all().map(|b| b.tick).collect::<Vec<_>>(),
            vec![96, 97, 98, 99]
        );
    }
}

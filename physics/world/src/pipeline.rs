//! The one tick pipeline of every run, written once: sense -> deliver -> collect -> settle
//! misses -> record -> integrate. The in-process simulator and the physics process both step
//! this [`TickPipeline`]; they differ only in their [`CommandSource`] (controllers called in
//! place, or agent processes over iceoryx2) and their [`FrameSink`] (the recorder inline, or on
//! a recorder thread). So a lockstep run over processes computes what `sim` computes by
//! construction, and the byte-for-byte test checks the transport, not a second loop.
//!
//! Pacing (when a tick is released) and timing stay with the caller and the source: the
//! pipeline has no clock.

use crate::commands::{CommandBook, Rejection};
use crate::timing::TickTiming;
use crate::world::World;
use swarm_model::messages::Command;
use swarm_model::Scenario;

/// One command as physics received it during a tick's collection, and what the command book
/// made of it: what a flight recording keeps of the agents' answers, late and bad ones included.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Offer {
    /// Agent index.
    pub agent: usize,
    /// When physics read it (`CLOCK_MONOTONIC` ns; 0 in the simulator).
    pub received_ns: u64,
    pub verdict: Result<(), Rejection>,
    pub command: Command,
}

/// Every command offered during one tick, in arrival order, in a buffer sized once: past its
/// capacity offers are only counted, so a flood of bad commands never allocates in the loop.
#[derive(Clone, Debug)]
pub struct OfferLog {
    offers: Vec<Offer>,
    /// Offers of this tick that did not fit.
    pub overflowed: u32,
}

impl OfferLog {
    /// The bytes its buffer holds.
    pub fn heap_bytes(&self) -> usize {
        self.offers.capacity() * std::mem::size_of::<Offer>()
    }

    /// Room for two commands per agent (this tick's and a late one) and a few more.
    pub fn for_swarm(agents: usize) -> OfferLog {
        OfferLog {
            offers: Vec::with_capacity(2 * agents + 16),
            overflowed: 0,
        }
    }

    pub fn clear(&mut self) {
        self.offers.clear();
        self.overflowed = 0;
    }

    fn push(&mut self, offer: Offer) {
        if self.offers.len() < self.offers.capacity() {
            self.offers.push(offer);
        } else {
            self.overflowed = self.overflowed.saturating_add(1);
        }
    }

    pub fn offers(&self) -> &[Offer] {
        &self.offers
    }

    /// Copies `other` in without allocating (`self` must be sized for the same swarm).
    pub fn copy_from(&mut self, other: &OfferLog) {
        self.offers.clear();
        let room = self.offers.capacity().min(other.offers.len());
        self.offers.extend_from_slice(&other.offers[..room]);
        self.overflowed = other.overflowed + (other.offers.len() - room) as u32;
    }
}

/// Where the agents' commands come from.
pub trait CommandSource {
    /// Senses every agent in `world` (with [`World::sense`]) and hands each its measurement;
    /// `release_ns` is when the tick was scheduled to start (0 without a clock).
    fn deliver(&mut self, world: &World, release_ns: u64);

    /// Offers this tick's commands to `inbox` until [`Inbox::pending`] is 0 or the source's
    /// own deadline passes, and fills in the tick's latency figures in `timing` if it takes
    /// any.
    fn collect(&mut self, inbox: &mut Inbox<'_>, timing: &mut TickTiming);
}

/// What a [`CommandSource`] hands its commands to during one tick's collection.
pub struct Inbox<'a> {
    book: &'a mut CommandBook,
    log: &'a mut OfferLog,
    tick: u64,
    t: f64,
}

impl Inbox<'_> {
    /// Offers a command received for agent index `agent` at `received_ns`; true when it was
    /// accepted as this tick's command (see [`CommandBook::offer`] for why one is not).
    pub fn offer(&mut self, agent: usize, command: &Command, received_ns: u64) -> bool {
        self.offer_with_verdict(agent, command, received_ns).is_ok()
    }

    /// [`Inbox::offer`], with why a refused command was refused.
    pub fn offer_with_verdict(
        &mut self,
        agent: usize,
        command: &Command,
        received_ns: u64,
    ) -> Result<(), Rejection> {
        let verdict = self.book.offer(agent, self.tick, self.t, command);
        self.log.push(Offer {
            agent,
            received_ns,
            verdict,
            command: *command,
        });
        verdict
    }

    /// How many expected agents have not answered this tick yet (a safe-stopped agent is
    /// expected again once it is heard from: see [`CommandBook::pending`]).
    pub fn pending(&self) -> usize {
        self.book.pending()
    }

    /// The tick being collected.
    pub fn tick(&self) -> u64 {
        self.tick
    }
}

/// A tick once settled, before the world steps: what a [`FrameSink`] records.
pub struct Settled<'a> {
    /// The world as it was sensed this tick.
    pub world: &'a World,
    /// The commands physics holds, the inputs it applies and which they are.
    pub book: &'a CommandBook,
    pub timing: &'a TickTiming,
    /// Every command received this tick.
    pub offers: &'a OfferLog,
    /// The state after the last step: nothing was sensed, collected or applied.
    pub is_final: bool,
}

/// Where each tick goes once settled.
pub trait FrameSink {
    fn record(&mut self, tick: &Settled<'_>);
}

/// The world, the command book and the tick's scratch: all the state a tick needs.
pub struct TickPipeline {
    world: World,
    book: CommandBook,
    timing: TickTiming,
    offers: OfferLog,
}

impl TickPipeline {
    /// The pipeline at the scenario's start; `safe_stop_after` misses in a row brake an agent.
    pub fn new(scenario: &Scenario, safe_stop_after: u32) -> TickPipeline {
        let n = scenario.agents.len();
        TickPipeline {
            world: World::new(scenario),
            book: CommandBook::new(scenario, safe_stop_after),
            timing: TickTiming::new(n),
            offers: OfferLog::for_swarm(n),
        }
    }

    pub fn world(&self) -> &World {
        &self.world
    }

    pub fn book(&self) -> &CommandBook {
        &self.book
    }

    /// The last tick's timing (who answered, when, how late).
    pub fn timing(&self) -> &TickTiming {
        &self.timing
    }

    /// Sense and deliver: the first half of a tick released at `release_ns`.
    pub fn start_tick(&mut self, source: &mut impl CommandSource, release_ns: u64) {
        self.book.begin_tick();
        self.timing.clear();
        self.offers.clear();
        source.deliver(&self.world, release_ns);
    }

    /// Collect, settle misses, record, integrate: the second half.
    pub fn complete_tick(&mut self, source: &mut impl CommandSource, sink: &mut impl FrameSink) {
        let tick = self.world.tick();
        let t = self.world.time();
        source.collect(
            &mut Inbox {
                book: &mut self.book,
                log: &mut self.offers,
                tick,
                t,
            },
            &mut self.timing,
        );
        self.timing.misses = self.book.misses() as u32;
        self.book.settle(tick, t, self.world.bodies());
        self.record(sink, false);
        self.world.step(self.book.inputs());
    }

    fn record(&self, sink: &mut impl FrameSink, is_final: bool) {
        sink.record(&Settled {
            world: &self.world,
            book: &self.book,
            timing: &self.timing,
            offers: &self.offers,
            is_final,
        });
    }

    /// One whole tick released at `release_ns`.
    pub fn tick(
        &mut self,
        source: &mut impl CommandSource,
        sink: &mut impl FrameSink,
        release_ns: u64,
    ) {
        self.start_tick(source, release_ns);
        self.complete_tick(source, sink);
    }

    /// A tick physics itself could not serve on time (it was stalled: descheduled, stopped):
    /// the world moves on with the inputs applied last (the brake for a safe-stopped agent),
    /// nothing is sensed or collected, and no agent is charged a miss. The tick is recorded, so
    /// the time series has no gap, with `late_ns` (how late physics was for it) as its latency.
    pub fn coast_tick(&mut self, sink: &mut impl FrameSink, late_ns: u64) {
        self.timing.clear();
        self.offers.clear();
        self.timing.tick_latency_ns = late_ns;
        self.timing.coasted = true;
        self.book.coast(self.world.bodies());
        self.record(sink, false);
        self.world.step(self.book.inputs());
    }

    /// Records the final state and hands over the command book with its counts.
    pub fn finish(mut self, sink: &mut impl FrameSink) -> CommandBook {
        self.timing.clear();
        self.offers.clear();
        self.record(sink, true);
        self.book
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use swarm_model::messages::{Measurement, MESSAGE_FORMAT_VERSION};

    /// Answers every agent with a constant input, except `silent`, which never answers.
    struct Constant {
        measurements: Vec<Measurement>,
        silent: Option<usize>,
        delivered: u64,
    }

    impl CommandSource for Constant {
        fn deliver(&mut self, world: &World, _release_ns: u64) {
            for (i, m) in self.measurements.iter_mut().enumerate() {
                world.sense(i, m);
            }
            self.delivered += 1;
        }

        fn collect(&mut self, inbox: &mut Inbox<'_>, _timing: &mut TickTiming) {
            for (i, m) in self.measurements.iter().enumerate() {
                if Some(i) == self.silent {
                    continue;
                }
                assert_eq!(m.tick, inbox.tick(), "measured this tick");
                let c = Command {
                    format_version: MESSAGE_FORMAT_VERSION,
                    agent_id: m.agent_id,
                    tick: m.tick,
                    input: [0.1, 0.0, 0.0],
                    ..Command::default()
                };
                assert!(inbox.offer(i, &c, 0));
            }
        }
    }

    /// Keeps what it was given.
    #[derive(Default)]
    struct Log {
        ticks: Vec<(u64, Option<f64>, u32)>,
    }

    impl FrameSink for Log {
        fn record(&mut self, tick: &Settled<'_>) {
            let input = (!tick.is_final).then(|| tick.book.held()[0].input[0]);
            self.ticks
                .push((tick.world.tick(), input, tick.timing.misses));
            if !tick.is_final {
                assert_eq!(tick.offers.offers().len(), tick.world.len() - 1);
            }
        }
    }

    #[test]
    fn each_tick_senses_collects_settles_records_and_integrates_in_order() {
        let scenario = Scenario::from_toml(swarm_model::DEFAULT_SCENARIO, "t").unwrap();
        let n = scenario.agents.len();
        let mut pipeline = TickPipeline::new(&scenario, 3);
        let mut source = Constant {
            measurements: vec![Measurement::default(); n],
            silent: Some(n - 1),
            delivered: 0,
        };
        let mut log = Log::default();
        for _ in 0..5 {
            pipeline.tick(&mut source, &mut log, 0);
        }
        assert_eq!(source.delivered, 5);
        assert_eq!(pipeline.world().tick(), 5, "one integration step per tick");
        let book = pipeline.finish(&mut log);
        // Recorded before integrating: tick k's frame shows the world at tick k.
        let recorded: Vec<u64> = log.ticks.iter().map(|r| r.0).collect();
        assert_eq!(recorded, vec![0, 1, 2, 3, 4, 5]);
        assert_eq!(
            log.ticks[0].1,
            Some(0.1),
            "the accepted command is what is recorded"
        );
        assert_eq!(log.ticks[5].1, None, "the final state has no commands");
        assert!(
            log.ticks[..5].iter().all(|r| r.2 == 1),
            "one agent missed every tick"
        );
        assert_eq!(book.counts[0].accepted, 5);
        assert_eq!(book.counts[n - 1].deadline_misses, 5);
        assert!(
            book.is_safe_stopped(n - 1),
            "braked after 3 misses in a row"
        );
    }
}

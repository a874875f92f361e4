//! Supervision of a run's processes: reap every child, forward stop requests, and decide what an
//! agent process's failure means. Under `--restart on-failure` a crashed agent process, or a hung
//! one (alive, but none of its agents' commands accepted for `--hang-after`, or three times
//! that while it waited for a CPU: [`crate::processes::starvation`]; killed with SIGKILL), is
//! started again with the same command after a backoff, while physics keeps
//! ticking; its iceoryx2 resources are removed first, so the new process takes the same ports.
//! Every restart is timed: failure, detection, new process, first accepted command.

pub use crate::contract::restart::{FailureKind, Restart, RestartMode, RestartPolicy};

use crate::processes::blocked::blocked_in;
use crate::processes::budget::RestartBudget;
use crate::processes::chaos::{Chaos, Injection};
use crate::processes::launch::{
    check_binaries, describe, signal, spawn_agent, spawn_physics, stop_agents, AgentDeath,
    LaunchError, LaunchPlan,
};
use crate::processes::progress::PhysicsProgress;
use crate::processes::starvation::{cpu_wait_ns, hang_limit, sched_state, CpuWaitMark};
use agent::status::ProcessStatus;
use physics::liveness::{Liveness, LivenessReader, LIVENESS_FILE};
use std::process::{Child, ExitStatus};
use std::sync::Arc;
use std::time::{Duration, Instant};
use swarm_runtime::clock::now_ns;
use swarm_runtime::{ipc, signals};

/// Poll period of the supervisor: bounds how late a death is seen.
const POLL: Duration = Duration::from_millis(5);
/// How often the run's unsized shared-memory segments are swept. A process killed between
/// creating a segment and sizing it leaves it empty, and iceoryx2 0.10 waits for ever to open
/// an empty segment: physics, connecting to the process's successor, would hang on it
/// ([`swarm_runtime::ipc::domain::remove_unsized_segments`]).
const UNSIZED_SWEEP_EVERY: Duration = Duration::from_millis(20);
/// A restarted process that has not answered yet is not called hung before this (it is still
/// starting: reading the scenario, building controllers, connecting).
const STARTUP_GRACE: Duration = Duration::from_secs(2);
/// A process that answered for this long before failing restarts after the base backoff again.
const STABLE_AFTER: Duration = Duration::from_secs(1);
/// The backoff doubles on failures in a row, up to this.
const MAX_BACKOFF: Duration = Duration::from_secs(2);
/// Physics that records no tick for this long is hung (a lockstep tick waits at most 2 s for a
/// silent agent): it is killed, and the run ends as if it had died.
pub(crate) const PHYSICS_SILENT: Duration = Duration::from_secs(5);

/// What a monitor sees of a run while it goes.
#[derive(Clone, Copy)]
pub struct RunView<'a> {
    pub elapsed: Duration,
    /// Whether physics has started ticking.
    pub running: bool,
    pub physics_pid: u32,
    /// `(agent process index, pid)` of the agent processes alive.
    pub agent_pids: &'a [(usize, u32)],
    /// Every failure so far, in order.
    pub restarts: &'a [Restart],
    /// The misses explained so far (the runner fills it in).
    pub misses: Option<&'a crate::analysis::misses::MissSplit>,
}

/// How the processes ended.
#[derive(Debug)]
pub struct Supervision {
    pub physics_status: ExitStatus,
    /// Agent processes that died and were not restarted.
    pub agent_deaths: Vec<AgentDeath>,
    /// Every failure during the run, restarted or not.
    pub restarts: Vec<Restart>,
    /// Restarts per agent process.
    pub restart_counts: Vec<u32>,
    /// Agent processes that ignored SIGTERM and were killed.
    pub agents_killed: Vec<usize>,
    /// A stop request (Ctrl-C) arrived.
    pub interrupted: bool,
    /// The start-up was aborted because an agent process ended first.
    pub aborted_startup: bool,
    pub wall_time_s: f64,
    /// When the processes were launched (ns of `CLOCK_MONOTONIC`).
    pub started_ns: u64,
    /// When physics was seen to exit (ns of `CLOCK_MONOTONIC`).
    pub ended_ns: u64,
    /// Physics recorded no tick for [`PHYSICS_SILENT`] and was killed: when it went silent.
    pub physics_hung_since_ns: Option<u64>,
    /// Shared-memory segments that killed processes left empty, removed while the run went.
    pub unsized_segments_removed: usize,
    /// Silences past the hang threshold forgiven for a while as CPU starvation.
    pub starved_silences: u64,
}

/// Why and since when the supervisor killed a process.
#[derive(Clone, Debug)]
struct Killed {
    kind: FailureKind,
    injected: Option<Injection>,
    failed_ns: u64,
    failed_tick: u64,
    /// For a hang the supervisor found: what the silent process was doing.
    silence: Option<Silence>,
}

/// What a silent process was doing when it was killed as hung: its CPU wait during the
/// silence, its scheduler state and the system call it slept in (each `None` when the kernel
/// did not say).
#[derive(Clone, Debug)]
struct Silence {
    cpu_wait: Option<Duration>,
    state: Option<char>,
    syscall: Option<String>,
}

/// One agent process slot: the child now running, and its history.
struct Slot {
    child: Option<Child>,
    /// When the current process was started (ns).
    spawned_ns: u64,
    /// A restart is due at this instant.
    respawn_at: Option<Instant>,
    /// Failures in a row (for the backoff).
    streak: u32,
    restarts: u32,
    budget: RestartBudget,
    /// Set when the supervisor killed it: why, and since when it failed.
    killed_for: Option<Killed>,
    /// Index into `restarts` of the failure whose rejoin is awaited.
    awaiting: Option<usize>,
    /// Its agent indices.
    agents: std::ops::Range<usize>,
    /// The current process's CPU wait at its last answer seen.
    cpu_wait: CpuWaitMark,
    /// The last answer (ns) whose silence was forgiven as starvation, so it counts once.
    starved_since: u64,
}

/// Launches physics and the agent processes and supervises them to the end, calling `monitor`
/// every poll period.
pub fn launch_and_supervise(
    plan: &LaunchPlan,
    policy: &RestartPolicy,
    chaos: Option<Chaos>,
    monitor: &mut dyn FnMut(&RunView),
) -> Result<Supervision, LaunchError> {
    let mut s = Supervisor::start(plan, policy, chaos)?;
    let physics_status = loop {
        if let Ok(Some(status)) = s.physics.try_wait() {
            break status;
        }
        let liveness = s.watch_physics();
        let now = now_ns();
        if let (Some(c), Some(since)) = (s.chaos.as_mut(), s.running_since) {
            let tick = liveness.as_ref().map_or(0, |l| l.tick);
            inject(c, &mut s.slots, now.saturating_sub(since), tick);
        }
        for h in 0..s.slots.len() {
            s.check_agent(h, liveness.as_deref(), now);
        }
        for h in 0..s.slots.len() {
            s.respawn_if_due(h, liveness.as_deref());
            s.note_rejoin(h, liveness.as_deref());
        }
        s.sweep_unsized_segments();
        s.report_to(monitor);
        std::thread::sleep(POLL);
    };
    Ok(s.finish(physics_status))
}

/// The supervisor's state over a run: physics, each agent process's slot, and what happened.
struct Supervisor<'a> {
    plan: &'a LaunchPlan,
    policy: &'a RestartPolicy,
    chaos: Option<Chaos>,
    physics: Child,
    slots: Vec<Slot>,
    started: Instant,
    started_ns: u64,
    /// Ticks physics must serve without an agent's answer before it counts as hung.
    silent_ticks: u64,
    deaths: Vec<AgentDeath>,
    restarts: Vec<Restart>,
    interrupted: bool,
    aborted_startup: bool,
    running_since: Option<u64>,
    physics_progress: PhysicsProgress,
    physics_hung_since_ns: Option<u64>,
    liveness: LivenessReader,
    last_sweep: Instant,
    unsized_segments_removed: usize,
    starved_silences: u64,
}

impl<'a> Supervisor<'a> {
    /// Starts physics and every agent process; if one cannot be started, stops those that were.
    fn start(
        plan: &'a LaunchPlan,
        policy: &'a RestartPolicy,
        chaos: Option<Chaos>,
    ) -> Result<Supervisor<'a>, LaunchError> {
        check_binaries(plan)?;
        let (started, started_ns) = (Instant::now(), now_ns());
        let mut physics = spawn_physics(plan)?;
        let mut slots: Vec<Slot> = Vec::with_capacity(plan.processes());
        for h in 0..plan.processes() {
            let spawned_ns = now_ns();
            match spawn_agent(plan, h) {
                Ok(child) => slots.push(Slot {
                    child: Some(child),
                    spawned_ns,
                    respawn_at: None,
                    streak: 0,
                    restarts: 0,
                    budget: RestartBudget::new(policy.max_restarts, policy.restart_window),
                    killed_for: None,
                    awaiting: None,
                    agents: ipc::process_agents(plan.agents.len(), plan.agents_per_process, h),
                    cpu_wait: CpuWaitMark::default(),
                    starved_since: 0,
                }),
                Err(e) => {
                    signal(&physics, libc::SIGTERM);
                    let _ = physics.wait();
                    let mut children: Vec<Option<Child>> =
                        slots.iter_mut().map(|s| s.child.take()).collect();
                    stop_agents(&mut children);
                    return Err(e);
                }
            }
        }
        // Silence is counted in ticks physics served too, so that a stall of physics itself
        // (whose ticks are coasted: a live agent answers the first tick after it) is nobody's
        // hang. Half the ticks the hang limit spans: agents woken together after a stall of
        // physics, on a loaded machine, took longer than a tenth of 40 ms to answer; and while
        // physics serves every tick half the span comes before the limit itself, so detection
        // is no slower. In lockstep (a tick waits for a silent agent) one.
        let silent_ticks = if plan.lockstep {
            1
        } else {
            (policy.hang_after.as_nanos() as u64 / plan.period_ns.max(1) / 2).max(1)
        };
        Ok(Supervisor {
            plan,
            policy,
            chaos,
            physics,
            slots,
            started,
            started_ns,
            silent_ticks,
            deaths: Vec::new(),
            restarts: Vec::new(),
            interrupted: false,
            aborted_startup: false,
            running_since: None,
            physics_progress: PhysicsProgress::default(),
            liveness: LivenessReader::default(),
            physics_hung_since_ns: None,
            last_sweep: Instant::now(),
            unsized_segments_removed: 0,
            starved_silences: 0,
        })
    }

    /// Removes the run's segments killed processes left empty, before physics or a new
    /// process blocks on one.
    fn sweep_unsized_segments(&mut self) {
        if self.last_sweep.elapsed() < UNSIZED_SWEEP_EVERY {
            return;
        }
        self.last_sweep = Instant::now();
        self.unsized_segments_removed +=
            ipc::domain::remove_unsized_segments(&self.plan.run_id, ipc::UNSIZED_MIN_AGE).removed;
    }

    /// Passes a stop request on to physics, notes when it started running, reads its liveness
    /// and kills it when it has recorded no tick for [`PHYSICS_SILENT`].
    fn watch_physics(&mut self) -> Option<Arc<Liveness>> {
        if signals::stop_requested() && !self.interrupted {
            self.interrupted = true;
            signal(&self.physics, libc::SIGTERM);
        }
        let status_dir = &self.plan.status_dir;
        if self.running_since.is_none() && status_dir.join("physics-started").exists() {
            self.running_since = Some(now_ns());
        }
        let since = self.running_since?;
        let liveness = self.liveness.read(&status_dir.join(LIVENESS_FILE));
        let now = now_ns();
        let progress = liveness.as_ref().map(|l| (l.tick, l.work));
        let stuck_since = self.physics_progress.observe(progress, since, now);
        let stuck = now.saturating_sub(stuck_since) > PHYSICS_SILENT.as_nanos() as u64;
        if stuck && self.physics_hung_since_ns.is_none() && !self.interrupted {
            self.physics_hung_since_ns = Some(stuck_since);
            signal(&self.physics, libc::SIGKILL);
        }
        liveness
    }

    /// Reaps agent process `h` if it exited, or kills it if it hangs.
    fn check_agent(&mut self, h: usize, liveness: Option<&Liveness>, now: u64) {
        let Some(child) = self.slots[h].child.as_mut() else {
            return;
        };
        match child.try_wait() {
            Ok(Some(status)) => {
                let pid = child.id();
                self.slots[h].child = None;
                // Ctrl-C reached the whole process group: agents stop with physics.
                if !signals::stop_requested() {
                    self.on_exit(h, pid, status, liveness, now);
                }
            }
            Ok(None) => self.kill_if_hung(h, liveness, now),
            Err(_) => {}
        }
    }

    /// Records the exit of agent process `h` and schedules its restart, or its death when the
    /// policy gives none (a death before the run started aborts the start-up).
    fn on_exit(
        &mut self,
        h: usize,
        pid: u32,
        status: ExitStatus,
        liveness: Option<&Liveness>,
        now: u64,
    ) {
        let running = self.running_since.is_some();
        let tick = liveness.map_or(0, |l| l.tick);
        let slot = &mut self.slots[h];
        let killed = slot.killed_for.take().unwrap_or(Killed {
            kind: FailureKind::Crash,
            injected: None,
            failed_ns: now,
            failed_tick: tick,
            silence: None,
        });
        let may_restart = running
            && self.policy.mode == RestartMode::OnFailure
            && !self.interrupted
            && slot.budget.allow(now);
        let silence = killed.silence;
        self.restarts.push(Restart {
            process: h,
            agents: self.plan.process_ids(h),
            kind: killed.kind,
            injected: killed.injected,
            status: describe(status),
            failed_ns: killed.failed_ns,
            detected_ns: now,
            spawned_ns: None,
            startup: None,
            first_accepted_ns: None,
            first_accepted_tick: None,
            failed_tick: killed.failed_tick,
            detected_tick: tick,
            spawned_tick: None,
            detected_after_ms: ms_between(killed.failed_ns, now),
            spawned_after_ms: None,
            rejoined_after_ms: None,
            silence_cpu_wait_ms: silence
                .as_ref()
                .and_then(|s| s.cpu_wait)
                .map(|d| d.as_secs_f64() * 1e3),
            silence_state: silence.as_ref().and_then(|s| s.state),
            silence_syscall: silence.and_then(|s| s.syscall),
        });
        if may_restart {
            // A process that ran well restarts at once; failures in a row wait the backoff,
            // doubled each time.
            let stable = Duration::from_nanos(now.saturating_sub(slot.spawned_ns));
            slot.streak = if stable >= STABLE_AFTER {
                0
            } else {
                slot.streak + 1
            };
            let backoff = match slot.streak {
                0 => Duration::ZERO,
                n => self
                    .policy
                    .backoff
                    .saturating_mul(1 << (n - 1).min(16))
                    .min(MAX_BACKOFF.max(self.policy.backoff)),
            };
            slot.respawn_at = Some(Instant::now() + backoff);
            slot.awaiting = Some(self.restarts.len() - 1);
            return;
        }
        self.deaths.push(AgentDeath {
            process: h,
            agents: self.plan.process_ids(h),
            pid,
            after_s: self.started.elapsed().as_secs_f64(),
            status: describe(status),
            during_run: running,
        });
        if !running && !self.aborted_startup {
            // Physics would wait for this agent until its connect timeout.
            self.aborted_startup = true;
            signal(&self.physics, libc::SIGTERM);
        }
    }

    /// SIGKILLs agent process `h` when it is hung, noting why and since when. A process
    /// silent past the threshold that waited for a CPU meanwhile is starved, not hung, and is
    /// given longer.
    fn kill_if_hung(&mut self, h: usize, liveness: Option<&Liveness>, now: u64) {
        let slot = &mut self.slots[h];
        let (Some(l), Some(since), None, Some(child)) =
            (liveness, self.running_since, &slot.killed_for, &slot.child)
        else {
            return;
        };
        let pid = child.id();
        if let Some(answered_ns) = last_answer_ns(slot, l).filter(|&ns| ns > slot.spawned_ns) {
            slot.cpu_wait.note_answer(answered_ns, || cpu_wait_ns(pid));
        }
        let Some(silent_since) = hung(slot, l, since, now, self.policy, self.silent_ticks) else {
            return;
        };
        let quiet_for = Duration::from_nanos(now.saturating_sub(silent_since));
        let wait_now = cpu_wait_ns(pid);
        // `hung` has found it silent past the threshold; a starved process gets longer.
        let starved = slot.cpu_wait.starved(quiet_for, wait_now);
        if starved && quiet_for <= hang_limit(self.policy.hang_after, true) {
            if slot.starved_since != silent_since {
                slot.starved_since = silent_since;
                self.starved_silences += 1;
            }
            return;
        }
        let silence = Silence {
            cpu_wait: slot.cpu_wait.waited_since(wait_now),
            state: sched_state(pid),
            syscall: blocked_in(pid),
        };
        signal(child, libc::SIGKILL);
        // A hang chaos caused dates from its SIGSTOP.
        let stopped = self.chaos.as_mut().and_then(|c| c.take_stopped(h));
        slot.killed_for = Some(Killed {
            kind: FailureKind::Hang,
            injected: stopped.map(|_| Injection::Stop),
            failed_ns: stopped.map_or(silent_since, |(ns, _)| ns),
            failed_tick: stopped.map_or_else(|| last_answer_tick(slot, l), |(_, t)| t),
            silence: Some(silence),
        });
    }

    /// Starts agent process `h` again once its backoff has passed; one that cannot be started
    /// is lost like one past its budget, and said so.
    fn respawn_if_due(&mut self, h: usize, liveness: Option<&Liveness>) {
        let slot = &mut self.slots[h];
        if slot.respawn_at.is_none_or(|at| Instant::now() < at) || self.interrupted {
            return;
        }
        // The dead process is reaped: its node reads as dead and its ports are freed, so the
        // new one can take them (one publisher per service stays enforced). Not while a
        // segment it may have left half made is too young to tell: the next poll tries again.
        if let Ok(cleanup) = ipc::remove_dead_nodes(&self.plan.run_id) {
            self.unsized_segments_removed += cleanup.unsized_removed;
            if cleanup.deferred {
                return;
            }
        }
        slot.respawn_at = None;
        slot.spawned_ns = now_ns();
        slot.cpu_wait.reset();
        match spawn_agent(self.plan, h) {
            Ok(child) => {
                slot.child = Some(child);
                slot.restarts += 1;
                if let Some(k) = slot.awaiting {
                    let r = &mut self.restarts[k];
                    r.spawned_ns = Some(slot.spawned_ns);
                    r.spawned_tick = liveness.map(|l| l.tick);
                    r.spawned_after_ms = Some(ms_between(r.failed_ns, slot.spawned_ns));
                }
            }
            Err(e) => {
                slot.awaiting = None;
                self.deaths.push(AgentDeath {
                    process: h,
                    agents: self.plan.process_ids(h),
                    pid: 0,
                    after_s: self.started.elapsed().as_secs_f64(),
                    status: format!(
                        "could not be restarted: {}",
                        swarm_model::errors::DisplayChain(&e)
                    ),
                    during_run: true,
                });
            }
        }
    }

    /// Times the rejoin of restarted agent process `h` at its first accepted command.
    fn note_rejoin(&mut self, h: usize, liveness: Option<&Liveness>) {
        let slot = &mut self.slots[h];
        let (Some(k), Some(l), Some(_)) = (slot.awaiting, liveness, &slot.child) else {
            return;
        };
        if let Some((ns, tick)) = first_answer(slot, l) {
            let r = &mut self.restarts[k];
            r.first_accepted_ns = Some(ns);
            r.first_accepted_tick = Some(tick);
            r.rejoined_after_ms = Some(ms_between(r.failed_ns, ns));
            r.startup = ProcessStatus::read(&ProcessStatus::path(&self.plan.status_dir, h))
                .ok()
                .and_then(|s| s.startup);
            slot.awaiting = None;
        }
    }

    fn report_to(&self, monitor: &mut dyn FnMut(&RunView)) {
        let alive: Vec<(usize, u32)> = self
            .slots
            .iter()
            .enumerate()
            .filter_map(|(h, s)| s.child.as_ref().map(|c| (h, c.id())))
            .collect();
        monitor(&RunView {
            elapsed: self.started.elapsed(),
            running: self.running_since.is_some(),
            physics_pid: self.physics.id(),
            agent_pids: &alive,
            restarts: &self.restarts,
            misses: None,
        });
    }

    /// Stops the agent processes left and says what the run's processes did.
    fn finish(mut self, physics_status: ExitStatus) -> Supervision {
        let ended_ns = now_ns();
        let restart_counts = self.slots.iter().map(|s| s.restarts).collect();
        let mut children: Vec<Option<Child>> =
            self.slots.iter_mut().map(|s| s.child.take()).collect();
        let agents_killed = stop_agents(&mut children);
        Supervision {
            physics_status,
            agent_deaths: self.deaths,
            restarts: self.restarts,
            restart_counts,
            agents_killed,
            interrupted: self.interrupted,
            aborted_startup: self.aborted_startup,
            wall_time_s: self.started.elapsed().as_secs_f64(),
            started_ns: self.started_ns,
            ended_ns,
            physics_hung_since_ns: self.physics_hung_since_ns,
            unsized_segments_removed: self.unsized_segments_removed,
            starved_silences: self.starved_silences,
        }
    }
}

/// If the process in `slot` is hung, since when (ns): no command of its agents received, not
/// even a late one, for `hang_after` of wall time, nor in the last `silent_ticks` ticks that
/// physics served (so a stall of physics itself, whose ticks are coasted, is nobody's hang; and
/// a process whose answers come late, over a slow link or starved of CPU, is slow, not hung).
/// A process that has not answered since it started is given the start-up grace first.
fn hung(
    slot: &Slot,
    liveness: &Liveness,
    running_since: u64,
    now: u64,
    policy: &RestartPolicy,
    silent_ticks: u64,
) -> Option<u64> {
    let mut last_ns = 0;
    let mut silent = u64::MAX;
    for a in slot.agents.clone() {
        last_ns = last_ns.max(*liveness.last_heard_ns.get(a)?);
        silent = silent.min(*liveness.silent_ticks.get(a)?);
    }
    let (since, limit) = if last_ns > slot.spawned_ns {
        (last_ns, policy.hang_after)
    } else {
        let since = slot.spawned_ns.max(running_since);
        (since, policy.hang_after.max(STARTUP_GRACE))
    };
    let quiet_for = now.saturating_sub(since);
    (silent >= silent_ticks && quiet_for > limit.as_nanos() as u64).then_some(since)
}

/// `b - a` in ms.
fn ms_between(a_ns: u64, b_ns: u64) -> f64 {
    b_ns.saturating_sub(a_ns) as f64 / 1e6
}

/// The last tick at which any of the process's agents was accepted.
fn last_answer_tick(slot: &Slot, liveness: &Liveness) -> u64 {
    slot.agents
        .clone()
        .filter_map(|a| liveness.last_accepted_tick.get(a).copied().flatten())
        .max()
        .unwrap_or(0)
}

/// The last command of the process in `slot` that physics received, accepted or late (ns), if
/// any.
fn last_answer_ns(slot: &Slot, liveness: &Liveness) -> Option<u64> {
    slot.agents
        .clone()
        .filter_map(|a| liveness.last_heard_ns.get(a).copied())
        .filter(|&ns| ns > 0)
        .max()
}

/// The first command of the process in `slot` that physics accepted: its time and tick, where
/// its agents' current runs of answers began (exact, however late the liveness file is read).
fn first_answer(slot: &Slot, liveness: &Liveness) -> Option<(u64, u64)> {
    slot.agents
        .clone()
        .filter_map(|a| {
            let ns = *liveness.answering_since_ns.get(a)?;
            let tick = *liveness.answering_since_tick.get(a)?;
            (ns > slot.spawned_ns).then_some((ns, tick))
        })
        .min()
}

/// Sends the chaos schedule's due fault, if any, to a randomly chosen live agent process.
fn inject(chaos: &mut Chaos, slots: &mut [Slot], running_for_ns: u64, tick: u64) {
    let Some(injection) = chaos.due(running_for_ns) else {
        return;
    };
    let alive: Vec<usize> = (0..slots.len())
        .filter(|&h| {
            slots[h].child.is_some() && slots[h].killed_for.is_none() && !chaos.is_stopped(h)
        })
        .collect();
    if alive.is_empty() {
        return;
    }
    let h = alive[chaos.pick(alive.len())];
    let slot = &mut slots[h];
    let Some(child) = slot.child.as_ref() else {
        return;
    };
    let now = now_ns();
    match injection {
        Injection::Kill => {
            signal(child, libc::SIGKILL);
            slot.killed_for = Some(Killed {
                kind: FailureKind::Crash,
                injected: Some(Injection::Kill),
                failed_ns: now,
                failed_tick: tick,
                silence: None,
            });
        }
        // A stopped process is alive and silent: the hang detector finds and kills it; the
        // failure dates from the stop.
        Injection::Stop => {
            signal(child, libc::SIGSTOP);
            chaos.note_stopped(h, now, tick);
        }
    }
}

//! Supervision of a run's processes: reap every child, forward stop requests, and decide what an
//! agent process's failure means. Under `--restart on-failure` a crashed agent process, or a hung
//! one (alive, but none of its agents' commands accepted for `--hang-after`, killed with
//! SIGKILL), is started again with the same command after a backoff, while physics keeps
//! ticking; its iceoryx2 resources are removed first, so the new process takes the same ports.
//! Every restart is timed: failure, detection, new process, first accepted command.

pub use crate::contract::restart::{FailureKind, Restart, RestartMode, RestartPolicy};

use crate::processes::chaos::{Chaos, Injection};
use crate::processes::launch::{
    check_binaries, describe, signal, spawn_agent, spawn_physics, stop_agents, AgentDeath,
    LaunchError, LaunchPlan,
};
use agent::status::HostStatus;
use physics::liveness::Liveness;
use std::process::{Child, ExitStatus};
use std::time::{Duration, Instant};
use swarm_runtime::clock::now_ns;
use swarm_runtime::{ipc, signals};

/// Poll period of the supervisor: bounds how late a death is seen.
const POLL: Duration = Duration::from_millis(5);
/// A restarted process that has not answered yet is not called hung before this (it is still
/// starting: reading the scenario, building controllers, connecting).
const STARTUP_GRACE: Duration = Duration::from_secs(2);
/// A process that answered for this long before failing restarts after the base backoff again.
const STABLE_AFTER: Duration = Duration::from_secs(1);
/// The backoff doubles on failures in a row, up to this.
const MAX_BACKOFF: Duration = Duration::from_secs(2);
/// Physics that records no tick for this long is hung (a lockstep tick waits at most 2 s for a
/// silent agent): it is killed, and the run ends as if it had died.
const PHYSICS_SILENT: Duration = Duration::from_secs(5);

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
    /// When physics was seen to exit (ns of `CLOCK_MONOTONIC`).
    pub ended_ns: u64,
    /// Physics recorded no tick for [`PHYSICS_SILENT`] and was killed: when it went silent.
    pub physics_hung_since_ns: Option<u64>,
}

/// Why and since when the supervisor killed a process.
#[derive(Clone, Copy, Debug)]
struct Killed {
    kind: FailureKind,
    injected: Option<Injection>,
    failed_ns: u64,
    failed_tick: u64,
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
    /// Set when the supervisor killed it: why, and since when it failed.
    killed_for: Option<Killed>,
    /// Index into `restarts` of the failure whose rejoin is awaited.
    awaiting: Option<usize>,
    /// Its agent indices.
    agents: std::ops::Range<usize>,
}

/// Launches physics and the agent processes and supervises them to the end, calling `monitor`
/// every poll period.
pub fn launch_and_supervise(
    plan: &LaunchPlan,
    policy: &RestartPolicy,
    mut chaos: Option<Chaos>,
    monitor: &mut dyn FnMut(&RunView),
) -> Result<Supervision, LaunchError> {
    check_binaries(plan)?;
    let started = Instant::now();
    let mut physics = spawn_physics(plan)?;
    let mut slots: Vec<Slot> = Vec::with_capacity(plan.hosts());
    for h in 0..plan.hosts() {
        let spawned_ns = now_ns();
        match spawn_agent(plan, h) {
            Ok(child) => slots.push(Slot {
                child: Some(child),
                spawned_ns,
                respawn_at: None,
                streak: 0,
                restarts: 0,
                killed_for: None,
                awaiting: None,
                agents: ipc::host_agents(plan.agents.len(), plan.agents_per_process, h),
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

    // Silence is counted in ticks physics served too, so that a stall of physics itself (whose
    // ticks are coasted: a live agent answers the first tick after it) is nobody's hang. A tenth
    // of the ticks the hang limit spans is plenty for that, and does not slow detection when
    // physics, loaded, coasts many ticks; in lockstep (a tick waits for a silent agent) one.
    let silent_ticks = if plan.lockstep {
        1
    } else {
        (policy.hang_after.as_nanos() as u64 / plan.period_ns.max(1) / 10).max(1)
    };
    let marker = plan.status_dir.join("physics-started");
    let liveness_path = plan.status_dir.join("liveness.json");
    let mut deaths = Vec::new();
    let mut restarts: Vec<Restart> = Vec::new();
    let mut interrupted = false;
    let mut aborted_startup = false;
    let mut running_since: Option<u64> = None;
    // The last liveness tick seen and since when it has not moved.
    let mut physics_progress: Option<(u64, u64)> = None;
    let mut physics_hung_since_ns = None;
    let physics_status = loop {
        if let Ok(Some(status)) = physics.try_wait() {
            break status;
        }
        if signals::stop_requested() && !interrupted {
            interrupted = true;
            signal(&physics, libc::SIGTERM);
        }
        if running_since.is_none() && marker.exists() {
            running_since = Some(now_ns());
        }
        let running = running_since.is_some();
        let liveness = if running {
            Liveness::read(&liveness_path).ok()
        } else {
            None
        };
        let now = now_ns();
        if let Some(since) = running_since {
            let tick = liveness.as_ref().map(|l| l.tick);
            match (physics_progress, tick) {
                (Some((seen, _)), Some(t)) if t == seen => {}
                (None, None) => physics_progress = Some((u64::MAX, since)),
                (_, t) => physics_progress = Some((t.unwrap_or(u64::MAX), now)),
            }
            let stuck_since = physics_progress.map_or(now, |(_, at)| at);
            let stuck = now.saturating_sub(stuck_since) > PHYSICS_SILENT.as_nanos() as u64;
            if stuck && physics_hung_since_ns.is_none() && !interrupted {
                physics_hung_since_ns = Some(stuck_since);
                signal(&physics, libc::SIGKILL);
            }
        }
        if let (Some(c), Some(since)) = (chaos.as_mut(), running_since) {
            let tick = liveness.as_ref().map_or(0, |l| l.tick);
            inject(c, &mut slots, now.saturating_sub(since), tick);
        }
        for (h, slot) in slots.iter_mut().enumerate() {
            let Some(child) = slot.child.as_mut() else {
                continue;
            };
            match child.try_wait() {
                Ok(Some(status)) => {
                    let pid = child.id();
                    slot.child = None;
                    if signals::stop_requested() {
                        // Ctrl-C reached the whole process group: agents stop with physics.
                        continue;
                    }
                    let tick = liveness.as_ref().map_or(0, |l| l.tick);
                    let killed = slot.killed_for.take().unwrap_or(Killed {
                        kind: FailureKind::Crash,
                        injected: None,
                        failed_ns: now,
                        failed_tick: tick,
                    });
                    let may_restart = running
                        && policy.mode == RestartMode::OnFailure
                        && slot.restarts < policy.max_restarts
                        && !interrupted;
                    restarts.push(Restart {
                        host: h,
                        agents: plan.host_ids(h),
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
                    });
                    if may_restart {
                        // A process that ran well restarts at once; failures in a row wait
                        // the backoff, doubled each time.
                        let stable = Duration::from_nanos(now.saturating_sub(slot.spawned_ns));
                        slot.streak = if stable >= STABLE_AFTER {
                            0
                        } else {
                            slot.streak + 1
                        };
                        let backoff = match slot.streak {
                            0 => Duration::ZERO,
                            n => policy
                                .backoff
                                .saturating_mul(1 << (n - 1).min(16))
                                .min(MAX_BACKOFF.max(policy.backoff)),
                        };
                        slot.respawn_at = Some(Instant::now() + backoff);
                        slot.awaiting = Some(restarts.len() - 1);
                        continue;
                    }
                    deaths.push(AgentDeath {
                        host: h,
                        agents: plan.host_ids(h),
                        pid,
                        after_s: started.elapsed().as_secs_f64(),
                        status: describe(status),
                        during_run: running,
                    });
                    if !running && !aborted_startup {
                        // Physics would wait for this agent until its connect timeout.
                        aborted_startup = true;
                        signal(&physics, libc::SIGTERM);
                    }
                }
                Ok(None) => {
                    if slot.killed_for.is_none() {
                        if let (Some(l), Some(since)) = (&liveness, running_since) {
                            let silent = hung(slot, l, since, now, policy, silent_ticks);
                            if let (Some(silent_since), Some(child)) = (silent, &slot.child) {
                                signal(child, libc::SIGKILL);
                                // A hang chaos caused dates from its SIGSTOP.
                                let stopped = chaos.as_mut().and_then(|c| c.take_stopped(h));
                                slot.killed_for = Some(Killed {
                                    kind: FailureKind::Hang,
                                    injected: stopped.map(|_| Injection::Stop),
                                    failed_ns: stopped.map_or(silent_since, |(ns, _)| ns),
                                    failed_tick: stopped
                                        .map_or_else(|| last_answer_tick(slot, l), |(_, t)| t),
                                });
                            }
                        }
                    }
                }
                Err(_) => {}
            }
        }
        for (h, slot) in slots.iter_mut().enumerate() {
            if slot.respawn_at.is_some_and(|at| Instant::now() >= at) && !interrupted {
                slot.respawn_at = None;
                // The dead process is reaped: its node reads as dead and its ports are freed,
                // so the new one can take them (one publisher per service stays enforced).
                let _ = ipc::remove_dead_nodes();
                slot.spawned_ns = now_ns();
                match spawn_agent(plan, h) {
                    Ok(child) => {
                        slot.child = Some(child);
                        slot.restarts += 1;
                        if let Some(k) = slot.awaiting {
                            let r = &mut restarts[k];
                            r.spawned_ns = Some(slot.spawned_ns);
                            r.spawned_tick = liveness.as_ref().map(|l| l.tick);
                            r.spawned_after_ms = Some(ms_between(r.failed_ns, slot.spawned_ns));
                        }
                    }
                    // The process cannot be started again: it is lost like one past its
                    // budget, and said so.
                    Err(e) => {
                        slot.awaiting = None;
                        deaths.push(AgentDeath {
                            host: h,
                            agents: plan.host_ids(h),
                            pid: 0,
                            after_s: started.elapsed().as_secs_f64(),
                            status: format!("could not be restarted: {:#}", anyhow::Error::new(e)),
                            during_run: true,
                        });
                    }
                }
            }
            if let (Some(k), Some(l)) = (slot.awaiting, &liveness) {
                if slot.child.is_some() {
                    if let Some((ns, tick)) = first_answer(slot, l) {
                        let r = &mut restarts[k];
                        r.first_accepted_ns = Some(ns);
                        r.first_accepted_tick = Some(tick);
                        r.rejoined_after_ms = Some(ms_between(r.failed_ns, ns));
                        r.startup = HostStatus::read(&HostStatus::path(&plan.status_dir, h))
                            .ok()
                            .and_then(|s| s.startup);
                        slot.awaiting = None;
                    }
                }
            }
        }
        let alive: Vec<(usize, u32)> = slots
            .iter()
            .enumerate()
            .filter_map(|(h, s)| s.child.as_ref().map(|c| (h, c.id())))
            .collect();
        monitor(&RunView {
            elapsed: started.elapsed(),
            running,
            physics_pid: physics.id(),
            agent_pids: &alive,
            restarts: &restarts,
            misses: None,
        });
        std::thread::sleep(POLL);
    };
    let ended_ns = now_ns();
    let restart_counts = slots.iter().map(|s| s.restarts).collect();
    let mut children: Vec<Option<Child>> = slots.iter_mut().map(|s| s.child.take()).collect();
    let agents_killed = stop_agents(&mut children);
    Ok(Supervision {
        physics_status,
        agent_deaths: deaths,
        restarts,
        restart_counts,
        agents_killed,
        interrupted,
        aborted_startup,
        wall_time_s: started.elapsed().as_secs_f64(),
        ended_ns,
        physics_hung_since_ns,
    })
}

/// If the process in `slot` is hung, since when (ns): none of its agents' commands accepted for
/// `hang_after` of wall time, nor in the last `silent_ticks` ticks that physics served (so a
/// stall of physics itself, whose ticks are coasted, is nobody's hang). A process that has not
/// answered since it started is given the start-up grace first.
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
        last_ns = last_ns.max(*liveness.last_accepted_ns.get(a)?);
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

/// The first command of the process in `slot` that physics accepted: its time and tick.
fn first_answer(slot: &Slot, liveness: &Liveness) -> Option<(u64, u64)> {
    slot.agents
        .clone()
        .filter_map(|a| {
            let ns = *liveness.last_accepted_ns.get(a)?;
            let tick = (*liveness.last_accepted_tick.get(a)?)?;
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

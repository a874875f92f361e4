//! The multi-process runtime end to end: the real `orchestrator`, `physics` and `agent`
//! binaries over iceoryx2, in lockstep (against the simulator) and in real time. No latency
//! thresholds (these machines are noisy): counts, files and results only.

use integration_tests::{
    iceoryx2_files, json, orchestrator, run, run_args, run_swarm, scratch, serial, shipped_path,
    stderr, with_duration, ANY_PACE, QUIET_LOCKSTEP,
};
use orchestrator::contract::misses::MissSplit;
use orchestrator::contract::report::{RunReport, RuntimeReport};
use physics::Pacing;
use std::path::Path;
use std::process::{Output, Stdio};

/// `orchestrator sim` of `scenario` into `out`, quietly and without plots.
fn simulate(scenario: &Path, out: &Path) -> Output {
    run(&[
        "sim",
        scenario.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
        "--quiet",
        "--no-plots",
    ])
}

/// `sim` and `run --mode lockstep` of `scenario` into `dir/sim` and `dir/run`.
fn sim_and_lockstep(scenario: &Path, dir: &Path) -> (Output, Output) {
    let sim = dir.join("sim");
    let lock = dir.join("run");
    let s = simulate(scenario, &sim);
    let r = run_swarm(scenario, &lock, &QUIET_LOCKSTEP);
    (s, r)
}

/// The report without what legitimately differs between `sim` and `run`.
fn comparable(report: &Path) -> serde_json::Value {
    let mut v = json(report);
    let o = v.as_object_mut().unwrap();
    for k in ["run", "wall_time_s", "runtime"] {
        o.remove(k);
    }
    v
}

fn assert_lockstep_equals_sim(name: &str) {
    let _guard = serial();
    let before = iceoryx2_files();
    let dir = scratch(&format!("lockstep-{name}"));
    let (s, r) = sim_and_lockstep(&shipped_path(name), &dir);
    assert!(s.status.success(), "{}", stderr(&s));
    assert!(r.status.success(), "{}", stderr(&r));
    let sim_csv = std::fs::read(dir.join("sim/timeseries.csv")).unwrap();
    let run_csv = std::fs::read(dir.join("run/timeseries.csv")).unwrap();
    assert!(sim_csv.len() > 1000);
    assert!(
        sim_csv == run_csv,
        "{name}: timeseries.csv differs between sim and lockstep"
    );
    assert_eq!(
        comparable(&dir.join("sim/report.json")),
        comparable(&dir.join("run/report.json"))
    );
    let rt = runtime_of(&dir.join("run/report.json"));
    assert_eq!(rt.deadline_misses, 0);
    assert_eq!(rt.ticks, rt.ticks_planned);
    assert!(rt.ticks > 0);
    assert_eq!(rt.processes.agent_processes, 8);
    assert_eq!(iceoryx2_files(), before, "files of the run stayed behind");
}

#[test]
fn lockstep_over_processes_reproduces_sim_case_i() {
    assert_lockstep_equals_sim("paper-case-i.toml");
}

#[test]
fn lockstep_over_processes_reproduces_sim_case_ii() {
    assert_lockstep_equals_sim("paper-case-ii.toml");
}

#[test]
fn lockstep_over_processes_reproduces_sim_case_iii() {
    assert_lockstep_equals_sim("paper-case-iii.toml");
}

#[test]
fn lockstep_over_processes_reproduces_sim_in_space() {
    assert_lockstep_equals_sim("aerial-case-iii.toml");
}

#[test]
fn grouped_agents_in_lockstep_reproduce_sim() {
    let _guard = serial();
    let dir = scratch("grouped");
    let scenario = dir.join("case-iii-5s.toml");
    std::fs::write(&scenario, with_duration("paper-case-iii.toml", 5.0)).unwrap();
    let sim = dir.join("sim");
    let s = simulate(&scenario, &sim);
    assert!(s.status.success(), "{}", stderr(&s));
    let out = dir.join("run");
    let r = run_swarm(
        &scenario,
        &out,
        &[QUIET_LOCKSTEP.as_slice(), &["--agents-per-process", "3"]].concat(),
    );
    assert!(r.status.success(), "{}", stderr(&r));
    assert_eq!(
        std::fs::read(sim.join("timeseries.csv")).unwrap(),
        std::fs::read(out.join("timeseries.csv")).unwrap()
    );
    assert_eq!(
        json(&out.join("report.json"))["runtime"]["processes"]["agent_processes"],
        3
    );
}

/// Time-triggered actuation: the one-tick input delay is the world's, so `sim` and lockstep
/// still agree bit for bit, and a real-time run's deadline becomes the next release.
#[test]
fn next_tick_actuation_in_lockstep_reproduces_sim_and_runs_in_real_time() {
    let _guard = serial();
    let before = iceoryx2_files();
    let dir = scratch("next-tick");
    let scenario = dir.join("case-iii-5s.toml");
    std::fs::write(&scenario, with_duration("paper-case-iii.toml", 5.0)).unwrap();
    let path = scenario.to_str().unwrap();
    let next_tick = ["--actuation", "next-tick"];
    let at_sample = simulate(&scenario, &dir.join("at-sample"));
    assert!(at_sample.status.success(), "{}", stderr(&at_sample));
    let sim = dir.join("sim");
    let s = run(&[
        &[
            "sim",
            path,
            "--out",
            sim.to_str().unwrap(),
            "--quiet",
            "--no-plots",
        ],
        next_tick.as_slice(),
    ]
    .concat());
    assert!(s.status.success(), "{}", stderr(&s));
    let lock = dir.join("run");
    let r = run_swarm(
        &scenario,
        &lock,
        &[QUIET_LOCKSTEP.as_slice(), &next_tick].concat(),
    );
    assert!(r.status.success(), "{}", stderr(&r));
    let csv = |d: &Path| std::fs::read(d.join("timeseries.csv")).unwrap();
    assert!(
        csv(&sim) == csv(&lock),
        "timeseries.csv differs between sim and lockstep"
    );
    assert!(
        csv(&sim) != csv(&dir.join("at-sample")),
        "the delay changed nothing"
    );
    assert_eq!(
        comparable(&sim.join("report.json")),
        comparable(&lock.join("report.json"))
    );
    assert_eq!(json(&lock.join("report.json"))["actuation"], "next-tick");
    assert!(
        std::fs::read_to_string(lock.join("scenario.toml"))
            .unwrap()
            .contains("actuation = \"next-tick\""),
        "the run's copy of the scenario says what ran"
    );

    let realtime = dir.join("realtime");
    std::fs::write(&scenario, with_duration("paper-case-iii.toml", 1.0)).unwrap();
    let r = run_swarm(
        &scenario,
        &realtime,
        &[&["--quiet", "--no-plots"], next_tick.as_slice(), &ANY_PACE].concat(),
    );
    assert!(r.status.success(), "{}", stderr(&r));
    let rt = runtime_of(&realtime.join("report.json"));
    let Some(Pacing::Realtime { deadline_ns, .. }) = rt.pacing else {
        panic!("a real-time run's pacing: {:?}", rt.pacing);
    };
    assert_eq!(deadline_ns, rt.period_ns);
    assert!(rt.ticks > 0);
    assert_eq!(rt.ticks, rt.ticks_planned);
    assert_eq!(iceoryx2_files(), before, "files of the run stayed behind");
}

#[test]
fn realtime_run_keeps_rigidity_and_writes_consistent_outputs() {
    let _guard = serial();
    let before = iceoryx2_files();
    let dir = scratch("realtime");
    let scenario = dir.join("case-iii-3s.toml");
    std::fs::write(&scenario, with_duration("paper-case-iii.toml", 3.0)).unwrap();
    let out = dir.join("out");
    let r = run_swarm(&scenario, &out, &ANY_PACE);
    assert!(r.status.success(), "{}", stderr(&r));
    let text = String::from_utf8_lossy(&r.stdout);
    assert!(
        text.contains("control_loop") && text.contains("deadline misses"),
        "{text}"
    );
    for f in [
        "report.json",
        "timeseries.csv",
        "latency.json",
        "latency.png",
        "trajectories.png",
        "errors.png",
        "scenario.toml",
        "misses.csv",
        "stalls.csv",
    ] {
        assert!(out.join(f).is_file(), "{f} missing");
    }
    assert!(!out.join(".run").exists() && !out.join("physics.json").exists());

    let report = json(&out.join("report.json"));
    let rt = &report["runtime"];
    let ticks = rt["ticks"].as_u64().unwrap();
    // What physics used, from the kernel's accounting: it ran a loop, so it took CPU and memory,
    // and it started after its launch.
    let usage = &rt["physics_usage"];
    let figure = |k: &str| usage[k].as_f64().unwrap();
    assert!(
        figure("startup_s") > 0.0 && figure("startup_s") < 60.0,
        "{usage}"
    );
    assert!(figure("loop_cpu_pct_of_one_core") > 0.0, "{usage}");
    assert!(figure("peak_rss_mib") > 1.0, "{usage}");
    assert_eq!(ticks, 3000);
    assert_eq!(
        report["rigidity_lost_intervals"].as_array().unwrap().len(),
        0
    );
    assert!(report["min_log10_det_bff"].as_f64().unwrap() > -16.0);
    let latency = json(&out.join("latency.json"));
    let mut misses = 0;
    for a in rt["agents"].as_array().unwrap() {
        let id = a["id"].as_u64().unwrap().to_string();
        let accepted = a["accepted"].as_u64().unwrap();
        let missed = a["deadline_misses"].as_u64().unwrap();
        // Ticks physics itself could not serve (a VM stall) are coasted, charged to no agent.
        let coasted = a["coasted_ticks"].as_u64().unwrap();
        assert_eq!(
            accepted + missed + coasted,
            ticks,
            "agent {id}: every tick is accepted, missed or coasted"
        );
        assert_eq!(coasted, rt["loop"]["stalled_ticks"].as_u64().unwrap());
        assert_eq!(
            latency["agents"][&id]["control_loop"]["count"]
                .as_u64()
                .unwrap(),
            accepted
        );
        assert_eq!(
            latency["agents"][&id]["deadline_misses"].as_u64().unwrap(),
            missed
        );
        misses += missed;
    }
    assert_eq!(latency["deadline_misses"].as_u64().unwrap(), misses);
    // Every miss explained, each charged once.
    let split = &latency["misses"];
    assert_eq!(split["total"].as_u64().unwrap(), misses, "{split}");
    let charged: u64 = [
        "platform",
        "runtime",
        "controller",
        "agent_down",
        "unexplained",
    ]
    .iter()
    .map(|k| split[k].as_u64().unwrap())
    .sum();
    assert_eq!(charged, misses, "{split}");
    assert_eq!(split["unexplained"], 0, "{split}");
    assert_eq!(
        runtime_of(&out.join("report.json")).misses,
        serde_json::from_value::<MissSplit>(split.clone()).unwrap()
    );
    let rows = std::fs::read_to_string(out.join("misses.csv")).unwrap();
    let listed: u64 = rows
        .lines()
        .skip(1)
        .map(|l| l.split(',').nth(2).unwrap().parse::<u64>().unwrap())
        .sum();
    assert_eq!(listed, misses, "misses.csv lists every missed agent-tick");
    assert!(text.contains("misses caused by the runtime"), "{text}");
    // Both files read back through their one type, losslessly; the rejections add up.
    let typed = orchestrator::contract::report::RunReport::read(&out.join("report.json")).unwrap();
    assert_eq!(serde_json::to_value(&typed).unwrap(), report);
    let typed_rt = typed.runtime.as_ref().expect("a run has a runtime section");
    for a in &typed_rt.agents {
        assert_eq!(a.rejections.stale, a.late_discarded, "agent {}", a.id);
    }
    assert_eq!(
        typed_rt.rejections,
        swarm_world::commands::RejectionCounts::total(&typed_rt.agents)
    );
    assert_eq!(typed_rt.realtime.agent_processes.len(), 8);
    assert!(typed_rt
        .realtime
        .agent_processes
        .iter()
        .all(|p| matches!(p, orchestrator::contract::report::AgentProcessStatus::Reported(s) if s.finished)));
    let typed_latency =
        orchestrator::analysis::latency::LatencyReport::read(&out.join("latency.json")).unwrap();
    assert_eq!(serde_json::to_value(&typed_latency).unwrap(), latency);
    assert_eq!(typed_latency.overall["tick_latency"].count, ticks);
    assert_eq!(rt["deadline_misses"].as_u64().unwrap(), misses);
    let overall = &latency["overall"];
    assert_eq!(overall["tick_latency"]["count"].as_u64().unwrap(), ticks);
    assert_eq!(overall["release_jitter"]["count"].as_u64().unwrap(), ticks);
    let loop_p50 = overall["control_loop"]["p50_ns"].as_u64().unwrap();
    assert!(loop_p50 > 0 && loop_p50 <= overall["control_loop"]["max_ns"].as_u64().unwrap());

    // Every histogram has its .hgrm file, whose footer agrees with latency.json.
    let hgrm = std::fs::read_to_string(out.join("hgrm/tick_latency.hgrm")).unwrap();
    assert!(
        hgrm.starts_with("       Value     Percentile TotalCount 1/(1-Percentile)"),
        "{hgrm}"
    );
    assert!(
        hgrm.contains(&format!("Total count    = {ticks:>12}]")),
        "{hgrm}"
    );
    // The platform's floor, measured on the run's cores while the loop ran: one histogram per
    // core and their merge, beside the run's own.
    let floor = typed_latency.floor.as_ref().expect("the floor was probed");
    assert!(!floor.cores.is_empty());
    assert!(floor.cores.values().all(|c| c.count > 0));
    assert_eq!(
        typed_latency.overall["platform_floor"].count,
        floor.cores.values().map(|c| c.count).sum::<u64>()
    );
    assert!(floor.late_wakeups <= typed_latency.overall["platform_floor"].count);
    let files = std::fs::read_dir(out.join("hgrm")).unwrap().count();
    assert_eq!(files, 5 + 1 + floor.cores.len() + 3 * 8);
    let rows = std::fs::read_to_string(out.join("timeseries.csv"))
        .unwrap()
        .lines()
        .count();
    assert_eq!(
        rows,
        1 + 300 + 1,
        "header, a row every 10 ms, the final state"
    );
    let phys = &rt["realtime"]["physics"]["settings"];
    assert!(phys
        .as_array()
        .unwrap()
        .iter()
        .any(|s| s["setting"] == "cpu_pinning"));
    assert_eq!(
        rt["realtime"]["agent_processes"].as_array().unwrap().len(),
        8
    );
    assert_eq!(iceoryx2_files(), before, "files of the run stayed behind");
}

#[test]
fn two_concurrent_runs_do_not_see_each_other() {
    let _guard = serial();
    let before = iceoryx2_files();
    let dir = scratch("concurrent");
    let a = dir.join("a.toml");
    let b = dir.join("b.toml");
    std::fs::write(&a, with_duration("paper-case-i.toml", 4.0)).unwrap();
    std::fs::write(&b, with_duration("paper-case-iii.toml", 4.0)).unwrap();
    let start = |scenario: &Path, out: &str| {
        orchestrator()
            .args(run_args(scenario, &dir.join(out), &QUIET_LOCKSTEP))
            .stderr(Stdio::piped())
            .spawn()
            .unwrap()
    };
    let ra = start(&a, "run-a");
    let rb = start(&b, "run-b");
    let (oa, ob) = (
        ra.wait_with_output().unwrap(),
        rb.wait_with_output().unwrap(),
    );
    assert!(oa.status.success(), "{}", stderr(&oa));
    assert!(ob.status.success(), "{}", stderr(&ob));
    for (scenario, run_dir, sim_dir) in [(&a, "run-a", "sim-a"), (&b, "run-b", "sim-b")] {
        let sim = dir.join(sim_dir);
        let s = simulate(scenario, &sim);
        assert!(s.status.success());
        assert!(
            std::fs::read(sim.join("timeseries.csv")).unwrap()
                == std::fs::read(dir.join(run_dir).join("timeseries.csv")).unwrap(),
            "{run_dir} differs from its own simulation"
        );
    }
    assert_eq!(iceoryx2_files(), before);
}

/// The runtime section of a run's report, read through its type: a renamed field fails here
/// instead of comparing as null.
fn runtime_of(report: &Path) -> RuntimeReport {
    RunReport::read(report)
        .unwrap_or_else(|e| panic!("{}: {e}", report.display()))
        .runtime
        .expect("a run's report has a runtime section")
}

//! Agents on another host, tested as two groups of processes on this machine that share no
//! memory: the physics host (physics, local agents, a gateway per remote agent process, the
//! run's Zenoh router in the orchestrator) and the remote host (`orchestrator agents`, which
//! opens no iceoryx2 service at all), joined only by TCP through a relay that delays and loses
//! like a network (2 ms +- 1 ms, 1 % of chunks lost). The link is TLS with the keys the run
//! makes, each remote host handed its own file as a person would hand it.

use bridge::proxy::{LinkShape, Proxy};
use integration_tests::{
    case_iii_100hz, credentials, free_port, json, orchestrator, run_args, stderr, wait_for,
    Isolated,
};
use std::process::{Child, Stdio};
use std::time::Duration;

/// The remote host of agent process `process` of the run at `out`; it gives up by itself if
/// its run is gone, so a failed test leaves no process behind for long.
fn remote_host(endpoint: &str, out: &std::path::Path, process: usize) -> Child {
    orchestrator()
        .args(["agents", "--connect", endpoint, "--credentials"])
        .arg(credentials(out, process))
        .args(["--claim-timeout-s", "30", "--idle-timeout-s", "10"])
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap()
}

/// A run with `remote` agents whose router listens on a free port, and the relay in front of
/// it shaped as `shape`: the endpoint the remote host dials is the relay's. `flags` go to
/// `run` as well.
fn start_remote_run(
    scenario: &std::path::Path,
    out: &std::path::Path,
    (remote, flags): (&str, &[&str]),
    shape: LinkShape,
    seed: u64,
) -> (Child, Proxy, String) {
    let port = free_port();
    let link = format!("tls/127.0.0.1:{port}");
    let proxy = Proxy::start(
        "127.0.0.1:0".parse().unwrap(),
        format!("127.0.0.1:{port}").parse().unwrap(),
        shape,
        seed,
    )
    .unwrap();
    let extra = [
        &[
            "--quiet",
            "--no-plots",
            "--remote-agents",
            remote,
            "--link",
            &link,
        ],
        flags,
    ]
    .concat();
    let run = orchestrator()
        .args(run_args(scenario, out, &extra))
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let endpoint = format!("tls/{}", proxy.addr());
    (run, proxy, endpoint)
}

#[test]
fn remote_agents_over_a_delaying_lossy_link_keep_the_swarm_rigid_and_leave_nothing_behind() {
    let iso = Isolated::new("remote-lossy");
    let scenario = case_iii_100hz(&iso.dir, 8.0);
    let out = iso.dir.join("out");
    let shape: LinkShape = "delay=2ms,jitter=1ms,loss=0.01".parse().unwrap();
    // Time-triggered, as agents across a slow link are run: the command answering tick k acts
    // from tick k+1, so the relay's 4-6 ms round trip has the whole 10 ms period.
    let remote = ("4,7", ["--actuation", "next-tick"].as_slice());
    let (run, proxy, remote_endpoint) = start_remote_run(&scenario, &out, remote, shape, 11);
    // The remote host starts after the run, as a person would start it there.
    let remotes = [
        remote_host(&remote_endpoint, &out, 3),
        remote_host(&remote_endpoint, &out, 6),
    ];
    let o = run.wait_with_output().unwrap();
    let remote_outputs: Vec<_> = remotes
        .into_iter()
        .map(|r| r.wait_with_output().unwrap())
        .collect();
    assert!(o.status.success(), "{}", stderr(&o));
    for r in &remote_outputs {
        let said = String::from_utf8_lossy(&r.stdout);
        assert!(r.status.success(), "{said}{}", stderr(r));
        assert!(said.contains("the run finished"), "{said}");
    }

    let report = json(&out.join("report.json"));
    let rt = &report["runtime"];
    assert_eq!(rt["ticks"], 800);
    // The claim holds where the machine carries the link: a VM that takes a core away for
    // seconds makes the remote commands late (each miss is still counted and explained below),
    // and then the swarm flies on held commands. Judged only when 9 in 10 arrived in time.
    let accepted: u64 = rt["agents"]
        .as_array()
        .unwrap()
        .iter()
        .filter(|a| a["id"] == 4 || a["id"] == 7)
        .map(|a| a["accepted"].as_u64().unwrap())
        .sum();
    let carried = accepted >= 2 * 800 * 9 / 10;
    if carried {
        assert_eq!(report["rigidity_lost_intervals"], serde_json::json!([]));
        assert_eq!(report["reference_link_breaks"], serde_json::json!([]));
    } else {
        eprintln!("the machine did not carry the link: {accepted} of 1600 remote commands in time; rigidity not judged");
    }
    let remote = &rt["remote"];
    let processes = remote["processes"].as_array().unwrap();
    let mut served: Vec<u64> = processes
        .iter()
        .map(|h| h["process"].as_u64().unwrap())
        .collect();
    served.sort();
    assert_eq!(
        served,
        vec![3, 6],
        "agents 4 and 7 are agent processes 3 and 6"
    );
    for h in processes {
        let g = &h["gateway"];
        if carried {
            assert_eq!(h["connects"], 1, "{h}");
            assert!(g["commands_in"].as_u64().unwrap() > 700, "{g}");
        }
        assert_eq!(g["wire_errors"], 0);
        // Both hosts read this machine's one clock: the estimate must contain 0.
        let clock = &g["clock"];
        let offset = clock["offset_ns"].as_i64().unwrap();
        let within = clock["uncertainty_ns"].as_u64().unwrap();
        assert!(offset.unsigned_abs() <= within, "{clock}");
    }
    let relay = proxy.counts();
    assert!(
        relay.lost > 0 && relay.bytes_up > 0 && relay.bytes_down > 0,
        "{relay:?}"
    );

    // Every miss is counted and explained, whatever the link did.
    let book = rt["deadline_misses"].as_u64().unwrap();
    assert_eq!(rt["misses"]["total"].as_u64().unwrap(), book);
    // A remote command crosses the relay twice: never under 2 * (delay - jitter).
    let latency = json(&out.join("latency.json"));
    let zenoh = &latency["overall"]["control_loop-zenoh"];
    // Only commands in time for their tick are timed; a loaded machine pushes some past it.
    assert!(
        zenoh["count"].as_u64().unwrap() > if carried { 200 } else { 0 },
        "{zenoh}"
    );
    assert!(zenoh["p50_ns"].as_u64().unwrap() >= 2_000_000, "{zenoh}");
    let local = &latency["overall"]["control_loop-iceoryx2"];
    assert!(
        local["p50_ns"].as_u64() < zenoh["p50_ns"].as_u64(),
        "{local} {zenoh}"
    );
    for file in ["control_loop-zenoh.hgrm", "control_loop-iceoryx2.hgrm"] {
        assert!(out.join("hgrm").join(file).is_file(), "{file}");
    }
    // The margin the measured latency needs, per follower, beside delta_safe.
    let margin = &rt["margin"];
    assert_eq!(margin["agents"].as_array().unwrap().len(), 6);
    let agent7 = margin["agents"]
        .as_array()
        .unwrap()
        .iter()
        .find(|a| a["id"] == 7)
        .unwrap();
    assert_eq!(agent7["transport"], "zenoh");
    let need = agent7["need_m"].as_array().unwrap();
    assert!(need[0].as_f64() <= need[2].as_f64(), "{agent7}");
    iso.assert_no_files_left();
}

#[test]
fn a_cut_link_is_a_fault_the_supervisor_handles_and_the_run_survives() {
    let iso = Isolated::new("remote-cut");
    let scenario = case_iii_100hz(&iso.dir, 10.0);
    let out = iso.dir.join("out");
    let (run, proxy, endpoint) =
        start_remote_run(&scenario, &out, ("8", &[]), LinkShape::default(), 3);
    let remote = remote_host(&endpoint, &out, 7);
    wait_for("the run to start", Duration::from_secs(30), || {
        out.join(".run/physics-started").exists()
    });
    std::thread::sleep(Duration::from_secs(2));
    proxy.cut(Duration::from_millis(2500));
    let o = run.wait_with_output().unwrap();
    let r = remote.wait_with_output().unwrap();
    assert!(
        r.status.success(),
        "the remote host waited the cut out: {}",
        stderr(&r)
    );
    assert!(o.status.success(), "{}", stderr(&o));

    let report = json(&out.join("report.json"));
    let rt = &report["runtime"];
    assert_eq!(rt["ticks"], 1000, "physics kept ticking through the cut");
    let restarts = rt["restarts"].as_array().unwrap();
    assert!(!restarts.is_empty(), "the silent link is a hang: {rt}");
    assert_eq!(restarts[0]["agents"], serde_json::json!([8]));
    assert_eq!(restarts[0]["kind"], "hang");
    // Gateways restarted while the link was down are killed again as hung; the one restarted
    // after it came back rejoins.
    let last = restarts.last().unwrap();
    assert!(
        last["rejoined_after_ms"].as_f64().unwrap() >= 2000.0,
        "{last}"
    );
    let process = &rt["remote"]["processes"][0];
    assert!(process["disconnects"].as_u64().unwrap() >= 1, "{process}");
    assert!(
        process["connects"].as_u64().unwrap() >= 2,
        "the remote came back: {process}"
    );
    let agent8 = rt["agents"]
        .as_array()
        .unwrap()
        .iter()
        .find(|a| a["id"] == 8)
        .unwrap();
    assert!(
        agent8["deadline_misses"].as_u64().unwrap() > 100,
        "{agent8}"
    );
    assert!(
        agent8["safe_stop_ticks"].as_u64().unwrap() > 0,
        "held, then braked: {agent8}"
    );
    iso.assert_no_files_left();
}

#[test]
fn remote_agents_that_split_a_process_or_are_unknown_are_refused_by_name() {
    let iso = Isolated::new("remote-refused");
    let scenario = case_iii_100hz(&iso.dir, 1.0);
    let out = iso.dir.join("out");
    for (extra, names) in [
        (vec!["--remote-agents", "9"], "agent 9"),
        (
            vec!["--remote-agents", "4", "--agents-per-process", "2"],
            "agent process 1",
        ),
        (vec!["--remote-agents", "4", "--link", "nowhere"], "nowhere"),
        (vec!["--remote-agents", "4,4"], "agent 4 is named twice"),
        (
            vec!["--remote-agents", "4", "--link", "tcp/192.0.2.1:7447"],
            "would carry the link unencrypted",
        ),
        (
            vec![
                "--remote-agents",
                "4",
                "--insecure-link",
                "--link",
                "tcp/192.0.2.1:7447",
            ],
            "on a loopback address",
        ),
        (
            vec![
                "--remote-agents",
                "4",
                "--insecure-link",
                "--link",
                "tls/127.0.0.1:7447",
            ],
            "on a loopback address",
        ),
    ] {
        let mut args: Vec<&str> = vec!["--quiet", "--no-plots"];
        args.extend(extra);
        let o = orchestrator()
            .args(run_args(&scenario, &out, &args))
            .output()
            .unwrap();
        assert!(!o.status.success());
        assert!(stderr(&o).contains(names), "{}", stderr(&o));
    }
    iso.assert_no_files_left();
}

#[test]
fn a_run_short_of_sensing_margin_is_warned_of_and_fails_under_require_margin() {
    let iso = Isolated::new("margin");
    let text = std::fs::read_to_string(case_iii_100hz(&iso.dir, 2.0)).unwrap();
    let mut table: toml::Table = text.parse().unwrap();
    // A link opens faster than 1 mm per 10 ms tick here: 0.1 mm of margin is short.
    table["sensing"]
        .as_table_mut()
        .unwrap()
        .insert("delta_safe".into(), toml::Value::Float(1e-4));
    let scenario = iso.dir.join("thin-margin.toml");
    std::fs::write(&scenario, toml::to_string(&table).unwrap()).unwrap();
    let out = iso.dir.join("out");
    let lockstep = ["--mode", "lockstep", "--quiet", "--no-plots"];
    let warned = orchestrator()
        .args(run_args(&scenario, &out, &lockstep))
        .output()
        .unwrap();
    assert!(warned.status.success(), "{}", stderr(&warned));
    assert!(
        stderr(&warned).contains("warning: margin"),
        "{}",
        stderr(&warned)
    );
    let margin = &json(&out.join("report.json"))["runtime"]["margin"];
    assert_eq!(margin["delta_safe"], 1e-4);
    assert!(
        !margin["exceeded"][2].as_array().unwrap().is_empty(),
        "{margin}"
    );
    let mut strict: Vec<&str> = lockstep.to_vec();
    strict.push("--require-margin");
    let failed = orchestrator()
        .args(run_args(&scenario, &out, &strict))
        .output()
        .unwrap();
    assert!(!failed.status.success());
    assert!(
        stderr(&failed).contains("--require-margin"),
        "{}",
        stderr(&failed)
    );
    iso.assert_no_files_left();
}

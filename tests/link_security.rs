//! The remote link as an attacker meets it. A run serves agents 7 and 8 (agent processes 6 and
//! 7) over its TLS link; scripted intruders try what a plain Zenoh client could do to an
//! unprotected link: claim an agent process, forge its commands, keep the real remote out by
//! claiming first, and listen to every key. A stranger (no keys, or another run's) cannot
//! connect at all; a remote holding its own keys reaches nothing of another process's; a copy of
//! a remote's keys cannot slip a command in. The run ends as if nobody had tried.

use bridge::credentials::{read_remote_file, Credentials, LinkKeys};
use bridge::link::{self, LinkSecurity, Role};
use integration_tests::{
    case_iii_100hz, credentials, free_port, json, orchestrator, run_args, stderr, Isolated,
};
use std::process::{Child, Stdio};
use std::time::{Duration, Instant};
use zenoh::Wait;

fn tls(c: Credentials) -> LinkSecurity {
    LinkSecurity::Tls {
        credentials: Box::new(c),
        access: None,
    }
}

/// A run of case (iii) at 100 Hz whose agents 7 and 8 are remote, on a TLS link at `port`.
fn start(iso: &Isolated, seconds: f64, port: u16) -> (Child, std::path::PathBuf) {
    let scenario = case_iii_100hz(&iso.dir, seconds);
    let out = iso.dir.join("out");
    let link = format!("tls/127.0.0.1:{port}");
    let extra = [
        "--quiet",
        "--no-plots",
        "--remote-agents",
        "7,8",
        "--link",
        &link,
    ];
    let run = orchestrator()
        .args(run_args(&scenario, &out, &extra))
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    (run, out)
}

fn remote_host(endpoint: &str, file: &std::path::Path) -> Child {
    orchestrator()
        .args(["agents", "--connect", endpoint, "--credentials"])
        .arg(file)
        .args([
            "--claim-timeout-s",
            "30",
            "--idle-timeout-s",
            "10",
            "--quiet",
        ])
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap()
}

/// The swarm ended as the in-process simulator ends the same scenario: rigid, with no
/// reference link lost, and in the same formation to within a few centimetres (the remote
/// agents' commands arrive later in the tick than the simulator's). An insider holds the keys
/// of `insiders`' process: it may disturb those agents (as their rightful remote could, by
/// serving them badly), so a reference link they lost is not the attack's success.
fn assert_unaffected(iso: &Isolated, report: &serde_json::Value, insiders: &[u64]) {
    let breaks = report["reference_link_breaks"].as_array().unwrap();
    assert!(
        breaks
            .iter()
            .all(|b| insiders.contains(&b["follower"].as_u64().unwrap())),
        "{breaks:?}"
    );
    assert_eq!(
        report["rigidity_lost_intervals"],
        serde_json::json!([]),
        "{report}"
    );
    let sim = iso.dir.join("sim");
    let o = orchestrator()
        .arg("sim")
        .arg(iso.dir.join("case-iii-100hz.toml"))
        .args(["--quiet", "--no-plots", "--out"])
        .arg(&sim)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", stderr(&o));
    let expected = json(&sim.join("report.json"))["final"]["formation_error_mean"]
        .as_f64()
        .unwrap();
    let error = report["final"]["formation_error_mean"].as_f64().unwrap();
    assert!(
        (error - expected).abs() < 0.05,
        "formation error {error} m at the end, where the simulator ends at {expected} m"
    );
}

#[test]
fn strangers_can_neither_claim_forge_block_nor_listen() {
    let iso = Isolated::new("link-strangers");
    let port = free_port();
    let endpoint = format!("tls/127.0.0.1:{port}");
    let (run, out) = start(&iso, 6.0, port);
    let file6 = credentials(&out, 6);
    let file7 = credentials(&out, 7);
    // Another run's keys: a certificate of the right shape from the wrong authority.
    let foreign = LinkKeys::generate(&[6, 7]).unwrap();
    // For two seconds, before any remote is up, strangers hammer the port as a client that
    // claims every 200 ms would: plain TCP and TLS with foreign keys. None gets a session, so
    // none can claim, put a command, subscribe or hold a slot.
    let started = Instant::now();
    let mut attempts = 0;
    while started.elapsed() < Duration::from_secs(2) {
        let plain = format!("tcp/127.0.0.1:{port}");
        for (who, security, at) in [
            ("plain tcp", LinkSecurity::Insecure, plain.as_str()),
            (
                "foreign keys",
                tls(foreign.remotes[&7].clone()),
                endpoint.as_str(),
            ),
        ] {
            let opened = link::open(Role::Client, at, Duration::from_millis(300), &security);
            assert!(opened.is_err(), "a stranger ({who}) got a session");
            attempts += 1;
        }
    }
    assert!(attempts >= 4);
    let remotes = [
        remote_host(&endpoint, &file6),
        remote_host(&endpoint, &file7),
    ];
    let o = run.wait_with_output().unwrap();
    for r in remotes {
        let r = r.wait_with_output().unwrap();
        assert!(r.status.success(), "{}", stderr(&r));
    }
    assert!(o.status.success(), "{}", stderr(&o));
    let report = json(&out.join("report.json"));
    assert_unaffected(&iso, &report, &[]);
    let remote = &report["runtime"]["remote"];
    assert_eq!(remote["security"]["tls"], true);
    assert_eq!(remote["security"]["forged_batches"], 0);
    for p in remote["processes"].as_array().unwrap() {
        assert_eq!(p["claims"], 1, "only the real remote claimed: {p}");
        assert!(p["gateway"]["commands_in"].as_u64().unwrap() > 500, "{p}");
    }
    iso.assert_no_files_left();
}

/// A session with the run's own keys of agent process 6, doing what that remote must not:
/// listen to everything, claim process 7, and command process 7 and (unsealed) process 6.
fn insider(endpoint: &str, file6: &std::path::Path, run_prefix: &str) -> (Vec<String>, bool) {
    let (p, c) = read_remote_file(file6).unwrap();
    assert_eq!(p, 6);
    // Two sessions, so that what one hears of the other's puts came through the router.
    let open = || {
        link::open(
            Role::Client,
            endpoint,
            Duration::from_secs(10),
            &tls(c.clone()),
        )
    };
    let (listener, forger) = (open().unwrap(), open().unwrap());
    let everything = listener.declare_subscriber("swarm/**").wait().unwrap();
    let claim7 = forger
        .get("swarm/claim/7")
        .payload(r#"{"name":"insider"}"#)
        .timeout(Duration::from_secs(1))
        .wait()
        .unwrap();
    let claimed = claim7.recv().is_ok_and(|r| r.result().is_ok());
    let forged = vec![0u8; 200];
    let deadline = Instant::now() + Duration::from_secs(3);
    let mut heard = Vec::new();
    while Instant::now() < deadline {
        for p in [6, 7] {
            let key = format!("{run_prefix}/process/{p}/commands");
            let _ = forger.put(&key, forged.clone()).wait();
        }
        while let Ok(Some(s)) = everything.try_recv() {
            let key = s.key_expr().as_str().to_string();
            if !key.contains("/process/6/measurements") && !heard.contains(&key) {
                heard.push(key);
            }
        }
        std::thread::sleep(Duration::from_millis(20));
    }
    (heard, claimed)
}

#[test]
fn a_remotes_own_keys_open_nothing_of_another_process_and_forge_no_command() {
    let iso = Isolated::new("link-insider");
    let port = free_port();
    let endpoint = format!("tls/127.0.0.1:{port}");
    let (run, out) = start(&iso, 8.0, port);
    let file6 = credentials(&out, 6);
    let file7 = credentials(&out, 7);
    let remotes = [
        remote_host(&endpoint, &file6),
        remote_host(&endpoint, &file7),
    ];
    integration_tests::wait_for("the run to start", Duration::from_secs(30), || {
        out.join(".run/physics-started").exists()
    });
    // The run id names the keys; on the physics host anyone can read it off a process list.
    let physics = integration_tests::child_with(run.id(), "--run-id").expect("physics runs");
    let cmdline = std::fs::read(format!("/proc/{physics}/cmdline")).unwrap();
    let args: Vec<String> = cmdline
        .split(|&b| b == 0)
        .map(|a| String::from_utf8_lossy(a).to_string())
        .collect();
    let at = args.iter().position(|a| a == "--run-id").unwrap();
    let prefix = format!("swarm/{}", args[at + 1]);
    let (heard, claimed) = insider(&endpoint, &file6, &prefix);
    let o = run.wait_with_output().unwrap();
    let [own, other] = remotes.map(|r| r.wait_with_output().unwrap());
    // The insider holds process 6's keys, as its rightful remote does: on a loaded machine its
    // sessions can keep that remote off the link long enough for it to give up. The other
    // process's remote must not notice it.
    assert!(other.status.success(), "{}", stderr(&other));
    assert!(
        heard.is_empty(),
        "the insider heard more than its own measurements: {heard:?}"
    );
    assert!(!claimed, "the insider claimed another agent process");
    // Its unsealed batches on its own process reached the gateway and were refused; those on
    // process 7 never passed the router. The run fails, naming what was refused.
    assert!(!o.status.success());
    assert!(stderr(&o).contains("forged"), "{}", stderr(&o));
    let report = json(&out.join("report.json"));
    // The insider holds process 6's keys; process 6 serves agent 7. With its rightful remote
    // gone, agent 7 was braked: the swarm is then the insider's doing, not the link's failing.
    if own.status.success() {
        assert_unaffected(&iso, &report, &[7]);
    }
    let remote = &report["runtime"]["remote"];
    let by_process = |p: u64| {
        remote["processes"]
            .as_array()
            .unwrap()
            .iter()
            .find(|x| x["process"] == p)
            .unwrap()["gateway"]
            .clone()
    };
    assert!(by_process(6)["forged_batches"].as_u64().unwrap() > 0);
    assert_eq!(
        by_process(7)["forged_batches"],
        0,
        "the router kept them out"
    );
    iso.assert_no_files_left();
}

#[test]
fn a_remote_with_another_runs_credentials_is_refused_with_a_clear_message() {
    let iso = Isolated::new("link-wrong-keys");
    let port = free_port();
    let endpoint = format!("tls/127.0.0.1:{port}");
    let (run, out) = start(&iso, 3.0, port);
    let _ = credentials(&out, 6);
    let foreign = LinkKeys::generate(&[6]).unwrap();
    let keys = iso.dir.join("foreign-keys");
    foreign.write(&keys).unwrap();
    let o = orchestrator()
        .args(["agents", "--connect", &endpoint, "--credentials"])
        .arg(LinkKeys::remote_path(&keys, 6))
        .args(["--claim-timeout-s", "2"])
        .output()
        .unwrap();
    assert!(!o.status.success());
    let err = stderr(&o);
    assert!(
        err.contains("cannot open the Zenoh session") && err.contains("authority"),
        "{err}"
    );
    let not_keys = iso.dir.join("not-keys.toml");
    std::fs::write(&not_keys, "process = 6\n").unwrap();
    let o = orchestrator()
        .args(["agents", "--connect", &endpoint, "--credentials"])
        .arg(&not_keys)
        .output()
        .unwrap();
    assert!(!o.status.success());
    assert!(
        stderr(&o).contains("is no link credentials file"),
        "{}",
        stderr(&o)
    );
    // No remote came: the run fails its start-up, and says so.
    let o = run.wait_with_output().unwrap();
    assert!(!o.status.success());
    iso.assert_no_files_left();
}

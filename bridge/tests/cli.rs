//! The gateway binary's own start-up errors (`tests/remote.rs` covers it in a run).

use bridge::credentials::GatewaySecrets;
use bridge::seal::ClaimSecret;
use std::process::Command;

fn gateway(host: &str, link: &str, dir: &std::path::Path) -> std::process::Output {
    let secrets = GatewaySecrets::path(dir, 2);
    GatewaySecrets {
        process: 2,
        claim_secret: ClaimSecret::generate().to_hex(),
        credentials: None,
    }
    .write(&secrets)
    .unwrap();
    let scenario = format!(
        "{}/../scenarios/paper-case-i.toml",
        env!("CARGO_MANIFEST_DIR")
    );
    Command::new(env!("CARGO_BIN_EXE_gateway"))
        .args(["--scenario", &scenario])
        .args(["--run-id", &format!("gwcli{}", std::process::id())])
        .arg("--status-dir")
        .arg(dir)
        .args([
            "--connect-timeout-ms",
            "300",
            "--process",
            host,
            "--link",
            link,
        ])
        .arg("--link-secrets")
        .arg(&secrets)
        .output()
        .unwrap()
}

#[test]
fn a_gateway_names_what_it_could_not_start() {
    let dir = std::env::temp_dir().join(format!("gateway-cli-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    for (host, link, says) in [
        ("99", "tcp/127.0.0.1:1", "--process 99 is out of range"),
        ("2", "nowhere", "\"nowhere\" is not a Zenoh endpoint"),
        // Its secrets hold no credentials: a TLS link is refused, as any non-loopback TCP.
        ("2", "tls/127.0.0.1:1", "on a loopback address"),
        ("2", "tcp/192.0.2.1:1", "on a loopback address"),
        // A router nobody opened: given up after the connect timeout.
        (
            "2",
            "tcp/127.0.0.1:1",
            "cannot open the Zenoh session of the client",
        ),
    ] {
        let o = gateway(host, link, &dir);
        assert_eq!(o.status.code(), Some(1));
        let err = String::from_utf8_lossy(&o.stderr);
        assert!(
            err.contains("gateway of agent process") && err.contains(says),
            "{err}"
        );
    }
    let _ = std::fs::remove_dir_all(&dir);
}

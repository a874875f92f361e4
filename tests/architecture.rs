//! The cut between the core and the runtime, checked: the controller, the world and the domain
//! build without iceoryx2, libc, clap or any other runtime crate in their normal dependency tree,
//! so they can be embedded in another robot stack as they are.

use std::process::Command;

const CORE: [&str; 3] = ["swarm-model", "formation-controller", "swarm-world"];
/// Anywhere in the tree. `libc` is checked as a direct dependency only: faer (the sparse
/// rigidity monitor) reaches it through `num_cpus` and `raw-cpuid` to read the CPU's features,
/// which is no OS code of ours.
const RUNTIME_ONLY: [&str; 5] = [
    "iceoryx2",
    "clap",
    "core_affinity",
    "crossbeam",
    "hdrhistogram",
];

/// The packages in `package`'s normal dependency tree, itself included.
fn normal_tree(package: &str) -> Vec<String> {
    tree(package, None)
}

/// The package and its direct normal dependencies.
fn direct_dependencies(package: &str) -> Vec<String> {
    tree(package, Some(1))
}

fn tree(package: &str, depth: Option<u32>) -> Vec<String> {
    let cargo = std::env::var("CARGO").unwrap_or_else(|_| env!("CARGO").to_string());
    let o = Command::new(cargo)
        .args(["tree", "--offline", "--edges", "normal", "--prefix", "none"])
        .args(["--format", "{p}", "--package", package])
        .args(depth.map(|d| format!("--depth={d}")))
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .output()
        .expect("run cargo tree");
    assert!(
        o.status.success(),
        "cargo tree -p {package}: {}",
        String::from_utf8_lossy(&o.stderr)
    );
    String::from_utf8_lossy(&o.stdout)
        .lines()
        .filter_map(|l| l.split_whitespace().next().map(str::to_string))
        .collect()
}

#[test]
fn the_core_crates_depend_on_no_runtime_crate() {
    for package in CORE {
        let tree = normal_tree(package);
        assert!(tree.iter().any(|p| p == package), "{package}: {tree:?}");
        let runtime: Vec<&String> = tree
            .iter()
            .filter(|p| RUNTIME_ONLY.contains(&p.as_str()) || p.starts_with("iceoryx2"))
            .collect();
        assert!(
            runtime.is_empty(),
            "{package} pulls in runtime crates: {runtime:?}"
        );
        let direct = direct_dependencies(package);
        assert!(
            !direct.iter().any(|p| p == "libc"),
            "{package} calls the OS: {direct:?}"
        );
    }
}

#[test]
fn the_runtime_crates_do_use_iceoryx2() {
    // The check above means something only if the tree shows iceoryx2 where it is used.
    assert!(normal_tree("physics").iter().any(|p| p == "iceoryx2"));
    assert!(normal_tree("swarm-runtime").iter().any(|p| p == "libc"));
}

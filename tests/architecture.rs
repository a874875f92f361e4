//! The design's cuts, checked:
//! - the controller depends on nalgebra, the message and configuration types and (behind its
//!   default feature) Clarabel, and nothing else;
//! - the core crates (domain, types, controller, world) have no runtime crate in their normal
//!   dependency tree and no file, network or process code of their own;
//! - no crate's modules import each other in a circle;
//! - no code is compiled in one profile only, so CI's release-profile clippy lints what
//!   `cargo clippy` in the dev profile would.

use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};
use std::process::Command;

const CORE: [&str; 4] = [
    "swarm-types",
    "swarm-model",
    "formation-controller",
    "swarm-world",
];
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

/// Every crate's source folder, as the workspace lays them out.
const CRATE_SOURCES: [&str; 11] = [
    "model/types/src",
    "model/src",
    "agent/controller/src",
    "physics/world/src",
    "physics/recording/src",
    "runtime/src",
    "agent/src",
    "physics/src",
    "bridge/src",
    "orchestrator/src",
    "benches",
];

fn workspace() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("..")
}

/// The packages in `package`'s normal dependency tree (itself included), with `flags`.
fn tree(package: &str, depth: Option<u32>, flags: &[&str]) -> Vec<String> {
    let cargo = std::env::var("CARGO").unwrap_or_else(|_| env!("CARGO").to_string());
    let o = Command::new(cargo)
        .args(["tree", "--offline", "--edges", "normal", "--prefix", "none"])
        .args(["--format", "{p}", "--package", package])
        .args(depth.map(|d| format!("--depth={d}")))
        .args(flags)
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

fn direct(package: &str, flags: &[&str]) -> BTreeSet<String> {
    let mut deps: BTreeSet<String> = tree(package, Some(1), flags).into_iter().collect();
    deps.remove(package);
    deps
}

#[test]
fn the_controller_depends_on_nalgebra_the_types_and_clarabel_only() {
    let with_clarabel = direct("formation-controller", &[]);
    let want: BTreeSet<String> = ["nalgebra", "swarm-types", "clarabel"]
        .map(String::from)
        .into();
    assert_eq!(with_clarabel, want);
    // Clarabel's own tree has serde and thiserror; the rest of the controller has none.
    let all = tree("formation-controller", None, &[]);
    for banned in ["faer", "toml", "libc", "swarm-model"] {
        assert!(
            !all.iter().any(|p| p == banned),
            "the controller pulls {banned}: {all:?}"
        );
    }
    let embedded = direct("formation-controller", &["--no-default-features"]);
    let want: BTreeSet<String> = ["nalgebra", "swarm-types"].map(String::from).into();
    assert_eq!(embedded, want);
    let all = tree("formation-controller", None, &["--no-default-features"]);
    for banned in ["faer", "toml", "serde", "libc", "thiserror", "clarabel"] {
        assert!(
            !all.iter().any(|p| p == banned),
            "the embedded controller pulls {banned}: {all:?}"
        );
    }
}

#[test]
fn the_core_crates_depend_on_no_runtime_crate() {
    for package in CORE {
        let tree = tree(package, None, &[]);
        assert!(tree.iter().any(|p| p == package), "{package}: {tree:?}");
        let runtime: Vec<&String> = tree
            .iter()
            .filter(|p| RUNTIME_ONLY.contains(&p.as_str()) || p.starts_with("iceoryx2"))
            .collect();
        assert!(
            runtime.is_empty(),
            "{package} pulls in runtime crates: {runtime:?}"
        );
        assert!(
            !direct(package, &[]).contains("libc"),
            "{package} calls the OS"
        );
    }
}

#[test]
fn the_runtime_crates_do_use_iceoryx2() {
    // The checks above mean something only if the tree shows iceoryx2 where it is used.
    assert!(tree("physics", None, &[]).iter().any(|p| p == "iceoryx2"));
    assert!(tree("swarm-runtime", None, &[]).iter().any(|p| p == "libc"));
}

/// Every `.rs` file under `dir`.
fn sources(dir: &Path) -> Vec<PathBuf> {
    let mut out = Vec::new();
    for entry in std::fs::read_dir(dir).expect("read a source folder") {
        let path = entry.expect("a folder entry").path();
        if path.is_dir() {
            out.extend(sources(&path));
        } else if path.extension().is_some_and(|e| e == "rs") {
            out.push(path);
        }
    }
    out
}

#[test]
fn the_core_crates_open_no_file_socket_or_process() {
    let banned = ["std::fs", "std::net", "std::process", "File::"];
    for dir in [
        "model/types/src",
        "model/src",
        "agent/controller/src",
        "physics/world/src",
    ] {
        for file in sources(&workspace().join(dir)) {
            let text = std::fs::read_to_string(&file).expect("read a source file");
            // Tests may read fixtures; the library may not.
            let library = text.split("#[cfg(test)]").next().unwrap_or("");
            let library = if file.ends_with("tests.rs") {
                ""
            } else {
                library
            };
            for b in banned {
                assert!(
                    !library.contains(b),
                    "{} uses {b}: the core does no I/O",
                    file.display()
                );
            }
        }
    }
}

#[test]
fn no_code_depends_on_the_profile() {
    // `.ci/run` lints in the release profile, to share the test build's build scripts and
    // proc-macros; that is the dev profile's lint only while no item is cfg-gated on it.
    let gates = ["cfg(debug_assertions)", "cfg(not(debug_assertions))"];
    let mut dirs: Vec<&str> = CRATE_SOURCES.to_vec();
    dirs.extend(["tests", "examples"]);
    for dir in dirs {
        for file in sources(&workspace().join(dir)) {
            let text = std::fs::read_to_string(&file).expect("read a source file");
            for gate in gates {
                let gate_attr = format!("#[{gate}]");
                assert!(
                    !text.contains(&gate_attr),
                    "{} has {gate_attr}: the release-profile clippy of .ci/run would not lint it",
                    file.display()
                );
            }
        }
    }
}

/// `module -> modules it names through crate::` for one crate's library code (unit tests left
/// out), at every level of its tree:
/// `a::b` importing `crate::a::c` is an edge `a::b -> a::c` as well as nothing at the top.
fn import_graph(src: &Path) -> BTreeMap<String, BTreeSet<String>> {
    let mut graph: BTreeMap<String, BTreeSet<String>> = BTreeMap::new();
    for file in sources(src) {
        let rel = file
            .strip_prefix(src)
            .expect("under src")
            .with_extension("");
        let mut path: Vec<String> = rel
            .components()
            .map(|c| c.as_os_str().to_string_lossy().to_string())
            .collect();
        if path.last().is_some_and(|p| p == "mod") {
            path.pop();
        }
        if file.ends_with("tests.rs") {
            continue;
        }
        let text = std::fs::read_to_string(&file).expect("read a source file");
        // Unit tests may reach across the crate; the library's own modules may not.
        let text = text.split("#[cfg(test)]").next().unwrap_or("");
        for (k, _) in text.match_indices("crate::") {
            let target: Vec<String> = text[k + 7..]
                .split(|c: char| !(c.is_alphanumeric() || c == '_' || c == ':'))
                .next()
                .unwrap_or("")
                .split("::")
                .filter(|s| !s.is_empty())
                .map(str::to_string)
                .collect();
            // The edge is between the first modules where the two paths part.
            let common = path.iter().zip(&target).take_while(|(a, b)| a == b).count();
            if common < path.len() && common < target.len() {
                let from = path[..=common].join("::");
                let to = target[..=common].join("::");
                if to.chars().next().is_some_and(|c| c.is_lowercase()) {
                    graph.entry(from).or_default().insert(to);
                }
            }
        }
    }
    graph
}

/// A circle in `graph`, if there is one.
fn find_circle(graph: &BTreeMap<String, BTreeSet<String>>) -> Option<Vec<String>> {
    fn visit(
        node: &str,
        graph: &BTreeMap<String, BTreeSet<String>>,
        state: &mut BTreeMap<String, u8>,
        stack: &mut Vec<String>,
    ) -> Option<Vec<String>> {
        state.insert(node.to_string(), 1);
        stack.push(node.to_string());
        for next in graph.get(node).into_iter().flatten() {
            match state.get(next.as_str()) {
                Some(1) => {
                    let start = stack.iter().position(|s| s == next).unwrap_or(0);
                    let mut circle = stack[start..].to_vec();
                    circle.push(next.clone());
                    return Some(circle);
                }
                Some(_) => {}
                None => {
                    if let Some(c) = visit(next, graph, state, stack) {
                        return Some(c);
                    }
                }
            }
        }
        stack.pop();
        state.insert(node.to_string(), 2);
        None
    }
    let mut state = BTreeMap::new();
    for node in graph.keys() {
        if !state.contains_key(node.as_str()) {
            if let Some(c) = visit(node, graph, &mut state, &mut Vec::new()) {
                return Some(c);
            }
        }
    }
    None
}

#[test]
fn the_circle_finder_finds_circles() {
    let mut g: BTreeMap<String, BTreeSet<String>> = BTreeMap::new();
    g.entry("a".into()).or_default().insert("b".into());
    g.entry("b".into()).or_default().insert("c".into());
    assert_eq!(find_circle(&g), None);
    g.entry("c".into()).or_default().insert("a".into());
    assert_eq!(
        find_circle(&g),
        Some(
            vec!["a", "b", "c", "a"]
                .into_iter()
                .map(String::from)
                .collect()
        )
    );
}

#[test]
fn no_crate_has_an_import_circle() {
    for dir in CRATE_SOURCES {
        let src = workspace().join(dir);
        let graph = import_graph(&src);
        assert!(
            !graph.is_empty() || dir == "benches" || dir == "model/types/src",
            "{dir}: no imports read"
        );
        if let Some(circle) = find_circle(&graph) {
            panic!(
                "{dir}: modules import each other in a circle: {}",
                circle.join(" -> ")
            );
        }
    }
}

/// `(package, features)` of every package a cargo tree of `args` resolves.
fn resolved_features(args: &[&str]) -> BTreeSet<String> {
    let cargo = std::env::var("CARGO").unwrap_or_else(|_| env!("CARGO").to_string());
    let o = Command::new(cargo)
        .args([
            "tree",
            "--offline",
            "--prefix",
            "none",
            "--format",
            "{p} {f}",
        ])
        .args(args)
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .output()
        .expect("run cargo tree");
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    String::from_utf8_lossy(&o.stdout)
        .lines()
        .map(|l| {
            // "name vX (path) features" -> "name vX features"
            let l = l.trim_end_matches(" (*)");
            match (l.find(" ("), l.find(") ")) {
                (Some(a), Some(b)) if a < b => format!("{}{}", &l[..a], &l[b + 1..]),
                _ => l.to_string(),
            }
        })
        .collect()
}

#[test]
fn the_readme_commands_share_one_build() {
    // Every package `cargo run -p orchestrator` builds must be built with the features
    // `cargo test --workspace` gives it, or the second command compiles it again.
    let test = resolved_features(&["--workspace", "-e", "normal,build,dev"]);
    let run = resolved_features(&["-p", "orchestrator", "-e", "normal,build"]);
    let differ: Vec<&String> = run.difference(&test).collect();
    assert!(
        differ.is_empty(),
        "built with other features by `cargo run -p orchestrator` than by the tests (align them in orchestrator/feature-alignment): {differ:?}"
    );
}

//! The crate rules of the workspace, read from `cargo metadata` with every
//! feature on: the science libraries never reach iceoryx2, Zenoh or the
//! wire contract, whatever feature is set; no node adapter depends on
//! another; the wire contract depends on no adapter.

use std::collections::{BTreeMap, BTreeSet};
use std::process::Command;

/// The pure libraries: physics, design of experiments, study model,
/// surrogates, analysis, report.
const SCIENCE: [&str; 6] = [
    "railopt-simulator",
    "railopt-doe",
    "railopt-study",
    "railopt-surrogate",
    "railopt-analysis",
    "railopt-report",
];

/// The node adapters: each speaks iceoryx2 (and the planner Zenoh).
const ADAPTERS: [&str; 4] = [
    "railopt-worker",
    "railopt-planner",
    "railopt-fitter",
    "railopt-analyzer",
];

/// Package name → names of its normal (not dev, not build) dependencies.
fn dependency_graph() -> BTreeMap<String, BTreeSet<String>> {
    // For this machine's platform only: the others' packages (Android,
    // Windows) need not be on disk, and the test must not fetch them.
    let rustc = std::env::var("RUSTC").unwrap_or_else(|_| "rustc".into());
    let version = Command::new(rustc).arg("-vV").output().expect("rustc runs");
    let host = String::from_utf8_lossy(&version.stdout)
        .lines()
        .find_map(|line| line.strip_prefix("host: ").map(str::to_owned))
        .expect("rustc names its host");
    let cargo = std::env::var("CARGO").unwrap_or_else(|_| "cargo".into());
    let output = Command::new(cargo)
        .args([
            "metadata",
            "--format-version",
            "1",
            "--all-features",
            "--offline",
            "--filter-platform",
            &host,
        ])
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .output()
        .expect("cargo metadata runs");
    assert!(
        output.status.success(),
        "cargo metadata: {}",
        String::from_utf8_lossy(&output.stderr)
    );
    let metadata: serde_json::Value =
        serde_json::from_slice(&output.stdout).expect("cargo metadata prints JSON");
    let name_of: BTreeMap<&str, &str> = metadata["packages"]
        .as_array()
        .expect("packages")
        .iter()
        .map(|p| {
            (
                p["id"].as_str().expect("an id"),
                p["name"].as_str().expect("a name"),
            )
        })
        .collect();
    metadata["resolve"]["nodes"]
        .as_array()
        .expect("a resolve graph")
        .iter()
        .map(|node| {
            let name = name_of[node["id"].as_str().expect("an id")].to_owned();
            let deps = node["deps"]
                .as_array()
                .expect("deps")
                .iter()
                .filter(|dep| {
                    dep["dep_kinds"]
                        .as_array()
                        .expect("dep kinds")
                        .iter()
                        .any(|kind| kind["kind"].is_null())
                })
                .map(|dep| name_of[dep["pkg"].as_str().expect("a package id")].to_owned())
                .collect();
            (name, deps)
        })
        .collect()
}

/// Every package `root` reaches through normal dependencies.
fn reached(graph: &BTreeMap<String, BTreeSet<String>>, root: &str) -> BTreeSet<String> {
    let mut seen = BTreeSet::new();
    let mut stack = vec![root.to_owned()];
    while let Some(name) = stack.pop() {
        for dep in graph.get(&name).into_iter().flatten() {
            if seen.insert(dep.clone()) {
                stack.push(dep.clone());
            }
        }
    }
    seen
}

#[test]
fn no_science_library_reaches_ipc_and_no_adapter_another() {
    let graph = dependency_graph();
    for crate_name in SCIENCE {
        assert!(graph.contains_key(crate_name), "{crate_name} is a member");
        let ipc: Vec<_> = reached(&graph, crate_name)
            .into_iter()
            .filter(|dep| {
                dep.starts_with("iceoryx2")
                    || dep.starts_with("zenoh")
                    || dep == "railopt-messages"
                    || ADAPTERS.contains(&dep.as_str())
            })
            .collect();
        assert!(ipc.is_empty(), "{crate_name} reaches {ipc:?}");
    }
    for adapter in ADAPTERS {
        let reach = reached(&graph, adapter);
        assert!(reach.contains("iceoryx2"), "{adapter} is a node adapter");
        let others: Vec<_> = ADAPTERS
            .iter()
            .filter(|other| **other != adapter && reach.contains(**other))
            .collect();
        assert!(others.is_empty(), "{adapter} depends on {others:?}");
    }
    let contract = reached(&graph, "railopt-messages");
    let adapters: Vec<_> = ADAPTERS.iter().filter(|a| contract.contains(**a)).collect();
    assert!(
        adapters.is_empty(),
        "the wire contract depends on {adapters:?}"
    );
    // Only the planner speaks Zenoh.
    for crate_name in ADAPTERS.iter().filter(|a| **a != "railopt-planner") {
        assert!(
            !reached(&graph, crate_name)
                .iter()
                .any(|d| d.starts_with("zenoh")),
            "{crate_name} reaches Zenoh"
        );
    }
}

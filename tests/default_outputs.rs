//! The default study's outputs against a fixture of their digests: named
//! factors changed nothing the default study writes but the journal's new
//! `factors` field, which says what each run's inputs say.

use std::path::Path;

use crate::process::study_to;

/// The digests of `tests/fixtures/default-study.sha256`, by file.
fn fixture() -> Vec<(String, String)> {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("fixtures/default-study.sha256");
    std::fs::read_to_string(&path)
        .expect("the fixture")
        .lines()
        .filter(|line| !line.starts_with('#') && !line.trim().is_empty())
        .map(|line| {
            let (digest, file) = line.split_once("  ").expect("digest and file");
            (file.to_owned(), digest.to_owned())
        })
        .collect()
}

fn sha256(bytes: &[u8]) -> String {
    ring::digest::digest(&ring::digest::SHA256, bytes)
        .as_ref()
        .iter()
        .map(|byte| format!("{byte:02x}"))
        .collect()
}

/// A journal line's `factors`, checked against its inputs, and the line
/// without them, as the journal wrote it before the field existed.
fn without_factors(line: &str) -> String {
    let record: serde_json::Value = serde_json::from_str(line).expect("a journal line");
    let factors = record["factors"].as_object().expect("factors");
    let inputs = &record["inputs"];
    let names: Vec<&str> = factors.keys().map(String::as_str).collect();
    let mut expected = vec![
        "cpz_kns_per_m",
        "csz_kns_per_m",
        "kpz_kn_per_m",
        "ksz_kn_per_m",
        "load",
        "radius_m",
        "speed_kmh",
    ];
    expected.sort_unstable();
    assert_eq!(names, expected, "the paper's seven factors");
    for name in [
        "kpz_kn_per_m",
        "cpz_kns_per_m",
        "ksz_kn_per_m",
        "csz_kns_per_m",
    ] {
        assert_eq!(
            factors[name], inputs["suspension"][name],
            "{name} in {line}"
        );
    }
    for name in ["speed_kmh", "load", "radius_m"] {
        assert_eq!(factors[name], inputs["condition"][name], "{name} in {line}");
    }
    // In the line as written, the study's order: the suspension, then
    // speed, load, radius.
    let start = line.find(",\"factors\":{").expect("the field");
    let end = line.find(",\"inputs\":").expect("the inputs");
    let field = &line[start..end];
    let order: Vec<usize> = [
        "kpz_kn_per_m",
        "cpz_kns_per_m",
        "ksz_kn_per_m",
        "csz_kns_per_m",
        "speed_kmh",
        "load",
        "radius_m",
    ]
    .iter()
    .map(|name| field.find(&format!("\"{name}\"")).expect("named"))
    .collect();
    assert!(order.windows(2).all(|pair| pair[0] < pair[1]), "{field}");
    format!("{}{}", &line[..start], &line[end..])
}

#[test]
fn the_default_study_writes_what_it_wrote_before_factors_had_names() {
    let dir = tempfile::tempdir().expect("temp dir");
    let out = dir.path().join("study");
    study_to(&out, None);
    for (file, digest) in fixture() {
        let bytes = std::fs::read(out.join(&file)).expect("an output");
        let bytes = if file == "runs.jsonl" {
            let text = String::from_utf8(bytes).expect("text");
            text.lines()
                .map(|line| without_factors(line) + "\n")
                .collect::<String>()
                .into_bytes()
        } else {
            bytes
        };
        assert_eq!(sha256(&bytes), digest, "{file} changed");
    }
}

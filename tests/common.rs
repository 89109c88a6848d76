//! Shared helpers: a reduced study config and per-test domains.

use std::sync::atomic::{AtomicUsize, Ordering};

static DOMAIN: AtomicUsize = AtomicUsize::new(0);

/// A study id unique to this test process and call.
pub fn domain() -> String {
    format!(
        "tt{}-{}",
        std::process::id(),
        DOMAIN.fetch_add(1, Ordering::Relaxed)
    )
}

/// The default study shrunk to seconds: short track, short windows, no
/// truth check, few hold-out, validation and Monte Carlo runs, no
/// continuous search.
pub fn reduced_config() -> String {
    let mut config: toml::Table = toml::from_str(railopt_study::study::StudyConfig::default_toml())
        .expect("the default config is TOML");
    let set = |config: &mut toml::Table, path: &[&str], value: toml::Value| {
        let mut table = config;
        for key in &path[..path.len() - 1] {
            table = table
                .entry(*key)
                .or_insert_with(|| toml::Value::Table(toml::Table::new()))
                .as_table_mut()
                .expect("a table");
        }
        table.insert(path[path.len() - 1].into(), value);
    };
    set(
        &mut config,
        &["settings", "track", "section_length_m"],
        1000.0.into(),
    );
    set(&mut config, &["settings", "warmup_s"], 1.0.into());
    set(&mut config, &["settings", "record_s"], 10.0.into());
    set(&mut config, &["settings", "ride", "window_s"], 2.0.into());
    set(&mut config, &["training", "holdout_runs"], 4.into());
    set(&mut config, &["robust", "truth_check"], false.into());
    set(&mut config, &["validation", "extra_conditions"], 2.into());
    set(&mut config, &["continuous", "enabled"], false.into());
    set(&mut config, &["montecarlo", "runs"], 8.into());
    set(
        &mut config,
        &["sweeps", "speed_kmh"],
        toml::Value::Array(vec![200.0.into(), 300.0.into()]),
    );
    set(
        &mut config,
        &["sweeps", "radius_m"],
        toml::Value::Array(vec![6000.0.into(), 9000.0.into()]),
    );
    toml::to_string(&config).expect("serialises")
}

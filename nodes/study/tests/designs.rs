//! The designs and samples the default study's config builds: the paper's
//! L27 training array, the L16 × L16 crossed design with its half-load
//! dummy level, and Latin hypercubes scaled to the design box.

use railopt_doe::design::Design;
use railopt_doe::lhs::{maximin_lhs, scale_to_factors};
use railopt_study::study::{StudyConfig, StudyPlan};

fn default_plan() -> StudyPlan {
    StudyConfig::default()
        .check()
        .expect("the embedded default study is valid")
}

#[test]
fn values_follow_the_level_tables() {
    let d = default_plan().training_design().expect("an array").clone();
    assert_eq!(d.array_name(), "L27(3^13)");
    assert_eq!(d.run_count(), 27);
    // Run 1 is all level 1; run 27 of L27 columns 1–7 is 3 3 2 1 3 2 1.
    assert_eq!(
        d.values(0),
        vec![800.0, 20.0, 123.2, 32.0, 200.0, 0.0, 6000.0]
    );
    assert_eq!(
        d.values(26),
        vec![1200.0, 30.0, 154.0, 32.0, 300.0, 0.5, 6000.0]
    );
    assert!(d.values(27).is_empty());
    assert_eq!(d.level_counts(5), vec![9, 9, 9]);
    assert!(d.dummy(5).is_none());
}

#[test]
fn crossed_design_has_256_combinations_and_a_half_load_dummy() {
    let c = default_plan().crossed_design().clone();
    assert_eq!(c.len(), 256);
    assert_eq!(c.combinations().count(), 256);
    assert_eq!(c.inner.array_name(), "L16(4^5)");
    let load = c.outer.factor_index("load").expect("load");
    assert_eq!(c.outer.level_counts(load), vec![4, 8, 4]);
    assert_eq!(c.outer.degrees_of_freedom(load), Some(2));
    let d = c.outer.dummy(load).expect("dummy");
    assert_eq!(d.repeated_levels(), vec![1]);
    let mean_load: f64 = (0..16).map(|r| c.outer.values(r)[load]).sum::<f64>() / 16.0;
    assert!((mean_load - 0.5).abs() < 1e-12);
    let last = c.combinations().last().expect("last");
    assert_eq!((last.inner, last.outer), (15, 15));
    assert_eq!(c.values(last).len(), 7);
}

#[test]
fn automatic_selection_for_the_paper_noise_factors_is_l16_4_5() {
    let d = Design::new(
        StudyConfig::default()
            .check()
            .expect("valid")
            .crossed_design()
            .outer
            .factors()
            .to_vec(),
        None,
    )
    .expect("design");
    assert_eq!(d.array_name(), "L16(4^5)");
    assert_eq!(d.level_counts(0), vec![8, 4, 4]);
}

#[test]
fn scaling_covers_the_factor_box() {
    let f = StudyConfig::default()
        .check()
        .expect("valid")
        .crossed_design()
        .inner
        .factors()
        .to_vec();
    let pts = scale_to_factors(&maximin_lhs(40, 4, 1, 3).expect("lhs"), &f).expect("scale");
    for p in &pts {
        assert!((700.0..1300.0).contains(&p[0]));
        assert!((28.0..52.0).contains(&p[3]));
    }
    assert!(scale_to_factors(&[vec![0.5]], &f).is_err());
}

/// The default study with its three arrays set to `auto`, and `extra`.
fn auto_config(extra: &str) -> String {
    format!(
        "[training]\narray = \"auto\"\n[robust]\ninner_array = \"auto\"\nouter_array = \"auto\"\n{extra}"
    )
}

/// A `[robust.levels]` table: the default study's, with `changed` lines
/// (`name = [...]`) in place of its own.
fn robust_levels(changed: &[(&str, String)]) -> String {
    let defaults = [
        ("kpz_kn_per_m", "[700.0, 900.0, 1100.0, 1300.0]"),
        ("cpz_kns_per_m", "[17.5, 22.5, 27.5, 32.5]"),
        ("ksz_kn_per_m", "[107.8, 138.6, 169.4, 200.2]"),
        ("csz_kns_per_m", "[28.0, 34.0, 46.0, 52.0]"),
        ("speed_kmh", "[180.0, 220.0, 260.0, 300.0]"),
        ("load", "[\"no\", \"half\", \"full\"]"),
        ("radius_m", "[6000.0, 7000.0, 8000.0, 9000.0]"),
    ];
    let mut table = "[robust.levels]\n".to_owned();
    for (name, levels) in defaults {
        let levels = changed
            .iter()
            .find(|(changed, _)| *changed == name)
            .map_or(levels.to_owned(), |(_, levels)| levels.clone());
        table.push_str(&format!("{name} = {levels}\n"));
    }
    table
}

#[test]
fn auto_arrays_are_the_smallest_of_the_catalogue_that_hold_the_levels() {
    let plan = StudyConfig::from_toml(&auto_config(""))
        .and_then(|config| config.check())
        .expect("auto arrays for the paper's levels");
    // Seven 3-level factors: L18 has seven 3-level columns (and a 2-level
    // one), so it wins over L27; the paper chose L27.
    let training = plan.training_design().expect("an array");
    assert_eq!(training.array_name(), "L18(2^1 3^7)");
    assert_eq!(training.run_count(), 18);
    // Independently: no catalogue array with fewer runs than L18 has seven
    // columns of at least 3 levels, and the degrees of freedom need 15.
    for entry in railopt_doe::catalogue::list() {
        let wide = entry.levels.iter().filter(|&&m| m >= 3).count();
        if entry.runs < 18 {
            assert!(wide < 7 || entry.runs < 15, "{}", entry.name);
        }
    }
    // Four 4-level control factors and the 4/3/4-level noise factors both
    // take L16(4^5), the paper's arrays; load's third level is repeated.
    let crossed = plan.crossed_design();
    assert_eq!(crossed.inner.array_name(), "L16(4^5)");
    assert_eq!(crossed.outer.array_name(), "L16(4^5)");
    let load = crossed.outer.factor_index("load").expect("load");
    assert!(crossed.outer.dummy(load).is_some());
    // Every level of every factor appears equally often (strength 2 on
    // single columns), in the training design too.
    for f in 0..training.factors().len() {
        let counts = training.level_counts(f);
        assert!(counts.iter().all(|&c| c == counts[0]), "{counts:?}");
    }
}

#[test]
fn auto_arrays_follow_the_level_counts_a_user_gives() {
    // Two-level control factors: an L8 holds four of them.
    let plan = StudyConfig::from_toml(&auto_config(&robust_levels(&[
        ("kpz_kn_per_m", "[700.0, 1300.0]".to_owned()),
        ("cpz_kns_per_m", "[17.5, 32.5]".to_owned()),
        ("ksz_kn_per_m", "[107.8, 200.2]".to_owned()),
        ("csz_kns_per_m", "[28.0, 52.0]".to_owned()),
    ])))
    .and_then(|config| config.check())
    .expect("two-level control factors");
    assert_eq!(plan.crossed_design().inner.array_name(), "L8(2^7)");
    assert_eq!(plan.crossed_design().inner.run_count(), 8);
}

#[test]
fn an_auto_array_that_nothing_fits_is_refused_naming_the_factors_and_the_largest_arrays() {
    // Eleven levels exceed every column of the catalogue.
    let levels: Vec<String> = (0..11).map(|i| format!("{}.0", 180 + 10 * i)).collect();
    let config = auto_config(&robust_levels(&[(
        "speed_kmh",
        format!("[{}]", levels.join(", ")),
    )]));
    let error = StudyConfig::from_toml(&config)
        .and_then(|config| config.check())
        .expect_err("no array has an 11-level column")
        .to_string();
    for needle in [
        "robust.outer_array",
        "\"auto\"",
        "speed (11 levels)",
        "load (3 levels)",
        "radius (4 levels)",
        "L162(2^1 9^19)",
    ] {
        assert!(error.contains(needle), "{needle} in: {error}");
    }
}

#[test]
fn an_unknown_array_name_is_still_refused_with_the_catalogue() {
    let error = StudyConfig::from_toml("[training]\narray = \"L13\"\n")
        .and_then(|config| config.check())
        .expect_err("no L13")
        .to_string();
    assert!(
        error.contains("L13") && error.contains("L27(3^13)"),
        "{error}"
    );
}

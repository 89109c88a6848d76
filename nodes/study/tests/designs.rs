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
    let d = default_plan().training_design().clone();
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
    let d =
        Design::new(StudyConfig::default().robust.levels.noise_factors(), None).expect("design");
    assert_eq!(d.array_name(), "L16(4^5)");
    assert_eq!(d.level_counts(0), vec![8, 4, 4]);
}

#[test]
fn scaling_covers_the_factor_box() {
    let f = StudyConfig::default().robust.levels.control_factors();
    let pts = scale_to_factors(&maximin_lhs(40, 4, 1, 3).expect("lhs"), &f).expect("scale");
    for p in &pts {
        assert!((700.0..1300.0).contains(&p[0]));
        assert!((28.0..52.0).contains(&p[3]));
    }
    assert!(scale_to_factors(&[vec![0.5]], &f).is_err());
}

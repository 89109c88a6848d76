//! The paper's printed design tables (committed copy of paper-tables.json)
//! against the catalogue's arrays and the default designs.

use railopt_doe::catalogue;
use railopt_doe::oa::check_pairwise_proportional;
use railopt_study::study::{StudyConfig, StudyPlan};
use serde_json::Value;

const TABLES: &str = include_str!(concat!(
    env!("CARGO_MANIFEST_DIR"),
    "/../analysis/tests/data/paper-tables.json"
));

fn default_plan() -> StudyPlan {
    StudyConfig::default()
        .check()
        .expect("the embedded default study is valid")
}

fn tables() -> Value {
    serde_json::from_str(TABLES).expect("paper-tables.json parses")
}

/// Integer rows of `value[key]`, keeping the first `width` entries of each.
fn int_rows(value: &Value, width: usize) -> Vec<Vec<usize>> {
    value
        .as_array()
        .expect("rows")
        .iter()
        .map(|r| {
            r.as_array().expect("row")[..width]
                .iter()
                .map(|x| x.as_f64().expect("number") as usize)
                .collect()
        })
        .collect()
}

#[test]
fn table3_is_l27_columns_1_to_7() {
    let t = tables();
    let printed = int_rows(&t["table3_L27_samples"]["rows"], 7);
    assert_eq!(printed.len(), 27);
    let l27 = catalogue::get("L27").expect("L27");
    let ours: Vec<Vec<usize>> = l27
        .rows_one_based()
        .into_iter()
        .map(|r| r[..7].to_vec())
        .collect();
    assert_eq!(ours, printed);
    // And the training design reproduces it factor by factor.
    let d = default_plan().training_design().expect("an array").clone();
    let runs: Vec<Vec<usize>> = d
        .runs()
        .iter()
        .map(|r| r.iter().map(|c| c + 1).collect())
        .collect();
    assert_eq!(runs, printed);
}

#[test]
fn table5_inner_array_is_l16_4_5_columns_1_to_4() {
    let t = tables();
    let printed = int_rows(&t["table5_crossed"]["inner_rows"], 4);
    let ours: Vec<Vec<usize>> = catalogue::get("L16(4^5)")
        .expect("L16(4^5)")
        .rows_one_based()
        .into_iter()
        .map(|r| r[..4].to_vec())
        .collect();
    assert_eq!(ours, printed);
    let c = default_plan().crossed_design().clone();
    let inner: Vec<Vec<usize>> = c
        .inner
        .runs()
        .iter()
        .map(|r| r.iter().map(|x| x + 1).collect())
        .collect();
    assert_eq!(inner, printed);
    // T9 = (3, 1, 3, 4) is the paper's optimum 1100, 17.5, 169.4, 52 (Table 6).
    assert_eq!(c.inner.values(8), vec![1100.0, 17.5, 169.4, 52.0]);
}

#[test]
fn printed_outer_array_is_not_orthogonal_in_load_vs_radius_ours_is() {
    let t = tables();
    // Columns M (3 levels), v (4), R (4), codes 1-based.
    let printed: Vec<Vec<usize>> = int_rows(&t["table5_crossed"]["outer_rows"], 3)
        .into_iter()
        .map(|r| r.into_iter().map(|c| c - 1).collect())
        .collect();
    let pick = |cols: [usize; 2]| -> Vec<Vec<usize>> {
        printed
            .iter()
            .map(|r| vec![r[cols[0]], r[cols[1]]])
            .collect()
    };
    let lv = [3, 4, 4];
    // M vs R: radius levels 1 and 4 only ever meet load level 1.
    let m_r = pick([0, 2]);
    assert!(check_pairwise_proportional("paper M-R", &m_r, &[lv[0], lv[2]]).is_err());
    let meet = |m: usize, r: usize| m_r.iter().filter(|x| x[0] == m && x[1] == r).count();
    assert_eq!((meet(0, 0), meet(1, 0), meet(2, 0)), (4, 0, 0));
    // The other two pairs of the printed array are fine.
    assert!(check_pairwise_proportional("paper M-v", &pick([0, 1]), &[3, 4]).is_ok());
    assert!(check_pairwise_proportional("paper v-R", &pick([1, 2]), &[4, 4]).is_ok());

    // Ours: every pair of outer factors is orthogonal, load counts 4/8/4.
    let c = default_plan().crossed_design().clone();
    let outer = c.outer.runs().to_vec();
    check_pairwise_proportional("ours", &outer, &[3, 4, 4]).expect("orthogonal");
    let load = c.outer.factor_index("load").expect("load");
    let radius = c.outer.factor_index("radius").expect("radius");
    for r in 0..4 {
        let at = |m: usize| {
            outer
                .iter()
                .filter(|x| x[load] == m && x[radius] == r)
                .count()
        };
        assert_eq!((at(0), at(1), at(2)), (1, 2, 1), "radius level {}", r + 1);
    }
}

#[test]
fn table4_levels_are_the_defaults() {
    let t = tables();
    let control = &t["table4_robust_levels"]["control"];
    let f = StudyConfig::default()
        .check()
        .expect("valid")
        .crossed_design()
        .inner
        .factors()
        .to_vec();
    for (factor, key) in f.iter().zip([
        "kpz_kN_per_m",
        "cpz_kN_s_per_m",
        "ksz_kN_per_m",
        "csz_kN_s_per_m",
    ]) {
        let printed: Vec<f64> = control[key]
            .as_array()
            .expect("levels")
            .iter()
            .map(|v| v.as_f64().expect("number"))
            .collect();
        let ours: Vec<f64> = factor.levels.iter().map(|l| l.value).collect();
        assert_eq!(ours, printed, "{}", factor.name);
    }
    let noise = &t["table4_robust_levels"]["noise"];
    let n = StudyConfig::default()
        .check()
        .expect("valid")
        .crossed_design()
        .outer
        .factors()
        .to_vec();
    let km: Vec<f64> = noise["curve_radius_km"]
        .as_array()
        .expect("radius")
        .iter()
        .map(|v| v.as_f64().expect("number") * 1000.0)
        .collect();
    assert_eq!(n[2].levels.iter().map(|l| l.value).collect::<Vec<_>>(), km);
    let labels: Vec<String> = noise["load"]
        .as_array()
        .expect("load")
        .iter()
        .map(|v| v.as_str().expect("label").to_string())
        .collect();
    assert_eq!(
        n[0].levels
            .iter()
            .map(|l| l.label.clone().unwrap_or_default())
            .collect::<Vec<_>>(),
        labels
    );
}

#[test]
fn table2_levels_are_the_training_defaults() {
    let t = tables();
    let printed = t["table2_training_levels"]["levels"]
        .as_array()
        .expect("levels");
    let f = StudyConfig::default()
        .check()
        .expect("valid")
        .training_design()
        .expect("an array")
        .factors()
        .to_vec();
    assert_eq!(f.len(), printed.len());
    for (factor, lv) in f.iter().zip(printed) {
        for (level, p) in factor.levels.iter().zip(lv.as_array().expect("row")) {
            match (p.as_f64(), p.as_str()) {
                (Some(x), _) if factor.name == "radius" => assert_eq!(level.value, x * 1000.0),
                (Some(x), _) => assert_eq!(level.value, x),
                (None, Some(s)) => assert_eq!(level.label.as_deref(), Some(s)),
                _ => panic!("unexpected table entry {p}"),
            }
        }
    }
}

//! Tests against closed forms, independent computations and the study's tables.

use crate::rank::kendall_tau;
use crate::{AnalysisError, Goal, InnerArray, analyze, anova, compare, noise_anova, sn_ratio};
use proptest::prelude::*;
use serde_json::Value;

fn paper() -> Value {
    serde_json::from_str(include_str!("../tests/data/paper-tables.json")).unwrap_or(Value::Null)
}

fn matrix_f64(v: &Value) -> Vec<Vec<f64>> {
    v.as_array()
        .map(|rows| {
            rows.iter()
                .map(|r| {
                    r.as_array()
                        .map(|a| a.iter().filter_map(Value::as_f64).collect())
                        .unwrap_or_default()
                })
                .collect()
        })
        .unwrap_or_default()
}

fn vector_f64(v: &Value) -> Vec<f64> {
    v.as_array()
        .map(|a| a.iter().filter_map(Value::as_f64).collect())
        .unwrap_or_default()
}

/// 1-based codes as printed → 0-based codes.
fn codes(v: &Value) -> Vec<Vec<usize>> {
    matrix_f64(v)
        .iter()
        .map(|r| r.iter().map(|&c| c as usize - 1).collect())
        .collect()
}

fn names(v: &Value) -> Vec<String> {
    v.as_array()
        .map(|a| {
            a.iter()
                .filter_map(|s| s.as_str().map(str::to_owned))
                .collect()
        })
        .unwrap_or_default()
}

fn table5() -> (InnerArray, Vec<Vec<f64>>, Vec<f64>, Vec<f64>) {
    let p = paper();
    let t = &p["table5_crossed"];
    let inner = InnerArray::from_codes(names(&t["inner_columns"]), codes(&t["inner_rows"]))
        .unwrap_or_else(|e| panic!("{e}"));
    let w = matrix_f64(&t["W"]);
    assert_eq!((w.len(), w[0].len()), (16, 16));
    (
        inner,
        w,
        vector_f64(&t["mean_printed"]),
        vector_f64(&t["sn_printed"]),
    )
}

#[test]
fn sn_ratios_match_closed_forms() {
    let close = |a: f64, b: f64| (a - b).abs() < 1e-12;
    assert!(close(
        sn_ratio(Goal::Smaller, &[1.0, 1.0]).unwrap_or(f64::NAN),
        0.0
    ));
    assert!(close(
        sn_ratio(Goal::Smaller, &[10.0]).unwrap_or(f64::NAN),
        -20.0
    ));
    // mean square of (1, 3) is 5.
    assert!(close(
        sn_ratio(Goal::Smaller, &[1.0, 3.0]).unwrap_or(f64::NAN),
        -10.0 * 5f64.log10()
    ));
    assert!(close(
        sn_ratio(Goal::Larger, &[10.0]).unwrap_or(f64::NAN),
        20.0
    ));
    // mean of 1/y² for (1, 2) is 5/8.
    assert!(close(
        sn_ratio(Goal::Larger, &[1.0, 2.0]).unwrap_or(f64::NAN),
        -10.0 * 0.625f64.log10()
    ));
    // (1, 3): mean 2, sample variance 2 → 10 log10(4/2).
    assert!(close(
        sn_ratio(Goal::Nominal, &[1.0, 3.0]).unwrap_or(f64::NAN),
        10.0 * 2f64.log10()
    ));
    assert!(matches!(
        sn_ratio(Goal::Smaller, &[0.0, 0.0]),
        Err(AnalysisError::Degenerate { .. })
    ));
    assert!(matches!(
        sn_ratio(Goal::Larger, &[1.0, 0.0]),
        Err(AnalysisError::Degenerate { .. })
    ));
    assert!(matches!(
        sn_ratio(Goal::Nominal, &[2.0, 2.0]),
        Err(AnalysisError::Degenerate { .. })
    ));
    assert!(matches!(
        sn_ratio(Goal::Nominal, &[2.0]),
        Err(AnalysisError::Degenerate { .. })
    ));
    assert_eq!(
        sn_ratio(Goal::Smaller, &[]),
        Err(AnalysisError::Empty { what: "responses" })
    );
    assert!(matches!(
        sn_ratio(Goal::Smaller, &[1.0, f64::NAN]),
        Err(AnalysisError::NonFinite { index: 1, .. })
    ));
}

/// Rows T4, T5 and T6 (indices 3–5) are skipped: their printed W values were
/// damaged in transcription, so the printed S/N (and for T5, T6 the printed
/// mean) no longer follow from them. Every other row recomputes to 3 decimals.
#[test]
fn table5_runs_recompute_to_three_decimals_except_damaged_t4_to_t6() {
    const DAMAGED: [usize; 3] = [3, 4, 5];
    let (inner, w, mean_printed, sn_printed) = table5();
    let a = analyze(&inner, &w, Goal::Smaller, 0.0).unwrap_or_else(|e| panic!("{e}"));
    let mut checked = 0;
    for (i, run) in a.runs.iter().enumerate() {
        if DAMAGED.contains(&i) {
            continue;
        }
        // Printed to 3 decimals: half a unit in the last place, plus round-off.
        assert!(
            (run.mean - mean_printed[i]).abs() <= 0.0005 + 1e-9,
            "T{}: mean {} vs {}",
            i + 1,
            run.mean,
            mean_printed[i]
        );
        assert!(
            (run.sn - sn_printed[i]).abs() <= 0.0005 + 1e-9,
            "T{}: S/N {} vs {}",
            i + 1,
            run.sn,
            sn_printed[i]
        );
        checked += 1;
    }
    assert_eq!(checked, 13);
    // The damage is real: the skipped rows do not recompute.
    assert!(
        DAMAGED
            .iter()
            .any(|&i| (a.runs[i].sn - sn_printed[i]).abs() > 0.0005)
    );
}

#[test]
fn table5_best_run_is_t9_and_main_effects_optimum_differs() {
    let (inner, w, _, _) = table5();
    let a = analyze(&inner, &w, Goal::Smaller, 0.0).unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(a.best_run, 8, "the paper's T9");
    assert_eq!(a.best_run_prediction.levels, vec![2, 0, 2, 3]);
    assert_eq!(a.best_run_prediction.is_array_run, Some(8));
    // Kpz level 4, Cpz 4, Ksz 3, Csz 4 (1-based): Kpz 1300, Cpz 32.5, Ksz 169.4, Csz 52.
    assert_eq!(a.main_effects_optimum.levels, vec![3, 3, 2, 3]);
    assert_eq!(a.main_effects_optimum.is_array_run, None);
    let p = paper();
    let control = &p["table4_robust_levels"]["control"];
    let physical: Vec<f64> = [
        "kpz_kN_per_m",
        "cpz_kN_s_per_m",
        "ksz_kN_per_m",
        "csz_kN_s_per_m",
    ]
    .iter()
    .zip(&a.main_effects_optimum.levels)
    .map(|(k, &l)| control[*k][l].as_f64().unwrap_or(f64::NAN))
    .collect();
    assert_eq!(physical, vec![1300.0, 32.5, 169.4, 52.0]);

    // Independent recomputation of the additive prediction from the raw W.
    let sn: Vec<f64> = w
        .iter()
        .map(|r| -10.0 * (r.iter().map(|v| v * v).sum::<f64>() / r.len() as f64).log10())
        .collect();
    let grand = sn.iter().sum::<f64>() / 16.0;
    let mut predicted = grand;
    for (f, &l) in a.main_effects_optimum.levels.iter().enumerate() {
        let at: Vec<f64> = (0..16)
            .filter(|&r| inner.codes[r][f] == l)
            .map(|r| sn[r])
            .collect();
        assert_eq!(at.len(), 4);
        predicted += at.iter().sum::<f64>() / 4.0 - grand;
    }
    assert!((a.main_effects_optimum.predicted_sn - predicted).abs() < 1e-12);
    // The additive model promises more than the best run it was built from.
    assert!(a.main_effects_optimum.predicted_sn > a.runs[8].sn);
}

#[test]
fn table5_anova_adds_up_and_matches_marginal_sums_of_squares() {
    let (inner, w, _, _) = table5();
    let a = analyze(&inner, &w, Goal::Smaller, 0.0).unwrap_or_else(|e| panic!("{e}"));
    let sn: Vec<f64> = a.runs.iter().map(|r| r.sn).collect();
    let grand = sn.iter().sum::<f64>() / 16.0;
    let total: f64 = sn.iter().map(|v| (v - grand).powi(2)).sum();
    assert!(a.anova.orthogonal);
    assert_eq!(a.anova.total.dof, 15);
    assert!((a.anova.total.ss - total).abs() < 1e-12);
    let mut sum = a.anova.error.ss;
    for (f, row) in a.anova.rows.iter().enumerate() {
        assert_eq!(row.dof, 3);
        let marginal: f64 = a.sn_table.factors[f]
            .level_means
            .iter()
            .map(|m| 4.0 * (m - grand).powi(2))
            .sum();
        assert!(
            (row.ss - marginal).abs() < 1e-10,
            "{}: {} vs {marginal}",
            row.source,
            row.ss
        );
        sum += row.ss;
    }
    assert!((sum - total).abs() < 1e-10);
    assert_eq!(a.anova.error.dof, 3);
    let percent: f64 = a.anova.rows.iter().map(|r| r.percent).sum::<f64>() + a.anova.error.percent;
    assert!((percent - 100.0).abs() < 1e-9);
    let mse = a.anova.error.ms.unwrap_or(f64::NAN);
    for row in &a.anova.rows {
        assert!((row.f.unwrap_or(f64::NAN) - row.ms / mse).abs() < 1e-12);
    }
    // Rank 1 goes to the largest Delta.
    let top = a
        .sn_table
        .factors
        .iter()
        .find(|e| e.rank == 1)
        .map(|e| e.delta)
        .unwrap_or(f64::NAN);
    assert!(a.sn_table.factors.iter().all(|e| e.delta <= top));
}

#[test]
fn pooling_moves_small_effects_into_error() {
    let (inner, w, _, _) = table5();
    let plain = analyze(&inner, &w, Goal::Smaller, 0.0).unwrap_or_else(|e| panic!("{e}"));
    let smallest = plain
        .anova
        .rows
        .iter()
        .map(|r| r.percent)
        .fold(f64::INFINITY, f64::min);
    let threshold = smallest + 1e-6;
    let pooled = analyze(&inner, &w, Goal::Smaller, threshold).unwrap_or_else(|e| panic!("{e}"));
    let p_rows: Vec<_> = pooled.anova.rows.iter().filter(|r| r.pooled).collect();
    assert_eq!(p_rows.len(), 1);
    assert_eq!(
        pooled.anova.error.pooled_sources,
        vec![p_rows[0].source.clone()]
    );
    assert_eq!(pooled.anova.error.dof, 6);
    assert!((pooled.anova.error.ss - plain.anova.error.ss - p_rows[0].ss).abs() < 1e-10);
    assert!(p_rows[0].f.is_none());
    for (a, b) in plain.anova.rows.iter().zip(&pooled.anova.rows) {
        if !b.pooled {
            // Orthogonal array: the factor's SS does not change, only its F.
            assert!((a.ss - b.ss).abs() < 1e-10);
            assert!(b.f.is_some());
        }
    }
}

/// L9(3^4) with a 2-level factor in column 4 (its level 3 replaced by level 1).
fn l9_with_dummy() -> InnerArray {
    let l9 = [
        [0, 0, 0, 0],
        [0, 1, 1, 1],
        [0, 2, 2, 2],
        [1, 0, 1, 2],
        [1, 1, 2, 0],
        [1, 2, 0, 1],
        [2, 0, 2, 1],
        [2, 1, 0, 2],
        [2, 2, 1, 0],
    ];
    InnerArray {
        factor_names: ["A", "B", "C", "D"].map(str::to_owned).to_vec(),
        levels: vec![3, 3, 3, 2],
        codes: l9
            .iter()
            .map(|r| {
                let mut r = r.to_vec();
                if r[3] == 2 {
                    r[3] = 0;
                }
                r
            })
            .collect(),
        dummy: vec![None, None, None, Some(0)],
    }
}

#[test]
fn dummy_level_uses_unequal_counts_and_m_minus_one_dof() {
    let array = l9_with_dummy();
    let y: Vec<f64> = (0..9)
        .map(|i| ((i * 7 % 5) as f64).mul_add(0.3, 1.0 + 0.1 * i as f64))
        .collect();
    let table = crate::response_table(&array, &y).unwrap_or_else(|e| panic!("{e}"));
    let d = &table.factors[3];
    assert_eq!(d.level_counts, vec![6, 3]);
    let at0: f64 = [0, 2, 3, 4, 7, 8].iter().map(|&i| y[i]).sum::<f64>() / 6.0;
    let at1: f64 = [1, 5, 6].iter().map(|&i| y[i]).sum::<f64>() / 3.0;
    assert!((d.level_means[0] - at0).abs() < 1e-12 && (d.level_means[1] - at1).abs() < 1e-12);
    let a = anova(&array, &y, 0.0).unwrap_or_else(|e| panic!("{e}"));
    assert!(a.orthogonal, "a dummy level keeps proportional frequencies");
    assert_eq!(
        a.rows.iter().map(|r| r.dof).collect::<Vec<_>>(),
        vec![2, 2, 2, 1]
    );
    assert_eq!(a.error.dof, 1);
    let grand = y.iter().sum::<f64>() / 9.0;
    let marginal = 6.0 * (at0 - grand).powi(2) + 3.0 * (at1 - grand).powi(2);
    assert!((a.rows[3].ss - marginal).abs() < 1e-10);
    let sum: f64 = a.rows.iter().map(|r| r.ss).sum::<f64>() + a.error.ss;
    assert!((sum - a.total.ss).abs() < 1e-10);
}

#[test]
fn noise_anova_on_the_papers_outer_array_flags_non_orthogonality() {
    let p = paper();
    let t = &p["table5_crossed"];
    let outer = InnerArray::from_codes(names(&t["outer_columns"]), codes(&t["outer_rows"]))
        .unwrap_or_else(|e| panic!("{e}"));
    let w = matrix_f64(&t["W"]);
    let per_condition: Vec<f64> = (0..16)
        .map(|j| w.iter().map(|r| r[j]).sum::<f64>() / 16.0)
        .collect();
    let a = noise_anova(&outer, &per_condition).unwrap_or_else(|e| panic!("{e}"));
    assert!(
        !a.orthogonal,
        "M and R of the printed outer array are not balanced"
    );
    // M2 + M3 = R2 + R3 (M is 1 wherever R is 1 or 4): one contrast of M is
    // confounded with R, so each keeps one DOF less than its levels suggest.
    assert_eq!(
        a.rows.iter().map(|r| r.dof).collect::<Vec<_>>(),
        vec![1, 3, 2]
    );
    assert_eq!(a.error.dof, 16 - 8);
    // With a response that depends on v alone, v explains everything.
    let v_only: Vec<f64> = outer
        .codes
        .iter()
        .map(|r| r[1] as f64 * 0.1 + 1.8)
        .collect();
    let b = noise_anova(&outer, &v_only).unwrap_or_else(|e| panic!("{e}"));
    assert!((b.rows[1].percent - 100.0).abs() < 1e-9);
    assert!(b.rows[0].ss.abs() < 1e-12 && b.rows[2].ss.abs() < 1e-12);
}

#[test]
fn validation_figures_of_table7() {
    let p = paper();
    let t = &p["table7_validation"];
    let before = vector_f64(&t["non_optimized"]);
    let after = vector_f64(&t["optimized"]);
    let c = compare(&before, &after).unwrap_or_else(|e| panic!("{e}"));
    // By hand from the printed values: 2.24 − 1.76 and 2.06 − 1.77.
    assert!((c.range_before - 0.48).abs() < 1e-12 && (c.range_after - 0.29).abs() < 1e-12);
    assert!((c.range_reduction_percent - (0.48 - 0.29) / 0.48 * 100.0).abs() < 1e-9);
    let mb = before.iter().sum::<f64>() / 16.0;
    let ma = after.iter().sum::<f64>() / 16.0;
    assert!((c.mean_improvement_percent - (mb - ma) / mb * 100.0).abs() < 1e-12);
    assert!(compare(&before, &after[..3]).is_err());
    assert!(matches!(
        compare(&[2.0, 2.0], &[1.0, 3.0]),
        Err(AnalysisError::Degenerate { .. })
    ));
}

#[test]
fn kendall_tau_b_with_and_without_ties() {
    let a = [1.0, 2.0, 3.0, 4.0];
    assert_eq!(kendall_tau(&a, &[10.0, 20.0, 30.0, 40.0]), Ok(1.0));
    assert_eq!(kendall_tau(&a, &[4.0, 3.0, 2.0, 1.0]), Ok(-1.0));
    // One tie in the first sample: C = 5, D = 0, n0 = 6, n1 = 1 → 5/√30.
    let t = kendall_tau(&[1.0, 2.0, 2.0, 3.0], &a).unwrap_or(f64::NAN);
    assert!((t - 5.0 / 30f64.sqrt()).abs() < 1e-12);
    // Against (1, 3, 2, 0.5): C = 2, D = 4 of 6 pairs → −1/3.
    let t = kendall_tau(&a, &[1.0, 3.0, 2.0, 0.5]).unwrap_or(f64::NAN);
    assert!((t + 1.0 / 3.0).abs() < 1e-12, "{t}");
    assert!(matches!(
        kendall_tau(&[1.0, 1.0], &[1.0, 2.0]),
        Err(AnalysisError::Degenerate { .. })
    ));
}

#[test]
fn rejects_bad_arrays() {
    let mut a = l9_with_dummy();
    a.codes[0][3] = 2;
    assert!(matches!(
        a.check(),
        Err(AnalysisError::InvalidCode {
            run: 0,
            factor: 3,
            code: 2,
            levels: 2
        })
    ));
    let mut a = l9_with_dummy();
    a.levels[3] = 3;
    assert_eq!(
        a.check(),
        Err(AnalysisError::MissingLevel {
            factor: 3,
            level: 2
        })
    );
    let (inner, w, _, _) = table5();
    assert!(matches!(
        analyze(&inner, &w[..15], Goal::Smaller, 0.0),
        Err(AnalysisError::LengthMismatch { .. })
    ));
    let mut ragged = w.clone();
    ragged[3].pop();
    assert!(matches!(
        analyze(&inner, &ragged, Goal::Smaller, 0.0),
        Err(AnalysisError::LengthMismatch { .. })
    ));
    let mut nan = w;
    nan[7][2] = f64::NAN;
    assert!(matches!(
        analyze(&inner, &nan, Goal::Smaller, 0.0),
        Err(AnalysisError::NonFinite { index: 7, .. })
    ));
}

fn analysis_for(order: &[usize], w: &[Vec<f64>], inner: &InnerArray) -> crate::TaguchiAnalysis {
    let permuted = InnerArray {
        codes: order.iter().map(|&i| inner.codes[i].clone()).collect(),
        ..inner.clone()
    };
    let responses: Vec<Vec<f64>> = order.iter().map(|&i| w[i].clone()).collect();
    analyze(&permuted, &responses, Goal::Smaller, 0.0).unwrap_or_else(|e| panic!("{e}"))
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(48))]

    #[test]
    fn sn_and_analysis_are_invariant_under_run_order(
        order in Just((0..16).collect::<Vec<usize>>()).prop_shuffle(),
        outer in Just((0..16).collect::<Vec<usize>>()).prop_shuffle(),
    ) {
        let (inner, w, _, _) = table5();
        let identity: Vec<usize> = (0..16).collect();
        let base = analysis_for(&identity, &w, &inner);
        // Reordering the outer runs inside every inner run changes no S/N.
        let w_outer: Vec<Vec<f64>> = w.iter().map(|r| outer.iter().map(|&j| r[j]).collect()).collect();
        let shuffled = analysis_for(&order, &w_outer, &inner);
        for (k, &i) in order.iter().enumerate() {
            prop_assert!((shuffled.runs[k].sn - base.runs[i].sn).abs() < 1e-12);
        }
        prop_assert_eq!(order[shuffled.best_run], base.best_run);
        prop_assert_eq!(&shuffled.main_effects_optimum.levels, &base.main_effects_optimum.levels);
        prop_assert!((shuffled.main_effects_optimum.predicted_sn - base.main_effects_optimum.predicted_sn).abs() < 1e-10);
        for (a, b) in shuffled.sn_table.factors.iter().zip(&base.sn_table.factors) {
            prop_assert_eq!(a.rank, b.rank);
            for (x, y) in a.level_means.iter().zip(&b.level_means) {
                prop_assert!((x - y).abs() < 1e-12);
            }
        }
        for (a, b) in shuffled.anova.rows.iter().zip(&base.anova.rows) {
            prop_assert!((a.ss - b.ss).abs() < 1e-10);
        }
    }
}

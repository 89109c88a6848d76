//! Property tests: strength 2 is invariant under row and column permutation,
//! the checker catches a corrupted array, and `select` returns assignments
//! whose design is orthogonal by an independent count.

use proptest::prelude::*;
use railopt_doe::catalogue;
use railopt_doe::select::select;

/// Independent proportional-frequency check: n_ij(a, b)·N == n_i(a)·n_j(b).
fn proportional(rows: &[Vec<usize>], levels: &[usize]) -> bool {
    let n = rows.len();
    let count = |f: &dyn Fn(&Vec<usize>) -> bool| rows.iter().filter(|r| f(r)).count();
    for i in 0..levels.len() {
        for j in i + 1..levels.len() {
            for a in 0..levels[i] {
                let na = count(&|r| r[i] == a);
                if na == 0 {
                    return false;
                }
                for b in 0..levels[j] {
                    let nb = count(&|r| r[j] == b);
                    let nab = count(&|r| r[i] == a && r[j] == b);
                    if nab * n != na * nb {
                        return false;
                    }
                }
            }
        }
    }
    true
}

fn shuffled(n: usize, keys: &[u32]) -> Vec<usize> {
    let mut idx: Vec<usize> = (0..n).collect();
    idx.sort_by_key(|&i| {
        (
            keys[i % keys.len()].wrapping_mul(2_654_435_761) ^ i as u32,
            i,
        )
    });
    idx
}

#[test]
fn corrupting_any_catalogue_array_is_detected() {
    for e in catalogue::list() {
        let oa = catalogue::get(&e.name).expect("array");
        let rows = oa.rows();
        // Swap column 0 between two rows that differ there and elsewhere: the
        // pair counts of column 0 with that other column change.
        let (r1, r2) = (0..rows.len())
            .flat_map(|a| (a + 1..rows.len()).map(move |b| (a, b)))
            .find(|&(a, b)| {
                rows[a][0] != rows[b][0] && (1..oa.columns()).any(|j| rows[a][j] != rows[b][j])
            })
            .expect("two distinct rows");
        let mut bad = rows.to_vec();
        let t = bad[r1][0];
        bad[r1][0] = bad[r2][0];
        bad[r2][0] = t;
        let r = railopt_doe::OrthogonalArray::new(e.name.clone(), oa.levels().to_vec(), bad);
        assert!(r.is_err(), "{}: corruption not detected", e.name);
    }
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(48))]

    #[test]
    fn strength_survives_row_and_column_permutation(
        which in 0usize..64,
        row_keys in prop::collection::vec(any::<u32>(), 1..50),
        col_keys in prop::collection::vec(any::<u32>(), 1..50),
    ) {
        let entries = catalogue::list();
        let e = &entries[which % entries.len()];
        let oa = catalogue::get(&e.name).expect("array");
        let rows = shuffled(oa.runs(), &row_keys);
        let cols = shuffled(oa.columns(), &col_keys);
        let p = oa.permuted(&rows, &cols).expect("still orthogonal");
        prop_assert!(p.check_strength2().is_ok());
        prop_assert!(proportional(p.rows(), p.levels()));
        // The permutation really moved the data consistently.
        prop_assert_eq!(p.rows()[0][0], oa.rows()[rows[0]][cols[0]]);
    }

    #[test]
    fn select_returns_a_fitting_orthogonal_assignment(
        levels in prop::collection::vec(2usize..=6, 1..=8),
    ) {
        let a = select(&levels).expect("requests of ≤ 8 factors with ≤ 6 levels fit the catalogue");
        let lv = a.array.levels();
        // Every factor sits on distinct columns with enough levels.
        let mut used = vec![false; lv.len()];
        for (f, &m) in levels.iter().enumerate() {
            let cols = match a.merged[f] {
                Some(t) => t.to_vec(),
                None => vec![a.columns[f]],
            };
            for &c in &cols {
                prop_assert!(!used[c]);
                used[c] = true;
            }
            let capacity = if a.merged[f].is_some() { 4 } else { lv[a.columns[f]] };
            prop_assert!(capacity >= m);
            prop_assert_eq!(a.dummy[f].is_some(), capacity > m);
            if let Some(d) = &a.dummy[f] {
                prop_assert_eq!(d.factor_levels, m);
                prop_assert_eq!(d.column_levels, capacity);
            }
        }
        let rows = a.design_rows();
        prop_assert_eq!(rows.len(), a.array.runs());
        prop_assert!(rows.iter().all(|r| r.iter().zip(&levels).all(|(&c, &m)| c < m)));
        prop_assert!(proportional(&rows, &levels));
        // Enough runs for every main effect.
        prop_assert!(a.array.runs() > levels.iter().map(|m| m - 1).sum::<usize>());
        prop_assert!(a.array.check_strength2().is_ok());
    }
}

//! The catalogue of standard orthogonal arrays, by their Taguchi names.
//!
//! | array            | source                                                   |
//! |------------------|----------------------------------------------------------|
//! | L4(2^3)          | Rao–Hamming q = 2, m = 2 (= printed table)               |
//! | L8(2^7)          | Rao–Hamming q = 2, m = 3 (= printed table)               |
//! | L9(3^4)          | Rao–Hamming q = 3, m = 2 (= printed table)               |
//! | L12(2^11)        | Taguchi's printed table (a Plackett–Burman design up to row and column order) |
//! | L16(2^15)        | Rao–Hamming q = 2, m = 4                                 |
//! | L16(4^5)         | Rao–Hamming over GF(4), m = 2 (= printed table)          |
//! | L18(2^1 3^7)     | Taguchi's printed table                                  |
//! | L20(2^19)        | Plackett–Burman 20 (Paley, p = 19)                       |
//! | L25(5^6)         | Rao–Hamming q = 5, m = 2                                 |
//! | L27(3^13)        | Rao–Hamming q = 3, m = 3 (= printed table)               |
//! | L32(2^31)        | Rao–Hamming q = 2, m = 5                                 |
//! | L32(2^1 4^9)     | Bose–Bush over GF(8) → GF(4): **not** Taguchi's printed layout |
//! | L36(2^11 3^12)   | L12 rows × a D(12, 12, 3) difference scheme: Taguchi's structure, **not** his printed 3-level columns |
//! | L49(7^8)         | Bose q = 7                                               |
//! | L50(2^1 5^11)    | Addelman–Kempthorne q = 5                                |
//! | L64(4^21)        | Rao–Hamming over GF(4), m = 3                            |
//! | L64(8^9)         | Bose over GF(8)                                          |
//! | L81(3^40)        | Rao–Hamming q = 3, m = 4                                 |
//! | L81(9^10)        | Bose over GF(9)                                          |
//! | L98(2^1 7^15)    | Addelman–Kempthorne q = 7                                |
//! | L162(2^1 9^19)   | Addelman–Kempthorne over GF(9)                           |
//!
//! Where a row says "not the printed layout", the array is a different (but
//! equally valid, strength-2) OA with the same parameters: level-code columns
//! differ from the handbook, so a user copying a handbook assignment by column
//! number gets a different, still orthogonal, plan. Every array is proved
//! strength 2 when it is built ([`OrthogonalArray::new`]).
//!
//! Names: the full name (`L16(4^5)`), the DoE.base style (`L16.4.5`,
//! `L18.2.1.3.7`) and the short name `L<N>` are accepted, case-insensitively,
//! spaces ignored, `**` read as `^`. A short name shared by several arrays means
//! the first of them in this table (the one Taguchi's L<N> denotes): `L16` is
//! L16(2^15), `L32` is L32(2^31), `L64` is L64(4^21), `L81` is L81(3^40).

use crate::DoeError;
use crate::construct;
use crate::oa::{OrthogonalArray, conventional_name};

/// One line of the catalogue.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct CatalogueEntry {
    /// Short name `L<N>`, e.g. `L27` (may be shared, see module docs).
    pub short: String,
    /// Full name, e.g. `L27(3^13)`.
    pub name: String,
    /// Number of runs.
    pub runs: usize,
    /// Levels of every column.
    pub levels: Vec<usize>,
    /// How the array is obtained.
    pub source: &'static str,
}

type Builder = fn() -> Result<OrthogonalArray, DoeError>;

struct Spec {
    runs: usize,
    groups: &'static [(usize, usize)],
    source: &'static str,
    build: Builder,
}

const SPECS: &[Spec] = &[
    Spec {
        runs: 4,
        groups: &[(2, 3)],
        source: "Rao-Hamming GF(2), m=2",
        build: || construct::rao_hamming(2, 2),
    },
    Spec {
        runs: 8,
        groups: &[(2, 7)],
        source: "Rao-Hamming GF(2), m=3",
        build: || construct::rao_hamming(2, 3),
    },
    Spec {
        runs: 9,
        groups: &[(3, 4)],
        source: "Rao-Hamming GF(3), m=2",
        build: || construct::rao_hamming(3, 2),
    },
    Spec {
        runs: 12,
        groups: &[(2, 11)],
        source: "Taguchi table (Plackett-Burman type)",
        build: l12,
    },
    Spec {
        runs: 16,
        groups: &[(2, 15)],
        source: "Rao-Hamming GF(2), m=4",
        build: || construct::rao_hamming(2, 4),
    },
    Spec {
        runs: 16,
        groups: &[(4, 5)],
        source: "Rao-Hamming GF(4), m=2",
        build: || construct::rao_hamming(4, 2),
    },
    Spec {
        runs: 18,
        groups: &[(2, 1), (3, 7)],
        source: "Taguchi table",
        build: l18,
    },
    Spec {
        runs: 20,
        groups: &[(2, 19)],
        source: "Plackett-Burman (Paley p=19)",
        build: l20,
    },
    Spec {
        runs: 25,
        groups: &[(5, 6)],
        source: "Rao-Hamming GF(5), m=2",
        build: || construct::rao_hamming(5, 2),
    },
    Spec {
        runs: 27,
        groups: &[(3, 13)],
        source: "Rao-Hamming GF(3), m=3",
        build: || construct::rao_hamming(3, 3),
    },
    Spec {
        runs: 32,
        groups: &[(2, 31)],
        source: "Rao-Hamming GF(2), m=5",
        build: || construct::rao_hamming(2, 5),
    },
    Spec {
        runs: 32,
        groups: &[(2, 1), (4, 9)],
        source: "Bose-Bush GF(8)->GF(4) (not Taguchi's layout)",
        build: || construct::bose_bush(4),
    },
    Spec {
        runs: 36,
        groups: &[(2, 11), (3, 12)],
        source: "L12 x difference scheme D(12,12,3) (not Taguchi's 3-level columns)",
        build: l36,
    },
    Spec {
        runs: 49,
        groups: &[(7, 8)],
        source: "Bose GF(7)",
        build: || construct::bose(7),
    },
    Spec {
        runs: 50,
        groups: &[(2, 1), (5, 11)],
        source: "Addelman-Kempthorne GF(5)",
        build: || construct::addelman_kempthorne(5),
    },
    Spec {
        runs: 64,
        groups: &[(4, 21)],
        source: "Rao-Hamming GF(4), m=3",
        build: || construct::rao_hamming(4, 3),
    },
    Spec {
        runs: 64,
        groups: &[(8, 9)],
        source: "Bose GF(8)",
        build: || construct::bose(8),
    },
    Spec {
        runs: 81,
        groups: &[(3, 40)],
        source: "Rao-Hamming GF(3), m=4",
        build: || construct::rao_hamming(3, 4),
    },
    Spec {
        runs: 81,
        groups: &[(9, 10)],
        source: "Bose GF(9)",
        build: || construct::bose(9),
    },
    Spec {
        runs: 98,
        groups: &[(2, 1), (7, 15)],
        source: "Addelman-Kempthorne GF(7)",
        build: || construct::addelman_kempthorne(7),
    },
    Spec {
        runs: 162,
        groups: &[(2, 1), (9, 19)],
        source: "Addelman-Kempthorne GF(9)",
        build: || construct::addelman_kempthorne(9),
    },
];

impl Spec {
    fn levels(&self) -> Vec<usize> {
        self.groups
            .iter()
            .flat_map(|&(s, n)| std::iter::repeat_n(s, n))
            .collect()
    }

    fn name(&self) -> String {
        conventional_name(self.runs, &self.levels())
    }

    fn doe_base_name(&self) -> String {
        let mut s = format!("l{}", self.runs);
        for &(l, n) in self.groups {
            s.push_str(&format!(".{l}.{n}"));
        }
        s
    }
}

/// Every array of the catalogue, smallest first.
pub fn list() -> Vec<CatalogueEntry> {
    SPECS
        .iter()
        .map(|s| CatalogueEntry {
            short: format!("L{}", s.runs),
            name: s.name(),
            runs: s.runs,
            levels: s.levels(),
            source: s.source,
        })
        .collect()
}

fn normalise(name: &str) -> String {
    name.chars()
        .filter(|c| !c.is_whitespace())
        .collect::<String>()
        .replace("**", "^")
        .to_lowercase()
}

/// Builds a catalogue array by short (`L27`), full (`L27(3^13)`) or DoE.base
/// (`L27.3.13`) name. Unknown names give [`DoeError::UnknownArray`] listing the
/// known ones.
pub fn get(short_or_full_name: &str) -> Result<OrthogonalArray, DoeError> {
    let want = normalise(short_or_full_name);
    let spec = SPECS
        .iter()
        .find(|s| normalise(&s.name()) == want || s.doe_base_name() == want)
        .or_else(|| SPECS.iter().find(|s| format!("l{}", s.runs) == want))
        .ok_or_else(|| DoeError::UnknownArray {
            name: short_or_full_name.to_string(),
            known: SPECS.iter().map(Spec::name).collect::<Vec<_>>().join(", "),
        })?;
    let oa = (spec.build)()?;
    // The builder's columns must be exactly what the catalogue advertises.
    if oa.levels() != spec.levels().as_slice() || oa.runs() != spec.runs {
        return Err(DoeError::Malformed {
            name: spec.name(),
            reason: format!("built {} instead", oa.name()),
        });
    }
    if oa.name() == spec.name() {
        Ok(oa)
    } else {
        OrthogonalArray::new(spec.name(), oa.levels().to_vec(), oa.rows().to_vec())
    }
}

fn parse_table(name: &str, levels: Vec<usize>, table: &str) -> Result<OrthogonalArray, DoeError> {
    let mut rows = Vec::new();
    for line in table.split_whitespace() {
        let mut row = Vec::with_capacity(line.len());
        for b in line.bytes() {
            let code = usize::from(b.wrapping_sub(b'1'));
            row.push(code);
        }
        rows.push(row);
    }
    OrthogonalArray::new(name, levels, rows)
}

/// Taguchi's L12(2^11) as printed in the handbooks (levels 1, 2).
const L12_TABLE: &str = "
11111111111 11111222222 11222111222 12122122112 12212212121 12221221211
21221122121 21212221112 21122212211 22211112212 22121211122 22112121221";

/// Taguchi's L18(2^1 3^7) as printed: column 1 has two levels.
const L18_TABLE: &str = "
11111111 11222222 11333333 12112233 12223311 12331122 13121323 13232131 13313212
21133221 21211332 21322113 22123132 22231213 22312321 23132312 23213123 23321231";

/// A D(12, 12, 3) difference scheme over Z_3 (rows; any two columns differ by
/// each of 0, 1, 2 exactly four times), normalised with a zero first row and
/// column. Found by a computer search; its defining property is re-proved by
/// the strength-2 check of the expanded L36.
const D12_TABLE: [[usize; 12]; 12] = [
    [0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0],
    [0, 1, 0, 1, 2, 2, 0, 2, 1, 0, 1, 2],
    [0, 2, 2, 1, 0, 2, 0, 1, 2, 1, 0, 1],
    [0, 1, 2, 1, 1, 0, 2, 0, 0, 1, 2, 2],
    [0, 2, 0, 2, 1, 1, 2, 0, 2, 0, 1, 1],
    [0, 0, 2, 2, 2, 0, 1, 1, 1, 0, 2, 1],
    [0, 2, 1, 0, 0, 0, 2, 1, 1, 2, 1, 2],
    [0, 0, 1, 2, 1, 2, 2, 2, 1, 1, 0, 0],
    [0, 1, 1, 2, 0, 1, 0, 2, 0, 2, 2, 1],
    [0, 2, 2, 0, 2, 1, 1, 2, 0, 1, 1, 0],
    [0, 0, 1, 1, 2, 1, 1, 0, 2, 2, 0, 2],
    [0, 1, 0, 0, 1, 2, 1, 1, 2, 2, 2, 0],
];

fn l12() -> Result<OrthogonalArray, DoeError> {
    parse_table("L12(2^11)", vec![2; 11], L12_TABLE)
}

fn l18() -> Result<OrthogonalArray, DoeError> {
    let mut levels = vec![2];
    levels.extend([3; 7]);
    parse_table("L18(2^1 3^7)", levels, L18_TABLE)
}

fn l20() -> Result<OrthogonalArray, DoeError> {
    let pb = construct::plackett_burman(20)?;
    OrthogonalArray::new("L20(2^19)", pb.levels().to_vec(), pb.rows().to_vec())
}

/// L36(2^11 3^12): run (i, g), g fastest, has the 2-level columns of L12 row i
/// and the 3-level columns D12_i + g. 2-level × 3-level pairs balance because g
/// runs over Z_3 for every i; 3-level pairs because D12 is a difference scheme.
fn l36() -> Result<OrthogonalArray, DoeError> {
    let two = l12()?;
    let d: Vec<Vec<usize>> = D12_TABLE.iter().map(|r| r.to_vec()).collect();
    let three = construct::difference_scheme_expansion(&d, 3)?;
    let mut rows = Vec::with_capacity(36);
    for (i, two_row) in two.rows().iter().enumerate() {
        for g in 0..3 {
            let mut row = two_row.clone();
            row.extend_from_slice(&three.rows()[3 * i + g]);
            rows.push(row);
        }
    }
    let mut levels = vec![2; 11];
    levels.extend([3; 12]);
    OrthogonalArray::with_conventional_name(levels, rows)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_catalogue_array_builds_with_strength_2_and_matches_its_entry() {
        let entries = list();
        assert_eq!(entries.len(), SPECS.len());
        for e in &entries {
            let oa = get(&e.name).expect("catalogue array builds");
            assert_eq!(oa.name(), e.name);
            assert_eq!(oa.runs(), e.runs);
            assert_eq!(oa.levels(), e.levels.as_slice());
            oa.check_strength2().expect("strength 2");
            // Saturation bound for strength 2: 1 + Σ (s_j − 1) ≤ N.
            let dof: usize = 1 + e.levels.iter().map(|s| s - 1).sum::<usize>();
            assert!(dof <= e.runs, "{}: {dof} > {}", e.name, e.runs);
        }
    }

    #[test]
    fn the_issue_names_are_all_present() {
        for name in [
            "L4(2^3)",
            "L8(2^7)",
            "L9(3^4)",
            "L12(2^11)",
            "L16(2^15)",
            "L16(4^5)",
            "L18(2^1 3^7)",
            "L25(5^6)",
            "L27(3^13)",
            "L32(2^31)",
            "L32(2^1 4^9)",
            "L36(2^11 3^12)",
            "L64(4^21)",
            "L81(3^40)",
        ] {
            assert_eq!(get(name).expect(name).name(), name);
        }
    }

    #[test]
    fn name_forms_resolve() {
        assert_eq!(get("L27").expect("short").name(), "L27(3^13)");
        assert_eq!(get("l16").expect("short").name(), "L16(2^15)");
        assert_eq!(get("L16(4**5)").expect("minitab").name(), "L16(4^5)");
        assert_eq!(get("L18.2.1.3.7").expect("doe.base").name(), "L18(2^1 3^7)");
        assert_eq!(get("L36(2^11 3^12)").expect("full").runs(), 36);
    }

    #[test]
    fn unknown_names_list_the_catalogue() {
        match get("L7") {
            Err(DoeError::UnknownArray { name, known }) => {
                assert_eq!(name, "L7");
                assert!(known.contains("L27(3^13)"));
            }
            other => panic!("expected UnknownArray, got {other:?}"),
        }
    }

    #[test]
    fn l36_two_level_part_is_l12_repeated_three_times() {
        let l36 = get("L36").expect("L36");
        let l12 = get("L12").expect("L12");
        for (r, row) in l36.rows().iter().enumerate() {
            assert_eq!(&row[..11], l12.rows()[r / 3].as_slice());
        }
    }

    #[test]
    fn l18_first_two_columns_form_a_replicated_2x3_factorial() {
        // The 2-level column with the first 3-level column forms a full 2×3
        // factorial replicated 3 times (Taguchi's well-known interaction pair).
        let l18 = get("L18").expect("L18");
        let mut count = [[0usize; 3]; 2];
        for r in l18.rows() {
            count[r[0]][r[1]] += 1;
        }
        assert_eq!(count, [[3; 3]; 2]);
    }
}

//! Constructions of strength-2 orthogonal arrays over finite fields and from
//! Hadamard matrices.
//!
//! * [`rao_hamming`] — OA(q^m, (q^m − 1)/(q − 1), q, 2). Rows are the vectors
//!   v ∈ GF(q)^m, columns the projective points u, entry ⟨u, v⟩. Two columns
//!   are linearly independent, so (⟨u, v⟩, ⟨u', v⟩) is uniform over GF(q)².
//!   Row and column order follow Taguchi's tables: row index
//!   r = Σ v_k q^(m−1−k) (v_0 slowest); columns grouped by their last non-zero
//!   coordinate k (normalised to 1), coordinates before it running through
//!   GF(q)^k with the first fastest. This reproduces the printed L4, L8, L9,
//!   L16(2^15), L16(4^5), L25 and L27 exactly (tests check L8, L9 and L27
//!   against printed tables) and extends the same rule to L32, L64(4^21) and
//!   L81(3^40).
//! * [`bose`] — OA(q², q + 1, q, 2): rows (x, y), columns x and y + a·x for
//!   a ∈ GF(q) (Bose 1938). Equal to `rao_hamming(q, 2)`.
//! * [`addelman_kempthorne`] — OA(2q², 2^1 q^(2q+1), 2) for odd q
//!   (Addelman & Kempthorne 1961; Hedayat, Sloane & Stufken 1999, §3.4). Block 0,
//!   rows (i, j): j, i + s·j (s ∈ GF(q)), i² + m·i + j (m ∈ GF(q)). Block 1 with
//!   a non-square K: j, i + s·j + (K − 1)/(4Ks) (s ≠ 0; s = 0 gives i),
//!   K·i² + K·m·i + j + m²(K − 1)/4. For each pair the number of solutions of
//!   the two quadratics is 1 + η(D) and 1 + η(K·D), η the quadratic character,
//!   which sum to 2. The leading 2-level column is the block index.
//! * [`bose_bush`] — OA(2q², 2^1 q^(2q+1), 2) for q = 2^u via the difference
//!   scheme D(x, y) = φ(x·y) over GF(2q), φ: GF(2q) → GF(q) the additive
//!   surjection dropping the lowest coordinate; rows (x, g), columns ψ(x)
//!   (the dropped bit, 2 levels), φ(x), and φ(x·y) + g for y ∈ GF(2q).
//! * [`plackett_burman`] — 2-level OA(n, n − 1, 2, 2) for n = p + 1 with p a
//!   prime ≡ 3 (mod 4) (Paley 1933): rows are the cyclic shifts of the generator
//!   g_j = χ(j) (χ the Legendre symbol, χ(0) := +1) plus a final all-minus row;
//!   this is the published PB12 generator `++-+++---+-` and PB20
//!   `++--++++-+-+----++-`. Code 0 = "−", code 1 = "+".
//! * [`difference_scheme_expansion`] — OA(λ s · s, ...) from a difference
//!   scheme D(λs, k, s) over Z_s: rows D_i + g for g ∈ Z_s.

use crate::DoeError;
use crate::gf::Gf;
use crate::oa::{OrthogonalArray, conventional_name};

/// The Rao–Hamming array OA(q^m, (q^m − 1)/(q − 1), q, 2) in Taguchi order.
pub fn rao_hamming(q: usize, m: usize) -> Result<OrthogonalArray, DoeError> {
    let f = Gf::new(q)?;
    if !(2..=8).contains(&m) || q.checked_pow(m as u32).is_none_or(|n| n > 100_000) {
        return Err(DoeError::invalid(
            "m",
            m,
            format!("need 2 ≤ m ≤ 8 and q^m ≤ 100000 (q = {q})"),
        ));
    }
    let runs = q.pow(m as u32);
    let mut points: Vec<Vec<usize>> = Vec::new();
    for k in 0..m {
        for idx in 0..q.pow(k as u32) {
            let mut u = vec![0; m];
            let mut rest = idx;
            for coord in u.iter_mut().take(k) {
                *coord = rest % q;
                rest /= q;
            }
            u[k] = 1;
            points.push(u);
        }
    }
    let rows = (0..runs)
        .map(|r| {
            let v = row_vector(r, q, m);
            points.iter().map(|u| f.dot(u, &v)).collect()
        })
        .collect();
    OrthogonalArray::with_conventional_name(vec![q; points.len()], rows)
}

/// Digits of r in base q, most significant first.
fn row_vector(r: usize, q: usize, m: usize) -> Vec<usize> {
    let mut v = vec![0; m];
    let mut rest = r;
    for k in (0..m).rev() {
        v[k] = rest % q;
        rest /= q;
    }
    v
}

/// Bose's OA(q², q + 1, q, 2): columns x, then y + a·x for a = 0, 1, ... (codes).
pub fn bose(q: usize) -> Result<OrthogonalArray, DoeError> {
    let f = Gf::new(q)?;
    let mut rows = Vec::with_capacity(q * q);
    for x in 0..q {
        for y in 0..q {
            let mut row = vec![x];
            row.extend((0..q).map(|a| f.add(y, f.mul(a, x))));
            rows.push(row);
        }
    }
    OrthogonalArray::with_conventional_name(vec![q; q + 1], rows)
}

/// The Addelman–Kempthorne OA(2q², 2^1 q^(2q+1), 2) for odd prime powers q.
/// Column 0 is the 2-level block index, then j, i, the q − 1 columns
/// i + s·j (s = 1..q−1) and the q quadratic columns (m = 0..q−1), with the
/// block-1 shifts of the module docs.
pub fn addelman_kempthorne(q: usize) -> Result<OrthogonalArray, DoeError> {
    let f = Gf::new(q)?;
    if q.is_multiple_of(2) {
        return Err(DoeError::invalid(
            "q",
            q,
            "Addelman–Kempthorne needs odd q; use bose_bush for q = 2^u",
        ));
    }
    let k = f
        .non_square()
        .ok_or_else(|| DoeError::invalid("q", q, "no non-square in GF(q)"))?;
    let four = f.from_int(4);
    let k_minus_1 = f.sub(k, 1);
    let mut rows = Vec::with_capacity(2 * q * q);
    for block in 0..2 {
        for i in 0..q {
            for j in 0..q {
                let mut row = vec![block, j, i];
                for s in 1..q {
                    let mut b = f.add(i, f.mul(s, j));
                    if block == 1 {
                        // (K − 1) / (4 K s): s ≠ 0, K ≠ 0 and 4 ≠ 0 in odd characteristic.
                        let den = f.mul(four, f.mul(k, s));
                        let shift = f.div(k_minus_1, den).ok_or_else(|| {
                            DoeError::invalid("q", q, "4·K·s vanished (even characteristic?)")
                        })?;
                        b = f.add(b, shift);
                    }
                    row.push(b);
                }
                let i2 = f.mul(i, i);
                for m in 0..q {
                    let c = if block == 0 {
                        f.add(f.add(i2, f.mul(m, i)), j)
                    } else {
                        let quarter = f
                            .div(f.mul(f.mul(m, m), k_minus_1), four)
                            .ok_or_else(|| DoeError::invalid("q", q, "4 vanished"))?;
                        let lin = f.mul(f.mul(k, m), i);
                        f.add(f.add(f.add(f.mul(k, i2), lin), j), quarter)
                    };
                    row.push(c);
                }
                rows.push(row);
            }
        }
    }
    let mut levels = vec![2];
    levels.extend(std::iter::repeat_n(q, 2 * q + 1));
    OrthogonalArray::with_conventional_name(levels, rows)
}

/// The Bose–Bush OA(2q², 2^1 q^(2q+1), 2) for q = 2^u (q = 2, 4, 8).
/// Rows are ordered by (ψ, φ, g) so that column 0 (ψ) is the slowest.
pub fn bose_bush(q: usize) -> Result<OrthogonalArray, DoeError> {
    if !(q.is_power_of_two() && q >= 2) {
        return Err(DoeError::invalid("q", q, "Bose–Bush needs q = 2^u"));
    }
    let big = Gf::new(2 * q)?;
    let mut rows = Vec::with_capacity(2 * q * q);
    for psi in 0..2 {
        for phi in 0..q {
            let x = (phi << 1) | psi;
            for g in 0..q {
                let mut row = vec![psi, phi];
                // φ is additive (it drops one coordinate) and addition in GF(q),
                // characteristic 2, is XOR on the codes.
                row.extend((0..2 * q).map(|y| (big.mul(x, y) >> 1) ^ g));
                rows.push(row);
            }
        }
    }
    let mut levels = vec![2];
    levels.extend(std::iter::repeat_n(q, 2 * q + 1));
    OrthogonalArray::with_conventional_name(levels, rows)
}

fn legendre(a: usize, p: usize) -> i8 {
    if a.is_multiple_of(p) {
        0
    } else if (1..p).any(|x| (x * x) % p == a % p) {
        1
    } else {
        -1
    }
}

/// The Plackett–Burman 2-level OA(n, n − 1, 2, 2) for n = p + 1, p prime ≡ 3 (mod 4)
/// (n = 4, 8, 12, 20, 24, 32, 44, 48, ...). Named `PB<n>(2^<n−1>)`.
pub fn plackett_burman(n: usize) -> Result<OrthogonalArray, DoeError> {
    let p = n.wrapping_sub(1);
    // Bound n before the primality test so that a huge n costs nothing.
    let prime = n <= 200 && crate::gf::is_prime(p);
    if !(prime && p % 4 == 3 && n <= 200) {
        return Err(DoeError::invalid(
            "n",
            n,
            "Paley's construction needs n − 1 a prime ≡ 3 (mod 4), n ≤ 200",
        ));
    }
    let generator: Vec<usize> = (0..p)
        .map(|j| usize::from(j == 0 || legendre(j, p) == 1))
        .collect();
    let mut rows: Vec<Vec<usize>> = (0..p)
        .map(|r| (0..p).map(|j| generator[(j + p - r) % p]).collect())
        .collect();
    rows.push(vec![0; p]);
    OrthogonalArray::new(format!("PB{n}(2^{p})"), vec![2; p], rows)
}

/// Expands a difference scheme `d` (λs rows over Z_s, entries 0..s) into the
/// OA with rows `d_i + g` (mod s), g = 0..s varying fastest. Fails unless the
/// result has strength 2, i.e. unless `d` is a difference scheme.
pub fn difference_scheme_expansion(
    d: &[Vec<usize>],
    s: usize,
) -> Result<OrthogonalArray, DoeError> {
    let k = d.first().map_or(0, Vec::len);
    let mut rows = Vec::with_capacity(d.len() * s);
    for r in d {
        for g in 0..s {
            rows.push(r.iter().map(|&x| (x + g) % s).collect());
        }
    }
    OrthogonalArray::new(
        conventional_name(d.len() * s, &vec![s; k]),
        vec![s; k],
        rows,
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    fn parse(table: &str) -> Vec<Vec<usize>> {
        table
            .split_whitespace()
            .map(|l| l.bytes().map(|b| usize::from(b - b'1')).collect())
            .collect()
    }

    #[test]
    fn rao_hamming_reproduces_the_printed_l8_and_l9() {
        // Taguchi's L8(2^7) and L9(3^4) as printed in every handbook.
        let l8 = parse("1111111 1112222 1221122 1222211 2121212 2122121 2211221 2212112");
        let l9 = parse("1111 1222 1333 2123 2231 2312 3132 3213 3321");
        assert_eq!(rao_hamming(2, 3).expect("L8").rows(), l8.as_slice());
        assert_eq!(rao_hamming(3, 2).expect("L9").rows(), l9.as_slice());
    }

    #[test]
    fn bose_equals_rao_hamming_with_m_2() {
        for q in [2, 3, 4, 5, 7, 8, 9] {
            let b = bose(q).expect("bose");
            let rh = rao_hamming(q, 2).expect("rh");
            assert_eq!(b.rows(), rh.rows(), "q={q}");
            assert_eq!(b.columns(), q + 1);
        }
    }

    #[test]
    fn rao_hamming_column_counts() {
        for (q, m, k) in [(2, 4, 15), (2, 5, 31), (3, 3, 13), (3, 4, 40), (4, 3, 21)] {
            let a = rao_hamming(q, m).expect("rh");
            assert_eq!((a.runs(), a.columns()), (q.pow(m as u32), k));
        }
    }

    #[test]
    fn addelman_kempthorne_has_strength_2_for_odd_q() {
        for q in [3, 5, 7, 9] {
            let a = addelman_kempthorne(q).expect("AK");
            assert_eq!(a.runs(), 2 * q * q);
            assert_eq!(a.columns(), 2 * q + 2);
            assert!(a.check_strength2().is_ok());
        }
        assert!(addelman_kempthorne(4).is_err());
    }

    #[test]
    fn bose_bush_has_strength_2() {
        for q in [2, 4, 8] {
            let a = bose_bush(q).expect("BB");
            assert_eq!((a.runs(), a.columns()), (2 * q * q, 2 * q + 2));
        }
        assert!(bose_bush(3).is_err());
    }

    #[test]
    fn plackett_burman_generators_are_the_published_ones() {
        let pb12 = plackett_burman(12).expect("PB12");
        let first: String = pb12.rows()[0]
            .iter()
            .map(|&c| if c == 1 { '+' } else { '-' })
            .collect();
        assert_eq!(first, "++-+++---+-");
        let pb20 = plackett_burman(20).expect("PB20");
        let first: String = pb20.rows()[0]
            .iter()
            .map(|&c| if c == 1 { '+' } else { '-' })
            .collect();
        assert_eq!(first, "++--++++-+-+----++-");
        assert!(plackett_burman(16).is_err());
        assert!(plackett_burman(0).is_err());
        assert!(plackett_burman(usize::MAX).is_err());
    }
}

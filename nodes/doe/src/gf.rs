//! Finite-field arithmetic GF(q) for the orthogonal-array constructions.
//!
//! For a prime `q = p` the field is the integers modulo `p`. For a prime power
//! `q = p^m` (m > 1) it is the polynomial representation GF(p)[x] / f(x) with a
//! monic irreducible `f` of degree `m`; an element is stored as the integer
//! `c_0 + c_1 p + ... + c_{m-1} p^{m-1}` of its coefficients `c_i` (so in GF(4)
//! with f = x² + x + 1 the codes 0, 1, 2, 3 stand for 0, 1, x, x + 1).
//! Arithmetic modulo `q` would *not* be a field for q = 4, 8, 9: the zero
//! divisor 2·2 = 0 (mod 4) would break every construction built on it.
//!
//! Irreducible polynomials used (coefficients from x⁰ up):
//! GF(4): x² + x + 1, GF(8): x³ + x + 1, GF(9): x² + 1, GF(16): x⁴ + x + 1,
//! GF(25): x² + x + 2, GF(27): x³ + 2x + 1. [`Gf::new`] verifies at build time
//! that every non-zero element has an inverse, so a wrong polynomial cannot
//! slip through silently.

use crate::DoeError;

/// Largest field order accepted (addition and multiplication are tabulated).
pub const MAX_ORDER: usize = 256;

/// A finite field GF(q) with tabulated addition and multiplication.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Gf {
    q: usize,
    p: usize,
    m: usize,
    add: Vec<usize>,
    mul: Vec<usize>,
    neg: Vec<usize>,
    inv: Vec<usize>,
}

/// Monic irreducible polynomials for the prime-power orders supported, as
/// coefficients c_0..c_{m-1} (the leading 1 is implicit).
fn irreducible(q: usize) -> Option<&'static [usize]> {
    match q {
        4 => Some(&[1, 1]),
        8 => Some(&[1, 1, 0]),
        9 => Some(&[1, 0]),
        16 => Some(&[1, 1, 0, 0]),
        25 => Some(&[2, 1]),
        27 => Some(&[1, 2, 0]),
        _ => None,
    }
}

/// Whether n is prime.
pub(crate) fn is_prime(n: usize) -> bool {
    n >= 2
        && (2..)
            .take_while(|d| d * d <= n)
            .all(|d| !n.is_multiple_of(d))
}

/// Splits `q` into `(p, m)` with `q = p^m`, `p` prime, if possible.
pub fn prime_power(q: usize) -> Option<(usize, usize)> {
    if q < 2 {
        return None;
    }
    let p = (2..=q).find(|d| q.is_multiple_of(*d))?;
    let mut rest = q;
    let mut m = 0;
    while rest.is_multiple_of(p) {
        rest /= p;
        m += 1;
    }
    (rest == 1 && is_prime(p)).then_some((p, m))
}

fn digits(mut a: usize, p: usize, m: usize) -> Vec<usize> {
    let mut d = Vec::with_capacity(m);
    for _ in 0..m {
        d.push(a % p);
        a /= p;
    }
    d
}

fn undigits(d: &[usize], p: usize) -> usize {
    d.iter().rev().fold(0, |acc, &c| acc * p + c)
}

impl Gf {
    /// Builds GF(q). Supported: every prime `q ≤ 256` and q = 4, 8, 9, 16, 25, 27.
    pub fn new(q: usize) -> Result<Self, DoeError> {
        let unsupported = |reason: &str| DoeError::UnsupportedField {
            q,
            reason: reason.to_string(),
        };
        if q > MAX_ORDER {
            return Err(unsupported("order too large for tabulated arithmetic"));
        }
        let (p, m) = prime_power(q).ok_or_else(|| unsupported("not a prime power"))?;
        let poly: &[usize] = if m == 1 {
            &[]
        } else {
            irreducible(q).ok_or_else(|| unsupported("no irreducible polynomial tabulated"))?
        };
        let mut add = vec![0; q * q];
        let mut mul = vec![0; q * q];
        for a in 0..q {
            let da = digits(a, p, m);
            for b in 0..q {
                let db = digits(b, p, m);
                let sum: Vec<usize> = da.iter().zip(&db).map(|(x, y)| (x + y) % p).collect();
                add[a * q + b] = undigits(&sum, p);
                mul[a * q + b] = if m == 1 {
                    (a * b) % p
                } else {
                    undigits(&poly_mul_mod(&da, &db, poly, p), p)
                };
            }
        }
        let mut neg = vec![0; q];
        let mut inv = vec![0; q];
        for a in 0..q {
            neg[a] = (0..q).find(|&b| add[a * q + b] == 0).ok_or_else(|| {
                unsupported("addition table has no inverse (internal arithmetic error)")
            })?;
            if a != 0 {
                inv[a] = (1..q)
                    .find(|&b| mul[a * q + b] == 1)
                    .ok_or_else(|| unsupported("polynomial is reducible: zero divisors"))?;
            }
        }
        Ok(Self {
            q,
            p,
            m,
            add,
            mul,
            neg,
            inv,
        })
    }

    /// The number of elements q.
    pub fn order(&self) -> usize {
        self.q
    }

    /// The characteristic p.
    pub fn characteristic(&self) -> usize {
        self.p
    }

    /// The extension degree m (q = p^m).
    pub fn degree(&self) -> usize {
        self.m
    }

    /// a + b. Arguments are reduced modulo q first so that no call can index out of range.
    pub fn add(&self, a: usize, b: usize) -> usize {
        self.add[(a % self.q) * self.q + b % self.q]
    }

    /// a − b.
    pub fn sub(&self, a: usize, b: usize) -> usize {
        self.add(a, self.neg(b))
    }

    /// a · b.
    pub fn mul(&self, a: usize, b: usize) -> usize {
        self.mul[(a % self.q) * self.q + b % self.q]
    }

    /// −a.
    pub fn neg(&self, a: usize) -> usize {
        self.neg[a % self.q]
    }

    /// a⁻¹, or `None` for a = 0.
    pub fn inv(&self, a: usize) -> Option<usize> {
        let a = a % self.q;
        (a != 0).then(|| self.inv[a])
    }

    /// a / b, or `None` for b = 0.
    pub fn div(&self, a: usize, b: usize) -> Option<usize> {
        self.inv(b).map(|ib| self.mul(a, ib))
    }

    /// The field element for the integer n (n·1 = 1 + 1 + ... + 1).
    pub fn from_int(&self, n: usize) -> usize {
        n % self.p
    }

    /// Whether a is a non-zero square.
    pub fn is_square(&self, a: usize) -> bool {
        !a.is_multiple_of(self.q) && (1..self.q).any(|x| self.mul(x, x) == a % self.q)
    }

    /// A non-zero non-square, which exists for odd q only.
    pub fn non_square(&self) -> Option<usize> {
        (1..self.q).find(|&a| !self.is_square(a))
    }

    /// Σ u_i v_i.
    pub fn dot(&self, u: &[usize], v: &[usize]) -> usize {
        u.iter()
            .zip(v)
            .fold(0, |acc, (&a, &b)| self.add(acc, self.mul(a, b)))
    }
}

/// Product of two polynomials over GF(p) reduced modulo the monic polynomial
/// x^m + Σ poly_i x^i.
fn poly_mul_mod(a: &[usize], b: &[usize], poly: &[usize], p: usize) -> Vec<usize> {
    let m = poly.len();
    let mut prod = vec![0; 2 * m];
    for (i, &x) in a.iter().enumerate() {
        for (j, &y) in b.iter().enumerate() {
            prod[i + j] = (prod[i + j] + x * y) % p;
        }
    }
    // x^m ≡ −Σ poly_i x^i: fold the high terms down, highest first.
    for k in (m..2 * m).rev() {
        let c = prod[k];
        if c == 0 {
            continue;
        }
        prod[k] = 0;
        for (i, &f) in poly.iter().enumerate() {
            let t = (c * f) % p;
            prod[k - m + i] = (prod[k - m + i] + p - t) % p;
        }
    }
    prod.truncate(m);
    prod
}

#[cfg(test)]
mod tests {
    use super::*;

    const ORDERS: [usize; 10] = [2, 3, 4, 5, 7, 8, 9, 16, 25, 27];

    #[test]
    fn field_axioms_hold_for_every_supported_order() {
        for q in ORDERS {
            let f = Gf::new(q).expect("field");
            for a in 0..q {
                assert_eq!(f.add(a, 0), a, "q={q}");
                assert_eq!(f.mul(a, 1), a, "q={q}");
                assert_eq!(f.add(a, f.neg(a)), 0, "q={q}");
                if a != 0 {
                    assert_eq!(f.mul(a, f.inv(a).expect("inverse")), 1, "q={q} a={a}");
                }
                for b in 0..q {
                    assert_eq!(f.add(a, b), f.add(b, a));
                    assert_eq!(f.mul(a, b), f.mul(b, a));
                    if a != 0 && b != 0 {
                        assert_ne!(f.mul(a, b), 0, "zero divisor in GF({q}): {a}·{b}");
                    }
                    for c in 0..q {
                        assert_eq!(f.add(f.add(a, b), c), f.add(a, f.add(b, c)));
                        assert_eq!(f.mul(f.mul(a, b), c), f.mul(a, f.mul(b, c)));
                        assert_eq!(f.mul(a, f.add(b, c)), f.add(f.mul(a, b), f.mul(a, c)));
                    }
                }
            }
        }
    }

    #[test]
    fn characteristic_and_multiplicative_group_order() {
        for q in ORDERS {
            let f = Gf::new(q).expect("field");
            // p·1 = 0 and a^(q−1) = 1 for every a ≠ 0 (Lagrange on the group of units).
            let p = f.characteristic();
            let mut s = 0;
            for _ in 0..p {
                s = f.add(s, 1);
            }
            assert_eq!(s, 0);
            for a in 1..q {
                let mut x = 1;
                for _ in 0..q - 1 {
                    x = f.mul(x, a);
                }
                assert_eq!(x, 1, "q={q} a={a}");
            }
        }
    }

    #[test]
    fn gf4_is_not_integers_mod_4() {
        let f = Gf::new(4).expect("GF(4)");
        // x · x = x + 1 with f = x² + x + 1: code 2·2 = 3, and 1 + 1 = 0.
        assert_eq!(f.mul(2, 2), 3);
        assert_eq!(f.add(1, 1), 0);
        assert_eq!(f.add(2, 3), 1);
    }

    #[test]
    fn rejects_non_prime_powers_and_reports_the_order() {
        for q in [0, 1, 6, 10, 12, 1000] {
            assert!(
                matches!(Gf::new(q), Err(DoeError::UnsupportedField { q: got, .. }) if got == q)
            );
        }
        assert_eq!(prime_power(81), Some((3, 4)));
        assert_eq!(prime_power(12), None);
    }

    #[test]
    fn non_squares_exist_exactly_for_odd_orders() {
        for q in ORDERS {
            let f = Gf::new(q).expect("field");
            let squares = (1..q).filter(|&a| f.is_square(a)).count();
            if q % 2 == 1 {
                assert_eq!(squares, (q - 1) / 2);
                assert!(f.non_square().is_some());
            } else {
                assert_eq!(squares, q - 1);
                assert!(f.non_square().is_none());
            }
        }
    }
}

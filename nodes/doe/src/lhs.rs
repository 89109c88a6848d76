//! Seeded maximin Latin hypercube samples for testing a surrogate between
//! (and away from) the points of an orthogonal array.
//!
//! A Latin hypercube of n points in [0, 1)^d puts exactly one point in each of
//! the n strata [k/n, (k+1)/n) of every coordinate: x_ij = (π_j(i) + u_ij)/n
//! with π_j a random permutation and u_ij ~ U[0, 1) (McKay, Beckman & Conover
//! 1979). Among `candidates` such samples the one with the largest minimum
//! pairwise Euclidean distance is kept (the maximin criterion of Johnson,
//! Moore & Ylvisaker 1990, by random search). The generator is ChaCha8 seeded
//! with `seed`, so the same arguments always give the same sample.

use rand::seq::SliceRandom;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use crate::DoeError;
use crate::design::Factor;

/// Largest sample accepted (the maximin criterion is O(n² d) per candidate).
pub const MAX_RUNS: usize = 10_000;

/// A maximin Latin hypercube of `runs` points in the unit box [0, 1)^dims.
pub fn maximin_lhs(
    runs: usize,
    dims: usize,
    seed: u64,
    candidates: usize,
) -> Result<Vec<Vec<f64>>, DoeError> {
    if runs == 0 || runs > MAX_RUNS {
        return Err(DoeError::invalid(
            "runs",
            runs,
            format!("need 1..={MAX_RUNS} points"),
        ));
    }
    if dims == 0 {
        return Err(DoeError::invalid("dims", dims, "need at least 1 dimension"));
    }
    if candidates == 0 {
        return Err(DoeError::invalid(
            "candidates",
            candidates,
            "need at least 1 candidate",
        ));
    }
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut best: Option<(f64, Vec<Vec<f64>>)> = None;
    for _ in 0..candidates {
        let sample = latin_hypercube(runs, dims, &mut rng);
        let d = min_distance(&sample);
        if best.as_ref().is_none_or(|(bd, _)| d > *bd) {
            best = Some((d, sample));
        }
    }
    Ok(best.map(|b| b.1).unwrap_or_default())
}

fn latin_hypercube(runs: usize, dims: usize, rng: &mut ChaCha8Rng) -> Vec<Vec<f64>> {
    let mut points = vec![vec![0.0; dims]; runs];
    let mut perm: Vec<usize> = (0..runs).collect();
    for j in 0..dims {
        perm.shuffle(rng);
        for (i, p) in points.iter_mut().enumerate() {
            let u: f64 = rng.random();
            p[j] = (perm[i] as f64 + u) / runs as f64;
        }
    }
    points
}

/// The smallest Euclidean distance between two points (∞ for fewer than two).
pub fn min_distance(points: &[Vec<f64>]) -> f64 {
    let mut best = f64::INFINITY;
    for (i, a) in points.iter().enumerate() {
        for b in &points[i + 1..] {
            let d2: f64 = a.iter().zip(b).map(|(x, y)| (x - y) * (x - y)).sum();
            best = best.min(d2);
        }
    }
    best.sqrt()
}

/// Maps unit-box points into the box of the factors: coordinate j goes to
/// lo_j + x·(hi_j − lo_j) with [lo_j, hi_j] the range of factor j's level
/// values (so a sample over Table 4's factors covers the whole ±30 % box).
pub fn scale_to_factors(
    points: &[Vec<f64>],
    factors: &[Factor],
) -> Result<Vec<Vec<f64>>, DoeError> {
    for f in factors {
        f.check()?;
    }
    points
        .iter()
        .enumerate()
        .map(|(i, p)| {
            if p.len() != factors.len() {
                return Err(DoeError::invalid(
                    "points",
                    format!("point {i} has {} coordinates", p.len()),
                    format!("{} factors given", factors.len()),
                ));
            }
            Ok(p.iter()
                .zip(factors)
                .map(|(&x, f)| {
                    let (lo, hi) = f.range();
                    lo + x * (hi - lo)
                })
                .collect())
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn assert_latin(points: &[Vec<f64>]) {
        let n = points.len();
        for j in 0..points[0].len() {
            let mut seen = vec![false; n];
            for p in points {
                assert!((0.0..1.0).contains(&p[j]));
                let k = (p[j] * n as f64).floor() as usize;
                assert!(!std::mem::replace(&mut seen[k], true), "stratum {k} twice");
            }
        }
    }

    #[test]
    fn every_dimension_is_stratified() {
        for (n, d) in [(1, 1), (7, 3), (30, 7), (100, 2)] {
            assert_latin(&maximin_lhs(n, d, 42, 5).expect("lhs"));
        }
    }

    #[test]
    fn same_seed_same_sample_other_seed_other_sample() {
        let a = maximin_lhs(20, 4, 7, 10).expect("lhs");
        let b = maximin_lhs(20, 4, 7, 10).expect("lhs");
        let c = maximin_lhs(20, 4, 8, 10).expect("lhs");
        assert_eq!(a, b);
        assert_ne!(a, c);
    }

    #[test]
    fn more_candidates_never_lower_the_minimum_distance() {
        // The first candidate of the 50-candidate search is the 1-candidate sample.
        let one = maximin_lhs(20, 3, 3, 1).expect("lhs");
        let many = maximin_lhs(20, 3, 3, 50).expect("lhs");
        assert!(min_distance(&many) >= min_distance(&one));
    }

    #[test]
    fn bad_arguments_fail() {
        assert!(maximin_lhs(0, 2, 0, 1).is_err());
        assert!(maximin_lhs(2, 0, 0, 1).is_err());
        assert!(maximin_lhs(2, 2, 0, 0).is_err());
    }
}

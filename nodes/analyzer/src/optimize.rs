//! Bounded derivative-free maximisation, for the continuous robust optimum.
//!
//! The objective (S/N of the surrogate over the outer array) is smooth but
//! has no cheap gradient, and the box has only four dimensions, so a
//! multi-start Nelder–Mead simplex (Nelder & Mead 1965, with the standard
//! coefficients: reflection 1, expansion 2, contraction ½, shrink ½) in the
//! unit box is enough. Points are clamped to the box, which keeps every
//! evaluation inside the region the caller allows. Starting points come
//! from a seeded maximin Latin hypercube plus the box centre, so the search
//! is deterministic.

/// Result of a maximisation.
#[derive(Clone, Debug, PartialEq)]
pub struct Maximum {
    /// Best point, in the caller's units.
    pub x: Vec<f64>,
    /// Objective at `x`.
    pub value: f64,
    /// Objective evaluations spent.
    pub evaluations: usize,
}

/// Settings of [`maximize`].
#[derive(Clone, Debug, PartialEq)]
pub struct SearchSettings {
    /// Starting points in the unit box (each a vector of the box's dimension).
    pub starts: Vec<Vec<f64>>,
    /// Iterations per start.
    pub iterations: usize,
    /// Stop a start once the simplex's objective spread falls below this.
    pub tolerance: f64,
}

fn clamp_unit(point: &mut [f64]) {
    for value in point {
        *value = value.clamp(0.0, 1.0);
    }
}

fn to_box(unit: &[f64], bounds: &[(f64, f64)]) -> Vec<f64> {
    unit.iter()
        .zip(bounds)
        .map(|(u, (lo, hi))| lo + u * (hi - lo))
        .collect()
}

/// Maximises `objective` over the box `bounds` (one `(lo, hi)` per
/// dimension). Non-finite objective values count as −∞, so the search walks
/// away from them. Returns `None` when no start gives a finite value.
pub fn maximize(
    bounds: &[(f64, f64)],
    settings: &SearchSettings,
    mut objective: impl FnMut(&[f64]) -> f64,
) -> Option<Maximum> {
    let dims = bounds.len();
    let mut evaluations = 0usize;
    let mut eval = |unit: &[f64]| {
        evaluations += 1;
        let value = objective(&to_box(unit, bounds));
        if value.is_finite() {
            value
        } else {
            f64::NEG_INFINITY
        }
    };
    let mut best: Option<(Vec<f64>, f64)> = None;
    for start in &settings.starts {
        if start.len() != dims {
            continue;
        }
        // Initial simplex: the start and a step of 0.1 along each axis
        // (towards the inside of the box).
        let mut simplex: Vec<(Vec<f64>, f64)> = Vec::with_capacity(dims + 1);
        let mut origin = start.clone();
        clamp_unit(&mut origin);
        let value = eval(&origin);
        simplex.push((origin.clone(), value));
        for axis in 0..dims {
            let mut vertex = origin.clone();
            vertex[axis] += if vertex[axis] > 0.5 { -0.1 } else { 0.1 };
            let value = eval(&vertex);
            simplex.push((vertex, value));
        }
        for _ in 0..settings.iterations {
            // Maximising: best first.
            simplex.sort_by(|a, b| b.1.total_cmp(&a.1));
            let spread = simplex[0].1 - simplex[dims].1;
            if spread.is_finite() && spread.abs() < settings.tolerance {
                break;
            }
            let mut centroid = vec![0.0; dims];
            for (vertex, _) in &simplex[..dims] {
                for (c, v) in centroid.iter_mut().zip(vertex) {
                    *c += v / dims as f64;
                }
            }
            let worst = simplex[dims].clone();
            let along = |t: f64| {
                let mut point: Vec<f64> = centroid
                    .iter()
                    .zip(&worst.0)
                    .map(|(c, w)| c + t * (c - w))
                    .collect();
                clamp_unit(&mut point);
                point
            };
            let reflected = along(1.0);
            let reflected_value = eval(&reflected);
            if reflected_value > simplex[0].1 {
                let expanded = along(2.0);
                let expanded_value = eval(&expanded);
                simplex[dims] = if expanded_value > reflected_value {
                    (expanded, expanded_value)
                } else {
                    (reflected, reflected_value)
                };
            } else if reflected_value > simplex[dims - 1].1 {
                simplex[dims] = (reflected, reflected_value);
            } else {
                let contracted = if reflected_value > worst.1 {
                    along(0.5)
                } else {
                    along(-0.5)
                };
                let contracted_value = eval(&contracted);
                if contracted_value > worst.1.max(reflected_value) {
                    simplex[dims] = (contracted, contracted_value);
                } else {
                    let anchor = simplex[0].0.clone();
                    for vertex in simplex.iter_mut().skip(1) {
                        let mut point: Vec<f64> = anchor
                            .iter()
                            .zip(&vertex.0)
                            .map(|(a, v)| a + 0.5 * (v - a))
                            .collect();
                        clamp_unit(&mut point);
                        let value = eval(&point);
                        *vertex = (point, value);
                    }
                }
            }
        }
        simplex.sort_by(|a, b| b.1.total_cmp(&a.1));
        let (point, value) = simplex.swap_remove(0);
        if value.is_finite() && best.as_ref().is_none_or(|(_, v)| value > *v) {
            best = Some((point, value));
        }
    }
    best.map(|(unit, value)| Maximum {
        x: to_box(&unit, bounds),
        value,
        evaluations,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn settings(starts: Vec<Vec<f64>>) -> SearchSettings {
        SearchSettings {
            starts,
            iterations: 400,
            tolerance: 1e-12,
        }
    }

    #[test]
    fn finds_interior_maximum_of_a_quadratic() {
        let bounds = [(0.0, 10.0), (-5.0, 5.0), (100.0, 200.0)];
        let target = [3.0, -1.5, 170.0];
        let found = maximize(&bounds, &settings(vec![vec![0.5; 3], vec![0.1; 3]]), |x| {
            -((x[0] - target[0]).powi(2)
                + (x[1] - target[1]).powi(2)
                + ((x[2] - target[2]) / 10.0).powi(2))
        })
        .expect("a finite maximum");
        for (x, t) in found.x.iter().zip(target) {
            assert!((x - t).abs() < 1e-3 * (1.0 + t.abs()), "{x} vs {t}");
        }
    }

    #[test]
    fn maximum_on_the_boundary_stays_inside_the_box() {
        let bounds = [(1.0, 2.0), (1.0, 2.0)];
        let found = maximize(&bounds, &settings(vec![vec![0.5, 0.5]]), |x| x[0] + x[1])
            .expect("a finite maximum");
        assert!(found.x.iter().all(|&x| (1.0..=2.0).contains(&x)));
        assert!((found.value - 4.0).abs() < 1e-6, "{}", found.value);
    }

    #[test]
    fn non_finite_everywhere_gives_none() {
        let found = maximize(&[(0.0, 1.0)], &settings(vec![vec![0.5]]), |_| f64::NAN);
        assert_eq!(found, None);
    }
}

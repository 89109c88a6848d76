//! Bounded derivative-free maximisation, for the continuous robust optimum.
//!
//! Without limits, [`maximize`] runs a Nelder–Mead simplex; with them,
//! [`maximize_constrained`] runs Powell's COBYLA (the `cobyla` crate), which
//! treats each constraint as a constraint: a penalty of fixed weight would
//! bend the optimum, a constraint only bounds it.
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

/// Maximises `objective` over the box `bounds` subject to every entry of
/// `constraints(x)` being ≥ 0, from each start of `settings` with COBYLA
/// (`settings.iterations` evaluations at most per start). Constraints are
/// best scaled to comparable sizes (shares of their limits). A start and
/// its end point count only if feasible to [`crate::feasibility::TOLERANCE`]; the best such point
/// wins, the earlier on a tie. `None` when none is feasible.
pub fn maximize_constrained(
    bounds: &[(f64, f64)],
    settings: &SearchSettings,
    objective: impl Fn(&[f64]) -> f64,
    constraints: impl Fn(&[f64]) -> Vec<f64>,
) -> Option<Maximum> {
    use std::cell::{Cell, RefCell};

    let dims = bounds.len();
    let evaluations = Cell::new(0usize);
    // COBYLA asks for each constraint separately at the same point; the
    // surrogate evaluates all of them at once, so the last point's values
    // are kept.
    let cache: RefCell<(Vec<f64>, Vec<f64>)> = RefCell::new((Vec::new(), Vec::new()));
    let constraint_values = |unit: &[f64]| -> Vec<f64> {
        let mut cache = cache.borrow_mut();
        if cache.0.as_slice() != unit {
            let values = constraints(&to_box(unit, bounds));
            *cache = (unit.to_vec(), values);
        }
        cache.1.clone()
    };
    let count = constraint_values(&vec![0.5; dims]).len();
    let penalty = |unit: &[f64], _: &mut ()| -> f64 {
        evaluations.set(evaluations.get() + 1);
        let value = objective(&to_box(unit, bounds));
        // COBYLA cannot step away from a NaN; a huge value it can.
        if value.is_finite() { -value } else { 1e30 }
    };
    let constraint_fns: Vec<Box<dyn cobyla::Func<()> + '_>> = (0..count)
        .map(|k| {
            let values = &constraint_values;
            Box::new(move |unit: &[f64], _: &mut ()| {
                values(unit)
                    .get(k)
                    .copied()
                    .filter(|v| v.is_finite())
                    .unwrap_or(-1e30)
            }) as Box<dyn cobyla::Func<()> + '_>
        })
        .collect();
    let cons: Vec<&dyn cobyla::Func<()>> = constraint_fns.iter().map(|f| f.as_ref()).collect();
    let unit_box = vec![(0.0, 1.0); dims];
    let mut best: Option<(Vec<f64>, f64)> = None;
    for start in &settings.starts {
        if start.len() != dims {
            continue;
        }
        let mut origin = start.clone();
        clamp_unit(&mut origin);
        let stop = cobyla::StopTols {
            ftol_rel: settings.tolerance,
            ..cobyla::StopTols::default()
        };
        // A failed status (round-off, say) may still end at a good point;
        // the point is judged below either way.
        let end = match cobyla::minimize(
            penalty,
            &origin,
            &unit_box,
            &cons,
            (),
            settings.iterations,
            cobyla::RhoBeg::All(0.1),
            Some(stop),
        ) {
            Ok((_, x, _)) | Err((_, x, _)) => x,
        };
        let mut end = end;
        clamp_unit(&mut end);
        // A feasible start counts too, so the result is never worse than it.
        for point in [origin, end] {
            let feasible = constraint_values(&point)
                .iter()
                .all(|&c| c >= -crate::feasibility::TOLERANCE);
            let value = objective(&to_box(&point, bounds));
            if feasible && value.is_finite() && best.as_ref().is_none_or(|(_, v)| value > *v) {
                best = Some((point, value));
            }
        }
    }
    best.map(|(unit, value)| Maximum {
        x: to_box(&unit, bounds),
        value,
        evaluations: evaluations.get(),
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
    fn a_constraint_moves_the_maximum_onto_its_boundary() {
        // Maximise x + y on [0, 2]² subject to x² + y² ≤ 2: the optimum is
        // (1, 1), inside the box, where the circle touches x + y = 2.
        let bounds = [(0.0, 2.0), (0.0, 2.0)];
        let search = SearchSettings {
            starts: vec![vec![0.1, 0.1], vec![0.9, 0.2]],
            iterations: 2000,
            tolerance: 1e-12,
        };
        let found = maximize_constrained(
            &bounds,
            &search,
            |x| x[0] + x[1],
            |x| vec![(2.0 - x[0] * x[0] - x[1] * x[1]) / 2.0],
        )
        .expect("a feasible maximum");
        assert!((found.x[0] - 1.0).abs() < 1e-3, "{:?}", found.x);
        assert!((found.x[1] - 1.0).abs() < 1e-3, "{:?}", found.x);
        assert!(found.x[0] * found.x[0] + found.x[1] * found.x[1] <= 2.0 + 2e-9);
        // Without the constraint the box corner decides.
        let free = maximize_constrained(&bounds, &search, |x| x[0] + x[1], |_| Vec::new())
            .expect("a maximum");
        assert!((free.value - 4.0).abs() < 1e-6, "{}", free.value);
    }

    #[test]
    fn an_infeasible_problem_gives_none() {
        let search = SearchSettings {
            starts: vec![vec![0.5]],
            iterations: 500,
            tolerance: 1e-12,
        };
        let found = maximize_constrained(&[(0.0, 1.0)], &search, |x| x[0], |x| vec![-1.0 - x[0]]);
        assert_eq!(found, None);
    }

    #[test]
    fn non_finite_everywhere_gives_none() {
        let found = maximize(&[(0.0, 1.0)], &settings(vec![vec![0.5]]), |_| f64::NAN);
        assert_eq!(found, None);
    }
}

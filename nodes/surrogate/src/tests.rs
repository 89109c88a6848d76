//! Tests of the surrogate against closed forms and independent computations.

use crate::{FitError, FitOptions, Kernel, RbfModel, Shape, fit};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

fn random_points(rng: &mut ChaCha8Rng, n: usize, d: usize) -> Vec<Vec<f64>> {
    (0..n)
        .map(|_| (0..d).map(|_| rng.random::<f64>()).collect())
        .collect()
}

/// A smooth test function on [0, 1]³.
fn smooth(x: &[f64]) -> f64 {
    (3.0 * x[0]).sin() + (2.0 * x[1]).cos() * x[2] + 0.5 * x[2] * x[2]
}

fn unit_bounds(d: usize) -> Vec<(f64, f64)> {
    vec![(0.0, 1.0); d]
}

fn options(kernel: Kernel, shape: Shape) -> FitOptions {
    FitOptions {
        kernel,
        shape,
        ..FitOptions::default()
    }
}

#[test]
fn interpolates_its_centres_for_every_kernel() {
    let mut rng = ChaCha8Rng::seed_from_u64(1);
    let points = random_points(&mut rng, 30, 3);
    let values: Vec<f64> = points.iter().map(|p| smooth(p)).collect();
    for kernel in Kernel::ALL {
        for shape in [Shape::Fixed(0.5), Shape::Auto] {
            let model = fit(&points, &values, None, &options(kernel, shape))
                .unwrap_or_else(|e| panic!("{kernel} {shape}: {e}"));
            // Residual of an LU solve grows with the condition number.
            let tol = 1e-13 * model.metrics.condition_number.max(1e3);
            for (p, y) in points.iter().zip(&values) {
                let pred = model.predict(p).unwrap_or_else(|e| panic!("{e}"));
                assert!(
                    (pred.value - y).abs() <= tol,
                    "{kernel} {shape}: {} vs {y}, tol {tol:e}",
                    pred.value
                );
                assert!(!pred.extrapolated);
            }
        }
    }
}

#[test]
fn rippa_loo_equals_brute_force_refits() {
    let mut rng = ChaCha8Rng::seed_from_u64(2);
    let points = random_points(&mut rng, 16, 2);
    let values: Vec<f64> = points
        .iter()
        .map(|p| (4.0 * p[0]).sin() + p[1] * p[1])
        .collect();
    // The held-out point may sit on the data's min/max, so the scaling box is
    // fixed for all refits: it is part of the model being cross-validated.
    let bounds = unit_bounds(2);
    for kernel in Kernel::ALL {
        let opts = options(kernel, Shape::Fixed(0.4));
        let full = fit(&points, &values, Some(&bounds), &opts).unwrap_or_else(|e| panic!("{e}"));
        for k in 0..points.len() {
            let mut p = points.clone();
            let mut v = values.clone();
            let (xk, yk) = (p.remove(k), v.remove(k));
            let reduced = fit(&p, &v, Some(&bounds), &opts).unwrap_or_else(|e| panic!("{e}"));
            let brute = yk - reduced.predict(&xk).unwrap_or_else(|e| panic!("{e}")).value;
            let rippa = full.metrics.loo_residuals[k];
            assert!(
                (brute - rippa).abs() <= 1e-7 * (1.0 + brute.abs()),
                "{kernel}, point {k}: Rippa {rippa} vs refit {brute}"
            );
        }
    }
}

/// The full factorial grid with `k` levels per dimension on [0, 1]^d.
fn grid(k: usize, d: usize) -> Vec<Vec<f64>> {
    let total = k.pow(d as u32);
    (0..total)
        .map(|mut i| {
            (0..d)
                .map(|_| {
                    let level = i % k;
                    i /= k;
                    level as f64 / (k - 1) as f64
                })
                .collect()
        })
        .collect()
}

#[test]
fn holdout_error_falls_as_samples_grow() {
    let mut rng = ChaCha8Rng::seed_from_u64(3);
    let test_points = random_points(&mut rng, 400, 3);
    let test_values: Vec<f64> = test_points.iter().map(|p| smooth(p)).collect();
    // Grids of 3³ … 6³ points: the fill distance shrinks monotonically, unlike
    // random designs whose largest hole can grow with n.
    // The Gaussian is left out: its LOO optimum sits at the condition-number
    // limit, where its hold-out error stalls around 3e-3 from 5³ points on.
    for kernel in [
        Kernel::InverseMultiquadric,
        Kernel::Multiquadric,
        Kernel::Cubic,
        Kernel::ThinPlate,
    ] {
        let mut previous = f64::INFINITY;
        let mut last = None;
        for k in [3, 4, 5, 6] {
            let points = grid(k, 3);
            let values: Vec<f64> = points.iter().map(|p| smooth(p)).collect();
            let model = fit(&points, &values, None, &options(kernel, Shape::Auto))
                .unwrap_or_else(|e| panic!("{e}"));
            let h = model
                .holdout(&test_points, &test_values)
                .unwrap_or_else(|e| panic!("{e}"));
            assert!(
                h.rmse < previous,
                "{kernel}: {k}^3 points: rmse {} !< {previous}",
                h.rmse
            );
            assert_eq!((h.n, h.extrapolated), (400, 0));
            previous = h.rmse;
            last = Some((model, h));
        }
        let Some((model, h)) = last else {
            unreachable!()
        };
        // 216 points of a smooth function (range ≈ 2.7) in 3-D: errors < 1 % of it.
        assert!(h.rmse < 0.02, "{kernel}: hold-out rmse {}", h.rmse);
        assert!(h.r2 > 0.99, "{kernel}: hold-out r2 {}", h.r2);
        assert!(
            model.metrics.loo_q2 > 0.99,
            "{kernel}: loo q2 {}",
            model.metrics.loo_q2
        );
    }
}

#[test]
fn json_round_trip_predicts_bit_identically() {
    let mut rng = ChaCha8Rng::seed_from_u64(4);
    let points = random_points(&mut rng, 25, 3);
    let values: Vec<f64> = points.iter().map(|p| smooth(p)).collect();
    for kernel in Kernel::ALL {
        let model = fit(&points, &values, None, &options(kernel, Shape::Auto))
            .unwrap_or_else(|e| panic!("{e}"));
        let loaded = RbfModel::from_json(&model.to_json()).unwrap_or_else(|e| panic!("{e}"));
        assert_eq!(loaded, model);
        for x in random_points(&mut rng, 200, 3) {
            let a = model.predict(&x).unwrap_or_else(|e| panic!("{e}")).value;
            let b = loaded.predict(&x).unwrap_or_else(|e| panic!("{e}")).value;
            assert_eq!(a.to_bits(), b.to_bits());
        }
    }
}

#[test]
fn a_saved_model_keeps_every_weight_bit_for_bit_even_extreme_ones() {
    // Weights of arbitrary bit patterns (subnormal, huge, negative zero):
    // the saved model must give back exactly the numbers it holds.
    let mut rng = ChaCha8Rng::seed_from_u64(5);
    let points = random_points(&mut rng, 12, 3);
    let values: Vec<f64> = points.iter().map(|p| smooth(p)).collect();
    let mut model = fit(
        &points,
        &values,
        None,
        &options(Kernel::Gaussian, Shape::Fixed(0.8)),
    )
    .unwrap_or_else(|e| panic!("{e}"));
    for _ in 0..200 {
        for weight in &mut model.weights {
            *weight = loop {
                let x = f64::from_bits(rng.random::<u64>());
                if x.is_finite() {
                    break x;
                }
            };
        }
        model.weights[0] = -0.0;
        let loaded = RbfModel::from_json(&model.to_json()).unwrap_or_else(|e| panic!("{e}"));
        let bits = |m: &RbfModel| m.weights.iter().map(|w| w.to_bits()).collect::<Vec<_>>();
        assert_eq!(bits(&loaded), bits(&model));
    }
}

#[test]
fn flags_extrapolation_per_dimension() {
    let points = vec![
        vec![0.0, 10.0],
        vec![1.0, 10.0],
        vec![0.0, 20.0],
        vec![1.0, 20.0],
        vec![0.5, 15.0],
    ];
    let values = vec![1.0, 2.0, 3.0, 4.0, 2.5];
    let model =
        fit(&points, &values, None, &FitOptions::default()).unwrap_or_else(|e| panic!("{e}"));
    let inside = model
        .predict(&[0.3, 12.0])
        .unwrap_or_else(|e| panic!("{e}"));
    assert!(!inside.extrapolated && inside.outside_dims.is_empty());
    let outside = model
        .predict(&[1.3, 25.0])
        .unwrap_or_else(|e| panic!("{e}"));
    assert!(outside.extrapolated);
    assert_eq!(outside.outside_dims, vec![0, 1]);
    let one = model.predict(&[0.5, 9.0]).unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(one.outside_dims, vec![1]);
}

#[test]
fn rejects_degenerate_input() {
    let opts = FitOptions::default();
    let good = vec![
        vec![0.0, 0.0],
        vec![1.0, 0.0],
        vec![0.0, 1.0],
        vec![1.0, 1.0],
    ];
    let v4 = vec![1.0, 2.0, 3.0, 4.0];

    let dup = vec![
        vec![0.0, 0.0],
        vec![1.0, 0.0],
        vec![1.0, 0.0],
        vec![1.0, 1.0],
    ];
    assert_eq!(
        fit(&dup, &v4, None, &opts),
        Err(FitError::DuplicatePoints {
            first: 1,
            second: 2
        })
    );
    let constant = vec![
        vec![0.0, 5.0],
        vec![1.0, 5.0],
        vec![2.0, 5.0],
        vec![3.0, 5.0],
    ];
    assert_eq!(
        fit(&constant, &v4, None, &opts),
        Err(FitError::ConstantColumn { dim: 1, value: 5.0 })
    );
    assert!(matches!(
        fit(&good[..2], &v4[..2], None, &opts),
        Err(FitError::TooFewPoints {
            needed: 3,
            got: 2,
            ..
        })
    ));
    // Cubic in 2-D needs d + 2 = 4 points.
    assert!(matches!(
        fit(
            &good[..3],
            &v4[..3],
            None,
            &options(Kernel::Cubic, Shape::Auto)
        ),
        Err(FitError::TooFewPoints {
            needed: 4,
            got: 3,
            ..
        })
    ));
    let mut nan = good.clone();
    nan[2][1] = f64::NAN;
    assert_eq!(
        fit(&nan, &v4, None, &opts),
        Err(FitError::NonFinite {
            what: "coordinate",
            index: 2
        })
    );
    assert_eq!(
        fit(&good, &[1.0, f64::INFINITY, 3.0, 4.0], None, &opts),
        Err(FitError::NonFinite {
            what: "value",
            index: 1
        })
    );
    let ragged = vec![vec![0.0, 0.0], vec![1.0], vec![0.0, 1.0], vec![1.0, 1.0]];
    assert!(matches!(
        fit(&ragged, &v4, None, &opts),
        Err(FitError::DimensionMismatch {
            index: 1,
            expected: 2,
            got: 1,
            ..
        })
    ));
    assert_eq!(
        fit(&good, &v4[..3], None, &opts),
        Err(FitError::LengthMismatch {
            points: 4,
            values: 3
        })
    );
    assert!(matches!(
        fit(&good, &v4, Some(&[(0.0, 0.5), (0.0, 1.0)]), &opts),
        Err(FitError::InvalidBounds { dim: 0, .. })
    ));
    // Collinear points cannot determine a linear tail in 2-D.
    let line: Vec<Vec<f64>> = (0..5).map(|i| vec![i as f64, 2.0 * i as f64]).collect();
    assert!(matches!(
        fit(
            &line,
            &[1.0, 2.0, 0.0, 1.0, 3.0],
            None,
            &options(Kernel::ThinPlate, Shape::Auto)
        ),
        Err(FitError::Singular { .. } | FitError::IllConditioned { .. })
    ));
    // A huge fixed c makes the inverse multiquadric matrix numerically singular.
    assert!(matches!(
        fit(
            &good,
            &v4,
            None,
            &options(Kernel::InverseMultiquadric, Shape::Fixed(1e7))
        ),
        Err(FitError::Singular { .. } | FitError::IllConditioned { .. })
    ));
    let model = fit(&good, &v4, None, &opts).unwrap_or_else(|e| panic!("{e}"));
    assert!(matches!(
        model.predict(&[0.5]),
        Err(FitError::DimensionMismatch {
            expected: 2,
            got: 1,
            ..
        })
    ));
    assert!(matches!(
        RbfModel::from_json("{\"kernel\": \"imq\"}"),
        Err(FitError::InvalidModel { .. })
    ));
}

#[test]
fn options_read_from_toml_like_json() {
    let o: FitOptions = serde_json::from_str(r#"{"kernel": "tps", "shape": 0.7}"#)
        .unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(o.kernel, Kernel::ThinPlate);
    assert_eq!(o.shape, Shape::Fixed(0.7));
    assert_eq!(o.max_condition, FitOptions::default().max_condition);
    let o: FitOptions =
        serde_json::from_str(r#"{"kernel": "inversemultiquadric", "shape": "auto"}"#)
            .unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(o.shape, Shape::Auto);
    assert!(serde_json::from_str::<FitOptions>(r#"{"shape": -1.0}"#).is_err());
    assert!(serde_json::from_str::<FitOptions>(r#"{"shape": "big"}"#).is_err());
    assert_eq!(
        serde_json::to_string(&Shape::Auto).unwrap_or_default(),
        "\"auto\""
    );
    for k in Kernel::ALL {
        assert_eq!(k.short_name().parse::<Kernel>(), Ok(k));
    }
}

/// The paper's Table 3 decoded to physical values in SI units (N/m, N·s/m, m/s,
/// m), with the load as passenger mass in kg, no/half/full = 0, 5000, 10 000.
/// The paper states no units; with these its printed weights come out.
fn table3_si() -> (Vec<Vec<f64>>, Vec<f64>, Vec<f64>) {
    let json: serde_json::Value =
        serde_json::from_str(include_str!("../../analysis/tests/data/paper-tables.json"))
            .unwrap_or_default();
    let levels: [[f64; 3]; 7] = [
        [800e3, 1000e3, 1200e3],
        [20e3, 25e3, 30e3],
        [123.2e3, 154e3, 184.8e3],
        [32e3, 40e3, 48e3],
        [200.0 / 3.6, 250.0 / 3.6, 300.0 / 3.6],
        [0.0, 5e3, 10e3],
        [6e3, 7e3, 8e3],
    ];
    let rows = json["table3_L27_samples"]["rows"]
        .as_array()
        .cloned()
        .unwrap_or_default();
    assert_eq!(rows.len(), 27);
    let mut points = Vec::new();
    let mut values = Vec::new();
    for row in rows {
        let r: Vec<f64> = row
            .as_array()
            .map(|a| a.iter().filter_map(serde_json::Value::as_f64).collect())
            .unwrap_or_default();
        assert_eq!(r.len(), 8);
        points.push((0..7).map(|j| levels[j][r[j] as usize - 1]).collect());
        values.push(r[7]);
    }
    let printed: Vec<f64> = json["paper_rbf"]["weights_printed"]
        .as_array()
        .map(|a| a.iter().filter_map(serde_json::Value::as_f64).collect())
        .unwrap_or_default();
    assert_eq!(printed.len(), 27);
    (points, values, printed)
}

#[test]
fn paper_raw_unit_fit_copies_the_samples_and_unit_box_fit_does_not() {
    let (points, values, printed) = table3_si();
    let raw_opts = FitOptions {
        unit_box: false,
        ..FitOptions::paper()
    };
    let raw = fit(&points, &values, None, &raw_opts).unwrap_or_else(|e| panic!("{e}"));
    // Φ ≈ I: every weight within 0.5 % of its sample value …
    for (w, y) in raw.weights.iter().zip(&values) {
        assert!((w - y).abs() < 0.005 * y, "raw weight {w} vs sample {y}");
    }
    // … and close to the weights the paper printed (to its 4 decimals, up to the
    // unknown units of the load).
    let worst = raw
        .weights
        .iter()
        .zip(&printed)
        .map(|(w, p)| (w - p).abs())
        .fold(0.0, f64::max);
    assert!(
        worst < 2e-3,
        "largest difference to the printed weights {worst}"
    );
    let close = raw
        .weights
        .iter()
        .zip(&printed)
        .filter(|(w, p)| (*w - *p).abs() < 5e-4)
        .count();
    assert!(
        close >= 20,
        "only {close} of 27 weights within 5e-4 of the printed ones"
    );
    // Such a model predicts almost nothing between its samples: at the centre
    // of the design box it returns a small fraction of the typical W ≈ 2.
    let centre: Vec<f64> = (0..7)
        .map(|j| 0.5 * (raw.lower[j] + raw.upper[j]))
        .collect();
    let mid = raw.predict(&centre).unwrap_or_else(|e| panic!("{e}")).value;
    assert!(mid.abs() < 0.1, "raw model at box centre {mid}");

    let scaled =
        fit(&points, &values, None, &FitOptions::paper()).unwrap_or_else(|e| panic!("{e}"));
    let far = scaled
        .weights
        .iter()
        .zip(&values)
        .map(|(w, y)| (w - y).abs() / y)
        .fold(0.0, f64::max);
    assert!(
        far > 0.5,
        "unit-box weights should not copy the samples (max rel diff {far})"
    );
    let mid = scaled
        .predict(&centre)
        .unwrap_or_else(|e| panic!("{e}"))
        .value;
    assert!(
        (1.5..2.5).contains(&mid),
        "unit-box model at box centre {mid}"
    );
}

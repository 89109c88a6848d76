//! Fitting and evaluating the RBF interpolant.
//!
//! The surrogate is s(x) = Σᵢ wᵢ φ(‖u(x) − u(xᵢ)‖) + p(u(x)), with u the affine
//! map of the training box onto the unit box [0, 1]^d (part of the model) and p
//! a linear polynomial b₀ + Σⱼ bⱼ uⱼ for cubic and thin-plate kernels (absent
//! otherwise). The weights solve the interpolation system
//!
//! ```text
//! [ Φ  P ] [w]   [y]
//! [ Pᵀ 0 ] [b] = [0]      (just Φ w = y without a tail)
//! ```
//!
//! by LU, because multiquadric and bordered systems are indefinite.
//!
//! Leave-one-out follows Rippa (Adv. Comput. Math. 11, 1999): with A the
//! (bordered) matrix and (w, b) = A⁻¹[y; 0], the residual of the fit without
//! point k at xₖ is eₖ = yₖ − s₍₋ₖ₎(xₖ) = wₖ / (A⁻¹)ₖₖ, one factorisation per
//! candidate c instead of N refits. The shape parameter minimises Σeₖ² over a
//! log grid of c, refined by golden-section search in ln c; a singular or too
//! ill-conditioned candidate scores +∞.
//!
//! The condition number reported is the 1-norm one, ‖A‖₁‖A⁻¹‖₁, from the explicit
//! inverse that the leave-one-out formula needs anyway.

use crate::FitError;
use crate::kernel::{Kernel, Shape};
use crate::metrics::{FitMetrics, FitWarning, HoldoutMetrics, ShapeTrial, q2_like, rmse};
use crate::options::FitOptions;
use nalgebra::{DMatrix, DVector};
use serde::{Deserialize, Serialize};

/// Relative tolerance (of the box width) inside which a point still counts as
/// inside the training box; absorbs round-off in points written to text.
const BOX_TOLERANCE: f64 = 1e-9;

/// Two training points closer than this in unit-box coordinates are duplicates.
const DUPLICATE_DISTANCE: f64 = 1e-10;

/// A fitted RBF surrogate, self-contained: it carries its own input scaling.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RbfModel {
    /// Radial basis function.
    pub kernel: Kernel,
    /// Shape parameter c used (in scaled coordinates; unused by cubic and thin-plate).
    pub shape: f64,
    /// Whether inputs are mapped onto the unit box (false: raw units, the paper's way).
    pub unit_box: bool,
    /// Lower corner of the training box, per dimension (raw units).
    pub lower: Vec<f64>,
    /// Upper corner of the training box, per dimension (raw units).
    pub upper: Vec<f64>,
    /// Factor names, if the caller supplied them (empty otherwise).
    #[serde(default)]
    pub names: Vec<String>,
    /// Centres in model coordinates (scaled when `unit_box`).
    pub centres: Vec<Vec<f64>>,
    /// Kernel weights, one per centre.
    pub weights: Vec<f64>,
    /// Linear tail b₀, b₁ … b_d (cubic and thin-plate only; empty otherwise).
    pub tail: Vec<f64>,
    /// Fit quality.
    pub metrics: FitMetrics,
}

/// One surrogate prediction.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Prediction {
    /// Predicted response.
    pub value: f64,
    /// True if the point lies outside the training box in any dimension.
    pub extrapolated: bool,
    /// The dimensions (0-based) in which it lies outside.
    pub outside_dims: Vec<usize>,
}

/// Fits an RBF surrogate.
///
/// `bounds` is the training design box used for the unit-box scaling, one
/// `(lower, upper)` per dimension; `None` takes the data's min/max per
/// dimension. Every training point must lie inside `bounds`.
///
/// # Errors
/// Degenerate data ([`FitError::TooFewPoints`], [`FitError::DuplicatePoints`],
/// [`FitError::ConstantColumn`], [`FitError::NonFinite`],
/// [`FitError::DimensionMismatch`], [`FitError::LengthMismatch`]), bad bounds or
/// options, and unusable systems ([`FitError::Singular`],
/// [`FitError::IllConditioned`], [`FitError::NoValidShape`]).
pub fn fit(
    points: &[Vec<f64>],
    values: &[f64],
    bounds: Option<&[(f64, f64)]>,
    options: &FitOptions,
) -> Result<RbfModel, FitError> {
    options.check()?;
    let data = TrainingData::check(points, values, bounds, options)?;
    let kernel = options.kernel;

    let (shape, trials, at_edge) = if kernel.has_shape() {
        match options.shape {
            Shape::Fixed(c) => (c, Vec::new(), false),
            Shape::Auto => search_shape(&data, options)?,
        }
    } else {
        // Cubic and thin-plate splines are scale-free: nothing to choose.
        (1.0, Vec::new(), false)
    };

    let solved = solve(&data, kernel, shape, options.max_condition)?;
    let n = data.n();
    let loo_residuals = solved.loo;
    let mut warnings = Vec::new();
    if solved.condition_number > options.warn_condition {
        warnings.push(FitWarning::IllConditioned {
            condition_number: solved.condition_number,
            threshold: options.warn_condition,
        });
    }
    if at_edge {
        warnings.push(FitWarning::ShapeAtSearchEdge {
            shape,
            min: options.shape_min,
            max: options.shape_max,
        });
    }
    let metrics = FitMetrics {
        loo_rmse: rmse(&loo_residuals),
        loo_q2: q2_like(&loo_residuals, values),
        loo_max_abs: loo_residuals.iter().fold(0.0, |m, e| e.abs().max(m)),
        loo_residuals,
        condition_number: solved.condition_number,
        holdout: None,
        warnings,
        shape_trials: trials,
    };
    let coefficients = solved.coefficients;
    Ok(RbfModel {
        kernel,
        shape,
        unit_box: options.unit_box,
        lower: data.lower,
        upper: data.upper,
        names: Vec::new(),
        centres: data.centres,
        weights: coefficients[..n].to_vec(),
        tail: coefficients[n..].to_vec(),
        metrics,
    })
}

/// Validated training data in model coordinates.
struct TrainingData {
    lower: Vec<f64>,
    upper: Vec<f64>,
    centres: Vec<Vec<f64>>,
    values: Vec<f64>,
    /// Pairwise distances between centres.
    distances: DMatrix<f64>,
}

impl TrainingData {
    fn n(&self) -> usize {
        self.centres.len()
    }

    fn dims(&self) -> usize {
        self.lower.len()
    }

    fn check(
        points: &[Vec<f64>],
        values: &[f64],
        bounds: Option<&[(f64, f64)]>,
        options: &FitOptions,
    ) -> Result<Self, FitError> {
        let n = points.len();
        if values.len() != n {
            return Err(FitError::LengthMismatch {
                points: n,
                values: values.len(),
            });
        }
        let dims = points.first().map_or(0, Vec::len);
        if dims == 0 {
            return Err(if n == 0 {
                FitError::TooFewPoints {
                    needed: 3,
                    got: 0,
                    reason: "a fit",
                }
            } else {
                FitError::DimensionMismatch {
                    what: "point",
                    index: 0,
                    expected: 1,
                    got: 0,
                }
            });
        }
        let (needed, reason) = if options.kernel.has_tail() {
            (dims + 2, "a linear tail and its leave-one-out residuals")
        } else {
            (3, "leave-one-out residuals")
        };
        if n < needed {
            return Err(FitError::TooFewPoints {
                needed,
                got: n,
                reason,
            });
        }
        for (index, p) in points.iter().enumerate() {
            if p.len() != dims {
                return Err(FitError::DimensionMismatch {
                    what: "point",
                    index,
                    expected: dims,
                    got: p.len(),
                });
            }
            if p.iter().any(|v| !v.is_finite()) {
                return Err(FitError::NonFinite {
                    what: "coordinate",
                    index,
                });
            }
        }
        if let Some(index) = values.iter().position(|v| !v.is_finite()) {
            return Err(FitError::NonFinite {
                what: "value",
                index,
            });
        }

        let mut data_lo = vec![f64::INFINITY; dims];
        let mut data_hi = vec![f64::NEG_INFINITY; dims];
        for p in points {
            for (j, &v) in p.iter().enumerate() {
                data_lo[j] = data_lo[j].min(v);
                data_hi[j] = data_hi[j].max(v);
            }
        }
        for j in 0..dims {
            if data_lo[j] == data_hi[j] {
                return Err(FitError::ConstantColumn {
                    dim: j,
                    value: data_lo[j],
                });
            }
        }
        let (lower, upper) = match bounds {
            None => (data_lo, data_hi),
            Some(b) => {
                if b.len() != dims {
                    return Err(FitError::DimensionMismatch {
                        what: "bounds",
                        index: 0,
                        expected: dims,
                        got: b.len(),
                    });
                }
                for (j, &(lo, hi)) in b.iter().enumerate() {
                    let invalid = |reason| FitError::InvalidBounds {
                        dim: j,
                        lower: lo,
                        upper: hi,
                        reason,
                    };
                    if !(lo.is_finite() && hi.is_finite()) {
                        return Err(invalid("bounds must be finite"));
                    }
                    if lo >= hi {
                        return Err(invalid("lower must be < upper"));
                    }
                    let tol = BOX_TOLERANCE * (hi - lo);
                    if data_lo[j] < lo - tol || data_hi[j] > hi + tol {
                        return Err(invalid("a training point lies outside the bounds"));
                    }
                }
                (
                    b.iter().map(|b| b.0).collect(),
                    b.iter().map(|b| b.1).collect(),
                )
            }
        };

        let to_unit = |p: &[f64]| -> Vec<f64> {
            p.iter()
                .enumerate()
                .map(|(j, &v)| (v - lower[j]) / (upper[j] - lower[j]))
                .collect()
        };
        let unit: Vec<Vec<f64>> = points.iter().map(|p| to_unit(p)).collect();
        for i in 0..n {
            for k in i + 1..n {
                if distance(&unit[i], &unit[k]) < DUPLICATE_DISTANCE {
                    return Err(FitError::DuplicatePoints {
                        first: i,
                        second: k,
                    });
                }
            }
        }
        let centres = if options.unit_box {
            unit
        } else {
            points.to_vec()
        };
        let distances = DMatrix::from_fn(n, n, |i, k| distance(&centres[i], &centres[k]));
        Ok(Self {
            lower,
            upper,
            centres,
            values: values.to_vec(),
            distances,
        })
    }
}

/// Euclidean distance; used both when fitting and when predicting so a
/// prediction at a centre sees exactly the matrix entries of the fit.
fn distance(a: &[f64], b: &[f64]) -> f64 {
    a.iter()
        .zip(b)
        .map(|(x, y)| (x - y) * (x - y))
        .sum::<f64>()
        .sqrt()
}

struct Solved {
    /// Weights followed by the tail coefficients.
    coefficients: Vec<f64>,
    loo: Vec<f64>,
    condition_number: f64,
}

fn norm1(m: &DMatrix<f64>) -> f64 {
    m.column_iter()
        .map(|c| c.iter().map(|v| v.abs()).sum::<f64>())
        .fold(0.0, f64::max)
}

/// Builds and solves the (bordered) system at shape c, with Rippa's residuals.
fn solve(
    data: &TrainingData,
    kernel: Kernel,
    c: f64,
    max_condition: f64,
) -> Result<Solved, FitError> {
    let n = data.n();
    let t = if kernel.has_tail() {
        data.dims() + 1
    } else {
        0
    };
    let size = n + t;
    let mut a = DMatrix::zeros(size, size);
    for i in 0..n {
        for k in 0..n {
            a[(i, k)] = kernel.eval(data.distances[(i, k)], c);
        }
    }
    if t > 0 {
        for i in 0..n {
            a[(i, n)] = 1.0;
            a[(n, i)] = 1.0;
            for j in 0..data.dims() {
                a[(i, n + 1 + j)] = data.centres[i][j];
                a[(n + 1 + j, i)] = data.centres[i][j];
            }
        }
    }
    let mut rhs = DVector::zeros(size);
    for i in 0..n {
        rhs[i] = data.values[i];
    }
    let singular = |hint| FitError::Singular { shape: c, hint };
    if a.iter().any(|v| !v.is_finite()) {
        return Err(singular(": the kernel overflowed"));
    }
    let lu = a.clone().lu();
    let inverse = lu.try_inverse().ok_or_else(|| {
        singular(if t > 0 {
            ": the points may not determine a linear polynomial"
        } else {
            ""
        })
    })?;
    let condition_number = norm1(&a) * norm1(&inverse);
    if !condition_number.is_finite() {
        return Err(singular(""));
    }
    if condition_number > max_condition {
        return Err(FitError::IllConditioned {
            shape: c,
            condition_number,
            max_condition,
        });
    }
    let mut x = lu.solve(&rhs).ok_or_else(|| singular(""))?;
    // One step of iterative refinement tightens interpolation at the centres.
    let residual = &rhs - &a * &x;
    if let Some(dx) = lu.solve(&residual) {
        x += dx;
    }
    let mut loo = Vec::with_capacity(n);
    for k in 0..n {
        let d = inverse[(k, k)];
        let e = x[k] / d;
        if !(d != 0.0 && e.is_finite()) {
            return Err(singular(""));
        }
        loo.push(e);
    }
    if x.iter().any(|v| !v.is_finite()) {
        return Err(singular(""));
    }
    Ok(Solved {
        coefficients: x.iter().copied().collect(),
        loo,
        condition_number,
    })
}

/// Log grid then golden-section refinement in ln c of Σeₖ².
/// Returns the chosen c, the trace, and whether c sits at the edge of the range.
fn search_shape(
    data: &TrainingData,
    options: &FitOptions,
) -> Result<(f64, Vec<ShapeTrial>, bool), FitError> {
    let kernel = options.kernel;
    let mut trials = Vec::new();
    let score = |c: f64, trials: &mut Vec<ShapeTrial>| -> f64 {
        match solve(data, kernel, c, options.max_condition) {
            Ok(s) => {
                let r = rmse(&s.loo);
                trials.push(ShapeTrial {
                    shape: c,
                    loo_rmse: Some(r),
                    condition_number: Some(s.condition_number),
                });
                r
            }
            Err(e) => {
                trials.push(ShapeTrial {
                    shape: c,
                    loo_rmse: None,
                    condition_number: match e {
                        FitError::IllConditioned {
                            condition_number, ..
                        } => Some(condition_number),
                        _ => None,
                    },
                });
                f64::INFINITY
            }
        }
    };
    let (lo, hi) = (options.shape_min.ln(), options.shape_max.ln());
    let m = options.grid_points;
    let grid: Vec<f64> = (0..m)
        .map(|i| lo + (hi - lo) * i as f64 / (m - 1) as f64)
        .collect();
    let scores: Vec<f64> = grid.iter().map(|&g| score(g.exp(), &mut trials)).collect();
    let (best, best_score) =
        scores
            .iter()
            .copied()
            .enumerate()
            .fold(
                (0, f64::INFINITY),
                |acc, (i, s)| if s < acc.1 { (i, s) } else { acc },
            );
    if !best_score.is_finite() {
        return Err(FitError::NoValidShape {
            min: options.shape_min,
            max: options.shape_max,
        });
    }
    let mut chosen = (grid[best], best_score);
    let (mut a, mut b) = (grid[best.saturating_sub(1)], grid[(best + 1).min(m - 1)]);
    let ratio = (5f64.sqrt() - 1.0) / 2.0;
    let mut x1 = b - ratio * (b - a);
    let mut x2 = a + ratio * (b - a);
    let mut f1 = score(x1.exp(), &mut trials);
    let mut f2 = score(x2.exp(), &mut trials);
    for _ in 0..options.refine_iterations {
        if f1 < f2 {
            b = x2;
            x2 = x1;
            f2 = f1;
            x1 = b - ratio * (b - a);
            f1 = score(x1.exp(), &mut trials);
        } else {
            a = x1;
            x1 = x2;
            f1 = f2;
            x2 = a + ratio * (b - a);
            f2 = score(x2.exp(), &mut trials);
        }
    }
    for (x, f) in [(x1, f1), (x2, f2)] {
        if f < chosen.1 {
            chosen = (x, f);
        }
    }
    let edge_width = (hi - lo) / (m - 1) as f64;
    let at_edge = (chosen.0 - lo) < 0.5 * edge_width || (hi - chosen.0) < 0.5 * edge_width;
    Ok((chosen.0.exp(), trials, at_edge))
}

impl RbfModel {
    /// Number of input dimensions.
    #[must_use]
    pub fn dims(&self) -> usize {
        self.lower.len()
    }

    /// Attaches factor names (one per dimension) for files and reports.
    ///
    /// # Errors
    /// [`FitError::DimensionMismatch`] if the count differs from [`Self::dims`].
    pub fn with_names(mut self, names: Vec<String>) -> Result<Self, FitError> {
        if names.len() != self.dims() {
            return Err(FitError::DimensionMismatch {
                what: "names",
                index: 0,
                expected: self.dims(),
                got: names.len(),
            });
        }
        self.names = names;
        Ok(self)
    }

    /// The surrogate at `x` (raw units), flagging extrapolation outside the training box.
    ///
    /// # Errors
    /// [`FitError::DimensionMismatch`] or [`FitError::NonFinite`] for a bad `x`.
    pub fn predict(&self, x: &[f64]) -> Result<Prediction, FitError> {
        if x.len() != self.dims() {
            return Err(FitError::DimensionMismatch {
                what: "prediction input",
                index: 0,
                expected: self.dims(),
                got: x.len(),
            });
        }
        if x.iter().any(|v| !v.is_finite()) {
            return Err(FitError::NonFinite {
                what: "coordinate",
                index: 0,
            });
        }
        let outside_dims: Vec<usize> = (0..self.dims())
            .filter(|&j| {
                let tol = BOX_TOLERANCE * (self.upper[j] - self.lower[j]);
                x[j] < self.lower[j] - tol || x[j] > self.upper[j] + tol
            })
            .collect();
        let u = self.to_model_coordinates(x);
        let mut value = 0.0;
        for (centre, w) in self.centres.iter().zip(&self.weights) {
            value += w * self.kernel.eval(distance(&u, centre), self.shape);
        }
        if let Some((b0, b)) = self.tail.split_first() {
            value += b0 + b.iter().zip(&u).map(|(bj, uj)| bj * uj).sum::<f64>();
        }
        Ok(Prediction {
            value,
            extrapolated: !outside_dims.is_empty(),
            outside_dims,
        })
    }

    fn to_model_coordinates(&self, x: &[f64]) -> Vec<f64> {
        if self.unit_box {
            x.iter()
                .enumerate()
                .map(|(j, &v)| (v - self.lower[j]) / (self.upper[j] - self.lower[j]))
                .collect()
        } else {
            x.to_vec()
        }
    }

    /// Error metrics on points not used for fitting.
    ///
    /// # Errors
    /// Empty or mismatched input, non-finite values, or a bad point.
    pub fn holdout(&self, points: &[Vec<f64>], values: &[f64]) -> Result<HoldoutMetrics, FitError> {
        if points.len() != values.len() {
            return Err(FitError::LengthMismatch {
                points: points.len(),
                values: values.len(),
            });
        }
        if points.is_empty() {
            return Err(FitError::TooFewPoints {
                needed: 1,
                got: 0,
                reason: "hold-out metrics",
            });
        }
        if let Some(index) = values.iter().position(|v| !v.is_finite()) {
            return Err(FitError::NonFinite {
                what: "value",
                index,
            });
        }
        let mut predicted = Vec::with_capacity(points.len());
        let mut extrapolated = 0;
        for (index, p) in points.iter().enumerate() {
            let pred = self.predict(p).map_err(|e| match e {
                FitError::DimensionMismatch {
                    what,
                    expected,
                    got,
                    ..
                } => FitError::DimensionMismatch {
                    what,
                    index,
                    expected,
                    got,
                },
                FitError::NonFinite { what, .. } => FitError::NonFinite { what, index },
                other => other,
            })?;
            extrapolated += usize::from(pred.extrapolated);
            predicted.push(pred.value);
        }
        let errors: Vec<f64> = values.iter().zip(&predicted).map(|(y, p)| y - p).collect();
        Ok(HoldoutMetrics {
            rmse: rmse(&errors),
            r2: q2_like(&errors, values),
            max_abs: errors.iter().fold(0.0, |m, e| e.abs().max(m)),
            n: values.len(),
            extrapolated,
            predicted,
            actual: values.to_vec(),
        })
    }

    /// Stores hold-out metrics in the model's metrics.
    #[must_use]
    pub fn with_holdout(mut self, holdout: HoldoutMetrics) -> Self {
        self.metrics.holdout = Some(holdout);
        self
    }

    /// The model as pretty JSON. Loading it back predicts bit-identically
    /// (serde_json's `float_roundtrip` is enabled workspace-wide).
    #[must_use]
    pub fn to_json(&self) -> String {
        // Every field is a number, string, bool or sequence, and fit() never
        // stores a non-finite number, so serialisation cannot fail.
        serde_json::to_string_pretty(self).unwrap_or_default()
    }

    /// Loads a model written by [`Self::to_json`] and checks its consistency.
    ///
    /// # Errors
    /// [`FitError::InvalidModel`] for unreadable or inconsistent JSON.
    pub fn from_json(json: &str) -> Result<Self, FitError> {
        let model: Self = serde_json::from_str(json).map_err(|e| FitError::InvalidModel {
            reason: e.to_string(),
        })?;
        model.validate()?;
        Ok(model)
    }

    fn validate(&self) -> Result<(), FitError> {
        let bad = |reason: String| Err(FitError::InvalidModel { reason });
        let d = self.dims();
        if d == 0 || self.upper.len() != d {
            return bad(format!(
                "lower has {} and upper {} entries",
                d,
                self.upper.len()
            ));
        }
        for j in 0..d {
            if !(self.lower[j].is_finite()
                && self.upper[j].is_finite()
                && self.lower[j] < self.upper[j])
            {
                return bad(format!(
                    "box [{}, {}] in dimension {j}",
                    self.lower[j], self.upper[j]
                ));
            }
        }
        if self.centres.len() != self.weights.len() || self.centres.is_empty() {
            return bad(format!(
                "{} centres but {} weights",
                self.centres.len(),
                self.weights.len()
            ));
        }
        if let Some(i) = self.centres.iter().position(|c| c.len() != d) {
            return bad(format!("centre {i} does not have {d} coordinates"));
        }
        let tail_len = if self.kernel.has_tail() { d + 1 } else { 0 };
        if self.tail.len() != tail_len {
            return bad(format!(
                "{} kernel needs {tail_len} tail coefficients, found {}",
                self.kernel,
                self.tail.len()
            ));
        }
        if !(self.shape.is_finite() && self.shape > 0.0) {
            return bad(format!("shape {}", self.shape));
        }
        if !self.names.is_empty() && self.names.len() != d {
            return bad(format!("{} names for {d} dimensions", self.names.len()));
        }
        let finite = self
            .centres
            .iter()
            .flatten()
            .chain(&self.weights)
            .chain(&self.tail)
            .all(|v| v.is_finite());
        if !finite {
            return bad("non-finite centre, weight or tail coefficient".to_owned());
        }
        Ok(())
    }
}

//! Fitting options, serde-friendly so a study config can carry them.

use crate::FitError;
use crate::kernel::{Kernel, Shape};
use serde::{Deserialize, Serialize};

/// How to fit a surrogate. Every field has a default, so a TOML table may set
/// only the fields it cares about.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct FitOptions {
    /// Radial basis function. Default: inverse multiquadric (the paper's kernel).
    pub kernel: Kernel,
    /// Shape parameter c, in the model's (by default unit-box) coordinates.
    /// Default: chosen by leave-one-out.
    pub shape: Shape,
    /// Refuse a system whose 1-norm condition number exceeds this. Default 1e12:
    /// at that level the LU solution keeps about four significant digits.
    pub max_condition: f64,
    /// Record a warning above this condition number. Default 1e10.
    pub warn_condition: f64,
    /// Smallest c of the leave-one-out search. Default 0.01.
    pub shape_min: f64,
    /// Largest c of the leave-one-out search. Default 100.
    pub shape_max: f64,
    /// Number of log-spaced grid points of the search. Default 25.
    pub grid_points: usize,
    /// Golden-section steps refining the best grid point (each shrinks the
    /// bracket in ln c by 0.618). Default 30.
    pub refine_iterations: usize,
    /// Scale inputs to the unit box of the training design before measuring
    /// distances. Default true; `false` reproduces the raw-unit fit of the paper.
    pub unit_box: bool,
}

impl Default for FitOptions {
    fn default() -> Self {
        Self {
            kernel: Kernel::InverseMultiquadric,
            shape: Shape::Auto,
            max_condition: 1e12,
            warn_condition: 1e10,
            shape_min: 1e-2,
            shape_max: 1e2,
            grid_points: 25,
            refine_iterations: 30,
            unit_box: true,
        }
    }
}

impl FitOptions {
    /// The paper's surrogate: inverse multiquadric with c = 1 (in unit-box
    /// coordinates unless `unit_box` is switched off afterwards).
    #[must_use]
    pub fn paper() -> Self {
        Self {
            kernel: Kernel::InverseMultiquadric,
            shape: Shape::Fixed(1.0),
            ..Self::default()
        }
    }

    /// Checks every field's range.
    ///
    /// # Errors
    /// [`FitError::InvalidParameter`] naming the first bad field.
    pub fn check(&self) -> Result<(), FitError> {
        let bad = |field: &'static str, value: String, reason: &'static str| {
            Err(FitError::InvalidParameter {
                field,
                value,
                reason,
            })
        };
        if let Shape::Fixed(c) = self.shape
            && !(c.is_finite() && c > 0.0)
        {
            return bad("shape", c.to_string(), "must be finite and > 0");
        }
        if !(self.max_condition.is_finite() && self.max_condition > 1.0) {
            return bad(
                "max_condition",
                self.max_condition.to_string(),
                "must be finite and > 1",
            );
        }
        if !(self.warn_condition.is_finite() && self.warn_condition > 1.0) {
            return bad(
                "warn_condition",
                self.warn_condition.to_string(),
                "must be finite and > 1",
            );
        }
        if !(self.shape_min.is_finite() && self.shape_min > 0.0) {
            return bad(
                "shape_min",
                self.shape_min.to_string(),
                "must be finite and > 0",
            );
        }
        if !(self.shape_max.is_finite() && self.shape_max > self.shape_min) {
            return bad(
                "shape_max",
                self.shape_max.to_string(),
                "must be finite and > shape_min",
            );
        }
        if self.grid_points < 2 {
            return bad("grid_points", self.grid_points.to_string(), "must be >= 2");
        }
        Ok(())
    }
}

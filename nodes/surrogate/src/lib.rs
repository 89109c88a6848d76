//! railopt-surrogate: a radial-basis-function surrogate of the ride index with
//! honest error estimates.
//!
//! It follows the surrogate of the study being reproduced (eq. 8:
//! W(x) = Σᵢ wᵢ φ(‖x − xᵢ‖), inverse multiquadric with c = 1) but fixes its weak
//! points: inputs are scaled to the unit box of the training design (in raw
//! units the distances are hundreds, Φ ≈ I and the weights merely copy the
//! samples); the shape parameter is chosen by Rippa's leave-one-out; quality
//! is reported as leave-one-out and hold-out errors, never as R² on training
//! points; predictions flag extrapolation outside the training box.
//!
//! ```
//! use railopt_surrogate::{fit, FitOptions};
//! let points: Vec<Vec<f64>> = (0..6).map(|i| vec![i as f64, (i * i % 5) as f64]).collect();
//! let values: Vec<f64> = points.iter().map(|p| p[0] + 0.5 * p[1]).collect();
//! let model = fit(&points, &values, None, &FitOptions::default()).unwrap();
//! let p = model.predict(&points[2]).unwrap();
//! assert!((p.value - values[2]).abs() < 1e-6 && !p.extrapolated);
//! ```

pub mod error;
pub mod kernel;
pub mod metrics;
pub mod model;
pub mod options;
pub mod task;

pub use error::FitError;
pub use kernel::{Kernel, Shape};
pub use metrics::{FitMetrics, FitWarning, HoldoutMetrics, ShapeTrial};
pub use model::{Prediction, RbfModel, fit};
pub use options::FitOptions;
pub use task::{FitTask, OutputSurrogate, Surrogates, W_OUTPUT};

#[cfg(test)]
mod tests;

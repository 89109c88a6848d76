//! Radial basis kernels φ(r) with shape parameter c > 0.
//!
//! Following the reference (and eqs. 9–11 of the study being reproduced, which
//! fixes c = 1 for the inverse multiquadric):
//!
//! | kernel | φ(r) | definiteness |
//! |---|---|---|
//! | Gaussian | e^(−(r/c)²) | positive definite |
//! | multiquadric | √(r² + c²) | conditionally positive definite of order 1 (indefinite) |
//! | inverse multiquadric | 1/√(r² + c²) | positive definite |
//! | cubic | r³ | conditionally positive definite of order 2: needs a linear tail |
//! | thin-plate spline | r² ln r | conditionally positive definite of order 2: needs a linear tail |
//!
//! Because multiquadric and the bordered tail systems are indefinite, every
//! system is solved by LU, never by Cholesky. Cubic and thin-plate splines have
//! no shape parameter (c is ignored).

use serde::{Deserialize, Serialize};
use std::fmt;
use std::str::FromStr;

/// A radial basis function.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Kernel {
    /// e^(−(r/c)²).
    Gaussian,
    /// √(r² + c²); "mq" on the command line.
    #[serde(alias = "mq")]
    Multiquadric,
    /// 1/√(r² + c²), the paper's kernel; "imq" on the command line.
    #[default]
    #[serde(alias = "imq")]
    InverseMultiquadric,
    /// r³ with a linear polynomial tail.
    Cubic,
    /// r² ln r with a linear polynomial tail; "tps" on the command line.
    #[serde(alias = "tps")]
    ThinPlate,
}

impl Kernel {
    /// The name a reader knows, as the report prints it.
    pub fn label(self) -> &'static str {
        match self {
            Self::Gaussian => "Gaussian",
            Self::Multiquadric => "multiquadric",
            Self::InverseMultiquadric => "inverse multiquadric",
            Self::Cubic => "cubic",
            Self::ThinPlate => "thin-plate spline",
        }
    }
}

impl Kernel {
    /// All kernels, in a fixed order.
    pub const ALL: [Kernel; 5] = [
        Kernel::Gaussian,
        Kernel::Multiquadric,
        Kernel::InverseMultiquadric,
        Kernel::Cubic,
        Kernel::ThinPlate,
    ];

    /// φ(r) at shape c (c is ignored for cubic and thin-plate).
    #[must_use]
    pub fn eval(self, r: f64, c: f64) -> f64 {
        match self {
            Kernel::Gaussian => {
                let q = r / c;
                (-q * q).exp()
            }
            Kernel::Multiquadric => r.hypot(c),
            Kernel::InverseMultiquadric => 1.0 / r.hypot(c),
            Kernel::Cubic => r * r * r,
            // The limit r² ln r → 0 as r → 0; ln 0 would give NaN.
            Kernel::ThinPlate => {
                if r > 0.0 {
                    r * r * r.ln()
                } else {
                    0.0
                }
            }
        }
    }

    /// Whether the kernel needs the linear polynomial tail.
    #[must_use]
    pub fn has_tail(self) -> bool {
        matches!(self, Kernel::Cubic | Kernel::ThinPlate)
    }

    /// Whether the kernel has a shape parameter to choose.
    #[must_use]
    pub fn has_shape(self) -> bool {
        !self.has_tail()
    }

    /// The short command-line name.
    #[must_use]
    pub fn short_name(self) -> &'static str {
        match self {
            Kernel::Gaussian => "gaussian",
            Kernel::Multiquadric => "mq",
            Kernel::InverseMultiquadric => "imq",
            Kernel::Cubic => "cubic",
            Kernel::ThinPlate => "tps",
        }
    }
}

impl fmt::Display for Kernel {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.short_name())
    }
}

impl FromStr for Kernel {
    type Err = String;

    fn from_str(s: &str) -> Result<Self, Self::Err> {
        match s.trim().to_ascii_lowercase().as_str() {
            "gaussian" => Ok(Kernel::Gaussian),
            "mq" | "multiquadric" => Ok(Kernel::Multiquadric),
            "imq" | "inversemultiquadric" | "inverse-multiquadric" => {
                Ok(Kernel::InverseMultiquadric)
            }
            "cubic" => Ok(Kernel::Cubic),
            "tps" | "thinplate" | "thin-plate" => Ok(Kernel::ThinPlate),
            other => Err(format!(
                "unknown kernel '{other}' (expected imq, mq, gaussian, cubic or tps)"
            )),
        }
    }
}

/// How the shape parameter c is chosen.
///
/// Serialised as the string `"auto"` or as a number, so a TOML config reads
/// `shape = "auto"` or `shape = 0.8`.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
#[serde(try_from = "ShapeRepr", into = "ShapeRepr")]
pub enum Shape {
    /// Minimise Rippa's leave-one-out error over a log grid, then refine.
    #[default]
    Auto,
    /// Use this c (in the scaled coordinates of the model).
    Fixed(f64),
}

#[derive(Serialize, Deserialize)]
#[serde(untagged)]
enum ShapeRepr {
    Value(f64),
    Word(String),
}

impl TryFrom<ShapeRepr> for Shape {
    type Error = String;

    fn try_from(repr: ShapeRepr) -> Result<Self, Self::Error> {
        match repr {
            ShapeRepr::Value(c) => Shape::fixed(c),
            ShapeRepr::Word(word) => word.parse(),
        }
    }
}

impl From<Shape> for ShapeRepr {
    fn from(shape: Shape) -> Self {
        match shape {
            Shape::Auto => ShapeRepr::Word("auto".to_owned()),
            Shape::Fixed(c) => ShapeRepr::Value(c),
        }
    }
}

impl Shape {
    fn fixed(c: f64) -> Result<Shape, String> {
        if c.is_finite() && c > 0.0 {
            Ok(Shape::Fixed(c))
        } else {
            Err(format!(
                "shape parameter must be a finite number > 0, got {c}"
            ))
        }
    }
}

impl FromStr for Shape {
    type Err = String;

    fn from_str(s: &str) -> Result<Self, Self::Err> {
        let s = s.trim();
        if s.eq_ignore_ascii_case("auto") {
            return Ok(Shape::Auto);
        }
        let c: f64 = s
            .parse()
            .map_err(|_| format!("shape must be 'auto' or a number > 0, got '{s}'"))?;
        Shape::fixed(c)
    }
}

impl fmt::Display for Shape {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Shape::Auto => f.write_str("auto"),
            Shape::Fixed(c) => write!(f, "{c}"),
        }
    }
}

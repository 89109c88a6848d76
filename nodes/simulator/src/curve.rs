//! Curve geometry for the time-domain solver: tangent → transition → circular
//! curve of radius R, with the outer rail raised.
//!
//! Rules (checked reference, "Curves: how R can act on a vertical model"):
//! * equilibrium cant for the design speed, capped:
//!   `h = min(11.8 v_d² / R, h_max)` (h in mm, v_d in km/h, R in m);
//! * transition length from the cant-rate limit at the design speed:
//!   `L_t = h · (v_d/3.6) / (dh/dt)_max`; cant and curvature both grow
//!   linearly over it (a clothoid with a linear ramp);
//! * the section starts with `tangent_length_m` of straight track, the
//!   remainder after the transition is circular curve.
//!
//! Sides: the curve turns to the right, so the **left** rail (y > 0) is the
//! outer rail; it is raised by the cant h while the inner rail keeps its
//! level. The GB 5599 floor sensors sit 1 m to the left, i.e. on the outer
//! side. The cant angle is `h/(2b)`.
//!
//! Optionally ([`CurveSettings::unbalanced_roll_moment`]) the car body feels
//! the quasi-static roll moment of the unbalanced lateral acceleration
//! `a_u = v² κ(s) − g h(s)/(2b)` acting at the centre of mass, about the
//! secondary suspension plane: `M_φ = −m a_u (h_cg − h_s)` (negative: a cant
//! deficiency leans the body outward, lowering the left side). Lateral
//! dynamics are not modelled; the reaction on the bogies is neglected.

use crate::error::SimError;
use crate::params::CurveSettings;
use crate::vehicle::{non_negative, positive};

/// Standard gravity (m/s²).
pub const GRAVITY: f64 = 9.806_65;

/// The part of the layout a track position lies on.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Segment {
    /// Straight and level (up to and including the tangent's end).
    Tangent,
    /// Cant and curvature ramping up.
    Transition,
    /// Full cant and curvature.
    Curve,
}

/// The laid-out curve.
#[derive(Clone, Debug, PartialEq)]
pub struct CurveGeometry {
    /// Radius of the circular part (m).
    pub radius_m: f64,
    /// Full cant h of the circular part (m).
    pub cant_m: f64,
    /// Tangent length before the transition (m).
    pub tangent_m: f64,
    /// Transition length (m).
    pub transition_m: f64,
    /// Whether the unbalanced-acceleration roll moment is applied.
    pub roll_moment: bool,
}

impl CurveGeometry {
    /// Lays out a curve of `radius_m`; `prefix` is the dotted path of the
    /// settings in error messages.
    pub fn new(settings: &CurveSettings, radius_m: f64, prefix: &str) -> Result<Self, SimError> {
        let f = |name: &str| format!("{prefix}.{name}");
        let radius = positive("condition.radius_m", radius_m)?;
        let v_design = positive(&f("design_speed_kmh"), settings.design_speed_kmh)?;
        let max_cant = non_negative(&f("max_cant_mm"), settings.max_cant_mm)?;
        let rate = positive(
            &f("max_cant_rate_mm_per_s"),
            settings.max_cant_rate_mm_per_s,
        )?;
        let tangent = non_negative(&f("tangent_length_m"), settings.tangent_length_m)?;
        let cant_mm = (11.8 * v_design * v_design / radius).min(max_cant);
        let transition = cant_mm * (v_design / 3.6) / rate;
        Ok(Self {
            radius_m: radius,
            cant_m: cant_mm * 1e-3,
            tangent_m: tangent,
            transition_m: transition,
            roll_moment: settings.unbalanced_roll_moment,
        })
    }

    /// The segment at track position `s`. Within [`Segment::Tangent`] and
    /// within [`Segment::Curve`] every quantity of this layout (rail
    /// elevation, its slope, curvature, unbalanced acceleration at a given
    /// speed) is the same at every position, to the last bit.
    pub fn segment(&self, s: f64) -> Segment {
        if s <= self.tangent_m {
            Segment::Tangent
        } else if s >= self.tangent_m + self.transition_m {
            Segment::Curve
        } else {
            Segment::Transition
        }
    }

    /// Share of the full cant and curvature reached at track position `s`.
    fn ramp(&self, s: f64) -> f64 {
        if s <= self.tangent_m {
            0.0
        } else if s >= self.tangent_m + self.transition_m {
            1.0
        } else {
            (s - self.tangent_m) / self.transition_m
        }
    }

    /// Outer (left) rail elevation at `s` (m).
    pub fn outer_rail_m(&self, s: f64) -> f64 {
        self.cant_m * self.ramp(s)
    }

    /// Slope of the outer rail elevation at `s` (m/m).
    pub fn outer_rail_slope(&self, s: f64) -> f64 {
        if self.transition_m > 0.0 && s > self.tangent_m && s < self.tangent_m + self.transition_m {
            self.cant_m / self.transition_m
        } else {
            0.0
        }
    }

    /// Track curvature at `s` (1/m).
    pub fn curvature(&self, s: f64) -> f64 {
        if self.transition_m > 0.0 {
            self.ramp(s) / self.radius_m
        } else if s > self.tangent_m {
            1.0 / self.radius_m
        } else {
            0.0
        }
    }

    /// Unbalanced lateral acceleration in the track plane at `s` for speed
    /// `v` (m/s); positive outward (cant deficiency).
    pub fn unbalanced_acceleration(&self, s: f64, v: f64, b: f64) -> f64 {
        v * v * self.curvature(s) - GRAVITY * self.outer_rail_m(s) / (2.0 * b)
    }
}

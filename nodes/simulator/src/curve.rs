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
//! Optionally ([`CurveSettings::unbalanced_roll_moment`]) the vehicle feels
//! the quasi-static roll moments of curving:
//! * on the car body, the centrifugal force `m v² κ(s)` at its centre of
//!   mass, about the air-spring plane: `M_φ = −m v² κ (h_cg − h_s)`
//!   (negative: it leans the body outward, lowering the left side). The
//!   cant's share, `g h/(2b)` of the unbalanced acceleration, is not in it:
//!   the model's gravity term acts on the body's absolute roll (see
//!   [`crate::vehicle`]), so on canted track gravity leans the body inward
//!   by itself, and the two together give `−m a_u (h_cg − h_s)` with
//!   `a_u = v² κ − g h/(2b)`, to first order in the roll.
//! * on each bogie frame, half the car body's lateral force in the track
//!   plane, `m a_u / 2`, which the frame takes at the air-spring height h_s
//!   and hands to its wheelsets at axle height r₀:
//!   `M_t = −(m a_u / 2)(h_s − r₀)`, with a_u at the bogie centre. Through
//!   the axle-box springs it reaches the axle-box travel and the wheel loads.
//!   The frame's own centrifugal force acts at axle height (its centre of
//!   mass is taken there, as in [`crate::limits`]) and rolls nothing.
//!
//! Lateral dynamics are not modelled: these moments are quasi-static,
//! following the layout under the car body's and the bogies' centres.
//!
//! The cant ramps linearly over the transition, as the cant-rate rule
//! designs it: the rail's vertical velocity steps by `v · h / L_t` (at most
//! the cant-rate limit, 28 mm/s, at the design speed) where the ramp starts
//! and ends. These kinks are meant: they are the excitation a linear ramp
//! gives a vehicle, and their transient is part of the travel and the W of
//! a curve run. A rounded ramp (a sine or Bloss ramp) is not offered: no
//! reference the project holds fixes its shape or length.

use crate::error::SimError;
use crate::params::CurveSettings;
use crate::vehicle::{non_negative, positive};

/// What the report says of the transition's shape (see the module doc).
pub const RAMP_NOTE: &str = "linear cant ramps as the cant-rate rule designs them; the step in rail velocity where a ramp starts and ends is meant, and its transient is part of a curve run's travel and W";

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

    /// Centripetal acceleration `v² κ(s)` of the track at `s` for speed `v`
    /// (m/s), in the horizontal plane; positive toward the curve's outside
    /// as a force.
    pub fn centrifugal_acceleration(&self, s: f64, v: f64) -> f64 {
        v * v * self.curvature(s)
    }

    /// Unbalanced lateral acceleration in the track plane at `s` for speed
    /// `v` (m/s); positive outward (cant deficiency).
    pub fn unbalanced_acceleration(&self, s: f64, v: f64, b: f64) -> f64 {
        self.centrifugal_acceleration(s, v) - GRAVITY * self.outer_rail_m(s) / (2.0 * b)
    }
}

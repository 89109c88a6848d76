//! Checked vehicle and its linear equations of motion M q̈ + C q̇ + K q = f.
//!
//! Topology of the paper's Fig. 1/Fig. 3 with roll added (the reference
//! equations of TTB-2D `B18_TrainVehEq.m` are the bounce/pitch subset):
//! car body and two bogie frames, each with bounce z, pitch θ and roll φ
//! (9 degrees of freedom, model `rigid`); model `flexible` adds the car
//! body's first free–free vertical bending mode as a tenth, modal coordinate.
//! The four wheelsets follow the rails: wheelset j sees the left and right
//! rail heights `z_L(s − a_j)`, `z_R(s − a_j)` with `a = {0, 2l_t, 2l_c, 2l_c + 2l_t}`.
//!
//! # Conventions
//! * x forward (front bogie at x = +l_c), y to the **left**, z up.
//!   The vertical displacement of a point (x, y) of a body is
//!   `z + x θ + y φ`, so positive pitch lifts the front and positive roll
//!   lifts the left side.
//! * A wheelset is rigid and rides on both rails: at lateral position y its
//!   height is `(z_L + z_R)/2 + y (z_L − z_R)/(2b)`, b the contact
//!   semi-spacing. The primary springs sit at `y = ±d_p`, so the axle box
//!   moves by `α_L z_L + α_R z_R` with `α = (1 ± d_p/b)/2`.
//! * Every spring/damper is one force element between two points; the
//!   matrices are assembled as `K += k g gᵀ`, `C += c g gᵀ` with `g` the
//!   kinematic row of the element's elongation. This keeps the left/right
//!   symmetry exact, so identical rail inputs excite no roll.
//! * Units inside are SI (kg, m, N, s), converted once from the data-sheet
//!   units of [`crate::params`].
//!
//! # Roll
//! The car body rolls on the air springs (`4 k_s d_s²`) and on one
//! anti-roll bar per bogie, a torsion spring `k_arb` on the roll of the
//! car body relative to the bogie frame. Its weight above the secondary
//! suspension destabilises it: a body rolled by φ shifts its centre of mass
//! sideways by `(h_cg − h_s) φ` over the air-spring plane, whose lateral
//! position the model holds (it has no lateral degrees of freedom), so
//! gravity adds `−m g (h_cg − h_s)` to the stiffness of the body's absolute
//! roll. On canted track that term is what leans the body inward: the
//! curve's applied moment is then the centrifugal part alone (see
//! [`crate::curve`]). The car is stable in roll when the secondary and
//! primary roll stiffness in series exceed that term (checked).
//!
//! # Passenger load
//! Passengers `n · m_p · fraction` are spread uniformly over the floor
//! (length L, width w) at the car-body centre of mass, so they add
//! `m L²/12` to the pitch inertia and `m w²/12` to the roll inertia.
//! The air-spring stiffness is kept constant (no level-control model).
//!
//! # Bending mode (model `flexible`)
//! Free–free Euler–Bernoulli beam of length L with uniform mass:
//! `ψ(ξ) = cosh βξ + cos βξ − σ (sinh βξ + sin βξ)`, `βL = 4.730041`,
//! `σ = 0.982502`, ξ measured from the rear end. The shape is normalised to
//! unit mean square over the length, `(1/L)∫ψ² dξ = 1`, and its sign is
//! chosen so that the car centre moves up for positive q (ψ(centre) ≈ +1.216,
//! ψ(ends) = −2). With uniform mass the modal mass is then the car-body mass
//! (passengers included) and the mode is mass-orthogonal to bounce and
//! pitch. The modal stiffness `M_empty (2π f_b)²` belongs to the structure,
//! so passengers lower the loaded bending frequency to `f_b √(M_empty/M)`.
//! The secondary forces at x = ±l_c drive the mode through ψ(±l_c), and the
//! floor acceleration at x picks it up as `ψ(x) q̈`.

use nalgebra::DMatrix;

use crate::curve::GRAVITY;
use crate::error::SimError;
use crate::params::{AirSpring, Load, ModelKind, Suspension, VehicleParams};

/// Index of car-body bounce in q.
pub const BODY_BOUNCE: usize = 0;
/// Index of car-body pitch in q.
pub const BODY_PITCH: usize = 1;
/// Index of car-body roll in q.
pub const BODY_ROLL: usize = 2;
/// Index of the front bogie's bounce; its pitch and roll follow.
pub const FRONT_BOGIE: usize = 3;
/// Index of the rear bogie's bounce; its pitch and roll follow.
pub const REAR_BOGIE: usize = 6;
/// Index of the bending-mode coordinate (model `flexible` only).
pub const BENDING: usize = 9;
/// Number of rail inputs: wheelsets 0..4 (leading first) × (left, right);
/// input `2j` is the left rail under wheelset j, `2j + 1` the right.
pub const RAIL_INPUTS: usize = 8;

const BETA_L: f64 = 4.730_040_744_862_704;

/// The vehicle in SI units after validation, with the passenger load applied.
#[derive(Clone, Debug, PartialEq)]
pub struct CheckedVehicle {
    /// Car-body mass including passengers (kg).
    pub body_mass_kg: f64,
    /// Empty car-body mass (kg), for the bending-mode stiffness.
    pub empty_body_mass_kg: f64,
    /// Car-body pitch inertia including passengers (kg·m²).
    pub body_pitch_inertia: f64,
    /// Car-body roll inertia including passengers (kg·m²).
    pub body_roll_inertia: f64,
    /// Bogie-frame mass (kg).
    pub bogie_mass_kg: f64,
    /// Bogie pitch inertia (kg·m²).
    pub bogie_pitch_inertia: f64,
    /// Bogie roll inertia (kg·m²).
    pub bogie_roll_inertia: f64,
    /// Wheelset mass (kg), for the wheel loads.
    pub wheelset_mass_kg: f64,
    /// Wheel rolling radius (m): the height of the axle above the rail.
    pub wheel_radius: f64,
    /// Half the bogie-centre distance l_c (m).
    pub l_c: f64,
    /// Half the wheelbase l_t (m).
    pub l_t: f64,
    /// Primary lateral semi-spacing d_p (m).
    pub d_p: f64,
    /// Secondary lateral semi-spacing d_s (m).
    pub d_s: f64,
    /// Contact semi-spacing b (m).
    pub b: f64,
    /// Sensor lateral offset (m, to the left).
    pub sensor_y: f64,
    /// Car-body length (m).
    pub body_length: f64,
    /// Height of the car-body centre of mass above rail (m).
    pub cg_height: f64,
    /// Height of the secondary suspension above rail (m).
    pub secondary_height: f64,
    /// Empty-car bending frequency (Hz).
    pub bending_frequency_hz: f64,
    /// Bending damping ratio.
    pub bending_damping_ratio: f64,
    /// Primary stiffness per axle box (N/m).
    pub kp: f64,
    /// Primary damping per axle box (N·s/m).
    pub cp: f64,
    /// Secondary stiffness per air spring (N/m) at this load (see
    /// [`AirSpring`]).
    pub ks: f64,
    /// Secondary damping per damper (N·s/m).
    pub cs: f64,
    /// Anti-roll bar per bogie (N·m/rad).
    pub anti_roll_bar: f64,
}

fn finite(field: &str, value: f64) -> Result<f64, SimError> {
    if value.is_finite() {
        Ok(value)
    } else {
        Err(SimError::invalid(field, value, "must be a finite number"))
    }
}

/// `value > 0` and finite, else an error naming `field`.
pub(crate) fn positive(field: &str, value: f64) -> Result<f64, SimError> {
    finite(field, value)?;
    if value > 0.0 {
        Ok(value)
    } else {
        Err(SimError::invalid(field, value, "must be positive"))
    }
}

/// `value ≥ 0` and finite, else an error naming `field`.
pub(crate) fn non_negative(field: &str, value: f64) -> Result<f64, SimError> {
    finite(field, value)?;
    if value >= 0.0 {
        Ok(value)
    } else {
        Err(SimError::invalid(field, value, "must not be negative"))
    }
}

impl CheckedVehicle {
    /// Validates the vehicle and suspension and applies the passenger load.
    pub fn new(v: &VehicleParams, s: &Suspension, load: Load) -> Result<Self, SimError> {
        let p = |name: &str, x: f64| positive(&format!("vehicle.{name}"), x);
        let nn = |name: &str, x: f64| non_negative(&format!("vehicle.{name}"), x);
        let body_t = p("car_body_mass_t", v.car_body_mass_t)?;
        let body_pitch = p("car_body_pitch_inertia_t_m2", v.car_body_pitch_inertia_t_m2)?;
        let body_roll = p("car_body_roll_inertia_t_m2", v.car_body_roll_inertia_t_m2)?;
        let bogie_t = p("bogie_mass_t", v.bogie_mass_t)?;
        let bogie_pitch = p("bogie_pitch_inertia_t_m2", v.bogie_pitch_inertia_t_m2)?;
        let bogie_roll = p("bogie_roll_inertia_t_m2", v.bogie_roll_inertia_t_m2)?;
        let wheelset_t = p("wheelset_mass_t", v.wheelset_mass_t)?;
        let centre_distance = p("bogie_centre_distance_m", v.bogie_centre_distance_m)?;
        let wheelbase = p("wheelbase_m", v.wheelbase_m)?;
        let wheel_diameter = p("wheel_diameter_m", v.wheel_diameter_m)?;
        let d_p = p(
            "primary_lateral_semi_spacing_m",
            v.primary_lateral_semi_spacing_m,
        )?;
        let d_s = p(
            "secondary_lateral_semi_spacing_m",
            v.secondary_lateral_semi_spacing_m,
        )?;
        let b = p("contact_semi_spacing_m", v.contact_semi_spacing_m)?;
        let sensor_y = nn("sensor_lateral_offset_m", v.sensor_lateral_offset_m)?;
        let length = p("car_body_length_m", v.car_body_length_m)?;
        let width = p("car_body_width_m", v.car_body_width_m)?;
        let cg_height = nn("car_body_cg_height_m", v.car_body_cg_height_m)?;
        let secondary_height = nn("secondary_height_m", v.secondary_height_m)?;
        let per_passenger = nn("mass_per_passenger_kg", v.mass_per_passenger_kg)?;
        let bending_f = p("bending_frequency_hz", v.bending_frequency_hz)?;
        let bending_zeta = nn("bending_damping_ratio", v.bending_damping_ratio)?;
        let anti_roll_bar = nn("anti_roll_bar_knm_per_rad", v.anti_roll_bar_knm_per_rad)? * 1e3;
        if bending_zeta >= 1.0 {
            return Err(SimError::invalid(
                "vehicle.bending_damping_ratio",
                bending_zeta,
                "must be below 1 (an underdamped mode)",
            ));
        }
        if wheelbase >= centre_distance {
            return Err(SimError::invalid(
                "vehicle.wheelbase_m",
                wheelbase,
                "must be shorter than the bogie-centre distance",
            ));
        }
        if centre_distance >= length {
            return Err(SimError::invalid(
                "vehicle.bogie_centre_distance_m",
                centre_distance,
                "must be shorter than the car-body length",
            ));
        }
        if sensor_y > width / 2.0 {
            return Err(SimError::invalid(
                "vehicle.sensor_lateral_offset_m",
                sensor_y,
                "must lie on the floor (at most half the car-body width)",
            ));
        }
        let kp = positive("suspension.kpz_kn_per_m", s.kpz_kn_per_m)? * 1e3;
        let cp = non_negative("suspension.cpz_kns_per_m", s.cpz_kns_per_m)? * 1e3;
        let ks = positive("suspension.ksz_kn_per_m", s.ksz_kn_per_m)? * 1e3;
        let cs = non_negative("suspension.csz_kns_per_m", s.csz_kns_per_m)? * 1e3;

        let passengers_kg = f64::from(v.passenger_capacity) * per_passenger * load.fraction();
        let empty_kg = body_t * 1e3;
        let body_kg = empty_kg + passengers_kg;
        let ks = match v.air_spring {
            AirSpring::ConstantStiffness => ks,
            AirSpring::ConstantFrequency => ks * body_kg / empty_kg,
        };
        let checked = Self {
            body_mass_kg: body_kg,
            empty_body_mass_kg: empty_kg,
            body_pitch_inertia: body_pitch * 1e3 + passengers_kg * length * length / 12.0,
            body_roll_inertia: body_roll * 1e3 + passengers_kg * width * width / 12.0,
            bogie_mass_kg: bogie_t * 1e3,
            bogie_pitch_inertia: bogie_pitch * 1e3,
            bogie_roll_inertia: bogie_roll * 1e3,
            wheelset_mass_kg: wheelset_t * 1e3,
            wheel_radius: wheel_diameter / 2.0,
            l_c: centre_distance / 2.0,
            l_t: wheelbase / 2.0,
            d_p,
            d_s,
            b,
            sensor_y,
            body_length: length,
            cg_height,
            secondary_height,
            bending_frequency_hz: bending_f,
            bending_damping_ratio: bending_zeta,
            kp,
            cp,
            ks,
            cs,
            anti_roll_bar,
        };
        checked.check_roll_stability()?;
        Ok(checked)
    }

    /// The destabilising roll stiffness of the car body's weight above the
    /// air-spring plane, `m g (h_cg − h_s)` (N·m/rad).
    pub fn gravity_roll_stiffness(&self) -> f64 {
        self.body_mass_kg * GRAVITY * (self.cg_height - self.secondary_height)
    }

    /// Roll stiffness of the car body on its two bogies (air springs and
    /// anti-roll bars, N·m/rad).
    pub fn secondary_roll_stiffness(&self) -> f64 {
        4.0 * self.ks * self.d_s * self.d_s + 2.0 * self.anti_roll_bar
    }

    /// Roll stiffness of both bogie frames on their axle boxes (N·m/rad).
    pub fn primary_roll_stiffness(&self) -> f64 {
        8.0 * self.kp * self.d_p * self.d_p
    }

    /// Body and bogies rolling together form two springs in series under
    /// the gravity term: `K = [[S − G, −S], [−S, S + P]]` is positive
    /// definite exactly when `S P / (S + P) > G` (the bogies rolling
    /// against each other leave the body still and are always stable).
    fn check_roll_stability(&self) -> Result<(), SimError> {
        let s = self.secondary_roll_stiffness();
        let p = self.primary_roll_stiffness();
        let g = self.gravity_roll_stiffness();
        let series = s * p / (s + p);
        if series > g {
            Ok(())
        } else {
            Err(SimError::RollUnstable {
                suspension_mn_m_per_rad: series * 1e-6,
                gravity_mn_m_per_rad: g * 1e-6,
            })
        }
    }

    /// Distance of each wheelset behind the leading one, `a_j` (m).
    pub fn wheelset_delays_m(&self) -> [f64; 4] {
        let (lc, lt) = (self.l_c, self.l_t);
        [0.0, 2.0 * lt, 2.0 * lc, 2.0 * lc + 2.0 * lt]
    }

    /// Longitudinal position of each wheelset relative to the car centre (m).
    pub fn wheelset_positions_m(&self) -> [f64; 4] {
        let (lc, lt) = (self.l_c, self.l_t);
        [lc + lt, lc - lt, -lc + lt, -lc - lt]
    }
}

/// Degrees of freedom of `kind`'s model.
pub fn model_dofs(kind: ModelKind) -> usize {
    match kind {
        ModelKind::Rigid => 9,
        ModelKind::Flexible => 10,
    }
}

/// One air spring: the row `g` with elongation `g·q` (the car-body point
/// above the bogie centre minus the bogie point below it).
#[derive(Clone, Debug, PartialEq)]
pub struct AirSpringRow {
    /// Longitudinal position from the car centre (m).
    pub x: f64,
    /// Lateral position, left positive (m).
    pub y: f64,
    /// g, on q.
    pub row: Vec<f64>,
}

/// The air springs of `kind`'s model: front bogie left, right; rear bogie
/// left, right.
pub fn air_spring_rows(v: &CheckedVehicle, kind: ModelKind) -> Vec<AirSpringRow> {
    let n = model_dofs(kind);
    let mut springs = Vec::with_capacity(4);
    for (bogie, x) in [(FRONT_BOGIE, v.l_c), (REAR_BOGIE, -v.l_c)] {
        for y in [v.d_s, -v.d_s] {
            let mut row = vec![0.0; n];
            row[BODY_BOUNCE] = 1.0;
            row[BODY_PITCH] = x;
            row[BODY_ROLL] = y;
            if kind == ModelKind::Flexible {
                row[BENDING] = bending_shape(x, v.body_length);
            }
            row[bogie] = -1.0;
            row[bogie + 2] = -y;
            springs.push(AirSpringRow { x, y, row });
        }
    }
    springs
}

/// One axle-box spring: elongation `g·q − α_L z_L − α_R z_R`, the bogie
/// point above the axle box minus the axle box that the two rails under
/// its wheelset place.
#[derive(Clone, Debug, PartialEq)]
pub struct AxleBox {
    /// Its wheelset, 0 the leading one.
    pub wheelset: usize,
    /// Lateral position, left positive (m).
    pub y: f64,
    /// g, on q.
    pub row: Vec<f64>,
    /// (α_L, α_R) = ½(1 ± y/b): how far the axle box follows the left and
    /// the right rail. By the lever rule they are also the shares of its
    /// force that reach the left and right contact.
    pub rail_share: [f64; 2],
}

/// The axle boxes of a model with `dofs` DOFs: wheelset by wheelset
/// (leading first), left then right.
pub fn axle_boxes(v: &CheckedVehicle, dofs: usize) -> Vec<AxleBox> {
    let mut boxes = Vec::with_capacity(8);
    for (wheelset, &xw) in v.wheelset_positions_m().iter().enumerate() {
        let (bogie, x) = if wheelset < 2 {
            (FRONT_BOGIE, xw - v.l_c)
        } else {
            (REAR_BOGIE, xw + v.l_c)
        };
        for y in [v.d_p, -v.d_p] {
            let mut row = vec![0.0; dofs];
            row[bogie] = 1.0;
            row[bogie + 1] = x;
            row[bogie + 2] = y;
            boxes.push(AxleBox {
                wheelset,
                y,
                row,
                rail_share: [0.5 * (1.0 + y / v.b), 0.5 * (1.0 - y / v.b)],
            });
        }
    }
    boxes
}

/// The normalised first free–free bending shape ψ(x), x from the car centre
/// (see the module doc for the normalisation).
pub fn bending_shape(x: f64, length: f64) -> f64 {
    let sigma = (BETA_L.cosh() - BETA_L.cos()) / (BETA_L.sinh() - BETA_L.sin());
    let bx = BETA_L * (x / length + 0.5);
    -(bx.cosh() + bx.cos() - sigma * (bx.sinh() + bx.sin()))
}

/// One floor measuring point.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Point {
    /// Longitudinal position from the car centre, forward positive (m).
    pub x: f64,
    /// Lateral position, left positive (m).
    pub y: f64,
}

/// The assembled linear model.
#[derive(Clone, Debug, PartialEq)]
pub struct Model {
    /// Which model this is.
    pub kind: ModelKind,
    /// Mass matrix (n × n).
    pub mass: DMatrix<f64>,
    /// Damping matrix (n × n).
    pub damping: DMatrix<f64>,
    /// Stiffness matrix (n × n).
    pub stiffness: DMatrix<f64>,
    /// Generalised force per metre of rail input (n × 8).
    pub rail_stiffness: DMatrix<f64>,
    /// Generalised force per m/s of rail input velocity (n × 8).
    pub rail_damping: DMatrix<f64>,
    /// Wheelset delays a_j behind the leading wheelset (m).
    pub delays_m: [f64; 4],
}

/// `M⁻¹`, for the first-order form `ẋ = A x + B f`; an error when M is
/// singular (a validated vehicle's never is: its masses are positive).
pub fn inverse_of_mass(mass: &DMatrix<f64>) -> Result<DMatrix<f64>, SimError> {
    mass.clone()
        .try_inverse()
        .ok_or(SimError::SingularSystem { freq_hz: 0.0 })
}

impl Model {
    /// Assembles M, C, K and the rail-input matrices.
    pub fn new(v: &CheckedVehicle, kind: ModelKind) -> Self {
        let n = model_dofs(kind);
        let mut mass = DMatrix::zeros(n, n);
        mass[(BODY_BOUNCE, BODY_BOUNCE)] = v.body_mass_kg;
        mass[(BODY_PITCH, BODY_PITCH)] = v.body_pitch_inertia;
        mass[(BODY_ROLL, BODY_ROLL)] = v.body_roll_inertia;
        for bogie in [FRONT_BOGIE, REAR_BOGIE] {
            mass[(bogie, bogie)] = v.bogie_mass_kg;
            mass[(bogie + 1, bogie + 1)] = v.bogie_pitch_inertia;
            mass[(bogie + 2, bogie + 2)] = v.bogie_roll_inertia;
        }
        let mut damping = DMatrix::zeros(n, n);
        let mut stiffness = DMatrix::zeros(n, n);
        let mut rail_stiffness = DMatrix::zeros(n, RAIL_INPUTS);
        let mut rail_damping = DMatrix::zeros(n, RAIL_INPUTS);

        if kind == ModelKind::Flexible {
            let omega = 2.0 * std::f64::consts::PI * v.bending_frequency_hz;
            let k_modal = v.empty_body_mass_kg * omega * omega;
            mass[(BENDING, BENDING)] = v.body_mass_kg;
            stiffness[(BENDING, BENDING)] = k_modal;
            damping[(BENDING, BENDING)] =
                2.0 * v.bending_damping_ratio * (k_modal * v.body_mass_kg).sqrt();
        }

        let mut add = |g: &[f64], k: f64, c: f64| {
            for i in 0..n {
                for j in 0..n {
                    stiffness[(i, j)] += k * g[i] * g[j];
                    damping[(i, j)] += c * g[i] * g[j];
                }
            }
        };
        for spring in air_spring_rows(v, kind) {
            add(&spring.row, v.ks, v.cs);
        }
        for bogie in [FRONT_BOGIE, REAR_BOGIE] {
            let mut relative_roll = vec![0.0; n];
            relative_roll[BODY_ROLL] = 1.0;
            relative_roll[bogie + 2] = -1.0;
            add(&relative_roll, v.anti_roll_bar, 0.0);
        }
        for axle_box in axle_boxes(v, n) {
            let g = &axle_box.row;
            add(g, v.kp, v.cp);
            // Elongation = g·q − (α_L z_L + α_R z_R); the force on q is
            // −k g (g·q − α·z), so the input matrix gets +k g α.
            let j = axle_box.wheelset;
            for (side, &alpha) in axle_box.rail_share.iter().enumerate() {
                for i in 0..n {
                    rail_stiffness[(i, 2 * j + side)] += v.kp * g[i] * alpha;
                    rail_damping[(i, 2 * j + side)] += v.cp * g[i] * alpha;
                }
            }
        }
        stiffness[(BODY_ROLL, BODY_ROLL)] -= v.gravity_roll_stiffness();
        Self {
            kind,
            mass,
            damping,
            stiffness,
            rail_stiffness,
            rail_damping,
            delays_m: v.wheelset_delays_m(),
        }
    }

    /// Number of degrees of freedom.
    pub fn dofs(&self) -> usize {
        self.mass.nrows()
    }

    /// Row r with floor acceleration at `p` = r · q̈.
    pub fn output_row(&self, v: &CheckedVehicle, p: Point) -> Vec<f64> {
        let mut row = vec![0.0; self.dofs()];
        row[BODY_BOUNCE] = 1.0;
        row[BODY_PITCH] = p.x;
        row[BODY_ROLL] = p.y;
        if self.kind == ModelKind::Flexible {
            row[BENDING] = bending_shape(p.x, v.body_length);
        }
        row
    }

    /// Undamped natural frequencies (Hz, ascending) of (M, K).
    pub fn natural_frequencies_hz(&self) -> Vec<f64> {
        // M is diagonal and positive: M^{-1/2} K M^{-1/2} is symmetric.
        let n = self.dofs();
        let inv_sqrt: Vec<f64> = (0..n).map(|i| 1.0 / self.mass[(i, i)].sqrt()).collect();
        let sym = DMatrix::from_fn(n, n, |i, j| {
            self.stiffness[(i, j)] * inv_sqrt[i] * inv_sqrt[j]
        });
        let eig = nalgebra::SymmetricEigen::new(sym);
        let mut f: Vec<f64> = eig
            .eigenvalues
            .iter()
            .map(|&l| l.max(0.0).sqrt() / (2.0 * std::f64::consts::PI))
            .collect();
        f.sort_by(f64::total_cmp);
        f
    }
}

/// The three GB 5599 measuring points: above the front bogie centre and the
/// rear bogie centre, `sensor_y` to the left, and the car centre on the
/// centreline.
pub fn measuring_points(v: &CheckedVehicle) -> [Point; 3] {
    [
        Point {
            x: v.l_c,
            y: v.sensor_y,
        },
        Point { x: 0.0, y: 0.0 },
        Point {
            x: -v.l_c,
            y: v.sensor_y,
        },
    ]
}

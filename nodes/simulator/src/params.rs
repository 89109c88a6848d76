//! Inputs of a simulation, as a user or a study config writes them.
//!
//! Units follow the paper's Table 1 (t, t·m², m, kN/m, kN·s/m) so a config
//! reads like the vehicle data sheet; the solvers convert to SI once, in
//! [`SimulationCase::check`](crate::SimulationCase::check). Every default
//! that the paper does not give is a typical value for a CRH380/Velaro-class
//! intermediate car and says so next to it.

use serde::{Deserialize, Serialize};

/// The vehicle: masses, inertias and geometry (Table 1 of the paper plus the
/// values a roll model and the GB 5599 measuring points need).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct VehicleParams {
    /// Empty car-body mass (Table 1: 32.5 t).
    pub car_body_mass_t: f64,
    /// Empty car-body pitch inertia about its centre of mass (Table 1: 1500.8 t·m²).
    pub car_body_pitch_inertia_t_m2: f64,
    /// Empty car-body roll inertia. Not in the paper; typical for a 25 m,
    /// 3.3 m wide car body of this mass (≈ m (w² + h²)/12 plus equipment).
    pub car_body_roll_inertia_t_m2: f64,
    /// Bogie-frame mass (Table 1: 2.56 t).
    pub bogie_mass_t: f64,
    /// Bogie-frame pitch inertia (Table 1: 1.405 t·m²).
    pub bogie_pitch_inertia_t_m2: f64,
    /// Bogie-frame roll inertia. Not in the paper; typical 1.5–3 t·m².
    pub bogie_roll_inertia_t_m2: f64,
    /// Wheelset mass (Table 1: 2.08 t). Wheelsets follow the rails, so this
    /// mass adds no degree of freedom; it is kept for the static wheel load
    /// and the wheelset's inertia in the dynamic wheel load.
    pub wheelset_mass_t: f64,
    /// Full distance between bogie centres, 2 l_c. Table 1 prints "half
    /// distance 17500 mm", but the car-body inertia and comparable cars
    /// show it is the full distance (l_c = 8.75 m).
    pub bogie_centre_distance_m: f64,
    /// Bogie wheelbase, 2 l_t (Table 1: 2.5 m).
    pub wheelbase_m: f64,
    /// Wheel rolling-circle diameter (Table 1: 0.86 m).
    pub wheel_diameter_m: f64,
    /// Lateral half-spacing of the primary springs (axle boxes). Not in the
    /// paper; typical 1.0 m.
    pub primary_lateral_semi_spacing_m: f64,
    /// Lateral half-spacing of the air springs and vertical secondary
    /// dampers. Not in the paper; typical 1.0 m.
    pub secondary_lateral_semi_spacing_m: f64,
    /// Half the distance between the wheel–rail contact points, b in the
    /// cross-level spectrum (0.75 m for standard gauge).
    pub contact_semi_spacing_m: f64,
    /// Lateral offset of the GB 5599 floor measuring points from the
    /// centreline (1 m).
    pub sensor_lateral_offset_m: f64,
    /// Car-body length, for the bending-mode shape and the passenger
    /// inertia. Not in the paper; 25 m.
    pub car_body_length_m: f64,
    /// Car-body width, for the passenger roll inertia. Not in the paper; 3.3 m.
    pub car_body_width_m: f64,
    /// Height of the car-body centre of mass above the rail top. Not in the
    /// paper; typical 1.8 m. Sets the roll moment of the unbalanced lateral
    /// acceleration in curves.
    pub car_body_cg_height_m: f64,
    /// Height of the air-spring top (the secondary roll centre) above rail.
    /// Not in the paper; typical 1.0 m.
    pub secondary_height_m: f64,
    /// Seats of the car at full load. Not in the paper; 85 for a
    /// second-class intermediate car of this class.
    pub passenger_capacity: u32,
    /// Mass per passenger including luggage (80 kg, a common design value).
    pub mass_per_passenger_kg: f64,
    /// First vertical bending frequency of the car body (model `flexible`).
    /// Typically 8–12 Hz on such cars; 10 Hz.
    pub bending_frequency_hz: f64,
    /// Modal damping ratio of the bending mode (model `flexible`); 2 %.
    pub bending_damping_ratio: f64,
    /// How the air springs answer the passenger load (see [`AirSpring`]).
    pub air_spring: AirSpring,
    /// Torsional stiffness of the anti-roll bar between the car body and
    /// each bogie frame (kN·m/rad, per bogie; 0: no bar). Not in the paper;
    /// 2500 kN·m/rad, the middle of the 2–3 MN·m/rad that parameter sets of
    /// 300–350 km/h intermediate cars give (the reference's "order of
    /// MN·m/rad per bogie"): with it the car body's roll is about nine
    /// times as stiff as on the air springs alone (4 Ksz d_s², 0.62 MN·m/rad
    /// with Table 1's Ksz), which keeps the quasi-static air-spring travel
    /// in curves to a few millimetres.
    pub anti_roll_bar_knm_per_rad: f64,
}

/// How the air-spring stiffness follows the passenger load.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum AirSpring {
    /// Ksz is the same at every load: the body bounce frequency falls as
    /// passengers board.
    #[default]
    ConstantStiffness,
    /// Levelling valves keep the spring height and, to first order, the
    /// body bounce frequency: Ksz is the empty car's value and scales with
    /// the supported car-body mass, `Ksz (m_empty + m_passengers) / m_empty`.
    ConstantFrequency,
}

impl Default for VehicleParams {
    fn default() -> Self {
        Self {
            car_body_mass_t: 32.5,
            car_body_pitch_inertia_t_m2: 1500.8,
            car_body_roll_inertia_t_m2: 75.0,
            bogie_mass_t: 2.56,
            bogie_pitch_inertia_t_m2: 1.405,
            bogie_roll_inertia_t_m2: 1.6,
            wheelset_mass_t: 2.08,
            bogie_centre_distance_m: 17.5,
            wheelbase_m: 2.5,
            wheel_diameter_m: 0.86,
            primary_lateral_semi_spacing_m: 1.0,
            secondary_lateral_semi_spacing_m: 1.0,
            contact_semi_spacing_m: 0.75,
            sensor_lateral_offset_m: 1.0,
            car_body_length_m: 25.0,
            car_body_width_m: 3.3,
            car_body_cg_height_m: 1.8,
            secondary_height_m: 1.0,
            passenger_capacity: 85,
            mass_per_passenger_kg: 80.0,
            bending_frequency_hz: 10.0,
            bending_damping_ratio: 0.02,
            air_spring: AirSpring::ConstantStiffness,
            anti_roll_bar_knm_per_rad: 2500.0,
        }
    }
}

/// The four design parameters of the study (the paper's controllable
/// factors). Primary values are per axle box (four per bogie), secondary
/// values per air spring / vertical damper (two per bogie): the only
/// reading of Table 1 that gives plausible natural frequencies.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Suspension {
    /// Primary vertical stiffness per axle box (Table 1: 1000 kN/m).
    pub kpz_kn_per_m: f64,
    /// Primary vertical damping per axle box (Table 1: 25 kN·s/m).
    pub cpz_kns_per_m: f64,
    /// Secondary vertical stiffness per air spring (Table 1: 154 kN/m).
    pub ksz_kn_per_m: f64,
    /// Secondary vertical damping per damper (Table 1: 40 kN·s/m).
    pub csz_kns_per_m: f64,
}

impl Default for Suspension {
    fn default() -> Self {
        Self {
            kpz_kn_per_m: 1000.0,
            cpz_kns_per_m: 25.0,
            ksz_kn_per_m: 154.0,
            csz_kns_per_m: 40.0,
        }
    }
}

impl Suspension {
    /// The four parameters in design order: Kpz, Cpz, Ksz, Csz (the order of
    /// every design, surrogate input and optimiser vector of a study).
    #[must_use]
    pub fn values(&self) -> [f64; 4] {
        [
            self.kpz_kn_per_m,
            self.cpz_kns_per_m,
            self.ksz_kn_per_m,
            self.csz_kns_per_m,
        ]
    }

    /// The suspension of four parameters in design order (see [`Self::values`]).
    #[must_use]
    pub fn from_values(
        [kpz_kn_per_m, cpz_kns_per_m, ksz_kn_per_m, csz_kns_per_m]: [f64; 4],
    ) -> Self {
        Self {
            kpz_kn_per_m,
            cpz_kns_per_m,
            ksz_kn_per_m,
            csz_kns_per_m,
        }
    }

    /// The suspension at the start of a design-ordered slice; a missing
    /// entry is NaN, which [`SimulationCase::check`] rejects.
    #[must_use]
    pub fn from_slice(values: &[f64]) -> Self {
        let get = |k: usize| values.get(k).copied().unwrap_or(f64::NAN);
        Self::from_values([get(0), get(1), get(2), get(3)])
    }
}

/// Passenger load: a share of [`VehicleParams::passenger_capacity`].
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Load {
    /// Empty car.
    No,
    /// Half the seats taken.
    Half,
    /// Every seat taken.
    Full,
}

impl Load {
    /// Share of the passenger capacity on board.
    pub fn fraction(self) -> f64 {
        match self {
            Load::No => 0.0,
            Load::Half => 0.5,
            Load::Full => 1.0,
        }
    }

    /// The load nearest to a share of the capacity: the simulator knows
    /// three loads, so a share between them (from a hypercube or a Monte
    /// Carlo draw) is taken to the closest.
    pub fn nearest(share: f64) -> Self {
        if share < 0.25 {
            Load::No
        } else if share < 0.75 {
            Load::Half
        } else {
            Load::Full
        }
    }

    /// The name used on command lines and in configs.
    pub fn name(self) -> &'static str {
        match self {
            Load::No => "no",
            Load::Half => "half",
            Load::Full => "full",
        }
    }
}

impl std::str::FromStr for Load {
    type Err = String;
    fn from_str(text: &str) -> Result<Self, Self::Err> {
        match text {
            "no" => Ok(Load::No),
            "half" => Ok(Load::Half),
            "full" => Ok(Load::Full),
            other => Err(format!(
                "unknown load `{other}` (expected no, half or full)"
            )),
        }
    }
}

/// Which car-body model the solvers build.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum ModelKind {
    /// Rigid car body and bogies: bounce, pitch and roll of each (9 DOF).
    Rigid,
    /// `Rigid` plus the car body's first vertical bending mode.
    Flexible,
}

impl ModelKind {
    /// The name a reader knows, as the report prints it.
    pub fn label(self) -> &'static str {
        match self {
            Self::Rigid => "rigid",
            Self::Flexible => "flexible (first bending mode)",
        }
    }
}

/// Which solver computes the response.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum SolverKind {
    /// Fixed-step time integration; handles curve geometry.
    Time,
    /// Exact periodic steady state, harmonic by harmonic; straight track only.
    Freq,
    /// The track's exact periodic steady state from the frequency domain
    /// plus the curve's response stepped in time from rest (the model is
    /// linear, so the two add); any track, no warm-up.
    Hybrid,
}

impl SolverKind {
    /// The name a reader knows, as the report prints it.
    pub fn label(self) -> &'static str {
        match self {
            Self::Time => "time-stepping",
            Self::Freq => "frequency-domain",
            Self::Hybrid => "hybrid",
        }
    }
}

/// Track irregularity spectrum.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Spectrum {
    /// German high-interference spectrum (A_v = 1.080e-6 m·rad).
    GermanHigh,
    /// German low-interference spectrum (A_v = 4.032e-7 m·rad).
    GermanLow,
}

impl Spectrum {
    /// The name a reader knows, as the report prints it.
    pub fn label(self) -> &'static str {
        match self {
            Self::GermanHigh => "German high-interference",
            Self::GermanLow => "German low-interference",
        }
    }
}

/// Ride-index method.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum RideMethod {
    /// GB 5599 spectral method: per-bin Sperling values combined by the 10th power.
    Gb5599,
    /// Time-domain B weighting, W_z = 4.42 a_w^0.3.
    Filter,
}

impl RideMethod {
    /// The name a reader knows, as the report prints it.
    pub fn label(self) -> &'static str {
        match self {
            Self::Gb5599 => "GB 5599 spectral",
            Self::Filter => "B-weighting filter",
        }
    }
}

/// Spectral window of the GB 5599 method.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Window {
    /// Hann window with amplitude correction.
    Hann,
    /// Rectangular window.
    Rect,
}

impl Window {
    /// The name a reader knows, as the report prints it.
    pub fn label(self) -> &'static str {
        match self {
            Self::Hann => "Hann",
            Self::Rect => "rectangular",
        }
    }
}

/// Random track: spectrum, wavelength band, length and seed.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct TrackSettings {
    /// Irregularity spectrum.
    pub spectrum: Spectrum,
    /// Shortest wavelength in the band (m).
    pub min_wavelength_m: f64,
    /// Longest wavelength in the band (m); [`DEFAULT_MAX_WAVELENGTH_M`]
    /// unless set.
    pub max_wavelength_m: f64,
    /// Length of the simulated section (m). The straight-track profile is
    /// periodic with this length, so its harmonics lie on the grid
    /// Ω_k = 2πk / length.
    pub section_length_m: f64,
    /// Seed of the random phases. The same seed gives the same track at
    /// every design point (common random numbers).
    pub seed: u64,
    /// A factor on the irregularity's amplitude: 1 is the spectrum as
    /// given, 2 a track twice as rough (its PSD four times the spectrum's).
    /// A linear model's accelerations scale with it, so Sperling's W scales
    /// as quality^0.3 on straight track. Left out of what is written when 1,
    /// so journals and jobs of studies that do not use it stay as they were.
    #[serde(skip_serializing_if = "is_unit")]
    pub quality: f64,
}

/// Whether a factor is exactly 1 (then it is not written).
fn is_unit(x: &f64) -> bool {
    *x == 1.0
}

/// Shortest wavelength of the default track band (m): 1 m, the short end of
/// EN 13848-1's band D1 (3–25 m) and below, where the bogie filters the
/// input away.
pub const DEFAULT_MIN_WAVELENGTH_M: f64 = 1.0;

/// Longest wavelength of the default track band (m).
///
/// A wavelength λ arrives at f = v/λ, so the band's long end decides what
/// excites the car body: Sperling's band starts at 0.5 Hz, which at the
/// study's top speed of 350 km/h is λ = 194 m, and the car-body bounce
/// (0.67 Hz) and pitch (0.86 Hz) lie above it. EN 13848-1 adds the band D3
/// (70–150 m for the longitudinal level, up to 200 m for alignment) for
/// high-speed lines. 200 m covers both: every speed up to 360 km/h gets
/// input over the whole ride band. An 80 m cut, by contrast, stops at
/// 1.04 Hz at 300 km/h, above both body modes.
pub const DEFAULT_MAX_WAVELENGTH_M: f64 = 200.0;

impl Default for TrackSettings {
    fn default() -> Self {
        Self {
            spectrum: Spectrum::GermanHigh,
            min_wavelength_m: DEFAULT_MIN_WAVELENGTH_M,
            max_wavelength_m: DEFAULT_MAX_WAVELENGTH_M,
            section_length_m: 2000.0,
            seed: 1,
            quality: 1.0,
        }
    }
}

/// How a curve of radius R is laid out and canted.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct CurveSettings {
    /// Speed for which the cant is designed (equilibrium cant
    /// h = 11.8 v² / R, h in mm, v in km/h, R in m).
    pub design_speed_kmh: f64,
    /// Cap on the cant (175 mm on Chinese high-speed lines).
    pub max_cant_mm: f64,
    /// Limit on the rate of cant change at the design speed; the transition
    /// length is h · v_design / rate.
    pub max_cant_rate_mm_per_s: f64,
    /// Tangent track between the start of the section and the transition.
    pub tangent_length_m: f64,
    /// Apply the quasi-static roll moments of curving to the car body and
    /// the bogie frames, and the load transfer below the axle boxes (see
    /// [`crate::curve`]); without them the car feels the cant's gravity
    /// only, as if it stood in the curve.
    pub unbalanced_roll_moment: bool,
}

impl Default for CurveSettings {
    fn default() -> Self {
        Self {
            design_speed_kmh: 300.0,
            max_cant_mm: 175.0,
            max_cant_rate_mm_per_s: 28.0,
            tangent_length_m: 200.0,
            unbalanced_roll_moment: true,
        }
    }
}

/// How the ride index is computed.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct RideSettings {
    /// Spectral (GB 5599) or filter method.
    pub method: RideMethod,
    /// Spectral window.
    pub window: Window,
    /// Window length (5 s per GB/T 5599-2019 practice).
    pub window_s: f64,
    /// Overlap between consecutive windows, as a share (0.5).
    pub overlap: f64,
    /// Lowest frequency counted (0.5 Hz).
    pub min_frequency_hz: f64,
    /// Highest frequency counted (40 Hz).
    pub max_frequency_hz: f64,
    /// How a run's W at a measuring point follows from its windows.
    pub statistic: RideStatistic,
}

/// The statistic over a record's windows that gives a run's W at one
/// measuring point (`docs/modelling.md`, "Statistic `max`", says why `max` is the
/// default).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum RideStatistic {
    /// The largest window value (GB 5599 practice).
    #[default]
    Max,
    /// The mean of the window values.
    Mean,
    /// The 95th percentile of the window values, linear between order
    /// statistics (rank `0.95 (n − 1)` from 0), as EN 12299 treats its
    /// 5 s values.
    P95,
}

impl RideStatistic {
    /// The statistic of `values` (0 for none).
    #[must_use]
    pub fn of(self, values: &[f64]) -> f64 {
        if values.is_empty() {
            return 0.0;
        }
        match self {
            Self::Max => values.iter().copied().fold(f64::NEG_INFINITY, f64::max),
            Self::Mean => values.iter().sum::<f64>() / values.len() as f64,
            Self::P95 => {
                let mut sorted = values.to_vec();
                sorted.sort_by(f64::total_cmp);
                let rank = 0.95 * (sorted.len() - 1) as f64;
                let below = rank.floor() as usize;
                let above = (below + 1).min(sorted.len() - 1);
                let share = rank - below as f64;
                sorted[below] + share * (sorted[above] - sorted[below])
            }
        }
    }

    /// The name used in configs.
    #[must_use]
    pub fn name(self) -> &'static str {
        match self {
            Self::Max => "max",
            Self::Mean => "mean",
            Self::P95 => "p95",
        }
    }
}

impl Default for RideSettings {
    fn default() -> Self {
        Self {
            method: RideMethod::Gb5599,
            window: Window::Hann,
            window_s: 5.0,
            overlap: 0.5,
            min_frequency_hz: 0.5,
            max_frequency_hz: 40.0,
            statistic: RideStatistic::Max,
        }
    }
}

/// Everything about a run that is not the vehicle or the running condition.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SimSettings {
    /// Car-body model.
    pub model: ModelKind,
    /// Solver.
    pub solver: SolverKind,
    /// Random track.
    pub track: TrackSettings,
    /// Curve layout and cant rules.
    pub curve: CurveSettings,
    /// Ride index.
    pub ride: RideSettings,
    /// Rate of the recorded floor accelerations (Hz).
    pub sample_rate_hz: f64,
    /// Integration step of the time-domain solver and of the hybrid's
    /// curve part (s).
    pub time_step_s: f64,
    /// Simulated time before recording starts, so that the start-up
    /// transient has died out (s); the time solver's only (the hybrid
    /// starts in the periodic steady state).
    pub warmup_s: f64,
    /// Recorded span (s), the same at every speed so that every run's W
    /// comes from the same number of ride windows: the whole windows that
    /// fit in it. The section must be run through in no less than this at
    /// the running speed.
    pub record_s: f64,
    /// Highest frequency of the rail's own motion counted in the wheel
    /// loads (Hz; see [`crate::limits`]).
    pub wheel_load_max_frequency_hz: f64,
}

impl Default for SimSettings {
    fn default() -> Self {
        Self {
            model: ModelKind::Rigid,
            solver: SolverKind::Hybrid,
            track: TrackSettings::default(),
            curve: CurveSettings::default(),
            ride: RideSettings::default(),
            sample_rate_hz: 200.0,
            time_step_s: 0.001,
            warmup_s: 10.0,
            record_s: 20.0,
            wheel_load_max_frequency_hz: 20.0,
        }
    }
}

/// One running condition: the paper's noise factors.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RunCondition {
    /// Running speed (km/h).
    pub speed_kmh: f64,
    /// Passenger load.
    pub load: Load,
    /// Curve radius (m); `None` is straight track.
    pub radius_m: Option<f64>,
}

impl Default for RunCondition {
    fn default() -> Self {
        Self {
            speed_kmh: 300.0,
            load: Load::No,
            radius_m: None,
        }
    }
}

/// A complete, not yet validated simulation request.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SimulationCase {
    /// The vehicle.
    pub vehicle: VehicleParams,
    /// The design parameters.
    pub suspension: Suspension,
    /// The running condition.
    pub condition: RunCondition,
    /// Solver, track and ride-index settings.
    pub settings: SimSettings,
}

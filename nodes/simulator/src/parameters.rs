//! The built-in model's numeric parameters by name: the names a study's
//! control and noise factors may take when the built-in model runs it.
//!
//! A name is the field name a config already uses for the value (the
//! `[vehicle]` fields, the four suspension parameters of `[initial]`, the
//! running condition's `speed_kmh`, `load` and `radius_m`) plus
//! `track_quality`, the factor on the track irregularity's amplitude
//! (`settings.track.quality`). Setting a parameter writes the value into a
//! [`SimulationCase`]; [`SimulationCase::check`] then judges it like any
//! other input, so a study checks every level of every factor once, before
//! any run.

use crate::error::SimError;
use crate::params::{Load, SimulationCase};

/// The name of the passenger-load parameter. Its values are shares of the
/// capacity (0, 0.5, 1); the simulator knows three loads, and a share in
/// between is taken to the nearest of them (see [`Load::nearest`]).
pub const LOAD: &str = "load";

/// Where a parameter lives in a case.
#[derive(Clone, Copy)]
enum Slot {
    /// A plain number of the case: where to write it, how to read it.
    Number(
        fn(&mut SimulationCase) -> &mut f64,
        fn(&SimulationCase) -> f64,
    ),
    /// The passenger capacity, a whole number of seats.
    Seats,
    /// The passenger load, as its share of the capacity.
    Load,
    /// The curve radius; `None` (straight track) reads as infinity.
    Radius,
}

/// One named numeric parameter of the built-in model.
#[derive(Clone, Copy)]
pub struct Parameter {
    /// The name, as configs write it.
    pub name: &'static str,
    slot: Slot,
}

impl std::fmt::Debug for Parameter {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name)
    }
}

macro_rules! number {
    ($name:literal, |$case:ident| $place:expr) => {
        Parameter {
            name: $name,
            slot: Slot::Number(|$case| &mut $place, |$case| $place),
        }
    };
}

/// Every parameter, in the order configs list them: the suspension, the
/// vehicle, the running condition, the track.
const PARAMETERS: &[Parameter] = &[
    number!("kpz_kn_per_m", |c| c.suspension.kpz_kn_per_m),
    number!("cpz_kns_per_m", |c| c.suspension.cpz_kns_per_m),
    number!("ksz_kn_per_m", |c| c.suspension.ksz_kn_per_m),
    number!("csz_kns_per_m", |c| c.suspension.csz_kns_per_m),
    number!("car_body_mass_t", |c| c.vehicle.car_body_mass_t),
    number!("car_body_pitch_inertia_t_m2", |c| c
        .vehicle
        .car_body_pitch_inertia_t_m2),
    number!("car_body_roll_inertia_t_m2", |c| c
        .vehicle
        .car_body_roll_inertia_t_m2),
    number!("bogie_mass_t", |c| c.vehicle.bogie_mass_t),
    number!("bogie_pitch_inertia_t_m2", |c| c
        .vehicle
        .bogie_pitch_inertia_t_m2),
    number!("bogie_roll_inertia_t_m2", |c| c
        .vehicle
        .bogie_roll_inertia_t_m2),
    number!("wheelset_mass_t", |c| c.vehicle.wheelset_mass_t),
    number!("bogie_centre_distance_m", |c| c
        .vehicle
        .bogie_centre_distance_m),
    number!("wheelbase_m", |c| c.vehicle.wheelbase_m),
    number!("wheel_diameter_m", |c| c.vehicle.wheel_diameter_m),
    number!("primary_lateral_semi_spacing_m", |c| c
        .vehicle
        .primary_lateral_semi_spacing_m),
    number!("secondary_lateral_semi_spacing_m", |c| c
        .vehicle
        .secondary_lateral_semi_spacing_m),
    number!("contact_semi_spacing_m", |c| c
        .vehicle
        .contact_semi_spacing_m),
    number!("sensor_lateral_offset_m", |c| c
        .vehicle
        .sensor_lateral_offset_m),
    number!("car_body_length_m", |c| c.vehicle.car_body_length_m),
    number!("car_body_width_m", |c| c.vehicle.car_body_width_m),
    number!("car_body_cg_height_m", |c| c.vehicle.car_body_cg_height_m),
    number!("secondary_height_m", |c| c.vehicle.secondary_height_m),
    Parameter {
        name: "passenger_capacity",
        slot: Slot::Seats,
    },
    number!("mass_per_passenger_kg", |c| c.vehicle.mass_per_passenger_kg),
    number!("bending_frequency_hz", |c| c.vehicle.bending_frequency_hz),
    number!("bending_damping_ratio", |c| c.vehicle.bending_damping_ratio),
    number!("anti_roll_bar_knm_per_rad", |c| c
        .vehicle
        .anti_roll_bar_knm_per_rad),
    number!("speed_kmh", |c| c.condition.speed_kmh),
    Parameter {
        name: LOAD,
        slot: Slot::Load,
    },
    Parameter {
        name: "radius_m",
        slot: Slot::Radius,
    },
    number!("track_quality", |c| c.settings.track.quality),
];

/// Every name the built-in model accepts, in config order.
pub fn names() -> impl Iterator<Item = &'static str> {
    PARAMETERS.iter().map(|p| p.name)
}

/// The parameter called `name`, if the built-in model has one.
pub fn find(name: &str) -> Option<Parameter> {
    PARAMETERS.iter().copied().find(|p| p.name == name)
}

/// The parameter called `name`, or an error listing every name there is.
pub fn parameter(name: &str) -> Result<Parameter, SimError> {
    find(name).ok_or_else(|| SimError::UnknownParameter {
        name: name.to_owned(),
        known: names().collect::<Vec<_>>().join(", "),
    })
}

impl Parameter {
    /// The parameter's value in `case` (the load as its share, straight
    /// track as an infinite radius).
    pub fn get(self, case: &SimulationCase) -> f64 {
        match self.slot {
            Slot::Number(_, read) => read(case),
            Slot::Seats => f64::from(case.vehicle.passenger_capacity),
            Slot::Load => case.condition.load.fraction(),
            Slot::Radius => case.condition.radius_m.unwrap_or(f64::INFINITY),
        }
    }

    /// Writes `value` into `case`. A value the parameter cannot hold (a
    /// fractional seat count, a load share outside [0, 1], anything not
    /// finite but an infinite radius) is an error naming the parameter;
    /// whether the case makes sense is [`SimulationCase::check`]'s to say.
    pub fn set(self, case: &mut SimulationCase, value: f64) -> Result<(), SimError> {
        let refuse = |reason: &'static str| SimError::invalid(self.name, value, reason);
        match self.slot {
            Slot::Number(place, _) => {
                if !value.is_finite() {
                    return Err(refuse("must be finite"));
                }
                *place(case) = value;
            }
            Slot::Seats => {
                if !(value.is_finite() && value >= 0.0 && value.fract() == 0.0)
                    || value > f64::from(u32::MAX)
                {
                    return Err(refuse("must be a whole number of seats"));
                }
                // Exact: a whole number no larger than u32::MAX.
                case.vehicle.passenger_capacity = value as u32;
            }
            Slot::Load => {
                if !(0.0..=1.0).contains(&value) {
                    return Err(refuse("must be a share of the capacity in [0, 1]"));
                }
                case.condition.load = Load::nearest(value);
            }
            Slot::Radius => {
                if value.is_nan() || value == f64::NEG_INFINITY {
                    return Err(refuse("must be a number or infinity (straight track)"));
                }
                case.condition.radius_m = value.is_finite().then_some(value);
            }
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::params::Suspension;

    #[test]
    fn every_parameter_writes_what_it_reads_and_nothing_else() {
        for parameter in PARAMETERS {
            let mut case = SimulationCase::default();
            let before = parameter.get(&case);
            let value = match parameter.name {
                LOAD => 0.5,
                "passenger_capacity" => 91.0,
                _ => before * 1.25 + 0.5,
            };
            parameter.set(&mut case, value).expect("settable");
            assert_eq!(parameter.get(&case), value, "{}", parameter.name);
            let others_unchanged = PARAMETERS
                .iter()
                .filter(|p| p.name != parameter.name)
                .all(|p| p.get(&case).to_bits() == p.get(&SimulationCase::default()).to_bits());
            assert!(others_unchanged, "{} moved another value", parameter.name);
        }
    }

    #[test]
    fn the_suspension_parameters_come_first_in_design_order() {
        let mut case = SimulationCase::default();
        for (name, value) in names().zip([1.0, 2.0, 3.0, 4.0]) {
            parameter(name)
                .expect("known")
                .set(&mut case, value)
                .expect("set");
        }
        assert_eq!(
            case.suspension,
            Suspension::from_values([1.0, 2.0, 3.0, 4.0])
        );
    }

    #[test]
    fn an_unknown_name_is_refused_with_every_known_one() {
        let error = parameter("kpx_kn_per_m").expect_err("unknown").to_string();
        assert!(error.contains("kpx_kn_per_m"), "{error}");
        for name in names() {
            assert!(error.contains(name), "{error} lacks {name}");
        }
    }

    #[test]
    fn values_a_parameter_cannot_hold_are_refused() {
        let mut case = SimulationCase::default();
        let refused = |name: &str, value: f64, case: &mut SimulationCase| {
            let error = parameter(name).expect("known").set(case, value);
            assert!(error.is_err(), "{name} = {value} taken");
        };
        refused("passenger_capacity", 80.5, &mut case);
        refused(LOAD, 1.5, &mut case);
        refused("kpz_kn_per_m", f64::NAN, &mut case);
        refused("radius_m", f64::NAN, &mut case);
        let radius = parameter("radius_m").expect("known");
        radius
            .set(&mut case, f64::INFINITY)
            .expect("straight track");
        assert_eq!(case.condition.radius_m, None);
    }
}

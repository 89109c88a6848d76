//! The one conversion between the simulator's types and their wire forms
//! (`railopt_messages`): a [`SimulationCase`] travels as a flat
//! [`CaseWire`], the [`ModelOutputs`] of a run as [`RunOutputs`], the
//! study's [`Simulator`] as a [`SimulatorWire`].
//!
//! Every node adapter that sends or reads a case or a run's figures (the
//! planner, the worker, the analyzer) goes through these functions, so a
//! field added to the case is added here once.

use crate::{
    CaseWire, MAX_COMMAND_BYTES, MAX_EXTRA_OUTPUTS, MAX_FACTOR_NAME_BYTES, MAX_FACTOR_VALUES,
    MessageError, OUTPUT_NAME_CAPACITY, RunOutputs, SimulatorWire, codes, job_protocol,
    simulator_kind, simulator_mode,
};
use iceoryx2_bb_container::string::{StaticString, String as _};
use railopt_study::factors::{MAX_CONTROL_FACTORS, MAX_NOISE_FACTORS};

use railopt_simulator::protocol::{
    self, JobProtocol, ModelMode, ModelOutputs, Simulator, SimulatorConfig, SimulatorKind,
};
use railopt_simulator::{
    AirSpring, CurveSettings, Load, ModelKind, RideMethod, RideSettings, RideStatistic,
    RunCondition, SimError, SimSettings, SimulationCase, SolverKind, Spectrum, Suspension,
    TrackSettings, VehicleParams, Window,
};

/// Flattens a case into its wire form (every field; nothing is defaulted).
pub fn encode_case(case: &SimulationCase) -> CaseWire {
    let v = &case.vehicle;
    let s = &case.suspension;
    let c = &case.condition;
    let t = &case.settings.track;
    let k = &case.settings.curve;
    let r = &case.settings.ride;
    CaseWire {
        car_body_mass_t: v.car_body_mass_t,
        car_body_pitch_inertia_t_m2: v.car_body_pitch_inertia_t_m2,
        car_body_roll_inertia_t_m2: v.car_body_roll_inertia_t_m2,
        bogie_mass_t: v.bogie_mass_t,
        bogie_pitch_inertia_t_m2: v.bogie_pitch_inertia_t_m2,
        bogie_roll_inertia_t_m2: v.bogie_roll_inertia_t_m2,
        wheelset_mass_t: v.wheelset_mass_t,
        bogie_centre_distance_m: v.bogie_centre_distance_m,
        wheelbase_m: v.wheelbase_m,
        wheel_diameter_m: v.wheel_diameter_m,
        primary_lateral_semi_spacing_m: v.primary_lateral_semi_spacing_m,
        secondary_lateral_semi_spacing_m: v.secondary_lateral_semi_spacing_m,
        contact_semi_spacing_m: v.contact_semi_spacing_m,
        sensor_lateral_offset_m: v.sensor_lateral_offset_m,
        car_body_length_m: v.car_body_length_m,
        car_body_width_m: v.car_body_width_m,
        car_body_cg_height_m: v.car_body_cg_height_m,
        secondary_height_m: v.secondary_height_m,
        mass_per_passenger_kg: v.mass_per_passenger_kg,
        bending_frequency_hz: v.bending_frequency_hz,
        bending_damping_ratio: v.bending_damping_ratio,
        anti_roll_bar_knm_per_rad: v.anti_roll_bar_knm_per_rad,
        kpz_kn_per_m: s.kpz_kn_per_m,
        cpz_kns_per_m: s.cpz_kns_per_m,
        ksz_kn_per_m: s.ksz_kn_per_m,
        csz_kns_per_m: s.csz_kns_per_m,
        speed_kmh: c.speed_kmh,
        radius_m: c.radius_m.unwrap_or(0.0),
        min_wavelength_m: t.min_wavelength_m,
        max_wavelength_m: t.max_wavelength_m,
        section_length_m: t.section_length_m,
        track_quality: t.quality,
        design_speed_kmh: k.design_speed_kmh,
        max_cant_mm: k.max_cant_mm,
        max_cant_rate_mm_per_s: k.max_cant_rate_mm_per_s,
        tangent_length_m: k.tangent_length_m,
        ride_window_s: r.window_s,
        ride_overlap: r.overlap,
        ride_min_frequency_hz: r.min_frequency_hz,
        ride_max_frequency_hz: r.max_frequency_hz,
        sample_rate_hz: case.settings.sample_rate_hz,
        time_step_s: case.settings.time_step_s,
        warmup_s: case.settings.warmup_s,
        record_s: case.settings.record_s,
        wheel_load_max_frequency_hz: case.settings.wheel_load_max_frequency_hz,
        track_seed: t.seed,
        passenger_capacity: v.passenger_capacity,
        load: match c.load {
            Load::No => codes::LOAD_NO,
            Load::Half => codes::LOAD_HALF,
            Load::Full => codes::LOAD_FULL,
        },
        has_radius: u32::from(c.radius_m.is_some()),
        model: match case.settings.model {
            ModelKind::Rigid => codes::MODEL_RIGID,
            ModelKind::Flexible => codes::MODEL_FLEXIBLE,
        },
        solver: match case.settings.solver {
            SolverKind::Time => codes::SOLVER_TIME,
            SolverKind::Freq => codes::SOLVER_FREQ,
            SolverKind::Hybrid => codes::SOLVER_HYBRID,
        },
        spectrum: match t.spectrum {
            Spectrum::GermanHigh => codes::SPECTRUM_GERMAN_HIGH,
            Spectrum::GermanLow => codes::SPECTRUM_GERMAN_LOW,
        },
        ride_method: match r.method {
            RideMethod::Gb5599 => codes::RIDE_GB5599,
            RideMethod::Filter => codes::RIDE_FILTER,
        },
        ride_window: match r.window {
            Window::Hann => codes::WINDOW_HANN,
            Window::Rect => codes::WINDOW_RECT,
        },
        unbalanced_roll_moment: u32::from(k.unbalanced_roll_moment),
        ride_statistic: match r.statistic {
            RideStatistic::Max => codes::STATISTIC_MAX,
            RideStatistic::Mean => codes::STATISTIC_MEAN,
            RideStatistic::P95 => codes::STATISTIC_P95,
        },
        air_spring: match v.air_spring {
            AirSpring::ConstantStiffness => codes::AIR_SPRING_CONSTANT_STIFFNESS,
            AirSpring::ConstantFrequency => codes::AIR_SPRING_CONSTANT_FREQUENCY,
        },
        factor_count: 0,
        factors: [0.0; MAX_FACTOR_VALUES],
    }
}

// Every point a study may have fits a case's factor values.
const _: () = assert!(MAX_CONTROL_FACTORS + MAX_NOISE_FACTORS <= MAX_FACTOR_VALUES);

/// A job's wire form: its case and every factor's value, in the study's
/// order. More values than the wire holds is an error, never a cut.
pub fn encode_job_case(case: &SimulationCase, factors: &[f64]) -> Result<CaseWire, MessageError> {
    if factors.len() > MAX_FACTOR_VALUES {
        return Err(MessageError::Capacity {
            field: "case.factors",
            reason: format!(
                "{} factor values, at most {MAX_FACTOR_VALUES}",
                factors.len()
            ),
        });
    }
    let mut wire = encode_case(case);
    wire.factor_count = factors.len() as u32;
    wire.factors[..factors.len()].copy_from_slice(factors);
    Ok(wire)
}

/// A job's factor values from its wire form; a count beyond the wire's
/// room (a corrupt or foreign peer) is an error.
pub fn decode_factors(wire: &CaseWire) -> Result<Vec<f64>, SimError> {
    wire.factors
        .get(..wire.factor_count as usize)
        .map(<[f64]>::to_vec)
        .ok_or_else(|| {
            SimError::invalid(
                "case.factor_count",
                f64::from(wire.factor_count),
                "beyond the wire's room",
            )
        })
}

fn code<T>(field: &'static str, value: u32, options: &[(u32, T)]) -> Result<T, SimError>
where
    T: Copy,
{
    options
        .iter()
        .find(|(c, _)| *c == value)
        .map(|(_, t)| *t)
        .ok_or_else(|| SimError::invalid(field, f64::from(value), "unknown code on the wire"))
}

fn flag(field: &'static str, value: u32) -> Result<bool, SimError> {
    match value {
        0 => Ok(false),
        1 => Ok(true),
        other => Err(SimError::invalid(field, f64::from(other), "must be 0 or 1")),
    }
}

/// Rebuilds a case from its wire form. Unknown enumeration codes are an
/// error (a corrupt or foreign peer); value ranges are left to
/// [`SimulationCase::check`].
pub fn decode_case(w: &CaseWire) -> Result<SimulationCase, SimError> {
    let load = code(
        "condition.load",
        w.load,
        &[
            (codes::LOAD_NO, Load::No),
            (codes::LOAD_HALF, Load::Half),
            (codes::LOAD_FULL, Load::Full),
        ],
    )?;
    let unbalanced_roll_moment = flag(
        "settings.curve.unbalanced_roll_moment",
        w.unbalanced_roll_moment,
    )?;
    let radius_m = flag("condition.has_radius", w.has_radius)?.then_some(w.radius_m);
    let model = code(
        "settings.model",
        w.model,
        &[
            (codes::MODEL_RIGID, ModelKind::Rigid),
            (codes::MODEL_FLEXIBLE, ModelKind::Flexible),
        ],
    )?;
    let solver = code(
        "settings.solver",
        w.solver,
        &[
            (codes::SOLVER_TIME, SolverKind::Time),
            (codes::SOLVER_FREQ, SolverKind::Freq),
            (codes::SOLVER_HYBRID, SolverKind::Hybrid),
        ],
    )?;
    let spectrum = code(
        "settings.track.spectrum",
        w.spectrum,
        &[
            (codes::SPECTRUM_GERMAN_HIGH, Spectrum::GermanHigh),
            (codes::SPECTRUM_GERMAN_LOW, Spectrum::GermanLow),
        ],
    )?;
    let method = code(
        "settings.ride.method",
        w.ride_method,
        &[
            (codes::RIDE_GB5599, RideMethod::Gb5599),
            (codes::RIDE_FILTER, RideMethod::Filter),
        ],
    )?;
    let window = code(
        "settings.ride.window",
        w.ride_window,
        &[
            (codes::WINDOW_HANN, Window::Hann),
            (codes::WINDOW_RECT, Window::Rect),
        ],
    )?;
    let statistic = code(
        "settings.ride.statistic",
        w.ride_statistic,
        &[
            (codes::STATISTIC_MAX, RideStatistic::Max),
            (codes::STATISTIC_MEAN, RideStatistic::Mean),
            (codes::STATISTIC_P95, RideStatistic::P95),
        ],
    )?;
    let air_spring = code(
        "vehicle.air_spring",
        w.air_spring,
        &[
            (
                codes::AIR_SPRING_CONSTANT_STIFFNESS,
                AirSpring::ConstantStiffness,
            ),
            (
                codes::AIR_SPRING_CONSTANT_FREQUENCY,
                AirSpring::ConstantFrequency,
            ),
        ],
    )?;
    Ok(SimulationCase {
        vehicle: VehicleParams {
            car_body_mass_t: w.car_body_mass_t,
            car_body_pitch_inertia_t_m2: w.car_body_pitch_inertia_t_m2,
            car_body_roll_inertia_t_m2: w.car_body_roll_inertia_t_m2,
            bogie_mass_t: w.bogie_mass_t,
            bogie_pitch_inertia_t_m2: w.bogie_pitch_inertia_t_m2,
            bogie_roll_inertia_t_m2: w.bogie_roll_inertia_t_m2,
            wheelset_mass_t: w.wheelset_mass_t,
            bogie_centre_distance_m: w.bogie_centre_distance_m,
            wheelbase_m: w.wheelbase_m,
            wheel_diameter_m: w.wheel_diameter_m,
            primary_lateral_semi_spacing_m: w.primary_lateral_semi_spacing_m,
            secondary_lateral_semi_spacing_m: w.secondary_lateral_semi_spacing_m,
            contact_semi_spacing_m: w.contact_semi_spacing_m,
            sensor_lateral_offset_m: w.sensor_lateral_offset_m,
            car_body_length_m: w.car_body_length_m,
            car_body_width_m: w.car_body_width_m,
            car_body_cg_height_m: w.car_body_cg_height_m,
            secondary_height_m: w.secondary_height_m,
            passenger_capacity: w.passenger_capacity,
            mass_per_passenger_kg: w.mass_per_passenger_kg,
            bending_frequency_hz: w.bending_frequency_hz,
            bending_damping_ratio: w.bending_damping_ratio,
            air_spring,
            anti_roll_bar_knm_per_rad: w.anti_roll_bar_knm_per_rad,
        },
        suspension: Suspension {
            kpz_kn_per_m: w.kpz_kn_per_m,
            cpz_kns_per_m: w.cpz_kns_per_m,
            ksz_kn_per_m: w.ksz_kn_per_m,
            csz_kns_per_m: w.csz_kns_per_m,
        },
        condition: RunCondition {
            speed_kmh: w.speed_kmh,
            load,
            radius_m,
        },
        settings: SimSettings {
            model,
            solver,
            track: TrackSettings {
                spectrum,
                min_wavelength_m: w.min_wavelength_m,
                max_wavelength_m: w.max_wavelength_m,
                section_length_m: w.section_length_m,
                quality: w.track_quality,
                seed: w.track_seed,
            },
            curve: CurveSettings {
                design_speed_kmh: w.design_speed_kmh,
                max_cant_mm: w.max_cant_mm,
                max_cant_rate_mm_per_s: w.max_cant_rate_mm_per_s,
                tangent_length_m: w.tangent_length_m,
                unbalanced_roll_moment,
            },
            ride: RideSettings {
                method,
                window,
                window_s: w.ride_window_s,
                overlap: w.ride_overlap,
                min_frequency_hz: w.ride_min_frequency_hz,
                max_frequency_hz: w.ride_max_frequency_hz,
                statistic,
            },
            sample_rate_hz: w.sample_rate_hz,
            time_step_s: w.time_step_s,
            warmup_s: w.warmup_s,
            record_s: w.record_s,
            wheel_load_max_frequency_hz: w.wheel_load_max_frequency_hz,
        },
    })
}

// The protocol's limits are the wire's room.
const _: () = assert!(
    protocol::MAX_EXTRA_OUTPUTS == MAX_EXTRA_OUTPUTS
        && protocol::MAX_OUTPUT_NAME_BYTES <= OUTPUT_NAME_CAPACITY
);

fn outputs_error(reason: String) -> SimError {
    SimError::Protocol { reason }
}

/// A run's outputs in their wire form. Fails (rather than cutting) when
/// they do not fit: more than [`MAX_EXTRA_OUTPUTS`] further outputs or a
/// name longer than the wire holds; [`protocol::parse_result`] refuses such
/// results first.
pub fn encode_outputs(outputs: &ModelOutputs) -> Result<RunOutputs, SimError> {
    if outputs.extra.len() > MAX_EXTRA_OUTPUTS {
        return Err(outputs_error(format!(
            "{} outputs beside `w`; the wire holds {MAX_EXTRA_OUTPUTS}",
            outputs.extra.len()
        )));
    }
    let mut wire = RunOutputs {
        w: outputs.w,
        extra_count: outputs.extra.len() as u32,
        ..RunOutputs::default()
    };
    for (k, (name, value)) in outputs.extra.iter().enumerate() {
        wire.extra_names[k] = StaticString::from_bytes(name.as_bytes()).map_err(|_| {
            outputs_error(format!(
                "output name `{name}` does not fit the wire ({OUTPUT_NAME_CAPACITY} ASCII bytes)"
            ))
        })?;
        wire.extra_values[k] = *value;
    }
    Ok(wire)
}

/// A run's outputs from their wire form; a count beyond the arrays (a
/// corrupt or foreign peer) is an error.
pub fn decode_outputs(wire: &RunOutputs) -> Result<ModelOutputs, SimError> {
    let count = wire.extra_count as usize;
    if count > MAX_EXTRA_OUTPUTS {
        return Err(outputs_error(format!(
            "{count} outputs on the wire; it holds {MAX_EXTRA_OUTPUTS}"
        )));
    }
    let extra = (0..count)
        .map(|k| {
            (
                String::from_utf8_lossy(wire.extra_names[k].as_bytes()).into_owned(),
                wire.extra_values[k],
            )
        })
        .collect();
    Ok(ModelOutputs { w: wire.w, extra })
}

/// The study's simulator in its wire form.
pub fn encode_simulator(simulator: &Simulator) -> Result<SimulatorWire, SimError> {
    let mut wire = SimulatorWire {
        kind: simulator_kind::BUILTIN,
        mode: simulator_mode::PERSISTENT,
        timeout_ms: 0,
        retries: 0,
        command_len: 0,
        command: [0; MAX_COMMAND_BYTES],
        protocol: job_protocol::V1,
        factors_len: 0,
        factors: [0; MAX_FACTOR_NAME_BYTES],
    };
    if let Simulator::External(spec) = simulator {
        let factors = serde_json::to_vec(&spec.factors).map_err(|e| SimError::Simulator {
            field: "factors",
            reason: e.to_string(),
        })?;
        if factors.len() > MAX_FACTOR_NAME_BYTES {
            return Err(SimError::Simulator {
                field: "factors",
                reason: format!(
                    "the factor names take {} bytes; at most {MAX_FACTOR_NAME_BYTES} are allowed",
                    factors.len()
                ),
            });
        }
        wire.protocol = match spec.protocol {
            JobProtocol::V1 => job_protocol::V1,
            JobProtocol::V2 => job_protocol::V2,
        };
        wire.factors_len = factors.len() as u32;
        wire.factors[..factors.len()].copy_from_slice(&factors);
        let command = serde_json::to_vec(&spec.command).map_err(|e| SimError::Simulator {
            field: "command",
            reason: e.to_string(),
        })?;
        if command.len() > MAX_COMMAND_BYTES {
            return Err(SimError::Simulator {
                field: "command",
                reason: format!(
                    "{} bytes long; at most {MAX_COMMAND_BYTES} are allowed",
                    command.len()
                ),
            });
        }
        wire.kind = simulator_kind::EXTERNAL;
        wire.mode = match spec.mode {
            ModelMode::PerJob => simulator_mode::PER_JOB,
            ModelMode::Persistent => simulator_mode::PERSISTENT,
        };
        wire.timeout_ms = u64::try_from(spec.timeout.as_millis()).unwrap_or(u64::MAX);
        wire.retries = spec.retries;
        wire.command_len = command.len() as u32;
        wire.command[..command.len()].copy_from_slice(&command);
    }
    Ok(wire)
}

/// The study's simulator from its wire form.
pub fn decode_simulator(wire: &SimulatorWire) -> Result<Simulator, SimError> {
    let kind = code(
        "simulator.kind",
        wire.kind,
        &[
            (simulator_kind::BUILTIN, SimulatorKind::Builtin),
            (simulator_kind::EXTERNAL, SimulatorKind::External),
        ],
    )?;
    if kind == SimulatorKind::Builtin {
        return Ok(Simulator::Builtin);
    }
    let mode = code(
        "simulator.mode",
        wire.mode,
        &[
            (simulator_mode::PER_JOB, ModelMode::PerJob),
            (simulator_mode::PERSISTENT, ModelMode::Persistent),
        ],
    )?;
    let bytes = wire
        .command
        .get(..wire.command_len as usize)
        .ok_or_else(|| {
            SimError::invalid(
                "simulator.command_len",
                f64::from(wire.command_len),
                "beyond the wire's room",
            )
        })?;
    let command: Vec<String> = serde_json::from_slice(bytes).map_err(|e| SimError::Simulator {
        field: "command",
        reason: format!("unreadable on the wire: {e}"),
    })?;
    let protocol = code(
        "simulator.protocol",
        wire.protocol,
        &[
            (job_protocol::V1, JobProtocol::V1),
            (job_protocol::V2, JobProtocol::V2),
        ],
    )?;
    let names = wire
        .factors
        .get(..wire.factors_len as usize)
        .ok_or_else(|| {
            SimError::invalid(
                "simulator.factors_len",
                f64::from(wire.factors_len),
                "beyond the wire's room",
            )
        })?;
    let factors: Vec<String> = serde_json::from_slice(names).map_err(|e| SimError::Simulator {
        field: "factors",
        reason: format!("unreadable on the wire: {e}"),
    })?;
    let simulator = SimulatorConfig {
        kind,
        command,
        mode,
        timeout_s: wire.timeout_ms as f64 / 1000.0,
        retries: wire.retries,
        protocol,
    }
    .check()?;
    Ok(match simulator {
        Simulator::External(spec) => Simulator::External(spec.with_factors(factors)),
        builtin => builtin,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn unusual_case() -> SimulationCase {
        let mut case = SimulationCase::default();
        // Every field away from its default, so a field dropped or swapped
        // on the way shows up.
        let v = &mut case.vehicle;
        let fields: [&mut f64; 22] = [
            &mut v.car_body_mass_t,
            &mut v.car_body_pitch_inertia_t_m2,
            &mut v.car_body_roll_inertia_t_m2,
            &mut v.bogie_mass_t,
            &mut v.bogie_pitch_inertia_t_m2,
            &mut v.bogie_roll_inertia_t_m2,
            &mut v.wheelset_mass_t,
            &mut v.bogie_centre_distance_m,
            &mut v.wheelbase_m,
            &mut v.wheel_diameter_m,
            &mut v.primary_lateral_semi_spacing_m,
            &mut v.secondary_lateral_semi_spacing_m,
            &mut v.contact_semi_spacing_m,
            &mut v.sensor_lateral_offset_m,
            &mut v.car_body_length_m,
            &mut v.car_body_width_m,
            &mut v.car_body_cg_height_m,
            &mut v.secondary_height_m,
            &mut v.mass_per_passenger_kg,
            &mut v.bending_frequency_hz,
            &mut v.bending_damping_ratio,
            &mut v.anti_roll_bar_knm_per_rad,
        ];
        for (i, f) in fields.into_iter().enumerate() {
            *f += 0.125 * (i as f64 + 1.0);
        }
        v.passenger_capacity = 77;
        v.air_spring = AirSpring::ConstantFrequency;
        case.suspension = Suspension {
            kpz_kn_per_m: 1111.0,
            cpz_kns_per_m: 22.5,
            ksz_kn_per_m: 166.0,
            csz_kns_per_m: 41.0,
        };
        case.condition = RunCondition {
            speed_kmh: 260.0,
            load: Load::Full,
            radius_m: Some(8000.0),
        };
        let s = &mut case.settings;
        s.model = ModelKind::Flexible;
        s.solver = SolverKind::Freq;
        s.track = TrackSettings {
            spectrum: Spectrum::GermanLow,
            min_wavelength_m: 1.5,
            max_wavelength_m: 70.0,
            section_length_m: 1234.0,
            seed: 987_654_321_012,
            quality: 1.25,
        };
        s.curve = CurveSettings {
            design_speed_kmh: 310.0,
            max_cant_mm: 150.0,
            max_cant_rate_mm_per_s: 30.0,
            tangent_length_m: 150.0,
            unbalanced_roll_moment: !CurveSettings::default().unbalanced_roll_moment,
        };
        s.ride = RideSettings {
            method: RideMethod::Filter,
            window: Window::Rect,
            window_s: 4.0,
            overlap: 0.25,
            min_frequency_hz: 0.6,
            max_frequency_hz: 35.0,
            statistic: RideStatistic::P95,
        };
        s.sample_rate_hz = 256.0;
        s.time_step_s = 0.0005;
        s.warmup_s = 7.0;
        s.record_s = 13.5;
        s.wheel_load_max_frequency_hz = 25.0;
        case
    }

    #[test]
    fn case_round_trips_through_the_wire() {
        for case in [SimulationCase::default(), unusual_case()] {
            let back = decode_case(&encode_case(&case)).expect("decodes");
            assert_eq!(back, case);
        }
        let mut straight = unusual_case();
        straight.condition.radius_m = None;
        assert_eq!(
            decode_case(&encode_case(&straight)).expect("decodes"),
            straight
        );
    }

    #[test]
    fn outputs_round_trip_and_overflow_is_an_error() {
        let figures = railopt_simulator::SimulationCase::default()
            .check()
            .expect("default case")
            .run()
            .expect("runs")
            .figures;
        let outputs = ModelOutputs::from(figures);
        assert_eq!(outputs.extra.len(), 11);
        for limit in [
            "secondary_travel_max_mm",
            "primary_travel_max_mm",
            "wheel_unloading_max",
        ] {
            assert!(outputs.get(limit).is_some_and(|x| x > 0.0), "{limit}");
        }
        let back = decode_outputs(&encode_outputs(&outputs).expect("fits")).expect("decodes");
        assert_eq!(back, outputs);
        let mut many = outputs.clone();
        for k in 0..MAX_EXTRA_OUTPUTS {
            many.extra.insert(format!("x{k}"), 1.0);
        }
        assert!(encode_outputs(&many).is_err());
        let mut long = outputs;
        long.extra.insert("n".repeat(OUTPUT_NAME_CAPACITY + 1), 1.0);
        assert!(encode_outputs(&long).is_err());
        let corrupt = RunOutputs {
            extra_count: MAX_EXTRA_OUTPUTS as u32 + 1,
            ..RunOutputs::default()
        };
        assert!(decode_outputs(&corrupt).is_err());
    }

    #[test]
    fn the_simulator_round_trips_through_the_wire() {
        let external = SimulatorConfig {
            kind: SimulatorKind::External,
            command: vec!["/opt/models/run model".into(), "--fast".into(), "é".into()],
            mode: ModelMode::PerJob,
            timeout_s: 12.5,
            retries: 3,
            protocol: JobProtocol::V2,
        }
        .check()
        .expect("valid");
        let Simulator::External(spec) = external else {
            panic!("an external model")
        };
        let external = Simulator::External(spec.with_factors(vec![
            "kpx_kn_per_m".into(),
            "conicity".into(),
            "load".into(),
        ]));
        for simulator in [Simulator::Builtin, external] {
            let back = decode_simulator(&encode_simulator(&simulator).expect("fits"));
            assert_eq!(back.expect("decodes"), simulator);
        }
        let mut wire = encode_simulator(&Simulator::Builtin).expect("fits");
        wire.kind = 9;
        assert!(decode_simulator(&wire).is_err());
    }

    #[test]
    fn a_jobs_factor_values_round_trip_and_too_many_are_refused() {
        let values: Vec<f64> = (0..MAX_FACTOR_VALUES)
            .map(|k| k as f64 * 0.5 + 0.125)
            .collect();
        let wire = encode_job_case(&SimulationCase::default(), &values).expect("fits");
        assert_eq!(decode_factors(&wire).expect("decodes"), values);
        assert_eq!(
            decode_case(&wire).expect("decodes"),
            SimulationCase::default()
        );
        let over = vec![1.0; MAX_FACTOR_VALUES + 1];
        assert!(encode_job_case(&SimulationCase::default(), &over).is_err());
        let mut corrupt = wire;
        corrupt.factor_count = MAX_FACTOR_VALUES as u32 + 1;
        assert!(decode_factors(&corrupt).is_err());
        assert!(
            decode_factors(&encode_case(&SimulationCase::default()))
                .expect("none")
                .is_empty()
        );
    }

    #[test]
    fn unknown_codes_are_rejected_not_guessed() {
        let mut wire = encode_case(&SimulationCase::default());
        wire.load = 7;
        assert!(matches!(
            decode_case(&wire),
            Err(SimError::InvalidParameter { ref field, .. }) if field == "condition.load"
        ));
        let mut wire = encode_case(&SimulationCase::default());
        wire.has_radius = 2;
        assert!(decode_case(&wire).is_err());
    }
}

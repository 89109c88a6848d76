//! Studies of factors of their own, named in `[factors]`: what the plan
//! makes of them, and every refusal of a config that names them wrongly.

use railopt_simulator::Load;
use railopt_simulator::parameters;
use railopt_study::factors::{MAX_CONTROL_FACTORS, MAX_NOISE_FACTORS};
use railopt_study::study::{Stage, StudyConfig, StudyError, StudyPlan};

/// A built-in study of five control and four noise factors on straight
/// track: the suspension and the anti-roll bar against speed, load, the
/// car body's mass and the track's quality.
const VEHICLE_NOISE: &str = r#"
[factors]
control = ["kpz_kn_per_m", "cpz_kns_per_m", "ksz_kn_per_m", "csz_kns_per_m", "anti_roll_bar_knm_per_rad"]
noise = ["speed_kmh", "load", "car_body_mass_t", "track_quality"]

[settings]
solver = "freq"

[training]
array = "auto"
holdout_runs = 6
[training.levels]
kpz_kn_per_m = [800.0, 1000.0, 1200.0]
cpz_kns_per_m = [20.0, 25.0, 30.0]
ksz_kn_per_m = [123.2, 154.0, 184.8]
csz_kns_per_m = [32.0, 40.0, 48.0]
anti_roll_bar_knm_per_rad = [2000.0, 2500.0, 3000.0]
speed_kmh = [200.0, 250.0, 300.0]
load = ["no", "half", "full"]
car_body_mass_t = [30.0, 32.5, 35.0]
track_quality = [0.5, 1.0, 2.0]

[robust]
inner_array = "auto"
outer_array = "auto"
[robust.levels]
kpz_kn_per_m = [700.0, 1000.0, 1300.0]
cpz_kns_per_m = [17.5, 25.0, 32.5]
ksz_kn_per_m = [107.8, 154.0, 200.2]
csz_kns_per_m = [28.0, 40.0, 52.0]
anti_roll_bar_knm_per_rad = [1500.0, 2500.0, 3500.0]
speed_kmh = [200.0, 250.0, 300.0]
load = ["no", "half", "full"]
car_body_mass_t = [30.0, 32.5, 35.0]
track_quality = [0.5, 1.0, 2.0]

[validation]
extra_conditions = 5

[montecarlo]
runs = 40
"#;

fn plan_of(text: &str) -> Result<StudyPlan, StudyError> {
    StudyConfig::from_toml(text).and_then(|config| config.check())
}

fn refused(text: &str) -> String {
    match plan_of(text) {
        Ok(_) => panic!("the config was accepted:\n{text}"),
        Err(error) => error.to_string(),
    }
}

/// Asserts that `text` is refused with an error holding every one of
/// `words` (the field first).
fn refuses(text: &str, words: &[&str]) {
    let error = refused(text);
    for word in words {
        assert!(error.contains(word), "`{error}` lacks `{word}`");
    }
}

/// `VEHICLE_NOISE` with `from` replaced by `to` (which must occur).
fn edited(from: &str, to: &str) -> String {
    assert!(VEHICLE_NOISE.contains(from), "{from}");
    VEHICLE_NOISE.replacen(from, to, 1)
}

#[test]
fn every_job_carries_its_factors_into_its_case() {
    let plan = plan_of(VEHICLE_NOISE).expect("a valid study");
    let names: Vec<&str> = plan
        .factors()
        .all()
        .iter()
        .map(|f| f.name.as_str())
        .collect();
    assert_eq!(plan.factors().control().len(), 5);
    assert_eq!(plan.factors().noise().len(), 4);
    let mut jobs = plan.phase_one();
    let decision = railopt_study::study::Decision {
        candidates: vec![railopt_study::study::Candidate {
            name: "run-1".into(),
            control: plan.inner_control(0),
        }],
    };
    jobs.extend(plan.phase_two(&decision).expect("plans").jobs(&plan));
    for job in &jobs {
        assert_eq!(job.point.len(), 9);
        for (name, &value) in names.iter().zip(&job.point) {
            let read = parameters::parameter(name)
                .expect("built-in")
                .get(&job.case);
            assert_eq!(read.to_bits(), value.to_bits(), "job {} {name}", job.id);
        }
        // Straight track: no radius is a factor and [condition] sets none.
        assert_eq!(job.case.condition.radius_m, None);
        job.case.check().expect("every planned case is valid");
    }
    // The training design puts the levels in: each level of each factor
    // appears in some training run.
    let training: Vec<_> = jobs
        .iter()
        .filter(|job| matches!(job.stage, Stage::Training { .. }))
        .collect();
    assert!(
        training
            .iter()
            .any(|job| job.case.vehicle.car_body_mass_t == 35.0)
    );
    assert!(
        training
            .iter()
            .any(|job| job.case.settings.track.quality == 0.5)
    );
    assert!(
        training
            .iter()
            .any(|job| job.case.vehicle.anti_roll_bar_knm_per_rad == 3000.0)
    );
    assert_eq!(plan.fit_task().names[4], "anti_roll_bar");
    assert_eq!(plan.fit_task().bounds.len(), 9);
}

#[test]
fn sections_left_out_are_derived_from_the_factors() {
    let plan = plan_of(VEHICLE_NOISE).expect("a valid study");
    let robust = plan.robust_box();
    let noise_box = &robust[5..];
    // One sweep per noise factor around the middle of its robust levels:
    // seven values across a numeric range, a load over its levels.
    let variables: Vec<&str> = plan.sweeps().iter().map(|s| s.variable.as_str()).collect();
    assert_eq!(
        variables,
        ["speed", "load", "car_body_mass", "track_quality"]
    );
    assert_eq!(plan.sweep_base(), [250.0, 0.5, 32.5, 1.25]);
    for (sweep, (lo, hi)) in plan.sweeps().iter().zip(noise_box) {
        if sweep.variable.as_str() == "load" {
            assert_eq!(sweep.values, [0.0, 0.5, 1.0]);
        } else {
            assert_eq!(sweep.values.len(), 7);
            assert_eq!((sweep.values[0], sweep.values[6]), (*lo, *hi));
        }
    }
    // The extra validation conditions and the Monte Carlo samples fill the
    // noise box, every factor drawn.
    for noise in plan
        .extra_conditions()
        .iter()
        .chain(plan.montecarlo_samples().iter().map(|s| &s.noise))
    {
        assert_eq!(noise.len(), 4);
        for (value, (lo, hi)) in noise.iter().zip(noise_box) {
            assert!(lo <= value && value <= hi, "{value} outside {lo}..{hi}");
        }
        assert!(
            [0.0, 0.5, 1.0].contains(&noise[1]),
            "a load the simulator knows"
        );
    }
    let masses: Vec<f64> = plan
        .montecarlo_samples()
        .iter()
        .map(|s| s.noise[2])
        .collect();
    assert!(masses.iter().any(|&m| m != masses[0]), "the mass is drawn");
}

#[test]
fn the_paper_factors_written_out_plan_the_default_study() {
    let written = "[factors]\ncontrol = [\"kpz_kn_per_m\", \"cpz_kns_per_m\", \"ksz_kn_per_m\", \"csz_kns_per_m\"]\nnoise = [\"speed_kmh\", \"load\", \"radius_m\"]\n";
    let plan = plan_of(written).expect("valid");
    let default = plan_of("").expect("valid");
    assert_eq!(plan.phase_one(), default.phase_one());
    assert_eq!(plan.montecarlo_samples(), default.montecarlo_samples());
    // Another order of the same noise factors is the same study in another
    // order: the same cases, points permuted.
    let reordered = plan_of(&written.replace(
        "[\"speed_kmh\", \"load\", \"radius_m\"]",
        "[\"radius_m\", \"speed_kmh\", \"load\"]",
    ))
    .expect("valid");
    let cases = |plan: &StudyPlan| -> Vec<_> {
        plan.phase_one()
            .into_iter()
            .filter(|job| matches!(job.stage, Stage::Truth { .. } | Stage::Validation { .. }))
            .map(|job| job.case)
            .collect()
    };
    assert_eq!(cases(&reordered), cases(&default));
}

#[test]
fn a_factor_the_built_in_model_lacks_is_refused_with_the_names_it_has() {
    let mut words = vec!["factors.noise", "conicity"];
    words.extend(parameters::names());
    refuses(&edited("\"track_quality\"]", "\"conicity\"]"), &words);
    // Every [vehicle] number is a name it has.
    for name in [
        "car_body_mass_t",
        "bending_frequency_hz",
        "anti_roll_bar_knm_per_rad",
        "passenger_capacity",
    ] {
        assert!(parameters::find(name).is_some(), "{name}");
    }
}

#[test]
fn a_factor_in_both_roles_is_refused() {
    refuses(
        &edited(
            "noise = [\"speed_kmh\",",
            "noise = [\"anti_roll_bar_knm_per_rad\", \"speed_kmh\",",
        ),
        &["factors.noise", "one role"],
    );
}

#[test]
fn a_factor_without_levels_is_refused_naming_the_list() {
    refuses(
        &edited("track_quality = [0.5, 1.0, 2.0]\n\n[robust]", "\n[robust]"),
        &["training.levels.track_quality"],
    );
    // The robust list, the last of the two.
    let line = "car_body_mass_t = [30.0, 32.5, 35.0]\n";
    let at = VEHICLE_NOISE.rfind(line).expect("the robust list");
    let without = format!(
        "{}{}",
        &VEHICLE_NOISE[..at],
        &VEHICLE_NOISE[at + line.len()..]
    );
    refuses(&without, &["robust.levels.car_body_mass_t"]);
}

#[test]
fn levels_of_a_name_that_is_no_factor_are_refused() {
    refuses(
        &edited(
            "[training.levels]\n",
            "[training.levels]\nradius_m = [6000.0, 8000.0]\n",
        ),
        &["training.levels.radius_m", "not a factor"],
    );
}

#[test]
fn a_level_list_of_the_wrong_length_for_its_array_is_refused() {
    refuses(
        &edited("array = \"auto\"", "array = \"L27\"").replacen(
            "track_quality = [0.5, 1.0, 2.0]",
            "track_quality = [0.5, 1.0, 2.0, 4.0]",
            1,
        ),
        &["training.array", "L27"],
    );
}

#[test]
fn a_level_the_model_cannot_take_is_refused_before_any_run() {
    refuses(
        &edited(
            "car_body_mass_t = [30.0, 32.5, 35.0]",
            "car_body_mass_t = [30.0, 0.0, 35.0]",
        ),
        &["training.levels.car_body_mass_t", "level 0"],
    );
    refuses(
        &edited(
            "load = [\"no\", \"half\", \"full\"]",
            "load = [0.0, 0.5, 1.0]",
        ),
        &["training.levels.load"],
    );
}

#[test]
fn an_initial_value_for_no_control_factor_is_refused() {
    refuses(
        &format!("{VEHICLE_NOISE}\n[initial]\nbogie_mass_t = 2.5\n"),
        &["initial.bogie_mass_t"],
    );
    // A control factor left out of [initial] starts from the vehicle's value.
    let plan = plan_of(VEHICLE_NOISE).expect("valid");
    assert_eq!(
        plan.initial_control()[4],
        plan.config.vehicle.anti_roll_bar_knm_per_rad
    );
}

#[test]
fn the_paper_sweep_and_monte_carlo_fields_are_refused_for_other_noise_factors() {
    refuses(
        &format!("{VEHICLE_NOISE}\n[sweeps]\nspeed_kmh = [200.0, 300.0]\n"),
        &["sweeps", "sweeps.levels"],
    );
    refuses(
        &VEHICLE_NOISE.replace(
            "[montecarlo]\nruns = 40",
            "[montecarlo]\nruns = 40\nradius_m = { min = 6000.0, max = 7000.0 }",
        ),
        &["montecarlo", "montecarlo.noise"],
    );
    refuses(
        &format!("{VEHICLE_NOISE}\n[sweeps.levels]\nradius_m = [6000.0]\n"),
        &["sweeps.levels.radius_m"],
    );
    refuses(
        &VEHICLE_NOISE.replace(
            "[montecarlo]\nruns = 40",
            "[montecarlo]\nruns = 40\nnoise = { load = { min = 0.0, max = 1.0 } }",
        ),
        &["montecarlo.noise.load"],
    );
}

#[test]
fn the_general_sweep_and_monte_carlo_forms_are_taken_as_written() {
    let plan = plan_of(&format!(
        "{}\n[sweeps]\nbase = {{ speed_kmh = 280.0, load = \"full\" }}\n[sweeps.levels]\ntrack_quality = [0.5, 1.0, 4.0]\n",
        VEHICLE_NOISE.replace(
            "[montecarlo]\nruns = 40",
            "[montecarlo]\nruns = 40\nnoise = { car_body_mass_t = { values = [31.0, 34.0], weights = [1.0, 1.0] }, load = { no = 0.0, half = 0.0, full = 1.0 } }",
        )
    ))
    .expect("valid");
    assert_eq!(plan.sweeps().len(), 1);
    assert_eq!(plan.sweeps()[0].values, [0.5, 1.0, 4.0]);
    assert_eq!(plan.sweep_base(), [280.0, 1.0, 32.5, 1.25]);
    for sample in plan.montecarlo_samples() {
        assert!([31.0, 34.0].contains(&sample.noise[2]));
        assert_eq!(sample.noise[1], Load::Full.fraction());
    }
}

#[test]
fn outer_columns_follow_the_noise_order_or_the_config() {
    let plan = plan_of(VEHICLE_NOISE).expect("valid");
    let outer = plan.crossed_design().outer.factors();
    let names: Vec<&str> = outer.iter().map(|f| f.name.as_str()).collect();
    assert_eq!(names, ["speed", "load", "car_body_mass", "track_quality"]);
    let plan = plan_of(&edited(
        "outer_array = \"auto\"",
        "outer_array = \"auto\"\nouter_columns = [\"track_quality\", \"load\", \"speed_kmh\", \"car_body_mass_t\"]",
    ))
    .expect("valid");
    let outer = plan.crossed_design().outer.factors();
    assert_eq!(outer[0].name, "track_quality");
    // Whatever the columns, a condition's values are in noise order.
    for noise in plan.outer_conditions() {
        assert!([0.5, 1.0, 2.0].contains(&noise[3]), "{noise:?}");
    }
    refuses(
        &edited(
            "outer_array = \"auto\"",
            "outer_array = \"auto\"\nouter_columns = [\"track_quality\", \"load\"]",
        ),
        &["robust.outer_columns"],
    );
}

#[test]
fn a_study_holds_twelve_control_and_eight_noise_factors() {
    // Two levels each, every one a parameter of the built-in model.
    const { assert!(MAX_CONTROL_FACTORS >= 12 && MAX_NOISE_FACTORS >= 8) };
    let vehicle: Vec<&str> = parameters::names()
        .filter(|name| !["load", "radius_m", "passenger_capacity"].contains(name))
        .collect();
    let control: Vec<&str> = vehicle[..12].to_vec();
    let noise: Vec<&str> = vehicle[12..20].to_vec();
    let mut text = format!(
        "[factors]\ncontrol = {control:?}\nnoise = {noise:?}\n[settings]\nsolver = \"freq\"\n[training]\narray = \"auto\"\nholdout_runs = 0\n[robust]\ninner_array = \"auto\"\nouter_array = \"auto\"\ntruth_check = false\n[montecarlo]\nenabled = false\n[validation]\nextra_conditions = 0\n[continuous]\nenabled = false\n"
    );
    let probe = railopt_simulator::SimulationCase::default();
    for section in ["training.levels", "robust.levels"] {
        text.push_str(&format!("[{section}]\n"));
        for name in control.iter().chain(&noise) {
            let value = parameters::parameter(name).expect("known").get(&probe);
            text.push_str(&format!("{name} = [{}, {}]\n", value * 0.95, value * 1.05));
        }
    }
    let plan = plan_of(&text).expect("twelve control and eight noise factors");
    assert_eq!(plan.factors().len(), 20);
    assert!(plan.phase_one().iter().all(|job| job.point.len() == 20));
}

#[test]
fn w_of_runs_that_differ_only_in_track_quality_scales_as_its_power_three_tenths() {
    // The study's own track-quality sweep: every point of it is the base
    // condition with another quality, so W goes as q^0.3 on the linear
    // model (straight track), whatever the car-body mass and load.
    let plan = plan_of(VEHICLE_NOISE).expect("valid");
    let sweep: Vec<_> = plan
        .phase_one()
        .into_iter()
        .filter(|job| {
            matches!(job.stage, Stage::Sweep { variable, .. } if variable.as_str() == "track_quality")
        })
        .collect();
    assert_eq!(sweep.len(), 7);
    let w_and_q: Vec<(f64, f64)> = sweep
        .iter()
        .map(|job| {
            let run = job.case.check().expect("valid").run().expect("runs");
            (run.figures.w, job.case.settings.track.quality)
        })
        .collect();
    let (w0, q0) = w_and_q[0];
    for &(w, q) in &w_and_q[1..] {
        let expected = w0 * (q / q0).powf(0.3);
        assert!(
            ((w - expected) / expected).abs() < 1e-12,
            "q {q}: W {w} against {expected}"
        );
    }
    // And nothing else differs between those runs.
    for job in &sweep[1..] {
        let mut other = job.case.clone();
        other.settings.track.quality = sweep[0].case.settings.track.quality;
        assert_eq!(other, sweep[0].case);
    }
}

#[test]
fn a_hypercube_trains_the_surrogate_where_an_array_would_grow_large() {
    let plan = plan_of(&edited("array = \"auto\"", "design = \"lhs\"\nruns = 40")).expect("valid");
    assert_eq!(plan.training_points().len(), 40);
    assert!(plan.training_design().is_none());
    assert_eq!(plan.training_design_name(), "maximin Latin hypercube");
    let bounds = plan.training_box();
    let training: Vec<_> = plan
        .phase_one()
        .into_iter()
        .filter(|job| matches!(job.stage, Stage::Training { .. }))
        .collect();
    assert_eq!(training.len(), 40);
    for job in &training {
        for (value, (lo, hi)) in job.point.iter().zip(&bounds) {
            assert!(lo <= value && value <= hi, "{value} outside {lo}..{hi}");
        }
        assert!(
            [0.0, 0.5, 1.0].contains(&job.point[6]),
            "a load the simulator knows"
        );
    }
    // A Latin hypercube: each factor's 40 values fall one in each of 40
    // equal slices of its range (the load, snapped, aside).
    for k in [0, 4, 7, 8] {
        let (lo, hi) = bounds[k];
        let mut slices: Vec<usize> = training
            .iter()
            .map(|job| (((job.point[k] - lo) / (hi - lo) * 40.0) as usize).min(39))
            .collect();
        slices.sort_unstable();
        assert_eq!(slices, (0..40).collect::<Vec<_>>(), "factor {k}");
    }
    refuses(
        &edited("array = \"auto\"", "design = \"lhs\"\nruns = 10"),
        &["training.runs", "at least 11"],
    );
}

/// An external model of factors of its own: two control and two noise
/// factors, two levels each.
fn own_model(protocol: &str) -> String {
    format!(
        r#"
[factors]
control = ["kpx_kn_per_m", "yaw_damper_kns_per_m"]
noise = ["conicity", "speed_kmh"]
[simulator]
kind = "external"
command = ["model"]
protocol = "{protocol}"
[initial]
kpx_kn_per_m = 10000.0
yaw_damper_kns_per_m = 250.0
[training]
array = "auto"
holdout_runs = 0
[training.levels]
kpx_kn_per_m = [8000.0, 12000.0]
yaw_damper_kns_per_m = [200.0, 300.0]
conicity = [0.1, 0.3]
speed_kmh = [250.0, 350.0]
[robust]
inner_array = "auto"
outer_array = "auto"
[robust.levels]
kpx_kn_per_m = [8000.0, 12000.0]
yaw_damper_kns_per_m = [200.0, 300.0]
conicity = [0.1, 0.3]
speed_kmh = [250.0, 350.0]
[validation]
extra_conditions = 0
[montecarlo]
enabled = false
[continuous]
enabled = false
"#
    )
}

#[test]
fn a_model_of_its_own_factors_needs_the_second_protocol() {
    refuses(
        &own_model("railopt-job/1"),
        &["factors.control", "kpx_kn_per_m", "railopt-job/2"],
    );
    let plan = plan_of(&own_model("railopt-job/2")).expect("valid");
    let railopt_simulator::Simulator::External(spec) = &plan.simulator else {
        panic!("an external model")
    };
    assert_eq!(
        spec.factors,
        [
            "kpx_kn_per_m",
            "yaw_damper_kns_per_m",
            "conicity",
            "speed_kmh"
        ]
    );
    // The speed is a parameter of the built-in case too; the model's own
    // factors travel in the job's point alone.
    for job in plan.phase_one() {
        assert_eq!(job.case.condition.speed_kmh, job.point[3]);
        assert_eq!(
            job.case.suspension,
            railopt_simulator::Suspension::default()
        );
    }
    let sweeps: Vec<&str> = plan.sweeps().iter().map(|s| s.variable.as_str()).collect();
    assert_eq!(sweeps, ["conicity", "speed"]);
    // Without an initial value a model's own control factor has none.
    refuses(
        &own_model("railopt-job/2").replace("yaw_damper_kns_per_m = 250.0\n", ""),
        &["initial.yaw_damper_kns_per_m"],
    );
}

//! One run of the default section (2000 m, German high, 1–200 m, 200 Hz
//! record) at 300 km/h with each solver and model on straight track, and
//! the time-domain and hybrid runs in a curve of 7000 m radius (the default
//! tangent, transition and cant rules, with the roll moment), as the
//! study's curved conditions run; then the Monte Carlo stage's mixed runs
//! with each of the two solvers a study can use, and the frequency-domain
//! run of a Monte Carlo job served one after the other: a new track seed
//! each time, the case checked and run with its limits (what `railopt
//! simulate --job -` does per job, less the JSON).
//! Targets: frequency domain ≤ 0.8 ms, time domain (rigid) ≤ 3 ms, the
//! served frequency-domain job with a track of its own ≤ 1.5 ms per run.

use std::hint::black_box;

use criterion::{Criterion, criterion_group, criterion_main};
use railopt_simulator::{ModelKind, SimulationCase, SolverKind};

fn bench(c: &mut Criterion) {
    for (name, solver, model, radius_m) in [
        ("freq_rigid", SolverKind::Freq, ModelKind::Rigid, None),
        ("time_rigid", SolverKind::Time, ModelKind::Rigid, None),
        ("freq_flexible", SolverKind::Freq, ModelKind::Flexible, None),
        ("time_flexible", SolverKind::Time, ModelKind::Flexible, None),
        (
            "curve_time_rigid",
            SolverKind::Time,
            ModelKind::Rigid,
            Some(7000.0),
        ),
        (
            "curve_time_flexible",
            SolverKind::Time,
            ModelKind::Flexible,
            Some(7000.0),
        ),
        (
            "curve_hybrid_rigid",
            SolverKind::Hybrid,
            ModelKind::Rigid,
            Some(7000.0),
        ),
    ] {
        let mut case = SimulationCase::default();
        case.condition.speed_kmh = 300.0;
        case.condition.radius_m = radius_m;
        case.settings.solver = solver;
        case.settings.model = model;
        let Ok(checked) = case.check() else {
            panic!("the default case must be valid");
        };
        c.bench_function(name, |b| b.iter(|| black_box(checked.run())));
    }
    // The Monte Carlo stage's runs: every one at another speed (so another
    // record length), radius and track realisation, with its limit outputs.
    for (name, solver) in [
        ("montecarlo_time_rigid", SolverKind::Time),
        ("montecarlo_hybrid_rigid", SolverKind::Hybrid),
    ] {
        let mixed: Vec<_> = (0..MIXED_CASES)
            .map(|i| {
                let share = (i as f64 * 0.618_034).fract();
                let mut case = SimulationCase::default();
                case.condition.speed_kmh = 180.0 + 120.0 * share;
                case.condition.radius_m = Some(6000.0 + 3000.0 * (1.0 - share));
                case.settings.track.seed = 1000 + i as u64;
                case.settings.solver = solver;
                let Ok(checked) = case.check() else {
                    panic!("the mixed cases must be valid");
                };
                checked
            })
            .collect();
        let mut next = 0;
        c.bench_function(name, |b| {
            b.iter(|| {
                next = (next + 1) % mixed.len();
                black_box(mixed[next].run_with_limits())
            })
        });
    }
}

/// A served job: every run on a new track (its own seed), checked and run
/// with its limits, straight track in the frequency domain.
fn bench_new_track(c: &mut Criterion) {
    let mut seed = 1000;
    c.bench_function("freq_rigid_new_track", |b| {
        b.iter(|| {
            seed += 1;
            let mut case = SimulationCase::default();
            case.condition.speed_kmh = 300.0;
            case.settings.solver = SolverKind::Freq;
            case.settings.track.seed = seed;
            let Ok(checked) = case.check() else {
                panic!("the default case must be valid");
            };
            black_box(checked.run_with_limits())
        })
    });
}

/// Cases the Monte Carlo bench cycles through; more than a thread's FFT
/// plan cache holds, as a study's continuously sampled speeds do.
const MIXED_CASES: usize = 64;

criterion_group!(benches, bench, bench_new_track);
criterion_main!(benches);

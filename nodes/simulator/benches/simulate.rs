//! One straight-track run of the default section (2000 m, German high,
//! 1–80 m, 200 Hz record) at 300 km/h with each solver and model.
//! Targets: frequency domain ≤ 0.8 ms, time domain (rigid) ≤ 3 ms per run.

use std::hint::black_box;

use criterion::{Criterion, criterion_group, criterion_main};
use railopt_simulator::{ModelKind, SimulationCase, SolverKind};

fn bench(c: &mut Criterion) {
    for (name, solver, model) in [
        ("freq_rigid", SolverKind::Freq, ModelKind::Rigid),
        ("time_rigid", SolverKind::Time, ModelKind::Rigid),
        ("freq_flexible", SolverKind::Freq, ModelKind::Flexible),
        ("time_flexible", SolverKind::Time, ModelKind::Flexible),
    ] {
        let mut case = SimulationCase::default();
        case.condition.speed_kmh = 300.0;
        case.settings.solver = solver;
        case.settings.model = model;
        let Ok(checked) = case.check() else {
            panic!("the default case must be valid");
        };
        c.bench_function(name, |b| b.iter(|| black_box(checked.run())));
    }
}

criterion_group!(benches, bench);
criterion_main!(benches);

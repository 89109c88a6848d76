//! Vehicle model and solvers against closed forms and invariants.

use nalgebra::DMatrix;
use num_complex::Complex64;
use railopt_simulator::solver::{Discretised, HarmonicSolver, harmonic_response, subsystems};
use railopt_simulator::vehicle::{self, BODY_ROLL, CheckedVehicle, FRONT_BOGIE, Model, REAR_BOGIE};
use railopt_simulator::*;

fn default_vehicle(load: Load) -> CheckedVehicle {
    CheckedVehicle::new(&VehicleParams::default(), &Suspension::default(), load).expect("valid")
}

#[test]
fn one_dof_harmonic_solve_matches_closed_form() {
    let (m, c, k): (f64, f64, f64) = (1200.0, 900.0, 4.0e5);
    let mm = DMatrix::from_element(1, 1, m);
    let cc = DMatrix::from_element(1, 1, c);
    let kk = DMatrix::from_element(1, 1, k);
    let mut work = Vec::new();
    for omega in [0.5, 5.0, (k / m).sqrt(), 60.0] {
        let mut x = vec![Complex64::new(1.0, 0.0)];
        harmonic_response(&mm, &cc, &kk, omega, &mut x, &mut work).expect("regular");
        let exact = 1.0 / Complex64::new(k - m * omega * omega, c * omega);
        assert!((x[0] - exact).norm() < 1e-12 * exact.norm());
    }
}

#[test]
fn one_dof_time_stepping_matches_free_decay_and_steady_state() {
    let (m, c, k) = (2.0, 0.8, 200.0);
    let mm = DMatrix::from_element(1, 1, m);
    let cc = DMatrix::from_element(1, 1, c);
    let kk = DMatrix::from_element(1, 1, k);
    let dt = 0.002;
    let disc = Discretised::new([&mm, &cc, &kk], &[0], dt, 7).expect("discretised");
    // Free decay from x0 = 1: exact discretisation, so round-off only, in
    // single steps and in blocks alike.
    let wn = (k / m).sqrt();
    let zeta = c / (2.0 * (k * m).sqrt());
    let wd = wn * (1.0 - zeta * zeta).sqrt();
    let zeros = [0.0; 7];
    let mut run = disc.start(&[1.0, 0.0], &[0.0]);
    let mut step = 0;
    while step < 2000 {
        let len = if step < 1000 { 1 } else { 7.min(2000 - step) };
        disc.advance(&mut run, len, &zeros[..len]);
        step += len;
        let x = disc.state(&run, &[0.0]);
        let t = step as f64 * dt;
        let exact = (-zeta * wn * t).exp() * ((wd * t).cos() + zeta * wn / wd * (wd * t).sin());
        assert!((x[0] - exact).abs() < 1e-9, "t = {t}: {} vs {exact}", x[0]);
    }
    // Harmonic force: after the transient the amplitude is |F/(k − mω² + icω)|.
    let omega = 7.0;
    let mut run = disc.start(&[0.0, 0.0], &[0.0]);
    let mut peak: f64 = 0.0;
    let steps = 40_000;
    let force = |step: usize| (omega * step as f64 * dt).sin();
    for step in 0..steps {
        disc.advance(&mut run, 1, &[force(step)]);
        if step > steps / 2 {
            peak = peak.max(disc.state(&run, &[force(step + 1)])[0].abs());
        }
    }
    let exact = 1.0 / Complex64::new(k - m * omega * omega, c * omega).norm();
    assert!((peak - exact).abs() < 1e-3 * exact, "{peak} vs {exact}");
}

#[test]
fn natural_frequencies_match_the_reference_estimates() {
    let f = Model::new(&default_vehicle(Load::No), ModelKind::Rigid).natural_frequencies_hz();
    // Reference: body bounce 0.67, pitch 0.86, bogie bounce 6.5, bogie pitch 10.6 Hz.
    for target in [0.67, 0.86, 6.5, 10.6] {
        let nearest = f
            .iter()
            .map(|x| (x - target).abs())
            .fold(f64::INFINITY, f64::min);
        assert!(nearest < 0.02 * target, "{target} Hz not found in {f:?}");
    }
}

/// Local maxima of |FRF| with their frequencies.
fn peaks(freqs: &[f64], values: &[f64]) -> Vec<f64> {
    (1..values.len() - 1)
        .filter(|&i| values[i] > values[i - 1] && values[i] > values[i + 1])
        .map(|i| freqs[i])
        .collect()
}

#[test]
fn frf_peaks_sit_at_undamped_natural_frequencies() {
    for model in [ModelKind::Rigid, ModelKind::Flexible] {
        // Light damping: the peaks then lie within ζ² of the natural frequencies.
        let suspension = Suspension {
            cpz_kns_per_m: 0.25,
            csz_kns_per_m: 0.4,
            ..Suspension::default()
        };
        let vehicle = VehicleParams {
            bending_damping_ratio: 0.002,
            ..VehicleParams::default()
        };
        let modes = railopt_simulator::modes::vehicle_modes(&vehicle, &suspension, Load::No, model)
            .expect("modes");
        let natural_of = |motion: railopt_simulator::modes::Motion| {
            modes
                .iter()
                .find(|m| m.motion == motion)
                .map(|m| m.natural_frequency_hz)
                .expect("mode")
        };
        let freqs: Vec<f64> = (0..24_000).map(|i| 0.3 + i as f64 * 0.0005).collect();
        let response = frf(&vehicle, &suspension, Load::No, model, 250.0, &freqs).expect("frf");
        // Body bounce, body pitch and the bogie bounce modes show up above the
        // front bogie, each as the largest value within ±5 % of the mode (the
        // wheel-base filter adds geometric maxima elsewhere, hence the band).
        let front_peaks = peaks(&freqs, &response.front);
        use railopt_simulator::modes::Motion;
        for mode in [
            natural_of(Motion::BodyBounce),
            natural_of(Motion::BodyPitch),
            natural_of(Motion::BogieBounceInPhase),
        ] {
            let nearest = front_peaks
                .iter()
                .copied()
                .min_by(|a, b| (a - mode).abs().total_cmp(&(b - mode).abs()))
                .unwrap_or(f64::NAN);
            assert!(
                (nearest - mode).abs() < 0.003 * mode,
                "{model:?}: no peak at {mode} Hz (nearest {nearest})"
            );
            let band_max = freqs
                .iter()
                .zip(&response.front)
                .filter(|(f, _)| (**f - mode).abs() < 0.05 * mode)
                .max_by(|a, b| a.1.total_cmp(b.1))
                .map(|(f, _)| *f)
                .unwrap_or(f64::NAN);
            assert!(
                (band_max - mode).abs() < 0.003 * mode,
                "{model:?}: band max {band_max}"
            );
        }
        if model == ModelKind::Flexible {
            let f_b = vehicle.bending_frequency_hz;
            assert!(
                peaks(&freqs, &response.centre)
                    .iter()
                    .any(|p| (p - f_b).abs() < 0.05)
            );
        }
    }
}

#[test]
fn identical_rails_excite_no_roll() {
    for model in [ModelKind::Rigid, ModelKind::Flexible] {
        let m = Model::new(&default_vehicle(Load::Full), model);
        let n = m.dofs();
        let mut work = Vec::new();
        for omega in [3.0, 20.0, 70.0] {
            let mut force = vec![Complex64::new(0.0, 0.0); n];
            for (j, a) in m.delays_m.iter().enumerate() {
                let u = Complex64::from_polar(1e-3, -omega / 80.0 * a);
                for (i, f) in force.iter_mut().enumerate() {
                    let stiffness = m.rail_stiffness[(i, 2 * j)] + m.rail_stiffness[(i, 2 * j + 1)];
                    let damping = m.rail_damping[(i, 2 * j)] + m.rail_damping[(i, 2 * j + 1)];
                    *f += Complex64::new(stiffness, omega * damping) * u;
                }
            }
            harmonic_response(
                &m.mass,
                &m.damping,
                &m.stiffness,
                omega,
                &mut force,
                &mut work,
            )
            .expect("regular");
            let bounce = force[FRONT_BOGIE].norm();
            for roll in [BODY_ROLL, FRONT_BOGIE + 2, REAR_BOGIE + 2] {
                assert!(
                    force[roll].norm() < 1e-12 * bounce,
                    "roll dof {roll} excited"
                );
            }
        }
    }
}

#[test]
fn bending_shape_is_unit_mean_square_and_orthogonal_to_rigid_motion() {
    let length = 25.0;
    let n = 20_000;
    let (mut ms, mut mean, mut first) = (0.0, 0.0, 0.0);
    for i in 0..n {
        let x = -length / 2.0 + (i as f64 + 0.5) * length / n as f64;
        let psi = vehicle::bending_shape(x, length);
        ms += psi * psi / n as f64;
        mean += psi / n as f64;
        first += psi * x / n as f64;
    }
    assert!((ms - 1.0).abs() < 1e-6, "mean square {ms}");
    assert!(mean.abs() < 1e-6 && first.abs() < 1e-6);
    assert!((vehicle::bending_shape(length / 2.0, length) + 2.0).abs() < 1e-9);
    assert!(vehicle::bending_shape(0.0, length) > 1.0);
}

#[test]
fn passengers_add_mass_and_inertia_as_documented() {
    let v = VehicleParams::default();
    let empty = default_vehicle(Load::No);
    let full = default_vehicle(Load::Full);
    let half = default_vehicle(Load::Half);
    let passengers = f64::from(v.passenger_capacity) * v.mass_per_passenger_kg;
    assert!((full.body_mass_kg - empty.body_mass_kg - passengers).abs() < 1e-9);
    assert!((half.body_mass_kg - empty.body_mass_kg - passengers / 2.0).abs() < 1e-9);
    let pitch = passengers * v.car_body_length_m.powi(2) / 12.0;
    assert!((full.body_pitch_inertia - empty.body_pitch_inertia - pitch).abs() < 1e-6);
    // Heavier body on the same air springs: bounce frequency drops.
    let f_empty = Model::new(&empty, ModelKind::Rigid).natural_frequencies_hz();
    let f_full = Model::new(&full, ModelKind::Rigid).natural_frequencies_hz();
    assert!(f_full[1] < f_empty[1]);
}

#[test]
fn model_matrices_are_symmetric() {
    let m = Model::new(&default_vehicle(Load::Half), ModelKind::Flexible);
    for a in [&m.stiffness, &m.damping, &m.mass] {
        assert!((a - a.transpose()).norm() < 1e-9 * a.norm());
    }
}

#[test]
fn subsystems_split_the_model_where_nothing_couples() {
    for model in [ModelKind::Rigid, ModelKind::Flexible] {
        let m = Model::new(&default_vehicle(Load::Half), model);
        let n = m.dofs();
        let parts = subsystems(&m.mass, &m.damping, &m.stiffness);
        let mut seen: Vec<usize> = parts.iter().flatten().copied().collect();
        seen.sort_unstable();
        assert_eq!(
            seen,
            (0..n).collect::<Vec<_>>(),
            "not a partition: {parts:?}"
        );
        for (a, part) in parts.iter().enumerate() {
            for other in &parts[a + 1..] {
                for (&i, &j) in part.iter().flat_map(|i| other.iter().map(move |j| (i, j))) {
                    for matrix in [&m.mass, &m.damping, &m.stiffness] {
                        assert_eq!(matrix[(i, j)], 0.0, "{i} and {j} coupled");
                    }
                }
            }
        }
        // Left/right symmetry: the three rolls form a part of their own.
        assert!(parts.contains(&vec![BODY_ROLL, FRONT_BOGIE + 2, REAR_BOGIE + 2]));
    }
}

#[test]
fn the_subsystem_solve_gives_the_dense_solve_bit_for_bit() {
    for model in [ModelKind::Rigid, ModelKind::Flexible] {
        let m = Model::new(&default_vehicle(Load::Full), model);
        let n = m.dofs();
        let all: Vec<usize> = (0..n).collect();
        let solver = HarmonicSolver::new([&m.mass, &m.damping, &m.stiffness], &all);
        let roll_only = HarmonicSolver::new([&m.mass, &m.damping, &m.stiffness], &[BODY_ROLL]);
        let mut work = Vec::new();
        for omega in [0.3, 4.0, 41.0, 66.6, 500.0] {
            let force: Vec<Complex64> = (0..n)
                .map(|i| Complex64::new(1.0 + i as f64, 0.5 - 0.1 * i as f64))
                .collect();
            let mut dense = force.clone();
            harmonic_response(
                &m.mass,
                &m.damping,
                &m.stiffness,
                omega,
                &mut dense,
                &mut work,
            )
            .expect("regular");
            let mut split = force.clone();
            solver.solve(omega, &mut split, &mut work).expect("regular");
            assert_eq!(split, dense, "omega = {omega}");
            // Asked for the body roll only, it solves the rolls alone.
            let mut partial = force.clone();
            roll_only
                .solve(omega, &mut partial, &mut work)
                .expect("regular");
            for i in 0..n {
                let roll = [BODY_ROLL, FRONT_BOGIE + 2, REAR_BOGIE + 2].contains(&i);
                assert_eq!(
                    partial[i],
                    if roll { dense[i] } else { force[i] },
                    "dof {i}"
                );
            }
        }
    }
}

/// Each harmonic's response by the pivoting solve, for forces in rows.
fn pivoted_by_harmonic(
    solver: &HarmonicSolver,
    omegas: &[f64],
    re: &[f64],
    im: &[f64],
    dofs: usize,
) -> Vec<Complex64> {
    let count = omegas.len();
    let mut work = Vec::new();
    let mut out = vec![Complex64::new(0.0, 0.0); dofs * count];
    for (i, &omega) in omegas.iter().enumerate() {
        let mut force: Vec<Complex64> = (0..dofs)
            .map(|d| Complex64::new(re[d * count + i], im[d * count + i]))
            .collect();
        solver.solve(omega, &mut force, &mut work).expect("regular");
        for (d, q) in force.into_iter().enumerate() {
            out[d * count + i] = q;
        }
    }
    out
}

#[test]
fn harmonics_solved_side_by_side_agree_with_the_pivoting_solve() {
    // 2003 harmonics: not a multiple of the lanes, so the last group is
    // partly empty; 0.2 to 700 rad/s covers every mode of both models.
    let count = 2003;
    let omegas: Vec<f64> = (0..count)
        .map(|i| 0.2 * (3500.0f64).powf(i as f64 / (count - 1) as f64))
        .collect();
    for model in [ModelKind::Rigid, ModelKind::Flexible] {
        for load in [Load::No, Load::Full] {
            let m = Model::new(&default_vehicle(load), model);
            let dofs = m.dofs();
            let all: Vec<usize> = (0..dofs).collect();
            let solver = HarmonicSolver::new([&m.mass, &m.damping, &m.stiffness], &all);
            let re: Vec<f64> = (0..dofs * count)
                .map(|j| ((j * 7919) % 101) as f64 - 50.0)
                .collect();
            let im: Vec<f64> = (0..dofs * count)
                .map(|j| ((j * 104_729) % 97) as f64 - 48.0)
                .collect();
            let expected = pivoted_by_harmonic(&solver, &omegas, &re, &im, dofs);
            let (mut got_re, mut got_im) = (re.clone(), im.clone());
            solver
                .solve_harmonics(&omegas, &mut got_re, &mut got_im)
                .expect("regular");
            for i in 0..count {
                let size = (0..dofs)
                    .map(|d| expected[d * count + i].norm())
                    .fold(0.0, f64::max);
                for d in 0..dofs {
                    let got = Complex64::new(got_re[d * count + i], got_im[d * count + i]);
                    let error = (got - expected[d * count + i]).norm();
                    assert!(
                        error <= 1e-12 * size,
                        "{model:?} {load:?} omega {} dof {d}: {got} against {}",
                        omegas[i],
                        expected[d * count + i]
                    );
                }
            }
            // The same harmonics one at a time give the same numbers: a
            // harmonic's result does not depend on its neighbours.
            for i in [0, 17, count - 1] {
                let (mut one_re, mut one_im): (Vec<f64>, Vec<f64>) = (0..dofs)
                    .map(|d| (re[d * count + i], im[d * count + i]))
                    .unzip();
                solver
                    .solve_harmonics(&omegas[i..=i], &mut one_re, &mut one_im)
                    .expect("regular");
                for d in 0..dofs {
                    assert_eq!(one_re[d], got_re[d * count + i]);
                    assert_eq!(one_im[d], got_im[d * count + i]);
                }
            }
        }
    }
}

#[test]
fn a_pivot_too_small_for_the_fixed_order_falls_back_to_pivoting() {
    // Undamped, two masses on springs: at ω² = k₁/m₁ the first pivot
    // k₁ − ω² m₁ vanishes (to round-off) though the matrix is regular, so
    // elimination without pivoting would divide by almost nothing.
    let (m1, m2, k1, k2, k12) = (2.0, 3.0, 800.0, 900.0, 300.0);
    let mass = DMatrix::from_row_slice(2, 2, &[m1, 0.0, 0.0, m2]);
    let damping = DMatrix::zeros(2, 2);
    let stiffness = DMatrix::from_row_slice(2, 2, &[k1, -k12, -k12, k2]);
    let solver = HarmonicSolver::new([&mass, &damping, &stiffness], &[0, 1]);
    let resonance = (k1 / m1).sqrt();
    let omegas = [1.0, resonance, 30.0];
    let re = [1.0, 2.0, 3.0, 0.5, -1.0, 0.25];
    let im = [0.0; 6];
    let expected = pivoted_by_harmonic(&solver, &omegas, &re, &im, 2);
    let (mut got_re, mut got_im) = (re, im);
    solver
        .solve_harmonics(&omegas, &mut got_re, &mut got_im)
        .expect("regular");
    // The harmonic at the resonance took the pivoting solve itself.
    for d in 0..2 {
        assert_eq!(
            Complex64::new(got_re[d * 3 + 1], got_im[d * 3 + 1]),
            expected[d * 3 + 1]
        );
    }
    // Its response, checked against the closed form of the 2 × 2 inverse.
    let det = (k1 - resonance * resonance * m1) * (k2 - resonance * resonance * m2) - k12 * k12;
    let x0 = ((k2 - resonance * resonance * m2) * re[1] + k12 * re[4]) / det;
    assert!(
        (got_re[1] - x0).abs() <= 1e-9 * x0.abs(),
        "{} against {x0}",
        got_re[1]
    );
    for i in [0, 2] {
        for d in 0..2 {
            let got = Complex64::new(got_re[d * 3 + i], got_im[d * 3 + i]);
            assert!((got - expected[d * 3 + i]).norm() <= 1e-12 * expected[d * 3 + i].norm());
        }
    }
}

#[test]
fn a_dof_with_nothing_on_it_is_singular_side_by_side_as_one_at_a_time() {
    // DOF 1 has no mass, spring or damper: its own part, and singular. It
    // is solved after DOF 0's part, whose entries the scratch still holds.
    let mass = DMatrix::from_row_slice(2, 2, &[2.0, 0.0, 0.0, 0.0]);
    let damping = DMatrix::from_row_slice(2, 2, &[3.0, 0.0, 0.0, 0.0]);
    let stiffness = DMatrix::from_row_slice(2, 2, &[800.0, 0.0, 0.0, 0.0]);
    let solver = HarmonicSolver::new([&mass, &damping, &stiffness], &[0, 1]);
    let omegas = [5.0, 7.0];
    let (mut re, mut im) = ([1.0, 1.0, 1.0, 1.0], [0.0; 4]);
    let mut force = vec![Complex64::new(1.0, 0.0); 2];
    assert!(solver.solve(5.0, &mut force, &mut Vec::new()).is_err());
    assert!(solver.solve_harmonics(&omegas, &mut re, &mut im).is_err());
}

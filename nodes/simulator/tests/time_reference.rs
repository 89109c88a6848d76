//! The time-domain solver against a reference implementation of the scheme
//! it replaced.
//!
//! The reference is the plain form of the exact first-order-hold scheme:
//! the whole state stepped one step at a time,
//! `x_{n+1} = Φ x_n + Γ₁ f_n + Γ₂ (f_{n+1} − f_n)`, with Φ, Γ₁, Γ₂ blocks of
//! the exponential of the augmented matrix, and the rail heights between
//! the points of a track grid (8 points per shortest wavelength) given by
//! cubic Hermite interpolation with the exact slopes. The solver evaluates
//! the same recursion in blocks on its decoupled subsystems and takes the
//! track's forces at the steps exactly from its harmonics.

use nalgebra::{DMatrix, DVector};
use railopt_simulator::fft::fft_friendly_length;
use railopt_simulator::ride::{self, Direction};
use railopt_simulator::solver::{Discretised, hold_matrices};
use railopt_simulator::track::Harmonics;
use railopt_simulator::vehicle::{
    self, BODY_ROLL, FRONT_BOGIE, RAIL_INPUTS, REAR_BOGIE, measuring_points,
};
use railopt_simulator::*;

/// The dense one-step recursion.
struct DenseHold {
    phi: DMatrix<f64>,
    /// Γ₁ − Γ₂, the weight of f_n.
    now: DMatrix<f64>,
    /// Γ₂, the weight of f_{n+1}.
    next: DMatrix<f64>,
}

impl DenseHold {
    fn new(model: &vehicle::Model, forced: &[usize], h: f64) -> Self {
        let matrices = [&model.mass, &model.damping, &model.stiffness];
        let [phi, gamma1, gamma2] = hold_matrices(matrices, forced, h).expect("hold matrices");
        Self {
            phi,
            now: gamma1 - &gamma2,
            next: gamma2,
        }
    }

    fn step(&self, x: &DVector<f64>, f_now: &[f64], f_next: &[f64]) -> DVector<f64> {
        &self.phi * x
            + &self.now * DVector::from_column_slice(f_now)
            + &self.next * DVector::from_column_slice(f_next)
    }
}

/// The rails on a periodic grid with exact slopes, Hermite in between.
struct HermiteRails {
    step: f64,
    length: f64,
    /// `[left, right, left_slope, right_slope]`.
    points: [Vec<f64>; 4],
}

impl HermiteRails {
    /// (left, left slope, right, right slope) at s.
    fn at(&self, s: f64) -> [f64; 4] {
        let n = self.points[0].len();
        let pos = s.rem_euclid(self.length) / self.step;
        let i = (pos.floor() as usize).min(n - 1);
        let j = if i + 1 == n { 0 } else { i + 1 };
        let t = pos - i as f64;
        let h = self.step;
        let (t2, t3) = (t * t, t * t * t);
        let basis = [
            2.0 * t3 - 3.0 * t2 + 1.0,
            t3 - 2.0 * t2 + t,
            -2.0 * t3 + 3.0 * t2,
            t3 - t2,
        ];
        let derivative = [
            6.0 * t2 - 6.0 * t,
            3.0 * t2 - 4.0 * t + 1.0,
            -6.0 * t2 + 6.0 * t,
            3.0 * t2 - 2.0 * t,
        ];
        let rail = |z: &[f64], dz: &[f64]| {
            let value =
                basis[0] * z[i] + basis[1] * h * dz[i] + basis[2] * z[j] + basis[3] * h * dz[j];
            let slope = (derivative[0] * z[i] + derivative[2] * z[j]) / h
                + derivative[1] * dz[i]
                + derivative[3] * dz[j];
            (value, slope)
        };
        let [left, right, left_slope, right_slope] = &self.points;
        let (zl, sl) = rail(left, left_slope);
        let (zr, sr) = rail(right, right_slope);
        [zl, sl, zr, sr]
    }
}

/// The reference scheme's view of a case: its step, forced DOFs, inputs
/// and outputs.
struct Reference<'a> {
    checked: &'a CheckedCase,
    rails: HermiteRails,
    forced: Vec<usize>,
    speed: f64,
    samples: usize,
    rate: f64,
    per_sample: usize,
    dt: f64,
    warmup_steps: usize,
}

impl<'a> Reference<'a> {
    /// The reference for a case on a track grid of `per_wavelength` points
    /// per shortest wavelength (the replaced scheme used 8).
    fn new(checked: &'a CheckedCase, per_wavelength: usize) -> Self {
        let settings = &checked.case().settings;
        let model = checked.model();
        let speed = checked.case().condition.speed_kmh / 3.6;
        let duration = settings.track.section_length_m / speed;
        // The run's choice of sample count, which the reference shares.
        let samples = fft_friendly_length((duration * settings.sample_rate_hz).round() as usize);
        let rate = samples as f64 / duration;
        let per_sample = ((1.0 / rate / settings.time_step_s).round() as usize).max(1);
        let dt = 1.0 / rate / per_sample as f64;
        let warmup_steps = (settings.warmup_s / dt).ceil() as usize;
        // The same compensation of the first-order hold as the run.
        let harmonics = Harmonics::new(&settings.track, checked.vehicle().b)
            .expect("harmonics")
            .hold_compensated(speed, dt);
        let wanted = per_wavelength * harmonics.last_k();
        let grid = (wanted + wanted % 2).max(2 * harmonics.last_k() + 2);
        let rails = HermiteRails {
            step: harmonics.section_length_m / grid as f64,
            length: harmonics.section_length_m,
            points: harmonics.sample_grid(grid).expect("grid"),
        };
        let roll_moment = checked.curve().is_some_and(|c| c.roll_moment);
        let forced = (0..model.dofs())
            .filter(|&i| {
                (0..RAIL_INPUTS).any(|j| {
                    model.rail_stiffness[(i, j)] != 0.0 || model.rail_damping[(i, j)] != 0.0
                }) || (roll_moment && [BODY_ROLL, FRONT_BOGIE + 2, REAR_BOGIE + 2].contains(&i))
            })
            .collect();
        Self {
            checked,
            rails,
            forced,
            speed,
            samples,
            rate,
            per_sample,
            dt,
            warmup_steps,
        }
    }

    fn time_of(&self, step: usize) -> f64 {
        (step as f64 - self.warmup_steps as f64) * self.dt
    }

    /// The generalised forces on the forced DOFs after `step` steps.
    fn forces(&self, step: usize) -> Vec<f64> {
        let model = self.checked.model();
        let vehicle = self.checked.vehicle();
        let (v, t) = (self.speed, self.time_of(step));
        let mut u = [0.0; RAIL_INPUTS];
        let mut du = [0.0; RAIL_INPUTS];
        for (j, &a) in model.delays_m.iter().enumerate() {
            let s = v * t - a;
            let [zl, sl, zr, sr] = self.rails.at(s);
            let (cant, cant_slope) = match self.checked.curve() {
                Some(c) => (c.outer_rail_m(s), c.outer_rail_slope(s)),
                None => (0.0, 0.0),
            };
            u[2 * j] = zl + cant;
            du[2 * j] = v * (sl + cant_slope);
            u[2 * j + 1] = zr;
            du[2 * j + 1] = v * sr;
        }
        self.forced
            .iter()
            .map(|&dof| {
                let mut sum: f64 = (0..RAIL_INPUTS)
                    .map(|j| {
                        model.rail_stiffness[(dof, j)] * u[j] + model.rail_damping[(dof, j)] * du[j]
                    })
                    .sum();
                // The roll moments of curving, written out from the
                // curve module's doc: the car body's centrifugal moment at
                // its centre, half its lateral force in the track plane on
                // each bogie frame between the air springs and the axles.
                if let Some(c) = self.checked.curve().filter(|c| c.roll_moment) {
                    let (lc, lt) = (vehicle.l_c, vehicle.l_t);
                    let m = vehicle.body_mass_kg;
                    let bogie_arm = vehicle.secondary_height - vehicle.wheel_radius;
                    let on_bogie =
                        |s: f64| 0.5 * m * c.unbalanced_acceleration(s, v, vehicle.b) * bogie_arm;
                    if dof == BODY_ROLL {
                        let s = v * t - lc - lt;
                        sum -= m
                            * v
                            * v
                            * c.curvature(s)
                            * (vehicle.cg_height - vehicle.secondary_height);
                    } else if dof == FRONT_BOGIE + 2 {
                        sum -= on_bogie(v * t - lt);
                    } else if dof == REAR_BOGIE + 2 {
                        sum -= on_bogie(v * t - 2.0 * lc - lt);
                    }
                }
                sum
            })
            .collect()
    }

    /// Static equilibrium on the rail under the vehicle after `step` steps.
    fn equilibrium(&self, step: usize) -> DVector<f64> {
        let model = self.checked.model();
        let n = model.dofs();
        let mut load = DVector::zeros(n);
        for (&dof, f) in self.forced.iter().zip(self.forces(step)) {
            load[dof] = f;
        }
        let q = model
            .stiffness
            .clone()
            .lu()
            .solve(&load)
            .expect("regular stiffness");
        let mut x = DVector::zeros(2 * n);
        x.rows_mut(0, n).copy_from(&q);
        x
    }

    /// The floor accelerations r·M⁻¹(E f − K q − C q̇) at the measuring points.
    fn accelerations(&self, x: &DVector<f64>, f: &[f64]) -> [f64; 3] {
        let model = self.checked.model();
        let n = model.dofs();
        let mut load = -(&model.stiffness * x.rows(0, n)) - &model.damping * x.rows(n, n);
        for (&dof, &value) in self.forced.iter().zip(f) {
            load[dof] += value;
        }
        let q_ddot = model.mass.clone().try_inverse().expect("regular mass") * load;
        let points = measuring_points(self.checked.vehicle());
        std::array::from_fn(|p| {
            let row = model.output_row(self.checked.vehicle(), points[p]);
            row.iter().zip(q_ddot.iter()).map(|(r, a)| r * a).sum()
        })
    }

    /// The recorded floor accelerations [front, centre, rear].
    fn run(&self) -> [Vec<f64>; 3] {
        let model = self.checked.model();
        let hold = DenseHold::new(model, &self.forced, self.dt);
        let mut x = self.equilibrium(0);
        let mut f_now = self.forces(0);
        let mut out: [Vec<f64>; 3] = Default::default();
        let total = self.warmup_steps + (self.samples - 1) * self.per_sample;
        for step in 0..=total {
            if step >= self.warmup_steps
                && (step - self.warmup_steps).is_multiple_of(self.per_sample)
            {
                for (signal, a) in out.iter_mut().zip(self.accelerations(&x, &f_now)) {
                    signal.push(a);
                }
            }
            if step < total {
                let f_next = self.forces(step + 1);
                x = hold.step(&x, &f_now, &f_next);
                f_now = f_next;
            }
        }
        out
    }
}

/// The cases compared: both models, several speeds (350 km/h puts the
/// wheelsets off the step grid), loads, a curve with its roll moment, and
/// steps that neither divide the warm-up nor fit one block per sample.
fn cases() -> Vec<SimulationCase> {
    let case = |model, speed_kmh, load| {
        let mut case = SimulationCase::default();
        case.settings.solver = SolverKind::Time;
        case.settings.model = model;
        case.condition.speed_kmh = speed_kmh;
        case.condition.load = load;
        case
    };
    let mut curved = case(ModelKind::Rigid, 300.0, Load::Half);
    curved.condition.radius_m = Some(6000.0);
    let mut fine = case(ModelKind::Flexible, 200.0, Load::Full);
    fine.settings.track.section_length_m = 600.0;
    fine.settings.record_s = 10.0;
    fine.settings.warmup_s = 2.0037;
    fine.settings.time_step_s = 0.00007;
    vec![
        case(ModelKind::Rigid, 300.0, Load::No),
        case(ModelKind::Rigid, 350.0, Load::Full),
        case(ModelKind::Flexible, 250.0, Load::Half),
        case(ModelKind::Flexible, 180.0, Load::No),
        curved,
        fine,
    ]
}

/// Round-off of either recursion, relative to a state's range: the two
/// evaluate the same sums in different orders, each step adds a few ulps,
/// and the damped recursion forgets them within about a time constant
/// (measured: 3e-15 at 1 ms steps, 3e-13 at 0.07 ms).
const ROUND_OFF: f64 = 1e-12;

/// The dense recursion from equilibrium plus a push (free transients in
/// every mode) under the inputs `input(k)` for `steps` steps: its states
/// and each state's largest magnitude.
fn dense_run(
    reference: &Reference,
    dense: &DenseHold,
    steps: usize,
    input: impl Fn(usize) -> Vec<f64>,
) -> (Vec<DVector<f64>>, Vec<f64>) {
    let mut x = reference.equilibrium(0);
    let n = x.len() / 2;
    for i in 0..n {
        x[n + i] += 0.01;
    }
    let mut states = vec![x.clone()];
    for k in 0..steps {
        x = dense.step(&x, &input(k), &input(k + 1));
        states.push(x.clone());
    }
    let range = (0..2 * n)
        .map(|i| states.iter().map(|x| x[i].abs()).fold(0.0, f64::max))
        .collect();
    (states, range)
}

/// A case's reference, its dense recursion and the solver's
/// discretisation in blocks of up to `block` steps.
fn recursions(checked: &CheckedCase, block: usize) -> (Reference<'_>, DenseHold, Discretised) {
    let reference = Reference::new(checked, 8);
    let model = checked.model();
    let dense = DenseHold::new(model, &reference.forced, reference.dt);
    let disc = Discretised::new(
        [&model.mass, &model.damping, &model.stiffness],
        &reference.forced,
        reference.dt,
        block,
    )
    .expect("discretised");
    (reference, dense, disc)
}

#[test]
fn block_steps_on_the_subsystems_equal_the_dense_recursion() {
    for case in cases() {
        let checked = case.check().expect("valid case");
        let (reference, dense, disc) = recursions(&checked, 64);
        let steps = 4000;
        let forces: Vec<Vec<f64>> = (0..=steps).map(|k| reference.forces(k)).collect();
        let (dense_states, range) = dense_run(&reference, &dense, steps, |k| forces[k].clone());
        let n = range.len() / 2;
        let mut run = disc.start(dense_states[0].as_slice(), &forces[0]);
        // Blocks of every length a run uses, and odd ones.
        let mut step = 0;
        for &len in [1, 5, 64, 3, 17, 64, 2, 40].iter().cycle() {
            if step + len > steps {
                break;
            }
            disc.advance(&mut run, len, &forces[step..step + len].concat());
            step += len;
            let state = disc.state(&run, &forces[step]);
            for i in 0..2 * n {
                let error = (state[i] - dense_states[step][i]).abs();
                assert!(
                    error <= ROUND_OFF * range[i],
                    "{:?}: state {i} after {step} steps off by {error:e} of {:e}",
                    case.condition,
                    range[i]
                );
            }
        }
    }
}

#[test]
fn ramp_blocks_equal_the_dense_recursion_with_inputs_linear_in_between() {
    // The hybrid's curve part steps a sample interval at a time with
    // inputs that run linearly from one sample's to the next's.
    for case in cases() {
        let checked = case.check().expect("valid case");
        let block = 5;
        let (reference, dense, disc) = recursions(&checked, block);
        let blocks = 800;
        // The track's forces at the block ends, linear in between.
        let ends: Vec<Vec<f64>> = (0..=blocks).map(|b| reference.forces(b * block)).collect();
        let input = |k: usize| -> Vec<f64> {
            let (b, r) = (k / block, k % block);
            let share = r as f64 / block as f64;
            let (from, to) = (&ends[b], &ends[(b + 1).min(blocks)]);
            from.iter()
                .zip(to)
                .map(|(a, z)| (1.0 - share) * a + share * z)
                .collect()
        };
        let (dense_states, range) = dense_run(&reference, &dense, blocks * block, input);
        let n = range.len() / 2;
        let mut run = disc.start(dense_states[0].as_slice(), &ends[0]);
        for b in 0..blocks {
            disc.advance_ramp(&mut run, &[ends[b].as_slice(), &ends[b + 1]].concat());
            let state = disc.state(&run, &ends[b + 1]);
            for i in 0..2 * n {
                let error = (state[i] - dense_states[(b + 1) * block][i]).abs();
                assert!(
                    error <= ROUND_OFF * range[i],
                    "{:?}: state {i} after block {b} off by {error:e} of {:e}",
                    case.condition,
                    range[i]
                );
            }
        }
    }
}

/// Largest deviation of the run's floor accelerations from the reference's,
/// relative to their RMS, and of W.
fn deviation(checked: &CheckedCase, reference: &Reference) -> (f64, f64) {
    let (out, history) = checked.run_with_history().expect("run");
    // The run records the first samples of the period that the reference
    // steps through.
    let expected: Vec<Vec<f64>> = reference
        .run()
        .into_iter()
        .map(|mut signal| {
            signal.truncate(history.front_m_s2.len());
            signal
        })
        .collect();
    let got = [
        &history.front_m_s2,
        &history.centre_m_s2,
        &history.rear_m_s2,
    ];
    let mut worst: f64 = 0.0;
    for (e, g) in expected.iter().zip(got) {
        assert_eq!(e.len(), g.len());
        let rms = (e.iter().map(|a| a * a).sum::<f64>() / e.len() as f64).sqrt();
        let error = e
            .iter()
            .zip(g.iter())
            .map(|(a, b)| (a - b).abs())
            .fold(0.0, f64::max);
        worst = worst.max(error / rms);
    }
    let ride_settings = &checked.case().settings.ride;
    let w = |signal: &[f64]| {
        ride::sperling(signal, reference.rate, ride_settings, Direction::Vertical)
            .expect("w")
            .w
    };
    let w_reference = w(&expected[0]).max(w(&expected[2]));
    (worst, (out.figures.w / w_reference - 1.0).abs())
}

// The two schemes step the same recursion; they differ in the forces
// between the track-grid points, which the reference interpolates (cubic
// Hermite, error ∝ (h Ω)⁴, about 1e-3 of the amplitude at the 1 m
// wavelength on the 8-point grid) and the run takes exactly. That
// interpolation error reaches the floor only above the suspension's
// resonances: measured up to 8.2e-5 of the RMS pointwise and 2.7e-7 in W
// on these cases (the 1–200 m band), so the bounds below leave a factor of
// about 2.
const SIGNAL_DEVIATION: f64 = 2e-4;
const W_DEVIATION: f64 = 5e-7;

#[test]
fn runs_equal_the_reference_scheme_within_its_interpolation_error() {
    for case in cases() {
        let checked = case.check().expect("valid case");
        let (signals, w) = deviation(&checked, &Reference::new(&checked, 8));
        assert!(
            signals < SIGNAL_DEVIATION,
            "{:?}: signals off by {signals:e} of the RMS",
            case.condition
        );
        assert!(w < W_DEVIATION, "{:?}: W off by {w:e}", case.condition);
    }
}

#[test]
fn the_deviation_is_the_reference_grid_error() {
    // Halving the reference's grid step must shrink the deviation about
    // 2⁴-fold if it is the Hermite interpolation error and nothing else.
    let mut case = SimulationCase::default();
    case.settings.solver = SolverKind::Time;
    let checked = case.check().expect("valid case");
    let (coarse, _) = deviation(&checked, &Reference::new(&checked, 8));
    let (fine, _) = deviation(&checked, &Reference::new(&checked, 16));
    assert!(coarse > 8.0 * fine, "grid 8: {coarse:e}, grid 16: {fine:e}");
}

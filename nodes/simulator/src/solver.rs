//! The two solvers for `M q̈ + C q̇ + K q = E f(t)`.
//!
//! * Frequency domain ([`harmonic_response`]): for a periodic input every
//!   harmonic is solved exactly, `(K − ω² M + iω C) Q = F`, by complex
//!   Gaussian elimination with partial pivoting. Summing the harmonics (an
//!   inverse real FFT in [`crate::run`]) gives the exact periodic steady state.
//! * Time domain ([`Discretised`]): the first-order form `ẋ = A x + B f`,
//!   `x = [q; q̇]`, is discretised exactly for an input that is linear
//!   between steps (first-order hold):
//!   `x_{n+1} = Φ x_n + Γ₁ f_n + Γ₂ (f_{n+1} − f_n)`, where Φ, Γ₁, Γ₂ are
//!   blocks of `exp([[A h, B h, 0], [0, 0, I], [0, 0, 0]])` (Franklin,
//!   Powell & Workman, *Digital Control*). The only error is the linear
//!   interpolation of the input inside a step, O(h²); the scheme is
//!   unconditionally stable and has no numerical damping.

use nalgebra::DMatrix;
use num_complex::Complex64;

use crate::error::SimError;

/// Solves `a x = b` in place for a dense row-major `n × n` complex matrix;
/// `b` becomes x. Returns false when a pivot vanishes.
pub fn solve_complex(a: &mut [Complex64], b: &mut [Complex64], n: usize) -> bool {
    for col in 0..n {
        let mut pivot = col;
        let mut best = a[col * n + col].norm_sqr();
        for row in col + 1..n {
            let v = a[row * n + col].norm_sqr();
            if v > best {
                best = v;
                pivot = row;
            }
        }
        if best == 0.0 || !best.is_finite() {
            return false;
        }
        if pivot != col {
            for j in 0..n {
                a.swap(col * n + j, pivot * n + j);
            }
            b.swap(col, pivot);
        }
        let inv = 1.0 / a[col * n + col];
        for row in col + 1..n {
            let factor = a[row * n + col] * inv;
            if factor == Complex64::new(0.0, 0.0) {
                continue;
            }
            for j in col + 1..n {
                let upper = a[col * n + j];
                a[row * n + j] -= factor * upper;
            }
            let upper = b[col];
            b[row] -= factor * upper;
        }
    }
    for row in (0..n).rev() {
        let mut sum = b[row];
        for j in row + 1..n {
            sum -= a[row * n + j] * b[j];
        }
        b[row] = sum / a[row * n + row];
    }
    true
}

/// Complex amplitude Q of `q = Re(Q e^{iωt})` for the generalised force
/// amplitude `force` (length n). `work` is scratch of length n².
pub fn harmonic_response(
    mass: &DMatrix<f64>,
    damping: &DMatrix<f64>,
    stiffness: &DMatrix<f64>,
    omega: f64,
    force: &mut [Complex64],
    work: &mut Vec<Complex64>,
) -> Result<(), SimError> {
    let n = mass.nrows();
    work.clear();
    for i in 0..n {
        for j in 0..n {
            work.push(Complex64::new(
                stiffness[(i, j)] - omega * omega * mass[(i, j)],
                omega * damping[(i, j)],
            ));
        }
    }
    if solve_complex(work, force, n) {
        Ok(())
    } else {
        Err(SimError::SingularSystem {
            freq_hz: omega / std::f64::consts::TAU,
        })
    }
}

/// A sparse row of a dense matrix: (column, value) for the non-zeros.
type SparseRow = Vec<(usize, f64)>;

/// The exact first-order-hold discretisation of `M q̈ + C q̇ + K q = E f`.
#[derive(Clone, Debug, PartialEq)]
pub struct Discretised {
    states: usize,
    inputs: usize,
    /// Φ by rows, zeros dropped (the roll and vertical subsystems decouple,
    /// so Φ is about half zeros).
    phi: Vec<SparseRow>,
    /// Γ₁ − Γ₂ (row-major states × inputs): weight of f_n.
    g_now: Vec<f64>,
    /// Γ₂: weight of f_{n+1}.
    g_next: Vec<f64>,
    /// Step (s).
    pub step_s: f64,
}

impl Discretised {
    /// Discretises with step `step_s`; `forced` lists the DOFs that the
    /// input vector f drives (E has a 1 in row `forced[i]`, column i).
    pub fn new(
        mass: &DMatrix<f64>,
        damping: &DMatrix<f64>,
        stiffness: &DMatrix<f64>,
        forced: &[usize],
        step_s: f64,
    ) -> Result<Self, SimError> {
        let n = mass.nrows();
        let m = forced.len();
        let states = 2 * n;
        let inv_mass = mass
            .clone()
            .try_inverse()
            .ok_or(SimError::SingularSystem { freq_hz: 0.0 })?;
        let mk = &inv_mass * stiffness;
        let mc = &inv_mass * damping;
        let size = states + 2 * m;
        let mut aug = DMatrix::<f64>::zeros(size, size);
        for i in 0..n {
            aug[(i, n + i)] = step_s;
            for j in 0..n {
                aug[(n + i, j)] = -mk[(i, j)] * step_s;
                aug[(n + i, n + j)] = -mc[(i, j)] * step_s;
            }
            for (col, &dof) in forced.iter().enumerate() {
                aug[(n + i, states + col)] = inv_mass[(i, dof)] * step_s;
            }
        }
        for col in 0..m {
            aug[(states + col, states + m + col)] = 1.0;
        }
        let e = aug.exp();
        if e.iter().any(|x| !x.is_finite()) {
            return Err(SimError::Numerical {
                stage: "matrix exponential of the state matrix",
            });
        }
        let phi = (0..states)
            .map(|i| {
                (0..states)
                    .filter_map(|j| {
                        let v = e[(i, j)];
                        (v != 0.0).then_some((j, v))
                    })
                    .collect()
            })
            .collect();
        let mut g_now = vec![0.0; states * m];
        let mut g_next = vec![0.0; states * m];
        for i in 0..states {
            for col in 0..m {
                let g1 = e[(i, states + col)];
                let g2 = e[(i, states + m + col)];
                g_now[i * m + col] = g1 - g2;
                g_next[i * m + col] = g2;
            }
        }
        Ok(Self {
            states,
            inputs: m,
            phi,
            g_now,
            g_next,
            step_s,
        })
    }

    /// Length of the state vector.
    pub fn states(&self) -> usize {
        self.states
    }

    /// One step: `next = Φ x + (Γ₁ − Γ₂) f_now + Γ₂ f_next`.
    pub fn step(&self, x: &[f64], f_now: &[f64], f_next: &[f64], next: &mut [f64]) {
        let m = self.inputs;
        for (i, (row, out)) in self.phi.iter().zip(next.iter_mut()).enumerate() {
            let mut sum = 0.0;
            for &(j, v) in row {
                sum += v * x[j];
            }
            let g0 = &self.g_now[i * m..(i + 1) * m];
            let g1 = &self.g_next[i * m..(i + 1) * m];
            for c in 0..m {
                sum += g0[c] * f_now[c] + g1[c] * f_next[c];
            }
            *out = sum;
        }
    }
}

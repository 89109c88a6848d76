//! The two solvers for `M q̈ + C q̇ + K q = E f(t)`.
//!
//! Both first split the model into its independent subsystems
//! ([`subsystems`]): the connected components of the graph that links two
//! degrees of freedom whenever M, C or K couples them. The car's roll and
//! vertical motions decouple exactly (its matrices are left/right
//! symmetric), and so does each bogie's pitch (the secondary suspension
//! acts at the bogie centre): the rigid model falls apart into body and
//! bogie bounce with body pitch (4 DOFs), the three rolls, and the two
//! bogie pitches. Solving each part on its own is the same mathematics as
//! solving the whole, for a fraction of the work.
//!
//! * Frequency domain ([`HarmonicSolver`]; [`harmonic_response`] for one
//!   dense solve): for a periodic input every harmonic is solved exactly,
//!   `(K − ω² M + iω C) Q = F`, by complex Gaussian elimination with partial
//!   pivoting. Summing the harmonics (an inverse real FFT in [`crate::run`])
//!   gives the exact periodic steady state. Elimination on a subsystem
//!   performs exactly the operations that elimination on the whole matrix
//!   performs on its rows (the couplings to the other subsystems are exact
//!   zeros), so the split changes no digit; subsystems whose response is not
//!   wanted are not solved at all. A run solves its ~2000 harmonics with
//!   [`HarmonicSolver::solve_harmonics`]: each subsystem eliminated in one
//!   order fixed per case (minimum degree, no pivot search, the entries
//!   that stay zero skipped), sixteen harmonics side by side, and any
//!   harmonic whose pivot fails the threshold test solved again with
//!   partial pivoting. It agrees with the pivoting solve to round-off.
//! * Time domain ([`Discretised`]): the first-order form `ẋ = A x + B f`,
//!   `x = [q; q̇]`, is discretised exactly for an input that is linear
//!   between steps (first-order hold):
//!   `x_{n+1} = Φ x_n + Γ₁ f_n + Γ₂ (f_{n+1} − f_n)`, where Φ, Γ₁, Γ₂ are
//!   blocks of `exp([[A h, B h, 0], [0, 0, I], [0, 0, 0]])` (Franklin,
//!   Powell & Workman, *Digital Control*). The only error is the linear
//!   interpolation of the input inside a step, O(h²); the scheme is
//!   unconditionally stable and has no numerical damping.
//!
//! # How the time stepper evaluates the recursion
//! The recursion above is evaluated in an equivalent form that needs each
//! input once and the state only where it is wanted:
//! * with the shifted state `x̃_n = x_n − Γ₂ f_n` one step reads
//!   `x̃_{n+1} = Φ x̃_n + H f_n`, `H = Φ Γ₂ + Γ₁ − Γ₂`;
//! * L steps at once (a block, L ≤ [`Discretised::max_block`]) read
//!   `x̃_{n+L} = Φ^L x̃_n + Σ_{k<L} Φ^{L−1−k} H f_{n+k}`, with the powers
//!   and the products `Φ^j H` formed once per case;
//! * each subsystem carries its own, smaller matrices, driven only by the
//!   inputs that act on it.
//!
//! A caller that records every P-th step advances in blocks of P and reads
//! `x = x̃ + Γ₂ f` (or an output of it, [`Discretised::shifted_output`])
//! only there. Per step that is one product of the subsystem's gains with
//! its inputs, and per block one product with Φ^L, instead of a product with
//! the whole Φ, Γ₁ and Γ₂ every step. The results equal the step-by-step
//! recursion up to round-off; nothing depends on timing or threads, so they
//! are the same from run to run.

use nalgebra::DMatrix;
use num_complex::Complex64;

use crate::error::SimError;
use crate::lanes;

/// The independent subsystems of (M, C, K): each a sorted list of degrees
/// of freedom, no two coupled by any of the three matrices, in the order of
/// their first degree of freedom.
pub fn subsystems(
    mass: &DMatrix<f64>,
    damping: &DMatrix<f64>,
    stiffness: &DMatrix<f64>,
) -> Vec<Vec<usize>> {
    let n = mass.nrows();
    // Each DOF points at a smaller DOF of its group; roots point at themselves.
    let mut parent: Vec<usize> = (0..n).collect();
    fn root(parent: &[usize], mut i: usize) -> usize {
        while parent[i] != i {
            i = parent[i];
        }
        i
    }
    for i in 0..n {
        for j in 0..n {
            let coupled = [mass, damping, stiffness]
                .iter()
                .any(|m| m[(i, j)] != 0.0 || m[(j, i)] != 0.0);
            if i != j && coupled {
                let (a, b) = (root(&parent, i), root(&parent, j));
                parent[a.max(b)] = a.min(b);
            }
        }
    }
    let mut groups: Vec<Vec<usize>> = Vec::new();
    let mut group_of_root = vec![usize::MAX; n];
    for i in 0..n {
        let r = root(&parent, i);
        if group_of_root[r] == usize::MAX {
            group_of_root[r] = groups.len();
            groups.push(Vec::new());
        }
        groups[group_of_root[r]].push(i);
    }
    groups
}

/// Solves `a x = b` in place for a dense row-major `n × n` complex matrix;
/// `b` becomes x and `a` is used up. Returns false when a pivot vanishes.
pub fn solve_complex(a: &mut [Complex64], b: &mut [Complex64], n: usize) -> bool {
    eliminate(a, b, n)
}

/// Gaussian elimination with partial pivoting, the body of
/// [`solve_complex`]; always inlined so that a caller with a fixed size
/// gets it unrolled and without bounds checks.
#[inline(always)]
fn eliminate(a: &mut [Complex64], b: &mut [Complex64], n: usize) -> bool {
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
        let inv = a[col * n + col].inv();
        // The pivot is only needed again as a divisor: keep its inverse.
        a[col * n + col] = inv;
        let (upper_rows, lower_rows) = a.split_at_mut((col + 1) * n);
        let upper = &upper_rows[col * n + col + 1..];
        let (b_upper, b_lower) = b.split_at_mut(col + 1);
        let b_pivot = b_upper[col];
        for (row, b_row) in lower_rows.chunks_exact_mut(n).zip(b_lower.iter_mut()) {
            let factor = row[col] * inv;
            if factor == Complex64::new(0.0, 0.0) {
                continue;
            }
            for (x, &u) in row[col + 1..].iter_mut().zip(upper) {
                *x -= factor * u;
            }
            *b_row -= factor * b_pivot;
        }
    }
    for row in (0..n).rev() {
        let mut sum = b[row];
        for j in row + 1..n {
            sum -= a[row * n + j] * b[j];
        }
        b[row] = sum * a[row * n + row];
    }
    true
}

/// M, C and K restricted to some degrees of freedom, row-major.
#[derive(Clone, Debug, PartialEq)]
struct Restricted {
    dofs: Vec<usize>,
    mass: Vec<f64>,
    damping: Vec<f64>,
    stiffness: Vec<f64>,
}

impl Restricted {
    fn new([mass, damping, stiffness]: [&DMatrix<f64>; 3], dofs: Vec<usize>) -> Self {
        let rows = |matrix: &DMatrix<f64>| {
            dofs.iter()
                .flat_map(|&i| dofs.iter().map(move |&j| matrix[(i, j)]))
                .collect()
        };
        Self {
            mass: rows(mass),
            damping: rows(damping),
            stiffness: rows(stiffness),
            dofs,
        }
    }

    /// The dynamic stiffness `K − ω² M + iω C`, row-major, into `out`.
    #[inline(always)]
    fn dynamic_stiffness(&self, omega: f64, out: &mut [Complex64]) {
        let entries = self.stiffness.iter().zip(&self.mass).zip(&self.damping);
        for (slot, ((&k, &m), &c)) in out.iter_mut().zip(entries) {
            *slot = Complex64::new(k - omega * omega * m, omega * c);
        }
    }

    /// Replaces the entries of `force` at its DOFs by the response; false
    /// when the dynamic stiffness is singular. Small systems are solved
    /// with their size fixed at compile time.
    fn solve(&self, omega: f64, force: &mut [Complex64], work: &mut Vec<Complex64>) -> bool {
        match self.dofs.len() {
            1 => self.solve_fixed::<1>(omega, force),
            2 => self.solve_fixed::<2>(omega, force),
            3 => self.solve_fixed::<3>(omega, force),
            4 => self.solve_fixed::<4>(omega, force),
            5 => self.solve_fixed::<5>(omega, force),
            6 => self.solve_fixed::<6>(omega, force),
            7 => self.solve_fixed::<7>(omega, force),
            8 => self.solve_fixed::<8>(omega, force),
            n => {
                work.clear();
                work.resize(n * n, Complex64::new(0.0, 0.0));
                self.dynamic_stiffness(omega, work);
                work.extend(self.dofs.iter().map(|&i| force[i]));
                let (a, b) = work.split_at_mut(n * n);
                self.finish(eliminate(a, b, n), b, force)
            }
        }
    }

    fn solve_fixed<const N: usize>(&self, omega: f64, force: &mut [Complex64]) -> bool {
        let mut a = [[Complex64::new(0.0, 0.0); N]; N];
        self.dynamic_stiffness(omega, a.as_flattened_mut());
        let mut b: [Complex64; N] = std::array::from_fn(|i| force[self.dofs[i]]);
        let solved = eliminate(a.as_flattened_mut(), &mut b, N);
        self.finish(solved, &b, force)
    }

    /// Scatters the solution `q` back into `force` when `solved`.
    fn finish(&self, solved: bool, q: &[Complex64], force: &mut [Complex64]) -> bool {
        if solved {
            for (&i, &value) in self.dofs.iter().zip(q) {
                force[i] = value;
            }
        }
        solved
    }
}

fn singular(omega: f64) -> SimError {
    SimError::SingularSystem {
        freq_hz: omega / std::f64::consts::TAU,
    }
}

/// Complex amplitude Q of `q = Re(Q e^{iωt})` for the generalised force
/// amplitude `force` (length n), by one dense solve. `work` is scratch.
pub fn harmonic_response(
    mass: &DMatrix<f64>,
    damping: &DMatrix<f64>,
    stiffness: &DMatrix<f64>,
    omega: f64,
    force: &mut [Complex64],
    work: &mut Vec<Complex64>,
) -> Result<(), SimError> {
    let all = Restricted::new([mass, damping, stiffness], (0..mass.nrows()).collect());
    if all.solve(omega, force, work) {
        Ok(())
    } else {
        Err(singular(omega))
    }
}

/// The harmonic solve of one model at many frequencies, subsystem by
/// subsystem; the same numbers as [`harmonic_response`].
#[derive(Clone, Debug, PartialEq)]
pub struct HarmonicSolver {
    parts: Vec<Restricted>,
    /// Per part, its elimination for [`HarmonicSolver::solve_harmonics`].
    eliminations: Vec<OrderedElimination>,
}

impl HarmonicSolver {
    /// Splits `[M, C, K]` into its subsystems and keeps those that hold a
    /// DOF of `wanted`, the DOFs whose response is asked for.
    pub fn new([mass, damping, stiffness]: [&DMatrix<f64>; 3], wanted: &[usize]) -> Self {
        let parts: Vec<Restricted> = subsystems(mass, damping, stiffness)
            .into_iter()
            .filter(|dofs| dofs.iter().any(|d| wanted.contains(d)))
            .map(|dofs| Restricted::new([mass, damping, stiffness], dofs))
            .collect();
        let eliminations = parts.iter().map(OrderedElimination::new).collect();
        Self {
            parts,
            eliminations,
        }
    }

    /// The DOFs of the kept subsystems.
    pub fn dofs(&self) -> Vec<usize> {
        self.parts
            .iter()
            .flat_map(|p| p.dofs.iter().copied())
            .collect()
    }

    /// Replaces the force amplitude `force` (length n) by the response Q
    /// on the kept subsystems (the other entries stay as they are);
    /// `work` is scratch.
    pub fn solve(
        &self,
        omega: f64,
        force: &mut [Complex64],
        work: &mut Vec<Complex64>,
    ) -> Result<(), SimError> {
        for part in &self.parts {
            if !part.solve(omega, force, work) {
                return Err(singular(omega));
            }
        }
        Ok(())
    }

    /// [`HarmonicSolver::solve`] at every harmonic i of angular frequency
    /// `omegas[i]`, the forces and responses in rows of `omegas.len()`
    /// harmonics (row d for DOF d, real parts in `re`, imaginary in `im`),
    /// sixteen harmonics at a time through each part's
    /// elimination in a fixed order. The results agree with
    /// [`HarmonicSolver::solve`] up to round-off (the order of elimination
    /// differs) and do not depend on how the harmonics are grouped.
    pub fn solve_harmonics(
        &self,
        omegas: &[f64],
        re: &mut [f64],
        im: &mut [f64],
    ) -> Result<(), SimError> {
        struct Solve<'a>(&'a HarmonicSolver, &'a [f64], &'a mut [f64], &'a mut [f64]);
        impl lanes::Kernel for Solve<'_> {
            type Output = Result<(), SimError>;
            #[inline(always)]
            fn run(self) -> Self::Output {
                self.0.solve_harmonics_here(self.1, self.2, self.3)
            }
        }
        lanes::on_widest_unit(Solve(self, omegas, re, im))
    }

    /// [`HarmonicSolver::solve_harmonics`], compiled where it is called.
    #[inline(always)]
    fn solve_harmonics_here(
        &self,
        omegas: &[f64],
        re: &mut [f64],
        im: &mut [f64],
    ) -> Result<(), SimError> {
        let count = omegas.len();
        let zero = [0.0; HARMONIC_LANES];
        let (mut a_re, mut a_im) = (Vec::new(), Vec::new());
        let mut work = Vec::new();
        for (part, elimination) in self.parts.iter().zip(&self.eliminations) {
            let n = part.dofs.len();
            // Row of the whole model that holds position p of the elimination.
            let rows: Vec<usize> = elimination.order.iter().map(|&i| part.dofs[i]).collect();
            let mut b_re = vec![zero; n];
            let mut b_im = vec![zero; n];
            let mut fallback =
                vec![Complex64::new(0.0, 0.0); part.dofs.iter().max().map_or(0, |&d| d + 1)];
            for start in (0..count).step_by(HARMONIC_LANES) {
                let lanes = HARMONIC_LANES.min(count - start);
                // Lanes past the last harmonic repeat its frequency with no
                // force; their results are dropped.
                let omega: Lanes = std::array::from_fn(|h| omegas[start + h.min(lanes - 1)]);
                for (p, &row) in rows.iter().enumerate() {
                    let at = row * count + start;
                    // A whole group is a copy of known length, which the
                    // compiler makes moves instead of a call to memcpy.
                    if lanes == HARMONIC_LANES {
                        b_re[p].copy_from_slice(&re[at..at + HARMONIC_LANES]);
                        b_im[p].copy_from_slice(&im[at..at + HARMONIC_LANES]);
                        continue;
                    }
                    (b_re[p], b_im[p]) = (zero, zero);
                    b_re[p][..lanes].copy_from_slice(&re[at..at + lanes]);
                    b_im[p][..lanes].copy_from_slice(&im[at..at + lanes]);
                }
                let regular =
                    elimination.solve(&omega, [&mut a_re, &mut a_im], [&mut b_re, &mut b_im]);
                let solved = regular[..lanes].iter().all(|&r| r);
                for (p, &row) in rows.iter().enumerate() {
                    let at = row * count + start;
                    if solved && lanes == HARMONIC_LANES {
                        re[at..at + HARMONIC_LANES].copy_from_slice(&b_re[p]);
                        im[at..at + HARMONIC_LANES].copy_from_slice(&b_im[p]);
                        continue;
                    }
                    let (out_re, out_im) = (&mut re[at..at + lanes], &mut im[at..at + lanes]);
                    if solved {
                        out_re.copy_from_slice(&b_re[p][..lanes]);
                        out_im.copy_from_slice(&b_im[p][..lanes]);
                        continue;
                    }
                    for (h, &ok) in regular[..lanes].iter().enumerate() {
                        if ok {
                            out_re[h] = b_re[p][h];
                            out_im[h] = b_im[p][h];
                        }
                    }
                }
                // The harmonics whose elimination was not regular, solved
                // again with pivoting from their forces (left in place).
                let unsolved = regular[..lanes].iter().enumerate().filter(|(_, ok)| !**ok);
                for (h, _) in unsolved {
                    let i = start + h;
                    for &row in &part.dofs {
                        fallback[row] = Complex64::new(re[row * count + i], im[row * count + i]);
                    }
                    if !part.solve(omegas[i], &mut fallback, &mut work) {
                        return Err(singular(omegas[i]));
                    }
                    for &row in &part.dofs {
                        re[row * count + i] = fallback[row].re;
                        im[row * count + i] = fallback[row].im;
                    }
                }
            }
        }
        Ok(())
    }
}

/// Harmonics that [`HarmonicSolver::solve_harmonics`] solves side by side:
/// every step of an elimination in a fixed order is the same for all of
/// them, so each runs over this many lanes at once, which the processor
/// does several at a time.
const HARMONIC_LANES: usize = 16;

/// One number per harmonic of a group of [`HARMONIC_LANES`].
type Lanes = [f64; HARMONIC_LANES];

/// A pivot smaller than this share of the largest entry below it in its
/// column sends the harmonic to the pivoting solve (threshold pivoting's
/// usual test, which bounds the growth of the entries as partial
/// pivoting does, by `1 + 1/threshold` a step).
const PIVOT_THRESHOLD: f64 = 0.1;

/// A subsystem's elimination in an order fixed once (minimum degree on the
/// pattern of M, C and K), without pivoting and skipping the entries that
/// stay zero, for many harmonics at once.
///
/// Why no pivoting is safe here: taken in any order, the leading blocks of
/// `K − ω² M + iω C` are `K_s − ω² M_s + iω C_s` with `C_s` a principal block
/// of C. When C is positive definite (every DOF reached by a damper), no
/// such block is singular at ω > 0 (`xᴴ D x` has the imaginary part
/// `ω xᴴ C x > 0`), so no pivot of the fixed order vanishes. Where one
/// still comes out small beside the entries below it (see
/// [`PIVOT_THRESHOLD`]; an undamped model near a resonance, say), that
/// harmonic is solved again with partial pivoting ([`Restricted::solve`]),
/// so the result never rests on the order being lucky.
#[derive(Clone, Debug, PartialEq)]
struct OrderedElimination {
    /// `order[p]`: the part's local DOF eliminated p-th.
    order: Vec<usize>,
    /// Per position p, the later positions j > p whose entries (p, j) and
    /// (j, p) are non-zero once the positions before p are eliminated.
    later: Vec<Vec<usize>>,
    /// The entries of the reordered matrix that start non-zero: position
    /// `p·n + q` with its stiffness, mass and damping.
    entries: Vec<(usize, f64, f64, f64)>,
    /// Positions `p·n + q` that start zero and fill in.
    fills: Vec<usize>,
}

impl OrderedElimination {
    fn new(part: &Restricted) -> Self {
        let n = part.dofs.len();
        let nonzero = |i: usize, j: usize| {
            [&part.stiffness, &part.mass, &part.damping]
                .iter()
                .any(|m| m[i * n + j] != 0.0 || m[j * n + i] != 0.0)
        };
        let mut linked: Vec<Vec<bool>> = (0..n)
            .map(|i| (0..n).map(|j| i != j && nonzero(i, j)).collect())
            .collect();
        let mut done = vec![false; n];
        let mut order = Vec::with_capacity(n);
        for _ in 0..n {
            // The DOF with the fewest links left (the lowest on a tie): its
            // elimination fills in the fewest entries.
            let degree = |i: usize| (0..n).filter(|&j| !done[j] && linked[i][j]).count();
            let Some(next) = (0..n).filter(|&i| !done[i]).min_by_key(|&i| degree(i)) else {
                break;
            };
            let neighbours: Vec<usize> = (0..n).filter(|&j| !done[j] && linked[next][j]).collect();
            for &a in &neighbours {
                for &b in &neighbours {
                    if a != b {
                        linked[a][b] = true;
                    }
                }
            }
            done[next] = true;
            order.push(next);
        }
        let position: Vec<usize> = {
            let mut position = vec![0; n];
            for (p, &i) in order.iter().enumerate() {
                position[i] = p;
            }
            position
        };
        let later: Vec<Vec<usize>> = (0..n)
            .map(|p| {
                let mut after: Vec<usize> = (0..n)
                    .filter(|&j| linked[order[p]][j] && position[j] > p)
                    .map(|j| position[j])
                    .collect();
                after.sort_unstable();
                after
            })
            .collect();
        let entries: Vec<(usize, f64, f64, f64)> = (0..n)
            .flat_map(|p| (0..n).map(move |q| (p, q)))
            .filter_map(|(p, q)| {
                let (i, j) = (order[p], order[q]);
                let index = i * n + j;
                let values = (part.stiffness[index], part.mass[index], part.damping[index]);
                (values != (0.0, 0.0, 0.0)).then_some((p * n + q, values.0, values.1, values.2))
            })
            .collect();
        let set: Vec<usize> = entries
            .iter()
            .map(|e: &(usize, f64, f64, f64)| e.0)
            .collect();
        // The diagonal too: a DOF with nothing on it (no mass, spring or
        // damper) must read zero, not the scratch's last contents, and so
        // fail its pivot.
        let fills = (0..n)
            .flat_map(|p| {
                let off_diagonal = later[p].iter().flat_map(move |&j| [p * n + j, j * n + p]);
                std::iter::once(p * n + p).chain(off_diagonal)
            })
            .filter(|index| !set.contains(index))
            .collect();
        Self {
            order,
            later,
            entries,
            fills,
        }
    }

    /// Solves `D(ω_h) x_h = b_h` for the harmonics of one group: `omega`
    /// per lane, `b` the right-hand sides by position (real and imaginary
    /// parts), replaced by x. `a` is scratch for the n² matrix entries.
    /// Returns per lane whether its elimination stayed regular (see
    /// [`PIVOT_SHARE`]).
    #[inline(always)]
    fn solve(
        &self,
        omega: &Lanes,
        [a_re, a_im]: [&mut Vec<Lanes>; 2],
        [b_re, b_im]: [&mut [Lanes]; 2],
    ) -> [bool; HARMONIC_LANES] {
        let n = self.order.len();
        let zero = [0.0; HARMONIC_LANES];
        // Entries that start zero and fill in are zeroed by `fills`; the
        // others are set here.
        a_re.resize(n * n, zero);
        a_im.resize(n * n, zero);
        for &index in &self.fills {
            a_re[index] = zero;
            a_im[index] = zero;
        }
        let omega_squared: Lanes = std::array::from_fn(|h| omega[h] * omega[h]);
        for &(index, k, m, c) in &self.entries {
            for (entry, &w2) in a_re[index].iter_mut().zip(&omega_squared) {
                *entry = k - w2 * m;
            }
            for (entry, &w) in a_im[index].iter_mut().zip(omega) {
                *entry = w * c;
            }
        }
        // Per lane the smallest margin of a pivot's squared size over the
        // threshold's share of the largest below it: not positive when a
        // pivot was too small.
        let mut margin = [f64::INFINITY; HARMONIC_LANES];
        for p in 0..n {
            let pivot = p * n + p;
            let mut below = zero;
            for &i in &self.later[p] {
                let (x_re, x_im) = (&a_re[i * n + p], &a_im[i * n + p]);
                for h in 0..HARMONIC_LANES {
                    below[h] = below[h].max(x_re[h] * x_re[h] + x_im[h] * x_im[h]);
                }
            }
            // The pivot is only needed again as a divisor: keep its
            // inverse in its place.
            let (pivot_re, pivot_im) = (&mut a_re[pivot], &mut a_im[pivot]);
            for h in 0..HARMONIC_LANES {
                let (re, im) = (pivot_re[h], pivot_im[h]);
                let size = re * re + im * im;
                // An overflowing size would give a zero inverse that
                // passes the finite check: it fails here instead.
                let share = if size < f64::INFINITY {
                    size - PIVOT_THRESHOLD * PIVOT_THRESHOLD * below[h]
                } else {
                    f64::NEG_INFINITY
                };
                margin[h] = margin[h].min(share);
                let scale = 1.0 / size;
                pivot_re[h] = re * scale;
                pivot_im[h] = -im * scale;
            }
            let (inv_re, inv_im) = (a_re[pivot], a_im[pivot]);
            let (b_top_re, b_rest_re) = b_re.split_at_mut(p + 1);
            let (b_top_im, b_rest_im) = b_im.split_at_mut(p + 1);
            let (bp_re, bp_im) = (&b_top_re[p], &b_top_im[p]);
            for &i in &self.later[p] {
                let (top_re, rows_re) = a_re.split_at_mut(i * n);
                let (top_im, rows_im) = a_im.split_at_mut(i * n);
                let (row_re, row_im) = (&mut rows_re[..n], &mut rows_im[..n]);
                let (pivot_re, pivot_im) = (&top_re[p * n..p * n + n], &top_im[p * n..p * n + n]);
                // The factor a_ip / a_pp.
                let mut f_re = zero;
                let mut f_im = zero;
                for h in 0..HARMONIC_LANES {
                    let (x, y) = (row_re[p][h], row_im[p][h]);
                    f_re[h] = x * inv_re[h] - y * inv_im[h];
                    f_im[h] = x * inv_im[h] + y * inv_re[h];
                }
                for &j in &self.later[p] {
                    let (u_re, u_im) = (&pivot_re[j], &pivot_im[j]);
                    let (t_re, t_im) = (&mut row_re[j], &mut row_im[j]);
                    for h in 0..HARMONIC_LANES {
                        t_re[h] -= f_re[h] * u_re[h] - f_im[h] * u_im[h];
                        t_im[h] -= f_re[h] * u_im[h] + f_im[h] * u_re[h];
                    }
                }
                let (t_re, t_im) = (&mut b_rest_re[i - p - 1], &mut b_rest_im[i - p - 1]);
                for h in 0..HARMONIC_LANES {
                    t_re[h] -= f_re[h] * bp_re[h] - f_im[h] * bp_im[h];
                    t_im[h] -= f_re[h] * bp_im[h] + f_im[h] * bp_re[h];
                }
            }
        }
        // Zero where every result is finite (0·x), NaN where one is not.
        let mut finite = zero;
        for p in (0..n).rev() {
            let (mut sum_re, mut sum_im) = (b_re[p], b_im[p]);
            for &j in &self.later[p] {
                let (u_re, u_im) = (&a_re[p * n + j], &a_im[p * n + j]);
                let (x_re, x_im) = (&b_re[j], &b_im[j]);
                for h in 0..HARMONIC_LANES {
                    sum_re[h] -= u_re[h] * x_re[h] - u_im[h] * x_im[h];
                    sum_im[h] -= u_re[h] * x_im[h] + u_im[h] * x_re[h];
                }
            }
            let (inv_re, inv_im) = (&a_re[p * n + p], &a_im[p * n + p]);
            let (out_re, out_im) = (&mut b_re[p], &mut b_im[p]);
            for h in 0..HARMONIC_LANES {
                let (x_re, x_im) = (
                    sum_re[h] * inv_re[h] - sum_im[h] * inv_im[h],
                    sum_re[h] * inv_im[h] + sum_im[h] * inv_re[h],
                );
                out_re[h] = x_re;
                out_im[h] = x_im;
                finite[h] += x_re * 0.0 + x_im * 0.0;
            }
        }
        std::array::from_fn(|h| margin[h] > 0.0 && finite[h] == 0.0)
    }
}

/// Rows of a subsystem that the stepper updates together: a short
/// fixed-length accumulator that the compiler keeps in a vector register.
const LANES: usize = 4;
/// Most groups of [`LANES`] rows that one pass over the columns updates
/// (eight vector registers of accumulators).
const SLAB: usize = 4;

/// One subsystem of [`Discretised`].
#[derive(Clone, Debug, PartialEq)]
struct StepPart {
    /// The subsystem's DOFs; its s = 2·len states are `[q; q̇]` of these.
    dofs: Vec<usize>,
    /// Positions in the input vector f of the m inputs that drive it.
    inputs: Vec<usize>,
    /// Offset of its states in the shifted state.
    offset: usize,
    /// Γ₂ (s × m).
    hold: DMatrix<f64>,
    /// Where the columns of Φ^L find their factor in the shifted state:
    /// the subsystem's own states.
    power_index: Vec<usize>,
    /// Where the B·m columns of `[Φ^{B−1} H, …, H]` (B = max_block) find
    /// theirs, with the inputs of a block of L steps taken as the last L of
    /// B slots of the whole input vector f: column `b·m + c` multiplies
    /// entry `b·len(f) + inputs[c]`.
    gain_index: Vec<usize>,
    /// B.
    max_block: usize,
    /// The length of the whole input vector f.
    all_inputs: usize,
    /// Where the 2m columns of `[P₀ | P₁]` find theirs in `[f₀ | f_B]`:
    /// entry `inputs[c]` and `all_inputs + inputs[c]`.
    ramp_index: Vec<usize>,
    /// Its rows, [`SLAB`] groups at a time.
    slabs: Vec<Slab>,
}

/// Rows `row0..row0 + groups·LANES` of a subsystem's matrices (rows past
/// its s states are zero), column by column.
#[derive(Clone, Debug, PartialEq)]
struct Slab {
    row0: usize,
    groups: usize,
    /// Φ^L for L = 1..=B, s columns each.
    powers: Vec<f64>,
    /// The B·m columns of `[Φ^{B−1} H, …, H]`.
    gains: Vec<f64>,
    /// The 2m columns of `[P₀ | P₁]`: a block of B steps whose inputs run
    /// linearly from f₀ to the next block's first input f_B adds
    /// `P₀ f₀ + P₁ f_B` (see [`Discretised::advance_ramp`]).
    ramp: Vec<f64>,
}

impl StepPart {
    fn states(&self) -> usize {
        2 * self.dofs.len()
    }

    /// Index in the state vector `[q; q̇]` of the whole model of local state i.
    fn global(&self, i: usize, dofs: usize) -> usize {
        let n = self.dofs.len();
        if i < n {
            self.dofs[i]
        } else {
            dofs + self.dofs[i - n]
        }
    }

    /// `(Γ₂ f)_i`.
    fn held(&self, i: usize, f: &[f64]) -> f64 {
        self.inputs
            .iter()
            .enumerate()
            .map(|(c, &input)| self.hold[(i, c)] * f[input])
            .sum()
    }

    /// One slab of `Φ^L x̃ + Σ_k Φ^{L−1−k} H f_{n+k}` into `out`, for the
    /// shifted state `state` and the block's inputs `forces`.
    #[inline(always)]
    fn slab<const G: usize>(
        &self,
        slab: &Slab,
        state: &[f64],
        forces: &[f64],
        steps: usize,
        out: &mut [f64],
    ) {
        let height = G * LANES;
        // A block of L steps takes the last L slots: columns Φ^{L−1} H, …, H.
        let skip = (self.max_block - steps) * self.inputs.len();
        let offset = (self.max_block - steps) * self.all_inputs;
        let inputs = Columns {
            columns: &slab.gains[skip * height..],
            index: &self.gain_index[skip..],
            values: forces,
            offset,
        };
        self.combine::<G>(slab, state, steps, inputs, out);
    }

    /// One slab of `Φ^B x̃ + P₀ f₀ + P₁ f_B` into `out` for `ends` =
    /// `[f₀ | f_B]` (see [`Discretised::advance_ramp`]).
    #[inline(always)]
    fn slab_ramp<const G: usize>(&self, slab: &Slab, state: &[f64], ends: &[f64], out: &mut [f64]) {
        let inputs = Columns {
            columns: &slab.ramp,
            index: &self.ramp_index,
            values: ends,
            offset: 0,
        };
        self.combine::<G>(slab, state, self.max_block, inputs, out);
    }

    /// One slab of `Φ^L x̃ + Σ_j column_j · value_j` into `out`.
    #[inline(always)]
    fn combine<const G: usize>(
        &self,
        slab: &Slab,
        state: &[f64],
        steps: usize,
        inputs: Columns<'_>,
        out: &mut [f64],
    ) {
        let s = self.states();
        let height = G * LANES;
        // Column j takes its factor from values[index[j] − offset].
        let accumulate = |columns: &[f64], index: &[usize], values: &[f64], offset: usize| {
            let mut acc = [[0.0; LANES]; G];
            for (column, &i) in columns.chunks_exact(height).zip(index) {
                let value = values[i - offset];
                let (lanes, _) = column.as_chunks::<LANES>();
                for (a, c) in acc.iter_mut().zip(lanes) {
                    for (a, c) in a.iter_mut().zip(c) {
                        *a += c * value;
                    }
                }
            }
            acc
        };
        // Two independent sums, the state's and the inputs', so that the
        // processor can work on both at once.
        let powers = &slab.powers[(steps - 1) * s * height..steps * s * height];
        let from_state = accumulate(powers, &self.power_index, state, 0);
        let from_inputs = accumulate(inputs.columns, inputs.index, inputs.values, inputs.offset);
        let sums = from_state
            .as_flattened()
            .iter()
            .zip(from_inputs.as_flattened());
        for (o, (a, b)) in out[slab.row0..slab.row0 + height].iter_mut().zip(sums) {
            *o = a + b;
        }
    }
}

/// Input columns of a slab and where each finds its factor:
/// `values[index[j] − offset]`.
struct Columns<'a> {
    columns: &'a [f64],
    index: &'a [usize],
    values: &'a [f64],
    offset: usize,
}

/// Rows `row0..row0 + height` of the matrix (zero past its last row),
/// column by column.
fn rows_of(matrix: &DMatrix<f64>, row0: usize, height: usize) -> Vec<f64> {
    let mut out = Vec::with_capacity(height * matrix.ncols());
    for column in matrix.column_iter() {
        out.extend((row0..row0 + height).map(|r| if r < matrix.nrows() { column[r] } else { 0.0 }));
    }
    out
}

/// The state of a time-stepping run: the shifted state, and scratch.
#[derive(Clone, Debug, PartialEq)]
pub struct Stepping {
    /// `[x̃ | scratch]`.
    values: Vec<f64>,
    states: usize,
}

impl Stepping {
    /// The shifted state x̃, subsystem by subsystem (see
    /// [`Discretised::shifted_output`]).
    pub fn shifted(&self) -> &[f64] {
        &self.values[..self.states]
    }
}

/// The exact first-order-hold discretisation of `M q̈ + C q̇ + K q = E f`,
/// advanced in blocks on the shifted state (see the module doc).
#[derive(Clone, Debug, PartialEq)]
pub struct Discretised {
    dofs: usize,
    inputs: usize,
    max_block: usize,
    parts: Vec<StepPart>,
    /// Rows of the largest subsystem, rounded up to whole slabs.
    scratch: usize,
    /// Step (s).
    pub step_s: f64,
}

impl Discretised {
    /// Discretises `[M, C, K]` with step `step_s`; `forced` lists the DOFs
    /// that the input vector f drives (E has a 1 in row `forced[i]`,
    /// column i). [`Discretised::advance`] takes up to `max_block` (at
    /// least 1) steps at a time.
    pub fn new(
        matrices: [&DMatrix<f64>; 3],
        forced: &[usize],
        step_s: f64,
        max_block: usize,
    ) -> Result<Self, SimError> {
        let [mass, damping, stiffness] = matrices;
        let max_block = max_block.max(1);
        let dofs = mass.nrows();
        let mut parts = Vec::new();
        let mut offset = 0;
        let mut scratch = 0;
        for part_dofs in subsystems(mass, damping, stiffness) {
            let inputs: Vec<usize> = (0..forced.len())
                .filter(|&c| part_dofs.contains(&forced[c]))
                .collect();
            let slot_of = |b: usize, c: usize| b * forced.len() + inputs[c];
            let m = inputs.len();
            let gain_index = (0..max_block * m).map(|j| slot_of(j / m, j % m)).collect();
            let s = 2 * part_dofs.len();
            let (slabs, hold) =
                discretise_part(matrices, &part_dofs, &inputs, forced, step_s, max_block)?;
            let ramp_index = inputs
                .iter()
                .copied()
                .chain(inputs.iter().map(|&c| forced.len() + c))
                .collect();
            scratch = slabs
                .iter()
                .map(|b| b.row0 + b.groups * LANES)
                .fold(scratch, usize::max);
            parts.push(StepPart {
                dofs: part_dofs,
                inputs,
                offset,
                hold,
                power_index: (offset..offset + s).collect(),
                gain_index,
                max_block,
                all_inputs: forced.len(),
                ramp_index,
                slabs,
            });
            offset += s;
        }
        Ok(Self {
            dofs,
            inputs: forced.len(),
            max_block,
            parts,
            scratch,
            step_s,
        })
    }

    /// Length of the state vector `[q; q̇]`.
    pub fn states(&self) -> usize {
        2 * self.dofs
    }

    /// Length of the input vector f.
    pub fn inputs(&self) -> usize {
        self.inputs
    }

    /// The most steps one [`Discretised::advance`] takes.
    pub fn max_block(&self) -> usize {
        self.max_block
    }

    /// Starts a run from the state `x = [q; q̇]` under the input `f` of
    /// the same instant.
    pub fn start(&self, x: &[f64], f: &[f64]) -> Stepping {
        let states = self.states();
        let mut values = vec![0.0; states + self.scratch];
        for part in &self.parts {
            for i in 0..part.states() {
                values[part.offset + i] = x[part.global(i, self.dofs)] - part.held(i, f);
            }
        }
        Stepping { values, states }
    }

    /// The state `x = [q; q̇]` of a run whose latest input is `f`.
    pub fn state(&self, run: &Stepping, f: &[f64]) -> Vec<f64> {
        let mut x = vec![0.0; self.states()];
        for part in &self.parts {
            for i in 0..part.states() {
                x[part.global(i, self.dofs)] = run.values[part.offset + i] + part.held(i, f);
            }
        }
        x
    }

    /// A linear output `y = a·x + b·f` of the state and the input as
    /// `y = ã·x̃ + b̃·f` of the shifted state [`Stepping::shifted`]:
    /// returns (ã, b̃).
    pub fn shifted_output(&self, state_row: &[f64], force_row: &[f64]) -> (Vec<f64>, Vec<f64>) {
        let mut a = vec![0.0; self.states()];
        let mut b = force_row.to_vec();
        for part in &self.parts {
            for i in 0..part.states() {
                let r = state_row[part.global(i, self.dofs)];
                a[part.offset + i] = r;
                for (c, &input) in part.inputs.iter().enumerate() {
                    b[input] += r * part.hold[(i, c)];
                }
            }
        }
        (a, b)
    }

    /// Advances a run by [`Discretised::max_block`] steps whose inputs are
    /// linear in time: `f_k = (1 − k/B) f₀ + (k/B) f_B` for `ends` =
    /// `[f₀ | f_B]`, f_B the input of the instant after the block. The same as
    /// [`Discretised::advance`] with those inputs, up to round-off, for
    /// one product with `[Φ^B | P₀ | P₁]` instead of B with the gains.
    pub fn advance_ramp(&self, run: &mut Stepping, ends: &[f64]) {
        struct Ramp<'a>(&'a Discretised, &'a mut Stepping, &'a [f64]);
        impl lanes::Kernel for Ramp<'_> {
            type Output = ();
            #[inline(always)]
            fn run(self) {
                self.0.advance_ramp_here(self.1, self.2)
            }
        }
        lanes::on_widest_unit(Ramp(self, run, ends))
    }

    /// [`Discretised::advance_ramp`], compiled where it is called.
    #[inline(always)]
    fn advance_ramp_here(&self, run: &mut Stepping, ends: &[f64]) {
        let (state, scratch) = run.values.split_at_mut(self.states());
        for part in &self.parts {
            for slab in &part.slabs {
                match slab.groups {
                    1 => part.slab_ramp::<1>(slab, state, ends, scratch),
                    2 => part.slab_ramp::<2>(slab, state, ends, scratch),
                    3 => part.slab_ramp::<3>(slab, state, ends, scratch),
                    _ => part.slab_ramp::<SLAB>(slab, state, ends, scratch),
                }
            }
            let s = part.states();
            state[part.offset..part.offset + s].copy_from_slice(&scratch[..s]);
        }
    }

    /// Advances a run by `steps` steps (at most [`Discretised::max_block`])
    /// given the inputs of the first `steps` instants: `forces` holds
    /// f_n, …, f_{n+steps−1}, one after the other.
    pub fn advance(&self, run: &mut Stepping, steps: usize, forces: &[f64]) {
        struct Advance<'a>(&'a Discretised, &'a mut Stepping, usize, &'a [f64]);
        impl lanes::Kernel for Advance<'_> {
            type Output = ();
            #[inline(always)]
            fn run(self) {
                self.0.advance_here(self.1, self.2, self.3)
            }
        }
        lanes::on_widest_unit(Advance(self, run, steps, forces))
    }

    /// [`Discretised::advance`], compiled where it is called.
    #[inline(always)]
    fn advance_here(&self, run: &mut Stepping, steps: usize, forces: &[f64]) {
        let steps = steps.min(self.max_block);
        if steps == 0 {
            return;
        }
        let (state, scratch) = run.values.split_at_mut(self.states());
        for part in &self.parts {
            for slab in &part.slabs {
                match slab.groups {
                    1 => part.slab::<1>(slab, state, forces, steps, scratch),
                    2 => part.slab::<2>(slab, state, forces, steps, scratch),
                    3 => part.slab::<3>(slab, state, forces, steps, scratch),
                    _ => part.slab::<SLAB>(slab, state, forces, steps, scratch),
                }
            }
            let s = part.states();
            state[part.offset..part.offset + s].copy_from_slice(&scratch[..s]);
        }
    }
}

/// The exact first-order-hold matrices `(Φ, Γ₁, Γ₂)` of
/// `M q̈ + C q̇ + K q = E f` for `[M, C, K]` and the step `step_s`, the
/// state `[q; q̇]` and `forced` as in [`Discretised::new`]: blocks of the
/// exponential of the augmented matrix (see the module doc).
pub fn hold_matrices(
    [mass, damping, stiffness]: [&DMatrix<f64>; 3],
    forced: &[usize],
    step_s: f64,
) -> Result<[DMatrix<f64>; 3], SimError> {
    let n = mass.nrows();
    let m = forced.len();
    let s = 2 * n;
    let inv_mass = crate::vehicle::inverse_of_mass(mass)?;
    let mk = &inv_mass * stiffness;
    let mc = &inv_mass * damping;
    let size = s + 2 * m;
    let mut aug = DMatrix::<f64>::zeros(size, size);
    for i in 0..n {
        aug[(i, n + i)] = step_s;
        for j in 0..n {
            aug[(n + i, j)] = -mk[(i, j)] * step_s;
            aug[(n + i, n + j)] = -mc[(i, j)] * step_s;
        }
        for (col, &dof) in forced.iter().enumerate() {
            aug[(n + i, s + col)] = inv_mass[(i, dof)] * step_s;
        }
    }
    for col in 0..m {
        aug[(s + col, s + m + col)] = 1.0;
    }
    let e = aug.exp();
    if e.iter().any(|x| !x.is_finite()) {
        return Err(SimError::Numerical {
            stage: "matrix exponential of the state matrix",
        });
    }
    Ok([
        e.view((0, 0), (s, s)).into_owned(),
        e.view((0, s), (s, m)).into_owned(),
        e.view((0, s + m), (s, m)).into_owned(),
    ])
}

/// The slabs and Γ₂ of one subsystem: its hold matrices, then the powers
/// of Φ and the block gains.
fn discretise_part(
    matrices: [&DMatrix<f64>; 3],
    dofs: &[usize],
    inputs: &[usize],
    forced: &[usize],
    step_s: f64,
    max_block: usize,
) -> Result<(Vec<Slab>, DMatrix<f64>), SimError> {
    let n = dofs.len();
    let m = inputs.len();
    let s = 2 * n;
    let local = |matrix: &DMatrix<f64>| DMatrix::from_fn(n, n, |i, j| matrix[(dofs[i], dofs[j])]);
    let [mass, damping, stiffness] = matrices.map(local);
    // Each input drives a DOF of the subsystem (that is how it was chosen).
    let local_forced: Vec<usize> = inputs
        .iter()
        .filter_map(|&input| dofs.iter().position(|&d| d == forced[input]))
        .collect();
    let [phi, gamma1, gamma2] =
        hold_matrices([&mass, &damping, &stiffness], &local_forced, step_s)?;

    // Φ^L for L = 1..=B, and Φ^j H for j = 0..B stored from j = B − 1 down.
    let mut powers = vec![phi.clone()];
    let mut step_gains = vec![&phi * &gamma2 + gamma1 - &gamma2];
    for _ in 1..max_block {
        let next_power = &phi * &powers[powers.len() - 1];
        let next_gain = &phi * &step_gains[step_gains.len() - 1];
        powers.push(next_power);
        step_gains.push(next_gain);
    }
    let mut gains = DMatrix::<f64>::zeros(s, max_block * m);
    for (j, g) in step_gains.iter().rev().enumerate() {
        gains.columns_mut(j * m, m).copy_from(g);
    }
    // Step k of a block takes f_k = (1 − k/B) f₀ + (k/B) f_B through
    // Φ^{B−1−k} H.
    let mut ramp = DMatrix::<f64>::zeros(s, 2 * m);
    for (k, gain) in step_gains.iter().rev().enumerate() {
        let share = k as f64 / max_block as f64;
        let mut from = ramp.columns_mut(0, m);
        from += gain * (1.0 - share);
        let mut to = ramp.columns_mut(m, m);
        to += gain * share;
    }
    let all_finite = powers
        .iter()
        .chain([&gains])
        .all(|p| p.iter().all(|x| x.is_finite()))
        && ramp.iter().all(|x| x.is_finite());
    if !all_finite {
        return Err(SimError::Numerical {
            stage: "powers of the transition matrix",
        });
    }
    let groups = s.div_ceil(LANES);
    let slabs = (0..groups)
        .step_by(SLAB)
        .map(|g0| {
            let groups = SLAB.min(groups - g0);
            let (row0, height) = (g0 * LANES, groups * LANES);
            Slab {
                row0,
                groups,
                powers: powers
                    .iter()
                    .flat_map(|p| rows_of(p, row0, height))
                    .collect(),
                gains: rows_of(&gains, row0, height),
                ramp: rows_of(&ramp, row0, height),
            }
        })
        .collect();
    Ok((slabs, gamma2))
}

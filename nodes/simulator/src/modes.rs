//! The vehicle's rigid-body modes, each with three figures that a damped
//! multi-body system keeps apart:
//!
//! * the **undamped natural frequency** `f_n`, an eigenvalue `ω²` of
//!   `K φ = ω² M φ` (the figure of a vehicle data sheet);
//! * the **damped frequency** `f_d = Im λ / 2π` at which the mode really
//!   oscillates, λ its eigenvalue of the state matrix
//!   `A = [0, I; −M⁻¹K, −M⁻¹C]`;
//! * the **damping ratio** `ζ = −Re λ / |λ|`.
//!
//! With damping that is not proportional to M and K (the car body's
//! dampers sit elsewhere than its springs' mass ratio would put them),
//! `|λ|` is neither `2π f_n` nor `2π f_d`: at ζ ≈ 0.5 the three differ by
//! tens of percent, so each is given under its own name.
//!
//! A mode is named after the motion that holds most of its kinetic energy
//! `φ_i² M_ii` in its undamped shape φ; the two bogies' bounce is split into
//! the in-phase mode (the bogies move together, with the car body's bounce)
//! and the anti-phase one (with its pitch). Each eigenvalue λ is matched to
//! the undamped mode its shape x (the null vector of `λ²M + λC + K`) projects
//! on most, `|φᵀ M x|²`; modes of one frequency (the two bogies' pitch) are
//! matched as one. A mode matched to a complex pair oscillates; one matched
//! only to real eigenvalues is **overdamped**: no damped frequency, and
//! `ζ = −(λ₁ + λ₂) / (2√(λ₁λ₂)) ≥ 1` from the slowest and the fastest of its
//! roots (exact for a mode that couples to no other, as a bogie's pitch).
//! Where several modes share a name the lowest is reported.

use nalgebra::{DMatrix, DVector};
use num_complex::Complex64;
use serde::{Deserialize, Serialize};

use crate::error::SimError;
use crate::params::{Load, ModelKind, Suspension, VehicleParams};
use crate::vehicle::{
    BENDING, BODY_BOUNCE, BODY_PITCH, BODY_ROLL, CheckedVehicle, FRONT_BOGIE, Model, REAR_BOGIE,
    inverse_of_mass,
};

/// The motions a mode is named after, in report order.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Motion {
    /// Car-body bounce.
    BodyBounce,
    /// Car-body pitch.
    BodyPitch,
    /// Car-body roll.
    BodyRoll,
    /// Both bogie frames bouncing together.
    BogieBounceInPhase,
    /// The bogie frames bouncing against each other.
    BogieBounceAntiPhase,
    /// Bogie-frame pitch.
    BogiePitch,
    /// Bogie-frame roll.
    BogieRoll,
    /// Car-body bending (model `flexible`).
    Bending,
}

impl Motion {
    /// Every motion, in report order.
    pub const ALL: [Motion; 8] = [
        Motion::BodyBounce,
        Motion::BodyPitch,
        Motion::BodyRoll,
        Motion::BogieBounceInPhase,
        Motion::BogieBounceAntiPhase,
        Motion::BogiePitch,
        Motion::BogieRoll,
        Motion::Bending,
    ];

    /// A name for tables.
    pub fn label(self) -> &'static str {
        match self {
            Motion::BodyBounce => "body bounce",
            Motion::BodyPitch => "body pitch",
            Motion::BodyRoll => "body roll",
            Motion::BogieBounceInPhase => "bogie bounce, in phase",
            Motion::BogieBounceAntiPhase => "bogie bounce, anti-phase",
            Motion::BogiePitch => "bogie pitch",
            Motion::BogieRoll => "bogie roll",
            Motion::Bending => "body bending",
        }
    }
}

/// The groups of DOFs whose kinetic energy names a mode, in the order of
/// [`GROUPS`].
#[derive(Clone, Copy, PartialEq, Eq)]
enum Group {
    BodyBounce,
    BodyPitch,
    BodyRoll,
    BogieBounce,
    BogiePitch,
    BogieRoll,
    Bending,
}

const GROUPS: [Group; 7] = [
    Group::BodyBounce,
    Group::BodyPitch,
    Group::BodyRoll,
    Group::BogieBounce,
    Group::BogiePitch,
    Group::BogieRoll,
    Group::Bending,
];

impl Group {
    fn of_dof(dof: usize) -> Group {
        match dof {
            BODY_BOUNCE => Group::BodyBounce,
            BODY_PITCH => Group::BodyPitch,
            BODY_ROLL => Group::BodyRoll,
            BENDING => Group::Bending,
            d if d == FRONT_BOGIE || d == REAR_BOGIE => Group::BogieBounce,
            d if d == FRONT_BOGIE + 1 || d == REAR_BOGIE + 1 => Group::BogiePitch,
            _ => Group::BogieRoll,
        }
    }
}

/// One mode of the vehicle.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Mode {
    /// The motion it is named after.
    pub motion: Motion,
    /// Undamped natural frequency `f_n` (Hz), from M and K.
    pub natural_frequency_hz: f64,
    /// Damped frequency `Im λ / 2π` (Hz); `None` for an overdamped mode.
    pub damped_frequency_hz: Option<f64>,
    /// Damping ratio `−Re λ / |λ|` (≥ 1 when overdamped).
    pub damping_ratio: f64,
}

impl Mode {
    /// Whether the mode does not oscillate (ζ ≥ 1).
    #[must_use]
    pub fn overdamped(&self) -> bool {
        self.damped_frequency_hz.is_none()
    }
}

/// The modes of a vehicle with `suspension` at `load`, one per motion that
/// `kind`'s model has, in [`Motion::ALL`] order.
pub fn vehicle_modes(
    vehicle: &VehicleParams,
    suspension: &Suspension,
    load: Load,
    kind: ModelKind,
) -> Result<Vec<Mode>, SimError> {
    let checked = CheckedVehicle::new(vehicle, suspension, load)?;
    modes(&Model::new(&checked, kind))
}

/// An undamped mode: `ω` (rad/s) and its mass-normalised shape.
struct UndampedMode {
    omega: f64,
    shape: DVector<f64>,
    motion: Motion,
}

/// The undamped modes of (M, K), ascending; M is diagonal and positive, so
/// `M^{-1/2} K M^{-1/2}` is symmetric and its eigenvectors `u` give the
/// shapes `φ = M^{-1/2} u` with `φᵀ M φ = 1`.
fn undamped_modes(model: &Model) -> Vec<UndampedMode> {
    let n = model.dofs();
    let inv_sqrt: Vec<f64> = (0..n).map(|i| 1.0 / model.mass[(i, i)].sqrt()).collect();
    let sym = DMatrix::from_fn(n, n, |i, j| {
        model.stiffness[(i, j)] * inv_sqrt[i] * inv_sqrt[j]
    });
    let eig = nalgebra::SymmetricEigen::new(sym);
    let mut out: Vec<UndampedMode> = (0..n)
        .map(|k| {
            let u = eig.eigenvectors.column(k);
            let shape = DVector::from_fn(n, |i, _| u[i] * inv_sqrt[i]);
            UndampedMode {
                omega: eig.eigenvalues[k].max(0.0).sqrt(),
                motion: motion_of(model, &shape),
                shape,
            }
        })
        .collect();
    out.sort_by(|a, b| a.omega.total_cmp(&b.omega));
    out
}

/// The motion holding most of the kinetic energy of `shape`; the bogies'
/// bounce is in phase when both move the same way.
fn motion_of(model: &Model, shape: &DVector<f64>) -> Motion {
    let mut energy = [0.0; GROUPS.len()];
    for dof in 0..model.dofs() {
        energy[Group::of_dof(dof) as usize] += shape[dof] * shape[dof] * model.mass[(dof, dof)];
    }
    let best = energy
        .iter()
        .enumerate()
        .max_by(|a, b| a.1.total_cmp(b.1))
        .map_or(Group::BodyBounce, |(k, _)| GROUPS[k]);
    match best {
        Group::BodyBounce => Motion::BodyBounce,
        Group::BodyPitch => Motion::BodyPitch,
        Group::BodyRoll => Motion::BodyRoll,
        Group::BogiePitch => Motion::BogiePitch,
        Group::BogieRoll => Motion::BogieRoll,
        Group::Bending => Motion::Bending,
        Group::BogieBounce if shape[FRONT_BOGIE] * shape[REAR_BOGIE] >= 0.0 => {
            Motion::BogieBounceInPhase
        }
        Group::BogieBounce => Motion::BogieBounceAntiPhase,
    }
}

/// The modes of an assembled model (see the module doc).
pub fn modes(model: &Model) -> Result<Vec<Mode>, SimError> {
    let undamped = undamped_modes(model);
    let eigenvalues = state_eigenvalues(model)?;
    let scale = eigenvalues.iter().fold(0.0, |m: f64, l| m.max(l.norm()));
    // Undamped modes of one frequency (the twin bogies' pitch) form one
    // cluster: their shapes are any basis of a shared space, so an
    // eigenvalue is matched to the space, not to one of them.
    let mut cluster_of = vec![0; undamped.len()];
    for k in 1..undamped.len() {
        let same = (undamped[k].omega - undamped[k - 1].omega).abs()
            <= 1e-7 * undamped[k].omega.max(f64::MIN_POSITIVE);
        cluster_of[k] = cluster_of[k - 1] + usize::from(!same);
    }
    let clusters = cluster_of.last().map_or(0, |&c| c + 1);
    // Per cluster: its complex eigenvalues (upper half plane) with their
    // projections, and its real roots.
    let mut oscillating: Vec<Vec<(f64, Complex64)>> = vec![Vec::new(); clusters];
    let mut real_roots: Vec<Vec<f64>> = vec![Vec::new(); clusters];
    for &lambda in &eigenvalues {
        let complex = lambda.im > 1e-9 * scale;
        let real = lambda.im.abs() <= 1e-9 * scale && lambda.re < 0.0;
        if !complex && !real {
            continue;
        }
        let shape = null_vector(model, lambda);
        let mut projection = vec![0.0; clusters];
        for (k, mode) in undamped.iter().enumerate() {
            let p: Complex64 = (0..model.dofs())
                .map(|i| shape[i] * (mode.shape[i] * model.mass[(i, i)]))
                .sum();
            projection[cluster_of[k]] += p.norm_sqr();
        }
        let (best, share) = projection
            .iter()
            .enumerate()
            .max_by(|a, b| a.1.total_cmp(b.1))
            .map_or((0, 0.0), |(c, &p)| (c, p));
        if complex {
            oscillating[best].push((share, lambda));
        } else {
            real_roots[best].push(lambda.re);
        }
    }
    let mut out = Vec::new();
    for motion in Motion::ALL {
        let Some(k) = undamped.iter().position(|m| m.motion == motion) else {
            continue;
        };
        let cluster = cluster_of[k];
        let mode = &undamped[k];
        let best = oscillating[cluster]
            .iter()
            .max_by(|a, b| a.0.total_cmp(&b.0))
            .map(|&(_, lambda)| lambda);
        let (damped_frequency_hz, damping_ratio) = match best {
            Some(lambda) => (
                Some(lambda.im / std::f64::consts::TAU),
                -lambda.re / lambda.norm(),
            ),
            None => (None, overdamped_ratio(model, mode, &real_roots[cluster])),
        };
        out.push(Mode {
            motion,
            natural_frequency_hz: mode.omega / std::f64::consts::TAU,
            damped_frequency_hz,
            damping_ratio,
        });
    }
    Ok(out)
}

/// ζ of an overdamped mode from its slowest and fastest real roots; with
/// fewer than two matched, the modal estimate `φᵀ C φ / 2ω` (exact where
/// the mode couples to no other through C).
fn overdamped_ratio(model: &Model, mode: &UndampedMode, roots: &[f64]) -> f64 {
    let slowest = roots.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    let fastest = roots.iter().copied().fold(f64::INFINITY, f64::min);
    if roots.len() >= 2 && fastest < slowest {
        return -(slowest + fastest) / (2.0 * (slowest * fastest).sqrt());
    }
    let modal_damping = (&model.damping * &mode.shape).dot(&mode.shape);
    modal_damping / (2.0 * mode.omega)
}

/// The eigenvalues of the first-order form `A = [0, I; −M⁻¹K, −M⁻¹C]`.
fn state_eigenvalues(model: &Model) -> Result<Vec<Complex64>, SimError> {
    let n = model.dofs();
    let inv_mass = inverse_of_mass(&model.mass)?;
    let mk = &inv_mass * &model.stiffness;
    let mc = &inv_mass * &model.damping;
    let state = DMatrix::from_fn(2 * n, 2 * n, |i, j| match (i < n, j < n) {
        (true, true) => 0.0,
        (true, false) => f64::from(u8::from(j - n == i)),
        (false, true) => -mk[(i - n, j)],
        (false, false) => -mc[(i - n, j - n)],
    });
    let eigenvalues: Vec<Complex64> = state.complex_eigenvalues().iter().copied().collect();
    if eigenvalues
        .iter()
        .any(|l| !l.re.is_finite() || !l.im.is_finite())
    {
        return Err(SimError::Numerical {
            stage: "eigenvalues of the state matrix",
        });
    }
    Ok(eigenvalues)
}

/// The shape x of the mode of `lambda`: the right singular vector of
/// `λ²M + λC + K` with the smallest singular value.
fn null_vector(model: &Model, lambda: Complex64) -> Vec<Complex64> {
    let n = model.dofs();
    let dynamic = DMatrix::from_fn(n, n, |i, j| {
        lambda * lambda * model.mass[(i, j)]
            + lambda * model.damping[(i, j)]
            + Complex64::new(model.stiffness[(i, j)], 0.0)
    });
    let svd = dynamic.svd(false, true);
    let Some(v_t) = svd.v_t else {
        return vec![Complex64::new(0.0, 0.0); n];
    };
    let smallest = svd
        .singular_values
        .iter()
        .enumerate()
        .min_by(|a, b| a.1.total_cmp(b.1))
        .map_or(0, |(k, _)| k);
    (0..n).map(|dof| v_t[(smallest, dof)].conj()).collect()
}

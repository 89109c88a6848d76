//! The vehicle's rigid-body modes: natural frequency and damping ratio of
//! car-body bounce, pitch and roll and of bogie bounce, pitch and roll,
//! from the eigenvalues of the state matrix
//! `A = [0, I; −M⁻¹K, −M⁻¹C]`.
//!
//! An underdamped pair `λ = −ζω ± iω√(1−ζ²)` gives `f = |λ|/2π` (the
//! undamped natural frequency of the mode) and `ζ = −Re λ / |λ|`. A mode is
//! named after the motion that holds most of its kinetic energy
//! `|x_i|² M_ii`, its shape x the null vector of `λ²M + λC + K`. Where
//! several modes share a name (the two bogies' pitch, in- and anti-phase
//! bogie bounce) the lowest is reported. An overdamped mode (two real
//! eigenvalues λ₁, λ₂ of the same motion) gives `ω = √(λ₁λ₂)`,
//! `ζ = −(λ₁ + λ₂)/(2ω) ≥ 1`, from the slowest and the fastest real root of
//! its motion: exact when the twin modes of the two bogies repeat the same
//! roots (bogie pitch), an approximation when they differ (in- and
//! anti-phase bogie bounce).

use nalgebra::DMatrix;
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
    /// Bogie-frame bounce.
    BogieBounce,
    /// Bogie-frame pitch.
    BogiePitch,
    /// Bogie-frame roll.
    BogieRoll,
    /// Car-body bending (model `flexible`).
    Bending,
}

impl Motion {
    /// Every motion, in report order.
    pub const ALL: [Motion; 7] = [
        Motion::BodyBounce,
        Motion::BodyPitch,
        Motion::BodyRoll,
        Motion::BogieBounce,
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
            Motion::BogieBounce => "bogie bounce",
            Motion::BogiePitch => "bogie pitch",
            Motion::BogieRoll => "bogie roll",
            Motion::Bending => "body bending",
        }
    }

    fn of_dof(dof: usize) -> Motion {
        match dof {
            BODY_BOUNCE => Motion::BodyBounce,
            BODY_PITCH => Motion::BodyPitch,
            BODY_ROLL => Motion::BodyRoll,
            BENDING => Motion::Bending,
            d if d == FRONT_BOGIE || d == REAR_BOGIE => Motion::BogieBounce,
            d if d == FRONT_BOGIE + 1 || d == REAR_BOGIE + 1 => Motion::BogiePitch,
            _ => Motion::BogieRoll,
        }
    }
}

/// One mode of the vehicle.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Mode {
    /// The motion it is named after.
    pub motion: Motion,
    /// Undamped natural frequency (Hz).
    pub frequency_hz: f64,
    /// Damping ratio (≥ 1 when overdamped).
    pub damping_ratio: f64,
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

/// The modes of an assembled model (see the module doc).
pub fn modes(model: &Model) -> Result<Vec<Mode>, SimError> {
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
    let eigenvalues = state.complex_eigenvalues();
    if eigenvalues
        .iter()
        .any(|l| !l.re.is_finite() || !l.im.is_finite())
    {
        return Err(SimError::Numerical {
            stage: "eigenvalues of the state matrix",
        });
    }
    let scale = eigenvalues.iter().fold(0.0, |m: f64, l| m.max(l.norm()));
    let mut underdamped: Vec<(Motion, Complex64)> = Vec::new();
    let mut real: Vec<(Motion, f64)> = Vec::new();
    for &lambda in eigenvalues.iter() {
        if lambda.im > 1e-9 * scale {
            underdamped.push((dominant_motion(model, lambda), lambda));
        } else if lambda.im.abs() <= 1e-9 * scale && lambda.re < 0.0 {
            real.push((dominant_motion(model, lambda), lambda.re));
        }
    }
    let mut out = Vec::new();
    for motion in Motion::ALL {
        let lowest = underdamped
            .iter()
            .filter(|(m, _)| *m == motion)
            .map(|&(_, l)| l)
            .min_by(|a, b| a.norm().total_cmp(&b.norm()));
        if let Some(lambda) = lowest {
            out.push(Mode {
                motion,
                frequency_hz: lambda.norm() / std::f64::consts::TAU,
                damping_ratio: -lambda.re / lambda.norm(),
            });
            continue;
        }
        let mut roots: Vec<f64> = real
            .iter()
            .filter(|(m, _)| *m == motion)
            .map(|&(_, r)| r)
            .collect();
        roots.sort_by(|a, b| b.total_cmp(a));
        // The slowest and the fastest root: the pair of one mode when its
        // twin (the other bogie) repeats both roots.
        if let (Some(&first), Some(&second)) = (roots.first(), roots.last())
            && roots.len() >= 2
        {
            let omega = (first * second).sqrt();
            out.push(Mode {
                motion,
                frequency_hz: omega / std::f64::consts::TAU,
                damping_ratio: -(first + second) / (2.0 * omega),
            });
        }
    }
    Ok(out)
}

/// The motion holding most of the kinetic energy of the mode of `lambda`.
fn dominant_motion(model: &Model, lambda: Complex64) -> Motion {
    let n = model.dofs();
    let dynamic = DMatrix::from_fn(n, n, |i, j| {
        lambda * lambda * model.mass[(i, j)]
            + lambda * model.damping[(i, j)]
            + Complex64::new(model.stiffness[(i, j)], 0.0)
    });
    let svd = dynamic.svd(false, true);
    let Some(v_t) = svd.v_t else {
        return Motion::of_dof(BODY_BOUNCE);
    };
    let smallest = svd
        .singular_values
        .iter()
        .enumerate()
        .min_by(|a, b| a.1.total_cmp(b.1))
        .map_or(0, |(k, _)| k);
    let mut energy = [0.0; Motion::ALL.len()];
    for dof in 0..n {
        let share = v_t[(smallest, dof)].norm_sqr() * model.mass[(dof, dof)];
        energy[Motion::of_dof(dof) as usize] += share;
    }
    let best = energy
        .iter()
        .enumerate()
        .max_by(|a, b| a.1.total_cmp(b.1))
        .map_or(0, |(k, _)| k);
    Motion::ALL[best]
}

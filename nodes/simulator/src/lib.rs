//! Vertical running-stability simulator of a high-speed rail vehicle.
//!
//! Replaces the SIMPACK model of the study ("Robust optimization of
//! high-speed rail vehicle suspension parameters based on vertical running
//! stability", section "Construction of dynamic simulation model"): a car
//! body on two bogies (Table 1 of the paper), excited by German track
//! irregularities, judged by the Sperling index of GB 5599.
//!
//! * [`params`]: inputs as a config writes them (data-sheet units);
//! * [`parameters`]: the numeric inputs by name, the names a study's
//!   factors take on the built-in model;
//! * [`vehicle`]: validation, SI conversion, M, C, K and the rail inputs;
//! * [`track`]: German spectra and their periodic realisation;
//! * [`curve`]: tangent–transition–curve geometry with cant;
//! * [`solver`]: exact harmonic solve and exact-discretisation time stepping;
//! * [`ride`]: Sperling W, spectral and filter methods;
//! * [`limits`]: spring travels and wheel unloading from the same run;
//! * [`modes`]: natural frequencies and damping ratios of the rigid modes;
//! * [`run`]: a checked case, its run and the frequency response;
//! * `lanes` (inside): the hot loops shaped for the vector unit and run
//!   compiled for the widest one present, with [`with_portable_code`] to
//!   check that this changes no bit;
//! * [`protocol`]: the job protocol `railopt-job/1` through which a study
//!   drives an external vehicle model, and the `[simulator]` section.
//!
//! The modules are pure: no files, no printing, no IPC. The worker node
//! that runs them for a study is the crate `railopt-worker`; the wire forms
//! of a case and of a run's outputs are converted in `railopt-messages`.

pub mod curve;
pub mod error;
pub mod fft;
mod kept;
mod lanes;
pub mod limits;
pub mod modes;
pub mod parameters;
pub mod params;
pub mod protocol;
pub mod ride;
pub mod run;
pub mod solver;
pub mod track;
pub mod vehicle;

pub use error::SimError;
pub use lanes::with_portable_code;
pub use params::*;
pub use protocol::{ModelOutputs, Simulator, SimulatorConfig};
pub use run::{
    CheckedCase, Frf, FrfInputs, History, LimitFrf, RunFigures, RunOutput, frf, limit_frf,
};

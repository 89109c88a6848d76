//! railopt-planner: design of experiments for the robust suspension study.
//!
//! * [`gf`] — finite fields GF(q) (prime and prime-power q, true field arithmetic).
//! * [`oa`] — orthogonal arrays and the strength-2 / proportional-frequency checks.
//! * [`construct`] — Bose, Rao–Hamming, Addelman–Kempthorne, Bose–Bush,
//!   Plackett–Burman constructions.
//! * [`catalogue`] — the standard Taguchi arrays by name.
//! * [`mixed`] — dummy levels and column merging.
//! * [`select`] — the smallest array for a set of factors and its column assignment.
//! * [`design`] — factors with physical levels, designs, crossed designs, the
//!   paper's Tables 2 and 4.
//! * [`lhs`] — seeded maximin Latin hypercubes for surrogate testing.
//! * [`montecarlo`] — the Monte Carlo stage: its distributions and seeded samples.
//! * [`study`] — a study's config, checked once, and the plan of jobs it implies.
//!
//! These modules are pure (no files, no IPC). Two features add the rest:
//! `wire` (the conversion of a decision to and from its wire form) and
//! `node` (the dispatcher node, its command line, and [`config_file`], which
//! reads a config from disk; on by default).

pub mod catalogue;
#[cfg(feature = "node")]
pub mod cli;
#[cfg(feature = "node")]
pub mod config_file;
pub mod construct;
pub mod design;
pub mod error;
pub mod gf;
pub mod lhs;
pub mod mixed;
pub mod montecarlo;
#[cfg(feature = "node")]
pub mod node;
pub mod oa;
pub mod select;
pub mod study;
#[cfg(feature = "wire")]
pub mod wire;

pub use error::DoeError;
pub use oa::OrthogonalArray;

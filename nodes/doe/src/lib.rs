//! railopt-doe: the design of experiments, independent of any study.
//!
//! * [`gf`] — finite fields GF(q) (prime and prime-power q, true field arithmetic).
//! * [`oa`] — orthogonal arrays and the strength-2 / proportional-frequency checks.
//! * [`construct`] — Bose, Rao–Hamming, Addelman–Kempthorne, Bose–Bush,
//!   Plackett–Burman constructions.
//! * [`catalogue`] — the standard Taguchi arrays by name.
//! * [`mixed`] — dummy levels and column merging.
//! * [`select`] — the smallest array for a set of factors and its column assignment.
//! * [`design`] — factors with physical levels, designs, crossed designs.
//! * [`lhs`] — seeded maximin Latin hypercubes for surrogate testing.
//!
//! These modules are pure (no files, no IPC). A study's factor levels and
//! the designs it builds from them are the study model's (`railopt-study`).

pub mod catalogue;
pub mod construct;
pub mod design;
pub mod error;
pub mod gf;
pub mod lhs;
pub mod mixed;
pub mod oa;
pub mod select;

pub use error::DoeError;
pub use oa::OrthogonalArray;

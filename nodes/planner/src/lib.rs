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

pub mod catalogue;
pub mod cli;
pub mod construct;
pub mod design;
pub mod error;
pub mod gf;
pub mod lhs;
pub mod mixed;
pub mod node;
pub mod oa;
pub mod select;
pub mod study;

pub use error::DoeError;
pub use oa::OrthogonalArray;

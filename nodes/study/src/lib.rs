//! railopt-study: the study model, the base every node and the front door
//! share.
//!
//! * [`factors`] — the control and noise factors by name (`[factors]`),
//!   their levels and values.
//! * [`goal`] — which way a response's signal-to-noise ratio counts.
//! * [`constraints`] — the limits beside W (`[constraints]`), checked once.
//! * [`objective`] — the response optimised (`[objective]`) and its goal.
//! * [`montecarlo`] — the Monte Carlo stage: its distributions and seeded samples.
//! * [`study`] — a study's config, checked once, the paper's Tables 2 and 4
//!   as its default levels, and the plan of jobs it implies.
//!
//! The designs themselves are built by the design-of-experiments library
//! (`railopt-doe`). These modules are pure (no files, no IPC). The planner
//! node that runs a study's plan is the crate `railopt-planner`, which also
//! reads a config from disk; a decision's wire form is converted in
//! `railopt-messages`.

pub mod constraints;
pub mod factors;
pub mod goal;
pub mod montecarlo;
pub mod objective;
pub mod study;

pub use goal::Goal;

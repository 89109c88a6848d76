//! The one conversion between each science type that travels and its wire
//! form, beside the wire types themselves: every node adapter that sends
//! or reads one goes through these functions, so a field added to a type is
//! added here once, and no adapter imports another's.
//!
//! * [`case`]: a simulation case, a run's outputs, the study's simulator;
//! * [`decision`]: the robust-design decision, and a job's stage code;
//! * [`fit`]: the fit task and the fitted surrogates.

pub mod case;
pub mod decision;
pub mod fit;

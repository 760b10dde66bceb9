//! Time: the six-degree-of-freedom equations of motion integrated with RK4 (the CPU reference
//! path), the initial conditions, and the spin characteristics of a run.
//!
//! ```text
//! initial (launch or entry state) -> dynamics (6-DOF derivative, RK4) -> run (one run,
//! its window statistics and history) -> spin (mode and characteristics); settle (when a
//! `stop = "settled"` run has decided its mode)
//! ```

pub mod dynamics;
pub mod ensemble;
pub mod initial;
pub mod roofline;
pub mod run;
pub mod settle;
pub mod spin;

//! Time: the six-degree-of-freedom equations of motion integrated with RK4 (the CPU reference
//! path), the initial conditions, and the spin characteristics of a run.
//!
//! ```text
//! initial (launch or entry state) -> dynamics (6-DOF derivative, RK4) -> run (one run,
//! its window statistics and history) -> spin (mode and characteristics); settle (when a
//! `stop = "settled"` run has decided its mode); schedule (controls that change during a run)
//! -> recovery (what follows the recovery input)
//! ```

pub mod dynamics;
pub mod ensemble;
pub mod initial;
pub mod recovery;
pub mod roofline;
pub mod run;
pub mod schedule;
pub mod scheduled;
pub mod settle;
pub mod spin;

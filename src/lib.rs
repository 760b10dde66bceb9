//! spinx: six-degree-of-freedom spin simulation of the NASA Generic Transport Model from its
//! wind-tunnel aerodynamic database. The data path reads down the tree; every import points
//! down it (ARCHITECTURE.md):
//!
//! ```text
//! error, output,   the error type, atomic file writes, a stable hash: used by all
//!   hash
//! model            tables, database, blending, aero, effects, airframe
//! sim              dynamics, initial conditions, one run, spin characteristics
//! steady           steady spins: equilibria, their stability, continuation
//! gpu              the WGSL twin of model + sim, and its verification against the CPU
//! plot             PNG maps, time panels, bifurcation diagrams
//! identify         measured runs, reduction, matching, discovery
//! explore          scenarios, sweep plans, execution on a backend, results, reproduce
//! api              what the Python package calls: coeffs, run, sweep as serde requests
//! ```
//!
//! The physics is specified in `../shared/MODEL.md`; section numbers in comments refer to it.

pub mod api;
pub mod error;
pub mod explore;
pub mod gpu;
pub mod hash;
pub mod identify;
pub mod model;
pub mod output;
pub mod plot;
pub mod sim;
pub mod steady;

//! Steady spins without time: the equilibria of the 6-DOF model in a frame turning with the
//! spin (MODEL.md section 11), their stability, and their continuation over a parameter.
//!
//! ```text
//! plant (the model and airframe of one configuration: the same derivative `run` integrates)
//!   -> equilibrium (six unknowns, six equations; damped Newton from a grid of starts)
//!   -> stability (the 8 x 8 linearization and its eigenvalues)
//!   -> continuation (pseudo-arclength over a parameter; folds and Hopf points)
//! ```

pub mod continuation;
pub mod equilibrium;
pub mod plant;
pub mod search;
pub mod stability;
pub mod start;

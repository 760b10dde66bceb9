//! Spins without time: the equilibria of the 6-DOF model in a frame turning with the spin
//! (MODEL.md section 11), their stability and their continuation over a parameter; and the
//! oscillatory spin as a periodic orbit of the same reduced state.
//!
//! ```text
//! plant (the model and airframe of one configuration: the same derivative `run` integrates)
//!   -> equilibrium (six unknowns, six equations; damped Newton from a grid of starts)
//!   -> stability (the 8 x 8 linearization and its eigenvalues)
//!   -> continuation (pseudo-arclength over a parameter; folds and Hopf points)
//! reduced (the 8 states a spin's future depends on: velocity, rates, the down axis)
//!   -> periodic (an oscillatory spin as a periodic orbit: shooting, Floquet multipliers)
//!   -> attractor (what a run settles into: steady, periodic after k returns, torus, chaos)
//!   -> cycles (a branch of periodic orbits over a parameter; folds, period doublings, tori)
//! hopf (branch switching: the small orbits a Hopf point of the steady spins gives birth to)
//!   -> cycles (their branch, from the first of them)
//! ```

pub mod attractor;
pub mod continuation;
pub mod cycles;
pub mod equilibrium;
pub mod hopf;
pub mod periodic;
pub mod plant;
pub mod reduced;
pub mod search;
pub mod stability;
pub mod start;

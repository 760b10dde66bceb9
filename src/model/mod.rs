//! The aerodynamic model: the wind-tunnel tables, how they are blended, and what the
//! database leaves out. Nothing here knows about time or trajectories.
//!
//! ```text
//! table (gridded CSV tables) -> database (which table feeds which term) -> blending (rates
//! split between rotary and forced-oscillation data) -> aero (the coefficients at one state)
//! ```
//!
//! `airframe` holds the mass properties and geometry the coefficients are scaled with,
//! `effects` the overlay of effects missing from the tables, `import` NASA's MAT file.

pub mod aero;
pub mod airframe;
pub mod blending;
pub mod coeffs;
pub mod database;
pub mod effects;
pub mod import;
pub mod table;

//! The aerodynamic model: the wind-tunnel tables, how they are blended, and what the
//! database leaves out. Nothing here knows about time or trajectories.
//!
//! ```text
//! table (gridded CSV tables) -> database (which table feeds which term) -> blending (rates
//! split between rotary and forced-oscillation data) -> aero (the coefficients at one state)
//! ```
//!
//! `controls` holds the deflections and their range check, `fold` turns the static and
//! control tables into one table per configuration, `point` evaluates the model at one state
//! as a person gives it, `airframe` holds the mass properties and geometry, `effects` the
//! overlay of effects missing from the tables, `import` NASA's MAT file.

pub mod aero;
pub mod aero_lanes;
pub mod airframe;
pub mod blending;
pub mod coeffs;
pub mod controls;
pub mod database;
pub mod effects;
pub mod fold;
pub mod import;
pub mod lanes;
pub mod point;
pub mod table;

//! spinx: six-degree-of-freedom spin simulation of the NASA Generic Transport Model from its
//! wind-tunnel aerodynamic database. The data path, one module per step:
//!
//! ```text
//! CSV tables -> table, database -> aero (blending) -> dynamics -> spin -> scenario/cli
//! ```
//!
//! The physics is specified in `../shared/MODEL.md`; section numbers in comments refer to it.

pub mod aero;
pub mod airframe;
pub mod backend;
pub mod bench;
pub mod blending;
pub mod database;
pub mod discover;
pub mod dynamics;
pub mod effects;
pub mod error;
pub mod gpu;
pub mod gtm_import;
pub mod initial;
pub mod matching;
pub mod measure;
pub mod output;
pub mod plot;
pub mod reproduce;
pub mod results;
pub mod scenario;
pub mod sim;
pub mod spin;
pub mod sweep;
pub mod table;
pub mod verify;

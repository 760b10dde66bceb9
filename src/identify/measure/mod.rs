//! Measured free-spin runs (MODEL.md section 9, thesis Appendix A): the run format
//! (`record`), synthetic runs made from a simulation (`synth`), the filters (`filter`) and the
//! reduction of photogrammetry to states and total aerodynamic coefficients (`reduce`).
//!
//! A run directory holds `measured.csv` (`t_s,x_ft,y_ft,z_ft,phi_deg,theta_deg,psi_deg,
//! vtunnel_fps`: tunnel-frame position, z down, 3-2-1 Euler angles tunnel to body, and the
//! pitot tunnel speed; the air rises at V_T, so the body's air-relative velocity in tunnel axes
//! is (Xdot, Ydot, Zdot + V_T)) and `run.toml` (mass, CG, geometry, controls, air).

pub mod filter;
pub mod record;
pub mod reduce;
pub mod synth;

// The measured-run stage's face: callers name `measure::Run`, `measure::reduce`, ...
pub use filter::*;
pub use record::*;
pub use reduce::*;
pub use synth::*;

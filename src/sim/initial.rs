//! Initial conditions, both of the thesis' approaches (3.3.1).

use serde::{Deserialize, Serialize};

use crate::sim::dynamics::{State, quat_from_euler};

/// How a run starts.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(tag = "type", rename_all = "snake_case", deny_unknown_fields)]
pub enum InitialCondition {
    /// Free-spin launch: the air-relative velocity straight down at `v_fps`, the body at
    /// `alpha_deg`, `beta_deg` to it, spinning at `spin_rate_deg_s` about the vertical
    /// (positive: to the right, r > 0).
    Launch {
        alpha_deg: f64,
        #[serde(default)]
        beta_deg: f64,
        v_fps: f64,
        spin_rate_deg_s: f64,
        #[serde(default)]
        heading_deg: f64,
    },
    /// Entry: wings-level flight at `alpha_deg` on a horizontal path at `v_fps`, no rotation;
    /// the (pro-spin) controls act from t = 0.
    Entry {
        alpha_deg: f64,
        v_fps: f64,
        #[serde(default)]
        heading_deg: f64,
    },
}

impl InitialCondition {
    /// The angle of attack and sideslip (deg; an entry has none) and the airspeed (ft/s).
    pub fn alpha_beta_v(&self) -> (f64, f64, f64) {
        match *self {
            InitialCondition::Launch {
                alpha_deg,
                beta_deg,
                v_fps,
                ..
            } => (alpha_deg, beta_deg, v_fps),
            InitialCondition::Entry {
                alpha_deg, v_fps, ..
            } => (alpha_deg, 0.0, v_fps),
        }
    }

    /// The angle of attack (deg), airspeed (ft/s) and heading (deg) both kinds have.
    pub fn common_mut(&mut self) -> (&mut f64, &mut f64, &mut f64) {
        match self {
            InitialCondition::Launch {
                alpha_deg,
                v_fps,
                heading_deg,
                ..
            }
            | InitialCondition::Entry {
                alpha_deg,
                v_fps,
                heading_deg,
            } => (alpha_deg, v_fps, heading_deg),
        }
    }

    /// The state at t = 0, at the earth origin.
    pub fn state(&self) -> State {
        match *self {
            InitialCondition::Launch {
                alpha_deg,
                beta_deg,
                v_fps,
                spin_rate_deg_s,
                heading_deg,
            } => {
                let (sa, ca) = alpha_deg.to_radians().sin_cos();
                let (sb, cb) = beta_deg.to_radians().sin_cos();
                // Body-axis direction of the earth's down axis = direction of the velocity.
                let down = [ca * cb, sb, sa * cb];
                // The down axis in body axes is (-sin theta, sin phi cos theta, cos phi cos theta).
                let theta = (-down[0]).clamp(-1.0, 1.0).asin();
                let phi = down[1].atan2(down[2]);
                let omega = spin_rate_deg_s.to_radians();
                State {
                    pos: [0.0; 3],
                    vel: [v_fps * down[0], v_fps * down[1], v_fps * down[2]],
                    quat: quat_from_euler(phi, theta, heading_deg.to_radians()),
                    omega: [omega * down[0], omega * down[1], omega * down[2]],
                }
            }
            InitialCondition::Entry {
                alpha_deg,
                v_fps,
                heading_deg,
            } => {
                let a = alpha_deg.to_radians();
                State {
                    pos: [0.0; 3],
                    vel: [v_fps * a.cos(), 0.0, v_fps * a.sin()],
                    // Level flight path: pitch attitude equals alpha.
                    quat: quat_from_euler(0.0, a, heading_deg.to_radians()),
                    omega: [0.0; 3],
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn launch_flies_straight_down_at_the_given_angles() {
        let ic = InitialCondition::Launch {
            alpha_deg: 50.0,
            beta_deg: 5.0,
            v_fps: 60.0,
            spin_rate_deg_s: -200.0,
            heading_deg: 30.0,
        };
        let s = ic.state();
        let a = s.aero_state();
        assert!((a.flow.alpha_deg - 50.0).abs() < 1e-12);
        assert!((a.beta_deg - 5.0).abs() < 1e-12);
        assert!((a.v - 60.0).abs() < 1e-12);
        // Earth velocity straight down.
        let c = s.dcm();
        let ve = [0, 1, 2].map(|j| (0..3).map(|i| c[i][j] * s.vel[i]).sum::<f64>());
        assert!(ve[0].abs() < 1e-12 && ve[1].abs() < 1e-12 && (ve[2] - 60.0).abs() < 1e-12);
        // Spinning about the vertical only, to the left.
        assert!((s.vertical_rate() - (-200f64).to_radians()).abs() < 1e-12);
        assert!(s.omega[2] < 0.0);
    }

    #[test]
    fn entry_is_level_flight() {
        let s = InitialCondition::Entry {
            alpha_deg: 30.0,
            v_fps: 80.0,
            heading_deg: 0.0,
        }
        .state();
        let e = s.euler();
        assert!((e[1] - 30f64.to_radians()).abs() < 1e-12 && e[0].abs() < 1e-12);
        assert!((s.aero_state().flow.alpha_deg - 30.0).abs() < 1e-12);
        let c = s.dcm();
        let vz: f64 = (0..3).map(|i| c[i][2] * s.vel[i]).sum();
        assert!(vz.abs() < 1e-12);
    }
}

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
    /// A steady spin of the run's own configuration (MODEL.md section 11), solved for when the
    /// run is planned: the one nearest `alpha_deg`, in `direction` if given, then perturbed:
    /// alpha + `d_alpha_deg` and Omega x (1 + `d_spin_rate_pct`/100), the other unknowns kept.
    /// Planning turns it into [`InitialCondition::Steady`].
    Equilibrium {
        alpha_deg: f64,
        #[serde(default)]
        direction: Option<SpinSense>,
        #[serde(default)]
        d_alpha_deg: f64,
        #[serde(default)]
        d_spin_rate_pct: f64,
        #[serde(default)]
        heading_deg: f64,
    },
    /// A steady spin's state given by its unknowns (MODEL.md section 11): the velocity at
    /// `alpha_deg`, `beta_deg`, `v_fps`; the rotation `spin_rate_deg_s` about the earth's down
    /// axis (+ right), which lies at `tilt` = (eta1, eta2) from the velocity
    /// (`steady::equilibrium`).
    Steady {
        alpha_deg: f64,
        beta_deg: f64,
        v_fps: f64,
        spin_rate_deg_s: f64,
        tilt: [f64; 2],
        #[serde(default)]
        heading_deg: f64,
    },
    /// A periodic orbit's start ([`PeriodicStart`]), solved for when the run is planned.
    Periodic(PeriodicStart),
    /// A point of the reduced state (a periodic orbit's, as planning solves it): the body
    /// velocity (ft/s), the body rates (rad/s) and the earth's down axis in body axes (a unit
    /// vector), at `heading_deg`.
    OnOrbit {
        vel: [f64; 3],
        omega: [f64; 3],
        down: [f64; 3],
        #[serde(default)]
        heading_deg: f64,
    },
}

/// A start on a periodic orbit (MODEL.md section 12, `spinx periodic`): the orbit that the run
/// from this launch reaches (or, where that is a torus or chaos, the period-1 orbit it
/// circles), entered `phase` of a period (0 to 1) after its section crossing. Solved for when
/// the run is planned (`steady::start`), it becomes an [`InitialCondition::OnOrbit`].
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PeriodicStart {
    pub alpha_deg: f64,
    #[serde(default)]
    pub beta_deg: f64,
    pub v_fps: f64,
    pub spin_rate_deg_s: f64,
    /// Fraction of the orbit's period after its upward section crossing, 0 to 1.
    #[serde(default)]
    pub phase: f64,
    #[serde(default)]
    pub heading_deg: f64,
}

impl PeriodicStart {
    /// The launch whose attractor gives the orbit.
    pub fn launch(&self) -> InitialCondition {
        InitialCondition::Launch {
            alpha_deg: self.alpha_deg,
            beta_deg: self.beta_deg,
            v_fps: self.v_fps,
            spin_rate_deg_s: self.spin_rate_deg_s,
            heading_deg: self.heading_deg,
        }
    }
}

/// The sense of a spin about the earth's down axis.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum SpinSense {
    Right,
    Left,
}

/// The body-axis direction of the velocity at (alpha, beta) (rad), and the two directions
/// across it that place the earth's down axis of a steady spin (MODEL.md section 11):
/// d = (cos a cos b, sin b, sin a cos b), e1 = (-sin a, 0, cos a), e2 = d x e1.
pub fn wind_frame(alpha: f64, beta: f64) -> [[f64; 3]; 3] {
    let (sa, ca) = alpha.sin_cos();
    let (sb, cb) = beta.sin_cos();
    [
        [ca * cb, sb, sa * cb],
        [-sa, 0.0, ca],
        [sb * ca, -cb, sb * sa],
    ]
}

/// The earth's down axis in body axes: (d + eta1 e1 + eta2 e2), normalized.
pub fn steady_down_axis(alpha: f64, beta: f64, tilt: [f64; 2]) -> [f64; 3] {
    let [d, e1, e2] = wind_frame(alpha, beta);
    let k = [0, 1, 2].map(|i| d[i] + tilt[0] * e1[i] + tilt[1] * e2[i]);
    let n = (k[0] * k[0] + k[1] * k[1] + k[2] * k[2]).sqrt();
    k.map(|x| x / n)
}

/// The earth-to-body quaternion that puts the earth's down axis at the unit vector `k` (body
/// axes), at `heading` (rad): theta = asin(-k_x), phi = atan2(k_y, k_z), since the down axis in
/// body axes is (-sin theta, sin phi cos theta, cos phi cos theta).
pub fn attitude_of_down_axis(k: [f64; 3], heading: f64) -> [f64; 4] {
    let theta = (-k[0]).clamp(-1.0, 1.0).asin();
    let phi = k[1].atan2(k[2]);
    quat_from_euler(phi, theta, heading)
}

/// The state of a steady spin: alpha, beta (rad), V (ft/s), Omega (rad/s about the earth's down
/// axis) and the tilt; at the earth origin. The attitude is theta = asin(-k_x),
/// phi = atan2(k_y, k_z) at `heading` (rad), so the DCM's third column is k.
pub fn steady_state(
    alpha: f64,
    beta: f64,
    v: f64,
    omega: f64,
    tilt: [f64; 2],
    heading: f64,
) -> State {
    let [d, _, _] = wind_frame(alpha, beta);
    let k = steady_down_axis(alpha, beta, tilt);
    State {
        pos: [0.0; 3],
        vel: d.map(|x| v * x),
        quat: attitude_of_down_axis(k, heading),
        omega: k.map(|x| omega * x),
    }
}

impl InitialCondition {
    /// The angle of attack and sideslip (deg; an entry has none) and the airspeed (ft/s; an
    /// unsolved equilibrium has none yet: NaN).
    pub fn alpha_beta_v(&self) -> (f64, f64, f64) {
        match *self {
            InitialCondition::Launch {
                alpha_deg,
                beta_deg,
                v_fps,
                ..
            }
            | InitialCondition::Steady {
                alpha_deg,
                beta_deg,
                v_fps,
                ..
            } => (alpha_deg, beta_deg, v_fps),
            InitialCondition::Entry {
                alpha_deg, v_fps, ..
            } => (alpha_deg, 0.0, v_fps),
            InitialCondition::Equilibrium { alpha_deg, .. } => (alpha_deg, 0.0, f64::NAN),
            InitialCondition::Periodic(p) => (p.alpha_deg, p.beta_deg, p.v_fps),
            InitialCondition::OnOrbit { vel, .. } => {
                let v = (vel[0] * vel[0] + vel[1] * vel[1] + vel[2] * vel[2]).sqrt();
                let beta = if v > 0.0 {
                    (vel[1] / v).clamp(-1.0, 1.0).asin()
                } else {
                    0.0
                };
                (vel[2].atan2(vel[0]).to_degrees(), beta.to_degrees(), v)
            }
        }
    }

    /// The kind, as `[initial] type` names it.
    pub fn kind(&self) -> &'static str {
        match self {
            InitialCondition::Launch { .. } => "launch",
            InitialCondition::Entry { .. } => "entry",
            InitialCondition::Equilibrium { .. } => "equilibrium",
            InitialCondition::Steady { .. } => "steady",
            InitialCondition::Periodic(_) => "periodic",
            InitialCondition::OnOrbit { .. } => "on_orbit",
        }
    }

    /// The signed spin rate about the vertical, deg/s (+ right), where the start has one.
    pub fn spin_rate_deg_s(&self) -> f64 {
        match *self {
            InitialCondition::Launch {
                spin_rate_deg_s, ..
            }
            | InitialCondition::Steady {
                spin_rate_deg_s, ..
            } => spin_rate_deg_s,
            InitialCondition::Periodic(p) => p.spin_rate_deg_s,
            // The rotation about the vertical: omega . k.
            InitialCondition::OnOrbit { omega, down, .. } => {
                (omega[0] * down[0] + omega[1] * down[1] + omega[2] * down[2]).to_degrees()
            }
            _ => 0.0,
        }
    }

    /// The heading, deg.
    pub fn heading_deg(&self) -> f64 {
        match *self {
            InitialCondition::Launch { heading_deg, .. }
            | InitialCondition::Entry { heading_deg, .. }
            | InitialCondition::Equilibrium { heading_deg, .. }
            | InitialCondition::Steady { heading_deg, .. }
            | InitialCondition::OnOrbit { heading_deg, .. } => heading_deg,
            InitialCondition::Periodic(p) => p.heading_deg,
        }
    }

    /// The angle of attack (deg), airspeed (ft/s) and heading (deg) of a launch, an entry or a
    /// periodic start's launch; None for a steady spin, whose airspeed the solution sets.
    pub fn common_mut(&mut self) -> Option<(&mut f64, &mut f64, &mut f64)> {
        Some(match self {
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
            // The launch that finds the orbit.
            InitialCondition::Periodic(p) => (&mut p.alpha_deg, &mut p.v_fps, &mut p.heading_deg),
            InitialCondition::Equilibrium { .. }
            | InitialCondition::Steady { .. }
            | InitialCondition::OnOrbit { .. } => return None,
        })
    }

    /// The state at t = 0, at the earth origin; None for an equilibrium or a periodic start
    /// not yet solved for.
    pub fn state(&self) -> Option<State> {
        Some(match *self {
            InitialCondition::Equilibrium { .. } | InitialCondition::Periodic(_) => return None,
            InitialCondition::OnOrbit {
                vel,
                omega,
                down,
                heading_deg,
            } => {
                let n = (down[0] * down[0] + down[1] * down[1] + down[2] * down[2]).sqrt();
                State {
                    pos: [0.0; 3],
                    vel,
                    quat: attitude_of_down_axis(down.map(|x| x / n), heading_deg.to_radians()),
                    omega,
                }
            }
            InitialCondition::Steady {
                alpha_deg,
                beta_deg,
                v_fps,
                spin_rate_deg_s,
                tilt,
                heading_deg,
            } => steady_state(
                alpha_deg.to_radians(),
                beta_deg.to_radians(),
                v_fps,
                spin_rate_deg_s.to_radians(),
                tilt,
                heading_deg.to_radians(),
            ),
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
                let omega = spin_rate_deg_s.to_radians();
                State {
                    pos: [0.0; 3],
                    vel: [v_fps * down[0], v_fps * down[1], v_fps * down[2]],
                    quat: attitude_of_down_axis(down, heading_deg.to_radians()),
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
        })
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
        let s = ic.state().unwrap();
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
        .state()
        .unwrap();
        let e = s.euler();
        assert!((e[1] - 30f64.to_radians()).abs() < 1e-12 && e[0].abs() < 1e-12);
        assert!((s.aero_state().flow.alpha_deg - 30.0).abs() < 1e-12);
        let c = s.dcm();
        let vz: f64 = (0..3).map(|i| c[i][2] * s.vel[i]).sum();
        assert!(vz.abs() < 1e-12);
    }
}

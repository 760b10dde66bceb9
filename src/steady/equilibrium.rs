//! A steady spin as six unknowns and six equations (MODEL.md section 11), and the damped Newton
//! method that solves them.
//!
//! Unknowns z = (alpha, beta [rad], V [ft/s], w, eta1, eta2), with w = Omega b/(2V) signed
//! (+ a spin to the right, Omega about the earth's down axis):
//!
//! ```text
//!   d  = (cos a cos b, sin b, sin a cos b)      the velocity's direction, body axes
//!   e1 = (-sin a, 0, cos a),  e2 = d x e1 = (sin b cos a, -cos b, sin b sin a)
//!   k  = (d + eta1 e1 + eta2 e2) / |d + eta1 e1 + eta2 e2|   the earth's down axis, body axes
//!   (u, v, w) = V d,   (p, q, r) = Omega k,   Omega = w 2V/b
//! ```
//!
//! eta = 0 is a velocity straight down; the small eta of a spin is the tilt that the lift and
//! side force need (the helix). The attitude is theta = asin(-k_x), phi = atan2(k_y, k_z) at
//! heading 0: heading and position do not enter the equations. The equations are those of
//! section 6 at that state, u' = v' = w' = p' = q' = r' = 0, through the derivative `run`
//! integrates ([`Plant::derivative`]); dk/dt = k x omega vanishes because omega is along k.
//!
//! The residual is made dimensionless as (u', v', w')/g and (b/2)(p', q', r')/g: the
//! acceleration of the CG and of a wingtip about it, in g.

use nalgebra::{DMatrix, DVector};
use serde::Serialize;

use crate::model::airframe::G_FTPS2;
use crate::sim::dynamics::State;
use crate::sim::initial::{steady_down_axis, steady_state, wind_frame};
use crate::steady::plant::Plant;

/// The six unknowns (see the module's documentation).
pub type Unknowns = [f64; 6];

/// Newton's tolerance on the residual norm (g).
pub const RESIDUAL_TOL: f64 = 1e-10;

/// The earth's down axis in body axes at the unknowns `z`.
pub fn down_axis(z: &Unknowns) -> [f64; 3] {
    steady_down_axis(z[0], z[1], [z[4], z[5]])
}

/// The 6-DOF state of the steady spin `z` for span `b_ft`, at the earth origin, heading 0.
pub fn state(z: &Unknowns, b_ft: f64) -> State {
    steady_state(z[0], z[1], z[2], omega(z, b_ft), [z[4], z[5]], 0.0)
}

/// Omega, rad/s about the earth's down axis (+ right), of the unknowns `z` for span `b_ft`.
pub fn omega(z: &Unknowns, b_ft: f64) -> f64 {
    z[3] * 2.0 * z[2] / b_ft
}

/// The residual at `z`: (u', v', w')/g and (b/2)(p', q', r')/g.
pub fn residual(plant: &Plant, z: &Unknowns) -> [f64; 6] {
    let b = plant.b_ft();
    let d = plant.derivative(&state(z, b));
    let tip = 0.5 * b / G_FTPS2;
    [
        d.vel[0] / G_FTPS2,
        d.vel[1] / G_FTPS2,
        d.vel[2] / G_FTPS2,
        d.omega[0] * tip,
        d.omega[1] * tip,
        d.omega[2] * tip,
    ]
}

pub fn norm<const N: usize>(r: &[f64; N]) -> f64 {
    r.iter().map(|x| x * x).sum::<f64>().sqrt()
}

/// Forward-difference steps of the unknowns: 1e-7 rad, 1e-7 V, 1e-8 in w and eta.
pub fn fd_steps(z: &Unknowns) -> [f64; 6] {
    [1e-7, 1e-7, 1e-7 * z[2].abs().max(1.0), 1e-8, 1e-8, 1e-8]
}

/// The largest Newton step of each unknown: 0.2 rad, 30% of V, 0.1 in w, 0.3 in eta (a longer
/// step is shortened as a whole, keeping its direction).
pub fn step_limits(z: &Unknowns) -> [f64; 6] {
    [0.2, 0.2, 0.3 * z[2].abs().max(1.0), 0.1, 0.3, 0.3]
}

/// The Jacobian at x, given f(x): None where it cannot be evaluated.
pub type JacobianFn<'a, const N: usize> =
    dyn FnMut(&[f64; N], &[f64; N]) -> Option<DMatrix<f64>> + 'a;

/// How a Newton solve ended.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Converged<const N: usize> {
    pub x: [f64; N],
    /// Residual norm at `x`.
    pub residual: f64,
    pub iterations: usize,
}

/// Damped Newton on `f(x) = 0` (N equations, N unknowns). `f` returns None where it is not
/// defined (a state past the plant's limits); `jac` gives the Jacobian at x, with f(x). Each
/// step is shortened to `limits` and then halved until the residual norm falls (Armijo, at
/// most 12 halvings).
pub fn damped_newton<const N: usize>(
    f: &mut dyn FnMut(&[f64; N]) -> Option<[f64; N]>,
    jac: &mut JacobianFn<N>,
    limits: &dyn Fn(&[f64; N]) -> [f64; N],
    x0: [f64; N],
    tol: f64,
    max_iter: usize,
) -> Result<Converged<N>, String> {
    let mut x = x0;
    let mut r = f(&x).ok_or("the start lies outside the model's limits")?;
    let mut rn = norm(&r);
    for it in 0..=max_iter {
        if !rn.is_finite() {
            return Err("the residual became non-finite".into());
        }
        if rn < tol {
            return Ok(Converged {
                x,
                residual: rn,
                iterations: it,
            });
        }
        if it == max_iter {
            break;
        }
        let j = jac(&x, &r).ok_or("the Jacobian could not be evaluated")?;
        let rhs = -DVector::<f64>::from_column_slice(&r);
        let dx = j.lu().solve(&rhs).ok_or("the Jacobian is singular")?;
        let lim = limits(&x);
        let over = (0..N).map(|i| dx[i].abs() / lim[i]).fold(1.0f64, f64::max);
        let mut t = 1.0 / over;
        let mut accepted = false;
        for _ in 0..13 {
            let xn: [f64; N] = std::array::from_fn(|i| x[i] + t * dx[i]);
            if let Some(rn_new) = f(&xn).map(|r| (norm(&r), r))
                && rn_new.0.is_finite()
                && rn_new.0 <= (1.0 - 1e-4 * t) * rn
            {
                x = xn;
                r = rn_new.1;
                rn = rn_new.0;
                accepted = true;
                break;
            }
            t *= 0.5;
        }
        if !accepted {
            return Err(format!("no descent step from residual {rn:.2e} g"));
        }
    }
    Err(format!(
        "not converged in {max_iter} iterations (residual {rn:.2e} g)"
    ))
}

/// Steady spins are sought at |alpha| <= 90 deg (the tables' range); Newton may step a little
/// past it.
pub const MAX_ALPHA_DEG: f64 = 90.0;

/// The residual of `plant`, None where the state is past the plant's limits or the angles
/// leave their ranges (|alpha| <= 95 deg, |beta| < 90 deg).
pub fn residual_checked(plant: &Plant, z: &Unknowns) -> Option<[f64; 6]> {
    let th = &plant.thresholds;
    let omega = omega(z, plant.b_ft());
    if !(z[2] > crate::model::aero::MIN_AIRSPEED_FPS && z[2] < th.max_speed_fps)
        || omega.abs() >= th.max_rate_rad_s
        || z[0].abs() > (MAX_ALPHA_DEG + 5.0).to_radians()
        || z[1].abs() >= 0.5 * std::f64::consts::PI
    {
        return None;
    }
    let r = residual(plant, z);
    r.iter().all(|x| x.is_finite()).then_some(r)
}

/// The forward-difference Jacobian of the residual at `z` (where it is `r`).
pub fn jacobian(plant: &Plant, z: &Unknowns, r: &[f64; 6]) -> Option<DMatrix<f64>> {
    let h = fd_steps(z);
    let mut j = DMatrix::<f64>::zeros(6, 6);
    for c in 0..6 {
        let mut zp = *z;
        zp[c] += h[c];
        let rp = residual_checked(plant, &zp)?;
        for i in 0..6 {
            j[(i, c)] = (rp[i] - r[i]) / h[c];
        }
    }
    Some(j)
}

/// Solves for a steady spin from the start `z0`.
pub fn solve(plant: &Plant, z0: Unknowns) -> Result<Converged<6>, String> {
    damped_newton(
        &mut |z| residual_checked(plant, z),
        &mut |z, r| jacobian(plant, z, r),
        &step_limits,
        z0,
        RESIDUAL_TOL,
        80,
    )
}

/// A steady spin as a person reads it.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct SteadySpin {
    pub alpha_deg: f64,
    pub beta_deg: f64,
    /// |Omega| b/(2V), as the runs report it.
    pub spin_rate_hat: f64,
    /// "right" or "left": the sense of Omega about the earth's down axis.
    pub direction: &'static str,
    pub v_fps: f64,
    /// 2 pi / |Omega|, s.
    pub sec_per_turn: f64,
    pub p_deg_s: f64,
    pub q_deg_s: f64,
    pub r_deg_s: f64,
    /// The body's attitude relative to the vertical: pitch (nose below the horizon < 0) and
    /// bank, deg (3-2-1 Euler angles at heading 0).
    pub theta_deg: f64,
    pub phi_deg: f64,
    /// The velocity's angle from the vertical, deg, and the radius of the CG's helix, ft.
    pub path_from_vertical_deg: f64,
    pub helix_radius_ft: f64,
    /// The residual norm (g).
    pub residual: f64,
}

impl SteadySpin {
    /// `"spin"`, or `"spiral_dive"` where the wing is not stalled (alpha below the stall
    /// threshold of `th`): the name a run settling here would get (`Mode::SpiralDive`).
    pub fn kind(&self, th: &crate::sim::spin::ModeThresholds) -> &'static str {
        if self.alpha_deg < th.min_alpha_deg {
            "spiral_dive"
        } else {
            "spin"
        }
    }
}

impl SteadySpin {
    pub fn of(z: &Unknowns, b_ft: f64, residual: f64) -> SteadySpin {
        let s = state(z, b_ft);
        let k = down_axis(z);
        let [d, _, _] = wind_frame(z[0], z[1]);
        let cos_path = (d[0] * k[0] + d[1] * k[1] + d[2] * k[2]).clamp(-1.0, 1.0);
        let omega = omega(z, b_ft);
        let e = s.euler();
        SteadySpin {
            alpha_deg: z[0].to_degrees(),
            beta_deg: z[1].to_degrees(),
            spin_rate_hat: z[3].abs(),
            direction: if z[3] >= 0.0 { "right" } else { "left" },
            v_fps: z[2],
            sec_per_turn: if omega != 0.0 {
                std::f64::consts::TAU / omega.abs()
            } else {
                f64::INFINITY
            },
            p_deg_s: s.omega[0].to_degrees(),
            q_deg_s: s.omega[1].to_degrees(),
            r_deg_s: s.omega[2].to_degrees(),
            theta_deg: e[1].to_degrees(),
            phi_deg: e[0].to_degrees(),
            path_from_vertical_deg: cos_path.acos().to_degrees(),
            helix_radius_ft: if omega != 0.0 {
                z[2] * (1.0 - cos_path * cos_path).sqrt() / omega.abs()
            } else {
                f64::INFINITY
            },
            residual,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_state_has_the_unknowns_angles_rate_and_attitude() {
        let z = [
            50f64.to_radians(),
            3f64.to_radians(),
            60.0,
            -0.2,
            0.05,
            -0.02,
        ];
        let b = 2.5;
        let s = state(&z, b);
        let a = s.aero_state();
        assert!((a.flow.alpha_deg - 50.0).abs() < 1e-12);
        assert!((a.beta_deg - 3.0).abs() < 1e-12);
        assert!((a.v - 60.0).abs() < 1e-12);
        // The rotation is about the earth's vertical, at Omega = w 2V/b, to the left.
        let omega = -0.2 * 2.0 * 60.0 / b;
        assert!((s.vertical_rate() - omega).abs() < 1e-12);
        let n = crate::sim::dynamics::norm3(s.omega);
        assert!((n - omega.abs()).abs() < 1e-12);
        // The attitude carries the down axis k: the DCM's third column.
        let c = s.dcm();
        let k = down_axis(&z);
        for i in 0..3 {
            assert!((c[i][2] - k[i]).abs() < 1e-12);
        }
    }

    #[test]
    fn eta_zero_is_a_vertical_velocity() {
        let z = [30f64.to_radians(), -4f64.to_radians(), 50.0, 0.3, 0.0, 0.0];
        let spin = SteadySpin::of(&z, 2.5, 0.0);
        assert!(spin.path_from_vertical_deg.abs() < 1e-6);
        assert!(spin.helix_radius_ft.abs() < 1e-9);
        assert_eq!(spin.direction, "right");
    }

    #[test]
    fn damped_newton_solves_a_nonlinear_system() {
        // x^2 + y^2 = 4, x y = 1: from (2, 0.2) to the root near (1.932, 0.518).
        let mut f = |x: &[f64; 2]| Some([x[0] * x[0] + x[1] * x[1] - 4.0, x[0] * x[1] - 1.0]);
        let mut j = |x: &[f64; 2], _: &[f64; 2]| {
            Some(DMatrix::from_row_slice(
                2,
                2,
                &[2.0 * x[0], 2.0 * x[1], x[1], x[0]],
            ))
        };
        let c = damped_newton(&mut f, &mut j, &|_| [1.0, 1.0], [2.0, 0.2], 1e-13, 50).unwrap();
        let want_x = (2.0 + 3f64.sqrt()).sqrt();
        assert!((c.x[0] - want_x).abs() < 1e-12, "{:?}", c.x);
        assert!((c.x[1] - 1.0 / want_x).abs() < 1e-12);
    }
}

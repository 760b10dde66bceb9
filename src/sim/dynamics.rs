//! Six-degree-of-freedom rigid-body dynamics (MODEL.md section 6): body-axis velocity and
//! rates, an earth-to-body attitude quaternion, earth-frame position; fixed-step RK4.
//!
//! Frames: body x forward, y right, z down; earth x, y horizontal, z down (flat,
//! non-rotating). Still air, so the body velocity is also the air-relative velocity.

use crate::model::aero::{AeroModel, AeroState};
use crate::model::airframe::{Airframe, G_FTPS2};

/// The thesis' time step: 150 Hz.
pub const DT_THESIS: f64 = 1.0 / 150.0;

/// The 13 integrated states.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct State {
    /// Earth-frame position, ft (z down).
    pub pos: [f64; 3],
    /// Body-axis velocity (u, v, w), ft/s.
    pub vel: [f64; 3],
    /// Earth-to-body attitude quaternion (q0 scalar first), unit length.
    pub quat: [f64; 4],
    /// Body rates (p, q, r), rad/s.
    pub omega: [f64; 3],
}

impl State {
    /// `self + h * d`, component-wise (for the RK4 stages).
    #[inline]
    fn plus(&self, h: f64, d: &State) -> State {
        let add3 = |a: [f64; 3], b: [f64; 3]| [a[0] + h * b[0], a[1] + h * b[1], a[2] + h * b[2]];
        State {
            pos: add3(self.pos, d.pos),
            vel: add3(self.vel, d.vel),
            quat: [
                self.quat[0] + h * d.quat[0],
                self.quat[1] + h * d.quat[1],
                self.quat[2] + h * d.quat[2],
                self.quat[3] + h * d.quat[3],
            ],
            omega: add3(self.omega, d.omega),
        }
    }

    /// All 13 values, for finiteness checks and output.
    pub fn to_array(&self) -> [f64; 13] {
        let mut a = [0.0; 13];
        a[0..3].copy_from_slice(&self.pos);
        a[3..6].copy_from_slice(&self.vel);
        a[6..10].copy_from_slice(&self.quat);
        a[10..13].copy_from_slice(&self.omega);
        a
    }

    pub fn is_finite(&self) -> bool {
        self.to_array().iter().all(|v| v.is_finite())
    }

    /// Airspeed, ft/s.
    pub fn speed(&self) -> f64 {
        norm3(self.vel)
    }

    /// Earth-to-body direction cosine matrix: v_body = C v_earth.
    pub fn dcm(&self) -> [[f64; 3]; 3] {
        quat_to_dcm(self.quat)
    }

    /// 3-2-1 Euler angles (phi, theta, psi), rad.
    pub fn euler(&self) -> [f64; 3] {
        let c = self.dcm();
        let theta = (-c[0][2]).clamp(-1.0, 1.0).asin();
        [c[1][2].atan2(c[2][2]), theta, c[0][1].atan2(c[0][0])]
    }

    /// The body rates resolved on the earth vertical (z down): the spin rate about the
    /// vertical, positive to the right.
    pub fn vertical_rate(&self) -> f64 {
        let c = self.dcm();
        // omega_earth = C^T omega_body; its z component is the third column of C dotted in.
        c[0][2] * self.omega[0] + c[1][2] * self.omega[1] + c[2][2] * self.omega[2]
    }

    /// The aerodynamic state (angles, rates, airspeed).
    pub fn aero_state(&self) -> AeroState {
        AeroState::from_body_velocity(self.vel, self.omega)
    }
}

#[inline]
pub fn norm3(a: [f64; 3]) -> f64 {
    (a[0] * a[0] + a[1] * a[1] + a[2] * a[2]).sqrt()
}

#[inline]
pub fn cross(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [
        a[1] * b[2] - a[2] * b[1],
        a[2] * b[0] - a[0] * b[2],
        a[0] * b[1] - a[1] * b[0],
    ]
}

/// Earth-to-body DCM of a unit quaternion (Stevens & Lewis convention).
#[inline]
pub fn quat_to_dcm(q: [f64; 4]) -> [[f64; 3]; 3] {
    let [q0, q1, q2, q3] = q;
    [
        [
            q0 * q0 + q1 * q1 - q2 * q2 - q3 * q3,
            2.0 * (q1 * q2 + q0 * q3),
            2.0 * (q1 * q3 - q0 * q2),
        ],
        [
            2.0 * (q1 * q2 - q0 * q3),
            q0 * q0 - q1 * q1 + q2 * q2 - q3 * q3,
            2.0 * (q2 * q3 + q0 * q1),
        ],
        [
            2.0 * (q1 * q3 + q0 * q2),
            2.0 * (q2 * q3 - q0 * q1),
            q0 * q0 - q1 * q1 - q2 * q2 + q3 * q3,
        ],
    ]
}

/// The earth-to-body quaternion of 3-2-1 Euler angles (rad).
pub fn quat_from_euler(phi: f64, theta: f64, psi: f64) -> [f64; 4] {
    let (sp, cp) = (phi / 2.0).sin_cos();
    let (st, ct) = (theta / 2.0).sin_cos();
    let (ss, cs) = (psi / 2.0).sin_cos();
    [
        cp * ct * cs + sp * st * ss,
        sp * ct * cs - cp * st * ss,
        cp * st * cs + sp * ct * ss,
        cp * ct * ss - sp * st * cs,
    ]
}

/// Mass and inertia in the form the equations of motion use.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RigidBody {
    /// slug
    pub mass: f64,
    /// Inertia tensor about the CG, body axes, slug ft^2.
    pub inertia: [[f64; 3]; 3],
    pub inv_inertia: [[f64; 3]; 3],
}

impl RigidBody {
    /// From moments of inertia and the product Ixz (the body is symmetric about x-z).
    pub fn new(mass: f64, ixx: f64, iyy: f64, izz: f64, ixz: f64) -> RigidBody {
        let inertia = [[ixx, 0.0, -ixz], [0.0, iyy, 0.0], [-ixz, 0.0, izz]];
        let det = ixx * izz - ixz * ixz;
        let inv_inertia = [
            [izz / det, 0.0, ixz / det],
            [0.0, 1.0 / iyy, 0.0],
            [ixz / det, 0.0, ixx / det],
        ];
        RigidBody {
            mass,
            inertia,
            inv_inertia,
        }
    }

    pub fn from_airframe(a: &Airframe) -> RigidBody {
        let m = &a.mass;
        RigidBody::new(m.mass_slug(), m.ixx, m.iyy, m.izz, m.ixz)
    }
}

#[inline]
fn mat_vec(m: &[[f64; 3]; 3], v: [f64; 3]) -> [f64; 3] {
    [
        m[0][0] * v[0] + m[0][1] * v[1] + m[0][2] * v[2],
        m[1][0] * v[0] + m[1][1] * v[1] + m[1][2] * v[2],
        m[2][0] * v[0] + m[2][1] * v[1] + m[2][2] * v[2],
    ]
}

/// What acts on the body besides gravity: the force (lb) and the moment about the CG
/// (ft lb), both in body axes, at a state.
pub trait Loads {
    fn loads(&self, s: &State) -> ([f64; 3], [f64; 3]);
}

/// No aerodynamics: the body in vacuum (conservation tests).
pub struct NoLoads;

impl Loads for NoLoads {
    #[inline]
    fn loads(&self, _: &State) -> ([f64; 3], [f64; 3]) {
        ([0.0; 3], [0.0; 3])
    }
}

/// The aerodynamic model turned into dimensional loads with an airframe's geometry.
pub struct AeroLoads<'a> {
    pub model: &'a AeroModel,
    /// rho S, slug/ft (times V^2 / 2 gives force per unit coefficient).
    pub rho_s: f64,
    pub b_ft: f64,
    pub cbar_ft: f64,
    /// A tether's constant pull, if any (effects overlay).
    pub tether: Option<crate::model::effects::Tether>,
}

impl<'a> AeroLoads<'a> {
    pub fn new(model: &'a AeroModel, airframe: &Airframe, rho: f64) -> Self {
        AeroLoads {
            model,
            rho_s: rho * airframe.geometry.s_ft2,
            b_ft: airframe.geometry.b_ft,
            cbar_ft: airframe.geometry.cbar_ft,
            tether: None,
        }
    }
}

impl Loads for AeroLoads<'_> {
    #[inline]
    fn loads(&self, s: &State) -> ([f64; 3], [f64; 3]) {
        let a = s.aero_state();
        let c = self.model.eval(&a).coeffs;
        let qs = 0.5 * self.rho_s * a.v * a.v;
        let mut f = [qs * c[0], qs * c[1], qs * c[2]];
        let mut m = [
            qs * self.b_ft * c[3],
            qs * self.cbar_ft * c[4],
            qs * self.b_ft * c[5],
        ];
        if let Some(t) = &self.tether {
            let (tf, tm) = t.loads();
            for k in 0..3 {
                f[k] += tf[k];
                m[k] += tm[k];
            }
        }
        (f, m)
    }
}

/// Time derivative of the state: the rigid-body equations.
///   m dv/dt = F + m g_body - omega x (m v)
///   I domega/dt = M - omega x (I omega)
///   dq/dt = q (x) (0, omega) / 2,   dpos/dt = C^T v
#[inline]
pub fn derivative(body: &RigidBody, loads: &impl Loads, s: &State) -> State {
    let (force, moment) = loads.loads(s);
    let c = s.dcm();
    let [p, q, r] = s.omega;
    let g_body = [G_FTPS2 * c[0][2], G_FTPS2 * c[1][2], G_FTPS2 * c[2][2]];
    let wxv = cross(s.omega, s.vel);
    let inv_m = 1.0 / body.mass;
    let vel = [
        force[0] * inv_m + g_body[0] - wxv[0],
        force[1] * inv_m + g_body[1] - wxv[1],
        force[2] * inv_m + g_body[2] - wxv[2],
    ];
    let h = mat_vec(&body.inertia, s.omega);
    let wxh = cross(s.omega, h);
    let omega = mat_vec(
        &body.inv_inertia,
        [moment[0] - wxh[0], moment[1] - wxh[1], moment[2] - wxh[2]],
    );
    let [q0, q1, q2, q3] = s.quat;
    let quat = [
        -0.5 * (p * q1 + q * q2 + r * q3),
        0.5 * (p * q0 + r * q2 - q * q3),
        0.5 * (q * q0 - r * q1 + p * q3),
        0.5 * (r * q0 + q * q1 - p * q2),
    ];
    let v = s.vel;
    let pos = [
        c[0][0] * v[0] + c[1][0] * v[1] + c[2][0] * v[2],
        c[0][1] * v[0] + c[1][1] * v[1] + c[2][1] * v[2],
        c[0][2] * v[0] + c[1][2] * v[1] + c[2][2] * v[2],
    ];
    State {
        pos,
        vel,
        quat,
        omega,
    }
}

/// One classical fourth-order Runge-Kutta step, then the quaternion renormalized (RK4 does
/// not keep its length; renormalizing changes no other state).
#[inline]
pub fn rk4_step(body: &RigidBody, loads: &impl Loads, s: &State, dt: f64) -> State {
    let k1 = derivative(body, loads, s);
    let k2 = derivative(body, loads, &s.plus(0.5 * dt, &k1));
    let k3 = derivative(body, loads, &s.plus(0.5 * dt, &k2));
    let k4 = derivative(body, loads, &s.plus(dt, &k3));
    let mut n = *s;
    let h6 = dt / 6.0;
    let comb =
        |a: f64, b1: f64, b2: f64, b3: f64, b4: f64| a + h6 * (b1 + 2.0 * b2 + 2.0 * b3 + b4);
    for i in 0..3 {
        n.pos[i] = comb(s.pos[i], k1.pos[i], k2.pos[i], k3.pos[i], k4.pos[i]);
        n.vel[i] = comb(s.vel[i], k1.vel[i], k2.vel[i], k3.vel[i], k4.vel[i]);
        n.omega[i] = comb(
            s.omega[i],
            k1.omega[i],
            k2.omega[i],
            k3.omega[i],
            k4.omega[i],
        );
    }
    for i in 0..4 {
        n.quat[i] = comb(s.quat[i], k1.quat[i], k2.quat[i], k3.quat[i], k4.quat[i]);
    }
    let qn = n.quat.iter().map(|x| x * x).sum::<f64>().sqrt();
    if qn > 0.0 {
        for x in &mut n.quat {
            *x /= qn;
        }
    }
    n
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn euler_round_trip() {
        let (phi, theta, psi) = (0.3, -1.2, 2.5);
        let s = State {
            pos: [0.0; 3],
            vel: [1.0, 0.0, 0.0],
            quat: quat_from_euler(phi, theta, psi),
            omega: [0.0; 3],
        };
        let e = s.euler();
        assert!((e[0] - phi).abs() < 1e-12);
        assert!((e[1] - theta).abs() < 1e-12);
        assert!((e[2] - psi).abs() < 1e-12);
    }

    #[test]
    fn constant_yaw_rate_turns_the_heading() {
        // Level attitude, r = 0.5 rad/s: after 2 s the heading is 1 rad, attitude level.
        let body = RigidBody::new(1.0, 1.0, 1.0, 1.0, 0.0);
        let mut s = State {
            pos: [0.0; 3],
            vel: [0.0; 3],
            quat: [1.0, 0.0, 0.0, 0.0],
            omega: [0.0, 0.0, 0.5],
        };
        // Cancel gravity effects on velocity: irrelevant for attitude.
        for _ in 0..300 {
            s = rk4_step(&body, &NoLoads, &s, 2.0 / 300.0);
        }
        let e = s.euler();
        assert!((e[2] - 1.0).abs() < 1e-10, "psi {}", e[2]);
        assert!(e[0].abs() < 1e-12 && e[1].abs() < 1e-12);
        assert!((s.vertical_rate() - 0.5).abs() < 1e-12);
    }
}

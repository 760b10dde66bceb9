//! One step of L runs: their state as a structure of arrays, each lane's body, the
//! derivative and RK4 in lanes (the twins of `dynamics::derivative` and `rk4_step`), and what
//! the bookkeeping needs after a step.

// The lane loops index several arrays by the lane number, as vectorized code reads.
#![allow(clippy::needless_range_loop)]

use crate::model::aero::AeroModel;
use crate::model::aero_lanes::{AeroLanes, LaneModels};
use crate::model::airframe::G_FTPS2;
use crate::model::lanes::{Lanes, Mask, array};
use crate::sim::dynamics::{AeroLoads, RigidBody, State};
use crate::sim::run::RunSpec;
use crate::sim::spin::ModeThresholds;

/// The 13 states of L runs, one array of lanes per component.
#[derive(Debug, Clone, Copy)]
pub struct LaneState<const L: usize> {
    pub pos: [Lanes<L>; 3],
    pub vel: [Lanes<L>; 3],
    pub quat: [Lanes<L>; 4],
    pub omega: [Lanes<L>; 3],
}

impl<const L: usize> LaneState<L> {
    /// `self + h d` (`State::plus`).
    #[inline(always)]
    fn plus(&self, h: Lanes<L>, d: &LaneState<L>) -> LaneState<L> {
        let mut n = *self;
        for k in 0..3 {
            n.pos[k] = self.pos[k] + h * d.pos[k];
            n.vel[k] = self.vel[k] + h * d.vel[k];
            n.omega[k] = self.omega[k] + h * d.omega[k];
        }
        for k in 0..4 {
            n.quat[k] = self.quat[k] + h * d.quat[k];
        }
        n
    }

    /// Lane `l` as a scalar state.
    #[inline]
    pub fn get(&self, l: usize) -> State {
        State {
            pos: self.pos.map(|x| x.0[l]),
            vel: self.vel.map(|x| x.0[l]),
            quat: self.quat.map(|x| x.0[l]),
            omega: self.omega.map(|x| x.0[l]),
        }
    }

    /// Sets lane `l` to `s`.
    pub fn set(&mut self, l: usize, s: &State) {
        for k in 0..3 {
            self.pos[k].0[l] = s.pos[k];
            self.vel[k].0[l] = s.vel[k];
            self.omega[k].0[l] = s.omega[k];
        }
        for k in 0..4 {
            self.quat[k].0[l] = s.quat[k];
        }
    }

    pub(super) fn splat(s: &State) -> Self {
        let mut n = LaneState {
            pos: [Lanes::ZERO; 3],
            vel: [Lanes::ZERO; 3],
            quat: [Lanes::ZERO; 4],
            omega: [Lanes::ZERO; 3],
        };
        for l in 0..L {
            n.set(l, s);
        }
        n
    }
}

/// Each lane's body and loads parameters: `RigidBody` and `AeroLoads` in lanes.
#[derive(Debug, Clone, Copy)]
pub struct LaneBody<const L: usize> {
    inv_mass: Lanes<L>,
    inertia: [[Lanes<L>; 3]; 3],
    inv_inertia: [[Lanes<L>; 3]; 3],
    rho_s: Lanes<L>,
    b_ft: Lanes<L>,
    cbar_ft: Lanes<L>,
    tethered: Mask<L>,
    tether_force: [Lanes<L>; 3],
    tether_moment: [Lanes<L>; 3],
    dt_s: Lanes<L>,
    /// The divergence limits (`ModeThresholds`).
    max_speed_fps: Lanes<L>,
    max_rate_rad_s: Lanes<L>,
}

impl<const L: usize> LaneBody<L> {
    /// Every lane a copy of the run `spec` with `model`.
    pub(super) fn splat(model: &AeroModel, spec: &RunSpec) -> Self {
        let mut b = Self::zeroed();
        for l in 0..L {
            b.set(l, model, spec);
        }
        b
    }

    pub(super) fn zeroed() -> Self {
        LaneBody {
            inv_mass: Lanes::ZERO,
            inertia: [[Lanes::ZERO; 3]; 3],
            inv_inertia: [[Lanes::ZERO; 3]; 3],
            rho_s: Lanes::ZERO,
            b_ft: Lanes::ZERO,
            cbar_ft: Lanes::ZERO,
            tethered: Mask::splat(false),
            tether_force: [Lanes::ZERO; 3],
            tether_moment: [Lanes::ZERO; 3],
            dt_s: Lanes::ZERO,
            max_speed_fps: Lanes::ZERO,
            max_rate_rad_s: Lanes::ZERO,
        }
    }

    /// Lane `l` takes the run `spec` with `model` (as `simulate_from` builds its body and
    /// loads).
    pub(super) fn set(&mut self, l: usize, model: &AeroModel, spec: &RunSpec) {
        let mut loads = AeroLoads::new(model, &spec.airframe, spec.rho_slug_ft3);
        loads.tether = spec.effects.tether;
        let body = RigidBody::from_airframe(&spec.effective_airframe());
        self.set_flight(l, &body, &loads, spec.dt_s, &spec.thresholds);
    }

    /// Lane `l` flies `body` under `loads` (their model aside: [`LaneModels`] holds it) in
    /// steps of `dt_s`, divergent past `th`'s limits.
    pub(super) fn set_flight(
        &mut self,
        l: usize,
        body: &RigidBody,
        loads: &AeroLoads,
        dt_s: f64,
        th: &ModeThresholds,
    ) {
        self.inv_mass.0[l] = 1.0 / body.mass;
        for i in 0..3 {
            for j in 0..3 {
                self.inertia[i][j].0[l] = body.inertia[i][j];
                self.inv_inertia[i][j].0[l] = body.inv_inertia[i][j];
            }
        }
        self.rho_s.0[l] = loads.rho_s;
        self.b_ft.0[l] = loads.b_ft;
        self.cbar_ft.0[l] = loads.cbar_ft;
        let (tf, tm) = loads.tether.map_or(([0.0; 3], [0.0; 3]), |t| t.loads());
        self.tethered.set(l, loads.tether.is_some());
        for k in 0..3 {
            self.tether_force[k].0[l] = tf[k];
            self.tether_moment[k].0[l] = tm[k];
        }
        self.dt_s.0[l] = dt_s;
        self.max_speed_fps.0[l] = th.max_speed_fps;
        self.max_rate_rad_s.0[l] = th.max_rate_rad_s;
    }
}

#[inline(always)]
fn cross<const L: usize>(a: [Lanes<L>; 3], b: [Lanes<L>; 3]) -> [Lanes<L>; 3] {
    [
        a[1] * b[2] - a[2] * b[1],
        a[2] * b[0] - a[0] * b[2],
        a[0] * b[1] - a[1] * b[0],
    ]
}

#[inline(always)]
fn mat_vec<const L: usize>(m: &[[Lanes<L>; 3]; 3], v: [Lanes<L>; 3]) -> [Lanes<L>; 3] {
    array(|i| m[i][0] * v[0] + m[i][1] * v[1] + m[i][2] * v[2])
}

/// `dynamics::derivative` with `AeroLoads`, in lanes.
#[inline(always)]
pub fn derivative_lanes<const L: usize>(
    body: &LaneBody<L>,
    models: &LaneModels<L>,
    s: &LaneState<L>,
) -> LaneState<L> {
    // AeroLoads::loads
    let a = AeroLanes::from_body_velocity(s.vel, s.omega);
    let c = models.eval(&a);
    let qs = 0.5 * body.rho_s * a.v * a.v;
    let mut force = [qs * c[0], qs * c[1], qs * c[2]];
    let mut moment = [
        qs * body.b_ft * c[3],
        qs * body.cbar_ft * c[4],
        qs * body.b_ft * c[5],
    ];
    if body.tethered.any() {
        for k in 0..3 {
            force[k] = body
                .tethered
                .select(force[k] + body.tether_force[k], force[k]);
            moment[k] = body
                .tethered
                .select(moment[k] + body.tether_moment[k], moment[k]);
        }
    }
    // The rigid-body equations.
    let [q0, q1, q2, q3] = s.quat;
    let c = quat_to_dcm([q0, q1, q2, q3]);
    let [p, q, r] = s.omega;
    let g_body = [G_FTPS2 * c[0][2], G_FTPS2 * c[1][2], G_FTPS2 * c[2][2]];
    let wxv = cross(s.omega, s.vel);
    let inv_m = body.inv_mass;
    let vel = array(|k| force[k] * inv_m + g_body[k] - wxv[k]);
    let h = mat_vec(&body.inertia, s.omega);
    let wxh = cross(s.omega, h);
    let omega = mat_vec(
        &body.inv_inertia,
        [moment[0] - wxh[0], moment[1] - wxh[1], moment[2] - wxh[2]],
    );
    let quat = [
        -0.5 * (p * q1 + q * q2 + r * q3),
        0.5 * (p * q0 + r * q2 - q * q3),
        0.5 * (q * q0 - r * q1 + p * q3),
        0.5 * (r * q0 + q * q1 - p * q2),
    ];
    let v = s.vel;
    let pos = array(|k| c[0][k] * v[0] + c[1][k] * v[1] + c[2][k] * v[2]);
    LaneState {
        pos,
        vel,
        quat,
        omega,
    }
}

/// `dynamics::quat_to_dcm` in lanes.
#[inline(always)]
fn quat_to_dcm<const L: usize>(q: [Lanes<L>; 4]) -> [[Lanes<L>; 3]; 3] {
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

/// `dynamics::rk4_step` in lanes, each with its own step; `derivative` is
/// [`derivative_lanes`] compiled for the kernel's instructions (one copy, called four times:
/// four inlined copies overflowed the instruction cache).
#[inline(always)]
pub fn rk4_lanes<const L: usize>(
    body: &LaneBody<L>,
    s: &LaneState<L>,
    derivative: impl Fn(&LaneState<L>) -> LaneState<L>,
) -> LaneState<L> {
    let dt = body.dt_s;
    let k1 = derivative(s);
    let k2 = derivative(&s.plus(0.5 * dt, &k1));
    let k3 = derivative(&s.plus(0.5 * dt, &k2));
    let k4 = derivative(&s.plus(dt, &k3));
    let h6 = dt / 6.0;
    #[inline(always)]
    fn combine<const L: usize>(h6: Lanes<L>, a: Lanes<L>, b: [Lanes<L>; 4]) -> Lanes<L> {
        a + h6 * (b[0] + 2.0 * b[1] + 2.0 * b[2] + b[3])
    }
    let comb = |a, b1, b2, b3, b4| combine(h6, a, [b1, b2, b3, b4]);
    let mut n = *s;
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
    let [a, b, c, d] = n.quat;
    let qn = (a * a + b * b + c * c + d * d).sqrt();
    let positive = qn.gt(Lanes::ZERO);
    for x in &mut n.quat {
        *x = positive.select(*x / qn, *x);
    }
    n
}

/// What the bookkeeping needs of each lane after a step (`run::RunTrack::after_step_with`):
/// whether the divergence test may find something, and the sample.
#[derive(Debug, Clone, Copy)]
pub struct Observed<const L: usize> {
    /// A state not finite, or past a speed or rate limit (`run::divergence`'s tests).
    pub flagged: Mask<L>,
    pub alpha_deg: Lanes<L>,
    pub beta_deg: Lanes<L>,
    pub spin_rate_hat: Lanes<L>,
    pub v_fps: Lanes<L>,
    pub vertical_rate: Lanes<L>,
}

/// [`Observed`] of the lanes `s`; the sample only when `sampling` (else zeros).
#[inline(always)]
pub(super) fn observe<const L: usize>(
    body: &LaneBody<L>,
    s: &LaneState<L>,
    sampling: bool,
) -> Observed<L> {
    let norm = |a: [Lanes<L>; 3]| (a[0] * a[0] + a[1] * a[1] + a[2] * a[2]).sqrt();
    let speed = norm(s.vel);
    let rate = norm(s.omega);
    let mut finite = Mask::splat(true);
    for x in s.pos.iter().chain(&s.vel).chain(&s.quat).chain(&s.omega) {
        finite = finite.and(x.is_finite());
    }
    let flagged = (!finite)
        .or(speed.gt(body.max_speed_fps))
        .or(rate.gt(body.max_rate_rad_s));
    let zero = Lanes::ZERO;
    let mut o = Observed {
        flagged,
        alpha_deg: zero,
        beta_deg: zero,
        spin_rate_hat: zero,
        v_fps: zero,
        vertical_rate: zero,
    };
    if sampling {
        // Sample::of: the aerodynamic state, spin_rate_hat and State::vertical_rate.
        let a = AeroLanes::from_body_velocity(s.vel, s.omega);
        let c = quat_to_dcm(s.quat);
        let [p, q, r] = s.omega;
        o.alpha_deg = a.alpha_deg;
        o.beta_deg = a.beta_deg;
        o.v_fps = a.v;
        o.spin_rate_hat =
            rate * body.b_ft / (2.0 * speed.max(crate::model::aero::MIN_AIRSPEED_FPS));
        o.vertical_rate = c[0][2] * p + c[1][2] * q + c[2][2] * r;
    }
    o
}

//! The CPU ensemble kernel: L runs stepped at once in the SIMD lanes of one core (4 with
//! AVX2, 8 with AVX-512), in f64, computing bit for bit what the scalar path computes.
//!
//! - **State** is a structure of arrays, L lanes per component (`LaneState`); each lane's
//!   parameters (mass, inertia, geometry, tether) likewise (`LaneBody`).
//! - **One step** ([`Block::step`]) is RK4 over the lanes: `model::aero_lanes` evaluates the
//!   model, [`derivative_lanes`] is `dynamics::derivative`. It is compiled once per
//!   instruction set (`#[target_feature]`) and chosen at run time ([`Kernel::detect`]).
//! - **Between steps** each lane's run is kept by `run::RunTrack`, the bookkeeping the scalar
//!   loop uses (divergence, window statistics, the settling rule). A lane whose run ends
//!   takes the next run at once; the other lanes go on.
//! - Runs the lanes cannot take (an unfolded model, a time history asked for, no steps, an
//!   unsolved start) run on the scalar path in the same worker.
//!
//! Agreement with the scalar path: every formula is written in the scalar code's order, Rust
//! never fuses a multiply and an add, and the transcendental functions are libm's, lane by
//! lane. `tests/ensemble.rs` checks states, coefficients and labels against the scalar path.

// The lane loops index several arrays by the lane number, as vectorized code reads.
#![allow(clippy::needless_range_loop)]

use std::collections::VecDeque;
use std::fmt;
use std::str::FromStr;
use std::sync::Mutex;

use crate::error::Result;
use crate::model::aero::AeroModel;
use crate::model::aero_lanes::{AeroLanes, CellHints, LaneModels, lane_compatible};
use crate::model::airframe::G_FTPS2;
use crate::model::database::Database;
use crate::model::lanes::{Lanes, Mask, array};
use crate::sim::dynamics::{RigidBody, State};
use crate::sim::run::{RunResult, RunSpec, RunTrack, simulate};
use crate::sim::spin::Sample;

/// `--simd` and `SPINX_SIMD`: which CPU kernel runs ensembles.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Simd {
    /// The scalar reference path, one run per thread.
    Off,
    /// The widest lanes this CPU has that pay (see [`Kernel::detect`]), else scalar.
    #[default]
    Auto,
    /// 4 lanes (AVX2), falling back to scalar on a CPU without it.
    Avx2,
    /// 8 lanes (AVX-512F), falling back to AVX2, then scalar.
    Avx512,
}

impl Simd {
    pub const ALL: [Simd; 4] = [Simd::Off, Simd::Auto, Simd::Avx2, Simd::Avx512];

    pub fn name(self) -> &'static str {
        match self {
            Simd::Off => "off",
            Simd::Auto => "auto",
            Simd::Avx2 => "avx2",
            Simd::Avx512 => "avx512",
        }
    }

    /// `SPINX_SIMD` if set (an unknown value is an error naming the accepted ones), else auto.
    pub fn from_env() -> std::result::Result<Simd, String> {
        match std::env::var("SPINX_SIMD") {
            Ok(v) if !v.trim().is_empty() => v.parse().map_err(|e| format!("SPINX_SIMD: {e}")),
            _ => Ok(Simd::Auto),
        }
    }
}

impl fmt::Display for Simd {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

impl FromStr for Simd {
    type Err = String;
    fn from_str(s: &str) -> std::result::Result<Self, Self::Err> {
        let norm = s.trim().to_ascii_lowercase().replace(['-', '_'], "");
        Simd::ALL
            .into_iter()
            .find(|m| m.name() == norm)
            .ok_or_else(|| {
                format!(
                    "unknown SIMD mode `{s}` (expected one of {})",
                    Simd::ALL.map(Simd::name).join(", ")
                )
            })
    }
}

/// The kernel of this process's CPU ensembles: chosen once, by [`configure`] (the CLI's
/// `--simd`) or else from `SPINX_SIMD` (auto when unset or not understood).
static KERNEL: std::sync::OnceLock<(Kernel, Option<String>)> = std::sync::OnceLock::new();

/// Chooses the kernel of this process's CPU ensembles (the first choice holds) and returns it
/// with the sentence to say once when the CPU lacked the instructions asked for.
pub fn configure(mode: Simd) -> (Kernel, Option<String>) {
    KERNEL.get_or_init(|| Kernel::detect(mode)).clone()
}

/// The kernel of this process's CPU ensembles.
pub fn kernel() -> Kernel {
    KERNEL
        .get_or_init(|| Kernel::detect(Simd::from_env().unwrap_or_default()))
        .0
}

/// The kernel that runs: the scalar path, or lanes of one instruction set.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Kernel {
    Scalar,
    /// 4 f64 lanes, AVX2 (and FMA available, though never used: no fused operations).
    Avx2x4,
    /// 8 f64 lanes, AVX-512F.
    Avx512x8,
}

impl Kernel {
    /// f64 lanes per core.
    pub fn lanes(self) -> usize {
        match self {
            Kernel::Scalar => 1,
            Kernel::Avx2x4 => 4,
            Kernel::Avx512x8 => 8,
        }
    }

    /// True when this is `k` and the CPU has its instructions.
    pub fn runs_here(self, k: Kernel) -> bool {
        let (avx2, avx512) = cpu_features();
        self == k
            && match k {
                Kernel::Scalar => true,
                Kernel::Avx2x4 => avx2,
                Kernel::Avx512x8 => avx512,
            }
    }

    pub fn label(self) -> &'static str {
        match self {
            Kernel::Scalar => "scalar",
            Kernel::Avx2x4 => "AVX2, 4 lanes",
            Kernel::Avx512x8 => "AVX-512, 8 lanes",
        }
    }

    /// The kernel `mode` asks for on this CPU, and a sentence when the CPU lacks the
    /// instructions and a narrower kernel runs instead (for the caller to say once).
    ///
    /// `auto` takes AVX2: on the machine measured (`spinx bench`), 8 AVX-512 lanes ran slower
    /// than 4 AVX2 lanes (the gathers, cell searches and libm calls are lane by lane, and
    /// many CPUs lower their clock for AVX-512). `avx512` asks for it explicitly.
    pub fn detect(mode: Simd) -> (Kernel, Option<String>) {
        let (avx2, avx512) = cpu_features();
        let none = |what: &str| {
            Some(format!(
                "SIMD: this CPU has no {what}; the scalar kernel runs (--simd off says so \
                 without this line)"
            ))
        };
        match mode {
            Simd::Off => (Kernel::Scalar, None),
            Simd::Auto | Simd::Avx2 if avx2 => (Kernel::Avx2x4, None),
            Simd::Auto | Simd::Avx2 => (Kernel::Scalar, none("AVX2")),
            Simd::Avx512 if avx512 => (Kernel::Avx512x8, None),
            Simd::Avx512 if avx2 => (
                Kernel::Avx2x4,
                Some("SIMD: this CPU has no AVX-512F; the AVX2 kernel runs".to_owned()),
            ),
            Simd::Avx512 => (Kernel::Scalar, none("AVX2 or AVX-512F")),
        }
    }
}

/// (AVX2 with FMA, AVX-512F) on this CPU.
fn cpu_features() -> (bool, bool) {
    #[cfg(target_arch = "x86_64")]
    {
        let avx2 = std::arch::is_x86_feature_detected!("avx2")
            && std::arch::is_x86_feature_detected!("fma");
        (avx2, avx2 && std::arch::is_x86_feature_detected!("avx512f"))
    }
    #[cfg(not(target_arch = "x86_64"))]
    {
        (false, false)
    }
}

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

    fn splat(s: &State) -> Self {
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
    fn splat(spec: &RunSpec) -> Self {
        let mut b = LaneBody {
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
        };
        for l in 0..L {
            b.set(l, spec);
        }
        b
    }

    /// Lane `l` takes the run `spec` (as `simulate_from` builds its body and loads).
    fn set(&mut self, l: usize, spec: &RunSpec) {
        let body = RigidBody::from_airframe(&spec.effective_airframe());
        self.inv_mass.0[l] = 1.0 / body.mass;
        for i in 0..3 {
            for j in 0..3 {
                self.inertia[i][j].0[l] = body.inertia[i][j];
                self.inv_inertia[i][j].0[l] = body.inv_inertia[i][j];
            }
        }
        let g = &spec.airframe.geometry;
        self.rho_s.0[l] = spec.rho_slug_ft3 * g.s_ft2;
        self.b_ft.0[l] = g.b_ft;
        self.cbar_ft.0[l] = g.cbar_ft;
        let (tf, tm) = spec
            .effects
            .tether
            .map_or(([0.0; 3], [0.0; 3]), |t| t.loads());
        self.tethered.set(l, spec.effects.tether.is_some());
        for k in 0..3 {
            self.tether_force[k].0[l] = tf[k];
            self.tether_moment[k].0[l] = tm[k];
        }
        self.dt_s.0[l] = spec.dt_s;
        self.max_speed_fps.0[l] = spec.thresholds.max_speed_fps;
        self.max_rate_rad_s.0[l] = spec.thresholds.max_rate_rad_s;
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
fn observe<const L: usize>(body: &LaneBody<L>, s: &LaneState<L>, sampling: bool) -> Observed<L> {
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

/// A run the kernel is given: an id the caller knows it by, its model and its spec.
pub struct Job {
    pub id: usize,
    pub model: AeroModel,
    pub spec: RunSpec,
}

/// A lane's run: its job and its bookkeeping (None once it ended).
struct Lane {
    job: Job,
    track: Option<RunTrack>,
}

/// L lanes in flight.
pub struct Block<const L: usize> {
    lanes: Vec<Lane>,
    state: LaneState<L>,
    body: LaneBody<L>,
    /// Whether any lane wants the next step's sample, and what the last step observed.
    sampling: bool,
    observed: Option<Observed<L>>,
    /// Each lane's last cells, where the next step's searches start.
    hints: CellHints<L>,
}

impl<const L: usize> Block<L> {
    /// A block of idle lanes, each a copy of `template` started at `s0` (an idle lane steps
    /// on and is ignored until [`Block::load`] gives it a run).
    fn new(template: &Job, s0: &State) -> Self {
        let lanes = (0..L)
            .map(|_| Lane {
                job: Job {
                    id: template.id,
                    model: template.model.clone(),
                    spec: template.spec.clone(),
                },
                track: None,
            })
            .collect();
        Block {
            lanes,
            state: LaneState::splat(s0),
            body: LaneBody::splat(&template.spec),
            sampling: false,
            observed: None,
            hints: CellHints::new(),
        }
    }

    /// Puts `job` (started at `s0`) into lane `l`.
    fn load(&mut self, l: usize, job: Job, s0: &State) {
        self.body.set(l, &job.spec);
        self.state.set(l, s0);
        let track = RunTrack::new(&job.spec, s0, 0);
        self.lanes[l] = Lane {
            job,
            track: Some(track),
        };
    }

    fn models(&self) -> [&AeroModel; L] {
        let mut m = [&self.lanes[0].job.model; L];
        for (l, x) in m.iter_mut().enumerate() {
            *x = &self.lanes[l].job.model;
        }
        m
    }

    /// One RK4 step of every lane, with the scalar build of the derivative (a CPU without
    /// the kernel's instructions).
    fn step_body(&mut self) {
        let models = LaneModels::new(self.models(), &self.hints);
        let body = self.body;
        self.state = rk4_lanes(&body, &self.state, |s| derivative_lanes(&body, &models, s));
        self.observed = Some(observe(&body, &self.state, self.sampling));
    }

    /// One RK4 step of every lane with `kernel`'s instructions.
    pub fn step(&mut self, kernel: Kernel) {
        #[cfg(target_arch = "x86_64")]
        {
            let (avx2, avx512) = cpu_features();
            if kernel == Kernel::Avx2x4 && avx2 {
                // SAFETY: the CPU has AVX2 and FMA (checked just above).
                return unsafe { step_avx2(self) };
            }
            if kernel == Kernel::Avx512x8 && avx512 {
                // SAFETY: the CPU has AVX-512F (checked just above).
                return unsafe { step_avx512(self) };
            }
        }
        let _ = kernel;
        self.step_body();
    }
}

// The per-instruction-set copies of the hot loops. Each is a `#[target_feature]` function
// that calls `#[inline(always)]` code directly: code reached through a closure or a call
// LLVM does not inline is compiled for the baseline CPU, without the vector instructions.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
fn step_avx2<const L: usize>(b: &mut Block<L>) {
    let models = LaneModels::new(b.models(), &b.hints);
    let body = b.body;
    b.state = rk4_lanes(&body, &b.state, |s| derivative_avx2(&body, &models, s));
    b.observed = Some(observe(&body, &b.state, b.sampling));
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
#[inline(never)]
fn derivative_avx2<const L: usize>(
    body: &LaneBody<L>,
    models: &LaneModels<L>,
    s: &LaneState<L>,
) -> LaneState<L> {
    derivative_lanes(body, models, s)
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f,avx2,fma")]
fn step_avx512<const L: usize>(b: &mut Block<L>) {
    let models = LaneModels::new(b.models(), &b.hints);
    let body = b.body;
    b.state = rk4_lanes(&body, &b.state, |s| derivative_avx512(&body, &models, s));
    b.observed = Some(observe(&body, &b.state, b.sampling));
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f,avx2,fma")]
#[inline(never)]
fn derivative_avx512<const L: usize>(
    body: &LaneBody<L>,
    models: &LaneModels<L>,
    s: &LaneState<L>,
) -> LaneState<L> {
    derivative_lanes(body, models, s)
}

/// Runs a job that the lanes do not take on the scalar path.
fn scalar(job: &Job) -> RunResult {
    simulate(&job.model, &job.spec, 0)
}

/// At most this many runs wait in a worker for a block of other options; past it the block
/// drains and the next one takes them.
const MAX_DEFERRED: usize = 256;

/// One worker: takes jobs from `next` until it is empty, runs them in blocks of L lanes with
/// `kernel` and hands each result to `done` as its run ends (in the order they end).
fn worker<const L: usize>(
    kernel: Kernel,
    next: &mut dyn FnMut() -> Option<Result<Job>>,
    done: &mut dyn FnMut(&Job, RunResult) -> Result<()>,
) -> Result<()> {
    let mut feed = Feed {
        next,
        deferred: VecDeque::new(),
        source_empty: false,
    };
    while let Some((first, s0)) = feed.take(None, done)? {
        let mut block = Block::<L>::new(&first, &s0);
        block.load(0, first, &s0);
        let mut filling = true;
        for l in 1..L {
            match feed.take(Some(&block.lanes[0].job.model), done)? {
                Some((job, s0)) => block.load(l, job, &s0),
                None => {
                    filling = false;
                    break;
                }
            }
        }
        // Step until every lane's run has ended; a lane whose run ends takes the next one.
        while block.lanes.iter().any(|lane| lane.track.is_some()) {
            block.sampling = block
                .lanes
                .iter()
                .any(|x| x.track.as_ref().is_some_and(RunTrack::wants_sample));
            block.step(kernel);
            let o = block.observed.expect("a step observes");
            for l in 0..L {
                let Some(track) = block.lanes[l].track.as_mut() else {
                    continue;
                };
                let sample = |t| Sample {
                    t,
                    alpha_deg: o.alpha_deg.0[l],
                    beta_deg: o.beta_deg.0[l],
                    spin_rate_hat: o.spin_rate_hat.0[l],
                    v_fps: o.v_fps.0[l],
                    vertical_rate: o.vertical_rate.0[l],
                };
                let s = block.state.get(l);
                let Some(result) = track.after_step_with(&s, o.flagged.get(l), sample) else {
                    continue;
                };
                block.lanes[l].track = None;
                done(&block.lanes[l].job, result)?;
                if filling {
                    // Every lane's model fits the first one's, so lane l's still stands for
                    // the block.
                    match feed.take(Some(&block.lanes[l].job.model), done)? {
                        Some((job, s0)) => block.load(l, job, &s0),
                        None => filling = false,
                    }
                }
            }
        }
    }
    Ok(())
}

/// A worker's supply of runs: the shared source, and the runs it took that did not fit the
/// block in flight (other options), kept for the next block.
struct Feed<'a> {
    next: &'a mut dyn FnMut() -> Option<Result<Job>>,
    deferred: VecDeque<Job>,
    source_empty: bool,
}

impl Feed<'_> {
    /// The next run a lane of the block keyed by `block` can take, with its start; `None`
    /// when there is none (the source is empty, or too many runs wait for another block).
    /// Runs the lanes never take run on the scalar path on the way.
    fn take(
        &mut self,
        block: Option<&AeroModel>,
        done: &mut dyn FnMut(&Job, RunResult) -> Result<()>,
    ) -> Result<Option<(Job, State)>> {
        let fits = |j: &Job| block.is_none_or(|b| lane_compatible(b, &j.model));
        if let Some(i) = self.deferred.iter().position(fits) {
            let job = self.deferred.remove(i).expect("index found");
            let s0 = job
                .spec
                .initial
                .state()
                .expect("deferred runs have a start");
            return Ok(Some((job, s0)));
        }
        while !self.source_empty && self.deferred.len() < MAX_DEFERRED {
            let Some(job) = (self.next)() else {
                self.source_empty = true;
                break;
            };
            let job = job?;
            match job.spec.initial.state() {
                Some(s0) if job.model.is_folded() && job.spec.steps() > 0 => {
                    if fits(&job) {
                        return Ok(Some((job, s0)));
                    }
                    self.deferred.push_back(job);
                }
                _ => {
                    let r = scalar(&job);
                    done(&job, r)?
                }
            }
        }
        Ok(None)
    }
}

/// The scalar path over the jobs, one after another.
fn scalar_worker(
    next: &mut dyn FnMut() -> Option<Result<Job>>,
    done: &mut dyn FnMut(&Job, RunResult) -> Result<()>,
) -> Result<()> {
    while let Some(job) = next() {
        let job = job?;
        let r = scalar(&job);
        done(&job, r)?;
    }
    Ok(())
}

/// Runs every job from `jobs` on `threads` workers with `kernel`, each result handed to
/// `done` with its job as its run ends. The first error (from a job or from `done`) stops the workers.
pub fn run_jobs<I>(
    kernel: Kernel,
    threads: usize,
    jobs: I,
    done: &(dyn Fn(&Job, RunResult) -> Result<()> + Sync),
) -> Result<()>
where
    I: Iterator<Item = Result<Job>> + Send,
{
    let jobs = Mutex::new(jobs);
    let failed = std::sync::atomic::AtomicBool::new(false);
    let work = || -> Result<()> {
        let mut next = || {
            if failed.load(std::sync::atomic::Ordering::Relaxed) {
                return None;
            }
            jobs.lock().expect("no worker panics holding it").next()
        };
        let mut done = |j: &Job, r| done(j, r);
        let r = match kernel {
            Kernel::Scalar => scalar_worker(&mut next, &mut done),
            Kernel::Avx2x4 => worker::<4>(kernel, &mut next, &mut done),
            Kernel::Avx512x8 => worker::<8>(kernel, &mut next, &mut done),
        };
        if r.is_err() {
            failed.store(true, std::sync::atomic::Ordering::Relaxed);
        }
        r
    };
    // On rayon's pool: RAYON_NUM_THREADS holds, and a caller already on the pool does not
    // oversubscribe the cores.
    use rayon::prelude::*;
    (0..threads.max(1))
        .into_par_iter()
        .map(|_| work())
        .collect::<Result<Vec<()>>>()?;
    Ok(())
}

/// Simulates every run on the CPU, in parallel: the ensemble kernel of this process
/// ([`kernel`]) when no history is asked for, else the scalar path.
pub fn simulate_ensemble(
    db: &Database,
    specs: &[RunSpec],
    history_every: usize,
) -> Result<Vec<RunResult>> {
    let kernel = kernel();
    if history_every > 0 || kernel == Kernel::Scalar {
        use rayon::prelude::*;
        return specs
            .par_iter()
            .map(|s| {
                let model = s.aero_model(db)?;
                Ok(simulate(&model, s, history_every))
            })
            .collect();
    }
    simulate_ensemble_with(kernel, db, specs)
}

/// [`simulate_ensemble`] with `kernel`, on all threads, without histories.
pub fn simulate_ensemble_with(
    kernel: Kernel,
    db: &Database,
    specs: &[RunSpec],
) -> Result<Vec<RunResult>> {
    let results = std::sync::Mutex::new(vec![None; specs.len()]);
    let jobs = specs.iter().enumerate().map(|(id, s)| {
        Ok(Job {
            id,
            model: s.aero_model(db)?,
            spec: s.clone(),
        })
    });
    run_jobs(kernel, rayon::current_num_threads(), jobs, &|job, r| {
        results.lock().expect("no thread panics holding it")[job.id] = Some(r);
        Ok(())
    })?;
    Ok(results
        .into_inner()
        .expect("no thread panics holding it")
        .into_iter()
        .map(|r| r.expect("every run reported"))
        .collect())
}

/// Where a lane kernel's time goes, ns per lane and model evaluation (`spinx bench`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StageTimes {
    /// Airspeed, angles and direction cosines from (u, v, w), with libm's atan2 and asin.
    pub aero_state_ns: f64,
    /// The cell searches alone.
    pub lookups_ns: f64,
    /// The blending split alone.
    pub blending_ns: f64,
    /// The whole model (lookups, blending, interpolation, CG transfer), from the state.
    pub model_ns: f64,
    /// One derivative: the aerodynamic state, the model and the equations of motion.
    pub derivative_ns: f64,
}

/// Times the stages of `kernel`'s model evaluation and derivative over `states`, with lane l
/// of each block using `models[l % len]` and every lane the body of `spec`.
pub fn profile(
    kernel: Kernel,
    models: &[AeroModel],
    spec: &RunSpec,
    states: &[State],
) -> StageTimes {
    #[cfg(target_arch = "x86_64")]
    {
        let (avx2, avx512) = cpu_features();
        if kernel == Kernel::Avx2x4 && avx2 {
            // SAFETY: the CPU has AVX2 and FMA (checked just above).
            return unsafe { profile_avx2(models, spec, states) };
        }
        if kernel == Kernel::Avx512x8 && avx512 {
            // SAFETY: the CPU has AVX-512F (checked just above).
            return unsafe { profile_avx512(models, spec, states) };
        }
    }
    match kernel {
        Kernel::Avx512x8 => profile_lanes::<8>(models, spec, states),
        _ => profile_lanes::<4>(models, spec, states),
    }
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
fn profile_avx2(models: &[AeroModel], spec: &RunSpec, states: &[State]) -> StageTimes {
    profile_lanes::<4>(models, spec, states)
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f,avx2,fma")]
fn profile_avx512(models: &[AeroModel], spec: &RunSpec, states: &[State]) -> StageTimes {
    profile_lanes::<8>(models, spec, states)
}

/// The stages [`profile`] times.
#[derive(Clone, Copy)]
enum Stage {
    AeroState,
    Lookups,
    Blending,
    Model,
    Derivative,
}

#[inline(always)]
fn profile_lanes<const L: usize>(
    models: &[AeroModel],
    spec: &RunSpec,
    states: &[State],
) -> StageTimes {
    use std::hint::black_box;
    use std::time::Instant;
    let lane_of: [&AeroModel; L] = std::array::from_fn(|l| &models[l % models.len()]);
    let body = LaneBody::<L>::splat(spec);
    let mut blocks: Vec<LaneState<L>> = Vec::new();
    for c in states.chunks_exact(L) {
        let mut s = LaneState::splat(&c[0]);
        for (l, x) in c.iter().enumerate() {
            s.set(l, x);
        }
        blocks.push(s);
    }
    let mut aero = Vec::with_capacity(blocks.len());
    for s in &blocks {
        aero.push(AeroLanes::from_body_velocity(s.vel, s.omega));
    }
    // Each block keeps its own cell hints, as a block of runs does: after the first pass they
    // hold, as they mostly do from one step to the next.
    let hints: Vec<CellHints<L>> = blocks.iter().map(|_| CellHints::new()).collect();
    let lane_models: Vec<LaneModels<L>> =
        hints.iter().map(|h| LaneModels::new(lane_of, h)).collect();
    let evals = (blocks.len() * L).max(1);
    let reps = (400_000 / evals).max(1);
    let mut ns = [0.0; 5];
    for (i, stage) in [
        Stage::AeroState,
        Stage::Lookups,
        Stage::Blending,
        Stage::Model,
        Stage::Derivative,
    ]
    .into_iter()
    .enumerate()
    {
        let mut best = f64::INFINITY;
        for _ in 0..3 {
            let t0 = Instant::now();
            let mut sink = 0.0;
            for _ in 0..reps {
                for ((s, a), lane_models) in blocks.iter().zip(&aero).zip(&lane_models) {
                    let (s, a) = (black_box(s), black_box(a));
                    sink += match stage {
                        Stage::AeroState => {
                            AeroLanes::from_body_velocity(s.vel, s.omega).alpha_deg.0[0]
                        }
                        Stage::Lookups => lane_models.lookups(a).0[0],
                        Stage::Blending => lane_models.split(a)[0].0[0],
                        Stage::Model => lane_models.eval(a)[4].0[0],
                        Stage::Derivative => derivative_lanes(&body, lane_models, s).omega[1].0[0],
                    };
                }
            }
            black_box(sink);
            best = best.min(t0.elapsed().as_secs_f64());
        }
        ns[i] = best * 1e9 / (reps * evals) as f64;
    }
    StageTimes {
        aero_state_ns: ns[0],
        lookups_ns: ns[1],
        blending_ns: ns[2],
        model_ns: ns[3],
        derivative_ns: ns[4],
    }
}

//! Periodic orbits of the reduced state: the oscillatory spin as an orbit x(T; x0) = x0 of
//! the 8 states of [`crate::steady::reduced`], with its period T and its Floquet multipliers.
//!
//! **Shooting.** The unknowns are the orbit's point x0 on a Poincaré section and its period T:
//!
//! ```text
//!   phi(x0, T) - x0 = 0      8 equations: the state comes back after T
//!   s(x0)          = 0      the phase condition: x0 lies on the section
//! ```
//!
//! with phi the flow of the same RK4 `run` uses, in n equal steps of T/n (n fixed during a solve,
//! so phi is smooth in T), and s(x) = alpha(x) - alpha_s: the section is the plane of the
//! orbit's mean angle of attack, crossed upward. Newton's method solves the nine equations; its
//! Jacobian holds the monodromy matrix M = dphi/dx0, by forward differences (the eight
//! perturbed trajectories and one in T beside the nominal), and dphi/dT.
//!
//! **Floquet multipliers** are M's eigenvalues at the solution. One of them belongs to the flow
//! direction and is 1 in exact arithmetic; its distance from 1 measures the accuracy of the
//! others (the tables are piecewise linear, and an RK4 step that straddles a breakpoint loses
//! order). The orbit is stable when every other multiplier lies inside the unit circle.
//!
//! The solver itself ([`shoot`]) knows only a [`Flow`], so it is tested on a system whose
//! orbit is known by hand.

use nalgebra::{DMatrix, DVector};
use rayon::prelude::*;
use serde::Serialize;

use crate::sim::dynamics::{AeroLoads, State};
use crate::sim::ensemble::batch::{Flight, fly};
use crate::sim::ensemble::kernel;
use crate::sim::spin::{Direction, Sample, spin_rate_hat};
use crate::steady::plant::Plant;
use crate::steady::reduced::{Chart, Reduced, down_axis_of};

/// An autonomous system's flow in local coordinates, as shooting needs it.
pub trait Flow: Sync {
    /// The number of coordinates.
    fn dim(&self) -> usize;
    /// The state reached from `y` after time `t` in `steps` equal steps; None where the
    /// trajectory diverged.
    fn flow(&self, y: &[f64], t: f64, steps: usize) -> Option<Vec<f64>>;
    /// [`Flow::flow`] from each of `starts` (a state and a time), in `steps` steps each: the
    /// perturbed trajectories of a Jacobian, independent, so on rayon's threads (a flow may
    /// fly them together in lanes).
    fn flows(&self, starts: &[(Vec<f64>, f64)], steps: usize) -> Vec<Option<Vec<f64>>> {
        starts
            .par_iter()
            .map(|(y, t)| self.flow(y, *t, steps))
            .collect()
    }
    /// The section function, zero on the Poincaré section, in units of order one.
    fn section(&self, y: &[f64]) -> f64;
    /// A typical size of each coordinate: residuals and finite-difference steps are scaled by
    /// it.
    fn scale(&self) -> Vec<f64>;
}

/// The tunables of the shooting method.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ShootingRules {
    /// Converged when the scaled residual norm is below this. Default 1e-9.
    pub tol: f64,
    /// At most this many Newton iterations. Default 25.
    pub max_iterations: usize,
    /// Forward-difference step, relative to each coordinate's scale. Default 1e-6.
    pub fd_relative: f64,
    /// The largest Newton step of a scaled coordinate (a longer one is shortened as a whole).
    /// Default 0.2.
    pub max_step: f64,
}

impl Default for ShootingRules {
    fn default() -> Self {
        ShootingRules {
            tol: 1e-9,
            max_iterations: 25,
            fd_relative: 1e-6,
            max_step: 0.2,
        }
    }
}

/// A periodic orbit found by shooting.
#[derive(Debug, Clone, PartialEq)]
pub struct Shot {
    /// The orbit's point on the section.
    pub y0: Vec<f64>,
    /// Its period.
    pub period: f64,
    /// The steps over one period.
    pub steps: usize,
    /// The Floquet multipliers (re, im), largest modulus first.
    pub multipliers: Vec<[f64; 2]>,
    /// The distance of the multiplier nearest 1 from 1.
    pub trivial_error: f64,
    /// Every multiplier but the trivial one inside the unit circle.
    pub stable: bool,
    /// The scaled residual norm at the solution.
    pub residual: f64,
    pub iterations: usize,
}

impl Shot {
    /// The multipliers other than the trivial one.
    pub fn nontrivial(&self) -> Vec<[f64; 2]> {
        nontrivial(&self.multipliers)
    }
}

/// The multipliers `m` but the trivial one (the one nearest 1).
pub fn nontrivial(m: &[[f64; 2]]) -> Vec<[f64; 2]> {
    let mut m = m.to_vec();
    if let Some(i) = trivial_index(&m) {
        m.remove(i);
    }
    m
}

pub fn modulus(m: &[f64; 2]) -> f64 {
    m[0].hypot(m[1])
}

fn trivial_index(m: &[[f64; 2]]) -> Option<usize> {
    (0..m.len()).min_by(|&a, &b| {
        let d = |x: &[f64; 2]| (x[0] - 1.0).hypot(x[1]);
        d(&m[a]).total_cmp(&d(&m[b]))
    })
}

/// The scaled residual [(phi - y)/scale; s] and the end state.
fn residual(
    flow: &impl Flow,
    sc: &[f64],
    y: &[f64],
    t: f64,
    steps: usize,
) -> Option<(Vec<f64>, DVector<f64>)> {
    let n = sc.len();
    let end = flow.flow(y, t, steps)?;
    let mut r = DVector::zeros(n + 1);
    for i in 0..n {
        r[i] = (end[i] - y[i]) / sc[i];
    }
    r[n] = flow.section(y);
    r.iter().all(|x| x.is_finite()).then_some((end, r))
}

/// The Jacobian of the scaled residual in scaled unknowns (y_j / scale_j, t / t_scale), and the
/// monodromy matrix dphi/dy (unscaled), at (y, t) where the flow ends at `end`.
fn jacobian(
    flow: &impl Flow,
    rules: &ShootingRules,
    (sc, t_scale): (&[f64], f64),
    (y, t, steps): (&[f64], f64, usize),
    end: &[f64],
) -> Option<(DMatrix<f64>, DMatrix<f64>)> {
    let n = sc.len();
    let s0 = flow.section(y);
    // The n perturbed states, then the period.
    let steps_h: Vec<f64> = (0..=n)
        .map(|j| rules.fd_relative * if j < n { sc[j] } else { t })
        .collect();
    let starts: Vec<(Vec<f64>, f64)> = (0..=n)
        .map(|j| {
            let mut yp = y.to_vec();
            if j < n {
                yp[j] += steps_h[j];
                (yp, t)
            } else {
                (yp, t + steps_h[j])
            }
        })
        .collect();
    let columns: Vec<Option<(Vec<f64>, f64)>> = flow
        .flows(&starts, steps)
        .into_iter()
        .zip(&steps_h)
        .map(|(e, &h)| Some((e?, h)))
        .collect();
    let mut jac = DMatrix::zeros(n + 1, n + 1);
    let mut mono = DMatrix::zeros(n, n);
    for (j, col) in columns.into_iter().enumerate() {
        let (e, h) = col?;
        for i in 0..n {
            let d = (e[i] - end[i]) / h;
            if j < n {
                mono[(i, j)] = d;
                jac[(i, j)] = (d - if i == j { 1.0 } else { 0.0 }) * sc[j] / sc[i];
            } else {
                jac[(i, j)] = d * t_scale / sc[i];
            }
        }
        if j < n {
            let mut yp = y.to_vec();
            yp[j] += h;
            jac[(n, j)] = (flow.section(&yp) - s0) / h * sc[j];
        }
    }
    jac.iter().all(|x| x.is_finite()).then_some((jac, mono))
}

/// The Floquet multipliers of the monodromy matrix `mono` (largest modulus first), the
/// distance of the trivial one from 1, and whether every other lies inside the unit circle.
pub fn floquet(mono: &DMatrix<f64>) -> Option<(Vec<[f64; 2]>, f64, bool)> {
    let m = multipliers(mono)?;
    let i = trivial_index(&m)?;
    let trivial_error = (m[i][0] - 1.0).hypot(m[i][1]);
    let stable = m
        .iter()
        .enumerate()
        .all(|(k, x)| k == i || modulus(x) < 1.0);
    Some((m, trivial_error, stable))
}

/// The multipliers of `mono`, largest modulus first.
fn multipliers(mono: &DMatrix<f64>) -> Option<Vec<[f64; 2]>> {
    let schur = mono.clone().try_schur(1e-14, 10_000)?;
    let mut m: Vec<[f64; 2]> = schur
        .complex_eigenvalues()
        .iter()
        .map(|c| [c.re, c.im])
        .collect();
    m.sort_by(|a, b| {
        modulus(b)
            .total_cmp(&modulus(a))
            .then(b[1].total_cmp(&a[1]))
    });
    Some(m)
}

/// Solves for the periodic orbit through the section near `y0`, of period near `t0`, in
/// `steps` equal steps per period.
pub fn shoot(
    flow: &impl Flow,
    y0: &[f64],
    t0: f64,
    steps: usize,
    rules: &ShootingRules,
) -> Result<Shot, String> {
    let sc = flow.scale();
    let n = sc.len();
    if y0.len() != n || t0.is_nan() || t0 <= 0.0 || steps == 0 {
        return Err(
            "shooting needs a start of the flow's dimension, a positive period and steps".into(),
        );
    }
    let t_scale = t0;
    let mut y = y0.to_vec();
    let mut t = t0;
    let (mut end, mut r) =
        residual(flow, &sc, &y, t, steps).ok_or("the first trajectory diverged")?;
    let mut iterations = 0;
    loop {
        let (jac, mono) = jacobian(flow, rules, (&sc, t_scale), (&y, t, steps), &end)
            .ok_or("a perturbed trajectory diverged")?;
        let norm = r.norm();
        if norm < rules.tol || iterations >= rules.max_iterations {
            if norm >= rules.tol {
                return Err(format!(
                    "Newton did not converge in {} iterations (residual {norm:.2e})",
                    rules.max_iterations
                ));
            }
            let (m, trivial_error, stable) =
                floquet(&mono).ok_or("the monodromy matrix has no eigenvalues")?;
            return Ok(Shot {
                y0: y,
                period: t,
                steps,
                multipliers: m,
                trivial_error,
                stable,
                residual: norm,
                iterations,
            });
        }
        iterations += 1;
        let mut dz = jac
            .lu()
            .solve(&(-&r))
            .ok_or("the shooting Jacobian is singular")?;
        let big = dz.amax();
        if big > rules.max_step {
            dz *= rules.max_step / big;
        }
        // Damped: halve the step until the residual falls.
        let mut lambda = 1.0;
        let accepted = loop {
            let yn: Vec<f64> = (0..n).map(|j| y[j] + lambda * dz[j] * sc[j]).collect();
            let tn = t + lambda * dz[n] * t_scale;
            if tn > 0.0
                && let Some((e, rn)) = residual(flow, &sc, &yn, tn, steps)
                && rn.norm() < norm
            {
                break Some((yn, tn, e, rn));
            }
            lambda *= 0.5;
            if lambda < 1.0 / 256.0 {
                break None;
            }
        };
        let Some((yn, tn, e, rn)) = accepted else {
            return Err(format!(
                "Newton stalled at residual {norm:.2e} after {iterations} iterations"
            ));
        };
        (y, t, end, r) = (yn, tn, e, rn);
    }
}

/// The reduced equations of one configuration as a [`Flow`]: the RK4 of `run`, the chart of
/// the down axis fixed at the start of a solve, and the section alpha = `section_alpha`.
pub struct PlantFlow<'a> {
    pub plant: &'a Plant,
    pub chart: Chart,
    /// rad
    pub section_alpha: f64,
    /// The scales of the velocity (ft/s) and of the rates (rad/s).
    pub speed: f64,
    pub rate: f64,
}

impl PlantFlow<'_> {
    /// Integrates from the 6-DOF state `s` over `t` in `steps` steps, calling `each` after
    /// every step with the step's index (1..=steps) and state; None where it diverged.
    pub fn integrate(
        &self,
        s: State,
        t: f64,
        steps: usize,
        each: impl FnMut(usize, &State),
    ) -> Option<State> {
        let loads = self.plant.loads();
        self.flight(&loads, s, t, steps).fly_each(steps, each)
    }

    /// The flight from `s0` over `t` in `steps` steps under `loads` (this plant's).
    fn flight<'l>(
        &'l self,
        loads: &'l AeroLoads<'l>,
        s0: State,
        t: f64,
        steps: usize,
    ) -> Flight<'l> {
        Flight {
            body: &self.plant.body,
            loads,
            thresholds: &self.plant.thresholds,
            s0,
            dt_s: t / steps as f64,
        }
    }
}

/// [`Flow::flow`] of each (flow, reduced start, time), in `steps` steps each, flown together
/// in the CPU kernel's lanes (`sim::ensemble::batch`: the scalar path's bits). The flows may
/// differ in their plants (a Jacobian's column in a parameter).
pub fn flows(jobs: &[(&PlantFlow, Reduced, f64)], steps: usize) -> Vec<Option<Vec<f64>>> {
    let loads: Vec<AeroLoads> = jobs.iter().map(|(f, _, _)| f.plant.loads()).collect();
    let flights: Vec<Flight> = jobs
        .iter()
        .zip(&loads)
        .map(|((f, x, t), loads)| f.flight(loads, f.chart.state(x), *t, steps))
        .collect();
    fly(kernel(), &flights, steps)
        .into_iter()
        .zip(jobs)
        .map(|(end, (f, _, _))| Some(f.chart.reduce(&end?).to_vec()))
        .collect()
}

impl Flow for PlantFlow<'_> {
    fn dim(&self) -> usize {
        8
    }

    fn flow(&self, y: &[f64], t: f64, steps: usize) -> Option<Vec<f64>> {
        let x: Reduced = y.try_into().ok()?;
        let end = self.integrate(self.chart.state(&x), t, steps, |_, _| {})?;
        Some(self.chart.reduce(&end).to_vec())
    }

    fn flows(&self, starts: &[(Vec<f64>, f64)], steps: usize) -> Vec<Option<Vec<f64>>> {
        let jobs: Option<Vec<(&PlantFlow, Reduced, f64)>> = starts
            .iter()
            .map(|(y, t)| Some((self, y.as_slice().try_into().ok()?, *t)))
            .collect();
        match jobs {
            Some(jobs) => flows(&jobs, steps),
            None => vec![None; starts.len()],
        }
    }

    fn section(&self, y: &[f64]) -> f64 {
        y[2].atan2(y[0]) - self.section_alpha
    }

    fn scale(&self) -> Vec<f64> {
        let (v, w) = (self.speed, self.rate);
        vec![v, v, v, w, w, w, 1.0, 1.0]
    }
}

/// A periodic spin: its orbit, what it looks like, and how stable it is.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Orbit {
    /// Section returns per period: k > 1 repeats only after k passes through the section.
    pub returns: usize,
    pub period_s: f64,
    pub alpha_min_deg: f64,
    pub alpha_mean_deg: f64,
    pub alpha_max_deg: f64,
    pub beta_mean_deg: f64,
    /// The mean of Omega b/2V over the period (Omega = |omega|, as the runs' statistics).
    pub spin_rate_hat: f64,
    /// The mean airspeed, ft/s.
    pub v_fps: f64,
    /// The period over the turns it makes about the vertical.
    pub sec_per_turn: Option<f64>,
    pub direction: Option<Direction>,
    /// The Floquet multipliers (re, im), largest modulus first.
    pub multipliers: Vec<[f64; 2]>,
    /// The largest modulus among the multipliers but the trivial one: below 1, stable.
    pub max_multiplier: f64,
    /// |mu - 1| of the multiplier of the flow direction: the others' accuracy.
    pub trivial_multiplier_error: f64,
    pub stable: bool,
    /// The shooting residual (scaled; Newton's tolerance 1e-9).
    pub residual: f64,
    /// The RK4 step of the orbit, s.
    pub step_s: f64,
    /// The Poincaré section: alpha crossed upward at this angle, deg.
    pub section_alpha_deg: f64,
    /// The orbit's state on the section (heading 0, at the origin).
    #[serde(skip)]
    pub start: State,
}

/// How finely orbits are integrated: the step is the run's over `substeps`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct OrbitStep {
    /// The run's step, s.
    pub dt_s: f64,
    /// Steps of an orbit per step of the run.
    pub substeps: usize,
}

impl OrbitStep {
    /// Equal steps over `period` of at most dt/substeps.
    pub fn steps(&self, period: f64) -> usize {
        ((period * self.substeps as f64 / self.dt_s).ceil() as usize).max(1)
    }
}

/// Solves for the orbit near the 6-DOF state `guess` (on or near the section alpha =
/// `section_alpha_deg`), of period near `period_guess` with `returns` section passes, and
/// describes it.
pub fn solve_orbit(
    plant: &Plant,
    guess: &State,
    period_guess: f64,
    returns: usize,
    section_alpha_deg: f64,
    step: &OrbitStep,
) -> Result<Orbit, String> {
    let chart = Chart::at(down_axis_of(guess));
    let flow = PlantFlow {
        plant,
        chart,
        section_alpha: section_alpha_deg.to_radians(),
        speed: guess.speed().max(1.0),
        rate: crate::sim::dynamics::norm3(guess.omega).max(0.1),
    };
    let steps = step.steps(period_guess);
    let y0 = chart.reduce(guess);
    let shot = shoot(&flow, &y0, period_guess, steps, &ShootingRules::default())?;
    let x: Reduced = shot.y0.as_slice().try_into().map_err(|_| "dimension")?;
    let start = chart.state(&x);
    describe(&flow, start, &shot, returns, section_alpha_deg)
}

/// The orbit's statistics over one period, integrated once more.
pub fn describe(
    flow: &PlantFlow,
    start: State,
    shot: &Shot,
    returns: usize,
    section_alpha_deg: f64,
) -> Result<Orbit, String> {
    let b = flow.plant.b_ft();
    let h = shot.period / shot.steps as f64;
    let mut alpha = (f64::INFINITY, 0.0, f64::NEG_INFINITY);
    let (mut beta, mut rate, mut v, mut heading) = (0.0, 0.0, 0.0, 0.0);
    let mut last_vr = start.vertical_rate();
    flow.integrate(start, shot.period, shot.steps, |i, s| {
        // The samples at h, 2h, ..., T: one period of a periodic signal, so their plain mean
        // is the trapezoidal mean over the period.
        let smp = Sample::of(i as f64 * h, s, b);
        alpha.0 = f64::min(alpha.0, smp.alpha_deg);
        alpha.1 += smp.alpha_deg;
        alpha.2 = f64::max(alpha.2, smp.alpha_deg);
        beta += smp.beta_deg;
        rate += spin_rate_hat(s, b);
        v += smp.v_fps;
        heading += 0.5 * h * (last_vr + smp.vertical_rate);
        last_vr = smp.vertical_rate;
    })
    .ok_or("the orbit diverged when integrated once more")?;
    let n = shot.steps as f64;
    let turns = heading.abs() / std::f64::consts::TAU;
    Ok(Orbit {
        returns,
        period_s: shot.period,
        alpha_min_deg: alpha.0,
        alpha_mean_deg: alpha.1 / n,
        alpha_max_deg: alpha.2,
        beta_mean_deg: beta / n,
        spin_rate_hat: rate / n,
        v_fps: v / n,
        sec_per_turn: (turns > 1e-9).then(|| shot.period / turns),
        direction: (turns > 1e-9).then_some(if heading > 0.0 {
            Direction::Right
        } else {
            Direction::Left
        }),
        multipliers: shot.multipliers.clone(),
        max_multiplier: shot.nontrivial().iter().map(modulus).fold(0.0, f64::max),
        trivial_multiplier_error: shot.trivial_error,
        stable: shot.stable,
        residual: shot.residual,
        step_s: h,
        section_alpha_deg,
        start,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The Hopf normal form r' = c r (mu - r^2), theta' = w in Cartesian coordinates,
    /// integrated by RK4. Its orbit is the circle r = sqrt(mu) of period 2 pi / w; the
    /// linearization of r' there is -2 c mu, so the nontrivial multiplier is exp(-2 c mu T):
    /// attracting for c = 1, repelling for c = -1.
    struct Circle {
        c: f64,
        mu: f64,
        w: f64,
    }

    impl Circle {
        fn f(&self, x: [f64; 2]) -> [f64; 2] {
            let g = self.c * (self.mu - x[0] * x[0] - x[1] * x[1]);
            [x[0] * g - self.w * x[1], x[1] * g + self.w * x[0]]
        }
    }

    impl Flow for Circle {
        fn dim(&self) -> usize {
            2
        }
        fn flow(&self, y: &[f64], t: f64, steps: usize) -> Option<Vec<f64>> {
            let h = t / steps as f64;
            let add = |a: [f64; 2], k: [f64; 2], s: f64| [a[0] + s * k[0], a[1] + s * k[1]];
            let mut x = [y[0], y[1]];
            for _ in 0..steps {
                let k1 = self.f(x);
                let k2 = self.f(add(x, k1, h / 2.0));
                let k3 = self.f(add(x, k2, h / 2.0));
                let k4 = self.f(add(x, k3, h));
                x = [0, 1].map(|i| x[i] + h / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]));
            }
            Some(x.to_vec())
        }
        // The section y = 0.
        fn section(&self, y: &[f64]) -> f64 {
            y[1]
        }
        fn scale(&self) -> Vec<f64> {
            vec![1.0, 1.0]
        }
    }

    #[test]
    fn shooting_finds_the_hopf_normal_forms_circle_and_its_multiplier() {
        let sys = Circle {
            c: 1.0,
            mu: 0.5,
            w: 2.0,
        };
        let shot = shoot(&sys, &[1.0, 0.1], 3.5, 2000, &ShootingRules::default()).unwrap();
        let t = std::f64::consts::TAU / 2.0;
        assert!((shot.period - t).abs() < 1e-9, "period {}", shot.period);
        assert!(
            (shot.y0[0] - 0.5f64.sqrt()).abs() < 1e-9,
            "x0 {:?}",
            shot.y0
        );
        assert!(shot.y0[1].abs() < 1e-12);
        let other = shot.nontrivial();
        let expect = (-2.0 * 0.5 * t).exp();
        assert_eq!(other.len(), 1);
        assert!((other[0][0] - expect).abs() < 1e-6, "{other:?} vs {expect}");
        assert!(shot.trivial_error < 1e-6, "{}", shot.trivial_error);
        assert!(shot.stable);
    }

    #[test]
    fn a_repelling_circle_is_found_and_called_unstable() {
        let sys = Circle {
            c: -1.0,
            mu: 0.3,
            w: 2.0,
        };
        let shot = shoot(&sys, &[0.56, 0.01], 3.1, 2000, &ShootingRules::default()).unwrap();
        let t = std::f64::consts::TAU / 2.0;
        assert!(
            (shot.y0[0] - 0.3f64.sqrt()).abs() < 1e-9,
            "x0 {:?}",
            shot.y0
        );
        let other = shot.nontrivial();
        let expect = (2.0 * 0.3 * t).exp();
        // Forward differences of step 1e-6 over a map that stretches by 6.6: 1e-4 relative.
        assert!(
            (other[0][0] - expect).abs() < 1e-4 * expect,
            "{other:?} vs {expect}"
        );
        assert!(!shot.stable);
    }
}

//! A branch of periodic orbits (oscillatory spins) followed over a parameter by
//! pseudo-arclength continuation, and the bifurcations of cycles on it, located.
//!
//! The unknowns are Y = (x0 / scale, T / T0, lambda / L): the orbit's reduced state on the
//! section (in the chart of [`crate::steady::reduced`] fixed at the branch's first point), its
//! period over the first period, and the parameter over the range's length. The nine equations
//! are those of [`crate::steady::periodic`] (the state comes back after T; x0 on the section
//! alpha = alpha_s, alpha_s the first orbit's mean alpha, fixed along the branch). From a point
//! Y_k with unit tangent t_k (the null vector of the 9 x 10 Jacobian, oriented as the last),
//! the predictor is Y_k + ds t_k and Newton corrects with t_k . (Y - Y_k) = ds, as the steady
//! spins' continuation does.
//!
//! Special points, from the Floquet multipliers other than the trivial one:
//! - a **fold** of cycles: the tangent's lambda component changes sign (a real multiplier
//!   passes +1 there); where the orbit touches a table breakpoint the branch may turn at a
//!   corner, and the fold is then the last point before the turn;
//! - a **period doubling**: a real multiplier passes -1;
//! - a **torus** (Neimark-Sacker) bifurcation: a complex pair crosses the unit circle;
//! - **homoclinic**: the period grows without bound (past [`HOMOCLINIC_PERIOD_RATIO`] times the
//!   first), the orbit reaching toward an equilibrium.
//!
//! Each is located between the two points that bracket it by regula falsi on its test
//! function (the tangent's lambda component; the real multiplier nearest -1, plus 1; the
//! modulus of the complex pair nearest the circle, minus 1).

use nalgebra::{DMatrix, DVector};

use crate::sim::dynamics::State;
use crate::steady::continuation::{PlantAt, locate};
use crate::steady::periodic::{Flow, Orbit, PlantFlow, Shot, describe, floquet, modulus};
use crate::steady::plant::Plant;
use crate::steady::reduced::{Chart, Reduced, down_axis_of};

/// A branch whose period grows past this multiple of its first is heading for a homoclinic
/// orbit (or the section has lost it): it ends there.
pub const HOMOCLINIC_PERIOD_RATIO: f64 = 5.0;
/// An orbit whose alpha range falls below this (deg) has shrunk onto a steady spin: the branch
/// ends at a Hopf point.
const SHRUNK_RANGE_DEG: f64 = 0.1;
/// Newton's tolerance on the scaled residual.
const TOL: f64 = 1e-9;
/// Newton iterations per corrector.
const MAX_ITERATIONS: usize = 10;
/// Evaluations to locate a special point.
const LOCATE_ITERATIONS: usize = 8;
/// A multiplier with an imaginary part below this is real.
const REAL_IM: f64 = 1e-7;

/// A point of a cycle branch.
#[derive(Debug, Clone, PartialEq)]
pub struct CyclePoint {
    pub lambda: f64,
    pub orbit: Orbit,
    /// "fold", "period_doubling", "torus" or "homoclinic" at a located special point.
    pub special: Option<&'static str>,
}

/// A branch of cycles and why it ended.
#[derive(Debug, Clone, PartialEq)]
pub struct CycleBranch {
    pub points: Vec<CyclePoint>,
    pub end: String,
    /// The parameter of the Hopf point of the steady spins the branch was born at (branch
    /// switching, [`continue_from_hopf`]); None for a branch through a run's orbit.
    pub hopf: Option<f64>,
}

impl CycleBranch {
    /// The located special points.
    pub fn specials(&self) -> impl Iterator<Item = &CyclePoint> {
        self.points.iter().filter(|p| p.special.is_some())
    }

    /// In words: "N points, why it ended; fold at X`unit` (alpha A..B), ...".
    pub fn summary(&self, unit: &str) -> String {
        let specials: Vec<String> = self
            .specials()
            .map(|p| {
                format!(
                    "{} at {:.3}{unit} (alpha {:.1}..{:.1}, T {:.3} s)",
                    p.special.unwrap_or(""),
                    p.lambda,
                    p.orbit.alpha_min_deg,
                    p.orbit.alpha_max_deg,
                    p.orbit.period_s
                )
            })
            .collect();
        format!(
            "{} points, {}; {}",
            self.points.len(),
            self.end,
            if specials.is_empty() {
                "no bifurcation of cycles".to_owned()
            } else {
                specials.join(", ")
            }
        )
    }
}

/// Where a cycle branch starts, which way it heads, and where it must stay.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CycleSpec {
    /// The parameter of the first orbit.
    pub from: f64,
    /// The branch first heads toward this value.
    pub toward: f64,
    /// The branch ends where it leaves lo..hi (which holds `from`).
    pub lo: f64,
    pub hi: f64,
    /// The largest change of the parameter between two points (shortened where the corrector
    /// needs it, down to 1/64 of this).
    pub step: f64,
    pub max_points: usize,
}

impl CycleSpec {
    /// From one end of a range to the other.
    pub fn over(from: f64, to: f64, step: f64, max_points: usize) -> CycleSpec {
        CycleSpec {
            from,
            toward: to,
            lo: from.min(to),
            hi: from.max(to),
            step,
            max_points,
        }
    }
}

/// The unstable nontrivial multipliers: (real above +1, real below -1, complex pairs outside
/// the circle).
fn unstable_counts(o: &Orbit) -> (usize, usize, usize) {
    let m = nontrivial(o);
    let real = |x: &[f64; 2]| x[1].abs() <= REAL_IM;
    (
        m.iter().filter(|x| real(x) && x[0] > 1.0).count(),
        m.iter().filter(|x| real(x) && x[0] < -1.0).count(),
        m.iter()
            .filter(|x| !real(x) && x[1] > 0.0 && modulus(x) > 1.0)
            .count(),
    )
}

fn nontrivial(o: &Orbit) -> Vec<[f64; 2]> {
    crate::steady::periodic::nontrivial(&o.multipliers)
}

/// The period-doubling test function: the real multiplier nearest -1, plus 1 (NaN if none).
fn doubling_test(o: &Orbit) -> f64 {
    nontrivial(o)
        .iter()
        .filter(|x| x[1].abs() <= REAL_IM && x[0] < 0.0)
        .map(|x| x[0] + 1.0)
        .min_by(|a, b| a.abs().total_cmp(&b.abs()))
        .unwrap_or(f64::NAN)
}

/// The torus test function: the modulus of the complex pair nearest the circle, minus 1.
fn torus_test(o: &Orbit) -> f64 {
    nontrivial(o)
        .iter()
        .filter(|x| x[1] > REAL_IM)
        .map(|x| modulus(x) - 1.0)
        .min_by(|a, b| a.abs().total_cmp(&b.abs()))
        .unwrap_or(f64::NAN)
}

/// The scaled problem of one branch.
struct Family<'a> {
    plant_at: &'a PlantAt<'a>,
    chart: Chart,
    section_alpha_deg: f64,
    speed: f64,
    rate: f64,
    steps: usize,
    t0: f64,
    len: f64,
    returns: usize,
}

type Y = [f64; 10];

impl<'a> Family<'a> {
    /// The family of orbits through `state` on the section at `section_alpha_deg` in
    /// `chart`, of about `t0` seconds in `steps` steps and `returns` section returns, scaled by
    /// `state`'s airspeed and rate, by `t0` and by `spec`'s range.
    #[allow(clippy::too_many_arguments)]
    fn around(
        plant_at: &'a PlantAt<'a>,
        chart: Chart,
        section_alpha_deg: f64,
        state: &State,
        steps: usize,
        t0: f64,
        returns: usize,
        spec: &CycleSpec,
    ) -> Family<'a> {
        Family {
            plant_at,
            chart,
            section_alpha_deg,
            speed: state.speed().max(1.0),
            rate: crate::sim::dynamics::norm3(state.omega).max(0.1),
            steps: steps.max(1),
            t0,
            len: (spec.hi - spec.lo).abs().max(1e-9),
            returns,
        }
    }
}

/// The 9 equations at a point, their 9 x 10 Jacobian and the monodromy matrix there.
type Linear = (DVector<f64>, DMatrix<f64>, DMatrix<f64>);

impl Family<'_> {
    fn sc(&self) -> [f64; 8] {
        let (v, w) = (self.speed, self.rate);
        [v, v, v, w, w, w, 1.0, 1.0]
    }

    fn unscale(&self, y: &Y) -> (Reduced, f64, f64) {
        let sc = self.sc();
        (
            std::array::from_fn(|i| y[i] * sc[i]),
            y[8] * self.t0,
            y[9] * self.len,
        )
    }

    fn scale(&self, x: &Reduced, t: f64, lambda: f64) -> Y {
        let sc = self.sc();
        let mut y = [0.0; 10];
        for i in 0..8 {
            y[i] = x[i] / sc[i];
        }
        y[8] = t / self.t0;
        y[9] = lambda / self.len;
        y
    }

    fn flow_of<'p>(&self, plant: &'p Plant) -> PlantFlow<'p> {
        PlantFlow {
            plant,
            chart: self.chart,
            section_alpha: self.section_alpha_deg.to_radians(),
            speed: self.speed,
            rate: self.rate,
        }
    }

    /// The 9 equations at Y, the monodromy matrix and the 9 x 10 Jacobian (forward
    /// differences; the 11 trajectories fly together: [`crate::steady::periodic::flows`]).
    fn linearize(&self, y: &Y) -> Option<Linear> {
        let (x, t, lambda) = self.unscale(y);
        let sc = self.sc();
        let plant = (self.plant_at)(lambda).ok()?;
        let flow = self.flow_of(&plant);
        let h: [f64; 10] = std::array::from_fn(|j| match j {
            0..8 => 1e-6 * sc[j],
            8 => 1e-6 * t,
            _ => 1e-6 * self.len,
        });
        let plant_h = (self.plant_at)(lambda + h[9]).ok()?;
        let flow_h = self.flow_of(&plant_h);
        let steps = self.steps;
        let jobs: Vec<(&PlantFlow, Reduced, f64)> = (0..=10)
            .map(|j| match j {
                0..8 => {
                    let mut xp = x;
                    xp[j] += h[j];
                    (&flow, xp, t)
                }
                8 => (&flow, x, t + h[8]),
                9 => (&flow_h, x, t),
                _ => (&flow, x, t),
            })
            .collect();
        let ends = crate::steady::periodic::flows(&jobs, steps);
        let end = ends[10].as_ref()?;
        let mut f = DVector::zeros(9);
        for i in 0..8 {
            f[i] = (end[i] - x[i]) / sc[i];
        }
        f[8] = flow.section(&x);
        let mut jac = DMatrix::zeros(9, 10);
        let mut mono = DMatrix::zeros(8, 8);
        let s0 = f[8];
        for j in 0..10 {
            let e = ends[j].as_ref()?;
            for i in 0..8 {
                let d = (e[i] - end[i]) / h[j];
                jac[(i, j)] = match j {
                    0..8 => {
                        mono[(i, j)] = d;
                        (d - if i == j { 1.0 } else { 0.0 }) * sc[j] / sc[i]
                    }
                    8 => d * self.t0 / sc[i],
                    _ => d * self.len / sc[i],
                };
            }
            if j < 8 {
                let mut xp = x;
                xp[j] += h[j];
                jac[(8, j)] = (flow.section(&xp) - s0) / h[j] * sc[j];
            }
        }
        (f.iter().chain(jac.iter()).all(|v| v.is_finite())).then_some((f, jac, mono))
    }

    /// Newton on F(Y) = 0 with a tenth equation `g(Y) = 0` whose gradient is `dg`, from `y`:
    /// the solution, the iterations, and the linearization there ([`Family::node`] takes it).
    fn newton(&self, mut y: Y, g: &dyn Fn(&Y) -> f64, dg: &Y) -> Option<(Y, usize, Linear)> {
        for it in 0..=MAX_ITERATIONS {
            let lin = self.linearize(&y)?;
            let (f, jac, _) = &lin;
            let gv = g(&y);
            if f.norm() < TOL && gv.abs() < TOL {
                return Some((y, it, lin));
            }
            if it == MAX_ITERATIONS {
                return None;
            }
            let mut a = DMatrix::zeros(10, 10);
            a.view_mut((0, 0), (9, 10)).copy_from(jac);
            for c in 0..10 {
                a[(9, c)] = dg[c];
            }
            let mut r = DVector::zeros(10);
            r.rows_mut(0, 9).copy_from(&(-f));
            r[9] = -gv;
            let mut dz = a.lu().solve(&r)?;
            let big = dz.amax();
            if big > 0.2 {
                dz *= 0.2 / big;
            }
            for i in 0..10 {
                y[i] += dz[i];
            }
        }
        None
    }

    /// The unit tangent at y oriented by `prev`, and the orbit there; `lin` is the
    /// linearization at y where the corrector has it.
    fn node(&self, y: Y, prev: &Y, lin: Option<Linear>) -> Option<Node> {
        let (f, jac, mono) = match lin {
            Some(lin) => lin,
            None => self.linearize(&y)?,
        };
        let mut a = DMatrix::zeros(10, 10);
        a.view_mut((0, 0), (9, 10)).copy_from(&jac);
        for c in 0..10 {
            a[(9, c)] = prev[c];
        }
        let mut rhs = DVector::zeros(10);
        rhs[9] = 1.0;
        let t = a.lu().solve(&rhs)?;
        let n = t.norm();
        if !(n.is_finite() && n > 0.0) {
            return None;
        }
        let t: Y = std::array::from_fn(|i| t[i] / n);
        let (x, period, lambda) = self.unscale(&y);
        let (multipliers, trivial_error, stable) = floquet(&mono)?;
        let plant = (self.plant_at)(lambda).ok()?;
        let flow = self.flow_of(&plant);
        let shot = Shot {
            y0: x.to_vec(),
            period,
            steps: self.steps,
            multipliers,
            trivial_error,
            stable,
            residual: f.norm(),
            iterations: 0,
        };
        let orbit = describe(
            &flow,
            self.chart.state(&x),
            &shot,
            self.returns,
            self.section_alpha_deg,
        )
        .ok()?;
        Some(Node {
            y,
            t,
            lambda,
            orbit,
        })
    }

    /// The corrector from `from` along its tangent by `ds`.
    fn correct(&self, from: &Node, ds: f64) -> Option<(Node, usize)> {
        let pred: Y = std::array::from_fn(|i| from.y[i] + ds * from.t[i]);
        let arc = |y: &Y| (0..10).map(|i| from.t[i] * (y[i] - from.y[i])).sum::<f64>() - ds;
        let (y, it, lin) = self.newton(pred, &arc, &from.t)?;
        Some((self.node(y, &from.t, Some(lin))?, it))
    }

    /// The orbit at the parameter value `lambda`, from the point `near`.
    fn at_lambda(&self, near: &Node, lambda: f64) -> Option<Node> {
        let l = lambda / self.len;
        let mut dg = [0.0; 10];
        dg[9] = 1.0;
        let mut y = near.y;
        y[9] = l;
        let (y, _, lin) = self.newton(y, &|y: &Y| y[9] - l, &dg)?;
        self.node(y, &near.t, Some(lin))
    }
}

#[derive(Clone)]
struct Node {
    y: Y,
    t: Y,
    lambda: f64,
    orbit: Orbit,
}

/// Follows the cycle branch through `orbit` (solved at `spec.from`) toward `spec.toward`.
pub fn continue_cycle(plant_at: &PlantAt, orbit: &Orbit, spec: &CycleSpec) -> CycleBranch {
    let fam = Family::around(
        plant_at,
        Chart::at(down_axis_of(&orbit.start)),
        orbit.section_alpha_deg,
        &orbit.start,
        (orbit.period_s / orbit.step_s).round() as usize,
        orbit.period_s,
        orbit.returns,
        spec,
    );
    let y0 = fam.scale(&fam.chart.reduce(&orbit.start), orbit.period_s, spec.from);
    let dir = if spec.toward >= spec.from { 1.0 } else { -1.0 };
    let mut seed = [0.0; 10];
    seed[9] = dir;
    let Some(first) = fam.node(y0, &seed, None) else {
        return CycleBranch {
            points: Vec::new(),
            end: "the first orbit's tangent could not be found".to_owned(),
            hopf: None,
        };
    };
    trace(&fam, first, spec)
}

/// The alpha amplitude (deg) of the first orbit of a branch born at a Hopf point: small, so
/// that the linear guess is close, and well above the shooting's resolution.
pub const HOPF_FIRST_AMPLITUDE_DEG: f64 = 0.2;

/// Follows the cycle branch born at the Hopf point of `seed` (see [`crate::steady::hopf`]):
/// the first orbit has an alpha amplitude of `amplitude_deg` (halved up to three times where
/// the corrector does not converge: a breakpoint nearby), found with the period and the
/// parameter free; the branch then heads away from the Hopf point, growing, within
/// `spec.lo..spec.hi` (`spec.from` and `spec.toward` are not used). Orbits are integrated in
/// `steps_per_s` steps per second.
pub fn continue_from_hopf(
    plant_at: &PlantAt,
    seed: &crate::steady::hopf::HopfSeed,
    amplitude_deg: f64,
    steps_per_s: f64,
    spec: &CycleSpec,
) -> CycleBranch {
    let fam = hopf_family(plant_at, seed, steps_per_s, spec);
    let mut why = String::new();
    for halving in 0..4 {
        let amp = amplitude_deg / f64::from(1 << halving);
        match hopf_node(&fam, seed, amp) {
            Ok(first) if first.lambda < spec.lo - 1e-12 || first.lambda > spec.hi + 1e-12 => {
                why = format!(
                    "the first orbit lies at {:.6}, outside the range",
                    first.lambda
                );
                break;
            }
            Ok(first) => {
                let mut spec = *spec;
                spec.from = first.lambda;
                return CycleBranch {
                    hopf: Some(seed.lambda),
                    ..trace(&fam, first, &spec)
                };
            }
            Err(e) => why = e,
        }
    }
    CycleBranch {
        points: Vec::new(),
        end: why,
        hopf: Some(seed.lambda),
    }
}

/// The first orbit of the branch born at the Hopf point of `seed`, of alpha amplitude
/// `amplitude_deg` (see [`continue_from_hopf`]), as a point of its branch.
pub fn hopf_orbit(
    plant_at: &PlantAt,
    seed: &crate::steady::hopf::HopfSeed,
    amplitude_deg: f64,
    steps_per_s: f64,
    spec: &CycleSpec,
) -> Result<CyclePoint, String> {
    let fam = hopf_family(plant_at, seed, steps_per_s, spec);
    let n = hopf_node(&fam, seed, amplitude_deg)?;
    Ok(CyclePoint {
        lambda: n.lambda,
        orbit: n.orbit,
        special: None,
    })
}

fn hopf_family<'a>(
    plant_at: &'a PlantAt<'a>,
    seed: &crate::steady::hopf::HopfSeed,
    steps_per_s: f64,
    spec: &CycleSpec,
) -> Family<'a> {
    let period = std::f64::consts::TAU / seed.omega_rad_s;
    Family::around(
        plant_at,
        seed.chart,
        seed.alpha_deg,
        &seed.state,
        (period * steps_per_s).ceil() as usize,
        period,
        1,
        spec,
    )
}

/// The orbit of alpha amplitude `amplitude_deg` beside the Hopf point, with its tangent
/// pointing away from it.
fn hopf_node(
    fam: &Family,
    seed: &crate::steady::hopf::HopfSeed,
    amplitude_deg: f64,
) -> Result<Node, String> {
    let y_h = fam.scale(&seed.x, fam.t0, seed.lambda);
    let eps = amplitude_deg.to_radians();
    let sc = fam.sc();
    let mut t = [0.0; 10];
    for i in 0..8 {
        t[i] = eps * seed.direction[i] / sc[i];
    }
    let ds = t.iter().map(|v| v * v).sum::<f64>().sqrt();
    for v in &mut t {
        *v /= ds;
    }
    // The corrector holds the projection on the eigenvector's direction at ds: the trivial
    // solutions (the steady spins, for any T) have none.
    let pred: Y = std::array::from_fn(|i| y_h[i] + ds * t[i]);
    let arc = |y: &Y| (0..10).map(|i| t[i] * (y[i] - y_h[i])).sum::<f64>() - ds;
    let (y1, _, lin) = fam.newton(pred, &arc, &t).ok_or_else(|| {
        format!("no orbit of alpha amplitude {amplitude_deg} deg converged beside the Hopf point")
    })?;
    // Oriented away from the Hopf point: the amplitude grows.
    let away: Y = std::array::from_fn(|i| y1[i] - y_h[i]);
    let first = fam
        .node(y1, &away, Some(lin))
        .ok_or("the first orbit's tangent could not be found")?;
    let range = first.orbit.alpha_max_deg - first.orbit.alpha_min_deg;
    if range.is_nan() || range <= amplitude_deg {
        return Err(format!(
            "the corrector fell back onto the steady spin (alpha range {range:.3} deg for an \
             amplitude of {amplitude_deg} deg)"
        ));
    }
    Ok(first)
}

/// Continues from the node `first` (at `spec.from`) along its tangent.
fn trace(fam: &Family, first: Node, spec: &CycleSpec) -> CycleBranch {
    let len = fam.len;
    let ds_max = spec.step.abs() / len;
    let ds_min = ds_max / 64.0;
    let mut ds = ds_max;
    let (lo, hi) = (spec.lo, spec.hi);
    let mut points = vec![CyclePoint {
        lambda: spec.from,
        orbit: first.orbit.clone(),
        special: None,
    }];
    let mut cur = first;
    let end = loop {
        if points.len() >= spec.max_points {
            break format!("stopped after {} points", spec.max_points);
        }
        let Some((next, iters)) = fam.correct(&cur, ds) else {
            ds *= 0.5;
            if ds < ds_min {
                break format!(
                    "the corrector stopped converging after {:.6} (the step fell below 1/64 of \
                     --step)",
                    cur.lambda
                );
            }
            continue;
        };
        let o = &next.orbit;
        if !(o.alpha_min_deg < fam.section_alpha_deg && fam.section_alpha_deg < o.alpha_max_deg) {
            break format!(
                "the section alpha = {:.2} deg left the orbit after {:.6}",
                fam.section_alpha_deg, cur.lambda
            );
        }
        if o.alpha_max_deg - o.alpha_min_deg < SHRUNK_RANGE_DEG {
            break format!(
                "the orbit shrank onto a steady spin after {:.6} (a Hopf point)",
                cur.lambda
            );
        }
        if o.period_s > HOMOCLINIC_PERIOD_RATIO * fam.t0 {
            points.push(CyclePoint {
                lambda: next.lambda,
                orbit: next.orbit.clone(),
                special: Some("homoclinic"),
            });
            break format!(
                "the period grew past {HOMOCLINIC_PERIOD_RATIO} times the first ({:.2} s) at {:.6}",
                o.period_s, next.lambda
            );
        }
        specials(fam, &cur, &next, ds, &mut points);
        // Past the first orbit again: the branch is a closed curve (an isola), traced once.
        // Compared as orbits, not as points: a period-k orbit may come back through another of
        // its k section points.
        if points.len() > 4 && passes(&points[0], &cur.orbit, cur.lambda, &next.orbit, next.lambda)
        {
            points.push(CyclePoint {
                lambda: next.lambda,
                orbit: next.orbit.clone(),
                special: None,
            });
            break "the branch closed on itself (an isola: born and gone at folds)".to_owned();
        }
        if next.lambda < lo - 1e-12 || next.lambda > hi + 1e-12 {
            let edge = if next.lambda > hi { hi } else { lo };
            if let Some(n) = fam.at_lambda(&next, edge) {
                points.push(CyclePoint {
                    lambda: edge,
                    orbit: n.orbit,
                    special: None,
                });
            }
            break format!("reached {edge}");
        }
        points.push(CyclePoint {
            lambda: next.lambda,
            orbit: next.orbit.clone(),
            special: None,
        });
        cur = next;
        if iters <= 3 {
            ds = (ds * 1.5).min(ds_max);
        }
    };
    CycleBranch {
        points,
        end,
        hopf: None,
    }
}

/// Whether the step from orbit `a` at `la` to `b` at `lb` passes the orbit of `first`: the
/// step brackets its parameter, and the period and alpha range move over the step by more than
/// they differ from it.
fn passes(first: &CyclePoint, a: &Orbit, la: f64, b: &Orbit, lb: f64) -> bool {
    if (la - first.lambda) * (lb - first.lambda) > 0.0 {
        return false;
    }
    let inv = |o: &Orbit| {
        [
            o.period_s,
            o.alpha_min_deg,
            o.alpha_max_deg,
            o.alpha_mean_deg,
        ]
    };
    let (f, ia, ib) = (inv(&first.orbit), inv(a), inv(b));
    (0..4).all(|i| {
        let (lo, hi) = (ia[i].min(ib[i]), ia[i].max(ib[i]));
        let slack = 0.1 * (hi - lo) + 1e-6 * f[i].abs();
        f[i] >= lo - slack && f[i] <= hi + slack
    })
}

/// The special points between `cur` and `next` (an arc of length `ds`), located and pushed.
fn specials(fam: &Family, cur: &Node, next: &Node, ds: f64, points: &mut Vec<CyclePoint>) {
    let mut at = |test: &dyn Fn(&Node) -> f64, kind: &'static str| {
        let (g0, g1) = (test(cur), test(next));
        if !(g0.is_finite() && g1.is_finite()) || (g0 > 0.0) == (g1 > 0.0) {
            return;
        }
        let g = |s: f64| {
            let (n, _) = fam.correct(cur, s)?;
            let v = test(&n);
            v.is_finite().then_some((n, v))
        };
        let mut n = locate(&g, g0, ds, g1, LOCATE_ITERATIONS).unwrap_or_else(|| next.clone());
        if test(&n).abs() > 1e-2 {
            if kind != "fold" {
                // A root that is none (the pair became real on the way, beside a fold) is no
                // crossing.
                return;
            }
            // A fold at a corner: the orbit touches a table breakpoint and the tangent's
            // parameter component jumps through zero; the fold is the last point before the
            // turn, as for the steady spins.
            n = cur.clone();
        }
        points.push(CyclePoint {
            lambda: n.lambda,
            orbit: n.orbit,
            special: Some(kind),
        });
    };
    at(&|n: &Node| n.t[9], "fold");
    let (a, b) = (unstable_counts(&cur.orbit), unstable_counts(&next.orbit));
    if a.1 != b.1 {
        at(&|n: &Node| doubling_test(&n.orbit), "period_doubling");
    }
    if a.2 != b.2 {
        at(&|n: &Node| torus_test(&n.orbit), "torus");
    }
}

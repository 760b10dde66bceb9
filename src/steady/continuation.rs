//! A branch of steady spins followed over a parameter by pseudo-arclength continuation (Keller),
//! so that it turns around a fold; folds and Hopf points on the way, located.
//!
//! The parameter lambda enters through a family of plants (`plant_at(lambda)`, the scenario
//! with its key set). The continuation runs in scaled variables
//! Y = (alpha, beta, V/V0, w, eta1, eta2, lambda/L), with V0 the first point's airspeed and L
//! the length of the range, so that one unit of arclength weighs each alike. From a point Y_k
//! with unit tangent t_k (the null vector of the 6 x 7 Jacobian [dF/dz dF/dlambda], oriented as
//! the last), the predictor is Y_k + ds t_k and the corrector solves F = 0 together with
//! t_k . (Y - Y_k) = ds by damped Newton.
//!
//! - A **fold** is where the tangent's lambda component changes sign, or where a real
//!   eigenvalue passes 0 (the determinant of the linearization changes sign) without it: a fold
//!   at a table breakpoint, where the branch turns at a corner.
//! - A **Hopf point** is where a complex pair crosses the imaginary axis: the number of unstable
//!   complex pairs changes while that of unstable real eigenvalues does not.
//!
//! Each is located on the arc between the two points that bracket it, by regula falsi
//! (Illinois) on its test function: the tangent's lambda component, or the largest real part
//! of a complex pair.

use std::sync::Arc;

use nalgebra::{DMatrix, DVector};
use serde::Serialize;

use crate::steady::equilibrium::{
    MAX_ALPHA_DEG, RESIDUAL_TOL, Unknowns, damped_newton, fd_steps, residual_checked, solve,
    step_limits,
};
use crate::steady::plant::Plant;
use crate::steady::search::Found;

/// The range and step of a continuation.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct ContinuationSpec {
    /// Where the branch starts and the parameter value it heads for.
    pub from: f64,
    pub to: f64,
    /// The largest change of the parameter between two points (the step is shortened where
    /// the corrector needs it, down to 1/256 of this).
    pub step: f64,
    /// At most this many points (folds can send a branch back and forth).
    pub max_points: usize,
}

/// A point of a branch.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct BranchPoint {
    pub lambda: f64,
    #[serde(flatten)]
    pub found: Found,
    /// "fold" or "hopf" at a located special point, None elsewhere.
    pub special: Option<&'static str>,
}

/// A branch and why it ended.
#[derive(Debug, Clone, PartialEq)]
pub struct Branch {
    pub points: Vec<BranchPoint>,
    pub end: String,
}

impl Branch {
    /// The located folds and Hopf points.
    pub fn specials(&self) -> impl Iterator<Item = &BranchPoint> {
        self.points.iter().filter(|p| p.special.is_some())
    }

    /// In words: "N points, why it ended; fold at X`unit` (alpha A), ...", the parameter with
    /// three decimals.
    pub fn summary(&self, unit: &str) -> String {
        let specials: Vec<String> = self
            .specials()
            .map(|p| {
                format!(
                    "{} at {:.3}{unit} (alpha {:.2})",
                    p.special.unwrap_or(""),
                    p.lambda,
                    p.found.spin.alpha_deg
                )
            })
            .collect();
        format!(
            "{} points, {}; {}",
            self.points.len(),
            self.end,
            if specials.is_empty() {
                "no fold or Hopf point".to_owned()
            } else {
                specials.join(", ")
            }
        )
    }
}

/// The family of plants over the parameter (shared: a [`crate::steady::plant::PlantMemo`]
/// keeps the last few built).
pub type PlantAt<'a> = dyn Fn(f64) -> Result<Arc<Plant>, String> + 'a;

struct Scaling {
    v0: f64,
    len: f64,
}

impl Scaling {
    fn scale(&self, z: &Unknowns, lambda: f64) -> [f64; 7] {
        [
            z[0],
            z[1],
            z[2] / self.v0,
            z[3],
            z[4],
            z[5],
            lambda / self.len,
        ]
    }

    fn unscale(&self, y: &[f64; 7]) -> (Unknowns, f64) {
        (
            [y[0], y[1], y[2] * self.v0, y[3], y[4], y[5]],
            y[6] * self.len,
        )
    }
}

/// The 6 x 7 Jacobian of F in the scaled variables at y (forward differences).
fn jacobian_y(plant_at: &PlantAt, sc: &Scaling, y: &[f64; 7]) -> Option<(DMatrix<f64>, [f64; 6])> {
    let (z, lambda) = sc.unscale(y);
    let plant = plant_at(lambda).ok()?;
    let r = residual_checked(&plant, &z)?;
    let hz = fd_steps(&z);
    let mut j = DMatrix::<f64>::zeros(6, 7);
    for c in 0..6 {
        let mut zp = z;
        zp[c] += hz[c];
        let rp = residual_checked(&plant, &zp)?;
        // d/dY = d/dz * dz/dY (only V is scaled).
        let scale = if c == 2 { sc.v0 } else { 1.0 };
        for i in 0..6 {
            j[(i, c)] = (rp[i] - r[i]) / hz[c] * scale;
        }
    }
    let hl = 1e-7 * sc.len.max(1e-3) * lambda.abs().max(1.0);
    let pl = plant_at(lambda + hl).ok()?;
    let rp = residual_checked(&pl, &z)?;
    for i in 0..6 {
        j[(i, 6)] = (rp[i] - r[i]) / hl * sc.len;
    }
    Some((j, r))
}

/// The unit tangent at y: the null vector of J oriented by `prev` (t . prev = 1 before
/// normalizing).
fn tangent(j: &DMatrix<f64>, prev: &[f64; 7]) -> Option<[f64; 7]> {
    let mut a = DMatrix::<f64>::zeros(7, 7);
    a.view_mut((0, 0), (6, 7)).copy_from(j);
    for c in 0..7 {
        a[(6, c)] = prev[c];
    }
    let mut rhs = DVector::<f64>::zeros(7);
    rhs[6] = 1.0;
    let t = a.lu().solve(&rhs)?;
    let n = t.norm();
    (n.is_finite() && n > 0.0).then(|| std::array::from_fn(|i| t[i] / n))
}

/// The corrector from `y0` along `t` by `ds`: F = 0 and t . (Y - y0) = ds.
fn correct(
    plant_at: &PlantAt,
    sc: &Scaling,
    y0: &[f64; 7],
    t: &[f64; 7],
    ds: f64,
) -> Option<([f64; 7], usize)> {
    let pred: [f64; 7] = std::array::from_fn(|i| y0[i] + ds * t[i]);
    let arc = |y: &[f64; 7]| (0..7).map(|i| t[i] * (y[i] - y0[i])).sum::<f64>() - ds;
    let mut f = |y: &[f64; 7]| {
        let (z, lambda) = sc.unscale(y);
        let plant = plant_at(lambda).ok()?;
        let r = residual_checked(&plant, &z)?;
        Some([r[0], r[1], r[2], r[3], r[4], r[5], arc(y)])
    };
    let mut jac = |y: &[f64; 7], _: &[f64; 7]| {
        let (j6, _) = jacobian_y(plant_at, sc, y)?;
        let mut j = DMatrix::<f64>::zeros(7, 7);
        j.view_mut((0, 0), (6, 7)).copy_from(&j6);
        for c in 0..7 {
            j[(6, c)] = t[c];
        }
        Some(j)
    };
    let limits = |y: &[f64; 7]| {
        let (z, _) = sc.unscale(y);
        let l = step_limits(&z);
        [l[0], l[1], l[2] / sc.v0, l[3], l[4], l[5], 0.5]
    };
    damped_newton(&mut f, &mut jac, &limits, pred, RESIDUAL_TOL, 12)
        .ok()
        .map(|c| (c.x, c.iterations))
}

/// A corrected point and its tangent.
#[derive(Clone)]
struct Node {
    y: [f64; 7],
    t: [f64; 7],
    found: Found,
}

fn node(plant_at: &PlantAt, sc: &Scaling, y: [f64; 7], prev_t: &[f64; 7]) -> Option<Node> {
    let (j, r) = jacobian_y(plant_at, sc, &y)?;
    let t = tangent(&j, prev_t)?;
    let (z, lambda) = sc.unscale(&y);
    let plant = plant_at(lambda).ok()?;
    let found = Found::of(&plant, z, crate::steady::equilibrium::norm(&r));
    Some(Node { y, t, found })
}

/// Illinois regula falsi for the root of `g` on (0, hi), g(0) = g0 and g(hi) = g1 of opposite
/// signs, in at most `iterations` evaluations; `g` returns the node at an arc length and its
/// test value (the cycles' continuation shares it).
pub(crate) fn locate<N>(
    g: &dyn Fn(f64) -> Option<(N, f64)>,
    g0: f64,
    hi: f64,
    g1: f64,
    iterations: usize,
) -> Option<N> {
    let (mut a, mut fa, mut b, mut fb) = (0.0, g0, hi, g1);
    let mut side = 0;
    let mut best = None;
    for _ in 0..iterations {
        let c = (a * fb - b * fa) / (fb - fa);
        let (n, fc) = g(c)?;
        if fc.abs() < 1e-9 || (b - a).abs() < 1e-10 {
            return Some(n);
        }
        if (fc > 0.0) == (fb > 0.0) {
            b = c;
            fb = fc;
            if side == -1 {
                fa *= 0.5;
            }
            side = -1;
        } else {
            a = c;
            fa = fc;
            if side == 1 {
                fb *= 0.5;
            }
            side = 1;
        }
        best = Some(n);
    }
    best
}

/// The determinant of the linearization (the product of its eigenvalues): its sign changes
/// where a real eigenvalue passes 0. NaN without eigenvalues.
fn det_of(f: &Found) -> f64 {
    f.stability.as_ref().map_or(f64::NAN, |s| {
        s.eigenvalues
            .iter()
            .filter(|e| e[1] >= 0.0)
            .map(|e| {
                if e[1] > 0.0 {
                    e[0] * e[0] + e[1] * e[1]
                } else {
                    e[0]
                }
            })
            .product()
    })
}

fn counts(f: &Found) -> Option<(usize, usize)> {
    f.stability.as_ref().map(|s| s.unstable_counts())
}

/// Follows the branch through the steady spin `z0` (a start; it is converged first at
/// `spec.from`).
pub fn continue_branch(plant_at: &PlantAt, z0: Unknowns, spec: &ContinuationSpec) -> Branch {
    let fail = |why: String| Branch {
        points: Vec::new(),
        end: why,
    };
    let p0 = match plant_at(spec.from) {
        Ok(p) => p,
        Err(e) => return fail(e),
    };
    let z0 = match solve(&p0, z0) {
        Ok(c) => c.x,
        Err(e) => return fail(format!("no steady spin at the start: {e}")),
    };
    let len = (spec.to - spec.from).abs().max(1e-9);
    let sc = Scaling {
        v0: z0[2].abs().max(1.0),
        len,
    };
    let dir = if spec.to >= spec.from { 1.0 } else { -1.0 };
    let mut seed = [0.0; 7];
    seed[6] = dir;
    let y0 = sc.scale(&z0, spec.from);
    let Some(first) = node(plant_at, &sc, y0, &seed) else {
        return fail("the first point's tangent could not be found".into());
    };
    let ds_max = spec.step.abs() / len;
    let ds_min = ds_max / 256.0;
    let mut ds = ds_max;
    let (lo, hi) = (spec.from.min(spec.to), spec.from.max(spec.to));
    let mut points = vec![BranchPoint {
        lambda: spec.from,
        found: first.found.clone(),
        special: None,
    }];
    let mut cur = first;
    let end = loop {
        if points.len() >= spec.max_points {
            break format!("stopped after {} points", spec.max_points);
        }
        let Some((y, iters)) = correct(plant_at, &sc, &cur.y, &cur.t, ds) else {
            ds *= 0.5;
            if ds < ds_min {
                let (_, l) = sc.unscale(&cur.y);
                break format!(
                    "the corrector stopped converging after {l:.6} (the step fell below 1/256 of --step)"
                );
            }
            continue;
        };
        let Some(next) = node(plant_at, &sc, y, &cur.t) else {
            ds *= 0.5;
            if ds < ds_min {
                break "the tangent could not be found".into();
            }
            continue;
        };
        let (_, l_next) = sc.unscale(&next.y);
        if next.found.spin.alpha_deg.abs() > MAX_ALPHA_DEG {
            break format!(
                "the branch leaves alpha -{MAX_ALPHA_DEG}..{MAX_ALPHA_DEG} deg after {l_next:.6}"
            );
        }
        // Folds: the tangent's lambda component changes sign, or a real eigenvalue passes 0
        // (the sign of the determinant, the eigenvalues' product, changes) without it. The
        // second is a fold at a table breakpoint, where the tables' slopes jump: the branch
        // turns at a corner, and the tangents on either side need not show it.
        let turned = (cur.t[6] > 0.0) != (next.t[6] > 0.0);
        let (d0, d1) = (det_of(&cur.found), det_of(&next.found));
        let crossed = d0.is_finite() && d1.is_finite() && (d0 > 0.0) != (d1 > 0.0);
        if turned || crossed {
            // Located on the test function that changed sign, the tangent's first; at a corner
            // neither may have a root the corrector can reach, and the fold is then the last
            // point before the turn.
            let on_tangent = |s: f64| {
                let (y, _) = correct(plant_at, &sc, &cur.y, &cur.t, s)?;
                let n = node(plant_at, &sc, y, &cur.t)?;
                let v = n.t[6];
                Some((n, v))
            };
            let on_det = |s: f64| {
                let (y, _) = correct(plant_at, &sc, &cur.y, &cur.t, s)?;
                let n = node(plant_at, &sc, y, &cur.t)?;
                let v = det_of(&n.found);
                v.is_finite().then_some((n, v))
            };
            let located = turned
                .then(|| locate(&on_tangent, cur.t[6], ds, next.t[6], 30))
                .flatten()
                .or_else(|| crossed.then(|| locate(&on_det, d0, ds, d1, 30)).flatten());
            let (lambda, found) = match located {
                Some(n) => (sc.unscale(&n.y).1, n.found),
                None => (sc.unscale(&cur.y).1, cur.found.clone()),
            };
            points.push(BranchPoint {
                lambda,
                found,
                special: Some("fold"),
            });
        }
        // Hopf points: a complex pair crosses, the real eigenvalues stay.
        if let (Some(a), Some(b)) = (counts(&cur.found), counts(&next.found))
            && a.0 == b.0
            && a.1 != b.1
        {
            let test = |f: &Found| {
                f.stability
                    .as_ref()
                    .map_or(f64::NAN, |s| s.max_complex_re())
            };
            let (ga, gb) = (test(&cur.found), test(&next.found));
            if ga.is_finite() && gb.is_finite() && (ga > 0.0) != (gb > 0.0) {
                let g = |s: f64| {
                    let (y, _) = correct(plant_at, &sc, &cur.y, &cur.t, s)?;
                    let n = node(plant_at, &sc, y, &cur.t)?;
                    let v = test(&n.found);
                    v.is_finite().then_some((n, v))
                };
                if let Some(n) = locate(&g, ga, ds, gb, 30) {
                    let (_, l) = sc.unscale(&n.y);
                    points.push(BranchPoint {
                        lambda: l,
                        found: n.found,
                        special: Some("hopf"),
                    });
                }
            }
        }
        if l_next < lo - 1e-12 || l_next > hi + 1e-12 {
            // Past an end of the range: the last point is the branch at that end.
            let edge = if l_next > hi { hi } else { lo };
            if let Ok(p) = plant_at(edge) {
                let (z, _) = sc.unscale(&next.y);
                if let Ok(c) = solve(&p, z) {
                    points.push(BranchPoint {
                        lambda: edge,
                        found: Found::of(&p, c.x, c.residual),
                        special: None,
                    });
                }
            }
            break format!("reached {edge}");
        }
        points.push(BranchPoint {
            lambda: l_next,
            found: next.found.clone(),
            special: None,
        });
        cur = next;
        if iters <= 3 {
            ds = (ds * 1.5).min(ds_max);
        }
    };
    Branch { points, end }
}

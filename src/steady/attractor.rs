//! What a run settles into, told from where it crosses a Poincaré section: a steady spin, a
//! periodic orbit that repeats after k section returns, a torus (returns on a closed curve
//! that never repeat) or chaos (nearby trajectories part at an exponential rate).
//!
//! The run is simulated as `run` does, at its own step, from its own start, over its duration.
//! Its last window gives the section: alpha = the window's mean alpha, crossed upward. The
//! returns are compared k apart (k = 1, 2, ...): the first k at which the last returns repeat,
//! within [`AttractorRules::close_tol`], is the period in returns, and the orbit is then solved
//! exactly by shooting ([`crate::steady::periodic`]). Returns that never repeat are a torus or
//! chaos, told apart by the largest Lyapunov exponent (Benettin's renormalized pair of
//! trajectories); the period-1 orbit they circle is solved too, where one is found.
//!
//! The distance between two states is that of their reduced states (velocity over the mean
//! airspeed, rates over the mean rate, the down axis as a unit vector): heading and position do
//! not enter.

use serde::Serialize;

use crate::sim::dynamics::{State, norm3, rk4_step};
use crate::sim::initial::attitude_of_down_axis;
use crate::sim::run::divergence;
use crate::steady::periodic::{Orbit, OrbitStep, solve_orbit};
use crate::steady::plant::Plant;
use crate::steady::reduced::down_axis_of;

/// The kinds of attractor.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Attractor {
    /// The run comes to rest in the reduced state: a steady spin (see `spinx equilibria`), or
    /// no rotation at all.
    Steady,
    /// The section returns repeat after k of them.
    Periodic,
    /// The returns lie on a closed curve and never repeat; no exponential parting.
    Torus,
    /// The returns never repeat and nearby trajectories part exponentially.
    Chaotic,
    /// The run diverged (non-finite, or past the speed or rate limits).
    Divergent,
}

impl Attractor {
    pub fn name(self) -> &'static str {
        match self {
            Attractor::Steady => "steady",
            Attractor::Periodic => "periodic",
            Attractor::Torus => "torus",
            Attractor::Chaotic => "chaotic",
            Attractor::Divergent => "divergent",
        }
    }
}

/// The tunables of the classification. Every default is stated with its unit.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AttractorRules {
    /// Returns k apart closer than this repeat (scaled distance: velocity over the mean
    /// airspeed, rates over the mean rate, the down axis as a unit vector). Default 1e-3.
    pub close_tol: f64,
    /// The largest period tried, in section returns. Default 6.
    pub max_returns: usize,
    /// How many of the last pairs k apart must repeat. Default 3.
    pub pairs: usize,
    /// An alpha range below this over the second half of the window (deg) is a steady state.
    /// Default 0.05.
    pub steady_range_deg: f64,
    /// A largest Lyapunov exponent above this (1/s) is chaos, a separation that grows e-fold
    /// in under 20 s; below its negative, an oscillation decaying onto a steady spin.
    /// Default 0.05.
    pub chaos_lyapunov_per_s: f64,
    /// The time over which the Lyapunov exponent is averaged, s. Default 60.
    pub lyapunov_s: f64,
    /// RK4 steps of an orbit per step of the run: the tables are piecewise linear, and a step
    /// that straddles a breakpoint loses order, so orbits take a finer step than runs. At 16
    /// (1/2400 s for the thesis' step) the trivial multiplier of b29r11's orbit is 1 within
    /// 2e-4 and its mean alpha within 1e-5 deg of the 32-substep value. Default 16.
    pub substeps: usize,
}

impl Default for AttractorRules {
    fn default() -> Self {
        AttractorRules {
            close_tol: 1e-3,
            max_returns: 6,
            pairs: 3,
            steady_range_deg: 0.05,
            chaos_lyapunov_per_s: 0.05,
            lyapunov_s: 60.0,
            substeps: 16,
        }
    }
}

/// What the classification rests on.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Evidence {
    /// Upward crossings of the section in the window.
    pub section_returns: usize,
    /// The largest scaled distance between returns k apart, for the k chosen (or the best k
    /// where none repeats).
    pub return_spread: Option<f64>,
    /// The largest Lyapunov exponent, 1/s (computed where the returns do not repeat).
    pub lyapunov_per_s: Option<f64>,
    /// Why an orbit was not solved, where one was looked for and not found.
    pub note: Option<String>,
}

/// A run's attractor and its orbits.
#[derive(Debug, Clone, PartialEq)]
pub struct Analysis {
    pub attractor: Attractor,
    /// The section: alpha crossed upward at this angle (the window's mean), deg.
    pub section_alpha_deg: Option<f64>,
    /// The orbit the run reached (periodic attractors).
    pub orbit: Option<Orbit>,
    /// The period-1 orbit nearby, stable or not, where the attractor is periodic with k > 1,
    /// a torus or chaos.
    pub period_1: Option<Orbit>,
    pub evidence: Evidence,
}

/// The reduced state of `s` as a 9-vector, scaled: velocity over `v` (ft/s), rates over `w`
/// (rad/s), the down axis as a unit vector. Heading and position do not enter.
pub fn scaled(s: &State, v: f64, w: f64) -> [f64; 9] {
    let k = down_axis_of(s);
    [
        s.vel[0] / v,
        s.vel[1] / v,
        s.vel[2] / v,
        s.omega[0] / w,
        s.omega[1] / w,
        s.omega[2] / w,
        k[0],
        k[1],
        k[2],
    ]
}

/// The distance of two scaled reduced states.
pub fn dist(a: &[f64; 9], b: &[f64; 9]) -> f64 {
    a.iter()
        .zip(b)
        .map(|(x, y)| (x - y) * (x - y))
        .sum::<f64>()
        .sqrt()
}

/// One crossing of the section: the time, the scaled point, and the state just past it.
struct Crossing {
    t: f64,
    z: [f64; 9],
    state: State,
}

/// Classifies the attractor the run from `s0` reaches: simulated at `dt` for `duration`
/// seconds, the section returns taken over the last `window` seconds.
pub fn analyse(
    plant: &Plant,
    s0: State,
    dt: f64,
    duration: f64,
    window: f64,
    rules: &AttractorRules,
) -> Analysis {
    let none = |attractor, note: Option<String>| Analysis {
        attractor,
        section_alpha_deg: None,
        orbit: None,
        period_1: None,
        evidence: Evidence {
            section_returns: 0,
            return_spread: None,
            lyapunov_per_s: None,
            note,
        },
    };
    let loads = plant.loads();
    let steps = (duration / dt).round() as usize;
    let first = steps.saturating_sub((window / dt).round() as usize);
    let mut s = s0;
    let mut kept: Vec<State> = Vec::with_capacity(steps - first + 1);
    for i in 1..=steps {
        s = rk4_step(&plant.body, &loads, &s, dt);
        if let Some(why) = divergence(&s, &plant.thresholds) {
            return none(
                Attractor::Divergent,
                Some(format!("{why} at t = {:.2} s", i as f64 * dt)),
            );
        }
        if i >= first {
            kept.push(s);
        }
    }
    let alpha: Vec<f64> = kept.iter().map(|s| s.aero_state().flow.alpha_deg).collect();
    let n = alpha.len();
    let half = &alpha[n / 2..];
    let range = |a: &[f64]| {
        a.iter().cloned().fold(f64::NEG_INFINITY, f64::max)
            - a.iter().cloned().fold(f64::INFINITY, f64::min)
    };
    if n < 4 || range(half) < rules.steady_range_deg {
        return none(Attractor::Steady, None);
    }
    let alpha_s = alpha.iter().sum::<f64>() / n as f64;
    let v = kept.iter().map(|s| s.speed()).sum::<f64>() / n as f64;
    let w = (kept.iter().map(|s| norm3(s.omega)).sum::<f64>() / n as f64).max(0.1);
    let t0 = first as f64 * dt;
    let mut cross = Vec::new();
    for i in 1..n {
        if alpha[i - 1] < alpha_s && alpha[i] >= alpha_s {
            let f = (alpha_s - alpha[i - 1]) / (alpha[i] - alpha[i - 1]);
            let (za, zb) = (scaled(&kept[i - 1], v, w), scaled(&kept[i], v, w));
            cross.push(Crossing {
                t: t0 + (i as f64 - 1.0 + f) * dt,
                z: std::array::from_fn(|j| za[j] + f * (zb[j] - za[j])),
                state: kept[i],
            });
        }
    }
    let mut out = Analysis {
        attractor: Attractor::Steady,
        section_alpha_deg: Some(alpha_s),
        orbit: None,
        period_1: None,
        evidence: Evidence {
            section_returns: cross.len(),
            return_spread: None,
            lyapunov_per_s: None,
            note: None,
        },
    };
    if cross.len() < 3 {
        out.evidence.note = Some(format!(
            "{} section returns in the window: too few to tell an orbit",
            cross.len()
        ));
        return out;
    }
    // The spread of returns k apart over the last pairs.
    let spread = |k: usize| -> Option<f64> {
        let m = cross.len();
        if m < k + 1 {
            return None;
        }
        let pairs = rules.pairs.min(m - k);
        Some(
            (m - k - pairs..m - k)
                .map(|j| dist(&cross[j].z, &cross[j + k].z))
                .fold(0.0, f64::max),
        )
    };
    let spreads: Vec<(usize, f64)> = (1..=rules.max_returns)
        .filter_map(|k| spread(k).map(|d| (k, d)))
        .collect();
    let closed = spreads.iter().find(|(_, d)| *d < rules.close_tol).copied();
    let best = spreads
        .iter()
        .min_by(|a, b| a.1.total_cmp(&b.1))
        .copied()
        .unwrap_or((1, f64::NAN));
    let step = OrbitStep {
        dt_s: dt,
        substeps: rules.substeps,
    };
    let last = cross.len() - 1;
    let solve = |k: usize| {
        let j = last.saturating_sub(k);
        let period = (cross[last].t - cross[j].t) * k as f64 / (last - j) as f64;
        solve_orbit(plant, &cross[last].state, period, k, alpha_s, &step)
    };
    let (k, d) = closed.unwrap_or(best);
    out.evidence.return_spread = Some(d);
    let orbit = solve(k);
    // A run still approaching a stable orbit (a multiplier near the unit circle): its returns
    // have not yet repeated, but shooting from the last one finds the stable orbit they
    // approach.
    let approaching = closed.is_none() && orbit.as_ref().is_ok_and(|o| o.stable);
    if closed.is_some() || approaching {
        out.attractor = Attractor::Periodic;
        match orbit {
            Ok(o) => out.orbit = Some(o),
            Err(e) => out.evidence.note = Some(format!("the period-{k} orbit: {e}")),
        }
        if k > 1 {
            match solve(1) {
                Ok(o) => out.period_1 = Some(o),
                Err(e) => out.evidence.note = Some(format!("no period-1 orbit nearby: {e}")),
            }
        }
        return out;
    }
    let lyap = lyapunov(
        plant,
        *kept.last().unwrap_or(&s0),
        dt,
        rules.lyapunov_s,
        v,
        w,
    );
    out.evidence.lyapunov_per_s = lyap;
    // On a torus, as on a periodic orbit, nearby trajectories neither part nor close in (the
    // exponent is 0); an oscillation that decays onto a steady spin has the steady spin's
    // negative exponent.
    out.attractor = match lyap {
        Some(l) if l > rules.chaos_lyapunov_per_s => Attractor::Chaotic,
        Some(l) if l < -rules.chaos_lyapunov_per_s => Attractor::Steady,
        Some(_) => Attractor::Torus,
        None => Attractor::Divergent,
    };
    if out.attractor == Attractor::Steady {
        return out;
    }
    match if k == 1 { orbit } else { solve(1) } {
        Ok(o) => out.period_1 = Some(o),
        Err(e) => out.evidence.note = Some(format!("the period-1 orbit: {e}")),
    }
    out
}

/// Classifies the attractor the run `spec` reaches from `s0` over its first `duration_s`
/// seconds, the section returns taken over its last `window_s` of them, at the run's own step
/// (`plant` is the run's: [`Plant::new`]). `spinx periodic`, a row's `attractor` column and a
/// `periodic` start all analyse a run so.
pub fn analyse_run_from(
    plant: &Plant,
    spec: &crate::sim::run::RunSpec,
    s0: State,
    duration_s: f64,
    rules: &AttractorRules,
) -> Analysis {
    analyse(
        plant,
        s0,
        spec.dt_s,
        duration_s,
        spec.window_s.min(duration_s),
        rules,
    )
}

/// The largest Lyapunov exponent (1/s) of the attractor through `s`, by Benettin's method: a
/// second trajectory 1e-8 away (scaled), its separation renormalized every 0.5 s, the logs of
/// the growth averaged over `seconds` after the first 10 s (while the separation turns toward
/// the fastest-growing direction). None if either trajectory diverged.
pub fn lyapunov(plant: &Plant, s: State, dt: f64, seconds: f64, v: f64, w: f64) -> Option<f64> {
    const D0: f64 = 1e-8;
    let loads = plant.loads();
    let every = ((0.5 / dt).round() as usize).max(1);
    let blocks = ((seconds / (every as f64 * dt)).round() as usize).max(1);
    let burn_in = (10.0 / (every as f64 * dt)).round() as usize;
    let mut a = s;
    let mut b = s;
    b.vel[0] += D0 * v;
    let mut sum = 0.0;
    for block in 0..burn_in + blocks {
        for _ in 0..every {
            a = rk4_step(&plant.body, &loads, &a, dt);
            b = rk4_step(&plant.body, &loads, &b, dt);
        }
        if divergence(&a, &plant.thresholds).is_some()
            || divergence(&b, &plant.thresholds).is_some()
        {
            return None;
        }
        let d = dist(&scaled(&a, v, w), &scaled(&b, v, w));
        if d.is_nan() || d <= 0.0 {
            return None;
        }
        if block >= burn_in {
            sum += (d / D0).ln();
        }
        // Back to the distance D0 along the same direction, in the reduced state. Heading does
        // not feed back, and a heading difference must not be scaled up with the rest: both
        // attitudes are set anew from their down axes at heading 0.
        let f = D0 / d;
        let lerp = |x: f64, y: f64| x + f * (y - x);
        b.vel = std::array::from_fn(|i| lerp(a.vel[i], b.vel[i]));
        b.omega = std::array::from_fn(|i| lerp(a.omega[i], b.omega[i]));
        let (ka, kb) = (down_axis_of(&a), down_axis_of(&b));
        let k: [f64; 3] = std::array::from_fn(|i| lerp(ka[i], kb[i]));
        let kn = norm3(k);
        a.quat = attitude_of_down_axis(ka, 0.0);
        b.quat = attitude_of_down_axis(k.map(|x| x / kn), 0.0);
        b.pos = a.pos;
    }
    Some(sum / (blocks as f64 * every as f64 * dt))
}

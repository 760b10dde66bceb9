//! Sweeps: a scenario (its base and cases) times a grid over any inputs times Monte Carlo
//! samples, expanded into runs deterministically, so a sweep is reproducible bit for bit on
//! one backend and can be split into shards and resumed batch by batch.
//!
//! ```toml
//! [sweep]
//! seed = 7          # Monte Carlo seed (default 1)
//! samples = 4       # Monte Carlo samples per grid point (default 1)
//! batch = 256       # runs per batch: the unit of resume and sharding (default 256)
//! [[sweep.axis]]    # a grid: start/stop/step (inclusive), or a list of values
//! key = "controls.aileron_with_spin"
//! start = 0.0
//! stop = 20.0
//! step = 1.0
//! [[sweep.axis]]    # a distribution: uniform (min, max) or normal (mean, sd, min, max)
//! key = "initial.alpha_deg"
//! distribution = "uniform"
//! min = 40.0
//! max = 60.0
//! ```
//! Grid axes vary slowest first in the order given, after the scenario's cases; each grid
//! point is sampled `samples` times.

use serde::Deserialize;

use crate::error::{Error, Result};
use crate::explore::axes::{AXIS_KEYS, AxisValue, apply};
use crate::sim::run::RunSpec;

/// `[sweep]`.
#[derive(Debug, Clone, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SweepSpec {
    pub seed: Option<u64>,
    pub samples: Option<usize>,
    pub batch: Option<usize>,
    /// The most runs the sweep may have (`--max-runs` overrides it). Default
    /// [`DEFAULT_MAX_RUNS`].
    pub max_runs: Option<u64>,
    #[serde(default)]
    pub axis: Vec<AxisSpec>,
    /// Adaptive refinement of the grid (`explore::refine`).
    pub refine: Option<RefineSpec>,
    /// Classify each spin's attractor (`attractor` and `returns` columns): default false.
    pub attractor: Option<bool>,
}

/// The most runs a sweep may have unless it says otherwise: 10^8 (about a day of a
/// data-centre GPU at the present speed, and 20 GB of results.csv).
pub const DEFAULT_MAX_RUNS: u64 = 100_000_000;

/// The most points one grid axis may have.
pub const MAX_GRID_POINTS: usize = 1_000_000;

/// One `[[sweep.axis]]`.
#[derive(Debug, Clone, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct AxisSpec {
    pub key: String,
    pub start: Option<f64>,
    pub stop: Option<f64>,
    pub step: Option<f64>,
    pub values: Option<Vec<AxisValue>>,
    pub distribution: Option<String>,
    pub min: Option<f64>,
    pub max: Option<f64>,
    pub mean: Option<f64>,
    pub sd: Option<f64>,
}

/// An axis resolved: grid values, or a distribution sampled per run.
#[derive(Debug, Clone, PartialEq)]
pub enum Axis {
    Grid {
        key: String,
        values: Vec<AxisValue>,
    },
    Uniform {
        key: String,
        min: f64,
        max: f64,
    },
    Normal {
        key: String,
        mean: f64,
        sd: f64,
        min: f64,
        max: f64,
    },
}

impl Axis {
    /// Points of a grid axis (1 for a distribution).
    pub fn points(&self) -> usize {
        match self {
            Axis::Grid { values, .. } => values.len(),
            _ => 1,
        }
    }

    pub fn key(&self) -> &str {
        match self {
            Axis::Grid { key, .. } | Axis::Uniform { key, .. } | Axis::Normal { key, .. } => key,
        }
    }
}

/// One run of the sweep: its index, its case, the axis values it got and the run itself.
#[derive(Debug, Clone, PartialEq)]
pub struct SweepRun {
    pub index: usize,
    pub case: String,
    pub values: Vec<AxisValue>,
    pub spec: RunSpec,
}

/// A sweep: the cases it starts from and the axes over them.
#[derive(Debug, Clone)]
pub struct Plan {
    pub cases: Vec<RunSpec>,
    pub axes: Vec<Axis>,
    pub samples: usize,
    pub seed: u64,
    pub batch: usize,
    /// `[sweep.refine]`: the grid is the finest level, run only where needed.
    pub refine: Option<Refinement>,
    /// The most runs the sweep may make (`--max-runs`, `[sweep] max_runs`).
    pub max_runs: u64,
    /// `[sweep] attractor = true`: each spin's attractor is classified from its section
    /// returns, as `spinx periodic` does, into the `attractor` and `returns` columns.
    pub attractor: bool,
    /// Some case has a control schedule: the rows carry the recovery columns
    /// (`sim::recovery::RecoveryOutcome::COLUMNS`).
    pub recovery: bool,
}

/// Resolves `[sweep]`; `file` names the scenario in messages.
pub fn plan(file: &std::path::Path, spec: &SweepSpec, cases: Vec<RunSpec>) -> Result<Plan> {
    let bad = |i: usize, field: &str, msg: String| {
        Error::input(file, None, Some(&format!("sweep.axis[{i}].{field}")), msg)
    };
    let mut axes = Vec::new();
    for (i, a) in spec.axis.iter().enumerate() {
        if a.key.contains(".N.") {
            return Err(bad(
                i,
                "key",
                format!(
                    "`{}`: N stands for the schedule entry's number, from 0 (`{}`)",
                    a.key,
                    a.key.replace(".N.", ".0.")
                ),
            ));
        }
        if !crate::explore::axes::is_axis_key(&a.key) {
            return Err(bad(
                i,
                "key",
                format!(
                    "unknown axis `{}` (known: {})",
                    a.key,
                    AXIS_KEYS.iter().map(|k| k.0).collect::<Vec<_>>().join(", ")
                ),
            ));
        }
        if axes.iter().any(|x: &Axis| x.key() == a.key) {
            return Err(bad(i, "key", format!("axis `{}` given twice", a.key)));
        }
        let grid = a.start.is_some() || a.stop.is_some() || a.step.is_some();
        let kinds = [grid, a.values.is_some(), a.distribution.is_some()];
        if kinds.iter().filter(|k| **k).count() != 1 {
            return Err(bad(
                i,
                "key",
                format!(
                    "axis `{}` needs exactly one of start/stop/step, values, or distribution",
                    a.key
                ),
            ));
        }
        let axis = if grid {
            let (Some(start), Some(stop), Some(step)) = (a.start, a.stop, a.step) else {
                return Err(bad(i, "step", "a grid needs start, stop and step".into()));
            };
            for (field, v) in [("start", start), ("stop", stop), ("step", step)] {
                if !v.is_finite() {
                    return Err(bad(i, field, format!("{field} must be finite, is {v}")));
                }
            }
            if step == 0.0 {
                return Err(bad(i, "step", "step must be non-zero".into()));
            }
            if (stop - start) * step < 0.0 {
                return Err(bad(
                    i,
                    "step",
                    format!("step {step} has the wrong sign to go from {start} to {stop}"),
                ));
            }
            // Counted in floating point first: a tiny step would overflow an integer count.
            let points = ((stop - start) / step + 1e-9).floor() + 1.0;
            if points > MAX_GRID_POINTS as f64 {
                return Err(bad(
                    i,
                    "step",
                    format!(
                        "{points:.3e} grid points from {start} to {stop} in steps of {step}: \
                         more than {MAX_GRID_POINTS}"
                    ),
                ));
            }
            let n = points as usize;
            Axis::Grid {
                key: a.key.clone(),
                values: (0..n)
                    .map(|k| AxisValue::Num(start + k as f64 * step))
                    .collect(),
            }
        } else if let Some(values) = &a.values {
            if values.is_empty() {
                return Err(bad(i, "values", "empty list".into()));
            }
            Axis::Grid {
                key: a.key.clone(),
                values: values.clone(),
            }
        } else {
            let d = a.distribution.as_deref().unwrap_or_default();
            let (Some(min), Some(max)) = (a.min, a.max) else {
                return Err(bad(
                    i,
                    "distribution",
                    format!("a `{d}` distribution needs bounds: min and max"),
                ));
            };
            if !(min.is_finite() && max.is_finite() && min < max) {
                return Err(bad(
                    i,
                    "min",
                    format!("bounds must be finite with min < max ({min}, {max})"),
                ));
            }
            match d {
                "uniform" => Axis::Uniform {
                    key: a.key.clone(),
                    min,
                    max,
                },
                "normal" => {
                    let (Some(mean), Some(sd)) = (a.mean, a.sd) else {
                        return Err(bad(
                            i,
                            "distribution",
                            "a normal distribution needs mean and sd".into(),
                        ));
                    };
                    if !(sd > 0.0 && sd.is_finite() && mean.is_finite()) {
                        return Err(bad(i, "sd", format!("sd must be positive, is {sd}")));
                    }
                    Axis::Normal {
                        key: a.key.clone(),
                        mean,
                        sd,
                        min,
                        max,
                    }
                }
                other => {
                    return Err(bad(
                        i,
                        "distribution",
                        format!("`{other}`: expected \"uniform\" or \"normal\""),
                    ));
                }
            }
        };
        axes.push(axis);
    }
    let samples = spec.samples.unwrap_or(1);
    if samples == 0 {
        return Err(Error::input(
            file,
            None,
            Some("sweep.samples"),
            "must be at least 1",
        ));
    }
    if samples > 1 && !axes.iter().any(|a| !matches!(a, Axis::Grid { .. })) {
        return Err(Error::input(
            file,
            None,
            Some("sweep.samples"),
            "more than one sample needs a distribution axis (the samples would be identical)",
        ));
    }
    let batch = spec.batch.unwrap_or(256);
    if batch == 0 {
        return Err(Error::input(
            file,
            None,
            Some("sweep.batch"),
            "must be at least 1",
        ));
    }
    let refine = spec
        .refine
        .as_ref()
        .map(|r| resolve_refinement(file, r, &axes))
        .transpose()?;
    // Counted without overflow before anything is sized by it. A refined sweep makes its
    // coarse grid first, and each level's runs are counted again as it starts
    // (`refine::run_refined`), so the fine grid's size is no limit of its own.
    let total = axes
        .iter()
        .enumerate()
        .map(|(i, a)| match a {
            Axis::Grid { values, .. } => match &refine {
                Some(r) if r.axes.contains(&i) => ((values.len() - 1) >> r.levels) as u128 + 1,
                _ => values.len() as u128,
            },
            _ => 1,
        })
        .fold(cases.len() as u128 * samples as u128, u128::saturating_mul);
    let max_runs = spec.max_runs.unwrap_or(DEFAULT_MAX_RUNS);
    let grid = if refine.is_some() {
        "coarse grid points"
    } else {
        "grid points"
    };
    if total > max_runs as u128 {
        return Err(Error::input(
            file,
            None,
            Some("sweep"),
            format!(
                "{total} runs ({} cases x {grid} x {samples} samples): more than the limit \
                 of {max_runs}; raise it with --max-runs or [sweep] max_runs, or make the grid \
                 coarser",
                cases.len()
            ),
        ));
    }
    if total == 0 {
        return Err(Error::input(file, None, Some("sweep"), "no runs"));
    }
    let recovery = cases.iter().any(|c| !c.schedule.is_empty());
    if !recovery
        && refine
            .as_ref()
            .is_some_and(|r| r.on == Criterion::Recovered)
    {
        return Err(Error::input(
            file,
            None,
            Some("sweep.refine.on"),
            "\"recovered\" refines where runs recover and where not, and no run has a \
             recovery input: add [[controls.schedule]]",
        ));
    }
    if recovery && spec.attractor == Some(true) {
        return Err(Error::input(
            file,
            None,
            Some("sweep.attractor"),
            "the attractor is classified with the run's controls held, and a \
             [[controls.schedule]] changes them: classify the spin without the schedule, or \
             remove attractor",
        ));
    }
    let p = Plan {
        cases,
        axes,
        samples,
        seed: spec.seed.unwrap_or(1),
        batch,
        refine,
        max_runs,
        attractor: spec.attractor.unwrap_or(false),
        recovery,
    };
    // Every value must apply to every case: try them all once, each alone and after each
    // value of every earlier axis (a run applies its axes in order, and some values depend
    // on an earlier one: a with-spin aileron on the rudder, a launch's beta on the start's
    // type), so that `Plan::run` never meets a value it cannot apply.
    let probes: Vec<Vec<AxisValue>> = p
        .axes
        .iter()
        .map(|a| match a {
            Axis::Grid { values, .. } => values.clone(),
            // Every constraint on an input is monotonic, so the bounds cover the range.
            Axis::Uniform { min, max, .. } | Axis::Normal { min, max, .. } => {
                vec![AxisValue::Num(*min), AxisValue::Num(*max)]
            }
        })
        .collect();
    for case in &p.cases {
        for (i, a) in p.axes.iter().enumerate() {
            for v in &probes[i] {
                let mut s = case.clone();
                apply(&mut s, a.key(), v).map_err(|m| bad(i, "key", m))?;
            }
            for (j, earlier) in p.axes[..i].iter().enumerate() {
                for w in &probes[j] {
                    let mut first = case.clone();
                    apply(&mut first, earlier.key(), w).map_err(|m| bad(j, "key", m))?;
                    for v in &probes[i] {
                        let mut s = first.clone();
                        apply(&mut s, a.key(), v).map_err(|m| {
                            bad(
                                i,
                                "key",
                                format!("{m}, where sweep.axis[{j}] (`{}`) is {w}", earlier.key()),
                            )
                        })?;
                    }
                }
            }
        }
    }
    Ok(p)
}

impl Plan {
    fn grid_points(&self) -> usize {
        self.axes
            .iter()
            .map(|a| match a {
                Axis::Grid { values, .. } => values.len(),
                _ => 1,
            })
            .product()
    }

    /// Number of runs: cases x grid points x samples.
    pub fn len(&self) -> usize {
        self.cases.len() * self.grid_points() * self.samples
    }

    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    pub fn batches(&self) -> usize {
        self.len().div_ceil(self.batch)
    }

    /// Run `index` (0-based): which case, grid point and sample, and its random draws. The
    /// draws depend only on (seed, index, axis), so any subset expands to the same runs.
    pub fn run(&self, index: usize) -> SweepRun {
        let per_case = self.grid_points() * self.samples;
        let case = &self.cases[index / per_case];
        let mut rest = (index % per_case) / self.samples;
        let mut spec = case.clone();
        let mut values = vec![AxisValue::Num(0.0); self.axes.len()];
        // Grid axes: last fastest.
        for (k, a) in self.axes.iter().enumerate().rev() {
            if let Axis::Grid { values: vs, .. } = a {
                values[k] = vs[rest % vs.len()].clone();
                rest /= vs.len();
            }
        }
        for (k, a) in self.axes.iter().enumerate() {
            let mut rng = SplitMix::new(self.seed, index as u64, k as u64);
            match a {
                Axis::Grid { .. } => {}
                Axis::Uniform { min, max, .. } => {
                    values[k] = AxisValue::Num(min + (max - min) * rng.unit());
                }
                Axis::Normal {
                    mean, sd, min, max, ..
                } => {
                    values[k] =
                        AxisValue::Num(truncated_normal(*mean, *sd, *min, *max, rng.unit()));
                }
            }
            apply(&mut spec, a.key(), &values[k]).expect("every axis value was checked in plan()");
        }
        spec.name = format!("{}#{index}", case.name);
        SweepRun {
            index,
            case: case.name.clone(),
            values,
            spec,
        }
    }

    /// The index of the run of case `case`, at the grid point whose index on each grid axis is
    /// `grid[k]` (entries of other axes ignored), sample `sample`: the inverse of
    /// [`Plan::run`]'s decoding.
    pub fn index_of(&self, case: usize, grid: &[usize], sample: usize) -> usize {
        let mut g = 0;
        for (k, a) in self.axes.iter().enumerate() {
            if let Axis::Grid { values, .. } = a {
                g = g * values.len() + grid[k];
            }
        }
        (case * self.grid_points() + g) * self.samples + sample
    }

    /// How many runs batch `b` has (the last may be short).
    pub fn batch_runs_len(&self, b: usize) -> usize {
        ((b + 1) * self.batch)
            .min(self.len())
            .saturating_sub(b * self.batch)
    }

    /// The runs of batch `b`.
    pub fn batch_runs(&self, b: usize) -> Vec<SweepRun> {
        let lo = b * self.batch;
        (lo..lo + self.batch_runs_len(b))
            .map(|i| self.run(i))
            .collect()
    }
}

/// A small counter-based generator: SplitMix64 seeded from (seed, run, axis).
/// The truncated normal's quantile at `u` in [0, 1): the normal (mean, sd) restricted to
/// [min, max], by inverting its CDF, so every draw lies inside and none sits on a bound
/// (rejection had fallen back to the bound when the interval lay far in a tail). Worked on
/// the side of the mean where the tail probabilities are small numbers, which keeps them
/// precise; where even those underflow (bounds beyond about 37 sd) the tail is exponential,
/// x = a + E / a to within 1/a^2.
pub fn truncated_normal(mean: f64, sd: f64, min: f64, max: f64, u: f64) -> f64 {
    use statrs::distribution::{ContinuousCDF, Normal};
    let n = Normal::standard();
    let (mut a, mut b) = ((min - mean) / sd, (max - mean) / sd);
    // Reflect an interval above the mean below it.
    let flip = a > 0.0;
    if flip {
        (a, b) = (-b, -a);
    }
    let (pa, pb) = (n.cdf(a), n.cdf(b));
    let z = if pb > pa {
        n.inverse_cdf(pa + (pb - pa) * u).clamp(a, b)
    } else {
        // Both bounds far below the mean: the density falls as exp(-|b| t) from b inward.
        let rate = b.abs().max(1e-300);
        let w = b - a;
        b - (-(1.0 - u * (1.0 - (-rate * w).exp())).ln() / rate).min(w)
    };
    let z = if flip { -z } else { z };
    (mean + sd * z).clamp(min, max)
}

struct SplitMix(u64);

impl SplitMix {
    fn new(seed: u64, run: u64, axis: u64) -> Self {
        let mut s = SplitMix(seed ^ 0x9e37_79b9_7f4a_7c15);
        s.0 ^= s
            .next()
            .wrapping_add(run.wrapping_mul(0xbf58_476d_1ce4_e5b9));
        s.0 ^= s
            .next()
            .wrapping_add(axis.wrapping_mul(0x94d0_49bb_1331_11eb));
        s
    }
    fn next(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9e37_79b9_7f4a_7c15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
        z ^ (z >> 31)
    }
    /// Uniform on [0, 1).
    fn unit(&mut self) -> f64 {
        (self.next() >> 11) as f64 / (1u64 << 53) as f64
    }
}

// ---- `[sweep.refine]` (run by `explore::refine`) ----

/// `[sweep.refine]`.
#[derive(Debug, Clone, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RefineSpec {
    pub levels: Option<u32>,
    pub on: Option<String>,
    pub tolerance: Option<f64>,
    pub axes: Option<Vec<String>>,
}

/// The most levels a refinement may have: 12 (4096 fine steps per coarse step).
pub const MAX_LEVELS: u32 = 12;

/// What makes a cell's runs disagree.
#[derive(Debug, Clone, PartialEq)]
pub enum Criterion {
    /// Their modes differ.
    Mode,
    /// The characteristic spans more than `tolerance`, or exists for some and not others.
    Characteristic { name: &'static str, tolerance: f64 },
    /// Some recovered and some did not (`recovered`, a sweep with a schedule).
    Recovered,
}

/// A resolved `[sweep.refine]`.
#[derive(Debug, Clone, PartialEq)]
pub struct Refinement {
    pub levels: u32,
    pub on: Criterion,
    /// Positions in `Plan::axes` of the refined grid axes.
    pub axes: Vec<usize>,
}

/// Checks `spec` against the sweep's axes; `file` names the scenario in messages.
pub fn resolve_refinement(
    file: &std::path::Path,
    spec: &RefineSpec,
    axes: &[Axis],
) -> Result<Refinement> {
    let bad = |field: &str, msg: String| {
        Error::input(file, None, Some(&format!("sweep.refine.{field}")), msg)
    };
    let levels = spec.levels.ok_or_else(|| {
        bad(
            "levels",
            "missing: how many times to halve the coarse grid".into(),
        )
    })?;
    if levels == 0 || levels > MAX_LEVELS {
        return Err(bad(
            "levels",
            format!("must be 1 to {MAX_LEVELS}, is {levels}"),
        ));
    }
    let on = match spec.on.as_deref().unwrap_or("mode") {
        "mode" => {
            if spec.tolerance.is_some() {
                return Err(bad(
                    "tolerance",
                    "only with `on` a characteristic (modes agree or not)".into(),
                ));
            }
            Criterion::Mode
        }
        "recovered" => {
            if spec.tolerance.is_some() {
                return Err(bad(
                    "tolerance",
                    "only with `on` a characteristic (runs recovered or not)".into(),
                ));
            }
            Criterion::Recovered
        }
        other => {
            let Some(name) = crate::sim::spin::SpinCharacteristics::NAMES
                .iter()
                .find(|c| **c == other)
            else {
                return Err(bad(
                    "on",
                    format!(
                        "`{other}`: expected \"mode\", \"recovered\" or a characteristic ({})",
                        crate::sim::spin::SpinCharacteristics::NAMES.join(", ")
                    ),
                ));
            };
            match spec.tolerance {
                Some(t) if t > 0.0 && t.is_finite() => {
                    Criterion::Characteristic { name, tolerance: t }
                }
                Some(t) => return Err(bad("tolerance", format!("must be positive, is {t}"))),
                None => {
                    return Err(bad(
                        "tolerance",
                        format!("missing: how far `{other}` may spread over a cell"),
                    ));
                }
            }
        }
    };
    let grid: Vec<usize> = (0..axes.len())
        .filter(|&i| matches!(axes[i], Axis::Grid { .. }))
        .collect();
    // Only numbers lie between numbers: a method or a flag has no value halfway between two
    // of its grid points, so it stays a map of its own (every value at every level).
    let numeric = |i: usize| match &axes[i] {
        Axis::Grid { values, .. } => values.iter().all(|v| matches!(v, AxisValue::Num(_))),
        _ => false,
    };
    let chosen: Vec<usize> = match &spec.axes {
        None => grid.iter().copied().filter(|&i| numeric(i)).collect(),
        Some(keys) => {
            let mut v = Vec::new();
            for k in keys {
                let Some(i) = axes.iter().position(|a| a.key() == k) else {
                    return Err(bad(
                        "axes",
                        format!("`{k}` is not an axis of this sweep ([[sweep.axis]] key)"),
                    ));
                };
                if !grid.contains(&i) {
                    return Err(bad(
                        "axes",
                        format!("`{k}` is a distribution, not a grid axis: only grids refine"),
                    ));
                }
                if !numeric(i) {
                    return Err(bad(
                        "axes",
                        format!(
                            "`{k}` takes names or true/false, not numbers: only numeric grid \
                             axes refine (leave it out of axes; its every value is mapped at \
                             every level)"
                        ),
                    ));
                }
                if v.contains(&i) {
                    return Err(bad("axes", format!("`{k}` given twice")));
                }
                v.push(i);
            }
            v.sort_unstable();
            v
        }
    };
    if chosen.is_empty() {
        return Err(bad(
            "axes",
            "no numeric grid axis to refine (distributions and named values do not refine)".into(),
        ));
    }
    let s = 1usize << levels;
    for &i in &chosen {
        let n = axes[i].points();
        if n < 2 || !(n - 1).is_multiple_of(s) {
            return Err(bad(
                "levels",
                format!(
                    "axis `{}` has {n} points ({} steps), which 2^levels = {s} must divide: \
                     the coarse grid takes one point in {s}; choose levels or the axis' \
                     start/stop/step so that it does",
                    axes[i].key(),
                    n.saturating_sub(1)
                ),
            ));
        }
    }
    Ok(Refinement {
        levels,
        on,
        axes: chosen,
    })
}

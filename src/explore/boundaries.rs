//! `spinx boundaries`: where a map's mode boundaries are predicted to lie (issue 26, item 5).
//!
//! A map sweeps two keys. Along one of them (`--along`, say the with-spin aileron), at each
//! grid value of the other (`--over`, the rudder or the CG), the steady spins and the periodic
//! orbits are continued over the map's range of the first, as `spinx equilibria --continue`
//! does. Their special points that begin or end a *stable* attractor are the predicted
//! boundaries: a fold or a Hopf point of the steady spins with a stable side, a fold of cycles,
//! a period doubling or a torus bifurcation with a stable side. Folds and Hopf points among
//! unstable branches bound nothing a run can show, and are left out. A stable branch that the
//! corrector loses inside the range (at a fold on a table breakpoint, where the branch has a
//! corner) ends in an `end` point, a boundary all the same.
//!
//! Between such points a mode's attractor is stable over a stretch of the first key; where
//! the stretches of two attractors overlap, both exist, and which one a run reaches depends on
//! its launch: a map's boundary there is a basin boundary, which no local bifurcation draws.
//!
//! Outputs (`--out DIR`):
//! ```text
//! boundaries.csv  a row per predicted boundary point: case, the other grid axes' values, the
//!                 over and along keys' values, object (steady|cycle), special, the mode of
//!                 the stable side, returns (cycles), alpha
//! stable.csv      a row per stable stretch: case, the other axes, over, object, mode,
//!                 returns, from, to (the along key's values)
//! ```
//! `spinx map RESULTS --boundaries DIR` draws them over a map and counts how many of its
//! boundary cells lie within one cell of a curve (`plot::boundaries`).

use std::path::{Path, PathBuf};

use rayon::prelude::*;

use crate::error::{Error, Result};
use crate::explore::axes::{AxisValue, apply};
use crate::explore::equilibria::{ContinueRequest, branches, cycle_branches};
use crate::explore::plan::{Axis, plan};
use crate::explore::scenario::Scenario;
use crate::explore::stream::ProgressStyle;
use crate::model::database::{self, Database};
use crate::sim::run::RunSpec;
use crate::sim::spin::{Mode, ModeThresholds};
use crate::steady::attractor::AttractorRules;
use crate::steady::continuation::Branch;
use crate::steady::cycles::CycleBranch;

/// RK4 steps of an orbit per run step on a boundary continuation (the continuations of
/// `spinx equilibria` take 16). The torus bifurcation of b32r2's period-1 orbit, continued
/// from 13.5 deg of with-spin aileron, lies at 14.701, 14.636, 14.642, 14.660 and 14.656 deg at
/// 2, 4, 8, 16 and 32 substeps (tests/periodic.rs, `bifurcation_location_against_the_step`):
/// from 4 on within 0.02 deg of the finest, a 25th of a map's 0.5-deg cell, for a quarter of
/// the time of 16. The location does not converge monotonically: the tables' breakpoints.
pub const BOUNDARY_SUBSTEPS: usize = 4;

/// What `spinx boundaries` was asked.
#[derive(Debug, Clone, Default)]
pub struct BoundariesRequest {
    /// A sweep scenario with grid axes `along` and `over`.
    pub scenario: PathBuf,
    pub db: Option<PathBuf>,
    /// The key continued over (its grid's range and spacing).
    pub along: String,
    /// The key at each of whose grid values the continuation is made.
    pub over: String,
    pub out: PathBuf,
    /// Orbit substeps (None: [`BOUNDARY_SUBSTEPS`]).
    pub substeps: Option<usize>,
    pub progress: ProgressStyle,
}

/// A predicted boundary point.
#[derive(Debug, Clone, PartialEq)]
pub struct Boundary {
    pub case: String,
    /// The values of the sweep's other grid axes, in the order of [`BoundariesOutput::others`].
    pub others: Vec<f64>,
    pub over: f64,
    pub along: f64,
    /// `steady` or `cycle`.
    pub object: &'static str,
    /// `fold`, `hopf`, `period_doubling`, `torus` or `homoclinic`; `end` where the corrector
    /// lost the branch inside the range (a corner fold at a table breakpoint, typically).
    pub special: &'static str,
    /// The mode of the attractor on the stable side.
    pub mode: Mode,
    /// A cycle's period in section returns (0 for steady spins).
    pub returns: usize,
    pub alpha_deg: f64,
}

/// A stretch of the along key over which one attractor is stable.
#[derive(Debug, Clone, PartialEq)]
pub struct Stretch {
    pub case: String,
    pub others: Vec<f64>,
    pub over: f64,
    pub object: &'static str,
    pub mode: Mode,
    pub returns: usize,
    pub from: f64,
    pub to: f64,
}

/// The answer, and what was written.
#[derive(Debug, Clone)]
pub struct BoundariesOutput {
    pub along: String,
    pub over: String,
    /// The sweep's other grid axes (their values in each row's `others`).
    pub others: Vec<String>,
    pub boundaries: Vec<Boundary>,
    pub stretches: Vec<Stretch>,
    /// Continuations made (cases x other grid points x over values).
    pub continuations: usize,
    pub warnings: Vec<String>,
    pub files: Vec<PathBuf>,
}

/// The mode a stable steady spin at `alpha_deg` shows on a map: `SpinAccumulator::finish`'s
/// alpha thresholds applied to a motion with no oscillation. Its rate test (`none` below
/// `min_spin_rate_hat`) is left out: the steady spins continued here all rotate.
pub fn steady_mode(alpha_deg: f64, th: &ModeThresholds) -> Mode {
    if alpha_deg < th.min_alpha_deg {
        Mode::SpiralDive
    } else if alpha_deg >= th.flat_alpha_deg {
        Mode::Flat
    } else {
        Mode::SteepNonoscillatory
    }
}

/// One branch's points as (parameter, stable, mode, returns, alpha, special).
type Track = Vec<(f64, bool, Mode, usize, f64, Option<&'static str>)>;

/// A special point with a stable side: (parameter, special, the stable side's mode, returns,
/// alpha).
type Bound = (f64, &'static str, Mode, usize, f64);

/// A stable stretch of a track: (from, to, mode, returns).
type StableStretch = (f64, f64, Mode, usize);

/// A branch the corrector lost inside the range ends in an `end` point: typically a fold at
/// a table breakpoint, where the branch has a corner the arclength cannot turn; if the last
/// point is stable, a stable attractor ends there all the same.
fn lost_end(track: &mut Track, end: &str) {
    if end.starts_with("the corrector stopped")
        && let Some(&(l, _, mode, returns, alpha, None)) = track.last()
    {
        track.push((l, false, mode, returns, alpha, Some("end")));
    }
}

fn steady_track(b: &Branch, th: &ModeThresholds) -> Track {
    let mut t: Track = b
        .points
        .iter()
        .map(|p| {
            let a = p.found.spin.alpha_deg;
            (
                p.lambda,
                p.found.stable(),
                steady_mode(a, th),
                0,
                a,
                p.special,
            )
        })
        .collect();
    lost_end(&mut t, &b.end);
    t
}

fn cycle_track(b: &CycleBranch) -> Track {
    let mut t: Track = b
        .points
        .iter()
        .map(|p| {
            (
                p.lambda,
                p.orbit.stable,
                Mode::Oscillatory,
                p.orbit.returns,
                p.orbit.alpha_mean_deg,
                p.special,
            )
        })
        .collect();
    lost_end(&mut t, &b.end);
    t
}

/// The special points of a track with a stable side (the nearest ordinary point before or
/// after it is stable), each with the mode of that side; and the stretches over which the
/// track is stable with one mode.
fn bounds_of(track: &Track) -> (Vec<Bound>, Vec<StableStretch>) {
    let ordinary = |i: usize| track[i].5.is_none();
    let mut bounds = Vec::new();
    for (i, p) in track.iter().enumerate() {
        let Some(special) = p.5 else { continue };
        let before = (0..i).rev().find(|&j| ordinary(j));
        let after = (i + 1..track.len()).find(|&j| ordinary(j));
        let stable_side = [before, after]
            .into_iter()
            .flatten()
            .find(|&j| track[j].1)
            .filter(|_| {
                // Stability changes across it, or it is a fold (the stable branch turns back).
                let s = |j: Option<usize>| j.map(|j| track[j].1);
                s(before) != s(after) || special == "fold"
            });
        if let Some(j) = stable_side {
            bounds.push((p.0, special, track[j].2, track[j].3, p.4));
        }
    }
    // A stretch reaches the special point that ends it (and starts at the one it follows),
    // not only the last stable point before it.
    let mut stretches: Vec<StableStretch> = Vec::new();
    let mut open: Option<StableStretch> = None;
    let mut after_special: Option<f64> = None;
    for p in track {
        if p.5.is_some() {
            if let Some(o) = &mut open {
                o.1 = p.0;
            }
            after_special = Some(p.0);
            continue;
        }
        match &mut open {
            Some(o) if p.1 && o.2 == p.2 && o.3 == p.3 => o.1 = p.0,
            _ => {
                stretches.extend(open.take());
                if p.1 {
                    open = Some((after_special.unwrap_or(p.0), p.0, p.2, p.3));
                }
            }
        }
        after_special = None;
    }
    stretches.extend(open);
    (bounds, stretches)
}

/// The grid values of `key` in the plan, or an error naming the flag.
fn grid_of(axes: &[Axis], key: &str, flag: &str, file: &Path) -> Result<Vec<f64>> {
    let grids: Vec<&str> = axes
        .iter()
        .filter(|a| matches!(a, Axis::Grid { .. }))
        .map(Axis::key)
        .collect();
    match axes.iter().find(|a| a.key() == key) {
        Some(Axis::Grid { values, .. }) => values
            .iter()
            .map(|v| match v {
                AxisValue::Num(x) => Ok(*x),
                other => Err(Error::Invalid(format!(
                    "{flag} {key}: a grid of named values ({other}), not numbers: boundaries lie \
                     along numeric keys"
                ))),
            })
            .collect(),
        Some(_) => Err(Error::Invalid(format!(
            "{flag} {key}: a distribution in {}, not a grid axis",
            file.display()
        ))),
        None => Err(Error::Invalid(format!(
            "{flag} {key}: not an axis of {} (its grid axes: {})",
            file.display(),
            if grids.is_empty() {
                "none".to_owned()
            } else {
                grids.join(", ")
            }
        ))),
    }
}

/// Computes the boundaries and writes them.
pub fn boundaries(req: &BoundariesRequest) -> Result<BoundariesOutput> {
    let sc = Scenario::load(&req.scenario)?;
    let explicit = req.db.as_deref().or(sc.db.as_deref());
    let dir = database::locate(explicit)
        .map_err(|e| Error::Invalid(format!("scenario {}: {e}", sc.path.display())))?;
    let db = Database::load(&dir)?;
    boundaries_in(req, &sc, &db)
}

/// As [`boundaries`], with the scenario and database given.
pub fn boundaries_in(
    req: &BoundariesRequest,
    sc: &Scenario,
    db: &Database,
) -> Result<BoundariesOutput> {
    let file = &sc.path;
    let Some(sweep) = &sc.sweep else {
        return Err(Error::Invalid(format!(
            "{}: not a sweep: boundaries are predicted over a map's two grid axes ([sweep])",
            file.display()
        )));
    };
    if req.along == req.over {
        return Err(Error::Invalid(format!(
            "--along and --over are both {}: give the map's two keys",
            req.along
        )));
    }
    let substeps = req.substeps.unwrap_or(BOUNDARY_SUBSTEPS);
    if !(1..=crate::explore::periodic::MAX_SUBSTEPS).contains(&substeps) {
        return Err(Error::Invalid(format!(
            "--substeps {substeps}: must be 1 to {}",
            crate::explore::periodic::MAX_SUBSTEPS
        )));
    }
    let p = plan(file, sweep, sc.runs.clone())?;
    let along = grid_of(&p.axes, &req.along, "--along", file)?;
    let over = grid_of(&p.axes, &req.over, "--over", file)?;
    if along.len() < 2 {
        return Err(Error::Invalid(format!(
            "--along {}: a single value: nothing to continue over",
            req.along
        )));
    }
    let (lo, hi) = along
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &x| {
            (a.min(x), b.max(x))
        });
    let step = crate::plot::style::min_spacing(&along);
    let c = ContinueRequest {
        key: req.along.clone(),
        from: lo,
        to: hi,
        step,
    };
    // As `spinx equilibria --continue` checks its range: a launch key, too many points, a
    // range outside the control tables.
    let mut warnings = crate::explore::equilibria::check_continuation(&c, &p.cases[0], db)
        .map_err(|e| Error::Invalid(format!("--along {}: {e}", req.along)))?;
    // The other numeric grid axes: each combination of their values is a map of its own.
    let mut others: Vec<(String, Vec<f64>)> = Vec::new();
    for a in &p.axes {
        if a.key() == req.along || a.key() == req.over {
            continue;
        }
        match a {
            Axis::Grid { values, .. } => {
                let nums: Option<Vec<f64>> = values
                    .iter()
                    .map(|v| match v {
                        AxisValue::Num(x) => Some(*x),
                        _ => None,
                    })
                    .collect();
                let Some(nums) = nums else {
                    return Err(Error::Invalid(format!(
                        "{}: the grid axis {} has named values: boundaries over it are not \
                         predicted (make one scenario per value)",
                        file.display(),
                        a.key()
                    )));
                };
                others.push((a.key().to_owned(), nums));
            }
            _ => warnings.push(format!(
                "{}: {} is sampled per run; the boundaries are those of the scenario's own \
                 value, and the periodic orbits are started from its launch",
                file.display(),
                a.key()
            )),
        }
    }
    // Every (case, other values, over value) to continue at.
    let mut points: Vec<(usize, Vec<f64>, f64)> = Vec::new();
    for case in 0..p.cases.len() {
        let mut combos: Vec<Vec<f64>> = vec![Vec::new()];
        for (_, vals) in &others {
            combos = combos
                .into_iter()
                .flat_map(|c| {
                    vals.iter().map(move |v| {
                        let mut c = c.clone();
                        c.push(*v);
                        c
                    })
                })
                .collect();
        }
        for combo in combos {
            points.extend(over.iter().map(|&o| (case, combo.clone(), o)));
        }
    }
    let rules = AttractorRules {
        substeps,
        ..AttractorRules::default()
    };
    let progress =
        crate::explore::stream::Progress::counting(req.progress, points.len(), "continuations");
    let results = points
        .par_iter()
        .map(|(case, combo, o)| {
            let mut spec: RunSpec = p.cases[*case].clone();
            for ((k, _), v) in others.iter().zip(combo) {
                apply(&mut spec, k, &AxisValue::Num(*v)).map_err(Error::Invalid)?;
            }
            apply(&mut spec, &req.over, &AxisValue::Num(*o)).map_err(Error::Invalid)?;
            let mut notes = Vec::new();
            let steady = branches(db, &spec, &c, ProgressStyle::Hidden)?;
            let cycles = cycle_branches(
                db,
                &spec,
                &c,
                &[],
                &rules,
                &mut notes,
                ProgressStyle::Hidden,
            )?;
            progress.inc(1);
            let th = spec.thresholds;
            let tracks: Vec<(&'static str, Track)> = steady
                .iter()
                .map(|b| ("steady", steady_track(b, &th)))
                .chain(cycles.iter().map(|b| ("cycle", cycle_track(b))))
                .collect();
            let name = p.cases[*case].name.clone();
            let mut bs = Vec::new();
            let mut ss = Vec::new();
            for (object, t) in &tracks {
                let (b, s) = bounds_of(t);
                bs.extend(
                    b.into_iter()
                        .map(|(along, special, mode, returns, alpha)| Boundary {
                            case: name.clone(),
                            others: combo.clone(),
                            over: *o,
                            along,
                            object,
                            special,
                            mode,
                            returns,
                            alpha_deg: alpha,
                        }),
                );
                ss.extend(s.into_iter().map(|(from, to, mode, returns)| Stretch {
                    case: name.clone(),
                    others: combo.clone(),
                    over: *o,
                    object,
                    mode,
                    returns,
                    from,
                    to,
                }));
            }
            Ok((bs, ss, notes))
        })
        .collect::<Result<Vec<_>>>()?;
    progress.finish();
    let mut out = BoundariesOutput {
        along: req.along.clone(),
        over: req.over.clone(),
        others: others.iter().map(|(k, _)| k.clone()).collect(),
        boundaries: Vec::new(),
        stretches: Vec::new(),
        continuations: points.len(),
        warnings,
        files: Vec::new(),
    };
    let mut quiet = 0;
    for (b, s, notes) in results {
        out.boundaries.extend(b);
        out.stretches.extend(s);
        // "reaches no periodic orbit" is the common case (a steady end): counted, not listed.
        quiet += notes
            .iter()
            .filter(|n| n.contains("reaches no periodic orbit"))
            .count();
        out.warnings.extend(
            notes
                .into_iter()
                .filter(|n| !n.contains("reaches no periodic orbit")),
        );
    }
    if quiet > 0 {
        out.warnings.push(format!(
            "at {quiet} range end(s) the run from the scenario's launch reaches no periodic \
             orbit: no cycle branch starts there"
        ));
    }
    crate::output::create_dir(&req.out)?;
    let head = |tail: &[&str]| -> Vec<String> {
        ["case"]
            .iter()
            .map(|s| s.to_string())
            .chain(out.others.iter().cloned())
            .chain([out.over.clone()])
            .chain(tail.iter().map(|s| s.to_string()))
            .collect()
    };
    let num = |x: f64| (x + 0.0).to_string();
    let lead = |case: &str, others: &[f64], over: f64| -> Vec<String> {
        std::iter::once(case.to_owned())
            .chain(others.iter().map(|v| num(*v)))
            .chain([num(over)])
            .collect()
    };
    let p1 = req.out.join("boundaries.csv");
    let along_col = out.along.clone();
    write_table(
        &p1,
        head(&[
            &along_col,
            "object",
            "special",
            "mode",
            "returns",
            "alpha_deg",
        ]),
        out.boundaries.iter().map(|b| {
            let mut r = lead(&b.case, &b.others, b.over);
            r.extend([
                num(b.along),
                b.object.to_owned(),
                b.special.to_owned(),
                b.mode.name().to_owned(),
                b.returns.to_string(),
                num(b.alpha_deg),
            ]);
            r
        }),
    )?;
    let p2 = req.out.join("stable.csv");
    write_table(
        &p2,
        head(&["object", "mode", "returns", "from", "to"]),
        out.stretches.iter().map(|s| {
            let mut r = lead(&s.case, &s.others, s.over);
            r.extend([
                s.object.to_owned(),
                s.mode.name().to_owned(),
                s.returns.to_string(),
                num(s.from.min(s.to)),
                num(s.from.max(s.to)),
            ]);
            r
        }),
    )?;
    out.files = vec![p1, p2];
    Ok(out)
}

fn write_table(
    path: &Path,
    header: Vec<String>,
    rows: impl Iterator<Item = Vec<String>>,
) -> Result<()> {
    crate::output::write_atomic(path, |w| {
        let mut c = csv::Writer::from_writer(w);
        c.write_record(&header)?;
        for r in rows {
            c.write_record(&r)?;
        }
        c.flush()?;
        Ok(())
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn track(points: &[(f64, bool, Option<&'static str>)]) -> Track {
        points
            .iter()
            .map(|&(l, s, sp)| (l, s, Mode::SteepNonoscillatory, 0, 20.0, sp))
            .collect()
    }

    /// A fold with a stable side bounds a mode; a Hopf point among unstable points does not;
    /// a stability change at a Hopf point does.
    #[test]
    fn only_special_points_with_a_stable_side_are_boundaries() {
        let t = track(&[
            (20.0, true, None),
            (15.0, true, None),
            (12.2, false, Some("fold")),
            (13.0, false, None),
            (14.0, false, Some("hopf")),
            (15.0, false, None),
        ]);
        let (b, s) = bounds_of(&t);
        assert_eq!(b.len(), 1);
        assert_eq!((b[0].0, b[0].1), (12.2, "fold"));
        assert_eq!(s, vec![(20.0, 12.2, Mode::SteepNonoscillatory, 0)]);
        let t = track(&[
            (0.0, true, None),
            (1.0, false, Some("hopf")),
            (2.0, false, None),
        ]);
        assert_eq!(bounds_of(&t).0.len(), 1);
    }
}

//! Adaptive refinement of mode boundaries (`[sweep.refine]`): run a coarse grid, and split a
//! cell into 2^d children only while its runs disagree, down to the grid the sweep states.
//!
//! ```toml
//! [[sweep.axis]]            # the finest grid: 29 rudder points, 1 deg apart
//! key = "controls.rudder"
//! start = 2.0
//! stop = 30.0
//! step = 1.0
//! [sweep.refine]
//! levels = 2                # the coarse grid is 2^2 = 4 times coarser on every refined axis
//! on = "mode"               # or a characteristic, e.g. "mean_alpha_deg", with `tolerance`;
//!                           # or "recovered" (a recovery sweep: refined where it changes)
//! axes = ["controls.rudder", "controls.aileron_with_spin"]   # default: every grid axis
//! ```
//!
//! Every run of a refined sweep is a run of the full fine grid, with that run's index and so
//! its random draws (seeds come from (seed, index, axis)): a point computed by the
//! refinement is the same row as in the full grid, and a resumed or sharded refinement gives
//! the same rows. The other grid axes and the cases are maps of their own, each refined
//! apart. A cell is its 2^d corner points; its runs are every Monte Carlo sample at every
//! corner, and they disagree when their modes differ (or, `on` a characteristic, when it
//! spans more than `tolerance`, or exists for some runs and not others). `results.csv`
//! gains `level`: the level that first needed the point (0 = the coarse grid).
//!
//! Batches are per level (`batches/l01-b000003.csv`), each level's runs in index order; a
//! level's list follows from the levels before it, so `--resume` rebuilds it. A shard owns a
//! contiguous run of coarse cells; shards share the points on their borders, and merging
//! keeps each once.

use std::collections::{BTreeSet, HashMap};

use crate::error::{Error, Result};
use crate::explore::plan::{Axis, Criterion, Plan, Refinement};
use crate::explore::results::{Summary, read_rows, write_results};
use crate::explore::stream::{Progress, SweepJob, Work, execute};
use crate::sim::spin::Mode;

/// A refinement as `sweep.json` records it.
pub fn meta(r: &Refinement, axes: &[Axis]) -> crate::explore::results::RefineMeta {
    crate::explore::results::RefineMeta {
        levels: r.levels,
        on: match &r.on {
            Criterion::Mode => "mode".to_owned(),
            Criterion::Characteristic { name, tolerance } => format!("{name} within {tolerance}"),
            Criterion::Recovered => "recovered".to_owned(),
        },
        axes: r.axes.iter().map(|&i| axes[i].key().to_owned()).collect(),
    }
}

/// How many coarse cells the refinement starts from (all maps together).
pub fn coarse_cells(plan: &Plan, r: &Refinement) -> usize {
    Lattice::new(plan, r).coarse_cells().len()
}

fn grid_len(a: &Axis) -> usize {
    a.points()
}

/// A cell: in map `outer`, at `level`, with its lowest corner at fine indices `base` (one per
/// refined axis) and sides of 2^(levels - level) fine steps.
#[derive(Debug, Clone, PartialEq, Eq, Hash, PartialOrd, Ord)]
struct Cell {
    outer: usize,
    level: u32,
    base: Vec<usize>,
}

/// The geometry of a refinement over a plan: maps (cases x other grid axes) and fine indices.
struct Lattice<'a> {
    plan: &'a Plan,
    r: &'a Refinement,
    /// The grid axes not refined (positions in `Plan::axes`).
    outer_axes: Vec<usize>,
    maps: usize,
}

impl<'a> Lattice<'a> {
    fn new(plan: &'a Plan, r: &'a Refinement) -> Self {
        let outer_axes: Vec<usize> = (0..plan.axes.len())
            .filter(|i| matches!(plan.axes[*i], Axis::Grid { .. }) && !r.axes.contains(i))
            .collect();
        let maps = plan.cases.len()
            * outer_axes
                .iter()
                .map(|&i| grid_len(&plan.axes[i]))
                .product::<usize>();
        Lattice {
            plan,
            r,
            outer_axes,
            maps,
        }
    }

    /// Side of a cell at `level`, in fine steps.
    fn side(&self, level: u32) -> usize {
        1 << (self.r.levels - level)
    }

    /// Every coarse cell, map by map, the refined axes' indices lexicographic.
    fn coarse_cells(&self) -> Vec<Cell> {
        let s = self.side(0);
        let counts: Vec<usize> = self
            .r
            .axes
            .iter()
            .map(|&i| (grid_len(&self.plan.axes[i]) - 1) / s)
            .collect();
        let per_map: usize = counts.iter().product();
        let mut out = Vec::with_capacity(self.maps * per_map);
        for outer in 0..self.maps {
            for k in 0..per_map {
                let mut rest = k;
                let mut base = vec![0; counts.len()];
                for d in (0..counts.len()).rev() {
                    base[d] = (rest % counts[d]) * s;
                    rest /= counts[d];
                }
                out.push(Cell {
                    outer,
                    level: 0,
                    base,
                });
            }
        }
        out
    }

    /// The corner points of a cell (map, fine indices).
    fn corners(&self, c: &Cell) -> Vec<(usize, Vec<usize>)> {
        let h = self.side(c.level);
        let d = c.base.len();
        (0..1usize << d)
            .map(|bits| {
                let p = (0..d)
                    .map(|k| c.base[k] + if bits >> k & 1 == 1 { h } else { 0 })
                    .collect();
                (c.outer, p)
            })
            .collect()
    }

    fn children(&self, c: &Cell) -> Vec<Cell> {
        let h = self.side(c.level + 1);
        let d = c.base.len();
        (0..1usize << d)
            .map(|bits| Cell {
                outer: c.outer,
                level: c.level + 1,
                base: (0..d)
                    .map(|k| c.base[k] + if bits >> k & 1 == 1 { h } else { 0 })
                    .collect(),
            })
            .collect()
    }

    /// The plan's run indices of every sample at a point.
    fn runs_at(&self, outer: usize, fine: &[usize]) -> impl Iterator<Item = usize> + use<> {
        // Decode the map into its case and the other grid axes' indices (last fastest).
        let mut grid = vec![0usize; self.plan.axes.len()];
        let mut rest = outer;
        for &i in self.outer_axes.iter().rev() {
            let n = grid_len(&self.plan.axes[i]);
            grid[i] = rest % n;
            rest /= n;
        }
        let case = rest;
        for (k, &i) in self.r.axes.iter().enumerate() {
            grid[i] = fine[k];
        }
        let first = self.plan.index_of(case, &grid, 0);
        first..first + self.plan.samples
    }
}

/// A run's outcome as the refinement compares it: its mode and the characteristic `on` uses.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Outcome {
    mode: Mode,
    value: Option<f64>,
}

fn disagree(on: &Criterion, outcomes: &[Outcome]) -> bool {
    match on {
        Criterion::Mode => outcomes.windows(2).any(|w| w[0].mode != w[1].mode),
        Criterion::Recovered => outcomes.windows(2).any(|w| w[0].value != w[1].value),
        Criterion::Characteristic { tolerance, .. } => {
            let vals: Vec<f64> = outcomes.iter().filter_map(|o| o.value).collect();
            if vals.len() != outcomes.len() {
                return !vals.is_empty();
            }
            let lo = vals.iter().copied().fold(f64::INFINITY, f64::min);
            let hi = vals.iter().copied().fold(f64::NEG_INFINITY, f64::max);
            hi - lo > *tolerance
        }
    }
}

/// Runs a refined sweep in `job.out` (its `sweep.json` already written) and assembles its
/// `results.csv`: every point of this job's cells, in index order.
pub fn run_refined(
    job: &SweepJob,
    r: &Refinement,
    header: &[String],
    notice: &mut dyn FnMut(&str),
) -> Result<Summary> {
    let plan = job.plan;
    let lattice = Lattice::new(plan, r);
    let mut cells = lattice.coarse_cells();
    if let Some(s) = job.shard {
        // A contiguous stretch of the coarse cells: shards share only their borders.
        let n = cells.len();
        let (lo, hi) = ((s.k - 1) * n / s.n, s.k * n / s.n);
        cells = cells[lo..hi].to_vec();
    }
    let col = |name: &str| header.iter().position(|h| h == name);
    let (mode_col, value_col) = (
        col("mode").expect("the header has mode"),
        match &r.on {
            Criterion::Characteristic { name, .. } => col(name),
            Criterion::Recovered => col("recovered"),
            Criterion::Mode => None,
        },
    );
    let mut known: HashMap<usize, Outcome> = HashMap::new();
    let mut rows: Vec<(usize, csv::StringRecord)> = Vec::new();
    let mut hdr: Option<csv::StringRecord> = None;
    for level in 0..=r.levels {
        // The points this level needs and the runs not yet done.
        let needed: BTreeSet<usize> = cells
            .iter()
            .flat_map(|c| lattice.corners(c))
            .flat_map(|(o, p)| lattice.runs_at(o, &p))
            .filter(|i| !known.contains_key(i))
            .collect();
        let needed: Vec<usize> = needed.into_iter().collect();
        let total = known.len() + needed.len();
        if total as u64 > plan.max_runs {
            return Err(Error::Invalid(format!(
                "{}: level {level} of the refinement would bring the sweep to {total} runs, more \
                 than the limit of {}: raise it with --max-runs or [sweep] max_runs (the levels \
                 done are kept; --resume goes on from them)",
                job.out.display(),
                plan.max_runs
            )));
        }
        let batches: Vec<Work> = needed
            .chunks(plan.batch)
            .enumerate()
            .map(|(b, runs)| Work {
                path: job
                    .out
                    .join("batches")
                    .join(format!("l{level:02}-b{b:06}.csv")),
                runs: runs.to_vec(),
                level,
            })
            .collect();
        let mut todo = Vec::new();
        for w in batches.iter() {
            if w.path.is_file() {
                match read_rows(&w.path, &w.runs, header) {
                    Ok(_) => continue,
                    Err(e) => notice(&format!("{e}; running it again")),
                }
            }
            todo.push(Work {
                path: w.path.clone(),
                runs: w.runs.clone(),
                level,
            });
        }
        let progress = Progress::new(job.progress, todo.iter().map(|w| w.runs.len()).sum());
        progress.line(&format!(
            "level {level}: {} cells, {} new runs ({} already done)",
            cells.len(),
            needed.len(),
            needed.len() - todo.iter().map(|w| w.runs.len()).sum::<usize>()
        ));
        execute(job, &todo, header, &progress)?;
        progress.finish();
        for w in &batches {
            let (h, recs) = read_rows(&w.path, &w.runs, header)?;
            for (i, rec) in w.runs.iter().zip(recs) {
                let mode = Mode::parse(&rec[mode_col]).ok_or_else(|| {
                    Error::input(&w.path, None, Some("mode"), "unknown mode".to_string())
                })?;
                let value = value_col.and_then(|c| match (&r.on, &rec[c]) {
                    // Recovered or not (or never given the input) as a number to compare.
                    (Criterion::Recovered, "true") => Some(1.0),
                    (Criterion::Recovered, "false") => Some(0.0),
                    (_, cell) => cell.parse::<f64>().ok(),
                });
                known.insert(*i, Outcome { mode, value });
                rows.push((*i, rec));
            }
            hdr.get_or_insert(h);
        }
        if level == r.levels {
            break;
        }
        // Split the cells whose runs disagree.
        let mut next = Vec::new();
        for c in &cells {
            let outcomes: Vec<Outcome> = lattice
                .corners(c)
                .iter()
                .flat_map(|(o, p)| lattice.runs_at(*o, p))
                .map(|i| known[&i])
                .collect();
            if disagree(&r.on, &outcomes) {
                next.extend(lattice.children(c));
            }
        }
        cells = next;
    }
    rows.sort_by_key(|(i, _)| *i);
    let rows: Vec<csv::StringRecord> = rows.into_iter().map(|(_, r)| r).collect();
    let header = hdr.unwrap_or_else(|| csv::StringRecord::from(header.to_vec()));
    write_results(job.out, &header, &rows)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn disagreement_by_mode_and_by_characteristic() {
        let o = |mode, value| Outcome { mode, value };
        let same = [
            o(Mode::Oscillatory, Some(40.0)),
            o(Mode::Oscillatory, Some(41.0)),
        ];
        assert!(!disagree(&Criterion::Mode, &same));
        let mixed = [o(Mode::Oscillatory, Some(40.0)), o(Mode::None, Some(5.0))];
        assert!(disagree(&Criterion::Mode, &mixed));
        let on = |t| Criterion::Characteristic {
            name: "mean_alpha_deg",
            tolerance: t,
        };
        assert!(!disagree(&on(2.0), &same));
        assert!(disagree(&on(0.5), &same));
        // A divergent run (no value) beside one with a value disagrees.
        assert!(disagree(
            &on(100.0),
            &[o(Mode::Divergent, None), o(Mode::Oscillatory, Some(40.0))]
        ));
    }
}

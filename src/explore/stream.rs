//! A sweep's execution as a stream: the runs of many batch files in flight at once, on the
//! CPU (every thread takes runs from one queue into its SIMD lanes, `sim::ensemble`) or the
//! GPU (whole batches grouped up to the lanes), each batch file written when its last run
//! ends. The batch stays the unit of files, resume and
//! shards; it no longer bounds the parallelism.

use std::path::{Path, PathBuf};

use rayon::prelude::*;

use crate::error::{Error, Result};
use crate::explore::execution::{Backend, Simulator};
use crate::explore::plan::Plan;
use crate::explore::results::{Shard, row, write_rows};
use crate::model::database::Database;
use crate::sim::run::RunSpec;

/// How to run a sweep.
pub struct SweepJob<'a> {
    pub plan: &'a Plan,
    pub db: &'a Database,
    pub backend: &'a Backend,
    pub steps_per_dispatch: u32,
    pub out: &'a Path,
    pub scenario_path: &'a Path,
    pub scenario_text: &'a str,
    pub shard: Option<Shard>,
    pub resume: bool,
    /// Refuse (stop the sweep) where a run has no start, instead of recording it.
    pub strict: bool,
    /// How to show progress.
    pub progress: ProgressStyle,
    /// Runs handed to the GPU at once (default [`DEFAULT_GPU_LANES`]).
    pub gpu_lanes: Option<usize>,
    /// `fnv1a` of the `--effects` overlay, if one was given (recorded in `sweep.json`).
    pub effects_hash: Option<String>,
    /// `--stop`, if it overrode the scenario's `[run] stop` (recorded in `sweep.json`).
    pub stop: Option<crate::sim::settle::Stop>,
    /// Where the GPU's costs go, if someone counts them (`spinx bench --sweep`).
    pub gpu_stats: Option<&'a std::sync::Mutex<crate::gpu::StreamStats>>,
}

/// One batch file to write: the runs (indices into the plan) it holds, in order, and the
/// refinement level that asked for them.
pub struct Work {
    pub path: PathBuf,
    pub runs: Vec<usize>,
    pub level: u32,
}

/// Simulates the runs of `work` on the job's backend and writes each batch file.
pub fn execute(
    job: &SweepJob,
    work: &[Work],
    header: &[String],
    progress: &Progress,
) -> Result<()> {
    match job.backend {
        Backend::Cpu => stream_cpu(job, work, header, progress),
        Backend::Gpu(_) => {
            let lanes = job.gpu_lanes.unwrap_or(DEFAULT_GPU_LANES).max(1);
            let mut simulator = Simulator::new(job.backend, job.db).with_lanes(lanes);
            // Whole batches, grouped up to a few times the lanes: the device's queue refills
            // a lane as its run ends, so a call's length is that of its longest lane, not of
            // its slowest batch.
            let per_call = lanes.saturating_mul(GPU_RUNS_PER_LANE);
            let mut i = 0;
            while i < work.len() {
                let start = i;
                let mut runs = Vec::new();
                while i < work.len() && (i == start || runs.len() + work[i].runs.len() <= per_call)
                {
                    runs.extend(work[i].runs.iter().map(|&r| job.plan.run(r)));
                    i += 1;
                }
                // Steady starts are solved on the CPU, each on its own thread; the device
                // gets their states.
                let no_start: Vec<Option<String>> = runs
                    .par_iter_mut()
                    .map(|r| crate::steady::start::resolve_start(job.db, &mut r.spec).err())
                    .collect();
                if job.strict
                    && let Some(why) = no_start.iter().flatten().next()
                {
                    return Err(Error::Invalid(format!("{why} (refused under --strict)")));
                }
                let specs: Vec<RunSpec> = runs.iter().map(|r| r.spec.clone()).collect();
                // No fallback to the CPU here: the rows already written are f32, and one
                // sweep never mixes precisions.
                let mut results = simulator
                    .simulate_watched(&specs, job.steps_per_dispatch, &mut |k| progress.inc(k))
                    .map_err(|e| {
                        Error::Invalid(format!(
                            "{}: {e}; the finished batches are kept: go on with --resume once \
                             the GPU works, or run the sweep with --backend cpu into another \
                             --out",
                            work[start].path.display()
                        ))
                    })?;
                for (r, why) in results.iter_mut().zip(&no_start) {
                    if let Some(why) = why {
                        r.divergence = Some(format!("no start: {why}"));
                    }
                }
                let mut at = 0;
                for w in &work[start..i] {
                    let n = w.runs.len();
                    let rows = runs[at..at + n]
                        .par_iter()
                        .zip(&results[at..at + n])
                        .map(|(r, x)| {
                            let model = match job.plan.attractor {
                                true => Some(r.spec.aero_model(job.db)?),
                                false => None,
                            };
                            Ok(full_row(job.plan, r, x, w.level, model.as_ref()))
                        })
                        .collect::<Result<Vec<_>>>()?;
                    write_rows(&w.path, header, &rows)?;
                    at += n;
                }
            }
            if let Some(stats) = job.gpu_stats {
                stats
                    .lock()
                    .expect("no thread panics holding it")
                    .add(&simulator.stats);
            }
            Ok(())
        }
    }
}

/// Runs handed to the device per call, per lane in flight: the queue refills each lane this
/// many times on average, so the tail (lanes idle while the last runs finish) is a small
/// part of a call. Measured on the settled uncertainty Monte Carlo (settled runs end between
/// 10 and 60 s): lane occupancy 0.95 at 16 runs per lane, 0.85 at 8, 0.72 at 4, 0.39 at 1.
pub const GPU_RUNS_PER_LANE: usize = 16;

/// A run's row, with its attractor cells where `model` is given (`[sweep] attractor`), and its
/// recovery cells where the plan has a schedule.
fn full_row(
    plan: &crate::explore::plan::Plan,
    run: &crate::explore::plan::SweepRun,
    result: &crate::sim::run::RunResult,
    level: u32,
    model: Option<&crate::model::aero::AeroModel>,
) -> Vec<String> {
    let mut r = row(run, result, level);
    if let Some(model) = model {
        r.extend(crate::explore::periodic::attractor_cells(
            model, &run.spec, result,
        ));
    }
    if plan.recovery {
        use crate::sim::recovery::{Cell, RecoveryOutcome};
        let cells = match run.spec.schedule.entries.first() {
            Some(e) => {
                RecoveryOutcome::cells(result.recovery.as_ref(), &e.describe(), run.spec.scale)
            }
            None => std::array::from_fn(|_| Cell::Empty),
        };
        r.extend(cells.iter().map(Cell::text));
    }
    r
}

/// Runs in flight on the GPU unless `--gpu-lanes` says otherwise (the kernel further splits a
/// call at the adapter's buffer limits).
pub const DEFAULT_GPU_LANES: usize = crate::gpu::DEFAULT_LANES;

/// A batch whose runs are under way: the rows of those finished, and how many are still out.
struct PendingBatch {
    rows: Vec<Option<Vec<String>>>,
    left: usize,
}

/// The CPU path as a stream: every run of the batches is taken, in order, by whichever lane
/// of whichever thread is free (`sim::ensemble::run_jobs`), so no lane waits for a batch's
/// slowest run; a batch's file is written when its last run ends.
fn stream_cpu(job: &SweepJob, work: &[Work], header: &[String], progress: &Progress) -> Result<()> {
    use std::collections::HashMap;
    use std::sync::Mutex;
    // The batches begun and not yet written.
    let pending: Mutex<HashMap<usize, PendingBatch>> = Mutex::new(HashMap::new());
    // Every run of every batch, in order; a job's id is its place in this list.
    let places: Vec<(usize, usize)> = work
        .iter()
        .enumerate()
        .flat_map(|(w, item)| (0..item.runs.len()).map(move |j| (w, j)))
        .collect();
    // Why a run had no start (an equilibrium start without a steady spin, a periodic start
    // without an orbit), by job id.
    let no_start: Mutex<HashMap<usize, String>> = Mutex::new(HashMap::new());
    let jobs = places.iter().enumerate().map(|(id, &(w, j))| {
        let mut run = job.plan.run(work[w].runs[j]);
        if let Err(why) = crate::steady::start::resolve_start(job.db, &mut run.spec) {
            if job.strict {
                return Err(Error::Invalid(format!("{why} (refused under --strict)")));
            }
            // The run is recorded without a start (mode no_start) and the sweep goes on.
            no_start
                .lock()
                .expect("no thread panics holding it")
                .insert(id, why);
        }
        Ok(crate::sim::ensemble::Job {
            id,
            model: run.spec.aero_model(job.db)?,
            spec: run.spec,
        })
    });
    // Each run goes to a free lane (the SIMD kernel) or thread (scalar) as it comes.
    let done_with = |ran: &crate::sim::ensemble::Job,
                     result: crate::sim::run::RunResult,
                     files: &std::sync::mpsc::Sender<(usize, Vec<Vec<String>>)>|
     -> Result<()> {
        let (w, j) = places[ran.id];
        let item = &work[w];
        let n = item.runs.len();
        let mut run = job.plan.run(item.runs[j]);
        // The row shows the start as the run used it (an equilibrium start solved).
        run.spec = ran.spec.clone();
        let mut result = result;
        if let Some(why) = no_start
            .lock()
            .expect("no thread panics holding it")
            .remove(&ran.id)
        {
            result.divergence = Some(format!("no start: {why}"));
        }
        let r = full_row(
            job.plan,
            &run,
            &result,
            item.level,
            job.plan.attractor.then_some(&ran.model),
        );
        let complete = {
            let mut p = pending.lock().expect("no thread panics holding it");
            let batch = p.entry(w).or_insert_with(|| PendingBatch {
                rows: vec![None; n],
                left: n,
            });
            batch.rows[j] = Some(r);
            batch.left -= 1;
            if batch.left == 0 {
                p.remove(&w).map(|batch| batch.rows)
            } else {
                None
            }
        };
        if let Some(rows) = complete {
            let rows: Vec<Vec<String>> = rows.into_iter().flatten().collect();
            // A writer stopped on an error stops the workers; its error is the one reported.
            if files.send((w, rows)).is_err() {
                return Err(Error::Invalid("the batch writer stopped".into()));
            }
        }
        progress.inc(1);
        Ok(())
    };
    // Batch files are written (and synced) by a thread of their own, so a lane's worker never
    // waits on the disk: at batch 32, 128 files for 4096 runs.
    let (files, written) = std::sync::mpsc::channel::<(usize, Vec<Vec<String>>)>();
    std::thread::scope(|scope| {
        // On an error the receiver is dropped, so the next send fails and the workers stop.
        let writer = scope.spawn(move || -> Result<()> {
            for (w, rows) in written {
                write_rows(&work[w].path, header, &rows)?;
            }
            Ok(())
        });
        let done = |ran: &crate::sim::ensemble::Job, result| done_with(ran, result, &files);
        let ran = crate::sim::ensemble::run_jobs(
            crate::sim::ensemble::kernel(),
            rayon::current_num_threads(),
            job.db,
            jobs,
            &done,
        );
        // The writer ends once every sender is gone.
        drop(files);
        let wrote = writer.join().expect("the batch writer does not panic");
        wrote.and(ran)
    })
}

/// Progress of a sweep: a bar on a terminal, else a plain line every 10 s (and none at all
/// when nobody asked).
pub struct Progress {
    bar: Option<indicatif::ProgressBar>,
    lines: bool,
    total: usize,
    done: std::sync::atomic::AtomicUsize,
    start: std::time::Instant,
    last_line: std::sync::Mutex<std::time::Instant>,
    /// What is counted ("runs").
    unit: &'static str,
}

/// How a sweep shows its progress.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum ProgressStyle {
    /// Nothing (a library caller, the tests).
    #[default]
    Hidden,
    /// A bar (stderr is a terminal).
    Bar,
    /// A plain line on stderr every 10 s (a log file, a batch job).
    Lines,
}

impl Progress {
    pub fn new(style: ProgressStyle, total: usize) -> Self {
        Self::counting(style, total, "runs")
    }

    /// Progress over `total` things called `unit` (plural).
    pub fn counting(style: ProgressStyle, total: usize, unit: &'static str) -> Self {
        let bar = (style == ProgressStyle::Bar).then(|| {
            let bar = indicatif::ProgressBar::new(total as u64);
            bar.set_style(
                indicatif::ProgressStyle::with_template(&format!(
                    "{{bar:40}} {{pos}}/{{len}} {unit}  {{per_sec}}  eta {{eta}}  {{msg}}"
                ))
                .expect("static template"),
            );
            bar
        });
        let now = std::time::Instant::now();
        Progress {
            bar,
            lines: style == ProgressStyle::Lines,
            total,
            done: Default::default(),
            start: now,
            last_line: std::sync::Mutex::new(now),
            unit,
        }
    }

    pub fn line(&self, text: &str) {
        match &self.bar {
            Some(b) => b.println(text),
            None if self.lines => eprintln!("{text}"),
            None => {}
        }
    }

    pub(crate) fn inc(&self, n: usize) {
        let done = self.done.fetch_add(n, std::sync::atomic::Ordering::Relaxed) + n;
        if let Some(b) = &self.bar {
            b.inc(n as u64);
        } else if self.lines {
            let mut last = self.last_line.lock().expect("no thread panics holding it");
            if last.elapsed().as_secs_f64() >= 10.0 || done == self.total {
                *last = std::time::Instant::now();
                let s = self.start.elapsed().as_secs_f64();
                eprintln!(
                    "{done}/{} {}, {:.0} s, {:.1} {}/s",
                    self.total,
                    self.unit,
                    s,
                    done as f64 / s.max(1e-9),
                    self.unit
                );
            }
        }
    }

    pub fn finish(&self) {
        if let Some(b) = &self.bar {
            b.finish_and_clear();
        }
    }
}

/// Progress of work without a count of runs (a continuation): a line when asked, and one
/// every 10 s while it evaluates its model, as [`Progress`] does for a sweep.
pub struct Heartbeat {
    style: ProgressStyle,
    what: String,
    start: std::time::Instant,
    last: std::sync::Mutex<std::time::Instant>,
    calls: std::sync::atomic::AtomicUsize,
}

impl Heartbeat {
    pub fn new(style: ProgressStyle, what: String) -> Self {
        let now = std::time::Instant::now();
        Heartbeat {
            style,
            what,
            start: now,
            last: std::sync::Mutex::new(now),
            calls: Default::default(),
        }
    }

    pub fn line(&self, text: &str) {
        if self.style != ProgressStyle::Hidden {
            eprintln!("{text}");
        }
    }

    pub fn tick(&self, key: &str, lambda: f64) {
        let n = self
            .calls
            .fetch_add(1, std::sync::atomic::Ordering::Relaxed)
            + 1;
        if self.style == ProgressStyle::Hidden {
            return;
        }
        let mut last = self.last.lock().unwrap_or_else(|e| e.into_inner());
        if last.elapsed().as_secs_f64() >= 10.0 {
            *last = std::time::Instant::now();
            eprintln!(
                "{}: at {key} = {lambda:.4}, {n} model evaluations, {:.0} s",
                self.what,
                self.start.elapsed().as_secs_f64()
            );
        }
    }
}

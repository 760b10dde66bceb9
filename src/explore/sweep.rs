//! Running a sweep: the batches this job owns (a shard, or all) that are not finished yet,
//! each simulated on the backend and written as its batch file, then the directory's
//! `results.csv` and `summary.json`; and merging the directories of a sweep's shards.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use crate::error::{Error, Result};
use crate::explore::execution::{Backend, Simulator};
use crate::explore::plan::Plan;
use crate::explore::results::{
    Shard, Summary, SweepMeta, assemble, check_batch, finished_batches, header, read_meta,
    remove_leftovers, row, write_batch, write_meta,
};
use crate::hash::fnv1a;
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
    /// How to show progress.
    pub progress: ProgressStyle,
    /// Runs handed to the GPU at once (default [`DEFAULT_GPU_LANES`]).
    pub gpu_lanes: Option<usize>,
    /// `fnv1a` of the `--effects` overlay, if one was given (recorded in `sweep.json`).
    pub effects_hash: Option<String>,
    /// `--stop`, if it overrode the scenario's `[run] stop` (recorded in `sweep.json`).
    pub stop: Option<crate::sim::settle::Stop>,
}

/// Runs the batches this job owns that are not finished yet, then assembles `results.csv`
/// and `summary.json` from this directory's batches.
pub fn run_sweep(job: &SweepJob, notice: &mut dyn FnMut(&str)) -> Result<Summary> {
    let plan = job.plan;
    let meta = SweepMeta {
        scenario: job.scenario_path.display().to_string(),
        scenario_hash: fnv1a(job.scenario_text),
        runs: plan.len(),
        batch: plan.batch,
        batches: plan.batches(),
        shard: job.shard.map(|s| format!("{}/{}", s.k, s.n)),
        effects_hash: job.effects_hash.clone(),
        database_hash: Some(job.db.fingerprint()),
        spinx_version: Some(env!("CARGO_PKG_VERSION").to_owned()),
        backend: Some(job.backend.name().to_owned()),
        adapter: job.backend.adapter(),
        precision: Some(job.backend.precision().to_owned()),
        stop: job.stop.map(|s| s.name().to_owned()),
    };
    match read_meta(job.out)? {
        Some(old) if !job.resume => {
            return Err(Error::Invalid(format!(
                "{} already holds a sweep ({}): pass --resume to continue it, or another --out",
                job.out.display(),
                old.scenario
            )));
        }
        Some(old) => {
            // One sweep never mixes inputs, backends or precisions.
            let diff = old.differences(&meta, true);
            if !diff.is_empty() {
                return Err(Error::Invalid(format!(
                    "{} holds a different sweep, so it cannot be resumed with this one ({}): \
                     resume it as it was begun, or start this one in another --out",
                    job.out.display(),
                    diff.join("; ")
                )));
            }
        }
        None => {}
    }
    std::fs::create_dir_all(job.out.join("batches"))
        .map_err(|e| Error::io(job.out.join("batches"), e))?;
    write_meta(job.out, &meta)?;
    let header = header(plan);
    let owned: Vec<usize> = (0..plan.batches())
        .filter(|b| job.shard.is_none_or(|s| s.owns(*b)))
        .collect();
    let mut done = finished_batches(job.out, plan.batches());
    // A batch file that lost rows (or is otherwise damaged) is done again.
    for &b in &owned {
        if done[b]
            && let Err(e) = check_batch(job.out, b, &meta, &header)
        {
            notice(&format!("{e}; running batch {b} again"));
            done[b] = false;
        }
    }
    // Temporary files of an interrupted run.
    remove_leftovers(job.out);
    let todo: Vec<usize> = owned.iter().copied().filter(|b| !done[*b]).collect();
    let todo_runs: usize = todo.iter().map(|&b| plan.batch_runs_len(b)).sum();
    let progress = Progress::new(job.progress, todo_runs);
    if owned.len() > todo.len() {
        progress.line(&format!(
            "resuming: {} of {} batches already done",
            owned.len() - todo.len(),
            owned.len()
        ));
    }
    let failed = |b: usize, e: Error| {
        Error::Invalid(format!(
            "batch {b} of {}: {e}; the finished batches are kept: go on with --resume once the \
             GPU works, or run the sweep with --backend cpu into another --out",
            plan.batches()
        ))
    };
    match job.backend {
        Backend::Cpu => stream_cpu(job, &todo, &header, &progress)?,
        Backend::Gpu(_) => {
            // As many runs in flight as the lanes allow: whole batches, grouped.
            let mut simulator = Simulator::new(job.backend, job.db);
            let lanes = job.gpu_lanes.unwrap_or(DEFAULT_GPU_LANES).max(1);
            let mut group: Vec<usize> = Vec::new();
            let mut i = 0;
            while i < todo.len() {
                group.clear();
                let mut runs = Vec::new();
                while i < todo.len() && (group.is_empty() || runs.len() + plan.batch <= lanes) {
                    group.push(todo[i]);
                    runs.extend(plan.batch_runs(todo[i]));
                    i += 1;
                }
                let specs: Vec<RunSpec> = runs.iter().map(|r| r.spec.clone()).collect();
                // No fallback to the CPU here: the rows already written are f32, and one
                // sweep never mixes precisions.
                let results = simulator
                    .simulate_without_fallback(&specs, job.steps_per_dispatch)
                    .map_err(|e| failed(group[0], e))?;
                let mut at = 0;
                for &b in &group {
                    let n = plan.batch_runs_len(b);
                    let rows: Vec<Vec<String>> = runs[at..at + n]
                        .iter()
                        .zip(&results[at..at + n])
                        .map(|(r, x)| row(r, x))
                        .collect();
                    write_batch(job.out, b, &header, &rows)?;
                    at += n;
                }
                progress.inc(runs.len());
            }
        }
    }
    progress.finish();
    let parts: Vec<(PathBuf, usize)> = owned.iter().map(|&b| (job.out.to_path_buf(), b)).collect();
    assemble(&parts, job.out, &meta, &header)
}

/// Runs in flight on the GPU unless `--gpu-lanes` says otherwise: 65,536, what a
/// data-centre GPU needs resident to be busy (the kernel further splits a call at the
/// adapter's buffer limits).
pub const DEFAULT_GPU_LANES: usize = 65_536;

/// A batch whose runs are under way: the rows of those finished, and how many are still out.
struct PendingBatch {
    rows: Vec<Option<Vec<String>>>,
    left: usize,
}

/// The CPU path as a stream: every run of the batches `todo` is taken by whichever thread is
/// free (rayon's bridge pulls them in order), so no thread waits for a batch's slowest run;
/// a batch's file is written when its last run ends.
fn stream_cpu(
    job: &SweepJob,
    todo: &[usize],
    header: &[String],
    progress: &Progress,
) -> Result<()> {
    use rayon::prelude::*;
    use std::collections::HashMap;
    use std::sync::Mutex;
    let plan = job.plan;
    // The batches begun and not yet written.
    let pending: Mutex<HashMap<usize, PendingBatch>> = Mutex::new(HashMap::new());
    let runs = todo.iter().flat_map(|&b| {
        let n = plan.batch_runs_len(b);
        (0..n).map(move |j| (b, j, n))
    });
    runs.par_bridge().try_for_each(|(b, j, n)| -> Result<()> {
        let run = plan.run(b * plan.batch + j);
        let model = run.spec.aero_model(job.db)?;
        let result = crate::sim::run::simulate(&model, &run.spec, 0);
        let r = row(&run, &result);
        let complete = {
            let mut p = pending.lock().expect("no thread panics holding it");
            let batch = p.entry(b).or_insert_with(|| PendingBatch {
                rows: vec![None; n],
                left: n,
            });
            batch.rows[j] = Some(r);
            batch.left -= 1;
            if batch.left == 0 {
                p.remove(&b).map(|batch| batch.rows)
            } else {
                None
            }
        };
        if let Some(rows) = complete {
            let rows: Vec<Vec<String>> = rows.into_iter().flatten().collect();
            write_batch(job.out, b, header, &rows)?;
        }
        progress.inc(1);
        Ok(())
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
    fn new(style: ProgressStyle, total: usize) -> Self {
        let bar = (style == ProgressStyle::Bar).then(|| {
            let bar = indicatif::ProgressBar::new(total as u64);
            bar.set_style(
                indicatif::ProgressStyle::with_template(
                    "{bar:40} {pos}/{len} runs  {per_sec}  eta {eta}  {msg}",
                )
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
        }
    }

    fn line(&self, text: &str) {
        match &self.bar {
            Some(b) => b.println(text),
            None if self.lines => eprintln!("{text}"),
            None => {}
        }
    }

    fn inc(&self, n: usize) {
        let done = self.done.fetch_add(n, std::sync::atomic::Ordering::Relaxed) + n;
        if let Some(b) = &self.bar {
            b.inc(n as u64);
        } else if self.lines {
            let mut last = self.last_line.lock().expect("no thread panics holding it");
            if last.elapsed().as_secs_f64() >= 10.0 || done == self.total {
                *last = std::time::Instant::now();
                let s = self.start.elapsed().as_secs_f64();
                eprintln!(
                    "{done}/{} runs, {:.0} s, {:.1} runs/s",
                    self.total,
                    s,
                    done as f64 / s.max(1e-9)
                );
            }
        }
    }

    fn finish(&self) {
        if let Some(b) = &self.bar {
            b.finish_and_clear();
        }
    }
}

/// Merges shard directories into `out`: every batch of the sweep must be present once.
pub fn merge(dirs: &[PathBuf], out: &Path) -> Result<Summary> {
    // Writing into one of the inputs would overwrite its sweep.json (and its results).
    if let Ok(o) = out.canonicalize() {
        for d in dirs {
            if d.canonicalize().is_ok_and(|c| c == o) {
                return Err(Error::Invalid(format!(
                    "--out {} is one of the shards being merged: merge into another directory",
                    out.display()
                )));
            }
        }
    }
    let mut meta: Option<SweepMeta> = None;
    let mut parts: BTreeMap<usize, PathBuf> = BTreeMap::new();
    for d in dirs {
        let m = read_meta(d)?.ok_or_else(|| {
            Error::Invalid(format!(
                "{}: no sweep.json (not a sweep output directory)",
                d.display()
            ))
        })?;
        if let Some(first) = &meta {
            // Shards of one sweep: the same inputs, backend and precision.
            let diff = first.differences(&m, false);
            if !diff.is_empty() {
                return Err(Error::Invalid(format!(
                    "{}: holds a different sweep than {} ({})",
                    d.display(),
                    dirs[0].display(),
                    diff.join("; ")
                )));
            }
        } else {
            meta = Some(m.clone());
        }
        for (b, done) in finished_batches(d, m.batches).into_iter().enumerate() {
            // The first shard that has it (assemble checks the file).
            if done && !parts.contains_key(&b) {
                parts.insert(b, d.clone());
            }
        }
    }
    let mut meta = meta.ok_or_else(|| Error::Invalid("nothing to merge".into()))?;
    let missing: Vec<String> = (0..meta.batches)
        .filter(|b| !parts.contains_key(b))
        .map(|b| b.to_string())
        .collect();
    if !missing.is_empty() {
        return Err(Error::Invalid(format!(
            "{} of the sweep's {} batches missing from the shards: batch {} (numbered from 0)",
            missing.len(),
            meta.batches,
            missing.join(", ")
        )));
    }
    std::fs::create_dir_all(out).map_err(|e| Error::io(out, e))?;
    let list: Vec<(PathBuf, usize)> = parts.into_iter().map(|(b, d)| (d, b)).collect();
    meta.shard = None;
    let summary = assemble(&list, out, &meta, &[])?;
    write_meta(out, &meta)?;
    Ok(summary)
}

/// A sweep as the command line (or a Python caller) asks for it.
#[derive(Debug, Clone, Default)]
pub struct SweepRequest {
    /// The sweep scenario (TOML with a `[sweep]` section).
    pub scenario: PathBuf,
    /// `--db`: overrides the scenario's own `db`.
    pub db: Option<PathBuf>,
    /// Output directory (default `out/NAME`).
    pub out: Option<PathBuf>,
    /// Only this deterministic slice of the batches.
    pub shard: Option<Shard>,
    /// Continue an interrupted sweep in `out`, skipping finished batches.
    pub resume: bool,
    /// Refuse controls outside the tables instead of warning.
    pub strict: bool,
    /// An effects overlay file for every run (it replaces the scenario's own effects).
    pub effects_file: Option<PathBuf>,
    /// The backend asked for (None: `$SPINX_BACKEND`, else auto).
    pub backend: Option<crate::explore::execution::BackendChoice>,
    /// RK4 steps per GPU dispatch.
    pub steps_per_dispatch: u32,
    /// How to show progress.
    pub progress: ProgressStyle,
    /// `--gpu-lanes`: runs handed to the GPU at once (default [`DEFAULT_GPU_LANES`]).
    pub gpu_lanes: Option<usize>,
    /// The most runs the sweep may have (overrides `[sweep] max_runs`; default
    /// `plan::DEFAULT_MAX_RUNS`).
    pub max_runs: Option<u64>,
    /// When every run ends (overrides the scenario's `[run] stop`).
    pub stop: Option<crate::sim::settle::Stop>,
    /// Runs per batch (overrides `[sweep] batch`).
    pub batch: Option<usize>,
}

/// A sweep ready to run: its plan, database and backend, and what the user should hear first.
pub struct PreparedSweep {
    req: SweepRequest,
    plan: Plan,
    db: Database,
    backend: Backend,
    scenario_text: String,
    effects_hash: Option<String>,
    /// Where the results go.
    pub out: PathBuf,
    /// Which backend runs it and why, in one line.
    pub backend_line: String,
    /// `sweep NAME: N runs in B batches of K[, shard k/n]`.
    pub header: String,
    /// Controls outside the tables (extrapolated), one line each.
    pub warnings: Vec<String>,
}

/// Loads the scenario, attaches the overlay, expands the plan, loads the database, checks the
/// controls and chooses the backend.
pub fn prepare_sweep(req: &SweepRequest) -> Result<PreparedSweep> {
    use crate::explore::execution::{BackendChoice, select_for};
    let sc = crate::explore::scenario::Scenario::load(&req.scenario)?;
    let Some(mut spec) = sc.sweep.clone() else {
        return Err(Error::Invalid(format!(
            "{}: no [sweep] section (use `spinx run` for a plain scenario)",
            req.scenario.display()
        )));
    };
    let mut cases = sc.runs.clone();
    let effects = req
        .effects_file
        .as_deref()
        .map(crate::model::effects::Effects::load)
        .transpose()?;
    if let Some(e) = &effects {
        for c in &mut cases {
            c.set_effects(e)?;
        }
    }
    if let Some(stop) = req.stop {
        for c in &mut cases {
            c.stop = stop;
        }
    }
    if let Some(b) = req.batch {
        spec.batch = Some(b);
    }
    if let Some(m) = req.max_runs {
        spec.max_runs = Some(m);
    }
    let plan = crate::explore::plan::plan(&req.scenario, &spec, cases)?;
    let db = crate::model::database::load(req.db.as_deref().or(sc.db.as_deref()))?;
    let mut warnings = Vec::new();
    for case in &plan.cases {
        warnings.extend(crate::explore::runs::check_run_inputs(
            &db, case, req.strict,
        )?);
    }
    let out = req
        .out
        .clone()
        .unwrap_or_else(|| PathBuf::from("out").join(&sc.name));
    let (backend, backend_line) =
        select_for(BackendChoice::resolve_request(req.backend)?, &plan.cases)?;
    let header = format!(
        "sweep {}: {} runs in {} batches of {}{}",
        sc.name,
        plan.len(),
        plan.batches(),
        plan.batch,
        req.shard
            .map_or(String::new(), |s| format!(", shard {}/{}", s.k, s.n))
    );
    Ok(PreparedSweep {
        req: req.clone(),
        plan,
        db,
        backend,
        scenario_text: sc.text,
        effects_hash: effects.as_ref().map(|e| fnv1a(&format!("{e:?}"))),
        out,
        backend_line,
        header,
        warnings,
    })
}

impl PreparedSweep {
    /// Runs it (see [`run_sweep`]); `notice` hears GPU fallbacks.
    pub fn run(&self, notice: &mut dyn FnMut(&str)) -> Result<Summary> {
        let job = SweepJob {
            plan: &self.plan,
            db: &self.db,
            backend: &self.backend,
            steps_per_dispatch: self.req.steps_per_dispatch,
            out: &self.out,
            scenario_path: &self.req.scenario,
            scenario_text: &self.scenario_text,
            shard: self.req.shard,
            resume: self.req.resume,
            progress: self.req.progress,
            effects_hash: self.effects_hash.clone(),
            stop: self.req.stop,
            gpu_lanes: self.req.gpu_lanes,
        };
        run_sweep(&job, notice)
    }
}

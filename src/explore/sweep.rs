//! Running a sweep: the batches this job owns (a shard, or all) that are not finished yet,
//! each simulated on the backend and written as its batch file, then the directory's
//! `results.csv` and `summary.json`; and merging the directories of a sweep's shards.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use crate::error::{Error, Result};
use crate::explore::execution::Backend;
use crate::explore::plan::Plan;
use crate::explore::results::{
    Shard, Summary, SweepMeta, assemble, batch_path, check_batch, finished_batches, header,
    read_meta, remove_leftovers, write_meta,
};
use crate::explore::stream::execute;
pub use crate::explore::stream::{DEFAULT_GPU_LANES, Progress, ProgressStyle, SweepJob, Work};
use crate::hash::fnv1a;
use crate::model::database::Database;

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
        refine: plan
            .refine
            .as_ref()
            .map(|r| crate::explore::refine::meta(r, &plan.axes)),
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
    crate::output::create_dir(&job.out.join("batches"))?;
    write_meta(job.out, &meta)?;
    let header = header(plan);
    // Temporary files of an interrupted run.
    remove_leftovers(job.out);
    if let Some(refinement) = &plan.refine {
        return crate::explore::refine::run_refined(job, refinement, &header, notice);
    }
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
    let work: Vec<Work> = owned
        .iter()
        .filter(|b| !done[**b])
        .map(|&b| Work {
            path: batch_path(job.out, b),
            runs: (b * plan.batch..b * plan.batch + plan.batch_runs_len(b)).collect(),
            level: 0,
        })
        .collect();
    let progress = Progress::new(job.progress, work.iter().map(|w| w.runs.len()).sum());
    if owned.len() > work.len() {
        progress.line(&format!(
            "resuming: {} of {} batches already done",
            owned.len() - work.len(),
            owned.len()
        ));
    }
    execute(job, &work, &header, &progress)?;
    progress.finish();
    let parts: Vec<(PathBuf, usize)> = owned.iter().map(|&b| (job.out.to_path_buf(), b)).collect();
    assemble(&parts, job.out, &meta, &header)
}

/// Under `Format::Mat`, `DIR/results.mat` from `DIR/results.csv`: the same columns.
pub fn write_results_mat(dir: &Path, format: crate::output::mat::Format) -> Result<()> {
    if format == crate::output::mat::Format::Mat {
        crate::output::mat::convert_csv_file(&dir.join("results.csv"), &dir.join("results.mat"))?;
    }
    Ok(())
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
    let mut metas: Vec<SweepMeta> = Vec::new();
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
        metas.push(m.clone());
        if m.refine.is_some() {
            continue;
        }
        for (b, done) in finished_batches(d, m.batches).into_iter().enumerate() {
            // The first shard that has it (assemble checks the file).
            if done && !parts.contains_key(&b) {
                parts.insert(b, d.clone());
            }
        }
    }
    let mut meta = meta.ok_or_else(|| Error::Invalid("nothing to merge".into()))?;
    if meta.refine.is_some() {
        return merge_refined(dirs, &metas, out);
    }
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
    crate::output::create_dir(out)?;
    let list: Vec<(PathBuf, usize)> = parts.into_iter().map(|(b, d)| (d, b)).collect();
    meta.shard = None;
    let summary = assemble(&list, out, &meta, &[])?;
    write_meta(out, &meta)?;
    Ok(summary)
}

/// Merges the shards of a refined sweep: each shard's rows (its results.csv) once, the points
/// shards share on their borders kept once (they are the same rows), in index order. Every
/// shard 1..N must be there.
fn merge_refined(dirs: &[PathBuf], metas: &[SweepMeta], out: &Path) -> Result<Summary> {
    let shards: Vec<Option<Shard>> = metas
        .iter()
        .map(|m| m.shard.as_deref().and_then(|s| s.parse().ok()))
        .collect();
    let n = shards.iter().flatten().map(|s| s.n).max().unwrap_or(1);
    let missing: Vec<String> = (1..=n)
        .filter(|k| {
            !shards
                .iter()
                .any(|s| s.map_or(n == 1, |s| s.k == *k && s.n == n))
        })
        .map(|k| format!("{k}/{n}"))
        .collect();
    if !missing.is_empty() {
        return Err(Error::Invalid(format!(
            "shards missing from this refined sweep: {}",
            missing.join(", ")
        )));
    }
    let mut header: Option<csv::StringRecord> = None;
    let mut rows: BTreeMap<usize, (csv::StringRecord, PathBuf)> = BTreeMap::new();
    for d in dirs {
        let p = d.join("results.csv");
        let mut r =
            csv::Reader::from_path(&p).map_err(|e| Error::input(&p, None, None, e.to_string()))?;
        let h = r
            .headers()
            .map_err(|e| Error::input(&p, Some(1), None, e.to_string()))?
            .clone();
        let ix = h
            .iter()
            .position(|c| c == "index")
            .ok_or_else(|| Error::input(&p, Some(1), Some("index"), "missing column"))?;
        match &header {
            Some(x) if *x != h => {
                return Err(Error::input(
                    &p,
                    Some(1),
                    None,
                    "header differs from the other shards'",
                ));
            }
            _ => header = Some(h.clone()),
        }
        for (i, rec) in r.records().enumerate() {
            let rec = rec.map_err(|e| Error::input(&p, Some(i + 2), None, e.to_string()))?;
            let index: usize = rec[ix].parse().map_err(|_| {
                Error::input(
                    &p,
                    Some(i + 2),
                    Some("index"),
                    format!("not a run index: {:?}", &rec[ix]),
                )
            })?;
            if let Some((other, from)) = rows.get(&index) {
                if *other != rec {
                    return Err(Error::input(
                        &p,
                        Some(i + 2),
                        None,
                        format!(
                            "run {index} differs from the same run in {}",
                            from.display()
                        ),
                    ));
                }
                continue;
            }
            rows.insert(index, (rec, p.clone()));
        }
    }
    crate::output::create_dir(out)?;
    let rows: Vec<csv::StringRecord> = rows.into_values().map(|(r, _)| r).collect();
    let summary = crate::explore::results::write_results(out, &header.unwrap_or_default(), &rows)?;
    let mut meta = metas[0].clone();
    meta.shard = None;
    write_meta(out, &meta)?;
    Ok(summary)
}

/// A sweep as the command line (or a Python caller) asks for it.
#[derive(Debug, Clone)]
pub struct SweepRequest {
    /// The sweep scenario (TOML with a `[sweep]` section).
    pub scenario: crate::explore::scenario::ScenarioSource,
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
    /// With `effects_file`: the record of a campaign's overlay whose own values (`[records.NAME]`)
    /// join the shared ones (None: the shared ones alone).
    pub effects_record: Option<String>,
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
    /// `Mat`: `results.mat` too, beside `results.csv` (which resume and merge read).
    pub format: crate::output::mat::Format,
}

impl SweepRequest {
    /// The sweep of `scenario` with every option at its default: the scenario's own database,
    /// `out/NAME`, all batches, no overlay, `$SPINX_BACKEND` else auto, no progress shown,
    /// CSV only.
    pub fn new(scenario: crate::explore::scenario::ScenarioSource) -> Self {
        SweepRequest {
            scenario,
            db: None,
            out: None,
            shard: None,
            resume: false,
            strict: false,
            effects_file: None,
            effects_record: None,
            backend: None,
            steps_per_dispatch: crate::gpu::DEFAULT_STEPS_PER_DISPATCH,
            progress: ProgressStyle::Hidden,
            gpu_lanes: None,
            max_runs: None,
            stop: None,
            batch: None,
            format: crate::output::mat::Format::Csv,
        }
    }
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
    let sc = req.scenario.load()?;
    let Some(mut spec) = sc.sweep.clone() else {
        return Err(Error::Invalid(format!(
            "{}: no [sweep] section (use `spinx run` for a plain scenario)",
            req.scenario.origin().display()
        )));
    };
    let mut cases = sc.runs.clone();
    let effects = req
        .effects_file
        .as_deref()
        .map(|p| crate::model::effects::Effects::load_record(p, req.effects_record.as_deref()))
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
    let plan = crate::explore::plan::plan(req.scenario.origin(), &spec, cases)?;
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
    // GPU settings on the CPU path do nothing: said, not ignored.
    if matches!(backend, crate::explore::execution::Backend::Cpu) {
        if req.gpu_lanes.is_some() {
            warnings.push("--gpu-lanes has no effect: the sweep runs on the CPU".into());
        }
        if req.steps_per_dispatch != crate::gpu::DEFAULT_STEPS_PER_DISPATCH {
            warnings.push("--steps-per-dispatch has no effect: the sweep runs on the CPU".into());
        }
    }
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
        self.run_counted(notice, None)
    }

    /// The backend this sweep runs on.
    pub fn backend(&self) -> &Backend {
        &self.backend
    }

    /// The step of its first case, s.
    pub fn dt_s(&self) -> f64 {
        self.plan.cases.first().map_or(1.0 / 150.0, |c| c.dt_s)
    }

    /// How many shards `--shard K/N` may cut it into: its batches, or for a refined sweep its
    /// coarse cells.
    pub fn shards(&self) -> usize {
        match &self.plan.refine {
            Some(r) => crate::explore::refine::coarse_cells(&self.plan, r),
            None => self.plan.batches(),
        }
    }

    /// As [`PreparedSweep::run`], adding what the GPU calls cost to `gpu_stats`.
    pub fn run_counted(
        &self,
        notice: &mut dyn FnMut(&str),
        gpu_stats: Option<&std::sync::Mutex<crate::gpu::StreamStats>>,
    ) -> Result<Summary> {
        let job = SweepJob {
            plan: &self.plan,
            db: &self.db,
            backend: &self.backend,
            steps_per_dispatch: self.req.steps_per_dispatch,
            out: &self.out,
            scenario_path: self.req.scenario.origin(),
            scenario_text: &self.scenario_text,
            shard: self.req.shard,
            resume: self.req.resume,
            strict: self.req.strict,
            progress: self.req.progress,
            effects_hash: self.effects_hash.clone(),
            stop: self.req.stop,
            gpu_lanes: self.req.gpu_lanes,
            gpu_stats,
        };
        let summary = run_sweep(&job, notice)?;
        write_results_mat(&self.out, self.req.format)?;
        Ok(summary)
    }
}

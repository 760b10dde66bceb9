//! Running a sweep: the batches this job owns (a shard, or all) that are not finished yet,
//! each simulated on the backend and written as its batch file, then the directory's
//! `results.csv` and `summary.json`; and merging the directories of a sweep's shards.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use crate::error::{Error, Result};
use crate::explore::execution::{Backend, Simulator};
use crate::explore::plan::Plan;
use crate::explore::results::{
    Shard, Summary, SweepMeta, assemble, finished_batches, fnv1a, header, read_meta, row,
    write_batch, write_meta,
};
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
    /// Show a progress bar (on a terminal).
    pub progress: bool,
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
    };
    match read_meta(job.out)? {
        Some(old) if !job.resume => {
            return Err(Error::Invalid(format!(
                "{} already holds a sweep ({}): pass --resume to continue it, or another --out",
                job.out.display(),
                old.scenario
            )));
        }
        Some(old) if old != meta => {
            return Err(Error::Invalid(format!(
                "{} holds a different sweep (scenario, size or shard changed): cannot resume it",
                job.out.display()
            )));
        }
        _ => {}
    }
    std::fs::create_dir_all(job.out.join("batches"))
        .map_err(|e| Error::io(job.out.join("batches"), e))?;
    write_meta(job.out, &meta)?;
    let header = header(plan);
    let owned: Vec<usize> = (0..plan.batches())
        .filter(|b| job.shard.is_none_or(|s| s.owns(*b)))
        .collect();
    let done = finished_batches(job.out, plan.batches());
    let todo: Vec<usize> = owned.iter().copied().filter(|b| !done[*b]).collect();
    let todo_runs: usize = todo
        .iter()
        .map(|&b| ((b + 1) * plan.batch).min(plan.len()) - b * plan.batch)
        .sum();
    let bar = if job.progress {
        indicatif::ProgressBar::new(todo_runs as u64)
    } else {
        indicatif::ProgressBar::hidden()
    };
    bar.set_style(
        indicatif::ProgressStyle::with_template(
            "{bar:40} {pos}/{len} runs  {per_sec}  eta {eta}  {msg}",
        )
        .expect("static template"),
    );
    if owned.len() > todo.len() {
        bar.println(format!(
            "resuming: {} of {} batches already done",
            owned.len() - todo.len(),
            owned.len()
        ));
    }
    let mut simulator = Simulator::new(job.backend, job.db);
    for b in todo {
        let runs = plan.batch_runs(b);
        let specs: Vec<RunSpec> = runs.iter().map(|r| r.spec.clone()).collect();
        let results = simulator.simulate(&specs, job.steps_per_dispatch, notice)?;
        let rows: Vec<Vec<String>> = runs.iter().zip(&results).map(|(r, x)| row(r, x)).collect();
        write_batch(job.out, b, &header, &rows)?;
        bar.inc(runs.len() as u64);
    }
    bar.finish_and_clear();
    let parts: Vec<(PathBuf, usize)> = owned.iter().map(|&b| (job.out.to_path_buf(), b)).collect();
    assemble(&parts, job.out)
}

/// Merges shard directories into `out`: every batch of the sweep must be present once.
pub fn merge(dirs: &[PathBuf], out: &Path) -> Result<Summary> {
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
            if first.scenario_hash != m.scenario_hash
                || first.runs != m.runs
                || first.batch != m.batch
            {
                return Err(Error::Invalid(format!(
                    "{}: holds a different sweep than {}",
                    d.display(),
                    dirs[0].display()
                )));
            }
        } else {
            meta = Some(m.clone());
        }
        for (b, done) in finished_batches(d, m.batches).into_iter().enumerate() {
            if done {
                parts.entry(b).or_insert_with(|| d.clone());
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
            "batches missing from the shards: {} (of {})",
            missing.join(", "),
            meta.batches
        )));
    }
    std::fs::create_dir_all(out).map_err(|e| Error::io(out, e))?;
    let list: Vec<(PathBuf, usize)> = parts.into_iter().map(|(b, d)| (d, b)).collect();
    let summary = assemble(&list, out)?;
    meta.shard = None;
    write_meta(out, &meta)?;
    Ok(summary)
}

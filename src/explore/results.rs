//! A sweep's outputs: one CSV row per run (all inputs, all spin characteristics), written batch
//! by batch so an interrupted sweep resumes where it stopped and shards can be merged, then
//! `results.csv` and a JSON summary (counts per mode and per-mode mean characteristics).
//!
//! Layout of an output directory:
//! ```text
//! sweep.json          what sweep this is (scenario hash, runs, batch size, shard)
//! batches/b000012.csv one file per finished batch, each written atomically
//! results.csv         every run of this directory's batches, in run order
//! summary.json        counts per mode and their mean characteristics
//! ```

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use crate::error::{Error, Result};
use crate::explore::plan::{Plan, SweepRun};
use crate::output::write_atomic;
use crate::sim::initial::InitialCondition;
use crate::sim::run::RunResult;
use crate::sim::spin::Mode;

/// The characteristic columns, in order.
pub const CHARACTERISTICS: [&str; 11] = crate::sim::spin::SpinCharacteristics::NAMES;

const INPUTS: [&str; 26] = [
    "index",
    "case",
    "method",
    "new_lookup",
    "symmetric_rotary",
    "clamp",
    "osc_through_zero",
    "weight_lb",
    "ixx",
    "iyy",
    "izz",
    "ixz",
    "cg_x",
    "cg_y",
    "cg_z",
    "rudder",
    "aileron_left",
    "aileron_right",
    "elevator",
    "initial_type",
    "alpha0_deg",
    "beta0_deg",
    "v0_fps",
    "spin_rate0_deg_s",
    "heading0_deg",
    "duration_s",
];

/// The CSV header of a plan's rows.
pub fn header(plan: &Plan) -> Vec<String> {
    INPUTS
        .iter()
        .map(|s| s.to_string())
        .chain(plan.axes.iter().map(|a| a.key().to_owned()))
        .chain(CHARACTERISTICS.iter().map(|s| s.to_string()))
        .chain(["mode", "direction", "divergence"].map(String::from))
        .collect()
}

fn opt(v: Option<f64>) -> String {
    v.map(num).unwrap_or_default()
}

/// Shortest round-trip text of a number, with -0 written as 0.
fn num(x: f64) -> String {
    (x + 0.0).to_string()
}

/// One run's row.
pub fn row(run: &SweepRun, result: &RunResult) -> Vec<String> {
    let s = &run.spec;
    let m = &s.airframe.mass;
    let (kind, a0, b0, v0, w0, h0) = match s.initial {
        InitialCondition::Launch {
            alpha_deg,
            beta_deg,
            v_fps,
            spin_rate_deg_s,
            heading_deg,
        } => (
            "launch",
            alpha_deg,
            beta_deg,
            v_fps,
            spin_rate_deg_s,
            heading_deg,
        ),
        InitialCondition::Entry {
            alpha_deg,
            v_fps,
            heading_deg,
        } => ("entry", alpha_deg, 0.0, v_fps, 0.0, heading_deg),
    };
    let c = &result.characteristics;
    let mut r: Vec<String> = vec![
        run.index.to_string(),
        run.case.clone(),
        s.aero.method.name().to_owned(),
        s.aero.new_lookup.to_string(),
        s.aero.symmetric_rotary.to_string(),
        s.aero.clamp.to_string(),
        s.aero.osc_through_zero.to_string(),
        num(m.weight_lb),
        num(m.ixx),
        num(m.iyy),
        num(m.izz),
        num(m.ixz),
        num(s.airframe.cg.x),
        num(s.airframe.cg.y),
        num(s.airframe.cg.z),
        num(s.controls.rudder),
        num(s.controls.aileron_left),
        num(s.controls.aileron_right),
        num(s.controls.elevator),
        kind.to_owned(),
        num(a0),
        num(b0),
        num(v0),
        num(w0),
        num(h0),
        num(s.duration_s),
    ];
    r.extend(run.values.iter().map(|v| match v {
        crate::explore::plan::AxisValue::Num(x) => num(*x),
        other => other.to_string(),
    }));
    r.extend(c.values().map(opt));
    r.push(c.mode.name().to_owned());
    r.push(match c.direction {
        Some(crate::sim::spin::Direction::Left) => "left".into(),
        Some(crate::sim::spin::Direction::Right) => "right".into(),
        None => String::new(),
    });
    r.push(result.divergence.clone().unwrap_or_default());
    r
}

/// What an output directory holds.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SweepMeta {
    pub scenario: String,
    /// FNV-1a hash of the scenario text: a resume or merge refuses a different sweep.
    pub scenario_hash: String,
    pub runs: usize,
    pub batch: usize,
    pub batches: usize,
    /// `K/N` when this directory holds one shard.
    pub shard: Option<String>,
}

pub fn fnv1a(text: &str) -> String {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for b in text.bytes() {
        h ^= b as u64;
        h = h.wrapping_mul(0x0100_0000_01b3);
    }
    format!("{h:016x}")
}

fn batch_path(dir: &Path, b: usize) -> PathBuf {
    dir.join("batches").join(format!("b{b:06}.csv"))
}

/// Writes a batch's rows (with the header) atomically.
pub fn write_batch(dir: &Path, b: usize, header: &[String], rows: &[Vec<String>]) -> Result<()> {
    write_atomic(&batch_path(dir, b), |w| {
        let mut csv = csv::Writer::from_writer(w);
        csv.write_record(header)?;
        for r in rows {
            csv.write_record(r)?;
        }
        csv.flush()
    })
}

/// The batches already finished in `dir`.
pub fn finished_batches(dir: &Path, batches: usize) -> Vec<bool> {
    (0..batches).map(|b| batch_path(dir, b).is_file()).collect()
}

/// Reads `dir/sweep.json`, if any.
pub fn read_meta(dir: &Path) -> Result<Option<SweepMeta>> {
    let p = dir.join("sweep.json");
    if !p.is_file() {
        return Ok(None);
    }
    let text = std::fs::read_to_string(&p).map_err(|e| Error::io(&p, e))?;
    serde_json::from_str(&text)
        .map(Some)
        .map_err(|e| Error::input(&p, Some(e.line()), None, e.to_string()))
}

pub fn write_meta(dir: &Path, meta: &SweepMeta) -> Result<()> {
    let text = serde_json::to_string_pretty(meta).expect("plain data serializes");
    write_atomic(&dir.join("sweep.json"), |w| w.write_all(text.as_bytes()))
}

/// Joins the batch files `(dir, b)` in order into `out/results.csv` and writes the summary.
pub fn assemble(parts: &[(PathBuf, usize)], out: &Path) -> Result<Summary> {
    let mut header: Option<csv::StringRecord> = None;
    let mut rows: Vec<csv::StringRecord> = Vec::new();
    for (dir, b) in parts {
        let p = batch_path(dir, *b);
        let mut r =
            csv::Reader::from_path(&p).map_err(|e| Error::input(&p, None, None, e.to_string()))?;
        let h = r
            .headers()
            .map_err(|e| Error::input(&p, Some(1), None, e.to_string()))?
            .clone();
        match &header {
            None => header = Some(h),
            Some(x) if *x != h => {
                return Err(Error::input(
                    &p,
                    Some(1),
                    None,
                    "header differs from the other batches",
                ));
            }
            _ => {}
        }
        for rec in r.records() {
            rows.push(rec.map_err(|e| Error::input(&p, None, None, e.to_string()))?);
        }
    }
    let header = header.unwrap_or_default();
    write_atomic(&out.join("results.csv"), |w| {
        let mut csv = csv::Writer::from_writer(w);
        csv.write_record(&header)?;
        for r in &rows {
            csv.write_record(r)?;
        }
        csv.flush()
    })?;
    let summary = Summary::of(&header, &rows);
    let text = serde_json::to_string_pretty(&summary).expect("plain data serializes");
    write_atomic(&out.join("summary.json"), |w| w.write_all(text.as_bytes()))?;
    Ok(summary)
}

/// Counts per mode and the mean of each characteristic over the runs of that mode.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Summary {
    pub runs: usize,
    pub modes: BTreeMap<String, ModeSummary>,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ModeSummary {
    pub count: usize,
    pub fraction: f64,
    /// Mean over the runs of this mode (those that have the value).
    pub mean: BTreeMap<String, f64>,
}

impl Summary {
    pub fn of(header: &csv::StringRecord, rows: &[csv::StringRecord]) -> Summary {
        let col = |name: &str| header.iter().position(|h| h == name);
        let mode_col = col("mode");
        let mut modes = BTreeMap::new();
        for m in Mode::ALL {
            let of_mode: Vec<&csv::StringRecord> = rows
                .iter()
                .filter(|r| mode_col.is_some_and(|c| &r[c] == m.name()))
                .collect();
            if of_mode.is_empty() {
                continue;
            }
            let mut mean = BTreeMap::new();
            for ch in CHARACTERISTICS {
                if let Some(c) = col(ch) {
                    let v: Vec<f64> = of_mode.iter().filter_map(|r| r[c].parse().ok()).collect();
                    if !v.is_empty() {
                        mean.insert(ch.to_owned(), v.iter().sum::<f64>() / v.len() as f64);
                    }
                }
            }
            modes.insert(
                m.name().to_owned(),
                ModeSummary {
                    count: of_mode.len(),
                    fraction: of_mode.len() as f64 / rows.len().max(1) as f64,
                    mean,
                },
            );
        }
        Summary {
            runs: rows.len(),
            modes,
        }
    }
}

/// A shard `K/N` (1-based K): the batches b with b % N == K - 1.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Shard {
    pub k: usize,
    pub n: usize,
}

impl std::str::FromStr for Shard {
    type Err = String;
    fn from_str(s: &str) -> std::result::Result<Self, Self::Err> {
        let (k, n) = s
            .split_once('/')
            .ok_or_else(|| format!("`{s}`: expected K/N, e.g. 3/8"))?;
        let k: usize = k
            .trim()
            .parse()
            .map_err(|_| format!("`{s}`: K is not a number"))?;
        let n: usize = n
            .trim()
            .parse()
            .map_err(|_| format!("`{s}`: N is not a number"))?;
        if n == 0 || k == 0 || k > n {
            return Err(format!("`{s}`: need 1 <= K <= N"));
        }
        Ok(Shard { k, n })
    }
}

impl Shard {
    pub fn owns(&self, batch: usize) -> bool {
        batch % self.n == self.k - 1
    }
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

/// How to run a sweep.
pub struct SweepJob<'a> {
    pub plan: &'a Plan,
    pub db: &'a crate::model::database::Database,
    pub backend: &'a crate::explore::execution::Backend,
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
    let mut simulator = crate::explore::execution::Simulator::new(job.backend, job.db);
    for b in todo {
        let runs = plan.batch_runs(b);
        let specs: Vec<crate::sim::run::RunSpec> = runs.iter().map(|r| r.spec.clone()).collect();
        let results = simulator.simulate(&specs, job.steps_per_dispatch, notice)?;
        let rows: Vec<Vec<String>> = runs.iter().zip(&results).map(|(r, x)| row(r, x)).collect();
        write_batch(job.out, b, &header, &rows)?;
        bar.inc(runs.len() as u64);
    }
    bar.finish_and_clear();
    let parts: Vec<(PathBuf, usize)> = owned.iter().map(|&b| (job.out.to_path_buf(), b)).collect();
    assemble(&parts, job.out)
}

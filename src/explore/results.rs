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
use crate::sim::run::RunResult;
use crate::sim::spin::Mode;

/// The characteristic columns, in order.
pub const CHARACTERISTICS: [&str; 11] = crate::sim::spin::SpinCharacteristics::NAMES;

const INPUTS: [&str; 27] = [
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
    "stop",
];

/// The columns `[sweep] attractor = true` adds at the end of each row
/// (`explore::periodic::attractor_cells`).
pub const ATTRACTOR_COLUMNS: [&str; 2] = ["attractor", "returns"];

/// The CSV header of a plan's rows.
pub fn header(plan: &Plan) -> Vec<String> {
    INPUTS
        .iter()
        .map(|s| s.to_string())
        .chain(plan.axes.iter().map(|a| a.key().to_owned()))
        .chain(CHARACTERISTICS.iter().map(|s| s.to_string()))
        .chain(["mode", "direction", "divergence", "t_end_s", "level"].map(String::from))
        .chain(
            ATTRACTOR_COLUMNS
                .iter()
                .filter(|_| plan.attractor)
                .map(|s| s.to_string()),
        )
        .chain(
            crate::sim::recovery::RecoveryOutcome::COLUMNS
                .iter()
                .filter(|_| plan.recovery)
                .map(|s| s.to_string()),
        )
        .collect()
}

fn opt(v: Option<f64>) -> String {
    v.map(num).unwrap_or_default()
}

/// Shortest round-trip text of a number, with -0 written as 0.
fn num(x: f64) -> String {
    (x + 0.0).to_string()
}

/// One run's row; `level` is the refinement level that asked for it (0: the grid as given,
/// or the coarse grid of a refined sweep).
pub fn row(run: &SweepRun, result: &RunResult, level: u32) -> Vec<String> {
    let s = &run.spec;
    let m = &s.airframe.mass;
    let (a0, b0, v0) = s.initial.alpha_beta_v();
    let (kind, w0, h0) = (
        s.initial.kind(),
        s.initial.spin_rate_deg_s(),
        s.initial.heading_deg(),
    );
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
        s.stop.name().to_owned(),
    ];
    r.extend(run.values.iter().map(|v| match v {
        crate::explore::axes::AxisValue::Num(x) => num(*x),
        other => other.to_string(),
    }));
    r.extend(c.values().map(opt));
    r.push(c.mode.name().to_owned());
    r.push(c.direction.map_or("", |d| d.name()).to_owned());
    r.push(result.divergence.clone().unwrap_or_default());
    // The simulated time at which the run ended (below duration_s when it diverged or settled).
    // Rounded to the microsecond: 9000 steps of 1/150 s is 60, not 60.00000000000001.
    r.push(num((result.steps as f64 * s.dt_s * 1e6).round() / 1e6));
    r.push(level.to_string());
    r
}

/// What an output directory holds, and where its rows came from: a resume or a merge refuses
/// a directory whose sweep, inputs or backend differ, and says which.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SweepMeta {
    pub scenario: String,
    /// FNV-1a hash of the scenario text.
    pub scenario_hash: String,
    pub runs: usize,
    pub batch: usize,
    pub batches: usize,
    /// `K/N` when this directory holds one shard.
    pub shard: Option<String>,
    /// FNV-1a hash of the `--effects` overlay (its parsed content), if one was given.
    #[serde(default)]
    pub effects_hash: Option<String>,
    /// `Database::fingerprint` of the database the runs read.
    #[serde(default)]
    pub database_hash: Option<String>,
    /// The version of spinx that wrote the rows.
    #[serde(default)]
    pub spinx_version: Option<String>,
    /// `cpu` or `gpu`.
    #[serde(default)]
    pub backend: Option<String>,
    /// The GPU adapter (none on the CPU).
    #[serde(default)]
    pub adapter: Option<String>,
    /// `f64` (the CPU reference path) or `f32` (the GPU).
    #[serde(default)]
    pub precision: Option<String>,
    /// `--stop` when it overrode the scenario's `[run] stop` (none: as the scenario says).
    #[serde(default)]
    pub stop: Option<String>,
    /// `[sweep.refine]`, for a refined sweep (its batches are per level).
    #[serde(default)]
    pub refine: Option<RefineMeta>,
}

/// A refinement as `sweep.json` records it (`spinx map` reads `axes` to size the cells).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RefineMeta {
    pub levels: u32,
    /// `mode`, or `CHARACTERISTIC within TOLERANCE`.
    pub on: String,
    /// The refined axes' keys.
    pub axes: Vec<String>,
}

impl SweepMeta {
    /// The fields in which `other` differs from this one, as `name: this -> other` (the shard
    /// left out when `with_shard` is false, as merging shards compares everything else).
    pub fn differences(&self, other: &SweepMeta, with_shard: bool) -> Vec<String> {
        let show = |v: &Option<String>| v.clone().unwrap_or_else(|| "none".into());
        let mut out = Vec::new();
        let mut cmp = |name: &str, a: String, b: String| {
            if a != b {
                out.push(format!("{name}: {a} -> {b}"));
            }
        };
        cmp(
            "scenario",
            self.scenario_hash.clone(),
            other.scenario_hash.clone(),
        );
        cmp("runs", self.runs.to_string(), other.runs.to_string());
        cmp("batch", self.batch.to_string(), other.batch.to_string());
        if with_shard {
            cmp("shard", show(&self.shard), show(&other.shard));
        }
        cmp(
            "effects",
            show(&self.effects_hash),
            show(&other.effects_hash),
        );
        cmp(
            "database",
            show(&self.database_hash),
            show(&other.database_hash),
        );
        cmp(
            "spinx version",
            show(&self.spinx_version),
            show(&other.spinx_version),
        );
        cmp("backend", show(&self.backend), show(&other.backend));
        cmp("adapter", show(&self.adapter), show(&other.adapter));
        cmp("precision", show(&self.precision), show(&other.precision));
        cmp("--stop", show(&self.stop), show(&other.stop));
        out
    }
}

/// The file of batch `b` in `dir`.
pub fn batch_path(dir: &Path, b: usize) -> PathBuf {
    dir.join("batches").join(format!("b{b:06}.csv"))
}

/// Writes a batch's rows (with the header) atomically to `path`.
pub fn write_rows(path: &Path, header: &[String], rows: &[Vec<String>]) -> Result<()> {
    write_atomic(path, |w| {
        let mut csv = csv::Writer::from_writer(w);
        csv.write_record(header)?;
        for r in rows {
            csv.write_record(r)?;
        }
        csv.flush()
    })
}

/// Checks that batch `b`'s file in `dir` holds exactly that batch's runs of the sweep `meta`
/// describes, in order (by the `index` column), under `header` (any header when empty): a file
/// that lost a row would otherwise end a sweep short without a word.
pub fn check_batch(dir: &Path, b: usize, meta: &SweepMeta, header: &[String]) -> Result<()> {
    read_batch(dir, b, meta, header).map(|_| ())
}

/// Batch `b`'s file in `dir`, checked as [`check_batch`] does: its header and its rows.
fn read_batch(
    dir: &Path,
    b: usize,
    meta: &SweepMeta,
    header: &[String],
) -> Result<(csv::StringRecord, Vec<csv::StringRecord>)> {
    let first = b * meta.batch;
    let end = ((b + 1) * meta.batch).min(meta.runs).max(first);
    let want: Vec<usize> = (first..end).collect();
    read_rows(&batch_path(dir, b), &want, header)
}

/// The batch file `p`, which must hold exactly the runs `want`, in that order (by the
/// `index` column), under `header` (any header when empty).
pub fn read_rows(
    p: &Path,
    want: &[usize],
    header: &[String],
) -> Result<(csv::StringRecord, Vec<csv::StringRecord>)> {
    let mut r =
        csv::Reader::from_path(p).map_err(|e| Error::input(p, None, None, e.to_string()))?;
    let h = r
        .headers()
        .map_err(|e| Error::input(p, Some(1), None, e.to_string()))?
        .clone();
    if !header.is_empty() && h.iter().ne(header.iter().map(String::as_str)) {
        return Err(Error::input(
            p,
            Some(1),
            None,
            "header differs from this sweep's",
        ));
    }
    let Some(ix) = h.iter().position(|c| c == "index") else {
        return Err(Error::input(p, Some(1), Some("index"), "missing column"));
    };
    let (lo, hi) = match (want.first(), want.last()) {
        (Some(a), Some(b)) => (*a, *b),
        _ => (0, 0),
    };
    let mut rows = Vec::with_capacity(want.len());
    for (i, rec) in r.records().enumerate() {
        let rec = rec.map_err(|e| Error::input(p, Some(i + 2), None, e.to_string()))?;
        let expected = want.get(i);
        if expected.is_none_or(|w| rec.get(ix) != Some(w.to_string().as_str())) {
            return Err(Error::input(
                p,
                Some(i + 2),
                Some("index"),
                format!(
                    "expected run {} of this batch (runs {lo} to {hi}), found {:?}",
                    expected.map_or("none".to_owned(), |w| w.to_string()),
                    rec.get(ix).unwrap_or("")
                ),
            ));
        }
        rows.push(rec);
    }
    if rows.len() != want.len() {
        return Err(Error::input(
            p,
            None,
            None,
            format!(
                "holds {} of the batch's {} runs: the file is damaged",
                rows.len(),
                want.len()
            ),
        ));
    }
    Ok((h, rows))
}

/// Removes the temporary files an interrupted run left in `dir` and its `batches/` (they are
/// named `.NAME.tmpPID` by `output::write_atomic`).
pub fn remove_leftovers(dir: &Path) {
    for d in [dir.to_path_buf(), dir.join("batches")] {
        let Ok(entries) = std::fs::read_dir(&d) else {
            continue;
        };
        for e in entries.flatten() {
            let name = e.file_name().to_string_lossy().into_owned();
            if name.starts_with('.') && name.contains(".tmp") {
                let _ = std::fs::remove_file(e.path());
            }
        }
    }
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

/// Joins the batch files `(dir, b)` of the sweep `meta` in order into `out/results.csv` and
/// writes the summary; each file must hold exactly its batch's runs.
/// `header`: the sweep's, when known; otherwise the batches must agree with the first.
pub fn assemble(
    parts: &[(PathBuf, usize)],
    out: &Path,
    meta: &SweepMeta,
    header_of_sweep: &[String],
) -> Result<Summary> {
    let mut header: Option<(csv::StringRecord, PathBuf)> = None;
    let mut rows: Vec<csv::StringRecord> = Vec::new();
    for (dir, b) in parts {
        // Read once: checked and kept.
        let (h, recs) = read_batch(dir, *b, meta, header_of_sweep)?;
        let p = batch_path(dir, *b);
        match &header {
            None => header = Some((h, p)),
            Some((x, first)) if *x != h => {
                return Err(Error::input(
                    &p,
                    Some(1),
                    None,
                    format!(
                        "header differs from that of {} (one of the two is damaged)",
                        first.display()
                    ),
                ));
            }
            _ => {}
        }
        rows.extend(recs);
    }
    let header = header.map(|h| h.0).unwrap_or_default();
    write_results(out, &header, &rows)
}

/// Writes `out/results.csv` (the rows in the order given) and `out/summary.json`.
pub fn write_results(
    out: &Path,
    header: &csv::StringRecord,
    rows: &[csv::StringRecord],
) -> Result<Summary> {
    write_atomic(&out.join("results.csv"), |w| {
        let mut csv = csv::Writer::from_writer(w);
        csv.write_record(header)?;
        for r in rows {
            csv.write_record(r)?;
        }
        csv.flush()
    })?;
    let summary = Summary::of(header, rows);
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
    /// `K/N`, or `auto`: the array task this process is ([`Shard::from_env`]).
    fn from_str(s: &str) -> std::result::Result<Self, Self::Err> {
        if s.trim().eq_ignore_ascii_case("auto") {
            return Shard::from_env(|k| std::env::var(k).ok());
        }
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
    /// `--shard auto`: the shard of this array task, from the scheduler's variables (read
    /// through `var`):
    /// - Slurm: `SLURM_ARRAY_TASK_ID`, `SLURM_ARRAY_TASK_COUNT` and `SLURM_ARRAY_TASK_MIN`
    ///   (K = ID - MIN + 1, N = COUNT; `--array=0-7` and `--array=1-8` both give 1/8 to 8/8);
    /// - Kubernetes Indexed Job: `JOB_COMPLETION_INDEX` (0-based) with `SPINX_SHARD_COUNT`,
    ///   which the manifest sets to its `completions` (Kubernetes gives no count).
    pub fn from_env(var: impl Fn(&str) -> Option<String>) -> std::result::Result<Shard, String> {
        let num = |name: &str| -> std::result::Result<Option<usize>, String> {
            match var(name) {
                None => Ok(None),
                Some(v) => v
                    .trim()
                    .parse()
                    .map(Some)
                    .map_err(|_| format!("--shard auto: {name} = `{v}` is not a whole number")),
            }
        };
        let shard = |k: usize, n: usize, from: &str| {
            if n == 0 || k == 0 || k > n {
                Err(format!(
                    "--shard auto: {from} gives shard {k} of {n}; need 1 <= K <= N"
                ))
            } else {
                Ok(Shard { k, n })
            }
        };
        if let Some(id) = num("SLURM_ARRAY_TASK_ID")? {
            let n = num("SLURM_ARRAY_TASK_COUNT")?.ok_or(
                "--shard auto: SLURM_ARRAY_TASK_ID is set but SLURM_ARRAY_TASK_COUNT is not \
                 (Slurm sets both for an array job: submit with sbatch --array)",
            )?;
            let min = num("SLURM_ARRAY_TASK_MIN")?.unwrap_or(0);
            let k = (id + 1).saturating_sub(min);
            return shard(k, n, "SLURM_ARRAY_TASK_ID - SLURM_ARRAY_TASK_MIN + 1");
        }
        if let Some(index) = num("JOB_COMPLETION_INDEX")? {
            let n = num("SPINX_SHARD_COUNT")?.ok_or(
                "--shard auto: JOB_COMPLETION_INDEX is set but SPINX_SHARD_COUNT is not (set it \
                 in the Indexed Job's env to its completions)",
            )?;
            return shard(index + 1, n, "JOB_COMPLETION_INDEX + 1");
        }
        Err(
            "--shard auto: not an array task (neither SLURM_ARRAY_TASK_ID nor \
             JOB_COMPLETION_INDEX is set); give --shard K/N"
                .to_owned(),
        )
    }

    /// What `--shard auto` should say beside its answer: where both Slurm's and
    /// Kubernetes' variables are set, which it used.
    pub fn auto_note(var: impl Fn(&str) -> Option<String>) -> Option<String> {
        let both = var("SLURM_ARRAY_TASK_ID").is_some() && var("JOB_COMPLETION_INDEX").is_some();
        both.then(|| {
            "--shard auto: both SLURM_ARRAY_TASK_ID and JOB_COMPLETION_INDEX are set; Slurm's \
             array variables are used (give --shard K/N to choose)"
                .to_owned()
        })
    }

    pub fn owns(&self, batch: usize) -> bool {
        batch % self.n == self.k - 1
    }
}

#[cfg(test)]
mod tests {
    use super::Shard;

    fn env(pairs: &[(&str, &str)]) -> impl Fn(&str) -> Option<String> {
        let pairs: Vec<(String, String)> = pairs
            .iter()
            .map(|(k, v)| (k.to_string(), v.to_string()))
            .collect();
        move |k| pairs.iter().find(|(n, _)| n == k).map(|(_, v)| v.clone())
    }

    #[test]
    fn shard_auto_reads_slurm_and_kubernetes_array_tasks() {
        let slurm0 = [
            ("SLURM_ARRAY_TASK_ID", "0"),
            ("SLURM_ARRAY_TASK_COUNT", "8"),
            ("SLURM_ARRAY_TASK_MIN", "0"),
        ];
        assert_eq!(Shard::from_env(env(&slurm0)), Ok(Shard { k: 1, n: 8 }));
        let slurm1 = [
            ("SLURM_ARRAY_TASK_ID", "8"),
            ("SLURM_ARRAY_TASK_COUNT", "8"),
            ("SLURM_ARRAY_TASK_MIN", "1"),
        ];
        assert_eq!(Shard::from_env(env(&slurm1)), Ok(Shard { k: 8, n: 8 }));
        let k8s = [("JOB_COMPLETION_INDEX", "2"), ("SPINX_SHARD_COUNT", "4")];
        assert_eq!(Shard::from_env(env(&k8s)), Ok(Shard { k: 3, n: 4 }));
        let cases: [(&[(&str, &str)], &str); 5] = [
            (&[], "not an array task"),
            (
                &[("SLURM_ARRAY_TASK_ID", "3")],
                "SLURM_ARRAY_TASK_COUNT is not",
            ),
            (
                &[
                    ("SLURM_ARRAY_TASK_ID", "x"),
                    ("SLURM_ARRAY_TASK_COUNT", "2"),
                ],
                "`x` is not a whole number",
            ),
            (
                &[
                    ("SLURM_ARRAY_TASK_ID", "9"),
                    ("SLURM_ARRAY_TASK_COUNT", "8"),
                    ("SLURM_ARRAY_TASK_MIN", "1"),
                ],
                "shard 9 of 8",
            ),
            (&[("JOB_COMPLETION_INDEX", "0")], "SPINX_SHARD_COUNT is not"),
        ];
        for (bad, says) in cases {
            let e = Shard::from_env(env(bad)).unwrap_err();
            assert!(e.contains(says), "{bad:?}: {e}");
        }
    }
}

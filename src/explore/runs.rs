//! `spinx run`: the runs of a list of scenarios, each simulated once on one backend, with the
//! rule that time histories are recorded on the CPU path; and `spinx synth`, a scenario's one
//! run flown in the tunnel and measured.

use std::path::{Path, PathBuf};

use crate::error::{Error, Result};
use crate::explore::execution::{self, Backend, BackendChoice};
use crate::explore::scenario::{Scenario, ScenarioSource};
use crate::model::controls::check_controls;
use crate::model::database::{self, Database};
use crate::model::effects::Effects;
use crate::sim::ensemble::simulate_ensemble;
use crate::sim::run::{RunResult, RunSpec};

/// What to simulate and how.
#[derive(Debug, Clone, Default)]
pub struct RunRequest {
    /// The scenarios (none may be a sweep).
    pub scenarios: Vec<ScenarioSource>,
    /// `--db`: overrides every scenario's own `db`.
    pub db: Option<PathBuf>,
    /// An effects overlay file for every run (it replaces the scenarios' own effects).
    pub effects_file: Option<PathBuf>,
    /// With `effects_file`: the record of a campaign's overlay whose own values (`[records.NAME]`)
    /// join the shared ones (None: the shared ones alone).
    pub effects_record: Option<String>,
    /// Refuse controls outside the tables instead of warning.
    pub strict: bool,
    /// Record every N-th step in the time history; 0: no history.
    pub history_every: usize,
    /// The backend asked for (None: `$SPINX_BACKEND`, else auto).
    pub backend: Option<BackendChoice>,
    /// RK4 steps per GPU dispatch.
    pub steps_per_dispatch: u32,
}

/// The runs of a request, ready to simulate: each with the database it reads, the backend
/// chosen, and what the user should hear first.
pub struct RunPlan {
    dbs: Vec<Database>,
    /// (index into `dbs`, run), in the order of the scenarios and their cases.
    jobs: Vec<(usize, RunSpec)>,
    backend: Backend,
    history_every: usize,
    steps_per_dispatch: u32,
    /// Which backend runs them and why, in one line.
    pub backend_line: String,
    /// Controls outside the tables (extrapolated), one line each.
    pub warnings: Vec<String>,
    /// What the tunnel saw for each run's configuration (`[observed]`), in the runs' order.
    pub observed: Vec<Option<crate::explore::scenario::Observed>>,
}

/// The most time-history rows one `spinx run` may hold (all its runs together): 4 million,
/// about 600 MB.
pub const MAX_HISTORY_ROWS: usize = 4_000_000;

/// Loads each scenario, refusing a sweep (it belongs to `spinx sweep`).
fn load_scenarios(sources: &[ScenarioSource]) -> Result<Vec<Scenario>> {
    sources
        .iter()
        .map(|source| {
            let path = source.origin();
            let sc = source.load()?;
            if sc.sweep.is_some() {
                return Err(Error::Invalid(format!(
                    "{}: this scenario is a sweep (it has a [sweep] section): use `spinx sweep`",
                    path.display()
                )));
            }
            Ok(sc)
        })
        .collect()
}

/// Loads the scenarios and their databases (one per distinct directory, normally one),
/// attaches the overlay, checks the controls and chooses the backend.
pub fn plan_runs(req: &RunRequest) -> Result<RunPlan> {
    let scenarios = load_scenarios(&req.scenarios)?;
    let effects = req
        .effects_file
        .as_deref()
        .map(|p| Effects::load_record(p, req.effects_record.as_deref()))
        .transpose()?;
    let mut dirs: Vec<PathBuf> = Vec::new();
    let mut dbs: Vec<Database> = Vec::new();
    let mut jobs: Vec<(usize, RunSpec)> = Vec::new();
    let mut warnings = Vec::new();
    let mut observed = Vec::new();
    for sc in &scenarios {
        let explicit = req.db.as_deref().or(sc.db.as_deref());
        let dir = database::locate(explicit)
            .map_err(|e| Error::Invalid(format!("scenario {}: {e}", sc.path.display())))?;
        let idx = match dirs.iter().position(|d| *d == dir) {
            Some(i) => i,
            None => {
                dbs.push(Database::load(&dir)?);
                dirs.push(dir);
                dbs.len() - 1
            }
        };
        for spec in &sc.runs {
            warnings.extend(check_run_inputs(&dbs[idx], spec, req.strict)?);
            let mut spec = spec.clone();
            if let Some(e) = &effects {
                spec.set_effects(e)?;
            }
            crate::steady::start::resolve_start(&dbs[idx], &mut spec).map_err(Error::Invalid)?;
            jobs.push((idx, spec));
            observed.push(sc.observed.clone());
        }
    }
    if req.history_every > 0 {
        // One file per run, named after it: two runs of one name (in two scenarios) would
        // overwrite each other's.
        let mut files: Vec<(String, &str)> = Vec::new();
        for (_, s) in &jobs {
            let f = history_file_name(s);
            if let Some((_, other)) = files.iter().find(|(g, _)| *g == f) {
                return Err(Error::Invalid(format!(
                    "--history: runs `{other}` and `{}` would both write {f}: give them distinct \
                     names",
                    s.name
                )));
            }
            files.push((f, &s.name));
        }
        // Histories are held in memory until written: refuse what would not fit.
        let rows: f64 = jobs
            .iter()
            .map(|(_, s)| (s.steps() / req.history_every + 1) as f64)
            .sum();
        if rows > MAX_HISTORY_ROWS as f64 {
            return Err(Error::Invalid(format!(
                "--history: {rows:.3e} rows of time history (about {:.0} MB) over {} runs: more \
                 than {MAX_HISTORY_ROWS}; record every N-th step with --history-every N",
                rows * std::mem::size_of::<crate::sim::run::HistoryRow>() as f64 / 1e6,
                jobs.len()
            )));
        }
    }
    let specs: Vec<RunSpec> = jobs.iter().map(|(_, s)| s.clone()).collect();
    let (backend, backend_line) = choose_backend(req.backend, req.history_every, &specs)?;
    Ok(RunPlan {
        dbs,
        jobs,
        backend,
        history_every: req.history_every,
        steps_per_dispatch: req.steps_per_dispatch,
        backend_line,
        warnings,
        observed,
    })
}

impl RunPlan {
    /// Simulates every run, each database's runs in one call to the backend; `warn` hears GPU
    /// fallbacks. The results are in the order of the runs.
    pub fn simulate(self, warn: &mut dyn FnMut(&str)) -> Result<Vec<(RunSpec, RunResult)>> {
        let mut results: Vec<Option<RunResult>> = vec![None; self.jobs.len()];
        for (idx, db) in self.dbs.iter().enumerate() {
            let (positions, specs): (Vec<usize>, Vec<RunSpec>) = self
                .jobs
                .iter()
                .enumerate()
                .filter(|(_, (d, _))| *d == idx)
                .map(|(p, (_, s))| (p, s.clone()))
                .unzip();
            let out = if self.history_every > 0 {
                simulate_ensemble(db, &specs, self.history_every)?
            } else {
                execution::simulate(&self.backend, db, &specs, self.steps_per_dispatch, warn)?
            };
            for (p, r) in positions.into_iter().zip(out) {
                results[p] = Some(r);
            }
        }
        self.jobs
            .into_iter()
            .zip(results)
            .map(|((_, spec), result)| {
                // Every job belongs to one database group above, so every slot was filled.
                let result = result
                    .ok_or_else(|| Error::Invalid(format!("{}: not simulated", spec.name)))?;
                Ok((spec, result))
            })
            .collect()
    }
}

/// Controls, and the initial angles of attack and sideslip, outside the tables: under
/// `strict` an error, else one warning each (the tables are then extrapolated).
pub fn check_run_inputs(db: &Database, spec: &RunSpec, strict: bool) -> Result<Vec<String>> {
    let mut out = check_controls(db, &spec.controls, strict, &spec.name)?;
    let (alpha, beta, _) = spec.initial.alpha_beta_v();
    let angles = crate::model::point::angles_outside_tables(db, alpha, beta);
    if strict && !angles.is_empty() {
        return Err(Error::Invalid(format!(
            "{}: initial {} (refused under --strict)",
            spec.name,
            angles.join("; ")
        )));
    }
    out.extend(
        angles
            .into_iter()
            .map(|m| format!("{}: initial {m}; the tables are extrapolated", spec.name)),
    );
    Ok(out)
}

/// The backend for `choice`; time histories are recorded on the CPU path only, so with
/// `history_every > 0` it is the CPU, or an error if the GPU was demanded.
fn choose_backend(
    choice: Option<BackendChoice>,
    history_every: usize,
    specs: &[RunSpec],
) -> Result<(Backend, String)> {
    let choice = BackendChoice::resolve_request(choice)?;
    if history_every == 0 {
        return execution::select_for(choice, specs);
    }
    if choice == BackendChoice::Gpu {
        return Err(Error::Invalid(
            "--history needs the CPU path; drop --backend gpu".into(),
        ));
    }
    Ok((
        Backend::Cpu,
        "backend: cpu (time histories are recorded on the CPU path)".to_owned(),
    ))
}

/// The file a run's history goes to: its name, `/` made `_`, then `.csv` (or `.mat`).
fn history_file_name(spec: &RunSpec) -> String {
    format!("{}.csv", spec.name.replace('/', "_"))
}

/// Writes a run's time history into `dir`, named after the run, as CSV or as a MAT-file
/// (the same columns).
pub fn write_history(
    dir: &Path,
    spec: &RunSpec,
    result: &RunResult,
    format: crate::output::mat::Format,
) -> Result<PathBuf> {
    let file = dir
        .join(history_file_name(spec))
        .with_extension(format.extension());
    crate::output::mat::write_rows(&file, &result.history, format)?;
    Ok(file)
}

/// `spinx synth`: the one run of `scenario` synthesized with `opts` and written to `out_dir`
/// (`measured.csv`, `run.toml`); the database is `db`, else the scenario's, else the search of
/// `database::locate`. Returns the run's description and its number of samples.
pub fn synth_scenario(
    scenario: &std::path::Path,
    out_dir: &std::path::Path,
    db: Option<&std::path::Path>,
    opts: &crate::identify::measure::SynthOptions,
) -> Result<(crate::identify::measure::RunInfo, usize)> {
    let sc = Scenario::load(scenario)?;
    if sc.runs.len() != 1 || sc.sweep.is_some() {
        return Err(Error::Invalid(format!(
            "{}: synth takes a scenario with exactly one run (it has {}{})",
            scenario.display(),
            sc.runs.len(),
            if sc.sweep.is_some() {
                " and a sweep"
            } else {
                ""
            }
        )));
    }
    let db = database::load(db.or(sc.db.as_deref()))?;
    opts.validate()?;
    let (info, m, _) = crate::identify::measure::synthesize(&db, &sc.runs[0], opts)?;
    crate::identify::measure::write_run(out_dir, &info, &m)?;
    Ok((info, m.t.len()))
}

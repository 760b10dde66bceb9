//! What a host language calls: the Python package (`python/`) reaches the library through
//! these functions, in process (coeffs, run, sweep, equilibria, discover). Requests are plain serde structs (the package sends them as
//! JSON), so every option has one name and one default here, shared with the command line.
//! Errors are the CLI's errors, word for word.

use std::collections::HashMap;
use std::path::{Path, PathBuf};
use std::sync::{Arc, Mutex};

use serde::Deserialize;
use serde_json::{Map, Value};

use crate::error::{Error, Result};
use crate::explore::execution::BackendChoice;
use crate::explore::runs::{RunRequest, plan_runs};
use crate::explore::scenario::ScenarioSource;
use crate::explore::sweep::{SweepRequest, prepare_sweep};
use crate::model::aero::{AeroOptions, Controls};
use crate::model::airframe::{Cg, Preset};
use crate::model::blending::Method;
use crate::model::coeffs::{BODY, SPLIT};
use crate::model::database::{self, Database};
use crate::model::point::{StateDeg, coefficients_at};
use crate::output::mat::Format;
use crate::sim::run::{RunResult, RunSpec};

/// The model at one state (`spinx coeffs`). Angles in deg, rates in deg/s (body axes), speed
/// in ft/s; controls in deg (rudder +TEL, ailerons and elevator +TED).
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CoeffsRequest {
    pub alpha: f64,
    pub beta: f64,
    #[serde(default)]
    pub p: f64,
    #[serde(default)]
    pub q: f64,
    #[serde(default)]
    pub r: f64,
    pub v: f64,
    #[serde(default)]
    pub rudder: f64,
    #[serde(default)]
    pub aileron_left: f64,
    #[serde(default)]
    pub aileron_right: f64,
    #[serde(default)]
    pub elevator: f64,
    /// Free-spin model preset (target, m1s9, m2s2, m2s4); default target.
    #[serde(default)]
    pub model: Option<String>,
    /// CG as [x, y, z] in percent MAC (with the free-spin model's geometry).
    #[serde(default)]
    pub cg: Option<[f64; 3]>,
    pub method: String,
    #[serde(default)]
    pub new_lookup: bool,
    #[serde(default)]
    pub symmetric_rotary: bool,
    #[serde(default)]
    pub clamp: bool,
    #[serde(default)]
    pub osc_through_zero: bool,
    /// Refuse controls outside the tables instead of warning.
    #[serde(default)]
    pub strict: bool,
    /// Database directory (else `$SPINX_DB`, `../shared/gtm-t2`, `./data/gtm-t2`).
    #[serde(default)]
    pub db: Option<PathBuf>,
}

impl CoeffsRequest {
    pub fn state(&self) -> StateDeg {
        StateDeg {
            alpha_deg: self.alpha,
            beta_deg: self.beta,
            p_deg_s: self.p,
            q_deg_s: self.q,
            r_deg_s: self.r,
            v_fps: self.v,
        }
    }
}

/// The databases loaded so far: a Python loop over `coeffs` reads the tables once. Keyed by
/// what decides the directory (the explicit path, `$SPINX_DB`, the working directory), so a
/// repeated call touches no file.
fn database(explicit: Option<&Path>) -> Result<Arc<Database>> {
    type Cache =
        HashMap<(Option<PathBuf>, Option<std::ffi::OsString>, Option<PathBuf>), Arc<Database>>;
    static CACHE: Mutex<Option<Cache>> = Mutex::new(None);
    let key = (
        explicit.map(Path::to_path_buf),
        std::env::var_os("SPINX_DB"),
        std::env::current_dir().ok(),
    );
    let mut cache = CACHE.lock().unwrap_or_else(|p| p.into_inner());
    let cache = cache.get_or_insert_with(HashMap::new);
    if let Some(db) = cache.get(&key) {
        return Ok(db.clone());
    }
    let dir = database::locate(explicit)?;
    let db = Arc::new(Database::load(&dir)?);
    cache.insert(key, db.clone());
    Ok(db)
}

/// The configuration a request names: the model options, the controls and the airframe.
fn configuration(
    req: &CoeffsRequest,
) -> Result<(AeroOptions, Controls, crate::model::airframe::Airframe)> {
    let method: Method = req.method.parse().map_err(Error::Invalid)?;
    let preset: Preset = match &req.model {
        Some(m) => m.parse().map_err(Error::Invalid)?,
        None => Preset::Target,
    };
    let mut airframe = preset.airframe();
    if let Some([x, y, z]) = req.cg {
        if ![x, y, z].iter().all(|c| c.is_finite()) {
            return Err(Error::Invalid(format!(
                "cg: [{x}, {y}, {z}]: expected three finite numbers (percent MAC)"
            )));
        }
        airframe.cg = Cg { x, y, z };
    }
    let options = AeroOptions {
        method,
        new_lookup: req.new_lookup,
        symmetric_rotary: req.symmetric_rotary,
        clamp: req.clamp,
        osc_through_zero: req.osc_through_zero,
    };
    let controls = Controls {
        rudder: req.rudder,
        aileron_left: req.aileron_left,
        aileron_right: req.aileron_right,
        elevator: req.elevator,
    };
    Ok((options, controls, airframe))
}

/// The names of what `coeffs` returns, in the order `coeffs_many` lays them out.
pub const COEFFS_KEYS: [&str; 11] = [
    BODY[0],
    BODY[1],
    BODY[2],
    BODY[3],
    BODY[4],
    BODY[5],
    SPLIT[0],
    SPLIT[1],
    SPLIT[2],
    SPLIT[3],
    "kalviste_case",
];

fn values(out: &crate::model::aero::AeroOutput) -> [f64; 11] {
    let c = out.coeffs;
    [
        c[0],
        c[1],
        c[2],
        c[3],
        c[4],
        c[5],
        out.omega_ss_hat,
        out.p_osc_hat,
        out.q_osc_hat,
        out.r_osc_hat,
        out.kalviste_case.map_or(f64::NAN, f64::from),
    ]
}

/// `CX CY CZ Cl Cm Cn` about the CG, the rate split (`omega_ss_hat p_osc_hat q_osc_hat
/// r_osc_hat`) and `kalviste_case`, with the warnings (controls or angles outside the tables).
pub fn coeffs(req: &CoeffsRequest) -> Result<(Map<String, Value>, Vec<String>)> {
    let state = req.state();
    // The state first: a bad one needs no database to be refused.
    state.check()?;
    let (options, controls, airframe) = configuration(req)?;
    let db = database(req.db.as_deref())?;
    let (out, warnings) = coefficients_at(&db, options, controls, &airframe, &state, req.strict)?;
    let mut json: Map<String, Value> = COEFFS_KEYS[..10]
        .iter()
        .zip(values(&out))
        .map(|(k, v)| (k.to_string(), v.into()))
        .collect();
    json.insert("kalviste_case".into(), out.kalviste_case.into());
    Ok((json, warnings))
}

/// `coeffs` at many states (alpha, beta, p, q, r, v each; the request's own state is
/// ignored) with the request's configuration: [`COEFFS_KEYS`]' values per state, flat (a
/// method without a Kalviste case gives NaN for it).
pub fn coeffs_many(req: &CoeffsRequest, states: &[[f64; 6]]) -> Result<(Vec<f64>, Vec<String>)> {
    let states: Vec<StateDeg> = states
        .iter()
        .map(
            |&[alpha_deg, beta_deg, p_deg_s, q_deg_s, r_deg_s, v_fps]| StateDeg {
                alpha_deg,
                beta_deg,
                p_deg_s,
                q_deg_s,
                r_deg_s,
                v_fps,
            },
        )
        .collect();
    let (options, controls, airframe) = configuration(req)?;
    let db = database(req.db.as_deref())?;
    let (out, warnings) = crate::model::point::coefficients_many(
        &db, options, controls, &airframe, &states, req.strict,
    )?;
    Ok((out.iter().flat_map(values).collect(), warnings))
}

/// A scenario given as JSON (a Python dict): TOML text, parsed as a file would be; `origin`
/// names it in messages, and a relative `db` is read against the working directory.
pub fn scenario_from_json(json: &str, origin: &str) -> Result<ScenarioSource> {
    let value: Value = serde_json::from_str(json)
        .map_err(|e| Error::Invalid(format!("{origin}: not a scenario: {e}")))?;
    if !value.is_object() {
        return Err(Error::Invalid(format!(
            "{origin}: a scenario is a dict of sections ([aero], [initial], ...), not {value}"
        )));
    }
    let toml_value = toml::Value::try_from(&value).map_err(|e| {
        Error::Invalid(format!(
            "{origin}: not a scenario: {e} (a value TOML cannot hold, such as None?)"
        ))
    })?;
    let text = toml::to_string(&toml_value)
        .map_err(|e| Error::Invalid(format!("{origin}: not a scenario: {e}")))?;
    // A bare name: its parent is empty, so a relative `db` is read against the working
    // directory.
    Ok(ScenarioSource::Text {
        origin: PathBuf::from(origin),
        text,
    })
}

/// How `run` simulates: as `spinx run`'s flags.
#[derive(Debug, Clone, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RunOptions {
    #[serde(default)]
    pub db: Option<PathBuf>,
    #[serde(default)]
    pub effects: Option<PathBuf>,
    /// With `effects`: the record of a campaign's overlay whose own values join the shared
    /// ones (`--record`).
    #[serde(default)]
    pub record: Option<String>,
    #[serde(default)]
    pub strict: bool,
    /// Record every N-th step of a time history; 0: none.
    #[serde(default)]
    pub history_every: usize,
    /// auto, gpu or cpu (default `$SPINX_BACKEND`, else auto).
    #[serde(default)]
    pub backend: Option<String>,
}

fn backend(b: &Option<String>) -> Result<Option<BackendChoice>> {
    b.as_deref()
        .map(|s| s.parse::<BackendChoice>().map_err(Error::Invalid))
        .transpose()
}

/// One run's characteristics as `spinx run --json` prints them: the characteristics, `name`,
/// `method` and, if it diverged, `divergence`.
pub fn run_json(spec: &RunSpec, r: &RunResult) -> Result<Value> {
    let mut obj = serde_json::to_value(r.characteristics)
        .map_err(|e| Error::Invalid(format!("{}: {e}", spec.name)))?;
    obj["name"] = Value::String(spec.name.clone());
    obj["method"] = Value::String(spec.aero.method.name().into());
    if let Some(why) = &r.divergence {
        obj["divergence"] = Value::String(why.clone());
    }
    if let Some(first) = spec.schedule.entries.first() {
        use crate::sim::recovery::RecoveryOutcome;
        let cells = RecoveryOutcome::cells(r.recovery.as_ref(), &first.describe(), spec.scale);
        for (name, c) in RecoveryOutcome::COLUMNS.iter().zip(cells) {
            obj[*name] = c.json();
        }
    }
    Ok(obj)
}

/// What `run` gives back: each run's characteristics (with `history_csv`, the history as the
/// CSV `spinx run --history` writes, if one was asked for), the warnings and the backend line.
pub struct RunOutcome {
    pub runs: Vec<Value>,
    pub warnings: Vec<String>,
    pub backend_line: String,
}

/// Simulates every run of `sources` (`spinx run`).
pub fn run(sources: Vec<ScenarioSource>, opts: &RunOptions) -> Result<RunOutcome> {
    let req = RunRequest {
        scenarios: sources,
        db: opts.db.clone(),
        effects_file: opts.effects.clone(),
        effects_record: opts.record.clone(),
        strict: opts.strict,
        history_every: opts.history_every,
        backend: backend(&opts.backend)?,
        steps_per_dispatch: crate::gpu::DEFAULT_STEPS_PER_DISPATCH,
    };
    let plan = plan_runs(&req)?;
    let mut warnings = plan.warnings.clone();
    let backend_line = plan.backend_line.clone();
    let results = plan.simulate(&mut |m| warnings.push(m.to_owned()))?;
    let mut runs = Vec::with_capacity(results.len());
    for (spec, r) in &results {
        let mut obj = run_json(spec, r)?;
        if opts.history_every > 0 {
            let text = crate::output::mat::csv_text(&r.history)?;
            obj["history_csv"] = Value::String(String::from_utf8_lossy(&text).into_owned());
        }
        runs.push(obj);
    }
    Ok(RunOutcome {
        runs,
        warnings,
        backend_line,
    })
}

/// How `sweep` runs: as `spinx sweep`'s flags.
#[derive(Debug, Clone, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SweepOptions {
    /// The output directory (required here: the Python package passes a temporary one).
    pub out: PathBuf,
    #[serde(default)]
    pub db: Option<PathBuf>,
    /// `K/N` or `auto`.
    #[serde(default)]
    pub shard: Option<String>,
    #[serde(default)]
    pub resume: bool,
    #[serde(default)]
    pub strict: bool,
    #[serde(default)]
    pub effects: Option<PathBuf>,
    /// With `effects`: the record of a campaign's overlay whose own values join the shared
    /// ones (`--record`).
    #[serde(default)]
    pub record: Option<String>,
    #[serde(default)]
    pub backend: Option<String>,
    #[serde(default)]
    pub max_runs: Option<u64>,
    /// `duration` or `settled`.
    #[serde(default)]
    pub stop: Option<String>,
    #[serde(default)]
    pub batch: Option<usize>,
    /// `csv` or `mat` (results.mat too).
    #[serde(default)]
    pub format: Option<String>,
}

/// What `sweep` gives back: where `results.csv` is, the warnings and the backend line.
pub struct SweepOutcome {
    pub results_csv: PathBuf,
    pub warnings: Vec<String>,
    pub backend_line: String,
}

/// Runs the sweep of `source` (`spinx sweep`).
pub fn sweep(source: ScenarioSource, opts: &SweepOptions) -> Result<SweepOutcome> {
    let mut req = SweepRequest::new(source);
    req.out = Some(opts.out.clone());
    req.db = opts.db.clone();
    req.shard = opts
        .shard
        .as_deref()
        .map(|s| s.parse().map_err(|e| Error::Invalid(format!("shard: {e}"))))
        .transpose()?;
    req.resume = opts.resume;
    req.strict = opts.strict;
    req.effects_file = opts.effects.clone();
    req.effects_record = opts.record.clone();
    req.backend = backend(&opts.backend)?;
    req.max_runs = opts.max_runs;
    req.batch = opts.batch;
    req.stop = opts
        .stop
        .as_deref()
        .map(|w| {
            crate::sim::settle::Stop::parse(w).ok_or_else(|| {
                Error::Invalid(format!("stop: `{w}`: expected `duration` or `settled`"))
            })
        })
        .transpose()?;
    req.format = match opts.format.as_deref() {
        None => Format::Csv,
        Some(f) => Format::parse(f)?,
    };
    let prepared = prepare_sweep(&req)?;
    let mut warnings = prepared.warnings.clone();
    let backend_line = prepared.backend_line.clone();
    prepared.run(&mut |m| warnings.push(m.to_owned()))?;
    Ok(SweepOutcome {
        results_csv: prepared.out.join("results.csv"),
        warnings,
        backend_line,
    })
}

/// How `equilibria` searches: as `spinx equilibria`'s flags; `out` is required here (the
/// Python package passes a temporary directory).
#[derive(Debug, Clone, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct EquilibriaOptions {
    pub out: PathBuf,
    #[serde(default)]
    pub db: Option<PathBuf>,
    /// Continue each steady spin over this key (`--continue KEY --from A --to B --step S`).
    #[serde(default)]
    pub continuation: Option<(String, f64, f64, f64)>,
    /// With a continuation: continue the periodic orbits the runs reach at either end too
    /// (`cycles.csv` in `out`).
    #[serde(default)]
    pub cycles: bool,
}

/// The files `equilibria` wrote: `equilibria.csv`, and `branch.csv` under a continuation.
pub struct EquilibriaOutcome {
    pub equilibria_csv: PathBuf,
    pub branch_csv: Option<PathBuf>,
    pub warnings: Vec<String>,
}

/// A scenario as a file: a text source is written into `dir` (as `scenario.toml`).
fn as_file(source: ScenarioSource, dir: &Path) -> Result<PathBuf> {
    match source {
        ScenarioSource::File(p) => Ok(p),
        ScenarioSource::Text { text, .. } => {
            let p = dir.join("scenario.toml");
            crate::output::write_atomic(&p, |w| w.write_all(text.as_bytes()))?;
            Ok(p)
        }
    }
}

/// The steady spins of every run of `source` (`spinx equilibria`), and their branches.
pub fn equilibria(source: ScenarioSource, opts: &EquilibriaOptions) -> Result<EquilibriaOutcome> {
    use crate::explore::equilibria::{ContinueRequest, EquilibriaRequest};
    let scenario = as_file(source, &opts.out)?;
    let req = EquilibriaRequest {
        scenario,
        db: opts.db.clone(),
        continuation: opts
            .continuation
            .clone()
            .map(|(key, from, to, step)| ContinueRequest {
                key,
                from,
                to,
                step,
            }),
        overlay: None,
        out: Some(opts.out.clone()),
        no_cycles: !opts.cycles,
        cycles_at: Vec::new(),
        progress: Default::default(),
    };
    let out = crate::explore::equilibria::equilibria(&req)?;
    Ok(EquilibriaOutcome {
        equilibria_csv: opts.out.join("equilibria.csv"),
        branch_csv: req
            .continuation
            .as_ref()
            .map(|_| opts.out.join("branch.csv")),
        warnings: out.warnings,
    })
}

/// How `periodic` analyses: as `spinx periodic`'s flags; `out` is required here (the Python
/// package passes a temporary directory).
#[derive(Debug, Clone, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PeriodicOptions {
    pub out: PathBuf,
    #[serde(default)]
    pub db: Option<PathBuf>,
    /// RK4 steps of an orbit per step of the run (`--substeps`).
    #[serde(default)]
    pub substeps: Option<usize>,
}

/// What `periodic` wrote: `periodic.csv`, and what to warn of.
pub struct PeriodicOutcome {
    pub periodic_csv: PathBuf,
    pub warnings: Vec<String>,
}

/// The attractor and periodic orbit of every run of `source` (`spinx periodic`).
pub fn periodic(source: ScenarioSource, opts: &PeriodicOptions) -> Result<PeriodicOutcome> {
    let scenario = as_file(source, &opts.out)?;
    let req = crate::explore::periodic::PeriodicRequest {
        scenario,
        db: opts.db.clone(),
        out: Some(opts.out.clone()),
        substeps: opts.substeps,
    };
    let out = crate::explore::periodic::periodic(&req)?;
    Ok(PeriodicOutcome {
        periodic_csv: opts.out.join("periodic.csv"),
        warnings: out.warnings,
    })
}

/// How `boundaries` runs: as `spinx boundaries`'s flags.
#[derive(Debug, Clone, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BoundariesOptions {
    pub out: PathBuf,
    #[serde(default)]
    pub db: Option<PathBuf>,
    /// The grid key continued along (`--along`).
    pub along: String,
    /// The grid key at each of whose values it is continued (`--over`).
    pub over: String,
    /// RK4 steps of an orbit per step of the run (`--substeps`).
    #[serde(default)]
    pub substeps: Option<usize>,
}

/// What `boundaries` wrote: `boundaries.csv`, `stable.csv`, and what to warn of.
pub struct BoundariesOutcome {
    pub boundaries_csv: PathBuf,
    pub stable_csv: PathBuf,
    pub warnings: Vec<String>,
}

/// A map scenario's predicted mode boundaries (`spinx boundaries`).
pub fn boundaries(source: ScenarioSource, opts: &BoundariesOptions) -> Result<BoundariesOutcome> {
    crate::output::create_dir(&opts.out)?;
    let scenario = as_file(source, &opts.out)?;
    let req = crate::explore::boundaries::BoundariesRequest {
        scenario,
        db: opts.db.clone(),
        along: opts.along.clone(),
        over: opts.over.clone(),
        out: opts.out.clone(),
        substeps: opts.substeps,
        progress: Default::default(),
    };
    let out = crate::explore::boundaries::boundaries(&req)?;
    Ok(BoundariesOutcome {
        boundaries_csv: opts.out.join("boundaries.csv"),
        stable_csv: opts.out.join("stable.csv"),
        warnings: out.warnings,
    })
}

/// How `discover` reads and tests: as `spinx discover`'s flags.
#[derive(Debug, Clone, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DiscoverOptions {
    #[serde(default)]
    pub db: Option<PathBuf>,
    /// The baseline blending method (default: chosen with the discovery).
    #[serde(default)]
    pub method: Option<String>,
    /// Where the reports go (default `RUN_DIR/discover`).
    #[serde(default)]
    pub out: Option<PathBuf>,
    /// A campaign's scope overrides and limits: `--per-record`, `--shared`, `--max-effects`,
    /// `--suggest`.
    #[serde(default)]
    pub per_record: Vec<String>,
    #[serde(default)]
    pub shared: Vec<String>,
    #[serde(default)]
    pub max_effects: Option<usize>,
    #[serde(default)]
    pub suggest: usize,
}

/// `spinx discover` on measured run directories: each run's `report.json`, as written, and
/// the notes on how the records were read.
pub fn discover(
    run_dirs: Vec<PathBuf>,
    opts: &DiscoverOptions,
) -> Result<(Vec<Value>, Vec<String>)> {
    use crate::identify::discover::{Criterion, DiscoverRequest, discover_dirs};
    let method = opts
        .method
        .as_deref()
        .map(|m| m.parse::<Method>().map_err(Error::Invalid))
        .transpose()?;
    let req = DiscoverRequest {
        run_dirs,
        reduce: crate::identify::measure::ReduceOptions::default(),
        db: opts.db.clone(),
        method,
        out: opts.out.clone(),
        criterion: Criterion::default(),
    };
    let campaign_only = !opts.per_record.is_empty()
        || !opts.shared.is_empty()
        || opts.max_effects.is_some()
        || opts.suggest > 0;
    if req.run_dirs.len() == 1 && campaign_only {
        return Err(Error::Invalid(
            "per_record, shared, max_effects and suggest work on a campaign: give two or more \
             run directories"
                .into(),
        ));
    }
    if req.run_dirs.len() > 1 {
        use crate::identify::discover::{CampaignOptions, Effect, Scope};
        let mut scopes = Vec::new();
        for (list, scope) in [
            (&opts.per_record, Scope::PerRecord),
            (&opts.shared, Scope::Shared),
        ] {
            for name in list {
                let e: Effect = name.parse().map_err(Error::Invalid)?;
                if scopes.iter().any(|(x, s)| *x == e && *s != scope) {
                    return Err(Error::Invalid(format!(
                        "{e} is in both per_record and shared: give each effect one scope"
                    )));
                }
                scopes.push((e, scope));
            }
        }
        let max_effects = opts
            .max_effects
            .unwrap_or(CampaignOptions::default().max_effects);
        if !(1..=8).contains(&max_effects) {
            return Err(Error::Invalid(format!(
                "max_effects = {max_effects}: must be 1 to 8 (the catalog's size)"
            )));
        }
        // A campaign: one report for all the records.
        let found = crate::identify::discover::discover_campaign_dirs(
            &req,
            &CampaignOptions {
                max_effects,
                scopes,
                suggest: opts.suggest,
                ..CampaignOptions::default()
            },
        )?;
        let p = found.out.join("report.json");
        let text = std::fs::read_to_string(&p).map_err(|e| Error::io(&p, e))?;
        let report = serde_json::from_str(&text)
            .map_err(|e| Error::Invalid(format!("{}: {e}", p.display())))?;
        return Ok((vec![report], found.notes));
    }
    let found = discover_dirs(&req)?;
    let mut reports = Vec::new();
    let mut notes = Vec::new();
    for r in &found.runs {
        let p = r.out.join("report.json");
        let text = std::fs::read_to_string(&p).map_err(|e| Error::io(&p, e))?;
        reports.push(
            serde_json::from_str(&text)
                .map_err(|e| Error::Invalid(format!("{}: {e}", p.display())))?,
        );
        notes.extend(r.notes.iter().cloned());
    }
    Ok((reports, notes))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_scenario_dict_reads_as_its_toml_would() {
        let s = scenario_from_json(
            r#"{"name": "d", "aero": {"method": "hykal"}, "run": {"duration_s": 2}}"#,
            "<dict>",
        )
        .unwrap();
        let ScenarioSource::Text { text, .. } = &s else {
            panic!("not text")
        };
        assert!(
            text.contains("[aero]") && text.contains("method = \"hykal\""),
            "{text}"
        );
        let e = scenario_from_json("[1, 2]", "<dict>").unwrap_err();
        assert!(e.to_string().contains("<dict>"), "{e}");
        let e = scenario_from_json(r#"{"aero": {"method": null}}"#, "<dict>").unwrap_err();
        assert!(e.to_string().contains("<dict>"), "{e}");
    }

    #[test]
    fn a_bad_coefficient_request_names_what_is_wrong() {
        let req: CoeffsRequest =
            serde_json::from_str(r#"{"alpha": 40, "beta": 0, "v": 100, "method": "nosuch"}"#)
                .unwrap();
        let e = coeffs(&req).unwrap_err().to_string();
        assert!(e.contains("nosuch"), "{e}");
        let req: CoeffsRequest =
            serde_json::from_str(r#"{"alpha": 40, "beta": 0, "v": -1, "method": "hykal"}"#)
                .unwrap();
        assert!(coeffs(&req).is_err());
    }
}

//! `spinx periodic`: what each run of a scenario settles into (steady, periodic after k
//! section returns, torus, chaos) and the periodic orbit it reached, solved by shooting, with
//! its Floquet multipliers (`steady::attractor`, `steady::periodic`).

use std::path::{Path, PathBuf};

use rayon::prelude::*;
use serde_json::{Value, json};

use crate::error::{Error, Result};
use crate::explore::runs::check_run_inputs;
use crate::explore::scenario::Scenario;
use crate::model::database::{self, Database};
use crate::sim::run::RunSpec;
use crate::steady::attractor::{Analysis, AttractorRules, analyse_run_from};
use crate::steady::periodic::Orbit;
use crate::steady::plant::Plant;

/// The most substeps an orbit may be asked for (its step is the run's over them).
pub const MAX_SUBSTEPS: usize = 64;

/// What `spinx periodic` was asked.
#[derive(Debug, Clone, Default)]
pub struct PeriodicRequest {
    pub scenario: PathBuf,
    pub db: Option<PathBuf>,
    /// Write periodic.csv here.
    pub out: Option<PathBuf>,
    /// RK4 steps of an orbit per step of the run (None: the default, 16).
    pub substeps: Option<usize>,
}

/// One run's attractor.
#[derive(Debug, Clone)]
pub struct CasePeriodic {
    pub spec: RunSpec,
    pub analysis: Analysis,
}

/// The answer, and what was written.
#[derive(Debug, Clone)]
pub struct PeriodicOutput {
    pub cases: Vec<CasePeriodic>,
    pub warnings: Vec<String>,
    pub files: Vec<PathBuf>,
}

/// The JSON object of an orbit (the output contract): its `returns`, period, alpha range and
/// means, multipliers and stability.
pub fn orbit_json(o: &Orbit) -> Value {
    serde_json::to_value(o).unwrap_or(Value::Null)
}

/// The `--json` object of one run: its name, `attractor`, the fields of the orbit it reached
/// (null where it reached none), the evidence, and the period-1 orbit nearby where there is
/// one beside the attractor.
pub fn periodic_json(case: &str, a: &Analysis) -> Value {
    let mut v = json!({
        "case": case,
        "attractor": a.attractor.name(),
        "section_alpha_deg": a.section_alpha_deg,
        "evidence": a.evidence,
        "period_1": a.period_1.as_ref().map(orbit_json),
    });
    let fields = a
        .orbit
        .as_ref()
        .map(orbit_json)
        .unwrap_or_else(|| json!({}));
    if let (Value::Object(m), Value::Object(f)) = (&mut v, fields) {
        // The section is the run's, orbit or not.
        for k in ORBIT_COLUMNS.iter().filter(|k| **k != "section_alpha_deg") {
            m.insert((*k).to_owned(), f.get(*k).cloned().unwrap_or(Value::Null));
        }
    }
    v
}

/// The fields of an orbit in periodic.csv, in order: those of [`orbit_json`].
pub const ORBIT_COLUMNS: [&str; 17] = [
    "returns",
    "period_s",
    "alpha_min_deg",
    "alpha_mean_deg",
    "alpha_max_deg",
    "beta_mean_deg",
    "spin_rate_hat",
    "v_fps",
    "sec_per_turn",
    "direction",
    "multipliers",
    "max_multiplier",
    "trivial_multiplier_error",
    "stable",
    "residual",
    "step_s",
    "section_alpha_deg",
];

/// The CSV cells of an orbit (empty cells where there is none).
pub fn orbit_cells(o: Option<&Orbit>) -> Vec<String> {
    crate::output::json_cells(&o.map(orbit_json).unwrap_or(Value::Null), &ORBIT_COLUMNS)
}

/// periodic.csv: one row per orbit found: the run, its attractor, which orbit (`attractor`,
/// or `period_1` nearby), [`ORBIT_COLUMNS`]; a run with no orbit has one row with the orbit's
/// cells empty.
pub fn write_periodic_csv(path: &Path, cases: &[CasePeriodic]) -> Result<()> {
    crate::output::write_atomic(path, |w| {
        let mut c = csv::Writer::from_writer(w);
        let header: Vec<&str> = ["case", "method", "attractor", "orbit"]
            .into_iter()
            .chain(ORBIT_COLUMNS)
            .collect();
        c.write_record(&header)?;
        for case in cases {
            let a = &case.analysis;
            let mut rows: Vec<(&str, Option<&Orbit>)> = Vec::new();
            if let Some(o) = &a.orbit {
                rows.push(("attractor", Some(o)));
            }
            if let Some(o) = &a.period_1 {
                rows.push(("period_1", Some(o)));
            }
            if rows.is_empty() {
                rows.push(("", None));
            }
            for (which, o) in rows {
                let mut r = vec![
                    case.spec.name.clone(),
                    case.spec.aero.method.name().to_owned(),
                    a.attractor.name().to_owned(),
                    which.to_owned(),
                ];
                r.extend(orbit_cells(o));
                c.write_record(&r)?;
            }
        }
        c.flush()
    })
}

/// Analyses and writes what was asked.
pub fn periodic(req: &PeriodicRequest) -> Result<PeriodicOutput> {
    let sc = Scenario::load(&req.scenario)?;
    let explicit = req.db.as_deref().or(sc.db.as_deref());
    let dir = database::locate(explicit)
        .map_err(|e| Error::Invalid(format!("scenario {}: {e}", sc.path.display())))?;
    let db = Database::load(&dir)?;
    periodic_in(req, &db)
}

/// The attractor rules of a request: `substeps` checked.
pub fn rules_of(substeps: Option<usize>) -> Result<AttractorRules> {
    let mut rules = AttractorRules::default();
    if let Some(n) = substeps {
        if n == 0 || n > MAX_SUBSTEPS {
            return Err(Error::Invalid(format!(
                "--substeps: must be 1 to {MAX_SUBSTEPS}, got {n}"
            )));
        }
        rules.substeps = n;
    }
    Ok(rules)
}

/// The attractor of one run (its start solved for, if it is an equilibrium start).
pub fn analyse_run(db: &Database, spec: &RunSpec, rules: &AttractorRules) -> Result<Analysis> {
    let mut spec = spec.clone();
    crate::steady::start::resolve_start(db, &mut spec).map_err(Error::Invalid)?;
    let s0 = spec
        .initial
        .state()
        .ok_or_else(|| Error::Invalid(format!("{}: the run has no initial state", spec.name)))?;
    Ok(analyse_run_from(
        &Plant::new(spec.aero_model(db)?, &spec),
        &spec,
        s0,
        spec.duration_s,
        rules,
    ))
}

/// The `attractor` and `returns` cells of a sweep's row (`[sweep] attractor = true`): the
/// run's attractor as `spinx periodic` classifies it, over the row's own window (the last
/// `window_s` before `t_end_s`), simulated again on the CPU in f64 whichever backend made the
/// row. `returns` is the period in section returns of a periodic attractor. Both are empty
/// where the run made no stalled rotation to classify (none, spiral dive, divergent, no
/// start). It costs about ten runs' time per spin (the orbit solve, and for returns that
/// never repeat the Lyapunov exponent), hence the option.
pub fn attractor_cells(
    model: &crate::model::aero::AeroModel,
    spec: &RunSpec,
    result: &crate::sim::run::RunResult,
) -> [String; 2] {
    use crate::sim::spin::Mode;
    let classified = matches!(
        result.characteristics.mode,
        Mode::Oscillatory | Mode::SteepNonoscillatory | Mode::Flat | Mode::Erratic
    );
    let Some(s0) = spec.initial.state().filter(|_| classified) else {
        return [String::new(), String::new()];
    };
    let t_end = result.steps as f64 * spec.dt_s;
    let plant = Plant::new(model.clone(), spec);
    let a = analyse_run_from(&plant, spec, s0, t_end, &AttractorRules::default());
    let returns = match (a.attractor, &a.orbit) {
        (crate::steady::attractor::Attractor::Periodic, Some(o)) => o.returns.to_string(),
        _ => String::new(),
    };
    [a.attractor.name().to_owned(), returns]
}

/// As [`periodic`], with the database given.
pub fn periodic_in(req: &PeriodicRequest, db: &Database) -> Result<PeriodicOutput> {
    let sc = Scenario::load(&req.scenario)?;
    let rules = rules_of(req.substeps)?;
    let mut warnings = Vec::new();
    if sc.sweep.is_some() {
        warnings.push(format!(
            "{}: a sweep: `spinx periodic` analyses its {} case(s) at their own values, not the \
             sweep's runs",
            sc.path.display(),
            sc.runs.len()
        ));
    }
    for spec in &sc.runs {
        warnings.extend(check_run_inputs(db, spec, false)?);
    }
    let cases = sc
        .runs
        .par_iter()
        .map(|spec| {
            Ok(CasePeriodic {
                spec: spec.clone(),
                analysis: analyse_run(db, spec, &rules)?,
            })
        })
        .collect::<Result<Vec<_>>>()?;
    let mut files = Vec::new();
    if let Some(out) = &req.out {
        crate::output::create_dir(out)?;
        let p = out.join("periodic.csv");
        write_periodic_csv(&p, &cases)?;
        files.push(p);
    }
    Ok(PeriodicOutput {
        cases,
        warnings,
        files,
    })
}

//! `spinx equilibria`: the steady spins of a scenario's runs, their stability, and their
//! continuation over a scenario key named as sweep axes are (MODEL.md section 11).

use std::path::{Path, PathBuf};

use serde_json::{Value, json};

use crate::error::{Error, Result};
use crate::explore::axes::{AXIS_KEYS, AxisValue, apply};
use crate::explore::runs::check_run_inputs;
use crate::explore::scenario::Scenario;
use crate::explore::stream::{Heartbeat, ProgressStyle};
use crate::model::database::{self, Database};
use crate::sim::run::RunSpec;
use crate::sim::spin::{Mode, ModeThresholds};
use crate::steady::continuation::{Branch, ContinuationSpec, continue_branch};
use crate::steady::cycles::{
    CycleBranch, CycleSpec, HOPF_FIRST_AMPLITUDE_DEG, continue_cycle, continue_from_hopf,
};
use crate::steady::plant::{Plant, PlantMemo};
use crate::steady::search::{Found, Search, StartGrid, find_all, same};

/// The most points a continuation may be asked for (range over step).
pub const MAX_CONTINUATION_POINTS: f64 = 100_000.0;

/// `--continue KEY --from A --to B --step S`.
#[derive(Debug, Clone, PartialEq)]
pub struct ContinueRequest {
    pub key: String,
    pub from: f64,
    pub to: f64,
    pub step: f64,
}

impl ContinueRequest {
    /// Steps of `step` from `from` to `to`, rounded up: the unit of each branch's point budget.
    fn steps(&self) -> usize {
        ((self.to - self.from).abs() / self.step).ceil() as usize
    }

    /// The range as (low, high), where every branch must stay.
    fn bounds(&self) -> (f64, f64) {
        (self.from.min(self.to), self.from.max(self.to))
    }
}

/// What `spinx equilibria` was asked.
#[derive(Debug, Clone, Default)]
pub struct EquilibriaRequest {
    pub scenario: PathBuf,
    pub db: Option<PathBuf>,
    pub continuation: Option<ContinueRequest>,
    /// A sweep's results.csv over the same key, drawn on the diagram.
    pub overlay: Option<PathBuf>,
    pub out: Option<PathBuf>,
    /// With --continue: skip the periodic orbits (`--no-cycles`).
    pub no_cycles: bool,
    /// With --continue: parameter values inside the range where the runs' periodic orbits
    /// start cycle branches too (`--cycles-at`), besides the two ends.
    pub cycles_at: Vec<f64>,
    /// Progress lines of a continuation on stderr (hidden for a library caller).
    pub progress: ProgressStyle,
}

/// The steady spins of one run of the scenario.
#[derive(Debug, Clone)]
pub struct CaseEquilibria {
    pub spec: RunSpec,
    pub search: Search,
    /// The branches through them (with --continue).
    pub branches: Vec<Branch>,
    /// The branches of periodic orbits the runs reach at either end (with --continue).
    pub cycles: Vec<CycleBranch>,
}

/// The answer, and what was written.
#[derive(Debug, Clone)]
pub struct EquilibriaOutput {
    pub cases: Vec<CaseEquilibria>,
    pub warnings: Vec<String>,
    pub files: Vec<PathBuf>,
    /// The start grid, described (said when nothing is found).
    pub starts: String,
}

/// The `--json` object of one steady spin (the output contract), with its run's name; `kind`
/// by the run's thresholds `th` (a spin, or a spiral dive below the stall threshold).
pub fn found_json(case: &str, f: &Found, th: &ModeThresholds) -> Value {
    let s = &f.spin;
    let (stable, max_re, eig, dep) = match &f.stability {
        Some(st) => (
            json!(st.stable),
            json!(st.max_re()),
            json!(st.eigenvalues),
            serde_json::to_value(&st.departures).unwrap_or(Value::Null),
        ),
        None => (Value::Null, Value::Null, Value::Null, Value::Null),
    };
    json!({
        "case": case,
        "alpha_deg": s.alpha_deg,
        "beta_deg": s.beta_deg,
        "spin_rate_hat": s.spin_rate_hat,
        "direction": s.direction,
        "kind": s.kind(th),
        "v_fps": s.v_fps,
        "sec_per_turn": s.sec_per_turn,
        "p_deg_s": s.p_deg_s,
        "q_deg_s": s.q_deg_s,
        "r_deg_s": s.r_deg_s,
        "theta_deg": s.theta_deg,
        "phi_deg": s.phi_deg,
        "path_from_vertical_deg": s.path_from_vertical_deg,
        "helix_radius_ft": s.helix_radius_ft,
        "stable": stable,
        "max_re": max_re,
        "eigenvalues": eig,
        "departures": dep,
        "residual": s.residual,
    })
}

/// The keys a steady spin does not depend on: the launch state picks which spin a run enters,
/// not where the spins are.
const LAUNCH_KEYS: &str = "initial.";

/// Checks `--continue`: a known numeric key that moves a steady spin, finite ends that
/// differ, a positive step no larger than the range, not too many points, and a range that
/// stays in the control tables somewhere; each message names the flag. Returns the warnings
/// (a range partly outside the tables).
pub(crate) fn check_continuation(
    c: &ContinueRequest,
    base: &RunSpec,
    db: &Database,
) -> Result<Vec<String>> {
    if !crate::explore::axes::is_axis_key(&c.key) {
        return Err(Error::Invalid(format!(
            "--continue: unknown key `{}` (known: {})",
            c.key,
            AXIS_KEYS.iter().map(|k| k.0).collect::<Vec<_>>().join(", ")
        )));
    }
    for (flag, v) in [("--from", c.from), ("--to", c.to), ("--step", c.step)] {
        if !v.is_finite() {
            return Err(Error::Invalid(format!(
                "{flag}: must be a finite number, got {v}"
            )));
        }
    }
    if c.key.starts_with(LAUNCH_KEYS) {
        return Err(Error::Invalid(format!(
            "--continue {}: a steady spin does not depend on the launch state (it only picks \
             which spin a run enters), so its branches would be flat; continue a control, CG, \
             airframe, aero or effects key",
            c.key
        )));
    }
    if c.from == c.to {
        return Err(Error::Invalid(format!(
            "--from and --to are both {}: give a range",
            c.from
        )));
    }
    if c.step <= 0.0 {
        return Err(Error::Invalid(format!(
            "--step: must be positive, got {}",
            c.step
        )));
    }
    let range = (c.to - c.from).abs();
    if c.step > range {
        return Err(Error::Invalid(format!(
            "--step {}: larger than the range {}..{} ({range}); a branch needs several points \
             (try --step {})",
            c.step,
            c.from,
            c.to,
            crate::error::number(range / 20.0)
        )));
    }
    let n = range / c.step;
    if n > MAX_CONTINUATION_POINTS {
        return Err(Error::Invalid(format!(
            "--step {}: {n:.0} points over {}..{}, more than {MAX_CONTINUATION_POINTS}",
            c.step, c.from, c.to
        )));
    }
    for v in [c.from, c.to] {
        let mut s = base.clone();
        apply(&mut s, &c.key, &AxisValue::Num(v))
            .map_err(|e| Error::Invalid(format!("--continue {}: {e}", c.key)))?;
    }
    // Where the key moves a control: a range entirely past the control tables would be
    // extrapolation only (and far outside, minutes of a corrector that cannot converge).
    const SAMPLES: usize = 101;
    let mut outside = Vec::new();
    for i in 0..SAMPLES {
        let v = c.from + (c.to - c.from) * i as f64 / (SAMPLES - 1) as f64;
        let mut s = base.clone();
        apply(&mut s, &c.key, &AxisValue::Num(v)).map_err(Error::Invalid)?;
        let w = crate::model::controls::check_controls(db, &s.controls, false, &s.name)?;
        outside.push(w.first().map(|m| format!("at {v}: {m}")));
    }
    if let Some(Some(first)) = outside
        .iter()
        .all(Option::is_some)
        .then(|| outside[0].clone())
    {
        return Err(Error::Invalid(format!(
            "--continue {} from {} to {}: every point lies outside the control tables \
             ({first}); choose a range that meets them",
            c.key, c.from, c.to
        )));
    }
    let mut warnings = Vec::new();
    if outside.iter().any(Option::is_some) {
        warnings.push(format!(
            "--continue {} from {} to {}: part of the range lies outside the control tables, \
             where the branches extrapolate them",
            c.key, c.from, c.to
        ));
    }
    Ok(warnings)
}

/// The plant of `spec` with `key` set to `lambda` (or `spec` itself without a key).
pub fn plant_at(
    db: &Database,
    spec: &RunSpec,
    key: Option<&str>,
    lambda: f64,
) -> std::result::Result<Plant, String> {
    let mut s = spec.clone();
    if let Some(k) = key {
        apply(&mut s, k, &AxisValue::Num(lambda))?;
    }
    let m = s.aero_model(db).map_err(|e| e.to_string())?;
    Ok(Plant::new(m, &s))
}

/// The plants of `spec` over `key`, kept for the last few values (`PlantMemo`), each build
/// ticking `beat`.
fn family_of<'a>(
    db: &'a Database,
    spec: &'a RunSpec,
    key: &'a str,
    beat: &'a Heartbeat,
) -> PlantMemo<impl Fn(f64) -> std::result::Result<Plant, String> + 'a> {
    PlantMemo::new(move |l: f64| {
        beat.tick(key, l);
        plant_at(db, spec, Some(key), l)
    })
}

/// Continues every steady spin found at both ends of the range, each branch once: a start
/// that lies on a branch already traced is skipped.
pub(crate) fn branches(
    db: &Database,
    spec: &RunSpec,
    c: &ContinueRequest,
    style: ProgressStyle,
) -> Result<Vec<Branch>> {
    let run_name = spec.name.clone();
    let beat = Heartbeat::new(style, format!("{run_name}: steady-spin branches"));
    let memo = family_of(db, spec, &c.key, &beat);
    let family = |l: f64| memo.get(l);
    let steps = c.steps();
    let mut out: Vec<Branch> = Vec::new();
    for (from, to) in [(c.from, c.to), (c.to, c.from)] {
        let plant = family(from).map_err(Error::Invalid)?;
        let found = find_all(&plant, &StartGrid::default()).found;
        for f in found {
            let traced = out.iter().any(|b| {
                b.points
                    .iter()
                    .any(|p| p.lambda == from && same(&p.found.z, &f.z))
            });
            if traced {
                continue;
            }
            let spec = ContinuationSpec {
                from,
                to,
                step: c.step,
                max_points: 20 * steps + 100,
            };
            let b = continue_branch(&family, f.z, &spec);
            beat.line(&format!(
                "{}: steady-spin branch {} from {} = {from}: {} points; {}",
                run_name,
                out.len(),
                c.key,
                b.points.len(),
                b.end
            ));
            out.push(b);
        }
    }
    Ok(out)
}

/// Continues the periodic orbits the run reaches at both ends of the range and at the values
/// `at` inside it (the attractor's orbit, or the period-1 orbit a torus or chaos circles), each
/// branch once: a start whose orbit a branch already passed through is skipped. From an end
/// the branch heads for the other; from inside, one branch heads each way.
pub(crate) fn cycle_branches(
    db: &Database,
    spec: &RunSpec,
    c: &ContinueRequest,
    at: &[f64],
    rules: &crate::steady::attractor::AttractorRules,
    warnings: &mut Vec<String>,
    style: ProgressStyle,
) -> Result<Vec<CycleBranch>> {
    let beat = Heartbeat::new(style, format!("{}: cycle branches", spec.name));
    let memo = family_of(db, spec, &c.key, &beat);
    let family = |l: f64| memo.get(l);
    let steps = c.steps();
    let (lo, hi) = c.bounds();
    let mut starts: Vec<(f64, Vec<f64>)> = vec![(c.from, vec![c.to]), (c.to, vec![c.from])];
    starts.extend(at.iter().map(|&v| (v, vec![c.to, c.from])));
    let mut out: Vec<CycleBranch> = Vec::new();
    for (from, towards) in starts {
        let mut s = spec.clone();
        apply(&mut s, &c.key, &AxisValue::Num(from)).map_err(Error::Invalid)?;
        // A start that cannot be resolved here (a periodic start whose launch settles steady)
        // starts no branch, as a run that reaches no orbit does.
        let a = match crate::explore::periodic::analyse_run(db, &s, rules) {
            Ok(a) => a,
            Err(e) => {
                warnings.push(format!(
                    "{}: at {} = {from}: {e}: no cycle branch starts there",
                    s.name, c.key
                ));
                continue;
            }
        };
        let Some(orbit) = a.orbit.or(a.period_1) else {
            warnings.push(format!(
                "{}: at {} = {from} the run reaches no periodic orbit ({}): no cycle branch \
                 starts there",
                s.name,
                c.key,
                a.attractor.name()
            ));
            continue;
        };
        let traced = out.iter().any(|b| {
            b.points.iter().any(|p| {
                (p.lambda - from).abs() <= 1e-9 * (1.0 + from.abs())
                    && p.orbit.returns == orbit.returns
                    && (p.orbit.alpha_mean_deg - orbit.alpha_mean_deg).abs() < 1e-3
                    && (p.orbit.period_s - orbit.period_s).abs() < 1e-4
            })
        });
        if traced {
            continue;
        }
        for toward in towards {
            let cs = CycleSpec {
                from,
                toward,
                lo,
                hi,
                step: c.step,
                max_points: 4 * steps + 40,
            };
            let b = continue_cycle(&family, &orbit, &cs);
            beat.line(&format!(
                "{}: cycle branch {} from {} = {from} toward {toward}: {} points; {}",
                spec.name,
                out.len(),
                c.key,
                b.points.len(),
                b.end
            ));
            if b.points.is_empty() {
                warnings.push(format!(
                    "{}: the orbit at {} = {from} could not be continued: {}",
                    s.name, c.key, b.end
                ));
            }
            let closed = b.end.starts_with("the branch closed");
            out.push(b);
            if closed {
                break;
            }
        }
    }
    Ok(out)
}

/// Branch switching: continues the periodic orbits born at the Hopf points of the steady-spin
/// branches `steady` (see [`crate::steady::hopf`]), each heading away from its Hopf point.
/// A Hopf point where none can start (at a table breakpoint, or too stiff for single
/// shooting) is named in a warning with the reason.
pub(crate) fn hopf_cycle_branches(
    db: &Database,
    spec: &RunSpec,
    c: &ContinueRequest,
    steady: &[Branch],
    rules: &crate::steady::attractor::AttractorRules,
    warnings: &mut Vec<String>,
    style: ProgressStyle,
) -> Vec<CycleBranch> {
    let beat = Heartbeat::new(style, format!("{}: cycles from Hopf points", spec.name));
    let memo = family_of(db, spec, &c.key, &beat);
    let family = |l: f64| memo.get(l);
    let steps = c.steps();
    let (lo, hi) = c.bounds();
    let steps_per_s = rules.substeps as f64 / spec.dt_s;
    let mut out = Vec::new();
    for (n, branch) in steady.iter().enumerate() {
        for p in branch.points.iter().filter(|p| p.special == Some("hopf")) {
            let at = format!(
                "{}: the Hopf point of steady-spin branch {n} at {} = {:.4} (alpha {:.2} deg)",
                spec.name, c.key, p.lambda, p.found.spin.alpha_deg
            );
            let seed = family(p.lambda)
                .and_then(|plant| crate::steady::hopf::hopf_seed(&plant, &p.found.z, p.lambda));
            let seed = match seed {
                Ok(s) => s,
                Err(why) => {
                    warnings.push(format!("{at} starts no cycle branch: {why}"));
                    continue;
                }
            };
            let cs = CycleSpec {
                from: p.lambda,
                toward: p.lambda,
                lo,
                hi,
                step: c.step,
                max_points: 4 * steps + 40,
            };
            let b = continue_from_hopf(&family, &seed, HOPF_FIRST_AMPLITUDE_DEG, steps_per_s, &cs);
            beat.line(&format!(
                "{at}: cycle branch of {} points; {}",
                b.points.len(),
                b.end
            ));
            if b.points.is_empty() {
                warnings.push(format!("{at} starts no cycle branch: {}", b.end));
            } else {
                out.push(b);
            }
        }
    }
    out
}

/// Reads the overlay: (key value, mean alpha, mean Omega b/2V, mode) of the runs of `case`
/// (rows whose `case` is it or ends in `/case`; all rows when none is), spins only.
pub fn read_overlay(
    path: &Path,
    key: &str,
    case: &str,
) -> Result<(Vec<crate::plot::OverlayPoint>, bool)> {
    let mut rdr = csv::Reader::from_path(path)
        .map_err(|e| Error::Invalid(format!("{}: {e}", path.display())))?;
    let headers = rdr
        .headers()
        .map_err(|e| Error::Invalid(format!("{}: {e}", path.display())))?
        .clone();
    let col = |name: &str| {
        headers.iter().position(|h| h == name).ok_or_else(|| {
            Error::input(
                path,
                Some(1),
                Some(name),
                format!(
                    "no column `{name}`: the overlay must be a sweep's results.csv over `{key}`"
                ),
            )
        })
    };
    let (ck, ca, cw, cm, cc) = (
        col(key)?,
        col("mean_alpha_deg")?,
        col("mean_spin_rate_hat")?,
        col("mode")?,
        col("case")?,
    );
    let mut all = Vec::new();
    let mut mine = Vec::new();
    for (i, rec) in rdr.records().enumerate() {
        let line = i + 2;
        let rec = rec.map_err(|e| Error::input(path, Some(line), None, e.to_string()))?;
        // Read as `map` reads a results file: every number of a spin's row finite.
        let num = |c: usize, name: &str| -> Result<f64> {
            crate::error::finite_cell(path, line, name, rec.get(c).unwrap_or(""))
        };
        let mode_text = rec.get(cm).unwrap_or("");
        let mode = Mode::parse(mode_text).ok_or_else(|| {
            Error::input(
                path,
                Some(line),
                Some("mode"),
                format!("unknown mode `{mode_text}`"),
            )
        })?;
        if matches!(mode, Mode::None | Mode::Divergent | Mode::NoStart) {
            continue;
        }
        let p = (
            num(ck, key)?,
            num(ca, "mean_alpha_deg")?,
            num(cw, "mean_spin_rate_hat")?,
            mode,
        );
        let c = rec.get(cc).unwrap_or("");
        if c == case || c.ends_with(&format!("/{case}")) {
            mine.push(p);
        }
        all.push(p);
    }
    Ok(if mine.is_empty() {
        (all, false)
    } else {
        (mine, true)
    })
}

/// The fields of a steady spin in equilibria.csv and branch.csv, in order: those of its
/// `--json` object ([`found_json`], which gives their values).
pub const FOUND_COLUMNS: [&str; 18] = [
    "alpha_deg",
    "beta_deg",
    "spin_rate_hat",
    "direction",
    "kind",
    "v_fps",
    "sec_per_turn",
    "p_deg_s",
    "q_deg_s",
    "r_deg_s",
    "theta_deg",
    "phi_deg",
    "path_from_vertical_deg",
    "helix_radius_ft",
    "stable",
    "max_re",
    "eigenvalues",
    "residual",
];

/// The CSV cells of a steady spin, from its JSON object: numbers as Rust prints them (they
/// read back exactly), null as empty, the eigenvalues as their JSON text.
fn found_cells(f: &Found, th: &ModeThresholds) -> Vec<String> {
    crate::output::json_cells(&found_json("", f, th), &FOUND_COLUMNS)
}

/// Writes `rows` under `header` to `path` as CSV.
fn write_csv(path: &Path, header: Vec<String>, rows: Vec<Vec<String>>) -> Result<()> {
    crate::output::write_atomic(path, |w| {
        let mut c = csv::Writer::from_writer(w);
        c.write_record(&header)?;
        for r in &rows {
            c.write_record(r)?;
        }
        c.flush()
    })
}

/// Writes every case's steady spins to `path` (one row each): case, method, then
/// [`FOUND_COLUMNS`].
pub fn write_equilibria_csv(path: &Path, cases: &[CaseEquilibria]) -> Result<()> {
    let header = ["case", "method"]
        .into_iter()
        .chain(FOUND_COLUMNS)
        .map(String::from)
        .collect();
    let mut rows = Vec::new();
    for c in cases {
        for f in &c.search.found {
            let mut r = vec![c.spec.name.clone(), c.spec.aero.method.name().to_owned()];
            r.extend(found_cells(f, &c.spec.thresholds));
            rows.push(r);
        }
    }
    write_csv(path, header, rows)
}

/// One point of a branch as CSV cells: the parameter, the point's fields, its special mark.
type PointCells = (f64, Vec<String>, Option<&'static str>);

/// Writes the branches of every case: the run, the branch, the point, the parameter, the
/// `columns` (each point's cells) and `special`.
fn write_branches_csv(
    path: &Path,
    key: &str,
    columns: &[&str],
    cases: &[CaseEquilibria],
    branches: impl Fn(&CaseEquilibria) -> Vec<Vec<PointCells>>,
) -> Result<()> {
    let header = ["case", "branch", "point", key]
        .into_iter()
        .chain(columns.iter().copied())
        .chain(["special"])
        .map(String::from)
        .collect();
    let mut rows = Vec::new();
    for c in cases {
        for (b, br) in branches(c).into_iter().enumerate() {
            for (i, (lambda, cells, special)) in br.into_iter().enumerate() {
                let mut r = vec![
                    c.spec.name.clone(),
                    b.to_string(),
                    i.to_string(),
                    lambda.to_string(),
                ];
                r.extend(cells);
                r.push(special.unwrap_or("").to_owned());
                rows.push(r);
            }
        }
    }
    write_csv(path, header, rows)
}

/// branch.csv: the run, the branch, the point, the parameter, [`FOUND_COLUMNS`], and
/// `special` (fold, hopf).
fn write_branch_csv(path: &Path, key: &str, cases: &[CaseEquilibria]) -> Result<()> {
    write_branches_csv(path, key, &FOUND_COLUMNS, cases, |c| {
        c.branches
            .iter()
            .map(|b| {
                b.points
                    .iter()
                    .map(|p| {
                        (
                            p.lambda,
                            found_cells(&p.found, &c.spec.thresholds),
                            p.special,
                        )
                    })
                    .collect()
            })
            .collect()
    })
}

/// cycles.csv: the run, the cycle branch, the point, the parameter, the orbit's fields
/// ([`crate::explore::periodic::ORBIT_COLUMNS`]), and `special` (fold, period_doubling, torus,
/// homoclinic).
fn write_cycles_csv(path: &Path, key: &str, cases: &[CaseEquilibria]) -> Result<()> {
    use crate::explore::periodic::{ORBIT_COLUMNS, orbit_cells};
    write_branches_csv(path, key, &ORBIT_COLUMNS, cases, |c| {
        c.cycles
            .iter()
            .map(|b| {
                b.points
                    .iter()
                    .map(|p| (p.lambda, orbit_cells(Some(&p.orbit)), p.special))
                    .collect()
            })
            .collect()
    })
}

use crate::plot::style::{CYCLE_COLOR, SPIN_COLOR};

/// Solves, continues and writes what was asked.
pub fn equilibria(req: &EquilibriaRequest) -> Result<EquilibriaOutput> {
    let sc = Scenario::load(&req.scenario)?;
    let explicit = req.db.as_deref().or(sc.db.as_deref());
    let dir = database::locate(explicit)
        .map_err(|e| Error::Invalid(format!("scenario {}: {e}", sc.path.display())))?;
    let db = Database::load(&dir)?;
    equilibria_in(req, &db)
}

/// As [`equilibria`], with the database given.
pub fn equilibria_in(req: &EquilibriaRequest, db: &Database) -> Result<EquilibriaOutput> {
    let sc = Scenario::load(&req.scenario)?;
    if req.overlay.is_some() && req.continuation.is_none() {
        return Err(Error::Invalid(
            "--overlay draws on the bifurcation diagram: it needs --continue".into(),
        ));
    }
    if let Some(c) = &req.continuation {
        for &v in &req.cycles_at {
            if !(v.is_finite() && c.from.min(c.to) <= v && v <= c.from.max(c.to)) {
                return Err(Error::Invalid(format!(
                    "--cycles-at {v}: must lie in the range {}..{} of --continue",
                    c.from, c.to
                )));
            }
        }
    } else if !req.cycles_at.is_empty() {
        // (`no_cycles` without a continuation asks for nothing: the API sets it so.)
        return Err(Error::Invalid(
            "--cycles-at starts the cycle branches of a continuation: it needs --continue".into(),
        ));
    }
    if req.continuation.is_some() && req.no_cycles && !req.cycles_at.is_empty() {
        return Err(Error::Invalid(
            "--cycles-at starts cycle branches, --no-cycles skips them: give one".into(),
        ));
    }
    if req.continuation.is_some() && req.out.is_none() {
        return Err(Error::Invalid(
            "--continue writes branch.csv and bifurcation.png: give --out DIR".into(),
        ));
    }
    if let (Some(o), Some(c)) = (&req.overlay, &req.continuation) {
        // Read once before the continuation, so a bad row is refused in a moment.
        read_overlay(o, &c.key, "")?;
    }
    let mut warnings = Vec::new();
    let mut cases = Vec::new();
    for spec in &sc.runs {
        warnings.extend(check_run_inputs(db, spec, false)?);
        let plant = plant_at(db, spec, None, 0.0).map_err(Error::Invalid)?;
        let search = find_all(&plant, &StartGrid::default());
        let mut branches_of = Vec::new();
        let mut cycles_of = Vec::new();
        if let Some(c) = &req.continuation {
            warnings.extend(check_continuation(c, spec, db)?);
            for v in [c.from, c.to] {
                let mut s = spec.clone();
                apply(&mut s, &c.key, &AxisValue::Num(v)).map_err(Error::Invalid)?;
                warnings.extend(
                    check_run_inputs(db, &s, false)?
                        .into_iter()
                        .map(|w| format!("--continue {} = {v}: {w}", c.key)),
                );
            }
            branches_of = branches(db, spec, c, req.progress)?;
            if !req.no_cycles {
                let rules = crate::steady::attractor::AttractorRules::default();
                cycles_of = cycle_branches(
                    db,
                    spec,
                    c,
                    &req.cycles_at,
                    &rules,
                    &mut warnings,
                    req.progress,
                )?;
                cycles_of.extend(hopf_cycle_branches(
                    db,
                    spec,
                    c,
                    &branches_of,
                    &rules,
                    &mut warnings,
                    req.progress,
                ));
            }
        }
        cases.push(CaseEquilibria {
            spec: spec.clone(),
            search,
            branches: branches_of,
            cycles: cycles_of,
        });
    }
    let mut files = Vec::new();
    if let Some(out) = &req.out {
        crate::output::create_dir(out)?;
        let p = out.join("equilibria.csv");
        write_equilibria_csv(&p, &cases)?;
        files.push(p);
        if let Some(c) = &req.continuation {
            let p = out.join("branch.csv");
            write_branch_csv(&p, &c.key, &cases)?;
            files.push(p);
            if !req.no_cycles {
                let p = out.join("cycles.csv");
                write_cycles_csv(&p, &c.key, &cases)?;
                files.push(p);
            }
            let mut overlay = Vec::new();
            if let Some(o) = &req.overlay {
                for case in &cases {
                    let short = case.spec.name.rsplit('/').next().unwrap_or(&case.spec.name);
                    let (pts, matched) = read_overlay(o, &c.key, short)?;
                    if !matched {
                        warnings.push(format!(
                            "{}: no rows of case `{short}`: every run's mean is drawn",
                            o.display()
                        ));
                    }
                    overlay.extend(pts);
                }
            }
            let mut curves = Vec::new();
            let mut markers = Vec::new();
            for case in &cases {
                let th = &case.spec.thresholds;
                let spiral = crate::plot::style::mode_color(Mode::SpiralDive);
                for br in &case.branches {
                    // Cut where the branch crosses the stall threshold, each stretch coloured
                    // by its kind; neighbouring stretches share their end point.
                    let pts: Vec<(f64, f64, f64, bool)> = br
                        .points
                        .iter()
                        .map(|p| {
                            (
                                p.lambda,
                                p.found.spin.alpha_deg,
                                p.found.spin.spin_rate_hat,
                                p.found.stable(),
                            )
                        })
                        .collect();
                    let low = |p: &(f64, f64, f64, bool)| p.1 < th.min_alpha_deg;
                    let mut start = 0;
                    while start < pts.len() {
                        let mut end = start;
                        while end + 1 < pts.len() && low(&pts[end + 1]) == low(&pts[start]) {
                            end += 1;
                        }
                        let upto = (end + 1).min(pts.len() - 1);
                        curves.push(crate::plot::BranchCurve {
                            color: if low(&pts[start]) { spiral } else { SPIN_COLOR },
                            points: pts[start..=upto].to_vec(),
                        });
                        start = end + 1;
                    }
                    for p in br.specials() {
                        markers.push(crate::plot::BranchMarker {
                            kind: p.special.unwrap_or("fold"),
                            at: (p.lambda, p.found.spin.alpha_deg, p.found.spin.spin_rate_hat),
                        });
                    }
                }
            }
            for case in &cases {
                for br in &case.cycles {
                    let picks: [fn(&crate::steady::periodic::Orbit) -> f64; 2] =
                        [|o| o.alpha_max_deg, |o| o.alpha_min_deg];
                    for pick in picks {
                        curves.push(crate::plot::BranchCurve {
                            color: CYCLE_COLOR,
                            points: br
                                .points
                                .iter()
                                .map(|p| {
                                    (
                                        p.lambda,
                                        pick(&p.orbit),
                                        p.orbit.spin_rate_hat,
                                        p.orbit.stable,
                                    )
                                })
                                .collect(),
                        });
                    }
                    for p in br.specials() {
                        for alpha in [p.orbit.alpha_min_deg, p.orbit.alpha_max_deg] {
                            markers.push(crate::plot::BranchMarker {
                                kind: p.special.unwrap_or("fold"),
                                at: (p.lambda, alpha, p.orbit.spin_rate_hat),
                            });
                        }
                    }
                }
            }
            let unit = AXIS_KEYS
                .iter()
                .find(|(k, _)| *k == c.key)
                .map_or("", |(_, u)| u.split(':').next().unwrap_or(""));
            // The key in words, from the one table of column labels where it has an entry.
            let words = crate::plot::style::label(&c.key);
            let xlabel = if words == c.key {
                format!("{} ({unit})", c.key)
            } else {
                words
            };
            let thing = xlabel.split(',').next().unwrap_or(&xlabel).to_owned();
            let title = if cases.iter().any(|c| !c.cycles.is_empty()) {
                format!(
                    "{}: steady spins and periodic orbits over the {thing}",
                    sc.name
                )
            } else {
                format!("{}: steady spins over the {thing}", sc.name)
            };
            let p = out.join("bifurcation.png");
            crate::plot::bifurcation(&p, &title, &xlabel, &curves, &markers, &overlay)?;
            files.push(p);
        }
    }
    Ok(EquilibriaOutput {
        cases,
        warnings,
        files,
        starts: StartGrid::default().describe(),
    })
}

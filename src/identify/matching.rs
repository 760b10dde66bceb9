//! Coefficient matching (thesis 4.2, Fig. 4.50): the model evaluated along the measured states,
//! compared axis by axis with the coefficients reduced from the measurement.

use std::path::Path;

use plotters::prelude::*;
use serde::Serialize;

use crate::error::Result;
use crate::identify::measure::{ReduceOptions, Reduced, Run, lift_drag};
use crate::model::aero::{AeroModel, AeroOptions};
use crate::model::blending::Method;
use crate::model::database::Database;
use crate::model::effects::Effects;

use crate::model::coeffs::WIND as AXES;

/// (CL, CD, CY, Cl, Cm, Cn) from body-axis coefficients at angle of attack `alpha_deg`.
pub fn wind_axes(c: &[f64; 6], alpha_deg: f64) -> [f64; 6] {
    let (cl, cd) = lift_drag(c[0], c[2], alpha_deg);
    [cl, cd, c[1], c[3], c[4], c[5]]
}

/// One method's match.
#[derive(Debug, Clone, Serialize)]
pub struct MethodMatch {
    pub method: Method,
    /// RMS of measured minus model per axis (AXES order).
    pub rms: [f64; 6],
    /// The mean of the six RMS errors (the thesis ranks methods by it).
    pub mean_rms: f64,
}

/// The model's (CL, CD, CY, Cl, Cm, Cn) along the reduced samples.
pub fn model_along(
    db: &Database,
    run: &Run,
    options: AeroOptions,
    rows: &[Reduced],
) -> Result<Vec<[f64; 6]>> {
    model_with_effects_along(db, run, options, &Effects::default(), rows)
}

/// As [`model_along`], with an effects overlay: its aerodynamic effects in the model and a
/// tether as the coefficients of its force and moment. (An overlay Ixz changes the reduced
/// moments, not the model: see [`rms_with_effects`].)
pub fn model_with_effects_along(
    db: &Database,
    run: &Run,
    options: AeroOptions,
    effects: &Effects,
    rows: &[Reduced],
) -> Result<Vec<[f64; 6]>> {
    let info = &run.info;
    let model = AeroModel::with_effects(db, options, info.controls, &info.airframe(), effects)?;
    let g = &info.geometry;
    Ok(rows
        .iter()
        .map(|r| {
            let mut c = model.eval(&r.aero_state()).coeffs;
            if let Some(t) = &effects.tether {
                let qs = info.qbar_s(r.v_fps);
                let (f, m) = t.loads();
                let lengths = [1.0, 1.0, 1.0, g.b_ft, g.cbar_ft, g.b_ft];
                for k in 0..6 {
                    let load = if k < 3 { f[k] } else { m[k - 3] };
                    c[k] += load / (qs * lengths[k]);
                }
            }
            wind_axes(&c, r.alpha_deg)
        })
        .collect())
}

/// The baseline for discovery: of `methods`, the one with the lowest mean RMS averaged over
/// the runs (ties go to the first listed), and that mean.
pub fn best_method(
    db: &Database,
    runs: &[(&Run, &[Reduced])],
    methods: &[Method],
) -> Result<(Method, f64)> {
    rank_methods(db, runs, methods)?
        .into_iter()
        .next()
        .ok_or_else(|| crate::error::Error::Invalid("no methods to choose from".into()))
}

/// `methods` ranked by their mean `match` RMS over the runs, best first.
pub fn rank_methods(
    db: &Database,
    runs: &[(&Run, &[Reduced])],
    methods: &[Method],
) -> Result<Vec<(Method, f64)>> {
    let mut score = vec![0.0; methods.len()];
    for (run, rows) in runs {
        for m in match_methods(db, run, rows, methods)? {
            if let Some(i) = methods.iter().position(|x| *x == m.method) {
                score[i] += m.mean_rms / runs.len() as f64;
            }
        }
    }
    let mut ranked: Vec<(Method, f64)> = methods.iter().copied().zip(score).collect();
    ranked.sort_by(|a, b| a.1.total_cmp(&b.1));
    Ok(ranked)
}

/// Per-axis RMS (AXES order) of the measured run against the model with `effects`, as
/// `match` computes it, over the reduced samples from `t_from_s` on. An overlay Ixz replaces
/// the run's in the reduction (the run is reduced again with `reduce`); otherwise `rows` are
/// used as they are.
pub fn rms_with_effects(
    db: &Database,
    run: &Run,
    rows: &[Reduced],
    options: AeroOptions,
    effects: &Effects,
    reduce: &crate::identify::measure::ReduceOptions,
    t_from_s: f64,
) -> Result<[f64; 6]> {
    let again = reduced_with(run, effects, reduce)?;
    let (run, rows) = match &again {
        Some((r, rows)) => (r, &rows[..]),
        None => (run, rows),
    };
    let rows: Vec<Reduced> = rows.iter().filter(|r| r.t_s >= t_from_s).copied().collect();
    let measured: Vec<[f64; 6]> = rows
        .iter()
        .map(|r| wind_axes(&r.coeffs(), r.alpha_deg))
        .collect();
    let model = model_with_effects_along(db, run, options, effects, &rows)?;
    Ok(rms(&measured, &model))
}

/// The measured run as an overlay sees it: an overlay Ixz replaces the run's, and so changes
/// the moments the reduction finds; then the run with it, reduced again with `reduce`. None
/// when the overlay leaves the reduction as it is.
pub fn reduced_with(
    run: &Run,
    effects: &Effects,
    reduce: &crate::identify::measure::ReduceOptions,
) -> Result<Option<(Run, Vec<Reduced>)>> {
    let Some(ixz) = effects.ixz else {
        return Ok(None);
    };
    effects
        .check_ixz(&run.info.mass)
        .map_err(|m| crate::error::Error::Invalid(format!("{}: {m}", run.info.name)))?;
    let mut r = run.clone();
    r.info.mass.ixz = ixz;
    let rows = crate::identify::measure::reduce(&r, reduce)?;
    Ok(Some((r, rows)))
}

/// RMS of the differences per axis.
pub fn rms(measured: &[[f64; 6]], model: &[[f64; 6]]) -> [f64; 6] {
    let diff: Vec<[f64; 6]> = measured
        .iter()
        .zip(model)
        .map(|(a, b)| [0, 1, 2, 3, 4, 5].map(|k| a[k] - b[k]))
        .collect();
    rms_per_axis(&diff)
}

/// RMS per axis of six-axis values.
pub fn rms_per_axis(v: &[[f64; 6]]) -> [f64; 6] {
    let n = v.len().max(1) as f64;
    let mut s = [0.0; 6];
    for r in v {
        for k in 0..6 {
            s[k] += r[k] * r[k];
        }
    }
    s.map(|x| (x / n).sqrt())
}

/// Matches every method in `methods`, best (lowest mean RMS) first.
pub fn match_methods(
    db: &Database,
    run: &Run,
    rows: &[Reduced],
    methods: &[Method],
) -> Result<Vec<MethodMatch>> {
    match_methods_with(db, run, rows, methods, &Effects::default())
}

/// As [`match_methods`], the model with an effects overlay (for an overlay Ixz, `run` and
/// `rows` must be the run reduced with it).
pub fn match_methods_with(
    db: &Database,
    run: &Run,
    rows: &[Reduced],
    methods: &[Method],
    effects: &Effects,
) -> Result<Vec<MethodMatch>> {
    let measured: Vec<[f64; 6]> = rows
        .iter()
        .map(|r| wind_axes(&r.coeffs(), r.alpha_deg))
        .collect();
    let mut out = Vec::new();
    for &method in methods {
        let model = model_with_effects_along(
            db,
            run,
            AeroOptions {
                method,
                ..AeroOptions::default()
            },
            effects,
            rows,
        )?;
        let rms = rms(&measured, &model);
        out.push(MethodMatch {
            method,
            mean_rms: rms.iter().sum::<f64>() / 6.0,
            rms,
        });
    }
    out.sort_by(|a, b| a.mean_rms.total_cmp(&b.mean_rms));
    Ok(out)
}

/// Time histories, measured against model, one panel per axis (PNG, written atomically).
pub fn plot_histories(
    path: &Path,
    title: &str,
    rows: &[Reduced],
    model: &[[f64; 6]],
    label: &str,
) -> Result<()> {
    use crate::plot::{Panel, Series};
    let measured: Vec<[f64; 6]> = rows
        .iter()
        .map(|r| wind_axes(&r.coeffs(), r.alpha_deg))
        .collect();
    let panels: Vec<Panel> = (0..6)
        .map(|k| Panel {
            ylabel: AXES[k].to_owned(),
            series: vec![
                Series {
                    label: "measured (reduced)".into(),
                    color: BLACK,
                    width: 1,
                    points: rows
                        .iter()
                        .zip(&measured)
                        .map(|(r, v)| (r.t_s, v[k]))
                        .collect(),
                },
                Series {
                    label: label.to_owned(),
                    color: RGBColor(214, 39, 40),
                    width: 1,
                    points: rows.iter().zip(model).map(|(r, v)| (r.t_s, v[k])).collect(),
                },
            ],
        })
        .collect();
    crate::plot::time_panels(path, title, &panels, (1200, 1300))
}

/// `spinx match` on one run directory.
#[derive(Debug, Clone)]
pub struct MatchRequest {
    pub run_dir: std::path::PathBuf,
    pub reduce: ReduceOptions,
    /// The database (`--db`, else the search of `database::locate`).
    pub db: Option<std::path::PathBuf>,
    /// Only these methods (default: `Method::THESIS`).
    pub methods: Vec<Method>,
    /// Where `match.json` and the plots go (default `RUN_DIR/match`).
    pub out: Option<std::path::PathBuf>,
    /// Seconds of history the plots show from the start (0: all of it).
    pub plot_window_s: f64,
    /// An effects overlay file for the model; its Ixz, if any, replaces the run's in the
    /// reduction.
    pub effects_file: Option<std::path::PathBuf>,
}

/// What `spinx match` found and wrote.
#[derive(Debug, Clone)]
pub struct MatchOutcome {
    /// The methods, best (lowest mean RMS) first.
    pub ranked: Vec<MethodMatch>,
    pub out: std::path::PathBuf,
    /// How the record was read (columns ignored, say).
    pub notes: Vec<String>,
}

/// Reduces the run (again with the overlay's Ixz, if it sets one), matches every method,
/// and writes `match.json` and one time-history PNG per method into the output directory.
pub fn match_run(req: &MatchRequest) -> Result<MatchOutcome> {
    use crate::error::Error;
    if !(req.plot_window_s >= 0.0 && req.plot_window_s.is_finite()) {
        return Err(Error::Invalid(format!(
            "--plot-window-s {}: must be 0 or more",
            req.plot_window_s
        )));
    }
    let (mut run, mut rows) = crate::identify::measure::load_reduced(&req.run_dir, &req.reduce)?;
    let effects = req
        .effects_file
        .as_deref()
        .map(Effects::load)
        .transpose()?
        .unwrap_or_default();
    if let Some(again) = reduced_with(&run, &effects, &req.reduce)? {
        (run, rows) = again;
    }
    if rows.len() < 2 {
        return Err(Error::Invalid(format!(
            "{}: fewer than two reduced samples",
            req.run_dir.display()
        )));
    }
    let db = crate::model::database::load(req.db.as_deref())?;
    let methods = if req.methods.is_empty() {
        Method::THESIS.to_vec()
    } else {
        req.methods.clone()
    };
    let ranked = match_methods_with(&db, &run, &rows, &methods, &effects)?;
    let out = req.out.clone().unwrap_or_else(|| req.run_dir.join("match"));
    for m in &ranked {
        let model = model_with_effects_along(
            &db,
            &run,
            AeroOptions {
                method: m.method,
                ..AeroOptions::default()
            },
            &effects,
            &rows,
        )?;
        let png = out.join(format!("{}.png", m.method.name()));
        let t0 = rows[0].t_s;
        // At least two samples: a plot needs a time span.
        let shown = rows
            .iter()
            .take_while(|r| req.plot_window_s == 0.0 || r.t_s < t0 + req.plot_window_s)
            .count()
            .max(2);
        plot_histories(
            &png,
            &format!(
                "{}: measured and model ({}) coefficients, {:.1}-{:.1} s",
                run.info.name,
                m.method.label(),
                t0,
                rows[shown - 1].t_s
            ),
            &rows[..shown],
            &model[..shown],
            &format!("model, {}", m.method.label()),
        )?;
    }
    #[derive(Serialize)]
    struct MatchJson<'a> {
        run: &'a str,
        axes: [&'static str; 6],
        effects: &'a Effects,
        ranking: &'a [MethodMatch],
    }
    // Through a JSON value, so the keys come out sorted.
    let json = serde_json::to_value(MatchJson {
        run: &run.info.name,
        axes: AXES,
        effects: &effects,
        ranking: &ranked,
    })
    .and_then(|v| serde_json::to_string_pretty(&v))
    .map_err(|e| Error::Invalid(e.to_string()))?;
    crate::output::write_atomic(&out.join("match.json"), |w| w.write_all(json.as_bytes()))?;
    Ok(MatchOutcome {
        ranked,
        out,
        notes: run.notes.clone(),
    })
}

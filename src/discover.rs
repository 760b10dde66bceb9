//! Discovery: from the residuals of a measured run against the model (measured minus model
//! coefficients, all six body axes), decide which effect of the catalog is missing, fit it, and
//! show the gap shrink.
//!
//! Every catalog effect is linear in its parameters near the model, so each gives a regressor
//! matrix over the six axes (`regressors`); all are fitted by weighted least squares to the
//! same residuals. The criterion is the partial F statistic of each effect against the
//! baseline, F = ((RSS0 - RSS1)/p) / (RSS1/(n - p)), on samples decimated to 10 Hz (the
//! reduced coefficients are smooth, so neighbouring samples are not independent). Among the
//! effects whose F exceeds the threshold and that remove a stated share of the residual, the
//! one with the lowest predicted squared error (as in stepwise regression for aircraft system
//! identification) is named; with none, `none`. Axis weights are 1 / (RMS of the axis' residual)^2, so each
//! axis counts alike whatever the size of its coefficient. A tether must explain CX and Cm
//! with one force: when the forces CX alone and Cm alone imply disagree, it is rejected.

// Index loops over the six axes of parallel arrays read clearest as they are.
#![allow(clippy::needless_range_loop)]

use serde::Serialize;

use crate::aero::{AeroModel, AeroOptions, AeroState};
use crate::blending::Method;
use crate::database::Database;
use crate::effects::{Effects, StaticAsymmetry, Tether};
use crate::error::{Error, Result};
use crate::matching::rms_per_axis;
use crate::measure::{Reduced, Run};

/// The catalog, in the order reports list it.
pub const CATALOG: [&str; 8] = [
    "tether",
    "aileron_effectiveness",
    "rudder_effectiveness",
    "elevator_effectiveness",
    "static_asymmetry",
    "ixz",
    "rate_damping",
    "rotary_scale",
];

/// Body-axis coefficient names.
pub const BODY: [&str; 6] = ["CX", "CY", "CZ", "Cl", "Cm", "Cn"];

/// Tunables of the selection, each with its default.
#[derive(Debug, Clone, Copy)]
pub struct Criterion {
    /// Decimation of the samples before the F test (150 Hz / 15 = 10 Hz). 15.
    pub decimate: usize,
    /// Smallest F statistic that names an effect. 30.
    pub f_threshold: f64,
    /// Smallest share of the weighted residual an effect must remove. 0.05 (on the seeded
    /// campaign no false alarm on `none`, which never exceeds 1%).
    pub min_reduction: f64,
    /// Tether attachment point above the CG, ft (thesis: about 5 in on the 1/49 model). 0.42.
    pub tether_arm_ft: f64,
    /// A tether is clean when the rearward forces implied by CX alone and by Cm alone agree
    /// within this fraction of their mean. 0.3.
    pub tether_consistency: f64,
    /// Samples before this time are skipped (the launch transient), s. 2.
    pub skip_s: f64,
}

impl Default for Criterion {
    fn default() -> Self {
        Criterion {
            decimate: 15,
            f_threshold: 30.0,
            min_reduction: 0.05,
            tether_arm_ft: 0.42,
            tether_consistency: 0.3,
            skip_s: 2.0,
        }
    }
}

/// `name = value` pairs for messages, four decimals.
pub fn format_parameters(p: &[(String, f64)]) -> String {
    p.iter()
        .map(|(k, v)| format!("{k} = {v:.4}"))
        .collect::<Vec<_>>()
        .join(", ")
}

/// One candidate's fit.
#[derive(Debug, Clone, Serialize)]
pub struct Candidate {
    pub effect: String,
    /// F statistic (the score).
    pub score: f64,
    /// Share of the weighted residual sum of squares it removes.
    pub reduction: f64,
    /// Predicted squared error (weighted) with this effect: RSS/n + 2 sigma^2 p / n, sigma^2
    /// from the baseline; the acceptable candidate with the lowest names the effect.
    pub pse: f64,
    pub parameters: Vec<(String, f64)>,
    /// Why it cannot be the answer, if it cannot.
    pub rejected: Option<String>,
}

/// The outcome.
#[derive(Debug, Clone, Serialize)]
pub struct Discovery {
    pub method: Method,
    pub effect: String,
    pub parameters: Vec<(String, f64)>,
    pub criterion_value: f64,
    pub ranking: Vec<Candidate>,
    /// Per body axis RMS of measured minus model, before and after adding the effect.
    pub rms_before: [f64; 6],
    pub rms_after: [f64; 6],
    /// The overlay that adds the effect to the model.
    pub overlay: Effects,
    /// The samples used (decimated), their residuals before, and the fitted correction.
    #[serde(skip)]
    pub samples: Vec<Reduced>,
    #[serde(skip)]
    pub residual_before: Vec<[f64; 6]>,
    #[serde(skip)]
    pub correction: Vec<[f64; 6]>,
}

struct Sample {
    /// Residual measured - model, six axes.
    res: [f64; 6],
    /// qbar S, lb per unit coefficient.
    qs: f64,
    r: Reduced,
}

fn model_coeffs(model: &AeroModel, r: &Reduced) -> [f64; 6] {
    let st = AeroState::from_angles(
        r.alpha_deg,
        r.beta_deg,
        r.p_deg_s.to_radians(),
        r.q_deg_s.to_radians(),
        r.r_deg_s.to_radians(),
        r.v_fps,
    );
    model.eval(&st).coeffs
}

/// One regressor column per parameter: a 6-vector per sample.
type Columns = Vec<Vec<[f64; 6]>>;

/// Regressor columns of one effect: `cols[j][i][k]` is d(coefficient k at sample i)/d(param j).
fn regressors(
    effect: &str,
    db: &Database,
    run: &Run,
    options: AeroOptions,
    samples: &[Sample],
    arm: f64,
) -> Result<(Vec<String>, Columns)> {
    let info = &run.info;
    let (b, c) = (info.geometry.b_ft, info.geometry.cbar_ft);
    let base = AeroModel::new(db, options, info.controls, &info.airframe())?;
    // A factor effect k: the model is linear in k, so d/dk = C(k = 2) - C(k = 1).
    let factor = |e: Effects| -> Result<Vec<[f64; 6]>> {
        let m = AeroModel::with_effects(db, options, info.controls, &info.airframe(), &e)?;
        Ok(samples
            .iter()
            .map(|s| {
                let (x, y) = (model_coeffs(&m, &s.r), model_coeffs(&base, &s.r));
                [0, 1, 2, 3, 4, 5].map(|k| x[k] - y[k])
            })
            .collect())
    };
    Ok(match effect {
        "tether" => (
            vec!["rearward_lb".into(), "down_lb".into()],
            vec![
                samples
                    .iter()
                    .map(|s| [-1.0 / s.qs, 0.0, 0.0, 0.0, arm / (s.qs * c), 0.0])
                    .collect(),
                samples
                    .iter()
                    .map(|s| [0.0, 0.0, 1.0 / s.qs, 0.0, 0.0, 0.0])
                    .collect(),
            ],
        ),
        "aileron_effectiveness" => (
            vec!["factor".into()],
            vec![factor(Effects {
                aileron_effectiveness: Some(2.0),
                ..Default::default()
            })?],
        ),
        "rudder_effectiveness" => (
            vec!["factor".into()],
            vec![factor(Effects {
                rudder_effectiveness: Some(2.0),
                ..Default::default()
            })?],
        ),
        "elevator_effectiveness" => (
            vec!["factor".into()],
            vec![factor(Effects {
                elevator_effectiveness: Some(2.0),
                ..Default::default()
            })?],
        ),
        "rate_damping" => (
            vec!["factor".into()],
            vec![factor(Effects {
                rate_damping: Some(2.0),
                ..Default::default()
            })?],
        ),
        "rotary_scale" => (
            vec!["factor".into()],
            vec![factor(Effects {
                rotary_scale: Some(2.0),
                ..Default::default()
            })?],
        ),
        "static_asymmetry" => {
            let mut names = Vec::new();
            let mut cols = Vec::new();
            for (axis, k) in [("cy", 1), ("cl", 3), ("cn", 5)] {
                for j in 0..3 {
                    names.push(format!("{axis}{j}"));
                    cols.push(
                        samples
                            .iter()
                            .map(|s| {
                                let mut v = [0.0; 6];
                                v[k] = StaticAsymmetry::basis(s.r.alpha_deg)[j];
                                v
                            })
                            .collect(),
                    );
                }
            }
            (names, cols)
        }
        "ixz" => {
            // Moments reduced with Ixz = 0 exceed the true ones by Ixz (rdot + p q,
            // r^2 - p^2, pdot - q r), the model matching the true ones.
            let col = samples
                .iter()
                .map(|s| {
                    let (p, q, r) = (
                        s.r.p_deg_s.to_radians(),
                        s.r.q_deg_s.to_radians(),
                        s.r.r_deg_s.to_radians(),
                    );
                    let (pd, rd) = (s.r.pdot_deg_s2.to_radians(), s.r.rdot_deg_s2.to_radians());
                    [
                        0.0,
                        0.0,
                        0.0,
                        (rd + p * q) / (s.qs * b),
                        (r * r - p * p) / (s.qs * c),
                        (pd - q * r) / (s.qs * b),
                    ]
                })
                .collect();
            (vec!["ixz_slug_ft2".into()], vec![col])
        }
        other => return Err(Error::Invalid(format!("unknown effect `{other}`"))),
    })
}

/// Weighted least squares of `res` on `cols` (axis weights `w`): parameters and RSS after.
fn fit(cols: &[Vec<[f64; 6]>], res: &[[f64; 6]], w: &[f64; 6], axes: &[usize]) -> (Vec<f64>, f64) {
    let p = cols.len();
    let mut a = vec![vec![0.0; p]; p];
    let mut y = vec![0.0; p];
    for (i, r) in res.iter().enumerate() {
        for &k in axes {
            for j in 0..p {
                y[j] += w[k] * cols[j][i][k] * r[k];
                for l in 0..p {
                    a[j][l] += w[k] * cols[j][i][k] * cols[l][i][k];
                }
            }
        }
    }
    // Ridge-free solve; a degenerate column (an effect that does not act here) gives zero.
    let theta = crate::measure::solve_linear(a, y);
    let mut rss = 0.0;
    for (i, r) in res.iter().enumerate() {
        for &k in axes {
            let pred: f64 = (0..p).map(|j| theta[j] * cols[j][i][k]).sum();
            rss += w[k] * (r[k] - pred).powi(2);
        }
    }
    (theta, rss)
}

/// Runs the discovery on `rows` (the reduced run) with `method` as the baseline.
pub fn discover(
    db: &Database,
    run: &Run,
    rows: &[Reduced],
    method: Method,
    crit: &Criterion,
) -> Result<Discovery> {
    let info = &run.info;
    let options = AeroOptions {
        method,
        ..AeroOptions::default()
    };
    let base = AeroModel::new(db, options, info.controls, &info.airframe())?;
    let samples: Vec<Sample> = rows
        .iter()
        .filter(|r| r.t_s >= crit.skip_s)
        .step_by(crit.decimate.max(1))
        .map(|r| {
            let m = model_coeffs(&base, r);
            let got = r.coeffs();
            Sample {
                res: [0, 1, 2, 3, 4, 5].map(|k| got[k] - m[k]),
                qs: 0.5 * info.air.rho_slug_ft3 * r.v_fps * r.v_fps * info.geometry.s_ft2,
                r: *r,
            }
        })
        .collect();
    let n = samples.len();
    if n < 20 {
        return Err(Error::Invalid(format!(
            "{n} samples after the transient: too few to discover from"
        )));
    }
    let res: Vec<[f64; 6]> = samples.iter().map(|s| s.res).collect();
    // Axis weights from the residual's scale (so each axis counts alike).
    let rms_before = rms_per_axis(&res);
    let w = rms_before.map(|x| 1.0 / x.max(1e-9).powi(2));
    let all = [0, 1, 2, 3, 4, 5];
    let rss0: f64 = res
        .iter()
        .map(|r| (0..6).map(|k| w[k] * r[k] * r[k]).sum::<f64>())
        .sum();
    let nobs = (6 * n) as f64;
    let mut ranking = Vec::new();
    let mut fits = Vec::new();
    for effect in CATALOG {
        let (names, cols) = regressors(effect, db, run, options, &samples, crit.tether_arm_ft)?;
        let (theta, rss1) = fit(&cols, &res, &w, &all);
        let p = names.len() as f64;
        let f = ((rss0 - rss1) / p) / (rss1 / (nobs - p)).max(1e-300);
        let reduction = (rss0 - rss1) / rss0.max(1e-300);
        let mut rejected = None;
        if effect == "tether" {
            // One force must explain CX and Cm: fit each alone and compare.
            let (fx, _) = fit(&cols[..1], &res, &w, &[0]);
            let (fm, _) = fit(&cols[..1], &res, &w, &[4]);
            let mean = 0.5 * (fx[0] + fm[0]);
            if (fx[0] - fm[0]).abs() > crit.tether_consistency * mean.abs().max(1e-9) {
                rejected = Some(format!(
                    "CX implies a rearward force of {:.3} lb, Cm one of {:.3} lb: not one tether",
                    fx[0], fm[0]
                ));
            }
        }
        let parameters: Vec<(String, f64)> = names
            .iter()
            .zip(&theta)
            .map(|(name, t)| match effect {
                // Factors are fitted as (k - 1).
                "tether" | "static_asymmetry" | "ixz" => (name.clone(), *t),
                _ => (name.clone(), 1.0 + t),
            })
            .collect();
        ranking.push(Candidate {
            effect: effect.to_owned(),
            score: f,
            reduction,
            pse: rss1 / nobs + 2.0 * (rss0 / nobs) * p / nobs,
            parameters: parameters.clone(),
            rejected,
        });
        fits.push((effect, cols, theta));
    }
    ranking.sort_by(|a, b| b.score.total_cmp(&a.score));
    // Among the effects that pass the F test and the floor, the lowest predicted squared
    // error: it weighs explained residual against parameters, so a many-parameter effect that
    // explains much beats a one-parameter effect that explains little.
    let best = ranking
        .iter()
        .filter(|c| {
            c.rejected.is_none() && c.score > crit.f_threshold && c.reduction > crit.min_reduction
        })
        .min_by(|a, b| a.pse.total_cmp(&b.pse));
    let (effect, parameters, criterion_value, rms_after, overlay, correction) = match best {
        None => (
            "none".to_owned(),
            Vec::new(),
            ranking
                .iter()
                .find(|c| c.rejected.is_none())
                .map_or(0.0, |c| c.score),
            rms_before,
            Effects::default(),
            vec![[0.0; 6]; n],
        ),
        Some(c) => {
            let (_, cols, theta) = fits
                .iter()
                .find(|(e, _, _)| *e == c.effect)
                .expect("fitted");
            let correction: Vec<[f64; 6]> = (0..n)
                .map(|i| {
                    [0, 1, 2, 3, 4, 5].map(|k| {
                        (0..theta.len())
                            .map(|j| theta[j] * cols[j][i][k])
                            .sum::<f64>()
                    })
                })
                .collect();
            let after: Vec<[f64; 6]> = res
                .iter()
                .zip(&correction)
                .map(|(r, c)| [0, 1, 2, 3, 4, 5].map(|k| r[k] - c[k]))
                .collect();
            let get = |name: &str| {
                c.parameters
                    .iter()
                    .find(|(n, _)| n == name)
                    .map_or(0.0, |x| x.1)
            };
            let overlay = match c.effect.as_str() {
                "tether" => Effects {
                    tether: Some(Tether {
                        rearward_lb: get("rearward_lb"),
                        down_lb: get("down_lb"),
                        arm_ft: crit.tether_arm_ft,
                    }),
                    ..Default::default()
                },
                "aileron_effectiveness" => Effects {
                    aileron_effectiveness: Some(get("factor")),
                    ..Default::default()
                },
                "rudder_effectiveness" => Effects {
                    rudder_effectiveness: Some(get("factor")),
                    ..Default::default()
                },
                "elevator_effectiveness" => Effects {
                    elevator_effectiveness: Some(get("factor")),
                    ..Default::default()
                },
                "rate_damping" => Effects {
                    rate_damping: Some(get("factor")),
                    ..Default::default()
                },
                "rotary_scale" => Effects {
                    rotary_scale: Some(get("factor")),
                    ..Default::default()
                },
                "ixz" => Effects {
                    ixz: Some(get("ixz_slug_ft2")),
                    ..Default::default()
                },
                _ => Effects {
                    static_asymmetry: Some(StaticAsymmetry {
                        cy: [get("cy0"), get("cy1"), get("cy2")],
                        cl: [get("cl0"), get("cl1"), get("cl2")],
                        cn: [get("cn0"), get("cn1"), get("cn2")],
                    }),
                    ..Default::default()
                },
            };
            (
                c.effect.clone(),
                c.parameters.clone(),
                c.score,
                rms_per_axis(&after),
                overlay,
                correction,
            )
        }
    };
    Ok(Discovery {
        method,
        effect,
        parameters,
        criterion_value,
        ranking,
        rms_before,
        rms_after,
        overlay,
        samples: samples.iter().map(|s| s.r).collect(),
        residual_before: res,
        correction,
    })
}

/// Spin characteristics of the measured run over the second half of its reduced samples.
pub fn measured_spin(run: &Run, rows: &[Reduced]) -> crate::spin::SpinCharacteristics {
    let b = run.info.geometry.b_ft;
    let t_end = rows.last().map_or(0.0, |r| r.t_s);
    let t0 = rows.first().map_or(0.0, |r| r.t_s);
    let mid = 0.5 * (t0 + t_end);
    let mut acc = crate::spin::SpinAccumulator::new();
    for r in rows.iter().filter(|r| r.t_s >= mid) {
        let s = r.state();
        acc.push(crate::spin::Sample {
            t: r.t_s,
            alpha_deg: r.alpha_deg,
            beta_deg: r.beta_deg,
            spin_rate_hat: crate::sim::spin_rate_hat(&s, b),
            v_fps: r.v_fps,
            vertical_rate: s.vertical_rate(),
        });
    }
    acc.finish(&crate::spin::ModeThresholds::default())
}

/// Re-simulates the run from its first measured state (after the transient) with the
/// baseline model plus `effects`; statistics over the second half, as for the measurement.
pub fn resimulate(
    db: &Database,
    run: &Run,
    rows: &[Reduced],
    method: Method,
    effects: &Effects,
    crit: &Criterion,
) -> Result<crate::sim::RunResult> {
    let first = rows
        .iter()
        .find(|r| r.t_s >= crit.skip_s)
        .ok_or_else(|| Error::Invalid("no samples after the transient".into()))?;
    let t_end = rows.last().map_or(first.t_s, |r| r.t_s);
    let mut spec = crate::sim::RunSpec::new(
        run.info.name.clone(),
        run.info.airframe(),
        run.info.controls,
        AeroOptions {
            method,
            ..AeroOptions::default()
        },
        crate::initial::InitialCondition::Entry {
            alpha_deg: 0.0,
            v_fps: 1.0,
            heading_deg: 0.0,
        },
    );
    spec.duration_s = (t_end - first.t_s).max(1.0 / run.info.sample_rate_hz);
    spec.window_s = 0.5 * spec.duration_s;
    spec.dt_s = 1.0 / run.info.sample_rate_hz;
    spec.rho_slug_ft3 = run.info.air.rho_slug_ft3;
    spec.effects = effects.clone();
    let model = AeroModel::for_run(db, &spec)?;
    Ok(crate::sim::simulate_from(&model, &spec, first.state(), 0))
}

/// Writes `report.json`, `report.md`, `effects.toml` and the before/after plots into `dir`.
pub fn write_report(
    dir: &std::path::Path,
    db: &Database,
    run: &Run,
    rows: &[Reduced],
    d: &Discovery,
    crit: &Criterion,
) -> Result<Vec<std::path::PathBuf>> {
    use crate::matching::{AXES, wind_axes};
    use crate::output::write_atomic;
    use std::fmt::Write as _;
    std::fs::create_dir_all(dir).map_err(|e| Error::io(dir, e))?;
    // Residuals in the axes the thesis matched (CL, CD, CY, Cl, Cm, Cn).
    let wind_rms = |corr: bool| -> [f64; 6] {
        let n = d.samples.len().max(1) as f64;
        let mut s = [0.0; 6];
        for (i, r) in d.samples.iter().enumerate() {
            let mut e = d.residual_before[i];
            if corr {
                for k in 0..6 {
                    e[k] -= d.correction[i][k];
                }
            }
            let w = wind_axes(&e, r.alpha_deg);
            for k in 0..6 {
                s[k] += w[k] * w[k];
            }
        }
        s.map(|x| (x / n).sqrt())
    };
    let (before, after) = (wind_rms(false), wind_rms(true));
    let spin_before = resimulate(db, run, rows, d.method, &Effects::default(), crit)?;
    let spin_after = resimulate(db, run, rows, d.method, &d.overlay, crit)?;
    let spin_measured = measured_spin(run, rows);
    let axes_obj = |v: &[f64; 6]| -> serde_json::Value {
        AXES.iter()
            .zip(v)
            .map(|(k, x)| (k.to_string(), serde_json::json!(x)))
            .collect::<serde_json::Map<_, _>>()
            .into()
    };
    let params: serde_json::Map<String, serde_json::Value> = d
        .parameters
        .iter()
        .map(|(k, v)| (k.clone(), serde_json::json!(v)))
        .collect();
    let report = serde_json::json!({
        "run": run.info.name,
        "method": d.method.name(),
        "effect": d.effect,
        "parameters": params,
        "criterion": {
            "name": format!("partial F of the effect against the baseline, six body axes weighted by their residual RMS, samples at {:.0} Hz; named when F > threshold and it removes more than {:.0}% of the weighted residual", run.info.sample_rate_hz / crit.decimate as f64, 100.0 * crit.min_reduction),
            "value": d.criterion_value,
            "threshold": crit.f_threshold,
        },
        "ranking": d.ranking.iter().map(|c| serde_json::json!({
            "effect": c.effect, "score": c.score, "reduction": c.reduction, "rejected": c.rejected,
        })).collect::<Vec<_>>(),
        "rms_before": axes_obj(&before),
        "rms_after": axes_obj(&after),
        "spin_before": spin_before.characteristics,
        "spin_after": spin_after.characteristics,
        "spin_measured": spin_measured,
        "overlay": d.overlay,
    });
    let mut written = Vec::new();
    let p = dir.join("report.json");
    let text = serde_json::to_string_pretty(&report).expect("plain data");
    write_atomic(&p, |w| w.write_all(text.as_bytes()))?;
    written.push(p);
    let p = dir.join("effects.toml");
    let text = format!(
        "# Effects overlay found by `spinx discover` on {} (use with --effects)\n{}",
        run.info.name,
        toml::to_string(&d.overlay).map_err(|e| Error::Invalid(e.to_string()))?
    );
    write_atomic(&p, |w| w.write_all(text.as_bytes()))?;
    written.push(p);
    // Plots: measured against the model before and after.
    let wind_model = |corr: bool| -> Vec<[f64; 6]> {
        d.samples
            .iter()
            .enumerate()
            .map(|(i, r)| {
                let m = r.coeffs();
                let mut c = [0, 1, 2, 3, 4, 5].map(|k| m[k] - d.residual_before[i][k]);
                if corr {
                    for k in 0..6 {
                        c[k] += d.correction[i][k];
                    }
                }
                wind_axes(&c, r.alpha_deg)
            })
            .collect()
    };
    for (file, corr, label) in [
        ("before.png", false, "model"),
        ("after.png", true, "model + effect"),
    ] {
        let p = dir.join(file);
        crate::matching::plot_histories(
            &p,
            &format!(
                "{}: measured and {label} ({})",
                run.info.name,
                d.method.label()
            ),
            &d.samples,
            &wind_model(corr),
            label,
        )?;
        written.push(p);
    }
    let mut md = String::new();
    let _ = writeln!(md, "# Discovery on {}\n", run.info.name);
    let _ = writeln!(
        md,
        "Baseline: the model with {} blending. Missing effect: **{}**{}.\n",
        d.method.label(),
        d.effect,
        if d.parameters.is_empty() {
            String::new()
        } else {
            format!(" ({})", format_parameters(&d.parameters))
        }
    );
    let _ = writeln!(
        md,
        "Criterion: partial F against the baseline (threshold {}), value {:.1}.\n",
        crit.f_threshold, d.criterion_value
    );
    let _ = writeln!(
        md,
        "| effect | F | share of residual removed | note |\n|---|---|---|---|"
    );
    for c in &d.ranking {
        let _ = writeln!(
            md,
            "| {} | {:.1} | {:.0}% | {} |",
            c.effect,
            c.score,
            100.0 * c.reduction,
            c.rejected.clone().unwrap_or_default()
        );
    }
    let _ = writeln!(md, "\n| axis | RMS before | RMS after |\n|---|---|---|");
    for k in 0..6 {
        let _ = writeln!(md, "| {} | {:.4} | {:.4} |", AXES[k], before[k], after[k]);
    }
    let f = |c: &crate::spin::SpinCharacteristics| {
        format!(
            "{} | {} | {} | {} | {}",
            c.mode.name(),
            c.mean_alpha_deg.map_or("-".into(), |v| format!("{v:.1}")),
            c.mean_beta_deg.map_or("-".into(), |v| format!("{v:.1}")),
            c.mean_spin_rate_hat
                .map_or("-".into(), |v| format!("{v:.3}")),
            c.mean_v_fps.map_or("-".into(), |v| format!("{v:.1}"))
        )
    };
    let _ = writeln!(
        md,
        "\n| spin | mode | alpha | beta | Omega b/2V | V fps |\n|---|---|---|---|---|---|"
    );
    let _ = writeln!(md, "| measured | {} |", f(&spin_measured));
    let _ = writeln!(md, "| model | {} |", f(&spin_before.characteristics));
    let _ = writeln!(
        md,
        "| model + effect | {} |",
        f(&spin_after.characteristics)
    );
    let _ = writeln!(md, "\n![before](before.png)\n\n![after](after.png)");
    let p = dir.join("report.md");
    write_atomic(&p, |w| w.write_all(md.as_bytes()))?;
    written.push(p);
    Ok(written)
}

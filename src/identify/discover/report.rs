//! What discovery writes: `report.json`, `report.md`, `effects.toml` and the plots, with the
//! gap as `match` sees it and the spins re-simulated from the measured state without and with
//! the effect found.

// Index loops over the six axes of parallel arrays read clearest as they are.
#![allow(clippy::needless_range_loop)]

use crate::error::{Error, Result};
use crate::identify::measure::{ReduceOptions, Reduced, Run};
use crate::model::aero::AeroOptions;
use crate::model::blending::Method;
use crate::model::database::Database;
use crate::model::effects::Effects;

use std::collections::BTreeMap;

use serde::Serialize;

use super::catalog::Found;
use super::select::{Candidate, Criterion, Discovery};
use super::verdict::{RunnerUp, SecondEffect, Verdict, named_as_map};
use crate::sim::spin::SpinCharacteristics;

/// Seconds of coefficient history the report's before/after plots show.
const PLOT_WINDOW_S: f64 = 10.0;
/// Seconds of the re-simulated spins `spin.png` shows, from the end of the transient.
const SPIN_WINDOW_S: f64 = 15.0;
const BLACK_RGB: plotters::style::RGBColor = plotters::style::RGBColor(0, 0, 0);
const BLUE_RGB: plotters::style::RGBColor = plotters::style::RGBColor(31, 119, 180);
const RED_RGB: plotters::style::RGBColor = plotters::style::RGBColor(214, 39, 40);

/// `name = value` pairs for messages, four decimals.
pub fn format_parameters(p: &[(String, f64)]) -> String {
    p.iter()
        .map(|(k, v)| format!("{k} = {v:.4}"))
        .collect::<Vec<_>>()
        .join(", ")
}

/// Spin characteristics of the measured run over the second half of its reduced samples.
pub fn measured_spin(run: &Run, rows: &[Reduced]) -> crate::sim::spin::SpinCharacteristics {
    let b = run.info.geometry.b_ft;
    let t_end = rows.last().map_or(0.0, |r| r.t_s);
    let t0 = rows.first().map_or(0.0, |r| r.t_s);
    let mid = 0.5 * (t0 + t_end);
    let mut acc = crate::sim::spin::SpinAccumulator::new();
    for r in rows.iter().filter(|r| r.t_s >= mid) {
        let s = r.state();
        acc.push(crate::sim::spin::Sample {
            t: r.t_s,
            alpha_deg: r.alpha_deg,
            beta_deg: r.beta_deg,
            spin_rate_hat: crate::sim::run::spin_rate_hat(&s, b),
            v_fps: r.v_fps,
            vertical_rate: s.vertical_rate(),
        });
    }
    acc.finish(&crate::sim::spin::ModeThresholds::default())
}

/// Re-simulates the run from its first measured state (after the transient) with the
/// baseline model plus `effects`; statistics over the second half, as for the measurement;
/// the history at every step, its time counted from that state.
pub fn resimulate(
    db: &Database,
    run: &Run,
    rows: &[Reduced],
    method: Method,
    effects: &Effects,
    crit: &Criterion,
) -> Result<crate::sim::run::RunResult> {
    let first = rows
        .iter()
        .find(|r| r.t_s >= crit.skip_s)
        .ok_or_else(|| Error::Invalid("no samples after the transient".into()))?;
    let t_end = rows.last().map_or(first.t_s, |r| r.t_s);
    let mut spec = crate::sim::run::RunSpec::new(
        run.info.name.clone(),
        run.info.airframe(),
        run.info.controls,
        AeroOptions {
            method,
            ..AeroOptions::default()
        },
        crate::sim::initial::InitialCondition::Entry {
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
    let model = spec.aero_model(db)?;
    Ok(crate::sim::run::simulate_from(
        &model,
        &spec,
        first.state(),
        1,
    ))
}

/// `report.json`: what discovery found on one run.
#[derive(Serialize)]
struct ReportJson<'a> {
    run: &'a str,
    method: Method,
    effect: Found,
    /// named, ambiguous, none or unexplained.
    verdict: Verdict,
    #[serde(serialize_with = "named_as_map")]
    parameters: &'a [(String, f64)],
    #[serde(serialize_with = "named_as_map")]
    parameters_se: &'a [(String, f64)],
    #[serde(serialize_with = "named_as_map")]
    parameters_ci95: &'a [(String, [f64; 2])],
    #[serde(serialize_with = "named_as_map")]
    parameters_se_bootstrap: &'a [(String, f64)],
    runner_up: &'a Option<RunnerUp>,
    ambiguous_with: &'a [String],
    separating_run: &'a Option<String>,
    /// The encompassing test of the named effect against the runner-up: [F, critical F].
    ambiguity_f: Option<[f64; 2]>,
    /// The correlation of their corrections over the run.
    runner_up_correlation: Option<f64>,
    residual_over_noise: f64,
    /// A second effect named after the first, when the data hold two.
    second_effect: &'a Option<SecondEffect>,
    criterion: CriterionJson,
    ranking: &'a [Candidate],
    /// `match` RMS per axis (CL CD CY Cl Cm Cn) on every sample after the transient, without
    /// and with the overlay as written.
    rms_before: BTreeMap<&'static str, f64>,
    rms_after: BTreeMap<&'static str, f64>,
    /// The same in the fit (decimated samples, the pitot errors estimated).
    fit_rms_before: BTreeMap<&'static str, f64>,
    fit_rms_after: BTreeMap<&'static str, f64>,
    spin_before: SpinCharacteristics,
    spin_after: SpinCharacteristics,
    spin_measured: SpinCharacteristics,
    overlay: &'a Effects,
    runs_fitted_together: &'a [String],
    pitot_error_fps: Vec<PitotError>,
}

/// How the effect was chosen, and its F against the critical value.
#[derive(Serialize)]
struct CriterionJson {
    name: String,
    value: f64,
    threshold: f64,
}

/// The pitot record's estimated error at one update.
#[derive(Serialize)]
struct PitotError {
    t_s: f64,
    error: f64,
}

/// What a written report says, in numbers.
#[derive(Debug, Clone)]
pub struct Report {
    /// The files written.
    pub files: Vec<std::path::PathBuf>,
    /// `match` RMS per axis (CL CD CY Cl Cm Cn) without and with the overlay.
    pub match_before: [f64; 6],
    pub match_after: [f64; 6],
    /// The measured spin, and the model's from the same state without and with the effect.
    pub spin_measured: crate::sim::spin::SpinCharacteristics,
    pub spin_before: crate::sim::spin::SpinCharacteristics,
    pub spin_after: crate::sim::spin::SpinCharacteristics,
}

/// Writes `report.json`, `report.md`, `effects.toml` and the plots into `dir`.
pub fn write_report(
    dir: &std::path::Path,
    db: &Database,
    run: &Run,
    rows: &[Reduced],
    d: &Discovery,
    reduce: &ReduceOptions,
    crit: &Criterion,
) -> Result<Report> {
    use crate::identify::matching::wind_axes;
    use crate::model::coeffs::WIND as AXES;
    use crate::output::write_atomic;
    use std::fmt::Write as _;
    crate::output::create_dir(dir)?;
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
    // `match` again, on every sample after the transient, with the overlay as written.
    let options = AeroOptions {
        method: d.method,
        ..AeroOptions::default()
    };
    let match_rms = |e: &Effects| {
        crate::identify::matching::rms_with_effects(db, run, rows, options, e, reduce, crit.skip_s)
    };
    let (match_before, match_after) = (match_rms(&Effects::default())?, match_rms(&d.overlay)?);
    let spin_before = resimulate(db, run, rows, d.method, &Effects::default(), crit)?;
    let spin_after = resimulate(db, run, rows, d.method, &d.overlay, crit)?;
    let spin_measured = measured_spin(run, rows);
    let axes = |v: &[f64; 6]| -> BTreeMap<&'static str, f64> { AXES.into_iter().zip(*v).collect() };
    let report = ReportJson {
        run: &run.info.name,
        method: d.method,
        effect: d.effect,
        verdict: d.verdict,
        parameters: &d.parameters,
        parameters_se: &d.parameters_se,
        parameters_ci95: &d.parameters_ci95,
        parameters_se_bootstrap: &d.parameters_se_bootstrap,
        runner_up: &d.runner_up,
        ambiguous_with: &d.ambiguous_with,
        separating_run: &d.separating_run,
        ambiguity_f: d.ambiguity_f,
        runner_up_correlation: d.runner_up_correlation,
        residual_over_noise: d.residual_over_noise,
        second_effect: &d.second_effect,
        criterion: CriterionJson {
            name: format!(
                "partial F of the effect against the baseline (model and regressors through the \
                 reduction's low-pass), six body axes weighted by their residual RMS, samples at \
                 {:.0} Hz, degrees of freedom from the effective observations; significant when F \
                 exceeds the F distribution's {} quantile; named: of the significant effects \
                 removing more than {:.0}% of the weighted residual, the lowest predicted squared \
                 error",
                run.info.sample_rate_hz / crit.decimation(run.info.sample_rate_hz) as f64,
                1.0 - crit.significance,
                100.0 * crit.min_reduction
            ),
            value: d.criterion_value,
            threshold: d.criterion_threshold,
        },
        ranking: &d.ranking,
        rms_before: axes(&match_before),
        rms_after: axes(&match_after),
        fit_rms_before: axes(&before),
        fit_rms_after: axes(&after),
        spin_before: spin_before.characteristics,
        spin_after: spin_after.characteristics,
        spin_measured,
        overlay: &d.overlay,
        runs_fitted_together: &d.runs,
        pitot_error_fps: d
            .pitot_error_fps
            .iter()
            .map(|&(t_s, error)| PitotError { t_s, error })
            .collect(),
    };
    // Through a JSON value, so the keys come out sorted.
    let report = serde_json::to_value(&report).map_err(|e| Error::Invalid(e.to_string()))?;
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
    // The first ten seconds after the transient: a whole run is too dense to read.
    let window: Vec<usize> = (0..d.samples.len())
        .filter(|&i| d.samples[i].t_s < d.samples[0].t_s + PLOT_WINDOW_S)
        .collect();
    for (file, corr, label) in [
        ("before.png", false, "model"),
        ("after.png", true, "model + effect"),
    ] {
        let p = dir.join(file);
        let model = wind_model(corr);
        crate::identify::matching::plot_histories(
            &p,
            &format!(
                "{}: measured and {label} ({}), first {PLOT_WINDOW_S:.0} s after the transient",
                run.info.name,
                d.method.label()
            ),
            &window.iter().map(|&i| d.samples[i]).collect::<Vec<_>>(),
            &window.iter().map(|&i| model[i]).collect::<Vec<_>>(),
            label,
        )?;
        written.push(p);
    }
    // The spins: measured, and re-simulated from the same state without and with the effect.
    {
        use crate::plot::{Panel, Series};
        let b = run.info.geometry.b_ft;
        // The re-simulations start at the first state after the transient.
        let t_first = rows
            .iter()
            .find(|r| r.t_s >= crit.skip_s)
            .map_or(0.0, |r| r.t_s);
        // A window of the spin, not all of it: 60 s of oscillation is unreadable.
        let t_last = t_first + SPIN_WINDOW_S;
        let measured: Vec<(f64, [f64; 3])> = rows
            .iter()
            .filter(|r| r.t_s >= t_first && r.t_s <= t_last)
            .step_by(3)
            .map(|r| {
                let om = crate::sim::run::spin_rate_hat(&r.state(), b);
                (r.t_s, [r.alpha_deg, om, r.v_fps])
            })
            .collect();
        let simulated = |res: &crate::sim::run::RunResult| -> Vec<(f64, [f64; 3])> {
            res.history
                .iter()
                .take_while(|h| t_first + h.t_s <= t_last)
                .step_by(3)
                .map(|h| {
                    (
                        t_first + h.t_s,
                        [h.alpha_deg, h.spin_rate_hat, h.airspeed_fps],
                    )
                })
                .collect()
        };
        // In words: `aileron effectiveness`, not the catalog's `aileron_effectiveness`.
        let effect = d.effect.to_string().replace('_', " ");
        let effect_words = if d.parameters.is_empty() {
            effect
        } else {
            format!("{effect} ({})", format_parameters(&d.parameters))
        };
        let lines = [
            ("measured", BLACK_RGB, measured),
            ("model", BLUE_RGB, simulated(&spin_before)),
            ("model + effect found", RED_RGB, simulated(&spin_after)),
        ];
        let panels: Vec<Panel> = ["alpha, deg", "Omega b/2V", "V, ft/s"]
            .iter()
            .enumerate()
            .map(|(k, ylabel)| Panel {
                ylabel: (*ylabel).to_owned(),
                series: lines
                    .iter()
                    .map(|(label, color, pts)| Series {
                        label: (*label).to_owned(),
                        color: *color,
                        width: 1,
                        points: pts.iter().map(|(t, v)| (*t, v[k])).collect(),
                    })
                    .collect(),
            })
            .collect();
        let p = dir.join("spin.png");
        crate::plot::time_panels(
            &p,
            &format!(
                "{}: measured, and the model from the same state; effect found: {effect_words}; first {SPIN_WINDOW_S:.0} s",
                run.info.name
            ),
            &panels,
            (1300, 800),
        )?;
        written.push(p);
    }
    let mut md = String::new();
    let _ = writeln!(md, "# Discovery on {}\n", run.info.name);
    if d.runs.len() > 1 {
        let _ = writeln!(
            md,
            "Fitted together with the other runs ({}): the effect, its parameters, the \
             criterion and the ranking are theirs jointly; the RMS values, pitot errors, spins \
             and plots are this run's.\n",
            d.runs.join(", ")
        );
    }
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
        "Criterion: partial F against the baseline at significance {} (critical value {:.1}), value {:.1}; \
         of the significant effects removing more than {:.0}% of the residual, the lowest \
         predicted squared error (PSE) is named.\n",
        crit.significance,
        d.criterion_threshold,
        d.criterion_value,
        100.0 * crit.min_reduction
    );
    let _ = writeln!(md, "## How sure\n");
    let _ = writeln!(
        md,
        "Verdict: **{}**. {}\n",
        d.verdict.name(),
        match d.verdict {
            Verdict::Named =>
                "One effect explains the discrepancy, significantly better than \
                               the runner-up.",
            Verdict::Ambiguous =>
                "The best effect is not significantly better than the \
                                   runner-up: this run cannot tell them apart.",
            Verdict::None => "No effect is significant, and the residual is at the noise floor.",
            Verdict::Unexplained =>
                "The residual stays well above the noise floor the \
                                     reduction implies: something the catalog does not hold.",
        }
    );
    if !d.parameters_se.is_empty() {
        let _ = writeln!(
            md,
            "| parameter | value | standard error | 95% interval | bootstrap standard error |\n|---|---|---|---|---|"
        );
        for (i, (name, v)) in d.parameters.iter().enumerate() {
            let se = d.parameters_se.get(i).map_or(f64::NAN, |x| x.1);
            let ci = d.parameters_ci95.get(i).map_or([f64::NAN; 2], |x| x.1);
            let bs = d.parameters_se_bootstrap.get(i).map_or(f64::NAN, |x| x.1);
            let _ = writeln!(
                md,
                "| {name} | {v:.4} | {se:.4} | {:.4} to {:.4} | {bs:.4} |",
                ci[0], ci[1]
            );
        }
        let _ = writeln!(
            md,
            "\nStandard errors from the fit refitted with each axis weighted by the noise it \
             carries, with the effective sample size, and from a steady tunnel-speed error (the \
             scatter of the estimated pitot errors over the root of their count), which no \
             residual shows; the bootstrap (moving blocks of residuals, {} refits) checks the \
             first part.\n",
            crit.bootstrap_draws
        );
    }
    if let Some(s2) = &d.second_effect {
        let _ = writeln!(
            md,
            "A second effect, named after the first: **{}** ({}; F {:.1} against {:.1} with \
             the first's columns in the fit, {:.0}% more of the residual). The overlay holds \
             both, and the parameters above are from the joint fit.\n",
            s2.effect,
            s2.parameters
                .iter()
                .zip(&s2.parameters_se)
                .map(|((n, v), (_, e))| format!("{n} = {v:.4} -/+ {e:.4}"))
                .collect::<Vec<_>>()
                .join(", "),
            s2.f,
            s2.threshold,
            100.0 * s2.share
        );
    }
    if let Some(r) = &d.runner_up {
        let _ = writeln!(
            md,
            "Runner-up: {} (F {:.1}, PSE {:.4}, removes {:.0}% of the residual).{}\n",
            r.effect,
            r.f,
            r.pse,
            100.0 * r.share,
            d.ambiguity_f.map_or(String::new(), |[f, fc]| format!(
                " The named effect's columns added to the runner-up's: F {f:.1} against {fc:.1} \
                 at {} (the encompassing test); their corrections correlate at {:.2} over this \
                 run (ambiguous from {}).",
                crit.ambiguity_significance,
                d.runner_up_correlation.unwrap_or(f64::NAN),
                crit.ambiguity_correlation
            ))
        );
    }
    if let Some(sep) = &d.separating_run {
        let _ = writeln!(
            md,
            "Cannot tell apart: {}. The run that would: {sep}.\n",
            d.ambiguous_with.join(" and ")
        );
    }
    let _ = writeln!(
        md,
        "Residual after the fit: {:.1} times the noise floor (unexplained above {}).\n",
        d.residual_over_noise, crit.unexplained_ratio
    );
    if let Some(rms) = d.pitot_error_rms_fps() {
        let _ = writeln!(
            md,
            "The pitot record's error was estimated at {} updates with every candidate (about \
             their mean): RMS {rms:.2} ft/s. The RMS values below are those left after it.\n",
            d.pitot_error_fps.len()
        );
    }
    let _ = writeln!(
        md,
        "| effect | F | critical F | share of residual removed | PSE | note |\n|---|---|---|---|---|---|"
    );
    for c in &d.ranking {
        let _ = writeln!(
            md,
            "| {} | {:.1} | {:.1} | {:.0}% | {:.4} | {} |",
            c.effect,
            c.score,
            c.threshold,
            100.0 * c.reduction,
            c.pse,
            c.rejected.clone().unwrap_or_default()
        );
    }
    let _ = writeln!(
        md,
        "\nRMS of measured minus model: `match` on every sample after the transient, without and \
         with the overlay written to effects.toml; and in the fit ({:.0} Hz samples, the pitot \
         record's errors estimated).\n\n\
         | axis | match before | match after | fit before | fit after |\n|---|---|---|---|---|",
        run.info.sample_rate_hz / crit.decimation(run.info.sample_rate_hz) as f64
    );
    for k in 0..6 {
        let _ = writeln!(
            md,
            "| {} | {:.4} | {:.4} | {:.4} | {:.4} |",
            AXES[k], match_before[k], match_after[k], before[k], after[k]
        );
    }
    let f = |c: &crate::sim::spin::SpinCharacteristics| {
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
    let _ = writeln!(
        md,
        "\n![spin](spin.png)\n\n![before](before.png)\n\n![after](after.png)"
    );
    let p = dir.join("report.md");
    write_atomic(&p, |w| w.write_all(md.as_bytes()))?;
    written.push(p);
    Ok(Report {
        files: written,
        match_before,
        match_after,
        spin_measured,
        spin_before: spin_before.characteristics,
        spin_after: spin_after.characteristics,
    })
}

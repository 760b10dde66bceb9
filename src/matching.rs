//! Coefficient matching (thesis 4.2, Fig. 4.50): the model evaluated along the measured states,
//! compared axis by axis with the coefficients reduced from the measurement.

use std::path::Path;

use plotters::prelude::*;
use serde::Serialize;

use crate::aero::{AeroModel, AeroOptions, AeroState};
use crate::blending::Method;
use crate::database::Database;
use crate::error::{Error, Result};
use crate::measure::{Reduced, Run, lift_drag};

/// The axes matched, in the thesis' order.
pub const AXES: [&str; 6] = ["CL", "CD", "CY", "Cl", "Cm", "Cn"];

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
    let model = AeroModel::new(db, options, run.info.controls, &run.info.airframe())?;
    Ok(rows
        .iter()
        .map(|r| {
            let st = AeroState::from_angles(
                r.alpha_deg,
                r.beta_deg,
                r.p_deg_s.to_radians(),
                r.q_deg_s.to_radians(),
                r.r_deg_s.to_radians(),
                r.v_fps,
            );
            wind_axes(&model.eval(&st).coeffs, r.alpha_deg)
        })
        .collect())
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
    let measured: Vec<[f64; 6]> = rows
        .iter()
        .map(|r| wind_axes(&r.coeffs(), r.alpha_deg))
        .collect();
    let mut out = Vec::new();
    for &method in methods {
        let model = model_along(
            db,
            run,
            AeroOptions {
                method,
                ..AeroOptions::default()
            },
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
    crate::plot::ensure_font()?;
    let dir = path
        .parent()
        .filter(|d| !d.as_os_str().is_empty())
        .unwrap_or(Path::new("."));
    std::fs::create_dir_all(dir).map_err(|e| Error::io(dir, e))?;
    let tmp = dir.join(format!(".match-{}.tmp.png", std::process::id()));
    let measured: Vec<[f64; 6]> = rows
        .iter()
        .map(|r| wind_axes(&r.coeffs(), r.alpha_deg))
        .collect();
    let draw = || -> std::result::Result<(), Box<dyn std::error::Error>> {
        let root = BitMapBackend::new(&tmp, (1200, 1300)).into_drawing_area();
        root.fill(&WHITE)?;
        let root = root.titled(title, ("sans-serif", 22))?;
        let panels = root.split_evenly((6, 1));
        let (t0, t1) = (rows[0].t_s, rows[rows.len() - 1].t_s);
        for (k, panel) in panels.iter().enumerate() {
            let vals = measured.iter().chain(model).map(|v| v[k]);
            let (lo, hi) = vals.fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), x| {
                (a.min(x), b.max(x))
            });
            let pad = ((hi - lo) * 0.05).max(1e-6);
            let mut chart = ChartBuilder::on(panel)
                .margin(6)
                .x_label_area_size(28)
                .y_label_area_size(60)
                .build_cartesian_2d(t0..t1, (lo - pad)..(hi + pad))?;
            chart
                .configure_mesh()
                .light_line_style(WHITE)
                .y_desc(AXES[k])
                .x_desc(if k == 5 { "t, s" } else { "" })
                .label_style(("sans-serif", 13))
                .draw()?;
            chart
                .draw_series(LineSeries::new(
                    rows.iter().zip(&measured).map(|(r, v)| (r.t_s, v[k])),
                    BLACK,
                ))?
                .label("measured (reduced)")
                .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], BLACK));
            chart
                .draw_series(LineSeries::new(
                    rows.iter().zip(model).map(|(r, v)| (r.t_s, v[k])),
                    RGBColor(214, 39, 40),
                ))?
                .label(label.to_owned())
                .legend(|(x, y)| {
                    PathElement::new(vec![(x, y), (x + 20, y)], RGBColor(214, 39, 40))
                });
            if k == 0 {
                chart
                    .configure_series_labels()
                    .background_style(WHITE.mix(0.8))
                    .border_style(BLACK)
                    .label_font(("sans-serif", 13))
                    .draw()?;
            }
        }
        root.present()?;
        Ok(())
    };
    draw().map_err(|e| {
        let _ = std::fs::remove_file(&tmp);
        Error::Invalid(format!("{}: drawing failed: {e}", path.display()))
    })?;
    std::fs::rename(&tmp, path).map_err(|e| Error::io(path, e))
}

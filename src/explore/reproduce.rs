//! `spinx reproduce`: regenerates everything under `results/` from the shipped sweep
//! scenarios: the thesis' twelve runs for five blending methods, the with-spin aileron
//! sensitivity, the maps, and the Markdown summaries that read them; and two discovery demos,
//! each a measured run synthesized with an effect hidden in it and what `spinx discover`
//! makes of it.

use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use crate::error::{Error, Result};
use crate::explore::execution::Backend;
use crate::explore::scenario::Scenario;
use crate::explore::sweep::{SweepJob, run_sweep};
use crate::model::database::Database;
use crate::output::write_atomic;
use crate::plot::{MapSpec, draw_map};

/// A map to draw from a product's results.
struct MapJob {
    file: &'static str,
    x: &'static str,
    y: &'static str,
    color: &'static str,
    filter: Option<(&'static str, &'static str)>,
    title: &'static str,
}

const fn map(
    file: &'static str,
    x: &'static str,
    y: &'static str,
    filter: Option<(&'static str, &'static str)>,
    title: &'static str,
) -> MapJob {
    MapJob {
        file,
        x,
        y,
        color: "mode",
        filter,
        title,
    }
}

/// The shipped sweeps and their maps.
fn products() -> Vec<(&'static str, Vec<MapJob>)> {
    vec![
        ("thesis-runs", vec![]),
        (
            "aileron-sensitivity",
            vec![
                map(
                    "b32r2.png",
                    "controls.aileron_with_spin",
                    "initial.alpha_deg",
                    Some(("case", "aileron-sensitivity/b32r2")),
                    "b32r2 (m2s2, CG 15%, right spin): mode over with-spin aileron and launch alpha",
                ),
                map(
                    "b33r4.png",
                    "controls.aileron_with_spin",
                    "initial.alpha_deg",
                    Some(("case", "aileron-sensitivity/b33r4")),
                    "b33r4 (m2s2, CG 15%, left spin): mode over with-spin aileron and launch alpha",
                ),
                map(
                    "b42r7.png",
                    "controls.aileron_with_spin",
                    "initial.alpha_deg",
                    Some(("case", "aileron-sensitivity/b42r7")),
                    "b42r7 (m2s4, CG 25%, right spin): mode over with-spin aileron and launch alpha",
                ),
            ],
        ),
        (
            "map-rudder-aileron",
            vec![
                map(
                    "cg15.png",
                    "controls.aileron_with_spin",
                    "rudder",
                    Some(("cg_x", "15")),
                    "CG 15% MAC: spin mode over rudder and with-spin aileron (HY-KAL)",
                ),
                map(
                    "cg25.png",
                    "controls.aileron_with_spin",
                    "rudder",
                    Some(("cg_x", "25")),
                    "CG 25% MAC: spin mode over rudder and with-spin aileron (HY-KAL)",
                ),
            ],
        ),
        (
            "map-aileron-effectiveness",
            vec![map(
                "modes.png",
                "controls.aileron_with_spin",
                "effects.aileron_effectiveness",
                None,
                "b32r2: spin mode over with-spin aileron and aileron effectiveness (HY-KAL)",
            )],
        ),
        (
            "map-elevator-cg",
            vec![
                map(
                    "modes.png",
                    "controls.elevator",
                    "cg.x",
                    None,
                    "Rudder 30 TEL: spin mode over elevator and CG (HY-KAL)",
                ),
                MapJob {
                    file: "mean-alpha.png",
                    x: "controls.elevator",
                    y: "cg.x",
                    color: "mean_alpha_deg",
                    filter: None,
                    title: "Rudder 30 TEL: mean angle of attack over elevator and CG",
                },
            ],
        ),
        (
            "map-basin-b29r11",
            vec![map(
                "basin.png",
                "initial.alpha_deg",
                "initial.spin_rate_deg_s",
                None,
                "b29r11: spin mode by launch alpha and launch spin rate (HY-KAL)",
            )],
        ),
    ]
}

/// The discovery demos: (product, measured-run scenario).
const DISCOVERIES: [(&str, &str); 2] = [
    ("discover-b32r2-aileron", "measured-b32r2-aileron"),
    ("discover-b29r11-tether", "measured-b29r11-tether"),
];

/// One discovery demo: synthesize the scenario's run (typical measurement noise), reduce it,
/// pick the baseline by matching, discover, and write the report into `dir`.
fn discovery_demo(
    scenario: &Path,
    dir: &Path,
    db: &Database,
    reduced: Option<Reduced>,
) -> Result<(String, Vec<PathBuf>)> {
    use crate::identify::measure::{
        ReduceOptions, Run, SynthOptions, reduce, synthesize, write_run,
    };
    let sc = Scenario::load(scenario)?;
    let mut spec = sc.runs[0].clone();
    if let Some(r) = reduced {
        // Discovery needs some seconds after the launch transient.
        spec.duration_s = r.duration_s.max(8.0);
        spec.window_s = spec.duration_s / 2.0;
    }
    let (info, m, _) = synthesize(db, &spec, &SynthOptions::typical())?;
    let work = dir.with_file_name(format!(
        ".{}.work",
        dir.file_name()
            .map_or("discover".into(), |n| n.to_string_lossy())
    ));
    let _ = std::fs::remove_dir_all(&work);
    let result = (|| -> Result<(crate::model::blending::Method, crate::identify::discover::Discovery, Vec<PathBuf>)> {
        write_run(&work, &info, &m)?;
        let run = Run::load(&work)?;
        let opts = ReduceOptions::default();
        let rows = reduce(&run, &opts)?;
        let (method, _) = crate::identify::matching::best_method(
            db,
            &[(&run, &rows[..])],
            &crate::model::blending::Method::THESIS,
        )?;
        let crit = crate::identify::discover::Criterion::default();
        let d = crate::identify::discover::discover(db, &run, &rows, method, &opts, &crit)?;
        let mut written =
            crate::identify::discover::write_report(dir, db, &run, &rows, &d, &opts, &crit)?.files;
        let p = dir.join("run.toml");
        std::fs::copy(work.join("run.toml"), &p).map_err(|e| Error::io(&p, e))?;
        written.push(p);
        Ok((method, d, written))
    })();
    // The work directory goes whether or not the demo succeeded.
    let _ = std::fs::remove_dir_all(&work);
    let (method, d, written) = result?;
    Ok((
        format!(
            "baseline {} (best by matching); missing effect: {}{}",
            method.label(),
            d.effect,
            if d.parameters.is_empty() {
                String::new()
            } else {
                format!(
                    " ({})",
                    crate::identify::discover::format_parameters(&d.parameters)
                )
            }
        ),
        written,
    ))
}

/// Options for a reduced run (CI): shorter runs and at most `max_runs` per sweep.
#[derive(Debug, Clone, Copy)]
pub struct Reduced {
    pub duration_s: f64,
    pub max_runs: usize,
}

/// Regenerates `out` (normally `results/`) from `scenarios`.
pub fn reproduce(
    scenarios: &Path,
    out: &Path,
    db: &Database,
    backend: &Backend,
    steps_per_dispatch: u32,
    reduced: Option<Reduced>,
    log: &mut dyn FnMut(&str),
) -> Result<Vec<PathBuf>> {
    let mut written = Vec::new();
    for (name, maps) in products() {
        let path = scenarios.join(format!("{name}.toml"));
        let sc = Scenario::load(&path)?;
        let spec = sc
            .sweep
            .as_ref()
            .ok_or_else(|| Error::Invalid(format!("{}: not a sweep", path.display())))?;
        let mut plan = crate::explore::plan::plan(&path, spec, sc.runs.clone())?;
        if let Some(r) = reduced {
            for c in &mut plan.cases {
                c.duration_s = r.duration_s;
                c.window_s = r.duration_s / 2.0;
            }
        }
        let dir = out.join(name);
        // A fresh run each time: the work directory holds the batches, the product only
        // the results.
        let work = out.join(format!(".{name}.work"));
        let _ = std::fs::remove_dir_all(&work);
        log(&format!("{name}: {} runs", plan.len()));
        let text = sc.text.clone();
        let job = SweepJob {
            plan: &plan,
            db,
            backend,
            steps_per_dispatch,
            out: &work,
            scenario_path: &path,
            scenario_text: &text,
            shard: None,
            resume: false,
            progress: false,
        };
        let runs = if let Some(r) = reduced {
            // The first batches only, as a shard of the sweep would.
            let mut p = plan.clone();
            p.batch = r.max_runs.max(1);
            let n = p.batches();
            let shard = crate::explore::results::Shard { k: 1, n: n.max(1) };
            run_sweep(
                &SweepJob {
                    plan: &p,
                    shard: Some(shard),
                    ..job
                },
                &mut |m| log(m),
            )?
        } else {
            run_sweep(&job, &mut |m| log(m))?
        };
        std::fs::create_dir_all(&dir).map_err(|e| Error::io(&dir, e))?;
        for f in ["results.csv", "summary.json", "sweep.json"] {
            std::fs::rename(work.join(f), dir.join(f)).map_err(|e| Error::io(dir.join(f), e))?;
            written.push(dir.join(f));
        }
        let _ = std::fs::remove_dir_all(&work);
        let results = dir.join("results.csv");
        for m in &maps {
            let spec = MapSpec {
                x: m.x.into(),
                y: m.y.into(),
                color: m.color.into(),
                filters: m
                    .filter
                    .iter()
                    .map(|(k, v)| (k.to_string(), v.to_string()))
                    .collect(),
                bins: 16,
                max_levels: 64,
                title: Some(m.title.into()),
            };
            let png = dir.join(m.file);
            match draw_map(&results, &spec, &png) {
                Ok(s) => {
                    log(&format!("{}: {s}", png.display()));
                    written.push(png);
                }
                // A reduced run may leave a slice empty.
                Err(e) if reduced.is_some() => log(&format!("{}: skipped: {e}", png.display())),
                Err(e) => return Err(e),
            }
        }
        let md = match name {
            "thesis-runs" => Some(thesis_summary(&results, runs.runs)?),
            "aileron-sensitivity" => Some(aileron_summary(&results)?),
            _ => None,
        };
        if let Some(md) = md {
            let p = dir.join("summary.md");
            write_atomic(&p, |w| w.write_all(md.as_bytes()))?;
            written.push(p);
        }
        let _ = runs;
    }
    for (name, scenario) in DISCOVERIES {
        let dir = out.join(name);
        let (line, files) = discovery_demo(
            &scenarios.join(format!("{scenario}.toml")),
            &dir,
            db,
            reduced,
        )?;
        log(&format!("{name}: {line}"));
        written.extend(files);
    }
    Ok(written)
}

/// Rows of a results file as maps from column to text.
fn read_rows(path: &Path) -> Result<Vec<BTreeMap<String, String>>> {
    let mut r =
        csv::Reader::from_path(path).map_err(|e| Error::input(path, None, None, e.to_string()))?;
    let h = r
        .headers()
        .map_err(|e| Error::input(path, Some(1), None, e.to_string()))?
        .clone();
    r.records()
        .map(|rec| {
            let rec = rec.map_err(|e| Error::input(path, None, None, e.to_string()))?;
            Ok(h.iter()
                .map(String::from)
                .zip(rec.iter().map(String::from))
                .collect())
        })
        .collect()
}

fn is_spin(mode: &str) -> bool {
    matches!(mode, "oscillatory" | "steep_nonoscillatory" | "flat")
}

fn short(mode: &str) -> &'static str {
    match mode {
        "oscillatory" => "osc",
        "steep_nonoscillatory" => "steep",
        "flat" => "flat",
        "erratic" => "erratic",
        "divergent" => "div",
        _ => "none",
    }
}

/// The methods of the thesis table, by the names the results CSV uses.
fn methods() -> [&'static str; 5] {
    crate::model::blending::Method::THESIS.map(crate::model::blending::Method::name)
}

fn method_label(m: &str) -> &'static str {
    m.parse::<crate::model::blending::Method>()
        .map_or("?", crate::model::blending::Method::label)
}

/// The thesis' Figures 4.60-4.71 as tables: per run and method, the mean over the entries
/// that spin, and the mean percent spread between methods.
fn thesis_summary(results: &Path, runs: usize) -> Result<String> {
    let rows = read_rows(results)?;
    let case =
        |r: &BTreeMap<String, String>| r["case"].trim_start_matches("thesis-runs/").to_owned();
    let mut cases: Vec<String> = Vec::new();
    for r in &rows {
        let c = case(r);
        if !cases.contains(&c) {
            cases.push(c);
        }
    }
    let mut s = String::new();
    let _ = writeln!(
        s,
        "# The thesis runs: spin characteristics per run and blending method\n"
    );
    let _ = writeln!(
        s,
        "Generated by `spinx reproduce` from `scenarios/thesis-runs.toml` ({runs} runs: the twelve \
         free-spin runs of thesis Table 4.1 for five blending methods, four launches each, launch \
         angle of attack 40-60 deg and airspeed 50-70 ft/s drawn at random; 60 s, statistics over \
         the last 30 s). Values are means over the launches that reached a spin (oscillatory, \
         steep nonoscillatory or flat); `-` where none did.\n"
    );
    // Modes.
    let _ = writeln!(s, "## Modes reached (of four launches)\n");
    let _ = writeln!(s, "| run | {} |", methods().map(method_label).join(" | "));
    let _ = writeln!(s, "|---|{}", "---|".repeat(methods().len()));
    for c in &cases {
        let mut line = format!("| {c} |");
        for m in methods() {
            let mut counts: BTreeMap<&str, usize> = BTreeMap::new();
            for r in rows.iter().filter(|r| case(r) == *c && r["method"] == m) {
                *counts.entry(short(&r["mode"])).or_default() += 1;
            }
            let text: Vec<String> = counts.iter().map(|(k, n)| format!("{n} {k}")).collect();
            let _ = write!(line, " {} |", text.join(", "));
        }
        let _ = writeln!(s, "{line}");
    }
    let chars = [
        (
            "mean_alpha_deg",
            "Average angle of attack, deg (thesis Fig. 4.60)",
            1,
        ),
        ("mean_beta_deg", "Average sideslip, deg (Fig. 4.61)", 1),
        (
            "mean_spin_rate_hat",
            "Average nondimensional spin rate (Fig. 4.62)",
            3,
        ),
        (
            "mean_sec_per_turn",
            "Average seconds per turn (Fig. 4.63)",
            2,
        ),
        ("mean_v_fps", "Average velocity, ft/s (Fig. 4.64)", 1),
        (
            "rms_alpha_deg",
            "RMS deviation of angle of attack, deg (Fig. 4.65)",
            2,
        ),
        (
            "rms_beta_deg",
            "RMS deviation of sideslip, deg (Fig. 4.66)",
            2,
        ),
        (
            "rms_spin_rate_hat",
            "RMS deviation of nondimensional spin rate (Fig. 4.67)",
            3,
        ),
        (
            "rms_sec_per_turn",
            "RMS deviation of seconds per turn (Fig. 4.68)",
            3,
        ),
        (
            "rms_v_fps",
            "RMS deviation of velocity, ft/s (Fig. 4.69)",
            2,
        ),
    ];
    let mut spreads = Vec::new();
    for (col, title, prec) in chars {
        let _ = writeln!(s, "\n## {title}\n");
        let _ = writeln!(s, "| run | {} |", methods().map(method_label).join(" | "));
        let _ = writeln!(s, "|---|{}", "---|".repeat(methods().len()));
        let mut run_spreads = Vec::new();
        for c in &cases {
            let mut line = format!("| {c} |");
            let mut per_method = Vec::new();
            for m in methods() {
                let v: Vec<f64> = rows
                    .iter()
                    .filter(|r| case(r) == *c && r["method"] == m && is_spin(&r["mode"]))
                    .filter_map(|r| r[col].parse::<f64>().ok())
                    .collect();
                if v.is_empty() {
                    line.push_str(" - |");
                } else {
                    let mean = v.iter().sum::<f64>() / v.len() as f64;
                    per_method.push(mean);
                    let _ = write!(line, " {mean:.prec$} |");
                }
            }
            let _ = writeln!(s, "{line}");
            if per_method.len() >= 2 {
                let mean = per_method.iter().sum::<f64>() / per_method.len() as f64;
                let (lo, hi) = per_method
                    .iter()
                    .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &x| {
                        (a.min(x), b.max(x))
                    });
                if mean.abs() > 1e-9 {
                    run_spreads.push(100.0 * (hi - lo) / mean.abs());
                }
            }
        }
        let spread = if run_spreads.is_empty() {
            f64::NAN
        } else {
            run_spreads.iter().sum::<f64>() / run_spreads.len() as f64
        };
        spreads.push((col, spread));
    }
    let _ = writeln!(
        s,
        "\n## Mean percent spread between methods (thesis Figs. 4.70-4.71)\n"
    );
    let _ = writeln!(
        s,
        "For each run, 100 (max - min) / |mean| over the methods that reached a spin, averaged \
         over the runs. The thesis compared each method with the free-spin data; without those \
         measurements this is the spread of the methods about their mean.\n"
    );
    let _ = writeln!(s, "| characteristic | mean spread, % |\n|---|---|");
    for (col, v) in spreads {
        if v.is_finite() {
            let _ = writeln!(s, "| {col} | {v:.1} |");
        } else {
            let _ = writeln!(s, "| {col} | - |");
        }
    }
    Ok(s)
}

/// Where the mode changes with with-spin aileron, per case, and the 12 versus 20 deg answer.
fn aileron_summary(results: &Path) -> Result<String> {
    let rows = read_rows(results)?;
    let mut by: BTreeMap<String, BTreeMap<i64, Vec<String>>> = BTreeMap::new();
    for r in &rows {
        let a: f64 = r["controls.aileron_with_spin"].parse().unwrap_or(f64::NAN);
        by.entry(
            r["case"]
                .trim_start_matches("aileron-sensitivity/")
                .to_owned(),
        )
        .or_default()
        .entry(a.round() as i64)
        .or_default()
        .push(r["mode"].clone());
    }
    let mut s = String::new();
    let _ = writeln!(s, "# With-spin aileron sensitivity\n");
    let _ = writeln!(
        s,
        "Generated by `spinx reproduce` from `scenarios/aileron-sensitivity.toml`: the with-spin \
         aileron runs b32r2, b33r4 (m2s2, CG 15.02%) and b42r7 (m2s4, CG 25.07%), HY-KAL, with-spin \
         aileron 0 to 20 deg in 1 deg steps, four launches each (launch alpha 40-60 deg, airspeed \
         50-70 ft/s). Each cell: the modes of the launches (osc = steep oscillatory, steep = very \
         steep nonoscillatory).\n"
    );
    let degs: Vec<i64> = by
        .values()
        .flat_map(|m| m.keys().copied())
        .collect::<std::collections::BTreeSet<_>>()
        .into_iter()
        .collect();
    let _ = writeln!(
        s,
        "| aileron, deg | {} |",
        by.keys().cloned().collect::<Vec<_>>().join(" | ")
    );
    let _ = writeln!(s, "|---|{}", "---|".repeat(by.len()));
    for d in &degs {
        let mut line = format!("| {d} |");
        for m in by.values() {
            let mut counts: BTreeMap<&str, usize> = BTreeMap::new();
            for mode in m.get(d).into_iter().flatten() {
                *counts.entry(short(mode)).or_default() += 1;
            }
            let t: Vec<String> = counts.iter().map(|(k, n)| format!("{n} {k}")).collect();
            let _ = write!(line, " {} |", t.join(", "));
        }
        let _ = writeln!(s, "{line}");
    }
    let _ = writeln!(s, "\n## Where the mode changes\n");
    for (case, m) in &by {
        let all = |d: i64, mode: &str| {
            m.get(&d)
                .is_some_and(|v| !v.is_empty() && v.iter().all(|x| x == mode))
        };
        let first_steep = m
            .iter()
            .find(|(_, v)| v.iter().any(|x| x == "steep_nonoscillatory"))
            .map(|(d, _)| *d);
        let all_steep_from = degs.iter().copied().find(|&d| {
            degs.iter()
                .filter(|&&e| e >= d)
                .all(|&e| all(e, "steep_nonoscillatory"))
        });
        let describe = |d: i64| {
            let mut c: BTreeMap<&str, usize> = BTreeMap::new();
            for x in m.get(&d).into_iter().flatten() {
                *c.entry(short(x)).or_default() += 1;
            }
            c.iter()
                .map(|(k, n)| format!("{n} {k}"))
                .collect::<Vec<_>>()
                .join(", ")
        };
        let _ = writeln!(
            s,
            "- **{case}**: first steep nonoscillatory spin at {} deg; every launch steep nonoscillatory from {} deg up. At 12 deg: {}; at 20 deg: {}. {}",
            first_steep.map_or("-".into(), |d| d.to_string()),
            all_steep_from.map_or("-".into(), |d| d.to_string()),
            describe(12),
            describe(20),
            if describe(12) != describe(20) {
                "20 deg and 12 deg give different modes in this model."
            } else {
                "20 deg and 12 deg give the same modes in this model."
            }
        );
    }
    Ok(s)
}

//! `spinx reproduce`: regenerates everything under `results/` from the shipped sweep
//! scenarios: the thesis' twelve runs for five blending methods, the with-spin aileron
//! sensitivity, the maps, and the Markdown summaries that read them; and two discovery demos,
//! each a measured run synthesized with an effect hidden in it and what `spinx discover`
//! makes of it.

use std::path::{Path, PathBuf};

use crate::error::{Error, Result};
use crate::explore::execution::Backend;
use crate::explore::scenario::Scenario;
use crate::explore::sweep::{SweepJob, run_sweep};
use crate::model::database::Database;
use crate::output::write_atomic;
use crate::plot::{MapSpec, draw_map};

mod boundaries;
mod demos;
mod findings;
mod periodic;
mod pictures;
mod recovery;
mod steady;
mod summaries;

use demos::{CAMPAIGN_DEMO, DISCOVERIES, campaign_demo, discovery_demo};
use summaries::{aileron_summary, thesis_summary, uncertainty_summary};

/// A map to draw from a product's results.
struct MapJob {
    file: &'static str,
    x: &'static str,
    y: &'static str,
    color: &'static str,
    filter: Option<(&'static str, &'static str)>,
    title: &'static str,
    kind: PictureKind,
}

/// How a product's picture shows its runs.
#[derive(Clone, Copy, PartialEq, Eq)]
enum PictureKind {
    /// A map over `x` and `y`.
    Map,
    /// A mode map whose cells are also marked with their spin direction.
    MapWithDirection,
    /// A sensitivity picture over `x`: mode share, mean alpha and Omega b/2V, with the
    /// spread over the other inputs (`y` unused).
    Sensitivity,
}

/// The sensitivity picture of the runs matching `filter`, over `x`.
const fn sensitivity(
    file: &'static str,
    x: &'static str,
    filter: Option<(&'static str, &'static str)>,
    title: &'static str,
) -> MapJob {
    MapJob {
        file,
        x,
        y: "",
        color: "mode",
        filter,
        title,
        kind: PictureKind::Sensitivity,
    }
}

/// A map of the turns for recovery (unrecovered cells crossed).
const fn turns_map(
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
        color: "recovery_turns",
        filter,
        title,
        kind: PictureKind::Map,
    }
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
        kind: PictureKind::Map,
    }
}

/// The shipped sweeps and their maps.
fn products() -> Vec<(&'static str, Vec<MapJob>)> {
    vec![
        ("thesis-runs", vec![]),
        (
            "aileron-sensitivity",
            vec![
                sensitivity(
                    "b32r2.png",
                    "controls.aileron_with_spin",
                    Some(("case", "aileron-sensitivity/b32r2")),
                    "b32r2 (m2s2, CG 15%, right spin): the spin against with-spin aileron, over 4 launch alphas",
                ),
                sensitivity(
                    "b33r4.png",
                    "controls.aileron_with_spin",
                    Some(("case", "aileron-sensitivity/b33r4")),
                    "b33r4 (m2s2, CG 15%, left spin): the spin against with-spin aileron, over 4 launch alphas",
                ),
                sensitivity(
                    "b42r7.png",
                    "controls.aileron_with_spin",
                    Some(("case", "aileron-sensitivity/b42r7")),
                    "b42r7 (m2s4, CG 25%, right spin): the spin against with-spin aileron, over 4 launch alphas",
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
                    kind: PictureKind::Map,
                },
            ],
        ),
        (
            "map-rudder-aileron-fine",
            vec![
                map(
                    "cg15.png",
                    "controls.aileron_with_spin",
                    "controls.rudder",
                    Some(("cg_x", "15")),
                    "CG 15%, refined: mode over rudder and with-spin aileron (HY-KAL)",
                ),
                map(
                    "cg25.png",
                    "controls.aileron_with_spin",
                    "controls.rudder",
                    Some(("cg_x", "25")),
                    "CG 25%, refined: mode over rudder and with-spin aileron (HY-KAL)",
                ),
            ],
        ),
        (
            "map-cg-aileron-b32r2",
            vec![map(
                "modes.png",
                "controls.aileron_with_spin",
                "cg.x",
                None,
                "b32r2's controls, refined: mode over with-spin aileron and CG (HY-KAL)",
            )],
        ),
        (
            "mc-uncertainty-b32r2",
            vec![
                map(
                    "damping-aileron.png",
                    "effects.aileron_effectiveness",
                    "effects.rate_damping",
                    None,
                    "b32r2, aero uncertainty: mode over aileron power and rate damping",
                ),
                map(
                    "rotary-cn0.png",
                    "effects.asymmetry_cn0",
                    "effects.rotary_scale",
                    None,
                    "b32r2, aero uncertainty: mode over Cn0 and the rotary factor",
                ),
            ],
        ),
        (
            "mc-uncertainty-b29r11",
            vec![
                map(
                    "damping-rotary.png",
                    "effects.rotary_scale",
                    "effects.rate_damping",
                    None,
                    "b29r11, aero uncertainty: mode over the rotary factor and rate damping",
                ),
                map(
                    "rudder-cn0.png",
                    "effects.asymmetry_cn0",
                    "effects.rudder_effectiveness",
                    None,
                    "b29r11, aero uncertainty: mode over Cn0 and rudder power",
                ),
            ],
        ),
        ("recovery-modes", vec![]),
        (
            "recovery-map-b32r2",
            vec![
                turns_map(
                    "steep.png",
                    "controls.schedule.0.rudder",
                    "controls.schedule.0.elevator",
                    Some(("case", "recovery-map-b32r2/steep")),
                    "b32r2, steep spin: turns for recovery by recovery rudder and elevator",
                ),
                turns_map(
                    "oscillatory.png",
                    "controls.schedule.0.rudder",
                    "controls.schedule.0.elevator",
                    Some(("case", "recovery-map-b32r2/oscillatory")),
                    "b32r2 at 12 deg aileron, oscillatory: turns for recovery by rudder and elevator",
                ),
            ],
        ),
        (
            "recovery-cg",
            vec![turns_map(
                "turns.png",
                "controls.aileron_with_spin",
                "cg.x",
                None,
                "PARE from b32r2's spins: turns for recovery over with-spin aileron and CG",
            )],
        ),
        (
            "map-basin-b29r11",
            vec![MapJob {
                kind: PictureKind::MapWithDirection,
                ..map(
                    "basin.png",
                    "initial.alpha_deg",
                    "initial.spin_rate_deg_s",
                    None,
                    "b29r11: spin mode and direction by launch alpha and launch spin rate (HY-KAL)",
                )
            }],
        ),
    ]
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
                if c.schedule.is_empty() {
                    c.duration_s = r.duration_s;
                    c.window_s = r.duration_s / 2.0;
                } else {
                    // The input stays where the sweep times it; what follows is cut short.
                    c.recovery.max_s = c.recovery.max_s.min(r.duration_s);
                }
            }
        }
        let dir = out.join(name);
        // A fresh run each time: the work directory holds the batches, the product only
        // the results.
        let work = out.join(format!(".{name}.work"));
        let _ = std::fs::remove_dir_all(&work);
        log(&match &plan.refine {
            Some(_) => format!("{name}: refined over a finest grid of {} runs", plan.len()),
            None => format!("{name}: {} runs", plan.len()),
        });
        let text = sc.text.clone();
        let job = SweepJob {
            effects_hash: None,
            plan: &plan,
            db,
            backend,
            steps_per_dispatch,
            out: &work,
            scenario_path: &path,
            scenario_text: &text,
            shard: None,
            resume: false,
            strict: false,
            progress: crate::explore::sweep::ProgressStyle::Hidden,
            gpu_lanes: None,
            stop: None,
            gpu_stats: None,
        };
        let runs = if let Some(r) = reduced {
            // The first batches only, as a shard of the sweep would.
            let mut p = plan.clone();
            p.batch = r.max_runs.max(1);
            // A refined sweep: its first coarse cell.
            let n = match &p.refine {
                Some(refine) => crate::explore::refine::coarse_cells(&p, refine),
                None => p.batches(),
            };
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
        crate::output::create_dir(&dir)?;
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
                direction: m.kind == PictureKind::MapWithDirection,
                boundaries: Vec::new(),
            };
            let png = dir.join(m.file);
            let drawn = if m.kind == PictureKind::Sensitivity {
                crate::plot::sensitivity::draw_sensitivity(&results, m.x, m.filter, &png, m.title)
            } else {
                draw_map(&results, &spec, &png)
            };
            match drawn {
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
            "recovery-modes" => Some(recovery::modes_summary(&results)?),
            "recovery-map-b32r2" => Some(recovery::map_summary(&results)?),
            "recovery-cg" => Some(recovery::cg_summary(&results)?),
            _ if name.starts_with("mc-uncertainty-") => {
                let factors: Vec<String> = plan
                    .axes
                    .iter()
                    .filter(|a| !matches!(a, crate::explore::plan::Axis::Grid { .. }))
                    .map(|a| a.key().to_owned())
                    .collect();
                Some(uncertainty_summary(&results, name, &factors)?)
            }
            _ => None,
        };
        if let Some(md) = md {
            let p = dir.join("summary.md");
            write_atomic(&p, |w| w.write_all(md.as_bytes()))?;
            written.push(p);
        }
    }
    written.extend(steady::equilibria_product(
        scenarios,
        out,
        db,
        &out.join("aileron-sensitivity").join("results.csv"),
        log,
    )?);
    written.extend(periodic::periodic_product(
        scenarios,
        out,
        db,
        &out.join("aileron-sensitivity").join("results.csv"),
        reduced,
        log,
    )?);
    written.extend(pictures::spin_pictures(scenarios, out, db, reduced)?);
    written.extend(recovery::pictures(scenarios, out, db, reduced)?);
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
    let (line, files) = campaign_demo(scenarios, &out.join(CAMPAIGN_DEMO), db, reduced)?;
    log(&format!("{CAMPAIGN_DEMO}: {line}"));
    written.extend(files);
    // Last: the findings are read from what the studies above wrote.
    written.push(findings::write_readme(out)?);
    Ok(written)
}

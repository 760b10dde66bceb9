//! `results/periodic/boundaries-*`: the predicted mode boundaries (`spinx boundaries`) over
//! the two refined maps, rudder x with-spin aileron and CG x with-spin aileron, each map drawn
//! with its curves and its boundary cells counted against them (issue 26, item 5).

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use rayon::prelude::*;

use crate::error::{Error, Result};
use crate::explore::axes::{AxisValue, apply};
use crate::explore::boundaries::{BoundariesRequest, boundaries_in};
use crate::explore::periodic::analyse_run;
use crate::explore::scenario::Scenario;
use crate::model::database::Database;
use crate::plot::MapSpec;
use crate::plot::map::draw_map_counted;
use crate::steady::attractor::AttractorRules;

const AILERON: &str = "controls.aileron_with_spin";

/// A picture: its file, the map's filter, its title.
type Picture = (
    &'static str,
    Option<(&'static str, &'static str)>,
    &'static str,
);

/// One map: its product, scenario, the continuations (along, over, output directory) and the
/// pictures (file, filter, title).
struct BoundaryMap {
    product: &'static str,
    y: &'static str,
    along: &'static [(&'static str, &'static str, &'static str)],
    pictures: &'static [Picture],
}

const MAPS: [BoundaryMap; 2] = [
    BoundaryMap {
        product: "map-rudder-aileron-fine",
        y: "controls.rudder",
        along: &[
            (
                AILERON,
                "controls.rudder",
                "boundaries-rudder-aileron/along-aileron",
            ),
            (
                "controls.rudder",
                AILERON,
                "boundaries-rudder-aileron/along-rudder",
            ),
        ],
        pictures: &[
            (
                "boundaries-rudder-aileron/cg15.png",
                Some(("cg.x", "15")),
                "CG 15%: the refined map and its predicted boundaries",
            ),
            (
                "boundaries-rudder-aileron/cg25.png",
                Some(("cg.x", "25")),
                "CG 25%: the refined map and its predicted boundaries",
            ),
        ],
    },
    BoundaryMap {
        product: "map-cg-aileron-b32r2",
        y: "cg.x",
        along: &[(AILERON, "cg.x", "boundaries-cg-aileron/along-aileron")],
        pictures: &[(
            "boundaries-cg-aileron/modes.png",
            None,
            "b32r2: the refined CG map and its predicted boundaries",
        )],
    },
];

/// Computes the boundaries into `dir` (results/periodic), draws them over the maps in `out`,
/// and returns the summary's section and the files written.
pub fn boundary_maps(
    scenarios: &Path,
    out: &Path,
    dir: &Path,
    db: &Database,
    log: &mut dyn FnMut(&str),
) -> Result<(String, Vec<PathBuf>)> {
    let mut md = String::new();
    let mut written = Vec::new();
    let mut rows: Vec<Vec<String>> = Vec::new();
    let _ = writeln!(
        md,
        "\n## Boundaries over the maps\n\n\
         `spinx boundaries` continues the steady spins and the periodic orbits along one key of \
         a map at each grid value of the other, and keeps the special points that begin or end \
         a stable one: folds and Hopf points of the steady spins, folds, period doublings and \
         torus bifurcations of cycles, each with a stable side (orbits at {} substeps). \
         `spinx map --boundaries` draws them over the refined maps of `results/` and counts the \
         map's boundary cells (a cell whose runs disagree, or whose mode differs from a \
         neighbour's) within one cell of a curve; of the rest, those where two stable \
         attractors coexist (a basin boundary: the launch decides, and no local bifurcation \
         draws it), and those past a torus bifurcation, where the oscillation goes on as a \
         torus attractor that the continuation of periodic orbits does not follow \
         (`agreement.csv`).\n\n\
         | map | continuations | boundary cells | within one cell of a curve | two attractors coexist | past a torus bifurcation | unexplained |\n\
         |---|---|---|---|---|---|---|",
        crate::explore::boundaries::BOUNDARY_SUBSTEPS
    );
    for m in &MAPS {
        let scenario = scenarios.join(format!("{}.toml", m.product));
        let sc = Scenario::load(&scenario)?;
        let mut dirs = Vec::new();
        let mut continuations = 0;
        let t0 = std::time::Instant::now();
        for (along, over, sub) in m.along {
            let req = BoundariesRequest {
                scenario: scenario.clone(),
                db: None,
                along: along.to_string(),
                over: over.to_string(),
                out: dir.join(sub),
                substeps: None,
                progress: Default::default(),
            };
            let b = boundaries_in(&req, &sc, db)?;
            continuations += b.continuations;
            log(&format!(
                "{}: {} boundary points along {along} over {over}",
                m.product,
                b.boundaries.len()
            ));
            written.extend(b.files);
            dirs.push(req.out);
        }
        log(&format!(
            "{}: boundaries in {:.1} s",
            m.product,
            t0.elapsed().as_secs_f64()
        ));
        for (file, filter, title) in m.pictures {
            let spec = MapSpec {
                x: AILERON.into(),
                y: m.y.into(),
                color: "mode".into(),
                filters: filter
                    .iter()
                    .map(|(k, v)| (k.to_string(), v.to_string()))
                    .collect(),
                bins: 16,
                max_levels: 64,
                title: Some(title.to_string()),
                direction: false,
                boundaries: dirs.clone(),
            };
            let png = dir.join(file);
            let (summary, a) =
                draw_map_counted(&out.join(m.product).join("results.csv"), &spec, &png)?;
            log(&format!("{}: {summary}", png.display()));
            let a = a.unwrap_or_default();
            let pct = |n: usize| {
                format!(
                    "{n} ({:.0}%)",
                    100.0 * n as f64 / a.boundary_cells.max(1) as f64
                )
            };
            let _ = writeln!(
                md,
                "| [{file}]({file}) | {continuations} | {} | {} | {} | {} | {} |",
                a.boundary_cells,
                pct(a.near_curve),
                pct(a.coexistence),
                pct(a.beyond_torus),
                pct(a.unexplained)
            );
            rows.push(vec![
                file.to_string(),
                a.boundary_cells.to_string(),
                a.near_curve.to_string(),
                a.coexistence.to_string(),
                a.beyond_torus.to_string(),
                a.unexplained.to_string(),
            ]);
            written.push(png);
        }
    }
    // The counts as a table of their own (results/README's findings read it).
    let p = dir.join("agreement.csv");
    crate::output::write_atomic(&p, |w| {
        let mut c = csv::Writer::from_writer(w);
        c.write_record([
            "map",
            "boundary_cells",
            "near_curve",
            "coexistence",
            "beyond_torus",
            "unexplained",
        ])?;
        for r in &rows {
            c.write_record(r)?;
        }
        c.flush()?;
        Ok(())
    })?;
    written.push(p);
    md.push_str(&past_the_torus(scenarios, db)?);
    Ok((md, written))
}

/// What b32r2's runs settle into past the torus bifurcation of the period-1 orbit, on the CG
/// map where the oscillatory region reaches furthest beyond it: the attractor of a run from
/// the map's launch at each CG and with-spin aileron.
fn past_the_torus(scenarios: &Path, db: &Database) -> Result<String> {
    let sc = Scenario::load(&scenarios.join("map-cg-aileron-b32r2.toml"))?;
    let cgs = [20.0, 26.0, 29.0];
    let ailerons = [12.0, 13.0, 14.0, 15.0, 15.5, 16.0];
    let cells: Vec<(f64, f64)> = cgs
        .iter()
        .flat_map(|&c| ailerons.iter().map(move |&a| (c, a)))
        .collect();
    let rules = AttractorRules::default();
    let names = cells
        .par_iter()
        .map(|&(cg, a)| {
            let mut spec = sc.runs[0].clone();
            for (k, v) in [("cg.x", cg), (AILERON, a)] {
                apply(&mut spec, k, &AxisValue::Num(v)).map_err(Error::Invalid)?;
            }
            let an = analyse_run(db, &spec, &rules)?;
            Ok(match (&an.attractor, &an.orbit) {
                (crate::steady::attractor::Attractor::Periodic, Some(o)) => {
                    format!("periodic {}", o.returns)
                }
                (att, _) => att.name().to_owned(),
            })
        })
        .collect::<Result<Vec<String>>>()?;
    let mut md = String::new();
    let _ = writeln!(
        md,
        "\nPast the torus bifurcation (CG map): what b32r2's run from the map's launch settles \
         into (`spinx periodic`), by CG (rows) and with-spin aileron (columns, deg). The \
         period-1 orbit is unstable there; the oscillation lives on as a torus, locked on it \
         (periodic 3 or 4) or chaotic, until the steep spin takes over.\n\n\
         | CG, % MAC | {} |\n|---|{}",
        ailerons.map(|a| a.to_string()).join(" | "),
        "---|".repeat(ailerons.len())
    );
    for (i, cg) in cgs.iter().enumerate() {
        let row = &names[i * ailerons.len()..(i + 1) * ailerons.len()];
        let _ = writeln!(md, "| {cg} | {} |", row.join(" | "));
    }
    Ok(md)
}

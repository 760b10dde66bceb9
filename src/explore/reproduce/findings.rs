//! `results/README.md`: the key findings, each a sentence with its number and a link to its
//! study, read from the studies' own outputs as `reproduce` has just written them; then the
//! list of studies (`results-readme.md`). A finding whose files a reduced run did not write is
//! left out.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use crate::error::Result;

/// The rows of `out/rel` (column to text), if the file is there.
fn table(out: &Path, rel: &str) -> Option<Vec<BTreeMap<String, String>>> {
    super::summaries::read_rows(&out.join(rel)).ok()
}

/// Cell `c` of row `r` as a number.
fn num(r: &BTreeMap<String, String>, c: &str) -> Option<f64> {
    r.get(c)?.parse().ok()
}

/// Cell `c` of row `r` as text ("" where the column is missing).
fn cell<'a>(r: &'a BTreeMap<String, String>, c: &str) -> &'a str {
    r.get(c).map_or("", String::as_str)
}

/// HY-KAL over the twelve thesis runs (each from several launches): how many spin as the
/// tunnel did, oscillatory from every launch, and which do not.
fn thesis(out: &Path) -> Option<String> {
    let rows = table(out, "thesis-runs/results.csv")?;
    let (cm, cmode, ccase) = ("method", "mode", "case");
    let mut cases: Vec<(&str, bool)> = Vec::new();
    for r in rows.iter().filter(|r| cell(r, cm) == "hykal") {
        let name = cell(r, ccase).rsplit('/').next().unwrap_or(cell(r, ccase));
        let osc = cell(r, cmode) == "oscillatory";
        match cases.iter_mut().find(|(n, _)| *n == name) {
            Some((_, all)) => *all &= osc,
            None => cases.push((name, osc)),
        }
    }
    let steep: Vec<&str> = cases.iter().filter(|c| !c.1).map(|c| c.0).collect();
    (!cases.is_empty()).then(|| {
        format!(
            "With HY-KAL blending the model spins as the tunnel did, oscillatory, in {} of the \
             {} free-spin runs; the other {} ({}), with 20 deg of aileron with the spin, spin \
             steep and nonoscillatory instead ([thesis-runs](thesis-runs/summary.md)).",
            cases.len() - steep.len(),
            cases.len(),
            steep.len(),
            steep.join(", ")
        )
    })
}

/// The fold where b32r2's steep spin begins.
fn fold(out: &Path) -> Option<String> {
    let rows = table(out, "equilibria/b32r2-aileron/branch.csv")?;
    let (cs, ca, cl) = ("special", "alpha_deg", "controls.aileron_with_spin");
    let at = rows
        .iter()
        .filter(|r| cell(r, cs) == "fold" && num(r, ca).is_some_and(|a| (15.0..35.0).contains(&a)))
        .filter_map(|r| num(r, cl))
        .fold(f64::NAN, f64::min);
    at.is_finite().then(|| {
        format!(
            "b32r2's steep spin is a stable steady spin that exists only above {at:.2} deg of \
             with-spin aileron, where its branch folds; below the fold only the oscillatory spin \
             remains, which is why the thesis' 12 deg oscillated ([equilibria](equilibria/summary.md))."
        )
    })
}

/// The oscillatory spin as a periodic orbit: its period, and where it loses stability.
fn orbit(out: &Path) -> Option<String> {
    let rows = table(out, "periodic/orbits.csv")?;
    let (cm, co, cp, ck) = ("method", "orbit", "period_s", "returns");
    let hykal: Vec<&BTreeMap<String, String>> = rows
        .iter()
        .filter(|r| cell(r, cm) == "hykal" && cell(r, co) == "attractor")
        .collect();
    let periods: Vec<f64> = hykal
        .iter()
        .filter(|r| cell(r, ck) == "1")
        .filter_map(|r| num(r, cp))
        .collect();
    let (lo, hi) = crate::plot::style::extent(periods.iter().copied());
    if periods.is_empty() {
        return None;
    }
    let torus = table(out, "periodic/b32r2-aileron/cycles.csv").and_then(|rows| {
        let (cs, cl) = ("special", "controls.aileron_with_spin");
        let at = rows
            .iter()
            .filter(|r| cell(r, cs) == "torus")
            .filter_map(|r| num(r, cl))
            .fold(f64::NAN, f64::min);
        at.is_finite().then_some(at)
    });
    Some(format!(
        "The tunnel's oscillatory spin is a periodic orbit of the model: in {} of the {} \
         rudder-only runs (HY-KAL) one of period {lo:.2}-{hi:.2} s{} ([periodic](periodic/summary.md)).",
        periods.len(),
        hykal.len(),
        torus.map_or(String::new(), |t| format!(
            "; on b32r2 it loses its stability at a torus bifurcation at {t:.2} deg of \
             with-spin aileron"
        ))
    ))
}

/// How much of the refined maps' boundaries the bifurcations predict.
fn boundaries(out: &Path) -> Option<String> {
    let rows = table(out, "periodic/agreement.csv")?;
    let share = |r: &BTreeMap<String, String>, c: &str| {
        Some(100.0 * num(r, c)? / num(r, "boundary_cells")?.max(1.0))
    };
    let rudder = rows.iter().find(|r| cell(r, "map").ends_with("cg15.png"))?;
    let cg = rows
        .iter()
        .find(|r| cell(r, "map").contains("cg-aileron"))?;
    Some(format!(
        "The maps' boundaries are bifurcations, or basin boundaries between coexisting spins: \
         on the refined rudder x aileron map (CG 15%) {:.0}% of the boundary cells lie within \
         one cell of a predicted fold, Hopf or torus curve and {:.0}% where two stable spins \
         coexist; on the CG map {:.0}% lie past the oscillatory orbit's torus bifurcation, \
         where the oscillation goes on as a torus, phase-locked or chaotic \
         ([periodic](periodic/summary.md)).",
        share(rudder, "near_curve")?,
        share(rudder, "coexistence")?,
        share(cg, "beyond_torus")?
    ))
}

/// The uncertainty Monte Carlo of b32r2: how often it spins steep.
fn uncertainty(out: &Path) -> Option<String> {
    let text = std::fs::read_to_string(out.join("mc-uncertainty-b32r2/summary.json")).ok()?;
    let v: serde_json::Value = serde_json::from_str(&text).ok()?;
    let runs = v["runs"].as_u64()?;
    let f = |m: &str| v["modes"][m]["fraction"].as_f64().unwrap_or(0.0);
    Some(format!(
        "Over the model's own aerodynamic uncertainty (rotary, damping, control powers, Cn0), \
         b32r2 spins steep in {:.0}% of {runs} runs and oscillatory in {:.0}%: the tunnel's \
         mode is well inside the model's uncertainty ([mc-uncertainty-b32r2](mc-uncertainty-b32r2/summary.md)).",
        100.0 * f("steep_nonoscillatory"),
        100.0 * f("oscillatory")
    ))
}

/// The spiral dives of the fine map.
fn spiral(out: &Path) -> Option<String> {
    let rows = table(out, "map-rudder-aileron-fine/results.csv")?;
    let (cmode, cr, ca) = ("mode", "rudder", "mean_alpha_deg");
    let dives: Vec<&BTreeMap<String, String>> = rows
        .iter()
        .filter(|r| cell(r, cmode) == "spiral_dive")
        .collect();
    if dives.is_empty() {
        return None;
    }
    let top = dives
        .iter()
        .filter_map(|r| num(r, cr).map(f64::abs))
        .fold(0.0, f64::max);
    let (lo, hi) = crate::plot::style::extent(dives.iter().filter_map(|r| num(r, ca)));
    Some(format!(
        "With {top:.0} deg of rudder or less the airplane need not spin at all: {} of the fine \
         map's {} runs spiral down at a mean alpha of {lo:.1}-{hi:.1} deg instead \
         (`spiral_dive`) ([map-rudder-aileron-fine](map-rudder-aileron-fine/)).",
        dives.len(),
        rows.len()
    ))
}

/// What discovery names on the b32r2 record.
fn discovery(out: &Path) -> Option<String> {
    let text = std::fs::read_to_string(out.join("discover-b32r2-aileron/report.json")).ok()?;
    let v: serde_json::Value = serde_json::from_str(&text).ok()?;
    let effect = v["effect"].as_str()?;
    let (name, value) = v["parameters"].as_object()?.iter().next()?;
    Some(format!(
        "From a synthetic record of b32r2 made with its ailerons at half power (it oscillates, \
         as the tunnel's did), discovery names `{effect}` ({name} {:.2}) as what the model \
         misses, and the model with it spins as measured \
         ([discover-b32r2-aileron](discover-b32r2-aileron/report.md)).",
        value.as_f64()?
    ))
}

/// How the named recovery inputs compare over the thesis' spin modes.
fn recovery(out: &Path) -> Option<String> {
    let rows = table(out, "recovery-modes/results.csv")?;
    let of = |input: &str| -> Vec<&BTreeMap<String, String>> {
        rows.iter()
            .filter(|r| cell(r, "recovery_input") == input)
            .collect()
    };
    let median = |mut v: Vec<f64>| -> Option<f64> {
        v.sort_by(f64::total_cmp);
        (!v.is_empty()).then(|| v[v.len() / 2])
    };
    let rec = |g: &[&BTreeMap<String, String>]| {
        g.iter().filter(|r| cell(r, "recovered") == "true").count()
    };
    let turns = |g: &[&BTreeMap<String, String>]| {
        median(g.iter().filter_map(|r| num(r, "recovery_turns")).collect())
    };
    let rudder = of("rudder-only");
    let pare = of("pare");
    // PARE's worst case: the fewest recovered, with its share of extrapolated steps.
    let mut cases: Vec<&str> = pare.iter().map(|r| cell(r, "case")).collect();
    cases.dedup();
    let worst = cases
        .iter()
        .map(|c| {
            let g: Vec<_> = pare
                .iter()
                .copied()
                .filter(|r| cell(r, "case") == *c)
                .collect();
            let ex = g
                .iter()
                .filter_map(|r| num(r, "extrapolated_share"))
                .sum::<f64>()
                / g.len().max(1) as f64;
            (c.rsplit('/').next().unwrap_or(c), rec(&g), g.len(), ex)
        })
        .min_by_key(|w| w.1)?;
    Some(format!(
        "Held until the rotation stops, full rudder against the spin gets every spin mode of the \
         thesis' configurations out in the model ({} of {} runs, a median of {:.2} turns); PARE \
         recovers {} of {} (median {:.2} turns), and from {}'s spin {} of {}, where {:.0}% of its \
         steps rest on tables extrapolated below -5 deg of alpha: the model is unvalidated in \
         the recovery phase ([recovery-modes](recovery-modes/summary.md)).",
        rec(&rudder),
        rudder.len(),
        turns(&rudder)?,
        rec(&pare),
        pare.len(),
        turns(&pare)?,
        worst.0,
        worst.1,
        worst.2,
        100.0 * worst.3
    ))
}

/// Writes `out/README.md`; returns its path.
pub fn write_readme(out: &Path) -> Result<PathBuf> {
    let findings: Vec<String> = [
        thesis,
        fold,
        orbit,
        boundaries,
        uncertainty,
        spiral,
        recovery,
        discovery,
    ]
    .iter()
    .filter_map(|f| f(out))
    .collect();
    let mut text = String::from(
        "# Results\n\n## Key findings\n\nRead by `spinx reproduce` from the studies below, as it \
         wrote them.\n\n",
    );
    for f in &findings {
        text.push_str(&format!("- {f}\n"));
    }
    text.push_str("\n## The studies\n\n");
    text.push_str(include_str!("results-readme.md").trim_start());
    let p = out.join("README.md");
    crate::output::write_atomic(&p, |w| w.write_all(text.as_bytes()))?;
    Ok(p)
}

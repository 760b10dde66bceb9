//! The recovery studies' summaries (`results/recovery-*/summary.md`), read from their
//! `results.csv`: the share recovered, the turns (median and 90th percentile), the time and
//! the fall at full scale, and how much of each rests on extrapolated tables; each with the
//! model's validity caveat for this phase.

use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use super::Reduced;
use super::summaries::read_rows;
use crate::error::{Error, Result};
use crate::explore::scenario::Scenario;
use crate::model::database::Database;

type Row = BTreeMap<String, String>;

/// What every recovery summary says first.
const CAVEAT: &str = "**Validity.** The tables were measured for the developed spin (static, \
forced-oscillation and rotary-balance data around it), and the thesis leaves the model \
unvalidated in the recovery phase (section 5). A recovery input takes the airplane through \
angles and rates the tables were not built for: below -5 deg of alpha (0 deg on the rotary \
table) every lookup is extrapolated, and `extrapolated_share` gives the share of each run's \
steps after the input that rest on that. Read these figures as a comparison across modes, CGs \
and inputs from which to plan a test, not as a prediction of the turns a model will take.";

/// How the inputs are timed and what counts as recovered, for the summaries.
const CRITERION: &str = "Recovered: |Omega_v| (the rotation about the vertical) below 30 deg/s \
and alpha below 20 deg, both held 0.5 s, within 30 s of the input (`[recovery]` defaults). \
Turns are counted from the input to then; time and fall are given at full scale (the 1/49 \
model, Froude scaling: times x 7, lengths x 49).";

fn num(r: &Row, c: &str) -> Option<f64> {
    r.get(c)?.parse().ok()
}

fn cell<'a>(r: &'a Row, c: &str) -> &'a str {
    r.get(c).map_or("", String::as_str)
}

/// The median and the 90th percentile (nearest rank) of `v`.
fn median_p90(mut v: Vec<f64>) -> Option<(f64, f64)> {
    if v.is_empty() {
        return None;
    }
    v.sort_by(f64::total_cmp);
    let n = v.len();
    let median = if n % 2 == 1 {
        v[n / 2]
    } else {
        0.5 * (v[n / 2 - 1] + v[n / 2])
    };
    let p90 = v[((0.9 * n as f64).ceil() as usize).clamp(1, n) - 1];
    Some((median, p90))
}

fn fmt(x: Option<f64>, digits: usize) -> String {
    x.map_or_else(|| "-".to_owned(), |x| format!("{x:.digits$}"))
}

/// The figures of a group of runs: recovered of all, turns (median, p90) over all (an
/// unrecovered run's counted to max_s), full-scale time and fall (median, recovered runs),
/// mean extrapolated share, and what followed.
struct Group {
    recovered: usize,
    runs: usize,
    turns: Option<(f64, f64)>,
    time_s: Option<f64>,
    fall_ft: Option<f64>,
    extrapolated: f64,
    after: BTreeMap<String, usize>,
}

impl Group {
    fn of(rows: &[&Row]) -> Group {
        let rec: Vec<&&Row> = rows
            .iter()
            .filter(|r| cell(r, "recovered") == "true")
            .collect();
        let mut after = BTreeMap::new();
        for r in rows {
            *after.entry(cell(r, "after_input").to_owned()).or_insert(0) += 1;
        }
        let ex: Vec<f64> = rows
            .iter()
            .filter_map(|r| num(r, "extrapolated_share"))
            .collect();
        Group {
            recovered: rec.len(),
            runs: rows.len(),
            turns: median_p90(
                rows.iter()
                    .filter_map(|r| num(r, "recovery_turns"))
                    .collect(),
            ),
            time_s: median_p90(
                rec.iter()
                    .filter_map(|r| num(r, "full_scale_recovery_s"))
                    .collect(),
            )
            .map(|m| m.0),
            fall_ft: median_p90(
                rec.iter()
                    .filter_map(|r| num(r, "full_scale_altitude_lost_ft"))
                    .collect(),
            )
            .map(|m| m.0),
            extrapolated: ex.iter().sum::<f64>() / ex.len().max(1) as f64,
            after,
        }
    }

    fn after_text(&self) -> String {
        self.after
            .iter()
            .map(|(k, n)| format!("{k} {n}"))
            .collect::<Vec<_>>()
            .join(", ")
    }
}

/// The case's own name (after the scenario's).
fn case(r: &Row) -> &str {
    let c = cell(r, "case");
    c.rsplit('/').next().unwrap_or(c)
}

/// `results/recovery-modes/summary.md`: each mode under each named input.
pub fn modes_summary(results: &Path) -> Result<String> {
    let rows = read_rows(results)?;
    let mut keys: Vec<(String, String)> = Vec::new();
    for r in &rows {
        let k = (case(r).to_owned(), cell(r, "recovery_input").to_owned());
        if !keys.contains(&k) {
            keys.push(k);
        }
    }
    let mut md = String::from("# Recovery from each spin mode under the named inputs\n\n");
    let _ = writeln!(md, "{CAVEAT}\n");
    let _ = writeln!(
        md,
        "Each input comes at a time drawn from 30 to 40 s after the launch, so an oscillatory \
         spin is caught at each phase of its oscillation; it is held until the rotation stops \
         (|Omega_v| below 30 deg/s), then every control goes to neutral. PARE: ailerons \
         neutral, rudder full against the spin, elevator full nose down; rudder-only: the \
         rudder full against the spin; with-spin-aileron: that and both ailerons full with the \
         spin (full: the tables' ends, rudder 45 deg, ailerons 30, elevator 20). {CRITERION}\n"
    );
    md.push_str(
        "| case | spin before the input | input | recovered | turns, median | turns, p90 | \
         time, full scale (median) | fall, full scale (median) | extrapolated | what followed |\n\
         |---|---|---|---|---|---|---|---|---|---|\n",
    );
    for (c, input) in &keys {
        let group: Vec<&Row> = rows
            .iter()
            .filter(|r| case(r) == c && cell(r, "recovery_input") == input)
            .collect();
        let g = Group::of(&group);
        let before = group.first().map_or(String::new(), |r| {
            format!(
                "{} {}, {} s/turn",
                cell(r, "mode").replace('_', " "),
                cell(r, "direction"),
                fmt(num(r, "mean_sec_per_turn"), 2)
            )
        });
        let _ = writeln!(
            md,
            "| {c} | {before} | {input} | {}/{} | {} | {} | {} s | {} ft | {:.0}% | {} |",
            g.recovered,
            g.runs,
            fmt(g.turns.map(|t| t.0), 2),
            fmt(g.turns.map(|t| t.1), 2),
            fmt(g.time_s, 1),
            fmt(g.fall_ft, 0),
            100.0 * g.extrapolated,
            g.after_text()
        );
    }
    let _ = writeln!(
        md,
        "\n`{0}-time.png` and `{0}-trajectory.png` draw one of these recoveries: b29r11's \
         oscillatory spin, PARE at 30 s, the controls neutral once the rotation stops; the \
         input and t_r are marked.",
        PICTURED.1
    );
    md.push_str(
        "\nAn unrecovered run's turns are counted to 30 s after the input. `what followed`: \
         the last 5 s of the 30 flown after the input (dive: out of the spin; spiral: \
         rotating, unstalled; spin, reversed_spin, inverted_spin, stalled, tumbling, \
         divergent).\n",
    );
    Ok(md)
}

/// The case of `recovery-modes.toml` drawn, and the name its pictures take.
const PICTURED: (&str, &str) = ("recovery-modes/b29r11", "b29r11-pare");

/// `results/recovery-modes/b29r11-pare-{time,trajectory}.png`: one recovery drawn, b29r11's
/// oscillatory spin and PARE at 30 s (the scenario's own input time), from 20 s before the
/// input to the end.
pub fn pictures(
    scenarios: &Path,
    out: &Path,
    db: &Database,
    reduced: Option<Reduced>,
) -> Result<Vec<PathBuf>> {
    let path = scenarios.join("recovery-modes.toml");
    let sc = Scenario::load(&path)?;
    let mut spec = sc
        .runs
        .iter()
        .find(|r| r.name == PICTURED.0)
        .cloned()
        .ok_or_else(|| Error::Invalid(format!("{}: no case {}", path.display(), PICTURED.0)))?;
    if let Some(r) = reduced {
        spec.recovery.max_s = spec.recovery.max_s.min(r.duration_s);
    }
    let s0 = spec
        .initial
        .state()
        .ok_or_else(|| Error::Invalid(format!("{}: no start", PICTURED.0)))?;
    let result = crate::sim::scheduled::simulate_scheduled(db, &spec, s0, 1)?;
    let cols = crate::plot::HistoryColumns::of_run(&spec, &result);
    let from = result
        .recovery
        .as_ref()
        .map_or(0.0, |o| (o.input_s - 20.0).max(0.0));
    let end = cols.t_s.last().copied().unwrap_or(0.0);
    crate::plot::plot_run_span(
        &out.join("recovery-modes"),
        PICTURED.1,
        &cols,
        Some((from, end)),
    )
}

/// `results/recovery-map-b32r2/summary.md`: the turns over recovery rudder and elevator, per
/// mode.
pub fn map_summary(results: &Path) -> Result<String> {
    let rows = read_rows(results)?;
    let (cr, ce) = ("controls.schedule.0.rudder", "controls.schedule.0.elevator");
    let mut md = String::from(
        "# b32r2: turns for recovery over the recovery rudder and elevator, for each mode\n\n",
    );
    let _ = writeln!(md, "{CAVEAT}\n");
    let _ = writeln!(
        md,
        "The input (the rudder and elevator of the map, ailerons neutral) comes at 30 s and is \
         held until the rotation stops, then every control goes to neutral. Rudder +TEL: \
         positive is against this right spin; elevator +TED: positive is nose down. {CRITERION} \
         The maps (`steep.png`, `oscillatory.png`) cross the cells that did not recover.\n"
    );
    let mut cases: Vec<&str> = Vec::new();
    for r in &rows {
        if !cases.contains(&case(r)) {
            cases.push(case(r));
        }
    }
    md.push_str(
        "| mode | spin before the input | cells recovered | fewest turns (at rudder, elevator) | \
         rudder 30, elevator 0 | rudder 45, elevator 20 (PARE's) | rudder 45, elevator -30 | \
         extrapolated |\n|---|---|---|---|---|---|---|---|\n",
    );
    for c in cases {
        let group: Vec<&Row> = rows.iter().filter(|r| case(r) == c).collect();
        let g = Group::of(&group);
        let best = group
            .iter()
            .filter(|r| cell(r, "recovered") == "true")
            .filter_map(|r| Some((num(r, "recovery_turns")?, num(r, cr)?, num(r, ce)?)))
            .min_by(|a, b| a.0.total_cmp(&b.0));
        let at = |rud: f64, elev: f64| {
            group
                .iter()
                .find(|r| num(r, cr) == Some(rud) && num(r, ce) == Some(elev))
                .map_or("-".to_owned(), |r| {
                    if cell(r, "recovered") == "true" {
                        format!("{} turns", fmt(num(r, "recovery_turns"), 2))
                    } else {
                        "not recovered".to_owned()
                    }
                })
        };
        let before = group.first().map_or(String::new(), |r| {
            format!(
                "{}, {} s/turn",
                cell(r, "mode").replace('_', " "),
                fmt(num(r, "mean_sec_per_turn"), 2)
            )
        });
        let _ = writeln!(
            md,
            "| {c} | {before} | {}/{} | {} | {} | {} | {} | {:.0}% |",
            g.recovered,
            g.runs,
            best.map_or("-".to_owned(), |(t, r, e)| format!("{t:.2} ({r}, {e})")),
            at(30.0, 0.0),
            at(45.0, 20.0),
            at(45.0, -30.0),
            100.0 * g.extrapolated
        );
    }
    Ok(md)
}

/// `results/recovery-cg/summary.md`: PARE over CG and with-spin aileron.
pub fn cg_summary(results: &Path) -> Result<String> {
    let rows = read_rows(results)?;
    let mut md = String::from(
        "# PARE over the CG and the with-spin aileron (b32r2's controls otherwise)\n\n",
    );
    let _ = writeln!(md, "{CAVEAT}\n");
    let _ = writeln!(
        md,
        "PARE comes at 30 s and is held until the rotation stops, then every control goes to \
         neutral; two launches per point, refined where some runs recover and some do not \
         (`turns.png` crosses the cells that did not). {CRITERION}\n"
    );
    md.push_str(
        "| CG, % MAC | runs | spin before (most runs) | recovered | turns, median | turns, p90 | \
         fall, full scale (median) | extrapolated |\n|---|---|---|---|---|---|---|---|\n",
    );
    let bands = [(10.0, 15.0), (15.0, 20.0), (20.0, 25.0), (25.0, 30.01)];
    for (lo, hi) in bands {
        let group: Vec<&Row> = rows
            .iter()
            .filter(|r| num(r, "cg_x").is_some_and(|x| (lo..hi).contains(&x)))
            .collect();
        if group.is_empty() {
            continue;
        }
        let g = Group::of(&group);
        let mut modes: BTreeMap<&str, usize> = BTreeMap::new();
        for r in &group {
            *modes.entry(cell(r, "mode")).or_insert(0) += 1;
        }
        let mode = modes
            .iter()
            .max_by_key(|(_, n)| **n)
            .map_or("", |(m, _)| *m)
            .replace('_', " ");
        let _ = writeln!(
            md,
            "| {lo:.0}-{:.0} | {} | {mode} | {}/{} | {} | {} | {} ft | {:.0}% |",
            hi.floor(),
            g.runs,
            g.recovered,
            g.runs,
            fmt(g.turns.map(|t| t.0), 2),
            fmt(g.turns.map(|t| t.1), 2),
            fmt(g.fall_ft, 0),
            100.0 * g.extrapolated
        );
    }
    let unrecovered: Vec<String> = rows
        .iter()
        .filter(|r| cell(r, "recovered") == "false")
        .filter_map(|r| {
            Some(format!(
                "CG {}, aileron {}",
                num(r, "cg_x")?,
                num(r, "controls.aileron_with_spin")?
            ))
        })
        .collect();
    let _ = writeln!(
        md,
        "\n{} of {} runs did not recover{}",
        unrecovered.len(),
        rows.len(),
        if unrecovered.is_empty() {
            ".".to_owned()
        } else {
            format!(
                ": {}{}.",
                unrecovered
                    .iter()
                    .take(12)
                    .cloned()
                    .collect::<Vec<_>>()
                    .join("; "),
                if unrecovered.len() > 12 { "; ..." } else { "" }
            )
        }
    );
    Ok(md)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn median_and_90th_percentile_by_nearest_rank() {
        assert_eq!(median_p90(vec![3.0, 1.0, 2.0]), Some((2.0, 3.0)));
        let ten: Vec<f64> = (1..=10).map(f64::from).collect();
        assert_eq!(median_p90(ten), Some((5.5, 9.0)));
        assert_eq!(median_p90(Vec::new()), None);
    }
}

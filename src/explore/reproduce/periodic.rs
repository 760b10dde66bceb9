//! `results/periodic/`: the oscillatory spin as a periodic orbit. The orbits of the rudder-only
//! thesis runs (HY-KAL and DIR), and b32r2 over the with-spin aileron from 0 to 20 deg:
//! equilibria and cycles together, drawn over the sensitivity sweep, with a summary of where
//! each mode exists, where two coexist, and which bifurcation ends each.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use rayon::prelude::*;

use crate::error::{Error, Result};
use crate::explore::equilibria::{ContinueRequest, EquilibriaRequest, equilibria_in};
use crate::explore::periodic::{CasePeriodic, analyse_run, write_periodic_csv};
use crate::explore::reproduce::Reduced;
use crate::explore::scenario::Scenario;
use crate::model::blending::Method;
use crate::model::database::Database;
use crate::output::write_atomic;
use crate::steady::attractor::AttractorRules;
use crate::steady::cycles::CycleBranch;

/// The thesis runs with the ailerons neutral (thesis Table 4.1): rudder only, or rudder and
/// elevator.
pub const RUDDER_ONLY: [&str; 8] = [
    "b25r4", "b27r5", "b27r9", "b29r11", "b34r7", "b36r9", "b36r12", "b38r5",
];

/// The with-spin aileron at which the period-4 oscillatory spin is looked for (inside its
/// isola, reached from `scenarios/periodic-b32r2.toml`'s launch).
const PERIOD_4_AT: f64 = 15.0;

/// The parameter stretches over which a branch's points are stable: (from, to), in the order
/// the branch runs.
fn stable_stretches(points: &[(f64, bool)]) -> Vec<(f64, f64)> {
    let mut out = Vec::new();
    let mut open: Option<(f64, f64)> = None;
    for &(l, stable) in points {
        match (&mut open, stable) {
            (Some(s), true) => s.1 = l,
            (None, true) => open = Some((l, l)),
            (Some(s), false) => {
                out.push(*s);
                open = None;
            }
            (None, false) => {}
        }
    }
    out.extend(open);
    out
}

/// The parameter intervals covered by `stretches` (in either direction), overlapping ones
/// merged, in increasing order.
fn merged(stretches: &[(f64, f64)]) -> Vec<(f64, f64)> {
    let mut v: Vec<(f64, f64)> = stretches
        .iter()
        .map(|&(a, b)| (a.min(b), a.max(b)))
        .collect();
    v.sort_by(|a, b| a.0.total_cmp(&b.0));
    let mut out: Vec<(f64, f64)> = Vec::new();
    for (a, b) in v {
        match out.last_mut() {
            Some(last) if a <= last.1 => last.1 = last.1.max(b),
            _ => out.push((a, b)),
        }
    }
    out
}

fn range_text(a: f64, b: f64) -> String {
    format!("{:.2} to {:.2} deg", a.min(b), a.max(b))
}

/// The stretches of the parameter where the cycle branch `b` is stable.
fn stable_cycles(b: &CycleBranch) -> Vec<(f64, f64)> {
    let pts: Vec<(f64, bool)> = b
        .points
        .iter()
        .filter(|p| p.special.is_none())
        .map(|p| (p.lambda, p.orbit.stable))
        .collect();
    stable_stretches(&pts)
}

/// One cycle branch in words: its returns, where it is stable, its special points.
fn cycle_text(b: &CycleBranch) -> String {
    let k = b.points.first().map_or(1, |p| p.orbit.returns);
    let st: Vec<String> = merged(&stable_cycles(b))
        .into_iter()
        .map(|(a, c)| range_text(a, c))
        .collect();
    let specials: Vec<String> = b
        .specials()
        .map(|p| {
            // A torus: the angle of the pair on the circle (a quarter turn is the 1:4
            // resonance).
            let pair = (p.special == Some("torus"))
                .then(|| {
                    p.orbit
                        .multipliers
                        .iter()
                        .filter(|m| m[1] > 1e-7)
                        .min_by(|a, b| {
                            (a[0].hypot(a[1]) - 1.0)
                                .abs()
                                .total_cmp(&(b[0].hypot(b[1]) - 1.0).abs())
                        })
                        .map(|m| {
                            format!(", the pair at +-{:.1} deg", m[1].atan2(m[0]).to_degrees())
                        })
                })
                .flatten()
                .unwrap_or_default();
            format!(
                "{} at {:.3} deg (alpha {:.1}..{:.1}, T {:.3} s{pair})",
                p.special.unwrap_or("").replace('_', " "),
                p.lambda,
                p.orbit.alpha_min_deg,
                p.orbit.alpha_max_deg,
                p.orbit.period_s
            )
        })
        .collect();
    let lo = b
        .points
        .iter()
        .map(|p| p.lambda)
        .fold(f64::INFINITY, f64::min);
    let hi = b
        .points
        .iter()
        .map(|p| p.lambda)
        .fold(f64::NEG_INFINITY, f64::max);
    let born = b.hopf.map_or(String::new(), |h| {
        format!(", born at the Hopf point of the steady spins at {h:.3} deg")
    });
    format!(
        "period {k} (in section returns){born}, traced over {}; stable {}; {}; {}",
        range_text(lo, hi),
        if st.is_empty() {
            "nowhere".to_owned()
        } else {
            st.join(" and ")
        },
        if specials.is_empty() {
            "no bifurcation of cycles".to_owned()
        } else {
            specials.join(", ")
        },
        b.end
    )
}

/// Writes `out/periodic/`; `sensitivity` is the aileron sweep's results.csv (the overlay). A
/// reduced run solves b29r11's orbit only.
pub fn periodic_product(
    scenarios: &Path,
    out: &Path,
    db: &Database,
    sensitivity: &Path,
    reduced: Option<Reduced>,
    log: &mut dyn FnMut(&str),
) -> Result<Vec<PathBuf>> {
    let dir = out.join("periodic");
    crate::output::create_dir(&dir)?;
    let mut written = Vec::new();
    let rules = AttractorRules::default();
    let names: &[&str] = if reduced.is_some() {
        &["b29r11"]
    } else {
        &RUDDER_ONLY
    };
    let mut specs = Vec::new();
    for method in [Method::Hykal, Method::Dir] {
        for name in names {
            let mut spec = Scenario::load(&scenarios.join(format!("{name}.toml")))?.runs[0].clone();
            spec.aero.method = method;
            specs.push(spec);
        }
    }
    let cases = specs
        .par_iter()
        .map(|spec| {
            Ok(CasePeriodic {
                analysis: analyse_run(db, spec, &rules)?,
                spec: spec.clone(),
            })
        })
        .collect::<Result<Vec<_>>>()?;
    let p = dir.join("orbits.csv");
    write_periodic_csv(&p, &cases)?;
    written.push(p);

    let mut md = String::new();
    let _ = writeln!(
        md,
        "# Periodic spins: the oscillatory spin as a periodic orbit\n\n\
         Generated by `spinx reproduce` with `spinx periodic` and `spinx equilibria --continue` \
         (README, \"Periodic spins\"). Each run is simulated from its launch for 60 s; the \
         section is its last 30 s' mean alpha, crossed upward; the orbit it reached is solved by \
         shooting at a step of 1/{:.0} s, and its Floquet multipliers are the monodromy \
         matrix's eigenvalues. |mu1 - 1| is the trivial multiplier's distance from 1, the \
         accuracy of the others.\n",
        1.0 / (crate::sim::dynamics::DT_THESIS / rules.substeps as f64)
    );
    let _ = writeln!(
        md,
        "## The rudder-only runs (thesis Table 4.1, ailerons neutral)\n\n\
         `orbits.csv` holds every orbit with its multipliers.\n\n\
         | run | method | attractor | k | T, s | alpha min..max (mean), deg | Omega b/2V | V, ft/s \
         | s/turn | max abs(mu) | abs(mu1 - 1) |\n|---|---|---|---|---|---|---|---|---|---|---|"
    );
    for c in &cases {
        let a = &c.analysis;
        let name = c.spec.name.rsplit('/').next().unwrap_or(&c.spec.name);
        match &a.orbit {
            Some(o) => {
                let _ = writeln!(
                    md,
                    "| {name} | {} | {} | {} | {:.3} | {:.1}..{:.1} ({:.2}) | {:.4} | {:.2} | {} | {:.3} ({}) | {:.1e} |",
                    c.spec.aero.method.label(),
                    a.attractor.name(),
                    o.returns,
                    o.period_s,
                    o.alpha_min_deg,
                    o.alpha_max_deg,
                    o.alpha_mean_deg,
                    o.spin_rate_hat,
                    o.v_fps,
                    o.sec_per_turn.map_or("-".to_owned(), |x| format!("{x:.3}")),
                    o.max_multiplier,
                    if o.stable { "stable" } else { "unstable" },
                    o.trivial_multiplier_error
                );
            }
            None => {
                let _ = writeln!(
                    md,
                    "| {name} | {} | {} | - | - | - | - | - | - | - | - |",
                    c.spec.aero.method.label(),
                    a.attractor.name()
                );
            }
        }
    }
    let periodic = cases.iter().filter(|c| c.analysis.orbit.is_some()).count();
    log(&format!(
        "periodic: {periodic} of {} rudder-only runs reach a periodic orbit",
        cases.len()
    ));

    if reduced.is_none() {
        let cont = dir.join("b32r2-aileron");
        let key = "controls.aileron_with_spin";
        let req = EquilibriaRequest {
            scenario: scenarios.join("periodic-b32r2.toml"),
            db: None,
            continuation: Some(ContinueRequest {
                key: key.into(),
                from: 0.0,
                to: 20.0,
                step: 0.25,
            }),
            overlay: Some(sensitivity.to_path_buf()),
            out: Some(cont.clone()),
            no_cycles: false,
            cycles_at: vec![PERIOD_4_AT],
            progress: Default::default(),
        };
        let answer = equilibria_in(&req, db)?;
        written.extend(answer.files.iter().cloned());
        let b32 = &answer.cases[0];
        let _ = writeln!(
            md,
            "\n## b32r2 over the with-spin aileron, 0 to 20 deg: where each mode exists and \
             what ends it\n\n\
             `b32r2-aileron/`: `branch.csv` (steady spins), `cycles.csv` (periodic orbits), \
             `bifurcation.png` (both, over the means of `results/aileron-sensitivity`'s runs, \
             coloured by mode). From `scenarios/periodic-b32r2.toml` (b32r2 launched at alpha \
             60 deg); cycle branches start from the orbits its runs reach at 0 and 20 deg and \
             at {PERIOD_4_AT} deg, and from the Hopf points of the steady spins (branch \
             switching) where single shooting can follow the orbits born there.\n"
        );
        let _ = writeln!(md, "Steady spins that are stable somewhere in the range:\n");
        for b in &b32.branches {
            let pts: Vec<(f64, bool)> = b
                .points
                .iter()
                .filter(|p| p.special.is_none())
                .map(|p| (p.lambda, p.found.stable()))
                .collect();
            let st = stable_stretches(&pts);
            if st.is_empty() {
                continue;
            }
            let first = &b.points[0].found.spin;
            let _ = writeln!(
                md,
                "- the steady spin at alpha {:.1} deg ({} at {:.0} deg), stable {}: {}",
                first.alpha_deg,
                first.direction,
                b.points[0].lambda,
                st.iter()
                    .map(|(a, c)| range_text(*a, *c))
                    .collect::<Vec<_>>()
                    .join(" and "),
                b.summary(" deg")
            );
        }
        let _ = writeln!(md, "\nPeriodic orbits (oscillatory spins):\n");
        for b in &b32.cycles {
            let _ = writeln!(md, "- {}", cycle_text(b));
        }
        for w in &answer.warnings {
            let _ = writeln!(md, "\nNote: {w}");
        }
        let _ = writeln!(md, "\n{}", story(b32));
        // What the runs do in the gaps between stable orbits: simulated at each gap's middle.
        let orbits = merged(&cycle_stretches(b32));
        for w in orbits.windows(2) {
            let mid = 0.5 * (w[0].1 + w[1].0);
            let mut spec = b32.spec.clone();
            crate::explore::axes::apply(&mut spec, key, &crate::explore::axes::AxisValue::Num(mid))
                .map_err(Error::Invalid)?;
            let a = analyse_run(db, &spec, &rules)?;
            let _ = writeln!(
                md,
                "\nBetween the stable orbits, at {mid:.3} deg, the run from this launch settles on \
                 a {} attractor{}.",
                a.attractor.name(),
                a.evidence.lyapunov_per_s.map_or(String::new(), |l| format!(
                    " (largest Lyapunov exponent {l:.4} /s)"
                ))
            );
        }
        md.push_str(&sensitivity_attractors(sensitivity)?);
        let (section, files) = super::boundaries::boundary_maps(scenarios, out, &dir, db, log)?;
        md.push_str(&section);
        written.extend(files);
        log(&format!(
            "periodic: b32r2's {} cycle branches over the with-spin aileron",
            b32.cycles.len()
        ));
    }
    let p = dir.join("summary.md");
    write_atomic(&p, |w| w.write_all(md.as_bytes()))?;
    written.push(p);
    Ok(written)
}

/// What the sensitivity sweep's b32r2 runs settle into, per with-spin aileron (its
/// `attractor` and `returns` columns, `[sweep] attractor = true`): a table in words, or
/// nothing where the sweep did not classify them.
fn sensitivity_attractors(sensitivity: &Path) -> Result<String> {
    let rows = super::summaries::read_rows(sensitivity)?;
    let key = "controls.aileron_with_spin";
    // (aileron, attractor as written in the table) -> runs
    let mut counts: std::collections::BTreeMap<String, std::collections::BTreeMap<String, usize>> =
        Default::default();
    let mut kinds = std::collections::BTreeSet::new();
    for r in rows
        .iter()
        .filter(|r| r.get("case").is_some_and(|c| c.ends_with("b32r2")))
    {
        let (Some(att), Some(a)) = (r.get("attractor"), r.get(key)) else {
            return Ok(String::new());
        };
        let name = match (att.as_str(), r.get("returns").map(String::as_str)) {
            ("", _) => r.get("mode").cloned().unwrap_or_default().replace('_', " "),
            ("periodic", Some(k)) if !k.is_empty() => format!("periodic {k}"),
            (other, _) => other.to_owned(),
        };
        let a: f64 = a.parse().unwrap_or(f64::NAN);
        kinds.insert(name.clone());
        *counts
            .entry(format!("{a:05.1}"))
            .or_default()
            .entry(name)
            .or_default() += 1;
    }
    if counts.is_empty() {
        return Ok(String::new());
    }
    let kinds: Vec<String> = kinds.into_iter().collect();
    let mut md = String::new();
    let _ = writeln!(
        md,
        "\n### What the sensitivity sweep's b32r2 runs settle into\n\n\
         Each run of `results/aileron-sensitivity` (four launches per value) classified by its \
         section returns over its window, as `spinx periodic` does (the `attractor` and \
         `returns` columns of its `results.csv`, `[sweep] attractor = true`). \
         \"periodic k\" repeats after k returns; \"steady\" is a steady spin.\n\n\
         | with-spin aileron, deg | {} |\n|---|{}",
        kinds.join(" | "),
        "---|".repeat(kinds.len())
    );
    for (a, c) in &counts {
        let cells: Vec<String> = kinds
            .iter()
            .map(|k| c.get(k).map_or(String::new(), |n| n.to_string()))
            .collect();
        let a: f64 = a.parse().unwrap_or(f64::NAN);
        let _ = writeln!(md, "| {a} | {} |", cells.join(" | "));
    }
    Ok(md)
}

/// The stretches of the parameter where a cycle branch of `case` is stable.
fn cycle_stretches(case: &crate::explore::equilibria::CaseEquilibria) -> Vec<(f64, f64)> {
    case.cycles.iter().flat_map(stable_cycles).collect()
}

/// Where each mode is stable over the continuation, and where they coexist, in the thesis'
/// terms, from the branches' stable stretches and special points.
fn story(case: &crate::explore::equilibria::CaseEquilibria) -> String {
    let mut steady: Vec<(f64, f64)> = Vec::new();
    for b in &case.branches {
        // The spins past the stall threshold: the steep spin, not the spiral dive.
        let pts: Vec<(f64, bool)> = b
            .points
            .iter()
            .filter(|p| p.special.is_none())
            .map(|p| (p.lambda, p.found.stable() && p.found.spin.alpha_deg >= 12.0))
            .collect();
        steady.extend(stable_stretches(&pts));
    }
    let (steady, orbits) = (merged(&steady), merged(&cycle_stretches(case)));
    let list = |v: &[(f64, f64)]| {
        v.iter()
            .map(|(a, b)| range_text(*a, *b))
            .collect::<Vec<_>>()
            .join(" and ")
    };
    let both: Vec<(f64, f64)> = steady
        .iter()
        .flat_map(|s| {
            orbits
                .iter()
                .map(move |o| (s.0.max(o.0), s.1.min(o.1)))
                .filter(|(a, b)| a < b)
        })
        .collect();
    format!(
        "In the thesis' terms: the steep nonoscillatory spin (a stable steady spin above 12 deg \
         of alpha) exists from {}; the oscillatory spin (a stable periodic orbit, of one or \
         more section returns) from {}. They coexist from {}, where the launch decides which \
         one a run reaches (the diagram's dots of both colours). Each end is a bifurcation \
         listed above: a fold of the steady spins, a torus bifurcation or a fold of cycles. \
         The thesis (4.3.2) found the simulated mode flipping between 20 and 12 deg of \
         with-spin aileron; here the flip has a lower end, where the steep spin is born, and an \
         upper one, where the last stable orbit ends.",
        if steady.is_empty() {
            "nowhere".to_owned()
        } else {
            list(&steady)
        },
        if orbits.is_empty() {
            "nowhere".to_owned()
        } else {
            list(&orbits)
        },
        if both.is_empty() {
            "nowhere".to_owned()
        } else {
            list(&both)
        },
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn stable_stretches_follow_the_branch() {
        let pts = [
            (0.0, true),
            (1.0, true),
            (2.0, false),
            (3.0, true),
            (2.5, true),
            (2.0, false),
        ];
        assert_eq!(stable_stretches(&pts), vec![(0.0, 1.0), (3.0, 2.5)]);
        assert!(stable_stretches(&[(0.0, false)]).is_empty());
        assert_eq!(
            merged(&[(15.0, 15.64), (15.06, 14.74), (16.0, 17.0)]),
            vec![(14.74, 15.64), (16.0, 17.0)]
        );
    }
}

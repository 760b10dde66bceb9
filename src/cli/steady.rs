//! `equilibria`: the steady spins of a scenario's runs, their stability, and continuation;
//! `periodic`: the attractors the runs reach and their periodic orbits.

use std::path::PathBuf;

use anyhow::Result;
use clap::Args;

use spinx::explore::equilibria::{ContinueRequest, EquilibriaRequest, equilibria, found_json};
use spinx::explore::periodic::{PeriodicRequest, periodic_json};
use spinx::steady::periodic::Orbit;

use super::DbArg;

#[derive(Args)]
#[command(allow_negative_numbers = true)]
pub struct EquilibriaArgs {
    /// Scenario file (TOML): the steady spins of each of its runs.
    scenario: PathBuf,
    #[command(flatten)]
    db: DbArg,
    /// One JSON object per steady spin instead of a table.
    #[arg(long)]
    json: bool,
    /// Continue the steady spins over this scenario key (as a sweep axis names it, e.g.
    /// controls.aileron_with_spin); needs --from, --to, --step and --out.
    #[arg(long = "continue", value_name = "KEY", requires_all = ["from", "to", "step"])]
    continue_key: Option<String>,
    /// Where the continuation starts.
    #[arg(value_parser = crate::cli::finite, long, value_name = "A", requires = "continue_key")]
    from: Option<f64>,
    /// Where it ends.
    #[arg(value_parser = crate::cli::finite, long, value_name = "B", requires = "continue_key")]
    to: Option<f64>,
    /// The largest step of the parameter between two points.
    #[arg(value_parser = crate::cli::finite, long, value_name = "S", requires = "continue_key")]
    step: Option<f64>,
    /// A sweep's results.csv over the same key: its simulated means drawn on the diagram.
    #[arg(long, value_name = "RESULTS.csv")]
    overlay: Option<PathBuf>,
    /// Write equilibria.csv (and, with --continue, branch.csv, cycles.csv and
    /// bifurcation.png) here.
    #[arg(long, value_name = "DIR")]
    out: Option<PathBuf>,
    /// With --continue: do not continue the periodic orbits (oscillatory spins) the runs
    /// reach at either end, nor those born at the steady spins' Hopf points.
    #[arg(long, requires = "continue_key")]
    no_cycles: bool,
    /// With --continue: also start cycle branches from the periodic orbits the runs reach at
    /// this value of KEY (repeatable), one branch each way.
    #[arg(value_parser = crate::cli::finite, long, value_name = "V", requires = "continue_key")]
    cycles_at: Vec<f64>,
}

pub fn run(a: EquilibriaArgs) -> Result<()> {
    let continuation = match (a.continue_key, a.from, a.to, a.step) {
        (Some(key), Some(from), Some(to), Some(step)) => Some(ContinueRequest {
            key,
            from,
            to,
            step,
        }),
        _ => None,
    };
    let req = EquilibriaRequest {
        scenario: a.scenario,
        db: a.db.db,
        continuation,
        overlay: a.overlay,
        out: a.out,
        no_cycles: a.no_cycles,
        cycles_at: a.cycles_at,
        progress: if crate::cli::quiet() {
            spinx::explore::sweep::ProgressStyle::Hidden
        } else {
            spinx::explore::sweep::ProgressStyle::Lines
        },
    };
    let t0 = std::time::Instant::now();
    let out = equilibria(&req)?;
    for w in &out.warnings {
        eprintln!("warning: {w}");
    }
    for c in &out.cases {
        let name = &c.spec.name;
        if c.search.found.is_empty() {
            eprintln!(
                "{name}: no steady spin found inside the limits (the [modes] airspeed and rate \
                 limits, -30 <= alpha <= 90 deg, |beta| <= 45 deg), from {}",
                out.starts
            );
        }
        if a.json {
            for f in &c.search.found {
                println!("{}", found_json(name, f, &c.spec.thresholds));
            }
            continue;
        }
        let n = c.search.found.len();
        println!(
            "{name} ({}): {n} steady spin{} from {} starts",
            c.spec.aero.method.name(),
            if n == 1 { "" } else { "s" },
            c.search.tried
        );
        if c.search.found.is_empty() {
            continue;
        }
        println!(
            "  {:<5} {:<11} {:>7} {:>7} {:>7} {:>7} {:>7} {:>7} {:>7} {:>8}  stability",
            "dir", "kind", "alpha", "beta", "Wb/2V", "V fps", "s/turn", "theta", "phi", "residual"
        );
        for f in &c.search.found {
            let s = &f.spin;
            let st = match &f.stability {
                None => "unknown (no eigenvalues)".to_owned(),
                Some(st) if st.stable => format!("stable (max Re {:.3}/s)", st.max_re()),
                Some(st) => st
                    .departures
                    .iter()
                    .map(|d| {
                        if d.im == 0.0 {
                            format!("divergence {:.3}/s", d.re)
                        } else {
                            format!("oscillatory {:.3}/s at {:.2} rad/s", d.re, d.im)
                        }
                    })
                    .collect::<Vec<_>>()
                    .join(", "),
            };
            println!(
                "  {:<5} {:<11} {:>7.2} {:>7.2} {:>7.4} {:>7.2} {:>7.3} {:>7.1} {:>7.1} {:>8.1e}  {st}",
                s.direction,
                s.kind(&c.spec.thresholds),
                s.alpha_deg,
                s.beta_deg,
                s.spin_rate_hat,
                s.v_fps,
                s.sec_per_turn,
                s.theta_deg,
                s.phi_deg,
                s.residual
            );
        }
        for (i, b) in c.branches.iter().enumerate() {
            println!("  branch {i}: {}", b.summary(""));
        }
        for (i, b) in c.cycles.iter().enumerate() {
            println!("  cycle branch {i}: {}", b.summary(""));
        }
    }
    for f in &out.files {
        super::info(&format!("wrote {}", f.display()));
    }
    super::info(&format!("took {:.3} s", t0.elapsed().as_secs_f64()));
    Ok(())
}

#[derive(Args)]
#[command(allow_negative_numbers = true)]
pub struct PeriodicArgs {
    /// Scenario file (TOML): the attractor of each of its runs.
    scenario: PathBuf,
    #[command(flatten)]
    db: DbArg,
    /// One JSON object per run instead of a table.
    #[arg(long)]
    json: bool,
    /// RK4 steps of an orbit per step of the run (default 16: the orbit's step is 1/2400 s).
    #[arg(value_parser = crate::cli::count, long, value_name = "N")]
    substeps: Option<usize>,
    /// Write periodic.csv here.
    #[arg(long, value_name = "DIR")]
    out: Option<PathBuf>,
}

/// An orbit in one line: period, alpha range and means, stability.
fn orbit_line(o: &Orbit) -> String {
    format!(
        "k={} T={:.3} s  alpha {:.2}..{:.2} (mean {:.2}) deg  Wb/2V {:.4}  V {:.2} ft/s  {} s/turn {}  \
         {} (max |mu| {:.4}, |mu1-1| {:.1e})",
        o.returns,
        o.period_s,
        o.alpha_min_deg,
        o.alpha_max_deg,
        o.alpha_mean_deg,
        o.spin_rate_hat,
        o.v_fps,
        o.sec_per_turn.map_or("-".to_owned(), |x| format!("{x:.3}")),
        o.direction.map_or("-", |d| d.name()),
        if o.stable { "stable" } else { "unstable" },
        o.max_multiplier,
        o.trivial_multiplier_error
    )
}

pub fn periodic(a: PeriodicArgs) -> Result<()> {
    let req = PeriodicRequest {
        scenario: a.scenario,
        db: a.db.db,
        out: a.out,
        substeps: a.substeps,
    };
    let t0 = std::time::Instant::now();
    let out = spinx::explore::periodic::periodic(&req)?;
    for w in &out.warnings {
        eprintln!("warning: {w}");
    }
    for c in &out.cases {
        let name = &c.spec.name;
        let an = &c.analysis;
        if a.json {
            println!("{}", periodic_json(name, an));
            continue;
        }
        println!(
            "{name} ({}): {}{}",
            c.spec.aero.method.name(),
            an.attractor.name(),
            an.section_alpha_deg.map_or(String::new(), |s| format!(
                " ({} section returns at alpha {s:.2} deg)",
                an.evidence.section_returns
            ))
        );
        if let Some(o) = &an.orbit {
            println!("  orbit     {}", orbit_line(o));
        }
        if let Some(o) = &an.period_1 {
            println!("  period 1  {}", orbit_line(o));
        }
        if let Some(l) = an.evidence.lyapunov_per_s {
            println!("  largest Lyapunov exponent {l:.4} /s");
        }
        if let Some(n) = &an.evidence.note {
            println!("  note: {n}");
        }
    }
    for f in &out.files {
        super::info(&format!("wrote {}", f.display()));
    }
    super::info(&format!("took {:.3} s", t0.elapsed().as_secs_f64()));
    Ok(())
}

#[derive(Args)]
#[command(allow_negative_numbers = true)]
pub struct BoundariesArgs {
    /// A map's sweep scenario (TOML) with grid axes KEY and OVER.
    scenario: PathBuf,
    #[command(flatten)]
    db: DbArg,
    /// Continue along this grid axis, over its range and at its spacing (e.g.
    /// controls.aileron_with_spin).
    #[arg(long, value_name = "KEY")]
    along: String,
    /// ... at each grid value of this one (e.g. controls.rudder or cg.x).
    #[arg(long, value_name = "KEY")]
    over: String,
    /// Write boundaries.csv and stable.csv here.
    #[arg(long, value_name = "DIR")]
    out: PathBuf,
    /// RK4 steps of an orbit per step of the run (default 4).
    #[arg(value_parser = crate::cli::count, long, value_name = "N")]
    substeps: Option<usize>,
}

pub fn boundaries(a: BoundariesArgs) -> Result<()> {
    use std::io::IsTerminal;
    let progress = if crate::cli::quiet() {
        spinx::explore::sweep::ProgressStyle::Hidden
    } else if std::io::stderr().is_terminal() {
        spinx::explore::sweep::ProgressStyle::Bar
    } else {
        spinx::explore::sweep::ProgressStyle::Lines
    };
    let req = spinx::explore::boundaries::BoundariesRequest {
        scenario: a.scenario,
        db: a.db.db,
        along: a.along,
        over: a.over,
        out: a.out,
        substeps: a.substeps,
        progress,
    };
    let t0 = std::time::Instant::now();
    let out = spinx::explore::boundaries::boundaries(&req)?;
    for w in &out.warnings {
        eprintln!("warning: {w}");
    }
    let mut kinds: std::collections::BTreeMap<String, usize> = Default::default();
    for b in &out.boundaries {
        *kinds
            .entry(format!("{} {} ({})", b.object, b.special, b.mode.label()))
            .or_default() += 1;
    }
    println!(
        "{} continuations along {} over {}: {} boundary points, {} stable stretches ({:.1} s)",
        out.continuations,
        out.along,
        out.over,
        out.boundaries.len(),
        out.stretches.len(),
        t0.elapsed().as_secs_f64()
    );
    for (k, n) in kinds {
        println!("  {k}: {n}");
    }
    for f in &out.files {
        println!("wrote {}", f.display());
    }
    Ok(())
}

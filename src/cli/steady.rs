//! `equilibria`: the steady spins of a scenario's runs, their stability, and continuation.

use std::path::PathBuf;

use anyhow::Result;
use clap::Args;

use spinx::explore::equilibria::{ContinueRequest, EquilibriaRequest, equilibria, found_json};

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
    #[arg(long, value_name = "A", requires = "continue_key")]
    from: Option<f64>,
    /// Where it ends.
    #[arg(long, value_name = "B", requires = "continue_key")]
    to: Option<f64>,
    /// The largest step of the parameter between two points.
    #[arg(long, value_name = "S", requires = "continue_key")]
    step: Option<f64>,
    /// A sweep's results.csv over the same key: its simulated means drawn on the diagram.
    #[arg(long, value_name = "RESULTS.csv")]
    overlay: Option<PathBuf>,
    /// Write equilibria.csv (and, with --continue, branch.csv and bifurcation.png) here.
    #[arg(long, value_name = "DIR")]
    out: Option<PathBuf>,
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
                 limits, |alpha| <= 90 deg), from {}",
                out.starts
            );
        }
        if a.json {
            for f in &c.search.found {
                println!("{}", found_json(name, f));
            }
            continue;
        }
        println!(
            "{name} ({}): {} steady spins from {} starts",
            c.spec.aero.method.name(),
            c.search.found.len(),
            c.search.tried
        );
        if c.search.found.is_empty() {
            continue;
        }
        println!(
            "  {:<5} {:>7} {:>7} {:>7} {:>7} {:>7} {:>7} {:>7} {:>8}  stability",
            "dir", "alpha", "beta", "Wb/2V", "V fps", "s/turn", "theta", "phi", "residual"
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
                "  {:<5} {:>7.2} {:>7.2} {:>7.4} {:>7.2} {:>7.3} {:>7.1} {:>7.1} {:>8.1e}  {st}",
                s.direction,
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
    }
    for f in &out.files {
        super::info(&format!("wrote {}", f.display()));
    }
    super::info(&format!("took {:.3} s", t0.elapsed().as_secs_f64()));
    Ok(())
}

//! `run`: the runs of scenario files, their spin characteristics as a table or JSON.

use std::path::PathBuf;

use anyhow::Result;
use clap::Args;

use spinx::explore::runs::{RunRequest, plan_runs, write_history};
use spinx::sim::run::RunSpec;
use spinx::sim::spin::SpinCharacteristics;

use super::{BackendArg, DbArg, fmt_opt};

#[derive(Args)]
pub struct RunArgs {
    /// Scenario files (TOML).
    #[arg(required = true)]
    scenarios: Vec<PathBuf>,
    #[command(flatten)]
    db: DbArg,
    /// One JSON object per run instead of a table.
    #[arg(long)]
    json: bool,
    /// Write each run's time history as CSV into this directory.
    #[arg(long, value_name = "DIR")]
    history: Option<PathBuf>,
    /// The histories' format: `csv`, or `mat` (MATLAB, one variable per column).
    #[arg(long, value_enum, default_value_t = spinx::output::mat::Format::Csv)]
    format: spinx::output::mat::Format,
    /// Record every N-th step in the time history (1 = 150 Hz).
    #[arg(value_parser = crate::cli::count, long, default_value_t = 1, value_name = "N")]
    history_every: usize,
    /// Draw each run's standard spin pictures into this directory: NAME-time.png (alpha,
    /// beta, Omega b/2V, V, p q r, the controls) and NAME-trajectory.png (a 3-view).
    #[arg(long, value_name = "DIR")]
    plot: Option<PathBuf>,
    /// Refuse controls outside the tables' range instead of warning.
    #[arg(long)]
    strict: bool,
    /// An effects overlay (e.g. the effects.toml of `spinx discover`) for every run.
    #[arg(long, value_name = "FILE")]
    effects: Option<PathBuf>,
    #[command(flatten)]
    backend: BackendArg,
}

pub fn run(a: RunArgs) -> Result<()> {
    // Options of the time history mean nothing without one: refused, not ignored.
    if a.history.is_none() {
        if a.format != spinx::output::mat::Format::Csv {
            anyhow::bail!(
                "--format {} is the format of the time histories: add --history DIR",
                a.format.extension()
            );
        }
        if a.history_every != 1 && a.plot.is_none() {
            anyhow::bail!(
                "--history-every thins the time history: add --history DIR or --plot DIR"
            );
        }
    }
    let req = RunRequest {
        scenarios: a.scenarios.iter().cloned().map(Into::into).collect(),
        db: a.db.db.clone(),
        effects_file: a.effects.clone(),
        strict: a.strict,
        // The pictures are drawn from the time history: recorded when either is asked for.
        history_every: if a.history.is_some() || a.plot.is_some() {
            a.history_every.max(1)
        } else {
            0
        },
        backend: a.backend.backend,
        steps_per_dispatch: a.backend.steps_per_dispatch,
    };
    let plan = plan_runs(&req)?;
    for w in &plan.warnings {
        eprintln!("warning: {w}");
    }
    super::info(&plan.backend_line);
    let runs = plan.simulate(&mut |m| eprintln!("warning: {m}"))?;
    if let Some(dir) = &a.history {
        for (spec, result) in &runs {
            write_history(dir, spec, result, a.format)?;
        }
    }
    if let Some(dir) = &a.plot {
        for (spec, result) in &runs {
            let cols = spinx::plot::HistoryColumns::of_run(spec, result);
            for p in spinx::plot::plot_run(dir, &spec.name, &cols)? {
                super::info(&format!("wrote {}", p.display()));
            }
        }
    }
    if a.json {
        for (spec, r) in &runs {
            println!("{}", spinx::api::run_json(spec, r)?);
        }
    } else {
        let table: Vec<_> = runs
            .iter()
            .map(|(s, r)| (s.clone(), r.characteristics))
            .collect();
        print_table(&table);
        for (spec, r) in &runs {
            if let Some(why) = &r.divergence {
                println!("{}: divergent: {why}", spec.name);
            }
        }
    }
    Ok(())
}

pub fn print_table(rows: &[(RunSpec, SpinCharacteristics)]) {
    println!(
        "{:<22} {:<7} {:<21} {:<5} {:>7} {:>6} {:>7} {:>6} {:>7} {:>6} {:>7} {:>6} {:>6} {:>5}",
        "run",
        "method",
        "mode",
        "dir",
        "alpha",
        "rms",
        "beta",
        "rms",
        "Om^",
        "rms",
        "s/turn",
        "rms",
        "V fps",
        "rms"
    );
    for (spec, c) in rows {
        let dir = match c.direction {
            Some(spinx::sim::spin::Direction::Left) => "left",
            Some(spinx::sim::spin::Direction::Right) => "right",
            None => "-",
        };
        println!(
            "{:<22} {:<7} {:<21} {:<5} {:>7} {:>6} {:>7} {:>6} {:>7} {:>6} {:>7} {:>6} {:>6} {:>5}",
            spec.name,
            spec.aero.method.label(),
            c.mode.name(),
            dir,
            fmt_opt(c.mean_alpha_deg, 1),
            fmt_opt(c.rms_alpha_deg, 2),
            fmt_opt(c.mean_beta_deg, 1),
            fmt_opt(c.rms_beta_deg, 2),
            fmt_opt(c.mean_spin_rate_hat, 3),
            fmt_opt(c.rms_spin_rate_hat, 3),
            fmt_opt(c.mean_sec_per_turn, 2),
            fmt_opt(c.rms_sec_per_turn, 2),
            fmt_opt(c.mean_v_fps, 1),
            fmt_opt(c.rms_v_fps, 1),
        );
    }
}

/// `spinx plot`: each history's pictures, beside it or in `out`.
pub fn plot(histories: &[PathBuf], out: Option<&std::path::Path>) -> Result<()> {
    for h in histories {
        let cols = spinx::plot::HistoryColumns::read_csv(h)?;
        let name = h
            .file_stem()
            .map_or_else(|| "run".to_owned(), |s| s.to_string_lossy().into_owned());
        let dir = out.map_or_else(
            || {
                h.parent()
                    .unwrap_or(std::path::Path::new("."))
                    .to_path_buf()
            },
            std::path::Path::to_path_buf,
        );
        for p in spinx::plot::plot_run(&dir, &name, &cols)? {
            println!("wrote {}", p.display());
        }
    }
    Ok(())
}

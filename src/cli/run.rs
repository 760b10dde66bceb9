//! `run`: the runs of scenario files, their spin characteristics as a table or JSON.

use std::path::PathBuf;

use anyhow::Result;
use clap::Args;

use spinx::explore::runs::{RunRequest, plan_runs, write_history};
use spinx::explore::scenario::Observed;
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
    /// With --plot: draw only this time span, s (e.g. 30:40).
    #[arg(long, value_name = "A:B", value_parser = crate::cli::time_span)]
    span: Option<(f64, f64)>,
    /// Refuse controls outside the tables' range instead of warning.
    #[arg(long)]
    strict: bool,
    /// An effects overlay (e.g. the effects.toml of `spinx discover`) for every run.
    #[arg(long, value_name = "FILE")]
    effects: Option<PathBuf>,
    /// With --effects: the record of a campaign's overlay (`[records.NAME]` of the
    /// effects.toml `discover` writes on several records) whose own values join the shared
    /// ones (default: the shared ones alone).
    #[arg(long, value_name = "NAME", requires = "effects")]
    record: Option<String>,
    #[command(flatten)]
    backend: BackendArg,
}

pub fn run(a: RunArgs) -> Result<()> {
    if a.span.is_some() && a.plot.is_none() {
        anyhow::bail!("--span chooses the time span of the pictures: add --plot DIR");
    }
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
    super::note_records(a.effects.as_deref(), a.record.as_deref());
    let req = RunRequest {
        scenarios: a.scenarios.iter().cloned().map(Into::into).collect(),
        db: a.db.db.clone(),
        effects_file: a.effects.clone(),
        effects_record: a.record.clone(),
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
    let observed = plan.observed.clone();
    let runs = plan.simulate(&mut |m| eprintln!("warning: {m}"))?;
    if let Some(dir) = &a.history {
        for (spec, result) in &runs {
            write_history(dir, spec, result, a.format)?;
        }
    }
    if let Some(dir) = &a.plot {
        for (spec, result) in &runs {
            let cols = spinx::plot::HistoryColumns::of_run(spec, result);
            for p in spinx::plot::plot_run_span(dir, &spec.name, &cols, a.span)? {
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
        print_table(&table, &observed);
        print_recoveries(&runs);
        for (spec, r) in &runs {
            if let Some(why) = &r.divergence {
                println!("{}: divergent: {why}", spec.name);
            }
        }
    }
    Ok(())
}

/// The table of `spinx run`: one row per run, then the units; where the scenarios say what
/// the tunnel saw (`[observed]`), its mode beside the model's, and repeated tunnel runs of
/// one configuration marked.
pub fn print_table(rows: &[(RunSpec, SpinCharacteristics)], observed: &[Option<Observed>]) {
    let tunnel = observed.iter().any(Option::is_some);
    println!(
        "{:<22} {:<7} {:<21} {:<5} {:>7} {:>6} {:>7} {:>6} {:>7} {:>6} {:>7} {:>6} {:>6} {:>5}{}",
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
        "rms",
        if tunnel { "  tunnel (observed)" } else { "" }
    );
    let mut repeats = Vec::new();
    for (k, (spec, c)) in rows.iter().enumerate() {
        let dir = c.direction.map_or("-", |d| d.name());
        let obs = observed.get(k).and_then(Option::as_ref);
        let seen = match obs {
            Some(o) => {
                let d = o
                    .direction
                    .map_or(String::new(), |d| format!(" {}", d.name()));
                if let Some(r) = &o.repeat_of {
                    repeats.push(format!("{} repeats {r}", spec.name));
                }
                let mark = if o.repeat_of.is_some() { " *" } else { "" };
                format!("  {}{d}{mark}", o.mode)
            }
            None if tunnel => "  -".to_owned(),
            None => String::new(),
        };
        println!(
            "{:<22} {:<7} {:<21} {:<5} {:>7} {:>6} {:>7} {:>6} {:>7} {:>6} {:>7} {:>6} {:>6} {:>5}{seen}",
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
    println!(
        "\nOver the statistics window: alpha, beta in deg; Om^ = Omega b/2V, the nondimensional \
         spin rate; s/turn, seconds per turn; V fps, airspeed in ft/s; each rms the RMS deviation \
         about its mean. dir: the sense of the rotation seen from above."
    );
    if tunnel {
        println!(
            "tunnel: the mode the free-spin tunnel saw (the scenario's [observed], thesis Table \
             4.1). With 20 deg of aileron with the spin (b32r2, b33r4, b42r7, b42r9) the model \
             spins steep where the tunnel oscillated: below about 12 deg the model oscillates too \
             (results/aileron-sensitivity, results/equilibria), and discovery traces the gap to \
             aileron power (results/discover-b32r2-aileron)."
        );
    }
    if !repeats.is_empty() {
        println!(
            "*: a repeated tunnel run of one configuration ({}): the same inputs, so the same \
             model row.",
            repeats.join(", ")
        );
    }
}

/// The recovery of each run with a schedule: its input, when, and what followed.
fn print_recoveries(runs: &[(RunSpec, spinx::sim::run::RunResult)]) {
    let rows: Vec<_> = runs
        .iter()
        .filter_map(|(s, r)| s.schedule.entries.first().map(|e| (s, e, r)))
        .collect();
    if rows.is_empty() {
        return;
    }
    println!(
        "\n{:<22} {:<18} {:>7} {:<9} {:>6} {:>7} {:>8} {:<13} {:>6}",
        "run", "recovery input", "at s", "recovered", "turns", "s", "fall ft", "after", "extrap"
    );
    for (spec, e, r) in rows {
        match &r.recovery {
            Some(o) => println!(
                "{:<22} {:<18} {:>7.2} {:<9} {:>6.2} {:>7} {:>8.0} {:<13} {:>5.0}%",
                spec.name,
                o.input,
                o.input_s,
                if o.recovered { "yes" } else { "no" },
                o.turns,
                fmt_opt(o.recovery_s, 2),
                o.altitude_lost_ft,
                o.after.name(),
                100.0 * o.extrapolated_share,
            ),
            None => println!(
                "{:<22} {:<18} never applied: the run diverged or never settled before it",
                spec.name,
                e.describe()
            ),
        }
    }
    println!(
        "\nRecovery ([recovery]): |Omega_v| and alpha below their limits, held; turns and fall \
         from the input to then (to max_s if not: recovered no). after: what the last seconds \
         show. extrap: the share of steps after the input at which a lookup left its table. \
         The model is unvalidated in the recovery phase (thesis section 5)."
    );
}

/// `spinx plot`: each history's pictures, beside it or in `out`.
pub fn plot(
    histories: &[PathBuf],
    out: Option<&std::path::Path>,
    span: Option<(f64, f64)>,
    window_s: Option<f64>,
) -> Result<()> {
    if window_s.is_some_and(|w| w <= 0.0) {
        anyhow::bail!("--window-s: must be positive");
    }
    for h in histories {
        let mut cols = spinx::plot::HistoryColumns::read_csv(h)?;
        cols.window_s = window_s;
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
        for p in spinx::plot::plot_run_span(&dir, &name, &cols, span)? {
            println!("wrote {}", p.display());
        }
    }
    Ok(())
}

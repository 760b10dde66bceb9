//! `sweep`, `merge`, `map`, `reproduce`, `bench`, `devices` and `verify`: many runs, their
//! results and pictures, and the backends that run them.

use std::path::{Path, PathBuf};

use anyhow::{Result, bail};
use clap::Args;
use spinx::output::mat::Format;

use spinx::explore::execution::{self, BackendChoice};
use spinx::explore::sweep::SweepRequest;
use spinx::gpu::verify::{Tolerances, VerifySize};
use spinx::model::blending::Method;

use super::{BackendArg, DbArg};

/// `--gpu-lanes`: a positive count.
fn gpu_lanes(s: &str) -> std::result::Result<usize, String> {
    match s.parse::<usize>() {
        Ok(0) => Err("must be at least 1 (runs in flight on the GPU)".into()),
        Ok(n) => Ok(n),
        Err(e) => Err(format!("{e}")),
    }
}

/// `--shard`: checked as it is read, kept as text so that `auto` can say where it looked.
fn shard_arg(s: &str) -> std::result::Result<String, String> {
    s.parse::<spinx::explore::results::Shard>()?;
    Ok(s.to_owned())
}

#[derive(Args)]
pub struct SweepArgs {
    /// The sweep scenario (TOML with a [sweep] section).
    scenario: PathBuf,
    #[command(flatten)]
    db: DbArg,
    /// Output directory (default out/NAME).
    #[arg(long)]
    out: Option<PathBuf>,
    /// Run only the deterministic slice K of N (batches b with b mod N = K - 1; a refined sweep:
    /// the K-th of N stretches of its coarse cells). `auto`: this array task's slice, from
    /// SLURM_ARRAY_TASK_ID/_COUNT/_MIN, or JOB_COMPLETION_INDEX with SPINX_SHARD_COUNT.
    #[arg(long, value_name = "K/N|auto", value_parser = shard_arg)]
    shard: Option<String>,
    /// Continue an interrupted sweep in --out, skipping finished batches.
    #[arg(long)]
    resume: bool,
    /// Refuse controls outside the tables' range instead of warning, and stop at a run whose
    /// equilibrium start finds no steady spin instead of recording it as `no_start`.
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
    /// The most runs the sweep may have (default: the scenario's [sweep] max_runs, else
    /// 100000000).
    #[arg(value_parser = crate::cli::count_u64, long, value_name = "N")]
    max_runs: Option<u64>,
    /// When every run ends (overrides [run] stop): `duration` (the whole run) or `settled`
    /// (once its mode is decided; CPU path).
    #[arg(long, value_name = "WHEN", value_parser = ["duration", "settled"])]
    stop: Option<String>,
    /// Runs per batch, the unit of resume and sharding (overrides [sweep] batch).
    #[arg(value_parser = crate::cli::count, long, value_name = "N")]
    batch: Option<usize>,
    /// Runs handed to the GPU at once (default 65536; at least 1).
    #[arg(long, value_name = "N", value_parser = gpu_lanes)]
    gpu_lanes: Option<usize>,
    /// `mat`: also write DIR/results.mat (MATLAB, the CSV's columns as variables).
    #[arg(long, value_enum, default_value_t = Format::Csv)]
    format: Format,
    #[command(flatten)]
    backend: BackendArg,
}

#[derive(Args)]
pub struct MapArgs {
    /// A sweep's results.csv.
    results: PathBuf,
    /// Column for the horizontal axis (an input, e.g. controls.aileron_with_spin or rudder).
    #[arg(long)]
    x: String,
    /// Column for the vertical axis.
    #[arg(long)]
    y: String,
    /// `mode`, or a numeric column such as mean_alpha_deg (mean per cell).
    #[arg(long, default_value = "mode")]
    color: String,
    /// Keep only rows where COLUMN equals VALUE (repeatable).
    #[arg(long, value_name = "COLUMN=VALUE", value_parser = parse_filter)]
    filter: Vec<(String, String)>,
    /// Bins per axis for an axis with many distinct values (Monte Carlo).
    #[arg(value_parser = crate::cli::count, long, default_value_t = 16)]
    bins: usize,
    /// Title (default: what is mapped over what).
    #[arg(long)]
    title: Option<String>,
    /// Mark each cell's spin direction (L, R or L/R) on a mode map.
    #[arg(long)]
    direction: bool,
    /// Draw the predicted boundaries of `spinx boundaries --out DIR` over the map, and count
    /// its boundary cells within one cell of them (repeatable: one along each key).
    #[arg(long, value_name = "DIR")]
    boundaries: Vec<PathBuf>,
    /// Output PNG (default: beside RESULTS, named after the axes).
    #[arg(long)]
    out: Option<PathBuf>,
}

pub fn parse_filter(s: &str) -> Result<(String, String), String> {
    s.split_once('=')
        .map(|(k, v)| (k.trim().to_owned(), v.trim().to_owned()))
        .filter(|(k, _)| !k.is_empty())
        .ok_or_else(|| format!("`{s}`: expected COLUMN=VALUE"))
}

#[derive(Args)]
pub struct ReproduceArgs {
    #[command(flatten)]
    db: DbArg,
    /// Where the sweep scenarios are.
    #[arg(long, default_value = "scenarios")]
    scenarios: PathBuf,
    /// Where to write the results.
    #[arg(long, default_value = "results")]
    out: PathBuf,
    #[command(flatten)]
    backend: BackendArg,
}

#[derive(Args)]
pub struct BenchArgs {
    #[command(flatten)]
    db: DbArg,
    /// Simulated seconds per trajectory.
    #[arg(value_parser = crate::cli::finite, long, default_value_t = 60.0)]
    seconds: f64,
    /// Trajectories in the ensemble (spread over all cores).
    #[arg(value_parser = crate::cli::count, long, default_value_t = 64)]
    ensemble: usize,
    /// Blending method of the benchmarked model.
    #[arg(long, default_value = "hykal", value_parser = super::MethodParser)]
    method: Method,
    /// Compare the GPU with the CPU over ensembles of these sizes (simulated seconds from
    /// --gpu-seconds).
    #[arg(long)]
    gpu: bool,
    /// Ensemble sizes for --gpu.
    #[arg(long, value_delimiter = ',', default_value = "1,256,4096,65536")]
    sizes: Vec<usize>,
    /// Simulated seconds per trajectory for --gpu.
    #[arg(value_parser = crate::cli::finite, long, default_value_t = 2.0)]
    gpu_seconds: f64,
    /// Run this sweep scenario on the CPU and on the GPU (where an adapter opens) and print
    /// steps per second, lane occupancy, dispatches and bytes per 1000 runs, and label
    /// agreement.
    #[arg(long, value_name = "SCENARIO")]
    sweep: Option<std::path::PathBuf>,
    /// With --sweep: only its first N runs.
    #[arg(value_parser = crate::cli::count, long, value_name = "N")]
    runs: Option<usize>,
    /// With --sweep: runs in flight on the GPU (default 65536).
    #[arg(value_parser = crate::cli::count, long, value_name = "N")]
    gpu_lanes: Option<usize>,
}

#[derive(Args)]
pub struct VerifyArgs {
    #[command(flatten)]
    db: DbArg,
    /// Random states for the coefficient check.
    #[arg(value_parser = crate::cli::count, long, default_value_t = VerifySize::default().points)]
    points: usize,
    /// Trajectories for the short-horizon and full-run checks.
    #[arg(value_parser = crate::cli::count, long, default_value_t = VerifySize::default().runs)]
    runs: usize,
    /// Length of the full runs, s.
    #[arg(value_parser = crate::cli::finite, long, default_value_t = VerifySize::default().run_s)]
    seconds: f64,
    /// Seed of the random states and runs.
    #[arg(long, default_value_t = VerifySize::default().seed)]
    seed: u64,
    /// Instead: a seeded sample of --runs runs of each of these sweep scenarios on both
    /// backends (label agreement, confusion matrix, largest differences of the means), as
    /// a Markdown table when there are several.
    #[arg(long, value_name = "SCENARIO", num_args = 1..)]
    study: Vec<std::path::PathBuf>,
}

pub fn bench(a: BenchArgs) -> Result<()> {
    if !a.seconds.is_finite() || a.seconds <= 0.0 || a.ensemble == 0 {
        bail!("--seconds and --ensemble must be positive");
    }
    if let Some(scenario) = &a.sweep {
        println!(
            "{}",
            spinx::explore::bench::sweep_table(scenario, a.runs, a.gpu_lanes)?
        );
        return Ok(());
    }
    let db = a.db.load(None)?;
    if a.gpu {
        let table = spinx::explore::bench::gpu_table(&db, a.method, a.gpu_seconds, &a.sizes)?;
        println!("{table}");
        return Ok(());
    }
    let report = spinx::explore::bench::run(&db, a.method, a.seconds, a.ensemble)?;
    println!("{report}");
    Ok(())
}

pub fn sweep(a: SweepArgs) -> Result<()> {
    use spinx::explore::sweep::ProgressStyle;
    use std::io::IsTerminal;
    let terminal = std::io::stderr().is_terminal();
    let progress = if super::quiet() {
        ProgressStyle::Hidden
    } else if terminal {
        ProgressStyle::Bar
    } else {
        ProgressStyle::Lines
    };
    use spinx::explore::results::Shard;
    let shard = match &a.shard {
        Some(text) => {
            if text.trim().eq_ignore_ascii_case("auto")
                && let Some(note) = Shard::auto_note(|k| std::env::var(k).ok())
            {
                super::info(&note);
            }
            Some(
                text.parse::<Shard>()
                    .map_err(|e| anyhow::anyhow!("--shard: {e}"))?,
            )
        }
        None => None,
    };
    super::note_records(a.effects.as_deref(), a.record.as_deref());
    let sweep = spinx::explore::sweep::prepare_sweep(&SweepRequest {
        scenario: a.scenario.clone().into(),
        db: a.db.db.clone(),
        out: a.out.clone(),
        shard,
        resume: a.resume,
        strict: a.strict,
        effects_file: a.effects.clone(),
        effects_record: a.record.clone(),
        backend: a.backend.backend,
        steps_per_dispatch: a.backend.steps_per_dispatch,
        progress,
        gpu_lanes: a.gpu_lanes,
        batch: a.batch,
        max_runs: a.max_runs,
        format: a.format,
        // clap let only the two names through.
        stop: a.stop.as_deref().and_then(spinx::sim::settle::Stop::parse),
    })?;
    for w in &sweep.warnings {
        eprintln!("warning: {w}");
    }
    super::info(&sweep.backend_line);
    super::info(&sweep.header);
    let summary = sweep.run(&mut |m| eprintln!("warning: {m}"))?;
    print_summary(&summary, &sweep.out);
    Ok(())
}

pub fn print_summary(s: &spinx::explore::results::Summary, out: &Path) {
    println!("{} runs -> {}", s.runs, out.join("results.csv").display());
    for (mode, m) in &s.modes {
        let g = |k: &str| m.mean.get(k).map_or("-".to_owned(), |v| format!("{v:.2}"));
        println!(
            "  {mode:<21} {:>6} ({:>5.1}%)  mean alpha {:>6} deg  spin rate {:>5}  s/turn {:>5}",
            m.count,
            100.0 * m.fraction,
            g("mean_alpha_deg"),
            g("mean_spin_rate_hat"),
            g("mean_sec_per_turn"),
        );
    }
}

pub fn merge(dirs: &[PathBuf], out: &Path, format: Format) -> Result<()> {
    let summary = spinx::explore::sweep::merge(dirs, out)?;
    spinx::explore::sweep::write_results_mat(out, format)?;
    print_summary(&summary, out);
    Ok(())
}

pub fn map(a: MapArgs) -> Result<()> {
    if a.bins == 0 {
        bail!("--bins must be at least 1");
    }
    let out = a.out.clone().unwrap_or_else(|| {
        let stem = format!("{}-{}-{}.png", a.color, a.x, a.y).replace(['/', ' '], "_");
        a.results.with_file_name(stem)
    });
    let spec = spinx::plot::MapSpec {
        x: a.x,
        y: a.y,
        color: a.color,
        filters: a.filter,
        bins: a.bins,
        max_levels: 64,
        title: a.title,
        direction: a.direction,
        boundaries: a.boundaries,
    };
    let summary = spinx::plot::draw_map(&a.results, &spec, &out)?;
    println!("wrote {} ({summary})", out.display());
    Ok(())
}

pub fn reproduce(a: ReproduceArgs) -> Result<()> {
    let db = a.db.load(None)?;
    // The committed results come from the CPU reference path (f64), so that they are the
    // same on every machine; --backend (not $SPINX_BACKEND) chooses another.
    let (chosen, line) = execution::select(a.backend.backend.unwrap_or(BackendChoice::Cpu))?;
    super::info(&line);
    let written = spinx::explore::reproduce::reproduce(
        &a.scenarios,
        &a.out,
        &db,
        &chosen,
        a.backend.steps_per_dispatch,
        None,
        &mut |m| super::info(m),
    )?;
    for w in written {
        println!("wrote {}", w.display());
    }
    Ok(())
}

pub fn devices() -> Result<()> {
    let all = spinx::gpu::adapters();
    if all.is_empty() {
        println!(
            "no Vulkan adapters (install a GPU driver, or Mesa's lavapipe: apt-get install \
             mesa-vulkan-drivers); the CPU path does the work"
        );
    }
    for a in &all {
        println!("{}", a.describe());
    }
    // The one line `auto` gives, from the same rule.
    let (_, line) = execution::select(BackendChoice::Auto)?;
    println!("auto picks: {}", line.trim_start_matches("backend: "));
    let hardware = spinx::gpu::context().ok().map(|c| c.adapter.is_hardware());
    println!("where each kind of study runs (auto; --backend gpu takes any adapter):");
    for (kind, place) in execution::where_studies_run(BackendChoice::Auto, hardware) {
        println!("  {kind:<60} {place}");
    }
    Ok(())
}

pub fn verify(a: VerifyArgs) -> Result<()> {
    if !a.study.is_empty() {
        use spinx::explore::agreement::{StudyAgreement, study_agreement};
        let all: Vec<StudyAgreement> = a
            .study
            .iter()
            .map(|s| study_agreement(s, a.runs, a.seed))
            .collect::<spinx::error::Result<_>>()?;
        if let [one] = &all[..] {
            println!("{}", one.table());
        } else {
            println!("{}", StudyAgreement::HEADER);
            for s in &all {
                println!("{}", s.row());
            }
            for s in all.iter().filter(|s| s.cpu_only.is_none()) {
                println!("\n```text\n{}\n```", s.table());
            }
        }
        return Ok(());
    }
    let size = VerifySize {
        points: a.points,
        runs: a.runs,
        run_s: a.seconds,
        seed: a.seed,
        ..VerifySize::default()
    };
    // The sizes first: a bad one needs neither the database nor a GPU to be refused.
    size.check()?;
    let db = a.db.load(None)?;
    let ctx = spinx::gpu::context()?;
    let tables = ctx.upload(&db)?;
    let report = spinx::gpu::verify::verify(ctx, &tables, &db, &size, Tolerances::default())??;
    println!("{}", report.table());
    if !report.passed() {
        bail!("GPU and CPU disagree beyond the stated tolerances");
    }
    Ok(())
}

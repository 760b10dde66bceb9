//! The `spinx` command line: each command parses its arguments, calls one library function
//! and prints. One file per command group, in the order of the pipeline.

mod explore;
mod identify;
mod model;
mod run;
mod steady;

use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::Result;
use clap::{Args, Parser, Subcommand};

use spinx::explore::execution::BackendChoice;
use spinx::model::aero::AeroOptions;
use spinx::model::blending::Method;
use spinx::model::database::{self, Database};

/// Shown after `spinx --help`: the first commands to try and the variables read.
const AFTER_HELP: &str = "\
EXAMPLES:
  spinx run scenarios/b29r11.toml              one thesis run: its mode and characteristics
  spinx run scenarios/b29r11.toml --plot out/pics   its time histories and 3-view (PNG)
  spinx run scenarios/b29r11.toml --history out/h --format mat   its history for MATLAB
  spinx sweep scenarios/thesis-runs.toml       a sweep; rows in out/thesis-runs/results.csv
  spinx reproduce                              regenerate results/
  spinx bench                                  steps per second, scalar and SIMD kernels

ENVIRONMENT:
  SPINX_DB       the GTM database directory (else ../shared/gtm-t2, then ./data/gtm-t2)
  SPINX_BACKEND  auto, gpu or cpu, when --backend is not given
  SPINX_SIMD     off, auto, avx2 or avx512, when --simd is not given
  SPINX_FONT     a .ttf file for plot labels (else DejaVu Sans, compiled in)
  RAYON_NUM_THREADS  CPU threads (default: all cores)
  XDG_RUNTIME_DIR    Mesa's runtime directory; where it is unset or not private, spinx sets
                     it to $TMPDIR/spinx-runtime-UID (no Mesa warning on each GPU probe)
  SLURM_ARRAY_TASK_ID/_COUNT/_MIN, JOB_COMPLETION_INDEX + SPINX_SHARD_COUNT
                     the shard of --shard auto (recipes/ has Slurm and Kubernetes jobs)";

#[derive(Parser)]
#[command(
    name = "spinx",
    version,
    about = "Six-degree-of-freedom spin explorer for the NASA Generic Transport Model",
    after_help = AFTER_HELP
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
    /// The CPU kernel: auto (SIMD lanes where the CPU has AVX2, else scalar), off (the scalar
    /// reference path), avx2 (4 lanes) or avx512 (8 lanes). Results are the same bit for bit.
    /// Default: $SPINX_SIMD, else auto.
    #[arg(long, global = true, value_name = "off|auto|avx2|avx512")]
    simd: Option<spinx::sim::ensemble::Simd>,
    /// Print only results, warnings and errors: no backend line, no progress, no notes.
    #[arg(long, short = 'q', global = true)]
    quiet: bool,
}

/// `--quiet`, for the whole process.
static QUIET: std::sync::atomic::AtomicBool = std::sync::atomic::AtomicBool::new(false);

/// Is `--quiet` on?
pub fn quiet() -> bool {
    QUIET.load(std::sync::atomic::Ordering::Relaxed)
}

/// An informational line on stderr (the backend, progress, notes), unless `--quiet`.
pub fn info(line: &str) {
    if !quiet() {
        eprintln!("{line}");
    }
}

/// A note when `--effects FILE` holds a campaign's per-record values and `--record` names
/// none of them: only the shared effects apply.
pub fn note_records(effects: Option<&std::path::Path>, record: Option<&str>) {
    let Some(path) = effects else { return };
    let held = spinx::model::effects::Effects::records_in(path);
    if record.is_none() && !held.is_empty() {
        info(&format!(
            "note: {} holds per-record values for {} records ({}); without --record NAME \
             only its shared effects apply",
            path.display(),
            held.len(),
            held.join(", ")
        ));
    }
}

/// Mesa's Vulkan drivers print "XDG_RUNTIME_DIR is invalid or not set" on every GPU probe
/// when the variable names no private directory of ours (batch jobs, containers). Such a
/// process gets one under the temporary directory. Called first in `main`, before any thread
/// exists.
fn ensure_runtime_dir() {
    #[cfg(unix)]
    {
        use std::os::unix::fs::{MetadataExt, PermissionsExt};
        let uid = unsafe { libc::getuid() };
        let valid = std::env::var_os("XDG_RUNTIME_DIR").is_some_and(|d| {
            std::fs::metadata(&d)
                .is_ok_and(|m| m.is_dir() && m.uid() == uid && m.mode() & 0o077 == 0)
        });
        if valid {
            return;
        }
        let dir = std::env::temp_dir().join(format!("spinx-runtime-{uid}"));
        let made = std::fs::create_dir_all(&dir)
            .and_then(|()| std::fs::set_permissions(&dir, std::fs::Permissions::from_mode(0o700)));
        let ours = std::fs::metadata(&dir).is_ok_and(|m| m.uid() == uid);
        if made.is_ok() && ours {
            // SAFETY: main calls this before it starts any thread, so no other thread reads
            // or writes the environment meanwhile.
            unsafe { std::env::set_var("XDG_RUNTIME_DIR", &dir) };
        }
    }
}

/// Every command takes negative numbers as values (`--gpu-lanes -5`), so that a range check
/// answers with the flag's name instead of clap's "unexpected argument".
#[derive(Subcommand)]
enum Command {
    /// Evaluate the aerodynamic model at one state and print one JSON object.
    #[command(allow_negative_numbers = true)]
    Coeffs(model::CoeffsArgs),
    /// Simulate the runs of one or more scenario files and print their spin characteristics.
    #[command(allow_negative_numbers = true)]
    Run(run::RunArgs),
    /// Convert NASA's T2_polynomial_aerodatabase.mat into spinx's CSV database layout.
    #[command(allow_negative_numbers = true)]
    ImportGtm {
        /// The MAT file from the GTM DesignSim package.
        mat: PathBuf,
        /// Output directory (gets tables/*.csv and spinx-db.toml).
        outdir: PathBuf,
    },
    /// Measure RK4 steps per second: one trajectory on one core, and an ensemble on all cores;
    /// with --gpu, the GPU against the CPU over ensembles of 1 to 65536 trajectories.
    #[command(allow_negative_numbers = true)]
    Bench(explore::BenchArgs),
    /// Run a sweep: a scenario's cases times grids and Monte Carlo samples over its inputs;
    /// writes one CSV row per run and a JSON summary.
    #[command(allow_negative_numbers = true)]
    Sweep(explore::SweepArgs),
    /// Join the output directories of a sweep's shards into one.
    #[command(allow_negative_numbers = true)]
    Merge {
        /// Shard output directories.
        #[arg(required = true)]
        dirs: Vec<PathBuf>,
        /// Where to write the merged results.csv and summary.json.
        #[arg(long)]
        out: PathBuf,
        /// `mat`: also write OUT/results.mat (MATLAB).
        #[arg(long, value_enum, default_value_t = spinx::output::mat::Format::Csv)]
        format: spinx::output::mat::Format,
    },
    /// Draw a PNG map of sweep results: spin modes (or one characteristic) over two inputs.
    #[command(allow_negative_numbers = true)]
    Map(explore::MapArgs),
    /// Regenerate results/: the shipped sweeps (thesis runs, aileron sensitivity, maps) and
    /// their summaries.
    #[command(allow_negative_numbers = true)]
    Reproduce(explore::ReproduceArgs),
    /// Make a measured free-spin run (measured.csv, run.toml) from a simulated scenario.
    #[command(allow_negative_numbers = true)]
    Synth(identify::SynthArgs),
    /// Reduce a measured run to states and total aerodynamic coefficients (thesis Appendix A).
    #[command(allow_negative_numbers = true)]
    Reduce(identify::ReduceArgs),
    /// Evaluate the model along a measured run's states and report the per-axis RMS error of
    /// each blending method (thesis Fig. 4.50), with time-history plots.
    #[command(allow_negative_numbers = true)]
    Match(identify::MatchArgs),
    /// Find which effect of the catalog the model misses on a measured run, fit it, and show
    /// the gap shrink (report.json, report.md, effects.toml, plots).
    #[command(allow_negative_numbers = true)]
    Discover(identify::DiscoverArgs),
    /// Find the steady spins of a scenario's runs (equilibria in the frame turning with the
    /// spin), their stability, and continue them over a scenario key.
    #[command(allow_negative_numbers = true)]
    Equilibria(steady::EquilibriaArgs),
    /// Find what each run of a scenario settles into (steady, a periodic orbit after k section
    /// returns, a torus or chaos) and solve the periodic orbit it reached: its period, alpha
    /// range, means and Floquet multipliers.
    #[command(allow_negative_numbers = true)]
    Periodic(steady::PeriodicArgs),
    /// Predict a map's mode boundaries: along one of its grid keys, at each grid value of the
    /// other, the folds, Hopf points and bifurcations of cycles that begin or end a stable
    /// steady spin or periodic orbit (boundaries.csv, stable.csv; draw them with
    /// `spinx map --boundaries DIR`).
    #[command(allow_negative_numbers = true)]
    Boundaries(steady::BoundariesArgs),
    /// Draw a run's standard spin pictures from its time history (a `spinx run --history` CSV):
    /// NAME-time.png (alpha, beta, Omega b/2V, V, p q r) and NAME-trajectory.png (a 3-view).
    #[command(allow_negative_numbers = true)]
    Plot {
        /// History CSV files.
        #[arg(required = true)]
        histories: Vec<PathBuf>,
        /// Where to write the pictures (default: beside each file).
        #[arg(long, value_name = "DIR")]
        out: Option<PathBuf>,
        /// Draw only this time span, s (e.g. 30:40: ten seconds of a developed spin).
        #[arg(long, value_name = "A:B", value_parser = crate::cli::time_span)]
        span: Option<(f64, f64)>,
        /// Shade the statistics window: the last S seconds of the history.
        #[arg(long, value_name = "S", value_parser = crate::cli::finite)]
        window_s: Option<f64>,
    },
    /// List the GPU adapters wgpu sees.
    #[command(allow_negative_numbers = true)]
    Devices,
    /// Print a shell completion script: `spinx completions bash > ~/.local/share/bash-completion/completions/spinx`.
    #[command(allow_negative_numbers = true)]
    Completions {
        /// bash, zsh, fish, elvish or powershell.
        shell: clap_complete::Shell,
    },
    /// Run the same work on the GPU and on the CPU and report how well they agree.
    #[command(allow_negative_numbers = true)]
    Verify(explore::VerifyArgs),
}

/// Parses the command line, runs the command, and prints an error on one line.
pub fn main() -> ExitCode {
    ensure_runtime_dir();
    let cli = Cli::parse();
    QUIET.store(cli.quiet, std::sync::atomic::Ordering::Relaxed);
    // The CPU kernel, chosen once for the process; a CPU without the instructions says so.
    let mode = match cli
        .simd
        .map(Ok)
        .unwrap_or_else(spinx::sim::ensemble::Simd::from_env)
    {
        Ok(m) => m,
        Err(e) => {
            eprintln!("error: {e}");
            return ExitCode::FAILURE;
        }
    };
    // rayon ignores a RAYON_NUM_THREADS it cannot read and takes every core without a word.
    if let Some(v) = std::env::var_os("RAYON_NUM_THREADS") {
        let text = v.to_string_lossy();
        if text.trim().parse::<usize>().is_err() {
            eprintln!(
                "error: RAYON_NUM_THREADS = `{text}`: not a whole number (the CPU threads; \
                 unset it or give 0 for every core)"
            );
            return ExitCode::FAILURE;
        }
    }
    if let (_, Some(notice)) = spinx::sim::ensemble::configure(mode) {
        info(&notice);
    }
    let result = match cli.command {
        Command::Coeffs(a) => model::coeffs(a),
        Command::Run(a) => run::run(a),
        Command::ImportGtm { mat, outdir } => model::import(&mat, &outdir),
        Command::Bench(a) => explore::bench(a),
        Command::Sweep(a) => explore::sweep(a),
        Command::Merge { dirs, out, format } => explore::merge(&dirs, &out, format),
        Command::Map(a) => explore::map(a),
        Command::Reproduce(a) => explore::reproduce(a),
        Command::Synth(a) => identify::synth(a),
        Command::Reduce(a) => identify::reduce(a),
        Command::Match(a) => identify::match_run(a),
        Command::Discover(a) => identify::discover_run(a),
        Command::Equilibria(a) => steady::run(a),
        Command::Periodic(a) => steady::periodic(a),
        Command::Boundaries(a) => steady::boundaries(a),
        Command::Plot {
            histories,
            out,
            span,
            window_s,
        } => run::plot(&histories, out.as_deref(), span, window_s),
        Command::Devices => explore::devices(),
        Command::Completions { shell } => {
            use clap::CommandFactory;
            clap_complete::generate(shell, &mut Cli::command(), "spinx", &mut std::io::stdout());
            Ok(())
        }
        Command::Verify(a) => explore::verify(a),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {}", spinx::error::one_line(&*e));
            ExitCode::FAILURE
        }
    }
}

#[derive(Args)]
pub struct DbArg {
    /// Database directory (else $SPINX_DB, ../shared/gtm-t2, ./data/gtm-t2).
    #[arg(long, value_name = "DIR")]
    pub db: Option<PathBuf>,
}

#[derive(Args)]
pub struct BackendArg {
    /// Where to simulate: auto (a hardware GPU, else the CPU), gpu (any adapter, software included) or cpu.
    /// Default: $SPINX_BACKEND, else auto.
    #[arg(long, value_name = "auto|gpu|cpu")]
    pub backend: Option<BackendChoice>,
    /// RK4 steps per GPU dispatch.
    #[arg(value_parser = crate::cli::count_u32, long, default_value_t = spinx::gpu::DEFAULT_STEPS_PER_DISPATCH, value_name = "N")]
    pub steps_per_dispatch: u32,
}

#[derive(Args)]
pub struct AeroArgs {
    /// Blending method.
    #[arg(long, value_parser = MethodParser)]
    pub method: Method,
    /// Thesis 6.1 lookup of the forced-oscillation tables.
    #[arg(long)]
    pub new_lookup: bool,
    /// Thesis 6.3 symmetric rotary data.
    #[arg(long)]
    pub symmetric_rotary: bool,
    /// Clamp table inputs to the breakpoint range instead of extrapolating.
    #[arg(long)]
    pub clamp: bool,
    /// Force the forced-oscillation tables through zero at zero rate.
    #[arg(long)]
    pub osc_through_zero: bool,
}

impl AeroArgs {
    fn options(&self) -> AeroOptions {
        AeroOptions {
            method: self.method,
            new_lookup: self.new_lookup,
            symmetric_rotary: self.symmetric_rotary,
            clamp: self.clamp,
            osc_through_zero: self.osc_through_zero,
        }
    }
}

impl DbArg {
    /// The database: `--db`, else the scenario's `db`, else the search of `database::locate`.
    pub fn load(&self, scenario_db: Option<&std::path::Path>) -> Result<Database> {
        Ok(database::load(self.db.as_deref().or(scenario_db))?)
    }
}

pub fn fmt_opt(v: Option<f64>, prec: usize) -> String {
    v.map_or_else(|| "-".to_owned(), |x| format!("{x:.prec$}"))
}

/// Parses `--method` as `Method`'s `FromStr` does (any case, the thesis' labels too) and
/// lists `Method::ALL` in the help, so a new method appears there by itself.
#[derive(Clone)]
pub struct MethodParser;

impl clap::builder::TypedValueParser for MethodParser {
    type Value = Method;

    fn parse_ref(
        &self,
        cmd: &clap::Command,
        arg: Option<&clap::Arg>,
        value: &std::ffi::OsStr,
    ) -> std::result::Result<Method, clap::Error> {
        // Through clap's own parser for a `FromStr` function, so a refusal reads as clap
        // words every other bad value.
        (|s: &str| s.parse::<Method>()).parse_ref(cmd, arg, value)
    }

    fn possible_values(
        &self,
    ) -> Option<Box<dyn Iterator<Item = clap::builder::PossibleValue> + '_>> {
        Some(Box::new(Method::ALL.into_iter().map(|m| {
            clap::builder::PossibleValue::new(m.name()).help(m.label())
        })))
    }
}

/// A number flag's value: finite (clap's own `f64` parser takes `nan` and `inf`).
pub fn finite(s: &str) -> std::result::Result<f64, String> {
    match s.trim().parse::<f64>() {
        Ok(x) if x.is_finite() => Ok(x),
        Ok(x) => Err(format!("{x} is not a finite number")),
        Err(_) => Err(format!("`{s}` is not a number")),
    }
}

/// `--span A:B`: a time span in seconds, finite, A below B.
pub fn time_span(s: &str) -> std::result::Result<(f64, f64), String> {
    let (a, b) = s
        .split_once(':')
        .ok_or_else(|| format!("`{s}`: expected A:B in seconds, e.g. 30:40"))?;
    let (a, b) = (finite(a)?, finite(b)?);
    if a >= b {
        return Err(format!("`{s}`: the start must come before the end"));
    }
    Ok((a, b))
}

/// A count flag's value: a whole number of at least 1.
pub fn count(s: &str) -> std::result::Result<usize, String> {
    match s.trim().parse::<i128>() {
        Ok(n) if n >= 1 && n <= usize::MAX as i128 => Ok(n as usize),
        Ok(n) => Err(format!("{n}: must be at least 1")),
        Err(_) => Err(format!("`{s}` is not a whole number")),
    }
}

/// A count flag's value as `u32` / `u64` (through [`count`]).
pub fn count_u32(s: &str) -> std::result::Result<u32, String> {
    let n = count(s)?;
    u32::try_from(n).map_err(|_| format!("{n}: must be at most {}", u32::MAX))
}

pub fn count_u64(s: &str) -> std::result::Result<u64, String> {
    count(s).map(|n| n as u64)
}

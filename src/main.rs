//! The `spinx` command line: parse, call the library, print.

use std::path::{Path, PathBuf};
use std::process::ExitCode;

use anyhow::{Context, Result, bail};
use clap::{Args, Parser, Subcommand};

use spinx::aero::{self, AeroModel, AeroOptions, AeroState, Controls};
use spinx::airframe::{Cg, Preset};
use spinx::backend::{self, Backend, BackendChoice};
use spinx::blending::Method;
use spinx::database::{self, Database};
use spinx::scenario::Scenario;
use spinx::sim::{self, RunSpec};
use spinx::spin::SpinCharacteristics;
use spinx::verify::{Tolerances, VerifySize};

#[derive(Parser)]
#[command(
    name = "spinx",
    version,
    about = "Six-degree-of-freedom spin explorer for the NASA Generic Transport Model"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Evaluate the aerodynamic model at one state and print one JSON object.
    #[command(allow_negative_numbers = true)]
    Coeffs(CoeffsArgs),
    /// Simulate the runs of one or more scenario files and print their spin characteristics.
    Run(RunArgs),
    /// Convert NASA's T2_polynomial_aerodatabase.mat into spinx's CSV database layout.
    ImportGtm {
        /// The MAT file from the GTM DesignSim package.
        mat: PathBuf,
        /// Output directory (gets tables/*.csv and spinx-db.toml).
        outdir: PathBuf,
    },
    /// Measure RK4 steps per second: one trajectory on one core, and an ensemble on all cores;
    /// with --gpu, the GPU against the CPU over ensembles of 1 to 65536 trajectories.
    Bench(BenchArgs),
    /// Run a sweep: a scenario's cases times grids and Monte Carlo samples over its inputs;
    /// writes one CSV row per run and a JSON summary.
    Sweep(SweepArgs),
    /// Join the output directories of a sweep's shards into one.
    Merge {
        /// Shard output directories.
        #[arg(required = true)]
        dirs: Vec<PathBuf>,
        /// Where to write the merged results.csv and summary.json.
        #[arg(long)]
        out: PathBuf,
    },
    /// Draw a PNG map of sweep results: spin modes (or one characteristic) over two inputs.
    Map(MapArgs),
    /// Regenerate results/: the shipped sweeps (thesis runs, aileron sensitivity, maps) and
    /// their summaries.
    Reproduce(ReproduceArgs),
    /// Make a measured free-spin run (measured.csv, run.toml) from a simulated scenario.
    Synth(SynthArgs),
    /// Reduce a measured run to states and total aerodynamic coefficients (thesis Appendix A).
    Reduce(ReduceArgs),
    /// Evaluate the model along a measured run's states and report the per-axis RMS error of
    /// each blending method (thesis Fig. 4.50), with time-history plots.
    Match(MatchArgs),
    /// Find which effect of the catalog the model misses on a measured run, fit it, and show
    /// the gap shrink (report.json, report.md, effects.toml, plots).
    Discover(DiscoverArgs),
    /// List the GPU adapters wgpu sees.
    Devices,
    /// Run the same work on the GPU and on the CPU and report how well they agree.
    Verify(VerifyArgs),
}

#[derive(Args)]
struct BackendArg {
    /// Where to simulate: auto (hardware GPU, else software adapter, else CPU), gpu or cpu.
    /// Default: $SPINX_BACKEND, else auto.
    #[arg(long, value_name = "auto|gpu|cpu")]
    backend: Option<BackendChoice>,
    /// RK4 steps per GPU dispatch.
    #[arg(long, default_value_t = spinx::gpu::DEFAULT_STEPS_PER_DISPATCH, value_name = "N")]
    steps_per_dispatch: u32,
}

#[derive(Args)]
struct SweepArgs {
    /// The sweep scenario (TOML with a [sweep] section).
    scenario: PathBuf,
    #[command(flatten)]
    db: DbArg,
    /// Output directory (default out/NAME).
    #[arg(long)]
    out: Option<PathBuf>,
    /// Run only the deterministic slice K of N (batches b with b mod N = K - 1).
    #[arg(long, value_name = "K/N")]
    shard: Option<spinx::results::Shard>,
    /// Continue an interrupted sweep in --out, skipping finished batches.
    #[arg(long)]
    resume: bool,
    /// Refuse controls outside the tables' range instead of warning.
    #[arg(long)]
    strict: bool,
    /// An effects overlay (e.g. the effects.toml of `spinx discover`) for every run.
    #[arg(long, value_name = "FILE")]
    effects: Option<PathBuf>,
    #[command(flatten)]
    backend: BackendArg,
}

#[derive(Args)]
struct MapArgs {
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
    #[arg(long, default_value_t = 16)]
    bins: usize,
    /// Title (default: what is mapped over what).
    #[arg(long)]
    title: Option<String>,
    /// Output PNG (default: beside RESULTS, named after the axes).
    #[arg(long)]
    out: Option<PathBuf>,
}

fn parse_filter(s: &str) -> Result<(String, String), String> {
    s.split_once('=')
        .map(|(k, v)| (k.trim().to_owned(), v.trim().to_owned()))
        .filter(|(k, _)| !k.is_empty())
        .ok_or_else(|| format!("`{s}`: expected COLUMN=VALUE"))
}

#[derive(Args)]
struct ReproduceArgs {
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
struct SynthArgs {
    /// A scenario with one run.
    scenario: PathBuf,
    /// The run directory to write.
    out_dir: PathBuf,
    #[command(flatten)]
    db: DbArg,
    /// Photogrammetry position noise (1 sigma), ft.
    #[arg(long, default_value_t = spinx::measure::SynthOptions::typical().position_noise_ft)]
    position_noise_ft: f64,
    /// Photogrammetry angle noise (1 sigma), deg.
    #[arg(long, default_value_t = spinx::measure::SynthOptions::typical().angle_noise_deg)]
    angle_noise_deg: f64,
    /// Pitot noise (1 sigma) on the tunnel-speed record, ft/s.
    #[arg(long, default_value_t = spinx::measure::SynthOptions::typical().pitot_noise_fps)]
    pitot_noise_fps: f64,
    /// Seconds between pitot updates (the record is held in between).
    #[arg(long, default_value_t = spinx::measure::SynthOptions::typical().pitot_period_s)]
    pitot_period_s: f64,
    /// Time constant with which the tunnel speed follows the operator's setting, s.
    #[arg(long, default_value_t = spinx::measure::SynthOptions::default().tunnel_lag_s)]
    tunnel_lag_s: f64,
    /// The most the tunnel speed changes per second, ft/s^2.
    #[arg(long, default_value_t = spinx::measure::SynthOptions::default().tunnel_max_accel_fps2)]
    tunnel_max_accel_fps2: f64,
    /// No measurement noise at all.
    #[arg(long)]
    noise_free: bool,
    /// Noise seed.
    #[arg(long, default_value_t = spinx::measure::SynthOptions::typical().seed)]
    seed: u64,
}

/// A measured run and how to reduce it (reduce, match, discover).
#[derive(Args)]
struct MeasuredRunArg {
    /// A run directory (measured.csv, run.toml).
    run_dir: PathBuf,
    /// Fourier low-pass cutoff of the reduction, Hz.
    #[arg(long, default_value_t = spinx::measure::ReduceOptions::default().cutoff_hz)]
    cutoff_hz: f64,
}

impl MeasuredRunArg {
    /// Loads the run and reduces it (thesis Appendix A).
    fn load_reduced(&self) -> Result<(spinx::measure::Run, Vec<spinx::measure::Reduced>)> {
        let run = spinx::measure::Run::load(&self.run_dir)?;
        let nyquist = run.info.sample_rate_hz / 2.0;
        if !(self.cutoff_hz > 0.0 && self.cutoff_hz < nyquist) {
            bail!(
                "--cutoff-hz {}: must lie between 0 and the Nyquist frequency {nyquist} Hz",
                self.cutoff_hz
            );
        }
        let rows = spinx::measure::reduce(&run, &self.options())?;
        Ok((run, rows))
    }

    fn options(&self) -> spinx::measure::ReduceOptions {
        spinx::measure::ReduceOptions {
            cutoff_hz: self.cutoff_hz,
            ..Default::default()
        }
    }
}

#[derive(Args)]
struct ReduceArgs {
    #[command(flatten)]
    measured: MeasuredRunArg,
    /// Output CSV (default RUN_DIR/reduced.csv).
    #[arg(long)]
    out: Option<PathBuf>,
}

#[derive(Args)]
struct MatchArgs {
    #[command(flatten)]
    measured: MeasuredRunArg,
    #[command(flatten)]
    db: DbArg,
    /// Only this method (default: DIR, HY-KAL, 2D-KAL, EXRR, FOO).
    #[arg(long)]
    method: Option<Method>,
    /// Where to write match.json and the plots (default RUN_DIR/match).
    #[arg(long)]
    out: Option<PathBuf>,
    /// Seconds of history the plots show from the start of the reduced run (0: all of it;
    /// a whole run is too dense to read).
    #[arg(long, default_value_t = 10.0)]
    plot_window_s: f64,
    /// An effects overlay for the model (e.g. the effects.toml of `spinx discover`); its Ixz,
    /// if any, replaces the run's in the reduction.
    #[arg(long)]
    effects: Option<PathBuf>,
}

#[derive(Args)]
struct DiscoverArgs {
    #[command(flatten)]
    measured: MeasuredRunArg,
    #[command(flatten)]
    db: DbArg,
    /// More run directories: one effect, with the same parameters, must then explain every
    /// run (each keeps its own pitot errors and gets its own report).
    more: Vec<PathBuf>,
    /// Baseline blending method (default: the one `match` ranks best, over all the runs).
    #[arg(long)]
    method: Option<Method>,
    /// Output directory (default RUN_DIR/discover; with several runs, one subdirectory per run,
    /// named as its run directory).
    #[arg(long)]
    out: Option<PathBuf>,
}

#[derive(Args)]
struct VerifyArgs {
    #[command(flatten)]
    db: DbArg,
    /// Random states for the coefficient check.
    #[arg(long, default_value_t = VerifySize::default().points)]
    points: usize,
    /// Trajectories for the short-horizon and full-run checks.
    #[arg(long, default_value_t = VerifySize::default().runs)]
    runs: usize,
    /// Length of the full runs, s.
    #[arg(long, default_value_t = VerifySize::default().run_s)]
    seconds: f64,
    /// Seed of the random states and runs.
    #[arg(long, default_value_t = VerifySize::default().seed)]
    seed: u64,
}

#[derive(Args)]
struct DbArg {
    /// Database directory (else $SPINX_DB, ../shared/gtm-t2, ./data/gtm-t2).
    #[arg(long, value_name = "DIR")]
    db: Option<PathBuf>,
}

#[derive(Args)]
struct CoeffsArgs {
    #[command(flatten)]
    db: DbArg,
    /// Angle of attack, deg.
    #[arg(long)]
    alpha: f64,
    /// Sideslip, deg.
    #[arg(long)]
    beta: f64,
    /// Body roll rate, deg/s.
    #[arg(long)]
    p: f64,
    /// Body pitch rate, deg/s.
    #[arg(long)]
    q: f64,
    /// Body yaw rate, deg/s.
    #[arg(long)]
    r: f64,
    /// Airspeed, ft/s.
    #[arg(long)]
    v: f64,
    /// Rudder, deg (+TEL).
    #[arg(long, default_value_t = 0.0)]
    rudder: f64,
    /// Left aileron, deg (+TED).
    #[arg(long, default_value_t = 0.0)]
    aileron_left: f64,
    /// Right aileron, deg (+TED).
    #[arg(long, default_value_t = 0.0)]
    aileron_right: f64,
    /// Elevator, deg (+TED).
    #[arg(long, default_value_t = 0.0)]
    elevator: f64,
    /// Free-spin model preset for CG and geometry: target, m1s9, m2s2, m2s4 (default target:
    /// CG at the 25% MAC reference).
    #[arg(long, conflicts_with = "cg")]
    model: Option<Preset>,
    /// CG as X,Y,Z in percent MAC (with the free-spin model's geometry).
    #[arg(long, value_name = "X,Y,Z", value_parser = parse_cg)]
    cg: Option<Cg>,
    #[command(flatten)]
    aero: AeroArgs,
    /// Refuse controls outside the tables' range instead of warning.
    #[arg(long)]
    strict: bool,
}

#[derive(Args)]
struct AeroArgs {
    /// Blending method: dir, hykal, kal2d, exrr, foo, rbo.
    #[arg(long)]
    method: Method,
    /// Thesis 6.1 lookup of the forced-oscillation tables.
    #[arg(long)]
    new_lookup: bool,
    /// Thesis 6.3 symmetric rotary data.
    #[arg(long)]
    symmetric_rotary: bool,
    /// Clamp table inputs to the breakpoint range instead of extrapolating.
    #[arg(long)]
    clamp: bool,
    /// Force the forced-oscillation tables through zero at zero rate.
    #[arg(long)]
    osc_through_zero: bool,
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

#[derive(Args)]
struct RunArgs {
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
    /// Record every N-th step in the time history (1 = 150 Hz).
    #[arg(long, default_value_t = 1, value_name = "N")]
    history_every: usize,
    /// Refuse controls outside the tables' range instead of warning.
    #[arg(long)]
    strict: bool,
    /// An effects overlay (e.g. the effects.toml of `spinx discover`) for every run.
    #[arg(long, value_name = "FILE")]
    effects: Option<PathBuf>,
    #[command(flatten)]
    backend: BackendArg,
}

#[derive(Args)]
struct BenchArgs {
    #[command(flatten)]
    db: DbArg,
    /// Simulated seconds per trajectory.
    #[arg(long, default_value_t = 60.0)]
    seconds: f64,
    /// Trajectories in the ensemble (spread over all cores).
    #[arg(long, default_value_t = 64)]
    ensemble: usize,
    /// Blending method of the benchmarked model.
    #[arg(long, default_value = "hykal")]
    method: Method,
    /// Compare the GPU with the CPU over ensembles of these sizes (simulated seconds from
    /// --gpu-seconds).
    #[arg(long)]
    gpu: bool,
    /// Ensemble sizes for --gpu.
    #[arg(long, value_delimiter = ',', default_value = "1,256,4096,65536")]
    sizes: Vec<usize>,
    /// Simulated seconds per trajectory for --gpu.
    #[arg(long, default_value_t = 2.0)]
    gpu_seconds: f64,
}

fn parse_cg(s: &str) -> Result<Cg, String> {
    let v: Vec<f64> = s
        .split(',')
        .map(|x| x.trim().parse::<f64>())
        .collect::<Result<_, _>>()
        .map_err(|e| format!("`{s}`: {e} (expected X,Y,Z in percent MAC)"))?;
    match v[..] {
        [x, y, z] if v.iter().all(|c| c.is_finite()) => Ok(Cg { x, y, z }),
        _ => Err(format!("`{s}`: expected three finite numbers X,Y,Z")),
    }
}

fn main() -> ExitCode {
    // Rust ignores SIGPIPE, so printing into a closed pipe (`spinx match RUN | head`) would
    // panic; the default action ends the process quietly, as other command-line tools do.
    #[cfg(unix)]
    // SAFETY: called once at start-up, before any other thread exists.
    unsafe {
        libc::signal(libc::SIGPIPE, libc::SIG_DFL);
    }
    let cli = Cli::parse();
    let result = match cli.command {
        Command::Coeffs(a) => coeffs(a),
        Command::Run(a) => run(a),
        Command::ImportGtm { mat, outdir } => import(&mat, &outdir),
        Command::Bench(a) => bench(a),
        Command::Sweep(a) => sweep(a),
        Command::Merge { dirs, out } => merge(&dirs, &out),
        Command::Map(a) => map(a),
        Command::Reproduce(a) => reproduce(a),
        Command::Synth(a) => synth(a),
        Command::Reduce(a) => reduce(a),
        Command::Match(a) => match_run(a),
        Command::Discover(a) => discover_run(a),
        Command::Devices => devices(),
        Command::Verify(a) => verify(a),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {}", format!("{e:#}").replace('\n', " "));
            ExitCode::FAILURE
        }
    }
}

fn load_db(explicit: Option<&Path>) -> Result<Database> {
    let dir = database::locate(explicit)?;
    Ok(Database::load(&dir)?)
}

/// Warn about (or, with `strict`, refuse) controls outside the tables.
fn check_controls(db: &Database, c: &Controls, strict: bool, what: &str) -> Result<()> {
    let msgs = aero::controls_outside_tables(db, c);
    if msgs.is_empty() {
        return Ok(());
    }
    if strict {
        bail!("{what}: {} (refused under --strict)", msgs.join("; "));
    }
    for m in msgs {
        eprintln!("warning: {what}: {m}; the table is extrapolated");
    }
    Ok(())
}

fn coeffs(a: CoeffsArgs) -> Result<()> {
    for (name, v) in [
        ("alpha", a.alpha),
        ("beta", a.beta),
        ("p", a.p),
        ("q", a.q),
        ("r", a.r),
        ("v", a.v),
    ] {
        if !v.is_finite() {
            bail!("--{name}: must be finite, got {v}");
        }
    }
    if a.v <= 0.0 {
        bail!("--v: airspeed must be positive, got {}", a.v);
    }
    let db = load_db(a.db.db.as_deref())?;
    let mut airframe = a.model.unwrap_or(Preset::Target).airframe();
    if let Some(cg) = a.cg {
        airframe.cg = cg;
    }
    let controls = Controls {
        rudder: a.rudder,
        aileron_left: a.aileron_left,
        aileron_right: a.aileron_right,
        elevator: a.elevator,
    };
    check_controls(&db, &controls, a.strict, "controls")?;
    let model = AeroModel::new_direct(&db, a.aero.options(), controls, &airframe)?;
    let out = model.eval(&AeroState::from_angles(
        a.alpha,
        a.beta,
        a.p.to_radians(),
        a.q.to_radians(),
        a.r.to_radians(),
        a.v,
    ));
    let c = out.coeffs;
    let json = serde_json::json!({
        "CX": c[0], "CY": c[1], "CZ": c[2], "Cl": c[3], "Cm": c[4], "Cn": c[5],
        "omega_ss_hat": out.omega_ss_hat,
        "p_osc_hat": out.p_osc_hat,
        "q_osc_hat": out.q_osc_hat,
        "r_osc_hat": out.r_osc_hat,
        "kalviste_case": out.kalviste_case,
    });
    if c.iter().any(|v| !v.is_finite()) {
        bail!("the model gave a non-finite coefficient at this state");
    }
    println!("{json}");
    Ok(())
}

fn run(a: RunArgs) -> Result<()> {
    let mut scenarios = Vec::new();
    for path in &a.scenarios {
        let sc = Scenario::load(path)?;
        if sc.sweep.is_some() {
            bail!(
                "{}: this scenario is a sweep (it has a [sweep] section): use `spinx sweep`",
                path.display()
            );
        }
        scenarios.push(sc);
    }
    let overlay = a
        .effects
        .as_deref()
        .map(spinx::effects::Effects::load)
        .transpose()?;
    // One database per distinct directory (normally just one).
    let mut dbs: Vec<(PathBuf, Database)> = Vec::new();
    let mut jobs: Vec<(usize, RunSpec)> = Vec::new();
    for sc in &scenarios {
        let explicit = a.db.db.as_deref().or(sc.db.as_deref());
        let dir = database::locate(explicit)
            .with_context(|| format!("scenario {}", sc.path.display()))?;
        let idx = match dbs.iter().position(|(d, _)| *d == dir) {
            Some(i) => i,
            None => {
                dbs.push((dir.clone(), Database::load(&dir)?));
                dbs.len() - 1
            }
        };
        for spec in &sc.runs {
            check_controls(&dbs[idx].1, &spec.controls, a.strict, &spec.name)?;
            let mut spec = spec.clone();
            if let Some(e) = &overlay {
                e.check_ixz(&spec.airframe.mass)
                    .map_err(|m| anyhow::anyhow!("{}: {m}", spec.name))?;
                spec.effects = e.clone();
            }
            jobs.push((idx, spec));
        }
    }
    let record = if a.history.is_some() {
        a.history_every.max(1)
    } else {
        0
    };
    let choice = BackendChoice::resolve_request(a.backend.backend)?;
    let (chosen, line) = if record > 0 && choice != BackendChoice::Gpu {
        (
            Backend::Cpu,
            "backend: cpu (time histories are recorded on the CPU path)".to_owned(),
        )
    } else if record > 0 {
        bail!("--history needs the CPU path; drop --backend gpu");
    } else {
        backend::select(choice)?
    };
    eprintln!("{line}");
    // Group runs by database: each group goes to the backend in one call.
    let mut results: Vec<Option<sim::RunResult>> = vec![None; jobs.len()];
    for (idx, (_, db)) in dbs.iter().enumerate() {
        let (positions, specs): (Vec<usize>, Vec<RunSpec>) = jobs
            .iter()
            .enumerate()
            .filter(|(_, (d, _))| *d == idx)
            .map(|(p, (_, s))| (p, s.clone()))
            .unzip();
        let out = if record > 0 {
            backend::simulate_cpu(db, &specs, record)?
        } else {
            backend::simulate(
                &chosen,
                db,
                &specs,
                a.backend.steps_per_dispatch,
                &mut |m| eprintln!("warning: {m}"),
            )?
        };
        for (p, r) in positions.into_iter().zip(out) {
            results[p] = Some(r);
        }
    }
    let mut rows = Vec::new();
    for ((_, spec), result) in jobs.into_iter().zip(results) {
        // Every job belongs to one database group above, so every slot was filled.
        let Some(result) = result else {
            bail!("{}: not simulated", spec.name);
        };
        if let Some(dir) = &a.history {
            let file = dir.join(format!("{}.csv", spec.name.replace('/', "_")));
            spinx::output::write_atomic(&file, |w| {
                let mut csv = csv::Writer::from_writer(w);
                for row in &result.history {
                    csv.serialize(row)?;
                }
                csv.flush()
            })?;
        }
        rows.push((spec, result.characteristics, result.divergence));
    }
    if a.json {
        for (spec, c, why) in &rows {
            let mut obj = serde_json::to_value(c)?;
            obj["name"] = serde_json::Value::String(spec.name.clone());
            obj["method"] = serde_json::Value::String(spec.aero.method.name().into());
            if let Some(why) = why {
                obj["divergence"] = serde_json::Value::String(why.clone());
            }
            println!("{obj}");
        }
    } else {
        let table: Vec<_> = rows.iter().map(|(s, c, _)| (s.clone(), *c)).collect();
        print_table(&table);
        for (spec, _, why) in &rows {
            if let Some(why) = why {
                println!("{}: divergent: {why}", spec.name);
            }
        }
    }
    Ok(())
}

fn fmt_opt(v: Option<f64>, prec: usize) -> String {
    v.map_or_else(|| "-".to_owned(), |x| format!("{x:.prec$}"))
}

fn print_table(rows: &[(RunSpec, SpinCharacteristics)]) {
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
            Some(spinx::spin::Direction::Left) => "left",
            Some(spinx::spin::Direction::Right) => "right",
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

fn import(mat: &Path, outdir: &Path) -> Result<()> {
    let written = spinx::gtm_import::import(mat, outdir)?;
    for w in written {
        println!("wrote {w}");
    }
    Ok(())
}

fn bench(a: BenchArgs) -> Result<()> {
    if !a.seconds.is_finite() || a.seconds <= 0.0 || a.ensemble == 0 {
        bail!("--seconds and --ensemble must be positive");
    }
    let db = load_db(a.db.db.as_deref())?;
    if a.gpu {
        let table = spinx::bench::gpu_table(&db, a.method, a.gpu_seconds, &a.sizes)?;
        println!("{table}");
        return Ok(());
    }
    let report = spinx::bench::run(&db, a.method, a.seconds, a.ensemble)?;
    println!("{report}");
    Ok(())
}

fn sweep(a: SweepArgs) -> Result<()> {
    use std::io::IsTerminal;
    let sc = Scenario::load(&a.scenario)?;
    let Some(spec) = &sc.sweep else {
        bail!(
            "{}: no [sweep] section (use `spinx run` for a plain scenario)",
            a.scenario.display()
        );
    };
    let mut cases = sc.runs.clone();
    if let Some(path) = &a.effects {
        let e = spinx::effects::Effects::load(path)?;
        for c in &mut cases {
            e.check_ixz(&c.airframe.mass)
                .map_err(|m| anyhow::anyhow!("{}: {m}", c.name))?;
            c.effects = e.clone();
        }
    }
    let plan = spinx::sweep::plan(&a.scenario, spec, cases)?;
    let explicit = a.db.db.as_deref().or(sc.db.as_deref());
    let db = load_db(explicit)?;
    for case in &plan.cases {
        check_controls(&db, &case.controls, a.strict, &case.name)?;
    }
    let out = a
        .out
        .clone()
        .unwrap_or_else(|| PathBuf::from("out").join(&sc.name));
    let (chosen, line) = backend::select(BackendChoice::resolve_request(a.backend.backend)?)?;
    let progress = std::io::stderr().is_terminal();
    if progress {
        eprintln!("{line}");
        eprintln!(
            "sweep {}: {} runs in {} batches of {}{}",
            sc.name,
            plan.len(),
            plan.batches(),
            plan.batch,
            a.shard
                .map_or(String::new(), |s| format!(", shard {}/{}", s.k, s.n))
        );
    }
    let job = spinx::results::SweepJob {
        plan: &plan,
        db: &db,
        backend: &chosen,
        steps_per_dispatch: a.backend.steps_per_dispatch,
        out: &out,
        scenario_path: &a.scenario,
        scenario_text: &sc.text,
        shard: a.shard,
        resume: a.resume,
        progress,
    };
    let summary = spinx::results::run_sweep(&job, &mut |m| eprintln!("warning: {m}"))?;
    print_summary(&summary, &out);
    Ok(())
}

fn print_summary(s: &spinx::results::Summary, out: &Path) {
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

fn merge(dirs: &[PathBuf], out: &Path) -> Result<()> {
    let summary = spinx::results::merge(dirs, out)?;
    print_summary(&summary, out);
    Ok(())
}

fn map(a: MapArgs) -> Result<()> {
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
    };
    let summary = spinx::plot::draw_map(&a.results, &spec, &out)?;
    println!("wrote {} ({summary})", out.display());
    Ok(())
}

fn reproduce(a: ReproduceArgs) -> Result<()> {
    let db = load_db(a.db.db.as_deref())?;
    // The committed results come from the CPU reference path (f64), so that they are the
    // same on every machine; --backend (not $SPINX_BACKEND) chooses another.
    let (chosen, line) = backend::select(a.backend.backend.unwrap_or(BackendChoice::Cpu))?;
    eprintln!("{line}");
    let written = spinx::reproduce::reproduce(
        &a.scenarios,
        &a.out,
        &db,
        &chosen,
        a.backend.steps_per_dispatch,
        None,
        &mut |m| eprintln!("{m}"),
    )?;
    for w in written {
        println!("wrote {}", w.display());
    }
    Ok(())
}

fn synth(a: SynthArgs) -> Result<()> {
    let sc = Scenario::load(&a.scenario)?;
    if sc.runs.len() != 1 || sc.sweep.is_some() {
        bail!(
            "{}: synth takes a scenario with exactly one run (it has {}{})",
            a.scenario.display(),
            sc.runs.len(),
            if sc.sweep.is_some() {
                " and a sweep"
            } else {
                ""
            }
        );
    }
    let db = load_db(a.db.db.as_deref().or(sc.db.as_deref()))?;
    for (flag, v) in [
        ("--tunnel-lag-s", a.tunnel_lag_s),
        ("--tunnel-max-accel-fps2", a.tunnel_max_accel_fps2),
        ("--pitot-period-s", a.pitot_period_s),
    ] {
        if !(v > 0.0 && v.is_finite()) {
            bail!("{flag} {v}: must be positive");
        }
    }
    // The tunnel and the pitot's update period hold with or without noise.
    let tunnel = spinx::measure::SynthOptions {
        tunnel_lag_s: a.tunnel_lag_s,
        tunnel_max_accel_fps2: a.tunnel_max_accel_fps2,
        pitot_period_s: a.pitot_period_s,
        seed: a.seed,
        ..Default::default()
    };
    let opts = if a.noise_free {
        tunnel
    } else {
        spinx::measure::SynthOptions {
            position_noise_ft: a.position_noise_ft,
            angle_noise_deg: a.angle_noise_deg,
            pitot_noise_fps: a.pitot_noise_fps,
            ..tunnel
        }
    };
    let (info, m, _) = spinx::measure::synthesize(&db, &sc.runs[0], &opts)?;
    spinx::measure::write_run(&a.out_dir, &info, &m)?;
    println!(
        "wrote {} ({} samples at {} Hz) and {}",
        a.out_dir.join("measured.csv").display(),
        m.t.len(),
        info.sample_rate_hz,
        a.out_dir.join("run.toml").display()
    );
    Ok(())
}

fn reduce(a: ReduceArgs) -> Result<()> {
    let (_, rows) = a.measured.load_reduced()?;
    let out = a
        .out
        .unwrap_or_else(|| a.measured.run_dir.join("reduced.csv"));
    spinx::measure::write_reduced(&out, &rows)?;
    println!("wrote {} ({} samples)", out.display(), rows.len());
    Ok(())
}

fn match_run(a: MatchArgs) -> Result<()> {
    use spinx::matching;
    if !(a.plot_window_s >= 0.0 && a.plot_window_s.is_finite()) {
        bail!("--plot-window-s {}: must be 0 or more", a.plot_window_s);
    }
    let (mut run, mut rows) = a.measured.load_reduced()?;
    let effects = a
        .effects
        .as_deref()
        .map(spinx::effects::Effects::load)
        .transpose()?
        .unwrap_or_default();
    if let Some(again) = matching::reduced_with(&run, &effects, &a.measured.options())? {
        (run, rows) = again;
    }
    if rows.len() < 2 {
        bail!(
            "{}: fewer than two reduced samples",
            a.measured.run_dir.display()
        );
    }
    let db = load_db(a.db.db.as_deref())?;
    let methods: Vec<Method> = match a.method {
        Some(m) => vec![m],
        None => Method::THESIS.to_vec(),
    };
    let ranked = matching::match_methods_with(&db, &run, &rows, &methods, &effects)?;
    let out = a.out.unwrap_or_else(|| a.measured.run_dir.join("match"));
    println!(
        "{:<8} {}  {:>9}",
        "method",
        matching::AXES.map(|x| format!("{x:>9}")).join(""),
        "mean"
    );
    for m in &ranked {
        println!(
            "{:<8} {}  {:>9.4}",
            m.method.label(),
            m.rms.map(|x| format!("{x:>9.4}")).join(""),
            m.mean_rms
        );
    }
    for m in &ranked {
        let model = matching::model_with_effects_along(
            &db,
            &run,
            AeroOptions {
                method: m.method,
                ..AeroOptions::default()
            },
            &effects,
            &rows,
        )?;
        let png = out.join(format!("{}.png", m.method.name()));
        let t0 = rows[0].t_s;
        // At least two samples: a plot needs a time span.
        let shown = rows
            .iter()
            .take_while(|r| a.plot_window_s == 0.0 || r.t_s < t0 + a.plot_window_s)
            .count()
            .max(2);
        matching::plot_histories(
            &png,
            &format!(
                "{}: measured and model ({}) coefficients, {:.1}-{:.1} s",
                run.info.name,
                m.method.label(),
                t0,
                rows[shown - 1].t_s
            ),
            &rows[..shown],
            &model[..shown],
            &format!("model, {}", m.method.label()),
        )?;
    }
    let json = serde_json::to_string_pretty(&serde_json::json!({
        "run": run.info.name,
        "axes": matching::AXES,
        "effects": effects,
        "ranking": ranked,
    }))?;
    spinx::output::write_atomic(&out.join("match.json"), |w| w.write_all(json.as_bytes()))?;
    println!(
        "best: {}; wrote {}",
        ranked[0].method.label(),
        out.display()
    );
    Ok(())
}

fn discover_run(a: DiscoverArgs) -> Result<()> {
    let reduce = a.measured.options();
    let mut dirs = vec![a.measured.run_dir.clone()];
    dirs.extend(a.more.iter().cloned());
    // A run given twice would count twice.
    let mut canon: Vec<PathBuf> = Vec::new();
    for dir in &dirs {
        let c = dir
            .canonicalize()
            .with_context(|| format!("{}: not a run directory", dir.display()))?;
        if let Some(i) = canon.iter().position(|x| *x == c) {
            bail!(
                "{} and {} are the same run: give each run once",
                dirs[i].display(),
                dir.display()
            );
        }
        canon.push(c);
    }
    // With --out and several runs, one subdirectory each: the run directory's name, with its
    // position in front where two share a name.
    let names: Vec<String> = canon
        .iter()
        .map(|c| {
            c.file_name()
                .map_or("run".into(), |n| n.to_string_lossy().into_owned())
        })
        .collect();
    let sub: Vec<String> = names
        .iter()
        .enumerate()
        .map(|(i, name)| {
            if names.iter().filter(|n| *n == name).count() > 1 {
                format!("{}-{name}", i + 1)
            } else {
                name.clone()
            }
        })
        .collect();
    let mut runs = Vec::new();
    for dir in &dirs {
        let arg = MeasuredRunArg {
            run_dir: dir.clone(),
            cutoff_hz: a.measured.cutoff_hz,
        };
        runs.push(arg.load_reduced()?);
    }
    let db = load_db(a.db.db.as_deref())?;
    let method = match a.method {
        Some(m) => m,
        None => {
            // The method with the lowest mean RMS, averaged over the runs.
            let methods = Method::THESIS;
            let mut score = vec![0.0; methods.len()];
            for (run, rows) in &runs {
                for m in spinx::matching::match_methods(&db, run, rows, &methods)? {
                    let i = methods.iter().position(|x| *x == m.method).expect("listed");
                    score[i] += m.mean_rms / runs.len() as f64;
                }
            }
            let best = (0..methods.len())
                .min_by(|&i, &j| score[i].total_cmp(&score[j]))
                .expect("methods");
            println!(
                "baseline: {} (best of {} by coefficient matching, mean RMS {:.4})",
                methods[best].label(),
                methods.len(),
                score[best]
            );
            methods[best]
        }
    };
    let crit = spinx::discover::Criterion::default();
    let pairs: Vec<(&spinx::measure::Run, &[spinx::measure::Reduced])> =
        runs.iter().map(|(r, rows)| (r, &rows[..])).collect();
    let found = spinx::discover::discover_runs(&db, &pairs, method, &reduce, &crit)?;
    let d = &found[0];
    if runs.len() > 1 {
        println!("{} runs, fitted together", runs.len());
    }
    println!(
        "missing effect: {}{}",
        d.effect,
        if d.parameters.is_empty() {
            String::new()
        } else {
            format!(" ({})", spinx::discover::format_parameters(&d.parameters))
        }
    );
    for c in d.ranking.iter().take(4) {
        println!(
            "  {:<24} F {:>9.1} (critical {:>5.1})  removes {:>5.1}%{}",
            c.effect,
            c.score,
            c.threshold,
            100.0 * c.reduction,
            c.rejected
                .as_ref()
                .map_or(String::new(), |r| format!("  rejected: {r}"))
        );
    }
    for ((((run, rows), d), dir), sub) in runs.iter().zip(&found).zip(&dirs).zip(&sub) {
        let out = match (&a.out, runs.len()) {
            (Some(o), 1) => o.clone(),
            (Some(o), _) => o.join(sub),
            (None, _) => dir.join("discover"),
        };
        let report = spinx::discover::write_report(&out, &db, run, rows, d, &reduce, &crit)?;
        if runs.len() > 1 {
            println!("{} ({}):", dir.display(), run.info.name);
        }
        if let Some(rms) = d.pitot_error_rms_fps() {
            println!(
                "pitot record: error estimated at {} updates, RMS {rms:.2} ft/s",
                d.pitot_error_fps.len()
            );
        }
        if d.effect != "none" {
            // The gap, as `match` sees it, without and with the overlay written.
            let fmt = |v: &[f64; 6]| {
                spinx::matching::AXES
                    .iter()
                    .zip(v)
                    .map(|(k, x)| format!("{k} {x:.4}"))
                    .collect::<Vec<_>>()
                    .join("  ")
            };
            println!("match RMS before: {}", fmt(&report.match_before));
            println!("match RMS after:  {}", fmt(&report.match_after));
        }
        let spin = |c: &spinx::spin::SpinCharacteristics| {
            format!(
                "{} (alpha {}, Omega b/2V {}, V {} ft/s)",
                c.mode.name(),
                fmt_opt(c.mean_alpha_deg, 1),
                fmt_opt(c.mean_spin_rate_hat, 3),
                fmt_opt(c.mean_v_fps, 1)
            )
        };
        println!("spin measured:        {}", spin(&report.spin_measured));
        println!("spin, model:          {}", spin(&report.spin_before));
        if d.effect != "none" {
            println!("spin, model + effect: {}", spin(&report.spin_after));
        }
        println!("wrote {}", out.display());
    }
    Ok(())
}

fn devices() -> Result<()> {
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
    match spinx::gpu::context() {
        Ok(c) => println!("auto picks: {}", c.adapter.describe()),
        Err(e) => println!("auto picks: cpu ({e})"),
    }
    Ok(())
}

fn verify(a: VerifyArgs) -> Result<()> {
    let db = load_db(a.db.db.as_deref())?;
    let ctx = spinx::gpu::context()?;
    let tables = ctx.upload(&db)?;
    let size = VerifySize {
        points: a.points.max(1),
        runs: a.runs.max(1),
        run_s: a.seconds,
        seed: a.seed,
        ..VerifySize::default()
    };
    let report = spinx::verify::verify(ctx, &tables, &db, &size, Tolerances::default())??;
    println!("{}", report.table());
    if !report.passed() {
        bail!("GPU and CPU disagree beyond the stated tolerances");
    }
    Ok(())
}

//! The CPU ensemble kernel: L runs stepped at once in the SIMD lanes of one core (4 with
//! AVX2, 8 with AVX-512), in f64, computing bit for bit what the scalar path computes.
//!
//! - **State** is a structure of arrays, L lanes per component (`LaneState`); each lane's
//!   parameters (mass, inertia, geometry, tether) likewise (`LaneBody`).
//! - **One step** ([`Block::step`]) is RK4 over the lanes: `model::aero_lanes` evaluates the
//!   model, [`derivative_lanes`] is `dynamics::derivative`. It is compiled once per
//!   instruction set (`#[target_feature]`) and chosen at run time ([`Kernel::detect`]).
//! - **Between steps** each lane's run is kept by `run::RunTrack`, the bookkeeping the scalar
//!   loop uses (divergence, window statistics, the settling rule). A lane whose run ends
//!   takes the next run at once; the other lanes go on.
//! - Runs the lanes cannot take (an unfolded model, a time history asked for, no steps, an
//!   unsolved start, an `after_turns` input) run on the scalar path in the same worker. A run
//!   with another schedule flies its spin up to the input in a lane; its recovery follows on
//!   the scalar path as the lane's run ends (`sim::scheduled`).
//!
//! Agreement with the scalar path: every formula is written in the scalar code's order, Rust
//! never fuses a multiply and an add, and the transcendental functions are libm's, lane by
//! lane. `tests/ensemble.rs` checks states, coefficients and labels against the scalar path.
//!
//! Files: `step.rs` (the lanes' state, derivative, RK4 and what a step observes), `block.rs`
//! (L runs in flight, the per-instruction-set steps, a worker and its supply of runs),
//! `batch.rs` (a fixed batch of trajectories in lanes: a shooting Jacobian's),
//! `profile.rs` (where the time goes, for `spinx bench`); here the kernel's choice
//! (`--simd`) and the ensemble entry points.

// The lane loops index several arrays by the lane number, as vectorized code reads.
#![allow(clippy::needless_range_loop)]

pub mod batch;
mod block;
mod profile;
mod step;

use std::fmt;
use std::str::FromStr;
use std::sync::Mutex;

use crate::error::Result;
use crate::model::aero::AeroModel;
use crate::model::database::Database;
use crate::sim::run::{RunResult, RunSpec, simulate};

pub use block::{Block, lane_steps};
pub use profile::{StageTimes, profile};
pub use step::{LaneBody, LaneState, Observed, derivative_lanes, rk4_lanes};

/// `--simd` and `SPINX_SIMD`: which CPU kernel runs ensembles.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Simd {
    /// The scalar reference path, one run per thread.
    Off,
    /// The widest lanes this CPU has that pay (see [`Kernel::detect`]), else scalar.
    #[default]
    Auto,
    /// 4 lanes (AVX2), falling back to scalar on a CPU without it.
    Avx2,
    /// 8 lanes (AVX-512F), falling back to AVX2, then scalar.
    Avx512,
}

impl Simd {
    pub const ALL: [Simd; 4] = [Simd::Off, Simd::Auto, Simd::Avx2, Simd::Avx512];

    pub fn name(self) -> &'static str {
        match self {
            Simd::Off => "off",
            Simd::Auto => "auto",
            Simd::Avx2 => "avx2",
            Simd::Avx512 => "avx512",
        }
    }

    /// `SPINX_SIMD` if set (an unknown value is an error naming the accepted ones), else auto.
    pub fn from_env() -> std::result::Result<Simd, String> {
        match std::env::var("SPINX_SIMD") {
            Ok(v) if !v.trim().is_empty() => v.parse().map_err(|e| format!("SPINX_SIMD: {e}")),
            _ => Ok(Simd::Auto),
        }
    }
}

impl fmt::Display for Simd {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

impl FromStr for Simd {
    type Err = String;
    fn from_str(s: &str) -> std::result::Result<Self, Self::Err> {
        let norm = s.trim().to_ascii_lowercase().replace(['-', '_'], "");
        Simd::ALL
            .into_iter()
            .find(|m| m.name() == norm)
            .ok_or_else(|| {
                format!(
                    "unknown SIMD mode `{s}` (expected one of {})",
                    Simd::ALL.map(Simd::name).join(", ")
                )
            })
    }
}

/// The kernel of this process's CPU ensembles: chosen once, by [`configure`] (the CLI's
/// `--simd`) or else from `SPINX_SIMD` (auto when unset or not understood).
static KERNEL: std::sync::OnceLock<(Kernel, Option<String>)> = std::sync::OnceLock::new();

/// Chooses the kernel of this process's CPU ensembles (the first choice holds) and returns it
/// with the sentence to say once when the CPU lacked the instructions asked for.
pub fn configure(mode: Simd) -> (Kernel, Option<String>) {
    KERNEL.get_or_init(|| Kernel::detect(mode)).clone()
}

/// The kernel of this process's CPU ensembles.
pub fn kernel() -> Kernel {
    KERNEL
        .get_or_init(|| Kernel::detect(Simd::from_env().unwrap_or_default()))
        .0
}

/// The kernel that runs: the scalar path, or lanes of one instruction set.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Kernel {
    Scalar,
    /// 4 f64 lanes, AVX2 (and FMA available, though never used: no fused operations).
    Avx2x4,
    /// 8 f64 lanes, AVX-512F.
    Avx512x8,
}

impl Kernel {
    /// f64 lanes per core.
    pub fn lanes(self) -> usize {
        match self {
            Kernel::Scalar => 1,
            Kernel::Avx2x4 => 4,
            Kernel::Avx512x8 => 8,
        }
    }

    /// True when this is `k` and the CPU has its instructions.
    pub fn runs_here(self, k: Kernel) -> bool {
        let (avx2, avx512) = cpu_features();
        self == k
            && match k {
                Kernel::Scalar => true,
                Kernel::Avx2x4 => avx2,
                Kernel::Avx512x8 => avx512,
            }
    }

    pub fn label(self) -> &'static str {
        match self {
            Kernel::Scalar => "scalar",
            Kernel::Avx2x4 => "AVX2, 4 lanes",
            Kernel::Avx512x8 => "AVX-512, 8 lanes",
        }
    }

    /// The kernel `mode` asks for on this CPU, and a sentence when the CPU lacks the
    /// instructions and a narrower kernel runs instead (for the caller to say once).
    ///
    /// `auto` takes AVX2: on the machine measured (`spinx bench`), 8 AVX-512 lanes ran slower
    /// than 4 AVX2 lanes (the gathers, cell searches and libm calls are lane by lane, and
    /// many CPUs lower their clock for AVX-512). `avx512` asks for it explicitly.
    pub fn detect(mode: Simd) -> (Kernel, Option<String>) {
        let (avx2, avx512) = cpu_features();
        let none = |what: &str| {
            Some(format!(
                "SIMD: this CPU has no {what}; the scalar kernel runs (--simd off says so \
                 without this line)"
            ))
        };
        match mode {
            Simd::Off => (Kernel::Scalar, None),
            Simd::Auto | Simd::Avx2 if avx2 => (Kernel::Avx2x4, None),
            Simd::Auto | Simd::Avx2 => (Kernel::Scalar, none("AVX2")),
            Simd::Avx512 if avx512 => (Kernel::Avx512x8, None),
            Simd::Avx512 if avx2 => (
                Kernel::Avx2x4,
                Some("SIMD: this CPU has no AVX-512F; the AVX2 kernel runs".to_owned()),
            ),
            Simd::Avx512 => (Kernel::Scalar, none("AVX2 or AVX-512F")),
        }
    }
}

/// (AVX2 with FMA, AVX-512F) on this CPU.
fn cpu_features() -> (bool, bool) {
    #[cfg(target_arch = "x86_64")]
    {
        let avx2 = std::arch::is_x86_feature_detected!("avx2")
            && std::arch::is_x86_feature_detected!("fma");
        (avx2, avx2 && std::arch::is_x86_feature_detected!("avx512f"))
    }
    #[cfg(not(target_arch = "x86_64"))]
    {
        (false, false)
    }
}

/// A run the kernel is given: an id the caller knows it by, its model and its spec.
pub struct Job {
    pub id: usize,
    pub model: AeroModel,
    pub spec: RunSpec,
}

/// Runs a job that the lanes do not take on the scalar path: a run with a control schedule
/// builds the models of its later controls from `db` (`sim::recovery`).
fn scalar(db: &Database, job: &Job) -> Result<RunResult> {
    simulate_run(db, &job.model, &job.spec, 0)
}

/// One run on the scalar path, `model` its aerodynamic model ([`RunSpec::aero_model`]): with its
/// schedule where it has one.
pub fn simulate_run(
    db: &Database,
    model: &AeroModel,
    spec: &RunSpec,
    history_every: usize,
) -> Result<RunResult> {
    if spec.schedule.is_empty() {
        return Ok(simulate(model, spec, history_every));
    }
    match spec.initial.state() {
        Some(s0) => crate::sim::scheduled::simulate_scheduled(db, spec, s0, history_every),
        None => Ok(simulate(model, spec, history_every)),
    }
}

/// The scalar path over the jobs, one after another.
fn scalar_worker(
    db: &Database,
    next: &mut dyn FnMut() -> Option<Result<Job>>,
    done: &mut dyn FnMut(&Job, RunResult) -> Result<()>,
) -> Result<()> {
    while let Some(job) = next() {
        let job = job?;
        let r = scalar(db, &job)?;
        done(&job, r)?;
    }
    Ok(())
}

/// Runs every job from `jobs` on `threads` workers with `kernel`, each result handed to
/// `done` with its job as its run ends. The first error (from a job or from `done`) stops the workers.
pub fn run_jobs<I>(
    kernel: Kernel,
    threads: usize,
    db: &Database,
    jobs: I,
    done: &(dyn Fn(&Job, RunResult) -> Result<()> + Sync),
) -> Result<()>
where
    I: Iterator<Item = Result<Job>> + Send,
{
    let jobs = Mutex::new(jobs);
    let failed = std::sync::atomic::AtomicBool::new(false);
    let work = || -> Result<()> {
        let mut next = || {
            if failed.load(std::sync::atomic::Ordering::Relaxed) {
                return None;
            }
            jobs.lock().expect("no worker panics holding it").next()
        };
        let mut done = |j: &Job, r| done(j, r);
        let r = match kernel {
            Kernel::Scalar => scalar_worker(db, &mut next, &mut done),
            Kernel::Avx2x4 => block::worker::<4>(kernel, db, &mut next, &mut done),
            Kernel::Avx512x8 => block::worker::<8>(kernel, db, &mut next, &mut done),
        };
        if r.is_err() {
            failed.store(true, std::sync::atomic::Ordering::Relaxed);
        }
        r
    };
    // On rayon's pool: RAYON_NUM_THREADS holds, and a caller already on the pool does not
    // oversubscribe the cores.
    use rayon::prelude::*;
    (0..threads.max(1))
        .into_par_iter()
        .map(|_| work())
        .collect::<Result<Vec<()>>>()?;
    Ok(())
}

/// Simulates every run on the CPU, in parallel: the ensemble kernel of this process
/// ([`kernel`]) when no history is asked for, else the scalar path.
pub fn simulate_ensemble(
    db: &Database,
    specs: &[RunSpec],
    history_every: usize,
) -> Result<Vec<RunResult>> {
    let kernel = kernel();
    if history_every > 0 || kernel == Kernel::Scalar {
        use rayon::prelude::*;
        return specs
            .par_iter()
            .map(|s| {
                let model = s.aero_model(db)?;
                simulate_run(db, &model, s, history_every)
            })
            .collect();
    }
    simulate_ensemble_with(kernel, db, specs)
}

/// [`simulate_ensemble`] with `kernel`, on all threads, without histories.
pub fn simulate_ensemble_with(
    kernel: Kernel,
    db: &Database,
    specs: &[RunSpec],
) -> Result<Vec<RunResult>> {
    let results = std::sync::Mutex::new(vec![None; specs.len()]);
    let jobs = specs.iter().enumerate().map(|(id, s)| {
        Ok(Job {
            id,
            model: s.aero_model(db)?,
            spec: s.clone(),
        })
    });
    run_jobs(kernel, rayon::current_num_threads(), db, jobs, &|job, r| {
        results.lock().expect("no thread panics holding it")[job.id] = Some(r);
        Ok(())
    })?;
    Ok(results
        .into_inner()
        .expect("no thread panics holding it")
        .into_iter()
        .map(|r| r.expect("every run reported"))
        .collect())
}

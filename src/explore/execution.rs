//! Which backend simulates: the GPU kernels or the CPU reference. Both take the same runs and
//! give the same `RunResult`s; results of one call never mix the two.

use std::fmt;
use std::str::FromStr;

use crate::error::{Error, Result};
use crate::gpu::{self, GpuContext};
use crate::model::database::Database;
use crate::sim::ensemble::simulate_ensemble;
use crate::sim::run::{RunResult, RunSpec};

/// What the user asked for (`--backend`, else `$SPINX_BACKEND`, else auto).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum BackendChoice {
    /// A hardware GPU if there is one, else the CPU (a software adapter only when asked for).
    #[default]
    Auto,
    Gpu,
    Cpu,
}

impl FromStr for BackendChoice {
    type Err = String;
    fn from_str(s: &str) -> std::result::Result<Self, Self::Err> {
        match s.to_ascii_lowercase().as_str() {
            "auto" => Ok(BackendChoice::Auto),
            "gpu" => Ok(BackendChoice::Gpu),
            "cpu" => Ok(BackendChoice::Cpu),
            _ => Err(format!("unknown backend `{s}` (expected auto, gpu or cpu)")),
        }
    }
}

impl BackendChoice {
    /// `explicit` if given, else `$SPINX_BACKEND`, else auto.
    pub fn resolve_request(explicit: Option<BackendChoice>) -> Result<BackendChoice> {
        if let Some(c) = explicit {
            return Ok(c);
        }
        match std::env::var("SPINX_BACKEND") {
            Ok(v) if !v.is_empty() => v
                .parse()
                .map_err(|e| Error::Invalid(format!("SPINX_BACKEND: {e}"))),
            _ => Ok(BackendChoice::Auto),
        }
    }
}

/// The backend chosen, and why, in one line.
pub enum Backend {
    Cpu,
    Gpu(&'static GpuContext),
}

impl fmt::Debug for Backend {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Backend::Cpu => write!(f, "Cpu"),
            Backend::Gpu(c) => write!(f, "Gpu({})", c.adapter.name),
        }
    }
}

impl Backend {
    /// `cpu` or `gpu`, as `sweep.json` records it.
    pub fn name(&self) -> &'static str {
        match self {
            Backend::Cpu => "cpu",
            Backend::Gpu(_) => "gpu",
        }
    }

    /// The GPU adapter's name (None on the CPU).
    pub fn adapter(&self) -> Option<String> {
        match self {
            Backend::Cpu => None,
            Backend::Gpu(c) => Some(c.adapter.name.clone()),
        }
    }

    /// The arithmetic the runs are integrated in: `f64` on the CPU reference path, `f32` on
    /// the GPU.
    pub fn precision(&self) -> &'static str {
        match self {
            Backend::Cpu => "f64",
            Backend::Gpu(_) => "f32",
        }
    }
}

/// The CPU path's threads and kernel, as the backend line says them: "2 threads, AVX2, 4
/// lanes".
fn cpu_threads() -> String {
    format!(
        "{} threads, {}",
        rayon::current_num_threads(),
        crate::sim::ensemble::kernel().label()
    )
}

/// Chooses the backend; the string is the one-line explanation to show the user.
pub fn select(choice: BackendChoice) -> Result<(Backend, String)> {
    let threads = cpu_threads();
    match choice {
        BackendChoice::Cpu => Ok((
            Backend::Cpu,
            format!("backend: cpu ({threads}), as requested"),
        )),
        BackendChoice::Gpu => match gpu::context() {
            Ok(c) => Ok((
                Backend::Gpu(c),
                format!("backend: gpu on {}, as requested", c.adapter.describe()),
            )),
            Err(e) => Err(Error::Invalid(format!("--backend gpu: {e}"))),
        },
        BackendChoice::Auto => match gpu::context() {
            Ok(c) if c.adapter.is_hardware() => Ok((
                Backend::Gpu(c),
                format!("backend: gpu on {}", c.adapter.describe()),
            )),
            // A software adapter (Mesa's lavapipe) runs at about 0.2x the CPU path: only
            // when asked for.
            Ok(c) => Ok((
                Backend::Cpu,
                format!(
                    "backend: cpu ({threads}): no hardware GPU, and the software \
                     adapter {} is slower than the CPU path (--backend gpu uses it anyway)",
                    c.adapter.name
                ),
            )),
            Err(e) => Ok((Backend::Cpu, format!("backend: cpu ({threads}): {e}"))),
        },
    }
}

/// Why a run takes the CPU path only, if it does: a control schedule of more than
/// `MAX_GPU_ENTRIES` entries. Settled runs, schedules (an `after_turns` input found by a first
/// pass on the device), and `equilibrium` and `periodic` starts (solved on the CPU as the run
/// is planned, their state uploaded), run on either.
fn cpu_only(s: &RunSpec) -> Option<String> {
    crate::gpu::pack_runs::gpu_schedule_refusal(s)
        .map(|why| format!("[[controls.schedule]] with {why}"))
}

/// Where a kind of study runs on `backend` choice `choice` with the adapter `hardware` (or no
/// adapter): `spinx devices` prints one line per kind.
pub fn where_studies_run(
    choice: BackendChoice,
    hardware: Option<bool>,
) -> Vec<(&'static str, String)> {
    let gpu = match (choice, hardware) {
        (BackendChoice::Cpu, _) | (_, None) => false,
        (BackendChoice::Gpu, Some(_)) => true,
        (BackendChoice::Auto, Some(hw)) => hw,
    };
    let on = |yes: bool| if yes { "gpu (f32)" } else { "cpu (f64)" };
    vec![
        ("fixed-duration grids and Monte Carlo", on(gpu).to_owned()),
        (
            "stop = \"settled\" (the uncertainty Monte Carlo)",
            on(gpu).to_owned(),
        ),
        (
            "equilibrium and periodic starts (solved on the CPU first)",
            on(gpu).to_owned(),
        ),
        (
            "refined maps ([sweep.refine], each level a stream)",
            on(gpu).to_owned(),
        ),
        (
            "control schedules (recovery studies)",
            format!(
                "{}{}",
                on(gpu),
                if gpu {
                    "; more than 4 entries on the cpu (f64)"
                } else {
                    ""
                }
            ),
        ),
    ]
}

/// As [`select`], for these runs: runs with a schedule the kernel does not take run on the
/// CPU path only, so `auto` takes the CPU for them and `gpu` is refused.
pub fn select_for(choice: BackendChoice, specs: &[RunSpec]) -> Result<(Backend, String)> {
    let Some((spec, why)) = specs.iter().find_map(|s| cpu_only(s).map(|w| (s, w))) else {
        return select(choice);
    };
    let threads = cpu_threads();
    match choice {
        BackendChoice::Gpu => Err(Error::Invalid(format!(
            "--backend gpu: {} has {why}, which runs on the CPU path only: use --backend cpu",
            spec.name,
        ))),
        _ => Ok((
            Backend::Cpu,
            format!("backend: cpu ({threads}): {why} runs on the CPU path"),
        )),
    }
}

/// Simulates `specs` on `backend`. A GPU failure (shader compile, lost device, a database the
/// kernel cannot take) reruns everything on the CPU, after `notice` reports why.
pub fn simulate(
    backend: &Backend,
    db: &Database,
    specs: &[RunSpec],
    steps_per_dispatch: u32,
    notice: &mut dyn FnMut(&str),
) -> Result<Vec<RunResult>> {
    Simulator::new(backend, db).simulate(specs, steps_per_dispatch, notice)
}

/// A backend bound to one database for many calls (a sweep's batches): the tables go to the
/// device once, not once per batch.
pub struct Simulator<'a> {
    backend: &'a Backend,
    db: &'a Database,
    tables: Option<std::result::Result<crate::gpu::GpuTables, crate::gpu::GpuError>>,
    /// Lanes in flight on the GPU (`--gpu-lanes`).
    lanes: usize,
    /// What the GPU calls cost so far.
    pub stats: crate::gpu::StreamStats,
}

impl<'a> Simulator<'a> {
    pub fn new(backend: &'a Backend, db: &'a Database) -> Self {
        Simulator {
            backend,
            db,
            tables: None,
            lanes: crate::gpu::DEFAULT_LANES,
            stats: Default::default(),
        }
    }

    /// With at most `lanes` runs in flight on the GPU.
    pub fn with_lanes(mut self, lanes: usize) -> Self {
        self.lanes = lanes.max(1);
        self
    }

    /// As [`Simulator::simulate`], but a GPU failure is an error instead of a rerun on the
    /// CPU (a sweep whose earlier batches are f32 must not go on in f64).
    pub fn simulate_without_fallback(
        &mut self,
        specs: &[RunSpec],
        steps_per_dispatch: u32,
    ) -> Result<Vec<RunResult>> {
        self.simulate_watched(specs, steps_per_dispatch, &mut |_| {})
    }

    /// As [`Simulator::simulate_without_fallback`], telling `finished` how many more runs have
    /// ended as they end (on the GPU, every few dispatches; on the CPU, once at the end).
    pub fn simulate_watched(
        &mut self,
        specs: &[RunSpec],
        steps_per_dispatch: u32,
        finished: &mut dyn FnMut(usize),
    ) -> Result<Vec<RunResult>> {
        let db = self.db;
        match self.backend {
            Backend::Cpu => {
                let r = simulate_ensemble(db, specs, 0)?;
                finished(specs.len());
                Ok(r)
            }
            Backend::Gpu(ctx) => {
                let tables = self.tables.get_or_insert_with(|| ctx.upload(db));
                let tables = tables.as_ref().map_err(|e| Error::Gpu(e.clone()))?;
                // A run whose start was not solved for never reaches the device: it ends as
                // the CPU path ends it (mode no_start, saying so).
                let (started, idx): (Vec<RunSpec>, Vec<usize>) = specs
                    .iter()
                    .enumerate()
                    .filter(|(_, s)| s.initial.state().is_some())
                    .map(|(i, s)| (s.clone(), i))
                    .unzip();
                finished(specs.len() - started.len());
                let (ran, stats) = ctx
                    .simulate_watched(tables, &started, steps_per_dispatch, self.lanes, finished)
                    .map_err(Error::Gpu)?;
                self.stats.add(&stats);
                let mut out: Vec<Option<RunResult>> = vec![None; specs.len()];
                for (i, r) in idx.into_iter().zip(ran) {
                    out[i] = Some(r);
                }
                Ok(out
                    .into_iter()
                    .map(|r| r.unwrap_or_else(RunResult::not_started))
                    .collect())
            }
        }
    }

    /// As [`simulate`], reusing the uploaded tables: on a GPU failure, `notice` hears why and
    /// the CPU runs them all.
    pub fn simulate(
        &mut self,
        specs: &[RunSpec],
        steps_per_dispatch: u32,
        notice: &mut dyn FnMut(&str),
    ) -> Result<Vec<RunResult>> {
        match self.simulate_without_fallback(specs, steps_per_dispatch) {
            Err(Error::Gpu(e)) => {
                notice(&format!(
                    "{e}; running all {} runs on the CPU instead",
                    specs.len()
                ));
                simulate_ensemble(self.db, specs, 0)
            }
            other => other,
        }
    }
}

//! Many runs: scenarios and sweeps expanded into runs, executed on a backend (the GPU kernels
//! or the CPU reference), written as results with their summaries, and regenerated as the
//! committed `results/`.
//!
//! ```text
//! scenario (TOML) -> plan (cases x grid x Monte Carlo) -> sweep (batches, or refine: level
//! by level) -> stream (runs in flight on a backend: execution) -> results (CSV rows, batch
//! files, shards, summary) -> reproduce (results/)
//! ```
//!
//! `axes` lists what a sweep axis may set; `bench` measures the backends; `runs` is what
//! `spinx run` and `spinx synth` do with scenario files.

pub mod agreement;
pub mod axes;
pub mod bench;
pub mod boundaries;
pub mod equilibria;
pub mod execution;
pub mod periodic;
pub mod plan;
pub mod refine;
pub mod reproduce;
pub mod results;
pub mod runs;
pub mod scenario;
pub mod stream;
pub mod sweep;

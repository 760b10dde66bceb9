//! `spinx bench`: RK4 steps per second with the full model, one trajectory on one core and an
//! ensemble over all cores, measured in the same run.

use std::fmt;
use std::time::Instant;

use rayon::prelude::*;

use crate::error::Result;
use crate::model::aero::{AeroModel, AeroOptions, Controls};
use crate::model::airframe::Preset;
use crate::model::blending::Method;
use crate::model::database::Database;
use crate::sim::initial::InitialCondition;
use crate::sim::run::{RunSpec, simulate};

/// The benchmark's figures.
#[derive(Debug, Clone)]
pub struct BenchReport {
    pub method: Method,
    pub seconds: f64,
    pub steps_per_trajectory: usize,
    /// One trajectory, one core: best of several repeats.
    pub single_steps_per_s: f64,
    /// Ensemble over all cores.
    pub ensemble: usize,
    pub threads: usize,
    pub ensemble_steps_per_s: f64,
    /// Model evaluations per second on one core (four per RK4 step).
    pub evals_per_s: f64,
    /// Building the model of one configuration (folding its control tables), s.
    pub build_s: f64,
}

impl fmt::Display for BenchReport {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let us = 1e6 / self.single_steps_per_s;
        writeln!(
            f,
            "model: {} blending, all tables; RK4 dt = 1/150 s; {} s trajectories ({} steps)",
            self.method.label(),
            self.seconds,
            self.steps_per_trajectory
        )?;
        writeln!(
            f,
            "one trajectory, one core : {:>12.0} RK4 steps/s  ({us:.3} us/step, {:.2} ms per 60 s trajectory)",
            self.single_steps_per_s,
            us * 9000.0 / 1000.0
        )?;
        writeln!(
            f,
            "model evaluation         : {:>12.0} evals/s     ({:.1} ns/eval)",
            self.evals_per_s,
            1e9 / self.evals_per_s
        )?;
        writeln!(
            f,
            "ensemble of {:<5} on {:>2} threads: {:>12.0} RK4 steps/s  ({:.0} steps/s per core, {:.2}x one core)",
            self.ensemble,
            self.threads,
            self.ensemble_steps_per_s,
            self.ensemble_steps_per_s / self.threads as f64,
            self.ensemble_steps_per_s / self.single_steps_per_s
        )?;
        writeln!(
            f,
            "model build (fold)       : {:>12.1} us per configuration",
            self.build_s * 1e6
        )?;
        write!(
            f,
            "reference: JSBSim 1.3.3, same airplane, DIR, AB4: ~7.4 us of one core per step; \
             this is {:.1}x that per simulated second",
            7.4 / us
        )
    }
}

fn spec(seconds: f64, method: Method, alpha0: f64) -> RunSpec {
    let mut s = RunSpec::new(
        "bench",
        Preset::M2s2.airframe(),
        Controls {
            rudder: 30.0,
            aileron_left: 0.0,
            aileron_right: 0.0,
            elevator: 0.0,
        },
        AeroOptions {
            method,
            ..AeroOptions::default()
        },
        InitialCondition::Launch {
            alpha_deg: alpha0,
            beta_deg: 0.0,
            v_fps: 60.0,
            spin_rate_deg_s: -250.0,
            heading_deg: 0.0,
        },
    );
    s.duration_s = seconds;
    s.window_s = seconds / 2.0;
    s
}

pub fn run(db: &Database, method: Method, seconds: f64, ensemble: usize) -> Result<BenchReport> {
    let base = spec(seconds, method, 50.0);
    let t0 = Instant::now();
    let builds = 20;
    for _ in 0..builds {
        std::hint::black_box(AeroModel::new(
            db,
            base.aero,
            base.controls,
            &base.airframe,
        )?);
    }
    let build_s = t0.elapsed().as_secs_f64() / builds as f64;
    let model = AeroModel::new(db, base.aero, base.controls, &base.airframe)?;
    let steps = base.steps();
    // Warm up, then best of ten (the machine is shared: the minimum is the least disturbed).
    simulate(&model, &base, 0);
    let mut best = f64::INFINITY;
    for _ in 0..10 {
        let t0 = Instant::now();
        let r = simulate(&model, &base, 0);
        std::hint::black_box(&r);
        best = best.min(t0.elapsed().as_secs_f64() / r.steps.max(1) as f64);
    }

    // Model evaluation alone, over states from the trajectory.
    let states: Vec<_> = simulate(&model, &base, 10)
        .history
        .iter()
        .map(|h| {
            crate::model::aero::AeroState::from_degrees(
                h.alpha_deg,
                h.beta_deg,
                h.p_deg_s,
                h.q_deg_s,
                h.r_deg_s,
                h.airspeed_fps,
            )
        })
        .collect();
    let reps = (200_000 / states.len().max(1)).max(1);
    let t0 = Instant::now();
    let mut sink = 0.0;
    for _ in 0..reps {
        for s in &states {
            sink += model.eval(std::hint::black_box(s)).coeffs[4];
        }
    }
    std::hint::black_box(sink);
    let evals_per_s = (reps * states.len()) as f64 / t0.elapsed().as_secs_f64();

    // Ensemble: different launch angles of attack, all cores.
    let specs: Vec<RunSpec> = (0..ensemble)
        .map(|i| {
            spec(
                seconds,
                method,
                40.0 + 20.0 * i as f64 / ensemble.max(1) as f64,
            )
        })
        .collect();
    let t0 = Instant::now();
    let total: usize = specs.par_iter().map(|s| simulate(&model, s, 0).steps).sum();
    let ensemble_steps_per_s = total as f64 / t0.elapsed().as_secs_f64();
    Ok(BenchReport {
        method,
        seconds,
        steps_per_trajectory: steps,
        single_steps_per_s: 1.0 / best,
        ensemble,
        threads: rayon::current_num_threads(),
        ensemble_steps_per_s,
        evals_per_s,
        build_s,
    })
}

/// `spinx bench --gpu`: RK4 steps per second on the GPU and on the CPU (all cores) for
/// ensembles of each size, measured in the same run, and their ratio.
pub fn gpu_table(db: &Database, method: Method, seconds: f64, sizes: &[usize]) -> Result<String> {
    use std::fmt::Write as _;
    let ctx = crate::gpu::context()?;
    let t0 = Instant::now();
    let tables = ctx.upload(db)?;
    let upload_s = t0.elapsed().as_secs_f64();
    let spd = crate::gpu::DEFAULT_STEPS_PER_DISPATCH;
    // Warm up: the first dispatch compiles the kernel (and Mesa caches it on disk).
    let t0 = Instant::now();
    ctx.simulate(&tables, &[spec(0.1, method, 50.0)], spd)?;
    let warm_s = t0.elapsed().as_secs_f64();
    let mut out = String::new();
    let _ = writeln!(out, "GPU: {}", ctx.adapter.describe());
    let _ = writeln!(
        out,
        "CPU: {} threads; model {}; {seconds} s trajectories at 1/150 s; workgroup size {}; \
         {spd} steps per dispatch",
        rayon::current_num_threads(),
        method.label(),
        crate::gpu::workgroup_size()
    );
    let _ = writeln!(
        out,
        "(table upload {:.1} ms; first dispatch incl. kernel compile {:.2} s, not counted)",
        upload_s * 1e3,
        warm_s
    );
    let _ = writeln!(
        out,
        "{:>8} {:>16} {:>16} {:>10}",
        "runs", "GPU steps/s", "CPU steps/s", "GPU/CPU"
    );
    for &n in sizes {
        let specs: Vec<RunSpec> = (0..n)
            .map(|i| spec(seconds, method, 40.0 + 20.0 * i as f64 / n.max(1) as f64))
            .collect();
        let steps: usize = specs.iter().map(RunSpec::steps).sum();
        let t0 = Instant::now();
        ctx.simulate(&tables, &specs, spd)?;
        let gpu = steps as f64 / t0.elapsed().as_secs_f64();
        let t0 = Instant::now();
        crate::sim::run::simulate_ensemble(db, &specs, 0)?;
        let cpu = steps as f64 / t0.elapsed().as_secs_f64();
        let _ = writeln!(out, "{n:>8} {gpu:>16.0} {cpu:>16.0} {:>10.2}", gpu / cpu);
    }
    Ok(out.trim_end().to_owned())
}

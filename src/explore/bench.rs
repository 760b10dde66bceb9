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
use crate::sim::ensemble::{Job, Kernel, StageTimes, run_jobs};
use crate::sim::initial::InitialCondition;
use crate::sim::roofline::{FlopCount, peak_flops, triad_bandwidth};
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
    /// The CPU kernels over one ensemble, one thread and all threads.
    pub kernels: Vec<KernelLine>,
    /// The kernel `--simd auto` takes here.
    pub auto: Kernel,
    /// Where the auto kernel's time goes (none when it is the scalar path).
    pub profile: Option<StageTimes>,
    /// This core's multiply-add peak with the auto kernel's lanes, flop/s, and one thread's
    /// memory bandwidth from a cache-sized (1 MiB) and a memory-sized (256 MiB) triad, B/s.
    pub peak_flops: f64,
    pub cache_bandwidth: f64,
    pub memory_bandwidth: f64,
}

/// One kernel's figures over the benchmark's ensemble.
#[derive(Debug, Clone)]
pub struct KernelLine {
    pub kernel: Kernel,
    pub runs: usize,
    pub one_thread_steps_per_s: f64,
    pub all_threads_steps_per_s: f64,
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
        writeln!(
            f,
            "reference: JSBSim 1.3.3, same airplane, DIR, AB4: ~7.4 us of one core per step; \
             this is {:.1}x that per simulated second",
            7.4 / us
        )?;
        self.fmt_kernels(f)
    }
}

impl BenchReport {
    fn line(&self, k: Kernel) -> Option<&KernelLine> {
        self.kernels.iter().find(|l| l.kernel == k)
    }

    /// The kernels, their ratio, the profile and the roofline.
    fn fmt_kernels(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let Some(first) = self.kernels.first() else {
            return Ok(());
        };
        writeln!(
            f,
            "\nCPU kernels, ensemble of {} (steps/s per core; all {} threads in brackets):",
            first.runs, self.threads
        )?;
        for l in &self.kernels {
            writeln!(
                f,
                "  {:<17}: {:>12.0} steps/s one thread  ({:.3} us/step)   [{:>12.0} steps/s, {:.0} per core]",
                l.kernel.label(),
                l.one_thread_steps_per_s,
                1e6 / l.one_thread_steps_per_s,
                l.all_threads_steps_per_s,
                l.all_threads_steps_per_s / self.threads as f64
            )?;
        }
        let (Some(scalar), Some(auto)) = (self.line(Kernel::Scalar), self.line(self.auto)) else {
            return Ok(());
        };
        writeln!(
            f,
            "simd/scalar {:.2}x one thread, {:.2}x all threads (auto = {}); {:.1}x JSBSim per \
             simulated second per core",
            auto.one_thread_steps_per_s / scalar.one_thread_steps_per_s,
            auto.all_threads_steps_per_s / scalar.all_threads_steps_per_s,
            self.auto.label(),
            7.4 * auto.one_thread_steps_per_s / 1e6
        )?;
        let flops = FlopCount::HYKAL;
        let per_step = flops.per_step() as f64;
        if let Some(p) = &self.profile {
            let interp = (p.model_ns - p.lookups_ns - p.blending_ns).max(0.0);
            let dynamics = (p.derivative_ns - p.model_ns - p.aero_state_ns).max(0.0);
            let step_ns = 1e9 / auto.one_thread_steps_per_s;
            let rest = (step_ns - 4.0 * p.derivative_ns).max(0.0);
            let share = |ns: f64| 100.0 * ns / step_ns;
            writeln!(
                f,
                "profile of one RK4 step, {} ({step_ns:.0} ns per lane; each stage timed alone, \
                 x4 evaluations):",
                self.auto.label()
            )?;
            for (what, ns) in [
                ("aero state + libm", 4.0 * p.aero_state_ns),
                ("cell searches", 4.0 * p.lookups_ns),
                ("blending", 4.0 * p.blending_ns),
                ("interpolation etc.", 4.0 * interp),
                ("dynamics", 4.0 * dynamics),
                ("RK4, bookkeeping", rest),
            ] {
                writeln!(f, "  {what:<19}: {ns:>7.1} ns  {:>5.1}%", share(ns))?;
            }
        }
        let achieved = per_step * auto.one_thread_steps_per_s;
        let bytes = 4.0 * flops.table_bytes_per_derivative() as f64;
        writeln!(
            f,
            "flops: {} per RK4 step (4 x {} per derivative + {} RK4; plus {} libm calls), \
             counted from the code",
            flops.per_step(),
            flops.per_derivative(),
            flops.rk4,
            4 * flops.libm_per_eval
        )?;
        write!(
            f,
            "roofline, one core: {:.2} Gflop/s achieved = {:.1}% of the measured {:.1} Gflop/s \
             multiply-add peak ({} lanes, unfused; FMA would double it). Table reads {:.0} B per \
             step: {:.2} flop/B, from cache ({:.0} GB/s measured) not memory ({:.1} GB/s): the \
             bound at that intensity is {:.1} Gflop/s, so neither arithmetic nor bandwidth \
             bounds it; the lane-by-lane gathers, cell searches and libm calls do",
            achieved / 1e9,
            100.0 * achieved / self.peak_flops,
            self.peak_flops / 1e9,
            self.auto.lanes(),
            bytes,
            per_step / bytes,
            self.cache_bandwidth / 1e9,
            self.memory_bandwidth / 1e9,
            (per_step / bytes * self.cache_bandwidth / 1e9).min(self.peak_flops / 1e9)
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
    // The CPU kernels over one ensemble: at least four blocks of the widest lanes per thread.
    let threads = rayon::current_num_threads();
    let runs = ensemble.max(32 * threads);
    let specs: Vec<RunSpec> = (0..runs)
        .map(|i| spec(seconds, method, 40.0 + 20.0 * i as f64 / runs as f64))
        .collect();
    let (auto, _) = Kernel::detect(crate::sim::ensemble::Simd::Auto);
    let mut kernel_list = vec![Kernel::Scalar];
    for k in [Kernel::Avx2x4, Kernel::Avx512x8] {
        if Kernel::detect(match k {
            Kernel::Avx512x8 => crate::sim::ensemble::Simd::Avx512,
            _ => crate::sim::ensemble::Simd::Avx2,
        })
        .0 == k
        {
            kernel_list.push(k);
        }
    }
    let mut kernels = Vec::new();
    for kernel in kernel_list {
        let rate = |threads: usize| -> Result<f64> {
            let jobs: Vec<Job> = specs
                .iter()
                .enumerate()
                .map(|(id, s)| Job {
                    id,
                    model: model.clone(),
                    spec: s.clone(),
                })
                .collect();
            let steps = std::sync::atomic::AtomicUsize::new(0);
            let t0 = Instant::now();
            run_jobs(kernel, threads, db, jobs.into_iter().map(Ok), &|_, r| {
                steps.fetch_add(r.steps, std::sync::atomic::Ordering::Relaxed);
                Ok(())
            })?;
            Ok(steps.into_inner() as f64 / t0.elapsed().as_secs_f64())
        };
        kernels.push(KernelLine {
            kernel,
            runs,
            one_thread_steps_per_s: rate(1)?,
            all_threads_steps_per_s: rate(threads)?,
        });
    }
    let trajectory_states: Vec<_> = simulate(&model, &base, 10)
        .history
        .iter()
        .map(|h| {
            let mut s = crate::sim::initial::InitialCondition::Launch {
                alpha_deg: h.alpha_deg,
                beta_deg: h.beta_deg,
                v_fps: h.airspeed_fps,
                spin_rate_deg_s: 0.0,
                heading_deg: 0.0,
            }
            .state()
            .expect("a launch has a state");
            s.omega = [
                h.p_deg_s.to_radians(),
                h.q_deg_s.to_radians(),
                h.r_deg_s.to_radians(),
            ];
            s
        })
        .collect();
    let profile = (auto != Kernel::Scalar).then(|| {
        crate::sim::ensemble::profile(
            auto,
            std::slice::from_ref(&model),
            &base,
            &trajectory_states,
        )
    });
    Ok(BenchReport {
        method,
        seconds,
        steps_per_trajectory: steps,
        single_steps_per_s: 1.0 / best,
        ensemble,
        threads,
        ensemble_steps_per_s,
        evals_per_s,
        build_s,
        kernels,
        auto,
        profile,
        peak_flops: peak_flops(auto),
        cache_bandwidth: triad_bandwidth(1 << 20),
        memory_bandwidth: triad_bandwidth(256 << 20),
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
        crate::sim::ensemble::simulate_ensemble(db, &specs, 0)?;
        let cpu = steps as f64 / t0.elapsed().as_secs_f64();
        let _ = writeln!(out, "{n:>8} {gpu:>16.0} {cpu:>16.0} {:>10.2}", gpu / cpu);
    }
    Ok(out.trim_end().to_owned())
}

/// One backend's figures over a sweep (`spinx bench --sweep`).
#[derive(Debug, Clone)]
pub struct SweepBenchLine {
    pub backend: String,
    pub runs: usize,
    pub wall_s: f64,
    /// RK4 steps the runs took (settled and divergent runs end early).
    pub steps: u64,
    /// Useful lane-steps over stepped lane-steps (the CPU lanes', or the GPU's over its busy
    /// dispatches); 1 for the scalar CPU path, which has no lanes.
    pub occupancy: f64,
    /// GPU only: dispatches, bytes written and read back.
    pub gpu: Option<crate::gpu::StreamStats>,
    /// mode of each run, by index.
    modes: std::collections::BTreeMap<String, String>,
}

/// `spinx bench --sweep SCENARIO`: the sweep (its first `runs` runs, if given) on the CPU
/// path and, where an adapter opens, on the GPU, in the same process: steps per second, lane
/// occupancy, dispatches and bytes per 1000 runs, and how often the two label a run alike.
pub fn sweep_table(
    scenario: &std::path::Path,
    runs: Option<usize>,
    gpu_lanes: Option<usize>,
) -> Result<String> {
    use crate::explore::execution::BackendChoice;
    use std::fmt::Write as _;
    let tmp = tempfile::tempdir().map_err(|e| crate::error::Error::io(std::env::temp_dir(), e))?;
    let mut lines = Vec::new();
    let mut notes = Vec::new();
    for choice in [BackendChoice::Cpu, BackendChoice::Gpu] {
        if choice == BackendChoice::Gpu
            && let Err(e) = crate::gpu::context()
        {
            notes.push(format!("no GPU line: {e}"));
            continue;
        }
        let mut req = crate::explore::sweep::SweepRequest::new(
            crate::explore::scenario::ScenarioSource::File(scenario.to_owned()),
        );
        req.backend = Some(choice);
        req.gpu_lanes = gpu_lanes;
        req.out = Some(tmp.path().join(format!("{choice:?}")));
        if let Some(n) = runs {
            // The first n runs: one batch of n, its shard.
            req.batch = Some(n.max(1));
            let batches = crate::explore::sweep::prepare_sweep(&req)?.shards();
            req.shard = Some(crate::explore::results::Shard {
                k: 1,
                n: batches.max(1),
            });
        }
        let prepared = crate::explore::sweep::prepare_sweep(&req)?;
        let stats = std::sync::Mutex::new(crate::gpu::StreamStats::default());
        let before = crate::sim::ensemble::lane_steps();
        let t0 = Instant::now();
        prepared.run_counted(&mut |m| notes.push(m.to_owned()), Some(&stats))?;
        let wall_s = t0.elapsed().as_secs_f64();
        let after = crate::sim::ensemble::lane_steps();
        let gpu = stats.into_inner().expect("no thread panics holding it");
        let (modes, steps) = read_modes(&prepared.out.join("results.csv"), prepared.dt_s())?;
        let occupancy = match choice {
            BackendChoice::Gpu => gpu.occupancy(),
            _ if after.0 > before.0 => (after.1 - before.1) as f64 / (after.0 - before.0) as f64,
            _ => 1.0,
        };
        lines.push(SweepBenchLine {
            backend: prepared.backend_line.clone(),
            runs: modes.len(),
            wall_s,
            steps,
            occupancy,
            gpu: (choice == BackendChoice::Gpu).then_some(gpu),
            modes,
        });
    }
    let mut out = String::new();
    let _ = writeln!(out, "sweep {}", scenario.display());
    // Lanes in flight: the GPU's, or the CPU's threads x lanes per thread.
    let _ = writeln!(
        out,
        "{:<5} {:>6} {:>8} {:>11} {:>9} {:>10} {:>7} {:>13} {:>8} {:>10}",
        "",
        "runs",
        "wall s",
        "steps/s",
        "occupancy",
        "groups occ",
        "lanes",
        "dispatches/1k",
        "MB up/1k",
        "MB down/1k"
    );
    for (l, name) in lines.iter().zip(["cpu", "gpu"]) {
        let per_k = |x: f64| 1000.0 * x / l.runs.max(1) as f64;
        let dash = || "-".to_owned();
        let (groups, lanes, disp, up, down) = match &l.gpu {
            Some(g) => (
                format!("{:.3}", g.group_occupancy()),
                g.lanes.to_string(),
                format!("{:.1}", per_k(g.dispatches as f64)),
                format!("{:.3}", per_k(g.bytes_up as f64) / 1e6),
                format!("{:.3}", per_k(g.bytes_down as f64) / 1e6),
            ),
            None => (
                dash(),
                (rayon::current_num_threads() * crate::sim::ensemble::kernel().lanes()).to_string(),
                dash(),
                dash(),
                dash(),
            ),
        };
        let _ = writeln!(
            out,
            "{name:<5} {:>6} {:>8.2} {:>11.0} {:>9.3} {groups:>10} {lanes:>7} {disp:>13} {up:>8} \
             {down:>10}",
            l.runs,
            l.wall_s,
            l.steps as f64 / l.wall_s.max(1e-9),
            l.occupancy,
        );
    }
    for l in &lines {
        let _ = writeln!(out, "  {}", l.backend);
    }
    if let [cpu, gpu] = &lines[..] {
        let same = cpu
            .modes
            .iter()
            .filter(|(k, m)| gpu.modes.get(*k) == Some(*m))
            .count();
        let _ = writeln!(
            out,
            "labels alike on {same} of {} runs; GPU/CPU steps per second {:.2}",
            cpu.runs,
            (gpu.steps as f64 / gpu.wall_s.max(1e-9)) / (cpu.steps as f64 / cpu.wall_s.max(1e-9))
        );
    }
    for n in notes {
        let _ = writeln!(out, "note: {n}");
    }
    Ok(out.trim_end().to_owned())
}

/// The mode of each run of a results file, by index, and the steps the runs took (t_end_s
/// over the sweep's step `dt_s`).
fn read_modes(
    p: &std::path::Path,
    dt_s: f64,
) -> Result<(std::collections::BTreeMap<String, String>, u64)> {
    let err = |e: csv::Error| crate::error::Error::input(p, None, None, e.to_string());
    let mut r = csv::Reader::from_path(p).map_err(err)?;
    let h = r.headers().map_err(err)?.clone();
    let col = |name: &str| {
        h.iter()
            .position(|c| c == name)
            .ok_or_else(|| crate::error::Error::input(p, Some(1), Some(name), "missing column"))
    };
    let (ix, mode, t_end) = (col("index")?, col("mode")?, col("t_end_s")?);
    let mut modes = std::collections::BTreeMap::new();
    let mut steps = 0u64;
    for rec in r.records() {
        let rec = rec.map_err(err)?;
        modes.insert(rec[ix].to_owned(), rec[mode].to_owned());
        steps += (rec[t_end].parse::<f64>().unwrap_or(0.0) / dt_s).round() as u64;
    }
    Ok((modes, steps))
}

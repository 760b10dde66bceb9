//! The studies on the GPU against the CPU in the same test run (issue 23), on whatever adapter
//! is present (CI: Mesa's lavapipe): settled runs end alike (the kernel's settle rule is the
//! twin of `sim/settle.rs`), the run queue refills lanes without changing a run, steady starts
//! and refined maps run on the device. Where there is no adapter the tests say they were
//! skipped; under `CI=true` a missing adapter fails.

mod common;

use common::gpu;
use spinx::explore::plan::plan;
use spinx::explore::scenario::Scenario;
use spinx::gpu;
use spinx::sim::ensemble::simulate_ensemble;
use spinx::sim::recovery::RecoveryOutcome;
use spinx::sim::run::{RunResult, RunSpec};
use spinx::sim::settle::Stop;

/// The runs of a shipped sweep scenario, every k-th of its first `first`.
fn runs_of(scenario: &str, first: usize, k: usize) -> Vec<RunSpec> {
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join(scenario);
    let sc = Scenario::load(&path).unwrap();
    let p = plan(&path, sc.sweep.as_ref().unwrap(), sc.runs.clone()).unwrap();
    (0..p.len().min(first))
        .step_by(k)
        .map(|i| p.run(i).spec)
        .collect()
}

/// The length of one settle block of a CPU run, s: at least block_s, and block_turns of its
/// turns.
fn block_s(spec: &RunSpec, cpu: &RunResult) -> f64 {
    let per_turn = cpu.characteristics.mean_sec_per_turn.unwrap_or(0.0);
    spec.settle
        .block_s
        .max(f64::from(spec.settle.block_turns) * per_turn)
}

/// Settled runs on both backends: the share whose label (mode and direction) agrees and whose
/// end lies within one block, with the rest printed.
fn settled_agreement(specs: &[RunSpec]) -> Option<(usize, usize)> {
    let (ctx, tables) = gpu()?;
    let db = common::gtm()?;
    let cpu = simulate_ensemble(db, specs, 0).unwrap();
    let gpu = ctx.simulate(tables, specs, 150).unwrap();
    let mut alike = 0;
    for ((spec, c), g) in specs.iter().zip(&cpu).zip(&gpu) {
        let (cc, gc) = (&c.characteristics, &g.characteristics);
        let dt_end = (c.steps as f64 - g.steps as f64).abs() * spec.dt_s;
        if cc.mode == gc.mode && cc.direction == gc.direction && dt_end <= block_s(spec, c) {
            alike += 1;
        } else {
            let d = c
                .final_state
                .to_array()
                .iter()
                .zip(g.final_state.to_array())
                .map(|(a, b)| (a - b).abs())
                .fold(0.0, f64::max);
            eprintln!(
                "{}: cpu {} {:?} ends {:.1} s, gpu {} {:?} ends {:.1} s; final states part by up \
                 to {d:.3}",
                spec.name,
                cc.mode.name(),
                cc.direction,
                c.steps as f64 * spec.dt_s,
                gc.mode.name(),
                gc.direction,
                g.steps as f64 * spec.dt_s,
            );
        }
    }
    let ended_early = gpu
        .iter()
        .zip(specs)
        .filter(|(g, s)| g.steps < s.steps())
        .count();
    eprintln!(
        "{alike} of {} settled runs alike on {}; {ended_early} ended before their duration on \
         the GPU",
        specs.len(),
        ctx.adapter.name
    );
    assert!(ended_early > 0, "no run settled early on the GPU");
    Some((alike, specs.len()))
}

#[test]
fn settled_thesis_runs_take_the_cpus_label_and_end_within_a_block() {
    let specs: Vec<RunSpec> = runs_of("scenarios/thesis-runs.toml", usize::MAX, 1)
        .into_iter()
        .map(|s| RunSpec {
            stop: Stop::Settled,
            ..s
        })
        .collect();
    let Some((alike, n)) = settled_agreement(&specs) else {
        return;
    };
    assert!(alike as f64 >= 0.99 * n as f64, "{alike} of {n}");
}

/// CI size: every 8th of the uncertainty Monte Carlo's first 512 runs (the full 500-run slice
/// is the ignored test below).
#[test]
fn settled_monte_carlo_runs_take_the_cpus_label_and_end_within_a_block() {
    let specs = runs_of("scenarios/mc-uncertainty-b32r2.toml", 512, 8);
    let Some((alike, n)) = settled_agreement(&specs) else {
        return;
    };
    assert!(alike as f64 >= 0.95 * n as f64, "{alike} of {n}");
}

#[test]
#[ignore = "500 settled runs on both backends: minutes on the software adapter"]
fn settled_monte_carlo_slice_of_500_agrees_on_99_percent() {
    let specs = runs_of("scenarios/mc-uncertainty-b32r2.toml", 500, 1);
    let Some((alike, n)) = settled_agreement(&specs) else {
        return;
    };
    assert!(alike as f64 >= 0.99 * n as f64, "{alike} of {n}");
}

/// Runs of different lengths, settled and not, through 3 lanes and through one lane per run:
/// each run's result is the same bit for bit (a lane's history never leaks into the next
/// run it takes), and the counts add up.
#[test]
fn lanes_that_refill_from_the_queue_change_no_run() {
    let Some((ctx, tables)) = gpu() else { return };
    let mut specs = Vec::new();
    for (i, seconds) in [1.0, 3.0, 0.5, 2.0, 4.0, 1.5, 2.5].into_iter().enumerate() {
        let mut s = common::b29r11(seconds);
        s.controls.rudder = 10.0 + 4.0 * i as f64;
        specs.push(s);
    }
    // Two settled ones, with a short settle so that they decide within the run.
    for rudder in [30.0, 20.0] {
        let mut s = common::b29r11(40.0);
        s.controls.rudder = rudder;
        s.stop = Stop::Settled;
        s.settle.start_s = 2.0;
        specs.push(s);
    }
    let (one, _) = ctx
        .simulate_counted(tables, &specs, 150, specs.len())
        .unwrap();
    let (three, stats) = ctx.simulate_counted(tables, &specs, 37, 3).unwrap();
    for ((s, a), b) in specs.iter().zip(&one).zip(&three) {
        assert_eq!(a.final_state, b.final_state, "{}", s.name);
        assert_eq!(a.characteristics, b.characteristics, "{}", s.name);
        assert_eq!(a.steps, b.steps, "{}", s.name);
    }
    assert_eq!(stats.lanes, 3);
    assert_eq!(
        stats.useful_lane_steps,
        three.iter().map(|r| r.steps as u64).sum::<u64>()
    );
    assert!(stats.useful_lane_steps <= stats.busy_group_lane_steps);
    // Three lanes are one workgroup: every lane of it counts.
    assert_eq!(stats.busy_group_lane_steps, stats.dispatched_lane_steps);
    // Three lanes stay busy but for the tail: the steps over the busy dispatches' lane-steps.
    eprintln!(
        "3 lanes: occupancy {:.3}, {} dispatches ({} busy), {} B up, {} B down",
        stats.occupancy(),
        stats.dispatches,
        stats.busy_dispatches,
        stats.bytes_up,
        stats.bytes_down
    );
    assert!(stats.occupancy() > 0.6, "{stats:?}");
    // One settled run ended early (the settle rule decided it) on both.
    assert!(
        three[7..]
            .iter()
            .zip(&specs[7..])
            .any(|(r, s)| r.steps < s.steps())
    );
}

/// A sweep of equilibrium starts and a refined map run on the GPU when asked (`--backend
/// gpu`): the starts are solved on the CPU and uploaded, each refinement level is a stream of
/// runs on the device; their labels agree with the CPU's.
#[test]
fn equilibrium_starts_and_refined_maps_run_on_the_device() {
    let Some(_) = gpu() else { return };
    use spinx::explore::execution::BackendChoice;
    use spinx::explore::scenario::ScenarioSource;
    use spinx::explore::sweep::{SweepRequest, prepare_sweep};
    let dir = tempfile::tempdir().unwrap();
    // b32r2's stable steep spin (alpha near 20 deg, to the right), which a run started on
    // keeps on either backend (an unstable one would amplify the f32 rounding of its start).
    let b32r2 = std::fs::read_to_string(
        std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("scenarios/b32r2.toml"),
    )
    .unwrap();
    let launch = "type = \"launch\"\nalpha_deg = 50.0\nbeta_deg = 0.0\nv_fps = 60.0\n\
                  spin_rate_deg_s = 250.0";
    assert!(b32r2.contains(launch), "b32r2.toml changed");
    let eq_text = b32r2
        .replace(
            launch,
            "type = \"equilibrium\"\nalpha_deg = 20.0\ndirection = \"right\"",
        )
        .replace("duration_s = 60.0", "duration_s = 6.0")
        .replace("window_s = 30.0", "window_s = 3.0")
        + "\n[sweep]\nbatch = 4\n[[sweep.axis]]\nkey = \"controls.rudder\"\nvalues = [-35.0, \
           -30.0, -25.0]\n[[sweep.axis]]\nkey = \"controls.aileron_with_spin\"\nvalues = \
           [16.0, 20.0, 24.0]\n";
    let refined = common::b29r11_text(4.0, "")
        + "\n[sweep]\nbatch = 5\n[sweep.refine]\nlevels = 1\n[[sweep.axis]]\nkey = \
           \"controls.rudder\"\nstart = 10.0\nstop = 30.0\nstep = 5.0\n[[sweep.axis]]\nkey = \
           \"controls.aileron_with_spin\"\nstart = 0.0\nstop = 20.0\nstep = 5.0\n";
    for (name, text) in [("equilibrium", eq_text), ("refined", refined)] {
        let f = dir.path().join(format!("{name}.toml"));
        std::fs::write(&f, &text).unwrap();
        let mut modes = Vec::new();
        for backend in [BackendChoice::Cpu, BackendChoice::Gpu] {
            let mut req = SweepRequest::new(ScenarioSource::File(f.clone()));
            req.backend = Some(backend);
            req.out = Some(dir.path().join(format!("{name}-{backend:?}")));
            let p = prepare_sweep(&req).unwrap();
            assert!(
                p.backend_line.starts_with(match backend {
                    BackendChoice::Gpu => "backend: gpu",
                    _ => "backend: cpu",
                }),
                "{}",
                p.backend_line
            );
            p.run(&mut |m| panic!("{m}")).unwrap();
            let mut r = csv::Reader::from_path(p.out.join("results.csv")).unwrap();
            let h = r.headers().unwrap().clone();
            let col = |c: &str| h.iter().position(|x| x == c).unwrap();
            let (ix, mode, level, init) =
                (col("index"), col("mode"), col("level"), col("initial_type"));
            let mut rows: Vec<(u64, String, String, String)> = r
                .records()
                .map(|x| {
                    let x = x.unwrap();
                    (
                        x[ix].parse().unwrap(),
                        x[mode].to_owned(),
                        x[level].to_owned(),
                        x[init].to_owned(),
                    )
                })
                .collect();
            rows.sort();
            modes.push(rows);
        }
        let (cpu, gpu) = (&modes[0], &modes[1]);
        assert_eq!(cpu.len(), gpu.len(), "{name}");
        let alike = cpu.iter().zip(gpu).filter(|(a, b)| a == b).count();
        eprintln!(
            "{name}: {alike} of {} rows alike (index, mode, level, start)",
            cpu.len()
        );
        assert!(
            alike as f64 >= 0.98 * cpu.len() as f64,
            "{name}: {cpu:?}\n{gpu:?}"
        );
        if name == "refined" {
            assert!(gpu.iter().any(|r| r.2 == "1"), "no refined level: {gpu:?}");
        } else {
            assert!(
                gpu.iter().any(|r| r.3 == "steady"),
                "no solved start: {gpu:?}"
            );
        }
    }
}

/// A run longer than the kernel's f32 step count holds exactly is refused, saying what to do,
/// before anything is dispatched.
#[test]
fn a_run_of_more_steps_than_the_kernel_counts_is_refused() {
    let Some((ctx, tables)) = gpu() else { return };
    let mut s = common::b29r11(1.0);
    s.duration_s = (gpu::MAX_GPU_STEPS as f64 + 10.0) * s.dt_s;
    let e = ctx.simulate(tables, &[s], 150).unwrap_err().to_string();
    assert!(e.contains("--backend cpu"), "{e}");
}

/// PARE at `after_s` (through an actuator of `rate` deg/s, or a step), every control to
/// neutral once the rotation stops (`on = "stopped"`), `max_s` flown after the input.
fn pare_then_neutral(s: &mut RunSpec, after_s: f64, rate: Option<f64>, max_s: f64) {
    use spinx::sim::schedule::{NamedInput, ScheduleEntry, Trigger};
    let none = ScheduleEntry {
        trigger: Trigger::AfterS(after_s),
        rudder: None,
        aileron_left: None,
        aileron_right: None,
        elevator: None,
        rate_deg_s: rate,
        recovery: None,
    };
    s.schedule.entries = vec![
        ScheduleEntry {
            recovery: Some(NamedInput::Pare),
            ..none.clone()
        },
        ScheduleEntry {
            trigger: Trigger::Stopped,
            rudder: Some(0.0),
            aileron_left: Some(0.0),
            aileron_right: Some(0.0),
            elevator: Some(0.0),
            ..none
        },
    ];
    s.recovery.max_s = max_s;
}

/// The scalar path's recovery of `s` (its input and what follows).
fn scalar_recovery(db: &spinx::model::database::Database, s: &RunSpec) -> RecoveryOutcome {
    spinx::sim::ensemble::simulate_run(db, &s.aero_model(db).unwrap(), s, 0)
        .unwrap()
        .recovery
        .expect("the input came")
}

/// Issue 27's three twins: the thesis runs under PARE at 20 s (a 150 deg/s actuator on two of
/// them, a step on the others), every control neutral once the rotation stops, on the scalar
/// path, the SIMD lanes and the GPU kernel in one test run, and b29r11 with its input once its
/// mode is decided (`on = "settled"`) and after 20 turns (`after_turns`, found by a first pass
/// on each backend; and 5000 turns, which never come). Scalar and lanes agree bit for bit (the lanes hand the
/// input over to the scalar path). The GPU (f32) applied the same input at the same step, the
/// same ramp step by step, and agrees on `recovered` and on the turns within 0.05, except on
/// a run whose recovery is ill-conditioned: one where the f64 path itself, launched 1e-4 of
/// alpha away or with a step 1% apart, moves the turns by 0.05 or more or flips `recovered`
/// (measured: three of the thesis runs, whose held PARE rolls them into a fast spiral, and
/// the after_turns run, whose PARE tumbles it across the blending's case boundaries).
#[test]
fn thesis_runs_under_pare_recover_alike_on_scalar_lanes_and_gpu() {
    let Some((ctx, tables)) = gpu() else { return };
    let db = common::gtm().unwrap();
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("scenarios/thesis-runs.toml");
    let mut specs = Scenario::load(&path).unwrap().runs;
    for (i, s) in specs.iter_mut().enumerate() {
        s.duration_s = 20.0;
        s.window_s = 10.0;
        // The rate-limited input rebuilds the CPU's folded model every step of its ramp: two.
        let rate = (i < 2).then_some(150.0);
        pare_then_neutral(s, 20.0, rate, 15.0);
    }
    let mut settled = common::b29r11(60.0);
    pare_then_neutral(&mut settled, 0.0, None, 10.0);
    settled.schedule.entries[0].trigger = spinx::sim::schedule::Trigger::Settled;
    settled.settle.start_s = 4.0;
    settled.name = "b29r11-settled".into();
    let mut turns = common::b29r11(60.0);
    pare_then_neutral(&mut turns, 0.0, None, 10.0);
    turns.schedule.entries[0].trigger = spinx::sim::schedule::Trigger::AfterTurns(20.0);
    turns.name = "b29r11-after-20-turns".into();
    // Never that many turns in 10 s: no input, on either backend.
    let mut never = common::b29r11(10.0);
    pare_then_neutral(&mut never, 0.0, None, 10.0);
    never.schedule.entries[0].trigger = spinx::sim::schedule::Trigger::AfterTurns(5000.0);
    never.name = "b29r11-never".into();
    specs.extend([settled, turns, never]);
    let scalar: Vec<Option<RecoveryOutcome>> = specs
        .iter()
        .map(|s| {
            spinx::sim::ensemble::simulate_run(db, &s.aero_model(db).unwrap(), s, 0)
                .unwrap()
                .recovery
        })
        .collect();
    let lanes = simulate_ensemble(db, &specs, 0).unwrap();
    let gpu_runs = ctx
        .simulate(tables, &specs, gpu::DEFAULT_STEPS_PER_DISPATCH)
        .unwrap();
    let mut worst: f64 = 0.0;
    let mut ill = Vec::new();
    for ((s, c), (l, g)) in specs.iter().zip(&scalar).zip(lanes.iter().zip(&gpu_runs)) {
        assert_eq!(c, &l.recovery, "{}: lanes", s.name);
        if s.name.ends_with("never") {
            assert!(
                c.is_none() && g.recovery.is_none(),
                "{}: {:?}",
                s.name,
                g.recovery
            );
            assert_eq!(
                l.characteristics.mode, g.characteristics.mode,
                "{}: the spin without an input",
                s.name
            );
            continue;
        }
        let c = c.as_ref().expect("the input came");
        let g = g
            .recovery
            .as_ref()
            .unwrap_or_else(|| panic!("{}: no input on the GPU", s.name));
        eprintln!(
            "{}: input {:.2} / {:.2} s; cpu recovered {} in {:.3} turns ({}), gpu {} in {:.3} \
             ({})",
            s.name,
            c.input_s,
            g.input_s,
            c.recovered,
            c.turns,
            c.after.name(),
            g.recovered,
            g.turns,
            g.after.name(),
        );
        if s.name.ends_with("settled") {
            // Where it settles may differ by a settle block between f32 and f64.
            assert!((c.input_s - g.input_s).abs() <= 4.0, "{}", s.name);
            assert!(c.recovered && g.recovered, "{}", s.name);
            continue;
        }
        if s.name.ends_with("turns") {
            // The turns come up at the same step, or one apart (f32 against f64 sums).
            assert!((c.input_s - g.input_s).abs() <= 1.5 * s.dt_s, "{}", s.name);
        } else {
            assert_eq!(c.input_s, g.input_s, "{}", s.name);
        }
        assert_eq!(c.applied, g.applied, "{}", s.name);
        // The input's ramp (at most 0.7 s at 150 deg/s) holds the same controls step by step.
        let ramp = |o: &RecoveryOutcome| -> Vec<(f64, spinx::model::controls::Controls)> {
            o.controls
                .iter()
                .filter(|(t, _)| *t < o.input_s + 0.7)
                .cloned()
                .collect()
        };
        assert_eq!(ramp(c), ramp(g), "{}", s.name);
        let d = (c.turns - g.turns).abs();
        if c.recovered == g.recovered && d < 0.05 {
            worst = worst.max(d);
            continue;
        }
        // Only an ill-conditioned recovery may differ: one that the f64 path itself moves by
        // launching 1e-4 of alpha away, or by a step 1% longer or shorter (where a tumble
        // crosses the blending's case boundaries, an RK4 stage on the other side of one moves
        // the state by that step times the jump).
        let spread = [(1e-4, 1.0), (-1e-4, 1.0), (0.0, 1.01), (0.0, 0.99)].map(|(eps, k)| {
            let mut p = s.clone();
            if let spinx::sim::initial::InitialCondition::Launch { alpha_deg, .. } = &mut p.initial
            {
                *alpha_deg *= 1.0 + eps;
            }
            p.dt_s *= k;
            scalar_recovery(db, &p)
        });
        assert!(
            spread
                .iter()
                .any(|p| p.recovered != c.recovered || (p.turns - c.turns).abs() >= 0.05),
            "{}: the GPU differs ({} turns against {}) on a recovery the CPU repeats from \
             launches 1e-4 apart and with steps 1% apart ({:?})",
            s.name,
            g.turns,
            c.turns,
            spread.map(|p| p.turns)
        );
        ill.push(format!(
            "{} (cpu from launches 1e-4 apart, steps 1% apart: {:?} turns)",
            s.name,
            spread.map(|p| (p.turns * 1000.0).round() / 1000.0)
        ));
    }
    eprintln!("largest |d turns| where well-conditioned: {worst:.4}; ill-conditioned: {ill:?}");
    assert!(ill.len() < specs.len() / 2, "{ill:?}");
}

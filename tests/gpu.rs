//! The GPU path against the CPU reference, in the same test run, on whatever adapter is
//! present (CI: Mesa's lavapipe). Where there is none the tests say they were skipped; under
//! `CI=true` a missing adapter fails.

mod common;

use spinx::gpu::{self, GpuContext, GpuTables};
use spinx::model::aero::{AeroModel, Controls};
use spinx::model::blending::Method;
use spinx::sim::initial::InitialCondition;
use spinx::sim::run::{RunSpec, simulate};
use std::sync::OnceLock;

fn gpu() -> Option<(&'static GpuContext, &'static GpuTables)> {
    static T: OnceLock<Option<GpuTables>> = OnceLock::new();
    let db = common::gtm()?;
    let ctx = match gpu::context() {
        Ok(c) => c,
        Err(e) => {
            if std::env::var("CI").as_deref() == Ok("true") {
                panic!("no GPU adapter under CI=true: {e}");
            }
            eprintln!("SKIPPED: no GPU adapter: {e}");
            return None;
        }
    };
    let tables = T
        .get_or_init(|| Some(ctx.upload(db).expect("tables upload")))
        .as_ref()?;
    eprintln!("GPU tests on {}", ctx.adapter.describe());
    Some((ctx, tables))
}

#[test]
fn wgsl_constants_match_the_rust_packing() {
    let src = gpu::shader_source();
    for (name, value) in gpu::pack::SHARED_CONSTANTS {
        let decl = format!("const {name}: u32 = {value}u;");
        assert!(
            src.contains(&decl),
            "shaders/common.wgsl should declare `{decl}`"
        );
    }
    let layout = std::mem::size_of::<gpu::pack::TableDesc>();
    assert_eq!(layout, 3 * 32 + 16, "Table descriptor layout");
}

#[test]
fn the_context_opens() {
    let Some((ctx, _)) = gpu() else { return };
    assert!(ctx.max_batch() > 1000);
}

fn spec(method: Method, rudder: f64, ail: f64, seconds: f64) -> RunSpec {
    let mut s = common::b29r11(seconds);
    s.name = "t".into();
    s.aero.method = method;
    s.controls = Controls {
        rudder,
        aileron_left: -ail,
        aileron_right: ail,
        elevator: 0.0,
    };
    if let InitialCondition::Launch {
        spin_rate_deg_s, ..
    } = &mut s.initial
    {
        // Launched spinning the way the rudder drives it.
        *spin_rate_deg_s = -250.0 * rudder.signum();
    }
    s
}

#[test]
fn short_horizon_states_agree() {
    let Some((ctx, tables)) = gpu() else { return };
    let db = common::gtm().unwrap();
    let specs: Vec<RunSpec> = Method::ALL
        .iter()
        .map(|&m| spec(m, 30.0, 0.0, 1.0))
        .collect();
    let g = ctx.simulate(tables, &specs, 150).unwrap();
    for (s, gr) in specs.iter().zip(&g) {
        let model = s.aero_model(db).unwrap();
        let c = simulate(&model, s, 0);
        let (a, b) = (c.final_state.to_array(), gr.final_state.to_array());
        let err = a
            .iter()
            .zip(&b)
            .map(|(x, y)| (x - y).abs() / x.abs().max(1.0))
            .fold(0.0, f64::max);
        eprintln!(
            "{}: max relative state error after 1 s {err:.2e}",
            s.aero.method
        );
        assert!(err < 1e-3, "{}: {a:?} vs {b:?}", s.aero.method);
    }
}

#[test]
fn the_effects_overlay_runs_the_same_on_the_gpu() {
    // Every effect at once, the tether and Ixz included (they act in the dynamics): the GPU
    // twin against the CPU after 1 s, as for the plain model.
    use spinx::model::effects::{Effects, StaticAsymmetry, Tether};
    let Some((ctx, tables)) = gpu() else { return };
    let db = common::gtm().unwrap();
    let effects = [
        Effects {
            tether: Some(Tether {
                rearward_lb: 0.3,
                down_lb: 0.05,
                arm_ft: 0.42,
            }),
            ixz: Some(0.002),
            rate_damping: Some(1.3),
            rotary_scale: Some(0.8),
            ..Default::default()
        },
        Effects {
            aileron_effectiveness: Some(0.5),
            rudder_effectiveness: Some(0.7),
            elevator_effectiveness: Some(1.2),
            static_asymmetry: Some(StaticAsymmetry {
                cy: [0.01, -0.005, 0.002],
                cl: [0.003, 0.001, 0.0],
                cn: [-0.006, 0.002, -0.001],
            }),
            ..Default::default()
        },
    ];
    let specs: Vec<RunSpec> = effects
        .iter()
        .zip([Method::Hykal, Method::Dir])
        .map(|(e, m)| {
            let mut s = spec(m, -30.0, 15.0, 1.0);
            s.controls.elevator = -10.0;
            s.effects = e.clone();
            s
        })
        .collect();
    let g = ctx.simulate(tables, &specs, 150).unwrap();
    for (s, gr) in specs.iter().zip(&g) {
        let model = s.aero_model(db).unwrap();
        let c = simulate(&model, s, 0);
        let plain = simulate(
            &AeroModel::new(db, s.aero, s.controls, &s.airframe).unwrap(),
            s,
            0,
        );
        let (a, b) = (c.final_state.to_array(), gr.final_state.to_array());
        let rel = |x: &[f64], y: &[f64]| {
            x.iter()
                .zip(y)
                .map(|(x, y)| (x - y).abs() / x.abs().max(1.0))
                .fold(0.0, f64::max)
        };
        let err = rel(&a, &b);
        let effect = rel(&a, &plain.final_state.to_array());
        eprintln!(
            "{}: with effects, GPU vs CPU after 1 s {err:.2e} (the effects moved the state by {effect:.2e})",
            s.aero.method
        );
        assert!(err < 1e-3, "{a:?} vs {b:?}");
        assert!(effect > 100.0 * err, "the effects must matter here");
    }
}

#[test]
fn verify_passes_on_a_small_ensemble() {
    let Some((ctx, tables)) = gpu() else { return };
    let db = common::gtm().unwrap();
    let size = spinx::gpu::verify::VerifySize {
        points: 600,
        runs: 16,
        run_s: 20.0,
        ..Default::default()
    };
    let report = spinx::gpu::verify::verify(ctx, tables, db, &size, Default::default())
        .unwrap()
        .unwrap();
    eprintln!("{}", report.table());
    assert!(report.passed(), "{}", report.table());
}

#[test]
fn one_long_dispatch_equals_many_short_ones() {
    let Some((ctx, tables)) = gpu() else { return };
    // 4 s = 600 steps: one dispatch of 600 steps against 86 dispatches of 7.
    let specs = vec![
        spec(Method::Hykal, 30.0, 0.0, 4.0),
        spec(Method::Dir, -30.0, 20.0, 4.0),
    ];
    let long = ctx.simulate(tables, &specs, 600).unwrap();
    let short = ctx.simulate(tables, &specs, 7).unwrap();
    for (a, b) in long.iter().zip(&short) {
        assert_eq!(a.final_state, b.final_state);
        assert_eq!(a.characteristics, b.characteristics);
    }
    // And the long dispatch really ran all its steps (lavapipe truncates long loops silently).
    let db = common::gtm().unwrap();
    let model = specs[0].aero_model(db).unwrap();
    let cpu = simulate(&model, &specs[0], 0);
    let dz = (cpu.final_state.pos[2] - long[0].final_state.pos[2]).abs();
    assert!(
        dz < 0.05 * cpu.final_state.pos[2].abs(),
        "fell {} vs {}",
        long[0].final_state.pos[2],
        cpu.final_state.pos[2]
    );
}

#[test]
fn a_database_the_kernel_cannot_take_falls_back_to_the_cpu() {
    let Some((ctx, _)) = gpu() else { return };
    let db = common::gtm().unwrap();
    // Move the elevator table's alpha grid off the static grid: the kernel refuses it.
    let mut bad = db.clone();
    let t = &bad.elevator.table;
    let mut axes = t.axes.clone();
    axes[0] = spinx::model::table::Axis::new(
        "alpha_deg",
        axes[0].breakpoints.iter().map(|a| a + 0.5).collect(),
    )
    .unwrap();
    let moved = spinx::model::table::GridTable::new(
        t.name.clone(),
        t.source.clone(),
        axes,
        t.outputs.clone(),
        t.values.clone(),
    )
    .unwrap();
    bad.elevator = spinx::model::database::TermTable::new(moved, bad.elevator.slots.clone());
    let specs = vec![spec(Method::Hykal, 30.0, 0.0, 2.0)];
    let mut notices = Vec::new();
    let out = spinx::explore::execution::simulate(
        &spinx::explore::execution::Backend::Gpu(ctx),
        &bad,
        &specs,
        150,
        &mut |m| notices.push(m.to_owned()),
    )
    .unwrap();
    assert_eq!(notices.len(), 1, "{notices:?}");
    assert!(
        notices[0].contains("GPU") && notices[0].contains("CPU"),
        "{}",
        notices[0]
    );
    let cpu = spinx::sim::run::simulate_ensemble(&bad, &specs, 0).unwrap();
    assert_eq!(
        out[0].final_state, cpu[0].final_state,
        "all runs redone on the CPU"
    );
}

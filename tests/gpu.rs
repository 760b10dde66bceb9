//! The GPU path against the CPU reference, in the same test run, on whatever adapter is
//! present (CI: Mesa's lavapipe). Where there is none the tests say they were skipped; under
//! `CI=true` a missing adapter fails.

mod common;

use common::gpu;
use spinx::gpu;
use spinx::model::aero::{AeroModel, Controls};
use spinx::model::blending::Method;
use spinx::sim::initial::InitialCondition;
use spinx::sim::run::{RunSpec, simulate};

/// The shader files, as they are on disk.
fn shader_files() -> Vec<(String, String)> {
    let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("shaders");
    let mut out: Vec<(String, String)> = std::fs::read_dir(&dir)
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|x| x == "wgsl"))
        .map(|p| {
            let name = p.file_name().unwrap().to_string_lossy().into_owned();
            (name, std::fs::read_to_string(&p).unwrap())
        })
        .collect();
    out.sort();
    out
}

#[test]
fn the_shared_constants_come_only_from_the_rust_prelude() {
    use gpu::prelude::{Value, constants, wgsl_prelude};
    let shared = constants();
    let files = shader_files();
    let source = gpu::shader_source();
    for (file, text) in &files {
        let built = text.replace("WORKGROUP_SIZE", &gpu::workgroup_size().to_string());
        assert!(
            source.contains(&built),
            "{file} is not in the kernel source"
        );
        // Every shared number comes from Rust: no module-scope constant of its own.
        if let Some(line) = text.lines().find(|l| l.starts_with("const ")) {
            panic!("{file}: `{line}`: shared constants belong in src/gpu/prelude.rs");
        }
    }
    let prelude = wgsl_prelude();
    let code: Vec<String> = files
        .iter()
        .map(|(_, t)| {
            t.lines()
                .map(|l| l.split("//").next().unwrap_or(""))
                .collect::<Vec<_>>()
                .join("\n")
        })
        .collect();
    let mut unused = Vec::new();
    for (name, v) in &shared {
        let decl = match v {
            Value::Index(i) => format!("const {name}: u32 = {i}u;"),
            Value::Real(x) => format!("const {name}: f32 = {x:?};"),
        };
        assert!(prelude.contains(&decl), "the prelude lacks `{decl}`");
        // A constant no stage reads has lost its twin (or is dead); comments do not count.
        let used = code.iter().any(|t| {
            t.match_indices(name.as_str()).any(|(i, _)| {
                let next = t[i + name.len()..].chars().next();
                let prev = t[..i].chars().next_back();
                !next.is_some_and(|c| c.is_alphanumeric() || c == '_')
                    && !prev.is_some_and(|c| c.is_alphanumeric() || c == '_')
            })
        });
        // The buffers' sizes (`*_COUNT`) are the Rust side's to allocate.
        if !used && !name.ends_with("_COUNT") {
            unused.push(name.clone());
        }
    }
    assert!(
        unused.is_empty(),
        "prelude constants no shader reads (a lost twin, or dead): {unused:?}"
    );
    // Every blending method and table has its constant; the parameter block is as long as
    // the packing writes.
    for m in Method::ALL {
        let name = format!("M_{}", m.name().to_ascii_uppercase());
        assert!(shared.iter().any(|(n, _)| *n == name), "no {name}");
    }
    // A call of unscheduled runs packs the parameters before P_SCHEDULE; one with a
    // scheduled run, all of them.
    let s = spec(Method::Hykal, 30.0, 0.0, 1.0);
    let full = spinx::sim::schedule::FullDeflections {
        rudder: 45.0,
        aileron: 30.0,
        elevator_down: 20.0,
    };
    let mut scheduled = s.clone();
    scheduled
        .schedule
        .entries
        .push(spinx::sim::schedule::ScheduleEntry {
            trigger: spinx::sim::schedule::Trigger::AfterS(0.5),
            rudder: Some(0.0),
            aileron_left: None,
            aileron_right: None,
            elevator: None,
            rate_deg_s: None,
            recovery: None,
        });
    let p_count = shared.iter().find(|(n, _)| n == "P_COUNT").unwrap().1;
    assert_eq!(
        gpu::pack_runs::pack_params(std::slice::from_ref(&s), 25.0, &full).len(),
        gpu::pack::P_SCHEDULE
    );
    assert_eq!(
        Value::Index(gpu::pack_runs::pack_params(&[s, scheduled], 25.0, &full).len() as u32 / 2),
        p_count
    );
    let layout = std::mem::size_of::<gpu::pack::TableDesc>();
    assert_eq!(layout, 3 * 32 + 16, "Table descriptor layout");
}

/// The union axes' cell maps (`T_ALPHA_UNION`, `T_BETA_UNION`): for x anywhere in a union
/// cell (its breakpoints, between them, beyond the ends), each member's cell read from the map
/// is the one its own search finds (interior breakpoints at or below x), checked without a GPU.
#[test]
fn one_search_on_a_union_axis_gives_each_members_cell() {
    use gpu::pack::{PackedTables, TABLES};
    let Some(db) = common::gtm() else { return };
    let p = PackedTables::new(db).unwrap();
    let index = |name: &str| TABLES.iter().position(|t| *t == name).unwrap();
    let axis_of = |t: &str, d: usize| p.descs[index(t)].axes[d];
    let bps =
        |a: gpu::pack::AxisDesc| p.values[a.bp_off as usize..(a.bp_off + a.n) as usize].to_vec();
    let cell = |bp: &[f32], x: f32| bp[1..bp.len() - 1].partition_point(|&b| b <= x);
    let unions = [
        (
            "T_ALPHA_UNION",
            vec![
                axis_of("T_STATIC", 0),
                axis_of("T_ROLL", 0),
                axis_of("T_PITCH", 0),
                axis_of("T_YAW", 0),
                axis_of("T_ROTARY", 0),
            ],
        ),
        (
            "T_BETA_UNION",
            vec![axis_of("T_STATIC", 1), axis_of("T_ROTARY", 2)],
        ),
    ];
    for (name, members) in unions {
        let u = p.descs[index(name)].axes[0];
        let ub = bps(u);
        let m = members.len();
        let mut xs: Vec<f32> = ub.clone();
        xs.extend(ub.windows(2).map(|w| 0.5 * (w[0] + w[1])));
        xs.extend([ub[0] - 7.0, ub[ub.len() - 1] + 7.0]);
        for x in xs {
            let uc = cell(&ub, x);
            for (j, a) in members.iter().enumerate() {
                let mapped = p.guesses[(u.guess_off + u.n_guess) as usize + uc * m + j] as usize;
                assert_eq!(mapped, cell(&bps(*a), x), "{name} member {j} at {x}");
            }
        }
    }
}

#[test]
fn the_kernel_source_validates_without_a_gpu() {
    use wgpu::naga;
    let module = naga::front::wgsl::parse_str(&gpu::shader_source())
        .unwrap_or_else(|e| panic!("WGSL: {}", e.emit_to_string(&gpu::shader_source())));
    naga::valid::Validator::new(
        naga::valid::ValidationFlags::all(),
        naga::valid::Capabilities::all(),
    )
    .validate(&module)
    .unwrap_or_else(|e| panic!("WGSL validation: {e:?}"));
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
                arm_ft: spinx::model::effects::Tether::DEFAULT_ARM_FT,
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
    let cpu = spinx::sim::ensemble::simulate_ensemble(&bad, &specs, 0).unwrap();
    assert_eq!(
        out[0].final_state, cpu[0].final_state,
        "all runs redone on the CPU"
    );
}

#[test]
fn each_catalog_effect_runs_the_same_on_the_gpu() {
    // The discovery catalog's overlays one at a time (a new entry is covered by itself): the
    // GPU twin against the CPU after 1 s, and the effect must move the state well beyond
    // their difference.
    use spinx::identify::discover::Effect;
    let Some((ctx, tables)) = gpu() else { return };
    let db = common::gtm().unwrap();
    let mut base = spec(Method::Hykal, -30.0, 15.0, 1.0);
    base.controls.elevator = -10.0;
    let specs: Vec<RunSpec> = Effect::ALL
        .iter()
        .map(|e| {
            let p: Vec<(String, f64)> = e
                .parameters()
                .into_iter()
                .map(|n| {
                    let v = match (e, n.as_str()) {
                        (_, "factor") => 1.5,
                        (Effect::Ixz, _) => 0.003,
                        (Effect::StaticAsymmetry, _) => 0.01,
                        _ => 0.5,
                    };
                    (n, v)
                })
                .collect();
            let mut s = base.clone();
            s.name = e.name().into();
            s.set_effects(&e.overlay(
                &p,
                s.airframe.mass.ixz,
                spinx::model::effects::Tether::DEFAULT_ARM_FT,
            ))
            .unwrap();
            s
        })
        .collect();
    let g = ctx.simulate(tables, &specs, 150).unwrap();
    let plain = simulate(&base.aero_model(db).unwrap(), &base, 0)
        .final_state
        .to_array();
    let rel = |x: &[f64], y: &[f64]| {
        x.iter()
            .zip(y)
            .map(|(x, y)| (x - y).abs() / x.abs().max(1.0))
            .fold(0.0, f64::max)
    };
    for (s, gr) in specs.iter().zip(&g) {
        let c = simulate(&s.aero_model(db).unwrap(), s, 0)
            .final_state
            .to_array();
        let err = rel(&c, &gr.final_state.to_array());
        let moved = rel(&c, &plain);
        eprintln!(
            "{}: GPU vs CPU after 1 s {err:.2e}; the effect moved it {moved:.2e}",
            s.name
        );
        assert!(err < 1e-3, "{}: GPU and CPU disagree by {err:.2e}", s.name);
        assert!(
            moved > 10.0 * err,
            "{}: the effect must matter here",
            s.name
        );
    }
}

#[test]
fn auto_picks_a_hardware_gpu_else_the_cpu_never_the_software_adapter() {
    use spinx::explore::execution::{Backend, BackendChoice, select};
    let (b, line) = select(BackendChoice::Auto).unwrap();
    match spinx::gpu::context() {
        Ok(c) if c.adapter.is_hardware() => assert!(matches!(b, Backend::Gpu(_)), "{line}"),
        Ok(c) => {
            // The software adapter runs at about 0.2x the CPU path: only when asked for.
            assert!(matches!(b, Backend::Cpu), "{line}");
            assert!(
                line.contains(&c.adapter.name) && line.contains("--backend gpu"),
                "{line}"
            );
            let (b, _) = select(BackendChoice::Gpu).unwrap();
            assert!(matches!(b, Backend::Gpu(_)));
        }
        Err(_) => assert!(matches!(b, Backend::Cpu), "{line}"),
    }
}

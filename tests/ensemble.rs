//! The CPU ensemble kernel (SIMD lanes) against the scalar reference path: the model's
//! coefficients at random states, the state after 1 s of random runs over every method,
//! option and effect, and the labels of the thesis runs and a shipped map.
//!
//! The kernel is run with 4 lanes (AVX2) and 8 (AVX-512) whatever this CPU has: on a CPU
//! without the instructions the same lane code runs without them, so the agreement is tested
//! everywhere.

mod common;

use spinx::model::aero::{AeroModel, AeroOptions, AeroState, Controls};
use spinx::model::aero_lanes::{AeroLanes, CellHints, LaneModels};
use spinx::model::airframe::Preset;
use spinx::model::blending::Method;
use spinx::model::effects::{Effects, StaticAsymmetry, Tether};
use spinx::model::lanes::Lanes;
use spinx::sim::ensemble::Kernel;
use spinx::sim::ensemble::simulate_ensemble_with;
use spinx::sim::initial::InitialCondition;
use spinx::sim::run::{RunSpec, simulate};

/// SplitMix64: a seeded generator, so every failure is reproducible.
struct StdRng(u64);

impl StdRng {
    fn seed_from_u64(seed: u64) -> Self {
        StdRng(seed)
    }
    fn next(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9e37_79b9_7f4a_7c15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
        z ^ (z >> 31)
    }
    fn random_range(&mut self, r: std::ops::Range<f64>) -> f64 {
        r.start + (r.end - r.start) * (self.next() >> 11) as f64 / (1u64 << 53) as f64
    }
    fn random_bool(&mut self, p: f64) -> bool {
        self.random_range(0.0..1.0) < p
    }
}

/// Every combination of the options that change the model.
fn all_options() -> Vec<AeroOptions> {
    let mut out = Vec::new();
    for method in Method::ALL {
        for bits in 0..16u32 {
            out.push(AeroOptions {
                method,
                new_lookup: bits & 1 != 0,
                clamp: bits & 2 != 0,
                symmetric_rotary: bits & 4 != 0,
                osc_through_zero: bits & 8 != 0,
            });
        }
    }
    out
}

fn random_controls(rng: &mut StdRng) -> Controls {
    Controls {
        rudder: rng.random_range(-30.0..30.0),
        aileron_left: rng.random_range(-20.0..20.0),
        aileron_right: rng.random_range(-20.0..20.0),
        elevator: rng.random_range(-30.0..20.0),
    }
}

/// Random effects: each one present half the time.
fn random_effects(rng: &mut StdRng) -> Effects {
    let maybe =
        |rng: &mut StdRng, lo: f64, hi: f64| rng.random_bool(0.5).then(|| rng.random_range(lo..hi));
    Effects {
        tether: rng.random_bool(0.3).then(|| Tether {
            rearward_lb: rng.random_range(0.0..3.0),
            down_lb: rng.random_range(0.0..3.0),
            arm_ft: rng.random_range(0.0..1.0),
        }),
        aileron_effectiveness: maybe(rng, 0.5, 1.2),
        rudder_effectiveness: maybe(rng, 0.5, 1.2),
        elevator_effectiveness: maybe(rng, 0.5, 1.2),
        static_asymmetry: rng.random_bool(0.5).then(|| StaticAsymmetry {
            cy: [rng.random_range(-0.01..0.01), 0.002, -0.001],
            cl: [0.0, rng.random_range(-0.005..0.005), 0.0],
            cn: [rng.random_range(-0.005..0.005), 0.0, 0.001],
        }),
        ixz: maybe(rng, -0.003, 0.003),
        rate_damping: maybe(rng, 0.6, 1.4),
        rotary_scale: maybe(rng, 0.6, 1.4),
    }
}

/// A random aerodynamic state, across the tables and beyond them.
fn random_state(rng: &mut StdRng) -> ([f64; 3], [f64; 3]) {
    let alpha = rng.random_range(-40.0f64..100.0).to_radians();
    let beta = rng.random_range(-50.0f64..50.0).to_radians();
    let v = rng.random_range(20.0..250.0);
    let uvw = [
        v * alpha.cos() * beta.cos(),
        v * beta.sin(),
        v * alpha.sin() * beta.cos(),
    ];
    let pqr = [
        rng.random_range(-6.0..6.0),
        rng.random_range(-3.0..3.0),
        rng.random_range(-6.0..6.0),
    ];
    (uvw, pqr)
}

fn bits_equal(a: f64, b: f64) -> bool {
    a.to_bits() == b.to_bits() || (a.is_nan() && b.is_nan())
}

#[test]
fn lanes_evaluate_the_model_bit_for_bit_as_the_scalar_path() {
    let Some(db) = common::gtm() else { return };
    let airframe = Preset::M2s2.airframe();
    let mut rng = StdRng::seed_from_u64(15);
    for options in all_options() {
        // Four lanes, each its own configuration.
        let models: Vec<AeroModel> = (0..4)
            .map(|_| {
                let effects = random_effects(&mut rng);
                AeroModel::with_effects(db, options, random_controls(&mut rng), &airframe, &effects)
                    .expect("model builds")
            })
            .collect();
        let hints = CellHints::new();
        let lanes = LaneModels::<4>::new(std::array::from_fn(|l| &models[l]), &hints);
        for _ in 0..25 {
            let states: Vec<_> = (0..4).map(|_| random_state(&mut rng)).collect();
            let uvw = std::array::from_fn(|k| Lanes::from_fn(|l| states[l].0[k]));
            let pqr = std::array::from_fn(|k| Lanes::from_fn(|l| states[l].1[k]));
            let c = lanes.eval(&AeroLanes::from_body_velocity(uvw, pqr));
            for (l, (uvw, pqr)) in states.iter().enumerate() {
                let want = models[l]
                    .eval(&AeroState::from_body_velocity(*uvw, *pqr))
                    .coeffs;
                for k in 0..6 {
                    assert!(
                        bits_equal(c[k].0[l], want[k]),
                        "{options:?} lane {l} coefficient {k}: {} against {} at {uvw:?} {pqr:?}",
                        c[k].0[l],
                        want[k]
                    );
                }
            }
        }
    }
}

/// A random one-second run: a launch or a steady start with a random tilt, random controls,
/// options and effects.
fn random_run(rng: &mut StdRng, options: AeroOptions, seconds: f64) -> RunSpec {
    let initial = if rng.random_bool(0.5) {
        InitialCondition::Launch {
            alpha_deg: rng.random_range(-10.0..80.0),
            beta_deg: rng.random_range(-20.0..20.0),
            v_fps: rng.random_range(40.0..120.0),
            spin_rate_deg_s: rng.random_range(-300.0..300.0),
            heading_deg: rng.random_range(0.0..360.0),
        }
    } else {
        InitialCondition::Steady {
            alpha_deg: rng.random_range(0.0..70.0),
            beta_deg: rng.random_range(-10.0..10.0),
            v_fps: rng.random_range(50.0..110.0),
            spin_rate_deg_s: rng.random_range(-200.0..200.0),
            tilt: [rng.random_range(-0.3..0.3), rng.random_range(-0.3..0.3)],
            heading_deg: 0.0,
        }
    };
    let mut spec = RunSpec::new(
        "random",
        Preset::M2s2.airframe(),
        random_controls(rng),
        options,
        initial,
    );
    spec.duration_s = seconds;
    spec.window_s = seconds / 2.0;
    spec.set_effects(&random_effects(rng))
        .expect("valid effects");
    spec
}

/// |a - b| <= 1e-12 max(|a|, |b|, 1) for every state component.
fn assert_states_agree(name: &str, a: &[f64; 13], b: &[f64; 13]) {
    for k in 0..13 {
        let scale = a[k].abs().max(b[k].abs()).max(1.0);
        assert!(
            (a[k] - b[k]).abs() <= 1e-12 * scale || (a[k].is_nan() && b[k].is_nan()),
            "{name}: state {k}: lanes {} against scalar {}",
            a[k],
            b[k]
        );
    }
}

#[test]
fn lane_runs_equal_the_scalar_runs_after_one_second() {
    let Some(db) = common::gtm() else { return };
    let mut rng = StdRng::seed_from_u64(1512);
    // Every option combination, several runs each, so each block mixes configurations; one
    // block of 8 lanes per kernel also refills lanes as runs end.
    let specs: Vec<RunSpec> = all_options()
        .into_iter()
        .flat_map(|o| (0..3).map(move |_| o))
        .map(|o| random_run(&mut rng, o, 1.0))
        .collect();
    for kernel in [Kernel::Avx2x4, Kernel::Avx512x8] {
        let lanes = simulate_ensemble_with(kernel, db, &specs).expect("runs");
        for (spec, got) in specs.iter().zip(&lanes) {
            let model = spec.aero_model(db).expect("model");
            let want = simulate(&model, spec, 0);
            let name = format!("{} {:?} {:?}", kernel.label(), spec.aero, spec.effects);
            assert_eq!(got.steps, want.steps, "{name}");
            assert_eq!(got.divergence, want.divergence, "{name}");
            assert_states_agree(
                &name,
                &got.final_state.to_array(),
                &want.final_state.to_array(),
            );
            assert_eq!(got.characteristics, want.characteristics, "{name}");
        }
    }
}

#[test]
fn a_batch_of_flights_ends_where_the_scalar_path_ends_and_stops_a_divergent_one() {
    use spinx::sim::dynamics::{AeroLoads, RigidBody};
    use spinx::sim::ensemble::batch::{Flight, fly};
    let Some(db) = common::gtm() else { return };
    let mut rng = StdRng::seed_from_u64(2612);
    // Seven configurations of one option set (one block of four lanes and a short one, one
    // of eight), each its own controls, effects, start and step; the third flight's rate
    // limit is below its start's, so it ends at its first step.
    let options = AeroOptions::default();
    let specs: Vec<RunSpec> = std::iter::repeat_with(|| random_run(&mut rng, options, 1.0))
        .filter(|s| s.initial.state().is_some())
        .take(7)
        .collect();
    let models: Vec<AeroModel> = specs
        .iter()
        .map(|s| s.aero_model(db).expect("model"))
        .collect();
    let loads: Vec<AeroLoads> = specs
        .iter()
        .zip(&models)
        .map(|(s, m)| {
            let mut l = AeroLoads::new(m, &s.airframe, s.rho_slug_ft3);
            l.tether = s.effects.tether;
            l
        })
        .collect();
    let bodies: Vec<RigidBody> = specs
        .iter()
        .map(|s| RigidBody::from_airframe(&s.effective_airframe()))
        .collect();
    let mut tight = specs[2].thresholds;
    tight.max_rate_rad_s = 1e-3;
    let flights: Vec<Flight> = (0..7)
        .map(|i| Flight {
            body: &bodies[i],
            loads: &loads[i],
            thresholds: if i == 2 { &tight } else { &specs[i].thresholds },
            s0: specs[i].initial.state().expect("a solved start"),
            dt_s: specs[i].dt_s * (1.0 + 0.05 * i as f64),
        })
        .collect();
    let want: Vec<_> = flights.iter().map(|f| f.fly_scalar(150)).collect();
    assert!(want[2].is_none(), "the tight limit ends the third flight");
    assert_eq!(want.iter().filter(|w| w.is_some()).count(), 6);
    for kernel in [Kernel::Scalar, Kernel::Avx2x4, Kernel::Avx512x8] {
        let got = fly(kernel, &flights, 150);
        for (i, (g, w)) in got.iter().zip(&want).enumerate() {
            assert_eq!(
                g.map(|s| s.to_array()),
                w.map(|s| s.to_array()),
                "{} flight {i}",
                kernel.label()
            );
        }
    }
}

/// For `perf`: 256 one-minute runs on the AVX2 kernel, one thread.
#[test]
#[ignore]
fn profile_target_avx2_ensemble() {
    let Some(db) = common::gtm() else { return };
    let mut rng = StdRng::seed_from_u64(3);
    let specs: Vec<RunSpec> = (0..256)
        .map(|_| {
            let mut s = random_run(&mut rng, AeroOptions::default(), 60.0);
            s.effects = Effects::default();
            s
        })
        .collect();
    let kernel = std::env::var("KERNEL").map_or(Kernel::Avx2x4, |k| match k.as_str() {
        "scalar" => Kernel::Scalar,
        "avx512" => Kernel::Avx512x8,
        _ => Kernel::Avx2x4,
    });
    let t0 = std::time::Instant::now();
    let r = simulate_ensemble_with(kernel, db, &specs).expect("runs");
    let steps: usize = r.iter().map(|r| r.steps).sum();
    eprintln!(
        "{kernel:?}: {:.3} us/step",
        t0.elapsed().as_secs_f64() * 1e6 / steps as f64 * rayon::current_num_threads() as f64
    );
}

/// The runs of a shipped sweep scenario.
fn sweep_runs(name: &str) -> Vec<RunSpec> {
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("scenarios")
        .join(name);
    let sc = spinx::explore::scenario::Scenario::load(&path).expect("scenario loads");
    let spec = sc.sweep.clone().expect("a sweep");
    let plan = spinx::explore::plan::plan(&path, &spec, sc.runs.clone()).expect("plan");
    (0..plan.len()).map(|i| plan.run(i).spec).collect()
}

/// Every `every`-th run of the thesis runs and of the rudder x aileron map gets the same
/// characteristics (labels and means) and steps on the lanes as on the scalar path, with the
/// scenarios' stop rule and with `stop = "settled"`.
fn same_labels_on_the_lanes(every: usize) {
    let Some(db) = common::gtm() else { return };
    let check = |name: &str, specs: Vec<RunSpec>| {
        let specs: Vec<RunSpec> = specs.into_iter().step_by(every).collect();
        let scalar = simulate_ensemble_with(Kernel::Scalar, db, &specs).expect("scalar runs");
        let lanes = simulate_ensemble_with(Kernel::Avx2x4, db, &specs).expect("lane runs");
        for ((spec, a), b) in specs.iter().zip(&scalar).zip(&lanes) {
            // The kernel computes the scalar path's operations, so nothing differs at all.
            assert_eq!(
                a.characteristics, b.characteristics,
                "{name}: {}",
                spec.name
            );
            assert_eq!(a.steps, b.steps, "{name}: {}", spec.name);
        }
        scalar
    };
    let thesis = sweep_runs("thesis-runs.toml");
    assert_eq!(thesis.len(), 240);
    check("thesis-runs", thesis.clone());
    let map = sweep_runs("map-rudder-aileron.toml");
    assert!(map.len() > 200, "{} runs", map.len());
    check("map-rudder-aileron", map);
    // The settling rule, lane by lane.
    let settled = thesis
        .into_iter()
        .map(|mut s| {
            s.stop = spinx::sim::settle::Stop::Settled;
            s
        })
        .collect();
    let r = check("thesis-runs, settled", settled);
    assert!(r.iter().any(|r| r.steps < 9000), "some runs settle early");
}

/// CI size: every 8th run (the test profile is unoptimized).
#[test]
fn the_thesis_runs_and_a_shipped_map_get_the_same_labels_on_the_lanes() {
    same_labels_on_the_lanes(8);
}

/// All 240 thesis runs and all 264 map runs (`cargo test --release --test ensemble --
/// --ignored`; `spinx reproduce`, byte-identical, covers every shipped sweep).
#[test]
#[ignore]
fn every_thesis_run_and_map_run_gets_the_same_labels_on_the_lanes() {
    same_labels_on_the_lanes(1);
}

#[test]
fn simd_modes_parse_and_name_the_accepted_ones() {
    use spinx::sim::ensemble::Simd;
    for m in Simd::ALL {
        assert_eq!(m.name().parse::<Simd>(), Ok(m));
    }
    assert_eq!("AVX-512".parse::<Simd>(), Ok(Simd::Avx512));
    let e = "sse".parse::<Simd>().unwrap_err();
    assert!(
        e.contains("`sse`") && e.contains("off, auto, avx2, avx512"),
        "{e}"
    );
    // Off is always the scalar path, with nothing to say.
    assert_eq!(Kernel::detect(Simd::Off), (Kernel::Scalar, None));
    // A kernel the CPU lacks falls back, saying so; one it has runs silently.
    for (mode, kernel) in [
        (Simd::Avx2, Kernel::Avx2x4),
        (Simd::Avx512, Kernel::Avx512x8),
    ] {
        let (got, notice) = Kernel::detect(mode);
        assert_eq!(
            got == kernel,
            notice.is_none(),
            "{mode}: {got:?} {notice:?}"
        );
    }
}

//! Steady spins (MODEL.md section 11) held against the simulation of the same model: a stable
//! equilibrium is where the runs settle, and stays put when a run starts on it.

mod common;

use std::path::Path;

use spinx::explore::equilibria::plant_at;
use spinx::explore::scenario::Scenario;
use spinx::model::blending::Method;
use spinx::sim::initial::{InitialCondition, SpinSense};
use spinx::sim::run::{RunSpec, simulate};
use spinx::sim::spin::Mode;
use spinx::steady::continuation::{ContinuationSpec, continue_branch};
use spinx::steady::plant::Plant;
use spinx::steady::search::{Found, StartGrid, find_all};

fn scenario_run(name: &str) -> RunSpec {
    Scenario::load(Path::new(&format!("scenarios/{name}.toml")))
        .expect("shipped scenario loads")
        .runs[0]
        .clone()
}

fn plant(db: &spinx::model::database::Database, spec: &RunSpec) -> Plant {
    plant_at(db, spec, None, 0.0).expect("model builds")
}

fn stable(found: &[Found]) -> Vec<&Found> {
    found.iter().filter(|f| f.stable()).collect()
}

/// b32r2, b33r4 and b42r7 (ailerons with the spin) for HY-KAL and DIR: the simulated steep
/// nonoscillatory spin (60 s from the scenario's launch, statistics over the last 30 s) is a
/// stable equilibrium: |d alpha| <= 0.2 deg, |d Omega b/2V| <= 1%, |d V| <= 0.5%.
#[test]
fn the_simulated_steep_spin_is_a_stable_equilibrium() {
    let Some(db) = common::gtm() else { return };
    for name in ["b32r2", "b33r4", "b42r7"] {
        for method in [Method::Hykal, Method::Dir] {
            let mut spec = scenario_run(name);
            spec.aero.method = method;
            let model = spec.aero_model(db).unwrap();
            let sim = simulate(&model, &spec, 0).characteristics;
            assert_eq!(sim.mode, Mode::SteepNonoscillatory, "{name} {method:?}");
            let (sim_alpha, sim_w, sim_v) = (
                sim.mean_alpha_deg.unwrap(),
                sim.mean_spin_rate_hat.unwrap(),
                sim.mean_v_fps.unwrap(),
            );
            let p = Plant::new(model, &spec);
            let found = find_all(&p, &StartGrid::default()).found;
            let st = stable(&found);
            let e = st
                .iter()
                .min_by(|a, b| {
                    (a.spin.alpha_deg - sim_alpha)
                        .abs()
                        .total_cmp(&(b.spin.alpha_deg - sim_alpha).abs())
                })
                .unwrap_or_else(|| panic!("{name} {method:?}: no stable steady spin"));
            let da = e.spin.alpha_deg - sim_alpha;
            let dw = e.spin.spin_rate_hat / sim_w - 1.0;
            let dv = e.spin.v_fps / sim_v - 1.0;
            eprintln!(
                "{name} {method:?}: equilibrium alpha {:.3} Wb/2V {:.5} V {:.3}; simulated {:.3} {:.5} {:.3}",
                e.spin.alpha_deg, e.spin.spin_rate_hat, e.spin.v_fps, sim_alpha, sim_w, sim_v
            );
            assert!(da.abs() <= 0.2, "{name} {method:?}: d alpha {da}");
            assert!(dw.abs() <= 0.01, "{name} {method:?}: d Omega b/2V {dw}");
            assert!(dv.abs() <= 0.005, "{name} {method:?}: d V {dv}");
            // The same direction as the run.
            let right = sim.direction == Some(spinx::sim::spin::Direction::Right);
            assert_eq!(e.spin.direction == "right", right, "{name} {method:?}");
        }
    }
}

/// A run started on the stable steady spin (`[initial] type = "equilibrium"`) stays there:
/// alpha drifts less than 0.01 deg over 5 s.
#[test]
fn a_run_started_on_a_stable_equilibrium_stays_there() {
    let Some(db) = common::gtm() else { return };
    let mut spec = scenario_run("b32r2");
    spec.initial = InitialCondition::Equilibrium {
        alpha_deg: 20.0,
        direction: Some(SpinSense::Right),
        d_alpha_deg: 0.0,
        d_spin_rate_pct: 0.0,
        heading_deg: 0.0,
    };
    spec.duration_s = 5.0;
    spec.window_s = 5.0;
    spinx::steady::start::resolve_start(db, &mut spec).unwrap();
    let InitialCondition::Steady { alpha_deg: a0, .. } = spec.initial else {
        panic!("not resolved: {:?}", spec.initial)
    };
    let model = spec.aero_model(db).unwrap();
    let r = simulate(&model, &spec, 1);
    let drift = r
        .history
        .iter()
        .map(|h| (h.alpha_deg - a0).abs())
        .fold(0.0, f64::max);
    assert!(drift < 0.01, "alpha drifted {drift} deg from {a0}");
    assert!(r.history.len() > 700);
}

/// A perturbed start on the stable steady spin returns to it; on the unstable one near 41 deg
/// it leaves.
#[test]
fn a_perturbed_stable_equilibrium_returns_and_an_unstable_one_leaves() {
    let Some(db) = common::gtm() else { return };
    let base = scenario_run("b32r2");
    let run_from = |alpha: f64, d_alpha: f64| {
        let mut spec = base.clone();
        spec.initial = InitialCondition::Equilibrium {
            alpha_deg: alpha,
            direction: Some(SpinSense::Right),
            d_alpha_deg: d_alpha,
            d_spin_rate_pct: 0.0,
            heading_deg: 0.0,
        };
        spec.duration_s = 20.0;
        spec.window_s = 5.0;
        spinx::steady::start::resolve_start(db, &mut spec).unwrap();
        let model = spec.aero_model(db).unwrap();
        simulate(&model, &spec, 0).characteristics
    };
    let back = run_from(21.0, 1.0);
    assert!(
        (back.mean_alpha_deg.unwrap() - 20.95).abs() < 0.1,
        "{back:?}"
    );
    assert!(back.rms_alpha_deg.unwrap() < 0.05, "{back:?}");
    // From the unstable focus at 40.8 deg the run leaves (here, for the stable steep spin).
    let away = run_from(41.0, 0.5);
    let left = away.mean_alpha_deg.is_none_or(|a| (a - 41.3).abs() > 2.0)
        || away.rms_alpha_deg.is_none_or(|r| r > 1.0);
    assert!(left, "{away:?}");
}

/// The rudder-only runs' oscillatory spin (alpha ~35 deg) circles an unstable steady spin near
/// 41-43 deg whose instability is a complex pair: a Hopf candidate, the limit cycle of thesis
/// 4.3.1, not a stable equilibrium.
#[test]
fn the_oscillatory_spin_surrounds_an_unstable_focus() {
    let Some(db) = common::gtm() else { return };
    for name in ["b29r11", "b36r9"] {
        let spec = scenario_run(name);
        let p = plant(db, &spec);
        let found = find_all(&p, &StartGrid::default()).found;
        let near: Vec<&Found> = found
            .iter()
            .filter(|f| f.spin.direction == "left" && (30.0..50.0).contains(&f.spin.alpha_deg))
            .collect();
        assert!(!near.is_empty(), "{name}: no steady spin at 30-50 deg");
        for f in near {
            let st = f.stability.as_ref().unwrap();
            assert!(!st.stable, "{name}: {f:?}");
            assert!(
                st.departures.iter().any(|d| d.kind == "oscillatory"),
                "{name}: {:?}",
                st.departures
            );
        }
    }
}

/// b32r2 over with-spin aileron: the stable steep branch folds, at a deflection below the
/// smallest one at which the shipped sensitivity sweep reached the steep spin (a launch cannot
/// reach a steady spin that does not exist), and the continuation follows it around the fold
/// onto the unstable (saddle) branch.
#[test]
fn the_steep_branch_folds_below_the_simulated_transition() {
    let Some(db) = common::gtm() else { return };
    let base = scenario_run("b32r2");
    let key = "controls.aileron_with_spin";
    let family = |l: f64| plant_at(db, &base, Some(key), l).map(std::sync::Arc::new);
    let p20 = family(20.0).unwrap();
    let found = find_all(&p20, &StartGrid::default()).found;
    let steep = stable(&found)[0];
    let t0 = std::time::Instant::now();
    let br = continue_branch(
        &family,
        steep.z,
        &ContinuationSpec {
            from: 20.0,
            to: 0.0,
            step: 0.2,
            max_points: 500,
        },
    );
    eprintln!(
        "{} points in {:?}: {}",
        br.points.len(),
        t0.elapsed(),
        br.end
    );
    let folds: Vec<_> = br
        .specials()
        .filter(|p| p.special == Some("fold"))
        .collect();
    assert_eq!(folds.len(), 1, "{:?}", br.end);
    let fold = folds[0].lambda;
    // The smallest deflection at which b32r2's launches reached the steep spin.
    let mut rdr = csv::Reader::from_path("results/aileron-sensitivity/results.csv").unwrap();
    let h = rdr.headers().unwrap().clone();
    let col = |n: &str| h.iter().position(|x| x == n).unwrap();
    let (cc, ck, cm) = (col("case"), col(key), col("mode"));
    let first_steep = rdr
        .records()
        .map(|r| r.unwrap())
        .filter(|r| r[cc].ends_with("/b32r2") && &r[cm] == "steep_nonoscillatory")
        .map(|r| r[ck].parse::<f64>().unwrap())
        .fold(f64::INFINITY, f64::min);
    eprintln!("fold at {fold:.3} deg; the sweep's first steep spin at {first_steep} deg");
    assert!(
        fold > 8.0 && fold <= first_steep,
        "fold {fold}, first steep {first_steep}"
    );
    // Stable before the fold, unstable after it, back at 20 deg on the saddle.
    let i = br
        .points
        .iter()
        .position(|p| p.special == Some("fold"))
        .unwrap();
    assert!(br.points[..i].iter().all(|p| p.found.stable()));
    assert!(br.points[i + 1..].iter().all(|p| !p.found.stable()));
    let last = br.points.last().unwrap();
    assert_eq!(last.lambda, 20.0);
    assert!(last.found.spin.alpha_deg > steep.spin.alpha_deg + 5.0);
}

/// `--json`: one object per steady spin with the contract's fields.
#[test]
fn json_has_the_contract_fields() {
    if common::gtm().is_none() {
        return;
    }
    let (code, out, err) = common::spinx(&["equilibria", "scenarios/b32r2.toml", "--json"]);
    assert_eq!(code, 0, "{err}");
    let lines: Vec<serde_json::Value> = out
        .lines()
        .map(|l| serde_json::from_str(l).expect("one JSON object per line"))
        .collect();
    assert!(!lines.is_empty());
    for v in &lines {
        for k in [
            "alpha_deg",
            "beta_deg",
            "spin_rate_hat",
            "v_fps",
            "sec_per_turn",
            "p_deg_s",
            "q_deg_s",
            "r_deg_s",
            "stable",
            "eigenvalues",
            "residual",
        ] {
            assert!(v.get(k).is_some(), "{k} missing in {v}");
        }
        assert_eq!(v["eigenvalues"].as_array().unwrap().len(), 8);
        assert!(v["residual"].as_f64().unwrap() < 1e-9);
    }
    assert!(lines.iter().any(|v| v["stable"] == true));
}

/// Bad continuation requests are refused naming the flag; every key and range is checked
/// as sweep axes are.
#[test]
fn bad_continuations_are_refused() {
    if common::gtm().is_none() {
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().to_str().unwrap();
    let cases: [(&[&str], &str); 5] = [
        (
            &[
                "--continue",
                "controls.nose",
                "--from",
                "0",
                "--to",
                "1",
                "--step",
                "0.1",
            ],
            "unknown key `controls.nose`",
        ),
        (
            &[
                "--continue",
                "cg.x",
                "--from",
                "20",
                "--to",
                "20",
                "--step",
                "0.1",
            ],
            "give a range",
        ),
        (
            &[
                "--continue",
                "cg.x",
                "--from",
                "10",
                "--to",
                "20",
                "--step",
                "0",
            ],
            "--step",
        ),
        (
            &[
                "--continue",
                "aero.method",
                "--from",
                "0",
                "--to",
                "1",
                "--step",
                "0.5",
            ],
            "aero.method",
        ),
        (
            &[
                "--continue",
                "cg.x",
                "--from",
                "10",
                "--to",
                "20",
                "--step",
                "1e-9",
            ],
            "more than",
        ),
    ];
    for (args, want) in cases {
        let mut all = vec!["equilibria", "scenarios/b32r2.toml", "--out", out];
        all.extend_from_slice(args);
        let (code, _, err) = common::spinx(&all);
        assert_ne!(code, 0, "{args:?}");
        assert!(err.contains(want), "{args:?}: {err}");
        assert!(!err.contains("panicked"), "{err}");
    }
    // A continuation needs somewhere to write.
    let (code, _, err) = common::spinx(&[
        "equilibria",
        "scenarios/b32r2.toml",
        "--continue",
        "cg.x",
        "--from",
        "10",
        "--to",
        "20",
        "--step",
        "1",
    ]);
    assert_ne!(code, 0);
    assert!(err.contains("--out"), "{err}");
    assert!(
        std::fs::read_dir(dir.path()).unwrap().next().is_none(),
        "a refusal wrote files"
    );
}

/// No steady spin at all is an answer, not an error: exit 0, the starts tried said.
#[test]
fn no_equilibrium_is_said_with_the_starts() {
    if common::gtm().is_none() {
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    // 5000 lb on the 1/49 model's wing: every balance of weight and drag is far past the
    // 1000 ft/s limit.
    let text = std::fs::read_to_string("scenarios/b32r2.toml")
        .unwrap()
        .replace("preset = \"m2s2\"", "preset = \"m2s2\"\nweight_lb = 5000.0");
    let p = dir.path().join("heavy.toml");
    std::fs::write(&p, text).unwrap();
    let (code, out, err) = common::spinx(&["equilibria", p.to_str().unwrap()]);
    assert_eq!(code, 0, "{err}");
    assert!(err.contains("no steady spin found"), "{out}{err}");
    assert!(err.contains("248 starts: alpha 0-90 deg"), "{err}");
    let (code, out, err) = common::spinx(&["equilibria", p.to_str().unwrap(), "--json"]);
    assert_eq!(code, 0, "{err}");
    assert!(out.trim().is_empty(), "{out}");
}

/// Timings for the closing note (one thread; not asserted):
/// `cargo test --release --test equilibria timings -- --ignored --nocapture`.
#[test]
#[ignore]
fn timings() {
    let Some(db) = common::gtm() else { return };
    let base = scenario_run("b32r2");
    let p = plant(db, &base);
    let mut t = Vec::new();
    for _ in 0..20 {
        let t0 = std::time::Instant::now();
        let s = find_all(&p, &StartGrid::default());
        t.push(t0.elapsed().as_secs_f64());
        assert!(!s.found.is_empty());
    }
    t.sort_by(f64::total_cmp);
    eprintln!(
        "solve from all 248 starts: median {:.1} ms (min {:.1})",
        1e3 * t[10],
        1e3 * t[0]
    );
    let key = "controls.aileron_with_spin";
    let family = |l: f64| plant_at(db, &base, Some(key), l).map(std::sync::Arc::new);
    let found = find_all(&family(20.0).unwrap(), &StartGrid::default()).found;
    // The unstable focus near 41 deg: a branch without folds, 0.2 deg steps over 20 deg.
    let focus = found
        .iter()
        .find(|f| (35.0..45.0).contains(&f.spin.alpha_deg))
        .unwrap();
    let mut t = Vec::new();
    let mut n = 0;
    for _ in 0..10 {
        let t0 = std::time::Instant::now();
        let br = continue_branch(
            &family,
            focus.z,
            &ContinuationSpec {
                from: 20.0,
                to: 0.0,
                step: 0.2,
                max_points: 1000,
            },
        );
        t.push(t0.elapsed().as_secs_f64());
        n = br.points.len();
    }
    t.sort_by(f64::total_cmp);
    eprintln!(
        "continuation, {n} points: median {:.1} ms (min {:.1})",
        1e3 * t[5],
        1e3 * t[0]
    );
}

/// b32r2's low-alpha branch (the stable spiral near alpha 4 deg found at 0 deg of with-spin
/// aileron) turns back at 4.95 deg, at the static tables' alpha = 4 deg breakpoint: stable
/// before, a real eigenvalue past 0 after, though the tangents on either side of the corner do
/// not show the turn. The fold is marked there.
#[test]
fn a_fold_at_a_table_breakpoint_is_marked() {
    let Some(db) = common::gtm() else { return };
    let key = "controls.aileron_with_spin";
    let spec = scenario_run("b32r2");
    let family = |l: f64| plant_at(db, &spec, Some(key), l).map(std::sync::Arc::new);
    let p0 = family(0.0).unwrap();
    let found = find_all(&p0, &StartGrid::default()).found;
    let low = found
        .iter()
        .filter(|f| f.stable() && (f.spin.alpha_deg - 3.9).abs() < 0.5)
        .min_by(|a, b| a.spin.v_fps.total_cmp(&b.spin.v_fps))
        .expect("the stable spiral near alpha 4 deg at 0 deg of aileron");
    let br = continue_branch(
        &family,
        low.z,
        &ContinuationSpec {
            from: 0.0,
            to: 20.0,
            step: 0.2,
            max_points: 500,
        },
    );
    let folds: Vec<_> = br
        .specials()
        .filter(|p| p.special == Some("fold"))
        .collect();
    assert_eq!(folds.len(), 1, "{}", br.summary(""));
    let fold = folds[0];
    assert!((fold.lambda - 4.95).abs() < 0.02, "{}", br.summary(""));
    // Stable before the fold, unstable by a real eigenvalue after it.
    let i = br.points.iter().position(|p| p.special.is_some()).unwrap();
    assert!(br.points[i - 1].found.stable());
    let after = &br.points[i + 1].found;
    assert_eq!(after.stability.as_ref().unwrap().unstable_counts(), (1, 0));
}

/// The search finds steady spins at large sideslip: b25r4 (rudder only) has a saddle near
/// alpha 8.7 deg and beta 27.7 deg (one real unstable eigenvalue), which no start at beta 0
/// reaches (b29r11's twin, at 9.1 and 30.1 deg, is reached from one).
#[test]
fn the_search_finds_the_large_sideslip_saddle_of_a_rudder_only_run() {
    let Some(db) = common::gtm() else { return };
    let p = plant(db, &scenario_run("b25r4"));
    let found = find_all(&p, &StartGrid::default()).found;
    let saddle = found
        .iter()
        .find(|f| (f.spin.alpha_deg - 8.7).abs() < 1.0 && (f.spin.beta_deg - 27.7).abs() < 2.0)
        .expect("the saddle near alpha 8.7 deg, beta 27.7 deg");
    let st = saddle.stability.as_ref().unwrap();
    assert_eq!(st.unstable_counts(), (1, 0), "{st:?}");
    let level = StartGrid {
        beta_deg: Vec::new(),
        ..StartGrid::default()
    };
    let without = find_all(&p, &level).found;
    assert!(
        !without
            .iter()
            .any(|f| (f.spin.alpha_deg - 8.7).abs() < 1.0 && (f.spin.beta_deg - 27.7).abs() < 2.0),
        "a start at beta 0 reaches it too: the test no longer shows what the sideslip starts add"
    );
}

/// Issue 28: b29r11's stable equilibrium near alpha 4 deg is a spiral dive, and a run started on
/// it says so: the steady rotation's kind and the simulated mode agree (spiral_dive, not the
/// `none` of before, nor a "stable steady spin").
#[test]
fn the_low_alpha_stable_equilibrium_is_a_spiral_dive_and_so_is_a_run_started_on_it() {
    let Some(db) = common::gtm() else { return };
    let spec = scenario_run("b29r11");
    let found = find_all(&plant(db, &spec), &StartGrid::default()).found;
    let low = stable(&found)
        .into_iter()
        .find(|f| f.spin.alpha_deg < 12.0)
        .expect("a stable low-alpha steady rotation (results/equilibria: 4.1 deg)");
    assert_eq!(low.spin.kind(&spec.thresholds), "spiral_dive");
    let mut run = spec.clone();
    run.initial = InitialCondition::Equilibrium {
        alpha_deg: low.spin.alpha_deg,
        direction: None,
        d_alpha_deg: 0.0,
        d_spin_rate_pct: 0.0,
        heading_deg: 0.0,
    };
    spinx::steady::start::resolve_start(db, &mut run).unwrap();
    let c = simulate(&run.aero_model(db).unwrap(), &run, 0).characteristics;
    assert_eq!(c.mode, Mode::SpiralDive, "{c:?}");
    assert!(
        (c.mean_alpha_deg.unwrap() - low.spin.alpha_deg).abs() < 0.2,
        "{c:?}"
    );
}

#[test]
fn the_plant_memo_builds_each_recent_value_once_and_forgets_the_oldest() {
    use spinx::steady::plant::PlantMemo;
    let Some(db) = common::gtm() else { return };
    let spec = scenario_run("b32r2");
    let builds = std::sync::atomic::AtomicUsize::new(0);
    let memo = PlantMemo::new(|l: f64| {
        builds.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
        plant_at(db, &spec, Some("controls.aileron_with_spin"), l)
    });
    let count = || builds.load(std::sync::atomic::Ordering::Relaxed);
    let a = memo.get(12.0).unwrap();
    assert!(std::sync::Arc::ptr_eq(&a, &memo.get(12.0).unwrap()));
    assert_eq!(count(), 1);
    // The plant kept is the one a fresh build gives.
    let fresh = plant_at(db, &spec, Some("controls.aileron_with_spin"), 12.0).unwrap();
    assert_eq!(a.model.controls, fresh.model.controls);
    for (i, l) in (0..PlantMemo::<fn(f64) -> Result<Plant, String>>::KEEP).enumerate() {
        memo.get(13.0 + l as f64).unwrap();
        assert_eq!(count(), 2 + i);
    }
    // 12 was the oldest of KEEP + 1: built again.
    memo.get(12.0).unwrap();
    assert_eq!(
        count(),
        2 + PlantMemo::<fn(f64) -> Result<Plant, String>>::KEEP
    );
}

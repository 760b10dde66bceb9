//! The oscillatory spin as a periodic orbit (`spinx periodic`), held against the simulation of
//! the same model: the orbit's means are a long run's, a run started on a stable orbit stays
//! on it, the multipliers say how fast a perturbation decays, and the trivial multiplier tends
//! to 1 as the step is refined.

mod common;

use std::path::Path;

use spinx::explore::equilibria::plant_at;
use spinx::explore::periodic::{analyse_run, rules_of};
use spinx::explore::scenario::Scenario;
use spinx::sim::dynamics::{State, norm3, rk4_step};
use spinx::sim::run::{RunSpec, simulate};
use spinx::steady::attractor::{
    Analysis, Attractor, AttractorRules, dist, lyapunov, scaled as reduced,
};
use spinx::steady::periodic::Orbit;
use spinx::steady::plant::Plant;

fn scenario_run(name: &str) -> RunSpec {
    Scenario::load(Path::new(&format!("scenarios/{name}.toml")))
        .expect("shipped scenario loads")
        .runs[0]
        .clone()
}

fn analysis(db: &spinx::model::database::Database, name: &str, substeps: usize) -> Analysis {
    analyse_run(db, &scenario_run(name), &rules_of(Some(substeps)).unwrap()).unwrap()
}

/// b29r11's orbit (16 substeps), its plant, and the scales of its start (V, |omega|).
fn b29r11_orbit(db: &spinx::model::database::Database) -> (Orbit, Plant, f64, f64) {
    let o = analysis(db, "b29r11", 16).orbit.unwrap();
    let plant = plant_at(db, &scenario_run("b29r11"), None, 0.0).unwrap();
    let (v, w) = (o.start.speed(), norm3(o.start.omega));
    (o, plant, v, w)
}

/// The orbit's state after each of `periods` periods, integrated at the orbit's own step.
fn period_ends(plant: &Plant, o: &Orbit, start: State, periods: usize) -> Vec<State> {
    let loads = plant.loads();
    let steps = (o.period_s / o.step_s).round() as usize;
    let mut s = start;
    let mut out = Vec::new();
    for _ in 0..periods {
        for _ in 0..steps {
            s = rk4_step(&plant.body, &loads, &s, o.step_s);
        }
        out.push(s);
    }
    out
}

/// b29r11 (rudder only, HY-KAL): the orbit's mean alpha, Omega b/2V and V equal those of a
/// 90-s simulation from the scenario's launch over its last 60 s, taken over whole periods
/// (from the first upward crossing of the section to the last), to 0.01 deg, 1e-4 and
/// 0.01 ft/s.
#[test]
fn the_orbits_means_are_a_long_simulations() {
    let Some(db) = common::gtm() else { return };
    let a = analysis(db, "b29r11", 16);
    assert_eq!(a.attractor, Attractor::Periodic);
    let o = a.orbit.as_ref().expect("b29r11's orbit is solved");
    assert_eq!(o.returns, 1);
    assert!(o.stable, "{o:?}");
    let mut spec = scenario_run("b29r11");
    spec.duration_s = 90.0;
    let model = spec.aero_model(db).unwrap();
    let h = simulate(&model, &spec, 1).history;
    let tail = &h[h.len() - 9000..];
    let up: Vec<usize> = (1..tail.len())
        .filter(|&i| {
            tail[i - 1].alpha_deg < o.section_alpha_deg && tail[i].alpha_deg >= o.section_alpha_deg
        })
        .collect();
    let (i0, i1) = (up[0], *up.last().unwrap());
    let span = &tail[i0..i1];
    let mean = |f: &dyn Fn(&spinx::sim::run::HistoryRow) -> f64| {
        span.iter().map(f).sum::<f64>() / span.len() as f64
    };
    let (alpha, rate, v) = (
        mean(&|r| r.alpha_deg),
        mean(&|r| r.spin_rate_hat),
        mean(&|r| r.airspeed_fps),
    );
    eprintln!(
        "orbit: alpha {:.4} deg, Omega b/2V {:.6}, V {:.4} ft/s; simulation over {} periods: \
         {alpha:.4}, {rate:.6}, {v:.4}",
        o.alpha_mean_deg,
        o.spin_rate_hat,
        o.v_fps,
        up.len() - 1
    );
    assert!((o.alpha_mean_deg - alpha).abs() < 0.01);
    assert!((o.spin_rate_hat - rate).abs() < 1e-4);
    assert!((o.v_fps - v).abs() < 0.01);
    // And the period is the simulation's mean time between returns.
    let period = (i1 - i0) as f64 * spec.dt_s / (up.len() - 1) as f64;
    assert!((o.period_s - period).abs() < 2.0 * spec.dt_s / (up.len() - 1) as f64);
}

/// A run started on b29r11's stable orbit stays on it: its state after each of 34 periods
/// (20 s) is within 1e-3 of the orbit's start (scaled reduced state).
#[test]
fn a_run_started_on_a_stable_orbit_stays_on_it() {
    let Some(db) = common::gtm() else { return };
    let (o, plant, v, w) = b29r11_orbit(db);
    let z0 = reduced(&o.start, v, w);
    let periods = (20.0 / o.period_s).ceil() as usize;
    let worst = period_ends(&plant, &o, o.start, periods)
        .iter()
        .map(|s| dist(&reduced(s, v, w), &z0))
        .fold(0.0, f64::max);
    eprintln!("{periods} periods: largest distance from the orbit {worst:.2e}");
    assert!(worst < 1e-3, "{worst}");
}

/// The section returns of a trajectory from `start` over `periods` of the orbit, integrated at
/// the orbit's step: the scaled reduced state where alpha crosses the section upward.
fn returns(
    plant: &Plant,
    o: &Orbit,
    start: State,
    periods: usize,
    v: f64,
    w: f64,
) -> Vec<[f64; 9]> {
    let loads = plant.loads();
    let steps = (o.period_s / o.step_s).round() as usize * periods;
    let mut s = start;
    let mut out = Vec::new();
    let mut alpha = s.aero_state().flow.alpha_deg;
    for _ in 0..steps {
        let n = rk4_step(&plant.body, &loads, &s, o.step_s);
        let an = n.aero_state().flow.alpha_deg;
        if alpha < o.section_alpha_deg && an >= o.section_alpha_deg {
            let f = (o.section_alpha_deg - alpha) / (an - alpha);
            let (za, zb) = (reduced(&s, v, w), reduced(&n, v, w));
            out.push(std::array::from_fn(|j| za[j] + f * (zb[j] - za[j])));
        }
        (s, alpha) = (n, an);
    }
    out
}

/// The multipliers say how fast a perturbation of b29r11's orbit dies out. On the section,
/// the distance of the m-th return from the orbit's point decays as |mu_max|^m once the
/// dominant pair (0.74; the next is 0.69) leads: fitted over returns 10-30, the decay per
/// return lies within 10% of |mu_max|.
#[test]
fn a_perturbation_of_the_orbit_decays_at_the_rate_of_its_multipliers() {
    let Some(db) = common::gtm() else { return };
    let (o, plant, v, w) = b29r11_orbit(db);
    let z0 = reduced(&o.start, v, w);
    let mut p = o.start;
    p.vel[1] += 1e-3 * v;
    p.omega[0] += 1e-3 * w;
    let d: Vec<f64> = returns(&plant, &o, p, 32, v, w)
        .iter()
        .map(|z| dist(z, &z0))
        .collect();
    // Least squares slope of ln d over returns 10..30.
    let pts: Vec<(f64, f64)> = (10..30).map(|m| (m as f64, d[m].ln())).collect();
    let n = pts.len() as f64;
    let (sx, sy) = pts.iter().fold((0.0, 0.0), |(a, b), (x, y)| (a + x, b + y));
    let (mx, my) = (sx / n, sy / n);
    let slope = pts.iter().map(|(x, y)| (x - mx) * (y - my)).sum::<f64>()
        / pts.iter().map(|(x, _)| (x - mx) * (x - mx)).sum::<f64>();
    let rate = slope.exp();
    eprintln!(
        "decay per return {rate:.4}, |mu_max| {:.4}; distances {:?}",
        o.max_multiplier,
        &d[..12]
    );
    assert!(
        (rate / o.max_multiplier - 1.0).abs() < 0.1,
        "decay {rate} vs {}",
        o.max_multiplier
    );
}

/// The trivial multiplier tends to 1 as the orbit's step is refined (2 -> 32 substeps), and
/// the orbit's means do not move by more than their stated accuracy.
#[test]
fn the_trivial_multiplier_tends_to_one_as_the_step_is_refined() {
    let Some(db) = common::gtm() else { return };
    let coarse = analysis(db, "b29r11", 2).orbit.unwrap();
    let fine = analysis(db, "b29r11", 32).orbit.unwrap();
    eprintln!(
        "|mu1 - 1|: {:.2e} at 2 substeps, {:.2e} at 32",
        coarse.trivial_multiplier_error, fine.trivial_multiplier_error
    );
    assert!(fine.trivial_multiplier_error < 0.1 * coarse.trivial_multiplier_error);
    assert!((fine.alpha_mean_deg - coarse.alpha_mean_deg).abs() < 1e-3);
    assert!((fine.max_multiplier - coarse.max_multiplier).abs() < 1e-3);
}

/// b34r7 (rudder 15, HY-KAL) repeats only after three section returns: its returns one apart
/// do not close, three apart they do, and the orbit solved spans three turns of alpha.
#[test]
fn a_period_three_orbit_is_told_from_its_returns() {
    let Some(db) = common::gtm() else { return };
    let a = analysis(db, "b34r7", 16);
    assert_eq!(a.attractor, Attractor::Periodic);
    let o = a.orbit.as_ref().unwrap();
    assert_eq!(o.returns, 3, "{a:?}");
    assert!(o.stable);
    assert!(a.evidence.return_spread.unwrap() < AttractorRules::default().close_tol);
}

/// The largest Lyapunov exponent by Benettin's method: on b32r2's stable steep spin it is the
/// largest real part of the steady spin's eigenvalues (the linearization's slowest decay),
/// within 0.01 /s; on b29r11's periodic orbit it is 0 within 0.02 /s.
#[test]
fn the_lyapunov_exponent_is_the_slowest_decay_of_a_steady_spin_and_zero_on_an_orbit() {
    let Some(db) = common::gtm() else { return };
    let spec = scenario_run("b32r2");
    let a = analysis(db, "b32r2", 16);
    assert_eq!(a.attractor, Attractor::Steady);
    let plant = plant_at(db, &spec, None, 0.0).unwrap();
    let found = spinx::steady::search::find_all(&plant, &Default::default()).found;
    let steep = found
        .iter()
        .filter(|f| f.stable())
        .min_by(|a, b| {
            (a.spin.alpha_deg - 21.0)
                .abs()
                .total_cmp(&(b.spin.alpha_deg - 21.0).abs())
        })
        .unwrap();
    let s = spinx::steady::equilibrium::state(&steep.z, plant.b_ft());
    let max_re = steep.stability.as_ref().unwrap().max_re();
    let l = lyapunov(&plant, s, spec.dt_s, 60.0, s.speed(), norm3(s.omega)).unwrap();
    eprintln!("steep spin: Lyapunov {l:.4} /s, largest real part {max_re:.4} /s");
    assert!((l - max_re).abs() < 0.01);

    let spec = scenario_run("b29r11");
    let o = analysis(db, "b29r11", 16).orbit.unwrap();
    let plant = plant_at(db, &spec, None, 0.0).unwrap();
    let l = lyapunov(
        &plant,
        o.start,
        spec.dt_s,
        60.0,
        o.start.speed(),
        norm3(o.start.omega),
    )
    .unwrap();
    eprintln!("b29r11's orbit: Lyapunov {l:.4} /s");
    assert!(l.abs() < 0.02);
}

/// `spinx periodic --json` prints one object per run with the contract's fields, and
/// `--out` writes periodic.csv.
#[test]
fn periodic_json_carries_the_contracts_fields() {
    let Some(_) = common::gtm() else { return };
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().to_str().unwrap();
    let (code, stdout, stderr) =
        common::spinx(&["periodic", "scenarios/b29r11.toml", "--json", "--out", out]);
    assert_eq!(code, 0, "{stderr}");
    let v: serde_json::Value = serde_json::from_str(stdout.trim()).unwrap();
    for k in [
        "case",
        "returns",
        "period_s",
        "alpha_min_deg",
        "alpha_mean_deg",
        "alpha_max_deg",
        "spin_rate_hat",
        "v_fps",
        "sec_per_turn",
        "direction",
        "multipliers",
        "trivial_multiplier_error",
        "stable",
        "residual",
        "attractor",
    ] {
        assert!(!v[k].is_null(), "{k} missing in {v}");
    }
    assert_eq!(v["attractor"], "periodic");
    assert_eq!(v["direction"], "left");
    let csv = std::fs::read_to_string(dir.path().join("periodic.csv")).unwrap();
    assert!(csv.starts_with("case,method,attractor,orbit,returns,period_s"));
    assert_eq!(csv.lines().count(), 2);
    let (code, _, stderr) =
        common::spinx(&["periodic", "scenarios/b29r11.toml", "--substeps", "0"]);
    assert_eq!(code, 2, "clap refuses a count of 0: {stderr}");
    assert!(stderr.contains("--substeps"), "{stderr}");
}

/// The section returns' distances from the orbit's point, for a run from the orbit's start
/// perturbed by 1e-4 (scaled) and integrated `periods` periods at the orbit's step.
fn perturbed_distances(plant: &Plant, o: &Orbit, periods: usize) -> Vec<f64> {
    let (v, w) = (o.start.speed(), norm3(o.start.omega));
    let z0 = reduced(&o.start, v, w);
    let mut p = o.start;
    p.vel[1] += 1e-4 * v;
    p.omega[0] += 1e-4 * w;
    returns(plant, o, p, periods, v, w)
        .iter()
        .map(|z| dist(z, &z0))
        .collect()
}

/// b32r2's oscillatory spin continued over the with-spin aileron from 13.5 to 16 deg: a torus
/// bifurcation (a complex pair of multipliers leaving the unit circle) lies between 14 and 15.3
/// deg, where the simulations change from the period-1 oscillation to a period-4 one. On each
/// side, 0.3 deg away, the orbit's stability flag is what a run started 1e-4 from it does over
/// 60 periods: the stable orbit's returns close in, the unstable one's move away.
#[test]
fn the_cycle_branch_locates_a_torus_bifurcation_that_simulations_confirm() {
    let Some(db) = common::gtm() else { return };
    let key = "controls.aileron_with_spin";
    let spec = scenario_run("b32r2");
    let mut start = spec.clone();
    spinx::explore::axes::apply(&mut start, key, &spinx::explore::axes::AxisValue::Num(13.5))
        .unwrap();
    let a = analyse_run(db, &start, &AttractorRules::default()).unwrap();
    let orbit = a
        .orbit
        .expect("b32r2 at 13.5 deg has a periodic oscillatory spin");
    assert_eq!(orbit.returns, 1);
    let family = |l: f64| plant_at(db, &spec, Some(key), l).map(std::sync::Arc::new);
    let branch = spinx::steady::cycles::continue_cycle(
        &family,
        &orbit,
        &spinx::steady::cycles::CycleSpec::over(13.5, 16.0, 0.5, 60),
    );
    eprintln!("{}", branch.summary(" deg"));
    let torus: Vec<_> = branch
        .specials()
        .filter(|p| p.special == Some("torus"))
        .collect();
    assert_eq!(torus.len(), 1, "{}", branch.summary(" deg"));
    let at = torus[0].lambda;
    assert!((14.0..15.3).contains(&at), "torus at {at}");
    for (side, want_stable) in [(at - 0.3, true), (at + 0.3, false)] {
        let p = branch
            .points
            .iter()
            .filter(|p| p.special.is_none())
            .min_by(|a, b| (a.lambda - side).abs().total_cmp(&(b.lambda - side).abs()))
            .unwrap();
        assert_eq!(p.orbit.stable, want_stable, "at {}", p.lambda);
        let plant = plant_at(db, &spec, Some(key), p.lambda).unwrap();
        let d = perturbed_distances(&plant, &p.orbit, 60);
        let (first, last) = (
            d[2..6].iter().sum::<f64>(),
            d[d.len() - 4..].iter().sum::<f64>(),
        );
        eprintln!(
            "aileron {:.3}: max |mu| {:.4}, returns' distance {first:.2e} -> {last:.2e}",
            p.lambda, p.orbit.max_multiplier
        );
        assert_eq!(last < first, want_stable, "at {}", p.lambda);
    }
}

/// The speed of the orbit computations (a measurement, not a limit): one orbit solve from
/// b29r11's launch (the 60-s simulation, the section returns, shooting), and b32r2's period-1
/// cycle branch over with-spin aileron 0 -> 14 deg in steps of 0.14 (about 100 points). Run it
/// optimized:
/// `cargo test --release --test periodic speed_of_orbits_and_cycle_continuation -- --ignored --nocapture`.
#[test]
#[ignore]
fn speed_of_orbits_and_cycle_continuation() {
    let Some(db) = common::gtm() else { return };
    let spec = scenario_run("b29r11");
    let rules = AttractorRules::default();
    let t0 = std::time::Instant::now();
    let n = 5;
    for _ in 0..n {
        let a = analyse_run(db, &spec, &rules).unwrap();
        assert!(a.orbit.is_some());
    }
    let per = t0.elapsed().as_secs_f64() / n as f64;
    // The same on one core: the shooting's perturbed trajectories are the only parallel part.
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(1)
        .build()
        .unwrap();
    let t1 = std::time::Instant::now();
    pool.install(|| analyse_run(db, &spec, &rules).unwrap());
    let one = t1.elapsed().as_secs_f64();
    eprintln!(
        "b29r11: simulation and orbit solve {per:.3} s ({} threads), {one:.3} s on one thread",
        rayon::current_num_threads()
    );
    let key = "controls.aileron_with_spin";
    let b32 = scenario_run("b32r2");
    let mut start = b32.clone();
    spinx::explore::axes::apply(&mut start, key, &spinx::explore::axes::AxisValue::Num(0.0))
        .unwrap();
    let orbit = analyse_run(db, &start, &rules).unwrap().orbit.unwrap();
    let family = |l: f64| plant_at(db, &b32, Some(key), l).map(std::sync::Arc::new);
    let t2 = std::time::Instant::now();
    let branch = spinx::steady::cycles::continue_cycle(
        &family,
        &orbit,
        &spinx::steady::cycles::CycleSpec::over(0.0, 14.0, 0.14, 400),
    );
    eprintln!(
        "b32r2 cycle branch: {} points in {:.2} s ({}): {}",
        branch.points.len(),
        t2.elapsed().as_secs_f64(),
        rayon::current_num_threads(),
        branch.summary(" deg")
    );
}

/// `--cycles-at` outside the continuation's range is refused, naming the flag, before anything
/// is computed; `--no-cycles` and `--cycles-at` need `--continue`.
#[test]
fn cycle_flags_outside_a_continuation_are_refused() {
    let Some(_) = common::gtm() else { return };
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().to_str().unwrap();
    let (code, _, stderr) = common::spinx(&[
        "equilibria",
        "scenarios/b32r2.toml",
        "--continue",
        "controls.aileron_with_spin",
        "--from",
        "0",
        "--to",
        "1",
        "--step",
        "0.5",
        "--cycles-at",
        "5",
        "--out",
        out,
    ]);
    assert_eq!(code, 1);
    assert!(stderr.contains("--cycles-at 5"), "{stderr}");
    for flag in [&["--no-cycles"][..], &["--cycles-at", "3"][..]] {
        let mut args = vec!["equilibria", "scenarios/b32r2.toml"];
        args.extend(flag);
        let (code, _, stderr) = common::spinx(&args);
        assert_eq!(code, 2, "{flag:?}: {stderr}");
        assert!(stderr.contains("--continue"), "{stderr}");
    }
}

/// `spinx sweep SCENARIO --out OUT --backend cpu --quiet`, which must succeed.
fn sweep_on_the_cpu(scenario: &Path, out: &Path) {
    let (code, _, stderr) = common::spinx(&[
        "sweep",
        scenario.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
        "--backend",
        "cpu",
        "--quiet",
    ]);
    assert_eq!(code, 0, "{stderr}");
}

/// `[sweep] attractor = true` (issue 26, item 4): each spin's row says what it settles into,
/// as `spinx periodic` says for the same run: b32r2 from the periodic scenario's launch reaches
/// the period-1 orbit at 0 deg of with-spin aileron, the period-4 orbit of the isola at 15,
/// and the steady steep spin at 20. Without the option the columns are not there.
#[test]
fn the_attractor_column_says_what_each_run_settles_into() {
    let Some(db) = common::gtm() else { return };
    let dir = tempfile::tempdir().unwrap();
    let base = std::fs::read_to_string("scenarios/periodic-b32r2.toml").unwrap();
    let sweep = "\n[sweep]\nattractor = true\n[[sweep.axis]]\nkey = \"controls.aileron_with_spin\"\nvalues = [0.0, 15.0, 20.0]\n";
    let scenario = dir.path().join("s.toml");
    std::fs::write(&scenario, format!("{base}{sweep}")).unwrap();
    let out = dir.path().join("out");
    sweep_on_the_cpu(&scenario, &out);
    let mut r = csv::Reader::from_path(out.join("results.csv")).unwrap();
    let h = r.headers().unwrap().clone();
    let col = |name: &str| h.iter().position(|c| c == name).unwrap();
    let (att, ret) = (col("attractor"), col("returns"));
    let got: Vec<(String, String)> = r
        .records()
        .map(|x| {
            let x = x.unwrap();
            (x[att].to_owned(), x[ret].to_owned())
        })
        .collect();
    let want = [("periodic", "1"), ("periodic", "4"), ("steady", "")];
    assert_eq!(
        got.iter()
            .map(|(a, k)| (a.as_str(), k.as_str()))
            .collect::<Vec<_>>(),
        want
    );
    // The same runs as `spinx periodic` classifies them.
    let spec = Scenario::load(&scenario).unwrap().runs[0].clone();
    for (value, (a, k)) in [0.0, 15.0, 20.0].iter().zip(&got) {
        let mut s = spec.clone();
        spinx::explore::axes::apply(
            &mut s,
            "controls.aileron_with_spin",
            &spinx::explore::axes::AxisValue::Num(*value),
        )
        .unwrap();
        let an = analyse_run(db, &s, &AttractorRules::default()).unwrap();
        assert_eq!(an.attractor.name(), a, "at {value}");
        assert_eq!(
            an.orbit.map_or(String::new(), |o| o.returns.to_string()),
            *k,
            "at {value}"
        );
    }
    // Without the option, no such columns.
    std::fs::write(
        &scenario,
        format!("{base}{}", sweep.replace("attractor = true\n", "")),
    )
    .unwrap();
    let out2 = dir.path().join("out2");
    sweep_on_the_cpu(&scenario, &out2);
    let text = std::fs::read_to_string(out2.join("results.csv")).unwrap();
    assert!(!text.lines().next().unwrap().contains("attractor"));
}

/// Where a bifurcation of cycles is located, against the step (a measurement, with a check):
/// b32r2's period-1 orbit continued from 13.5 deg of with-spin aileron at 2, 4, 8, 16 and 32
/// substeps of the run's step; the torus bifurcation's location and the trivial multiplier's
/// error there. The tables are piecewise linear, so RK4 loses order where a step straddles a
/// breakpoint; the location must still settle as the step is halved, within 0.02 deg from 4
/// substeps on (the boundaries' default, `BOUNDARY_SUBSTEPS`) of the 32-substep value. Run it
/// optimized:
/// `cargo test --release --test periodic bifurcation_location_against_the_step -- --ignored --nocapture`.
#[test]
#[ignore]
fn bifurcation_location_against_the_step() {
    let Some(db) = common::gtm() else { return };
    let key = "controls.aileron_with_spin";
    let spec = scenario_run("b32r2");
    let mut start = spec.clone();
    spinx::explore::axes::apply(&mut start, key, &spinx::explore::axes::AxisValue::Num(13.5))
        .unwrap();
    let family = |l: f64| plant_at(db, &spec, Some(key), l).map(std::sync::Arc::new);
    let mut found = Vec::new();
    for substeps in [2, 4, 8, 16, 32] {
        let t0 = std::time::Instant::now();
        let a = analyse_run(db, &start, &rules_of(Some(substeps)).unwrap()).unwrap();
        let orbit = a.orbit.expect("a periodic oscillatory spin at 13.5 deg");
        let branch = spinx::steady::cycles::continue_cycle(
            &family,
            &orbit,
            &spinx::steady::cycles::CycleSpec::over(13.5, 16.0, 0.5, 60),
        );
        let torus = branch
            .specials()
            .find(|p| p.special == Some("torus"))
            .expect("a torus bifurcation");
        eprintln!(
            "{substeps:>2} substeps (1/{:.0} s): torus at {:.5} deg, |mu1 - 1| there {:.2e}, \
             at the start {:.2e} ({:.2} s)",
            1.0 / orbit.step_s,
            torus.lambda,
            torus.orbit.trivial_multiplier_error,
            orbit.trivial_multiplier_error,
            t0.elapsed().as_secs_f64()
        );
        found.push((substeps, torus.lambda));
    }
    let finest = found.last().unwrap().1;
    for (substeps, at) in &found[1..] {
        assert!(
            (at - finest).abs() < 0.02,
            "{substeps} substeps: torus at {at}, {finest} at 32"
        );
    }
}

/// `[initial] type = "periodic"` (issue 26, item 8): b29r11 started on the orbit its launch
/// reaches, half a period past the section. Planned, the start is a point of that orbit: the
/// orbit integrated from it for the other half of its period comes back to the section crossing
/// within 1e-6 (scaled reduced state). The run from it at the run's own step stays within 1e-3
/// of the orbit's section point at every section return for 20 s. A phase outside 0..1 is
/// refused naming initial.phase and its line, and a launch that reaches no orbit is a
/// `no_start` row of a sweep, saying why.
#[test]
fn a_periodic_start_begins_on_the_orbit_at_its_phase() {
    let Some(db) = common::gtm() else { return };
    let text = std::fs::read_to_string("scenarios/b29r11.toml").unwrap();
    let periodic = text.replace("type = \"launch\"", "type = \"periodic\"\nphase = 0.5");
    assert_ne!(periodic, text, "b29r11.toml has a launch");
    let sc = Scenario::parse(Path::new("p.toml"), &periodic).unwrap();
    let mut spec = sc.runs[0].clone();
    // Solved over the scenario's 60 s (the section is that window's mean alpha, as for
    // `b29r11_orbit`), then run for 20 s.
    spinx::steady::start::resolve_start(db, &mut spec).unwrap();
    spec.duration_s = 20.0;
    assert_eq!(spec.initial.kind(), "on_orbit");
    let (o, plant, v, w) = b29r11_orbit(db);
    let s0 = spec.initial.state().unwrap();
    // The other half period at the orbit's step brings it back to the orbit's start.
    let loads = plant.loads();
    let steps = (o.period_s / o.step_s).round() as usize;
    let mut s = s0;
    for _ in 0..steps - (0.5 * steps as f64).round() as usize {
        s = rk4_step(&plant.body, &loads, &s, o.step_s);
    }
    let back = dist(&reduced(&s, v, w), &reduced(&o.start, v, w));
    // And the run at its own step stays on it.
    let mut s = s0;
    let z0 = reduced(&o.start, v, w);
    let mut worst: f64 = 0.0;
    let mut prev_alpha = s.aero_state().flow.alpha_deg;
    let mut crossings = 0;
    for _ in 0..spec.steps() {
        let next = rk4_step(&plant.body, &loads, &s, spec.dt_s);
        let a = next.aero_state().flow.alpha_deg;
        if prev_alpha < o.section_alpha_deg && a >= o.section_alpha_deg {
            let f = (o.section_alpha_deg - prev_alpha) / (a - prev_alpha);
            let (za, zb) = (reduced(&s, v, w), reduced(&next, v, w));
            let z: [f64; 9] = std::array::from_fn(|j| za[j] + f * (zb[j] - za[j]));
            worst = worst.max(dist(&z, &z0));
            crossings += 1;
        }
        prev_alpha = a;
        s = next;
    }
    eprintln!(
        "periodic start at phase 0.5: back on the orbit's start within {back:.2e}; {crossings} \
         section returns in 20 s at the run's step, within {worst:.2e} of the orbit's"
    );
    assert!(back < 1e-6, "{back}");
    assert!(
        crossings >= 30 && worst < 1e-3,
        "{crossings} returns, {worst}"
    );
    // A phase outside 0..1, refused at its line.
    let bad = periodic.replace("phase = 0.5", "phase = 1.5");
    let e = Scenario::parse(Path::new("p.toml"), &bad)
        .unwrap_err()
        .to_string();
    let line = bad.lines().position(|l| l.starts_with("phase")).unwrap() + 1;
    assert!(
        e.contains("initial.phase") && e.contains(&format!("p.toml:{line}:")),
        "{e}"
    );
    // A launch that reaches no orbit (b32r2's steep spin at 20 deg of aileron) is no start.
    let steep = std::fs::read_to_string("scenarios/b32r2.toml")
        .unwrap()
        .replace("type = \"launch\"", "type = \"periodic\"");
    let mut spec = Scenario::parse(Path::new("s.toml"), &steep).unwrap().runs[0].clone();
    let why = spinx::steady::start::resolve_start(db, &mut spec).unwrap_err();
    assert!(why.contains("reaches no periodic orbit (steady"), "{why}");
}

/// `spinx boundaries` (issue 26, item 5) on b32r2's CG map at CG 15% only, along the with-spin
/// aileron from 10 to 17 deg: its steep-spin fold is the one `spinx equilibria --continue`
/// locates (12.222 deg, `results/periodic/summary.md`) and its torus bifurcation of the
/// period-1 orbit the one the 16-substep continuation locates (14.652 deg), within 0.02 deg at
/// the boundaries' 4 substeps. Drawn over the committed refined map's CG-15 row, every
/// boundary cell is counted once, and none is unexplained.
#[test]
fn boundaries_locate_the_fold_and_the_torus_and_explain_the_map_row() {
    let Some(db) = common::gtm() else { return };
    let dir = tempfile::tempdir().unwrap();
    let text = std::fs::read_to_string("scenarios/map-cg-aileron-b32r2.toml").unwrap();
    let start = text.find("[[sweep.axis]]\nkey = \"cg.x\"").unwrap();
    let end = text[start..]
        .find("[[sweep.axis]]\nkey = \"initial")
        .unwrap()
        + start;
    let small = format!(
        "{}[[sweep.axis]]\nkey = \"cg.x\"\nvalues = [15.0]\n\n[[sweep.axis]]\nkey = \
         \"controls.aileron_with_spin\"\nstart = 10.0\nstop = 17.0\nstep = 0.5\n\n{}",
        &text[..start],
        &text[end..]
    );
    // One CG: no refinement.
    let small = small.replace("[sweep.refine]\nlevels = 3\n", "");
    let path = dir.path().join("cg15.toml");
    std::fs::write(&path, &small).unwrap();
    let sc = Scenario::load(&path).unwrap();
    let req = spinx::explore::boundaries::BoundariesRequest {
        scenario: path.clone(),
        along: "controls.aileron_with_spin".into(),
        over: "cg.x".into(),
        out: dir.path().join("b"),
        ..Default::default()
    };
    let out = spinx::explore::boundaries::boundaries_in(&req, &sc, db).unwrap();
    let find = |object: &str, special: &str| -> Vec<f64> {
        out.boundaries
            .iter()
            .filter(|b| b.object == object && b.special == special)
            .map(|b| b.along)
            .collect()
    };
    // The fold lies on the static tables' alpha = 26 deg breakpoint: the continuation from
    // 17 deg may lose the branch at its corner instead of turning (an `end`).
    let folds = [find("steady", "fold"), find("steady", "end")].concat();
    let tori = find("cycle", "torus");
    eprintln!("boundaries at CG 15: steady folds {folds:?}, tori {tori:?}");
    assert!(folds.iter().any(|f| (f - 12.222).abs() < 1e-3), "{folds:?}");
    assert!(tori.iter().any(|t| (t - 14.652).abs() < 0.02), "{tori:?}");
    // Over the map's CG-15 row.
    let png = dir.path().join("row.png");
    let spec = spinx::plot::MapSpec {
        x: "controls.aileron_with_spin".into(),
        y: "cg.x".into(),
        color: "mode".into(),
        filters: vec![("cg.x".into(), "15".into())],
        bins: 16,
        max_levels: 64,
        title: None,
        direction: false,
        boundaries: vec![req.out.clone()],
    };
    let line = spinx::plot::draw_map(
        Path::new("results/map-cg-aileron-b32r2/results.csv"),
        &spec,
        &png,
    )
    .unwrap();
    eprintln!("{line}");
    let counts: Vec<usize> = line
        .split("boundary cells")
        .nth(1)
        .unwrap()
        .split(|c: char| !c.is_ascii_digit())
        .filter(|s| !s.is_empty())
        .map(|s| s.parse().unwrap())
        .collect();
    let total: usize = line
        .split(" boundary cells")
        .next()
        .unwrap()
        .rsplit(' ')
        .next()
        .unwrap()
        .parse()
        .unwrap();
    // near (pct), coexist (pct), past torus (pct), unexplained (pct)
    let (near, coexist, torus, unexplained) = (counts[0], counts[2], counts[4], counts[6]);
    assert!(total > 0);
    assert_eq!(near + coexist + torus + unexplained, total, "{line}");
    assert_eq!(unexplained, 0, "{line}");
    // Boundaries over other keys than the map's are refused, naming both.
    let e = spinx::plot::draw_map(
        Path::new("results/map-cg-aileron-b32r2/results.csv"),
        &spinx::plot::MapSpec {
            y: "initial.alpha_deg".into(),
            filters: vec![],
            ..spec
        },
        &png,
    )
    .unwrap_err()
    .to_string();
    assert!(
        e.contains("along controls.aileron_with_spin over cg.x") && e.contains("initial.alpha_deg"),
        "{e}"
    );
}

/// Branch switching at a smooth Hopf point (issue 26, item 3). b32r2's controls at CG 18%
/// (rudder -30, elevator 0, the CG map's): its spiral dive near alpha 4.3 deg loses stability
/// at a Hopf point near 0.34 deg of with-spin aileron, 0.3 deg of alpha from the nearest
/// breakpoint. The orbits born there obey the Hopf normal form r' = r (c1 (lambda - lambda_H)
/// + l1 r^2), the values by hand, not from spinx:
/// - the period tends to 2 pi / w of the pair at the Hopf point, and the parameter and the
///   period move as the square of the amplitude: the steps between the orbits of amplitude
///   0.05, 0.1 and 0.2 deg grow fourfold (within 25%);
/// - every other eigenvalue being stable, the orbits lie where the steady spin is stable and
///   are unstable (subcritical), or where it is unstable and are stable (supercritical).
#[test]
fn orbits_born_at_a_hopf_point_obey_the_normal_form() {
    use spinx::explore::axes::{AxisValue, apply};
    use spinx::steady::continuation::{ContinuationSpec, continue_branch};
    use spinx::steady::cycles::{CycleSpec, hopf_orbit};
    use spinx::steady::hopf::hopf_seed;
    use spinx::steady::search::{StartGrid, find_all};

    let Some(db) = common::gtm() else { return };
    let key = "controls.aileron_with_spin";
    let mut spec = scenario_run("periodic-b32r2");
    apply(&mut spec, "cg.x", &AxisValue::Num(18.0)).unwrap();
    let family = |l: f64| plant_at(db, &spec, Some(key), l).map(std::sync::Arc::new);
    let dive = find_all(&family(0.2).unwrap(), &StartGrid::default())
        .found
        .into_iter()
        .find(|f| (3.5..5.0).contains(&f.spin.alpha_deg) && f.stable())
        .expect("a stable spiral dive near alpha 4 deg at 0.2 deg of aileron");
    let cs = ContinuationSpec {
        from: 0.2,
        to: 0.6,
        step: 0.02,
        max_points: 200,
    };
    let branch = continue_branch(&family, dive.z, &cs);
    let h = branch
        .points
        .iter()
        .position(|p| p.special == Some("hopf"))
        .expect("the spiral dive's Hopf point");
    let hp = &branch.points[h];
    let lambda_h = hp.lambda;
    assert!((0.3..0.4).contains(&lambda_h), "Hopf point at {lambda_h}");
    // The side on which the steady spin is stable.
    let stable_below = branch.points[..h]
        .iter()
        .rev()
        .find(|p| p.special.is_none())
        .unwrap()
        .found
        .stable();
    let seed = hopf_seed(&family(lambda_h).unwrap(), &hp.found.z, lambda_h).unwrap();
    assert!(
        seed.growth < 1.0,
        "another eigenvalue is unstable: {}",
        seed.growth
    );
    let t_h = std::f64::consts::TAU / seed.omega_rad_s;
    let within = CycleSpec::over(0.0, 1.0, 0.05, 10);
    let orbits: Vec<_> = [0.05, 0.1, 0.2]
        .iter()
        .map(|&a| hopf_orbit(&family, &seed, a, 8.0 / spec.dt_s, &within).unwrap())
        .collect();
    for (o, a) in orbits.iter().zip([0.05, 0.1, 0.2]) {
        let range = o.orbit.alpha_max_deg - o.orbit.alpha_min_deg;
        assert!(
            (range / (2.0 * a) - 1.0).abs() < 0.1,
            "amplitude {a}: range {range}"
        );
        // Subcritical: beside the stable steady spins, and unstable; supercritical: the other
        // way round.
        let beside_stable = (o.lambda < lambda_h) == stable_below;
        assert_eq!(
            o.orbit.stable, !beside_stable,
            "amplitude {a} at {}: stable {}, the steady spin stable below {lambda_h}: \
             {stable_below}",
            o.lambda, o.orbit.stable
        );
    }
    let ratio = |f: &dyn Fn(usize) -> f64| (f(2) - f(1)) / (f(1) - f(0));
    let lambdas = ratio(&|i| orbits[i].lambda);
    let periods = ratio(&|i| orbits[i].orbit.period_s);
    println!(
        "Hopf at {lambda_h:.5}, T_H {t_h:.4} s; orbits at {:?}, periods {:?}: ratios {lambdas:.3} \
         and {periods:.3}",
        orbits.iter().map(|o| o.lambda).collect::<Vec<_>>(),
        orbits.iter().map(|o| o.orbit.period_s).collect::<Vec<_>>()
    );
    assert!(
        (lambdas / 4.0 - 1.0).abs() < 0.25,
        "parameter steps grow {lambdas}-fold"
    );
    assert!(
        (periods / 4.0 - 1.0).abs() < 0.25,
        "period steps grow {periods}-fold"
    );
    let t0 = orbits[0].orbit.period_s;
    assert!(
        (t0 / t_h - 1.0).abs() < 0.01,
        "period {t0} against 2 pi / w = {t_h}"
    );
}

/// The Hopf points single shooting cannot start a cycle branch from are refused, each with its
/// reason. b32r2's controls (rudder -30 deg): at CG 16.5% the spiral dive's Hopf point near
/// 3.74 deg of with-spin aileron sits on the static tables' alpha = 4 deg breakpoint (its pair
/// leaps across the axis, with real parts of opposite sign on either side); at CG 15% the
/// high-alpha spin's near 6.14 deg has a real eigenvalue of about 560 /s, which grows by e^200
/// over a period.
#[test]
fn hopf_points_single_shooting_cannot_take_are_refused_with_the_reason() {
    use spinx::explore::axes::{AxisValue, apply};
    use spinx::steady::continuation::{ContinuationSpec, continue_branch};
    use spinx::steady::hopf::hopf_seed;
    use spinx::steady::search::{StartGrid, find_all};

    let Some(db) = common::gtm() else { return };
    let key = "controls.aileron_with_spin";
    let cases = [
        (16.5, 3.5, 4.0, 3.5..5.0, "table breakpoint"),
        (15.0, 0.0, 6.3, 80.0..90.0, "multiple shooting"),
    ];
    for (cg, from, to, alphas, why) in cases {
        let mut spec = scenario_run("periodic-b32r2");
        apply(&mut spec, "cg.x", &AxisValue::Num(cg)).unwrap();
        let family = |l: f64| plant_at(db, &spec, Some(key), l).map(std::sync::Arc::new);
        let cs = ContinuationSpec {
            from,
            to,
            step: 0.25,
            max_points: 200,
        };
        let hopf = find_all(&family(from).unwrap(), &StartGrid::default())
            .found
            .into_iter()
            .filter(|f| alphas.contains(&f.spin.alpha_deg))
            .flat_map(|f| continue_branch(&family, f.z, &cs).points)
            .find(|p| p.special == Some("hopf"))
            .unwrap_or_else(|| panic!("CG {cg}: a Hopf point between {from} and {to}"));
        let err = hopf_seed(&family(hopf.lambda).unwrap(), &hopf.found.z, hopf.lambda)
            .expect_err("refused");
        assert!(err.contains(why), "CG {cg} at {}: {err}", hopf.lambda);
    }
}

/// The rudder map's small orbits at CG 25%, rudder 10 deg (orbits at 4 substeps, as
/// `spinx boundaries` solves them): from 20 deg of with-spin aileron the orbit (alpha range
/// about 1 deg) lies beside the steady spin it shrinks onto. Its branch is an isola that turns
/// at folds near 19.7 deg. A corrector that walks onto the steady spin ends it "shrunk onto a
/// steady spin" after three points instead: a chord method (each step on the last point's
/// Jacobian) did, and `spinx boundaries` then lost these folds.
#[test]
fn a_small_orbits_branch_is_followed_round_its_folds() {
    let Some(db) = common::gtm() else { return };
    let key = "controls.aileron_with_spin";
    let mut spec = scenario_run("map-rudder-aileron-fine");
    for (k, v) in [("controls.rudder", 10.0), ("cg.x", 25.0), (key, 20.0)] {
        spinx::explore::axes::apply(&mut spec, k, &spinx::explore::axes::AxisValue::Num(v))
            .unwrap();
    }
    let a = analyse_run(db, &spec, &rules_of(Some(4)).unwrap()).unwrap();
    let orbit = a
        .orbit
        .or(a.period_1)
        .expect("the launch reaches an orbit at 20 deg");
    let family = |l: f64| plant_at(db, &spec, Some(key), l).map(std::sync::Arc::new);
    let branch = spinx::steady::cycles::continue_cycle(
        &family,
        &orbit,
        &spinx::steady::cycles::CycleSpec::over(20.0, 0.0, 0.5, 200),
    );
    let summary = branch.summary(" deg");
    assert!(branch.end.starts_with("the branch closed"), "{summary}");
    assert!(
        branch
            .specials()
            .any(|p| p.special == Some("fold") && (19.6..19.8).contains(&p.lambda)),
        "{summary}"
    );
}

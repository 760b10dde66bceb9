//! Discovery on synthetic runs in which an effect of the catalog is hidden.

mod common;

use spinx::identify::discover::{Criterion, discover};
use spinx::identify::measure::{self, ReduceOptions, Run, SynthOptions};
use spinx::model::aero::Controls;
use spinx::model::blending::Method;
use spinx::model::effects::{Effects, StaticAsymmetry, Tether};
use spinx::sim::initial::InitialCondition;
use spinx::sim::run::RunSpec;

fn spec(controls: Controls, effects: Effects) -> RunSpec {
    let mut s = common::b29r11(20.0);
    s.name = "t".into();
    s.controls = controls;
    s.effects = effects;
    s
}

fn run_discover(s: &RunSpec, noise: &SynthOptions) -> spinx::identify::discover::Discovery {
    let db = common::gtm().unwrap();
    let (info, m, _) = measure::synthesize(db, s, noise).unwrap();
    let dir = tempfile::tempdir().unwrap();
    measure::write_run(dir.path(), &info, &m).unwrap();
    let run = Run::load(dir.path()).unwrap();
    let rows = measure::reduce(&run, &ReduceOptions::default()).unwrap();
    discover(
        db,
        &run,
        &rows,
        Method::Hykal,
        &ReduceOptions::default(),
        &Criterion::default(),
    )
    .unwrap()
}

#[test]
fn a_pull_whose_cx_and_cm_need_different_forces_is_not_a_clean_tether() {
    if common::gtm().is_none() {
        return;
    }
    // The thesis' puzzle: the Cm bias implies one force at the stated point, the CX bias
    // another. Here the true pull acts 1.2 ft above the CG, not at the stated 0.42 ft.
    let effects = Effects {
        tether: Some(Tether {
            rearward_lb: 0.3,
            down_lb: 0.0,
            arm_ft: 1.2,
        }),
        ..Default::default()
    };
    let noise = measure_noise();
    let d = run_discover(
        &spec(
            Controls {
                rudder: 30.0,
                ..Controls::default()
            },
            effects,
        ),
        &noise,
    );
    let tether = d
        .ranking
        .iter()
        .find(|c| c.effect.name() == "tether")
        .unwrap();
    eprintln!("found {}; tether: {:?}", d.effect, tether.rejected);
    assert_ne!(d.effect.name(), "tether");
    assert!(
        tether
            .rejected
            .as_deref()
            .is_some_and(|r| r.contains("not one tether"))
    );
}

#[test]
fn the_discover_command_writes_the_report_and_an_overlay_run_accepts() {
    if common::gtm().is_none() {
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    let sc = dir.path().join("t.toml");
    let text = std::fs::read_to_string(common::b29r11_scenario())
        .unwrap()
        .replace("duration_s = 60.0", "duration_s = 16.0")
        .replace("window_s = 30.0", "window_s = 8.0")
        + "\n[effects]\nrate_damping = 1.4\n";
    std::fs::write(&sc, text).unwrap();
    let run = dir.path().join("run");
    let (code, _, err) = common::spinx(&[
        "synth",
        sc.to_str().unwrap(),
        run.to_str().unwrap(),
        "--noise-free",
    ]);
    assert_eq!(code, 0, "{err}");
    let (code, out, err) = common::spinx(&["discover", run.to_str().unwrap(), "--method", "hykal"]);
    assert_eq!(code, 0, "{err}");
    assert!(out.contains("missing effect: rate_damping"), "{out}");
    let report: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(run.join("discover/report.json")).unwrap())
            .unwrap();
    for k in [
        "effect",
        "parameters",
        "criterion",
        "ranking",
        "rms_before",
        "rms_after",
        "spin_before",
        "spin_after",
        "spin_measured",
    ] {
        assert!(!report[k].is_null(), "report.json lacks {k}");
    }
    for axis in ["CL", "CD", "CY", "Cl", "Cm", "Cn"] {
        assert!(
            report["rms_after"][axis].as_f64().unwrap()
                <= report["rms_before"][axis].as_f64().unwrap() + 1e-12
        );
    }
    assert!(run.join("discover/report.md").is_file() && run.join("discover/after.png").is_file());
    // Two runs fitted together (here the same run twice, under two names): one report each.
    let twin = dir.path().join("twin");
    let (code, _, err) = common::spinx(&[
        "synth",
        sc.to_str().unwrap(),
        twin.to_str().unwrap(),
        "--noise-free",
    ]);
    assert_eq!(code, 0, "{err}");
    let both = dir.path().join("both");
    let (code, out, err) = common::spinx(&[
        "discover",
        run.to_str().unwrap(),
        twin.to_str().unwrap(),
        "--method",
        "hykal",
        "--out",
        both.to_str().unwrap(),
    ]);
    assert_eq!(code, 0, "{err}");
    // Several runs are a campaign: one fit, one report for all.
    assert!(out.contains("2 records, one fit: rate_damping"), "{out}");
    for f in ["campaign.md", "report.json", "effects.toml"] {
        assert!(both.join(f).is_file(), "{f}");
    }
    // `match` with the overlay: the mean RMS falls.
    let overlay = run.join("discover/effects.toml");
    let mean = |extra: &[&str]| -> f64 {
        let mut args = vec!["match", run.to_str().unwrap(), "--method", "hykal"];
        args.extend_from_slice(extra);
        let (code, out, err) = common::spinx(&args);
        assert_eq!(code, 0, "{err}");
        let line = out.lines().find(|l| l.starts_with("HY-KAL")).unwrap();
        line.split_whitespace().last().unwrap().parse().unwrap()
    };
    let (plain, with) = (mean(&[]), mean(&["--effects", overlay.to_str().unwrap()]));
    eprintln!("match mean RMS {plain} -> {with} with the overlay");
    assert!(with < plain, "{with} vs {plain}");
    // The overlay is accepted by run.
    let (code, out, err) = common::spinx(&[
        "run",
        sc.to_str().unwrap(),
        "--effects",
        overlay.to_str().unwrap(),
        "--backend",
        "cpu",
        "--json",
    ]);
    assert_eq!(code, 0, "{err}");
    assert!(out.contains("\"mode\""));
}

/// Draws an effect of the given kind at a random magnitude and a random launch and rudder.
fn draw(kind: &str, seed: u64) -> (Controls, Effects, &'static str, f64) {
    let mut x = seed.wrapping_mul(0x9e37_79b9_7f4a_7c15) ^ 0x5151;
    let mut u = move || {
        x ^= x << 13;
        x ^= x >> 7;
        x ^= x << 17;
        (x >> 11) as f64 / (1u64 << 53) as f64
    };
    let rudder = if u() < 0.5 {
        20.0 + 10.0 * u()
    } else {
        -(20.0 + 10.0 * u())
    };
    let mut c = Controls {
        rudder,
        ..Controls::default()
    };
    let e = match kind {
        "tether" => Effects {
            tether: Some(Tether {
                rearward_lb: 0.2 + 0.3 * u(),
                down_lb: 0.0,
                arm_ft: spinx::model::effects::Tether::DEFAULT_ARM_FT,
            }),
            ..Default::default()
        },
        "rate_damping" => Effects {
            rate_damping: Some(if u() < 0.5 {
                0.6 + 0.2 * u()
            } else {
                1.2 + 0.3 * u()
            }),
            ..Default::default()
        },
        "rotary_scale" => Effects {
            rotary_scale: Some(if u() < 0.5 {
                0.7 + 0.15 * u()
            } else {
                1.15 + 0.15 * u()
            }),
            ..Default::default()
        },
        "rudder_effectiveness" => Effects {
            rudder_effectiveness: Some(0.4 + 0.3 * u()),
            ..Default::default()
        },
        "aileron_effectiveness" => {
            let a = 8.0 + 8.0 * u();
            (c.aileron_left, c.aileron_right) = if rudder > 0.0 { (-a, a) } else { (a, -a) };
            Effects {
                aileron_effectiveness: Some(0.3 + 0.4 * u()),
                ..Default::default()
            }
        }
        "elevator_effectiveness" => {
            c.elevator = if u() < 0.5 {
                -20.0 - 10.0 * u()
            } else {
                10.0 + 10.0 * u()
            };
            Effects {
                elevator_effectiveness: Some(0.3 + 0.4 * u()),
                ..Default::default()
            }
        }
        "static_asymmetry" => Effects {
            static_asymmetry: Some(StaticAsymmetry {
                cy: [0.0; 3],
                cl: [0.003 * (u() - 0.5), 0.0, 0.0],
                cn: [0.004 + 0.004 * u(), 0.0, 0.0],
            }),
            ..Default::default()
        },
        "ixz" => Effects {
            ixz: Some(0.0015 + 0.0015 * u()),
            ..Default::default()
        },
        _ => Effects::default(),
    };
    let (param, value) = match kind {
        "tether" => ("rearward_lb", e.tether.unwrap().rearward_lb),
        "rate_damping" => ("factor", e.rate_damping.unwrap()),
        "rotary_scale" => ("factor", e.rotary_scale.unwrap()),
        "rudder_effectiveness" => ("factor", e.rudder_effectiveness.unwrap()),
        "aileron_effectiveness" => ("factor", e.aileron_effectiveness.unwrap()),
        "elevator_effectiveness" => ("factor", e.elevator_effectiveness.unwrap()),
        "static_asymmetry" => ("cn0", e.static_asymmetry.unwrap().cn[0]),
        "ixz" => ("ixz_slug_ft2", e.ixz.unwrap()),
        _ => ("", 0.0),
    };
    (c, e, param, value)
}

#[test]
fn a_wrong_blending_method_is_not_taken_for_a_missing_effect() {
    // Data made with DIR blending and no effect: matching picks DIR as the baseline and the
    // discovery finds nothing; forced onto HY-KAL, the method's difference would pass for an
    // effect (a static asymmetry here), which is why the baseline comes from matching.
    let Some(db) = common::gtm() else { return };
    let mut s = spec(
        Controls {
            rudder: 30.0,
            ..Controls::default()
        },
        Effects::default(),
    );
    s.aero.method = Method::Dir;
    let (info, m, _) = measure::synthesize(db, &s, &measure_noise()).unwrap();
    let dir = tempfile::tempdir().unwrap();
    measure::write_run(dir.path(), &info, &m).unwrap();
    let run = Run::load(dir.path()).unwrap();
    let opts = ReduceOptions::default();
    let rows = measure::reduce(&run, &opts).unwrap();
    let ranked =
        spinx::identify::matching::match_methods(db, &run, &rows, &Method::THESIS).unwrap();
    assert_eq!(ranked[0].method, Method::Dir);
    let d = discover(
        db,
        &run,
        &rows,
        ranked[0].method,
        &opts,
        &Criterion::default(),
    )
    .unwrap();
    assert_eq!(d.effect.name(), "none", "{:?}", d.parameters);
    let forced = discover(db, &run, &rows, Method::Hykal, &opts, &Criterion::default()).unwrap();
    eprintln!(
        "baseline DIR (matched): {} ({}, residual {:.1} x noise); forced HY-KAL: {} ({}, \
         residual {:.1} x noise, runner-up {:?}, ambiguity F {:?})",
        d.effect,
        d.verdict.name(),
        d.residual_over_noise,
        forced.effect,
        forced.verdict.name(),
        forced.residual_over_noise,
        forced.runner_up.as_ref().map(|r| r.effect),
        forced.ambiguity_f
    );
    // Forced onto the wrong baseline, it must not name an effect with confidence.
    assert_ne!(forced.verdict.name(), "named", "{:?}", forced.parameters);
}

#[test]
fn runs_fitted_together_share_one_effect() {
    // A left and a right spin with the same static asymmetry: fitted together, the one
    // offset explains both, while a change of rudder power, which flips sign with the
    // rudder, explains neither.
    let Some(db) = common::gtm() else { return };
    let asym = Effects {
        static_asymmetry: Some(StaticAsymmetry {
            cy: [0.0; 3],
            cl: [0.0008, 0.0, 0.0],
            cn: [0.005, 0.0, 0.0],
        }),
        ..Default::default()
    };
    let mut made = Vec::new();
    for (rudder, seed) in [(25.0, 3), (-25.0, 4)] {
        let mut s = spec(
            Controls {
                rudder,
                ..Controls::default()
            },
            asym.clone(),
        );
        if let InitialCondition::Launch {
            spin_rate_deg_s, ..
        } = &mut s.initial
        {
            *spin_rate_deg_s = -250.0 * f64::signum(rudder);
        }
        let noise = SynthOptions {
            seed,
            ..measure_noise()
        };
        let (info, m, _) = measure::synthesize(db, &s, &noise).unwrap();
        let dir = tempfile::tempdir().unwrap();
        measure::write_run(dir.path(), &info, &m).unwrap();
        let run = Run::load(dir.path()).unwrap();
        let rows = measure::reduce(&run, &ReduceOptions::default()).unwrap();
        made.push((run, rows, dir));
    }
    let pairs: Vec<(&Run, &[spinx::identify::measure::Reduced])> =
        made.iter().map(|(r, rows, _)| (r, &rows[..])).collect();
    let found = spinx::identify::discover::discover_runs(
        db,
        &pairs,
        Method::Hykal,
        &ReduceOptions::default(),
        &Criterion::default(),
    )
    .unwrap();
    assert_eq!(found.len(), 2);
    let d = &found[0];
    let cn0 = d.parameters.iter().find(|(n, _)| n == "cn0").unwrap().1;
    let rudder = d
        .ranking
        .iter()
        .find(|c| c.effect.name() == "rudder_effectiveness")
        .unwrap();
    eprintln!(
        "together: {} cn0 = {cn0:.5} (true 0.005); rudder effectiveness F {:.1} (critical {:.1})",
        d.effect, rudder.score, rudder.threshold
    );
    assert_eq!(d.effect.name(), "static_asymmetry");
    assert!((cn0 - 0.005).abs() <= 0.1 * 0.005, "{cn0}");
    assert!(rudder.score < rudder.threshold);
    for d in &found {
        // Each run its own residuals and pitot errors; the gap shrinks in each.
        let total = |v: &[f64; 6]| v.iter().map(|x| x * x).sum::<f64>();
        assert!(total(&d.rms_after) < total(&d.rms_before));
        assert!(d.pitot_error_fps.len() >= 15);
    }
}

/// `none` and the catalog, as the tests draw them (a new catalog effect must get a draw).
fn kinds() -> Vec<&'static str> {
    std::iter::once("none")
        .chain(spinx::identify::discover::Effect::ALL.map(|e| e.name()))
        .collect()
}

/// A run with an effect of `kind` hidden in it, all drawn from `seed`: the effect's size, the
/// rudder's sign and size (and the aileron or elevator the effect needs), and the launch.
/// Returns the run, the parameter that measures the effect and its true value.
fn drawn(kind: &str, seed: u64) -> (RunSpec, &'static str, f64) {
    let (controls, effects, param, value) = draw(kind, seed);
    let mut s = spec(controls, effects);
    s.initial = InitialCondition::Launch {
        alpha_deg: 45.0 + (seed % 4) as f64 * 4.0,
        beta_deg: 0.0,
        v_fps: 55.0 + (seed % 3) as f64 * 5.0,
        spin_rate_deg_s: -250.0 * controls.rudder.signum(),
        heading_deg: 0.0,
    };
    (s, param, value)
}

/// The outcome of discovery on a drawn run with the default synth noise (seeded too):
/// what was found, the fitted value of the effect's parameter (None if another effect was
/// named), and the total coefficient RMS (six body axes, root sum of squares) before and after.
struct Outcome {
    found: String,
    verdict: String,
    /// A second effect named after the first, if any.
    second: Option<String>,
    /// The runner-up, its correlation with the named effect, and the encompassing test's [F,
    /// critical F].
    runner_up: Option<String>,
    correlation: Option<f64>,
    ambiguous_with: Vec<String>,
    ambiguity_f: Option<[f64; 2]>,
    /// Residual over the noise floor after the fit.
    q: f64,
    /// The parameter's standard error, 95% interval and bootstrap standard error (when the
    /// effect was named).
    se: Option<(f64, [f64; 2], f64)>,
    estimate: Option<f64>,
    truth: f64,
    weighted_shrink: f64,
    rms_before: f64,
    rms_after: f64,
    /// The same, from `match` on every sample with the overlay as written.
    match_before: f64,
    match_after: f64,
    /// ((|d alpha|, |d Omega b/2V|) before, after) of the re-simulated spin against the
    /// measured one, when both re-simulations spin.
    spin_gap: Option<SpinGap>,
}

/// ((|d alpha| deg, |d Omega b/2V|) without the effect, the same with it).
type SpinGap = ((f64, f64), (f64, f64));

fn discover_drawn(kind: &str, seed: u64) -> Outcome {
    let db = common::gtm().unwrap();
    // A draw whose spin departs (rate damping well below 1 can) is no free-spin run: the
    // next draw in a sequence fixed by the seed replaces it.
    let (param, truth, info, m) = (0..8)
        .find_map(|attempt| {
            let draw_seed = seed + 100_000 * attempt;
            let (s, param, truth) = drawn(kind, draw_seed);
            let noise = SynthOptions {
                seed: draw_seed,
                ..measure_noise()
            };
            let (info, m, _) = measure::synthesize(db, &s, &noise).ok()?;
            Some((param, truth, info, m))
        })
        .expect("a drawn run that does not diverge");
    let dir = tempfile::tempdir().unwrap();
    measure::write_run(dir.path(), &info, &m).unwrap();
    let run = Run::load(dir.path()).unwrap();
    let opts = ReduceOptions::default();
    let rows = measure::reduce(&run, &opts).unwrap();
    let d = discover(db, &run, &rows, Method::Hykal, &opts, &Criterion::default()).unwrap();
    let total = |v: &[f64; 6]| v.iter().map(|x| x * x).sum::<f64>().sqrt();
    // The spin re-simulated from the measured state, without and with the effect found,
    // against the measured one: |d mean alpha| (deg) and |d mean Omega b/2V|.
    let crit = Criterion::default();
    let meas = spinx::identify::discover::measured_spin(&run, &rows);
    let gap = |e: &Effects| -> Option<(f64, f64)> {
        let sim =
            spinx::identify::discover::resimulate(db, &run, &rows, Method::Hykal, e, &crit).ok()?;
        let c = sim.characteristics;
        Some((
            (c.mean_alpha_deg? - meas.mean_alpha_deg?).abs(),
            (c.mean_spin_rate_hat? - meas.mean_spin_rate_hat?).abs(),
        ))
    };
    let spin_gap = gap(&Effects::default()).zip(gap(&d.overlay));
    // `match` again with the overlay as written (every sample after the transient).
    let options = spinx::model::aero::AeroOptions {
        method: Method::Hykal,
        ..Default::default()
    };
    let matched = |e: &Effects| {
        let r = spinx::identify::matching::rms_with_effects(
            db,
            &run,
            &rows,
            options,
            e,
            &opts,
            crit.skip_s,
        )
        .unwrap();
        total(&r)
    };
    let pick = |v: &[(String, f64)]| v.iter().find(|(n, _)| n == param).map(|x| x.1);
    let se = (d.effect.name() == kind && kind != "none")
        .then(|| {
            Some((
                pick(&d.parameters_se)?,
                d.parameters_ci95.iter().find(|(n, _)| n == param)?.1,
                pick(&d.parameters_se_bootstrap)?,
            ))
        })
        .flatten();
    Outcome {
        second: d.second_effect.as_ref().map(|s| s.effect.name().to_owned()),
        runner_up: d.runner_up.as_ref().map(|r| r.effect.name().to_owned()),
        correlation: d.runner_up_correlation,
        ambiguous_with: d.ambiguous_with.clone(),
        ambiguity_f: d.ambiguity_f,
        verdict: d.verdict.name().to_owned(),
        q: d.residual_over_noise,
        se,
        spin_gap,
        match_before: matched(&Effects::default()),
        match_after: matched(&d.overlay),
        estimate: (d.effect.name() == kind && kind != "none")
            .then(|| d.parameters.iter().find(|(n, _)| n == param).unwrap().1),
        truth,
        weighted_shrink: d
            .ranking
            .iter()
            .find(|c| Some(c.effect) == d.effect.effect())
            .map_or(0.0, |c| c.reduction),
        rms_before: total(&d.rms_before),
        rms_after: total(&d.rms_after),
        found: d.effect.name().to_owned(),
    }
}

/// Stated tolerance on each effect's parameter, relative to its true value: 10%; 20% for Ixz
/// (it shows mainly through the noisiest signals, the angular accelerations) and for the
/// elevator's factor (its increments are small at spin angles of attack, and a steady error of
/// the tunnel speed, which cannot be estimated, shifts CZ and Cm as they do).
fn tolerance(kind: &str) -> f64 {
    match kind {
        "ixz" | "elevator_effectiveness" => 0.2,
        _ => 0.1,
    }
}

#[test]
fn discovery_names_each_effect_on_runs_drawn_from_seeds() {
    if common::gtm().is_none() {
        return;
    }
    // Two drawn runs per effect (and for none), with the default synth noise.
    const SEED: u64 = 2026;
    for (i, kind) in kinds().into_iter().enumerate() {
        for j in 0..2 {
            let seed = SEED + 10 * i as u64 + j;
            let o = discover_drawn(kind, seed);
            eprintln!(
                "{kind} (seed {seed}): found {} {:?} (true {:.4}), verdict {}, se/ci/boot {:?}, \
                 residual {:.1} x noise; total RMS {:.4} -> {:.4}",
                o.found, o.estimate, o.truth, o.verdict, o.se, o.q, o.rms_before, o.rms_after
            );
            assert_eq!(
                o.found, kind,
                "seed {seed}: hidden {kind}, found {}",
                o.found
            );
            assert_eq!(o.second, None, "seed {seed}: one effect hidden, two named");
            // Named; or ambiguous with the truth among the two (a loss of rudder power and a
            // yaw asymmetry correlate at 0.8-0.98 in one steady spin).
            match (kind, o.verdict.as_str()) {
                ("none", v) => assert_eq!(v, "none", "seed {seed}"),
                (_, "named") => {}
                (_, "ambiguous") => assert!(
                    o.ambiguous_with.iter().any(|e| e == kind),
                    "seed {seed}: {kind} ambiguous between {:?}",
                    o.ambiguous_with
                ),
                (_, v) => panic!("seed {seed}: {kind}: verdict {v}"),
            }
            if kind == "none" {
                continue;
            }
            // The stated 95% interval holds the truth (two runs per effect: a miss would be
            // a 1-in-20 event each).
            let (_, ci, _) = o.se.unwrap();
            assert!(
                ci[0] <= o.truth && o.truth <= ci[1],
                "seed {seed}: {kind}: true {} outside {ci:?}",
                o.truth
            );
            let got = o.estimate.unwrap();
            assert!(
                (got - o.truth).abs() <= tolerance(kind) * o.truth.abs(),
                "seed {seed}: {kind} parameter {got}, true {}",
                o.truth
            );
            assert!(
                o.rms_after < o.rms_before,
                "seed {seed}: {kind}: the gap must shrink ({} vs {})",
                o.rms_after,
                o.rms_before
            );
            assert!(
                o.match_after < o.match_before,
                "seed {seed}: {kind}: match with the overlay must shrink the gap ({} vs {})",
                o.match_after,
                o.match_before
            );
        }
    }
}

/// Seeds per effect of a campaign: `$SPINX_SEEDS`, else `default`.
fn campaign_seeds(default: u64) -> u64 {
    std::env::var("SPINX_SEEDS")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(default)
}

/// The campaign behind the closing note's recovery rates (run it by hand:
/// `cargo test --release --test discover -- --ignored --nocapture`; SPINX_SEEDS sets the
/// number of seeds per effect, 50 by default).
#[test]
#[ignore]
fn recovery_rate_over_many_seeds() {
    if common::gtm().is_none() {
        return;
    }
    let seeds = campaign_seeds(50);
    println!(
        "{:<24} {:>7} {:>9} {:>9} {:>9} {:>9} {:>9} {:>9}  {:>14} {:>16}  found",
        "effect",
        "named",
        "in 10%",
        "in tol.",
        "p90 err",
        "shrink w",
        "shrink",
        "match",
        "|d alpha| deg",
        "|d Omega b/2V|"
    );
    for kind in kinds() {
        let (mut named, mut in10, mut intol) = (0, 0, 0);
        let (mut errs, mut wshrink, mut shrink) = (Vec::new(), Vec::new(), Vec::new());
        let mut found: std::collections::BTreeMap<String, usize> = Default::default();
        let mut spin = Vec::new();
        let mut match_shrink = Vec::new();
        let (mut covered, mut with_ci) = (0, 0);
        let mut verdicts: std::collections::BTreeMap<String, usize> = Default::default();
        for seed in 0..seeds {
            let o = discover_drawn(kind, seed);
            *found.entry(o.found.clone()).or_default() += 1;
            if std::env::var("SPINX_VERBOSE").is_ok()
                && let Some(c) = o.correlation
            {
                println!(
                    "  corr {kind} seed {seed}: {c:.3} (found {}, runner-up {:?})",
                    o.found, o.runner_up
                );
            }
            if o.found != kind {
                println!(
                    "  seed {seed}: hidden {kind}, found {} ({}), runner-up {:?} (correlation \
                     {:?}), encompassing F {:?}",
                    o.found, o.verdict, o.runner_up, o.correlation, o.ambiguity_f
                );
            }
            *verdicts
                .entry(match &o.second {
                    Some(s2) => format!("{}+{s2}", o.verdict),
                    None => o.verdict.clone(),
                })
                .or_default() += 1;
            if let Some((_, ci, _)) = o.se {
                with_ci += 1;
                covered += usize::from(ci[0] <= o.truth && o.truth <= ci[1]);
            }
            if o.found == kind {
                named += 1;
                let err = o.estimate.map_or(0.0, |e| ((e - o.truth) / o.truth).abs());
                errs.push(err);
                in10 += usize::from(err <= 0.1);
                intol += usize::from(err <= tolerance(kind));
            }
            if let Some(g) = o.spin_gap {
                spin.push(g);
            }
            wshrink.push(100.0 * o.weighted_shrink);
            match_shrink.push(100.0 * (1.0 - o.match_after / o.match_before));
            shrink.push(100.0 * (1.0 - o.rms_after / o.rms_before));
        }
        let median = |v: &mut Vec<f64>| {
            v.sort_by(f64::total_cmp);
            v[v.len() / 2]
        };
        errs.sort_by(f64::total_cmp);
        let p90 = errs.get((errs.len() * 9) / 10).copied().unwrap_or(f64::NAN);
        let col = |f: fn(&SpinGap) -> f64| {
            let mut v: Vec<f64> = spin.iter().map(f).collect();
            if v.is_empty() {
                f64::NAN
            } else {
                median(&mut v)
            }
        };
        let spin_cols = [
            col(|g| g.0.0),
            col(|g| g.1.0),
            col(|g| g.0.1),
            col(|g| g.1.1),
        ];
        println!(
            "{kind:<24} {named:>3}/{seeds:<3} {in10:>5}/{seeds:<3} {intol:>5}/{seeds:<3} {:>8.1}% {:>8.1}% {:>8.1}% {:>8.1}%  {:>5.2} -> {:>5.2} {:>6.3} -> {:>6.3}  {found:?}  95% interval holds the truth {covered}/{with_ci}; verdicts {verdicts:?}",
            100.0 * p90,
            median(&mut wshrink),
            median(&mut shrink),
            median(&mut match_shrink),
            spin_cols[0],
            spin_cols[1],
            spin_cols[2],
            spin_cols[3],
        );
    }
}

/// The default measurement noise of `spinx synth`.
fn measure_noise() -> SynthOptions {
    SynthOptions {
        position_noise_ft: 0.005,
        angle_noise_deg: 0.3,
        pitot_noise_fps: 1.0,
        ..SynthOptions::default()
    }
}

#[test]
fn the_pitot_error_estimated_with_the_effects_follows_the_true_one() {
    // On a run without an effect, the errors of the held pitot record that discovery
    // estimates (about their mean) must follow the errors synth put in.
    let Some(db) = common::gtm() else { return };
    let (s, _, _) = drawn("none", 7);
    let opts = SynthOptions {
        seed: 7,
        ..measure_noise()
    };
    let model = s.aero_model(db).unwrap();
    let flight = measure::fly_in_tunnel(&model, &s, &opts).unwrap();
    let m = measure::measure(&flight, &opts);
    let info = measure::synthesize(db, &s, &opts).unwrap().0;
    let dir = tempfile::tempdir().unwrap();
    measure::write_run(dir.path(), &info, &m).unwrap();
    let run = Run::load(dir.path()).unwrap();
    let reduce = ReduceOptions::default();
    let rows = measure::reduce(&run, &reduce).unwrap();
    let d = discover(
        db,
        &run,
        &rows,
        Method::Hykal,
        &reduce,
        &Criterion::default(),
    )
    .unwrap();
    // The true error at each update the estimate used, about the mean.
    let truth: Vec<f64> = d
        .pitot_error_fps
        .iter()
        .map(|&(t, _)| {
            let i = (t * 150.0).round() as usize;
            m.vtunnel[i] - flight.tunnel_fps[i]
        })
        .collect();
    let mean = truth.iter().sum::<f64>() / truth.len() as f64;
    let (mut err2, mut true2) = (0.0, 0.0);
    for (&(_, e), t) in d.pitot_error_fps.iter().zip(&truth) {
        err2 += (e - (t - mean)).powi(2);
        true2 += (t - mean).powi(2);
    }
    let n = truth.len() as f64;
    let (rms_err, rms_true) = ((err2 / n).sqrt(), (true2 / n).sqrt());
    eprintln!(
        "{} updates: true pitot error RMS {rms_true:.3} ft/s, estimate off by RMS {rms_err:.3} ft/s",
        truth.len()
    );
    assert!(truth.len() >= 15);
    assert!(rms_err < 0.25 * rms_true, "{rms_err} vs {rms_true}");
}

/// The effects a discovery named (the first and a second, sorted by name) and all their
/// parameters.
fn both_named(d: &spinx::identify::discover::Discovery) -> (Vec<String>, Vec<(String, f64)>) {
    let mut named = vec![d.effect.name().to_owned()];
    named.extend(d.second_effect.iter().map(|s| s.effect.name().to_owned()));
    named.sort();
    let all = d
        .parameters
        .iter()
        .chain(d.second_effect.iter().flat_map(|s| s.parameters.iter()))
        .cloned()
        .collect();
    (named, all)
}

#[test]
fn two_effects_at_once_are_both_named_stepwise() {
    // A tether and a loss of rudder power together: the workflow names one of them, the
    // other, and says what is left.
    if common::gtm().is_none() {
        return;
    }
    let s = spec(
        Controls {
            rudder: 30.0,
            ..Controls::default()
        },
        Effects {
            rudder_effectiveness: Some(0.5),
            tether: Some(Tether {
                rearward_lb: 0.4,
                down_lb: 0.0,
                arm_ft: Tether::DEFAULT_ARM_FT,
            }),
            ..Default::default()
        },
    );
    let d = run_discover(&s, &measure_noise());
    eprintln!(
        "two effects: found {} {:?} ({}), then {:?}; residual {:.1} x noise",
        d.effect,
        d.parameters,
        d.verdict.name(),
        d.second_effect
            .as_ref()
            .map(|s| (s.effect, s.parameters.clone(), s.f, s.threshold)),
        d.residual_over_noise,
    );
    // Both named, stepwise, each within 10% of the truth.
    let (named, all) = both_named(&d);
    assert_eq!(named, ["rudder_effectiveness", "tether"]);
    let get = |n: &str| all.iter().find(|(k, _)| k == n).unwrap().1;
    assert!((get("factor") - 0.5).abs() < 0.05, "{all:?}");
    assert!((get("rearward_lb") - 0.4).abs() < 0.04, "{all:?}");
    assert!(d.overlay.tether.is_some() && d.overlay.rudder_effectiveness.is_some());
}

#[test]
fn a_tether_rejected_alone_is_named_beside_a_loss_of_aileron_power() {
    // Deflected ailerons move Cm too: fitted alone, a tether takes up the aileron's Cm, its
    // CX and Cm then imply different pulls and it is rejected (nor is it clean after the
    // aileron alone, which took up part of its Cm). Fitted beside the aileron, it is one pull.
    if common::gtm().is_none() {
        return;
    }
    let s = spec(
        Controls {
            rudder: 25.0,
            aileron_left: -12.0,
            aileron_right: 12.0,
            ..Controls::default()
        },
        Effects {
            aileron_effectiveness: Some(0.4),
            tether: Some(Tether {
                rearward_lb: 0.3,
                down_lb: 0.0,
                arm_ft: Tether::DEFAULT_ARM_FT,
            }),
            ..Default::default()
        },
    );
    let d = run_discover(&s, &measure_noise());
    let (named, all) = both_named(&d);
    eprintln!(
        "tether beside the ailerons: {} then {:?} ({}): {all:?}; tether alone rejected: {:?}",
        d.effect,
        d.second_effect.as_ref().map(|s| s.effect),
        d.verdict.name(),
        d.ranking
            .iter()
            .find(|c| c.effect.name() == "tether")
            .and_then(|c| c.rejected.clone()),
    );
    assert_eq!(named, ["aileron_effectiveness", "tether"]);
    assert_eq!(d.verdict.name(), "named");
    let get = |n: &str| all.iter().find(|(k, _)| k == n).unwrap().1;
    assert!((get("factor") - 0.4).abs() < 0.04, "{all:?}");
    assert!((get("rearward_lb") - 0.3).abs() < 0.03, "{all:?}");
}

#[test]
fn the_named_parameters_are_refitted_with_the_noise_of_each_axis() {
    // A loss of aileron power puts most of the discrepancy in Cl, so the selection's weights
    // (one over each axis' residual before any fit) weigh Cl down; refitted with the residual
    // the fit leaves, Cl counts as the noise it carries: the standard error falls, and the
    // stated interval still holds the truth.
    if common::gtm().is_none() {
        return;
    }
    let (s, _, truth) = drawn("aileron_effectiveness", 5003);
    let d = run_discover(&s, &measure_noise());
    assert_eq!(d.effect.name(), "aileron_effectiveness");
    let selection = d
        .ranking
        .iter()
        .find(|c| c.effect.name() == "aileron_effectiveness")
        .unwrap();
    let (se0, se) = (selection.parameters_se[0].1, d.parameters_se[0].1);
    let ci = d.parameters_ci95[0].1;
    eprintln!(
        "aileron factor {:.4} (selection {:.4}), true {truth:.4}; se {se:.4} (selection \
         {se0:.4}), 95% {ci:?}",
        d.parameters[0].1, selection.parameters[0].1
    );
    assert!(se < 0.9 * se0, "{se} vs {se0}");
    assert!(ci[0] <= truth && truth <= ci[1], "{truth} outside {ci:?}");
}

#[test]
fn a_steady_tunnel_speed_error_widens_the_tethers_interval() {
    // The pitot errors are estimated about their mean; the mean error of a held record stays
    // in the residual and shifts a tether's CX and Cm. Its share is in the standard error
    // (the bootstrap of the residuals, which cannot see it, stays below), and without pitot
    // noise there is none.
    if common::gtm().is_none() {
        return;
    }
    let (s, _, truth) = drawn("tether", 7);
    let ratio = |pitot_noise_fps: f64| {
        let d = run_discover(
            &s,
            &SynthOptions {
                pitot_noise_fps,
                ..measure_noise()
            },
        );
        assert_eq!(d.effect.name(), "tether");
        let (v, se, boot) = (
            d.parameters[0].1,
            d.parameters_se[0].1,
            d.parameters_se_bootstrap[0].1,
        );
        let ci = d.parameters_ci95[0].1;
        eprintln!(
            "pitot noise {pitot_noise_fps} ft/s: rearward {v:.4} (true {truth:.4}), se {se:.4}, \
             bootstrap {boot:.4}, 95% {ci:?}"
        );
        assert!(ci[0] <= truth && truth <= ci[1], "{truth} outside {ci:?}");
        se / boot
    };
    let (noisy, clean) = (ratio(1.0), ratio(0.0));
    assert!(noisy > 1.1 * clean, "{noisy} vs {clean}");
    assert!(clean < 1.1, "{clean}");
}

#[test]
fn a_wrong_cg_in_run_toml_is_left_unexplained() {
    // The CG the record states is 10% MAC off the true one: moments off by force times arm, a
    // discrepancy the catalog does not hold.
    let Some(db) = common::gtm() else { return };
    let s = spec(
        Controls {
            rudder: 30.0,
            ..Controls::default()
        },
        Effects::default(),
    );
    let (mut info, m, _) = measure::synthesize(db, &s, &measure_noise()).unwrap();
    info.cg.x += 10.0;
    let dir = tempfile::tempdir().unwrap();
    measure::write_run(dir.path(), &info, &m).unwrap();
    let run = Run::load(dir.path()).unwrap();
    let opts = ReduceOptions::default();
    let rows = measure::reduce(&run, &opts).unwrap();
    let d = discover(db, &run, &rows, Method::Hykal, &opts, &Criterion::default()).unwrap();
    eprintln!(
        "wrong CG: found {} {:?} ({}), second {:?}, runner-up {:?}, residual {:.1} x noise",
        d.effect,
        d.parameters,
        d.verdict.name(),
        d.second_effect.as_ref().map(|s| s.effect),
        d.runner_up.as_ref().map(|r| (r.effect, r.share)),
        d.residual_over_noise
    );
    // The moments are off by the force times 10% MAC: a discrepancy left unexplained.
    assert_eq!(d.verdict.name(), "unexplained");
}

#[test]
fn one_spin_cannot_tell_a_yaw_asymmetry_from_rudder_power_and_says_so() {
    // A yawing-moment offset in one steady spin with the rudder held looks like a change of
    // the rudder's power: the verdict is either the truth, named, or ambiguous with the truth
    // among those named and the other spin direction as the run that would tell.
    if common::gtm().is_none() {
        return;
    }
    let s = spec(
        Controls {
            rudder: 25.0,
            ..Controls::default()
        },
        Effects {
            static_asymmetry: Some(StaticAsymmetry {
                cy: [0.0; 3],
                cl: [0.0; 3],
                cn: [0.004, 0.0, 0.0],
            }),
            ..Default::default()
        },
    );
    let d = run_discover(&s, &measure_noise());
    eprintln!(
        "one spin: found {} ({}), with {:?}; runner-up {:?}; ambiguity F {:?}; {:?}",
        d.effect,
        d.verdict.name(),
        d.ambiguous_with,
        d.runner_up.as_ref().map(|r| (r.effect, r.f, r.share)),
        d.ambiguity_f,
        d.separating_run
    );
    match d.verdict.name() {
        "named" => assert_eq!(d.effect.name(), "static_asymmetry"),
        "ambiguous" => {
            assert!(d.ambiguous_with.iter().any(|e| e == "static_asymmetry"));
            assert!(d.separating_run.is_some());
        }
        other => panic!("verdict {other}"),
    }
}

/// The disturbances the workflow does not model (issue 12): each a change to how a drawn run
/// is made or measured.
const DISTURBANCES: [&str; 5] = [
    "turbulence",
    "pitot_lag",
    "dropouts",
    "dir_truth",
    "two_effects",
];

/// What discovery makes of a drawn run of `kind` under `disturbance` (seeded): (the effect
/// found, the verdict, the second effect, the truth's parameter estimate if it was found).
fn discover_disturbed(
    kind: &str,
    seed: u64,
    disturbance: &str,
) -> (String, String, Option<String>) {
    let (found, verdict, second, _) = discover_disturbed_with_error(kind, seed, disturbance);
    (found, verdict, second)
}

/// As [`discover_disturbed`], with the relative error of the hidden effect's parameter when
/// it was found (named first or second).
fn discover_disturbed_with_error(
    kind: &str,
    seed: u64,
    disturbance: &str,
) -> (String, String, Option<String>, Option<f64>) {
    let db = common::gtm().unwrap();
    let (mut s, param, truth) = drawn(kind, seed);
    let mut noise = SynthOptions {
        seed,
        ..measure_noise()
    };
    let mut time = measure::TimeOptions::default();
    match disturbance {
        // 0.5-1 ft/s with a correlation time of 0.1-1 s.
        "turbulence" => {
            noise.turbulence_fps = 0.5 + 0.5 * ((seed % 5) as f64 / 4.0);
            noise.turbulence_tau_s = 0.1 + 0.9 * ((seed % 3) as f64 / 2.0);
        }
        "pitot_lag" => noise.pitot_lag_s = 0.5,
        "dropouts" => {
            noise.dropouts_per_s = 0.5;
            noise.dropout_samples = 4;
            time.fill_gaps = 4;
        }
        "dir_truth" => s.aero.method = Method::Dir,
        // A tether as well as the effect drawn.
        "two_effects" if kind != "tether" => {
            s.effects.tether = Some(Tether {
                rearward_lb: 0.3,
                down_lb: 0.0,
                arm_ft: Tether::DEFAULT_ARM_FT,
            })
        }
        _ => {}
    }
    let Ok((info, m, _)) = measure::synthesize(db, &s, &noise) else {
        return ("diverged".into(), "-".into(), None, None);
    };
    let dir = tempfile::tempdir().unwrap();
    measure::write_run(dir.path(), &info, &m).unwrap();
    let run = Run::load_with(dir.path(), time).unwrap();
    let opts = ReduceOptions::default();
    let rows = measure::reduce(&run, &opts).unwrap();
    // The baseline as `spinx discover` takes it: chosen with the discovery.
    let (method, _, mut found) = match spinx::identify::discover::discover_with_baseline(
        db,
        &[(&run, &rows[..])],
        &opts,
        &Criterion::default(),
    ) {
        Ok(x) => x,
        // A refusal (every baseline's fit broke the inertia tensor) names nothing.
        Err(e) => return ("refused".into(), format!("- ({e})"), None, None),
    };
    let d = found.remove(0);
    let estimate = d
        .parameters
        .iter()
        .filter(|_| d.effect.name() == kind)
        .chain(
            d.second_effect
                .iter()
                .filter(|x| x.effect.name() == kind)
                .flat_map(|x| x.parameters.iter()),
        )
        .find(|(n, _)| n == param)
        .map(|(_, v)| ((v - truth) / truth).abs());
    // SPINX_VERBOSE: each draw, to see whether a miss is bias or noise (the stated interval).
    if std::env::var("SPINX_VERBOSE").is_ok() {
        eprintln!(
            "  {disturbance} {kind} seed {seed}: truth {truth:.4}, fitted {:?}, se {:?}, ci {:?}, \
             method {}, rel err {estimate:?}, second {:?}",
            d.parameters,
            d.parameters_se,
            d.parameters_ci95,
            method.name(),
            d.second_effect
                .as_ref()
                .map(|x| (x.effect.name(), x.share, x.f, x.threshold)),
        );
    }
    (
        d.effect.name().to_owned(),
        d.verdict.name().to_owned(),
        d.second_effect.as_ref().map(|x| x.effect.name().to_owned()),
        estimate,
    )
}

/// Never a wrong effect with confidence: a `named` verdict names the truth (or, with two
/// effects hidden, one of them; a second named effect must be the other).
fn acceptable(
    kind: &str,
    disturbance: &str,
    found: &str,
    verdict: &str,
    second: &Option<String>,
) -> bool {
    let truths: Vec<&str> = match disturbance {
        "two_effects" if kind == "none" => vec!["tether"],
        "two_effects" => vec![kind, "tether"],
        _ => vec![kind],
    };
    match verdict {
        "named" => {
            truths.contains(&found) && second.as_deref().is_none_or(|s2| truths.contains(&s2))
        }
        "none" | "unexplained" | "ambiguous" => true,
        v if v.starts_with('-') => true,
        _ => false,
    }
}

#[test]
fn disturbances_the_catalog_lacks_never_get_a_wrong_effect_named() {
    if common::gtm().is_none() {
        return;
    }
    for disturbance in DISTURBANCES {
        for (k, kind) in ["none", "rudder_effectiveness", "aileron_effectiveness"]
            .into_iter()
            .enumerate()
        {
            let seed = 3000 + k as u64;
            let (found, verdict, second) = discover_disturbed(kind, seed, disturbance);
            eprintln!("{disturbance}: hidden {kind}: found {found} ({verdict}), second {second:?}");
            assert!(
                acceptable(kind, disturbance, &found, &verdict, &second),
                "{disturbance}: hidden {kind}, named {found} (second {second:?})"
            );
        }
    }
}

/// The disturbance campaign behind the closing note (by hand: `cargo test --release --test
/// discover disturbance_campaign -- --ignored --nocapture`; SPINX_SEEDS seeds per effect, 10
/// by default).
#[test]
#[ignore]
fn disturbance_campaign() {
    if common::gtm().is_none() {
        return;
    }
    let seeds = campaign_seeds(10);
    println!(
        "{:<12} {:<24} {:>8} {:>8} {:>8}  outcomes",
        "disturbance", "hidden", "right", "wrong", "in tol."
    );
    // SPINX_ONLY=effect and SPINX_DISTURBANCE=name narrow the campaign to one row or column.
    let chosen = |var: &str, name: &str| std::env::var(var).map_or(true, |v| v == name);
    for disturbance in DISTURBANCES {
        if !chosen("SPINX_DISTURBANCE", disturbance) {
            continue;
        }
        for kind in kinds() {
            if !chosen("SPINX_ONLY", kind) {
                continue;
            }
            let (mut right, mut wrong) = (0, 0);
            let (mut fitted, mut in_tol) = (0, 0);
            let mut tally: std::collections::BTreeMap<String, usize> = Default::default();
            for seed in 0..seeds {
                let (found, verdict, second, err) =
                    discover_disturbed_with_error(kind, 5000 + seed, disturbance);
                if let Some(e) = err {
                    fitted += 1;
                    in_tol += usize::from(e <= tolerance(kind));
                }
                if !acceptable(kind, disturbance, &found, &verdict, &second) {
                    wrong += 1;
                } else if verdict == "named" || (kind == "none" && verdict == "none") {
                    right += 1;
                }
                let key = match second {
                    Some(s2) => format!("{found}+{s2} ({verdict})"),
                    None => format!("{found} ({verdict})"),
                };
                *tally.entry(key).or_default() += 1;
            }
            println!(
                "{disturbance:<12} {kind:<24} {right:>4}/{seeds:<3} {wrong:>4}/{seeds:<3} {in_tol:>4}/{fitted:<3}  {tally:?}"
            );
        }
    }
}

#[test]
fn strong_slow_gusts_leave_the_residual_unexplained() {
    // Gusts of 3 ft/s with a correlation time of 2 s (the tunnel's air far rougher than the
    // disturbance campaign's): a smooth discrepancy no catalog effect holds.
    let Some(db) = common::gtm() else { return };
    let (s, _, _) = drawn("none", 11);
    let noise = SynthOptions {
        seed: 11,
        turbulence_fps: 3.0,
        turbulence_tau_s: 2.0,
        ..measure_noise()
    };
    let (info, m, _) = measure::synthesize(db, &s, &noise).unwrap();
    let dir = tempfile::tempdir().unwrap();
    measure::write_run(dir.path(), &info, &m).unwrap();
    let run = Run::load(dir.path()).unwrap();
    let opts = ReduceOptions::default();
    let rows = measure::reduce(&run, &opts).unwrap();
    let d = discover(db, &run, &rows, Method::Hykal, &opts, &Criterion::default()).unwrap();
    eprintln!(
        "gusts: found {} ({}), residual {:.2} x noise, runner-up {:?}",
        d.effect,
        d.verdict.name(),
        d.residual_over_noise,
        d.runner_up.as_ref().map(|r| (r.effect, r.share))
    );
    assert_eq!(d.verdict.name(), "unexplained");
}

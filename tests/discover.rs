//! Discovery on synthetic runs in which an effect of the catalog is hidden.

mod common;

use spinx::aero::{AeroOptions, Controls};
use spinx::airframe::Preset;
use spinx::blending::Method;
use spinx::discover::{Criterion, discover};
use spinx::effects::{Effects, StaticAsymmetry, Tether};
use spinx::initial::InitialCondition;
use spinx::measure::{self, ReduceOptions, Run, SynthOptions};
use spinx::sim::RunSpec;

fn spec(controls: Controls, effects: Effects) -> RunSpec {
    let mut s = RunSpec::new(
        "t",
        Preset::M2s2.airframe(),
        controls,
        AeroOptions {
            method: Method::Hykal,
            ..AeroOptions::default()
        },
        InitialCondition::Launch {
            alpha_deg: 50.0,
            beta_deg: 0.0,
            v_fps: 60.0,
            spin_rate_deg_s: -250.0,
            heading_deg: 0.0,
        },
    );
    s.duration_s = 20.0;
    s.window_s = 10.0;
    s.effects = effects;
    s
}

fn run_discover(s: &RunSpec, noise: &SynthOptions) -> spinx::discover::Discovery {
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
        ReduceOptions::default().cutoff_hz,
        &Criterion::default(),
    )
    .unwrap()
}

#[test]
fn discovery_names_the_hidden_effect() {
    if common::gtm().is_none() {
        return;
    }
    let spin = Controls {
        rudder: 30.0,
        ..Controls::default()
    };
    let with_ail = Controls {
        rudder: 30.0,
        aileron_left: -10.0,
        aileron_right: 10.0,
        elevator: 0.0,
    };
    // (name, controls, hidden effect, parameter name, true value, tolerance)
    let cases: Vec<(&str, Controls, Effects)> = vec![
        ("none", spin, Effects::default()),
        (
            "tether",
            spin,
            Effects {
                tether: Some(Tether {
                    rearward_lb: 0.3,
                    down_lb: 0.0,
                    arm_ft: 0.42,
                }),
                ..Default::default()
            },
        ),
        (
            "rate_damping",
            spin,
            Effects {
                rate_damping: Some(1.4),
                ..Default::default()
            },
        ),
        (
            "rotary_scale",
            spin,
            Effects {
                rotary_scale: Some(0.8),
                ..Default::default()
            },
        ),
        (
            "rudder_effectiveness",
            spin,
            Effects {
                rudder_effectiveness: Some(0.6),
                ..Default::default()
            },
        ),
        (
            "aileron_effectiveness",
            with_ail,
            Effects {
                aileron_effectiveness: Some(0.5),
                ..Default::default()
            },
        ),
        (
            "static_asymmetry",
            spin,
            Effects {
                static_asymmetry: Some(StaticAsymmetry {
                    cy: [0.0; 3],
                    cl: [0.004, 0.0, 0.0],
                    cn: [-0.006, 0.0, 0.0],
                }),
                ..Default::default()
            },
        ),
        (
            "ixz",
            spin,
            Effects {
                ixz: Some(0.002),
                ..Default::default()
            },
        ),
    ];
    let noise = SynthOptions {
        position_noise_ft: 0.002,
        angle_noise_deg: 0.1,
        ..SynthOptions::default()
    };
    let truth: [(&str, &str, f64, f64); 8] = [
        ("none", "", 0.0, 0.0),
        ("tether", "rearward_lb", 0.3, 0.03),
        ("rate_damping", "factor", 1.4, 0.05),
        ("rotary_scale", "factor", 0.8, 0.03),
        ("rudder_effectiveness", "factor", 0.6, 0.03),
        ("aileron_effectiveness", "factor", 0.5, 0.05),
        ("static_asymmetry", "cn0", -0.006, 0.001),
        ("ixz", "ixz_slug_ft2", 0.002, 0.0003),
    ];
    for ((name, controls, effects), (_, param, value, tol)) in cases.into_iter().zip(truth) {
        let d = run_discover(&spec(controls, effects), &noise);
        let top: Vec<String> = d
            .ranking
            .iter()
            .take(3)
            .map(|c| format!("{} {:.0} ({:.0}%)", c.effect, c.score, 100.0 * c.reduction))
            .collect();
        eprintln!(
            "{name}: found {} {:?}; top {}",
            d.effect,
            d.parameters,
            top.join(", ")
        );
        assert_eq!(d.effect, name, "hidden {name}, found {}", d.effect);
        if name == "none" {
            continue;
        }
        let got = d.parameters.iter().find(|(n, _)| n == param).unwrap().1;
        assert!(
            (got - value).abs() <= tol,
            "{name}: {param} = {got}, true {value}"
        );
        let before: f64 = d.rms_before.iter().map(|x| x * x).sum();
        let after: f64 = d.rms_after.iter().map(|x| x * x).sum();
        assert!(
            after < before,
            "{name}: the gap must shrink ({after} vs {before})"
        );
    }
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
    let noise = SynthOptions {
        position_noise_ft: 0.002,
        angle_noise_deg: 0.1,
        ..SynthOptions::default()
    };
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
    let tether = d.ranking.iter().find(|c| c.effect == "tether").unwrap();
    eprintln!("found {}; tether: {:?}", d.effect, tether.rejected);
    assert_ne!(d.effect, "tether");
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
    let text = std::fs::read_to_string(
        std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("scenarios/b29r11.toml"),
    )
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
    // The overlay is accepted by run.
    let overlay = run.join("discover/effects.toml");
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
                arm_ft: 0.42,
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

/// The campaign behind the closing note's recovery rates (slow: run it by hand with
/// `cargo test --release --test discover -- --ignored --nocapture`).
#[test]
#[ignore]
fn recovery_rate_over_many_seeds() {
    let Some(db) = common::gtm() else { return };
    let kinds = [
        "none",
        "tether",
        "aileron_effectiveness",
        "rudder_effectiveness",
        "elevator_effectiveness",
        "static_asymmetry",
        "ixz",
        "rate_damping",
        "rotary_scale",
    ];
    let seeds = 12;
    for kind in kinds {
        let (mut named, mut within, mut shrink) = (0, 0, Vec::new());
        let mut found: std::collections::BTreeMap<String, usize> = Default::default();
        for seed in 0..seeds {
            let (controls, effects, param, value) = draw(kind, seed);
            let mut s = spec(controls, effects);
            s.initial = InitialCondition::Launch {
                alpha_deg: 45.0 + (seed % 4) as f64 * 4.0,
                beta_deg: 0.0,
                v_fps: 55.0 + (seed % 3) as f64 * 5.0,
                spin_rate_deg_s: -250.0 * controls.rudder.signum(),
                heading_deg: 0.0,
            };
            let noise = SynthOptions {
                seed,
                ..measure_noise()
            };
            let (info, m, _) = measure::synthesize(db, &s, &noise).unwrap();
            let dir = tempfile::tempdir().unwrap();
            measure::write_run(dir.path(), &info, &m).unwrap();
            let run = Run::load(dir.path()).unwrap();
            let rows = measure::reduce(&run, &ReduceOptions::default()).unwrap();
            let d = discover(
                db,
                &run,
                &rows,
                Method::Hykal,
                ReduceOptions::default().cutoff_hz,
                &Criterion::default(),
            )
            .unwrap();
            *found.entry(d.effect.clone()).or_default() += 1;
            if d.effect == kind {
                named += 1;
                if kind == "none" {
                    within += 1;
                } else {
                    let got = d.parameters.iter().find(|(n, _)| n == param).unwrap().1;
                    if (got - value).abs() <= 0.1 * value.abs() {
                        within += 1;
                    }
                }
            }
            // The gap: the residual weighted per axis by its RMS (each axis counts alike).
            let share = d
                .ranking
                .iter()
                .find(|c| c.effect == d.effect)
                .map_or(0.0, |c| c.reduction);
            shrink.push(100.0 * share);
        }
        shrink.sort_by(f64::total_cmp);
        println!(
            "{kind:<24} named {named:>2}/{seeds}  parameter within 10%: {within:>2}/{seeds}  median weighted gap shrink {:.1}%  (found: {found:?})",
            shrink[shrink.len() / 2]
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

//! Every entry of the discovery catalog has all its parts: a name that parses back and names
//! its overlay key, parameters, regressors (one non-zero column per parameter), an overlay
//! that changes the model and survives `effects.toml`, the GPU parameters that overlay fills
//! (and no others), and a sweep axis that reaches it.

mod common;

use std::collections::BTreeSet;

use spinx::explore::axes::{AXIS_KEYS, AxisValue, apply};
use spinx::identify::discover::Effect;
use spinx::identify::discover::regress::Sample;
use spinx::identify::measure::{self, ReduceOptions, Run, SynthOptions};
use spinx::model::aero::{AeroOptions, Controls};
use spinx::model::effects::Effects;
use spinx::sim::run::{RunSpec, simulate};

/// b29r11 with every control deflected, so that each control's factor acts.
/// The GPU parameters of unscheduled runs (what "full" is in a named input does not enter).
fn pack(specs: &[RunSpec], moment_ref_pct: f64) -> Vec<f32> {
    let full = spinx::sim::schedule::FullDeflections {
        rudder: 45.0,
        aileron: 30.0,
        elevator_down: 20.0,
    };
    spinx::gpu::pack_runs::pack_params(specs, moment_ref_pct, &full)
}

fn spec() -> RunSpec {
    let mut s = common::b29r11(3.0);
    s.controls = Controls {
        rudder: 30.0,
        aileron_left: -10.0,
        aileron_right: 10.0,
        elevator: -5.0,
    };
    s
}

/// A parameter value that makes the effect plainly present.
fn value(e: Effect, name: &str) -> f64 {
    match (e, name) {
        (_, "factor") => 1.3,
        (Effect::Ixz, _) => 0.002,
        (Effect::StaticAsymmetry, _) => 0.003,
        _ => 0.4,
    }
}

fn overlay(e: Effect, s: &RunSpec) -> Effects {
    let p: Vec<(String, f64)> = e
        .parameters()
        .into_iter()
        .map(|n| {
            let v = value(e, &n);
            (n, v)
        })
        .collect();
    e.overlay(
        &p,
        s.airframe.mass.ixz,
        spinx::model::effects::Tether::DEFAULT_ARM_FT,
    )
}

/// Indices where two packed parameter blocks differ.
fn changed(a: &[f32], b: &[f32]) -> BTreeSet<usize> {
    (0..a.len()).filter(|&k| a[k] != b[k]).collect()
}

#[test]
fn names_and_parameters() {
    let mut names = BTreeSet::new();
    for e in Effect::ALL {
        assert!(names.insert(e.name()), "{e}: name given twice");
        assert_eq!(e.name().parse::<Effect>(), Ok(e));
        let p = e.parameters();
        assert!(!p.is_empty(), "{e}: no parameters");
        assert_eq!(
            p.iter().collect::<BTreeSet<_>>().len(),
            p.len(),
            "{e}: parameter named twice"
        );
    }
    assert!("no_such_effect".parse::<Effect>().is_err());
}

#[test]
fn each_overlay_changes_the_model_and_survives_its_file() {
    let Some(db) = common::gtm() else { return };
    let s = spec();
    let base = simulate(&s.aero_model(db).unwrap(), &s, 0)
        .final_state
        .to_array();
    let dir = tempfile::tempdir().unwrap();
    for e in Effect::ALL {
        let o = overlay(e, &s);
        assert!(!o.is_none(), "{e}: empty overlay");
        let text = toml::to_string(&o).unwrap();
        assert!(
            text.contains(e.name()),
            "{e}: the overlay's key is not the effect's name: {text}"
        );
        let path = dir.path().join(format!("{e}.toml"));
        std::fs::write(&path, &text).unwrap();
        assert_eq!(
            Effects::load(&path).unwrap(),
            o,
            "{e}: effects.toml round trip"
        );
        let mut with = s.clone();
        with.set_effects(&o).unwrap();
        let moved = simulate(&with.aero_model(db).unwrap(), &with, 0)
            .final_state
            .to_array();
        let d: f64 = base.iter().zip(&moved).map(|(a, b)| (a - b).abs()).sum();
        assert!(
            d > 1e-6,
            "{e}: the overlay does not change the run ({d:.1e})"
        );
    }
}

#[test]
fn each_effect_has_one_nonzero_regressor_per_parameter() {
    let Some(db) = common::gtm() else { return };
    let s = spec();
    let (info, m, _) = measure::synthesize(db, &s, &SynthOptions::default()).unwrap();
    let dir = tempfile::tempdir().unwrap();
    measure::write_run(dir.path(), &info, &m).unwrap();
    let run = Run::load(dir.path()).unwrap();
    let rows = measure::reduce(&run, &ReduceOptions::default()).unwrap();
    let samples: Vec<Sample> = rows.iter().map(|r| Sample::at(&info, r)).collect();
    let options = AeroOptions {
        method: s.aero.method,
        ..AeroOptions::default()
    };
    for e in Effect::ALL {
        let cols = e
            .regressors(
                db,
                &run,
                options,
                &samples,
                spinx::model::effects::Tether::DEFAULT_ARM_FT,
            )
            .unwrap();
        assert_eq!(
            cols.len(),
            e.parameters().len(),
            "{e}: one column per parameter"
        );
        for (j, c) in cols.iter().enumerate() {
            assert_eq!(c.len(), samples.len());
            assert!(
                c.iter().flatten().any(|x| *x != 0.0 && x.is_finite()),
                "{e}: column {j} ({}) is zero",
                e.parameters()[j]
            );
        }
    }
}

#[test]
fn each_overlay_fills_its_gpu_parameters_and_no_others() {
    let s = spec();
    let base = pack(std::slice::from_ref(&s), 25.0);
    let mut claimed = BTreeSet::new();
    for e in Effect::ALL {
        let mut with = s.clone();
        with.set_effects(&overlay(e, &s)).unwrap();
        let got = changed(&base, &pack(&[with], 25.0));
        let slots: BTreeSet<usize> = e.gpu_params().collect();
        assert!(!got.is_empty(), "{e}: the GPU does not see it");
        assert!(
            got.is_subset(&slots),
            "{e}: fills GPU parameters {got:?}, claims {slots:?}"
        );
        for k in slots {
            assert!(claimed.insert(k), "{e}: GPU parameter {k} claimed twice");
        }
    }
}

#[test]
fn each_effect_has_a_sweep_axis() {
    let s = spec();
    let base = pack(std::slice::from_ref(&s), 25.0);
    for e in Effect::ALL {
        let slots: BTreeSet<usize> = e.gpu_params().collect();
        let reached = AXIS_KEYS
            .iter()
            .filter(|(k, _)| k.starts_with("effects."))
            .any(|(k, _)| {
                let mut t = s.clone();
                apply(&mut t, k, &AxisValue::Num(value(e, "x").min(0.002))).is_ok()
                    && !changed(&base, &pack(&[t], 25.0)).is_disjoint(&slots)
            });
        assert!(reached, "{e}: no `effects.*` sweep axis sets it");
    }
}

//! Sweeps: expansion (counts, bounds, seeds), shards, resume, bad input.

mod common;

use std::path::Path;

use spinx::explore::axes::AxisValue;
use spinx::explore::plan::{self, Plan};
use spinx::explore::results::Shard;
use spinx::explore::scenario::Scenario;
use spinx::explore::sweep;

const BASE: &str = r#"name = "t"
[airframe]
preset = "m2s2"
[controls]
rudder = 30.0
aileron_left = 0.0
aileron_right = 0.0
elevator = 0.0
[aero]
method = "hykal"
[initial]
type = "launch"
alpha_deg = 50.0
v_fps = 60.0
spin_rate_deg_s = -250.0
[run]
duration_s = 3.0
window_s = 2.0
[[case]]
name = "a"
[[case]]
name = "b"
controls = { rudder = -30.0, aileron_left = 0.0, aileron_right = 0.0, elevator = 0.0 }
"#;

const SWEEP: &str = r#"
[sweep]
seed = 11
samples = 3
batch = 7
[[sweep.axis]]
key = "controls.aileron_with_spin"
start = 0.0
stop = 10.0
step = 5.0
[[sweep.axis]]
key = "aero.method"
values = ["dir", "hykal"]
[[sweep.axis]]
key = "initial.alpha_deg"
distribution = "uniform"
min = 40.0
max = 60.0
[[sweep.axis]]
key = "initial.v_fps"
distribution = "normal"
mean = 60.0
sd = 10.0
min = 55.0
max = 62.0
"#;

fn plan_of(text: &str) -> Result<Plan, String> {
    let path = Path::new("sw/t.toml");
    let sc = Scenario::parse(path, text).map_err(|e| e.to_string())?;
    plan::plan(path, sc.sweep.as_ref().expect("a sweep"), sc.runs).map_err(|e| e.to_string())
}

#[test]
fn grids_times_samples_times_cases() {
    let p = plan_of(&format!("{BASE}{SWEEP}")).unwrap();
    // 2 cases x 3 aileron x 2 methods x 3 samples.
    assert_eq!(p.len(), 36);
    assert_eq!(p.batches(), 6);
    let runs: Vec<_> = (0..p.len()).map(|i| p.run(i)).collect();
    // Last grid axis fastest, samples innermost, cases outermost.
    assert_eq!(runs[0].values[0], AxisValue::Num(0.0));
    assert_eq!(runs[0].values[1], AxisValue::Text("dir".into()));
    assert_eq!(runs[3].values[1], AxisValue::Text("hykal".into()));
    assert_eq!(runs[6].values[0], AxisValue::Num(5.0));
    assert_eq!(runs[18].case, "t/b");
    for r in &runs {
        let AxisValue::Num(a) = r.values[2] else {
            panic!()
        };
        assert!((40.0..60.0).contains(&a));
        let AxisValue::Num(v) = r.values[3] else {
            panic!()
        };
        assert!(
            (55.0..=62.0).contains(&v),
            "truncated normal within its bounds: {v}"
        );
        // With-spin aileron: left spin (rudder +30) is left up, right down; and the mirror.
        let c = r.spec.controls;
        let AxisValue::Num(w) = r.values[0] else {
            panic!()
        };
        if c.rudder > 0.0 {
            assert_eq!((c.aileron_left, c.aileron_right), (-w, w));
        } else {
            assert_eq!((c.aileron_left, c.aileron_right), (w, -w));
        }
    }
    // Samples of one grid point differ; the same seed gives the same draws, another seed not.
    assert_ne!(runs[0].values[2], runs[1].values[2]);
    let again = plan_of(&format!("{BASE}{SWEEP}")).unwrap();
    assert_eq!(again.run(17), runs[17]);
    let other = plan_of(&format!(
        "{BASE}{}",
        SWEEP.replace("seed = 11", "seed = 12")
    ))
    .unwrap();
    assert_ne!(other.run(17).values[2], runs[17].values[2]);
    // Uniform draws cover their range.
    let big = plan_of(&format!(
        "{BASE}{}",
        SWEEP.replace("samples = 3", "samples = 400")
    ))
    .unwrap();
    let mean: f64 = (0..big.len())
        .map(|i| match big.run(i).values[2] {
            AxisValue::Num(x) => x,
            _ => 0.0,
        })
        .sum::<f64>()
        / big.len() as f64;
    assert!((mean - 50.0).abs() < 0.5, "uniform mean {mean}");
}

#[test]
fn bad_sweeps_are_refused_clearly() {
    let bad =
        |from: &str, to: &str| plan_of(&format!("{BASE}{}", SWEEP.replace(from, to))).unwrap_err();
    let e = bad("controls.aileron_with_spin", "controls.flap");
    assert!(
        e.contains("sweep.axis[0].key") && e.contains("unknown axis `controls.flap`"),
        "{e}"
    );
    let e = bad("step = 5.0", "step = -5.0");
    assert!(
        e.contains("sweep.axis[0].step") && e.contains("wrong sign"),
        "{e}"
    );
    let e = bad("step = 5.0", "step = 0.0");
    assert!(e.contains("non-zero"), "{e}");
    let e = bad("values = [\"dir\", \"hykal\"]", "values = []");
    assert!(
        e.contains("sweep.axis[1].values") && e.contains("empty"),
        "{e}"
    );
    let e = bad(
        "values = [\"dir\", \"hykal\"]",
        "values = [\"dir\", \"kalman\"]",
    );
    assert!(e.contains("kalman"), "{e}");
    let e = bad("min = 55.0\nmax = 62.0\n", "");
    assert!(
        e.contains("sweep.axis[3].distribution") && e.contains("bounds"),
        "{e}"
    );
    let e = bad("distribution = \"uniform\"", "distribution = \"poisson\"");
    assert!(e.contains("poisson"), "{e}");
    // A distribution whose upper bound is not a valid value is refused up front.
    let e = bad("key = \"initial.alpha_deg\"", "key = \"airframe.ixz\"");
    assert!(e.contains("airframe.ixz") && e.contains("Ixx Izz"), "{e}");
    let e = bad("samples = 3", "samples = 0");
    assert!(e.contains("sweep.samples"), "{e}");
    let e = plan_of(&format!(
        "{BASE}{}",
        SWEEP.replace(
            "[[sweep.axis]]\nkey = \"initial.alpha_deg\"",
            "[[sweep.axis]]\nkey = \"initial.alpha_deg\"\nstep = 1.0"
        )
    ))
    .unwrap_err();
    assert!(e.contains("exactly one of"), "{e}");
    let e = plan_of(&format!(
        "{BASE}{}",
        SWEEP.replace("seed = 11", "seed = 11\nrepeat = 2")
    ))
    .unwrap_err();
    assert!(e.contains("sw/t.toml:") && e.contains("repeat"), "{e}");
}

#[test]
fn shards_merge_to_the_whole_and_resume_finishes_the_same_file() {
    let Some(db) = common::gtm() else { return };
    let text = format!("{BASE}{SWEEP}");
    let p = plan_of(&text).unwrap();
    let tmp = tempfile::tempdir().unwrap();
    let whole = tmp.path().join("whole");
    sweep::run_sweep(
        &common::cpu_job(&p, db, &whole, None, false, &text),
        &mut |_| {},
    )
    .unwrap();
    let read = |d: &Path, f: &str| std::fs::read_to_string(d.join(f)).unwrap();
    assert_eq!(read(&whole, "results.csv").lines().count(), 1 + p.len());

    // Three shards, merged.
    let dirs: Vec<_> = (1..=3)
        .map(|k| tmp.path().join(format!("shard{k}")))
        .collect();
    for (k, d) in dirs.iter().enumerate() {
        let s = Shard { k: k + 1, n: 3 };
        sweep::run_sweep(
            &common::cpu_job(&p, db, d, Some(s), false, &text),
            &mut |_| {},
        )
        .unwrap();
    }
    let merged = tmp.path().join("merged");
    sweep::merge(&dirs, &merged).unwrap();
    assert_eq!(read(&merged, "results.csv"), read(&whole, "results.csv"));
    assert_eq!(read(&merged, "summary.json"), read(&whole, "summary.json"));
    // A missing shard is named.
    let e = sweep::merge(&dirs[..2], &tmp.path().join("m2"))
        .unwrap_err()
        .to_string();
    assert!(e.contains("batches missing"), "{e}");

    // An interrupted sweep: delete two finished batches and the outputs, then resume.
    let partial = tmp.path().join("partial");
    sweep::run_sweep(
        &common::cpu_job(&p, db, &partial, None, false, &text),
        &mut |_| {},
    )
    .unwrap();
    for f in [
        "batches/b000001.csv",
        "batches/b000004.csv",
        "results.csv",
        "summary.json",
    ] {
        std::fs::remove_file(partial.join(f)).unwrap();
    }
    // Without --resume the directory is refused, with it the same file comes out.
    let e = sweep::run_sweep(
        &common::cpu_job(&p, db, &partial, None, false, &text),
        &mut |_| {},
    )
    .unwrap_err()
    .to_string();
    assert!(e.contains("--resume"), "{e}");
    sweep::run_sweep(
        &common::cpu_job(&p, db, &partial, None, true, &text),
        &mut |_| {},
    )
    .unwrap();
    assert_eq!(read(&partial, "results.csv"), read(&whole, "results.csv"));
    // Resuming a changed sweep is refused.
    let changed = text.replace("seed = 11", "seed = 13");
    let p2 = plan_of(&changed).unwrap();
    let e = sweep::run_sweep(
        &common::cpu_job(&p2, db, &partial, None, true, &changed),
        &mut |_| {},
    )
    .unwrap_err()
    .to_string();
    assert!(e.contains("different sweep"), "{e}");
}

#[test]
fn effect_axes_set_the_overlay() {
    let sc = Scenario::load(&common::b29r11_scenario()).unwrap();
    let mut s = sc.runs[0].clone();
    use spinx::explore::axes::apply;
    apply(&mut s, "effects.tether_lb", &AxisValue::Num(0.3)).unwrap();
    apply(&mut s, "effects.asymmetry_cn0", &AxisValue::Num(-0.004)).unwrap();
    apply(
        &mut s,
        "effects.aileron_effectiveness",
        &AxisValue::Num(0.5),
    )
    .unwrap();
    let t = s.effects.tether.unwrap();
    assert_eq!(
        (t.rearward_lb, t.down_lb, t.arm_ft),
        (0.3, 0.0, spinx::model::effects::Tether::DEFAULT_ARM_FT)
    );
    assert_eq!(s.effects.static_asymmetry.unwrap().cn, [-0.004, 0.0, 0.0]);
    assert_eq!(s.effects.aileron_effectiveness, Some(0.5));
    let err = apply(&mut s, "effects.ixz", &AxisValue::Bool(true)).unwrap_err();
    assert!(err.contains("takes a number"), "{err}");
    assert!(apply(&mut s, "effects.nonsense", &AxisValue::Num(1.0)).is_err());
}

/// The sweep of SWEEP with its first grid axis replaced by `axis` (TOML lines).
fn with_first_axis(axis: &str) -> Result<Plan, String> {
    let sweep = SWEEP.replace("start = 0.0\nstop = 10.0\nstep = 5.0", axis);
    plan_of(&format!("{BASE}{sweep}"))
}

#[test]
fn a_grid_step_of_1e_19_is_too_many_points_not_zero_runs() {
    let e = with_first_axis("start = 0.0\nstop = 20.0\nstep = 1e-19").unwrap_err();
    assert!(
        e.contains("sweep.axis[0].step") && e.contains("grid points") && e.contains("more than"),
        "{e}"
    );
}

#[test]
fn a_stop_of_inf_names_stop() {
    let e = with_first_axis("start = 0.0\nstop = inf\nstep = 1.0").unwrap_err();
    assert!(
        e.contains("sweep.axis[0].stop") && e.contains("stop must be finite, is inf"),
        "{e}"
    );
}

#[test]
fn four_axes_of_1e5_points_exceed_the_run_limit_without_overflow() {
    let mut text = format!("{BASE}\n[sweep]\nbatch = 256\n");
    for key in [
        "controls.aileron_with_spin",
        "controls.elevator",
        "initial.alpha_deg",
        "initial.spin_rate_deg_s",
    ] {
        text.push_str(&format!(
            "[[sweep.axis]]\nkey = \"{key}\"\nstart = -50.0\nstop = 49.999\nstep = 0.001\n"
        ));
    }
    let e = plan_of(&text).unwrap_err();
    // 2 cases x (1e5)^4: the true count, and the limit.
    assert!(
        e.contains("200000000000000000000 runs") && e.contains("more than the limit of 100000000"),
        "{e}"
    );
    // The limit is the scenario's to raise (or --max-runs).
    let small = format!(
        "{BASE}\n[sweep]\nmax_runs = 5\n[[sweep.axis]]\nkey = \"controls.rudder\"\nvalues = [10.0, 20.0, 30.0]\n"
    );
    let e = plan_of(&small).unwrap_err();
    assert!(e.contains("6 runs") && e.contains("limit of 5"), "{e}");
}

#[test]
fn the_max_runs_help_states_the_default() {
    let (_, out, _) = common::spinx(&["sweep", "--help"]);
    assert!(
        out.contains(&plan::DEFAULT_MAX_RUNS.to_string()),
        "sweep --help should state the default run limit: {out}"
    );
}

#[test]
fn the_truncated_normal_on_3_to_5_sd_never_falls_back_to_the_bound() {
    // Rejection had drawn 98 of 400 values exactly at 3.0. By the inverse CDF every draw lies
    // inside, and their mean is the truncated normal's: (phi(3) - phi(5)) / (Phi(5) - Phi(3))
    // = 3.2831 (sd of one draw 0.27, of the mean of 400 0.014).
    let n = 400;
    let draws: Vec<f64> = (0..n)
        .map(|i| plan::truncated_normal(0.0, 1.0, 3.0, 5.0, (i as f64 + 0.5) / n as f64))
        .collect();
    assert!(draws.iter().all(|x| *x > 3.0 && *x < 5.0));
    let mean = draws.iter().sum::<f64>() / n as f64;
    assert!((mean - 3.2831).abs() < 0.01, "mean {mean}");
    // Far in the tail, where the CDF underflows, still inside and near the lower bound.
    let far = plan::truncated_normal(0.0, 1.0, 40.0, 41.0, 0.5);
    assert!(far > 40.0 && far < 40.1, "{far}");
    // Below the mean, the mirror image.
    let low = plan::truncated_normal(0.0, 1.0, -5.0, -3.0, 0.5);
    let high = plan::truncated_normal(0.0, 1.0, 3.0, 5.0, 0.5);
    assert!((low + high).abs() < 1e-9, "{low} {high}");
}

/// A finished small sweep in `dir`: its plan, the scenario text and the whole results.csv.
fn finished(db: &'static spinx::model::database::Database, dir: &Path) -> (Plan, String, String) {
    let text = format!("{BASE}{SWEEP}");
    let p = plan_of(&text).unwrap();
    sweep::run_sweep(
        &common::cpu_job(&p, db, dir, None, false, &text),
        &mut |_| {},
    )
    .unwrap();
    let whole = std::fs::read_to_string(dir.join("results.csv")).unwrap();
    (p, text, whole)
}

#[test]
fn resume_redoes_a_batch_file_that_lost_a_row() {
    let Some(db) = common::gtm() else { return };
    let tmp = tempfile::tempdir().unwrap();
    let d = tmp.path().join("s");
    let (p, text, whole) = finished(db, &d);
    // Batch 2 loses its last row; a leftover temporary file lies beside it.
    let b = d.join("batches/b000002.csv");
    let t = std::fs::read_to_string(&b).unwrap();
    let lines: Vec<&str> = t.lines().collect();
    std::fs::write(&b, lines[..lines.len() - 1].join("\n") + "\n").unwrap();
    std::fs::write(d.join("batches/.b000003.csv.tmp999"), "partial").unwrap();
    let mut notes = Vec::new();
    sweep::run_sweep(&common::cpu_job(&p, db, &d, None, true, &text), &mut |m| {
        notes.push(m.to_owned())
    })
    .unwrap();
    assert!(
        notes
            .iter()
            .any(|n| n.contains("b000002.csv") && n.contains("running batch 2 again")),
        "{notes:?}"
    );
    assert_eq!(
        std::fs::read_to_string(d.join("results.csv")).unwrap(),
        whole
    );
    assert!(!d.join("batches/.b000003.csv.tmp999").exists());
    // Merging a shard whose batch lost a row is refused, naming the file.
    std::fs::write(&b, lines[..lines.len() - 1].join("\n") + "\n").unwrap();
    let e = sweep::merge(std::slice::from_ref(&d), &tmp.path().join("m"))
        .unwrap_err()
        .to_string();
    assert!(e.contains("b000002.csv") && e.contains("damaged"), "{e}");
}

#[test]
fn resume_or_merge_refuses_another_backend_effects_or_database() {
    let Some(db) = common::gtm() else { return };
    let tmp = tempfile::tempdir().unwrap();
    let d = tmp.path().join("s");
    let (p, text, _) = finished(db, &d);
    let meta = std::fs::read_to_string(d.join("sweep.json")).unwrap();
    for key in [
        "\"backend\": \"cpu\"",
        "\"precision\": \"f64\"",
        "\"database_hash\"",
        "\"spinx_version\"",
    ] {
        assert!(meta.contains(key), "sweep.json should record {key}: {meta}");
    }
    // Begun on a GPU (f32), resumed on the CPU (f64): refused, naming what differs.
    let gpu = meta
        .replace("\"backend\": \"cpu\"", "\"backend\": \"gpu\"")
        .replace("\"precision\": \"f64\"", "\"precision\": \"f32\"");
    std::fs::write(d.join("sweep.json"), &gpu).unwrap();
    let e = sweep::run_sweep(&common::cpu_job(&p, db, &d, None, true, &text), &mut |_| {})
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("backend: gpu -> cpu") && e.contains("precision: f32 -> f64"),
        "{e}"
    );
    // Begun with --effects, resumed without.
    let with_effects = meta.replace(
        "\"effects_hash\": null",
        "\"effects_hash\": \"0123456789abcdef\"",
    );
    std::fs::write(d.join("sweep.json"), &with_effects).unwrap();
    let e = sweep::run_sweep(&common::cpu_job(&p, db, &d, None, true, &text), &mut |_| {})
        .unwrap_err()
        .to_string();
    assert!(e.contains("effects: 0123456789abcdef -> none"), "{e}");
    // Another database.
    std::fs::write(
        d.join("sweep.json"),
        meta.replace("\"database_hash\": \"", "\"database_hash\": \"x"),
    )
    .unwrap();
    let e = sweep::run_sweep(&common::cpu_job(&p, db, &d, None, true, &text), &mut |_| {})
        .unwrap_err()
        .to_string();
    assert!(e.contains("database:"), "{e}");
    // A GPU shard does not merge with a CPU one.
    std::fs::write(d.join("sweep.json"), &meta).unwrap();
    let d2 = tmp.path().join("s2");
    finished(db, &d2);
    std::fs::write(d2.join("sweep.json"), &gpu).unwrap();
    let e = sweep::merge(&[d.clone(), d2.clone()], &tmp.path().join("m"))
        .unwrap_err()
        .to_string();
    assert!(e.contains("backend: cpu -> gpu"), "{e}");
}

#[test]
fn merge_refuses_an_out_that_is_one_of_its_inputs() {
    let Some(db) = common::gtm() else { return };
    let tmp = tempfile::tempdir().unwrap();
    let d = tmp.path().join("s");
    finished(db, &d);
    let before = std::fs::read_to_string(d.join("sweep.json")).unwrap();
    let e = sweep::merge(std::slice::from_ref(&d), &d)
        .unwrap_err()
        .to_string();
    assert!(e.contains("is one of the shards being merged"), "{e}");
    assert_eq!(
        std::fs::read_to_string(d.join("sweep.json")).unwrap(),
        before
    );
}

#[test]
fn missing_batches_are_counted_and_numbered() {
    let Some(db) = common::gtm() else { return };
    let tmp = tempfile::tempdir().unwrap();
    let text = format!("{BASE}{SWEEP}");
    let p = plan_of(&text).unwrap();
    let d = tmp.path().join("shard1");
    let s = Shard { k: 1, n: 3 };
    sweep::run_sweep(
        &common::cpu_job(&p, db, &d, Some(s), false, &text),
        &mut |_| {},
    )
    .unwrap();
    let e = sweep::merge(&[d], &tmp.path().join("m"))
        .unwrap_err()
        .to_string();
    // 36 runs in batches of 7: 6 batches, shard 1 of 3 holds 0 and 3.
    assert!(
        e.contains("4 of the sweep's 6 batches missing") && e.contains("batch 1, 2, 4, 5"),
        "{e}"
    );
}

#[test]
fn a_damaged_header_is_blamed_on_its_own_batch() {
    let Some(db) = common::gtm() else { return };
    let tmp = tempfile::tempdir().unwrap();
    let d = tmp.path().join("s");
    let (p, text, _) = finished(db, &d);
    let b = d.join("batches/b000000.csv");
    let t = std::fs::read_to_string(&b).unwrap();
    std::fs::write(&b, t.replacen("index,case,", "index,", 1)).unwrap();
    std::fs::remove_file(d.join("results.csv")).unwrap();
    let e = sweep::merge(std::slice::from_ref(&d), &tmp.path().join("m"))
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("b000000.csv") || e.contains("b000001.csv"),
        "{e}"
    );
    // Resumed, the sweep knows its header: batch 0 is the damaged one, and is done again.
    let mut notes = Vec::new();
    sweep::run_sweep(&common::cpu_job(&p, db, &d, None, true, &text), &mut |m| {
        notes.push(m.to_owned())
    })
    .unwrap();
    assert!(
        notes
            .iter()
            .any(|n| n.contains("b000000.csv") && n.contains("header")),
        "{notes:?}"
    );
}

#[test]
fn the_batch_size_changes_the_files_not_the_rows() {
    // The CPU path streams runs over all batches: batches of 1, 7 and all runs give one
    // results.csv, and every batch file is whole.
    let Some(db) = common::gtm() else { return };
    let tmp = tempfile::tempdir().unwrap();
    let mut csvs = Vec::new();
    for batch in [1, 7, 1000] {
        let text = format!("{BASE}{SWEEP}").replace("batch = 7", &format!("batch = {batch}"));
        let p = plan_of(&text).unwrap();
        let out = tmp.path().join(format!("b{batch}"));
        sweep::run_sweep(
            &common::cpu_job(&p, db, &out, None, false, &text),
            &mut |_| {},
        )
        .unwrap();
        let files = std::fs::read_dir(out.join("batches")).unwrap().count();
        assert_eq!(files, p.batches(), "batch {batch}");
        csvs.push(std::fs::read_to_string(out.join("results.csv")).unwrap());
    }
    assert_eq!(csvs[0], csvs[1]);
    assert_eq!(csvs[1], csvs[2]);
}

#[test]
fn gpu_lanes_of_zero_are_refused_naming_the_flag() {
    let (code, _, err) = common::spinx(&[
        "sweep",
        "scenarios/map-rudder-aileron.toml",
        "--gpu-lanes",
        "0",
    ]);
    assert_eq!(code, 2, "{err}");
    assert!(
        err.contains("--gpu-lanes") && err.contains("at least 1"),
        "{err}"
    );
}

/// A batch file that cannot be written (here a directory stands at its path) stops the sweep
/// with an error naming it: the batch files are written by a thread of their own, and its
/// failure must reach the caller, not be dropped while the workers go on.
#[test]
fn a_batch_file_that_cannot_be_written_stops_the_sweep_naming_it() {
    let Some(db) = common::gtm() else { return };
    let tmp = tempfile::tempdir().unwrap();
    let d = tmp.path().join("s");
    let text = format!("{BASE}{SWEEP}");
    let p = plan_of(&text).unwrap();
    let blocked = d.join("batches/b000001.csv");
    std::fs::create_dir_all(blocked.join("in-the-way")).unwrap();
    let e = sweep::run_sweep(
        &common::cpu_job(&p, db, &d, None, false, &text),
        &mut |_| {},
    )
    .expect_err("the batch cannot be written")
    .to_string();
    assert!(e.contains("b000001"), "{e}");
    assert!(!d.join("results.csv").exists());
}

//! Adaptive refinement (`[sweep.refine]`) at CI size: its rows are the full grid's rows, a
//! sharded or resumed refinement gives the same file, and bad refinements are refused naming
//! the key.

mod common;

use std::collections::HashMap;
use std::path::Path;

use spinx::explore::plan::{self, Plan};
use spinx::explore::results::Shard;
use spinx::explore::scenario::Scenario;
use spinx::explore::sweep;

/// b29r11 for 4 s, over rudder x with-spin aileron (9 x 9 points), two launches per point.
fn text(refine: &str) -> String {
    let base = common::b29r11_text(4.0, "");
    format!(
        "{base}
[sweep]
seed = 3
samples = 2
batch = 5
{refine}
[[sweep.axis]]
key = \"controls.rudder\"
start = 10.0
stop = 30.0
step = 2.5
[[sweep.axis]]
key = \"controls.aileron_with_spin\"
start = 0.0
stop = 20.0
step = 2.5
[[sweep.axis]]
key = \"initial.alpha_deg\"
distribution = \"uniform\"
min = 30.0
max = 70.0
"
    )
}

const REFINE: &str = "[sweep.refine]\nlevels = 1\n";

fn plan_of(text: &str) -> Result<Plan, String> {
    let dir = tempfile::tempdir().unwrap();
    let f = dir.path().join("r.toml");
    std::fs::write(&f, text).unwrap();
    let sc = Scenario::load(&f).map_err(|e| e.to_string())?;
    plan::plan(&f, sc.sweep.as_ref().unwrap(), sc.runs.clone()).map_err(|e| e.to_string())
}

/// results.csv as (index -> row without its level, level).
fn rows(dir: &Path) -> HashMap<String, (Vec<String>, String)> {
    let mut r = csv::Reader::from_path(dir.join("results.csv")).unwrap();
    let h = r.headers().unwrap().clone();
    let (ix, lv) = (
        h.iter().position(|c| c == "index").unwrap(),
        h.iter().position(|c| c == "level").unwrap(),
    );
    r.records()
        .map(|rec| {
            let rec = rec.unwrap();
            let mut v: Vec<String> = rec.iter().map(str::to_owned).collect();
            let level = v.remove(lv);
            (rec[ix].to_owned(), (v, level))
        })
        .collect()
}

#[test]
fn refined_rows_are_the_full_grids_rows_and_shards_and_resume_agree() {
    let Some(db) = common::gtm() else { return };
    let tmp = tempfile::tempdir().unwrap();
    let full_text = text("");
    let full_plan = plan_of(&full_text).unwrap();
    let full = tmp.path().join("full");
    sweep::run_sweep(
        &common::cpu_job(&full_plan, db, &full, None, false, &full_text),
        &mut |_| {},
    )
    .unwrap();
    let ref_text = text(REFINE);
    let p = plan_of(&ref_text).unwrap();
    let refined = tmp.path().join("refined");
    sweep::run_sweep(
        &common::cpu_job(&p, db, &refined, None, false, &ref_text),
        &mut |_| {},
    )
    .unwrap();

    let all = rows(&full);
    let some = rows(&refined);
    assert!(some.len() < all.len(), "{} of {}", some.len(), all.len());
    let mut levels = std::collections::BTreeMap::new();
    for (i, (row, level)) in &some {
        assert_eq!(row, &all[i].0, "run {i} differs from the full grid's");
        *levels.entry(level.clone()).or_insert(0) += 1;
    }
    // Level 0 is the coarse grid: rudder 10 to 30 x aileron 0 to 20 in steps of 5, two
    // launches each.
    assert_eq!(levels["0"], 5 * 5 * 2, "{levels:?}");
    assert!(
        levels.contains_key("1"),
        "the modes differ, so it refines: {levels:?}"
    );

    // Three shards, merged: the same file.
    let dirs: Vec<_> = (1..=3).map(|k| tmp.path().join(format!("s{k}"))).collect();
    for (k, d) in dirs.iter().enumerate() {
        let s = Shard { k: k + 1, n: 3 };
        sweep::run_sweep(
            &common::cpu_job(&p, db, d, Some(s), false, &ref_text),
            &mut |_| {},
        )
        .unwrap();
    }
    let merged = tmp.path().join("merged");
    sweep::merge(&dirs, &merged).unwrap();
    let read = |d: &Path| std::fs::read_to_string(d.join("results.csv")).unwrap();
    assert_eq!(read(&merged), read(&refined));
    let e = sweep::merge(&dirs[..2], &tmp.path().join("m2"))
        .unwrap_err()
        .to_string();
    assert!(e.contains("3/3"), "{e}");

    // Resume after losing a level-1 batch and the results: the same file.
    let lost = refined.join("batches/l01-b000000.csv");
    assert!(lost.is_file());
    std::fs::remove_file(&lost).unwrap();
    std::fs::remove_file(refined.join("results.csv")).unwrap();
    let before = read(&merged);
    sweep::run_sweep(
        &common::cpu_job(&p, db, &refined, None, true, &ref_text),
        &mut |_| {},
    )
    .unwrap();
    assert_eq!(read(&refined), before);
}

#[test]
fn bad_refinements_name_their_key() {
    let bad = |refine: &str| plan_of(&text(refine)).unwrap_err();
    let e = bad("[sweep.refine]\nlevels = 13\n");
    assert!(
        e.contains("sweep.refine.levels") && e.contains("1 to 12"),
        "{e}"
    );
    let e = bad("[sweep.refine]\nlevels = 4\n");
    assert!(
        e.contains("sweep.refine.levels") && e.contains("controls.rudder"),
        "{e}"
    );
    let e = bad("[sweep.refine]\nlevels = 1\naxes = [\"initial.alpha_deg\"]\n");
    assert!(
        e.contains("sweep.refine.axes") && e.contains("not a grid axis"),
        "{e}"
    );
    let e = bad("[sweep.refine]\nlevels = 1\naxes = [\"cg.x\"]\n");
    assert!(e.contains("sweep.refine.axes") && e.contains("cg.x"), "{e}");
    let e = bad("[sweep.refine]\nlevels = 1\non = \"mean_alpha_deg\"\n");
    assert!(e.contains("sweep.refine.tolerance"), "{e}");
    let e = bad("[sweep.refine]\nlevels = 1\non = \"colour\"\n");
    assert!(e.contains("sweep.refine.on"), "{e}");
    let e = bad("[sweep.refine]\nlevel = 1\n");
    assert!(e.contains("level"), "{e}");
}

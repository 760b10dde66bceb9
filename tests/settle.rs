//! Early termination (`[run] stop = "settled"`) against full-length runs, at CI size: every
//! 11th run of the rudder x aileron map and every 20th of the thesis runs, each integrated
//! both ways. The full validation (every shipped sweep) is in `results/README.md`.

mod common;

use spinx::explore::plan::plan;
use spinx::explore::scenario::Scenario;
use spinx::sim::ensemble::simulate_ensemble;
use spinx::sim::run::RunSpec;
use spinx::sim::settle::Stop;

fn every(scenario: &str, k: usize) -> Vec<RunSpec> {
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join(scenario);
    let sc = Scenario::load(&path).unwrap();
    let p = plan(&path, sc.sweep.as_ref().unwrap(), sc.runs.clone()).unwrap();
    (0..p.len()).step_by(k).map(|i| p.run(i).spec).collect()
}

#[test]
fn settled_runs_keep_the_full_runs_labels_and_means_in_under_half_the_time() {
    let Some(db) = common::gtm() else { return };
    let mut full = every("scenarios/map-rudder-aileron.toml", 11);
    full.extend(every("scenarios/thesis-runs.toml", 20));
    let settled: Vec<RunSpec> = full
        .iter()
        .map(|s| RunSpec {
            stop: Stop::Settled,
            ..s.clone()
        })
        .collect();
    let a = simulate_ensemble(db, &full, 0).unwrap();
    let b = simulate_ensemble(db, &settled, 0).unwrap();
    let (mut t_full, mut t_settled) = (0.0, 0.0);
    for ((spec, x), y) in full.iter().zip(&a).zip(&b) {
        let (cx, cy) = (&x.characteristics, &y.characteristics);
        assert_eq!(cx.mode, cy.mode, "{}", spec.name);
        assert!(y.steps <= x.steps);
        t_full += x.steps as f64 * spec.dt_s;
        t_settled += y.steps as f64 * spec.dt_s;
        if cx.mode.is_spin() {
            let da = cx.mean_alpha_deg.unwrap() - cy.mean_alpha_deg.unwrap();
            let dr = cx.mean_spin_rate_hat.unwrap() - cy.mean_spin_rate_hat.unwrap();
            assert!(da.abs() <= 0.5, "{}: mean alpha moved {da} deg", spec.name);
            assert!(
                dr.abs() <= 0.005,
                "{}: mean Omega b/2V moved {dr}",
                spec.name
            );
        }
    }
    let modes: std::collections::BTreeSet<_> =
        a.iter().map(|r| r.characteristics.mode.name()).collect();
    eprintln!(
        "{} runs ({modes:?}): {t_full:.0} simulated s full, {t_settled:.0} settled ({:.2}x)",
        full.len(),
        t_full / t_settled
    );
    assert!(
        modes.len() >= 3,
        "the sample should hold several modes: {modes:?}"
    );
    assert!(t_full >= 2.0 * t_settled, "{t_full} vs {t_settled}");
}

#[test]
fn stop_and_settle_keys_are_read_and_checked() {
    let dir = tempfile::tempdir().unwrap();
    let text = common::b29r11_text(60.0, "").replace(
        "[run]\n",
        "[settle]\nblock_s = 0.0\n[run]\nstop = \"settled\"\n",
    );
    let f = dir.path().join("s.toml");
    std::fs::write(&f, &text).unwrap();
    let e = Scenario::load(&f).unwrap_err().to_string();
    assert!(e.contains("settle.block_s"), "{e}");
    std::fs::write(&f, text.replace("block_s = 0.0", "block_s = 3.0")).unwrap();
    let sc = Scenario::load(&f).unwrap();
    assert_eq!(sc.runs[0].stop, Stop::Settled);
    assert_eq!(sc.runs[0].settle.block_s, 3.0);
    std::fs::write(&f, text.replace("stop = \"settled\"", "stop = \"soon\"")).unwrap();
    let e = Scenario::load(&f).unwrap_err().to_string();
    assert!(e.contains("stop"), "{e}");
}

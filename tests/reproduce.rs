//! The shipped sweep scenarios run end to end on a reduced size (CI); `spinx reproduce` runs
//! them in full.

mod common;

use spinx::explore::execution::Backend;
use spinx::explore::reproduce::{Reduced, reproduce};

#[test]
fn the_shipped_sweeps_run_on_a_reduced_size() {
    let Some(db) = common::gtm() else { return };
    let out = tempfile::tempdir().unwrap();
    let scenarios = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("scenarios");
    let reduced = Reduced {
        duration_s: 4.0,
        max_runs: 6,
    };
    let written = reproduce(
        &scenarios,
        out.path(),
        db,
        &Backend::Cpu,
        150,
        Some(reduced),
        &mut |_| {},
    )
    .expect("reduced reproduce runs");
    for product in [
        "thesis-runs",
        "aileron-sensitivity",
        "map-rudder-aileron",
        "map-aileron-effectiveness",
        "map-elevator-cg",
        "map-basin-b29r11",
    ] {
        let csv = std::fs::read_to_string(out.path().join(product).join("results.csv")).unwrap();
        assert_eq!(csv.lines().count(), 1 + 6, "{product}");
        assert!(out.path().join(product).join("summary.json").is_file());
    }
    // A refined map at reduced size is its first coarse cell: four corners, every launch.
    for (product, corners_times_samples) in [
        ("map-rudder-aileron-fine", 4 * 4),
        ("map-cg-aileron-b32r2", 4 * 2),
    ] {
        let csv = std::fs::read_to_string(out.path().join(product).join("results.csv")).unwrap();
        assert!(
            csv.lines().count() > corners_times_samples,
            "{product}: {}",
            csv.lines().count()
        );
    }
    // The standard pictures of the two pictured runs, and the sensitivity pictures.
    for png in [
        "spin-pictures/b29r11-time.png",
        "spin-pictures/b29r11-trajectory.png",
        "spin-pictures/b32r2-time.png",
        "spin-pictures/b32r2-trajectory.png",
        "map-basin-b29r11/basin.png",
    ] {
        let p = out.path().join(png);
        assert!(written.contains(&p), "{png} not written");
        assert!(std::fs::read(&p).unwrap().starts_with(b"\x89PNG"), "{png}");
    }
    for product in ["mc-uncertainty-b32r2", "mc-uncertainty-b29r11"] {
        let csv = std::fs::read_to_string(out.path().join(product).join("results.csv")).unwrap();
        assert_eq!(csv.lines().count(), 1 + 6, "{product}");
    }
    for md in [
        "thesis-runs/summary.md",
        "aileron-sensitivity/summary.md",
        "mc-uncertainty-b32r2/summary.md",
    ] {
        let text = std::fs::read_to_string(out.path().join(md)).unwrap();
        assert!(text.starts_with("# "), "{md}");
    }
    assert!(
        written
            .iter()
            .any(|p| p.extension().is_some_and(|e| e == "png"))
    );
    // The discovery demos write their reports.
    for demo in ["discover-b32r2-aileron", "discover-b29r11-tether"] {
        for f in [
            "report.json",
            "report.md",
            "effects.toml",
            "before.png",
            "after.png",
            "run.toml",
        ] {
            assert!(out.path().join(demo).join(f).is_file(), "{demo}/{f}");
        }
    }
    // The campaign demo writes one report for its five records.
    for f in [
        "campaign.md",
        "report.json",
        "effects.toml",
        "records/launch-1/run.toml",
    ] {
        assert!(
            out.path().join("discover-campaign-demo").join(f).is_file(),
            "discover-campaign-demo/{f}"
        );
    }
    // results/README.md: the key findings, read from the studies just written, then the
    // studies; every link names a directory reproduce wrote.
    let readme = std::fs::read_to_string(out.path().join("README.md")).unwrap();
    assert!(
        readme.starts_with("# Results\n\n## Key findings"),
        "{readme}"
    );
    let findings: Vec<&str> = readme
        .lines()
        .skip_while(|l| !l.starts_with("## Key findings"))
        .take_while(|l| !l.starts_with("## The studies"))
        .filter(|l| l.starts_with("- "))
        .collect();
    assert!(findings.len() >= 4, "{readme}");
    for f in &findings {
        let link = f.rsplit("](").next().unwrap().split(')').next().unwrap();
        let dir = link.split('/').next().unwrap();
        assert!(out.path().join(dir).is_dir(), "{f}: {dir} not written");
    }
    // No work directories are left behind.
    let hidden: Vec<_> = std::fs::read_dir(out.path())
        .unwrap()
        .filter_map(|e| e.ok())
        .filter(|e| e.file_name().to_string_lossy().starts_with('.'))
        .collect();
    assert!(hidden.is_empty());
}

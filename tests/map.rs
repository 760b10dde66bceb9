//! Map drawing on a small results file the test writes itself.

use spinx::plot::{MapSpec, draw_map};

fn results(dir: &std::path::Path) -> std::path::PathBuf {
    let p = dir.join("results.csv");
    let mut text = String::from("index,rudder,controls.aileron_with_spin,mean_alpha_deg,mode\n");
    let mut i = 0;
    for r in [-30.0, 0.0, 30.0] {
        for a in [0.0, 10.0, 20.0] {
            for k in 0..3 {
                let mode = if a >= 20.0 && k > 0 {
                    "steep_nonoscillatory"
                } else {
                    "oscillatory"
                };
                let alpha = if mode == "oscillatory" {
                    35.0 + k as f64
                } else {
                    21.0
                };
                text.push_str(&format!("{i},{r},{a},{alpha},{mode}\n"));
                i += 1;
            }
        }
    }
    std::fs::write(&p, text).unwrap();
    p
}

fn spec(color: &str) -> MapSpec {
    MapSpec {
        x: "controls.aileron_with_spin".into(),
        y: "rudder".into(),
        color: color.into(),
        filters: vec![],
        bins: 8,
        max_levels: 64,
        title: None,
    }
}

fn is_png(p: &std::path::Path) -> bool {
    std::fs::read(p).is_ok_and(|b| b.len() > 1000 && b.starts_with(b"\x89PNG"))
}

#[test]
fn mode_and_characteristic_maps_are_drawn() {
    let dir = tempfile::tempdir().unwrap();
    let csv = results(dir.path());
    let out = dir.path().join("modes.png");
    let summary = draw_map(&csv, &spec("mode"), &out).unwrap();
    assert!(is_png(&out));
    assert_eq!(summary, "steep_nonoscillatory 6, oscillatory 21");
    let out = dir.path().join("alpha.png");
    let summary = draw_map(&csv, &spec("mean_alpha_deg"), &out).unwrap();
    assert!(is_png(&out));
    // Cell means: (35 + 36 + 37) / 3 = 36 at 0 deg; (35 + 21 + 21) / 3 at 20 deg.
    assert!(summary.contains("from 25.667 to 36.000"), "{summary}");
    // A filter keeps one slice.
    let mut s = spec("mode");
    s.filters = vec![("rudder".into(), "30".into())];
    let summary = draw_map(&csv, &s, &dir.path().join("r30.png")).unwrap();
    assert_eq!(summary, "steep_nonoscillatory 2, oscillatory 7");
}

#[test]
fn bad_map_requests_are_refused_without_a_partial_file() {
    let dir = tempfile::tempdir().unwrap();
    let csv = results(dir.path());
    let out = dir.path().join("x.png");
    let mut s = spec("mode");
    s.x = "flaps".into();
    let e = draw_map(&csv, &s, &out).unwrap_err().to_string();
    assert!(
        e.contains("results.csv:1") && e.contains("`flaps`") && e.contains("no such column"),
        "{e}"
    );
    let mut s = spec("mode");
    s.filters = vec![("rudder".into(), "45".into())];
    let e = draw_map(&csv, &s, &out).unwrap_err().to_string();
    assert!(e.contains("no rows"), "{e}");
    let e = draw_map(&csv, &spec("mode"), &dir.path().join("x.jpg"))
        .unwrap_err()
        .to_string();
    assert!(e.contains(".png"), "{e}");
    assert!(!out.exists());
    let leftovers: Vec<_> = std::fs::read_dir(dir.path())
        .unwrap()
        .filter_map(|e| e.ok())
        .filter(|e| e.file_name().to_string_lossy().contains("tmp"))
        .collect();
    assert!(leftovers.is_empty());
}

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
        direction: false,
        boundaries: Vec::new(),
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

/// The results file with `edit` applied to data line `line` (1-based, after the header).
fn edited(dir: &std::path::Path, line: usize, edit: impl Fn(&str) -> String) -> std::path::PathBuf {
    let p = results(dir);
    let text = std::fs::read_to_string(&p).unwrap();
    let out: Vec<String> = text
        .lines()
        .enumerate()
        .map(|(i, l)| if i == line { edit(l) } else { l.to_owned() })
        .collect();
    std::fs::write(&p, out.join("\n") + "\n").unwrap();
    p
}

/// No temporary file is left in `dir` (only the results and any finished PNG).
fn no_leftovers(dir: &std::path::Path) {
    for e in std::fs::read_dir(dir).unwrap() {
        let name = e.unwrap().file_name().to_string_lossy().into_owned();
        assert!(!name.starts_with('.'), "left behind: {name}");
    }
}

#[test]
fn map_whose_colour_column_has_no_finite_value_is_an_error_not_a_panic() {
    let dir = tempfile::tempdir().unwrap();
    let p = results(dir.path());
    let text = std::fs::read_to_string(&p).unwrap();
    // A divergent slice: no characteristic has a value.
    let text: String = text
        .lines()
        .enumerate()
        .map(|(i, l)| {
            if i == 0 {
                l.to_owned()
            } else {
                let f: Vec<&str> = l.split(',').collect();
                format!("{},{},{},NaN,divergent", f[0], f[1], f[2])
            }
        })
        .collect::<Vec<_>>()
        .join("\n");
    std::fs::write(&p, text + "\n").unwrap();
    let out = dir.path().join("alpha.png");
    let e = draw_map(&p, &spec("mean_alpha_deg"), &out)
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("has no finite value") && e.contains("mean_alpha_deg"),
        "{e}"
    );
    assert!(!out.exists());
    no_leftovers(dir.path());
}

#[test]
fn map_with_a_nan_or_inf_colour_cell_leaves_it_blank() {
    let dir = tempfile::tempdir().unwrap();
    let p = results(dir.path());
    let text = std::fs::read_to_string(&p)
        .unwrap()
        .replacen(",35,", ",inf,", 1)
        .replacen(",36,", ",NaN,", 1);
    std::fs::write(&p, text).unwrap();
    let out = dir.path().join("alpha.png");
    let summary = draw_map(&p, &spec("mean_alpha_deg"), &out).unwrap();
    assert!(is_png(&out));
    assert!(
        summary.contains("2 runs without a finite value left out"),
        "{summary}"
    );
    no_leftovers(dir.path());
}

#[test]
fn map_with_inf_in_x_is_an_error_not_a_hang() {
    let dir = tempfile::tempdir().unwrap();
    let p = edited(dir.path(), 4, |l| {
        let f: Vec<&str> = l.split(',').collect();
        format!("{},{},inf,{},{}", f[0], f[1], f[3], f[4])
    });
    let e = draw_map(&p, &spec("mode"), &dir.path().join("m.png"))
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("results.csv:5")
            && e.contains("controls.aileron_with_spin")
            && e.contains("finite"),
        "{e}"
    );
    no_leftovers(dir.path());
}

#[test]
fn map_with_a_nan_x_cell_is_an_error() {
    let dir = tempfile::tempdir().unwrap();
    let p = edited(dir.path(), 3, |l| {
        let f: Vec<&str> = l.split(',').collect();
        format!("{},{},NaN,{},{}", f[0], f[1], f[3], f[4])
    });
    let e = draw_map(&p, &spec("mode"), &dir.path().join("m.png"))
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("results.csv:4") && e.contains("not a finite number"),
        "{e}"
    );
}

#[test]
fn map_with_an_unknown_mode_is_an_error() {
    let dir = tempfile::tempdir().unwrap();
    let p = edited(dir.path(), 2, |l| l.replace("oscillatory", "wobbly"));
    let e = draw_map(&p, &spec("mode"), &dir.path().join("m.png"))
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("results.csv:3") && e.contains("unknown mode \"wobbly\""),
        "{e}"
    );
}

#[cfg(unix)]
#[test]
fn a_file_size_limit_is_an_error_with_no_leftover_not_a_silent_death() {
    // Under `ulimit -f` a write past the limit used to kill spinx with SIGXFSZ, leaving its
    // temporary file. Now the write fails, spinx says so, and the temporary file goes.
    let dir = tempfile::tempdir().unwrap();
    let csv = results(dir.path());
    let out = dir.path().join("modes.png");
    let cmd = format!(
        "ulimit -f 2; exec '{}' map '{}' --x controls.aileron_with_spin --y rudder --out '{}'",
        env!("CARGO_BIN_EXE_spinx"),
        csv.display(),
        out.display()
    );
    let o = std::process::Command::new("sh")
        .arg("-c")
        .arg(&cmd)
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(1), "{err}");
    assert!(
        err.contains("modes.png") && err.to_lowercase().contains("too large"),
        "{err}"
    );
    assert!(!out.exists());
    no_leftovers(dir.path());
}

#[test]
fn a_direction_map_needs_the_direction_column_and_draws_with_it() {
    let d = tempfile::tempdir().unwrap();
    let p = results(d.path());
    let mut s = spec("mode");
    s.direction = true;
    let e = draw_map(&p, &s, &d.path().join("m.png")).unwrap_err();
    assert!(e.to_string().contains("direction"), "{e}");
    // With the column: right spins where rudder is negative (TER), left elsewhere.
    let text = std::fs::read_to_string(&p).unwrap();
    let mut out = String::new();
    for (i, line) in text.lines().enumerate() {
        let dir = if i == 0 {
            "direction"
        } else if line.split(',').nth(1) == Some("-30") {
            "right"
        } else {
            "left"
        };
        out.push_str(&format!("{line},{dir}\n"));
    }
    std::fs::write(&p, out).unwrap();
    draw_map(&p, &s, &d.path().join("m.png")).unwrap();
    assert!(is_png(&d.path().join("m.png")));
}

/// A filter that keeps one value of a refined axis (one CG row of the refined CG map) draws a
/// one-row map: the finest grid of a single value has no spacing, and it used to give a NaN
/// axis range and a panic in the plotting library.
#[test]
fn one_row_of_a_refined_map_is_drawn() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("row.png");
    let spec = MapSpec {
        y: "cg.x".into(),
        filters: vec![("cg.x".into(), "15".into())],
        ..spec("mode")
    };
    let summary = draw_map(
        std::path::Path::new("results/map-cg-aileron-b32r2/results.csv"),
        &spec,
        &out,
    )
    .unwrap();
    assert!(is_png(&out), "{summary}");
}

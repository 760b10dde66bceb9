//! Issue 28: the pictures are report-grade: no text (or anything else) runs off the canvas.
//! A picture passes when its outermost pixels are all background: every chart keeps a margin,
//! so a legend, a title or a tick label that reaches the edge was cut there. Checked on every
//! picture `spinx reproduce` wrote into `results/`, and on pictures rendered here from inputs
//! that stress the layout (long legend entries, many modes, a short history).

use std::path::{Path, PathBuf};

/// The first pixel of the border of `png` that is not white, if any.
fn first_inked_edge_pixel(png: &Path) -> Option<(u32, u32, [u8; 3])> {
    let img = image::open(png)
        .unwrap_or_else(|e| panic!("{}: {e}", png.display()))
        .to_rgb8();
    let (w, h) = img.dimensions();
    let border = (0..w)
        .flat_map(|x| [(x, 0), (x, h - 1)])
        .chain((0..h).flat_map(|y| [(0, y), (w - 1, y)]));
    for (x, y) in border {
        let p = img.get_pixel(x, y).0;
        if p != [255, 255, 255] {
            return Some((x, y, p));
        }
    }
    None
}

fn pngs(dir: &Path, out: &mut Vec<PathBuf>) {
    for e in std::fs::read_dir(dir).unwrap() {
        let p = e.unwrap().path();
        if p.is_dir() {
            pngs(&p, out);
        } else if p.extension().is_some_and(|x| x == "png") {
            out.push(p);
        }
    }
}

fn assert_within_canvas(files: &[PathBuf]) {
    let bad: Vec<String> = files
        .iter()
        .filter_map(|f| {
            first_inked_edge_pixel(f)
                .map(|(x, y, p)| format!("{} at ({x}, {y}): {p:?}", f.display()))
        })
        .collect();
    assert!(
        bad.is_empty(),
        "pictures inked at their edge:\n{}",
        bad.join("\n")
    );
}

#[test]
fn every_picture_in_results_keeps_its_text_inside_the_canvas() {
    let mut files = Vec::new();
    pngs(
        &Path::new(env!("CARGO_MANIFEST_DIR")).join("results"),
        &mut files,
    );
    assert!(files.len() >= 20, "results/ holds {} pictures", files.len());
    assert_within_canvas(&files);
}

/// A history of `seconds` of a steep helix: what `spinx run --plot` draws.
fn helix(seconds: f64) -> spinx::plot::HistoryColumns {
    let n = (seconds * 150.0) as usize;
    let t: Vec<f64> = (0..=n).map(|i| i as f64 / 150.0).collect();
    let f = |g: &dyn Fn(f64) -> f64| t.iter().map(|&t| g(t)).collect::<Vec<f64>>();
    spinx::plot::HistoryColumns {
        x_ft: f(&|t| 0.5 * (7.0 * t).cos()),
        y_ft: f(&|t| 0.5 * (7.0 * t).sin()),
        z_ft: f(&|t| 60.0 * t),
        alpha_deg: f(&|t| 35.0 + 10.0 * (7.0 * t).sin()),
        beta_deg: f(&|t| 5.0 * (7.0 * t).cos()),
        p_deg_s: f(&|t| -300.0 + 100.0 * (7.0 * t).sin()),
        q_deg_s: f(&|t| 20.0 * (7.0 * t).cos()),
        r_deg_s: f(&|_| -250.0),
        airspeed_fps: f(&|t| 60.0 + (7.0 * t).sin()),
        spin_rate_hat: f(&|t| 0.16 + 0.02 * (7.0 * t).sin()),
        t_s: t.clone(),
        controls: Some([30.0, -20.0, 20.0, -30.0]),
        window_s: Some(seconds / 2.0),
        ..Default::default()
    }
}

#[test]
fn rendered_pictures_keep_their_text_inside_the_canvas() {
    let dir = tempfile::tempdir().unwrap();
    let mut files =
        spinx::plot::plot_run(dir.path(), "b00r0/a-long-case-name", &helix(8.0)).unwrap();
    files.extend(
        spinx::plot::plot_run_span(dir.path(), "span", &helix(8.0), Some((2.0, 3.0))).unwrap(),
    );
    // A recovery: the controls move at the input, and the input and t_r are marked.
    let mut recovery = helix(8.0);
    recovery.control_steps = vec![(5.0, [-45.0, 0.0, 0.0, 20.0]), (7.0, [0.0; 4])];
    recovery.window_end_s = Some(5.0);
    recovery.events = vec![
        (5.0, "input: with-spin-aileron".into()),
        (7.9, "recovered".into()),
    ];
    files.extend(spinx::plot::plot_run(dir.path(), "recovery", &recovery).unwrap());
    // Every mode on one map, with counts of six digits: the longest legend lines there are.
    let mut csv = String::from("x,y,mode,direction\n");
    let modes = spinx::sim::spin::Mode::ALL;
    for i in 0..400_000usize {
        let m = modes[i % modes.len()];
        csv.push_str(&format!("{},{},{},left\n", i % 7, (i / 7) % 5, m.name()));
    }
    let results = dir.path().join("results.csv");
    std::fs::write(&results, csv).unwrap();
    let spec = spinx::plot::MapSpec {
        x: "x".into(),
        y: "y".into(),
        color: "mode".into(),
        filters: Vec::new(),
        bins: 16,
        max_levels: 64,
        title: Some("every mode, with counts of six digits".into()),
        direction: true,
        boundaries: Vec::new(),
    };
    let map = dir.path().join("map.png");
    spinx::plot::draw_map(&results, &spec, &map).unwrap();
    files.push(map);
    assert_within_canvas(&files);
}

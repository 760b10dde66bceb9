#![allow(clippy::needless_range_loop)] // index loops read clearest over parallel arrays here
//! Measured runs: synthesis from a simulation, the Appendix A reduction, and bad input.

mod common;

use spinx::identify::measure::{self, ReduceOptions, Run, SynthOptions};
use spinx::model::aero::AeroModel;
use spinx::model::blending::Method;
use spinx::sim::run::RunSpec;

fn b29r11(seconds: f64) -> RunSpec {
    common::b29r11(seconds)
}

#[test]
fn noise_free_round_trip_recovers_the_model_coefficients() {
    let Some(db) = common::gtm() else { return };
    let spec = b29r11(20.0);
    let (info, m, history) = measure::synthesize(db, &spec, &SynthOptions::default()).unwrap();
    let dir = tempfile::tempdir().unwrap();
    measure::write_run(dir.path(), &info, &m).unwrap();
    let run = Run::load(dir.path()).unwrap();
    // Noise-free data: the 7 Hz cutoff meant for the tunnel's noise would cut real content of
    // the angular accelerations, so the round trip uses 15 Hz (at 7 Hz: Cm 1.9e-2, Cn 7.6e-3).
    let opts = ReduceOptions {
        cutoff_hz: 15.0,
        ..ReduceOptions::default()
    };
    let reduced = measure::reduce(&run, &opts).unwrap();
    // The model along the true trajectory at the same instants (after the launch transient).
    let model = AeroModel::new(db, spec.aero, spec.controls, &spec.airframe).unwrap();
    let mut sq = [0.0; 6];
    let mut scale = [0.0; 6];
    let mut n = 0.0;
    for r in reduced.iter().filter(|r| r.t_s >= 3.0) {
        let i = (r.t_s * 150.0).round() as usize;
        let h = &history[i];
        assert!((h.t_s - r.t_s).abs() < 1e-9);
        let st = spinx::model::aero::AeroState::from_angles(
            h.alpha_deg,
            h.beta_deg,
            h.p_deg_s.to_radians(),
            h.q_deg_s.to_radians(),
            h.r_deg_s.to_radians(),
            h.airspeed_fps,
        );
        let want = model.eval(&st).coeffs;
        let got = r.coeffs();
        for k in 0..6 {
            sq[k] += (got[k] - want[k]).powi(2);
            scale[k] += want[k].powi(2);
        }
        n += 1.0;
    }
    let names = spinx::model::coeffs::BODY;
    let mut report = Vec::new();
    for k in 0..6 {
        let rms = (sq[k] / n).sqrt();
        let size = (scale[k] / n).sqrt();
        report.push(format!(
            "{} rms err {rms:.2e} (rms value {size:.3})",
            names[k]
        ));
    }
    eprintln!("round trip over {n} samples: {}", report.join("; "));
    // Stated per-axis limits on the RMS error, about 2-3x what was measured (CX 7.5e-4,
    // CY 1.4e-3, CZ 2.5e-3, Cl 2.4e-4, Cm 2.2e-3, Cn 4.0e-4; CZ and Cm carry the tunnel speed
    // interpolated between the 1 s pitot updates; RMS values of the coefficients: CX 0.009,
    // CY 0.18, CZ 1.5, Cl 0.017, Cm 0.90, Cn 0.013).
    let limits = [2.5e-3, 4e-3, 6e-3, 5e-4, 5e-3, 1e-3];
    for k in 0..6 {
        let rms = (sq[k] / n).sqrt();
        assert!(
            rms < limits[k],
            "{}: rms {rms:e} over limit {}",
            names[k],
            limits[k]
        );
    }
}

#[test]
fn the_fourier_filter_keeps_low_frequencies_and_removes_high_ones() {
    let rate = 150.0;
    let x: Vec<f64> = (0..1500)
        .map(|i| {
            let t = i as f64 / rate;
            3.0 + 2.0 * t
                + (std::f64::consts::TAU * 1.0 * t).sin()
                + 0.5 * (std::f64::consts::TAU * 20.0 * t).sin()
        })
        .collect();
    let y = measure::fourier_lowpass(&x, rate, 7.0);
    for i in 150..1350 {
        let t = i as f64 / rate;
        let want = 3.0 + 2.0 * t + (std::f64::consts::TAU * t).sin();
        assert!((y[i] - want).abs() < 0.02, "t {t}: {} vs {want}", y[i]);
    }
    // Quadratic fits differentiate a parabola exactly.
    let p: Vec<f64> = (0..50)
        .map(|i| {
            let t = i as f64 * 0.01;
            1.0 + 2.0 * t + 3.0 * t * t
        })
        .collect();
    let (d1, d2) = measure::local_quadratic(&p, 0.01, 4);
    for i in 0..50 {
        let t = i as f64 * 0.01;
        assert!((d1[i] - (2.0 + 6.0 * t)).abs() < 1e-9 && (d2[i] - 6.0).abs() < 1e-7);
    }
}

#[test]
fn bad_runs_are_refused_clearly() {
    let Some(db) = common::gtm() else { return };
    let (info, m, _) = measure::synthesize(db, &b29r11(2.0), &SynthOptions::default()).unwrap();
    let dir = tempfile::tempdir().unwrap();
    measure::write_run(dir.path(), &info, &m).unwrap();
    let csv = std::fs::read_to_string(dir.path().join("measured.csv")).unwrap();
    let toml = std::fs::read_to_string(dir.path().join("run.toml")).unwrap();
    let err = |csv_text: &str, toml_text: &str| {
        let d = tempfile::tempdir().unwrap();
        std::fs::write(d.path().join("measured.csv"), csv_text).unwrap();
        std::fs::write(d.path().join("run.toml"), toml_text).unwrap();
        Run::load(d.path()).unwrap_err().to_string()
    };
    let mut lines: Vec<String> = csv.lines().map(String::from).collect();
    let e = err(&csv.replacen(",vtunnel_fps", "", 1), &toml);
    assert!(
        e.contains("measured.csv:1") && e.contains("vtunnel_fps"),
        "{e}"
    );
    // A column in the header that the rows lack: the first row is refused.
    let e = err(&csv.replacen("vtunnel_fps", "vtunnel_fps,extra", 1), &toml);
    assert!(e.contains("measured.csv:2") && e.contains("fields"), "{e}");
    let saved = lines[10].clone();
    let mut cells: Vec<String> = saved.split(',').map(String::from).collect();
    cells[4] = "NaN".into();
    lines[10] = cells.join(",");
    let e = err(&lines.join("\n"), &toml);
    assert!(
        e.contains("measured.csv:11") && e.contains("phi_deg") && e.contains("non-finite"),
        "{e}"
    );
    lines[10] = saved;
    let mut gap = lines.clone();
    gap.remove(20);
    let e = err(&gap.join("\n"), &toml);
    assert!(e.contains("measured.csv:21") && e.contains("gap"), "{e}");
    let mut cells: Vec<String> = lines[30].split(',').map(String::from).collect();
    let t: f64 = cells[0].parse().unwrap();
    cells[0] = format!("{}", t + 0.002);
    lines[30] = cells.join(",");
    let e = err(&lines.join("\n"), &toml);
    assert!(
        e.contains("measured.csv:31") && e.contains("departs from the 150 Hz grid"),
        "{e}"
    );
    let no_mass =
        toml.split("[mass]").next().unwrap().to_owned() + &toml[toml.find("[cg]").unwrap()..];
    let e = err(&csv, &no_mass);
    assert!(e.contains("run.toml") && e.contains("mass"), "{e}");
}

#[test]
fn matching_ranks_the_method_that_made_the_data_first() {
    let Some(db) = common::gtm() else { return };
    for method in [Method::Hykal, Method::Dir] {
        let mut spec = b29r11(12.0);
        spec.aero.method = method;
        let (info, m, _) = measure::synthesize(db, &spec, &SynthOptions::default()).unwrap();
        let dir = tempfile::tempdir().unwrap();
        measure::write_run(dir.path(), &info, &m).unwrap();
        let run = Run::load(dir.path()).unwrap();
        let rows = measure::reduce(&run, &ReduceOptions::default()).unwrap();
        let methods = [
            Method::Dir,
            Method::Hykal,
            Method::Kal2d,
            Method::Exrr,
            Method::Foo,
        ];
        let ranked = spinx::identify::matching::match_methods(db, &run, &rows, &methods).unwrap();
        eprintln!(
            "{method}: {:?}",
            ranked
                .iter()
                .map(|r| (r.method, r.mean_rms))
                .collect::<Vec<_>>()
        );
        assert_eq!(ranked[0].method, method);
        assert!(ranked[0].mean_rms < 0.01, "{}", ranked[0].mean_rms);
        // The plots are drawn.
        let model = spinx::identify::matching::model_along(db, &run, spec.aero, &rows).unwrap();
        let png = dir.path().join("m.png");
        spinx::identify::matching::plot_histories(&png, "t", &rows, &model, "model").unwrap();
        assert!(std::fs::read(&png).unwrap().starts_with(b"\x89PNG"));
    }
}

/// RMS over all six body axes of measured minus model, with the model built from `effects`.
fn gap(
    db: &spinx::model::database::Database,
    spec: &RunSpec,
    run: &Run,
    rows: &[measure::Reduced],
    effects: &spinx::model::effects::Effects,
) -> f64 {
    let model =
        AeroModel::with_effects(db, spec.aero, spec.controls, &spec.airframe, effects).unwrap();
    let qs = |r: &measure::Reduced| {
        0.5 * run.info.air.rho_slug_ft3 * r.v_fps * r.v_fps * run.info.geometry.s_ft2
    };
    let mut s = 0.0;
    for r in rows.iter().filter(|r| r.t_s > 2.0) {
        let st = spinx::model::aero::AeroState::from_angles(
            r.alpha_deg,
            r.beta_deg,
            r.p_deg_s.to_radians(),
            r.q_deg_s.to_radians(),
            r.r_deg_s.to_radians(),
            r.v_fps,
        );
        let mut c = model.eval(&st).coeffs;
        if let Some(t) = &effects.tether {
            // The tether is a load, not an aerodynamic coefficient: as one, F / (qbar S).
            let (f, m) = t.loads();
            let q = qs(r);
            for k in 0..3 {
                c[k] += f[k] / q;
            }
            c[4] += m[1] / (q * run.info.geometry.cbar_ft);
        }
        let got = r.coeffs();
        s += (0..6).map(|k| (got[k] - c[k]).powi(2)).sum::<f64>();
    }
    s.sqrt()
}

#[test]
fn hidden_effects_show_in_the_reduced_coefficients_and_the_overlay_explains_them() {
    use spinx::model::effects::{Effects, StaticAsymmetry, Tether};
    let Some(db) = common::gtm() else { return };
    let mut cases: Vec<(&str, Effects)> = vec![
        (
            "tether",
            Effects {
                tether: Some(Tether {
                    rearward_lb: 0.4,
                    down_lb: 0.0,
                    arm_ft: spinx::model::effects::Tether::DEFAULT_ARM_FT,
                }),
                ..Default::default()
            },
        ),
        (
            "rate_damping",
            Effects {
                rate_damping: Some(1.5),
                ..Default::default()
            },
        ),
        (
            "rotary_scale",
            Effects {
                rotary_scale: Some(0.8),
                ..Default::default()
            },
        ),
        (
            "rudder_effectiveness",
            Effects {
                rudder_effectiveness: Some(0.6),
                ..Default::default()
            },
        ),
        (
            "static_asymmetry",
            Effects {
                static_asymmetry: Some(StaticAsymmetry {
                    cy: [0.02, 0.0, 0.0],
                    cl: [0.003, 0.0, 0.0],
                    cn: [-0.005, 0.002, 0.0],
                }),
                ..Default::default()
            },
        ),
    ];
    cases.push(("none", Effects::default()));
    for (name, effects) in cases {
        let mut spec = b29r11(10.0);
        spec.effects = effects.clone();
        let (info, m, _) = measure::synthesize(db, &spec, &SynthOptions::default()).unwrap();
        let dir = tempfile::tempdir().unwrap();
        measure::write_run(dir.path(), &info, &m).unwrap();
        let run = Run::load(dir.path()).unwrap();
        let rows = measure::reduce(
            &run,
            &ReduceOptions {
                cutoff_hz: 15.0,
                ..Default::default()
            },
        )
        .unwrap();
        let base = gap(db, &spec, &run, &rows, &Effects::default());
        let with = gap(db, &spec, &run, &rows, &effects);
        eprintln!("{name}: gap without the effect {base:.3}, with it {with:.3}");
        if name == "none" {
            assert!((base - with).abs() < 1e-12);
        } else {
            assert!(with < 0.5 * base, "{name}: {with} vs {base}");
        }
    }
}

#[test]
fn without_air_forces_the_model_falls_freely_in_the_tunnel_frame_whatever_the_tunnel_speed() {
    // With rho = 0 nothing but gravity acts: in the tunnel (the inertial frame) the model must
    // fall as z0 + (w0 - V_T0) t + g t^2 / 2 (w0 the launch descent through the air, V_T0 the
    // air's rise at launch), however the operator then drives the air, while in the air frame
    // the dynamics saw the air's acceleration as an apparent gravity.
    let Some(db) = common::gtm() else { return };
    let mut spec = b29r11(2.0);
    spec.rho_slug_ft3 = 0.0;
    let model = AeroModel::new(db, spec.aero, spec.controls, &spec.airframe).unwrap();
    let opts = SynthOptions::default();
    let flight = measure::fly_in_tunnel(&model, &spec, &opts).unwrap();
    let h0 = &flight.history[0];
    let s0 = spec.initial.state().expect("a launch");
    // Earth-axis vertical velocity at launch: the third row of C^T v.
    let c = spinx::sim::dynamics::quat_to_dcm(s0.quat);
    let w0 = c[0][2] * s0.vel[0] + c[1][2] * s0.vel[1] + c[2][2] * s0.vel[2];
    let g = spinx::model::airframe::G_FTPS2;
    let mut worst: f64 = 0.0;
    for (i, h) in flight.history.iter().enumerate() {
        let t = h.t_s;
        let z_tunnel = h.z_ft - flight.rise_ft[i];
        let want = h0.z_ft + (w0 - flight.tunnel_fps[0]) * t + 0.5 * g * t * t;
        worst = worst.max((z_tunnel - want).abs());
    }
    // The tunnel did change speed (the operator chased the falling model at the rate limit).
    let (v_first, v_last) = (flight.tunnel_fps[0], *flight.tunnel_fps.last().unwrap());
    eprintln!(
        "free fall in the tunnel over 2 s: worst |z - z_exact| {worst:.2e} ft; tunnel speed {v_first:.1} -> {v_last:.1} ft/s"
    );
    assert!(
        (v_last - v_first).abs() > 1.0,
        "the tunnel speed should have changed"
    );
    for w in flight.tunnel_fps.windows(2) {
        let a = (w[1] - w[0]) * 150.0;
        assert!(a.abs() <= opts.tunnel_max_accel_fps2 + 1e-9, "{a}");
    }
    // RK4 truncation of the spinning body (6e-7 ft measured).
    assert!(worst < 1e-5, "worst {worst} ft");
}

#[test]
fn a_pitot_update_that_repeats_the_value_is_still_an_update() {
    // Updated once a second and held: 60.0 at 0 s, 60.0 again at 1 s (a noise-free record
    // while the tunnel speed holds), 60.8 at 2 s, 61.2 at 3 s.
    let t: Vec<f64> = (0..600).map(|i| i as f64 / 150.0).collect();
    let held: Vec<f64> = (0..600)
        .map(|i| [60.0, 60.0, 60.8, 61.2][i / 150])
        .collect();
    let u = measure::pitot_updates(&t, &held);
    let at: Vec<(f64, f64)> = u.iter().map(|&(t, v)| ((t * 150.0).round(), v)).collect();
    assert_eq!(
        at,
        vec![(0.0, 60.0), (150.0, 60.0), (300.0, 60.8), (450.0, 61.2)]
    );
    // So the speed holds 60 until 1 s and only then ramps toward 60.8.
    let v = measure::tunnel_speed(&t, &held);
    assert!((v[140] - 60.0).abs() < 1e-12, "{}", v[140]);
    assert!((v[225] - 60.4).abs() < 1e-9, "{}", v[225]);
}

/// A noise-free 2 s run's files, for editing.
fn run_files() -> Option<(String, String)> {
    let db = common::gtm()?;
    let (info, m, _) = measure::synthesize(db, &b29r11(2.0), &SynthOptions::default()).unwrap();
    let dir = tempfile::tempdir().unwrap();
    measure::write_run(dir.path(), &info, &m).unwrap();
    Some((
        std::fs::read_to_string(dir.path().join("measured.csv")).unwrap(),
        std::fs::read_to_string(dir.path().join("run.toml")).unwrap(),
    ))
}

fn load(csv: &str, toml: &str) -> spinx::error::Result<Run> {
    let d = tempfile::tempdir().unwrap();
    std::fs::write(d.path().join("measured.csv"), csv).unwrap();
    std::fs::write(d.path().join("run.toml"), toml).unwrap();
    Run::load(d.path())
}

#[test]
fn one_x_ft_of_1e300_is_refused_not_reduced_to_inf() {
    let Some((csv, toml)) = run_files() else {
        return;
    };
    let mut lines: Vec<String> = csv.lines().map(String::from).collect();
    let mut cells: Vec<String> = lines[40].split(',').map(String::from).collect();
    cells[1] = "1e300".into();
    lines[40] = cells.join(",");
    let e = load(&lines.join("\n"), &toml).unwrap_err().to_string();
    assert!(
        e.contains("measured.csv:41") && e.contains("x_ft") && e.contains("far off its neighbours"),
        "{e}"
    );
}

#[test]
fn a_reordered_header_is_read_by_name() {
    let Some((csv, toml)) = run_files() else {
        return;
    };
    // Swap the columns x_ft and psi_deg in the header and in every row.
    let swap = |l: &str| {
        let mut c: Vec<&str> = l.split(',').collect();
        c.swap(1, 6);
        c.join(",")
    };
    let reordered: Vec<String> = csv.lines().map(swap).collect();
    let a = load(&csv, &toml).unwrap();
    let b = load(&reordered.join("\n"), &toml).unwrap();
    assert_eq!(a.data.x, b.data.x);
    assert_eq!(a.data.psi_deg, b.data.psi_deg);
    // A missing column is named, with the columns it needs.
    let e = load(&csv.replacen("theta_deg", "theta", 1), &toml)
        .unwrap_err()
        .to_string();
    assert!(e.contains("measured.csv:1") && e.contains("theta"), "{e}");
}

#[test]
fn a_record_printed_to_5_decimals_is_read() {
    // Issue 12: another program printed time to 10 us, so a 150 Hz record's steps alternate
    // between 6.66 and 6.67 ms; spinx had refused it at line 4.
    let Some((csv, toml)) = run_files() else {
        return;
    };
    let rounded: Vec<String> = csv
        .lines()
        .enumerate()
        .map(|(i, l)| {
            if i == 0 {
                return l.to_owned();
            }
            let mut c: Vec<String> = l.split(',').map(String::from).collect();
            c[0] = format!("{:.5}", c[0].parse::<f64>().unwrap());
            c.join(",")
        })
        .collect();
    let a = load(&csv, &toml).unwrap();
    let b = load(&rounded.join("\n"), &toml).unwrap();
    assert_eq!(a.data.x, b.data.x);
    assert!(
        a.data
            .t
            .iter()
            .zip(&b.data.t)
            .all(|(x, y)| (x - y).abs() <= 5e-6 + 1e-12)
    );
}

#[test]
fn comment_lines_a_units_row_and_crlf_are_read() {
    let Some((csv, toml)) = run_files() else {
        return;
    };
    let mut lines: Vec<String> = csv.lines().map(String::from).collect();
    lines.insert(1, "s,ft,ft,ft,deg,deg,deg,ft/s".into());
    lines.insert(0, "# exported by another program".into());
    lines.insert(5, "# a note in the middle".into());
    let text = lines.join("\r\n") + "\r\n";
    let a = load(&csv, &toml).unwrap();
    let b = load(&text, &toml).unwrap();
    assert_eq!(a.data.t, b.data.t);
    assert_eq!(a.data.psi_deg, b.data.psi_deg);
}

#[test]
fn a_time_stamp_beyond_the_tolerance_names_its_line_and_departure() {
    let Some((csv, toml)) = run_files() else {
        return;
    };
    let mut lines: Vec<String> = csv.lines().map(String::from).collect();
    let mut c: Vec<String> = lines[12].split(',').map(String::from).collect();
    // A tenth of a step late: beyond 0.05 of a step.
    let t: f64 = c[0].parse().unwrap();
    c[0] = format!("{}", t + 0.1 / 150.0);
    lines[12] = c.join(",");
    let e = load(&lines.join("\n"), &toml).unwrap_err().to_string();
    assert!(
        e.contains("measured.csv:13") && e.contains("0.100 of a step") && e.contains("tolerance"),
        "{e}"
    );
}

#[test]
fn start_s_and_end_s_choose_the_window() {
    let Some((csv, toml)) = run_files() else {
        return;
    };
    let run = load(&csv, &toml).unwrap();
    let opts = ReduceOptions {
        start_s: Some(0.3),
        end_s: Some(1.7),
        ..ReduceOptions::default()
    };
    let rows = measure::reduce(&run, &opts).unwrap();
    // The window, less the reduction's trim (0.5 s) at each end.
    assert!(!rows.is_empty());
    assert!(
        rows.iter()
            .all(|r| r.t_s >= 0.3 + 0.5 - 1e-9 && r.t_s <= 1.7 - 0.5 + 1e-9)
    );
    let whole = measure::reduce(&run, &ReduceOptions::default()).unwrap();
    assert!(rows.len() < whole.len());
    for (start, end, what) in [
        (Some(1.5), Some(1.0), "is not before"),
        (Some(1.9), None, "too few"),
        (Some(f64::NAN), None, "must be finite"),
    ] {
        let opts = ReduceOptions {
            start_s: start,
            end_s: end,
            ..ReduceOptions::default()
        };
        let e = measure::reduce(&run, &opts).unwrap_err().to_string();
        assert!(e.contains(what), "{e}");
    }
}

#[test]
fn extra_columns_are_ignored_with_one_note() {
    let Some((csv, toml)) = run_files() else {
        return;
    };
    let with: Vec<String> = csv
        .lines()
        .enumerate()
        .map(|(i, l)| {
            if i == 0 {
                format!("frame,{l},camera_temp_c")
            } else {
                format!("{i},{l},21.5")
            }
        })
        .collect();
    let a = load(&csv, &toml).unwrap();
    let b = load(&with.join("\n"), &toml).unwrap();
    assert_eq!(a.data.x, b.data.x);
    assert!(a.notes.is_empty());
    assert_eq!(b.notes.len(), 1, "{:?}", b.notes);
    assert!(
        b.notes[0].contains("frame, camera_temp_c") && b.notes[0].contains("ignored"),
        "{:?}",
        b.notes
    );
}

fn load_with(csv: &str, toml: &str, time: measure::TimeOptions) -> spinx::error::Result<Run> {
    let d = tempfile::tempdir().unwrap();
    std::fs::write(d.path().join("measured.csv"), csv).unwrap();
    std::fs::write(d.path().join("run.toml"), toml).unwrap();
    Run::load_with(d.path(), time)
}

#[test]
fn jittered_time_stamps_are_refused_or_resampled_with_the_largest_departure() {
    let Some((csv, toml)) = run_files() else {
        return;
    };
    // A clock jitter of +-0.2 of a step, alternating; each sample taken at its jittered time
    // (interpolated from the record on the grid).
    let step = 1.0 / 150.0;
    let a = load(&csv, &toml).unwrap();
    let jit = |i: usize| {
        if i > 0 && i + 1 < a.data.t.len() {
            if i.is_multiple_of(2) { 0.2 } else { -0.2 }
        } else {
            0.0
        }
    };
    let lines: Vec<&str> = csv.lines().collect();
    let mut text = vec![lines[0].to_owned()];
    for i in 0..a.data.t.len() {
        let f = jit(i);
        let j = if f < 0.0 { i - 1 } else { i };
        let g = if f < 0.0 { 1.0 + f } else { f };
        let at = |v: &[f64]| v[j] + g * (v[(j + 1).min(v.len() - 1)] - v[j]);
        let d = &a.data;
        text.push(format!(
            "{},{},{},{},{},{},{},{}",
            d.t[i] + f * step,
            at(&d.x),
            at(&d.y),
            at(&d.z),
            d.phi_deg[i],
            d.theta_deg[i],
            d.psi_deg[i],
            d.vtunnel[i]
        ));
    }
    let text = text.join("\n");
    let e = match load(&text, &toml) {
        Ok(_) => panic!("a jitter of 0.2 of a step was read as on the grid"),
        Err(e) => e.to_string(),
    };
    assert!(e.contains("t_s") && e.contains("--resample"), "{e}");
    let time = measure::TimeOptions {
        resample: true,
        fill_gaps: 0,
    };
    let b = load_with(&text, &toml, time).unwrap();
    assert_eq!(a.data.t.len(), b.data.t.len());
    assert!(
        b.notes
            .iter()
            .any(|n| n.contains("resampled") && n.contains("0.200 of a step")),
        "{:?}",
        b.notes
    );
    // Back on the grid: two linear interpolations, each within x'' h^2 / 8 (under 1 mm).
    let worst = a
        .data
        .x
        .iter()
        .zip(&b.data.x)
        .map(|(x, y)| (x - y).abs())
        .fold(0.0, f64::max);
    assert!(worst < 3e-3, "{worst}");
    // The grid itself: t0 + i / rate.
    for (i, t) in b.data.t.iter().enumerate() {
        assert!((t - (b.data.t[0] + i as f64 * step)).abs() < 1e-9);
    }
}

#[test]
fn a_gap_is_refused_naming_it_or_filled_with_fill_gaps() {
    let Some((csv, toml)) = run_files() else {
        return;
    };
    // Lines 21 to 23 (three samples) dropped.
    let lines: Vec<&str> = csv.lines().collect();
    let gapped: String = lines
        .iter()
        .enumerate()
        .filter(|(i, _)| !(20..23).contains(i))
        .map(|(_, l)| *l)
        .collect::<Vec<_>>()
        .join("\n");
    let e = load(&gapped, &toml).unwrap_err().to_string();
    assert!(
        e.contains("3 samples missing")
            && e.contains("--fill-gaps 3")
            && e.contains("measured.csv:21"),
        "{e}"
    );
    let two = measure::TimeOptions {
        resample: false,
        fill_gaps: 2,
    };
    assert!(load_with(&gapped, &toml, two).is_err());
    let three = measure::TimeOptions {
        resample: false,
        fill_gaps: 3,
    };
    let a = load(&csv, &toml).unwrap();
    let b = load_with(&gapped, &toml, three).unwrap();
    assert_eq!(a.data.t.len(), b.data.t.len());
    assert!(
        b.notes
            .iter()
            .any(|n| n.contains("3 missing samples filled")),
        "{:?}",
        b.notes
    );
    for i in 19..23 {
        // Linear across four steps of a trajectory turning at up to ~100 ft/s^2: within
        // x'' h^2 / 8 = 1 cm.
        assert!((a.data.x[i] - b.data.x[i]).abs() < 0.02, "sample {i}");
        assert!((a.data.t[i] - b.data.t[i]).abs() < 1e-9);
    }
}

#[test]
fn absurd_angles_and_tunnel_speeds_name_their_line_and_column() {
    let Some((csv, toml)) = run_files() else {
        return;
    };
    let set = |col: usize, value: &str| {
        let mut lines: Vec<String> = csv.lines().map(String::from).collect();
        let mut c: Vec<String> = lines[30].split(',').map(String::from).collect();
        c[col] = value.into();
        lines[30] = c.join(",");
        match load(&lines.join("\n"), &toml) {
            Ok(_) => format!("{value} in column {col} was read"),
            Err(e) => e.to_string(),
        }
    };
    for (col, value, name) in [
        (4, "1e300", "phi_deg"),
        (5, "120", "theta_deg"),
        (6, "-1e12", "psi_deg"),
        (7, "1e300", "vtunnel_fps"),
        (7, "-5", "vtunnel_fps"),
    ] {
        let e = set(col, value);
        assert!(
            e.contains("measured.csv:31") && e.contains(name),
            "{value}: {e}"
        );
    }
}

#[test]
fn a_run_toml_missing_a_section_names_the_section() {
    let Some((csv, toml)) = run_files() else {
        return;
    };
    // Drop the [controls] table.
    let mut out = Vec::new();
    let mut skip = false;
    for l in toml.lines() {
        if l.starts_with('[') {
            skip = l.trim() == "[controls]";
        }
        if !skip {
            out.push(l);
        }
    }
    let e = load(&csv, &out.join("\n")).unwrap_err().to_string();
    assert!(e.contains("run.toml") && e.contains("controls"), "{e}");
    assert!(!e.contains("field `name`"), "{e}");
}

/// Issue 24: `--resample` on a record already on its grid has no departure to cite, and its
/// note cited "line 0".
#[test]
fn a_resample_note_never_cites_line_zero() {
    let Some((csv, toml)) = run_files() else {
        return;
    };
    let time = measure::TimeOptions {
        resample: true,
        fill_gaps: 0,
    };
    let r = load_with(&csv, &toml, time).unwrap();
    assert!(!r.notes.is_empty(), "--resample says what it did");
    for n in &r.notes {
        assert!(!n.contains("line 0"), "{n}");
    }
}

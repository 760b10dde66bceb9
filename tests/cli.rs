//! The two commands the issue fixes, end to end through the binary.

mod common;

use common::spinx;

#[test]
fn coeffs_prints_one_json_object_with_the_documented_fields() {
    let Some(_) = common::gtm() else { return };
    let db = common::gtm_dir();
    let (code, out, err) = spinx(&[
        "coeffs",
        "--db",
        db.to_str().unwrap(),
        "--alpha",
        "45",
        "--beta",
        "-5",
        "--p",
        "-120",
        "--q",
        "10",
        "--r",
        "-200",
        "--v",
        "60",
        "--rudder",
        "30",
        "--model",
        "m2s2",
        "--method",
        "hykal",
    ]);
    assert_eq!(code, 0, "{err}");
    assert_eq!(out.trim().lines().count(), 1);
    let v: serde_json::Value = serde_json::from_str(out.trim()).unwrap();
    for k in [
        "CX",
        "CY",
        "CZ",
        "Cl",
        "Cm",
        "Cn",
        "omega_ss_hat",
        "p_osc_hat",
        "q_osc_hat",
        "r_osc_hat",
    ] {
        assert!(v[k].as_f64().is_some_and(f64::is_finite), "{k} in {out}");
    }
    // p, r same sign, |r/p| > tan(45 deg): HY-KAL case 1, no oscillatory roll rate.
    assert_eq!(v["kalviste_case"], 1);
    assert_eq!(v["p_osc_hat"], 0.0);
    // DIR has no Kalviste case.
    let (_, out, _) = spinx(&[
        "coeffs", "--alpha", "45", "--beta", "0", "--p", "0", "--q", "0", "--r", "0", "--v", "60",
        "--method", "dir", "--cg", "15,0,-5",
    ]);
    let v: serde_json::Value = serde_json::from_str(out.trim()).unwrap();
    assert!(v["kalviste_case"].is_null());
}

/// The body rates default to 0, as in Python's `spinx.coeffs`: the same object as with
/// `--p 0 --q 0 --r 0`.
#[test]
fn coeffs_rates_default_to_zero() {
    let Some(_) = common::gtm() else { return };
    let base = [
        "coeffs", "--alpha", "30", "--beta", "2", "--v", "60", "--method", "hykal",
    ];
    let (code, without, err) = spinx(&base);
    assert_eq!(code, 0, "{err}");
    let mut args = base.to_vec();
    args.extend(["--p", "0", "--q", "0", "--r", "0"]);
    let (_, with, _) = spinx(&args);
    assert_eq!(without, with);
}

#[test]
fn run_prints_the_spin_characteristics_as_json() {
    let Some(_) = common::gtm() else { return };
    let dir = tempfile::tempdir().unwrap();
    let sc = dir.path().join("short.toml");
    let text = std::fs::read_to_string(common::b29r11_scenario())
        .unwrap()
        .replace("duration_s = 60.0", "duration_s = 12.0")
        .replace("window_s = 30.0", "window_s = 6.0");
    std::fs::write(&sc, text).unwrap();
    let hist = dir.path().join("hist");
    let (code, out, err) = spinx(&[
        "run",
        sc.to_str().unwrap(),
        "--json",
        "--history",
        hist.to_str().unwrap(),
        "--history-every",
        "15",
    ]);
    assert_eq!(code, 0, "{err}");
    let v: serde_json::Value = serde_json::from_str(out.trim()).unwrap();
    for k in [
        "mean_alpha_deg",
        "rms_alpha_deg",
        "mean_beta_deg",
        "rms_beta_deg",
        "mean_spin_rate_hat",
        "rms_spin_rate_hat",
        "mean_sec_per_turn",
        "rms_sec_per_turn",
        "mean_v_fps",
        "rms_v_fps",
    ] {
        assert!(v[k].as_f64().is_some_and(f64::is_finite), "{k} in {out}");
    }
    // Rudder trailing edge left (Cn < 0) with a left launch: a spin to the left.
    assert_eq!(v["direction"], "left");
    assert!(v["mode"].is_string());
    // History: 12 s at 150 Hz, every 15th step, plus the initial state.
    let h = std::fs::read_to_string(hist.join("b29r11.csv")).unwrap();
    assert_eq!(h.lines().count(), 1 + 121);
    assert!(h.starts_with("t_s,x_ft,y_ft,z_ft,"));
}

/// `--shard auto` as a Slurm array job would run it: tasks 0 and 1 of an `--array=0-1` job,
/// then `spinx merge`, give the unsharded sweep's results.
#[test]
fn shard_auto_from_slurm_array_variables_merges_to_the_whole_sweep() {
    if common::gtm().is_none() {
        return;
    }
    let d = tempfile::tempdir().unwrap();
    let scenario = d.path().join("s.toml");
    std::fs::write(
        &scenario,
        common::b29r11_text(
            1.0,
            "[sweep]\nbatch = 2\n[[sweep.axis]]\nkey = \"controls.aileron_with_spin\"\nstart = 0.0\nstop = 15.0\nstep = 5.0\n",
        ),
    )
    .unwrap();
    let sweep = |out: &std::path::Path, task: Option<&str>| {
        let mut c = std::process::Command::new(env!("CARGO_BIN_EXE_spinx"));
        c.current_dir(env!("CARGO_MANIFEST_DIR"))
            .args([
                "sweep",
                scenario.to_str().unwrap(),
                "--backend",
                "cpu",
                "--out",
            ])
            .arg(out)
            .env_remove("JOB_COMPLETION_INDEX");
        if let Some(id) = task {
            c.args(["--shard", "auto"])
                .env("SLURM_ARRAY_TASK_ID", id)
                .env("SLURM_ARRAY_TASK_COUNT", "2")
                .env("SLURM_ARRAY_TASK_MIN", "0");
        }
        let o = c.output().unwrap();
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    };
    sweep(&d.path().join("all"), None);
    sweep(&d.path().join("t0"), Some("0"));
    sweep(&d.path().join("t1"), Some("1"));
    let (code, _, err) = common::spinx(&[
        "merge",
        d.path().join("t0").to_str().unwrap(),
        d.path().join("t1").to_str().unwrap(),
        "--out",
        d.path().join("m").to_str().unwrap(),
    ]);
    assert_eq!(code, 0, "{err}");
    let read = |p: &str| std::fs::read_to_string(d.path().join(p).join("results.csv")).unwrap();
    assert_eq!(read("m"), read("all"));
    // Outside an array job, auto says what it needs.
    if std::env::var_os("SLURM_ARRAY_TASK_ID").is_some() {
        return;
    }
    let (code, _, err) = common::spinx(&["sweep", scenario.to_str().unwrap(), "--shard", "auto"]);
    assert_ne!(code, 0);
    assert!(err.contains("not an array task"), "{err}");
}

#[test]
fn completions_and_help_say_how_to_use_spinx() {
    let (code, out, err) = spinx(&["completions", "bash"]);
    assert_eq!(code, 0, "{err}");
    assert!(out.contains("_spinx") && out.contains("sweep") && out.contains("--simd"));
    let (code, _, err) = spinx(&["completions", "tcsh"]);
    assert_ne!(code, 0);
    assert!(err.contains("bash") && err.contains("zsh"), "{err}");
    let (code, out, _) = spinx(&["--help"]);
    assert_eq!(code, 0);
    for v in [
        "EXAMPLES",
        "ENVIRONMENT",
        "SPINX_DB",
        "SPINX_BACKEND",
        "SPINX_SIMD",
        "SPINX_FONT",
    ] {
        assert!(out.contains(v), "--help lacks {v}");
    }
}

#[test]
fn run_plot_and_plot_draw_the_standard_pictures_and_mat_histories_are_written() {
    let Some(_) = common::gtm() else { return };
    let dir = tempfile::tempdir().unwrap();
    let sc = dir.path().join("short.toml");
    std::fs::write(&sc, common::b29r11_text(3.0, "")).unwrap();
    let sc = sc.to_str().unwrap();
    let pics = dir.path().join("pics");
    let hist = dir.path().join("hist");
    let (code, _, err) = spinx(&["run", sc, "--plot", pics.to_str().unwrap()]);
    assert_eq!(code, 0, "{err}");
    let (code, _, err) = spinx(&["run", sc, "--history", hist.to_str().unwrap()]);
    assert_eq!(code, 0, "{err}");
    let (code, _, err) = spinx(&[
        "run",
        sc,
        "--history",
        hist.to_str().unwrap(),
        "--format",
        "mat",
        "--history-every",
        "10",
    ]);
    assert_eq!(code, 0, "{err}");
    let mut names: Vec<String> = std::fs::read_dir(&pics)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    names.sort();
    assert_eq!(names, ["b29r11-time.png", "b29r11-trajectory.png"]);
    // The MAT-file holds the CSV's columns, every 10th step of 3 s: 46 rows.
    let mat = matrw::load_matfile(hist.join("b29r11.mat").to_str().unwrap()).unwrap();
    assert_eq!(mat["alpha_deg"].dim(), vec![46, 1]);
    assert_eq!(mat["t_s"].to_vec_f64().unwrap()[1], 10.0 / 150.0);
    // `spinx plot` on the CSV: the pictures beside it.
    let csv = hist.join("b29r11.csv");
    let (code, out, err) = spinx(&["plot", csv.to_str().unwrap()]);
    assert_eq!(code, 0, "{err}");
    assert!(out.contains("b29r11-time.png") && hist.join("b29r11-trajectory.png").is_file());
    // A damaged history names its line and column.
    let text = std::fs::read_to_string(&csv).unwrap();
    let mut lines: Vec<String> = text.lines().map(str::to_owned).collect();
    lines[3] = lines[3].replacen(',', ",oops", 1);
    std::fs::write(&csv, lines.join("\n")).unwrap();
    let (code, _, err) = spinx(&["plot", csv.to_str().unwrap()]);
    assert_ne!(code, 0);
    assert!(err.contains(":4") && err.contains("x_ft"), "{err}");
}

#[test]
fn quiet_keeps_results_and_drops_the_informational_lines() {
    let Some(_) = common::gtm() else { return };
    let dir = tempfile::tempdir().unwrap();
    let sc = dir.path().join("short.toml");
    std::fs::write(&sc, common::b29r11_text(1.0, "")).unwrap();
    let sc = sc.to_str().unwrap();
    let (code, out, err) = spinx(&["run", sc, "--backend", "cpu"]);
    assert_eq!(code, 0, "{err}");
    assert!(err.contains("backend: cpu"), "{err}");
    let (code, quiet_out, err) = spinx(&["--quiet", "run", sc, "--backend", "cpu"]);
    assert_eq!(code, 0, "{err}");
    assert!(!err.contains("backend"), "{err}");
    assert_eq!(quiet_out, out);
}

#[test]
fn a_gpu_probe_without_a_runtime_directory_prints_no_mesa_warning() {
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_spinx"))
        .arg("devices")
        .env_remove("XDG_RUNTIME_DIR")
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(!err.contains("XDG_RUNTIME_DIR"), "{err}");
}

#[test]
fn reduce_writes_a_mat_file_by_its_extension_with_the_csv_columns() {
    let Some(_) = common::gtm() else { return };
    let dir = tempfile::tempdir().unwrap();
    let sc = dir.path().join("m.toml");
    std::fs::write(&sc, common::b29r11_text(4.0, "")).unwrap();
    let run = dir.path().join("run");
    let (code, _, err) = spinx(&["synth", sc.to_str().unwrap(), run.to_str().unwrap()]);
    assert_eq!(code, 0, "{err}");
    let r = run.to_str().unwrap();
    let (code, _, err) = spinx(&["reduce", r]);
    assert_eq!(code, 0, "{err}");
    let mat = dir.path().join("reduced.mat");
    let (code, _, err) = spinx(&["reduce", r, "--out", mat.to_str().unwrap()]);
    assert_eq!(code, 0, "{err}");
    let csv = std::fs::read_to_string(run.join("reduced.csv")).unwrap();
    let header: Vec<&str> = csv.lines().next().unwrap().split(',').collect();
    let rows = csv.lines().count() - 1;
    let m = matrw::load_matfile(mat.to_str().unwrap()).unwrap();
    for h in &header {
        assert_eq!(m[*h].dim(), vec![rows, 1], "{h}");
    }
    // An unwritable .mat path is an error naming it.
    let bad = run.join("reduced.csv").join("x.mat");
    let (code, _, err) = spinx(&["reduce", r, "--out", bad.to_str().unwrap()]);
    assert_ne!(code, 0);
    assert!(err.contains("reduced.csv"), "{err}");
}

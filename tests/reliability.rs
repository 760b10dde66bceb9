//! Issue 24, reliability second round: the surfaces added in the second round (steady spins
//! and continuation, settling, refinement, sharding, plots) answer bad input as the old ones
//! do. Each test is named after a class of the issue; every refusal is one line naming the
//! file and line or the flag, and nothing panics.

mod common;

use std::path::{Path, PathBuf};

use common::spinx;
use spinx::explore::scenario::Scenario;

const SCENARIO: &str = r#"name = "t"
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
duration_s = 2.0
window_s = 1.0
"#;

fn refused(text: &str) -> String {
    Scenario::parse(&PathBuf::from("sc/t.toml"), text)
        .expect_err("bad scenario must be refused")
        .to_string()
}

fn assert_names(msg: &str, parts: &[&str]) {
    let msg = msg.trim();
    assert!(!msg.contains('\n'), "one line: {msg}");
    assert!(!msg.contains("panicked"), "{msg}");
    for p in parts {
        assert!(msg.contains(p), "`{msg}` should name `{p}`");
    }
}

fn write(dir: &Path, name: &str, text: &str) -> String {
    let p = dir.join(name);
    std::fs::write(&p, text).unwrap();
    p.to_str().unwrap().to_owned()
}

/// The CLI's refusal: exit 1 (2 for a flag clap refuses) and one `error:` line on stderr.
fn cli_refuses(args: &[&str]) -> String {
    let (code, _, err) = spinx(args);
    assert!(code == 1 || code == 2, "{args:?} should be refused: {err}");
    let line = err
        .lines()
        .find(|l| l.starts_with("error:"))
        .unwrap_or_else(|| panic!("no error line: {err}"));
    assert_names(line, &[]);
    line.to_owned()
}

// 1. Every numeric input is checked to be finite and in range where it is read.

#[test]
fn numeric_inputs_not_finite_or_out_of_range_are_refused_where_read() {
    assert!(Scenario::parse(Path::new("t.toml"), SCENARIO).is_ok());
    // The CG was taken as given: NaN "diverged" at 0.01 s, and equilibria found 0 spins.
    for (value, shown) in [("nan", "NaN"), ("inf", "inf"), ("1e30", "1e30")] {
        let m = refused(&format!("{SCENARIO}[cg]\nx = {value}\n"));
        assert_names(&m, &["sc/t.toml:20", "`cg.x`", shown, "percent MAC"]);
    }
    let m = refused(&SCENARIO.replace("rudder = 30.0", "rudder = inf"));
    assert_names(&m, &["sc/t.toml:5", "`controls.rudder`", "finite"]);
    let m = refused(&SCENARIO.replace("elevator = 0.0", "elevator = 3000.0"));
    assert_names(&m, &["sc/t.toml:8", "`controls.elevator`", "90"]);
    let m = refused(&SCENARIO.replace("v_fps = 60.0", "v_fps = 1e9"));
    assert_names(&m, &["sc/t.toml:14", "`initial.v_fps`", "1000"]);
    let m = refused(&SCENARIO.replace("spin_rate_deg_s = -250.0", "spin_rate_deg_s = nan"));
    assert_names(&m, &["sc/t.toml:15", "`initial.spin_rate_deg_s`"]);
    let m = refused(&SCENARIO.replace("alpha_deg = 50.0", "alpha_deg = 50.0\nbeta_deg = -inf"));
    assert_names(&m, &["`initial.beta_deg`"]);
    // A sweep axis is checked as the scenario is: a finite CG of 1e300 too.
    let text =
        format!("{SCENARIO}[sweep]\n[[sweep.axis]]\nkey = \"cg.x\"\nvalues = [15.0, 1e300]\n");
    let sc = Scenario::parse(Path::new("sc/t.toml"), &text).unwrap();
    let m = spinx::explore::plan::plan(Path::new("sc/t.toml"), sc.sweep.as_ref().unwrap(), sc.runs)
        .unwrap_err()
        .to_string();
    assert_names(&m, &["sc/t.toml", "`cg.x` = 1e300", "percent MAC"]);
    // A flag: clap's own f64 parser took `nan`.
    let e = cli_refuses(&[
        "coeffs", "--alpha", "nan", "--beta", "0", "--v", "100", "--method", "hykal",
    ]);
    assert_names(&e, &["--alpha", "finite"]);
}

// 2. equilibria: overlays read as map reads them; steps, keys, progress and tables.

#[test]
fn equilibria_overlay_rows_are_read_as_map_reads_them() {
    let dir = tempfile::tempdir().unwrap();
    let csv = "case,controls.aileron_with_spin,mean_alpha_deg,mean_spin_rate_hat,mode\n\
               b32r2,0,35.0,0.16,oscillatory\n\
               b32r2,2,NaN,0.16,oscillatory\n";
    let o = write(dir.path(), "ov.csv", csv);
    let m = spinx::explore::equilibria::read_overlay(
        Path::new(&o),
        "controls.aileron_with_spin",
        "b32r2",
    )
    .unwrap_err()
    .to_string();
    assert_names(&m, &["ov.csv:3", "`mean_alpha_deg`", "not a finite number"]);
    let o = write(
        dir.path(),
        "ov2.csv",
        &csv.replace("b32r2,2,NaN", "b32r2,inf,30"),
    );
    let m = spinx::explore::equilibria::read_overlay(
        Path::new(&o),
        "controls.aileron_with_spin",
        "b32r2",
    )
    .unwrap_err()
    .to_string();
    assert_names(&m, &["ov2.csv:3", "`controls.aileron_with_spin`"]);
    // Rows that are no spin keep empty means, as map leaves them.
    let o = write(
        dir.path(),
        "ov3.csv",
        &csv.replace("b32r2,2,NaN,0.16,oscillatory", "b32r2,2,,,divergent"),
    );
    let (pts, _) = spinx::explore::equilibria::read_overlay(
        Path::new(&o),
        "controls.aileron_with_spin",
        "b32r2",
    )
    .unwrap();
    assert_eq!(pts.len(), 1);
}

/// `spinx equilibria scenarios/b32r2.toml --continue KEY --no-cycles --out DIR` and `extra`.
fn continuation(key: &str, extra: &[&str]) -> Vec<String> {
    let dir = std::env::temp_dir().join(format!("spinx-rel-{}", std::process::id()));
    let out = dir.to_string_lossy().into_owned();
    [
        "equilibria",
        "scenarios/b32r2.toml",
        "--continue",
        key,
        "--no-cycles",
        "--out",
        &out,
    ]
    .iter()
    .chain(extra)
    .map(|s| s.to_string())
    .collect()
}

/// The refusal of that continuation.
fn continuation_refused(key: &str, extra: &[&str]) -> String {
    let args = continuation(key, extra);
    cli_refuses(&args.iter().map(String::as_str).collect::<Vec<_>>())
}

#[test]
fn a_continuation_step_larger_than_its_range_is_refused() {
    if common::gtm().is_none() {
        return;
    }
    let e = continuation_refused(
        "controls.aileron_with_spin",
        &["--from", "0", "--to", "5", "--step", "10"],
    );
    assert_names(&e, &["--step 10", "larger than the range"]);
}

#[test]
fn a_continuation_in_a_launch_key_is_refused_with_the_reason() {
    if common::gtm().is_none() {
        return;
    }
    let e = continuation_refused(
        "initial.alpha_deg",
        &["--from", "40", "--to", "50", "--step", "1"],
    );
    assert_names(&e, &["--continue initial.alpha_deg", "launch state"]);
}

#[test]
fn a_continuation_outside_every_table_is_refused_not_left_to_hang() {
    if common::gtm().is_none() {
        return;
    }
    let e = continuation_refused(
        "controls.rudder",
        &["--from", "60", "--to", "90", "--step", "0.001"],
    );
    assert_names(
        &e,
        &["--continue controls.rudder", "outside the control tables"],
    );
}

#[test]
fn a_continuation_prints_progress_lines_and_warns_where_it_leaves_the_tables() {
    if common::gtm().is_none() {
        return;
    }
    // Rudder -30 to -50: the tables end at -45; the branches start inside them.
    let args = continuation(
        "controls.rudder",
        &["--from", "-44", "--to", "-46", "--step", "1"],
    );
    let args: Vec<&str> = args.iter().map(String::as_str).collect();
    let (code, _, err) = spinx(&args);
    assert_eq!(code, 0, "{err}");
    assert!(
        err.lines()
            .any(|l| l.contains("steady-spin branch 0 from controls.rudder")),
        "{err}"
    );
    assert!(
        err.lines()
            .any(|l| l.starts_with("warning:") && l.contains("outside the control tables")),
        "{err}"
    );
    let (_, _, quiet) = spinx(&[&["-q"], &args[..]].concat());
    assert!(!quiet.contains("steady-spin branch"), "--quiet: {quiet}");
}

// 3. A section with no effect in its context is refused.

#[test]
fn a_settle_section_without_stop_settled_is_refused() {
    let m = refused(&format!("{SCENARIO}[settle]\nblock_s = 5.0\n"));
    assert_names(
        &m,
        &[
            "sc/t.toml:19",
            "`settle`",
            "no effect",
            "stop = \"settled\"",
        ],
    );
    let ok = format!("{SCENARIO}stop = \"settled\"\n[settle]\nblock_s = 5.0\n");
    Scenario::parse(Path::new("t.toml"), &ok).unwrap();
}

// 4. Refinement refuses axes it cannot refine.

const REFINED: &str = r#"[sweep]
[sweep.refine]
levels = 1
[[sweep.axis]]
key = "aero.method"
values = ["dir", "hykal", "kal2d"]
[[sweep.axis]]
key = "controls.rudder"
start = 10.0
stop = 30.0
step = 10.0
"#;

#[test]
fn refinement_refuses_axes_it_cannot_refine_by_name() {
    let text = format!("{SCENARIO}{REFINED}");
    let sc = Scenario::parse(Path::new("r.toml"), &text).unwrap();
    // By default only the numeric grid axes refine; the method stays a map of its own, its
    // every value kept (it had dropped all but two).
    let plan = spinx::explore::plan::plan(Path::new("r.toml"), sc.sweep.as_ref().unwrap(), sc.runs)
        .unwrap();
    let r = plan.refine.as_ref().unwrap();
    assert_eq!(r.axes, vec![1], "only controls.rudder refines");
    let named = text.replace("levels = 1", "levels = 1\naxes = [\"aero.method\"]");
    let sc = Scenario::parse(Path::new("r.toml"), &named).unwrap();
    let e = spinx::explore::plan::plan(Path::new("r.toml"), sc.sweep.as_ref().unwrap(), sc.runs)
        .unwrap_err()
        .to_string();
    assert_names(
        &e,
        &[
            "r.toml",
            "sweep.refine.axes",
            "`aero.method`",
            "only numeric",
        ],
    );
}

// 5. plot checks a history as reduce checks a record.

fn history() -> Option<String> {
    common::gtm()?;
    let dir = tempfile::tempdir().unwrap();
    let sc = write(dir.path(), "h.toml", SCENARIO);
    let out = dir.path().join("h");
    let (code, _, err) = spinx(&["run", &sc, "--history", out.to_str().unwrap(), "-q"]);
    assert_eq!(code, 0, "{err}");
    Some(std::fs::read_to_string(out.join("t.csv")).unwrap())
}

#[test]
fn plot_refuses_histories_backwards_in_time_with_duplicated_columns_or_absurd_positions() {
    let Some(text) = history() else { return };
    let dir = tempfile::tempdir().unwrap();
    let lines: Vec<String> = text.lines().map(String::from).collect();
    let plot = |name: &str, lines: &[String]| {
        let p = write(dir.path(), name, &lines.join("\n"));
        cli_refuses(&[
            "plot",
            &p,
            "--out",
            dir.path().join("pics").to_str().unwrap(),
        ])
    };
    let mut back = lines.clone();
    back.swap(10, 11);
    assert_names(
        &plot("back.csv", &back),
        &["back.csv:12", "`t_s`", "does not follow"],
    );
    let mut dup = lines.clone();
    dup[0] = dup[0].replacen("y_ft", "x_ft", 1);
    assert_names(&plot("dup.csv", &dup), &["dup.csv:1", "`x_ft`", "twice"]);
    let mut far = lines.clone();
    let mut f: Vec<String> = far[20].split(',').map(String::from).collect();
    f[1] = "1e7".into();
    far[20] = f.join(",");
    assert_names(
        &plot("far.csv", &far),
        &["far.csv:21", "`x_ft`", "faster than"],
    );
}

// 6. Options that take numbers take negative values as values.

#[test]
fn negative_numbers_after_flags_are_values_and_the_check_names_the_flag() {
    let e = cli_refuses(&[
        "sweep",
        "scenarios/map-rudder-aileron.toml",
        "--gpu-lanes",
        "-5",
    ]);
    assert_names(&e, &["--gpu-lanes"]);
    let e = cli_refuses(&[
        "sweep",
        "scenarios/map-rudder-aileron.toml",
        "--batch",
        "-3",
    ]);
    assert_names(&e, &["--batch", "at least 1"]);
    let e = cli_refuses(&[
        "coeffs", "--alpha", "-5", "--beta", "0", "--v", "-60", "--method", "hykal",
    ]);
    assert_names(&e, &["--v", "positive"]);
}

// 8. The smaller ones.

#[test]
fn steps_per_dispatch_zero_is_refused() {
    let e = cli_refuses(&[
        "sweep",
        "scenarios/map-rudder-aileron.toml",
        "--steps-per-dispatch",
        "0",
    ]);
    assert_names(&e, &["--steps-per-dispatch", "at least 1"]);
}

#[test]
fn max_runs_on_a_refined_sweep_counts_the_runs_it_can_make() {
    // The fine grid is 3 methods x 129 rudders = 387 runs; its coarse grid 3 x 3 = 9.
    let text = format!("{SCENARIO}{REFINED}")
        .replace("[sweep]\n", "[sweep]\nmax_runs = 100\n")
        .replace("levels = 1", "levels = 6")
        .replace("step = 10.0", "step = 0.15625");
    let sc = Scenario::parse(Path::new("r.toml"), &text).unwrap();
    spinx::explore::plan::plan(
        Path::new("r.toml"),
        sc.sweep.as_ref().unwrap(),
        sc.runs.clone(),
    )
    .expect("the coarse grid fits the limit");
    let tight = text.replace("max_runs = 100", "max_runs = 5");
    let sc = Scenario::parse(Path::new("r.toml"), &tight).unwrap();
    let e = spinx::explore::plan::plan(Path::new("r.toml"), sc.sweep.as_ref().unwrap(), sc.runs)
        .unwrap_err()
        .to_string();
    assert_names(
        &e,
        &["9 runs", "coarse grid points", "more than the limit of 5"],
    );
}

#[test]
fn shard_auto_with_both_schedulers_says_which_it_used() {
    use spinx::explore::results::Shard;
    let vars = [
        ("SLURM_ARRAY_TASK_ID", "2"),
        ("SLURM_ARRAY_TASK_COUNT", "4"),
        ("JOB_COMPLETION_INDEX", "0"),
        ("SPINX_SHARD_COUNT", "8"),
    ];
    let var = |k: &str| vars.iter().find(|v| v.0 == k).map(|v| v.1.to_owned());
    assert_eq!(Shard::from_env(var), Ok(Shard { k: 3, n: 4 }));
    let note = Shard::auto_note(var).expect("both set: a note");
    assert_names(
        &note,
        &["SLURM_ARRAY_TASK_ID", "JOB_COMPLETION_INDEX", "Slurm"],
    );
    assert_eq!(
        Shard::auto_note(|k| var(k).filter(|_| k.starts_with("SLURM"))),
        None
    );
}

#[test]
fn an_equilibrium_start_without_a_steady_spin_is_a_row_without_a_start_unless_strict() {
    if common::gtm().is_none() {
        return;
    }
    // At CG 150% MAC the model has one steady spin, to the right; the left case has none.
    let base = SCENARIO
        .replace("type = \"launch\"", "type = \"equilibrium\"")
        .replace("v_fps = 60.0\nspin_rate_deg_s = -250.0\n", "")
        .replace("[run]", "[cg]\nx = 150.0\n[run]");
    let text = format!(
        "{base}[sweep]\n[[sweep.axis]]\nkey = \"controls.rudder\"\nvalues = [30.0]\n\
         [[case]]\nname = \"r\"\ninitial = {{ direction = \"right\" }}\n\
         [[case]]\nname = \"l\"\ninitial = {{ direction = \"left\" }}\n"
    );
    let dir = tempfile::tempdir().unwrap();
    let sc = write(dir.path(), "eq.toml", &text);
    let out = dir.path().join("out");
    let (code, _, err) = spinx(&["sweep", &sc, "--out", out.to_str().unwrap(), "-q"]);
    assert_eq!(code, 0, "{err}");
    let mut rdr = csv::Reader::from_path(out.join("results.csv")).unwrap();
    let h = rdr.headers().unwrap().clone();
    let col = |n: &str| h.iter().position(|x| x == n).unwrap();
    let rows: Vec<csv::StringRecord> = rdr.records().map(Result::unwrap).collect();
    let left = rows
        .iter()
        .find(|r| r[col("case")].ends_with("/l"))
        .unwrap();
    assert_eq!(&left[col("mode")], "no_start");
    assert!(
        left[col("divergence")].contains("no steady spin to the left"),
        "{left:?}"
    );
    let strict = dir.path().join("strict");
    let e = cli_refuses(&["sweep", &sc, "--out", strict.to_str().unwrap(), "--strict"]);
    assert_names(&e, &["no steady spin to the left", "--strict"]);
}

// Paths: the OS error said once; a file where a directory should be, named.

#[test]
fn path_errors_say_the_os_error_once_and_name_the_file_in_the_way() {
    let dir = tempfile::tempdir().unwrap();
    let file = write(dir.path(), "afile", "x");
    let e = cli_refuses(&["sweep", "scenarios/map-rudder-aileron.toml", "--out", &file]);
    assert_names(&e, &["afile", "is a file, not a directory"]);
    assert!(!e.contains("File exists") && !e.contains("os error"), "{e}");
    let e = cli_refuses(&["plot", "/nonexistent/h.csv"]);
    assert_eq!(e.matches("os error 2").count(), 1, "{e}");
}

#[test]
fn environment_variables_that_are_not_numbers_are_refused_by_name() {
    let run = |var: &str, value: &str| {
        let out = std::process::Command::new(env!("CARGO_BIN_EXE_spinx"))
            .args(["run", "scenarios/b29r11.toml"])
            .env(var, value)
            .current_dir(env!("CARGO_MANIFEST_DIR"))
            .output()
            .unwrap();
        assert_eq!(out.status.code(), Some(1), "{var}={value}");
        String::from_utf8_lossy(&out.stderr).into_owned()
    };
    assert_names(
        &run("RAYON_NUM_THREADS", "abc"),
        &["RAYON_NUM_THREADS", "abc"],
    );
    assert_names(&run("SPINX_BACKEND", "tpu"), &["SPINX_BACKEND", "tpu"]);
    assert_names(&run("SPINX_SIMD", "avx9"), &["SPINX_SIMD", "avx9"]);
}

// 3, continued: options of a thing not asked for.

#[test]
fn options_that_would_do_nothing_are_refused_or_warned_of() {
    let e = cli_refuses(&["run", "scenarios/b29r11.toml", "--format", "mat"]);
    assert_names(&e, &["--format mat", "--history"]);
    let e = cli_refuses(&["run", "scenarios/b29r11.toml", "--history-every", "5"]);
    assert_names(&e, &["--history-every", "--history"]);
    if common::gtm().is_none() {
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    let sc = write(
        dir.path(),
        "s.toml",
        &format!("{SCENARIO}[sweep]\n[[sweep.axis]]\nkey = \"cg.x\"\nvalues = [15.0]\n"),
    );
    let out = dir.path().join("out");
    let (code, _, err) = spinx(&[
        "sweep",
        &sc,
        "--out",
        out.to_str().unwrap(),
        "--backend",
        "cpu",
        "--gpu-lanes",
        "8",
        "-q",
    ]);
    assert_eq!(code, 0, "{err}");
    assert!(err.contains("warning: --gpu-lanes has no effect"), "{err}");
}

// Issue 28: the main table says what the tunnel saw, and which runs repeat another.

#[test]
fn the_run_table_gives_units_the_tunnel_mode_and_repeated_runs() {
    if common::gtm().is_none() {
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    let text = SCENARIO.replace(
        "[airframe]",
        "[observed]\nmode = \"oscillatory\"\ndirection = \"left\"\nrepeat_of = \"b1\"\n[airframe]",
    );
    let sc = write(dir.path(), "t.toml", &text);
    let (code, out, err) = spinx(&["run", &sc, "-q"]);
    assert_eq!(code, 0, "{err}");
    assert!(
        out.lines().next().unwrap().ends_with("tunnel (observed)"),
        "{out}"
    );
    assert!(out.contains("oscillatory left *"), "{out}");
    assert!(out.contains("Om^ = Omega b/2V"), "{out}");
    assert!(out.contains("t repeats b1"), "{out}");
    let bad = text.replace("mode = \"oscillatory\"", "mode = \"wobbly\"");
    let m = refused(&bad);
    assert_names(&m, &["sc/t.toml:3", "`observed.mode`", "wobbly"]);
}

#[test]
fn a_time_span_is_checked_and_needs_a_picture() {
    let e = cli_refuses(&["run", "scenarios/b29r11.toml", "--span", "1:2"]);
    assert_names(&e, &["--span", "--plot"]);
    let e = cli_refuses(&["plot", "h.csv", "--span", "40:30"]);
    assert_names(&e, &["--span", "before the end"]);
    let Some(text) = history() else { return };
    let dir = tempfile::tempdir().unwrap();
    let h = write(dir.path(), "h.csv", &text);
    let pics = dir.path().join("pics");
    let e = cli_refuses(&[
        "plot",
        &h,
        "--out",
        pics.to_str().unwrap(),
        "--span",
        "100:200",
    ]);
    assert_names(&e, &["--span 100:200", "0 samples", "from 0 to 2 s"]);
    let (code, _, err) = spinx(&[
        "plot",
        &h,
        "--out",
        pics.to_str().unwrap(),
        "--span",
        "0.5:1.5",
        "--window-s",
        "1",
    ]);
    assert_eq!(code, 0, "{err}");
    assert!(pics.join("h-time.png").is_file());
}

//! Bad input gets a one-line error naming the file, the line or row and the field, and a
//! non-zero exit from the CLI; never a panic.

mod common;

use common::spinx;

use std::path::{Path, PathBuf};

use spinx::explore::scenario::Scenario;
use spinx::model::database::Database;
use spinx::model::table::GridTable;

fn load(text: &str) -> String {
    let axes = ["alpha_deg".to_string(), "beta_deg".to_string()];
    let outs = ["CX".to_string(), "Cm".to_string()];
    GridTable::from_csv_str("t", Path::new("dir/static.csv"), text, &axes, &outs)
        .expect_err("bad CSV must be refused")
        .to_string()
}

const GOOD: &str = "alpha_deg,beta_deg,CX,Cm\n0,-5,1,2\n0,5,3,4\n10,-5,5,6\n10,5,7,8\n";

fn assert_names(msg: &str, parts: &[&str]) {
    let msg = msg.trim();
    assert!(!msg.contains('\n'), "one line: {msg}");
    for p in parts {
        assert!(msg.contains(p), "`{msg}` should name `{p}`");
    }
}

#[test]
fn the_good_table_loads() {
    let axes = ["alpha_deg".to_string(), "beta_deg".to_string()];
    let outs = ["CX".to_string(), "Cm".to_string()];
    let t = GridTable::from_csv_str("t", Path::new("x"), GOOD, &axes, &outs).unwrap();
    assert_eq!(t.values, vec![1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 7.0, 8.0]);
}

#[test]
fn malformed_csv_is_refused_with_file_line_and_field() {
    let m = load(&GOOD.replace("CX,Cm", "CX,Cq"));
    assert_names(&m, &["dir/static.csv:1", "`Cm`", "missing column"]);
    let m = load(&GOOD.replace("10,5,7,8", "10,5,seven,8"));
    assert_names(&m, &["dir/static.csv:5", "`CX`", "not a number"]);
    let m = load(&GOOD.replace("10,5,7,8", "10,5,7"));
    assert_names(&m, &["dir/static.csv:5", "fields"]);
    let m = load(&GOOD.replace("10,5,7,8\n", ""));
    assert_names(
        &m,
        &[
            "dir/static.csv",
            "incomplete or ragged grid",
            "3 rows",
            "need 4",
        ],
    );
    let m = load(
        &GOOD
            .replace("0,5,3,4\n10,-5", "0,5,3,4\n-10,-5")
            .replace("10,5", "-10,5"),
    );
    assert_names(&m, &["dir/static.csv:4", "`alpha_deg`", "not increasing"]);
    let m = load(&GOOD.replace("0,5,3,4", "0,-5,3,4"));
    assert_names(&m, &["dir/static.csv", "grid"]);
    let m = load(
        &GOOD
            .replace("0,5,3,4", "0,-5,3,4")
            .replace("10,5,7,8", "10,5,7,8\n10,6,7,8"),
    );
    assert_names(&m, &["dir/static.csv"]);
    let m = load(&GOOD.replace("0,5,3,4", "0,5,NaN,4"));
    assert_names(&m, &["dir/static.csv:3", "`CX`", "non-finite"]);
    let m = load(&GOOD.replace("10,-5,5,6", "10,-5,inf,6"));
    assert_names(&m, &["dir/static.csv:4", "`CX`", "non-finite"]);
    let m = load("alpha_deg,beta_deg,CX,Cm\n");
    assert_names(&m, &["dir/static.csv", "no data rows"]);
}

/// A copy of the GTM database in a temporary directory, to corrupt.
fn gtm_copy() -> Option<tempfile::TempDir> {
    common::gtm()?;
    let dir = tempfile::tempdir().unwrap();
    let tables = dir.path().join("tables");
    std::fs::create_dir(&tables).unwrap();
    for e in std::fs::read_dir(common::gtm_dir().join("tables")).unwrap() {
        let p = e.unwrap().path();
        std::fs::copy(&p, tables.join(p.file_name().unwrap())).unwrap();
    }
    Some(dir)
}

#[test]
fn a_manifest_naming_a_missing_file_is_refused() {
    let Some(dir) = gtm_copy() else { return };
    let manifest =
        spinx::model::database::BUILTIN_MANIFEST.replace("tables/yaw_osc.csv", "tables/yaw.csv");
    std::fs::write(dir.path().join("spinx-db.toml"), manifest).unwrap();
    let m = Database::load(dir.path()).unwrap_err().to_string();
    assert_names(
        &m,
        &[
            "spinx-db.toml",
            "`terms.yaw_osc.file`",
            "yaw.csv",
            "does not exist",
        ],
    );
    let manifest = spinx::model::database::BUILTIN_MANIFEST
        .replace("[terms.rotary]", "[terms.rotary]\ncolour = 1");
    std::fs::write(dir.path().join("spinx-db.toml"), manifest).unwrap();
    let m = Database::load(dir.path()).unwrap_err().to_string();
    assert_names(&m, &["spinx-db.toml:", "colour"]);
}

fn coeffs_args<'a>(db: &'a str, extra: &[&'a str]) -> Vec<&'a str> {
    let mut v = vec![
        "coeffs", "--db", db, "--alpha", "45", "--beta", "-5", "--p", "10", "--q", "0", "--r",
        "-100", "--v", "60", "--method", "hykal",
    ];
    v.extend_from_slice(extra);
    v
}

#[test]
fn the_cli_reports_a_corrupt_table_in_one_line() {
    let Some(dir) = gtm_copy() else { return };
    let f = dir.path().join("tables/static.csv");
    let text = std::fs::read_to_string(&f).unwrap();
    let mut lines: Vec<String> = text.lines().map(String::from).collect();
    lines[7] = lines[7].replacen(',', ",x", 2);
    std::fs::write(&f, lines.join("\n")).unwrap();
    let db = dir.path().to_str().unwrap();
    let (code, _, err) = spinx(&coeffs_args(db, &[]));
    assert_eq!(code, 1, "{err}");
    assert_eq!(err.trim().lines().count(), 1, "{err}");
    assert_names(&err, &["static.csv:8", "beta_deg", "not a number"]);
}

#[test]
fn unknown_method_and_out_of_range_controls() {
    let Some(_) = common::gtm() else { return };
    let db = common::gtm_dir();
    let db = db.to_str().unwrap();
    let mut args = coeffs_args(db, &[]);
    let m = args.iter().position(|a| *a == "hykal").unwrap();
    args[m] = "kalman";
    let (code, _, err) = spinx(&args);
    assert_ne!(code, 0);
    assert!(err.contains("kalman") && err.contains("--method"), "{err}");
    // 35 deg of right aileron: the table ends at 30. A warning, or a refusal under --strict.
    let (code, out, err) = spinx(&coeffs_args(db, &["--aileron-right", "35"]));
    assert_eq!(code, 0, "{err}");
    assert!(
        err.contains("warning") && err.contains("aileron_right"),
        "{err}"
    );
    assert!(out.contains("\"Cl\""));
    let (code, out, err) = spinx(&coeffs_args(db, &["--aileron-right", "35", "--strict"]));
    assert_eq!(code, 1);
    assert!(out.is_empty());
    assert_names(&err, &["aileron_right", "35", "--strict"]);
}

#[test]
fn the_database_not_found_message_says_where_to_get_it() {
    let (code, _, err) = spinx(&coeffs_args("/nonexistent/gtm", &[]));
    assert_eq!(code, 1);
    assert_names(&err, &["/nonexistent/gtm", "GTM DesignSim", "import-gtm"]);
}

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
duration_s = 10.0
window_s = 5.0
"#;

fn scenario_err(text: &str) -> String {
    Scenario::parse(&PathBuf::from("sc/t.toml"), text)
        .expect_err("bad scenario must be refused")
        .to_string()
}

#[test]
fn bad_scenarios_are_refused_with_line_and_field() {
    assert!(Scenario::parse(Path::new("t.toml"), SCENARIO).is_ok());
    let m = scenario_err(&SCENARIO.replace("elevator = 0.0", "elevator = 0.0\nflaps = 5.0"));
    assert_names(&m, &["sc/t.toml:9", "flaps"]);
    let m = scenario_err(&SCENARIO.replace("name = \"t\"", "name = \"t\"\ncolour = 2"));
    assert_names(&m, &["sc/t.toml:2", "colour", "unknown field"]);
    let m = scenario_err(&SCENARIO.replace("aileron_right = 0.0\n", ""));
    assert_names(&m, &["sc/t.toml", "`controls.aileron_right`", "missing"]);
    let m = scenario_err(&SCENARIO.replace("method = \"hykal\"", "method = \"kalman\""));
    assert_names(&m, &["sc/t.toml:10", "kalman", "unknown blending method"]);
    let m = scenario_err(&SCENARIO.replace("duration_s = 10.0", "duration_s = \"long\""));
    assert_names(&m, &["sc/t.toml:17"]);
    let m = scenario_err(&SCENARIO.replace("window_s = 5.0", "window_s = 50.0"));
    assert_names(&m, &["`run.window_s`", "at most duration_s"]);
    let m = scenario_err(&SCENARIO.replace("type = \"launch\"", "type = \"drop\""));
    assert_names(&m, &["`initial.type`", "drop"]);
    let m = scenario_err(&SCENARIO.replace("preset = \"m2s2\"", "preset = \"m9\""));
    assert_names(&m, &["sc/t.toml:3", "m9"]);
    let m = scenario_err(&format!(
        "{SCENARIO}[[case]]\nname = \"x\"\n[case.aero]\nmethod = \"foo\"\nlookup = true\n"
    ));
    assert_names(&m, &["sc/t.toml:23", "lookup"]);
}

#[test]
fn the_cli_refuses_a_bad_scenario_without_panicking() {
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("bad.toml");
    std::fs::write(&p, SCENARIO.replace("v_fps = 60.0\n", "")).unwrap();
    let (code, out, err) = spinx(&["run", p.to_str().unwrap()]);
    assert_eq!(code, 1, "{err}");
    assert!(out.is_empty());
    assert_eq!(err.trim().lines().count(), 1, "{err}");
    assert_names(&err, &["bad.toml", "`initial.v_fps`", "missing"]);
}

// Issue 10: inputs that had been accepted, and should not be.

#[test]
fn inertias_that_break_the_triangle_inequality_are_refused() {
    // m2s2's Ixx and Iyy are far below this Izz: no rigid body has Izz > Ixx + Iyy.
    let m = scenario_err(&SCENARIO.replace("preset = \"m2s2\"", "preset = \"m2s2\"\nizz = 1.0"));
    assert_names(
        &m,
        &[
            "sc/t.toml",
            "`airframe.izz`",
            "exceeds the sum of the other two",
        ],
    );
}

#[test]
fn a_launch_at_zero_or_negative_airspeed_is_refused() {
    for v in ["0.0", "-60.0"] {
        let m = scenario_err(&SCENARIO.replace("v_fps = 60.0", &format!("v_fps = {v}")));
        assert_names(&m, &["sc/t.toml", "`initial.v_fps`", "must be positive"]);
    }
}

#[test]
fn a_duration_of_1e12_or_a_step_of_1e_300_is_refused_not_run_for_ever() {
    let m = scenario_err(&SCENARIO.replace("duration_s = 10.0", "duration_s = 1e12"));
    assert_names(&m, &["`run.duration_s`", "RK4 steps", "max_steps"]);
    let m = scenario_err(&SCENARIO.replace("window_s = 5.0", "window_s = 5.0\ndt_s = 1e-300"));
    assert_names(&m, &["`run.duration_s`", "RK4 steps", "max_steps"]);
    // The limit is the scenario's to raise.
    let long = SCENARIO.replace(
        "duration_s = 10.0",
        "duration_s = 1e6\nmax_steps = 200000000",
    );
    assert!(Scenario::parse(Path::new("t.toml"), &long).is_ok());
}

#[test]
fn two_cases_of_one_name_are_refused() {
    let m = scenario_err(&format!(
        "{SCENARIO}[[case]]\nname = \"x\"\n[[case]]\nname = \"y\"\n[[case]]\nname = \"x\"\n"
    ));
    assert_names(&m, &["sc/t.toml", "`case.name`", "cases 1 and 3", "t/x"]);
}

#[test]
fn history_that_would_not_fit_in_memory_is_refused() {
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("long.toml");
    std::fs::write(
        &p,
        SCENARIO.replace("duration_s = 10.0", "duration_s = 40000.0"),
    )
    .unwrap();
    let hist = dir.path().join("h");
    let (code, _, err) = spinx(&[
        "run",
        p.to_str().unwrap(),
        "--history",
        hist.to_str().unwrap(),
    ]);
    assert_eq!(code, 1, "{err}");
    assert_names(
        &err,
        &["--history", "rows of time history", "--history-every"],
    );
}

#[test]
fn two_runs_of_one_name_under_history_are_refused() {
    let dir = tempfile::tempdir().unwrap();
    let (a, b) = (dir.path().join("a"), dir.path().join("b"));
    std::fs::create_dir_all(&a).unwrap();
    std::fs::create_dir_all(&b).unwrap();
    // Two files, one scenario name: both runs would write t.csv.
    for d in [&a, &b] {
        std::fs::write(
            d.join("t.toml"),
            SCENARIO
                .replace("duration_s = 10.0", "duration_s = 1.0")
                .replace("window_s = 5.0", "window_s = 0.5"),
        )
        .unwrap();
    }
    let hist = dir.path().join("h");
    let (code, _, err) = spinx(&[
        "run",
        a.join("t.toml").to_str().unwrap(),
        b.join("t.toml").to_str().unwrap(),
        "--history",
        hist.to_str().unwrap(),
    ]);
    assert_eq!(code, 1, "{err}");
    assert_names(&err, &["--history", "would both write t.csv"]);
    assert!(!hist.exists());
}

#[test]
fn coeffs_at_alpha_400_warns_and_strict_refuses() {
    let Some(_) = common::gtm() else { return };
    let db = common::gtm_dir();
    let db = db.to_str().unwrap();
    let args = |extra: &[&'static str]| -> Vec<String> {
        let mut v: Vec<String> = coeffs_args(db, &[]).into_iter().map(String::from).collect();
        let i = v.iter().position(|a| a == "--alpha").unwrap();
        v[i + 1] = "400".into();
        v.extend(extra.iter().map(|x| x.to_string()));
        v
    };
    let run = |v: Vec<String>| spinx(&v.iter().map(String::as_str).collect::<Vec<_>>());
    let (code, out, err) = run(args(&[]));
    assert_eq!(code, 0, "{err}");
    assert!(out.contains("\"CX\""));
    assert_names(
        &err,
        &["warning", "alpha = 400 deg", "outside the table range"],
    );
    let (code, _, err) = run(args(&["--strict"]));
    assert_eq!(code, 1);
    assert_names(&err, &["alpha = 400 deg", "--strict"]);
}

#[test]
fn verify_with_negative_or_nan_seconds_is_refused() {
    for s in ["-1", "NaN", "0"] {
        let arg = format!("--seconds={s}");
        let (code, out, err) = spinx(&["verify", &arg]);
        // NaN is refused as clap reads the flag (exit 2), the others by verify (exit 1).
        assert!(code == 1 || code == 2, "{s}: {out}{err}");
        let first = err.lines().next().unwrap_or("");
        let why = if s == "NaN" {
            "finite"
        } else {
            "must be positive"
        };
        assert_names(first, &["--seconds", why]);
        assert!(!out.contains("PASS"));
    }
}

#[test]
fn synth_with_nan_or_negative_noise_is_refused() {
    let Some(_) = common::gtm() else { return };
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("t.toml");
    std::fs::write(&p, SCENARIO).unwrap();
    let out = dir.path().join("run");
    for (flag, v) in [("--angle-noise-deg", "nan"), ("--position-noise-ft", "-1")] {
        let arg = format!("{flag}={v}");
        let (code, _, err) = spinx(&["synth", p.to_str().unwrap(), out.to_str().unwrap(), &arg]);
        assert!(code == 1 || code == 2, "{err}");
        let first = err.lines().next().unwrap_or("");
        let why = if v == "nan" {
            "finite"
        } else {
            "must be 0 or more"
        };
        assert_names(first, &[flag, why]);
        assert!(!out.exists());
    }
}

#[test]
fn a_mistyped_breakpoint_is_blamed_on_its_own_line() {
    // Issue 10: an edit at line 3 of a table was reported at line 30 as "breakpoints not
    // increasing". The grid the other rows agree on names the row that leaves it.
    let mut text = String::from("alpha_deg,beta_deg,CX,Cm\n");
    for a in [0, 10, 20] {
        for b in [-10, -5, 0, 5, 10] {
            text.push_str(&format!("{a},{b},1,2\n"));
        }
    }
    let typo = text.replacen("0,-5,1,2", "0,-6,1,2", 1);
    let m = load(&typo);
    assert_names(
        &m,
        &["dir/static.csv:3", "`beta_deg`", "-6", "next row has -5"],
    );
    // A row missing: the first row that is not the grid's next one.
    let missing = text.replacen("0,-5,1,2\n", "", 1);
    let m = load(&missing);
    assert_names(&m, &["dir/static.csv:3", "`beta_deg`", "next row has -5"]);
    // A row doubled.
    let doubled = text.replacen("10,0,1,2\n", "10,0,1,2\n10,0,1,2\n", 1);
    let m = load(&doubled);
    assert_names(&m, &["dir/static.csv:10", "`beta_deg`", "next row has 5"]);
}

#[test]
fn an_initial_angle_beyond_the_tables_warns_and_strict_refuses() {
    let Some(_) = common::gtm() else { return };
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("t.toml");
    std::fs::write(
        &p,
        SCENARIO
            .replace("alpha_deg = 50.0", "alpha_deg = 95.0")
            .replace("duration_s = 10.0", "duration_s = 0.5")
            .replace("window_s = 5.0", "window_s = 0.25"),
    )
    .unwrap();
    let (code, _, err) = spinx(&["run", p.to_str().unwrap(), "--backend", "cpu"]);
    assert_eq!(code, 0, "{err}");
    assert_names(
        err.lines().next().unwrap_or(""),
        &[
            "warning",
            "initial alpha = 95 deg",
            "outside the table range",
        ],
    );
    let (code, _, err) = spinx(&["run", p.to_str().unwrap(), "--strict"]);
    assert_eq!(code, 1);
    assert_names(&err, &["initial alpha = 95 deg", "--strict"]);
}

/// A sweep whose with-spin aileron axis meets a zero rudder from an earlier axis (or whose
/// launch-only axis meets an entry start) is refused when planned, naming both axes, instead
/// of panicking when the run is expanded.
#[test]
fn axes_that_contradict_each_other_are_refused_when_planned() {
    let plan_err = |axes: &str| {
        let text = format!("{SCENARIO}[sweep]\n{axes}");
        let path = Path::new("sc/t.toml");
        let sc = Scenario::parse(path, &text).unwrap();
        spinx::explore::plan::plan(path, sc.sweep.as_ref().unwrap(), sc.runs)
            .expect_err("contradicting axes must be refused")
            .to_string()
    };
    let m = plan_err(
        "[[sweep.axis]]\nkey = \"controls.rudder\"\nvalues = [-10.0, 0.0, 10.0]\n\
         [[sweep.axis]]\nkey = \"controls.aileron_with_spin\"\nvalues = [0.0, 10.0]\n",
    );
    assert_names(
        &m,
        &[
            "sc/t.toml",
            "sweep.axis[1].key",
            "non-zero rudder",
            "sweep.axis[0]",
            "is 0",
        ],
    );
    let m = plan_err(
        "[[sweep.axis]]\nkey = \"initial.type\"\nvalues = [\"launch\", \"entry\"]\n\
         [[sweep.axis]]\nkey = \"initial.beta_deg\"\nvalues = [0.0, 5.0]\n",
    );
    assert_names(&m, &["sweep.axis[1].key", "not an entry", "entry"]);
}

//! Every parser of a user's file, fed arbitrary bytes and structured mutations of a good file
//! (a line deleted, doubled or swapped, a character replaced, the file cut short): it never
//! panics, and when it refuses the input its error names the file.

mod common;

use std::path::Path;

use proptest::prelude::*;

use spinx::explore::scenario::Scenario;
use spinx::model::table::GridTable;

/// A structured mutation of a text: what to do, and where.
#[derive(Debug, Clone)]
enum Mutation {
    DeleteLine(usize),
    DoubleLine(usize),
    SwapLines(usize, usize),
    ReplaceChar(usize, char),
    Truncate(usize),
}

fn mutation() -> impl Strategy<Value = Mutation> {
    prop_oneof![
        any::<usize>().prop_map(Mutation::DeleteLine),
        any::<usize>().prop_map(Mutation::DoubleLine),
        (any::<usize>(), any::<usize>()).prop_map(|(a, b)| Mutation::SwapLines(a, b)),
        (
            any::<usize>(),
            prop_oneof![
                Just(','),
                Just('='),
                Just('['),
                Just('"'),
                Just('\n'),
                Just('-'),
                Just('e'),
                Just('9'),
                any::<char>()
            ]
        )
            .prop_map(|(i, c)| Mutation::ReplaceChar(i, c)),
        any::<usize>().prop_map(Mutation::Truncate),
    ]
}

fn mutate(text: &str, m: &Mutation) -> String {
    let mut lines: Vec<&str> = text.lines().collect();
    let n = lines.len().max(1);
    match *m {
        Mutation::DeleteLine(i) => {
            if !lines.is_empty() {
                lines.remove(i % n);
            }
            lines.join("\n")
        }
        Mutation::DoubleLine(i) => {
            if !lines.is_empty() {
                let l = lines[i % n];
                lines.insert(i % n, l);
            }
            lines.join("\n")
        }
        Mutation::SwapLines(a, b) => {
            if !lines.is_empty() {
                lines.swap(a % n, b % n);
            }
            lines.join("\n")
        }
        Mutation::ReplaceChar(i, c) => {
            let chars: Vec<char> = text.chars().collect();
            if chars.is_empty() {
                return text.to_owned();
            }
            let k = i % chars.len();
            chars[..k]
                .iter()
                .chain(std::iter::once(&c))
                .chain(&chars[k + 1..])
                .collect()
        }
        Mutation::Truncate(i) => text.chars().take(i % (text.len() + 1)).collect(),
    }
}

/// A sweep of b29r11 (2 s) over a grid and a normal distribution.
fn scenario_text() -> String {
    common::b29r11_text(
        2.0,
        r#"
[sweep]
batch = 4
[[sweep.axis]]
key = "controls.aileron_with_spin"
start = 0.0
stop = 10.0
step = 5.0
[[sweep.axis]]
key = "initial.v_fps"
distribution = "normal"
mean = 60.0
sd = 10.0
min = 55.0
max = 62.0
"#,
    )
}

const TABLE: &str = "alpha_deg,beta_deg,CX,Cm\n0,-5,1,2\n0,5,3,4\n10,-5,5,6\n10,5,7,8\n";

/// Parses a scenario and, if it is a sweep, expands it: the error names the file.
fn scenario(text: &str) -> Result<(), TestCaseError> {
    let path = Path::new("sc/p.toml");
    let r = Scenario::parse(path, text).and_then(|sc| match &sc.sweep {
        Some(s) => spinx::explore::plan::plan(path, s, sc.runs).map(|_| ()),
        None => Ok(()),
    });
    if let Err(e) = r {
        prop_assert!(e.to_string().contains("sc/p.toml"), "{e}");
    }
    Ok(())
}

fn table(text: &str) -> Result<(), TestCaseError> {
    let axes = ["alpha_deg".to_string(), "beta_deg".to_string()];
    let outs = ["CX".to_string(), "Cm".to_string()];
    if let Err(e) = GridTable::from_csv_str("t", Path::new("db/static.csv"), text, &axes, &outs) {
        prop_assert!(e.to_string().contains("db/static.csv"), "{e}");
    }
    Ok(())
}

/// A good measured run's files (noise-free b29r11, 1 s), made once.
fn good_run() -> Option<&'static (String, String)> {
    use std::sync::OnceLock;
    static RUN: OnceLock<Option<(String, String)>> = OnceLock::new();
    RUN.get_or_init(|| {
        let db = common::gtm()?;
        let opts = spinx::identify::measure::SynthOptions::default();
        let (info, m, _) =
            spinx::identify::measure::synthesize(db, &common::b29r11(1.0), &opts).ok()?;
        let dir = tempfile::tempdir().ok()?;
        spinx::identify::measure::write_run(dir.path(), &info, &m).ok()?;
        Some((
            std::fs::read_to_string(dir.path().join("measured.csv")).ok()?,
            std::fs::read_to_string(dir.path().join("run.toml")).ok()?,
        ))
    })
    .as_ref()
}

/// A finished two-batch sweep's directory (b29r11, 8 runs of 0.5 s), made once.
fn good_sweep() -> Option<&'static Path> {
    use std::sync::OnceLock;
    static DIR: OnceLock<Option<tempfile::TempDir>> = OnceLock::new();
    DIR.get_or_init(|| {
        let db = common::gtm()?;
        let dir = tempfile::tempdir().ok()?;
        let sc = dir.path().join("s.toml");
        let text = common::b29r11_text(
            0.5,
            "[sweep]\nbatch = 4\n[[sweep.axis]]\nkey = \"controls.rudder\"\nvalues = [10.0, 15.0, 20.0, 25.0, 30.0, 35.0, 40.0, 45.0]\n",
        );
        std::fs::write(&sc, &text).ok()?;
        let s = Scenario::load(&sc).ok()?;
        let plan = spinx::explore::plan::plan(&sc, s.sweep.as_ref()?, s.runs).ok()?;
        let out = dir.path().join("out");
        let job = spinx::explore::sweep::SweepJob {
            plan: &plan,
            db,
            backend: &spinx::explore::execution::Backend::Cpu,
            steps_per_dispatch: 150,
            out: &out,
            scenario_path: &sc,
            scenario_text: &text,
            shard: None,
            resume: false,
            strict: false,
            progress: spinx::explore::sweep::ProgressStyle::Hidden,
            gpu_lanes: None,
            gpu_stats: None,
            effects_hash: None,
            stop: None,
        };
        spinx::explore::sweep::run_sweep(&job, &mut |_| {}).ok()?;
        Some(dir)
    })
    .as_ref()
    .map(|d| Box::leak(Box::new(d.path().join("out"))).as_path())
}

fn measured(csv: &str, toml: &str) -> Result<(), TestCaseError> {
    let d = tempfile::tempdir().unwrap();
    std::fs::write(d.path().join("measured.csv"), csv).unwrap();
    std::fs::write(d.path().join("run.toml"), toml).unwrap();
    let r = spinx::identify::measure::load_reduced(
        d.path(),
        &spinx::identify::measure::ReduceOptions::default(),
    );
    if let Err(e) = r {
        let e = e.to_string();
        prop_assert!(
            e.contains("measured.csv") || e.contains("run.toml") || e.contains("reduction"),
            "{e}"
        );
    }
    Ok(())
}

const RESULTS: &str = "index,rudder,controls.aileron_with_spin,mean_alpha_deg,mode\n\
0,30,0,35,oscillatory\n1,30,10,36,oscillatory\n2,-30,0,21,steep_nonoscillatory\n\
3,-30,10,22,steep_nonoscillatory\n";

fn map(text: &str) -> Result<(), TestCaseError> {
    let d = tempfile::tempdir().unwrap();
    let p = d.path().join("results.csv");
    std::fs::write(&p, text).unwrap();
    for color in ["mode", "mean_alpha_deg"] {
        let spec = spinx::plot::MapSpec {
            x: "controls.aileron_with_spin".into(),
            y: "rudder".into(),
            color: color.into(),
            filters: vec![],
            bins: 4,
            max_levels: 64,
            title: None,
            direction: color == "mode",
            boundaries: Vec::new(),
        };
        if let Err(e) = spinx::plot::draw_map(&p, &spec, &d.path().join("m.png")) {
            prop_assert!(e.to_string().contains("results.csv"), "{e}");
        }
    }
    Ok(())
}

proptest! {
    // A fixed seed: the same cases on every run (CI included); change it to explore others.
    #![proptest_config(ProptestConfig {
        cases: 64,
        rng_seed: proptest::test_runner::RngSeed::Fixed(20261216),
        failure_persistence: None,
        ..ProptestConfig::default()
    })]

    #[test]
    fn scenario_bytes(b in proptest::collection::vec(any::<u8>(), 0..300)) {
        scenario(&String::from_utf8_lossy(&b))?;
    }

    #[test]
    fn scenario_mutations(m in proptest::collection::vec(mutation(), 1..4)) {
        let text = m.iter().fold(scenario_text(), |t, m| mutate(&t, m));
        scenario(&text)?;
    }

    #[test]
    fn table_csv_bytes(b in proptest::collection::vec(any::<u8>(), 0..200)) {
        table(&String::from_utf8_lossy(&b))?;
    }

    #[test]
    fn table_csv_mutations(m in proptest::collection::vec(mutation(), 1..4)) {
        table(&m.iter().fold(TABLE.to_owned(), |t, m| mutate(&t, m)))?;
    }

    #[test]
    fn results_csv_mutations(m in proptest::collection::vec(mutation(), 1..3)) {
        map(&m.iter().fold(RESULTS.to_owned(), |t, m| mutate(&t, m)))?;
    }
}

proptest! {
    // Each case reduces a run: fewer of them.
    #![proptest_config(ProptestConfig {
        cases: 24,
        rng_seed: proptest::test_runner::RngSeed::Fixed(20261216),
        failure_persistence: None,
        ..ProptestConfig::default()
    })]

    #[test]
    fn measured_csv_mutations(m in proptest::collection::vec(mutation(), 1..3)) {
        let Some((csv, toml)) = good_run() else { return Ok(()) };
        measured(&m.iter().fold(csv.clone(), |t, m| mutate(&t, m)), toml)?;
    }

    #[test]
    fn run_toml_mutations(m in proptest::collection::vec(mutation(), 1..3)) {
        let Some((csv, toml)) = good_run() else { return Ok(()) };
        measured(csv, &m.iter().fold(toml.clone(), |t, m| mutate(&t, m)))?;
    }

    #[test]
    fn batch_file_mutations(m in proptest::collection::vec(mutation(), 1..3)) {
        let Some(dir) = good_sweep() else {
            prop_assert!(common::gtm().is_none(), "the sweep to mutate could not be made");
            return Ok(());
        };
        let d = tempfile::tempdir().unwrap();
        let shard = d.path().join("s");
        std::fs::create_dir_all(shard.join("batches")).unwrap();
        for f in ["sweep.json", "batches/b000000.csv", "batches/b000001.csv"] {
            std::fs::copy(dir.join(f), shard.join(f)).unwrap();
        }
        let b = shard.join("batches/b000000.csv");
        let text = std::fs::read_to_string(&b).unwrap();
        std::fs::write(&b, m.iter().fold(text, |t, m| mutate(&t, m))).unwrap();
        if let Err(e) = spinx::explore::sweep::merge(&[shard], &d.path().join("m")) {
            prop_assert!(e.to_string().contains("b000000.csv"), "{e}");
        }
    }

    #[test]
    fn manifest_mutations(m in proptest::collection::vec(mutation(), 1..3)) {
        let Some(_) = common::gtm() else { return Ok(()) };
        let text = m
            .iter()
            .fold(spinx::model::database::BUILTIN_MANIFEST.to_owned(), |t, m| mutate(&t, m));
        let path = Path::new("db/spinx-db.toml");
        if let Err(e) = spinx::model::database::Database::load_with_manifest(
            &common::gtm_dir(),
            path,
            &text,
        ) {
            let e = e.to_string();
            prop_assert!(e.contains("spinx-db.toml") || e.contains("tables/"), "{e}");
        }
    }
}

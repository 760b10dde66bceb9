//! Shared test helpers: the GTM database from `../shared/gtm-t2`.
#![allow(dead_code)]

use std::path::{Path, PathBuf};
use std::process::Command;
use std::sync::OnceLock;

use spinx::model::database::Database;

/// Where the tests expect the real GTM database.
pub fn gtm_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../shared/gtm-t2")
}

/// The GTM database, loaded once per test binary. `None` (with a message) when it is absent;
/// under `CI=true` its absence fails the test instead of letting it pass silently.
pub fn gtm() -> Option<&'static Database> {
    static DB: OnceLock<Option<Database>> = OnceLock::new();
    DB.get_or_init(|| {
        let dir = gtm_dir();
        if !dir.join("tables").is_dir() {
            let msg = format!("GTM database not found at {}: test skipped", dir.display());
            if std::env::var("CI").as_deref() == Ok("true") {
                panic!("{msg} (not allowed under CI=true)");
            }
            eprintln!("SKIPPED: {msg}");
            return None;
        }
        Some(Database::load(&dir).expect("the shipped GTM database loads"))
    })
    .as_ref()
}

/// Path of a file in `../shared/reference`.
pub fn reference_file(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../shared/reference")
        .join(name)
}

/// Runs the `spinx` binary in the crate root: (exit code, stdout, stderr).
pub fn spinx(args: &[&str]) -> (i32, String, String) {
    let out = Command::new(env!("CARGO_BIN_EXE_spinx"))
        .args(args)
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .output()
        .unwrap();
    (
        out.status.code().unwrap_or(-1),
        String::from_utf8_lossy(&out.stdout).into_owned(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

/// The shipped b29r11 scenario (thesis Table 4.1: m2s2, rudder 30 +TEL, HY-KAL, launched at
/// alpha 50 deg, 60 ft/s, -250 deg/s): the one source of the tests' b29r11.
pub fn b29r11_scenario() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("scenarios/b29r11.toml")
}

/// The text of the b29r11 scenario, `seconds` long with statistics over the second half,
/// followed by `more` (a `[sweep]` section, say).
pub fn b29r11_text(seconds: f64, more: &str) -> String {
    let text = std::fs::read_to_string(b29r11_scenario()).expect("scenarios/b29r11.toml");
    let text = text
        .replace("duration_s = 60.0", &format!("duration_s = {seconds:?}"))
        .replace(
            "window_s = 30.0",
            &format!("window_s = {:?}", seconds / 2.0),
        );
    assert!(
        text.contains(&format!("duration_s = {seconds:?}")),
        "b29r11.toml changed"
    );
    format!("{}\n{more}", text.trim_end())
}

/// The b29r11 run, `seconds` long with statistics over the second half.
pub fn b29r11(seconds: f64) -> spinx::sim::run::RunSpec {
    let sc = spinx::explore::scenario::Scenario::load(&b29r11_scenario())
        .expect("scenarios/b29r11.toml loads");
    let mut s = sc.runs.into_iter().next().expect("one run");
    s.duration_s = seconds;
    s.window_s = seconds / 2.0;
    s
}

/// A sweep job on the CPU path, no progress shown: the tests' sweeps (`sw/t.toml` names the
/// scenario in `sweep.json`).
pub fn cpu_job<'a>(
    p: &'a spinx::explore::plan::Plan,
    db: &'a Database,
    out: &'a Path,
    shard: Option<spinx::explore::results::Shard>,
    resume: bool,
    text: &'a str,
) -> spinx::explore::sweep::SweepJob<'a> {
    spinx::explore::sweep::SweepJob {
        plan: p,
        db,
        backend: &spinx::explore::execution::Backend::Cpu,
        steps_per_dispatch: 150,
        out,
        scenario_path: Path::new("sw/t.toml"),
        scenario_text: text,
        shard,
        resume,
        strict: false,
        progress: spinx::explore::sweep::ProgressStyle::Hidden,
        gpu_lanes: None,
        gpu_stats: None,
        effects_hash: None,
        stop: None,
    }
}

/// The GPU context and the GTM tables on it, once per test binary. `None` (saying SKIPPED)
/// where there is no adapter; under `CI=true` a missing adapter fails the test.
pub fn gpu() -> Option<(
    &'static spinx::gpu::GpuContext,
    &'static spinx::gpu::GpuTables,
)> {
    static T: OnceLock<Option<spinx::gpu::GpuTables>> = OnceLock::new();
    let db = gtm()?;
    let ctx = match spinx::gpu::context() {
        Ok(c) => c,
        Err(e) => {
            if std::env::var("CI").as_deref() == Ok("true") {
                panic!("no GPU adapter under CI=true: {e}");
            }
            eprintln!("SKIPPED: no GPU adapter: {e}");
            return None;
        }
    };
    let tables = T
        .get_or_init(|| Some(ctx.upload(db).expect("tables upload")))
        .as_ref()?;
    eprintln!("GPU tests on {}", ctx.adapter.describe());
    Some((ctx, tables))
}

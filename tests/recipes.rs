//! The scale-out recipes (recipes/) run as a user would paste them, locally: the Slurm array
//! script once per task with the variables Slurm sets, the merge after them; the Kubernetes
//! Indexed Job's command once per index. Each merge must equal one unsharded sweep.

mod common;

use std::path::{Path, PathBuf};
use std::process::Command;

const ROOT: &str = env!("CARGO_MANIFEST_DIR");

/// b29r11, 2 s, over four rudder settings, one run per batch.
const SWEEP: &str = r#"
[sweep]
batch = 1
[[sweep.axis]]
key = "controls.rudder"
values = [0.0, 10.0, 20.0, 30.0]
"#;

/// PATH with the spinx under test first, as an installed `spinx` would be.
fn path_with_spinx() -> String {
    let bin = Path::new(env!("CARGO_BIN_EXE_spinx")).parent().unwrap();
    format!(
        "{}:{}",
        bin.display(),
        std::env::var("PATH").unwrap_or_default()
    )
}

fn run_ok(c: &mut Command) -> String {
    let out = c.output().expect("runs");
    assert!(
        out.status.success(),
        "{:?}: {}",
        c,
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8_lossy(&out.stdout).into_owned()
}

/// The scenario file, and the results.csv of its sweep on one machine.
fn setup(dir: &Path) -> (PathBuf, String) {
    let sc = dir.join("sweep.toml");
    std::fs::write(&sc, common::b29r11_text(2.0, SWEEP)).unwrap();
    let whole = dir.join("whole");
    run_ok(
        Command::new(env!("CARGO_BIN_EXE_spinx"))
            .args(["sweep", sc.to_str().unwrap(), "--backend", "cpu", "--out"])
            .arg(&whole)
            .env("SPINX_DB", common::gtm_dir()),
    );
    (
        sc,
        std::fs::read_to_string(whole.join("results.csv")).unwrap(),
    )
}

#[test]
fn the_slurm_array_and_its_merge_give_the_unsharded_results() {
    let Some(_) = common::gtm() else { return };
    let dir = tempfile::tempdir().unwrap();
    let (sc, whole) = setup(dir.path());
    let out = dir.path().join("out");
    let script = Path::new(ROOT).join("recipes/slurm/sweep-array.sh");
    // Slurm's --array=1-3: three tasks, numbered from 1.
    for task in 1..=3 {
        run_ok(
            Command::new("bash")
                .arg(&script)
                .env("PATH", path_with_spinx())
                .env("SCENARIO", &sc)
                .env("OUT", &out)
                .env("SPINX_DB", common::gtm_dir())
                .env("SPINX_BACKEND", "cpu")
                .env("SLURM_ARRAY_TASK_ID", task.to_string())
                .env("SLURM_ARRAY_TASK_COUNT", "3")
                .env("SLURM_ARRAY_TASK_MIN", "1")
                .env("SLURM_CPUS_PER_TASK", "1"),
        );
    }
    run_ok(
        Command::new("bash")
            .arg(Path::new(ROOT).join("recipes/slurm/merge.sh"))
            .env("PATH", path_with_spinx())
            .env("OUT", &out)
            .env("FORMAT", "mat"),
    );
    let merged = std::fs::read_to_string(out.join("merged/results.csv")).unwrap();
    assert_eq!(merged, whole);
    assert!(out.join("merged/results.mat").is_file());
}

#[test]
fn submit_queues_the_merge_after_the_array_succeeds() {
    // A stand-in sbatch on PATH that records its arguments and answers a job id.
    let dir = tempfile::tempdir().unwrap();
    let log = dir.path().join("sbatch.log");
    let fake = dir.path().join("sbatch");
    std::fs::write(
        &fake,
        format!("#!/bin/sh\necho \"$@\" >> {}\necho 4242\n", log.display()),
    )
    .unwrap();
    #[cfg(unix)]
    {
        use std::os::unix::fs::PermissionsExt;
        std::fs::set_permissions(&fake, std::fs::Permissions::from_mode(0o755)).unwrap();
    }
    run_ok(
        Command::new("bash")
            .arg(Path::new(ROOT).join("recipes/slurm/submit.sh"))
            .env(
                "PATH",
                format!(
                    "{}:{}",
                    dir.path().display(),
                    std::env::var("PATH").unwrap()
                ),
            ),
    );
    let calls = std::fs::read_to_string(&log).unwrap();
    let lines: Vec<&str> = calls.lines().collect();
    assert_eq!(lines.len(), 2, "{calls}");
    assert!(lines[0].contains("sweep-array.sh"), "{calls}");
    assert!(
        lines[1].contains("--dependency=afterok:4242") && lines[1].contains("merge.sh"),
        "{calls}"
    );
}

/// The `command:` array of the container in a Job manifest.
fn job_command(file: &str) -> Vec<String> {
    let text = std::fs::read_to_string(Path::new(ROOT).join(file)).unwrap();
    let line = text
        .lines()
        .find_map(|l| l.trim().strip_prefix("command:"))
        .unwrap_or_else(|| panic!("{file}: no command"));
    serde_json::from_str(line.trim()).unwrap_or_else(|e| panic!("{file}: {e}"))
}

#[test]
fn the_kubernetes_indexed_job_and_its_merge_give_the_unsharded_results() {
    let Some(_) = common::gtm() else { return };
    let dir = tempfile::tempdir().unwrap();
    let (sc, whole) = setup(dir.path());
    let work = dir.path().to_str().unwrap().to_owned();
    let text =
        std::fs::read_to_string(Path::new(ROOT).join("recipes/kubernetes/sweep-job.yaml")).unwrap();
    assert!(text.contains("completionMode: Indexed") && text.contains("SPINX_SHARD_COUNT"));
    // The pod's paths under the volume /work are the test's directory; its scenario is ours.
    let local = |a: &str, index: usize| {
        a.replace(
            "/work/scenarios/map-rudder-aileron.toml",
            sc.to_str().unwrap(),
        )
        .replace("/work", &work)
        .replace("$(JOB_COMPLETION_INDEX)", &index.to_string())
    };
    let cmd = job_command("recipes/kubernetes/sweep-job.yaml");
    // Three pods (the manifest's 16 would be as right, and slower).
    for index in 0..3 {
        let args: Vec<String> = cmd.iter().map(|a| local(a, index)).collect();
        run_ok(
            Command::new(&args[0])
                .args(&args[1..])
                .env("PATH", path_with_spinx())
                .env("JOB_COMPLETION_INDEX", index.to_string())
                .env("SPINX_SHARD_COUNT", "3")
                .env("SPINX_DB", common::gtm_dir())
                .env("SPINX_BACKEND", "cpu"),
        );
    }
    let merge: Vec<String> = job_command("recipes/kubernetes/merge-job.yaml")
        .iter()
        .map(|a| local(a, 0))
        .collect();
    run_ok(
        Command::new(&merge[0])
            .args(&merge[1..])
            .env("PATH", path_with_spinx()),
    );
    let merged = std::fs::read_to_string(dir.path().join("out/merged/results.csv")).unwrap();
    assert_eq!(merged, whole);
}

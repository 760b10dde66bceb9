//! A sweep killed (SIGKILL) at random points, resumed each time, ends with the same files as
//! one run straight through.

mod common;

use std::process::{Command, Stdio};
use std::time::Duration;

/// b29r11, 10 s, over three with-spin aileron settings and eight launch angles.
const SWEEP: &str = r#"
[sweep]
batch = 4
seed = 3
samples = 8
[[sweep.axis]]
key = "controls.aileron_with_spin"
values = [0.0, 10.0, 20.0]
[[sweep.axis]]
key = "initial.alpha_deg"
distribution = "uniform"
min = 40.0
max = 60.0
"#;

fn sweep(scenario: &std::path::Path, out: &std::path::Path, resume: bool) -> Command {
    let mut c = Command::new(env!("CARGO_BIN_EXE_spinx"));
    c.args([
        "sweep",
        scenario.to_str().unwrap(),
        "--backend",
        "cpu",
        "--out",
    ])
    .arg(out)
    .current_dir(env!("CARGO_MANIFEST_DIR"))
    .stdout(Stdio::null())
    .stderr(Stdio::null());
    if resume {
        c.arg("--resume");
    }
    c
}

#[test]
fn a_sweep_killed_at_random_points_and_resumed_equals_one_run_straight_through() {
    let Some(_) = common::gtm() else { return };
    let dir = tempfile::tempdir().unwrap();
    let sc = dir.path().join("kill.toml");
    std::fs::write(&sc, common::b29r11_text(10.0, SWEEP)).unwrap();
    let whole = dir.path().join("whole");
    let t0 = std::time::Instant::now();
    assert!(sweep(&sc, &whole, false).status().unwrap().success());
    let full = t0.elapsed();
    // Kill times drawn from a fixed seed, spread over the length of a whole run.
    let mut seed: u64 = 0x5eed_1e55;
    let mut draw = || {
        seed = seed
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        (seed >> 33) as f64 / (1u64 << 31) as f64
    };
    let partial = dir.path().join("partial");
    let same_as_whole = |d: &std::path::Path| {
        for f in ["results.csv", "summary.json", "sweep.json"] {
            assert_eq!(
                std::fs::read_to_string(d.join(f)).unwrap(),
                std::fs::read_to_string(whole.join(f)).unwrap(),
                "{f}"
            );
        }
    };
    // Five kills, each resumed. An attempt that ends before its kill time (a machine whose load
    // fell since the whole run was timed) is checked as it stands and the chain starts again:
    // the count of kills never rests on the machine's speed.
    let mut killed = 0;
    for _ in 0..15 {
        if killed == 5 {
            break;
        }
        let mut child = sweep(&sc, &partial, partial.exists()).spawn().unwrap();
        std::thread::sleep(full.mul_f64(0.1 + 0.8 * draw()));
        if child.try_wait().unwrap().is_none() {
            killed += 1;
            let _ = child.kill();
            let _ = child.wait();
        } else {
            assert!(child.wait().unwrap().success());
            same_as_whole(&partial);
            std::fs::remove_dir_all(&partial).unwrap();
        }
    }
    assert_eq!(
        killed, 5,
        "fewer than 5 of 15 attempts were killed before they ended"
    );
    // Until it finishes (a kill may have come after the end).
    let mut done = false;
    for _ in 0..3 {
        if sweep(&sc, &partial, true).status().unwrap().success() {
            done = true;
            break;
        }
        std::thread::sleep(Duration::from_millis(50));
    }
    assert!(done, "the resumed sweep did not finish");
    same_as_whole(&partial);
    // No temporary file survives.
    for d in [partial.clone(), partial.join("batches")] {
        for e in std::fs::read_dir(&d).unwrap() {
            let name = e.unwrap().file_name().to_string_lossy().into_owned();
            assert!(!name.starts_with('.'), "left behind: {name}");
        }
    }
}

//! `synth`, `reduce`, `match` and `discover`: the model against measured free-spin runs.

use std::path::PathBuf;

use anyhow::{Result, bail};
use clap::Args;

use spinx::explore::scenario::Scenario;
use spinx::model::aero::AeroOptions;
use spinx::model::blending::Method;

use super::{DbArg, fmt_opt};

#[derive(Args)]
pub struct SynthArgs {
    /// A scenario with one run.
    scenario: PathBuf,
    /// The run directory to write.
    out_dir: PathBuf,
    #[command(flatten)]
    db: DbArg,
    /// Photogrammetry position noise (1 sigma), ft.
    #[arg(long, default_value_t = spinx::identify::measure::SynthOptions::typical().position_noise_ft)]
    position_noise_ft: f64,
    /// Photogrammetry angle noise (1 sigma), deg.
    #[arg(long, default_value_t = spinx::identify::measure::SynthOptions::typical().angle_noise_deg)]
    angle_noise_deg: f64,
    /// Pitot noise (1 sigma) on the tunnel-speed record, ft/s.
    #[arg(long, default_value_t = spinx::identify::measure::SynthOptions::typical().pitot_noise_fps)]
    pitot_noise_fps: f64,
    /// Seconds between pitot updates (the record is held in between).
    #[arg(long, default_value_t = spinx::identify::measure::SynthOptions::typical().pitot_period_s)]
    pitot_period_s: f64,
    /// Time constant with which the tunnel speed follows the operator's setting, s.
    #[arg(long, default_value_t = spinx::identify::measure::SynthOptions::default().tunnel_lag_s)]
    tunnel_lag_s: f64,
    /// The most the tunnel speed changes per second, ft/s^2.
    #[arg(long, default_value_t = spinx::identify::measure::SynthOptions::default().tunnel_max_accel_fps2)]
    tunnel_max_accel_fps2: f64,
    /// No measurement noise at all.
    #[arg(long)]
    noise_free: bool,
    /// Noise seed.
    #[arg(long, default_value_t = spinx::identify::measure::SynthOptions::typical().seed)]
    seed: u64,
}

/// A measured run and how to reduce it (reduce, match, discover).
#[derive(Args)]
pub struct MeasuredRunArg {
    /// A run directory (measured.csv, run.toml).
    run_dir: PathBuf,
    /// Fourier low-pass cutoff of the reduction, Hz.
    #[arg(long, default_value_t = spinx::identify::measure::ReduceOptions::default().cutoff_hz)]
    cutoff_hz: f64,
}

impl MeasuredRunArg {
    /// Loads the run and reduces it (thesis Appendix A).
    fn load_reduced(
        &self,
    ) -> Result<(
        spinx::identify::measure::Run,
        Vec<spinx::identify::measure::Reduced>,
    )> {
        let run = spinx::identify::measure::Run::load(&self.run_dir)?;
        let rows = spinx::identify::measure::reduce(&run, &self.options())?;
        Ok((run, rows))
    }

    fn options(&self) -> spinx::identify::measure::ReduceOptions {
        spinx::identify::measure::ReduceOptions {
            cutoff_hz: self.cutoff_hz,
            ..Default::default()
        }
    }
}

#[derive(Args)]
pub struct ReduceArgs {
    #[command(flatten)]
    measured: MeasuredRunArg,
    /// Output CSV (default RUN_DIR/reduced.csv).
    #[arg(long)]
    out: Option<PathBuf>,
}

#[derive(Args)]
pub struct MatchArgs {
    #[command(flatten)]
    measured: MeasuredRunArg,
    #[command(flatten)]
    db: DbArg,
    /// Only this method (default: the five the thesis compared, `Method::THESIS`).
    #[arg(long, value_parser = super::MethodParser)]
    method: Option<Method>,
    /// Where to write match.json and the plots (default RUN_DIR/match).
    #[arg(long)]
    out: Option<PathBuf>,
    /// Seconds of history the plots show from the start of the reduced run (0: all of it;
    /// a whole run is too dense to read).
    #[arg(long, default_value_t = 10.0)]
    plot_window_s: f64,
    /// An effects overlay for the model (e.g. the effects.toml of `spinx discover`); its Ixz,
    /// if any, replaces the run's in the reduction.
    #[arg(long)]
    effects: Option<PathBuf>,
}

#[derive(Args)]
pub struct DiscoverArgs {
    #[command(flatten)]
    measured: MeasuredRunArg,
    #[command(flatten)]
    db: DbArg,
    /// More run directories: one effect, with the same parameters, must then explain every
    /// run (each keeps its own pitot errors and gets its own report).
    more: Vec<PathBuf>,
    /// Baseline blending method (default: the one `match` ranks best, over all the runs).
    #[arg(long, value_parser = super::MethodParser)]
    method: Option<Method>,
    /// Output directory (default RUN_DIR/discover; with several runs, one subdirectory per run,
    /// named as its run directory).
    #[arg(long)]
    out: Option<PathBuf>,
}

pub fn synth(a: SynthArgs) -> Result<()> {
    let sc = Scenario::load(&a.scenario)?;
    if sc.runs.len() != 1 || sc.sweep.is_some() {
        bail!(
            "{}: synth takes a scenario with exactly one run (it has {}{})",
            a.scenario.display(),
            sc.runs.len(),
            if sc.sweep.is_some() {
                " and a sweep"
            } else {
                ""
            }
        );
    }
    let db = a.db.load(sc.db.as_deref())?;
    for (flag, v) in [
        ("--tunnel-lag-s", a.tunnel_lag_s),
        ("--tunnel-max-accel-fps2", a.tunnel_max_accel_fps2),
        ("--pitot-period-s", a.pitot_period_s),
    ] {
        if !(v > 0.0 && v.is_finite()) {
            bail!("{flag} {v}: must be positive");
        }
    }
    // The tunnel and the pitot's update period hold with or without noise.
    let tunnel = spinx::identify::measure::SynthOptions {
        tunnel_lag_s: a.tunnel_lag_s,
        tunnel_max_accel_fps2: a.tunnel_max_accel_fps2,
        pitot_period_s: a.pitot_period_s,
        seed: a.seed,
        ..Default::default()
    };
    let opts = if a.noise_free {
        tunnel
    } else {
        spinx::identify::measure::SynthOptions {
            position_noise_ft: a.position_noise_ft,
            angle_noise_deg: a.angle_noise_deg,
            pitot_noise_fps: a.pitot_noise_fps,
            ..tunnel
        }
    };
    let (info, m, _) = spinx::identify::measure::synthesize(&db, &sc.runs[0], &opts)?;
    spinx::identify::measure::write_run(&a.out_dir, &info, &m)?;
    println!(
        "wrote {} ({} samples at {} Hz) and {}",
        a.out_dir.join("measured.csv").display(),
        m.t.len(),
        info.sample_rate_hz,
        a.out_dir.join("run.toml").display()
    );
    Ok(())
}

pub fn reduce(a: ReduceArgs) -> Result<()> {
    let (_, rows) = a.measured.load_reduced()?;
    let out = a
        .out
        .unwrap_or_else(|| a.measured.run_dir.join("reduced.csv"));
    spinx::identify::measure::write_reduced(&out, &rows)?;
    println!("wrote {} ({} samples)", out.display(), rows.len());
    Ok(())
}

pub fn match_run(a: MatchArgs) -> Result<()> {
    use spinx::identify::matching;
    if !(a.plot_window_s >= 0.0 && a.plot_window_s.is_finite()) {
        bail!("--plot-window-s {}: must be 0 or more", a.plot_window_s);
    }
    let (mut run, mut rows) = a.measured.load_reduced()?;
    let effects = a
        .effects
        .as_deref()
        .map(spinx::model::effects::Effects::load)
        .transpose()?
        .unwrap_or_default();
    if let Some(again) = matching::reduced_with(&run, &effects, &a.measured.options())? {
        (run, rows) = again;
    }
    if rows.len() < 2 {
        bail!(
            "{}: fewer than two reduced samples",
            a.measured.run_dir.display()
        );
    }
    let db = a.db.load(None)?;
    let methods: Vec<Method> = match a.method {
        Some(m) => vec![m],
        None => Method::THESIS.to_vec(),
    };
    let ranked = matching::match_methods_with(&db, &run, &rows, &methods, &effects)?;
    let out = a.out.unwrap_or_else(|| a.measured.run_dir.join("match"));
    println!(
        "{:<8} {}  {:>9}",
        "method",
        spinx::model::coeffs::WIND
            .map(|x| format!("{x:>9}"))
            .join(""),
        "mean"
    );
    for m in &ranked {
        println!(
            "{:<8} {}  {:>9.4}",
            m.method.label(),
            m.rms.map(|x| format!("{x:>9.4}")).join(""),
            m.mean_rms
        );
    }
    for m in &ranked {
        let model = matching::model_with_effects_along(
            &db,
            &run,
            AeroOptions {
                method: m.method,
                ..AeroOptions::default()
            },
            &effects,
            &rows,
        )?;
        let png = out.join(format!("{}.png", m.method.name()));
        let t0 = rows[0].t_s;
        // At least two samples: a plot needs a time span.
        let shown = rows
            .iter()
            .take_while(|r| a.plot_window_s == 0.0 || r.t_s < t0 + a.plot_window_s)
            .count()
            .max(2);
        matching::plot_histories(
            &png,
            &format!(
                "{}: measured and model ({}) coefficients, {:.1}-{:.1} s",
                run.info.name,
                m.method.label(),
                t0,
                rows[shown - 1].t_s
            ),
            &rows[..shown],
            &model[..shown],
            &format!("model, {}", m.method.label()),
        )?;
    }
    let json = serde_json::to_string_pretty(&serde_json::json!({
        "run": run.info.name,
        "axes": spinx::model::coeffs::WIND,
        "effects": effects,
        "ranking": ranked,
    }))?;
    spinx::output::write_atomic(&out.join("match.json"), |w| w.write_all(json.as_bytes()))?;
    println!(
        "best: {}; wrote {}",
        ranked[0].method.label(),
        out.display()
    );
    Ok(())
}

pub fn discover_run(a: DiscoverArgs) -> Result<()> {
    let reduce = a.measured.options();
    let mut dirs = vec![a.measured.run_dir.clone()];
    dirs.extend(a.more.iter().cloned());
    let outs = spinx::identify::discover::report_dirs(&dirs, a.out.as_deref())?;
    let mut runs = Vec::new();
    for dir in &dirs {
        let arg = MeasuredRunArg {
            run_dir: dir.clone(),
            cutoff_hz: a.measured.cutoff_hz,
        };
        runs.push(arg.load_reduced()?);
    }
    let db = a.db.load(None)?;
    let method = match a.method {
        Some(m) => m,
        None => {
            let pairs: Vec<_> = runs.iter().map(|(r, rows)| (r, &rows[..])).collect();
            let methods = Method::THESIS;
            let (best, mean_rms) = spinx::identify::matching::best_method(&db, &pairs, &methods)?;
            println!(
                "baseline: {} (best of {} by coefficient matching, mean RMS {mean_rms:.4})",
                best.label(),
                methods.len(),
            );
            best
        }
    };
    let crit = spinx::identify::discover::Criterion::default();
    let pairs: Vec<(
        &spinx::identify::measure::Run,
        &[spinx::identify::measure::Reduced],
    )> = runs.iter().map(|(r, rows)| (r, &rows[..])).collect();
    let found = spinx::identify::discover::discover_runs(&db, &pairs, method, &reduce, &crit)?;
    let d = &found[0];
    if runs.len() > 1 {
        println!("{} runs, fitted together", runs.len());
    }
    println!(
        "missing effect: {}{}",
        d.effect,
        if d.parameters.is_empty() {
            String::new()
        } else {
            format!(
                " ({})",
                spinx::identify::discover::format_parameters(&d.parameters)
            )
        }
    );
    for c in d.ranking.iter().take(4) {
        println!(
            "  {:<24} F {:>9.1} (critical {:>5.1})  removes {:>5.1}%{}",
            c.effect,
            c.score,
            c.threshold,
            100.0 * c.reduction,
            c.rejected
                .as_ref()
                .map_or(String::new(), |r| format!("  rejected: {r}"))
        );
    }
    for ((((run, rows), d), dir), out) in runs.iter().zip(&found).zip(&dirs).zip(&outs) {
        let report =
            spinx::identify::discover::write_report(out, &db, run, rows, d, &reduce, &crit)?;
        if runs.len() > 1 {
            println!("{} ({}):", dir.display(), run.info.name);
        }
        if let Some(rms) = d.pitot_error_rms_fps() {
            println!(
                "pitot record: error estimated at {} updates, RMS {rms:.2} ft/s",
                d.pitot_error_fps.len()
            );
        }
        if d.effect != spinx::identify::discover::Found::None {
            // The gap, as `match` sees it, without and with the overlay written.
            let fmt = |v: &[f64; 6]| {
                spinx::model::coeffs::WIND
                    .iter()
                    .zip(v)
                    .map(|(k, x)| format!("{k} {x:.4}"))
                    .collect::<Vec<_>>()
                    .join("  ")
            };
            println!("match RMS before: {}", fmt(&report.match_before));
            println!("match RMS after:  {}", fmt(&report.match_after));
        }
        let spin = |c: &spinx::sim::spin::SpinCharacteristics| {
            format!(
                "{} (alpha {}, Omega b/2V {}, V {} ft/s)",
                c.mode.name(),
                fmt_opt(c.mean_alpha_deg, 1),
                fmt_opt(c.mean_spin_rate_hat, 3),
                fmt_opt(c.mean_v_fps, 1)
            )
        };
        println!("spin measured:        {}", spin(&report.spin_measured));
        println!("spin, model:          {}", spin(&report.spin_before));
        if d.effect != spinx::identify::discover::Found::None {
            println!("spin, model + effect: {}", spin(&report.spin_after));
        }
        println!("wrote {}", out.display());
    }
    Ok(())
}

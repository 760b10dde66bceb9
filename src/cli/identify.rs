//! `synth`, `reduce`, `match` and `discover`: the model against measured free-spin runs.

use std::path::PathBuf;

use anyhow::Result;
use clap::Args;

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
    #[arg(value_parser = crate::cli::finite, long, default_value_t = spinx::identify::measure::SynthOptions::typical().position_noise_ft)]
    position_noise_ft: f64,
    /// Photogrammetry angle noise (1 sigma), deg.
    #[arg(value_parser = crate::cli::finite, long, default_value_t = spinx::identify::measure::SynthOptions::typical().angle_noise_deg)]
    angle_noise_deg: f64,
    /// Pitot noise (1 sigma) on the tunnel-speed record, ft/s.
    #[arg(value_parser = crate::cli::finite, long, default_value_t = spinx::identify::measure::SynthOptions::typical().pitot_noise_fps)]
    pitot_noise_fps: f64,
    /// Seconds between pitot updates (the record is held in between).
    #[arg(value_parser = crate::cli::finite, long, default_value_t = spinx::identify::measure::SynthOptions::typical().pitot_period_s)]
    pitot_period_s: f64,
    /// Time constant with which the tunnel speed follows the operator's setting, s.
    #[arg(value_parser = crate::cli::finite, long, default_value_t = spinx::identify::measure::SynthOptions::default().tunnel_lag_s)]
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
    #[arg(value_parser = crate::cli::finite, long, default_value_t = spinx::identify::measure::ReduceOptions::default().cutoff_hz)]
    cutoff_hz: f64,
    /// Only the samples from this time on, s (e.g. after release).
    #[arg(value_parser = crate::cli::finite, long, value_name = "S", allow_negative_numbers = true)]
    start_s: Option<f64>,
    /// Only the samples up to this time, s.
    #[arg(value_parser = crate::cli::finite, long, value_name = "S", allow_negative_numbers = true)]
    end_s: Option<f64>,
    /// Interpolate a record whose time stamps depart from the nominal grid (beyond the larger
    /// of half their last digit and 0.05 of a step) onto it, with a note of the largest
    /// departure, instead of refusing it.
    #[arg(long)]
    resample: bool,
    /// Fill gaps of at most N missing samples by interpolation instead of refusing them.
    #[arg(long, value_name = "N", default_value_t = 0)]
    fill_gaps: usize,
}

impl MeasuredRunArg {
    /// The reduction's settings (thesis Appendix A) with this cutoff.
    fn options(&self) -> spinx::identify::measure::ReduceOptions {
        spinx::identify::measure::ReduceOptions {
            cutoff_hz: self.cutoff_hz,
            start_s: self.start_s,
            end_s: self.end_s,
            time: spinx::identify::measure::TimeOptions {
                resample: self.resample,
                fill_gaps: self.fill_gaps,
            },
            ..Default::default()
        }
    }
}

#[derive(Args)]
pub struct ReduceArgs {
    #[command(flatten)]
    measured: MeasuredRunArg,
    /// Output file (default RUN_DIR/reduced.csv, or reduced.mat under --format mat); a
    /// `.mat` name writes a MATLAB file.
    #[arg(long)]
    out: Option<PathBuf>,
    /// `csv` or `mat` (default: by the --out extension, else csv).
    #[arg(long, value_enum)]
    format: Option<spinx::output::mat::Format>,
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
    #[arg(value_parser = crate::cli::finite, long, default_value_t = 10.0)]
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
    /// Output directory (default RUN_DIR/discover; with several runs, a campaign:
    /// `campaign` beside the first run directory).
    #[arg(long)]
    out: Option<PathBuf>,
    /// With several runs: fit EFFECT with its own value on each record (default: only the
    /// tether, attached anew on each launch). Repeatable.
    #[arg(long, value_name = "EFFECT")]
    per_record: Vec<spinx::identify::discover::Effect>,
    /// With several runs: fit EFFECT with one value for every record (default: every effect
    /// but the tether). Repeatable.
    #[arg(long, value_name = "EFFECT")]
    shared: Vec<spinx::identify::discover::Effect>,
    /// With several runs: the most effects named together (default 4).
    #[arg(long, value_name = "N", value_parser = clap::value_parser!(u16).range(1..=8))]
    max_effects: Option<u16>,
    /// With several runs: rank candidate next records (direction, rudder, ailerons, elevator)
    /// by how well they would tell apart what the campaign cannot, and list the best N.
    #[arg(long, value_name = "N", default_value_t = 0)]
    suggest: usize,
}

pub fn synth(a: SynthArgs) -> Result<()> {
    use spinx::identify::measure::SynthOptions;
    // The tunnel and the pitot's update period hold with or without noise.
    let tunnel = SynthOptions {
        tunnel_lag_s: a.tunnel_lag_s,
        tunnel_max_accel_fps2: a.tunnel_max_accel_fps2,
        pitot_period_s: a.pitot_period_s,
        seed: a.seed,
        ..Default::default()
    };
    let opts = if a.noise_free {
        tunnel
    } else {
        SynthOptions {
            position_noise_ft: a.position_noise_ft,
            angle_noise_deg: a.angle_noise_deg,
            pitot_noise_fps: a.pitot_noise_fps,
            ..tunnel
        }
    };
    let (info, samples) =
        spinx::explore::runs::synth_scenario(&a.scenario, &a.out_dir, a.db.db.as_deref(), &opts)?;
    println!(
        "wrote {} ({samples} samples at {} Hz) and {}",
        a.out_dir.join("measured.csv").display(),
        info.sample_rate_hz,
        a.out_dir.join("run.toml").display()
    );
    Ok(())
}

pub fn reduce(a: ReduceArgs) -> Result<()> {
    let (run, rows) =
        spinx::identify::measure::load_reduced(&a.measured.run_dir, &a.measured.options())?;
    for n in &run.notes {
        super::info(&format!("note: {n}"));
    }
    let out = a.out.unwrap_or_else(|| {
        let ext = a.format.unwrap_or_default().extension();
        a.measured.run_dir.join(format!("reduced.{ext}"))
    });
    let format = spinx::output::mat::Format::of(&out, a.format);
    spinx::identify::measure::write_reduced(&out, &rows, format)?;
    println!("wrote {} ({} samples)", out.display(), rows.len());
    Ok(())
}

pub fn match_run(a: MatchArgs) -> Result<()> {
    use spinx::identify::matching::{MatchRequest, match_run};
    let found = match_run(&MatchRequest {
        run_dir: a.measured.run_dir.clone(),
        reduce: a.measured.options(),
        db: a.db.db.clone(),
        methods: a.method.into_iter().collect(),
        out: a.out.clone(),
        plot_window_s: a.plot_window_s,
        effects_file: a.effects.clone(),
    })?;
    for n in &found.notes {
        super::info(&format!("note: {n}"));
    }
    println!(
        "{:<8} {}  {:>9}",
        "method",
        spinx::model::coeffs::WIND
            .map(|x| format!("{x:>9}"))
            .join(""),
        "mean"
    );
    for m in &found.ranked {
        println!(
            "{:<8} {}  {:>9.4}",
            m.method.label(),
            m.rms.map(|x| format!("{x:>9.4}")).join(""),
            m.mean_rms
        );
    }
    println!(
        "best: {}; wrote {}",
        found.ranked[0].method.label(),
        found.out.display()
    );
    Ok(())
}

pub fn discover_run(a: DiscoverArgs) -> Result<()> {
    use spinx::identify::discover::{DiscoverRequest, Found, discover_dirs, format_parameters};
    let mut run_dirs = vec![a.measured.run_dir.clone()];
    run_dirs.extend(a.more.iter().cloned());
    if run_dirs.len() > 1 {
        return discover_campaign(a, run_dirs);
    }
    if !a.per_record.is_empty() || !a.shared.is_empty() || a.suggest > 0 || a.max_effects.is_some()
    {
        anyhow::bail!(
            "--per-record, --shared, --max-effects and --suggest work on a campaign: give two or \
             more run directories"
        );
    }
    let found = discover_dirs(&DiscoverRequest {
        run_dirs,
        reduce: a.measured.options(),
        db: a.db.db.clone(),
        method: a.method,
        out: a.out.clone(),
        criterion: spinx::identify::discover::Criterion::default(),
    })?;
    for n in found.runs.iter().flat_map(|r| &r.notes) {
        super::info(&format!("note: {n}"));
    }
    if let Some((best, mean_rms)) = found.baseline {
        println!(
            "baseline: {} (of the {} methods coefficient matching ranks first, the one that \
             matches best with the effect it finds: mean RMS {mean_rms:.4} with its overlay)",
            best.label(),
            spinx::identify::discover::BASELINES_TRIED,
        );
    }
    let several = found.runs.len() > 1;
    let d = &found.runs[0].discovery;
    if several {
        println!("{} runs, fitted together", found.runs.len());
    }
    println!(
        "missing effect: {}{}",
        d.effect,
        if d.parameters.is_empty() {
            String::new()
        } else {
            format!(" ({})", format_parameters(&d.parameters))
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
    for r in &found.runs {
        let (d, report) = (&r.discovery, &r.report);
        if several {
            println!("{} ({}):", r.run_dir.display(), r.name);
        }
        if let Some(rms) = d.pitot_error_rms_fps() {
            println!(
                "pitot record: error estimated at {} updates, RMS {rms:.2} ft/s",
                d.pitot_error_fps.len()
            );
        }
        if d.effect != Found::None {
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
        if d.effect != Found::None {
            println!("spin, model + effect: {}", spin(&report.spin_after));
        }
        println!("wrote {}", r.out.display());
    }
    Ok(())
}

/// `spinx discover` on several records: the campaign.
fn discover_campaign(a: DiscoverArgs, run_dirs: Vec<PathBuf>) -> Result<()> {
    use spinx::identify::discover::{CampaignOptions, Criterion, DiscoverRequest, Scope};
    let mut scopes = Vec::new();
    for e in &a.per_record {
        if a.shared.contains(e) {
            anyhow::bail!("--per-record {e} and --shared {e}: give each effect one scope");
        }
        scopes.push((*e, Scope::PerRecord));
    }
    scopes.extend(a.shared.iter().map(|e| (*e, Scope::Shared)));
    let opts = CampaignOptions {
        max_effects: a
            .max_effects
            .map_or(CampaignOptions::default().max_effects, usize::from),
        scopes,
        suggest: a.suggest,
        ..CampaignOptions::default()
    };
    let found = spinx::identify::discover::discover_campaign_dirs(
        &DiscoverRequest {
            run_dirs,
            reduce: a.measured.options(),
            db: a.db.db.clone(),
            method: a.method,
            out: a.out.clone(),
            criterion: Criterion::default(),
        },
        &opts,
    )?;
    for n in &found.notes {
        super::info(&format!("note: {n}"));
    }
    let c = &found.campaign;
    if let Some((best, mean_rms)) = found.baseline {
        println!(
            "baseline: {} (of the {} methods coefficient matching ranks first, the one that \
             matches best with the effects it finds: mean RMS {mean_rms:.4} with its overlays)",
            best.label(),
            spinx::identify::discover::BASELINES_TRIED,
        );
    }
    println!(
        "{} records, one fit: {} ({})",
        c.records.len(),
        if c.effects.is_empty() {
            "no effect".to_owned()
        } else {
            c.effect_names().join(" + ")
        },
        c.verdict.name()
    );
    for e in &c.effects {
        println!(
            "  {:<24} {:<10} F {:>9.1} (critical {:>5.1}) beside the others, {:>5.1}% of the residual",
            e.effect,
            e.scope.name(),
            e.f,
            e.threshold,
            100.0 * e.share
        );
        for x in c.estimates.iter().filter(|x| x.effect == e.effect) {
            println!(
                "    {:<14} {:<14} {:>10.4} +/- {:.4}",
                x.record.as_deref().unwrap_or("(shared)"),
                x.parameter,
                x.value,
                x.se
            );
        }
    }
    for amb in &c.ambiguous {
        println!(
            "  {} or {}: not told apart; a record that would: {}",
            amb.named, amb.with, amb.separating_run
        );
    }
    for x in &found.suggestions {
        println!(
            "  next record to tell {} from {}: a {} spin, rudder {:.0}, ailerons {:.0}/{:.0}, \
             elevator {:.0}: separation {:.2} (the records so far: {:.2})",
            x.named,
            x.with,
            x.direction,
            x.controls.rudder,
            x.controls.aileron_left,
            x.controls.aileron_right,
            x.controls.elevator,
            x.separation,
            x.separation_now
        );
    }
    if a.suggest > 0 && c.ambiguous.is_empty() {
        println!("  no next record suggested: the records tell every named effect apart");
    }
    println!(
        "wrote {} (campaign.md, report.json, effects.toml)",
        found.out.display()
    );
    Ok(())
}

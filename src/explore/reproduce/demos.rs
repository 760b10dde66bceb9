//! The discovery demos of `spinx reproduce`: a measured run synthesized with an effect hidden
//! in it, reduced, its baseline chosen by matching, and what discovery makes of it.

use std::path::{Path, PathBuf};

use super::Reduced;
use crate::error::{Error, Result};
use crate::explore::scenario::Scenario;
use crate::model::database::Database;

/// The discovery demos: (product, measured-run scenario).
pub(super) const DISCOVERIES: [(&str, &str); 2] = [
    ("discover-b32r2-aileron", "measured-b32r2-aileron"),
    ("discover-b29r11-tether", "measured-b29r11-tether"),
];

/// One discovery demo: synthesize the scenario's run (typical measurement noise), reduce it,
/// pick the baseline by matching, discover, and write the report into `dir`.
pub(super) fn discovery_demo(
    scenario: &Path,
    dir: &Path,
    db: &Database,
    reduced: Option<Reduced>,
) -> Result<(String, Vec<PathBuf>)> {
    use crate::identify::measure::{
        ReduceOptions, Run, SynthOptions, reduce, synthesize, write_run,
    };
    let sc = Scenario::load(scenario)?;
    let mut spec = sc.runs[0].clone();
    if let Some(r) = reduced {
        // Discovery needs some seconds after the launch transient.
        spec.duration_s = r.duration_s.max(8.0);
        spec.window_s = spec.duration_s / 2.0;
    }
    let (info, m, _) = synthesize(db, &spec, &SynthOptions::typical())?;
    let work = dir.with_file_name(format!(
        ".{}.work",
        dir.file_name()
            .map_or("discover".into(), |n| n.to_string_lossy())
    ));
    let _ = std::fs::remove_dir_all(&work);
    let result = (|| -> Result<(crate::model::blending::Method, crate::identify::discover::Discovery, Vec<PathBuf>)> {
        write_run(&work, &info, &m)?;
        let run = Run::load(&work)?;
        let opts = ReduceOptions::default();
        let rows = reduce(&run, &opts)?;
        let crit = crate::identify::discover::Criterion::default();
        let (method, _, mut found) = crate::identify::discover::discover_with_baseline(
            db,
            &[(&run, &rows[..])],
            &opts,
            &crit,
        )?;
        let d = found.remove(0);
        let mut written =
            crate::identify::discover::write_report(dir, db, &run, &rows, &d, &opts, &crit)?.files;
        let p = dir.join("run.toml");
        std::fs::copy(work.join("run.toml"), &p).map_err(|e| Error::io(&p, e))?;
        written.push(p);
        Ok((method, d, written))
    })();
    // The work directory goes whether or not the demo succeeded.
    let _ = std::fs::remove_dir_all(&work);
    let (method, d, written) = result?;
    Ok((
        format!(
            "baseline {} (chosen with the discovery); missing effect: {}{}",
            method.label(),
            d.effect,
            if d.parameters.is_empty() {
                String::new()
            } else {
                format!(
                    " ({})",
                    crate::identify::discover::format_parameters(&d.parameters)
                )
            }
        ),
        written,
    ))
}

/// The campaign demo's product directory.
pub(super) const CAMPAIGN_DEMO: &str = "discover-campaign-demo";

/// The campaign demo's launches, in the thesis' style: rudder-only runs of b29r11's model
/// (`scenarios/b29r11.toml`), both directions, each launched its own way and with its own
/// tether: (name, rudder deg, launch alpha deg, launch speed ft/s, tether rearward pull lb).
/// Every record also hides the unmeasured Ixz, [`CAMPAIGN_DEMO_IXZ`] (run.toml says 0).
const CAMPAIGN_DEMO_RECORDS: [(&str, f64, f64, f64, f64); 5] = [
    ("launch-1", 30.0, 50.0, 60.0, 0.23),
    ("launch-2", -30.0, 46.0, 55.0, 0.35),
    ("launch-3", 25.0, 54.0, 65.0, 0.30),
    ("launch-4", -25.0, 48.0, 60.0, 0.42),
    ("launch-5", 30.0, 52.0, 58.0, 0.27),
];

/// The campaign demo's hidden Ixz, slug ft^2.
const CAMPAIGN_DEMO_IXZ: f64 = 0.002;

/// The campaign demo: five synthetic records ([`CAMPAIGN_DEMO_RECORDS`], 20 s each, or the
/// reduced duration), each with typical measurement noise (its own seed), discovered together
/// as `spinx discover DIR...` does; `campaign.md`, `report.json`, `effects.toml` and each
/// record's `run.toml` (under `records/`) go into `dir`.
pub(super) fn campaign_demo(
    scenarios: &Path,
    dir: &Path,
    db: &Database,
    reduced: Option<Reduced>,
) -> Result<(String, Vec<PathBuf>)> {
    use crate::identify::measure::{
        ReduceOptions, Run, SynthOptions, reduce, synthesize, write_run,
    };
    use crate::model::effects::{Effects, Tether};
    use crate::sim::initial::InitialCondition;
    let sc = Scenario::load(&scenarios.join("b29r11.toml"))?;
    let work = dir.with_file_name(format!(".{CAMPAIGN_DEMO}.work"));
    let _ = std::fs::remove_dir_all(&work);
    let result = (|| -> Result<(String, Vec<PathBuf>)> {
        let mut made = Vec::new();
        for (i, &(name, rudder, alpha_deg, v_fps, pull)) in CAMPAIGN_DEMO_RECORDS.iter().enumerate()
        {
            let mut spec = sc.runs[0].clone();
            spec.name = name.into();
            spec.duration_s = reduced.map_or(20.0, |r| r.duration_s.max(8.0));
            spec.window_s = spec.duration_s / 2.0;
            spec.controls.rudder = rudder;
            spec.initial = InitialCondition::Launch {
                alpha_deg,
                beta_deg: 0.0,
                v_fps,
                spin_rate_deg_s: -250.0 * rudder.signum(),
                heading_deg: 0.0,
            };
            spec.effects = Effects {
                ixz: Some(CAMPAIGN_DEMO_IXZ),
                tether: Some(Tether {
                    rearward_lb: pull,
                    down_lb: 0.0,
                    arm_ft: Tether::DEFAULT_ARM_FT,
                }),
                ..Effects::default()
            };
            let noise = SynthOptions {
                seed: 1 + i as u64,
                ..SynthOptions::typical()
            };
            let (info, m, _) = synthesize(db, &spec, &noise)?;
            let rec = work.join(name);
            write_run(&rec, &info, &m)?;
            let run = Run::load(&rec)?;
            let rows = reduce(&run, &ReduceOptions::default())?;
            made.push((run, rows));
        }
        let pairs: Vec<_> = made.iter().map(|(r, rows)| (r, &rows[..])).collect();
        let names: Vec<String> = CAMPAIGN_DEMO_RECORDS
            .iter()
            .map(|r| r.0.to_owned())
            .collect();
        let (method, score, c) = crate::identify::discover::campaign_with_baseline(
            db,
            &pairs,
            &names,
            &ReduceOptions::default(),
            &crate::identify::discover::Criterion::default(),
            &crate::identify::discover::CampaignOptions::default(),
        )?;
        let record_dirs: Vec<PathBuf> = names
            .iter()
            .map(|n| PathBuf::from("records").join(n))
            .collect();
        crate::identify::discover::write_campaign(
            dir,
            &c,
            Some((method, score)),
            &record_dirs,
            &[],
        )?;
        let mut written: Vec<PathBuf> =
            ["campaign.md", "report.json", "effects.toml", "campaign.png"]
                .iter()
                .map(|f| dir.join(f))
                .collect();
        for n in &names {
            let to = dir.join("records").join(n);
            std::fs::create_dir_all(&to).map_err(|e| Error::io(&to, e))?;
            let p = to.join("run.toml");
            std::fs::copy(work.join(n).join("run.toml"), &p).map_err(|e| Error::io(&p, e))?;
            written.push(p);
        }
        let line = format!(
            "baseline {}; {} ({}), hidden: Ixz {CAMPAIGN_DEMO_IXZ} and a tether per launch",
            method.label(),
            c.effect_names().join(" + "),
            c.verdict.name()
        );
        Ok((line, written))
    })();
    let _ = std::fs::remove_dir_all(&work);
    result
}

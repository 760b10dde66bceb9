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

//! `results/spin-pictures/`: the standard pictures of two thesis runs (`spinx run --plot`), an
//! oscillatory spin (b29r11, left) and a steep one (b32r2, right): time histories and 3-views.

use std::path::{Path, PathBuf};

use super::Reduced;
use crate::error::{Error, Result};
use crate::explore::scenario::Scenario;
use crate::model::database::Database;
use crate::plot::{HistoryColumns, plot_run};
use crate::sim::ensemble::simulate_ensemble;

/// The runs drawn, by scenario file stem.
pub const PICTURED: [&str; 2] = ["b29r11", "b32r2"];

/// Simulates each pictured run with its history and draws it into `out/spin-pictures`.
pub fn spin_pictures(
    scenarios: &Path,
    out: &Path,
    db: &Database,
    reduced: Option<Reduced>,
) -> Result<Vec<PathBuf>> {
    let dir = out.join("spin-pictures");
    let mut written = Vec::new();
    for name in PICTURED {
        let sc = Scenario::load(&scenarios.join(format!("{name}.toml")))?;
        let mut spec = sc
            .runs
            .first()
            .cloned()
            .ok_or_else(|| Error::Invalid(format!("{name}.toml: no run")))?;
        if let Some(r) = reduced {
            spec.duration_s = r.duration_s;
            spec.window_s = r.duration_s / 2.0;
        }
        crate::steady::start::resolve_start(db, &mut spec).map_err(Error::Invalid)?;
        let result = simulate_ensemble(db, std::slice::from_ref(&spec), 1)?
            .pop()
            .ok_or_else(|| Error::Invalid(format!("{name}: not simulated")))?;
        written.extend(plot_run(
            &dir,
            &spec.name,
            &HistoryColumns::of_run(&spec, &result),
        )?);
    }
    Ok(written)
}

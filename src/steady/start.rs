//! `[initial] type = "equilibrium"`: a run started on a steady spin of its own configuration,
//! solved for when the run is planned.

use crate::model::database::Database;
use crate::sim::initial::{InitialCondition, SpinSense};
use crate::sim::run::RunSpec;
use crate::steady::equilibrium::omega;
use crate::steady::plant::Plant;
use crate::steady::search::{StartGrid, find_all};

/// Replaces an `equilibrium` start of `spec` by the steady spin it names (a `steady` start);
/// any other start is left alone. The steady spin is the one nearest the given alpha (in the
/// given direction), perturbed as the start says. The message of a failure names the run.
pub fn resolve_start(db: &Database, spec: &mut RunSpec) -> Result<(), String> {
    let InitialCondition::Equilibrium {
        alpha_deg,
        direction,
        d_alpha_deg,
        d_spin_rate_pct,
        heading_deg,
    } = spec.initial
    else {
        return Ok(());
    };
    let model = spec
        .aero_model(db)
        .map_err(|e| format!("{}: {e}", spec.name))?;
    let plant = Plant::new(model, spec);
    let grid = StartGrid::default();
    let search = find_all(&plant, &grid);
    let wanted = |w: f64| match direction {
        Some(SpinSense::Right) => w >= 0.0,
        Some(SpinSense::Left) => w < 0.0,
        None => true,
    };
    let best = search
        .found
        .iter()
        .filter(|f| wanted(f.z[3]))
        .min_by(|a, b| {
            (a.spin.alpha_deg - alpha_deg)
                .abs()
                .total_cmp(&(b.spin.alpha_deg - alpha_deg).abs())
        })
        .ok_or_else(|| {
            format!(
                "{}: [initial] type = \"equilibrium\": no steady spin{} found ({})",
                spec.name,
                match direction {
                    Some(SpinSense::Right) => " to the right",
                    Some(SpinSense::Left) => " to the left",
                    None => "",
                },
                grid.describe()
            )
        })?;
    let z = best.z;
    spec.initial = InitialCondition::Steady {
        alpha_deg: z[0].to_degrees() + d_alpha_deg,
        beta_deg: z[1].to_degrees(),
        v_fps: z[2],
        spin_rate_deg_s: omega(&z, spec.airframe.geometry.b_ft).to_degrees()
            * (1.0 + d_spin_rate_pct / 100.0),
        tilt: [z[4], z[5]],
        heading_deg,
    };
    Ok(())
}

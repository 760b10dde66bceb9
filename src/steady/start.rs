//! `[initial] type = "equilibrium"`: a run started on a steady spin of its own configuration,
//! and `type = "periodic"`: on a periodic orbit of it, at a phase; each solved for when the run
//! is planned.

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
    if let InitialCondition::Periodic(p) = spec.initial {
        return resolve_periodic(db, spec, &p);
    }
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

/// Replaces a `periodic` start by the point of its orbit at its phase (an `on_orbit` start).
/// The orbit is the one the run from the start's launch reaches, solved as `spinx periodic`
/// does (16 substeps of the run's step), or, where that attractor is a torus or chaos, the
/// period-1 orbit it circles. The phase is reached by integrating the orbit from its section
/// crossing at the orbit's own step. The run then integrates at its own step, so it follows
/// the orbit of that step: the two differ by what the orbit's `trivial_multiplier_error`
/// says about the step.
fn resolve_periodic(
    db: &Database,
    spec: &mut RunSpec,
    p: &crate::sim::initial::PeriodicStart,
) -> Result<(), String> {
    use crate::steady::attractor::{AttractorRules, analyse_run_from};
    let model = spec
        .aero_model(db)
        .map_err(|e| format!("{}: {e}", spec.name))?;
    let plant = Plant::new(model, spec);
    let s0 = p
        .launch()
        .state()
        .ok_or_else(|| format!("{}: the periodic start's launch has no state", spec.name))?;
    let a = analyse_run_from(
        &plant,
        spec,
        s0,
        spec.duration_s,
        &AttractorRules::default(),
    );
    let orbit = a.orbit.or(a.period_1).ok_or_else(|| {
        format!(
            "{}: [initial] type = \"periodic\": the run from its launch (alpha {} deg, V {} \
             ft/s, {} deg/s) over its {} s reaches no periodic orbit ({}{})",
            spec.name,
            p.alpha_deg,
            p.v_fps,
            p.spin_rate_deg_s,
            spec.duration_s,
            a.attractor.name(),
            a.evidence
                .note
                .as_ref()
                .map_or(String::new(), |n| format!(": {n}"))
        )
    })?;
    let steps = (p.phase * orbit.period_s / orbit.step_s).round() as usize;
    let loads = plant.loads();
    let mut s = orbit.start;
    for _ in 0..steps {
        s = crate::sim::dynamics::rk4_step(&plant.body, &loads, &s, orbit.step_s);
    }
    spec.initial = InitialCondition::OnOrbit {
        vel: s.vel,
        omega: s.omega,
        down: crate::steady::reduced::down_axis_of(&s),
        heading_deg: p.heading_deg,
    };
    Ok(())
}

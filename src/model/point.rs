//! The model at one state, as a person asks for it (`spinx coeffs`, and the checks every
//! command makes of the controls against the tables' range).

use crate::error::{Error, Result};
use crate::model::aero::{AeroModel, AeroOptions, AeroOutput, AeroState};
use crate::model::airframe::Airframe;
use crate::model::controls::{Controls, check_controls};
use crate::model::database::Database;

/// A state as a person gives it: angles in degrees, body rates in deg/s, airspeed in ft/s.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StateDeg {
    /// Angle of attack, deg.
    pub alpha_deg: f64,
    /// Sideslip, deg.
    pub beta_deg: f64,
    /// Body roll, pitch and yaw rates, deg/s.
    pub p_deg_s: f64,
    pub q_deg_s: f64,
    pub r_deg_s: f64,
    /// Airspeed, ft/s (positive).
    pub v_fps: f64,
}

impl StateDeg {
    /// Checks the state is usable: every value finite, the airspeed positive (the messages
    /// name the `spinx coeffs` flags).
    pub fn check(&self) -> Result<()> {
        let s = self;
        for (name, v) in [
            ("alpha", s.alpha_deg),
            ("beta", s.beta_deg),
            ("p", s.p_deg_s),
            ("q", s.q_deg_s),
            ("r", s.r_deg_s),
            ("v", s.v_fps),
        ] {
            if !v.is_finite() {
                return Err(Error::Invalid(format!("--{name}: must be finite, got {v}")));
            }
        }
        if s.v_fps <= 0.0 {
            return Err(Error::Invalid(format!(
                "--v: airspeed must be positive, got {}",
                s.v_fps
            )));
        }
        Ok(())
    }
}

/// `spinx coeffs`: the model at one state, the static and control terms summed directly (the
/// reference the folded table is tested against). Refuses a non-finite state, a speed that is
/// not positive and a non-finite answer; controls outside the tables are refused under
/// `strict`, else returned as warnings.
pub fn coefficients_at(
    db: &Database,
    options: AeroOptions,
    controls: Controls,
    airframe: &Airframe,
    state: &StateDeg,
    strict: bool,
) -> Result<(AeroOutput, Vec<String>)> {
    let (mut out, warnings) = coefficients_many(
        db,
        options,
        controls,
        airframe,
        std::slice::from_ref(state),
        strict,
    )?;
    let one = out
        .pop()
        .ok_or_else(|| Error::Invalid("no state to evaluate".into()))?;
    Ok((one, warnings))
}

/// [`coefficients_at`] at many states with one configuration, the model built once (the
/// Python package's array form). With several states, a refusal names the state's index, and
/// the states outside the tables are counted in one warning.
pub fn coefficients_many(
    db: &Database,
    options: AeroOptions,
    controls: Controls,
    airframe: &Airframe,
    states: &[StateDeg],
    strict: bool,
) -> Result<(Vec<AeroOutput>, Vec<String>)> {
    let several = states.len() > 1;
    let at = |i: usize, e: Error| -> Error {
        if several {
            Error::Invalid(format!("state {i}: {e}"))
        } else {
            e
        }
    };
    for (i, s) in states.iter().enumerate() {
        s.check().map_err(|e| at(i, e))?;
    }
    let mut warnings = check_controls(db, &controls, strict, "controls")?;
    let mut outside: Vec<(usize, Vec<String>)> = Vec::new();
    for (i, s) in states.iter().enumerate() {
        let angles = angles_outside_tables(db, s.alpha_deg, s.beta_deg);
        if strict && !angles.is_empty() {
            return Err(at(
                i,
                Error::Invalid(format!("{} (refused under --strict)", angles.join("; "))),
            ));
        }
        if !angles.is_empty() {
            outside.push((i, angles));
        }
    }
    match &outside[..] {
        [] => {}
        [(_, angles)] if !several => warnings.extend(
            angles
                .iter()
                .map(|m| format!("{m}; the tables are extrapolated")),
        ),
        [(i, angles), ..] => warnings.push(format!(
            "{} of {} states lie outside the tables (the first, state {i}: {}); the tables are \
             extrapolated",
            outside.len(),
            states.len(),
            angles.join("; ")
        )),
    }
    let model = AeroModel::new_direct(db, options, controls, airframe)?;
    let mut out = Vec::with_capacity(states.len());
    for (i, s) in states.iter().enumerate() {
        let o = model.eval(&AeroState::from_degrees(
            s.alpha_deg,
            s.beta_deg,
            s.p_deg_s,
            s.q_deg_s,
            s.r_deg_s,
            s.v_fps,
        ));
        if o.coeffs.iter().any(|v| !v.is_finite()) {
            return Err(at(
                i,
                Error::Invalid("the model gave a non-finite coefficient at this state".into()),
            ));
        }
        out.push(o);
    }
    Ok((out, warnings))
}

/// Angles of attack and sideslip outside the static table's breakpoints, as messages.
pub fn angles_outside_tables(db: &Database, alpha_deg: f64, beta_deg: f64) -> Vec<String> {
    let axes = &db.static_.table.axes;
    [("alpha", alpha_deg, &axes[0]), ("beta", beta_deg, &axes[1])]
        .into_iter()
        .filter(|(_, v, a)| *v < a.min() || *v > a.max())
        .map(|(name, v, a)| {
            format!(
                "{name} = {v} deg is outside the table range [{}, {}] deg",
                a.min(),
                a.max()
            )
        })
        .collect()
}

//! The four control deflections, their sign conventions, and their check against the range
//! the control tables cover.

use serde::{Deserialize, Serialize};

use crate::error::{Error, Result};
use crate::model::database::{Database, TermTable};

/// Control deflections, degrees: rudder +TEL (trailing edge left), ailerons and elevator +TED.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Controls {
    pub rudder: f64,
    pub aileron_left: f64,
    pub aileron_right: f64,
    pub elevator: f64,
}

/// Controls outside the tables for the run (or state) named `what`: under `strict` an error,
/// else one warning each (the table is then extrapolated), for the caller to show.
pub fn check_controls(
    db: &Database,
    c: &Controls,
    strict: bool,
    what: &str,
) -> Result<Vec<String>> {
    let msgs = controls_outside_tables(db, c);
    if strict && !msgs.is_empty() {
        return Err(Error::Invalid(format!(
            "{what}: {} (refused under --strict)",
            msgs.join("; ")
        )));
    }
    Ok(msgs
        .into_iter()
        .map(|m| format!("{what}: {m}; the table is extrapolated"))
        .collect())
}

/// Control deflections outside the range the tables cover (mirrors included), as messages.
fn controls_outside_tables(db: &Database, c: &Controls) -> Vec<String> {
    let range = |t: &TermTable| {
        let a = t
            .table
            .axes
            .last()
            .expect("control tables have a deflection axis");
        (a.min(), a.max())
    };
    let (e0, e1) = range(&db.elevator);
    let (a0, a1) = range(&db.aileron_right);
    let (r0, r1) = range(&db.rudder);
    // The rudder mirror covers -r where the table covers r.
    let (r0, r1) = (r0.min(-r1), r1.max(-r0));
    let mut out = Vec::new();
    for (name, v, lo, hi) in [
        ("elevator", c.elevator, e0, e1),
        ("aileron_left", c.aileron_left, a0, a1),
        ("aileron_right", c.aileron_right, a0, a1),
        ("rudder", c.rudder, r0, r1),
    ] {
        if v < lo || v > hi {
            out.push(format!(
                "control `{name}` = {v} deg is outside the table range [{lo}, {hi}] deg"
            ));
        }
    }
    out
}

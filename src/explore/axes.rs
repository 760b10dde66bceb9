//! The inputs a sweep axis may set (`AXIS_KEYS`, each with its unit or meaning), the value an
//! axis takes, and setting one on a run (`apply`). A new axis is a key here and its arm in
//! `apply`.

use serde::{Deserialize, Serialize};

use crate::model::blending::Method;
use crate::sim::initial::InitialCondition;
use crate::sim::run::RunSpec;

/// A value an axis can take.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(untagged)]
pub enum AxisValue {
    Bool(bool),
    Num(f64),
    Text(String),
}

impl std::fmt::Display for AxisValue {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            AxisValue::Bool(b) => write!(f, "{b}"),
            AxisValue::Num(x) => f.write_str(&crate::error::number(*x)),
            AxisValue::Text(s) => f.write_str(s),
        }
    }
}

/// The inputs a sweep axis may set, with what each means.
pub const AXIS_KEYS: &[(&str, &str)] = &[
    ("controls.rudder", "deg, +TEL"),
    ("controls.aileron_left", "deg, +TED"),
    ("controls.aileron_right", "deg, +TED"),
    ("controls.elevator", "deg, +TED"),
    (
        "controls.aileron_with_spin",
        "deg: both ailerons deflected with the spin the rudder commands (stick into the spin)",
    ),
    (
        "controls.schedule.N.after_s",
        "s: when schedule entry N (from 0) takes effect",
    ),
    (
        "controls.schedule.N.after_turns",
        "turns since the start: when the input (entry 0) takes effect",
    ),
    ("controls.schedule.N.rudder", "deg, +TEL: entry N's rudder"),
    (
        "controls.schedule.N.aileron_left",
        "deg, +TED: entry N's left aileron",
    ),
    (
        "controls.schedule.N.aileron_right",
        "deg, +TED: entry N's right aileron",
    ),
    (
        "controls.schedule.N.elevator",
        "deg, +TED: entry N's elevator",
    ),
    (
        "controls.schedule.N.rate_deg_s",
        "deg/s: entry N's actuator rate limit",
    ),
    (
        "controls.schedule.N.recovery",
        "pare | rudder-only | with-spin-aileron: entry N's named input",
    ),
    ("cg.x", "percent MAC"),
    ("cg.y", "percent MAC"),
    ("cg.z", "percent MAC, down"),
    ("airframe.mass_scale", "factor on the preset weight"),
    ("airframe.inertia_scale", "factor on all inertias"),
    ("airframe.ixz", "slug ft^2"),
    ("aero.method", "dir | hykal | kal2d | exrr | foo | rbo"),
    ("aero.new_lookup", "bool"),
    ("aero.symmetric_rotary", "bool"),
    ("aero.clamp", "bool"),
    ("aero.osc_through_zero", "bool"),
    ("initial.type", "launch | entry"),
    ("initial.alpha_deg", "deg"),
    ("initial.beta_deg", "deg (launch)"),
    ("initial.v_fps", "ft/s"),
    (
        "initial.spin_rate_deg_s",
        "deg/s about the vertical, + right (launch)",
    ),
    ("initial.heading_deg", "deg"),
    ("initial.phase", "fraction of the period"),
    (
        "effects.aileron_effectiveness",
        "factor on both ailerons' increments",
    ),
    (
        "effects.rudder_effectiveness",
        "factor on the rudder's increments",
    ),
    (
        "effects.elevator_effectiveness",
        "factor on the elevator's increments",
    ),
    (
        "effects.rate_damping",
        "factor on the forced-oscillation increments",
    ),
    (
        "effects.rotary_scale",
        "factor on the rotary-balance increments",
    ),
    (
        "effects.ixz",
        "slug ft^2: the unmeasured product of inertia",
    ),
    (
        "effects.tether_lb",
        "lb: a rearward tether pull (at the overlay's arm, else 0.42 ft above the CG)",
    ),
    (
        "effects.asymmetry_cy0",
        "static CY offset (constant term of the asymmetry)",
    ),
    (
        "effects.asymmetry_cl0",
        "static Cl offset (constant term of the asymmetry)",
    ),
    (
        "effects.asymmetry_cn0",
        "static Cn offset (constant term of the asymmetry)",
    ),
];

/// Whether `key` names an input an axis may set: one of [`AXIS_KEYS`], a schedule entry's
/// with its number in place of N (`controls.schedule.0.rudder`).
pub fn is_axis_key(key: &str) -> bool {
    if key.contains(".N.") {
        // The list's placeholder, not a key: the entry's number goes there.
        return false;
    }
    let generic = schedule_key(key).map(|(_, field)| format!("controls.schedule.N.{field}"));
    let key = generic.as_deref().unwrap_or(key);
    AXIS_KEYS.iter().any(|(k, _)| *k == key)
}

/// A schedule entry's key split into its entry number and field.
fn schedule_key(key: &str) -> Option<(usize, &str)> {
    let rest = key.strip_prefix("controls.schedule.")?;
    let (n, field) = rest.split_once('.')?;
    Some((n.parse().ok()?, field))
}

fn num(key: &str, v: &AxisValue) -> std::result::Result<f64, String> {
    match v {
        AxisValue::Num(x) if x.is_finite() => Ok(*x),
        _ => Err(format!("`{key}` takes a number, got `{v}`")),
    }
}

fn flag(key: &str, v: &AxisValue) -> std::result::Result<bool, String> {
    match v {
        AxisValue::Bool(b) => Ok(*b),
        _ => Err(format!("`{key}` takes true or false, got `{v}`")),
    }
}

/// The refusal of an `initial.*` axis on a steady-spin start, whose state the solution sets.
fn steady_start(key: &str) -> String {
    format!(
        "`{key}` sets a launch or an entry; an `equilibrium` start takes its state from the steady \
         spin (vary its d_alpha_deg or d_spin_rate_pct in the scenario instead), and an \
         `on_orbit` start from its orbit (vary a periodic start's launch or phase)"
    )
}

/// Sets input `key` of `s` to `v`.
pub fn apply(s: &mut RunSpec, key: &str, v: &AxisValue) -> std::result::Result<(), String> {
    set(s, key, v)?;
    // The value set must leave the run's inputs in range (a CG of 1e30 is finite).
    s.check_inputs().map_err(|(field, msg)| {
        if field == key {
            format!("`{key}` = {msg}")
        } else {
            format!("`{key}` = {v} makes `{field}` {msg}")
        }
    })
}

fn set(s: &mut RunSpec, key: &str, v: &AxisValue) -> std::result::Result<(), String> {
    if let Some((i, field)) = schedule_key(key) {
        let n = s.schedule.entries.len();
        let e = s.schedule.entries.get_mut(i).ok_or_else(|| {
            format!(
                "`{key}`: the run's schedule has {n} entr{} ([[controls.schedule]], numbered from 0)",
                if n == 1 { "y" } else { "ies" }
            )
        })?;
        if field == "recovery" {
            use crate::sim::schedule::NamedInput;
            e.recovery = Some(
                match v {
                    AxisValue::Text(t) => NamedInput::parse(t),
                    _ => None,
                }
                .ok_or_else(|| {
                    format!(
                        "`{key}` takes one of {}, got `{v}`",
                        NamedInput::ALL.map(NamedInput::name).join(", ")
                    )
                })?,
            );
            return Ok(());
        }
        let x = num(key, v)?;
        use crate::sim::schedule::Trigger;
        match field {
            // Either timing replaces a timed trigger; an event stays an event.
            "after_s" | "after_turns" => match e.trigger {
                Trigger::AfterS(_) | Trigger::AfterTurns(_) => {
                    e.trigger = if field == "after_s" {
                        Trigger::AfterS(x)
                    } else {
                        Trigger::AfterTurns(x)
                    }
                }
                other => {
                    return Err(format!(
                        "`{key}`: entry {i} is timed by an event (on = {:?}), not after_s",
                        format!("{other:?}").to_lowercase()
                    ));
                }
            },
            "rudder" => e.rudder = Some(x),
            "aileron_left" => e.aileron_left = Some(x),
            "aileron_right" => e.aileron_right = Some(x),
            "elevator" => e.elevator = Some(x),
            "rate_deg_s" => e.rate_deg_s = Some(x),
            _ => return Err(format!("unknown axis `{key}`")),
        }
        return Ok(());
    }
    let c = &mut s.controls;
    match key {
        "controls.rudder" => c.rudder = num(key, v)?,
        "controls.aileron_left" => c.aileron_left = num(key, v)?,
        "controls.aileron_right" => c.aileron_right = num(key, v)?,
        "controls.elevator" => c.elevator = num(key, v)?,
        "controls.aileron_with_spin" => {
            // Rudder +TEL commands a spin to the left; ailerons with a left spin are left up,
            // right down (stick left), and the mirror for a right spin.
            let a = num(key, v)?;
            if c.rudder == 0.0 {
                return Err("`controls.aileron_with_spin` needs a non-zero rudder to tell the spin direction".into());
            }
            let left_spin = c.rudder > 0.0;
            c.aileron_left = if left_spin { -a } else { a };
            c.aileron_right = if left_spin { a } else { -a };
        }
        "cg.x" => s.airframe.cg.x = num(key, v)?,
        "cg.y" => s.airframe.cg.y = num(key, v)?,
        "cg.z" => s.airframe.cg.z = num(key, v)?,
        "airframe.mass_scale" => {
            let k = num(key, v)?;
            if k <= 0.0 {
                return Err(format!("`{key}` must be positive, got {k}"));
            }
            s.airframe.mass.weight_lb *= k;
        }
        "airframe.inertia_scale" => {
            let k = num(key, v)?;
            if k <= 0.0 {
                return Err(format!("`{key}` must be positive, got {k}"));
            }
            let m = &mut s.airframe.mass;
            m.ixx *= k;
            m.iyy *= k;
            m.izz *= k;
            m.ixz *= k;
        }
        "airframe.ixz" => {
            let x = num(key, v)?;
            let m = crate::model::airframe::MassProperties {
                ixz: x,
                ..s.airframe.mass
            };
            m.check_inertia()
                .map_err(|e| format!("`{key}` = {x}: {e}"))?;
            s.airframe.mass.ixz = x;
        }
        "aero.method" => {
            s.aero.method = match v {
                AxisValue::Text(t) => t.parse::<Method>()?,
                _ => return Err(format!("`{key}` takes a method name, got `{v}`")),
            }
        }
        "aero.new_lookup" => s.aero.new_lookup = flag(key, v)?,
        "aero.symmetric_rotary" => s.aero.symmetric_rotary = flag(key, v)?,
        "aero.clamp" => s.aero.clamp = flag(key, v)?,
        "aero.osc_through_zero" => s.aero.osc_through_zero = flag(key, v)?,
        "initial.type" => {
            let (alpha, v0, heading) = {
                let (a, v, h) = s.initial.common_mut().ok_or_else(|| steady_start(key))?;
                (*a, *v, *h)
            };
            s.initial = match v {
                AxisValue::Text(t) if t == "entry" => InitialCondition::Entry {
                    alpha_deg: alpha,
                    v_fps: v0,
                    heading_deg: heading,
                },
                AxisValue::Text(t) if t == "launch" => match s.initial {
                    l @ InitialCondition::Launch { .. } => l,
                    // A periodic start's launch, run from itself.
                    InitialCondition::Periodic(p) => p.launch(),
                    _ => {
                        return Err(
                            "`initial.type = launch` needs a launch base (for its spin rate)"
                                .into(),
                        );
                    }
                },
                _ => return Err(format!("`{key}` takes \"launch\" or \"entry\", got `{v}`")),
            };
        }
        "initial.alpha_deg" | "initial.v_fps" | "initial.heading_deg" => {
            let x = num(key, v)?;
            let (alpha_deg, v_fps, heading_deg) =
                s.initial.common_mut().ok_or_else(|| steady_start(key))?;
            match key {
                "initial.alpha_deg" => *alpha_deg = x,
                "initial.v_fps" => {
                    if x <= 0.0 {
                        return Err(format!("`{key}` must be positive, got {x}"));
                    }
                    *v_fps = x
                }
                _ => *heading_deg = x,
            }
        }
        "initial.beta_deg" | "initial.spin_rate_deg_s" => {
            let x = num(key, v)?;
            match &mut s.initial {
                InitialCondition::Launch {
                    beta_deg,
                    spin_rate_deg_s,
                    ..
                } => {
                    if key == "initial.beta_deg" {
                        *beta_deg = x
                    } else {
                        *spin_rate_deg_s = x
                    }
                }
                InitialCondition::Periodic(p) => {
                    if key == "initial.beta_deg" {
                        p.beta_deg = x
                    } else {
                        p.spin_rate_deg_s = x
                    }
                }
                InitialCondition::Entry { .. } => {
                    return Err(format!("`{key}` applies to a launch, not an entry"));
                }
                InitialCondition::Equilibrium { .. }
                | InitialCondition::Steady { .. }
                | InitialCondition::OnOrbit { .. } => {
                    return Err(steady_start(key));
                }
            }
        }
        "initial.phase" => {
            let x = num(key, v)?;
            match &mut s.initial {
                InitialCondition::Periodic(p) if (0.0..=1.0).contains(&x) => p.phase = x,
                InitialCondition::Periodic(_) => {
                    return Err(format!(
                        "`{key}` is a fraction of the period, 0 to 1, got {x}"
                    ));
                }
                _ => {
                    return Err(format!(
                        "`{key}` applies to a periodic start ([initial] type = \"periodic\")"
                    ));
                }
            }
        }
        "effects.aileron_effectiveness" => s.effects.aileron_effectiveness = Some(num(key, v)?),
        "effects.rudder_effectiveness" => s.effects.rudder_effectiveness = Some(num(key, v)?),
        "effects.elevator_effectiveness" => s.effects.elevator_effectiveness = Some(num(key, v)?),
        "effects.rate_damping" => s.effects.rate_damping = Some(num(key, v)?),
        "effects.rotary_scale" => s.effects.rotary_scale = Some(num(key, v)?),
        "effects.ixz" => {
            s.effects.ixz = Some(num(key, v)?);
            s.effects.check_ixz(&s.airframe.mass)?;
        }
        "effects.tether_lb" => {
            let f = num(key, v)?;
            let t = s
                .effects
                .tether
                .get_or_insert(crate::model::effects::Tether {
                    rearward_lb: 0.0,
                    down_lb: 0.0,
                    arm_ft: crate::model::effects::Tether::DEFAULT_ARM_FT,
                });
            t.rearward_lb = f;
        }
        "effects.asymmetry_cy0" | "effects.asymmetry_cl0" | "effects.asymmetry_cn0" => {
            let x = num(key, v)?;
            let a = s.effects.static_asymmetry.get_or_insert_default();
            match key {
                "effects.asymmetry_cy0" => a.cy[0] = x,
                "effects.asymmetry_cl0" => a.cl[0] = x,
                _ => a.cn[0] = x,
            }
        }
        other => return Err(format!("unknown axis `{other}`")),
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_tether_axis_states_the_default_arm() {
        let (_, help) = AXIS_KEYS
            .iter()
            .find(|(k, _)| *k == "effects.tether_lb")
            .expect("the tether axis");
        let arm = format!("{} ft", crate::model::effects::Tether::DEFAULT_ARM_FT);
        assert!(help.contains(&arm), "`{help}` should state {arm}");
    }

    #[test]
    fn the_method_axis_lists_method_all() {
        let (_, help) = AXIS_KEYS.iter().find(|(k, _)| *k == "aero.method").unwrap();
        let all = crate::model::blending::Method::ALL
            .map(|m| m.name())
            .join(" | ");
        assert_eq!(*help, all);
    }

    #[test]
    fn every_listed_axis_applies() {
        let sc = crate::explore::scenario::Scenario::load(std::path::Path::new(concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/scenarios/b29r11.toml"
        )))
        .unwrap();
        for (key, help) in AXIS_KEYS {
            let mut s = sc.runs[0].clone();
            // A schedule entry's keys apply to a run with one: entry 0 at 20 s.
            let key = &key.replace(".N.", ".0.");
            s.schedule
                .entries
                .push(crate::sim::schedule::ScheduleEntry {
                    trigger: crate::sim::schedule::Trigger::AfterS(20.0),
                    rudder: None,
                    aileron_left: None,
                    aileron_right: None,
                    elevator: None,
                    rate_deg_s: None,
                    recovery: Some(crate::sim::schedule::NamedInput::Pare),
                });
            assert!(is_axis_key(key), "{key}");
            // The phase applies to a periodic start: b29r11's launch made one.
            if *key == "initial.phase"
                && let InitialCondition::Launch {
                    alpha_deg,
                    beta_deg,
                    v_fps,
                    spin_rate_deg_s,
                    heading_deg,
                } = s.initial
            {
                s.initial = InitialCondition::Periodic(crate::sim::initial::PeriodicStart {
                    alpha_deg,
                    beta_deg,
                    v_fps,
                    spin_rate_deg_s,
                    phase: 0.0,
                    heading_deg,
                });
            }
            let v = match (key.as_str(), *help) {
                (_, "bool") => AxisValue::Bool(true),
                ("aero.method", _) => AxisValue::Text("dir".into()),
                ("initial.type", _) => AxisValue::Text("launch".into()),
                ("controls.schedule.0.recovery", _) => AxisValue::Text("pare".into()),
                _ => AxisValue::Num(0.001),
            };
            apply(&mut s, key, &v).unwrap_or_else(|e| panic!("{key}: {e}"));
        }
    }
}

//! Effects the aerodynamic database leaves out (MODEL.md section 10), each a named physical
//! effect acting on all six axes consistently. They can be hidden in a synthetic measured run
//! (`spinx synth`), and added to the model as an overlay (`[effects]` in a scenario).
//!
//! ```toml
//! [effects]
//! tether = { rearward_lb = 0.5, down_lb = 0.0, arm_ft = 0.42 }  # a pull at a point above the CG
//! aileron_effectiveness = 0.7    # factor on both ailerons' increments
//! rudder_effectiveness = 1.0
//! elevator_effectiveness = 1.0
//! rate_damping = 1.2             # factor on the forced-oscillation increments
//! rotary_scale = 0.9             # factor on the rotary-balance increments
//! ixz = 0.001                    # slug ft^2: the unmeasured product of inertia
//! static_asymmetry = { cy = [0.0, 0.0, 0.0], cl = [0.002, 0.0, 0.0], cn = [-0.004, 0.001, 0.0] }
//! ```

use serde::{Deserialize, Serialize};

/// The overlay. Every field is optional; the default is the database as it is.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Effects {
    pub tether: Option<Tether>,
    pub aileron_effectiveness: Option<f64>,
    pub rudder_effectiveness: Option<f64>,
    pub elevator_effectiveness: Option<f64>,
    pub static_asymmetry: Option<StaticAsymmetry>,
    pub ixz: Option<f64>,
    pub rate_damping: Option<f64>,
    pub rotary_scale: Option<f64>,
}

impl Effects {
    /// This overlay with what `other` sets where this one sets nothing (two effects found
    /// one after the other).
    pub fn merged(&self, other: &Effects) -> Effects {
        Effects {
            tether: self.tether.or(other.tether),
            aileron_effectiveness: self.aileron_effectiveness.or(other.aileron_effectiveness),
            rudder_effectiveness: self.rudder_effectiveness.or(other.rudder_effectiveness),
            elevator_effectiveness: self.elevator_effectiveness.or(other.elevator_effectiveness),
            static_asymmetry: self.static_asymmetry.or(other.static_asymmetry),
            ixz: self.ixz.or(other.ixz),
            rate_damping: self.rate_damping.or(other.rate_damping),
            rotary_scale: self.rotary_scale.or(other.rotary_scale),
        }
    }
}

/// A tether: a constant force in body axes, `rearward_lb` along -x and `down_lb` along +z,
/// applied `arm_ft` above the CG (at body z = -arm). Its moment is arm x rearward, nose up.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Tether {
    pub rearward_lb: f64,
    #[serde(default)]
    pub down_lb: f64,
    pub arm_ft: f64,
}

impl Tether {
    /// Where a tether is attached when nothing says otherwise (discovery's fit, the
    /// `effects.tether_lb` sweep axis): 0.42 ft above the CG, the thesis' about 5 in on the
    /// 1/49 model.
    pub const DEFAULT_ARM_FT: f64 = 0.42;

    /// Force (lb) and moment about the CG (ft lb), body axes.
    pub fn loads(&self) -> ([f64; 3], [f64; 3]) {
        let f = [-self.rearward_lb, 0.0, self.down_lb];
        // r = (0, 0, -arm): r x f = (0*f2 - (-arm)*f1, (-arm)*f0 - 0*f2, 0) = (arm f1, -arm f0, 0)
        let m = [self.arm_ft * f[1], -self.arm_ft * f[0], 0.0];
        (f, m)
    }
}

/// Offsets of CY, Cl, Cn at zero sideslip as a smooth function of alpha: a quadratic
/// c0 + c1 x + c2 x^2 in x = (alpha - 45 deg) / 30 deg.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct StaticAsymmetry {
    #[serde(default)]
    pub cy: [f64; 3],
    #[serde(default)]
    pub cl: [f64; 3],
    #[serde(default)]
    pub cn: [f64; 3],
}

impl StaticAsymmetry {
    /// The basis (1, x, x^2) at `alpha_deg`.
    pub fn basis(alpha_deg: f64) -> [f64; 3] {
        let x = (alpha_deg - 45.0) / 30.0;
        [1.0, x, x * x]
    }

    /// (dCY, dCl, dCn) at `alpha_deg`.
    pub fn offsets(&self, alpha_deg: f64) -> [f64; 3] {
        let b = Self::basis(alpha_deg);
        let dot = |c: &[f64; 3]| c[0] * b[0] + c[1] * b[1] + c[2] * b[2];
        [dot(&self.cy), dot(&self.cl), dot(&self.cn)]
    }
}

impl Effects {
    pub fn is_none(&self) -> bool {
        *self == Effects::default()
    }

    /// Factors on the aileron, rudder and elevator increments.
    pub fn control_scales(&self) -> ControlScales {
        ControlScales {
            aileron: self.aileron_effectiveness.unwrap_or(1.0),
            rudder: self.rudder_effectiveness.unwrap_or(1.0),
            elevator: self.elevator_effectiveness.unwrap_or(1.0),
        }
    }

    /// Checks that the overlay's Ixz (which replaces the airframe's) keeps the inertia tensor
    /// positive definite with `mass`'s Ixx and Izz.
    pub fn check_ixz(&self, mass: &crate::model::airframe::MassProperties) -> Result<(), String> {
        match self.ixz {
            Some(x) => crate::model::airframe::MassProperties { ixz: x, ..*mass }
                .check_inertia()
                .map_err(|e| format!("effects.ixz = {x}: {e}")),
            None => Ok(()),
        }
    }

    /// Checks the values are usable; the message names the field.
    pub fn validate(&self) -> Result<(), String> {
        let finite = |name: &str, v: Option<f64>| match v {
            Some(x) if !x.is_finite() => Err(format!("effects.{name} must be finite, is {x}")),
            _ => Ok(()),
        };
        finite("aileron_effectiveness", self.aileron_effectiveness)?;
        finite("rudder_effectiveness", self.rudder_effectiveness)?;
        finite("elevator_effectiveness", self.elevator_effectiveness)?;
        finite("rate_damping", self.rate_damping)?;
        finite("rotary_scale", self.rotary_scale)?;
        finite("ixz", self.ixz)?;
        if let Some(t) = &self.tether
            && !(t.rearward_lb.is_finite() && t.down_lb.is_finite() && t.arm_ft.is_finite())
        {
            return Err("effects.tether: values must be finite".into());
        }
        Ok(())
    }
}

/// Factors on the control increments.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ControlScales {
    pub aileron: f64,
    pub rudder: f64,
    pub elevator: f64,
}

impl Default for ControlScales {
    fn default() -> Self {
        ControlScales {
            aileron: 1.0,
            rudder: 1.0,
            elevator: 1.0,
        }
    }
}

impl Effects {
    /// Reads an overlay file (the `effects.toml` that `spinx discover` writes): its shared
    /// effects, without any record's own values.
    pub fn load(path: &std::path::Path) -> crate::error::Result<Effects> {
        Effects::load_record(path, None)
    }

    /// Reads an overlay file for `record`: the shared effects with what the file's
    /// `[records.RECORD]` table adds (a campaign's per-record values, a tether's pull on that
    /// launch), or the shared effects alone for None. A record the file does not hold is an
    /// error that lists those it does.
    pub fn load_record(
        path: &std::path::Path,
        record: Option<&str>,
    ) -> crate::error::Result<Effects> {
        use crate::error::{Error, toml_error};
        let text = std::fs::read_to_string(path).map_err(|e| Error::io(path, e))?;
        let mut table: toml::Table =
            toml::from_str(&text).map_err(|err| toml_error(path, &text, &err))?;
        let records = table.remove("records");
        let checked = |e: Effects, field: Option<String>| -> crate::error::Result<Effects> {
            e.validate()
                .map_err(|m| Error::input(path, None, field.as_deref(), m))?;
            Ok(e)
        };
        let shared = if records.is_none() {
            // Parsed from the text, so an error names its line.
            toml::from_str::<Effects>(&text).map_err(|err| toml_error(path, &text, &err))?
        } else {
            toml::Value::Table(table)
                .try_into::<Effects>()
                .map_err(|err| Error::input(path, None, None, err.message().to_owned()))?
        };
        let shared = checked(shared, None)?;
        let Some(name) = record else {
            return Ok(shared);
        };
        let held: Vec<String> = match &records {
            Some(toml::Value::Table(t)) => t.keys().cloned().collect(),
            Some(_) => {
                return Err(Error::input(
                    path,
                    None,
                    Some("records"),
                    "must be a table of records, [records.NAME]",
                ));
            }
            None => Vec::new(),
        };
        let Some(own) = records.as_ref().and_then(|r| r.get(name)) else {
            return Err(Error::input(
                path,
                None,
                Some("records"),
                if held.is_empty() {
                    format!("no record `{name}`: the file holds no per-record values")
                } else {
                    format!("no record `{name}` (it holds {})", held.join(", "))
                },
            ));
        };
        let field = format!("records.{name}");
        let own = own
            .clone()
            .try_into::<Effects>()
            .map_err(|err| Error::input(path, None, Some(&field), err.message().to_owned()))?;
        checked(own.merged(&shared), Some(field))
    }

    /// The names of the records an overlay file holds values for (`[records.NAME]`), in
    /// order; empty for a plain overlay or a file that cannot be read.
    pub fn records_in(path: &std::path::Path) -> Vec<String> {
        std::fs::read_to_string(path)
            .ok()
            .and_then(|t| toml::from_str::<toml::Table>(&t).ok())
            .and_then(|t| match t.get("records") {
                Some(toml::Value::Table(r)) => Some(r.keys().cloned().collect()),
                _ => None,
            })
            .unwrap_or_default()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_rearward_pull_above_the_cg_pitches_the_nose_up() {
        let t = Tether {
            rearward_lb: 0.5,
            down_lb: 0.1,
            arm_ft: 0.42,
        };
        let (f, m) = t.loads();
        assert_eq!(f, [-0.5, 0.0, 0.1]);
        assert!((m[1] - 0.21).abs() < 1e-15);
        assert_eq!((m[0], m[2]), (0.0, 0.0));
    }

    #[test]
    fn asymmetry_basis() {
        let a = StaticAsymmetry {
            cy: [0.0; 3],
            cl: [0.01, 0.0, 0.0],
            cn: [0.0, 0.003, 0.001],
        };
        assert_eq!(a.offsets(45.0), [0.0, 0.01, 0.0]);
        let o = a.offsets(75.0);
        assert!((o[2] - 0.004).abs() < 1e-15);
    }
}

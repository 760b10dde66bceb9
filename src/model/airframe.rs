//! Mass properties, geometry and CG of the airframe being simulated (MODEL.md section 5).

use std::fmt;
use std::str::FromStr;

use serde::{Deserialize, Serialize};

/// Standard gravity, ft/s^2.
pub const G_FTPS2: f64 = 32.174;
/// Air density of the sea-level tunnel, slug/ft^3 (MODEL.md choice).
pub const RHO_SLUG_FT3: f64 = 0.002378;

/// Reference geometry: wing area, span and mean aerodynamic chord.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Geometry {
    /// Wing reference area, ft^2.
    pub s_ft2: f64,
    /// Wing span, ft.
    pub b_ft: f64,
    /// Mean aerodynamic chord, ft.
    pub cbar_ft: f64,
}

/// The 1/49-scale (2.041%) free-spin model: the 5.5% T2 geometry scaled by 2.041/5.5.
pub const FREE_SPIN_GEOMETRY: Geometry = Geometry {
    s_ft2: 0.81273,
    b_ft: 2.5415,
    cbar_ft: 0.33966,
};

/// Weight and inertias about the CG, body axes.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MassProperties {
    /// Weight, lb.
    pub weight_lb: f64,
    /// Moments of inertia, slug ft^2.
    pub ixx: f64,
    pub iyy: f64,
    pub izz: f64,
    /// Product of inertia, slug ft^2 (not measured on the free-spin models: 0 by default).
    pub ixz: f64,
}

impl MassProperties {
    /// Mass, slugs.
    pub fn mass_slug(&self) -> f64 {
        self.weight_lb / G_FTPS2
    }

    /// The principal moments of inertia, slug ft^2: Iyy, and the two of the x-z block
    /// (Ixx + Izz)/2 -+ sqrt(((Ixx - Izz)/2)^2 + Ixz^2).
    pub fn principal_moments(&self) -> [f64; 3] {
        let mean = 0.5 * (self.ixx + self.izz);
        let r = (0.25 * (self.ixx - self.izz).powi(2) + self.ixz * self.ixz).sqrt();
        [mean - r, self.iyy, mean + r]
    }

    /// Checks that these are the inertias of a rigid body: positive definite (Ixz^2 below
    /// Ixx Izz), and no principal moment larger than the sum of the other two (a body's mass
    /// lies at some distance from each axis; Izz > Ixx + Iyy would need negative mass).
    pub fn check_inertia(&self) -> Result<(), String> {
        if self.ixz * self.ixz >= self.ixx * self.izz {
            return Err(format!(
                "Ixz^2 must be below Ixx Izz = {:.3e} (inertia tensor positive definite)",
                self.ixx * self.izz
            ));
        }
        let p = self.principal_moments();
        // A relative tolerance: a flat body has I3 = I1 + I2 exactly, and rounding may cross it.
        let slack = 1e-9 * (p[0] + p[1] + p[2]);
        for k in 0..3 {
            let (a, b) = (p[(k + 1) % 3], p[(k + 2) % 3]);
            if p[k] > a + b + slack {
                return Err(format!(
                    "principal moments of inertia {:.4}, {:.4}, {:.4} slug ft^2 (Ixx {}, Iyy {}, \
                     Izz {}, Ixz {}): {:.4} exceeds the sum of the other two, which no rigid body \
                     has",
                    p[0], p[1], p[2], self.ixx, self.iyy, self.izz, self.ixz, p[k]
                ));
            }
        }
        Ok(())
    }
}

/// CG position in percent MAC, measured from the leading edge of the MAC for x and as offsets
/// in chord percent for y (right) and z (down).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Cg {
    pub x: f64,
    pub y: f64,
    pub z: f64,
}

impl Cg {
    /// Offset of the CG from the moment reference point (at `xref_pct` MAC on the body x axis)
    /// in body axes, ft: dr = (-(X - xref)/100 cbar, Y/100 cbar, Z/100 cbar).
    pub fn offset_ft(&self, xref_pct: f64, cbar_ft: f64) -> [f64; 3] {
        [
            -(self.x - xref_pct) / 100.0 * cbar_ft,
            self.y / 100.0 * cbar_ft,
            self.z / 100.0 * cbar_ft,
        ]
    }
}

/// The airframe being simulated.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Airframe {
    pub geometry: Geometry,
    pub mass: MassProperties,
    pub cg: Cg,
}

/// Mass-property presets of thesis Table 3.1.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase", try_from = "String")]
pub enum Preset {
    /// The dynamically scaled target (no CG measured: the 25% MAC reference, choice).
    Target,
    /// Model 1, swing 9.
    M1s9,
    /// Model 2, swing 2.
    M2s2,
    /// Model 2, swing 4.
    M2s4,
}

impl Preset {
    pub const ALL: [Preset; 4] = [Preset::Target, Preset::M1s9, Preset::M2s2, Preset::M2s4];

    pub fn name(self) -> &'static str {
        match self {
            Preset::Target => "target",
            Preset::M1s9 => "m1s9",
            Preset::M2s2 => "m2s2",
            Preset::M2s4 => "m2s4",
        }
    }

    pub fn airframe(self) -> Airframe {
        let (weight_lb, ixx, iyy, izz, cg) = match self {
            Preset::Target => (3.19, 0.0118, 0.0378, 0.0484, (25.0, 0.0, 0.0)),
            Preset::M1s9 => (3.27, 0.0117, 0.0381, 0.0482, (15.15, 0.30, -5.40)),
            Preset::M2s2 => (3.21, 0.0119, 0.0380, 0.0482, (15.02, -0.11, -7.27)),
            Preset::M2s4 => (3.17, 0.0118, 0.0388, 0.0486, (25.07, 0.32, -7.06)),
        };
        Airframe {
            geometry: FREE_SPIN_GEOMETRY,
            mass: MassProperties {
                weight_lb,
                ixx,
                iyy,
                izz,
                ixz: 0.0,
            },
            cg: Cg {
                x: cg.0,
                y: cg.1,
                z: cg.2,
            },
        }
    }
}

impl fmt::Display for Preset {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

impl TryFrom<String> for Preset {
    type Error = String;
    fn try_from(s: String) -> Result<Self, Self::Error> {
        s.parse()
    }
}

impl FromStr for Preset {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        Preset::ALL
            .into_iter()
            .find(|p| p.name() == s.to_ascii_lowercase())
            .ok_or_else(|| format!("unknown model `{s}` (expected target, m1s9, m2s2 or m2s4)"))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn cg_offset_by_hand() {
        // m2s2: 15.02% MAC is 9.98% of cbar ahead of the 25% reference.
        let cg = Preset::M2s2.airframe().cg;
        let d = cg.offset_ft(25.0, 0.33966);
        assert!((d[0] - 0.0998 * 0.33966).abs() < 1e-15);
        assert!((d[1] + 0.0011 * 0.33966).abs() < 1e-15);
        assert!((d[2] + 0.0727 * 0.33966).abs() < 1e-15);
    }

    #[test]
    fn scaled_geometry_is_the_t2_geometry_times_2041_over_55() {
        let k = 2.041 / 5.5;
        assert!((FREE_SPIN_GEOMETRY.b_ft / 6.8488 - k).abs() < 1e-4);
        assert!((FREE_SPIN_GEOMETRY.cbar_ft / 0.9153 - k).abs() < 1e-4);
        assert!((FREE_SPIN_GEOMETRY.s_ft2 / 5.9018 - k * k).abs() < 1e-4);
    }
}

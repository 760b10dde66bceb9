//! The catalog: every effect discovery can name, each owning all its parts in one place: its
//! name, its parameters, its regressors (how the six coefficients change with each parameter
//! at a measured state), how its fit is tested, the overlay that adds it to the model, and
//! the GPU parameters that overlay fills. The physics of each effect lives in the model
//! (`model::effects`, applied in `model::aero` and `sim::dynamics`) and in its WGSL twin;
//! `tests/catalog.rs` fails when an entry lacks any part.

// Index loops over the six axes of parallel arrays read clearest as they are.
#![allow(clippy::needless_range_loop)]

use std::fmt;
use std::ops::Range;
use std::str::FromStr;

use serde::Serialize;

use super::regress::{Columns, Sample, fit, model_coeffs};
use crate::error::Result;
use crate::gpu::pack::{
    P_ASYM, P_IXZ, P_K_AILERON, P_K_ELEVATOR, P_K_OSC, P_K_ROTARY, P_K_RUDDER, P_TETHER,
};
use crate::identify::measure::Run;
use crate::model::aero::{AeroModel, AeroOptions};
use crate::model::database::Database;
use crate::model::effects::{Effects, StaticAsymmetry, Tether};

/// An effect the database may leave out.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Effect {
    /// A constant pull at a point above the CG: rearward and down forces, lb.
    Tether,
    /// A factor on both ailerons' increments.
    AileronEffectiveness,
    /// A factor on the rudder's increments.
    RudderEffectiveness,
    /// A factor on the elevator's increments.
    ElevatorEffectiveness,
    /// Offsets of CY, Cl and Cn. The overlay's form is quadratic in alpha; discovery fits the
    /// offsets only: one spin spans a narrow alpha band, over which the alpha terms take up
    /// the baseline's own errors instead (admitted by a partial F test, they put the yaw
    /// offset outside 10% of its truth in 5 of 38 disturbed campaign draws, against 1).
    StaticAsymmetry,
    /// The unmeasured product of inertia, slug ft^2 (it changes the measured moments).
    Ixz,
    /// A factor on the forced-oscillation increments.
    RateDamping,
    /// A factor on the rotary-balance increments.
    RotaryScale,
}

/// Whether an effect has one value for every record of a campaign or one per record.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Scope {
    /// A property of the model or the airframe: the same on every launch.
    Shared,
    /// A property of the launch: each record its own value (a tether pulls differently on
    /// each).
    PerRecord,
}

impl Scope {
    pub fn name(self) -> &'static str {
        match self {
            Scope::Shared => "shared",
            Scope::PerRecord => "per_record",
        }
    }
}

impl Effect {
    /// Its scope over a campaign unless `--shared` or `--per-record` says otherwise: a
    /// tether is attached anew on every launch (thesis 3.5.1), so it is per record; every
    /// other effect of the catalog belongs to the model or the airframe, so it is shared.
    pub fn default_scope(self) -> Scope {
        match self {
            Effect::Tether => Scope::PerRecord,
            _ => Scope::Shared,
        }
    }

    /// The catalog, in the order reports list it.
    pub const ALL: [Effect; 8] = [
        Effect::Tether,
        Effect::AileronEffectiveness,
        Effect::RudderEffectiveness,
        Effect::ElevatorEffectiveness,
        Effect::StaticAsymmetry,
        Effect::Ixz,
        Effect::RateDamping,
        Effect::RotaryScale,
    ];

    /// Its place in [`Effect::ALL`] (the order of each run's candidate columns).
    pub fn index(self) -> usize {
        Effect::ALL
            .iter()
            .position(|x| *x == self)
            .expect("every effect is in the catalog")
    }

    /// The name in reports, `report.json` and the overlay (`effects.NAME`).
    pub fn name(self) -> &'static str {
        match self {
            Effect::Tether => "tether",
            Effect::AileronEffectiveness => "aileron_effectiveness",
            Effect::RudderEffectiveness => "rudder_effectiveness",
            Effect::ElevatorEffectiveness => "elevator_effectiveness",
            Effect::StaticAsymmetry => "static_asymmetry",
            Effect::Ixz => "ixz",
            Effect::RateDamping => "rate_damping",
            Effect::RotaryScale => "rotary_scale",
        }
    }

    /// The overlay's slot for a factor effect (a factor on a group of the database's
    /// increments); None for the others.
    fn factor_slot(self) -> Option<fn(&mut Effects) -> &mut Option<f64>> {
        Some(match self {
            Effect::AileronEffectiveness => |e| &mut e.aileron_effectiveness,
            Effect::RudderEffectiveness => |e| &mut e.rudder_effectiveness,
            Effect::ElevatorEffectiveness => |e| &mut e.elevator_effectiveness,
            Effect::RateDamping => |e| &mut e.rate_damping,
            Effect::RotaryScale => |e| &mut e.rotary_scale,
            Effect::Tether | Effect::StaticAsymmetry | Effect::Ixz => return None,
        })
    }

    /// Is it a factor on a group of the database's increments (fitted as k - 1)?
    fn is_factor(self) -> bool {
        self.factor_slot().is_some()
    }

    /// The names of its parameters, in the order of its regressor columns.
    pub fn parameters(self) -> Vec<String> {
        match self {
            Effect::Tether => vec!["rearward_lb".into(), "down_lb".into()],
            Effect::StaticAsymmetry => vec!["cy0".into(), "cl0".into(), "cn0".into()],
            Effect::Ixz => vec!["ixz_slug_ft2".into()],
            Effect::AileronEffectiveness
            | Effect::RudderEffectiveness
            | Effect::ElevatorEffectiveness
            | Effect::RateDamping
            | Effect::RotaryScale => vec!["factor".into()],
        }
    }

    /// The parameter reported for a fitted coefficient `theta`: a factor is fitted as its
    /// departure from 1 (the regressor is the change from k = 1 to k = 2), the others as they
    /// are.
    pub fn reported(self, theta: f64) -> f64 {
        if self.is_factor() { 1.0 + theta } else { theta }
    }

    /// The fitted coefficient of a reported parameter: [`Effect::reported`] undone.
    pub fn fitted(self, reported: f64) -> f64 {
        if self.is_factor() {
            reported - 1.0
        } else {
            reported
        }
    }

    /// Regressor columns at every sample: `cols[j][i][k]` is d(coefficient k at sample i) /
    /// d(parameter j), with the run's baseline model `options` and a tether at `arm_ft`.
    pub fn regressors(
        self,
        db: &Database,
        run: &Run,
        options: AeroOptions,
        samples: &[Sample],
        arm_ft: f64,
    ) -> Result<Columns> {
        self.regressors_about(db, run, options, samples, arm_ft, &Effects::default())
    }

    /// [`Effect::regressors`] linearized about the model with the overlay `about` (the other
    /// effects found so far). Only Ixz's columns depend on it: they are made of the angular
    /// accelerations the true moments give, and a model that lacks a rudder loss predicts a
    /// yaw acceleration the airplane does not have (on a seeded campaign, about the baseline
    /// alone, Ixz came out 7-14% low). The other effects' columns are increments of the
    /// tables or loads of their own, the same about any model.
    pub fn regressors_about(
        self,
        db: &Database,
        run: &Run,
        options: AeroOptions,
        samples: &[Sample],
        arm_ft: f64,
        about: &Effects,
    ) -> Result<Columns> {
        let info = &run.info;
        let (b, c) = (info.geometry.b_ft, info.geometry.cbar_ft);
        let base = AeroModel::new(db, options, info.controls, &info.airframe())?;
        if let Some(slot) = self.factor_slot() {
            // The model is linear in the factor k, so d/dk = C(k = 2) - C(k = 1).
            let mut e = Effects::default();
            *slot(&mut e) = Some(2.0);
            let m = AeroModel::with_effects(db, options, info.controls, &info.airframe(), &e)?;
            return Ok(vec![
                samples
                    .iter()
                    .map(|s| {
                        let (x, y) = (model_coeffs(&m, &s.r), model_coeffs(&base, &s.r));
                        [0, 1, 2, 3, 4, 5].map(|k| x[k] - y[k])
                    })
                    .collect(),
            ]);
        }
        Ok(match self {
            Effect::Tether => vec![
                samples
                    .iter()
                    .map(|s| [-1.0 / s.qs, 0.0, 0.0, 0.0, arm_ft / (s.qs * c), 0.0])
                    .collect(),
                samples
                    .iter()
                    .map(|s| [0.0, 0.0, 1.0 / s.qs, 0.0, 0.0, 0.0])
                    .collect(),
            ],
            // A unit offset of CY, Cl, Cn in turn (the basis' constant term).
            Effect::StaticAsymmetry => [1, 3, 5]
                .iter()
                .map(|&k| {
                    let mut v = [0.0; 6];
                    v[k] = 1.0;
                    vec![v; samples.len()]
                })
                .collect(),
            Effect::Ixz => {
                // Moments reduced with Ixz = 0 exceed the true ones by Ixz (rdot + p q,
                // r^2 - p^2, pdot - q r), the model matching the true ones. The angular
                // accelerations here are the model's at the measured state, not the measured
                // ones: the noise of the measured pdot and rdot (both from the same
                // Euler-angle noise) is correlated with the noise of the reduced Cl and Cn,
                // and would bias the estimate; the model's depend on the states only.
                let about_model = if *about == Effects::default() {
                    None
                } else {
                    Some(AeroModel::with_effects(
                        db,
                        options,
                        info.controls,
                        &info.airframe(),
                        about,
                    )?)
                };
                let base = about_model.as_ref().unwrap_or(&base);
                let mut mp = info.mass;
                if let Some(ixz) = about.ixz {
                    mp.ixz = ixz;
                }
                vec![
                    samples
                        .iter()
                        .map(|s| {
                            let (p, q, r) = (
                                s.r.p_deg_s.to_radians(),
                                s.r.q_deg_s.to_radians(),
                                s.r.r_deg_s.to_radians(),
                            );
                            let m = model_coeffs(base, &s.r);
                            let (l, n) = (m[3] * s.qs * b, m[5] * s.qs * b);
                            // I domega/dt = M - omega x I omega with the run's inertia.
                            let h = [mp.ixx * p - mp.ixz * r, mp.iyy * q, mp.izz * r - mp.ixz * p];
                            let (gl, gn) = (l - (q * h[2] - r * h[1]), n - (p * h[1] - q * h[0]));
                            let det = mp.ixx * mp.izz - mp.ixz * mp.ixz;
                            let pd = (mp.izz * gl + mp.ixz * gn) / det;
                            let rd = (mp.ixz * gl + mp.ixx * gn) / det;
                            ixz_term([p, q, r], [pd, rd], s.qs, b, c)
                        })
                        .collect(),
                ]
            }
            Effect::AileronEffectiveness
            | Effect::RudderEffectiveness
            | Effect::ElevatorEffectiveness
            | Effect::RateDamping
            | Effect::RotaryScale => unreachable!("factor effects returned above"),
        })
    }

    /// The columns its rejection test reads: a tether's rearward pull, on which CX and Cm
    /// must agree. None for an effect without a rejection test.
    pub fn checked_columns(self) -> &'static [usize] {
        match self {
            Effect::Tether => &[0],
            _ => &[],
        }
    }

    /// Why a significant fit cannot be this effect, if it cannot. A tether must explain CX
    /// and Cm with one force: fitted to each alone, the rearward forces must agree within
    /// `consistency` of their mean.
    pub fn rejection(
        self,
        cols: &Columns,
        res: &[[f64; 6]],
        w: &[f64; 6],
        consistency: f64,
    ) -> Option<String> {
        match self {
            Effect::Tether => {
                let (fx, _) = fit(&cols[..1], res, w, &[0]);
                let (fm, _) = fit(&cols[..1], res, w, &[4]);
                let mean = 0.5 * (fx[0] + fm[0]);
                ((fx[0] - fm[0]).abs() > consistency * mean.abs().max(1e-9)).then(|| {
                    format!(
                        "CX implies a rearward force of {:.3} lb, Cm one of {:.3} lb: not one tether",
                        fx[0], fm[0]
                    )
                })
            }
            _ => None,
        }
    }

    /// The overlay that adds the effect with `parameters` (as reported, by name; a missing
    /// one is 0) to a run whose own Ixz is `run_ixz` (an overlay's Ixz replaces the run's, so
    /// it is the run's plus the fitted one), a tether at `arm_ft`.
    pub fn overlay(self, parameters: &[(String, f64)], run_ixz: f64, arm_ft: f64) -> Effects {
        let get = |name: &str| {
            parameters
                .iter()
                .find(|(n, _)| n == name)
                .map_or(0.0, |x| x.1)
        };
        let mut e = Effects::default();
        if let Some(slot) = self.factor_slot() {
            *slot(&mut e) = Some(get("factor"));
            return e;
        }
        match self {
            Effect::Tether => {
                e.tether = Some(Tether {
                    rearward_lb: get("rearward_lb"),
                    down_lb: get("down_lb"),
                    arm_ft,
                })
            }
            Effect::StaticAsymmetry => {
                e.static_asymmetry = Some(StaticAsymmetry {
                    cy: [get("cy0"), get("cy1"), get("cy2")],
                    cl: [get("cl0"), get("cl1"), get("cl2")],
                    cn: [get("cn0"), get("cn1"), get("cn2")],
                })
            }
            Effect::Ixz => e.ixz = Some(run_ixz + get("ixz_slug_ft2")),
            Effect::AileronEffectiveness
            | Effect::RudderEffectiveness
            | Effect::ElevatorEffectiveness
            | Effect::RateDamping
            | Effect::RotaryScale => unreachable!("factor effects returned above"),
        }
        e
    }

    /// The per-trajectory GPU parameters (`P_*` of `gpu::pack`, `params` in common.wgsl) its
    /// overlay fills; the kernel reads the effect from these.
    pub fn gpu_params(self) -> Range<usize> {
        let one = |p: usize| p..p + 1;
        match self {
            Effect::Tether => P_TETHER..P_TETHER + 3,
            Effect::AileronEffectiveness => one(P_K_AILERON),
            Effect::RudderEffectiveness => one(P_K_RUDDER),
            Effect::ElevatorEffectiveness => one(P_K_ELEVATOR),
            Effect::StaticAsymmetry => P_ASYM..P_ASYM + 9,
            // The overlay's Ixz replaces the airframe's in the dynamics.
            Effect::Ixz => one(P_IXZ),
            Effect::RateDamping => one(P_K_OSC),
            Effect::RotaryScale => one(P_K_ROTARY),
        }
    }
}

impl fmt::Display for Effect {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        // `pad`, so that widths and alignment (`{:<24}`) apply.
        f.pad(self.name())
    }
}

impl FromStr for Effect {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        Effect::ALL
            .into_iter()
            .find(|e| e.name() == s)
            .ok_or_else(|| {
                format!(
                    "unknown effect `{s}` (expected one of {})",
                    Effect::ALL.map(Effect::name).join(", ")
                )
            })
    }
}

/// What discovery names: one effect of the catalog, or none. Written as the effect's name,
/// or `none`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Found {
    None,
    Effect(Effect),
}

impl Found {
    pub fn name(self) -> &'static str {
        match self {
            Found::None => "none",
            Found::Effect(e) => e.name(),
        }
    }

    pub fn effect(self) -> Option<Effect> {
        match self {
            Found::None => None,
            Found::Effect(e) => Some(e),
        }
    }
}

impl fmt::Display for Found {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.pad(self.name())
    }
}

impl Serialize for Effect {
    fn serialize<S: serde::Serializer>(&self, s: S) -> std::result::Result<S::Ok, S::Error> {
        s.serialize_str(self.name())
    }
}

impl Serialize for Found {
    fn serialize<S: serde::Serializer>(&self, s: S) -> std::result::Result<S::Ok, S::Error> {
        s.serialize_str(self.name())
    }
}

impl FromStr for Found {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        if s == "none" {
            Ok(Found::None)
        } else {
            s.parse().map(Found::Effect)
        }
    }
}

/// What 1 slug ft^2 of Ixz missing from the reduction puts into a sample's six
/// coefficients, from its body rates `[p, q, r]` (rad/s) and roll and yaw accelerations
/// `[pdot, rdot]` (rad/s^2): moments reduced with Ixz too small exceed the true ones by
/// Ixz (rdot + p q, r^2 - p^2, pdot - q r). `qs` is qbar S (lb), `b` and `c` the span and
/// chord (ft). Ixz's regressor takes the model's accelerations at the smoothed state, the
/// measured term of a campaign's instrumental-variable fit the measured ones.
pub(super) fn ixz_term(pqr: [f64; 3], pd_rd: [f64; 2], qs: f64, b: f64, c: f64) -> [f64; 6] {
    let ([p, q, r], [pd, rd]) = (pqr, pd_rd);
    [
        0.0,
        0.0,
        0.0,
        (rd + p * q) / (qs * b),
        (r * r - p * p) / (qs * c),
        (pd - q * r) / (qs * b),
    ]
}

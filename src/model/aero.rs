//! The aerodynamic model: the buildup of MODEL.md section 3 with the mirrors, the blending of
//! section 4, and the transfer of moments to the CG.
//!
//! ```text
//! C = C_static(a, b) + dC_de(a, b, de) + dC_aR(a, b, daR) + dC_aL(a, b, daL) + dC_dr(a, b, dr)
//!   + dC_p(a, p^osc) + dC_q(a, q^osc) + dC_r(a, r^osc) + dC_rot(a, b, Omega^ss)
//! ```
//!
//! The controls are fixed during a run, and the static and control tables share one
//! (alpha, beta) grid, so [`AeroModel`] folds the first line into a single (alpha, beta) table
//! for the configuration: exact, since multilinear interpolation is linear in each axis, and it
//! turns five lookups (two of them mirrored) into one. The direct sum is kept as the reference
//! and tested against the folded table.

use std::borrow::Cow;
use std::sync::Arc;

use serde::{Deserialize, Serialize};

use crate::error::{Error, Result};
use crate::model::airframe::Airframe;
use crate::model::blending::{self, Flow, Method, Split};
use crate::model::database::{Database, TermTable};
use crate::model::effects::{Effects, StaticAsymmetry};
use crate::model::fold::{DirectTerms, StaticControlSum, fold_static_controls};
use crate::model::table::{Axis, AxisUnion, Bounds, Cell, GridTable};

/// Airspeeds below this (ft/s) are held at it when nondimensionalizing rates, so a body at
/// rest gives finite (zero) nondimensional rates instead of a division by zero.
pub const MIN_AIRSPEED_FPS: f64 = 1.0;

// The controls have their own module (folding needs them too); named here as well, since a
// configuration is controls plus options.
pub use crate::model::controls::Controls;

/// Modelling options. Defaults: HY-KAL, traditional lookup, rotary data as measured,
/// linear extrapolation, forced-oscillation tables as given.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct AeroOptions {
    /// How the body rates are split between rotary and forced-oscillation data.
    pub method: Method,
    /// Thesis 6.1: look the oscillation tables up at the full body rate and subtract the
    /// lookup at the steady part, instead of looking them up at the oscillatory part.
    pub new_lookup: bool,
    /// Thesis 6.3: replace the rotary table by the mean of itself and its mirror image.
    pub symmetric_rotary: bool,
    /// Clamp every table input (angles, deflections, rates) to the table's breakpoint range
    /// instead of extrapolating linearly.
    pub clamp: bool,
    /// Force the oscillation tables through zero at zero rate, as the thesis did (this public
    /// database's tables are not exactly zero there).
    pub osc_through_zero: bool,
}

impl Default for AeroOptions {
    fn default() -> Self {
        AeroOptions {
            method: Method::Hykal,
            new_lookup: false,
            symmetric_rotary: false,
            clamp: false,
            osc_through_zero: false,
        }
    }
}

impl AeroOptions {
    pub fn bounds(&self) -> Bounds {
        if self.clamp {
            Bounds::Clamp
        } else {
            Bounds::Extrapolate
        }
    }
}

/// The aerodynamic state a lookup needs.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AeroState {
    pub flow: Flow,
    pub beta_deg: f64,
    /// Body rates, rad/s.
    pub p: f64,
    pub q: f64,
    pub r: f64,
    /// Airspeed, ft/s.
    pub v: f64,
}

impl AeroState {
    /// From angles in degrees, rates in rad/s and airspeed in ft/s.
    pub fn from_angles(alpha_deg: f64, beta_deg: f64, p: f64, q: f64, r: f64, v: f64) -> Self {
        AeroState {
            flow: Flow::from_angles_deg(alpha_deg, beta_deg),
            beta_deg,
            p,
            q,
            r,
            v,
        }
    }

    /// As [`AeroState::from_angles`], with the body rates in deg/s.
    pub fn from_degrees(
        alpha_deg: f64,
        beta_deg: f64,
        p_deg_s: f64,
        q_deg_s: f64,
        r_deg_s: f64,
        v: f64,
    ) -> Self {
        Self::from_angles(
            alpha_deg,
            beta_deg,
            p_deg_s.to_radians(),
            q_deg_s.to_radians(),
            r_deg_s.to_radians(),
            v,
        )
    }

    /// From the air-relative velocity in body axes (ft/s) and body rates (rad/s). Uses the
    /// velocity components for the direction cosines, so no trigonometry beyond alpha, beta.
    #[inline]
    pub fn from_body_velocity(uvw: [f64; 3], pqr: [f64; 3]) -> Self {
        let [u, v, w] = uvw;
        let speed = (u * u + v * v + w * w).sqrt();
        let inv = if speed > 0.0 { 1.0 / speed } else { 0.0 };
        let sb = (v * inv).clamp(-1.0, 1.0);
        let uw = (u * u + w * w).sqrt();
        let (ca, sa) = if uw > 0.0 {
            (u / uw, w / uw)
        } else {
            (1.0, 0.0)
        };
        AeroState {
            flow: Flow {
                alpha_deg: w.atan2(u).to_degrees(),
                ca,
                sa,
                cb: uw * inv,
                sb,
            },
            beta_deg: sb.asin().to_degrees(),
            p: pqr[0],
            q: pqr[1],
            r: pqr[2],
            v: speed,
        }
    }
}

/// The model's answer at one state.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AeroOutput {
    /// (CX, CY, CZ, Cl, Cm, Cn) with moments about the CG.
    pub coeffs: [f64; 6],
    /// The blending split, nondimensional: Omega^ss = Omega_ss b/(2V), p^osc = p_osc b/(2V),
    /// q^osc = q_osc cbar/(2V), r^osc = r_osc b/(2V).
    pub omega_ss_hat: f64,
    pub p_osc_hat: f64,
    pub q_osc_hat: f64,
    pub r_osc_hat: f64,
    pub kalviste_case: Option<u8>,
}

/// How the static and control terms are evaluated.
#[derive(Debug, Clone)]
pub(crate) enum StaticControl {
    /// One (alpha, beta) table holding the sum for this configuration.
    Folded(GridTable),
    /// The five lookups, as written in the buildup (when the grids do not allow folding).
    Direct(Box<DirectTerms>),
}

/// The aerodynamic model of one configuration: database, options, controls and airframe.
#[derive(Debug, Clone)]
pub struct AeroModel {
    pub options: AeroOptions,
    pub controls: Controls,
    pub(crate) bounds: Bounds,
    /// Span and chord of the airframe, ft (nondimensional rates, CG transfer).
    pub(crate) b_ft: f64,
    pub(crate) cbar_ft: f64,
    /// CG offset from the moment reference, body axes, ft.
    pub(crate) cg_offset_ft: [f64; 3],
    pub(crate) base: StaticControl,
    /// The oscillation and rotary tables, widened to all six outputs (zeros where a table has
    /// none) so every lookup is the same fixed-size loop.
    pub(crate) roll: Arc<GridTable>,
    pub(crate) pitch: Arc<GridTable>,
    pub(crate) yaw: Arc<GridTable>,
    pub(crate) rotary: Arc<GridTable>,
    /// Alpha located once for the static, roll, pitch, yaw and rotary tables; beta once for
    /// the static and rotary tables.
    pub(crate) alpha_axes: AxisUnion<5>,
    pub(crate) beta_axes: AxisUnion<2>,
    pub(crate) static_grid: [Axis; 2],
    /// Effects overlay: factors on the oscillation and rotary terms, static asymmetry.
    pub(crate) osc_scale: f64,
    pub(crate) rotary_scale: f64,
    pub(crate) asymmetry: Option<StaticAsymmetry>,
}

impl AeroModel {
    /// Builds the model; folds the static and control tables when their grids allow it.
    pub fn new(
        db: &Database,
        options: AeroOptions,
        controls: Controls,
        airframe: &Airframe,
    ) -> Result<AeroModel> {
        Self::build(db, options, controls, airframe, &Effects::default(), true)
    }

    /// The model with an effects overlay (its aerodynamic parts: control effectiveness, rate
    /// damping, rotary scale, static asymmetry; the tether and Ixz act in the dynamics).
    pub fn with_effects(
        db: &Database,
        options: AeroOptions,
        controls: Controls,
        airframe: &Airframe,
        effects: &Effects,
    ) -> Result<AeroModel> {
        effects.validate().map_err(Error::Invalid)?;
        Self::build(db, options, controls, airframe, effects, true)
    }

    /// As [`AeroModel::new`] but always summing the static and control lookups directly: the
    /// reference the folded table is tested against.
    pub fn new_direct(
        db: &Database,
        options: AeroOptions,
        controls: Controls,
        airframe: &Airframe,
    ) -> Result<AeroModel> {
        Self::build(db, options, controls, airframe, &Effects::default(), false)
    }

    fn build(
        db: &Database,
        options: AeroOptions,
        controls: Controls,
        airframe: &Airframe,
        effects: &Effects,
        fold: bool,
    ) -> Result<AeroModel> {
        for (name, v) in [
            ("rudder", controls.rudder),
            ("aileron_left", controls.aileron_left),
            ("aileron_right", controls.aileron_right),
            ("elevator", controls.elevator),
        ] {
            if !v.is_finite() {
                return Err(Error::Invalid(format!(
                    "control `{name}` is not finite ({v})"
                )));
            }
        }
        let bounds = options.bounds();
        let scales = effects.control_scales();
        let sum = StaticControlSum::of(db, controls, scales);
        let base = match fold.then(|| fold_static_controls(&sum, bounds)).flatten() {
            Some(t) => StaticControl::Folded(t),
            None => StaticControl::Direct(Box::new(DirectTerms {
                static_: db.static_.clone(),
                elevator: db.elevator.clone(),
                aileron_right: db.aileron_right.clone(),
                rudder: db.rudder.clone(),
                aileron_left: db.aileron_left.clone(),
                rudder_positive: db.rudder_positive.clone(),
                controls,
                scales,
            })),
        };
        // Copies only where an option rewrites a table.
        let through_zero = options.osc_through_zero;
        fn osc(t: &TermTable, through_zero: bool) -> Cow<'_, TermTable> {
            if through_zero {
                let mut table = t.table.clone();
                force_through_zero(&mut table);
                Cow::Owned(TermTable::new(table, t.slots.clone()))
            } else {
                Cow::Borrowed(t)
            }
        }
        let (roll, pitch, yaw) = (
            osc(&db.roll_osc, through_zero),
            osc(&db.pitch_osc, through_zero),
            osc(&db.yaw_osc, through_zero),
        );
        let rotary = if options.symmetric_rotary {
            let mut t = db.rotary.clone();
            symmetrize_rotary(&mut t, &db.aileron_left.signs);
            Cow::Owned(TermTable::new(t.table, t.slots))
        } else {
            Cow::Borrowed(&db.rotary)
        };
        Ok(AeroModel {
            options,
            controls,
            bounds,
            b_ft: airframe.geometry.b_ft,
            cbar_ft: airframe.geometry.cbar_ft,
            cg_offset_ft: airframe.cg.offset_ft(
                db.manifest.reference.moment_reference_pct_mac,
                airframe.geometry.cbar_ft,
            ),
            alpha_axes: AxisUnion::new([
                &db.static_.table.axes[0],
                &roll.table.axes[0],
                &pitch.table.axes[0],
                &yaw.table.axes[0],
                &rotary.table.axes[0],
            ])?,
            beta_axes: AxisUnion::new([&db.static_.table.axes[1], &rotary.table.axes[2]])?,
            static_grid: [
                db.static_.table.axes[0].clone(),
                db.static_.table.axes[1].clone(),
            ],
            osc_scale: effects.rate_damping.unwrap_or(1.0),
            rotary_scale: effects.rotary_scale.unwrap_or(1.0),
            asymmetry: effects.static_asymmetry,
            base,
            roll: roll.wide.clone(),
            pitch: pitch.wide.clone(),
            yaw: yaw.wide.clone(),
            rotary: rotary.wide.clone(),
        })
    }

    /// True when the static and control terms were folded into one table.
    pub fn is_folded(&self) -> bool {
        matches!(self.base, StaticControl::Folded(_))
    }

    /// The folded static and control table, if the grids allowed folding.
    pub(crate) fn folded(&self) -> Option<&GridTable> {
        match &self.base {
            StaticControl::Folded(t) => Some(t),
            StaticControl::Direct(_) => None,
        }
    }

    /// Whether any lookup of [`AeroModel::eval`] at `s` falls outside its table's axes (and so
    /// is extrapolated, or held at the edge under `clamp`): alpha on any table, beta on the
    /// static or rotary table, a rate on its forced-oscillation table (both rates it reads
    /// under the new lookup), Omega b/2V on the rotary table.
    pub fn leaves_tables(&self, s: &AeroState) -> bool {
        let out = |x: f64, a: &Axis| x < a.min() || x > a.max();
        let alpha = s.flow.alpha_deg;
        let o = self.eval(s);
        let v = s.v.max(MIN_AIRSPEED_FPS);
        let full = [
            s.p * self.b_ft / (2.0 * v),
            s.q * self.cbar_ft / (2.0 * v),
            s.r * self.b_ft / (2.0 * v),
        ];
        let osc = [o.p_osc_hat, o.q_osc_hat, o.r_osc_hat];
        let tables = [&self.roll, &self.pitch, &self.yaw];
        out(alpha, &self.static_grid[0])
            || out(s.beta_deg, &self.static_grid[1])
            || tables.iter().any(|t| out(alpha, &t.axes[0]))
            || (0..3).any(|i| {
                out(osc[i], &tables[i].axes[1])
                    || (self.options.new_lookup
                        && (out(full[i], &tables[i].axes[1])
                            || out(full[i] - osc[i], &tables[i].axes[1])))
            })
            || out(alpha, &self.rotary.axes[0])
            || out(o.omega_ss_hat, &self.rotary.axes[1])
            || out(s.beta_deg, &self.rotary.axes[2])
    }

    /// Evaluates the model: coefficients about the CG and the blending split.
    #[inline]
    pub fn eval(&self, s: &AeroState) -> AeroOutput {
        let bounds = self.bounds;
        let alpha = s.flow.alpha_deg;
        let beta = s.beta_deg;
        let mut c = [0.0f64; 6];
        let [a_static, a_roll, a_pitch, a_yaw, a_rot] = self.alpha_axes.locate(
            alpha,
            bounds,
            [
                &self.static_grid[0],
                &self.roll.axes[0],
                &self.pitch.axes[0],
                &self.yaw.axes[0],
                &self.rotary.axes[0],
            ],
        );
        let [b_static, b_rot] =
            self.beta_axes
                .locate(beta, bounds, [&self.static_grid[1], &self.rotary.axes[2]]);

        // Static and control terms.
        match &self.base {
            StaticControl::Folded(t) => interp6::<2>(t, &[a_static, b_static], 1.0, &mut c),
            StaticControl::Direct(d) => d.view().eval(alpha, beta, bounds, &mut c),
        }

        // Blending: split the body rates, then nondimensionalize.
        let split: Split = blending::split(self.options.method, (s.p, s.q, s.r), &s.flow);
        let v = s.v.max(MIN_AIRSPEED_FPS);
        let kb = self.b_ft / (2.0 * v);
        let kc = self.cbar_ft / (2.0 * v);
        let omega_hat = split.omega_ss * kb;
        let osc = [split.p_osc * kb, split.q_osc * kc, split.r_osc * kb];

        // Forced-oscillation terms.
        let full = [s.p * kb, s.q * kc, s.r * kb];
        let osc_tables = [
            (&self.roll, a_roll),
            (&self.pitch, a_pitch),
            (&self.yaw, a_yaw),
        ];
        for (i, (t, ca)) in osc_tables.into_iter().enumerate() {
            let at = |x: f64| [ca, t.axes[1].locate(x, bounds)];
            let k = self.osc_scale;
            if self.options.new_lookup {
                // At the full rate, minus at its steady part (full - oscillatory).
                interp6::<2>(t, &at(full[i]), k, &mut c);
                interp6::<2>(t, &at(full[i] - osc[i]), -k, &mut c);
            } else {
                interp6::<2>(t, &at(osc[i]), k, &mut c);
            }
        }

        // Rotary term.
        let rt = &self.rotary;
        let cells = [a_rot, rt.axes[1].locate(omega_hat, bounds), b_rot];
        interp6::<3>(rt, &cells, self.rotary_scale, &mut c);
        if let Some(a) = &self.asymmetry {
            let [dy, dl, dn] = a.offsets(alpha);
            c[1] += dy;
            c[3] += dl;
            c[5] += dn;
        }

        // Moments about the CG: M_cg = M_ref - dr x F, in coefficient form.
        let d = self.cg_offset_ft;
        let f = [c[0], c[1], c[2]];
        let cross = [
            d[1] * f[2] - d[2] * f[1],
            d[2] * f[0] - d[0] * f[2],
            d[0] * f[1] - d[1] * f[0],
        ];
        c[3] -= cross[0] / self.b_ft;
        c[4] -= cross[1] / self.cbar_ft;
        c[5] -= cross[2] / self.b_ft;

        AeroOutput {
            coeffs: c,
            omega_ss_hat: omega_hat,
            p_osc_hat: osc[0],
            q_osc_hat: osc[1],
            r_osc_hat: osc[2],
            kalviste_case: match self.options.method {
                Method::Hykal | Method::Kal2d | Method::Exrr => split.kalviste_case,
                Method::Dir | Method::Foo | Method::Rbo => None,
            },
        }
    }
}

/// Multilinear interpolation of a six-output table over N axes from located cells, scaled
/// and added into `acc`: the weighted corner sum of [`GridTable::interpolate_cells`] with the
/// sizes fixed at compile time and no allocation (the hot loop of the simulation).
#[inline]
pub(crate) fn interp6<const N: usize>(
    t: &GridTable,
    cells: &[Cell; N],
    scale: f64,
    acc: &mut [f64; 6],
) {
    debug_assert_eq!(t.n_out(), 6);
    let strides = t.strides();
    let mut base = 0;
    for d in 0..N {
        base += cells[d].index * strides[d];
    }
    for corner in 0..(1usize << N) {
        let mut w = scale;
        let mut flat = base;
        for d in 0..N {
            if corner >> d & 1 == 1 {
                w *= cells[d].frac;
                flat += strides[d];
            } else {
                w *= 1.0 - cells[d].frac;
            }
        }
        let node: &[f64; 6] = t.values[flat * 6..flat * 6 + 6]
            .try_into()
            .expect("six outputs per node");
        for k in 0..6 {
            acc[k] += w * node[k];
        }
    }
}

/// Subtracts the zero-rate value at each alpha: T(a, x) - T(a, 0).
pub(crate) fn force_through_zero(t: &mut GridTable) {
    let orig = t.clone();
    let bp_alpha = orig.axes[0].breakpoints.clone();
    t.for_each_node_mut(|idx, vals| {
        let zero = orig.eval(&[bp_alpha[idx[0]], 0.0], Bounds::Extrapolate);
        for (v, z) in vals.iter_mut().zip(zero) {
            *v -= z;
        }
    });
}

/// Replaces the rotary table T(a, Omega, b) by (T + S T(a, -Omega, -b)) / 2 with S the mirror
/// signs: CX, CZ, Cm even and CY, Cl, Cn odd under (Omega, beta) -> (-Omega, -beta).
pub(crate) fn symmetrize_rotary(t: &mut TermTable, signs: &[f64; 6]) {
    let orig = t.table.clone();
    let slots = t.slots.clone();
    let axes = orig.axes.clone();
    t.table.for_each_node_mut(|idx, vals| {
        let x = [
            axes[0].breakpoints[idx[0]],
            -axes[1].breakpoints[idx[1]],
            -axes[2].breakpoints[idx[2]],
        ];
        let mirror = orig.eval(&x, Bounds::Extrapolate);
        for (k, v) in vals.iter_mut().enumerate() {
            *v = 0.5 * (*v + signs[slots[k]] * mirror[k]);
        }
    });
}

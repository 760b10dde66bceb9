//! The aerodynamic model over the lanes of the CPU ensemble kernel: [`AeroModel::eval`] for L
//! states at once, each lane with its own configuration (its folded static and control
//! table, its airframe and effects) over the axes they all share.
//!
//! The cell searches run lane by lane through the scalar path's own `Axis::cell_index`; the
//! fractions, weights, blending, nondimensionalizing and the CG transfer are vector
//! arithmetic; the table values are gathered lane by lane. Every formula is the scalar one in
//! the same order, so a lane's coefficients equal `eval`'s bit for bit.

// The lane loops index several arrays by the lane number, as vectorized code reads.
#![allow(clippy::needless_range_loop)]

use crate::model::aero::{AeroModel, MIN_AIRSPEED_FPS};
use crate::model::blending::split_lanes;
use crate::model::lanes::{Lanes, Mask};
use crate::model::table::{Axis, AxisUnion, Bounds, GridTable};

/// The aerodynamic state of L lanes (as [`crate::model::aero::AeroState`]).
#[derive(Debug, Clone, Copy)]
pub struct AeroLanes<const L: usize> {
    pub alpha_deg: Lanes<L>,
    pub beta_deg: Lanes<L>,
    /// Direction cosines of the air-relative velocity.
    pub ca: Lanes<L>,
    pub sa: Lanes<L>,
    pub cb: Lanes<L>,
    pub sb: Lanes<L>,
    /// Body rates, rad/s.
    pub p: Lanes<L>,
    pub q: Lanes<L>,
    pub r: Lanes<L>,
    /// Airspeed, ft/s.
    pub v: Lanes<L>,
}

impl<const L: usize> AeroLanes<L> {
    /// [`crate::model::aero::AeroState::from_body_velocity`] lane by lane.
    #[inline(always)]
    pub fn from_body_velocity(uvw: [Lanes<L>; 3], pqr: [Lanes<L>; 3]) -> Self {
        let [u, v, w] = uvw;
        let zero = Lanes::ZERO;
        let speed = (u * u + v * v + w * w).sqrt();
        let positive = speed.gt(zero);
        let inv = positive.select(1.0 / speed, zero);
        let sb = (v * inv).clamp(-1.0, 1.0);
        let uw = (u * u + w * w).sqrt();
        let has_uw = uw.gt(zero);
        AeroLanes {
            alpha_deg: w.atan2(u).to_degrees(),
            ca: has_uw.select(u / uw, Lanes::splat(1.0)),
            sa: has_uw.select(w / uw, zero),
            cb: uw * inv,
            sb,
            beta_deg: sb.map(f64::asin).to_degrees(),
            p: pqr[0],
            q: pqr[1],
            r: pqr[2],
            v: speed,
        }
    }
}

/// Where L inputs fall on one axis: each lane's cell and its fraction across it.
#[derive(Debug, Clone, Copy)]
pub struct LaneCells<const L: usize> {
    pub index: [usize; L],
    pub frac: Lanes<L>,
}

/// The input a lookup uses, lane by lane ([`Axis::bounded`]).
#[inline(always)]
fn bounded<const L: usize>(axis: &Axis, x: Lanes<L>, bounds: Bounds) -> Lanes<L> {
    match bounds {
        Bounds::Extrapolate => x,
        Bounds::Clamp => x.clamp(axis.min(), axis.max()),
    }
}

/// The fractions of bounded inputs across their cells ([`Axis::fraction`]).
#[inline(always)]
fn fractions<const L: usize>(axis: &Axis, x: Lanes<L>, index: [usize; L]) -> Lanes<L> {
    let bp = &axis.breakpoints;
    let lo = Lanes::from_fn(|l| bp[index[l]]);
    let hi = Lanes::from_fn(|l| bp[index[l] + 1]);
    (x - lo) / (hi - lo)
}

/// A member axis's cells: the indices its union gave, and the fractions.
#[inline(always)]
fn member<const L: usize>(
    axis: &Axis,
    x: Lanes<L>,
    bounds: Bounds,
    index: [usize; L],
) -> LaneCells<L> {
    LaneCells {
        index,
        frac: fractions(axis, bounded(axis, x, bounds), index),
    }
}

/// Each lane's last cell at each of the model's cell searches (alpha, beta, the three
/// forced-oscillation rates at both lookups, the rotary rate). A run moves little in a step,
/// so its last cell is usually still its cell: two comparisons confirm it, and only a lane
/// that left it searches. The cell holding x is unique, so the answer is the search's.
#[derive(Debug)]
pub struct CellHints<const L: usize>([std::cell::Cell<[usize; L]>; 9]);

impl<const L: usize> CellHints<L> {
    /// Every hint at the first cell (any start is right: a wrong hint only costs a search).
    pub fn new() -> Self {
        CellHints(std::array::from_fn(|_| std::cell::Cell::new([0; L])))
    }
}

impl<const L: usize> Default for CellHints<L> {
    fn default() -> Self {
        CellHints::new()
    }
}

const HINT_ALPHA: usize = 0;
const HINT_BETA: usize = 1;
const HINT_RATE: usize = 2; // + 0, 1, 2: roll, pitch, yaw at the (first) lookup
const HINT_RATE_STEADY: usize = 5; // + 0, 1, 2: the new lookup's second one
const HINT_ROTARY: usize = 8;

/// [`Axis::cell_index`] lane by lane, starting from each lane's last cell at this search.
#[inline(always)]
fn cell_index_hinted<const L: usize>(
    axis: &Axis,
    x: Lanes<L>,
    hint: &std::cell::Cell<[usize; L]>,
) -> [usize; L] {
    let bp = &axis.breakpoints;
    let n = bp.len();
    let mut index = hint.get();
    for l in 0..L {
        let (i, xl) = (index[l], x.0[l]);
        // Cell i holds x: at or past its lower breakpoint (the first cell takes all below)
        // and below its upper one (the last cell takes all above). A NaN fails every test
        // but those two vacuous ones, which is the scalar search's answer (0) on a two-
        // breakpoint axis.
        let holds = i + 1 < n && (i == 0 || xl >= bp[i]) && (i + 2 >= n || xl < bp[i + 1]);
        if !holds {
            index[l] = axis.cell_index(xl);
        }
    }
    hint.set(index);
    index
}

/// [`Axis::locate`] lane by lane, from each lane's last cell at this search.
#[inline(always)]
fn locate_hinted<const L: usize>(
    axis: &Axis,
    x: Lanes<L>,
    bounds: Bounds,
    hint: &std::cell::Cell<[usize; L]>,
) -> LaneCells<L> {
    let x = bounded(axis, x, bounds);
    let index = cell_index_hinted(axis, x, hint);
    LaneCells {
        index,
        frac: fractions(axis, x, index),
    }
}

/// [`crate::model::aero::interp6`] over lanes: lane l reads `tables[l]`, which all have the
/// shape of `tables[0]` (the kernel checks that when it takes a run). The weights are lane
/// vectors; each lane then adds its corner's six outputs into its own accumulator, which
/// vectorizes along the outputs (a node's six values are contiguous) instead of gathering
/// one value per lane and output.
#[inline(always)]
fn interp6_lanes<const N: usize, const L: usize>(
    tables: [&GridTable; L],
    cells: [LaneCells<L>; N],
    scale: Lanes<L>,
    acc: &mut [[f64; 6]; L],
) {
    let strides = tables[0].strides();
    let mut base = [0usize; L];
    for d in 0..N {
        for l in 0..L {
            base[l] += cells[d].index[l] * strides[d];
        }
    }
    for corner in 0..(1usize << N) {
        let mut w = scale;
        let mut offset = 0;
        for d in 0..N {
            if corner >> d & 1 == 1 {
                w = w * cells[d].frac;
                offset += strides[d];
            } else {
                w = w * (1.0 - cells[d].frac);
            }
        }
        for l in 0..L {
            let flat = base[l] + offset;
            let node: &[f64; 6] = tables[l].values[flat * 6..flat * 6 + 6]
                .try_into()
                .expect("six outputs per node");
            let a = &mut acc[l];
            for k in 0..6 {
                a[k] += w.0[l] * node[k];
            }
        }
    }
}

/// Each lane's cells in alpha and beta, for the tables that share those axes.
#[derive(Clone, Copy)]
struct AngleCells<const L: usize> {
    a_static: LaneCells<L>,
    a_roll: LaneCells<L>,
    a_pitch: LaneCells<L>,
    a_yaw: LaneCells<L>,
    a_rot: LaneCells<L>,
    b_static: LaneCells<L>,
    b_rot: LaneCells<L>,
}

/// The per-lane parts of L models: tables, geometry, effects. Built once per RK4 step from
/// the lanes' models; the options and axes come from `models[0]`, which all lanes share.
pub struct LaneModels<'a, const L: usize> {
    models: [&'a AeroModel; L],
    hints: &'a CellHints<L>,
    statics: [&'a GridTable; L],
    /// The roll, pitch and yaw forced-oscillation tables and the rotary table of each lane.
    oscillation: [[&'a GridTable; L]; 3],
    rotary: [&'a GridTable; L],
    b_ft: Lanes<L>,
    cbar_ft: Lanes<L>,
    cg_offset_ft: [Lanes<L>; 3],
    osc_scale: Lanes<L>,
    rotary_scale: Lanes<L>,
    /// Lanes with a static asymmetry, and its coefficients (zero elsewhere).
    asymmetric: Mask<L>,
    asymmetry: [[Lanes<L>; 3]; 3],
}

impl<'a, const L: usize> LaneModels<'a, L> {
    /// The lanes' models, which must be [`lane_compatible`] with `models[0]`.
    #[inline(always)]
    pub fn new(models: [&'a AeroModel; L], hints: &'a CellHints<L>) -> Self {
        // Plain loops (this runs once per step, `std::array::from_fn` did not inline).
        let m0 = models[0];
        let folded = |m: &'a AeroModel| m.folded().expect("lane models are folded");
        let mut lanes = LaneModels {
            models,
            hints,
            statics: [folded(m0); L],
            oscillation: [[&*m0.roll; L], [&*m0.pitch; L], [&*m0.yaw; L]],
            rotary: [&*m0.rotary; L],
            b_ft: Lanes::ZERO,
            cbar_ft: Lanes::ZERO,
            cg_offset_ft: [Lanes::ZERO; 3],
            osc_scale: Lanes::ZERO,
            rotary_scale: Lanes::ZERO,
            asymmetric: Mask::splat(false),
            asymmetry: [[Lanes::ZERO; 3]; 3],
        };
        for (l, m) in models.into_iter().enumerate() {
            lanes.statics[l] = folded(m);
            lanes.oscillation[0][l] = &*m.roll;
            lanes.oscillation[1][l] = &*m.pitch;
            lanes.oscillation[2][l] = &*m.yaw;
            lanes.rotary[l] = &*m.rotary;
            lanes.b_ft.0[l] = m.b_ft;
            lanes.cbar_ft.0[l] = m.cbar_ft;
            for i in 0..3 {
                lanes.cg_offset_ft[i].0[l] = m.cg_offset_ft[i];
            }
            lanes.osc_scale.0[l] = m.osc_scale;
            lanes.rotary_scale.0[l] = m.rotary_scale;
            if let Some(a) = m.asymmetry {
                lanes.asymmetric.set(l, true);
                for (w, c) in [a.cy, a.cl, a.cn].into_iter().enumerate() {
                    for i in 0..3 {
                        lanes.asymmetry[w][i].0[l] = c[i];
                    }
                }
            }
        }
        lanes
    }

    /// Alpha once for the five tables, beta once for two: each lane's row of member cells,
    /// then the fractions.
    #[inline(always)]
    fn locate_angles(&self, alpha: Lanes<L>, beta: Lanes<L>) -> AngleCells<L> {
        let m0 = self.models[0];
        let bounds = m0.bounds;
        let h = &self.hints.0;
        let ua = cell_index_hinted(m0.alpha_axes.union(), alpha, &h[HINT_ALPHA]);
        let ub = cell_index_hinted(m0.beta_axes.union(), beta, &h[HINT_BETA]);
        let mut cells = [[0usize; L]; 7];
        for l in 0..L {
            for m in 0..5 {
                cells[m][l] = m0.alpha_axes.member_cell(ua[l], m);
            }
            for m in 0..2 {
                cells[5 + m][l] = m0.beta_axes.member_cell(ub[l], m);
            }
        }
        AngleCells {
            a_static: member(&m0.static_grid[0], alpha, bounds, cells[0]),
            a_roll: member(&m0.roll.axes[0], alpha, bounds, cells[1]),
            a_pitch: member(&m0.pitch.axes[0], alpha, bounds, cells[2]),
            a_yaw: member(&m0.yaw.axes[0], alpha, bounds, cells[3]),
            a_rot: member(&m0.rotary.axes[0], alpha, bounds, cells[4]),
            b_static: member(&m0.static_grid[1], beta, bounds, cells[5]),
            b_rot: member(&m0.rotary.axes[2], beta, bounds, cells[6]),
        }
    }

    /// The blending split in each lane (Omega_ss, p_osc, q_osc, r_osc), rad/s.
    #[inline(always)]
    pub fn split(&self, s: &AeroLanes<L>) -> [Lanes<L>; 4] {
        split_lanes(
            self.models[0].options.method,
            (s.p, s.q, s.r),
            s.alpha_deg,
            (s.ca, s.sa, s.cb, s.sb),
        )
    }

    /// Only the cell searches [`LaneModels::eval`] makes (the angles, and the four rate axes
    /// at the body rates): for `spinx bench`'s profile. Returns the sum of the fractions.
    #[inline(always)]
    pub fn lookups(&self, s: &AeroLanes<L>) -> Lanes<L> {
        let m0 = self.models[0];
        let c = self.locate_angles(s.alpha_deg, s.beta_deg);
        let mut sum = c.a_static.frac + c.b_static.frac + c.a_rot.frac + c.b_rot.frac;
        let kb = self.b_ft / (2.0 * s.v.max(MIN_AIRSPEED_FPS));
        let h = &self.hints.0;
        for (axis, x, hint) in [
            (&m0.roll.axes[1], s.p, &h[HINT_RATE]),
            (&m0.pitch.axes[1], s.q, &h[HINT_RATE + 1]),
            (&m0.yaw.axes[1], s.r, &h[HINT_RATE + 2]),
            (&m0.rotary.axes[1], s.p, &h[HINT_ROTARY]),
        ] {
            sum = sum + locate_hinted(axis, x * kb, m0.bounds, hint).frac;
        }
        sum
    }

    /// [`AeroModel::eval`]'s coefficients (CX, CY, CZ, Cl, Cm, Cn about the CG) in each lane.
    #[inline(always)]
    pub fn eval(&self, s: &AeroLanes<L>) -> [Lanes<L>; 6] {
        let m0 = self.models[0];
        let bounds = m0.bounds;
        let alpha = s.alpha_deg;
        // Each lane's six coefficients, in the scalar path's order of terms.
        let mut acc = [[0.0f64; 6]; L];
        let AngleCells {
            a_static,
            a_roll,
            a_pitch,
            a_yaw,
            a_rot,
            b_static,
            b_rot,
        } = self.locate_angles(alpha, s.beta_deg);

        // Static and control terms: each lane's folded table.
        interp6_lanes::<2, L>(
            self.statics,
            [a_static, b_static],
            Lanes::splat(1.0),
            &mut acc,
        );

        // Blending, then nondimensional rates.
        let [omega_ss, p_osc, q_osc, r_osc] = self.split(s);
        let v = s.v.max(MIN_AIRSPEED_FPS);
        let kb = self.b_ft / (2.0 * v);
        let kc = self.cbar_ft / (2.0 * v);
        let omega_hat = omega_ss * kb;
        let osc = [p_osc * kb, q_osc * kc, r_osc * kb];

        // Forced-oscillation terms.
        let full = [s.p * kb, s.q * kc, s.r * kb];
        let osc_cells = [a_roll, a_pitch, a_yaw];
        for i in 0..3 {
            let (t, ca) = (self.oscillation[i], osc_cells[i]);
            let rate_axis = &t[0].axes[1];
            let k = self.osc_scale;
            if m0.options.new_lookup {
                let h = &self.hints.0;
                let at_full = locate_hinted(rate_axis, full[i], bounds, &h[HINT_RATE + i]);
                interp6_lanes::<2, L>(t, [ca, at_full], k, &mut acc);
                let steady = full[i] - osc[i];
                let at_steady = locate_hinted(rate_axis, steady, bounds, &h[HINT_RATE_STEADY + i]);
                interp6_lanes::<2, L>(t, [ca, at_steady], -k, &mut acc);
            } else {
                let at = locate_hinted(rate_axis, osc[i], bounds, &self.hints.0[HINT_RATE + i]);
                interp6_lanes::<2, L>(t, [ca, at], k, &mut acc);
            }
        }

        // Rotary term.
        let rt = self.rotary;
        let cells = [
            a_rot,
            locate_hinted(
                &rt[0].axes[1],
                omega_hat,
                bounds,
                &self.hints.0[HINT_ROTARY],
            ),
            b_rot,
        ];
        interp6_lanes::<3, L>(rt, cells, self.rotary_scale, &mut acc);
        let mut c = [Lanes::<L>::ZERO; 6];
        for (l, a) in acc.iter().enumerate() {
            for k in 0..6 {
                c[k].0[l] = a[k];
            }
        }
        if self.asymmetric.any() {
            // StaticAsymmetry::offsets: c0 b0 + c1 b1 + c2 b2 over the basis (1, x, x^2).
            let x = (alpha - 45.0) / 30.0;
            let basis = [Lanes::splat(1.0), x, x * x];
            for (i, slot) in [1, 3, 5].into_iter().enumerate() {
                let k = &self.asymmetry[i];
                let offset = k[0] * basis[0] + k[1] * basis[1] + k[2] * basis[2];
                c[slot] = self.asymmetric.select(c[slot] + offset, c[slot]);
            }
        }

        // Moments about the CG: M_cg = M_ref - dr x F, in coefficient form.
        let d = self.cg_offset_ft;
        let f = [c[0], c[1], c[2]];
        let cross = [
            d[1] * f[2] - d[2] * f[1],
            d[2] * f[0] - d[0] * f[2],
            d[0] * f[1] - d[1] * f[0],
        ];
        c[3] = c[3] - cross[0] / self.b_ft;
        c[4] = c[4] - cross[1] / self.cbar_ft;
        c[5] = c[5] - cross[2] / self.b_ft;
        c
    }
}

/// Whether `m` can share a block of lanes with `first`: folded, with the same options and
/// the same axes (lanes differ in table values, airframe and effects, never in shape).
pub fn lane_compatible(first: &AeroModel, m: &AeroModel) -> bool {
    #[allow(clippy::type_complexity)]
    fn axes(
        m: &AeroModel,
    ) -> (
        &AxisUnion<5>,
        &AxisUnion<2>,
        &[Axis; 2],
        &[Axis],
        &[Axis],
        &[Axis],
        &[Axis],
    ) {
        (
            &m.alpha_axes,
            &m.beta_axes,
            &m.static_grid,
            &m.roll.axes,
            &m.pitch.axes,
            &m.yaw.axes,
            &m.rotary.axes,
        )
    }
    m.folded().is_some()
        && first.folded().is_some()
        && m.options == first.options
        && (std::ptr::eq(first, m) || axes(first) == axes(m))
}

//! Folding the static and control terms: the controls are fixed during a run, and the static
//! and control tables share one (alpha, beta) grid, so the first line of the buildup
//!
//! ```text
//! C_static(a, b) + dC_de(a, b, de) + dC_aR(a, b, daR) + dC_aL(a, b, daL) + dC_dr(a, b, dr)
//! ```
//!
//! becomes one (alpha, beta) table for the configuration: exact, since multilinear
//! interpolation is linear in each axis, and five lookups (two of them mirrored) become one.
//! The direct sum is kept as the reference the folded table is tested against.

use crate::model::controls::Controls;
use crate::model::database::{Database, Mirror, TermTable};
use crate::model::effects::ControlScales;
use crate::model::table::{Bounds, GridTable};

/// The static and control tables of a database, owned (the unfolded model keeps them).
#[derive(Debug, Clone)]
pub(crate) struct DirectTerms {
    pub(crate) static_: TermTable,
    pub(crate) elevator: TermTable,
    pub(crate) aileron_right: TermTable,
    pub(crate) rudder: TermTable,
    pub(crate) aileron_left: Mirror,
    pub(crate) rudder_positive: Mirror,
    pub(crate) controls: Controls,
    pub(crate) scales: ControlScales,
}

impl DirectTerms {
    pub(crate) fn view(&self) -> StaticControlSum<'_> {
        StaticControlSum {
            static_: &self.static_,
            elevator: &self.elevator,
            aileron_right: &self.aileron_right,
            rudder: &self.rudder,
            aileron_left: &self.aileron_left,
            rudder_positive: &self.rudder_positive,
            controls: self.controls,
            scales: self.scales,
        }
    }
}

/// The static and control terms of the buildup, summed directly from the tables.
pub(crate) struct StaticControlSum<'a> {
    pub(crate) static_: &'a TermTable,
    pub(crate) elevator: &'a TermTable,
    pub(crate) aileron_right: &'a TermTable,
    pub(crate) rudder: &'a TermTable,
    pub(crate) aileron_left: &'a Mirror,
    pub(crate) rudder_positive: &'a Mirror,
    pub(crate) controls: Controls,
    /// Effectiveness factors on the control increments (1 without effects).
    pub(crate) scales: ControlScales,
}

impl<'a> StaticControlSum<'a> {
    pub(crate) fn of(db: &'a Database, controls: Controls, scales: ControlScales) -> Self {
        StaticControlSum {
            static_: &db.static_,
            elevator: &db.elevator,
            aileron_right: &db.aileron_right,
            rudder: &db.rudder,
            aileron_left: &db.aileron_left,
            rudder_positive: &db.rudder_positive,
            controls,
            scales,
        }
    }

    /// C_static + dC_de + dC_aR + dC_aL (mirrored) + dC_dr (mirrored when positive) at
    /// (alpha, beta), added into `acc`.
    pub(crate) fn eval(&self, alpha: f64, beta: f64, bounds: Bounds, acc: &mut [f64; 6]) {
        let c = &self.controls;
        let k = &self.scales;
        self.static_.add_into(&[alpha, beta], bounds, 1.0, acc);
        self.elevator
            .add_into(&[alpha, beta, c.elevator], bounds, k.elevator, acc);
        self.aileron_right
            .add_into(&[alpha, beta, c.aileron_right], bounds, k.aileron, acc);
        add_mirrored(
            self.aileron_right,
            self.aileron_left,
            [alpha, beta, c.aileron_left],
            bounds,
            k.aileron,
            acc,
        );
        if c.rudder <= 0.0 {
            self.rudder
                .add_into(&[alpha, beta, c.rudder], bounds, k.rudder, acc);
        } else {
            add_mirrored(
                self.rudder,
                self.rudder_positive,
                [alpha, beta, c.rudder],
                bounds,
                k.rudder,
                acc,
            );
        }
    }
}

/// Adds `scale` S . T(mirrored inputs) into `acc`.
fn add_mirrored(
    t: &TermTable,
    m: &Mirror,
    x: [f64; 3],
    bounds: Bounds,
    scale: f64,
    acc: &mut [f64; 6],
) {
    let v = t.eval6(&m.map_inputs(x), bounds);
    for k in 0..6 {
        acc[k] += scale * m.signs[k] * v[k];
    }
}

/// Folds the static and control terms into one (alpha, beta) table, or `None` when the tables
/// do not share the static grid with a symmetric beta axis (then folding would not be exact).
/// Node by node: each control table is interpolated along its deflection axis at the fixed
/// deflection (the mirrored ones at the mirrored node, -beta_j = beta_(n-1-j)) and added to
/// the static node. This equals the direct sum evaluated at the nodes, which is what
/// `tests/model.rs` checks, at a small fraction of its cost.
pub(crate) fn fold_static_controls(d: &StaticControlSum, bounds: Bounds) -> Option<GridTable> {
    let grid = &d.static_.table.axes;
    let same_grid = |t: &TermTable| {
        t.table.ndim() == 3 && t.table.axes[0] == grid[0] && t.table.axes[1] == grid[1]
    };
    let beta = &grid[1].breakpoints;
    let symmetric = beta.iter().zip(beta.iter().rev()).all(|(a, b)| *a == -*b);
    let mirrors_ok = [d.aileron_left, d.rudder_positive]
        .iter()
        .all(|m| m.negate.contains(&1) && m.negate.iter().all(|&a| a == 1 || a == 2));
    if !(same_grid(d.elevator)
        && same_grid(d.aileron_right)
        && same_grid(d.rudder)
        && symmetric
        && mirrors_ok)
    {
        return None;
    }
    let (na, nb) = (grid[0].len(), grid[1].len());
    let mut values = d.static_.wide.values.clone();
    // Adds T(alpha_i, beta_j, x) (mirrored: S T(alpha_i, -beta_j, +-x)) at every node.
    let mut add = |t: &TermTable, x: f64, mirror: Option<&Mirror>, scale: f64| {
        let w = &t.wide;
        let x = match mirror {
            Some(m) if m.negate.contains(&2) => -x,
            _ => x,
        };
        let c = w.axes[2].locate(x, bounds);
        let s = w.strides();
        let signs = mirror.map_or([1.0; 6], |m| m.signs).map(|sg| sg * scale);
        let (s0, s1, s2) = (s[0], s[1], s[2]);
        for i in 0..na {
            for j in 0..nb {
                let jj = if mirror.is_some() { nb - 1 - j } else { j };
                let lo = (i * s0 + jj * s1 + c.index * s2) * 6;
                let hi = lo + s2 * 6;
                // Six-wide slices: the bounds are checked once per node, not per output.
                let (a, b) = (&w.values[lo..lo + 6], &w.values[hi..hi + 6]);
                let out = &mut values[(i * nb + j) * 6..(i * nb + j) * 6 + 6];
                for k in 0..6 {
                    out[k] += signs[k] * ((1.0 - c.frac) * a[k] + c.frac * b[k]);
                }
            }
        }
    };
    let (c, k) = (&d.controls, &d.scales);
    add(d.elevator, c.elevator, None, k.elevator);
    add(d.aileron_right, c.aileron_right, None, k.aileron);
    add(
        d.aileron_right,
        c.aileron_left,
        Some(d.aileron_left),
        k.aileron,
    );
    if c.rudder <= 0.0 {
        add(d.rudder, c.rudder, None, k.rudder);
    } else {
        add(d.rudder, c.rudder, Some(d.rudder_positive), k.rudder);
    }
    GridTable::new(
        "static+controls",
        d.static_.table.source.clone(),
        grid.clone(),
        crate::model::coeffs::BODY
            .iter()
            .map(|s| s.to_string())
            .collect(),
        values,
    )
    .ok()
}

//! One table axis: its breakpoints, the search for the cell an input falls in (with a
//! uniform-grid guess), and what a lookup does outside the breakpoints; and the union of
//! several axes' breakpoints, for locating an input once for tables that share it.

use crate::error::{Error, Result};

/// What a lookup does with an input outside the breakpoints.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Bounds {
    /// Continue the edge cell's linear variation (the thesis' choice).
    #[default]
    Extrapolate,
    /// Hold the input at the nearest breakpoint.
    Clamp,
}

/// One axis of a grid: a name and strictly increasing breakpoints (at least two).
#[derive(Debug, Clone, PartialEq)]
pub struct Axis {
    pub name: String,
    pub breakpoints: Vec<f64>,
    /// Cell search accelerator: `guess[k]` is the cell holding `x0 + k h`, with `h` at most the
    /// smallest breakpoint spacing, so a lookup starts at most a step or two from its cell.
    pub(super) guess: Vec<u16>,
    inv_h: f64,
}

/// The accelerator is skipped (plain binary search) for axes that would need more entries.
const MAX_GUESS_ENTRIES: usize = 4096;

/// Position of an input on an axis: the lower node of the cell used and the fraction across it.
/// The fraction lies in [0, 1] inside the table and outside it when extrapolating.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Cell {
    pub index: usize,
    pub frac: f64,
}

impl Axis {
    pub fn new(name: impl Into<String>, breakpoints: Vec<f64>) -> Result<Self> {
        let name = name.into();
        if breakpoints.len() < 2 {
            return Err(Error::Invalid(format!(
                "axis `{name}` needs at least two breakpoints, has {}",
                breakpoints.len()
            )));
        }
        if let Some(w) = breakpoints
            .windows(2)
            .find(|w| w[1].partial_cmp(&w[0]) != Some(std::cmp::Ordering::Greater))
        {
            return Err(Error::Invalid(format!(
                "axis `{name}`: breakpoints must increase strictly ({} then {})",
                w[0], w[1]
            )));
        }
        let n = breakpoints.len();
        let min_gap = breakpoints
            .windows(2)
            .map(|w| w[1] - w[0])
            .fold(f64::INFINITY, f64::min);
        let range = breakpoints[n - 1] - breakpoints[0];
        let entries = (range / min_gap).ceil() + 1.0;
        let (guess, inv_h) = if entries <= MAX_GUESS_ENTRIES as f64 && n <= u16::MAX as usize {
            let h = min_gap;
            let guess = (0..entries as usize)
                .map(|k| Self::binary_cell(&breakpoints, breakpoints[0] + k as f64 * h) as u16)
                .collect();
            (guess, 1.0 / h)
        } else {
            (Vec::new(), 0.0)
        };
        Ok(Axis {
            name,
            breakpoints,
            guess,
            inv_h,
        })
    }

    /// The cell index by binary search: breakpoints <= x among the interior ones.
    #[cold]
    #[inline(never)]
    pub(super) fn binary_cell(bp: &[f64], x: f64) -> usize {
        bp[1..bp.len() - 1].partition_point(|&b| b <= x)
    }

    pub fn len(&self) -> usize {
        self.breakpoints.len()
    }

    pub fn is_empty(&self) -> bool {
        self.breakpoints.is_empty()
    }

    pub fn min(&self) -> f64 {
        self.breakpoints[0]
    }

    pub fn max(&self) -> f64 {
        self.breakpoints[self.breakpoints.len() - 1]
    }

    /// Finds the cell for `x`. Edge cells serve for extrapolation. A NaN input gives a NaN
    /// fraction, which propagates into the result rather than being hidden.
    #[inline]
    pub fn locate(&self, x: f64, bounds: Bounds) -> Cell {
        let x = self.bounded(x, bounds);
        let index = self.cell_index(x);
        Cell {
            index,
            frac: self.fraction(x, index),
        }
    }

    /// The input a lookup uses: `x` itself when extrapolating, else held to the breakpoints
    /// (f64::clamp keeps NaN as NaN, as wanted).
    #[inline(always)]
    pub fn bounded(&self, x: f64, bounds: Bounds) -> f64 {
        match bounds {
            Bounds::Extrapolate => x,
            Bounds::Clamp => x.clamp(self.min(), self.max()),
        }
    }

    /// The cell of a bounded input: the number of interior breakpoints <= x (edge cells
    /// extrapolate). The ensemble kernel calls it lane by lane, so both paths pick the same
    /// cell.
    #[inline(always)]
    pub fn cell_index(&self, x: f64) -> usize {
        let bp = &self.breakpoints;
        let n = bp.len();
        if self.guess.is_empty() {
            Self::binary_cell(bp, x)
        } else if x.is_nan() || x <= bp[0] {
            0 // below the table, at its first breakpoint, or NaN
        } else {
            let k = (((x - bp[0]) * self.inv_h) as usize).min(self.guess.len() - 1);
            let mut i = self.guess[k] as usize;
            // The guess is exact up to rounding of k: settle it by comparison.
            while i > 0 && x < bp[i] {
                i -= 1;
            }
            while i + 2 < n && x >= bp[i + 1] {
                i += 1;
            }
            i
        }
    }

    /// The fraction of a bounded input across cell `index`. A division, not a multiply by a
    /// stored inverse: it keeps the result exact at nodes.
    #[inline(always)]
    pub fn fraction(&self, x: f64, index: usize) -> f64 {
        let bp = &self.breakpoints;
        (x - bp[index]) / (bp[index + 1] - bp[index])
    }
}

/// Several axes over the same variable (alpha in five tables, say) located with one search:
/// the cell of the union of their breakpoints determines each member's cell, so one search
/// and a table read per member replace a search per member. Results are identical to
/// [`Axis::locate`] on each member.
#[derive(Debug, Clone, PartialEq)]
pub struct AxisUnion<const M: usize> {
    union: Axis,
    /// `cells[u][m]`: member m's cell for inputs in union cell u.
    cells: Vec<[u16; M]>,
}

impl<const M: usize> AxisUnion<M> {
    pub fn new(members: [&Axis; M]) -> Result<Self> {
        let mut bps: Vec<f64> = members
            .iter()
            .flat_map(|a| a.breakpoints.iter().copied())
            .collect();
        bps.sort_by(f64::total_cmp);
        bps.dedup();
        let union = Axis::new("union", bps)?;
        let n = union.len();
        let cells = (0..n - 1)
            .map(|u| {
                members.map(|a| Axis::binary_cell(&a.breakpoints, union.breakpoints[u]) as u16)
            })
            .collect();
        Ok(AxisUnion { union, cells })
    }

    /// The cell of `x` on each member (which must be the axes given to [`AxisUnion::new`]).
    #[inline]
    pub fn locate(&self, x: f64, bounds: Bounds, members: [&Axis; M]) -> [Cell; M] {
        let row = self.member_cells(x);
        let mut out = [Cell {
            index: 0,
            frac: 0.0,
        }; M];
        for m in 0..M {
            let a = members[m];
            let i = row[m] as usize;
            out[m] = Cell {
                index: i,
                frac: a.fraction(a.bounded(x, bounds), i),
            };
        }
        out
    }

    /// Each member's cell index for `x` (unbounded: the union's cell only selects them).
    #[inline(always)]
    pub fn member_cells(&self, x: f64) -> &[u16; M] {
        &self.cells[self.union.cell_index(x)]
    }

    /// The union of the members' breakpoints, as one axis.
    #[inline(always)]
    pub fn union(&self) -> &Axis {
        &self.union
    }

    /// Member `m`'s cell for inputs in union cell `u`.
    #[inline(always)]
    pub fn member_cell(&self, u: usize, m: usize) -> usize {
        self.cells[u][m] as usize
    }
}

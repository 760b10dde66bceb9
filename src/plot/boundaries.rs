//! Predicted boundaries over a map (`spinx map --boundaries DIR`): the points and stable
//! stretches that `spinx boundaries` wrote (`explore::boundaries`), read back in the map's
//! coordinates, joined into curves, and the map's boundary cells held against them.

use std::collections::BTreeMap;
use std::path::Path;

use plotters::prelude::*;

use crate::error::{Error, Result};

/// A piece of a drawn curve: its two ends (map coordinates) and its object.
pub type Segment = ((f64, f64), (f64, f64), String);

/// Boundaries read back for one map: the curves' points and the stable stretches, on the
/// map's x and y.
#[derive(Debug, Clone, Default)]
pub struct MapBoundaries {
    /// (x, y, object, special, mode): the predicted points in the map's coordinates.
    pub points: Vec<(f64, f64, String, String, String)>,
    /// (over value, along from, along to, attractor): stable stretches.
    pub stretches: Vec<(f64, f64, f64, String)>,
    /// Whether the along key is the map's x (else its y).
    pub along_is_x: bool,
    /// Why some of the file's rows are drawn on every map (a filter column it lacks).
    pub warnings: Vec<String>,
}

impl MapBoundaries {
    /// How far along the along key a curve's point may be joined to the next over value's:
    /// three steps of the map's along axis (`xs` or `ys`, its lattice); infinite on an axis of
    /// one value. The curves drawn and the curves counted take it alike.
    pub fn reach(&self, xs: &[f64], ys: &[f64]) -> f64 {
        3.0 * crate::plot::style::min_spacing(if self.along_is_x { xs } else { ys })
    }

    /// The curves: the points of one (object, special, mode) joined across neighbouring over
    /// values (one grid step apart: the smallest spacing of the points' over values), each to
    /// the nearest point of the next value within `reach` along the along key.
    pub fn segments(&self, reach: f64) -> Vec<Segment> {
        let overs: Vec<f64> = self
            .points
            .iter()
            .map(|p| if self.along_is_x { p.1 } else { p.0 })
            .collect();
        let spacing = crate::plot::style::min_spacing(&overs);
        // (object, special, mode) -> over value (as an integer key) -> its (over, along) points.
        type ByOver = BTreeMap<i64, Vec<(f64, f64)>>;
        let mut by_kind: BTreeMap<(String, String, String), ByOver> = BTreeMap::new();
        for (x, y, obj, sp, mode) in &self.points {
            let (o, a) = if self.along_is_x { (*y, *x) } else { (*x, *y) };
            by_kind
                .entry((obj.clone(), sp.clone(), mode.clone()))
                .or_default()
                .entry((o * 1e9).round() as i64)
                .or_default()
                .push((o, a));
        }
        let mut out = Vec::new();
        for ((obj, _, _), rows) in &by_kind {
            let cols: Vec<&Vec<(f64, f64)>> = rows.values().collect();
            for w in cols.windows(2) {
                // Not across a gap: an over value where no such point was found.
                let gap = match (w[0].first(), w[1].first()) {
                    (Some(p), Some(q)) => q.0 - p.0,
                    _ => f64::INFINITY,
                };
                if gap > 1.5 * spacing {
                    continue;
                }
                for &(o0, a0) in w[0] {
                    let next = w[1]
                        .iter()
                        .min_by(|p, q| (p.1 - a0).abs().total_cmp(&(q.1 - a0).abs()));
                    if let Some(&(o1, a1)) = next.filter(|n| (n.1 - a0).abs() <= reach) {
                        let xy = |o: f64, a: f64| if self.along_is_x { (a, o) } else { (o, a) };
                        out.push((xy(o0, a0), xy(o1, a1), obj.clone()));
                    }
                }
            }
        }
        out
    }
}

/// Reads `dir/boundaries.csv` and `dir/stable.csv` for a map over `x` and `y` with `filters`
/// (column, value): rows whose column differs are left out; a filter on a column the files
/// lack is said in `warnings`.
pub fn read_for_map(
    dir: &Path,
    x: &str,
    y: &str,
    filters: &[(String, String)],
) -> Result<MapBoundaries> {
    let read = |name: &str| -> Result<(Vec<String>, Vec<Vec<String>>)> {
        let path = dir.join(name);
        let mut r = csv::Reader::from_path(&path).map_err(|e| {
            Error::input(
                &path,
                None,
                None,
                format!(
                    "{} (write it with spinx boundaries)",
                    crate::error::one_line(&e)
                ),
            )
        })?;
        let h: Vec<String> = r
            .headers()
            .map_err(|e| Error::input(&path, Some(1), None, e.to_string()))?
            .iter()
            .map(String::from)
            .collect();
        let rows = r
            .records()
            .enumerate()
            .map(|(i, rec)| {
                rec.map(|rec| rec.iter().map(String::from).collect())
                    .map_err(|e| Error::input(&path, Some(i + 2), None, e.to_string()))
            })
            .collect::<Result<Vec<Vec<String>>>>()?;
        Ok((h, rows))
    };
    let (bh, brows) = read("boundaries.csv")?;
    let (sh, srows) = read("stable.csv")?;
    let bpath = dir.join("boundaries.csv");
    let col = |h: &[String], name: &str| h.iter().position(|c| c == name);
    // The over and along keys are the two columns before `object` (the other grid axes come
    // before them); the map's x and y must be those two, in either order.
    let keys = col(&bh, "object")
        .filter(|&o| o >= 3)
        .map(|o| (bh[o - 2].clone(), bh[o - 1].clone()));
    let matches = keys
        .as_ref()
        .is_some_and(|(o, a)| (o == x && a == y) || (o == y && a == x));
    let (Some(cx), Some(cy), true) = (col(&bh, x), col(&bh, y), matches) else {
        return Err(Error::input(
            &bpath,
            Some(1),
            None,
            format!(
                "these boundaries are {} and not over the map's {x} and {y}: compute them \
                 with spinx boundaries --along and --over the map's two keys",
                keys.map_or("of no keys".to_owned(), |(o, a)| format!(
                    "along {a} over {o}"
                ))
            ),
        ));
    };
    let along_is_x = cx > cy;
    let over_key = if along_is_x { y } else { x };
    let mut warnings = Vec::new();
    let mut keep_b = Vec::new();
    for (k, _) in filters {
        if col(&bh, k).is_none() {
            warnings.push(format!(
                "{}: no column {k}: the boundaries of every {k} are drawn",
                bpath.display()
            ));
        }
    }
    let kept = |h: &[String], row: &[String]| {
        filters.iter().all(|(k, v)| match col(h, k) {
            None => true,
            Some(c) => {
                row[c] == *v
                    || matches!((row[c].parse::<f64>(), v.parse::<f64>()), (Ok(a), Ok(b)) if a == b)
            }
        })
    };
    let (co, cs, cm) = (col(&bh, "object"), col(&bh, "special"), col(&bh, "mode"));
    let (Some(co), Some(cs), Some(cm)) = (co, cs, cm) else {
        return Err(Error::input(
            &bpath,
            Some(1),
            None,
            "missing object, special or mode columns",
        ));
    };
    // The rows kept must be of one map: one case, one value of every other grid axis.
    let other_cols: Vec<usize> = (0..co.saturating_sub(2)).collect();
    let mut maps = std::collections::BTreeSet::new();
    for (i, r) in brows.iter().enumerate() {
        if !kept(&bh, r) {
            continue;
        }
        maps.insert(other_cols.iter().map(|&c| r[c].clone()).collect::<Vec<_>>());
        let px = crate::error::finite_cell(&bpath, i + 2, x, &r[cx])?;
        let py = crate::error::finite_cell(&bpath, i + 2, y, &r[cy])?;
        keep_b.push((px, py, r[co].clone(), r[cs].clone(), r[cm].clone()));
    }
    if maps.len() > 1 {
        warnings.push(format!(
            "{}: the rows kept are of {} maps (by {}): their curves are drawn and counted \
             together; filter by those columns (--filter COLUMN=VALUE) to keep one",
            bpath.display(),
            maps.len(),
            bh[..co.saturating_sub(2)].join(", ")
        ));
    }
    let spath = dir.join("stable.csv");
    let need = |name: &str| {
        col(&sh, name).ok_or_else(|| Error::input(&spath, Some(1), Some(name), "no such column"))
    };
    let (so, sf, st, sm, sobj, sret) = (
        need(over_key)?,
        need("from")?,
        need("to")?,
        need("mode")?,
        need("object")?,
        need("returns")?,
    );
    let mut stretches = Vec::new();
    for (i, r) in srows.iter().enumerate() {
        if !kept(&sh, r) {
            continue;
        }
        let f = |c: usize, name: &str| crate::error::finite_cell(&spath, i + 2, name, &r[c]);
        stretches.push((
            f(so, over_key)?,
            f(sf, "from")?,
            f(st, "to")?,
            format!("{} {} {}", r[sobj], r[sm], r[sret]),
        ));
    }
    Ok(MapBoundaries {
        points: keep_b,
        stretches,
        along_is_x,
        warnings,
    })
}

/// How a map's boundary cells stand against the predicted curves.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct Agreement {
    /// Cells of the finest grid whose runs disagree, or whose mode differs from a
    /// neighbour's.
    pub boundary_cells: usize,
    /// Of those, the cells within one cell of a predicted curve.
    pub near_curve: usize,
    /// Of the rest, those where two stable attractors coexist (a basin boundary: the launch
    /// decides).
    pub coexistence: usize,
    /// Of the rest, those past a torus bifurcation of a stable orbit, on its unstable side:
    /// there the oscillation goes on as a torus (quasi-periodic, phase-locked or chaotic)
    /// attractor, which the continuation of periodic orbits does not follow, and the
    /// boundary is where that attractor ends (a global bifurcation).
    pub beyond_torus: usize,
    /// The rest.
    pub unexplained: usize,
}

impl std::fmt::Display for Agreement {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let pct = |n: usize| 100.0 * n as f64 / self.boundary_cells.max(1) as f64;
        write!(
            f,
            "{} boundary cells: {} ({:.0}%) within one cell of a predicted curve, {} ({:.0}%) \
             where two stable attractors coexist (the launch decides), {} ({:.0}%) past a torus \
             bifurcation (the oscillation goes on as a torus), {} ({:.0}%) unexplained",
            self.boundary_cells,
            self.near_curve,
            pct(self.near_curve),
            self.coexistence,
            pct(self.coexistence),
            self.beyond_torus,
            pct(self.beyond_torus),
            self.unexplained,
            pct(self.unexplained)
        )
    }
}

/// Holds a map's cells against the boundaries. `grid` is the finest lattice: the x values,
/// the y values, and at each node (x index, y index) the modes of the cell drawn there
/// (None where no run covers it). A node is a boundary cell where its modes differ, or where
/// its most frequent mode differs from a 4-neighbour's; it is near a curve when a curve
/// passes through its cell or one of the eight around it.
pub fn agreement(
    xs: &[f64],
    ys: &[f64],
    modes: &dyn Fn(usize, usize) -> Option<Vec<String>>,
    all: &[MapBoundaries],
) -> Agreement {
    let (nx, ny) = (xs.len(), ys.len());
    let dx = |i: usize| cell_width(xs, i);
    let dy = |j: usize| cell_width(ys, j);
    let dominant = |v: &[String]| -> String {
        let mut c: BTreeMap<&str, usize> = BTreeMap::new();
        for m in v {
            *c.entry(m).or_default() += 1;
        }
        c.into_iter()
            .max_by_key(|(_, n)| *n)
            .map(|(m, _)| m.to_owned())
            .unwrap_or_default()
    };
    let cells: Vec<Vec<Option<(String, bool)>>> = (0..nx)
        .map(|i| {
            (0..ny)
                .map(|j| {
                    modes(i, j).map(|v| {
                        let mixed = v.iter().any(|m| *m != v[0]);
                        (dominant(&v), mixed)
                    })
                })
                .collect()
        })
        .collect();
    let reach_of = |b: &MapBoundaries| b.reach(xs, ys);
    let segments: Vec<Vec<Segment>> = all.iter().map(|b| b.segments(b.reach(xs, ys))).collect();
    let mut a = Agreement::default();
    for i in 0..nx {
        for j in 0..ny {
            let Some((m, mixed)) = &cells[i][j] else {
                continue;
            };
            let neighbour_differs =
                [(-1i64, 0i64), (1, 0), (0, -1), (0, 1)]
                    .iter()
                    .any(|(di, dj)| {
                        let (ii, jj) = (i as i64 + di, j as i64 + dj);
                        if ii < 0 || jj < 0 || ii >= nx as i64 || jj >= ny as i64 {
                            return false;
                        }
                        matches!(&cells[ii as usize][jj as usize], Some((n, _)) if n != m)
                    });
            if !(*mixed || neighbour_differs) {
                continue;
            }
            a.boundary_cells += 1;
            let (x, y) = (xs[i], ys[j]);
            let (hx, hy) = (1.5 * dx(i), 1.5 * dy(j));
            let inside = |p: (f64, f64)| (p.0 - x).abs() <= hx && (p.1 - y).abs() <= hy;
            let near = all.iter().zip(&segments).any(|(b, segs)| {
                b.points.iter().any(|p| inside((p.0, p.1)))
                    || segs.iter().any(|(p, q, _)| {
                        (0..=64).any(|k| {
                            let t = k as f64 / 64.0;
                            inside((p.0 + t * (q.0 - p.0), p.1 + t * (q.1 - p.1)))
                        })
                    })
            });
            if near {
                a.near_curve += 1;
                continue;
            }
            // Each output's view of the cell: its over and along values, the over cell width.
            let view = |b: &MapBoundaries| {
                if b.along_is_x {
                    (y, x, dy(j))
                } else {
                    (x, y, dx(i))
                }
            };
            // Two stable attractors here (two modes, or two orbits of one).
            let coexist = all.iter().any(|b| {
                let (o, al, wo) = view(b);
                b.stretches
                    .iter()
                    .filter(|s| (s.0 - o).abs() <= 0.5 * wo && s.1 <= al && al <= s.2)
                    .count()
                    >= 2
            });
            if coexist {
                a.coexistence += 1;
                continue;
            }
            // A torus point of this over value with a stable orbit's stretch ending at it on
            // the other side of the cell.
            let past_torus = all.iter().any(|b| {
                let (o, al, wo) = view(b);
                let tol = 2.0 * reach_of(b) / 3.0;
                b.points.iter().any(|p| {
                    let (po, pa) = if b.along_is_x { (p.1, p.0) } else { (p.0, p.1) };
                    p.3 == "torus"
                        && (po - o).abs() <= 0.5 * wo
                        && b.stretches.iter().any(|s| {
                            (s.0 - o).abs() <= 0.5 * wo
                                && s.3.starts_with("cycle")
                                && (((s.2 - pa).abs() <= tol && al > pa)
                                    || ((s.1 - pa).abs() <= tol && al < pa))
                        })
                })
            });
            if past_torus {
                a.beyond_torus += 1;
            } else {
                a.unexplained += 1;
            }
        }
    }
    a
}

/// The width of grid cell `i` of sorted values `v` (the spacing to its neighbours).
fn cell_width(v: &[f64], i: usize) -> f64 {
    let n = v.len();
    if n < 2 {
        return 1.0;
    }
    if i == 0 {
        v[1] - v[0]
    } else if i + 1 == n {
        v[n - 1] - v[n - 2]
    } else {
        0.5 * (v[i + 1] - v[i - 1])
    }
}

/// Draws the predicted boundaries on a map's chart: their curves (white under a dark line,
/// visible on every mode's colour, joined within `reach`: [`MapBoundaries::reach`]) and their
/// points.
pub fn draw_boundaries<DB: DrawingBackend>(
    chart: &mut ChartContext<
        DB,
        Cartesian2d<plotters::coord::types::RangedCoordf64, plotters::coord::types::RangedCoordf64>,
    >,
    b: &MapBoundaries,
    reach: f64,
) -> std::result::Result<(), Box<dyn std::error::Error>>
where
    DB::ErrorType: 'static,
{
    use crate::plot::style::{CYCLE_COLOR, SPIN_COLOR};
    let color = |object: &str| {
        if object == "cycle" {
            CYCLE_COLOR
        } else {
            SPIN_COLOR
        }
    };
    let segments = b.segments(reach);
    for width in [6, 3] {
        for (p, q, object) in &segments {
            let c = if width == 6 { WHITE } else { color(object) };
            chart.draw_series(std::iter::once(PathElement::new(
                vec![*p, *q],
                c.stroke_width(width),
            )))?;
        }
    }
    for (x, y, object, _, _) in &b.points {
        chart.draw_series(std::iter::once(Circle::new(
            (*x, *y),
            3,
            color(object).filled(),
        )))?;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Four cells in a row, modes a a b b: the two middle ones are boundary cells; a curve
    /// between them explains both; without it, a stretch overlap explains them.
    #[test]
    fn boundary_cells_are_counted_against_curves_and_bands() {
        let xs = [0.0, 1.0, 2.0, 3.0];
        let ys = [0.0];
        let modes = |i: usize, _j: usize| -> Option<Vec<String>> {
            Some(vec![if i < 2 { "a" } else { "b" }.to_owned()])
        };
        let mut b = MapBoundaries {
            along_is_x: true,
            ..Default::default()
        };
        assert_eq!(
            agreement(&xs, &ys, &modes, std::slice::from_ref(&b)),
            Agreement {
                boundary_cells: 2,
                near_curve: 0,
                coexistence: 0,
                beyond_torus: 0,
                unexplained: 2
            }
        );
        b.stretches = vec![
            (0.0, 0.0, 1.0, "steady a 0".into()),
            (0.0, 1.0, 3.0, "cycle b 1".into()),
        ];
        assert_eq!(
            agreement(&xs, &ys, &modes, std::slice::from_ref(&b)).coexistence,
            1
        );
        // A stable orbit up to a torus point at 0.2, the cells past it: beyond the torus.
        let torus = MapBoundaries {
            along_is_x: true,
            points: vec![(
                0.2,
                0.0,
                "cycle".into(),
                "torus".into(),
                "oscillatory".into(),
            )],
            stretches: vec![(0.0, 0.0, 0.0, "cycle oscillatory 1".into())],
            warnings: vec![],
        };
        let t = agreement(&xs, &ys, &modes, std::slice::from_ref(&torus));
        assert_eq!((t.near_curve, t.beyond_torus, t.unexplained), (1, 1, 0));
        b.points = vec![(1.5, 0.0, "steady".into(), "fold".into(), "a".into())];
        assert_eq!(
            agreement(&xs, &ys, &modes, std::slice::from_ref(&b)).near_curve,
            2
        );
    }
}

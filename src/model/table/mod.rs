//! N-dimensional gridded tables: load from long-format CSV, validate, interpolate.
//!
//! A table has breakpoints on each axis and several output coefficients at every grid node.
//! Interpolation is multilinear between breakpoints (bilinear in 2-D, trilinear in 3-D) and, as
//! in the thesis, linear extrapolation outside them; [`Bounds::Clamp`] holds each input at the
//! table edge instead.
//!
//! Values are stored node-major: `values[node * n_out + k]`, with nodes in row-major order
//! (last axis fastest), which is also the row order of the CSV files.

use std::path::{Path, PathBuf};

use crate::error::{Error, Result};

mod axis;
mod diagnose;

pub use axis::{Axis, AxisUnion, Bounds, Cell};
use diagnose::first_row_off_grid;

/// A gridded table of several output coefficients over N axes.
#[derive(Debug, Clone, PartialEq)]
pub struct GridTable {
    /// Short name of the table (its model term, e.g. `static`).
    pub name: String,
    /// File it was read from, for messages.
    pub source: PathBuf,
    pub axes: Vec<Axis>,
    pub outputs: Vec<String>,
    /// Node-major values: `values[node * outputs.len() + k]`.
    pub values: Vec<f64>,
    /// Stride of each axis in nodes (row-major, last axis fastest).
    strides: Vec<usize>,
}

impl GridTable {
    /// Builds a table from axes, output names and node-major values.
    pub fn new(
        name: impl Into<String>,
        source: impl Into<PathBuf>,
        axes: Vec<Axis>,
        outputs: Vec<String>,
        values: Vec<f64>,
    ) -> Result<Self> {
        let name = name.into();
        let nodes: usize = axes.iter().map(Axis::len).product();
        if axes.is_empty() || outputs.is_empty() || values.len() != nodes * outputs.len() {
            return Err(Error::Invalid(format!(
                "table `{name}`: {} values for {} nodes x {} outputs",
                values.len(),
                nodes,
                outputs.len()
            )));
        }
        if let Some(i) = values.iter().position(|v| !v.is_finite()) {
            return Err(Error::Invalid(format!(
                "table `{name}`: non-finite value at node {} output `{}`",
                i / outputs.len(),
                outputs[i % outputs.len()]
            )));
        }
        let mut strides = vec![1; axes.len()];
        for d in (0..axes.len().saturating_sub(1)).rev() {
            strides[d] = strides[d + 1] * axes[d + 1].len();
        }
        Ok(GridTable {
            name,
            source: source.into(),
            axes,
            outputs,
            values,
            strides,
        })
    }

    pub fn n_out(&self) -> usize {
        self.outputs.len()
    }

    pub fn ndim(&self) -> usize {
        self.axes.len()
    }

    pub fn strides(&self) -> &[usize] {
        &self.strides
    }

    /// Index of the output named `name`.
    pub fn output_index(&self, name: &str) -> Option<usize> {
        self.outputs.iter().position(|o| o == name)
    }

    /// Index of the axis named `name`.
    pub fn axis_index(&self, name: &str) -> Option<usize> {
        self.axes.iter().position(|a| a.name == name)
    }

    /// The output values at one grid node, given its per-axis indices.
    pub fn node(&self, idx: &[usize]) -> &[f64] {
        let flat: usize = idx.iter().zip(&self.strides).map(|(i, s)| i * s).sum();
        let k = self.n_out();
        &self.values[flat * k..flat * k + k]
    }

    /// Locates every input on its axis.
    pub fn locate(&self, x: &[f64], bounds: Bounds) -> Vec<Cell> {
        self.axes
            .iter()
            .zip(x)
            .map(|(a, &xi)| a.locate(xi, bounds))
            .collect()
    }

    /// Multilinear interpolation at `x` (one value per axis) into `out` (one per output).
    /// The generic reference: every specialised lookup is tested against it.
    pub fn interpolate(&self, x: &[f64], bounds: Bounds, out: &mut [f64]) {
        assert_eq!(
            x.len(),
            self.ndim(),
            "table `{}`: wrong input count",
            self.name
        );
        const STACK: usize = 8;
        if x.len() <= STACK {
            // No allocation for the usual few axes.
            let mut cells = [Cell {
                index: 0,
                frac: 0.0,
            }; STACK];
            for (c, (a, &xi)) in cells.iter_mut().zip(self.axes.iter().zip(x)) {
                *c = a.locate(xi, bounds);
            }
            self.interpolate_cells(&cells[..x.len()], out);
        } else {
            let cells = self.locate(x, bounds);
            self.interpolate_cells(&cells, out);
        }
    }

    /// Multilinear interpolation from located cells: the weighted sum over the 2^N corners.
    pub fn interpolate_cells(&self, cells: &[Cell], out: &mut [f64]) {
        let k = self.n_out();
        out[..k].fill(0.0);
        let base: usize = cells
            .iter()
            .zip(&self.strides)
            .map(|(c, s)| c.index * s)
            .sum();
        for corner in 0..(1usize << cells.len()) {
            let mut weight = 1.0;
            let mut flat = base;
            for (d, c) in cells.iter().enumerate() {
                if corner >> d & 1 == 1 {
                    weight *= c.frac;
                    flat += self.strides[d];
                } else {
                    weight *= 1.0 - c.frac;
                }
            }
            let node = &self.values[flat * k..flat * k + k];
            for (o, v) in out[..k].iter_mut().zip(node) {
                *o += weight * v;
            }
        }
    }

    /// Convenience: interpolate and return a vector.
    pub fn eval(&self, x: &[f64], bounds: Bounds) -> Vec<f64> {
        let mut out = vec![0.0; self.n_out()];
        self.interpolate(x, bounds, &mut out);
        out
    }

    /// The table with axis `axis` removed by interpolating along it at the fixed value `x`.
    /// Exact: multilinear interpolation of the result equals that of the original with the
    /// axis held at `x`, because the interpolation is linear in each axis separately.
    pub fn fix_axis(&self, axis: usize, x: f64, bounds: Bounds) -> Result<GridTable> {
        let cell = self.axes[axis].locate(x, bounds);
        let mut axes = self.axes.clone();
        axes.remove(axis);
        let k = self.n_out();
        let nodes: usize = axes.iter().map(Axis::len).product();
        let mut values = Vec::with_capacity(nodes * k);
        let mut idx = vec![0usize; self.ndim()];
        let dims: Vec<usize> = axes.iter().map(Axis::len).collect();
        let mut sub = vec![0usize; axes.len()];
        for _ in 0..nodes {
            // Map sub-index (without `axis`) to the full index.
            let mut j = 0;
            for (d, slot) in idx.iter_mut().enumerate() {
                if d != axis {
                    *slot = sub[j];
                    j += 1;
                }
            }
            idx[axis] = cell.index;
            let lo = self.node(&idx).to_vec();
            idx[axis] = cell.index + 1;
            let hi = self.node(&idx);
            for (a, b) in lo.iter().zip(hi) {
                values.push(a + cell.frac * (b - a));
            }
            // Increment the row-major counter.
            for d in (0..sub.len()).rev() {
                sub[d] += 1;
                if sub[d] < dims[d] {
                    break;
                }
                sub[d] = 0;
            }
        }
        GridTable::new(
            self.name.clone(),
            self.source.clone(),
            axes,
            self.outputs.clone(),
            values,
        )
    }

    /// Visits every node with its per-axis indices, allowing its values to be rewritten.
    pub fn for_each_node_mut(&mut self, mut f: impl FnMut(&[usize], &mut [f64])) {
        let dims: Vec<usize> = self.axes.iter().map(Axis::len).collect();
        let k = self.n_out();
        let mut idx = vec![0usize; dims.len()];
        for chunk in self.values.chunks_mut(k) {
            f(&idx, chunk);
            for d in (0..dims.len()).rev() {
                idx[d] += 1;
                if idx[d] < dims[d] {
                    break;
                }
                idx[d] = 0;
            }
        }
    }

    /// Reads a long-format CSV: one row per node, the axis columns (slowest-varying first)
    /// then the outputs, rows in row-major order. Columns are found by name, so extra columns
    /// are ignored; everything else that is wrong is an error naming the file, line and column.
    pub fn from_csv(
        name: &str,
        path: &Path,
        axis_names: &[String],
        output_names: &[String],
    ) -> Result<GridTable> {
        let text = std::fs::read_to_string(path).map_err(|e| Error::io(path, e))?;
        Self::from_csv_str(name, path, &text, axis_names, output_names)
    }

    /// [`GridTable::from_csv`] on text already read; `path` is only used in messages.
    pub fn from_csv_str(
        name: &str,
        path: &Path,
        text: &str,
        axis_names: &[String],
        output_names: &[String],
    ) -> Result<GridTable> {
        let mut reader = csv::ReaderBuilder::new()
            .has_headers(true)
            .trim(csv::Trim::All)
            .from_reader(text.as_bytes());
        let header = reader
            .headers()
            .map_err(|e| Error::input(path, Some(1), None, format!("unreadable header: {e}")))?
            .clone();
        let column = |want: &String| -> Result<usize> {
            header.iter().position(|h| h == want).ok_or_else(|| {
                Error::input(
                    path,
                    Some(1),
                    Some(want),
                    format!(
                        "missing column (header has: {})",
                        header.iter().collect::<Vec<_>>().join(", ")
                    ),
                )
            })
        };
        let axis_cols = axis_names.iter().map(column).collect::<Result<Vec<_>>>()?;
        let out_cols = output_names
            .iter()
            .map(column)
            .collect::<Result<Vec<_>>>()?;

        // Parse every row; remember its line for messages.
        let mut rows: Vec<(usize, Vec<f64>)> = Vec::new();
        for record in reader.records() {
            let record = record.map_err(|e| {
                let line = e.position().map(|p| p.line() as usize);
                Error::input(path, line, None, format!("malformed row: {e}"))
            })?;
            let line = record.position().map_or(0, |p| p.line() as usize);
            if record.len() != header.len() {
                return Err(Error::input(
                    path,
                    Some(line),
                    None,
                    format!(
                        "row has {} fields, header has {}",
                        record.len(),
                        header.len()
                    ),
                ));
            }
            let mut row = Vec::with_capacity(axis_cols.len() + out_cols.len());
            for (&col, cname) in axis_cols
                .iter()
                .chain(&out_cols)
                .zip(axis_names.iter().chain(output_names))
            {
                let cell = &record[col];
                let v: f64 = cell.parse().map_err(|_| {
                    Error::input(
                        path,
                        Some(line),
                        Some(cname),
                        format!("not a number: {cell:?}"),
                    )
                })?;
                if !v.is_finite() {
                    return Err(Error::input(
                        path,
                        Some(line),
                        Some(cname),
                        format!("non-finite value {cell:?}"),
                    ));
                }
                row.push(v);
            }
            rows.push((line, row));
        }
        if rows.is_empty() {
            return Err(Error::input(path, None, None, "no data rows"));
        }

        // A row off the grid (a mistyped breakpoint, a row missing or doubled) would show only
        // far below, as a breakpoint out of order or a ragged grid: name its own line.
        if let Some((line, d, found, want)) = first_row_off_grid(&rows, axis_names.len()) {
            return Err(Error::input(
                path,
                Some(line),
                Some(&axis_names[d]),
                format!(
                    "{found} where the grid's next row has {want} (a mistyped breakpoint, or a \
                     row missing or doubled before this line)"
                ),
            ));
        }

        // Breakpoints of each axis, in order of first appearance; must increase strictly.
        let mut axes = Vec::with_capacity(axis_names.len());
        for (d, aname) in axis_names.iter().enumerate() {
            let mut bps: Vec<f64> = Vec::new();
            let mut first_line = Vec::new();
            for (line, row) in &rows {
                if !bps.contains(&row[d]) {
                    bps.push(row[d]);
                    first_line.push(*line);
                }
            }
            if let Some(i) = (1..bps.len()).find(|&i| bps[i] <= bps[i - 1]) {
                return Err(Error::input(
                    path,
                    Some(first_line[i]),
                    Some(aname),
                    format!(
                        "breakpoints not increasing: {} appears after {} (rows must be in \
                         grid order, slowest axis first)",
                        bps[i],
                        bps[i - 1]
                    ),
                ));
            }
            if bps.len() < 2 {
                return Err(Error::input(
                    path,
                    None,
                    Some(aname),
                    format!("axis needs at least two breakpoints, found {}", bps.len()),
                ));
            }
            axes.push(
                Axis::new(aname.clone(), bps)
                    .map_err(|e| Error::input(path, None, Some(aname), e.to_string()))?,
            );
        }
        let nodes: usize = axes.iter().map(Axis::len).product();
        if rows.len() != nodes {
            let dims: Vec<String> = axes.iter().map(|a| a.len().to_string()).collect();
            return Err(Error::input(
                path,
                None,
                None,
                format!(
                    "incomplete or ragged grid: {} rows, but the breakpoints ({}) need {}",
                    rows.len(),
                    dims.join(" x "),
                    nodes
                ),
            ));
        }
        // Each row must be the node that row-major order puts there.
        let mut idx = vec![0usize; axes.len()];
        let mut values = Vec::with_capacity(nodes * out_cols.len());
        for (line, row) in &rows {
            for (d, axis) in axes.iter().enumerate() {
                if row[d] != axis.breakpoints[idx[d]] {
                    return Err(Error::input(
                        path,
                        Some(*line),
                        Some(&axis.name),
                        format!(
                            "expected {} here for a complete grid in row-major order, found {} \
                             (a missing, duplicate or misplaced grid point)",
                            axis.breakpoints[idx[d]], row[d]
                        ),
                    ));
                }
            }
            values.extend_from_slice(&row[axes.len()..]);
            for d in (0..axes.len()).rev() {
                idx[d] += 1;
                if idx[d] < axes[d].len() {
                    break;
                }
                idx[d] = 0;
            }
        }
        GridTable::new(name, path, axes, output_names.to_vec(), values)
    }

    /// Writes the table as long-format CSV (the layout [`GridTable::from_csv`] reads), with
    /// shortest round-trip formatting so no precision is lost.
    pub fn to_csv(&self, w: impl std::io::Write) -> std::io::Result<()> {
        let mut w = csv::Writer::from_writer(w);
        let header: Vec<&str> = self
            .axes
            .iter()
            .map(|a| a.name.as_str())
            .chain(self.outputs.iter().map(String::as_str))
            .collect();
        w.write_record(&header)?;
        let dims: Vec<usize> = self.axes.iter().map(Axis::len).collect();
        let mut idx = vec![0usize; dims.len()];
        let k = self.n_out();
        for chunk in self.values.chunks(k) {
            let rec: Vec<String> = idx
                .iter()
                .zip(&self.axes)
                .map(|(&i, a)| format!("{}", a.breakpoints[i]))
                .chain(chunk.iter().map(|v| format!("{v}")))
                .collect();
            w.write_record(&rec)?;
            for d in (0..dims.len()).rev() {
                idx[d] += 1;
                if idx[d] < dims[d] {
                    break;
                }
                idx[d] = 0;
            }
        }
        w.flush()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn axis(name: &str, bp: &[f64]) -> Axis {
        Axis::new(name, bp.to_vec()).unwrap()
    }

    #[test]
    fn locate_inside_edges_and_outside() {
        let a = axis("x", &[0.0, 1.0, 3.0]);
        let c = a.locate(2.0, Bounds::Extrapolate);
        assert_eq!((c.index, c.frac), (1, 0.5));
        assert_eq!(a.locate(0.0, Bounds::Extrapolate).index, 0);
        let top = a.locate(3.0, Bounds::Extrapolate);
        assert_eq!((top.index, top.frac), (1, 1.0));
        let below = a.locate(-1.0, Bounds::Extrapolate);
        assert_eq!((below.index, below.frac), (0, -1.0));
        let above = a.locate(5.0, Bounds::Extrapolate);
        assert_eq!((above.index, above.frac), (1, 2.0));
        let clamped = a.locate(5.0, Bounds::Clamp);
        assert_eq!((clamped.index, clamped.frac), (1, 1.0));
        assert!(a.locate(f64::NAN, Bounds::Extrapolate).frac.is_nan());
    }

    #[test]
    fn accelerated_search_equals_binary_search() {
        let a = axis("x", &[-5.0, 0.0, 2.0, 4.0, 6.0, 8.0, 9.0, 10.0, 11.0, 85.0]);
        assert!(!a.guess.is_empty());
        let mut x = -20.0;
        while x < 100.0 {
            let want = Axis::binary_cell(&a.breakpoints, x);
            assert_eq!(a.locate(x, Bounds::Extrapolate).index, want, "x = {x}");
            x += 0.0137;
        }
        for &b in &a.breakpoints {
            for x in [b, b.next_down(), b.next_up()] {
                let want = Axis::binary_cell(&a.breakpoints, x);
                assert_eq!(a.locate(x, Bounds::Extrapolate).index, want, "x = {x}");
            }
        }
    }

    #[test]
    fn union_search_equals_separate_searches() {
        let a = axis("a", &[-5.0, 0.0, 2.0, 4.0, 10.0, 85.0]);
        let b = axis("b", &[-30.0, -10.0, 0.0, 3.0, 50.0]);
        let c = axis("c", &[0.0, 45.0, 90.0]);
        let u = AxisUnion::new([&a, &b, &c]).unwrap();
        for bounds in [Bounds::Extrapolate, Bounds::Clamp] {
            let mut x = -40.0;
            while x < 100.0 {
                let got = u.locate(x, bounds, [&a, &b, &c]);
                for (m, ax) in [&a, &b, &c].into_iter().enumerate() {
                    assert_eq!(got[m], ax.locate(x, bounds), "x = {x}, member {m}");
                }
                x += 0.25;
            }
        }
    }

    #[test]
    fn fix_axis_equals_full_interpolation() {
        let axes = vec![axis("a", &[0.0, 1.0, 2.0]), axis("b", &[-1.0, 0.5, 1.0])];
        let values: Vec<f64> = (0..9).map(|i| (i * i) as f64 * 0.37 - 1.0).collect();
        let t = GridTable::new("t", "mem", axes, vec!["c".into()], values).unwrap();
        let fixed = t.fix_axis(1, 0.7, Bounds::Extrapolate).unwrap();
        for &a in &[-0.5, 0.3, 1.5, 2.7] {
            let full = t.eval(&[a, 0.7], Bounds::Extrapolate)[0];
            let part = fixed.eval(&[a], Bounds::Extrapolate)[0];
            assert!((full - part).abs() < 1e-12, "{full} vs {part}");
        }
    }

    #[test]
    fn csv_round_trip() {
        let axes = vec![axis("a", &[0.0, 1.0]), axis("b", &[-1.0, 0.5, 1.0])];
        let values: Vec<f64> = (0..12).map(|i| i as f64 / 7.0).collect();
        let t = GridTable::new("t", "mem", axes, vec!["c1".into(), "c2".into()], values).unwrap();
        let mut buf = Vec::new();
        t.to_csv(&mut buf).unwrap();
        let text = String::from_utf8(buf).unwrap();
        let back = GridTable::from_csv_str(
            "t",
            Path::new("mem"),
            &text,
            &["a".into(), "b".into()],
            &["c1".into(), "c2".into()],
        )
        .unwrap();
        assert_eq!(back.values, t.values);
        assert_eq!(back.axes, t.axes);
    }
}

//! What is wrong with rows that do not form a grid: the first row that leaves the grid the
//! other rows agree on, so that an error names the line that was edited, not a line far below
//! where the damage first shows.

/// The first row that is not the grid's next node, as (line, axis, value found, value the grid
/// needs there), when the rows fail to form a full grid. The grid is the one most rows agree
/// on: on each axis, the values that appear at least half as often as the most common one
/// (a mistyped value appears once or a few times). None when no value is rare and the count
/// is right (the rows then form a grid, perhaps out of order), or when no grid can be made
/// out: the other checks say what is wrong then.
pub(super) fn first_row_off_grid(
    rows: &[(usize, Vec<f64>)],
    ndim: usize,
) -> Option<(usize, usize, f64, f64)> {
    let mut grid: Vec<Vec<f64>> = Vec::with_capacity(ndim);
    let mut rare = false;
    for d in 0..ndim {
        let mut counts: Vec<(f64, usize)> = Vec::new();
        for (_, r) in rows {
            match counts.iter_mut().find(|(v, _)| *v == r[d]) {
                Some(c) => c.1 += 1,
                None => counts.push((r[d], 1)),
            }
        }
        let most = counts.iter().map(|c| c.1).max()?;
        let mut vals: Vec<f64> = counts
            .iter()
            .filter(|c| 2 * c.1 >= most)
            .map(|c| c.0)
            .collect();
        rare |= vals.len() < counts.len();
        vals.sort_by(f64::total_cmp);
        grid.push(vals);
    }
    let nodes: usize = grid.iter().map(Vec::len).product();
    // Every value common and the count right: the rows may be out of order, which the
    // breakpoint check words better.
    if !rare && nodes == rows.len() {
        return None;
    }
    for (i, (line, r)) in rows.iter().enumerate() {
        if i >= nodes {
            return None;
        }
        let want = node(&grid, i);
        if let Some(d) = (0..ndim).find(|&d| r[d] != want[d]) {
            return Some((*line, d, r[d], want[d]));
        }
    }
    None
}

/// Node `i` of a grid in row-major order (last axis fastest).
fn node(grid: &[Vec<f64>], mut i: usize) -> Vec<f64> {
    let mut out = vec![0.0; grid.len()];
    for d in (0..grid.len()).rev() {
        out[d] = grid[d][i % grid[d].len()];
        i /= grid[d].len();
    }
    out
}

//! Property tests of the N-D table lookup on tables the tests build themselves.

use proptest::prelude::*;
use spinx::model::table::{Axis, Bounds, GridTable};

/// Strictly increasing breakpoints: a start and positive gaps.
fn breakpoints(max_len: usize) -> impl Strategy<Value = Vec<f64>> {
    (
        -50.0..50.0f64,
        prop::collection::vec(0.5..20.0f64, 1..max_len),
    )
        .prop_map(|(x0, gaps)| {
            let mut v = vec![x0];
            for g in gaps {
                let last = *v.last().unwrap();
                v.push(last + g);
            }
            v
        })
}

/// Builds a table over `axes` whose nodes hold f(node) for each of two outputs.
fn table(axes: Vec<Vec<f64>>, f: impl Fn(&[f64], usize) -> f64) -> GridTable {
    let axes: Vec<Axis> = axes
        .into_iter()
        .enumerate()
        .map(|(i, b)| Axis::new(format!("x{i}"), b).unwrap())
        .collect();
    let dims: Vec<usize> = axes.iter().map(Axis::len).collect();
    let nodes: usize = dims.iter().product();
    let mut values = Vec::new();
    let mut idx = vec![0; dims.len()];
    for _ in 0..nodes {
        let x: Vec<f64> = idx
            .iter()
            .zip(&axes)
            .map(|(&i, a)| a.breakpoints[i])
            .collect();
        values.push(f(&x, 0));
        values.push(f(&x, 1));
        for d in (0..dims.len()).rev() {
            idx[d] += 1;
            if idx[d] < dims[d] {
                break;
            }
            idx[d] = 0;
        }
    }
    GridTable::new("t", "test", axes, vec!["a".into(), "b".into()], values).unwrap()
}

/// A multilinear function: a sum over the subsets of the axes present.
fn ml(c: &[f64; 8], x: &[f64]) -> f64 {
    (0..(1usize << x.len()))
        .map(|s| {
            c[s] * (0..x.len())
                .filter(|d| s >> d & 1 == 1)
                .map(|d| x[d])
                .product::<f64>()
        })
        .sum()
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(200))]

    #[test]
    fn exact_at_every_node(bp0 in breakpoints(6), bp1 in breakpoints(6), seed in 0u64..1000) {
        let f = |x: &[f64], k: usize| (x[0] * 1.3 + x[1] * 0.7 + seed as f64 + k as f64).sin();
        let t = table(vec![bp0.clone(), bp1.clone()], f);
        for &a in &bp0 {
            for &b in &bp1 {
                let v = t.eval(&[a, b], Bounds::Extrapolate);
                prop_assert_eq!(v[0], f(&[a, b], 0));
                prop_assert_eq!(v[1], f(&[a, b], 1));
            }
        }
    }

    #[test]
    fn reproduces_multilinear_functions_inside_and_outside(
        bp in prop::collection::vec(breakpoints(5), 1..=3),
        c in prop::array::uniform8(-3.0..3.0f64),
        u in prop::collection::vec(-0.5..1.5f64, 3),
    ) {
        let t = table(bp.clone(), |x, k| ml(&c, x) * (1.0 + k as f64));
        // Points from half a table-width below to half above the breakpoint range.
        let x: Vec<f64> = bp.iter().zip(&u).map(|(b, u)| {
            let (lo, hi) = (b[0], *b.last().unwrap());
            lo + u * (hi - lo)
        }).collect();
        let got = t.eval(&x, Bounds::Extrapolate);
        let want = ml(&c, &x);
        let scale = 1.0 + want.abs() + x.iter().map(|v| v.abs()).fold(0.0, f64::max).powi(3);
        prop_assert!((got[0] - want).abs() < 1e-9 * scale, "{} vs {}", got[0], want);
        prop_assert!((got[1] - 2.0 * want).abs() < 2e-9 * scale);
    }

    #[test]
    fn continuous_across_cells(
        bp0 in breakpoints(6),
        bp1 in breakpoints(6),
        seed in 0u64..1000,
        j in 0usize..6,
        u in 0.0..1.0f64,
    ) {
        let f = |x: &[f64], k: usize| (x[0] * 0.9 - x[1] * 1.7 + seed as f64 + k as f64).cos();
        let t = table(vec![bp0.clone(), bp1.clone()], f);
        // Across an interior breakpoint of axis 0, anywhere along axis 1.
        let i = j % bp0.len();
        let b = bp1[0] + u * (bp1[bp1.len() - 1] - bp1[0]);
        let eps = 1e-9;
        let lo = t.eval(&[bp0[i] - eps, b], Bounds::Extrapolate);
        let hi = t.eval(&[bp0[i] + eps, b], Bounds::Extrapolate);
        // Node values lie in [-1, 1] and gaps are >= 0.5, so slopes are below 4.
        prop_assert!((lo[0] - hi[0]).abs() < 8.0 * eps + 1e-12);
        prop_assert!((lo[1] - hi[1]).abs() < 8.0 * eps + 1e-12);
    }

    #[test]
    fn clamp_holds_inputs_at_the_edges(bp0 in breakpoints(5), bp1 in breakpoints(5), d in 0.1..100.0f64) {
        let f = |x: &[f64], k: usize| x[0] * 0.3 - x[1] * (1.0 + k as f64);
        let t = table(vec![bp0.clone(), bp1.clone()], f);
        let (a_hi, b_lo) = (*bp0.last().unwrap(), bp1[0]);
        let edge = t.eval(&[a_hi, b_lo], Bounds::Clamp);
        let out = t.eval(&[a_hi + d, b_lo - d], Bounds::Clamp);
        prop_assert_eq!(edge, out);
    }
}

//! The aerodynamic buildup on the GTM database, checked against calculations the test does
//! itself from the raw CSV rows, and the model's identities (mirrors, CG transfer, folding,
//! new lookup).

mod common;

use std::collections::HashMap;

use spinx::model::aero::{AeroModel, AeroOptions, AeroState, Controls};
use spinx::model::airframe::{Cg, Preset};
use spinx::model::blending::Method;
use spinx::model::table::Bounds;

/// A raw CSV table: axis columns, output columns, rows keyed by their axis values.
struct Raw {
    axes: Vec<Vec<f64>>,
    rows: HashMap<Vec<u64>, Vec<f64>>,
    outputs: Vec<String>,
}

fn key(x: &[f64]) -> Vec<u64> {
    x.iter().map(|v| v.to_bits()).collect()
}

fn raw(file: &str, n_axes: usize) -> Raw {
    let path = common::gtm_dir().join("tables").join(file);
    let mut r = csv::Reader::from_path(&path).unwrap();
    let outputs = r
        .headers()
        .unwrap()
        .iter()
        .skip(n_axes)
        .map(String::from)
        .collect();
    let mut axes = vec![Vec::<f64>::new(); n_axes];
    let mut rows = HashMap::new();
    for rec in r.records() {
        let v: Vec<f64> = rec.unwrap().iter().map(|c| c.parse().unwrap()).collect();
        for d in 0..n_axes {
            if !axes[d].contains(&v[d]) {
                axes[d].push(v[d]);
            }
        }
        rows.insert(key(&v[..n_axes]), v[n_axes..].to_vec());
    }
    for a in &mut axes {
        a.sort_by(|x, y| x.partial_cmp(y).unwrap());
    }
    Raw {
        axes,
        rows,
        outputs,
    }
}

impl Raw {
    /// Multilinear interpolation, written independently: bracket each input (edge cells
    /// extrapolate), then sum the corners with their weights, recursively over the axes.
    fn at(&self, x: &[f64]) -> HashMap<String, f64> {
        let mut brackets = Vec::new();
        for (d, &xi) in x.iter().enumerate() {
            let a = &self.axes[d];
            let mut i = 0;
            while i + 2 < a.len() && xi >= a[i + 1] {
                i += 1;
            }
            let w = (xi - a[i]) / (a[i + 1] - a[i]);
            brackets.push([(a[i], 1.0 - w), (a[i + 1], w)]);
        }
        let mut sum = vec![0.0; self.outputs.len()];
        self.corners(&brackets, 0, &mut Vec::new(), 1.0, &mut sum);
        self.outputs.iter().cloned().zip(sum).collect()
    }

    fn corners(
        &self,
        b: &[[(f64, f64); 2]],
        d: usize,
        node: &mut Vec<f64>,
        w: f64,
        sum: &mut [f64],
    ) {
        if d == b.len() {
            let v = &self.rows[&key(node)];
            for (s, x) in sum.iter_mut().zip(v) {
                *s += w * x;
            }
            return;
        }
        for &(x, wx) in &b[d] {
            node.push(x);
            self.corners(b, d + 1, node, w * wx, sum);
            node.pop();
        }
    }
}

/// (alpha, beta, p, q, r deg/s, V, rudder, aileron L, aileron R, elevator)
type State = (f64, f64, f64, f64, f64, f64, f64, f64, f64, f64);

const NAMES: [&str; 6] = spinx::model::coeffs::BODY;
const S: [f64; 6] = [1.0, -1.0, 1.0, -1.0, 1.0, -1.0];

fn add(acc: &mut [f64; 6], m: &HashMap<String, f64>, sign: &[f64; 6]) {
    for (k, n) in NAMES.iter().enumerate() {
        if let Some(v) = m.get(*n) {
            acc[k] += sign[k] * v;
        }
    }
}

#[test]
fn buildup_matches_interpolation_of_the_raw_rows() {
    let Some(db) = common::gtm() else { return };
    let stat = raw("static.csv", 2);
    let elev = raw("elevator.csv", 4);
    let ail = raw("aileron_right.csv", 3);
    let rud = raw("rudder.csv", 3);
    let roll = raw("roll_osc.csv", 2);
    let pitch = raw("pitch_osc.csv", 2);
    let yaw = raw("yaw_osc.csv", 2);
    let rot = raw("rotary.csv", 3);
    let airframe = Preset::M2s2.airframe();
    let (b, c) = (airframe.geometry.b_ft, airframe.geometry.cbar_ft);
    // (alpha, beta, p, q, r deg/s, V, rudder, aileron L, aileron R, elevator)
    let states: [State; 4] = [
        (
            37.0, -7.0, 50.0, -10.0, -120.0, 62.0, 30.0, -20.0, 15.0, -12.0,
        ),
        (
            52.5, 3.3, -200.0, 40.0, -250.0, 58.0, -25.0, 10.0, -10.0, 5.0,
        ),
        (12.2, 0.0, 5.0, 2.0, 30.0, 90.0, 0.0, 0.0, 0.0, 0.0),
        (70.0, 21.0, 300.0, -60.0, 150.0, 45.0, 12.0, 7.0, -3.0, 18.0),
    ];
    for method in [Method::Dir, Method::Foo] {
        for &(a, be, p, q, r, v, dr, dal, dar, de) in &states {
            let ctl = Controls {
                rudder: dr,
                aileron_left: dal,
                aileron_right: dar,
                elevator: de,
            };
            let opts = AeroOptions {
                method,
                ..AeroOptions::default()
            };
            let model = AeroModel::new(db, opts, ctl, &airframe).unwrap();
            let (pr, qr, rr) = (p.to_radians(), q.to_radians(), r.to_radians());
            let out = model.eval(&AeroState::from_angles(a, be, pr, qr, rr, v));

            // The split, by the formulas of MODEL.md section 4.
            let (sa, ca) = a.to_radians().sin_cos();
            let (sb, cb) = be.to_radians().sin_cos();
            let omega = if method == Method::Dir {
                pr * ca * cb + qr * sb + rr * sa * cb
            } else {
                0.0
            };
            let kb = b / (2.0 * v);
            let kc = c / (2.0 * v);
            let (po, qo, ro) = (
                (pr - omega * ca * cb) * kb,
                (qr - omega * sb) * kc,
                (rr - omega * sa * cb) * kb,
            );
            let mut want = [0.0; 6];
            let one = [1.0; 6];
            add(&mut want, &stat.at(&[a, be]), &one);
            add(&mut want, &elev.at(&[a, be, 0.0, de]), &one);
            add(&mut want, &ail.at(&[a, be, dar]), &one);
            add(&mut want, &ail.at(&[a, -be, dal]), &S);
            if dr <= 0.0 {
                add(&mut want, &rud.at(&[a, be, dr]), &one);
            } else {
                add(&mut want, &rud.at(&[a, -be, -dr]), &S);
            }
            add(&mut want, &roll.at(&[a, po]), &one);
            add(&mut want, &pitch.at(&[a, qo]), &one);
            add(&mut want, &yaw.at(&[a, ro]), &one);
            add(&mut want, &rot.at(&[a, omega * kb, be]), &one);
            // CG transfer by hand: M_cg = M_ref - dr x F.
            let d = [
                -(airframe.cg.x - 25.0) / 100.0 * c,
                airframe.cg.y / 100.0 * c,
                airframe.cg.z / 100.0 * c,
            ];
            let f = [want[0], want[1], want[2]];
            want[3] -= (d[1] * f[2] - d[2] * f[1]) / b;
            want[4] -= (d[2] * f[0] - d[0] * f[2]) / c;
            want[5] -= (d[0] * f[1] - d[1] * f[0]) / b;
            for k in 0..6 {
                assert!(
                    (out.coeffs[k] - want[k]).abs() < 1e-12,
                    "{method} alpha {a}: {} = {} vs {}",
                    NAMES[k],
                    out.coeffs[k],
                    want[k]
                );
            }
            assert!((out.omega_ss_hat - omega * kb).abs() < 1e-14);
        }
    }
}

#[test]
fn left_aileron_and_positive_rudder_are_mirror_images() {
    let Some(db) = common::gtm() else { return };
    let af = Preset::Target.airframe(); // CG at the reference: no transfer
    let opts = AeroOptions {
        method: Method::Foo,
        ..AeroOptions::default()
    };
    let zero = AeroModel::new(db, opts, Controls::default(), &af).unwrap();
    let st = AeroState::from_angles(44.0, 9.0, 0.0, 0.0, 0.0, 60.0);
    let base = zero.eval(&st).coeffs;
    let ail = &db.aileron_right.table;
    let rud = &db.rudder.table;
    for d in [-20.0, -7.5, 13.0] {
        let c = Controls {
            aileron_left: d,
            ..Controls::default()
        };
        let got = AeroModel::new(db, opts, c, &af).unwrap().eval(&st).coeffs;
        let right = ail.eval(&[44.0, -9.0, d], Bounds::Extrapolate);
        for k in 0..6 {
            assert!(
                (got[k] - base[k] - S[k] * right[k]).abs() < 1e-12,
                "aileron {d} {}",
                NAMES[k]
            );
        }
        let c = Controls {
            rudder: d.abs(),
            ..Controls::default()
        };
        let got = AeroModel::new(db, opts, c, &af).unwrap().eval(&st).coeffs;
        let neg = rud.eval(&[44.0, -9.0, -d.abs()], Bounds::Extrapolate);
        for k in 0..6 {
            assert!(
                (got[k] - base[k] - S[k] * neg[k]).abs() < 1e-12,
                "rudder {d} {}",
                NAMES[k]
            );
        }
    }
    // Sign conventions of MODEL.md: right aileron +TED gives Cl < 0; rudder +TEL gives Cn < 0.
    let c = Controls {
        aileron_right: 20.0,
        ..Controls::default()
    };
    let st0 = AeroState::from_angles(5.0, 0.0, 0.0, 0.0, 0.0, 60.0);
    let b0 = zero.eval(&st0).coeffs;
    let g = AeroModel::new(db, opts, c, &af).unwrap().eval(&st0).coeffs;
    assert!(g[3] < b0[3]);
    let c = Controls {
        rudder: 20.0,
        ..Controls::default()
    };
    let g = AeroModel::new(db, opts, c, &af).unwrap().eval(&st0).coeffs;
    assert!(g[5] < b0[5]);
}

#[test]
fn cg_transfer_by_hand() {
    let Some(db) = common::gtm() else { return };
    let opts = AeroOptions {
        method: Method::Hykal,
        ..AeroOptions::default()
    };
    let st = AeroState::from_angles(40.0, 6.0, 0.5, -0.2, -1.5, 60.0);
    let mut af = Preset::Target.airframe();
    let at_ref = AeroModel::new(db, opts, Controls::default(), &af)
        .unwrap()
        .eval(&st)
        .coeffs;
    // CG 10% MAC forward of the reference: dr = (0.1 cbar, 0, 0), so
    // Cm_cg = Cm - (dz CX - dx CZ)/cbar = Cm + 0.1 CZ, Cn_cg = Cn - 0.1 (cbar/b) CY, Cl unchanged.
    af.cg = Cg {
        x: 15.0,
        y: 0.0,
        z: 0.0,
    };
    let fwd = AeroModel::new(db, opts, Controls::default(), &af)
        .unwrap()
        .eval(&st)
        .coeffs;
    let ratio = af.geometry.cbar_ft / af.geometry.b_ft;
    assert!((fwd[4] - (at_ref[4] + 0.1 * at_ref[2])).abs() < 1e-13);
    assert!((fwd[5] - (at_ref[5] - 0.1 * ratio * at_ref[1])).abs() < 1e-13);
    assert!((fwd[3] - at_ref[3]).abs() < 1e-15);
    assert_eq!(&fwd[..3], &at_ref[..3]);
    // A forward CG makes the nose-down moment larger when the normal force points up.
    assert!(at_ref[2] < 0.0 && fwd[4] < at_ref[4]);
    // CG 5% MAC below the reference: dr = (0, 0, 0.05 cbar):
    // Cl_cg = Cl + 0.05 (cbar/b) CY, Cm_cg = Cm - 0.05 CX.
    af.cg = Cg {
        x: 25.0,
        y: 0.0,
        z: 5.0,
    };
    let low = AeroModel::new(db, opts, Controls::default(), &af)
        .unwrap()
        .eval(&st)
        .coeffs;
    assert!((low[3] - (at_ref[3] + 0.05 * ratio * at_ref[1])).abs() < 1e-13);
    assert!((low[4] - (at_ref[4] - 0.05 * at_ref[0])).abs() < 1e-13);
}

#[test]
fn folded_tables_equal_the_direct_sum() {
    let Some(db) = common::gtm() else { return };
    let af = Preset::M2s4.airframe();
    let mut rng = 0x2545_f491_4f6c_dd1du64;
    let mut uniform = |lo: f64, hi: f64| {
        rng ^= rng << 13;
        rng ^= rng >> 7;
        rng ^= rng << 17;
        lo + (hi - lo) * (rng >> 11) as f64 / (1u64 << 53) as f64
    };
    for i in 0..300 {
        let ctl = Controls {
            rudder: uniform(-40.0, 40.0),
            aileron_left: uniform(-25.0, 25.0),
            aileron_right: uniform(-25.0, 25.0),
            elevator: uniform(-35.0, 25.0),
        };
        let opts = AeroOptions {
            method: Method::ALL[i % 6],
            clamp: i % 2 == 0,
            new_lookup: i % 3 == 0,
            ..AeroOptions::default()
        };
        let folded = AeroModel::new(db, opts, ctl, &af).unwrap();
        let direct = AeroModel::new_direct(db, opts, ctl, &af).unwrap();
        assert!(folded.is_folded() && !direct.is_folded());
        // Angles beyond the tables too (extrapolated or clamped).
        let st = AeroState::from_angles(
            uniform(-15.0, 95.0),
            uniform(-55.0, 55.0),
            uniform(-6.0, 6.0),
            uniform(-2.0, 2.0),
            uniform(-6.0, 6.0),
            uniform(30.0, 100.0),
        );
        let (a, b) = (folded.eval(&st), direct.eval(&st));
        for k in 0..6 {
            assert!(
                (a.coeffs[k] - b.coeffs[k]).abs() < 1e-12,
                "{k}: {} vs {}",
                a.coeffs[k],
                b.coeffs[k]
            );
        }
    }
}

#[test]
fn new_lookup_equals_traditional_when_tables_are_linear_in_rate() {
    let Some(db) = common::gtm() else { return };
    // Replace each oscillation table by its secant slope through zero: T(a, x) = k(a) x.
    let mut lin = db.clone();
    for t in [&mut lin.roll_osc, &mut lin.pitch_osc, &mut lin.yaw_osc] {
        let orig = t.table.clone();
        let alphas = orig.axes[0].breakpoints.clone();
        let xmax = orig.axes[1].max();
        let rates = orig.axes[1].breakpoints.clone();
        let mut table = orig.clone();
        table.for_each_node_mut(|idx, vals| {
            let hi = orig.eval(&[alphas[idx[0]], xmax], Bounds::Extrapolate);
            let lo = orig.eval(&[alphas[idx[0]], 0.0], Bounds::Extrapolate);
            for (k, v) in vals.iter_mut().enumerate() {
                *v = (hi[k] - lo[k]) / xmax * rates[idx[1]];
            }
        });
        *t = spinx::model::database::TermTable::new(table, t.slots.clone());
    }
    let af = Preset::M1s9.airframe();
    for method in Method::ALL {
        for (a, be, p, q, r) in [
            (35.0, 4.0, 1.0, 0.3, -2.0),
            (55.0, -10.0, -3.0, -0.5, -4.0),
            (8.0, 1.0, 0.2, 0.1, 0.05),
        ] {
            let st = AeroState::from_angles(a, be, p, q, r, 60.0);
            let old = AeroOptions {
                method,
                ..AeroOptions::default()
            };
            let new = AeroOptions {
                new_lookup: true,
                ..old
            };
            let x = AeroModel::new(&lin, old, Controls::default(), &af)
                .unwrap()
                .eval(&st);
            let y = AeroModel::new(&lin, new, Controls::default(), &af)
                .unwrap()
                .eval(&st);
            for k in 0..6 {
                assert!((x.coeffs[k] - y.coeffs[k]).abs() < 1e-12, "{method} {k}");
            }
        }
    }
    // On the real (nonlinear) tables the two differ.
    let st = AeroState::from_angles(45.0, 0.0, -3.0, 0.2, -4.0, 60.0);
    let old = AeroOptions {
        method: Method::Hykal,
        ..AeroOptions::default()
    };
    let x = AeroModel::new(db, old, Controls::default(), &af)
        .unwrap()
        .eval(&st);
    let y = AeroModel::new(
        db,
        AeroOptions {
            new_lookup: true,
            ..old
        },
        Controls::default(),
        &af,
    )
    .unwrap()
    .eval(&st);
    assert!((0..6).any(|k| (x.coeffs[k] - y.coeffs[k]).abs() > 1e-4));
}

#[test]
fn symmetric_rotary_data_has_the_stated_parity() {
    let Some(db) = common::gtm() else { return };
    let af = Preset::Target.airframe();
    let opts = AeroOptions {
        method: Method::Rbo,
        symmetric_rotary: true,
        ..AeroOptions::default()
    };
    let m = AeroModel::new(db, opts, Controls::default(), &af).unwrap();
    // Pure coning at Omega about the velocity vector: RBO sees Omega, no oscillation. The
    // rotary part is the difference to the same state without rotation (the table is zero at
    // zero rate).
    let rotary_part = |beta: f64, omega: f64| {
        let (sa, ca) = 40f64.to_radians().sin_cos();
        let (sb, cb) = beta.to_radians().sin_cos();
        let st = AeroState::from_angles(
            40.0,
            beta,
            omega * ca * cb,
            omega * sb,
            omega * sa * cb,
            60.0,
        );
        let st0 = AeroState::from_angles(40.0, beta, 0.0, 0.0, 0.0, 60.0);
        let (a, b) = (m.eval(&st).coeffs, m.eval(&st0).coeffs);
        [0, 1, 2, 3, 4, 5].map(|k| a[k] - b[k])
    };
    let plus = rotary_part(7.0, 4.0);
    let minus = rotary_part(-7.0, -4.0);
    for k in 0..6 {
        assert!(
            (plus[k] - S[k] * minus[k]).abs() < 1e-12,
            "{}: {} vs {}",
            NAMES[k],
            plus[k],
            minus[k]
        );
    }
    // Without the option the measured data are not exactly symmetric.
    let raw = AeroModel::new(
        db,
        AeroOptions {
            symmetric_rotary: false,
            ..opts
        },
        Controls::default(),
        &af,
    )
    .unwrap();
    let st = |beta: f64, omega: f64| {
        let (sa, ca) = 40f64.to_radians().sin_cos();
        let (sb, cb) = beta.to_radians().sin_cos();
        AeroState::from_angles(
            40.0,
            beta,
            omega * ca * cb,
            omega * sb,
            omega * sa * cb,
            60.0,
        )
    };
    let (x, y) = (
        raw.eval(&st(7.0, 4.0)).coeffs,
        raw.eval(&st(-7.0, -4.0)).coeffs,
    );
    assert!((0..6).any(|k| (x[k] - S[k] * y[k]).abs() > 1e-4));
}

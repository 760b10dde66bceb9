//! The rigid-body equations with the aerodynamics switched off, against exact solutions.

use spinx::model::airframe::G_FTPS2;
use spinx::sim::dynamics::{DT_THESIS, NoLoads, RigidBody, State, quat_from_euler, rk4_step};

fn mat_vec(m: &[[f64; 3]; 3], v: [f64; 3]) -> [f64; 3] {
    [0, 1, 2].map(|i| (0..3).map(|j| m[i][j] * v[j]).sum())
}

/// Earth-frame vector of a body-frame one: C^T v.
fn to_earth(s: &State, v: [f64; 3]) -> [f64; 3] {
    let c = s.dcm();
    [0, 1, 2].map(|j| (0..3).map(|i| c[i][j] * v[i]).sum())
}

#[test]
fn free_fall_is_a_parabola() {
    // A tilted, non-rotating body thrown sideways and up: x = v0 t, z = z0 + w0 t + g t^2 / 2.
    let body = RigidBody::new(0.1, 0.01, 0.03, 0.04, 0.0);
    let quat = quat_from_euler(0.4, -0.7, 1.1);
    let v_earth = [20.0, -5.0, -30.0];
    // Body velocity = C v_earth.
    let c = spinx::sim::dynamics::quat_to_dcm(quat);
    let vel = mat_vec(&c, v_earth);
    let mut s = State {
        pos: [1.0, 2.0, -100.0],
        vel,
        quat,
        omega: [0.0; 3],
    };
    let n = 1500; // 10 s
    for _ in 0..n {
        s = rk4_step(&body, &NoLoads, &s, DT_THESIS);
    }
    let t = n as f64 * DT_THESIS;
    let want = [
        1.0 + v_earth[0] * t,
        2.0 + v_earth[1] * t,
        -100.0 + v_earth[2] * t + 0.5 * G_FTPS2 * t * t,
    ];
    for (i, (got, want)) in s.pos.iter().zip(want).enumerate() {
        // RK4 integrates a quadratic exactly: only rounding remains.
        assert!((got - want).abs() < 1e-9, "axis {i}: {got} vs {want}");
    }
    let ve = to_earth(&s, s.vel);
    assert!((ve[2] - (v_earth[2] + G_FTPS2 * t)).abs() < 1e-10);
    assert!((ve[0] - v_earth[0]).abs() < 1e-10 && (ve[1] - v_earth[1]).abs() < 1e-10);
}

#[test]
fn torque_free_asymmetric_body_conserves_momentum_and_energy() {
    // The free-spin model's inertias with a product of inertia: all three axes distinct, and
    // a rotation near the intermediate axis, so the motion is far from trivial.
    let body = RigidBody::new(0.1, 0.0119, 0.0380, 0.0482, 0.002);
    let mut s = State {
        pos: [0.0; 3],
        vel: [0.0; 3],
        quat: quat_from_euler(0.2, 0.3, -0.5),
        omega: [0.3, 2.0, -0.4],
    };
    let momentum = |s: &State| to_earth(s, mat_vec(&body.inertia, s.omega));
    let energy = |s: &State| {
        let h = mat_vec(&body.inertia, s.omega);
        0.5 * (0..3).map(|i| s.omega[i] * h[i]).sum::<f64>()
    };
    let (h0, e0) = (momentum(&s), energy(&s));
    let h0n = h0.iter().map(|x| x * x).sum::<f64>().sqrt();
    let mut worst_h: f64 = 0.0;
    let mut worst_e: f64 = 0.0;
    for _ in 0..1500 {
        s = rk4_step(&body, &NoLoads, &s, DT_THESIS);
        let h = momentum(&s);
        let dh = (0..3).map(|i| (h[i] - h0[i]).powi(2)).sum::<f64>().sqrt() / h0n;
        worst_h = worst_h.max(dh);
        worst_e = worst_e.max(((energy(&s) - e0) / e0).abs());
    }
    eprintln!("relative drift over 10 s: momentum {worst_h:.2e}, energy {worst_e:.2e}");
    assert!(worst_h < 1e-9, "angular momentum drift {worst_h:e}");
    assert!(worst_e < 1e-9, "rotational energy drift {worst_e:e}");
}

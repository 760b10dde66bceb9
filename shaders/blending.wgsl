// Blending: the twin of src/model/blending.rs. Splits body rates (rad/s) into the steady part along
// the velocity direction d = (ca cb, sb, sa cb) and the oscillatory rest.

struct Split {
    omega: f32,
    osc: vec3<f32>,
    kcase: u32, // 0: not a Kalviste method, else 1, 2, 3
}

fn steady(omega: f32, w: vec3<f32>, d: vec3<f32>, kcase: u32) -> Split {
    return Split(omega, w - omega * d, kcase);
}

fn kalviste(w: vec3<f32>, d: vec3<f32>) -> Split {
    // Case 2 wins when both 1 and 2 are acceptable, so test it first.
    if (w.z != 0.0 && abs(d.z) > DIVISION_GUARD) {
        var s = steady(w.z / d.z, w, d, 2u);
        if (abs(s.osc.x) <= abs(w.x) && s.osc.x * w.x >= 0.0) {
            s.osc.z = 0.0;
            return s;
        }
    }
    if (w.x != 0.0 && abs(d.x) > DIVISION_GUARD) {
        var s = steady(w.x / d.x, w, d, 1u);
        if (abs(s.osc.z) <= abs(w.z) && s.osc.z * w.z >= 0.0) {
            s.osc.x = 0.0;
            return s;
        }
    }
    return steady(0.0, w, d, 3u);
}

fn split_rates(method: u32, w: vec3<f32>, alpha_deg: f32, ca: f32, sa: f32, cb: f32, sb: f32) -> Split {
    let d = vec3<f32>(ca * cb, sb, sa * cb);
    switch method {
        case M_DIR: {
            return steady(dot(w, d), w, d, 0u);
        }
        case M_RBO: {
            return Split(dot(w, d), vec3<f32>(0.0), 0u);
        }
        case M_FOO: {
            return steady(0.0, w, d, 0u);
        }
        case M_KAL2D: {
            return kalviste(w, vec3<f32>(ca, 0.0, sa));
        }
        case M_EXRR: {
            if (alpha_deg < EXRR_MIN_ALPHA_DEG) {
                return kalviste(w, d);
            }
            if (abs(d.z) <= DIVISION_GUARD) {
                return steady(0.0, w, d, 3u);
            }
            var s = steady(w.z / d.z, w, d, 2u);
            s.osc.z = 0.0;
            return s;
        }
        // HY-KAL; an unknown index takes it too (the switch needs a default).
        case M_HYKAL, default: {
            return kalviste(w, d);
        }
    }
}

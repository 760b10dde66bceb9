// Entry points. `integrate` advances every trajectory by up to disp.step_count RK4 steps,
// keeping state and statistics on the device between dispatches; `coefficients` evaluates
// the model at given states (for verification against the CPU).

fn sv(k: u32, i: u32) -> f32 {
    return state[k * disp.n + i];
}

fn set_sv(k: u32, i: u32, v: f32) {
    state[k * disp.n + i] = v;
}

fn load_state(i: u32) -> St {
    return St(
        vec3<f32>(sv(S_POS, i), sv(S_POS + 1u, i), sv(S_POS + 2u, i)),
        vec3<f32>(sv(S_VEL, i), sv(S_VEL + 1u, i), sv(S_VEL + 2u, i)),
        vec4<f32>(sv(S_QUAT, i), sv(S_QUAT + 1u, i), sv(S_QUAT + 2u, i), sv(S_QUAT + 3u, i)),
        vec3<f32>(sv(S_OMEGA, i), sv(S_OMEGA + 1u, i), sv(S_OMEGA + 2u, i)),
    );
}

fn store_state(i: u32, s: St) {
    set_sv(S_POS, i, s.pos.x);
    set_sv(S_POS + 1u, i, s.pos.y);
    set_sv(S_POS + 2u, i, s.pos.z);
    set_sv(S_VEL, i, s.vel.x);
    set_sv(S_VEL + 1u, i, s.vel.y);
    set_sv(S_VEL + 2u, i, s.vel.z);
    set_sv(S_QUAT, i, s.q.x);
    set_sv(S_QUAT + 1u, i, s.q.y);
    set_sv(S_QUAT + 2u, i, s.q.z);
    set_sv(S_QUAT + 3u, i, s.q.w);
    set_sv(S_OMEGA, i, s.w.x);
    set_sv(S_OMEGA + 1u, i, s.w.y);
    set_sv(S_OMEGA + 2u, i, s.w.z);
}

fn load_acc(i: u32) -> Acc {
    return Acc(
        sv(S_N, i),
        vec2<f32>(sv(S_ALPHA, i), sv(S_ALPHA + 1u, i)),
        vec2<f32>(sv(S_BETA, i), sv(S_BETA + 1u, i)),
        vec2<f32>(sv(S_RATE, i), sv(S_RATE + 1u, i)),
        vec2<f32>(sv(S_SPEED, i), sv(S_SPEED + 1u, i)),
        sv(S_HEADING, i),
        sv(S_FIRST_T, i),
        sv(S_LAST_T, i),
        sv(S_LAST_VRATE, i),
        sv(S_N_POS, i),
        sv(S_N_NEG, i),
        sv(S_LAST_CROSSING, i),
        sv(S_NEXT_TURN, i),
        vec3<f32>(sv(S_TURNS, i), sv(S_TURNS + 1u, i), sv(S_TURNS + 2u, i)),
    );
}

fn store_acc(i: u32, a: Acc) {
    set_sv(S_N, i, a.n);
    set_sv(S_ALPHA, i, a.alpha.x);
    set_sv(S_ALPHA + 1u, i, a.alpha.y);
    set_sv(S_BETA, i, a.beta.x);
    set_sv(S_BETA + 1u, i, a.beta.y);
    set_sv(S_RATE, i, a.rate.x);
    set_sv(S_RATE + 1u, i, a.rate.y);
    set_sv(S_SPEED, i, a.speed.x);
    set_sv(S_SPEED + 1u, i, a.speed.y);
    set_sv(S_HEADING, i, a.heading);
    set_sv(S_FIRST_T, i, a.first_t);
    set_sv(S_LAST_T, i, a.last_t);
    set_sv(S_LAST_VRATE, i, a.last_vrate);
    set_sv(S_N_POS, i, a.n_pos);
    set_sv(S_N_NEG, i, a.n_neg);
    set_sv(S_LAST_CROSSING, i, a.last_crossing);
    set_sv(S_NEXT_TURN, i, a.next_turn);
    set_sv(S_TURNS, i, a.turns.x);
    set_sv(S_TURNS + 1u, i, a.turns.y);
    set_sv(S_TURNS + 2u, i, a.turns.z);
}

fn is_finite_f(x: f32) -> bool {
    // NaN fails every comparison; infinities exceed the largest finite f32.
    return abs(x) <= 3.4028235e38;
}

fn st_finite(s: St) -> bool {
    let m = max(max(abs(s.pos), abs(s.vel)), abs(s.w));
    return is_finite_f(m.x) && is_finite_f(m.y) && is_finite_f(m.z)
        && is_finite_f(s.q.x) && is_finite_f(s.q.y) && is_finite_f(s.q.z) && is_finite_f(s.q.w);
}

@compute @workgroup_size(WORKGROUP_SIZE)
fn integrate(@builtin(global_invocation_id) gid: vec3<u32>) {
    let i = gid.x;
    if (i >= disp.n || sv(S_STATUS, i) != 0.0) {
        return;
    }
    let cfg = load_config(i);
    let body = Body(
        param(P_MASS, i), param(P_IXX, i), param(P_IYY, i), param(P_IZZ, i), param(P_IXZ, i),
        param(P_HALF_RHO_S, i),
        vec3<f32>(param(P_TETHER, i), param(P_TETHER + 1u, i), param(P_TETHER + 2u, i)),
    );
    let dt = param(P_DT, i);
    let window_start = u32(param(P_WINDOW_START, i));
    let total = u32(param(P_TOTAL_STEPS, i));
    let max_speed = param(P_MAX_SPEED, i);
    let max_rate = param(P_MAX_RATE, i);
    var s = load_state(i);
    var acc = load_acc(i);
    var status = 0.0;
    var stop_step = 0u;
    let last = min(disp.step_begin + disp.step_count, total);
    for (var step = disp.step_begin + 1u; step <= last; step = step + 1u) {
        s = rk4_step(cfg, body, s, dt);
        if (!st_finite(s)) {
            status = 1.0;
        } else if (length(s.vel) > max_speed) {
            status = 2.0;
        } else if (length(s.w) > max_rate) {
            status = 3.0;
        }
        if (status != 0.0) {
            stop_step = step;
            break;
        }
        if (step >= window_start) {
            let f = flow_of(s.vel);
            let rate = length(s.w) * cfg.b / (2.0 * max(f.v, MIN_AIRSPEED_FPS));
            acc = acc_push(acc, f32(step) * dt, f.alpha, f.beta, rate, f.v, vertical_rate(s));
        }
    }
    store_state(i, s);
    store_acc(i, acc);
    set_sv(S_STATUS, i, status);
    set_sv(S_STOP_STEP, i, f32(stop_step));
}

@compute @workgroup_size(WORKGROUP_SIZE)
fn coefficients(@builtin(global_invocation_id) gid: vec3<u32>) {
    let i = gid.x;
    if (i >= disp.n) {
        return;
    }
    let cfg = load_config(i);
    let alpha = sv(X_ALPHA, i);
    let beta = sv(X_BETA, i);
    let ca = cos(alpha / DEG);
    let sa = sin(alpha / DEG);
    let cb = cos(beta / DEG);
    let sb = sin(beta / DEG);
    let w = vec3<f32>(sv(X_P, i), sv(X_Q, i), sv(X_R, i));
    let a = aero_eval(cfg, alpha, beta, ca, sa, cb, sb, w, sv(X_V, i));
    set_sv(Y_COEFFS, i, a.c.f.x);
    set_sv(Y_COEFFS + 1u, i, a.c.f.y);
    set_sv(Y_COEFFS + 2u, i, a.c.f.z);
    set_sv(Y_COEFFS + 3u, i, a.c.m.x);
    set_sv(Y_COEFFS + 4u, i, a.c.m.y);
    set_sv(Y_COEFFS + 5u, i, a.c.m.z);
    set_sv(Y_OSC_HAT, i, a.osc_hat.x);
    set_sv(Y_OSC_HAT + 1u, i, a.osc_hat.y);
    set_sv(Y_OSC_HAT + 2u, i, a.osc_hat.z);
    set_sv(Y_OMEGA_HAT, i, a.omega_hat);
    set_sv(Y_CASE, i, f32(a.kcase));
}
